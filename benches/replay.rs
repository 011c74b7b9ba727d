//! Replay buffer costs on the training path, with a full 200,000-experience buffer:
//! storing a 60-step episode, drawing a 32-experience minibatch and unpacking its 64 states
//! for re-rendering, and writing / reading the buffer's binary checkpoint form.
//!
//! `cargo bench --bench replay`

use criterion::{BenchmarkId, Criterion, Throughput, criterion_group, criterion_main};
use glam::Vec2;
use rearrange::dqn::replay::{Experience, ReplayBuffer, StoringRule};
use rearrange::dqn::seeds::{Stream, stream};
use rearrange::sim::{Action, Geometry, Pose, SimState};
use std::hint::black_box;
use std::time::Duration;

const CAPACITY: usize = 200_000;
const STORE_ALL: StoringRule = StoringRule {
    buffer_control: false,
    low_ratio: 0.3,
    high_ratio: 0.7,
    minority_keep: 0.25,
};

fn state(t: f32) -> SimState {
    SimState {
        geometry: Geometry::default(),
        tool: Vec2::new(25.0 + 0.01 * t, 1.0 + 0.001 * t),
        object: Pose {
            pos: Vec2::new(20.0, 10.0),
            yaw: 0.1 * t,
        },
        target: Vec2::new(30.0, 25.0),
        obstacles: vec![Pose::at(15.0, 18.0), Pose::at(33.0, 14.0)],
        distractor: None,
    }
}

fn episode(len: usize) -> Vec<Experience> {
    (0..len)
        .map(|t| {
            let t = t as f32;
            Experience::new(&state(t), Action::FORWARD, 0.1, &state(t + 1.0), false).unwrap()
        })
        .collect()
}

fn full_buffer() -> ReplayBuffer {
    let mut buffer = ReplayBuffer::new(CAPACITY).unwrap();
    let e = episode(1000);
    let mut rng = stream(1, Stream::ReplayStore);
    while buffer.len() < CAPACITY {
        buffer
            .store_episode(
                &e,
                Geometry::default(),
                buffer.len().is_multiple_of(2000),
                &STORE_ALL,
                &mut rng,
            )
            .unwrap();
    }
    buffer
}

fn bench(c: &mut Criterion) {
    let mut buffer = full_buffer();
    let mut group = c.benchmark_group("replay");
    group
        .warm_up_time(Duration::from_millis(500))
        .measurement_time(Duration::from_secs(2));

    let e = episode(60);
    let mut rng = stream(2, Stream::ReplayStore);
    group.throughput(Throughput::Elements(60));
    group.bench_function("store_episode_60", |b| {
        b.iter(|| {
            buffer
                .store_episode(
                    black_box(&e),
                    Geometry::default(),
                    false,
                    &STORE_ALL,
                    &mut rng,
                )
                .unwrap()
        })
    });

    let mut rng = stream(3, Stream::ReplaySample);
    let mut idx = Vec::new();
    group.throughput(Throughput::Elements(32));
    group.bench_function(BenchmarkId::new("minibatch_states", 32), |b| {
        b.iter(|| {
            buffer.sample_indices(32, &mut rng, &mut idx).unwrap();
            idx.iter().map(|&i| buffer.states(i)).collect::<Vec<_>>()
        })
    });
    group.finish();

    let mut group = c.benchmark_group("replay_checkpoint");
    group
        .sample_size(10)
        .warm_up_time(Duration::from_millis(500))
        .measurement_time(Duration::from_secs(3));
    let mut bytes = Vec::with_capacity(40_000_000);
    buffer.write_to(&mut bytes).unwrap();
    group.throughput(Throughput::Bytes(bytes.len() as u64));
    group.bench_function("write_200k", |b| {
        b.iter(|| {
            bytes.clear();
            buffer.write_to(&mut bytes).unwrap();
        })
    });
    group.bench_function("read_200k", |b| {
        b.iter(|| ReplayBuffer::read_from(&mut bytes.as_slice()).unwrap())
    });
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
