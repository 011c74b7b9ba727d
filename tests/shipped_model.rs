//! Contract: the shipped models give, with the crate's engine, the Q-values recorded beside
//! them on the committed camera image `fixtures/model/probe.png` (within 1e-5 relative + 1e-5
//! absolute per value) and the same greedy action, with 1 and 2 threads alike, so an engine
//! change that alters a model's behaviour is caught. The models: `fixtures/model/` (DAgger, the
//! one `rearrange demo` compiles in; its config is one of `rearrange imitate`) and
//! `fixtures/model-rl/` (deep Q-learning; its config is one of `rearrange train --method dqn`).
//! Each one's training config is a valid config of the command that made it, and its
//! checkpoint names that method (`nn::METHOD_TAG`). (The success rates SOURCE.md gives are a
//! generated table, checked in `report_tables`.)
//!
//! The expected values come from `rearrange act` and are regenerated when a model is replaced:
//! see fixtures/model/README.md. Nothing here depends on these particular models.

use std::path::{Path, PathBuf};

use rearrange::dqn::{ConfigFile, TrainConfig};
use rearrange::imitate::ImitateConfig;
use rearrange::nn::{QNet, argmax, load};
use rearrange::render::Image;
use rearrange::sim::NUM_ACTIONS;

/// Relative and absolute tolerance per Q-value.
const TOL: f64 = 1e-5;

/// The shipped models' directories under `fixtures/` and the methods that made them.
const MODELS: [(&str, &str); 2] = [("model", "dagger"), ("model-rl", "dqn")];

/// `fixtures/{model}/{name}`.
fn fixture(model: &str, name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("fixtures")
        .join(model)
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

fn expected(model: &str) -> Expected {
    let path = fixture(model, "probe-q.json");
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    serde_json::from_str(&text).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

/// A shipped network and the probe image as its input (`3 × H × W`, [0, 1]).
fn network_and_probe(model: &str) -> (QNet, Vec<f32>) {
    let (arch, params) =
        load(&fixture(model, "policy.safetensors")).expect("the shipped model loads");
    let bytes = std::fs::read(fixture("model", "probe.png")).expect("the probe image is committed");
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
fn shipped_models_give_the_recorded_q_values_on_the_probe_image() {
    for (model, _) in MODELS {
        let want = expected(model);
        assert_eq!(
            want.q_values.len(),
            NUM_ACTIONS,
            "{model}/probe-q.json: q_values"
        );
        assert_eq!(
            want.action,
            want.action_index + 1,
            "{model}/probe-q.json: action"
        );
        let (mut net, obs) = network_and_probe(model);
        let got = net.forward(&obs, 1).to_vec();
        assert_eq!(got.len(), NUM_ACTIONS);
        let mut worst = 0.0f64;
        for (a, (&g, &e)) in got.iter().zip(&want.q_values).enumerate() {
            let diff = (f64::from(g) - e).abs();
            worst = worst.max(diff);
            assert!(
                diff <= TOL + TOL * e.abs(),
                "{model}: Q(probe, action {}) = {g}, recorded {e} (difference {diff:e}); if the \
                 model was replaced on purpose, regenerate probe-q.json (fixtures/model/README.md)",
                a + 1
            );
        }
        println!("{model}: largest |Q - recorded| over {NUM_ACTIONS} actions: {worst:e}");
        assert_eq!(
            argmax(&got),
            want.action_index,
            "{model}: greedy action on the probe image: got {got:?}, recorded {:?}",
            want.q_values
        );
    }
}

#[test]
fn probe_q_values_are_the_same_with_one_and_two_threads() {
    for (model, _) in MODELS {
        let (mut net, obs) = network_and_probe(model);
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
        assert_eq!(run(2), one, "{model}: bit-identical across thread counts");
    }
}

#[test]
fn shipped_training_configs_are_valid_and_checkpoints_name_their_method() {
    for (model, method) in MODELS {
        let path = fixture(model, "config.toml");
        let checked = match method {
            "dagger" => ImitateConfig::load(&path).map(drop),
            _ => TrainConfig::load(&path).map(drop),
        };
        if let Err(e) = checked {
            panic!("{}: {e}", path.display());
        }
        let tags = rearrange::nn::load_tags(&fixture(model, "policy.safetensors")).unwrap();
        assert_eq!(
            tags.get(rearrange::nn::METHOD_TAG).map(String::as_str),
            Some(method),
            "{model}: {tags:?}"
        );
    }
}
