//! Contract of `rearrange::dqn::explore` and the training scene mixture (issue 43): pure
//! exploration counts are a pure function of the seed, whatever the number of threads, and
//! account for every episode; near scenes are solved by exploration far more often than
//! training scenes; a run's episode plays its training scene by default and its near scene
//! when `scenes.near_share` says so, the share falling as `near_hold` / `near_anneal` say, and
//! with `scenes.base = "test"` a test-generator scene (never one of the test set) otherwise,
//! or, for the share `scenes.train_share` of those, the training generator's again.

use rearrange::dqn::TrainConfig;
use rearrange::dqn::config::{ConfigFile, ScenesConfig};
use rearrange::dqn::explore::{ExploreOutcomes, explore};
use rearrange::dqn::sampler::ExplorationSampler;
use rearrange::dqn::seeds;
use rearrange::dqn::train::Trainer;
use rearrange::sim::generate::{Distribution, GenConfig, near_scene, test_scene, train_scene};

fn measure(d: Distribution, episodes: u32, threads: usize) -> ExploreOutcomes {
    let config = TrainConfig::default();
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap();
    pool.install(|| {
        explore(
            d,
            2,
            &GenConfig::default(),
            &config.task.env_config(),
            &ExplorationSampler::Uniform,
            episodes,
            7,
        )
        .unwrap()
    })
}

#[test]
fn exploration_counts_are_reproducible_and_complete() {
    let a = measure(Distribution::Near, 200, 1);
    let b = measure(Distribution::Near, 200, 2);
    assert_eq!(a, b, "1 and 2 threads");
    let ends =
        a.successes + a.collisions + a.tool_out_of_bounds + a.object_out_of_bounds + a.timeouts;
    assert_eq!((a.episodes, ends), (200, 200));
    assert!(a.success_actions <= a.actions);
    // Near scenes: exploration succeeds (4.7 % of 1,000 in docs/experiments/rl.md); the
    // training distribution: 0 of 1,000.
    let train = measure(Distribution::Train, 200, 2);
    assert!(
        a.successes >= 3 && a.successes > train.successes,
        "{a:?} {train:?}"
    );
}

fn trainer(scenes: ScenesConfig) -> Trainer {
    let mut c = TrainConfig {
        scenes,
        ..TrainConfig::default()
    };
    c.replay.capacity = 1000;
    c.validate().unwrap();
    Trainer::new(c).unwrap()
}

#[test]
fn the_near_share_picks_the_scene_of_each_episode() {
    let gen_cfg = GenConfig::default();
    let seed = 7;
    let paper = trainer(ScenesConfig::default());
    let all_near = trainer(ScenesConfig {
        near_share: 1.0,
        ..ScenesConfig::default()
    });
    for k in 1..=20u32 {
        let s = seeds::train_scene_seed(seed, u64::from(k));
        assert_eq!(
            paper.episode_scene(k),
            train_scene(s, &gen_cfg),
            "episode {k}"
        );
        assert_eq!(
            all_near.episode_scene(k),
            near_scene(s, &gen_cfg),
            "episode {k}"
        );
    }
    // Half, then annealed: full share for 100 episodes, falling to 0 over the next 100.
    let annealed = trainer(ScenesConfig {
        near_share: 0.5,
        near_hold: 100,
        near_anneal: 100,
        ..ScenesConfig::default()
    });
    let is_near = |k: u32| {
        annealed.episode_scene(k)
            == near_scene(seeds::train_scene_seed(seed, u64::from(k)), &gen_cfg)
    };
    let early = (1..=100).filter(|&k| is_near(k)).count();
    assert!((35..=65).contains(&early), "{early} of 100");
    assert!((200..=300).all(|k| !is_near(k)));
    let c = ScenesConfig {
        near_share: 0.5,
        near_hold: 100,
        near_anneal: 100,
        ..ScenesConfig::default()
    };
    assert_eq!(c.near_probability(100), 0.5);
    assert_eq!(c.near_probability(150), 0.25);
    assert_eq!(c.near_probability(200), 0.0);
}

#[test]
fn the_scenes_section_is_range_checked() {
    for (text, field) in [
        ("[scenes]\nnear_share = 1.5\n", "scenes.near_share"),
        (
            "[scenes]\nnear_distance = [5.0, 3.0]\n",
            "scenes.near_distance",
        ),
        (
            "[scenes]\nnear_distance = [0.0, 3.0]\n",
            "scenes.near_distance",
        ),
        ("[scenes]\nbase = \"near\"\n", "scenes.base"),
        ("[scenes]\ntrain_share = 0.5\n", "scenes.train_share"),
        (
            "[scenes]\nbase = \"test\"\ntrain_share = -0.1\n",
            "scenes.train_share",
        ),
    ] {
        let e = TrainConfig::from_toml_str(text).unwrap_err().to_string();
        assert!(e.contains(field), "{text}: {e}");
    }
}

#[test]
fn a_test_base_draws_the_other_episodes_from_the_test_generator() {
    let gen_cfg = GenConfig::default();
    let seed = 7;
    let base = |near_share| {
        trainer(ScenesConfig {
            near_share,
            base: Distribution::Test,
            ..ScenesConfig::default()
        })
    };
    let (test_only, half) = (base(0.0), base(0.5));
    let paper_half = trainer(ScenesConfig {
        near_share: 0.5,
        ..ScenesConfig::default()
    });
    let eval_set = rearrange::eval::eval_scenes(0, 300, 2, Distribution::Test, &gen_cfg);
    let mut near = 0;
    for k in 1..=60u32 {
        let s = seeds::train_scene_seed(seed, u64::from(k));
        let scene = test_only.episode_scene(k);
        assert_eq!(scene, test_scene(s, 2, &gen_cfg), "episode {k}");
        assert_ne!(scene, train_scene(s, &gen_cfg), "episode {k}");
        // Drawn from training seeds: never a scene of the test set.
        assert!(!eval_set.contains(&scene), "episode {k}");
        // With a near share, the near episodes are the same ones as with the paper's base,
        // and the others come from the test generator.
        let (h, p) = (half.episode_scene(k), paper_half.episode_scene(k));
        if p == near_scene(s, &gen_cfg) {
            near += 1;
            assert_eq!(h, p, "episode {k}");
        } else {
            assert_eq!(h, test_scene(s, 2, &gen_cfg), "episode {k}");
        }
    }
    assert!((15..=45).contains(&near), "{near} of 60");
    // The default is left out of the written config; `test` is written and read back.
    let default_text = toml::to_string(&TrainConfig::default()).unwrap();
    assert!(!default_text.contains("base"), "{default_text}");
    let mut c = TrainConfig::default();
    c.scenes.base = Distribution::Test;
    let text = toml::to_string(&c).unwrap();
    assert!(text.contains("base = \"test\""), "{text}");
    assert_eq!(TrainConfig::from_toml_str(&text).unwrap().scenes, c.scenes);
}

#[test]
fn a_train_share_moves_some_base_episodes_to_the_training_generator() {
    let gen_cfg = GenConfig::default();
    let seed = 7;
    let mixed = |train_share| {
        trainer(ScenesConfig {
            near_share: 0.5,
            base: Distribution::Test,
            train_share,
            ..ScenesConfig::default()
        })
    };
    let (none, third) = (mixed(0.0), mixed(1.0 / 3.0));
    let (mut near, mut train, mut test) = (0, 0, 0);
    for k in 1..=300u32 {
        let s = seeds::train_scene_seed(seed, u64::from(k));
        let (a, b) = (none.episode_scene(k), third.episode_scene(k));
        if a == near_scene(s, &gen_cfg) {
            // The near episodes are the same ones, whatever the train share.
            near += 1;
            assert_eq!(b, a, "episode {k}");
        } else if b == train_scene(s, &gen_cfg) {
            train += 1;
        } else {
            test += 1;
            assert_eq!(b, a, "episode {k}");
            assert_eq!(b, test_scene(s, 2, &gen_cfg), "episode {k}");
        }
    }
    assert!((120..=180).contains(&near), "{near} of 300 near");
    // A third of the other episodes, within a few standard deviations (sd ~ 5.8 of 150).
    assert!((30..=70).contains(&train), "{train} training, {test} test");
    // 0 is left out of the written config; a share is written and read back.
    let default_text = toml::to_string(&TrainConfig::default()).unwrap();
    assert!(!default_text.contains("train_share"), "{default_text}");
    let mut c = TrainConfig::default();
    c.scenes.base = Distribution::Test;
    c.scenes.train_share = 0.25;
    let text = toml::to_string(&c).unwrap();
    assert!(text.contains("train_share = 0.25"), "{text}");
    assert_eq!(TrainConfig::from_toml_str(&text).unwrap().scenes, c.scenes);
}

/// `train --fork` (`run::fork`): a run saved at episode 4 and forked with a `[scenes]` section
/// whose training-generator share, a learning-rate decay, repeat-avoiding greedy steps and late
/// minibatch steps an action act only after episode 4 is, bit for bit, that config's run from
/// nothing; a fork that would change a scene, a learning rate, the greedy rule or the steps an
/// action of an episode already played, or any field outside `[scenes]`, `episodes`, the decay,
/// the greedy rule and the late steps, is refused without writing anything, and the source run
/// is only read.
#[test]
fn a_fork_with_a_later_train_share_is_that_config_run_from_nothing() {
    use crate::run_common::{
        assert_same, opts, read_run, short_options_config, stopped_after, temp_dir, train_in_pool,
    };
    use rearrange::dqn::run;
    use std::sync::atomic::AtomicBool;

    let base = || {
        let mut c = short_options_config();
        c.scenes.base = Distribution::Test;
        // Seed 5's first 4 episodes are near scenes at its share of 0.5; a quarter leaves
        // some of them to the base generators.
        c.scenes.near_share = 0.25;
        c
    };
    let variant = |after| {
        let mut c = base();
        c.scenes.train_share = 0.5;
        c.scenes.train_after = after;
        // The learning-rate decay may change too, from the same episode on.
        c.learning.lr_decay = 4;
        c.learning.lr_decay_after = after;
        c.learning.final_learning_rate = 1e-5;
        c.learning.lr_fall = 2;
        c.learning.lr_fall_after = after + 2;
        c.learning.lr_fall_to = 1e-6;
        // And the minibatch steps an action.
        c.update.late_steps_per_action = 0.5;
        c.update.late_steps_after = after;
        // And the greedy rule.
        c.learning.exploit_avoid_repeats = true;
        c.learning.exploit_avoid_repeats_after = after;
        // And the minibatches' share of terminal failures.
        c.replay.failure_share = 0.25;
        c.replay.failure_share_after = after;
        c
    };
    // The variant plays other scenes than the base after episode 4 (else this proves nothing).
    let (b, v) = (
        Trainer::new(base()).unwrap(),
        Trainer::new(variant(4)).unwrap(),
    );
    assert!((1..=4).all(|k| b.episode_scene(k) == v.episode_scene(k)));
    assert!((5..=8).any(|k| b.episode_scene(k) != v.episode_scene(k)));
    let want = train_in_pool(variant(4), &temp_dir("fork", "want"), 2);

    let src = temp_dir("fork", "src");
    stopped_after(base(), &src, 4);
    let before = read_run(&src);
    let no_stop = AtomicBool::new(false);

    // Refused: a share of 1 from the first episode, which changes a scene already played; a
    // field outside [scenes]. Neither writes the new directory.
    let early = || {
        let mut c = variant(0);
        c.scenes.train_share = 1.0;
        c.learning.lr_decay = 0;
        c.learning.lr_fall = 0;
        c.update.late_steps_per_action = 0.0;
        c.learning.exploit_avoid_repeats = false;
        c.replay.failure_share = 0.0;
        c
    };
    let changed = (1..=4u32)
        .find(|&k| Trainer::new(early()).unwrap().episode_scene(k) != b.episode_scene(k))
        .expect("a non-near episode among the first 4");
    let refused = temp_dir("fork", "refused");
    let refuse = |c: TrainConfig| {
        run::fork(&src, c, &opts(&refused), &no_stop, &mut |_| {})
            .unwrap_err()
            .to_string()
    };
    let e = refuse(early());
    assert!(
        e.contains(&format!("episode {changed}, already played")),
        "{e}"
    );
    // Each later field started too early, and a field outside those a fork may change: the
    // error names the first episode played that would change, and what to set.
    type Change = fn(&mut TrainConfig);
    let cases: [(Change, &[&str]); 6] = [
        (
            |c| c.learning.lr_decay_after = 2,
            &["episode 3, already played", "rate"],
        ),
        (
            |c| c.learning.lr_fall_after = 2,
            &["episode 3, already played", "rate"],
        ),
        (
            |c| c.update.late_steps_after = 3,
            &["episode 4, already played", "late_steps_after to 4"],
        ),
        (
            |c| c.replay.failure_share_after = 2,
            &["episode 3, already played", "failure_share_after to 4"],
        ),
        (
            |c| c.learning.exploit_avoid_repeats_after = 1,
            &[
                "episode 2, already played",
                "exploit_avoid_repeats_after to 4",
            ],
        ),
        (|c| c.learning.gamma = 0.9, &["gamma"]),
    ];
    for (i, (change, want)) in cases.iter().enumerate() {
        let mut c = variant(4);
        change(&mut c);
        let e = refuse(c);
        assert!(want.iter().all(|w| e.contains(w)), "case {i}: {e}");
    }
    assert!(!refused.exists());

    let out = temp_dir("fork", "out");
    run::fork(&src, variant(4), &opts(&out), &no_stop, &mut |_| {}).unwrap();
    assert_same(&want, &read_run(&out), "forked at 4");
    assert!(out.join("policy-ep000004.safetensors").exists());
    assert_eq!(read_run(&src), before, "the source run changed");
    std::fs::remove_dir_all(&src).unwrap();
    std::fs::remove_dir_all(&out).unwrap();
}

/// A resumed run saves its training state at the same episodes as an uninterrupted one (the
/// multiples of `checkpoint_every`, 3 here), not every `checkpoint_every` episodes from the
/// resume, so a run interrupted between two multiples still has a state to fork from at the
/// next one.
#[test]
fn a_resumed_run_saves_its_state_at_the_multiples_of_checkpoint_every() {
    use crate::run_common::{opts, short_options_config, temp_dir};
    use rearrange::dqn::run::{self, Event};
    use std::sync::atomic::{AtomicBool, Ordering};

    let dir = temp_dir("ckpt", "aligned");
    let saved = |e: &Event<'_>, last: &mut u32, at: &mut Vec<u32>| match e {
        Event::Episode(row, _) => *last = row.episode,
        Event::Checkpoint(_) => at.push(*last),
        _ => {}
    };
    let (stop, mut last, mut at) = (AtomicBool::new(false), 0, Vec::new());
    run::start(short_options_config(), &opts(&dir), &stop, &mut |e| {
        saved(&e, &mut last, &mut at);
        if last == 4 {
            stop.store(true, Ordering::SeqCst);
        }
    })
    .unwrap_err();
    assert_eq!(at, [3, 4], "a multiple of 3, then the interrupt");
    let (stop, mut at) = (AtomicBool::new(false), Vec::new());
    run::resume(None, &opts(&dir), &stop, &mut |e| {
        saved(&e, &mut last, &mut at)
    })
    .unwrap();
    assert_eq!(at, [6, 8], "episode 6, a multiple of 3, then the end (8)");
    std::fs::remove_dir_all(&dir).unwrap();
}
