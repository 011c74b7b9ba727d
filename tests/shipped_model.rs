//! Contract: the shipped model (`fixtures/model/policy.safetensors`, the one `rearrange demo`
//! compiles in) gives, with the crate's engine, the Q-values recorded in
//! `fixtures/model/probe-q.json` on the committed camera image `fixtures/model/probe.png`
//! (within 1e-5 relative + 1e-5 absolute per value) and the same greedy action, with 1 and 2
//! threads alike, so an engine change that alters the model's behaviour is caught. Its training
//! config `fixtures/model/config.toml` is a valid config (of `rearrange imitate`, which made it).
//! (The success rates SOURCE.md gives are a generated table, checked in `report_tables`.)
//!
//! The expected values come from `rearrange act` and are regenerated when the model is
//! replaced: see fixtures/model/README.md. Nothing here depends on this particular model.

use std::path::{Path, PathBuf};

use rearrange::dqn::ConfigFile;
use rearrange::imitate::ImitateConfig;
use rearrange::nn::{QNet, argmax, load};
use rearrange::render::Image;
use rearrange::sim::NUM_ACTIONS;

/// Relative and absolute tolerance per Q-value.
const TOL: f64 = 1e-5;

fn fixture(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("fixtures/model")
        .join(name)
}

/// The output of `rearrange act` (its JSON format).
#[derive(Debug, serde::Deserialize)]
struct Expected {
    q_values: Vec<f64>,
    /// 1-based, as the paper.
    action: usize,
    action_index: usize,
}

fn expected() -> Expected {
    let path = fixture("probe-q.json");
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    serde_json::from_str(&text).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

/// The shipped network and the probe image as its input (`3 × H × W`, [0, 1]).
fn network_and_probe() -> (QNet, Vec<f32>) {
    let (arch, params) = load(&fixture("policy.safetensors")).expect("the shipped model loads");
    let bytes = std::fs::read(fixture("probe.png")).expect("the probe image is committed");
    let image = Image::decode_png(&bytes).expect("probe.png decodes");
    let [c, h, w] = arch.input;
    assert_eq!(
        (c, image.width, image.height),
        (3, w, h),
        "probe.png must be an RGB image of the network's input size"
    );
    let mut obs = vec![0.0f32; c * h * w];
    image.write_chw_f32(&mut obs);
    (QNet::with_params(&arch, params).unwrap(), obs)
}

#[test]
fn shipped_model_gives_the_recorded_q_values_on_the_probe_image() {
    let want = expected();
    assert_eq!(want.q_values.len(), NUM_ACTIONS, "probe-q.json: q_values");
    assert_eq!(want.action, want.action_index + 1, "probe-q.json: action");
    let (mut net, obs) = network_and_probe();
    let got = net.forward(&obs, 1).to_vec();
    assert_eq!(got.len(), NUM_ACTIONS);
    let mut worst = 0.0f64;
    for (a, (&g, &e)) in got.iter().zip(&want.q_values).enumerate() {
        let diff = (f64::from(g) - e).abs();
        worst = worst.max(diff);
        assert!(
            diff <= TOL + TOL * e.abs(),
            "Q(probe, action {}) = {g}, recorded {e} (difference {diff:e}); if the model was \
             replaced on purpose, regenerate probe-q.json (fixtures/model/README.md)",
            a + 1
        );
    }
    println!("largest |Q - recorded| over {NUM_ACTIONS} actions: {worst:e}");
    assert_eq!(
        argmax(&got),
        want.action_index,
        "greedy action on the probe image: got {got:?}, recorded {:?}",
        want.q_values
    );
}

#[test]
fn probe_q_values_are_the_same_with_one_and_two_threads() {
    let (mut net, obs) = network_and_probe();
    let mut run = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        let q: Vec<u32> =
            pool.install(|| net.forward(&obs, 1).iter().map(|v| v.to_bits()).collect());
        q
    };
    let one = run(1);
    assert_eq!(run(2), one, "bit-identical across thread counts");
}

#[test]
fn shipped_training_config_is_valid() {
    let path = fixture("config.toml");
    if let Err(e) = ImitateConfig::load(&path) {
        panic!("{}: {e}", path.display());
    }
}
