//! Contract: training is bit-for-bit reproducible: a fixed sequence of 20 learning steps of the
//! default network gives identical parameters (primary, target, Adam moments) and losses with 1
//! and 2 rayon threads and across two runs; forwards of many networks side by side on one pool
//! give the bits of each alone.

use crate::bits;
use rand_core::{Rng, SeedableRng};
use rand_pcg::Pcg64;
use rearrange::dqn::{Batch, StepBuffers, StepConfig, train_step};
use rearrange::nn::{Adam, AdamConfig, Arch, QNet};

fn uniform(rng: &mut Pcg64, n: usize) -> Vec<f32> {
    (0..n)
        .map(|_| (rng.next_u32() >> 8) as f32 / (1u32 << 24) as f32)
        .collect()
}

/// 20 steps on batches of 6 (uneven image groups) drawn from a fixed pool of observations;
/// returns every number the run produced.
fn run() -> (Vec<f32>, Vec<f32>, Vec<f32>, Vec<f32>) {
    let arch = Arch::default();
    let mut primary = QNet::new(&arch, 3).unwrap();
    let mut target = QNet::with_params(&arch, primary.params().to_vec()).unwrap();
    let mut adam = Adam::new(
        AdamConfig {
            lr: 1e-3,
            ..AdamConfig::default()
        },
        primary.params().len(),
    );
    let mut rng = Pcg64::seed_from_u64(4);
    let (n, len) = (6, primary.input_len());
    let pool = uniform(&mut rng, 8 * len);
    let mut bufs = StepBuffers::default();
    let cfg = StepConfig::default();
    let mut losses = Vec::new();
    let (mut obs, mut next_obs) = (vec![0.0; n * len], vec![0.0; n * len]);
    for _ in 0..20 {
        for i in 0..n {
            let a = (rng.next_u32() % 8) as usize;
            obs[i * len..(i + 1) * len].copy_from_slice(&pool[a * len..(a + 1) * len]);
            let b = (rng.next_u32() % 8) as usize;
            next_obs[i * len..(i + 1) * len].copy_from_slice(&pool[b * len..(b + 1) * len]);
        }
        let actions: Vec<usize> = (0..n).map(|_| (rng.next_u32() % 5) as usize).collect();
        let rewards: Vec<f32> = (0..n)
            .map(|_| if rng.next_u32() % 4 == 0 { 1.0 } else { -0.01 })
            .collect();
        let dones: Vec<bool> = rewards.iter().map(|&r| r > 0.0).collect();
        let batch = Batch {
            obs: &obs,
            actions: &actions,
            rewards: &rewards,
            next_obs: &next_obs,
            dones: &dones,
            expert: &[],
        };
        let s = train_step(
            &mut primary,
            &mut target,
            &mut adam,
            &batch,
            &cfg,
            &mut bufs,
        );
        losses.push(s.loss);
        losses.push(s.mean_max_q);
    }
    let moments = [adam.first_moments(), adam.second_moments()].concat();
    (
        primary.params().to_vec(),
        target.params().to_vec(),
        moments,
        losses,
    )
}

#[test]
fn twenty_steps_identical_on_one_and_two_threads() {
    let in_pool = |threads| {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        pool.install(run)
    };
    let one = in_pool(1);
    let two = in_pool(2);
    let two_again = in_pool(2);
    assert!(one.3.iter().all(|v| v.is_finite()), "losses finite");
    let init = QNet::new(&Arch::default(), 3).unwrap();
    assert_ne!(
        bits(&one.0),
        bits(init.params()),
        "training changed the parameters"
    );
    for (name, a, b, c) in [
        ("primary", &one.0, &two.0, &two_again.0),
        ("target", &one.1, &two.1, &two_again.1),
        ("adam moments", &one.2, &two.2, &two_again.2),
        ("losses", &one.3, &two.3, &two_again.3),
    ] {
        assert!(bits(a) == bits(b), "{name}: 1 thread vs 2 threads differ");
        assert!(bits(b) == bits(c), "{name}: two runs on 2 threads differ");
    }
}

/// Forwards of many networks at once on one pool give the bits each gives alone. The dense
/// layers' products split their rows over a `rayon::join`, and a pool thread that waits in one
/// may meanwhile run another caller's forward: their scratch must not be shared (a thread-local
/// borrowed across the join panicked here when tests ran networks side by side).
#[test]
fn concurrent_forwards_on_one_pool_match_each_alone() {
    let arch = Arch::default();
    let mut rng = Pcg64::seed_from_u64(5);
    let mut nets: Vec<QNet> = (0..8).map(|s| QNet::new(&arch, s).unwrap()).collect();
    let len = nets[0].input_len();
    let inputs: Vec<Vec<f32>> = (0..8).map(|_| uniform(&mut rng, len)).collect();
    let alone: Vec<Vec<f32>> = nets
        .iter_mut()
        .zip(&inputs)
        .map(|(net, x)| net.forward(x, 1).to_vec())
        .collect();
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(2)
        .build()
        .unwrap();
    // Four callers outside the pool, two networks each, 100 forwards a network.
    std::thread::scope(|s| {
        for (c, (nets, inputs)) in nets.chunks_mut(2).zip(inputs.chunks(2)).enumerate() {
            let (pool, alone) = (&pool, &alone);
            s.spawn(move || {
                for round in 0..100 {
                    for (j, (net, x)) in nets.iter_mut().zip(inputs).enumerate() {
                        let q = pool.install(|| net.forward(x, 1).to_vec());
                        let i = 2 * c + j;
                        assert!(bits(&q) == bits(&alone[i]), "round {round}, network {i}");
                    }
                }
            });
        }
    });
}
