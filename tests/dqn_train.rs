//! Contract of the training loop (paper Algorithm 1, `rearrange::dqn::{train, run}`):
//! a run is a pure function of its config and seed — the same metrics, the same policy and
//! the same training-state bytes twice, and with 1 or 2 threads; an interrupted run resumed from
//! its checkpoint ends with exactly the weights of an uninterrupted one; replayed observations,
//! re-rendered from stored states, are bit-identical to what the agent saw; and informed
//! exploration ends fewer episodes in collision than uniform exploration.

use std::sync::atomic::{AtomicBool, Ordering};

use rearrange::dqn::TrainConfig;
use rearrange::dqn::replay::{Experience, ReplayBuffer, StoringRule};
use rearrange::dqn::run::{self, Event, RunError};
use rearrange::dqn::sampler::ExplorationSampler;
use rearrange::dqn::seeds::{self, Stream};
use rearrange::render::{Camera, Renderer};
use rearrange::sim::generate::{GenConfig, train_scene};
use rearrange::sim::{Env, EnvConfig, Outcome};

use crate::run_common::{assert_same, opts, read_run, temp_dir, tiny_config, train_in_pool};

#[test]
fn training_is_reproducible_across_runs_and_thread_counts() {
    let a = train_in_pool(tiny_config(), &temp_dir("test", "rep-a"), 2);
    let b = train_in_pool(tiny_config(), &temp_dir("test", "rep-b"), 2);
    let c = train_in_pool(tiny_config(), &temp_dir("test", "rep-c"), 1);
    assert_eq!(a.metrics.len(), 9, "header + 8 episodes");
    assert_eq!(a.eval.len(), 3, "header + 2 evaluations");
    // The run really learned something: some rows have learning steps.
    let learned: u32 = a.metrics[1..]
        .iter()
        .map(|l| l.split(',').nth(11).unwrap().parse::<u32>().unwrap())
        .sum();
    assert!(learned > 0, "{:?}", a.metrics);
    assert_same(&a, &b, "two runs");
    assert_same(&a, &c, "1 and 2 threads");
    // And another seed gives another run.
    let mut other = tiny_config();
    other.seed = 8;
    let d = train_in_pool(other, &temp_dir("test", "rep-d"), 2);
    assert_ne!(a.policy, d.policy);
}

/// [`tiny_config`] with demonstrations of probability `p` over `episodes` episodes, all before
/// K1 (so P_exploit is 0 and the coin is `p` itself), with room for a whole plan.
fn demo_config(episodes: u32, p: f64) -> TrainConfig {
    let mut config = tiny_config();
    config.episodes = episodes;
    config.task.max_steps = 150;
    config.schedule.k1 = episodes;
    config.schedule.k2 = 2 * episodes;
    config.demonstrations.probability = p;
    config
}

/// Planner demonstrations (ours, off by default): a demonstration episode is the planner's
/// plan played out, so it succeeds and every one of its actions is flagged; the run stays a pure
/// function of its seed on 1 and 2 threads.
#[test]
fn demonstration_episodes_succeed_and_runs_stay_reproducible() {
    let config = demo_config(4, 0.6);
    let a = train_in_pool(config.clone(), &temp_dir("test", "demo-a"), 2);
    let b = train_in_pool(config, &temp_dir("test", "demo-b"), 1);
    assert_same(&a, &b, "1 and 2 threads with demonstrations");
    let header: Vec<&str> = a.metrics[0].split(',').collect();
    let col = |name: &str| header.iter().position(|h| *h == name).unwrap();
    let (demo, outcome) = (col("demo"), col("outcome"));
    let rows: Vec<Vec<&str>> = a.metrics[1..]
        .iter()
        .map(|l| l.split(',').collect())
        .collect();
    let demos: Vec<_> = rows.iter().filter(|r| r[demo] == "true").collect();
    assert!(
        !demos.is_empty() && demos.len() < rows.len(),
        "with p = 0.6 over 4 episodes both kinds occur: {:?}",
        a.metrics
    );
    for r in &demos {
        assert_eq!(r[outcome], "success", "a played-out plan succeeds: {r:?}");
    }
}

/// DAgger-style demonstrations (`agent_share`, ours): in a demonstration the network takes
/// some steps, unflagged, and the planner plans again from wherever they lead; every planner
/// step is flagged, and so is each label (the planner's step from a state where the agent left
/// the plan), stored beside the episode's own steps. A demonstration that succeeds is made of
/// exactly planner and agent steps. The run stays a pure function of its seed on 1 and 2
/// threads.
#[test]
fn agent_steps_in_demonstrations_are_unflagged_and_the_planner_recovers() {
    let mut config = demo_config(3, 1.0);
    config.demonstrations.agent_share = 0.25;
    config.demonstrations.planner_budget = 1000;
    let a = train_in_pool(config.clone(), &temp_dir("test", "dagger-a"), 2);
    let b = train_in_pool(config.clone(), &temp_dir("test", "dagger-b"), 1);
    assert_same(&a, &b, "1 and 2 threads with agent steps in demonstrations");

    let mut trainer = rearrange::dqn::Trainer::new(config).unwrap();
    let (mut recovered, mut guided) = (0, 0);
    while !trainer.finished() {
        let flagged = |t: &rearrange::dqn::Trainer| {
            let r = t.replay();
            (0..r.len()).filter(|&i| r.get(i).demo).count()
        };
        let before = flagged(&trainer);
        let row = trainer.run_episode().unwrap();
        // Without buffer control everything is stored: the steps and the labels.
        let labels = row.stored - row.steps;
        let flagged = (flagged(&trainer) - before) as u32;
        if row.demo {
            guided += 1;
            assert!(labels <= row.exploit_actions, "{row:?}");
            let planner_steps = flagged - labels;
            assert!(planner_steps + row.exploit_actions <= row.steps, "{row:?}");
            if row.outcome == "success" {
                assert_eq!(planner_steps + row.exploit_actions, row.steps, "{row:?}");
                if labels > 0 {
                    recovered += 1;
                }
            }
        } else {
            assert_eq!((flagged, labels), (0, 0), "{row:?}");
        }
    }
    assert!(
        guided > 0,
        "with probability 1 before K1 every solvable scene is guided"
    );
    assert!(
        recovered > 0,
        "some demonstration left the plan, was labelled and still reached the target"
    );
}

/// DQfD's pre-training phase (ours, off by default): the first `pretrain_episodes` episodes
/// are demonstrations even with `probability` 0, all stored whatever the storing rule; none of
/// them learns except the last, which runs exactly `pretrain_steps` steps; after it
/// Algorithm 1 learns by its update rule again.
/// The run stays a pure function of its seed on 1 and 2 threads.
#[test]
fn pretraining_episodes_are_demonstrations_and_learn_once() {
    let mut config = demo_config(3, 0.0);
    config.demonstrations.pretrain_episodes = 2;
    config.demonstrations.pretrain_steps = 5;
    let a = train_in_pool(config.clone(), &temp_dir("test", "pretrain-a"), 2);
    let b = train_in_pool(config.clone(), &temp_dir("test", "pretrain-b"), 1);
    assert_same(&a, &b, "1 and 2 threads with pre-training");

    let mut trainer = rearrange::dqn::Trainer::new(config).unwrap();
    let mut rows = Vec::new();
    while !trainer.finished() {
        rows.push(trainer.run_episode().unwrap());
    }
    for r in &rows[..2] {
        // (The planner solves both scenes of seed 7; an unsolved one would be played as an
        // ordinary episode.)
        assert!(r.demo, "a pre-training episode is a demonstration: {r:?}");
        assert_eq!(r.rounds, 0, "{r:?}");
    }
    assert_eq!([rows[0].learning_steps, rows[1].learning_steps], [0, 5]);
    let last = &rows[2];
    assert!(!last.demo, "probability 0 after pre-training: {last:?}");
    assert_eq!(
        last.learning_steps,
        last.rounds * 2,
        "the update rule again (2 steps a round)"
    );
    assert!(
        last.rounds >= 1,
        "without buffer control every episode learns"
    );
    assert_eq!(
        trainer.counters().learning_steps,
        5 + u64::from(last.learning_steps)
    );

    // With buffer control on, the storing rule would keep only a quarter of an all-success
    // buffer's successes; pre-training demonstrations are all kept.
    let mut config = demo_config(2, 0.0);
    config.buffer_control = true;
    config.demonstrations.pretrain_episodes = 2;
    config.demonstrations.pretrain_steps = 1;
    let mut trainer = rearrange::dqn::Trainer::new(config).unwrap();
    while !trainer.finished() {
        let row = trainer.run_episode().unwrap();
        assert!(row.demo && row.outcome == "success", "{row:?}");
        assert_eq!(row.stored, row.steps, "{row:?}");
    }
}

#[test]
fn interrupted_and_resumed_run_equals_an_uninterrupted_one() {
    let straight = train_in_pool(tiny_config(), &temp_dir("test", "res-a"), 2);

    // Stop after episode 4 (as Ctrl-C does: the flag is seen at the end of an episode), then
    // resume to the end.
    let dir = temp_dir("test", "res-b");
    let stop = AtomicBool::new(false);
    let err = run::start(tiny_config(), &opts(&dir), &stop, &mut |e| {
        if let Event::Episode(row, _) = e
            && row.episode == 4
        {
            stop.store(true, Ordering::SeqCst);
        }
    })
    .unwrap_err();
    assert!(
        matches!(err, RunError::Interrupted { episodes: 4, .. }),
        "{err}"
    );
    // Simulate a crash after the checkpoint: a torn extra line in the log must be cut off.
    let metrics = dir.join(run::METRICS_FILE);
    let mut text = std::fs::read_to_string(&metrics).unwrap();
    text.push_str("5,12,tim");
    std::fs::write(&metrics, text).unwrap();

    let stop = AtomicBool::new(false);
    run::resume(None, &opts(&dir), &stop, &mut |_| {}).unwrap();
    let resumed = read_run(&dir);
    std::fs::remove_dir_all(&dir).unwrap();
    assert_eq!(straight.metrics, resumed.metrics);
    assert_eq!(straight.eval, resumed.eval);
    assert!(straight.policy == resumed.policy, "final weights differ");
    assert!(
        straight.state == resumed.state,
        "final training states differ"
    );
}

#[test]
fn a_run_directory_is_never_overwritten_and_resume_checks_its_input() {
    let dir = temp_dir("test", "guard");
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(dir.join("notes.txt"), "keep me").unwrap();
    let stop = AtomicBool::new(false);
    let err = run::start(tiny_config(), &opts(&dir), &stop, &mut |_| {}).unwrap_err();
    assert!(err.to_string().contains("not empty"), "{err}");
    assert_eq!(
        std::fs::read_to_string(dir.join("notes.txt")).unwrap(),
        "keep me"
    );
    let err = run::resume(None, &opts(&dir), &stop, &mut |_| {}).unwrap_err();
    assert!(err.to_string().contains("not a run directory"), "{err}");

    // A corrupt training state is refused with the file named, and nothing is changed.
    let run_dir = temp_dir("test", "guard-run");
    let mut cfg = tiny_config();
    cfg.episodes = 3;
    run::start(cfg, &opts(&run_dir), &stop, &mut |_| {}).unwrap();
    // Asking for fewer episodes than the run has is refused, and its config is kept.
    let config_before = std::fs::read(run_dir.join(run::CONFIG_FILE)).unwrap();
    let err = run::resume(Some(2), &opts(&run_dir), &stop, &mut |_| {}).unwrap_err();
    assert!(err.to_string().contains("already has 3 episodes"), "{err}");
    assert_eq!(
        std::fs::read(run_dir.join(run::CONFIG_FILE)).unwrap(),
        config_before
    );
    let state = run_dir.join(run::STATE_FILE);
    let bytes = std::fs::read(&state).unwrap();
    std::fs::write(&state, &bytes[..bytes.len() / 2]).unwrap();
    let metrics_before = std::fs::read(run_dir.join(run::METRICS_FILE)).unwrap();
    let err = run::resume(Some(5), &opts(&run_dir), &stop, &mut |_| {}).unwrap_err();
    assert!(err.to_string().contains(run::STATE_FILE), "{err}");
    assert_eq!(
        std::fs::read(run_dir.join(run::METRICS_FILE)).unwrap(),
        metrics_before
    );
    std::fs::remove_dir_all(&dir).unwrap();
    std::fs::remove_dir_all(&run_dir).unwrap();
}

#[test]
fn replayed_observations_are_bit_identical_to_what_the_agent_saw() {
    let cfg = TrainConfig::default();
    let sampler = ExplorationSampler::from_config(&cfg);
    let mut rng = seeds::stream(3, Stream::Explore);
    let mut env = Env::new(EnvConfig::default());
    let mut renderer = Renderer::new(Camera::oblique_default(), 128, 128);
    let mut buffer = ReplayBuffer::new(10_000).unwrap();
    let mut seen: Vec<(Vec<f32>, Vec<f32>)> = Vec::new();
    let mut frame = vec![0.0f32; 3 * 128 * 128];
    for episode in 0..3u64 {
        env.reset_to(&train_scene(100 + episode, &GenConfig::default()))
            .unwrap();
        let mut experiences = Vec::new();
        loop {
            let state = env.state().clone();
            renderer.render_chw(&state, &mut frame);
            let before = frame.clone();
            let a = sampler.sample(&state, &mut rng);
            let step = env.step(a);
            renderer.render_chw(env.state(), &mut frame);
            seen.push((before, frame.clone()));
            experiences.push(
                Experience::new(
                    &state,
                    a,
                    step.reward.total,
                    env.state(),
                    step.outcome.is_some(),
                )
                .unwrap(),
            );
            if step.outcome.is_some() {
                break;
            }
        }
        let geometry = env.state().geometry;
        let rule = StoringRule::from_config(&TrainConfig {
            buffer_control: false,
            ..TrainConfig::default()
        });
        buffer
            .store_episode(&experiences, geometry, false, &rule, &mut rng)
            .unwrap();
    }
    assert_eq!(buffer.len(), seen.len());
    for (i, (x, x_next)) in seen.iter().enumerate() {
        let (s, s_next) = buffer.states(i);
        renderer.render_chw(&s, &mut frame);
        assert!(
            frame.iter().zip(x).all(|(a, b)| a.to_bits() == b.to_bits()),
            "x_{i}"
        );
        renderer.render_chw(&s_next, &mut frame);
        assert!(
            frame
                .iter()
                .zip(x_next)
                .all(|(a, b)| a.to_bits() == b.to_bits()),
            "x_{i}+1"
        );
    }
}

/// Pure exploration (no learning) on the training scenes of seed 7: the share of episodes that
/// end in a collision with each sampler.
fn collision_rate(informed: bool, episodes: u64) -> f64 {
    let cfg = TrainConfig {
        informed_exploration: informed,
        ..TrainConfig::default()
    };
    let sampler = ExplorationSampler::from_config(&cfg);
    let mut rng = seeds::stream(7, Stream::Explore);
    let mut env = Env::new(EnvConfig::default());
    let mut collisions = 0;
    for k in 1..=episodes {
        env.reset_to(&train_scene(
            seeds::train_scene_seed(7, k),
            &GenConfig::default(),
        ))
        .unwrap();
        let outcome = loop {
            let a = sampler.sample(env.state(), &mut rng);
            if let Some(o) = env.step(a).outcome {
                break o;
            }
        };
        collisions += u32::from(outcome == Outcome::Collision);
    }
    f64::from(collisions) / episodes as f64
}

#[test]
fn informed_exploration_collides_less_than_uniform() {
    let informed = collision_rate(true, 1000);
    let uniform = collision_rate(false, 1000);
    eprintln!(
        "collision rate over 1000 pure-exploration episodes: informed {informed:.3}, uniform {uniform:.3}"
    );
    assert!(
        informed < uniform,
        "informed {informed} vs uniform {uniform}"
    );
}
