//! ε-greedy evaluation (`GreedyPolicy::epsilon_greedy`, `eval --epsilon`): ε = 0 is the greedy
//! policy bit for bit, ε = 1 plays uniformly random actions, an ε-greedy evaluation is the same
//! on 1 and 2 threads and depends on its seed, and out-of-range values are refused. Also the
//! other acting option of `eval`, `--avoid-repeats` (`GreedyPolicy::avoiding_repeats`). Small
//! networks on 16×16 images.

use rearrange::eval::{
    Distribution, EpisodeRecord, EvalError, GreedyPolicy, eval_scenes, evaluate_policy,
};
use rearrange::nn::{Arch, init_params};
use rearrange::pixels::CameraView;
use rearrange::sim::{Env, EnvConfig, NUM_ACTIONS};

use crate::{arch_common, eval_common};

fn small_arch() -> Arch {
    arch_common::small_arch([3, 16, 16])
}

/// The episodes (with actions) of the network of init seed 1 on 6 short test scenes, ε-greedy
/// with `epsilon` and `seed`, on `threads` threads.
fn episodes(epsilon: f64, seed: u64, threads: usize) -> Vec<EpisodeRecord> {
    let arch = small_arch();
    let params = init_params(&arch.layout().unwrap(), 1);
    let env_cfg = EnvConfig {
        n_steps: 30,
        ..EnvConfig::default()
    };
    let scenes = eval_scenes(0, 6, 2, Distribution::Test, &env_cfg.scenes);
    let geometry = env_cfg.scenes.geometry;
    let policy = || {
        GreedyPolicy::new(&arch, params.clone(), CameraView::Oblique, &geometry)?
            .epsilon_greedy(epsilon, seed)
    };
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap()
        .install(|| evaluate_policy(policy, &env_cfg, &scenes, true))
        .unwrap()
}

fn actions(records: &[EpisodeRecord]) -> Vec<Vec<u8>> {
    records.iter().map(|r| r.actions.clone().unwrap()).collect()
}

#[test]
fn epsilon_zero_is_the_greedy_policy_and_one_is_uniform() {
    let greedy = episodes(0.0, 5, 1);
    assert_eq!(episodes(0.0, 9, 2), greedy, "ε = 0 ignores the seed");
    // A random network of this size picks one action everywhere.
    let all: Vec<u8> = actions(&greedy).concat();
    assert!(all.iter().all(|&a| a == all[0]), "{all:?}");

    let random: Vec<u8> = actions(&episodes(1.0, 5, 1)).concat();
    let mut counts = [0usize; NUM_ACTIONS];
    for &a in &random {
        counts[usize::from(a) - 1] += 1;
    }
    // Every action appears, none takes more than half: uniform, not the network's choice.
    assert!(
        counts.iter().all(|&c| c > 0 && 2 * c < random.len()),
        "{counts:?} of {}",
        random.len()
    );
}

#[test]
fn epsilon_greedy_episodes_are_reproducible_on_any_thread_count_and_depend_on_the_seed() {
    let one = episodes(0.3, 5, 1);
    assert_eq!(episodes(0.3, 5, 2), one);
    assert_eq!(episodes(0.3, 5, 1), one);
    assert_ne!(actions(&episodes(0.3, 6, 1)), actions(&one), "another seed");
    assert_ne!(
        actions(&episodes(0.0, 5, 1)),
        actions(&one),
        "some actions random"
    );
    // Each episode has its own stream: 2 threads split the scenes among workers otherwise
    // than 1 does, and gave the same episodes above.
}

#[test]
fn epsilon_outside_zero_to_one_is_refused() {
    let arch = small_arch();
    let params = init_params(&arch.layout().unwrap(), 1);
    let geometry = EnvConfig::default().scenes.geometry;
    for bad in [-0.1, 1.5, f64::NAN] {
        let err = GreedyPolicy::new(&arch, params.clone(), CameraView::Oblique, &geometry)
            .unwrap()
            .epsilon_greedy(bad, 0)
            .err()
            .unwrap();
        assert!(matches!(err, EvalError::Epsilon(_)), "{err}");
        assert!(err.to_string().contains("[0, 1]"), "{err}");
    }
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_rearrange"))
        .args(["eval", "--model", "fixtures/model/policy.safetensors"])
        .args(["--scenes", "1", "--epsilon", "2"])
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .unwrap();
    let stderr = eval_common::refused_stderr(&out);
    assert!(
        stderr.contains("--epsilon 2") && stderr.contains("[0, 1]"),
        "{stderr}"
    );
}

/// On an image it has seen, the policy takes the best action not yet taken from it: on one
/// unchanged state, six calls walk down the network's ranking of the five actions and then
/// start over from the greedy one; a new episode forgets, and the option off is the greedy
/// policy on every call.
#[test]
fn avoiding_repeats_walks_down_the_ranking_on_an_unchanged_image() {
    let arch = small_arch();
    let env_cfg = EnvConfig::default();
    let geometry = env_cfg.scenes.geometry;
    let scenes = eval_scenes(0, 3, 2, Distribution::Test, &env_cfg.scenes);
    let mut env = Env::new(env_cfg);
    let mut checked = 0;
    for init in 1..4 {
        let params = init_params(&arch.layout().unwrap(), init);
        let plain = GreedyPolicy::new(&arch, params.clone(), CameraView::Oblique, &geometry);
        let mut plain = plain.unwrap();
        let mut avoid = GreedyPolicy::new(&arch, params, CameraView::Oblique, &geometry)
            .unwrap()
            .avoiding_repeats(true);
        for scene in &scenes {
            env.reset_to(scene).unwrap();
            let state = env.state().clone();
            let q = plain.q_values(&state).to_vec();
            // The ranking: highest value first, ties to the lowest index.
            let mut ranking: Vec<usize> = (0..NUM_ACTIONS).collect();
            ranking.sort_by(|&a, &b| q[b].total_cmp(&q[a]).then(a.cmp(&b)));
            avoid.begin_episode(0);
            let walk: Vec<usize> = (0..6).map(|_| avoid.act(&state).index()).collect();
            let mut want = ranking.clone();
            want.push(ranking[0]);
            assert_eq!(walk, want, "q {q:?}");
            avoid.begin_episode(1);
            assert_eq!(
                avoid.act(&state).index(),
                ranking[0],
                "a new episode forgets"
            );
            for _ in 0..3 {
                assert_eq!(plain.act(&state).index(), ranking[0], "off: always greedy");
            }
            checked += 1;
        }
    }
    assert_eq!(checked, 9);
}
