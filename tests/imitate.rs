//! DAgger (`rearrange::imitate`): labels are the planner's first action on the states the network
//! itself reached, the control adds none, runs are bit-identical across runs and across 1 and 2
//! threads, and configs are range-checked. Tiny runs (a few scenes, a few steps).

use std::path::PathBuf;
use std::sync::atomic::AtomicBool;

use rearrange::dqn::ConfigFile;
use rearrange::imitate::{self, ImitateConfig, Imitation, ImitationLoss};
use rearrange::plan::{PlanConfig, plan_from};
use rearrange::sim::generate::Distribution;
use rearrange::sim::{Env, SimState};

use crate::state_common;

fn tiny() -> ImitateConfig {
    let mut c = ImitateConfig {
        seed: 5,
        demo_scenes: 3,
        initial_steps: 3,
        iterations: 2,
        rollouts: 2,
        steps_per_iteration: 2,
        batch_size: 4,
        label_every: 5,
        planner_budget: 3000,
        ..ImitateConfig::default()
    };
    c.task.max_steps = 60;
    c
}

/// The planner as the run asks it (`config`'s budget and task).
fn plan_config(config: &ImitateConfig) -> PlanConfig {
    PlanConfig {
        budget: config.planner_budget as usize,
        clearance: config.planner_clearance,
        clearance_penalty: config.planner_clearance_penalty,
        env: config.task.env_config(),
        ..PlanConfig::default()
    }
}

/// An episode at the start of training scene number `k` of `config`'s run (a rollout's start:
/// the scene drawn by `config.rollout_scenes`' rule).
fn start_env(config: &ImitateConfig, k: u64) -> Env {
    start_env_of(config, k, config.rollout_scenes)
}

/// [`start_env`] with the scene drawn from `distribution` (with the training obstacle count).
fn start_env_of(config: &ImitateConfig, k: u64, distribution: Distribution) -> Env {
    let env_cfg = config.task.env_config();
    let scene = rearrange::sim::generate::try_scene(
        distribution,
        rearrange::dqn::seeds::train_scene_seed(config.seed, k),
        env_cfg.scenes.train_obstacles,
        &env_cfg.scenes,
    )
    .unwrap();
    let mut env = Env::new(env_cfg);
    env.reset_to(&scene).unwrap();
    env
}

/// The planner's demonstrations of `config`'s scenes 1, 2, … drawn by `rules` (one per
/// scene), with `plan_cfg`: per scene, every state of the solved plan with its action (none if
/// unsolved), as `collect_demonstrations` gathers them.
fn planner_demonstrations(
    config: &ImitateConfig,
    plan_cfg: &PlanConfig,
    rules: &[Distribution],
) -> Vec<Vec<(SimState, u8)>> {
    (1..)
        .zip(rules)
        .map(|(k, &rule)| {
            let mut env = start_env_of(config, k, rule);
            let plan = plan_from(env.clone(), plan_cfg);
            let mut states = Vec::new();
            if plan.solved {
                for &a in &plan.actions {
                    states.push((env.state().clone(), a.index() as u8));
                    env.step(a);
                }
            }
            states
        })
        .collect()
}

fn temp_dir(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("rearrange-imitate-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    dir
}

/// `f` on a pool of `threads` worker threads.
fn on_threads<T: Send>(threads: usize, f: impl FnOnce() -> T + Send) -> T {
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap()
        .install(f)
}

fn run_in(config: ImitateConfig, threads: usize, name: &str) -> (Vec<f32>, Vec<String>) {
    let dir = temp_dir(name);
    let stop = AtomicBool::new(false);
    let done = on_threads(threads, || imitate::run(config, None, &dir, &stop, &|_| {})).unwrap();
    assert!(!done.stopped);
    let (_, params) = rearrange::nn::load(&dir.join(imitate::MODEL_FILE)).unwrap();
    // The table without its wall-time column (the last one).
    let rows = std::fs::read_to_string(dir.join(imitate::ITERATIONS_FILE))
        .unwrap()
        .lines()
        .map(|l| l.rsplit_once(',').unwrap().0.to_string())
        .collect();
    std::fs::remove_dir_all(&dir).unwrap();
    (params, rows)
}

#[test]
fn runs_are_bit_identical_across_runs_and_thread_counts() {
    // Two separate runs, on 1 and on 2 threads.
    let (p1, r1) = run_in(tiny(), 1, "t1");
    let (p2, r2) = run_in(tiny(), 2, "t2");
    assert_eq!(
        r1.len(),
        1 + 1 + 2,
        "header, iteration 0 and two iterations"
    );
    assert_eq!(r1, r2);
    let bits = |p: &[f32]| p.iter().map(|v| v.to_bits()).collect::<Vec<_>>();
    assert!(bits(&p1) == bits(&p2), "1 and 2 threads differ");
}

/// A run's checkpoints record the camera its network was trained through (`task.camera`), so
/// `eval` and `rollout` see through the same one (the default oblique camera adds no tag), and
/// the method that trained it (`nn::METHOD_TAG` = `dagger`), which `demo` reports.
#[test]
fn checkpoints_record_the_camera_and_the_method() {
    let mut config = tiny();
    config.iterations = 0;
    config.task.camera = rearrange::pixels::CameraView::TopDown;
    let dir = temp_dir("camera");
    let stop = AtomicBool::new(false);
    imitate::run(config, None, &dir, &stop, &|_| {}).unwrap();
    for name in ["policy-it0.safetensors", imitate::MODEL_FILE] {
        let tags = rearrange::nn::load_tags(&dir.join(name)).unwrap();
        assert_eq!(
            rearrange::pixels::CameraView::from_tags(&tags),
            Ok(rearrange::pixels::CameraView::TopDown),
            "{name}: {tags:?}"
        );
        assert_eq!(
            tags.get(rearrange::nn::METHOD_TAG).map(String::as_str),
            Some("dagger"),
            "{name}: {tags:?}"
        );
    }
    std::fs::remove_dir_all(&dir).unwrap();
    let mut config = tiny();
    config.iterations = 0;
    let dir = temp_dir("camera-default");
    imitate::run(config, None, &dir, &stop, &|_| {}).unwrap();
    let tags = rearrange::nn::load_tags(&dir.join(imitate::MODEL_FILE)).unwrap();
    assert_eq!(
        tags,
        rearrange::nn::Tags::from([("method".to_string(), "dagger".to_string())])
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

/// A rollout's counts add up; its labels are flagged as the network's states; the start state
/// of each rollout (always asked) carries the first action of a plan from that state exactly
/// when the planner solves it; aggregation adds exactly the labels.
#[test]
fn rollout_labels_are_the_planners_actions_on_the_networks_states() {
    let config = tiny();
    let stop = AtomicBool::new(false);
    let mut me = Imitation::new(config.clone(), None).unwrap();
    me.collect_demonstrations(&|_| {}).unwrap();
    let demos = me.data().len();
    assert!(demos > 0 && me.data().iter().all(|l| !l.on_policy));
    me.train(config.initial_steps, &stop, &|_| {});
    assert_eq!(me.steps(), u64::from(config.initial_steps));
    let first = u64::from(config.demo_scenes) + 1;
    let (labels, stats) = me.rollout(first, 3, &stop, &|_| {}).unwrap();
    assert_eq!(stats.episodes, 3);
    assert!(stats.asked >= 3, "step 0 of every episode is asked");
    assert_eq!(stats.solvable, labels.len() as u64);
    assert!(stats.agree <= stats.solvable && stats.solvable <= stats.asked);
    assert!(stats.asked <= stats.states);
    assert!(!labels.is_empty());
    assert!(labels.iter().all(|l| l.on_policy));
    let plan_cfg = plan_config(&config);
    // Scene by scene: the start state (step 0, always asked) is labelled with the plan's first
    // action if the planner solves it from there, and not labelled otherwise.
    let mut labelled_starts = 0;
    for k in first..first + 3 {
        let (one, _) = me.rollout(k, 1, &stop, &|_| {}).unwrap();
        let env = start_env(&config, k);
        let start: &SimState = env.state();
        let plan = plan_from(env.clone(), &plan_cfg);
        let first_label = one.first().filter(|l| &l.state == start);
        match first_label {
            Some(l) => {
                assert!(plan.solved, "scene {k}: labelled, yet the planner fails");
                assert_eq!(usize::from(l.action), plan.actions[0].index(), "scene {k}");
                labelled_starts += 1;
            }
            None => assert!(!plan.solved, "scene {k}: solvable start not labelled"),
        }
    }
    assert!(labelled_starts > 0);
    me.aggregate(labels.clone());
    assert_eq!(me.data().len(), demos + labels.len());
}

/// With `planner_clearance > 0` the expert is the clearance planner: the demonstrations are,
/// scene by scene, its plans (every state with its action), and they differ from the plain
/// planner's on some scene.
#[test]
fn a_clearance_margin_changes_the_experts_plans() {
    let config = ImitateConfig {
        demo_scenes: 6,
        planner_clearance: 1.0,
        planner_clearance_penalty: 2.0,
        ..tiny()
    };
    let mut me = Imitation::new(config.clone(), None).unwrap();
    me.collect_demonstrations(&|_| {}).unwrap();
    let wide_cfg = plan_config(&config);
    let plain_cfg = plan_config(&ImitateConfig {
        planner_clearance: 0.0,
        ..config.clone()
    });
    let rules = [Distribution::Train; 6];
    let wide = planner_demonstrations(&config, &wide_cfg, &rules);
    let plain = planner_demonstrations(&config, &plain_cfg, &rules);
    let actions = |plan: &[(SimState, u8)]| plan.iter().map(|&(_, a)| a).collect::<Vec<u8>>();
    let differ = wide
        .iter()
        .zip(&plain)
        .filter(|(w, p)| actions(w) != actions(p))
        .count();
    let expected: Vec<u8> = wide.iter().flat_map(|plan| actions(plan)).collect();
    let got: Vec<u8> = me.data().iter().map(|l| l.action).collect();
    assert_eq!(got, expected);
    assert!(
        differ > 0,
        "the margin changed no plan of {} scenes",
        config.demo_scenes
    );
}

/// With `rollout_scenes = "test"` (the default) the rollouts start from the test rule's scene
/// of each training scene seed (obstacles at random), not the training rule's; the
/// demonstrations are the same as with `rollout_scenes = "train"`.
#[test]
fn rollout_scenes_can_follow_the_test_distribution() {
    assert_eq!(ImitateConfig::default().rollout_scenes, Distribution::Test);
    let train = ImitateConfig {
        rollout_scenes: Distribution::Train,
        ..tiny()
    };
    let test = ImitateConfig {
        rollout_scenes: Distribution::Test,
        ..tiny()
    };
    let stop = AtomicBool::new(false);
    let mut me = Imitation::new(test.clone(), None).unwrap();
    me.collect_demonstrations(&|_| {}).unwrap();
    let mut them = Imitation::new(train.clone(), None).unwrap();
    them.collect_demonstrations(&|_| {}).unwrap();
    assert_eq!(
        me.data(),
        them.data(),
        "demonstrations follow the training rule"
    );
    let first = u64::from(test.demo_scenes) + 1;
    let mut labelled_starts = 0;
    for k in first..first + 4 {
        let (one, _) = me.rollout(k, 1, &stop, &|_| {}).unwrap();
        let test_start = start_env_of(&test, k, Distribution::Test).state().clone();
        let train_start = start_env_of(&test, k, Distribution::Train).state().clone();
        assert_ne!(test_start.obstacles, train_start.obstacles, "scene {k}");
        // Step 0 is always asked; it is labelled when the planner solves it.
        if let Some(l) = one.first() {
            assert_ne!(l.state, train_start, "scene {k}");
            if l.state == test_start {
                labelled_starts += 1;
            }
        }
    }
    assert!(
        labelled_starts > 0,
        "no rollout started from a test-rule scene"
    );
}

/// With `demo_test_share = 0.5` the last half of the demonstrations are, scene by scene, the
/// planner's plans from the test rule's scene of each demonstration seed (obstacles at random),
/// and the first half its plans from the training rule's; with 0 (the default) every scene
/// follows the training rule.
#[test]
fn a_share_of_the_demonstrations_can_follow_the_test_distribution() {
    assert_eq!(ImitateConfig::default().demo_test_share, 0.0);
    let count = |demo_scenes, demo_test_share| {
        ImitateConfig {
            demo_scenes,
            demo_test_share,
            ..ImitateConfig::default()
        }
        .demo_test_scenes()
    };
    assert_eq!(
        [
            count(1000, 0.0),
            count(1000, 0.3),
            count(1000, 1.0),
            count(3, 0.5)
        ],
        [0, 300, 1000, 2]
    );
    let config = ImitateConfig {
        demo_scenes: 4,
        demo_test_share: 0.5,
        ..tiny()
    };
    let plan_cfg = plan_config(&config);
    let demonstrations =
        |rules: &[Distribution]| planner_demonstrations(&config, &plan_cfg, rules).concat();
    let data = |config: ImitateConfig| {
        let mut me = Imitation::new(config, None).unwrap();
        me.collect_demonstrations(&|_| {}).unwrap();
        me.data()
            .iter()
            .map(|l| (l.state.clone(), l.action))
            .collect::<Vec<(SimState, u8)>>()
    };
    use Distribution::{Test, Train};
    for k in 3..=4 {
        let test = start_env_of(&config, k, Test).state().clone();
        let train = start_env_of(&config, k, Train).state().clone();
        assert_ne!(test.obstacles, train.obstacles, "scene {k}");
    }
    let mixed = demonstrations(&[Train, Train, Test, Test]);
    assert!(!mixed.is_empty(), "the planner solved no scene");
    assert_eq!(data(config.clone()), mixed);
    let plain = demonstrations(&[Train, Train, Train, Train]);
    assert_ne!(plain, mixed);
    assert_eq!(
        data(ImitateConfig {
            demo_test_share: 0.0,
            ..config
        }),
        plain
    );
}

/// The control (`aggregate = false`) plays and labels the same rollouts but keeps only the
/// demonstrations; with the same seed it measures the same iteration-1 rollouts as DAgger
/// (both start from the same network) and then diverges.
#[test]
fn control_measures_the_same_rollouts_but_adds_nothing() {
    let dagger = tiny();
    let control = ImitateConfig {
        aggregate: false,
        ..tiny()
    };
    let (pd, rd) = run_in(dagger, 2, "dagger");
    let (pc, rc) = run_in(control, 2, "control");
    let field = |rows: &[String], i: usize, col: usize| -> String {
        rows[i].split(',').nth(col).unwrap().to_string()
    };
    // Columns: iteration, data, on_policy_data, fatal_data, rollouts, rollout_successes,
    // asked, ...
    assert_eq!(rd[1], rc[1], "iteration 0 is shared");
    assert_eq!(
        field(&rd, 2, 6),
        field(&rc, 2, 6),
        "same iteration-1 rollouts"
    );
    assert!(field(&rd, 2, 2).parse::<u64>().unwrap() > 0);
    for i in 1..rc.len() {
        assert_eq!(
            field(&rc, i, 2),
            "0",
            "the control adds no on-policy states"
        );
        assert_eq!(
            field(&rc, i, 1),
            field(&rc, 1, 1),
            "its data set stays the demonstrations"
        );
    }
    assert_ne!(pd, pc, "more data, different network");
}

/// `label_ties`: demonstration labels stay single actions; each rollout label's set is the
/// planner's ties at that state (re-planned here for every rollout's start state) and holds
/// the shortest actions only; a run with it is bit-identical on 1 and 2 threads and differs
/// from the single-label run; it needs the cross-entropy loss.
#[test]
fn tie_labels_name_every_shortest_first_action() {
    let config = ImitateConfig {
        label_ties: true,
        ..tiny()
    };
    let stop = AtomicBool::new(false);
    let mut me = Imitation::new(config.clone(), None).unwrap();
    me.collect_demonstrations(&|_| {}).unwrap();
    assert!(me.data().iter().all(|l| l.shortest == 1 << l.action));
    let plan_cfg = plan_config(&config);
    let first = u64::from(config.demo_scenes) + 1;
    let (mut starts, mut ties_seen) = (0, 0);
    for k in first..first + 3 {
        let (labels, _) = me.rollout(k, 1, &stop, &|_| {}).unwrap();
        assert!(
            labels
                .iter()
                .all(|l| l.shortest != 0 && l.shortest >> 5 == 0)
        );
        ties_seen += labels
            .iter()
            .filter(|l| l.shortest.count_ones() > 1)
            .count();
        let env = start_env(&config, k);
        if let Some(l) = labels.first().filter(|l| &l.state == env.state()) {
            let plan = plan_from(env.clone(), &plan_cfg);
            let ties = rearrange::plan::shortest_first_actions(&env, &plan, &plan_cfg);
            assert_eq!(l.shortest, ties, "scene {k}");
            assert_eq!(usize::from(l.action), plan.actions[0].index());
            starts += 1;
        }
    }
    assert!(starts > 0);
    assert!(ties_seen > 0, "some states have several shortest actions");
    // Learning from the rollouts alone, so that minibatches hold label sets (on a single
    // label the set loss has exactly the plain gradient).
    let rollouts_only = ImitateConfig {
        demo_scenes: 0,
        initial_steps: 0,
        steps_per_iteration: 10,
        ..tiny()
    };
    let with_ties = ImitateConfig {
        label_ties: true,
        ..rollouts_only.clone()
    };
    let (p1, r1) = run_in(with_ties.clone(), 1, "ties1");
    let (p2, r2) = run_in(with_ties, 2, "ties2");
    assert_eq!(r1, r2);
    let bits = |p: &[f32]| p.iter().map(|v| v.to_bits()).collect::<Vec<_>>();
    assert!(bits(&p1) == bits(&p2), "1 and 2 threads differ");
    let (p0, _) = run_in(rollouts_only, 2, "noties");
    assert_ne!(p0, p1, "set labels train a different network");
    let err = ImitateConfig::from_toml_str("label_ties = true\nloss = \"margin\"")
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("label_ties") && err.contains("cross_entropy"),
        "{err}"
    );
}

/// `fatal_weight`: a rollout label carries the actions that would fail at once there (at a
/// rollout's start, what `plan::fatal_actions` says there), and with `fatal_lookahead` the
/// dead ends of `plan::first_action_lengths` (which include those); training with the term on states
/// that have such actions is bit-identical on 1 and 2 threads, adds to the loss and trains a
/// different network; the weight is range-checked and needs the cross-entropy.
#[test]
fn the_fatal_action_term_acts_on_the_states_with_a_fatal_action() {
    let stop = AtomicBool::new(false);
    let config = tiny();
    let mut me = Imitation::new(config.clone(), None).unwrap();
    me.collect_demonstrations(&|_| {}).unwrap();
    let env_cfg = config.task.env_config();
    let first = u64::from(config.demo_scenes) + 1;
    for k in first..first + 2 {
        let (labels, _) = me.rollout(k, 1, &stop, &|_| {}).unwrap();
        let env = start_env(&config, k);
        if let Some(l) = labels.first().filter(|l| &l.state == env.state()) {
            assert_eq!(l.fatal, rearrange::plan::fatal_actions(&env), "scene {k}");
        }
    }
    // With the lookahead, the dead ends of a rollout's start, which include the fatal actions.
    let lookahead = ImitateConfig {
        fatal_weight: 1.0,
        fatal_lookahead: true,
        ..tiny()
    };
    let plan_cfg = plan_config(&config);
    let me = Imitation::new(lookahead, None).unwrap();
    let mut starts = 0;
    for k in first..first + 3 {
        let (labels, _) = me.rollout(k, 1, &stop, &|_| {}).unwrap();
        let env = start_env(&config, k);
        if let Some(l) = labels.first().filter(|l| &l.state == env.state()) {
            let plan = plan_from(env.clone(), &plan_cfg);
            let lengths = rearrange::plan::first_action_lengths(&env, &plan, &plan_cfg);
            assert_eq!(
                l.fatal,
                rearrange::plan::dead_end_mask(&lengths),
                "scene {k}"
            );
            let fatal = rearrange::plan::fatal_actions(&env);
            assert_eq!(l.fatal & fatal, fatal, "scene {k}");
            assert_eq!(
                l.shortest,
                1 << l.action,
                "single labels without label_ties"
            );
            starts += 1;
        }
    }
    assert!(starts > 0);
    // A fresh network's own rollouts here end in states the planner cannot solve, so such
    // labels are made by hand: every state of a walk of the tool to the table's left edge
    // that the planner still solves, with its plan's first action and its fatal actions (the
    // last ones before the edge have some).
    let mut env = Env::new(env_cfg.clone());
    env.reset_to(&rearrange::sim::Scene::with_bodies(
        glam::Vec2::new(5.0, 1.0),
        glam::Vec2::new(25.0, 8.0),
        glam::Vec2::new(25.0, 20.0),
        &[],
    ))
    .unwrap();
    let mut walk = Vec::new();
    while !env.is_done() {
        let plan = plan_from(env.clone(), &plan_cfg);
        if let Some(&a) = plan.actions.first().filter(|_| plan.solved) {
            walk.push(imitate::Labelled {
                state: env.state().clone(),
                action: a.index() as u8,
                shortest: 1 << a.index(),
                fatal: rearrange::plan::fatal_actions(&env),
                on_policy: true,
            });
        }
        env.step(rearrange::sim::Action::LEFT);
    }
    assert!(
        walk.iter().any(|l| l.fatal != 0),
        "the walk ends at the edge"
    );
    assert!(
        walk.iter().all(|l| l.fatal >> l.action & 1 == 0),
        "labels are never fatal"
    );
    let trained = |weight: f32, threads: usize| {
        let config = ImitateConfig {
            demo_scenes: 0,
            initial_steps: 0,
            fatal_weight: weight,
            batch_size: 32,
            ..tiny()
        };
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        pool.install(|| {
            let mut me = Imitation::new(config, None).unwrap();
            me.aggregate(walk.clone());
            let (_, first_loss, _) = me.train(1, &stop, &|_| {});
            me.train(19, &stop, &|_| {});
            let bits: Vec<u32> = me.params().iter().map(|v| v.to_bits()).collect();
            (bits, first_loss)
        })
    };
    let (with1, loss1) = trained(5.0, 1);
    let (with2, loss2) = trained(5.0, 2);
    assert!(with1 == with2 && loss1 == loss2, "1 and 2 threads differ");
    let (without, loss0) = trained(0.0, 2);
    assert!(without != with1, "the term trains a different network");
    assert!(
        loss1 > loss0,
        "same first minibatch, the term added: {loss1} against {loss0}"
    );
    for (field, toml, needle) in [
        ("fatal_weight", "fatal_weight = -1.0", "0..=100"),
        (
            "fatal_weight",
            "fatal_weight = 1.0\nloss = \"margin\"",
            "cross_entropy",
        ),
        (
            "fatal_lookahead",
            "fatal_lookahead = true",
            "fatal_weight > 0",
        ),
    ] {
        let err = ImitateConfig::from_toml_str(toml).unwrap_err().to_string();
        assert!(err.contains(field) && err.contains(needle), "{err}");
    }
}

#[test]
fn margin_loss_trains_too_and_differs_from_cross_entropy() {
    let mut margin = tiny();
    margin.iterations = 0;
    margin.loss = ImitationLoss::Margin;
    let mut ce = tiny();
    ce.iterations = 0;
    let (pm, rm) = run_in(margin, 2, "margin");
    let (pc, _) = run_in(ce, 2, "ce");
    assert_ne!(pm, pc);
    let col = rm[0].split(',').position(|c| c == "loss").unwrap();
    let loss: f64 = rm[1].split(',').nth(col).unwrap().parse().unwrap();
    assert!(loss.is_finite() && loss >= 0.0, "margin loss {loss}");
}

#[test]
fn a_raised_stop_flag_keeps_the_files_of_the_last_finished_iteration() {
    let dir = temp_dir("stop");
    let stop = AtomicBool::new(true);
    let done = imitate::run(tiny(), None, &dir, &stop, &|_| {}).unwrap();
    assert!(done.stopped && done.rows.is_empty());
    assert!(dir.join(imitate::CONFIG_FILE).exists());
    assert!(!dir.join(imitate::MODEL_FILE).exists());
    // A run directory is never overwritten.
    let err = imitate::run(tiny(), None, &dir, &AtomicBool::new(false), &|_| {})
        .expect_err("non-empty directory");
    assert!(err.to_string().contains("not empty"), "{err}");
    std::fs::remove_dir_all(&dir).unwrap();
}

/// `--init MODEL --initial-steps 0` (how the shipped model was continued): iteration 0 is the
/// given network unchanged, bit for bit, and the iterations then train it.
#[test]
fn a_run_can_start_from_a_given_network() {
    let arch = rearrange::nn::Arch::default();
    let first = rearrange::nn::QNet::new(&arch, 11)
        .unwrap()
        .params()
        .to_vec();
    let dir = temp_dir("init");
    let config = ImitateConfig {
        seed: 6,
        initial_steps: 0,
        iterations: 1,
        ..tiny()
    };
    let done = imitate::run(
        config,
        Some((arch, first.clone())),
        &dir,
        &AtomicBool::new(false),
        &|_| {},
    )
    .unwrap();
    assert_eq!(done.rows.len(), 2);
    assert_eq!(done.rows[0].steps, 0);
    let load = |name: &str| rearrange::nn::load(&dir.join(name)).unwrap().1;
    let bits = |p: &[f32]| p.iter().map(|v| v.to_bits()).collect::<Vec<_>>();
    assert!(bits(&load("policy-it0.safetensors")) == bits(&first));
    assert!(bits(&load("policy-it1.safetensors")) != bits(&first));
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn config_ranges_are_checked_and_named() {
    let cases: [(&str, &str); 11] = [
        ("label_every = 0", "label_every"),
        ("batch_size = 0", "batch_size"),
        ("learning_rate = 0.0", "learning_rate"),
        ("planner_budget = 0", "planner_budget"),
        ("demo_test_share = 1.5", "demo_test_share"),
        ("demo_test_share = -0.1", "demo_test_share"),
        ("planner_clearance = -0.5", "planner_clearance"),
        ("planner_clearance = 11.0", "planner_clearance"),
        (
            "planner_clearance_penalty = 101.0",
            "planner_clearance_penalty",
        ),
        ("demo_scenes = 0\ninitial_steps = 5", "initial_steps"),
        ("margin = -1.0", "margin"),
    ];
    for (toml, field) in cases {
        let err = ImitateConfig::from_toml_str(toml).unwrap_err().to_string();
        assert!(err.contains(field), "{toml}: {err}");
    }
    let err = ImitateConfig::from_toml_str("no_such_key = 1")
        .unwrap_err()
        .to_string();
    assert!(err.contains("no_such_key"), "{err}");
    let err = ImitateConfig::from_toml_str("rollout_scenes = \"uniform\"")
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("rollout_scenes") && err.contains("train") && err.contains("test"),
        "{err}"
    );
    let text = ImitateConfig::default().to_toml_string();
    assert_eq!(
        ImitateConfig::from_toml_str(&text).unwrap(),
        ImitateConfig::default()
    );
    insta::assert_snapshot!("imitate_default_config", text);
}

fn cli(args: &[&str]) -> std::process::Output {
    std::process::Command::new(env!("CARGO_BIN_EXE_rearrange"))
        .args(args)
        .stdin(std::process::Stdio::null())
        .output()
        .unwrap()
}

/// `imitate --print-config` shows the flags applied; a bad config names its file and field; an
/// existing run directory is refused and left as it was. No panics, non-zero exits.
#[test]
fn the_command_line_reports_bad_input_clearly() {
    let o = cli(&[
        "imitate",
        "--print-config",
        "--seed",
        "9",
        "--no-aggregate",
        "--loss",
        "margin",
        "--rollout-scenes",
        "train",
        "--demo-test-share",
        "0.25",
        "--planner-clearance",
        "1.5",
        "--planner-clearance-penalty",
        "3",
    ]);
    assert!(o.status.success());
    let text = String::from_utf8_lossy(&o.stdout);
    let config = ImitateConfig::from_toml_str(&text).unwrap();
    assert_eq!(config.seed, 9);
    assert!(!config.aggregate);
    assert_eq!(config.loss, ImitationLoss::Margin);
    assert_eq!(config.rollout_scenes, Distribution::Train);
    assert_eq!(config.demo_test_share, 0.25);
    assert_eq!(
        (config.planner_clearance, config.planner_clearance_penalty),
        (1.5, 3.0)
    );
    let o = cli(&["imitate", "--print-config", "--planner-clearance", "20"]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success());
    assert!(
        err.contains("planner_clearance") && err.contains("0..=10"),
        "{err}"
    );
    assert!(!err.contains("panicked"), "{err}");

    let dir = temp_dir("cli");
    std::fs::create_dir_all(&dir).unwrap();
    let bad = dir.join("bad.toml");
    std::fs::write(&bad, "rollouts = 5\nlabel_every = 0\n").unwrap();
    let o = cli(&["imitate", "--config", bad.to_str().unwrap()]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success());
    assert!(
        err.contains("bad.toml") && err.contains("label_every") && err.contains("1..=1000"),
        "{err}"
    );
    assert!(!err.contains("panicked"), "{err}");

    // `dir` holds bad.toml: not empty, so it is not a place for a new run.
    let o = cli(&[
        "imitate",
        "--out",
        dir.to_str().unwrap(),
        "--demo-scenes",
        "1",
    ]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success());
    assert!(err.contains("not empty"), "{err}");
    assert_eq!(
        std::fs::read_dir(&dir).unwrap().count(),
        1,
        "nothing written"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

/// Every committed DAgger run config (`experiments/imitate/*/config.toml`, the README's reproduction
/// commands) still loads: a renamed or removed key would break those commands.
#[test]
fn every_committed_run_config_loads() {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("experiments/imitate");
    let mut loaded = 0;
    for entry in std::fs::read_dir(&root).expect("experiments/imitate exists") {
        let path = entry.expect("a directory entry").path().join("config.toml");
        if path.exists() {
            if let Err(e) = ImitateConfig::load(&path) {
                panic!("{}: {e}", path.display());
            }
            loaded += 1;
        }
    }
    assert!(
        loaded >= 9,
        "only {loaded} run configs under {}",
        root.display()
    );
}

/// A run writes its data set as `data.jsonl` after every iteration; [`imitate::load_data`]
/// reads back exactly the states, labels and masks that were gathered; a continuation with
/// that data (`run_from`, `--init-data`) holds it first, then its own, and is bit-identical on
/// 1 and 2 threads.
#[test]
fn the_data_set_is_saved_and_a_continuation_keeps_it() {
    // In memory against the file format.
    let mut me = Imitation::new(tiny(), None).unwrap();
    me.collect_demonstrations(&|_| {}).unwrap();
    let (labels, _) = me.rollout(4, 2, &AtomicBool::new(false), &|_| {}).unwrap();
    me.aggregate(labels);
    assert!(me.data().iter().any(|l| l.on_policy) && me.data().iter().any(|l| !l.on_policy));
    let dir = temp_dir("data");
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("d.jsonl");
    imitate::save_data(&path, me.data()).unwrap();
    assert_eq!(imitate::load_data(&path).unwrap(), me.data());
    std::fs::remove_dir_all(&dir).unwrap();

    // A run's file counts what its table counts.
    let first = temp_dir("data-first");
    let stop = AtomicBool::new(false);
    let done = imitate::run(tiny(), None, &first, &stop, &|_| {}).unwrap();
    let data = imitate::load_data(&first.join(imitate::DATA_FILE)).unwrap();
    let last = done.rows.last().unwrap();
    assert_eq!(data.len() as u64, last.data);
    assert_eq!(
        data.iter().filter(|l| l.on_policy).count() as u64,
        last.on_policy_data
    );

    // A continuation on another seed, on 1 and 2 threads.
    let next = ImitateConfig {
        seed: 6,
        initial_steps: 0,
        iterations: 1,
        ..tiny()
    };
    let continued = |threads: usize, name: &str| {
        let dir = temp_dir(name);
        let done = on_threads(threads, || {
            imitate::run_from(next.clone(), None, data.clone(), &dir, &stop, &|_| {})
        })
        .unwrap();
        let (_, params) = rearrange::nn::load(&dir.join(imitate::MODEL_FILE)).unwrap();
        let kept = imitate::load_data(&dir.join(imitate::DATA_FILE)).unwrap();
        std::fs::remove_dir_all(&dir).unwrap();
        (done.rows, params, kept)
    };
    let (rows1, params1, kept1) = continued(1, "data-c1");
    let (rows2, params2, kept2) = continued(2, "data-c2");
    let bits = |p: &[f32]| p.iter().map(|v| v.to_bits()).collect::<Vec<_>>();
    assert!(bits(&params1) == bits(&params2), "1 and 2 threads differ");
    assert_eq!(kept1, kept2);
    assert_eq!(&kept1[..data.len()], &data[..], "the given data come first");
    // Iteration 0 holds the given data and the new demonstrations.
    let alone = temp_dir("data-alone");
    let fresh = imitate::run(next.clone(), None, &alone, &stop, &|_| {}).unwrap();
    std::fs::remove_dir_all(&alone).unwrap();
    assert_eq!(rows1[0].data, data.len() as u64 + fresh.rows[0].data);
    assert_eq!(rows1[0].on_policy_data, last.on_policy_data);
    assert!(
        rows1
            .iter()
            .zip(&rows2)
            .all(|(a, b)| a.data == b.data && a.loss.to_bits() == b.loss.to_bits())
    );
    std::fs::remove_dir_all(&first).unwrap();
}

/// Bad data-set files are refused with the file, the line and the field named; states of
/// another task's geometry are refused before a run starts; the command line exits non-zero
/// without a panic and writes no run directory.
#[test]
fn bad_data_sets_are_refused_clearly() {
    let dir = temp_dir("bad-data");
    std::fs::create_dir_all(&dir).unwrap();
    let mut me = Imitation::new(tiny(), None).unwrap();
    me.collect_demonstrations(&|_| {}).unwrap();
    let one = &me.data()[0];
    let with = |f: &dyn Fn(&mut imitate::Labelled)| {
        let mut l = one.clone();
        f(&mut l);
        serde_json::to_string(&l).unwrap()
    };
    let good = with(&|_| {});
    let cases: Vec<(String, &str)> = vec![
        (format!("{good}\n{{\"state\": 3}}\n"), "line 2"),
        (
            format!("{good}\n{}\n", with(&|l| l.action = 5)),
            "field action must be in 0..=4",
        ),
        (
            with(&|l| l.shortest = 1 << ((l.action + 1) % 5)),
            "field shortest",
        ),
        (with(&|l| l.shortest |= 32), "field shortest"),
        (with(&|l| l.fatal = 64), "field fatal"),
        (
            good.replace("\"on_policy\"", "\"extra\":1,\"on_policy\""),
            "extra",
        ),
    ];
    for (i, (text, want)) in cases.iter().enumerate() {
        let path = dir.join(format!("case{i}.jsonl"));
        std::fs::write(&path, text).unwrap();
        let err = imitate::load_data(&path).unwrap_err().to_string();
        assert!(
            err.contains(&format!("case{i}.jsonl")) && err.contains(want),
            "{err}"
        );
    }
    let err = imitate::load_data(&dir.join("missing.jsonl"))
        .unwrap_err()
        .to_string();
    assert!(err.contains("missing.jsonl"), "{err}");

    // Another geometry: refused by run_from before it writes anything.
    let mut other = one.clone();
    other.state.geometry.cube_size = 5.0;
    let data = vec![one.clone(), other];
    let err = imitate::check_data_fits(&tiny(), &data)
        .unwrap_err()
        .to_string();
    assert!(err.contains("line 2") && err.contains("geometry"), "{err}");
    let out = dir.join("run");
    let err = imitate::run_from(
        tiny(),
        None,
        data.clone(),
        &out,
        &AtomicBool::new(false),
        &|_| {},
    )
    .unwrap_err();
    assert!(err.to_string().contains("line 2"), "{err}");
    assert!(!out.exists());

    // The command line, for a bad line and for another geometry.
    let geometry = dir.join("geometry.jsonl");
    imitate::save_data(&geometry, &data).unwrap();
    for (file, want) in [
        ("case1.jsonl", "field action"),
        ("geometry.jsonl", "geometry"),
    ] {
        let out = dir.join("cli-run");
        let o = cli(&[
            "imitate",
            "--init-data",
            dir.join(file).to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ]);
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(!o.status.success());
        assert!(err.contains(file) && err.contains(want), "{err}");
        assert!(!err.contains("panicked"), "{err}");
        assert!(!out.exists());
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

mod data_file {
    use super::state_common::{finite_f32, state_bits, states};
    use proptest::prelude::*;
    use proptest::test_runner::FileFailurePersistence;
    use rearrange::imitate::{Labelled, load_data, save_data};

    fn labelled() -> impl Strategy<Value = Labelled> {
        (
            states(finite_f32),
            (0u8..5, 0u8..32, 0u8..32, any::<bool>()),
        )
            .prop_map(|(state, (a, s, f, on))| Labelled {
                state,
                action: a,
                shortest: s | 1 << a,
                fatal: f,
                on_policy: on,
            })
    }

    /// A label's state as bits ([`state_bits`]) and its label fields.
    fn bits(l: &Labelled) -> (Vec<u32>, [u8; 4]) {
        let label = [l.action, l.shortest, l.fatal, u8::from(l.on_policy)];
        (state_bits(&l.state), label)
    }

    proptest! {
        #![proptest_config(ProptestConfig {
            cases: 64,
            failure_persistence: Some(Box::new(FileFailurePersistence::Direct(
                "tests/proptest-regressions/imitate_data.txt",
            ))),
            ..ProptestConfig::default()
        })]

        /// Every finite float of a state comes back bit for bit through `data.jsonl`.
        #[test]
        fn data_files_round_trip_bit_for_bit(data in prop::collection::vec(labelled(), 0..8)) {
            let path = std::env::temp_dir().join(format!(
                "rearrange-imitate-{}-roundtrip.jsonl",
                std::process::id()
            ));
            save_data(&path, &data).unwrap();
            let back = load_data(&path).unwrap();
            std::fs::remove_file(&path).unwrap();
            prop_assert_eq!(back.len(), data.len());
            for (a, b) in data.iter().zip(&back) {
                prop_assert_eq!(bits(a), bits(b));
            }
        }
    }
}
