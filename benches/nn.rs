//! Benchmarks of the Q-network's two hot paths, comparable with
//! `shared/bench/torch_qnet_bench.py` (run it in the same sitting):
//! - `train_step_b32`: target forward on 32 next observations, primary forward + backward on
//!   32 observations, Adam, soft update ([`rearrange::nn::train_step`]);
//! - `forward_b1`: Q-values of one observation (greedy action choice).

use std::time::Duration;

use criterion::{Criterion, criterion_group, criterion_main};
use rand_core::{Rng, SeedableRng};
use rand_pcg::Pcg64;
use rearrange::nn::{Adam, AdamConfig, Arch, Batch, QNet, StepBuffers, StepConfig, train_step};

fn uniform(rng: &mut Pcg64, n: usize) -> Vec<f32> {
    (0..n)
        .map(|_| (rng.next_u32() >> 8) as f32 / (1u32 << 24) as f32)
        .collect()
}

fn benches(c: &mut Criterion) {
    let arch = Arch::default();
    let mut primary = QNet::new(&arch, 0).unwrap();
    let mut target = QNet::with_params(&arch, primary.params().to_vec()).unwrap();
    let mut adam = Adam::new(AdamConfig::default(), primary.params().len());
    let mut rng = Pcg64::seed_from_u64(1);
    let n = 32;
    let len = primary.input_len();
    let obs = uniform(&mut rng, n * len);
    let next_obs = uniform(&mut rng, n * len);
    let actions: Vec<usize> = (0..n).map(|_| (rng.next_u32() % 5) as usize).collect();
    let rewards = uniform(&mut rng, n);
    let dones = vec![false; n];
    let batch = Batch {
        obs: &obs,
        actions: &actions,
        rewards: &rewards,
        next_obs: &next_obs,
        dones: &dones,
    };
    let cfg = StepConfig::default();
    let mut bufs = StepBuffers::default();
    c.bench_function("train_step_b32", |b| {
        b.iter(|| {
            train_step(
                &mut primary,
                &mut target,
                &mut adam,
                &batch,
                &cfg,
                &mut bufs,
            )
        })
    });
    let one = uniform(&mut rng, len);
    c.bench_function("forward_b1", |b| b.iter(|| primary.forward(&one, 1)[0]));
}

criterion_group! {
    name = nn;
    config = Criterion::default()
        .sample_size(20)
        .warm_up_time(Duration::from_secs(1))
        .measurement_time(Duration::from_secs(4));
    targets = benches
}
criterion_main!(nn);
