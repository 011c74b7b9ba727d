//! Contract of the standard deep-Q options of the trainer (ours, beyond the paper, issue 43;
//! each a `TrainConfig` field, off by default): n-step returns against hand-computed values;
//! a timeout bootstraps when it is a truncation (`learning.timeout_bootstrap`) while a
//! termination never does; Double DQN values the primary network's choice with the target
//! network; the ε floor caps P_exploit; hard target updates copy θᵖ into θᵗ every C steps and
//! leave θᵗ alone in between; `update.steps_per_action` runs ⌊A₁s⌋ − ⌊A₀s⌋ steps; and a short
//! run with every option on (near scenes too) is the same bits on 1 and 2 threads, and when
//! interrupted and resumed; so is one with a narrower network (`network`), whose policy file
//! records its architecture; advantage learning (`learning.advantage_learning`) lowers each
//! target by α times the target network's action gap, in the step as by hand.

use rearrange::dqn::replay::{Experience, n_step_returns};
use rearrange::dqn::train::Trainer;
use rearrange::dqn::{ConfigFile, TrainConfig};
use rearrange::dqn::{td_targets, td_targets_general};
use rearrange::sim::generate::{GenConfig, train_scene};
use rearrange::sim::{Action, Outcome};

use crate::bits;
use crate::run_common::{
    assert_same, interrupted_and_resumed, short_options_config, temp_dir, train_in_pool, trained,
};

fn experience(reward: f32, terminal: bool, tool_x: f32) -> Experience {
    let mut state = train_scene(1, &GenConfig::default()).initial_state();
    let mut next = state.clone();
    state.tool.x = tool_x;
    next.tool.x = tool_x + 1.0;
    Experience::new(&state, Action::ALL[2], reward, &next, terminal).unwrap()
}

#[test]
fn n_step_returns_match_hand_computed_values() {
    let original: Vec<Experience> = [1.0, 2.0, 3.0, 4.0]
        .iter()
        .enumerate()
        .map(|(i, &r)| experience(r, i == 3, 10.0 + i as f32))
        .collect();
    let mut e = original.clone();
    n_step_returns(&mut e, 3, 0.5);
    // t = 0: 1 + 0.5·2 + 0.25·3; t = 1: 2 + 0.5·3 + 0.25·4; t = 2: 3 + 0.5·4; t = 3: 4.
    let want = [
        (2.75, 3, 2, false),
        (4.5, 3, 3, true),
        (5.0, 2, 3, true),
        (4.0, 1, 3, true),
    ];
    for (t, (r, h, last, terminal)) in want.into_iter().enumerate() {
        assert_eq!(e[t].reward, r, "reward of {t}");
        assert_eq!(e[t].horizon, h, "horizon of {t}");
        assert_eq!(e[t].terminal, terminal, "terminal of {t}");
        assert_eq!(
            e[t].next_state, original[last].next_state,
            "next state of {t}"
        );
        assert_eq!(e[t].state, original[t].state, "state of {t}");
    }
    // n = 1 changes nothing.
    let mut one = original.clone();
    n_step_returns(&mut one, 1, 0.5);
    assert_eq!(one, original);
    // The target bootstraps with γ^h: y = 2.75 + 0.5³·max(q) for t = 0, and no bootstrap
    // after a terminal state.
    let q_next = [0.0, 4.0, 1.0, 2.0, 8.0, -1.0];
    let mut y = [0.0; 2];
    td_targets_general(
        &q_next,
        3,
        &[2.75, 5.0],
        &[false, true],
        &[0.125, 0.25],
        0.5,
        None,
        &mut y,
    );
    assert_eq!(y, [2.75 + 0.125 * 4.0, 5.0]);
}

#[test]
fn truncation_bootstraps_and_termination_does_not() {
    // The targets: a transition that is not done bootstraps, a done one does not.
    let q_next = [1.0, 3.0, 2.0, 1.0, 3.0, 2.0];
    let mut y = [0.0; 2];
    td_targets(&q_next, 3, &[0.5, 0.5], &[false, true], 0.9, &mut y);
    assert_eq!(y, [0.5 + 0.9 * 3.0, 0.5]);
    // Which episode ends are done, by the option.
    let mut c = small_config();
    let paper = Trainer::new(c.clone()).unwrap();
    c.learning.timeout_bootstrap = true;
    let truncating = Trainer::new(c.clone()).unwrap();
    assert!(paper.is_terminal(Some(Outcome::Timeout)));
    assert!(!truncating.is_terminal(Some(Outcome::Timeout)));
    for o in [
        Outcome::Success,
        Outcome::Collision,
        Outcome::ToolOutOfBounds,
        Outcome::ObjectOutOfBounds,
    ] {
        assert!(
            paper.is_terminal(Some(o)) && truncating.is_terminal(Some(o)),
            "{o:?}"
        );
    }
    assert!(!truncating.is_terminal(None));
    // In a run: with 3 steps an episode, timeouts happen; the stored last step of a timeout is
    // terminal only without the option, of any other end always.
    for bootstrap in [false, true] {
        c.learning.timeout_bootstrap = bootstrap;
        let mut t = Trainer::new(c.clone()).unwrap();
        let mut seen = [0; 2];
        for _ in 0..12 {
            let before = t.replay().len();
            let row = t.run_episode().unwrap();
            let last = t.replay().get(t.replay().len() - 1);
            assert_eq!(
                t.replay().len() - before,
                row.steps as usize,
                "everything stored"
            );
            if row.outcome == "timeout" {
                assert_eq!(
                    last.terminal, !bootstrap,
                    "timeout, bootstrap = {bootstrap}"
                );
                seen[0] += 1;
            } else {
                assert!(last.terminal, "{}", row.outcome);
                seen[1] += 1;
            }
        }
        assert!(seen[0] > 0, "no timeout in 12 episodes of 3 steps");
    }
}

#[test]
fn double_dqn_values_the_primary_choice_with_the_target_network() {
    // Target network's next-state values; the primary network prefers action 0 in row 0 and
    // action 2 in row 1.
    let q_target = [1.0, 5.0, 2.0, 7.0, 0.0, -3.0];
    let chosen = [0usize, 2];
    let mut y = [0.0; 2];
    td_targets_general(
        &q_target,
        3,
        &[0.0, 1.0],
        &[false, false],
        &[],
        0.5,
        Some(&chosen),
        &mut y,
    );
    assert_eq!(y, [0.5 * 1.0, 1.0 + 0.5 * -3.0]);
    // Without it: the target network's max.
    td_targets_general(
        &q_target,
        3,
        &[0.0, 1.0],
        &[false, false],
        &[],
        0.5,
        None,
        &mut y,
    );
    assert_eq!(y, [0.5 * 5.0, 1.0 + 0.5 * 7.0]);
}

/// A trainer small enough for a test that learns from its second episode on.
fn small_config() -> TrainConfig {
    let mut c = TrainConfig {
        seed: 11,
        episodes: 40,
        buffer_control: false,
        ..TrainConfig::default()
    };
    c.task.max_steps = 3;
    c.schedule.k1 = 1;
    c.schedule.k2 = 3;
    c.learning.batch_size = 2;
    c.update.min_buffer = 2;
    c.update.round_steps = 1;
    c.replay.capacity = 500;
    c.eval.every = 0;
    c
}

#[test]
fn the_epsilon_floor_caps_p_exploit() {
    let mut c = small_config();
    c.schedule.epsilon_floor = 0.3;
    let mut t = Trainer::new(c).unwrap();
    let ps: Vec<f64> = (0..5).map(|_| t.run_episode().unwrap().p_exploit).collect();
    // Eq. 8 with K1 = 1, K2 = 3: 0, 0.5, 1, 1, 1; capped at 0.7.
    assert_eq!(ps, [0.0, 0.5, 0.7, 0.7, 0.7]);
}

#[test]
fn hard_target_updates_copy_every_c_steps_and_only_then() {
    let mut c = small_config();
    c.learning.target_update_every = 3;
    let mut t = Trainer::new(c).unwrap();
    let initial = t.target_params().to_vec();
    let (mut synced, mut between) = (0, 0);
    for _ in 0..12 {
        let before = t.counters().learning_steps;
        let target_before = t.target_params().to_vec();
        t.run_episode().unwrap();
        let after = t.counters().learning_steps;
        let crossed = (before + 1..=after).any(|i| i % 3 == 0);
        if after > before && after.is_multiple_of(3) {
            assert_eq!(
                t.target_params(),
                t.primary_params(),
                "synced at step {after}"
            );
            synced += 1;
        }
        if !crossed {
            assert_eq!(
                t.target_params(),
                &target_before[..],
                "no sync in {before}..{after}"
            );
            if after > before {
                between += 1;
                assert_ne!(t.primary_params(), t.target_params());
            }
        }
    }
    assert!(
        synced > 0 && between > 0,
        "synced {synced}, between {between}"
    );
    assert_ne!(t.target_params(), &initial[..]);
}

#[test]
fn steps_per_action_runs_the_floor_difference() {
    let mut c = small_config();
    c.update.steps_per_action = 0.4;
    let mut t = Trainer::new(c).unwrap();
    for _ in 0..10 {
        let a0 = t.counters().actions;
        let row = t.run_episode().unwrap();
        // The buffer is checked after the episode is stored, as the paper's rule does.
        let ready = t.replay().len() >= 2;
        let a1 = t.counters().actions;
        let want = if ready {
            ((a1 as f64 * 0.4).floor() - (a0 as f64 * 0.4).floor()) as u32
        } else {
            0
        };
        assert_eq!(
            (row.learning_steps, row.rounds),
            (want, 0),
            "episode {}",
            row.episode
        );
    }
    assert!(t.counters().learning_steps > 0);
}

/// A run with every option of issue 43 on.
fn everything_on() -> TrainConfig {
    let mut c = short_options_config();
    c.schedule.epsilon_floor = 0.2;
    c.learning.exploit_avoid_repeats = true;
    c.learning.exploit_avoid_repeats_after = 2;
    c.learning.double_dqn = true;
    c.learning.target_update_every = 5;
    c.learning.lr_decay = 4;
    c.learning.lr_decay_after = 2;
    c.learning.final_learning_rate = 2e-5;
    c.learning.lr_fall = 2;
    c.learning.lr_fall_after = 4;
    c.learning.lr_fall_to = 1e-5;
    c.update.late_steps_per_action = 0.5;
    c.update.late_steps_after = 3;
    c.replay.failure_share = 0.25;
    c.replay.failure_share_after = 2;
    c
}

/// Ours, `replay.failure_share`: from its start on, minibatches draw their share from the stored
/// terminal failures (so what is learned changes); a start after the run's last episode changes
/// no bit; the fields are left out of written configs when off and range-checked.
#[test]
fn the_failure_share_changes_the_minibatches_only_after_its_start() {
    // Its 20-step episodes rarely collide: with timeouts terminal, they are failures too.
    let base = || {
        let mut c = short_options_config();
        c.learning.timeout_bootstrap = false;
        c
    };
    let off = trained(base());
    assert!(
        off.replay().terminal_failures() > 0,
        "the short run stores no terminal failure: the test would prove nothing"
    );
    let with = |after| {
        let mut c = base();
        c.replay.failure_share = 0.5;
        c.replay.failure_share_after = after;
        trained(c)
    };
    assert_eq!(bits(with(8).primary_params()), bits(off.primary_params()));
    assert_ne!(bits(with(0).primary_params()), bits(off.primary_params()));
    let c = short_options_config();
    assert_eq!(c.replay.failures_per_batch(1, 32), 0);
    let mut on = c.clone();
    on.replay.failure_share = 0.25;
    on.replay.failure_share_after = 3;
    assert_eq!(on.replay.failures_per_batch(3, 32), 0);
    assert_eq!(on.replay.failures_per_batch(4, 32), 8);
    assert_eq!(on.replay.failures_per_batch(4, 30), 8, "7.5 rounds to 8");
    let text = toml::to_string(&TrainConfig::default()).unwrap();
    assert!(!text.contains("failure_share"), "{text}");
    let text = toml::to_string(&on).unwrap();
    assert!(text.contains("failure_share = 0.25"), "{text}");
    assert_eq!(TrainConfig::from_toml_str(&text).unwrap().replay, on.replay);
    crate::run_common::assert_configs_rejected(&[
        (
            "[replay]\nfailure_share = 1.5",
            "replay.failure_share",
            "[0, 1]",
        ),
        (
            "[replay]\nfailure_share_after = 20000000",
            "replay.failure_share_after",
            "0..=10000000",
        ),
    ]);
}

#[test]
fn a_run_with_every_option_is_reproducible_and_resumes_exactly() {
    let a = train_in_pool(everything_on(), &temp_dir("opt", "a"), 2);
    let b = train_in_pool(everything_on(), &temp_dir("opt", "b"), 1);
    let learned: u32 = a.metrics[1..]
        .iter()
        .map(|l| l.split(',').nth(11).unwrap().parse::<u32>().unwrap())
        .sum();
    assert!(learned > 0, "{:?}", a.metrics);
    assert_same(&a, &b, "1 and 2 threads");
    let resumed = interrupted_and_resumed(everything_on(), &temp_dir("opt", "resumed"), 5);
    assert_same(&a, &resumed, "resumed");
}

#[test]
fn the_learning_rate_decay_is_linear_and_acts_only_after_its_start() {
    // Hand-computed rates: 1e-4 to episode 2, then a quarter of the way to 2e-5 per episode,
    // 2e-5 from episode 6 on.
    let mut l = short_options_config().learning;
    assert_eq!(
        l.learning_rate_at(1),
        1e-4,
        "no decay: the config's decimal value"
    );
    assert_eq!(l.learning_rate_at(10_000), 1e-4);
    l.lr_decay = 4;
    l.lr_decay_after = 2;
    l.final_learning_rate = 2e-5;
    for (k, want) in [
        (1, 1e-4),
        (2, 1e-4),
        (3, 8e-5),
        (4, 6e-5),
        (5, 4e-5),
        (6, 2e-5),
        (7, 2e-5),
        (1_000_000, 2e-5),
    ] {
        let got = l.learning_rate_at(k);
        assert!(
            (got - want).abs() < 1e-18,
            "episode {k}: {got} against {want}"
        );
    }
    // A second change (lr_fall): from the rate the first gives at episode 4 (6e-5) to 1e-5
    // over 2 episodes; the first change stops there. Then a rise followed by a fall, as the
    // recipes use them (1e-4 to 8e-4 after 1,500, down to 1e-4 over 3,001-4,000).
    l.lr_fall = 2;
    l.lr_fall_after = 4;
    l.lr_fall_to = 1e-5;
    let mut rise = l.clone();
    rise.lr_decay = 1;
    rise.lr_decay_after = 1500;
    rise.final_learning_rate = 8e-4;
    rise.lr_fall = 1000;
    rise.lr_fall_after = 3000;
    rise.lr_fall_to = 1e-4;
    for (l, k, want) in [
        (&l, 4, 6e-5),
        (&l, 5, 3.5e-5),
        (&l, 6, 1e-5),
        (&l, 9, 1e-5),
        (&rise, 1500, 1e-4),
        (&rise, 1501, 8e-4),
        (&rise, 3000, 8e-4),
        (&rise, 3001, 8e-4 - 7e-4 / 1000.0),
        (&rise, 3500, 4.5e-4),
        (&rise, 4000, 1e-4),
        (&rise, 6000, 1e-4),
    ] {
        let got = l.learning_rate_at(k);
        assert!(
            (got - want).abs() < 1e-18,
            "episode {k}: {got} against {want}"
        );
    }
    // A decay that starts after the run's last episode changes no bit; one that starts after
    // episode 4 of 8 changes what is learned.
    let off = trained(short_options_config());
    assert!(off.counters().learning_steps > 0);
    // The same for the second change alone (`fall`: the first change off).
    let with = |fall: bool, after| {
        let mut c = short_options_config();
        let l = &mut c.learning;
        if fall {
            (l.lr_fall, l.lr_fall_after, l.lr_fall_to) = (2, after, 1e-6);
        } else {
            (l.lr_decay, l.lr_decay_after, l.final_learning_rate) = (2, after, 1e-6);
        }
        trained(c)
    };
    let late = with(false, 8);
    assert_eq!(bits(late.primary_params()), bits(off.primary_params()));
    assert_eq!(bits(late.target_params()), bits(off.target_params()));
    let late_fall = with(true, 8);
    assert_eq!(bits(late_fall.primary_params()), bits(off.primary_params()));
    assert_ne!(
        bits(with(true, 4).primary_params()),
        bits(off.primary_params())
    );
    let early = with(false, 4);
    assert_ne!(bits(early.primary_params()), bits(off.primary_params()));
    // Left out of written configs when off; written and read back when on; range-checked.
    let text = toml::to_string(&TrainConfig::default()).unwrap();
    assert!(!text.contains("lr_decay") && !text.contains("final_learning_rate"));
    assert!(!text.contains("lr_fall"));
    let mut c = TrainConfig::default();
    c.learning.lr_decay = 2500;
    c.learning.lr_decay_after = 1500;
    c.learning.final_learning_rate = 1e-5;
    c.learning.lr_fall = 1000;
    c.learning.lr_fall_after = 3000;
    c.learning.lr_fall_to = 1e-6;
    let text = toml::to_string(&c).unwrap();
    assert!(text.contains("lr_decay = 2500"), "{text}");
    assert!(text.contains("lr_fall_after = 3000"), "{text}");
    assert_eq!(
        TrainConfig::from_toml_str(&text).unwrap().learning,
        c.learning
    );
    crate::run_common::assert_configs_rejected(&[
        (
            "[learning]\nfinal_learning_rate = 2.0",
            "learning.final_learning_rate",
            "[0, 1]",
        ),
        (
            "[learning]\nfinal_learning_rate = -1e-5",
            "learning.final_learning_rate",
            "[0, 1]",
        ),
        (
            "[learning]\nlr_decay = 20000000",
            "learning.lr_decay",
            "0..=10000000",
        ),
        (
            "[learning]\nlr_decay_after = 20000000",
            "learning.lr_decay_after",
            "0..=10000000",
        ),
        (
            "[learning]\nlr_fall = 20000000",
            "learning.lr_fall",
            "0..=10000000",
        ),
        (
            "[learning]\nlr_fall_after = 20000000",
            "learning.lr_fall_after",
            "0..=10000000",
        ),
        (
            "[learning]\nlr_fall_to = 1.5",
            "learning.lr_fall_to",
            "[0, 1]",
        ),
        (
            "[learning]\nexploit_avoid_repeats_after = 20000000",
            "learning.exploit_avoid_repeats_after",
            "0..=10000000",
        ),
    ]);
}

#[test]
fn late_steps_per_action_pace_only_the_episodes_after_their_start() {
    let mut u = short_options_config().update;
    assert_eq!(u.steps_per_action_at(1), 0.25);
    assert_eq!(
        u.steps_per_action_at(10_000),
        0.25,
        "off: the config's rate"
    );
    u.late_steps_per_action = 1.5;
    u.late_steps_after = 4;
    for (k, want) in [(1, 0.25), (4, 0.25), (5, 1.5), (1_000_000, 1.5)] {
        assert_eq!(u.steps_per_action_at(k), want, "episode {k}");
    }
    // Each episode's steps are ⌊A₁·s⌋ − ⌊A₀·s⌋ with its own rate s, once the buffer holds
    // `min_buffer` experiences (all are stored in this config: no buffer control).
    let with = |after| {
        let mut c = short_options_config();
        c.update.late_steps_per_action = 1.5;
        c.update.late_steps_after = after;
        c
    };
    let mut t = Trainer::new(with(4)).unwrap();
    let min_buffer = t.config().update.min_buffer;
    let (mut actions, mut stored) = (0u64, 0u32);
    while !t.finished() {
        let row = t.run_episode().unwrap();
        let s = if row.episode > 4 { 1.5 } else { 0.25 };
        stored += row.stored;
        let want = if stored < min_buffer {
            0
        } else {
            ((actions + u64::from(row.steps)) as f64 * s).floor() as u32
                - (actions as f64 * s).floor() as u32
        };
        assert_eq!(row.learning_steps, want, "episode {}", row.episode);
        actions += u64::from(row.steps);
    }
    assert!(t.counters().learning_steps > 0);
    // Starting after the run's last episode changes no bit; after episode 4 of 8, it does.
    let off = trained(short_options_config());
    let late = trained(with(8));
    assert_eq!(bits(late.primary_params()), bits(off.primary_params()));
    assert_eq!(bits(late.target_params()), bits(off.target_params()));
    assert_ne!(bits(t.primary_params()), bits(off.primary_params()));
    // Left out of written configs when off; written and read back when on; range-checked.
    let text = toml::to_string(&TrainConfig::default()).unwrap();
    assert!(!text.contains("late_steps"), "{text}");
    let mut c = TrainConfig::default();
    c.update.steps_per_action = 0.25;
    c.update.late_steps_per_action = 0.5;
    c.update.late_steps_after = 1500;
    let text = toml::to_string(&c).unwrap();
    assert!(text.contains("late_steps_after = 1500"), "{text}");
    assert_eq!(TrainConfig::from_toml_str(&text).unwrap().update, c.update);
    crate::run_common::assert_configs_rejected(&[
        (
            "[update]\nlate_steps_per_action = 65.0",
            "update.late_steps_per_action",
            "[0, 64]",
        ),
        (
            "[update]\nlate_steps_per_action = -0.5",
            "update.late_steps_per_action",
            "[0, 64]",
        ),
        (
            "[update]\nlate_steps_after = 20000000",
            "update.late_steps_after",
            "0..=10000000",
        ),
    ]);
}

/// Ours, `network.dueling`: a run with the dueling head is reproducible on 1 and 2 threads and
/// when resumed, with every other option on; its policy file records the head (one more output
/// unit, then the aggregation), which acts on 5 Q-values like the paper's; the field is left out
/// of written configs when off.
#[test]
fn a_dueling_network_trains_reproducibly_and_its_policy_records_it() {
    let dueling = || {
        let mut c = narrow_everything_on();
        c.network.dueling = true;
        c
    };
    let a = reproducible_on_1_and_2_threads_and_resumed(dueling, "dueling");
    let (arch, _) =
        rearrange::nn::load_bytes(std::path::Path::new("policy.safetensors"), &a.policy).unwrap();
    assert_eq!(arch, dueling().network.arch());
    assert_eq!(arch.layers.last(), Some(&rearrange::nn::Layer::Dueling));
    assert_eq!(arch.num_outputs().unwrap(), 5);
    let mut plain = dueling();
    plain.network.dueling = false;
    assert_ne!(arch, plain.network.arch());
    assert!(a.config.contains("dueling = true"), "{}", a.config);
    let text = toml::to_string(&plain).unwrap();
    assert!(!text.contains("dueling"), "{text}");
    assert_eq!(
        TrainConfig::from_toml_str(&a.config).unwrap().network,
        dueling().network
    );
}

/// Ours, `learning.advantage_learning`: each target falls by α times the target network's gap
/// between the best action of the experience's own state and the action taken; the greedy
/// action's target is unchanged (the term concerns the state, so it takes no terminal flag).
#[test]
fn advantage_learning_lowers_each_target_by_alpha_times_its_action_gap() {
    // Target network's values of x (2 experiences, 3 actions): best 4 in row 0, 2 in row 1.
    let q_here = [1.0, 4.0, 2.5, 2.0, -1.0, 0.5];
    let mut y = [10.0, -3.0];
    rearrange::dqn::advantage_learning_targets(&q_here, 3, &[0, 0], 0.5, &mut y);
    assert_eq!(y, [10.0 - 0.5 * 3.0, -3.0]);
    let mut y = [10.0, -3.0];
    rearrange::dqn::advantage_learning_targets(&q_here, 3, &[2, 1], 0.5, &mut y);
    assert_eq!(y, [10.0 - 0.5 * 1.5, -3.0 - 0.5 * 3.0]);
}

/// The learning step with advantage learning: its loss is the TD loss against the Bellman
/// targets of the target network's next-state values, lowered by α times the target network's
/// action gaps on the observations (computed here from the networks' forwards, before the
/// step); with α = 0 the step is the plain one, bit for bit.
#[test]
fn the_step_with_advantage_learning_uses_the_target_networks_gaps_on_the_observations() {
    use rearrange::dqn::{Batch, StepBuffers, StepConfig, StepExtras, TdLoss, td_loss};
    use rearrange::nn::{Adam, AdamConfig, QNet};
    let arch = narrow_everything_on().network.arch();
    let primary = QNet::new(&arch, 3).unwrap();
    let target = QNet::new(&arch, 4).unwrap();
    let len = primary.input_len();
    let n = 3;
    let obs: Vec<f32> = (0..n * len)
        .map(|i| ((i * 7919) % 1000) as f32 / 1000.0)
        .collect();
    let next_obs: Vec<f32> = (0..n * len)
        .map(|i| ((i * 104729) % 997) as f32 / 997.0)
        .collect();
    let (actions, rewards, dones) = ([1usize, 4, 0], [0.5f32, -1.0, 0.1], [false, true, false]);
    let batch = Batch {
        obs: &obs,
        actions: &actions,
        rewards: &rewards,
        next_obs: &next_obs,
        dones: &dones,
        expert: &[],
    };
    let na = 5;
    let (alpha, gamma) = (0.9f32, 0.99f32);
    let mut t = QNet::with_params(&arch, target.params().to_vec()).unwrap();
    let q_next = t.forward(&next_obs, n).to_vec();
    let q_here = t.forward(&obs, n).to_vec();
    let mut p = QNet::with_params(&arch, primary.params().to_vec()).unwrap();
    let q = p.forward(&obs, n).to_vec();
    let mut y = [0.0f32; 3];
    td_targets(&q_next, na, &rewards, &dones, gamma, &mut y);
    let plain_y = y;
    rearrange::dqn::advantage_learning_targets(&q_here, na, &actions, alpha, &mut y);
    assert!(y.iter().zip(&plain_y).any(|(a, b)| a < b), "no gap: {y:?}");
    let mut dq = vec![0.0; n * na];
    let want = td_loss(&q, na, &actions, &y, TdLoss::Huber, &mut dq);
    let plain = td_loss(&q, na, &actions, &plain_y, TdLoss::Huber, &mut dq);
    let step = |alpha: f32| {
        let mut p = QNet::with_params(&arch, primary.params().to_vec()).unwrap();
        let mut t = QNet::with_params(&arch, target.params().to_vec()).unwrap();
        let mut adam = Adam::new(AdamConfig::default(), p.params().len());
        let cfg = StepConfig {
            gamma,
            loss: TdLoss::Huber,
            advantage_learning: alpha,
            ..StepConfig::default()
        };
        let s = rearrange::dqn::train_step_with(
            &mut p,
            &mut t,
            &mut adam,
            &batch,
            &StepExtras::default(),
            &cfg,
            &mut StepBuffers::default(),
        );
        (s.loss, bits(p.params()))
    };
    let (with, with_params) = step(alpha);
    let (without, without_params) = step(0.0);
    assert_eq!(with.to_bits(), want.to_bits(), "{with} against {want}");
    assert_eq!(
        without.to_bits(),
        plain.to_bits(),
        "{without} against {plain}"
    );
    assert_ne!(with_params, without_params);
}

/// A run with advantage learning (and every other option) is reproducible on 1 and 2 threads
/// and when resumed, and differs from the run without it; the field is written when on, left
/// out when off, and refused outside [0, 1) with its name.
#[test]
fn advantage_learning_trains_reproducibly_and_is_a_config_field() {
    let with = || {
        let mut c = narrow_everything_on();
        c.learning.advantage_learning = 0.9;
        c
    };
    let a = reproducible_on_1_and_2_threads_and_resumed(with, "advantage");
    let b = train_in_pool(narrow_everything_on(), &temp_dir("opt", "advantage-off"), 2);
    assert_ne!(a.policy, b.policy);
    assert!(
        a.config.contains("advantage_learning = 0.9"),
        "{}",
        a.config
    );
    assert!(!b.config.contains("advantage_learning"), "{}", b.config);
    crate::run_common::assert_configs_rejected(&[(
        "[learning]\nadvantage_learning = 1.0",
        "learning.advantage_learning",
        "[0, 1)",
    )]);
}

/// [`everything_on`] on a narrow network (the paper's pattern, a few channels a layer).
fn narrow_everything_on() -> TrainConfig {
    let mut c = everything_on();
    c.network.channels = [4, 8, 8, 12, 12, 8];
    c.network.hidden = 16;
    c
}

/// Trains `config()` on 2 threads, on 1, and interrupted after 5 episodes and resumed; asserts
/// the three runs' files are equal and returns the first.
fn reproducible_on_1_and_2_threads_and_resumed(
    config: impl Fn() -> TrainConfig,
    name: &str,
) -> crate::run_common::RunFiles {
    let a = train_in_pool(config(), &temp_dir("opt", &format!("{name}-a")), 2);
    let b = train_in_pool(config(), &temp_dir("opt", &format!("{name}-b")), 1);
    assert_same(&a, &b, &format!("{name}, 1 and 2 threads"));
    let dir = temp_dir("opt", &format!("{name}-resumed"));
    assert_same(
        &a,
        &interrupted_and_resumed(config(), &dir, 5),
        &format!("{name}, resumed"),
    );
    a
}

#[test]
fn a_narrower_network_trains_reproducibly_and_its_policy_records_it() {
    let narrow = narrow_everything_on;
    let a = reproducible_on_1_and_2_threads_and_resumed(narrow, "narrow");
    // The policy file holds the configured architecture (what `eval` builds), not the paper's.
    let (arch, params) =
        rearrange::nn::load_bytes(std::path::Path::new("policy.safetensors"), &a.policy).unwrap();
    assert_eq!(arch, narrow().network.arch());
    assert_ne!(arch, rearrange::nn::Arch::default());
    assert_eq!(params.len(), arch.layout().unwrap().len);
    assert!(params.len() < 20_000, "{} parameters", params.len());
    assert!(a.config.contains("[network]"), "{}", a.config);
}

#[test]
fn the_running_mean_of_the_weights_is_the_soft_update_and_changes_nothing_else() {
    // `learning.average_tau`: never read by training, so the networks are the bits of the run
    // without it; with the target's τ it is the target's recurrence, bit for bit; with τ = 1
    // it is the primary.
    let off = trained(short_options_config());
    assert!(off.counters().learning_steps > 0);
    assert!(off.average_params().is_none());
    let mut c = short_options_config();
    c.learning.average_tau = c.learning.target_tau;
    let same = trained(c);
    assert_eq!(bits(same.primary_params()), bits(off.primary_params()));
    assert_eq!(bits(same.target_params()), bits(off.target_params()));
    assert_eq!(
        bits(same.average_params().unwrap()),
        bits(off.target_params())
    );
    let mut c = short_options_config();
    c.learning.average_tau = 1.0;
    let one = trained(c);
    assert_eq!(
        bits(one.average_params().unwrap()),
        bits(off.primary_params())
    );
    // Saved at each evaluation, in the state, and resumed exactly.
    let mut c = short_options_config();
    c.learning.average_tau = 0.01;
    let dir = temp_dir("opt", "average");
    let stop = std::sync::atomic::AtomicBool::new(false);
    rearrange::dqn::run::start(
        c.clone(),
        &crate::run_common::opts(&dir),
        &stop,
        &mut |_| {},
    )
    .unwrap();
    let (arch, avg) = rearrange::nn::load(&dir.join("average-ep000008.safetensors")).unwrap();
    assert_eq!(arch, c.network.arch());
    let mid = trained(c.clone());
    assert_eq!(bits(&avg), bits(mid.average_params().unwrap()));
    assert_ne!(bits(&avg), bits(mid.target_params()));
    assert_ne!(bits(&avg), bits(mid.primary_params()));
    std::fs::remove_dir_all(&dir).unwrap();
    let a = train_in_pool(c.clone(), &temp_dir("opt", "average-a"), 2);
    let b = train_in_pool(c.clone(), &temp_dir("opt", "average-b"), 1);
    assert_same(&a, &b, "average on, 1 and 2 threads");
    let resumed = interrupted_and_resumed(c, &temp_dir("opt", "average-resumed"), 5);
    assert_same(&a, &resumed, "average on, resumed");
    // Out of range, named.
    let e = TrainConfig::from_toml_str("[learning]\naverage_tau = 1.5")
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("learning.average_tau") && e.contains("[0, 1]"),
        "{e}"
    );
}

/// `learning.exploit_avoid_repeats` (ours): with every step greedy (P_exploit = 1 from the first
/// episode, every experience stored), no episode takes one action twice from one image before
/// it has taken all five from it. Steps of 0.01 cm (a fiftieth of a pixel) leave the image
/// unchanged for several steps, so a run with the option off does repeat (a greedy policy that
/// sees an image again takes the same action there) and the check is not vacuous; the check
/// runs on seeds where it does.
#[test]
fn avoiding_repeats_in_training_takes_no_action_twice_from_one_image() {
    use std::collections::HashMap;
    let repeats = |avoid: bool, seed: u64| -> usize {
        let mut c = short_options_config();
        c.seed = seed;
        c.episodes = 6;
        c.task.max_steps = 40;
        c.task.step_cm = 0.01;
        c.network.channels = [4, 8, 8, 12, 12, 8];
        c.network.hidden = 16;
        c.buffer_control = false;
        c.schedule.k1 = 0;
        c.schedule.k2 = 1;
        c.learning.exploit_avoid_repeats = avoid;
        let mut t = Trainer::new(c.clone()).unwrap();
        let geometry = rearrange::dqn::train::env_config(&c).scenes.geometry;
        let [_, h, w] = t.arch().input;
        let mut observer =
            rearrange::pixels::Observer::with_size(c.task.camera, &geometry, w, h).unwrap();
        let mut image = vec![0.0f32; 3 * h * w];
        let mut repeats = 0;
        while !t.finished() {
            let before = t.replay().len();
            let row = t.run_episode().unwrap();
            assert_eq!(row.exploit_actions, row.steps, "every step greedy");
            assert_eq!(t.replay().len(), before + row.steps as usize);
            let mut taken: HashMap<Vec<u32>, u8> = HashMap::new();
            for i in before..t.replay().len() {
                let e = t.replay().get(i);
                observer.chw(&e.state.to_state(geometry), &mut image);
                let bits = taken
                    .entry(image.iter().map(|v| v.to_bits()).collect())
                    .or_insert(0);
                if *bits == 0b11111 {
                    *bits = 0;
                }
                let a = 1 << e.action.index();
                if *bits & a != 0 {
                    repeats += 1;
                }
                *bits |= a;
            }
        }
        repeats
    };
    let mut checked = Vec::new();
    for seed in 1..=10 {
        let off = repeats(false, seed);
        if off > 0 {
            assert_eq!(
                repeats(true, seed),
                0,
                "seed {seed}, option on (off: {off} repeats)"
            );
            checked.push(seed);
            if checked.len() == 2 {
                break;
            }
        }
    }
    assert!(
        !checked.is_empty(),
        "no run with the option off repeated: no test"
    );
    println!("checked on seeds {checked:?}");
}

/// [`short_options_config`] with prioritized replay (ours, `replay.priority_exponent`) from
/// episode `after + 1`, β rising from 0.4 to 1 over 4 episodes.
fn prioritized(after: u32) -> TrainConfig {
    let mut c = short_options_config();
    c.replay.priority_exponent = 0.6;
    c.replay.priority_correction = 0.4;
    c.replay.priority_anneal = 4;
    c.replay.priority_epsilon = 0.01;
    c.replay.priority_after = after;
    c
}

/// Prioritized replay: a start after the run's last episode changes no bit, an earlier one
/// changes what is learned; β rises linearly to 1; a run with it is the same bits on 1 and 2
/// threads and when interrupted (with priorities in its state) and resumed; the fields are left
/// out of written configs when off, and range-checked.
#[test]
fn prioritized_replay_acts_after_its_start_and_resumes_exactly() {
    let off = trained(short_options_config());
    assert!(off.counters().learning_steps > 0);
    assert_eq!(
        bits(trained(prioritized(8)).primary_params()),
        bits(off.primary_params())
    );
    assert_ne!(
        bits(trained(prioritized(0)).primary_params()),
        bits(off.primary_params())
    );
    let c = prioritized(2);
    assert_eq!(c.replay.priority_at(2), None);
    assert_eq!(c.replay.priority_at(3), Some((0.6, 0.4 + 0.6 * 0.25)));
    assert_eq!(c.replay.priority_at(6), Some((0.6, 1.0)));
    assert_eq!(c.replay.priority_at(9), Some((0.6, 1.0)));
    let mut flat = c.clone();
    flat.replay.priority_anneal = 0;
    assert_eq!(flat.replay.priority_at(9), Some((0.6, 0.4)));

    let a = reproducible_on_1_and_2_threads_and_resumed(|| prioritized(2), "priority");
    // Minibatch steps in episodes 3-5, so the state saved at the interruption after episode 5
    // holds priorities (else the resume would not test them).
    let steps: u32 = a.metrics[3..=5]
        .iter()
        .map(|l| l.split(',').nth(11).unwrap().parse::<u32>().unwrap())
        .sum();
    assert!(steps > 0, "{:?}", a.metrics);
    assert!(a.config.contains("priority_exponent = 0.6"), "{}", a.config);
    let text = toml::to_string(&TrainConfig::default()).unwrap();
    assert!(!text.contains("priority"), "{text}");
    let text = toml::to_string(&c).unwrap();
    assert_eq!(TrainConfig::from_toml_str(&text).unwrap().replay, c.replay);
    crate::run_common::assert_configs_rejected(&[
        (
            "[replay]\npriority_exponent = 1.5\npriority_epsilon = 0.01",
            "replay.priority_exponent",
            "[0, 1]",
        ),
        (
            "[replay]\npriority_exponent = 0.6\npriority_epsilon = 0.01\nfailure_share = 0.25",
            "replay.priority_exponent",
            "0 while replay.failure_share is on",
        ),
        (
            "[replay]\npriority_exponent = 0.6",
            "replay.priority_epsilon",
            "(0, 1] with replay.priority_exponent on",
        ),
        (
            "[replay]\npriority_correction = 2",
            "replay.priority_correction",
            "[0, 1]",
        ),
        (
            "[replay]\npriority_after = 20000000",
            "replay.priority_after",
            "0..=10000000",
        ),
    ]);
}

/// `train --fork` into prioritized replay from episode 5: a run saved at episode 4 without it
/// and forked is, bit for bit, that config's run from nothing (its priorities start at the
/// same minibatch, every experience held at 1); a start that would change an episode already
/// played is refused.
#[test]
fn a_fork_into_prioritized_replay_is_that_config_run_from_nothing() {
    use crate::run_common::{opts, read_run, stopped_after};
    use rearrange::dqn::run;
    use std::sync::atomic::AtomicBool;

    let want = train_in_pool(prioritized(4), &temp_dir("opt", "prio-want"), 2);
    let src = temp_dir("opt", "prio-src");
    stopped_after(short_options_config(), &src, 4);
    let no_stop = AtomicBool::new(false);
    let refused = temp_dir("opt", "prio-refused");
    let e = run::fork(&src, prioritized(2), &opts(&refused), &no_stop, &mut |_| {})
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("episode 3, already played") && e.contains("priority_after to 4"),
        "{e}"
    );
    assert!(!refused.exists());
    let out = temp_dir("opt", "prio-out");
    run::fork(&src, prioritized(4), &opts(&out), &no_stop, &mut |_| {}).unwrap();
    assert_same(&want, &read_run(&out), "forked at 4");
    std::fs::remove_dir_all(&src).unwrap();
    std::fs::remove_dir_all(&out).unwrap();
}
