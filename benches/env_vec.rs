//! Steps per second with rendering (the 128×128 RGB observation of every copy after every step)
//! of one `EpisodeEnv` and of `PixelVecEnv` with 8 and 32 copies, oblique camera, a fixed
//! pseudo-random action sequence with autoreset (issue 45/46's speed figures; the Python side's
//! are in docs/python.md).
//!
//! Run: `cargo bench --bench env_vec`; throughput is in environment steps per second
//! ("elem/s"), all copies counted.

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use rearrange::pixels::CameraView;
use rearrange::pixels::vec::{EpisodeEnv, OBS_BYTES, PixelVecEnv, SceneSource, VecStep};
use rearrange::sim::{Action, EnvConfig};
use std::hint::black_box;
use std::time::Duration;

/// A deterministic action stream (a 64-bit LCG's top bits, modulo 5).
fn actions(n: usize) -> Vec<Action> {
    let mut x: u64 = 0x2545_F491_4F6C_DD1D;
    (0..n)
        .map(|_| {
            x = x
                .wrapping_mul(6_364_136_223_846_793_005)
                .wrapping_add(1_442_695_040_888_963_407);
            Action::from_index(((x >> 33) % 5) as usize).unwrap()
        })
        .collect()
}

fn bench(c: &mut Criterion) {
    let mut g = c.benchmark_group("env_vec");
    g.measurement_time(Duration::from_secs(5));
    g.sample_size(10);
    let acts = actions(4096);

    g.throughput(Throughput::Elements(100));
    g.bench_function("single", |b| {
        let mut env = EpisodeEnv::new(
            EnvConfig::default(),
            CameraView::Oblique,
            SceneSource::default(),
            None,
        )
        .unwrap();
        env.reset_stream(Some(0)).unwrap();
        let mut obs = vec![0u8; OBS_BYTES];
        let mut k = 0;
        b.iter(|| {
            for _ in 0..100 {
                let r = env.step(acts[k % acts.len()]);
                k += 1;
                if r.outcome.is_some() {
                    env.reset_stream(None).unwrap();
                }
                env.observe(&mut obs);
            }
            black_box(&obs);
        });
    });

    for n in [8usize, 32] {
        g.throughput(Throughput::Elements(10 * n as u64));
        g.bench_function(format!("vec-{n}"), |b| {
            let mut envs = PixelVecEnv::new(
                n,
                EnvConfig::default(),
                CameraView::Oblique,
                SceneSource::default(),
                None,
                0,
            )
            .unwrap();
            let mut obs = vec![0u8; n * OBS_BYTES];
            let mut out = vec![VecStep::default(); n];
            envs.reset(Some(0), &mut obs).unwrap();
            let mut k = 0;
            b.iter(|| {
                for _ in 0..10 {
                    let a: Vec<Action> = (0..n).map(|i| acts[(k + 7 * i) % acts.len()]).collect();
                    k += 1;
                    envs.step(&a, &mut obs, &mut out).unwrap();
                }
                black_box(&obs);
            });
        });
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
