//! Speed of `Env::step`, physics only (no rendering), in scenes with 2 obstacles.
//! Target (issue 2): at least 30,000 actions per second on one core.
//!
//! Three action streams, each replayed from a clone of a prepared environment; only the
//! `step` calls are timed (cloning is not):
//! - `episodes`: 8 training scenes, each driven by a simple go-behind-and-push controller until
//!   the episode ends — the realistic mix of free moves and pushes;
//! - `push`: the tool pushes the object straight ahead for 15 steps — contact in every step,
//!   the slowest case;
//! - `free`: the tool moves left and right touching nothing;
//! - `episodes_engine_only`: `episodes` with `PhysicsConfig::skip_idle` off, to show what the
//!   idle shortcut saves.
//!
//! Run: `cargo bench --bench env_step`; throughput is reported in actions/s ("elem/s").

use criterion::{
    BenchmarkGroup, Criterion, Throughput, criterion_group, criterion_main, measurement::WallTime,
};
use glam::Vec2;
use rearrange::sim::generate::{GenConfig, train_scene};
use rearrange::sim::{Action, Env, EnvConfig, Scene, SimState};
use std::hint::black_box;
use std::time::{Duration, Instant};

/// The action whose direction best follows `want`.
fn toward(want: Vec2) -> Action {
    *Action::ALL
        .iter()
        .max_by(|a, b| a.direction().dot(want).total_cmp(&b.direction().dot(want)))
        .unwrap()
}

/// Go behind the object (as seen from the target), then push it towards the target.
fn controller(s: &SimState) -> Action {
    let push = (s.target - s.object.pos).normalize_or_zero();
    let behind = s.object.pos - push * (0.5 * s.geometry.cube_size + s.geometry.tool_radius + 0.5);
    let to_behind = behind - s.tool;
    if to_behind.length() > 1.0 {
        toward(to_behind)
    } else {
        toward(push)
    }
}

/// A recorded episode: its start and the actions until it ended (at most 150).
struct Recorded {
    start: Env,
    actions: Vec<Action>,
}

fn record(scene: &Scene, policy: impl FnMut(&SimState, usize) -> Action, max: usize) -> Recorded {
    record_with(EnvConfig::default(), scene, policy, max)
}

fn record_with(
    cfg: EnvConfig,
    scene: &Scene,
    mut policy: impl FnMut(&SimState, usize) -> Action,
    max: usize,
) -> Recorded {
    let mut env = Env::new(cfg);
    env.reset_to(scene).unwrap();
    let start = env.clone();
    let mut actions = Vec::new();
    while actions.len() < max {
        let a = policy(env.state(), actions.len());
        actions.push(a);
        if env.step(a).outcome.is_some() {
            break;
        }
    }
    Recorded { start, actions }
}

/// Times `iters` steps, replaying the episodes in turn from clones of their starts.
fn replay(group: &mut BenchmarkGroup<'_, WallTime>, name: &str, episodes: &[Recorded]) {
    group.bench_function(name, |b| {
        b.iter_custom(|iters| {
            let mut total = Duration::ZERO;
            let mut done = 0u64;
            let mut k = 0;
            while done < iters {
                let ep = &episodes[k % episodes.len()];
                k += 1;
                let n = ep.actions.len().min((iters - done) as usize);
                let mut env = ep.start.clone();
                let t = Instant::now();
                for &a in &ep.actions[..n] {
                    black_box(env.step(a));
                }
                total += t.elapsed();
                done += n as u64;
            }
            total
        })
    });
}

fn env_step(c: &mut Criterion) {
    let cfg = GenConfig::default();
    let episodes: Vec<Recorded> = (0..8)
        .map(|seed| record(&train_scene(seed, &cfg), |s, _| controller(s), 150))
        .collect();
    let steps: usize = episodes.iter().map(|e| e.actions.len()).sum();
    eprintln!("episodes: {} episodes, {steps} actions", episodes.len());
    // The same episodes with the engine run for every action (no idle shortcut).
    let mut engine_only = EnvConfig::default();
    engine_only.physics.skip_idle = false;
    let episodes_engine: Vec<Recorded> = (0..8)
        .map(|seed| {
            record_with(
                engine_only.clone(),
                &train_scene(seed, &cfg),
                |s, _| controller(s),
                150,
            )
        })
        .collect();

    let obstacles = [Vec2::new(4.0, 26.0), Vec2::new(46.0, 26.0)];
    let behind = Scene::with_bodies(
        Vec2::new(25.0, 5.0),
        Vec2::new(25.0, 8.0),
        Vec2::new(25.0, 27.0),
        &obstacles,
    );
    let push = record(&behind, |_, _| Action::FORWARD, 15);
    assert_eq!(push.actions.len(), 15, "the push run must not end early");
    let apart = Scene::with_bodies(
        Vec2::new(25.0, 1.0),
        Vec2::new(25.0, 15.0),
        Vec2::new(25.0, 27.0),
        &obstacles,
    );
    let free = record(
        &apart,
        |_, t| {
            if t % 2 == 0 {
                Action::LEFT
            } else {
                Action::RIGHT
            }
        },
        100,
    );
    assert_eq!(free.actions.len(), 100);

    let mut group = c.benchmark_group("env_step");
    group.throughput(Throughput::Elements(1));
    replay(&mut group, "episodes", &episodes);
    replay(&mut group, "episodes_engine_only", &episodes_engine);
    replay(&mut group, "push", std::slice::from_ref(&push));
    replay(&mut group, "free", std::slice::from_ref(&free));
    group.finish();
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(20).warm_up_time(Duration::from_secs(1)).measurement_time(Duration::from_secs(3));
    targets = env_step
}
criterion_main!(benches);
