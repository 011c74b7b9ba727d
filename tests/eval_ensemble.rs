//! Ensembles of networks (`GreedyPolicy::ensemble`, `evaluate_ensemble`,
//! `rearrange eval --model A --model B`): one member is the single network bit for bit, two act
//! on the mean of their outputs, an ensemble's evaluation is the same on 1 and 2 threads, and
//! bad ensembles are refused with the file named. Small networks on 16×16 images.

use std::path::PathBuf;

use rearrange::eval::{Distribution, GreedyPolicy, eval_scenes, evaluate, evaluate_ensemble};
use rearrange::nn::{Arch, argmax, init_params};
use rearrange::pixels::CameraView;
use rearrange::sim::{Env, EnvConfig, SimState};

use crate::bits;
use crate::{arch_common, eval_common};

/// A network for 16×16 images with the task's 5 outputs.
fn small_arch() -> Arch {
    arch_common::small_arch([3, 16, 16])
}

/// The parameters of initial network `seed` of `arch`.
fn params(arch: &Arch, seed: u64) -> Vec<f32> {
    init_params(&arch.layout().unwrap(), seed)
}

/// The start state of a 2-obstacle test scene.
fn a_state(env_cfg: &EnvConfig) -> SimState {
    let scene = eval_scenes(3, 1, 2, Distribution::Test, &env_cfg.scenes).remove(0);
    let mut env = Env::new(env_cfg.clone());
    env.reset_to(&scene).unwrap();
    env.state().clone()
}

#[test]
fn an_ensemble_acts_on_the_mean_of_its_members_outputs() {
    let arch = small_arch();
    let (a, b) = (params(&arch, 1), params(&arch, 2));
    let camera = CameraView::Oblique;
    let geometry = rearrange::sim::Geometry::default();
    let state = a_state(&EnvConfig::default());
    let q = |members: Vec<Vec<f32>>| {
        let mut p = GreedyPolicy::ensemble(&arch, members, camera, &geometry).unwrap();
        (
            p.q_values(&state).to_vec(),
            p.act(&state).index(),
            p.members(),
        )
    };
    let mut single = GreedyPolicy::new(&arch, a.clone(), camera, &geometry).unwrap();
    let qa = single.q_values(&state).to_vec();
    let mut other = GreedyPolicy::new(&arch, b.clone(), camera, &geometry).unwrap();
    let qb = other.q_values(&state).to_vec();
    assert_ne!(bits(&qa), bits(&qb), "the two members differ");

    let (q1, act1, n1) = q(vec![a.clone()]);
    assert_eq!(n1, 1);
    assert_eq!(bits(&q1), bits(&qa), "one member is the single network");
    assert_eq!(act1, argmax(&qa));

    let (q2, act2, n2) = q(vec![a.clone(), b.clone()]);
    assert_eq!(n2, 2);
    let mean: Vec<f32> = qa.iter().zip(&qb).map(|(x, y)| (x + y) / 2.0).collect();
    assert_eq!(
        bits(&q2),
        bits(&mean),
        "two members: the mean of their outputs"
    );
    assert_eq!(act2, argmax(&mean));

    let (q_same, _, _) = q(vec![a.clone(), a.clone(), a.clone(), a.clone()]);
    assert_eq!(
        bits(&q_same),
        bits(&qa),
        "four copies of a network are that network"
    );
}

/// `params` with the output bias of action index `action` raised by `by`.
fn favouring(arch: &Arch, mut params: Vec<f32>, action: usize, by: f32) -> Vec<f32> {
    let layout = arch.layout().unwrap();
    let bias = layout.entries.iter().max_by_key(|e| e.offset).unwrap();
    assert!(
        bias.name.ends_with("bias") && bias.len == 5,
        "{}",
        bias.name
    );
    params[bias.offset + action] += by;
    params
}

#[test]
fn an_ensembles_episodes_are_the_same_on_one_and_two_threads() {
    let arch = small_arch();
    // A random network of this size picks one action everywhere; the second member pulls the
    // mean towards another.
    let a = params(&arch, 1);
    let b = favouring(&arch, params(&arch, 2), 0, 10.0);
    let env_cfg = EnvConfig {
        n_steps: 25,
        ..EnvConfig::default()
    };
    let scenes = eval_scenes(0, 4, 2, Distribution::Test, &env_cfg.scenes);
    let camera = CameraView::Oblique;
    let on = |threads: usize, members: &[&[f32]]| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap()
            .install(|| evaluate_ensemble(&arch, members, camera, &env_cfg, &scenes, true))
            .unwrap()
    };
    let two = [a.as_slice(), b.as_slice()];
    assert_eq!(on(1, &two), on(2, &two));
    let single = evaluate(&arch, &a, camera, &env_cfg, &scenes, true).unwrap();
    assert_eq!(on(2, &[a.as_slice()]), single, "one member is `evaluate`");
    assert_ne!(on(1, &two), single, "the second member changes some action");
}

#[test]
fn bad_ensembles_are_refused() {
    let arch = small_arch();
    let camera = CameraView::Oblique;
    let geometry = rearrange::sim::Geometry::default();
    let err = GreedyPolicy::ensemble(&arch, Vec::new(), camera, &geometry)
        .err()
        .unwrap();
    assert!(err.to_string().contains("at least one"), "{err}");
    let a = params(&arch, 1);
    let short = a[1..].to_vec();
    let err = GreedyPolicy::ensemble(&arch, vec![a, short], camera, &geometry)
        .err()
        .unwrap();
    assert!(err.to_string().contains("parameters"), "{err}");
}

fn temp_dir(name: &str) -> PathBuf {
    let dir =
        std::env::temp_dir().join(format!("rearrange-ensemble-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

#[test]
fn the_command_line_names_the_member_that_does_not_fit() {
    let dir = temp_dir("cli");
    let shipped =
        PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("fixtures/model/policy.safetensors");
    let small = dir.join("small.safetensors");
    let arch = small_arch();
    rearrange::nn::save(&small, &arch, &params(&arch, 1)).unwrap();
    let missing = dir.join("missing.safetensors");
    let json = dir.join("summary.json");
    for (second, words) in [(&small, "architecture"), (&missing, "missing.safetensors")] {
        let out = std::process::Command::new(env!("CARGO_BIN_EXE_rearrange"))
            .args(["eval", "--obstacles", "2", "--scenes", "1", "--model"])
            .arg(&shipped)
            .arg("--model")
            .arg(second)
            .arg("--json")
            .arg(&json)
            .output()
            .unwrap();
        let stderr = eval_common::refused_stderr(&out);
        assert!(
            stderr.contains(&second.display().to_string()) && stderr.contains(words),
            "{stderr}"
        );
        assert!(!json.exists(), "nothing written");
    }
    std::fs::remove_dir_all(&dir).unwrap();
}
