//! Contract: the engine's bits do not change unnoticed. A fixed sequence of learning steps of
//! the production network (fixed seeds, a fixed synthetic batch) ends in parameters, target
//! parameters and Adam moments whose SHA-256 is committed here.
//!
//! A kernel change that keeps the sum order of every output element keeps these hashes; one
//! that changes a last bit anywhere (forward, backward, weight gradients, Adam, soft update)
//! changes them. Such a change is allowed only with the shipped models' figures re-measured
//! (issue 44's rule): then update the constants with the values the failure prints. The shipped
//! model's Q-value probe (`shipped_model`) has a 1e-5 tolerance and sees only the forward pass;
//! this test sees every bit of every step.
//!
//! Hashed: the little-endian bytes of the `f32` values, in flat-buffer order, so the same hash
//! comes from `hashlib.sha256(np.asarray(v, '<f4').tobytes())`. The hashes were taken on an
//! AMD EPYC (Zen 3, AVX2 + FMA, no AVX-512) and hold on the AVX-512 path too (AMD EPYC family
//! 26, Zen 5, which detects it). Every product is our own kernel, which gives the same bits on
//! every path (`nn_isa`), so these hashes should hold on any CPU; a machine where they differ
//! while `nn_isa` passes has found an order that depends on the CPU.

use rand_core::{Rng, SeedableRng};
use rand_pcg::Pcg64;
use rearrange::dqn::{Batch, StepBuffers, StepConfig, StepExtras, train_step_with};
use rearrange::nn::{Adam, AdamConfig, Arch, QNet};
use sha2::{Digest, Sha256};

fn uniform(rng: &mut Pcg64, n: usize) -> Vec<f32> {
    (0..n)
        .map(|_| (rng.next_u32() >> 8) as f32 / (1u32 << 24) as f32)
        .collect()
}

fn sha256(v: &[f32]) -> String {
    let mut h = Sha256::new();
    for x in v {
        h.update(x.to_le_bytes());
    }
    h.finalize().iter().map(|b| format!("{b:02x}")).collect()
}

/// What the committed sequence produces: the hashes of the primary parameters, the target
/// parameters, the Adam moments (first then second) and the per-step losses and mean max-Q.
struct Hashes {
    primary: String,
    target: String,
    moments: String,
    stats: String,
}

/// 5 Adam steps (lr 1e-3) of the default network from seed 11, on one fixed batch of 10
/// transitions (uneven image groups), then 2 Double-DQN steps with the Huber loss on the same
/// batch, on the pool the test runs in.
fn run() -> Hashes {
    let arch = Arch::default();
    let mut primary = QNet::new(&arch, 11).unwrap();
    let mut target = QNet::with_params(&arch, primary.params().to_vec()).unwrap();
    let mut adam = Adam::new(
        AdamConfig {
            lr: 1e-3,
            ..AdamConfig::default()
        },
        primary.params().len(),
    );
    let mut rng = Pcg64::seed_from_u64(12);
    let (n, len) = (10, primary.input_len());
    let obs = uniform(&mut rng, n * len);
    let next_obs = uniform(&mut rng, n * len);
    let actions: Vec<usize> = (0..n).map(|_| (rng.next_u32() % 5) as usize).collect();
    let rewards: Vec<f32> = (0..n)
        .map(|i| if i % 3 == 0 { 1.0 } else { -0.01 })
        .collect();
    let dones: Vec<bool> = (0..n).map(|i| i % 4 == 0).collect();
    let batch = Batch {
        obs: &obs,
        actions: &actions,
        rewards: &rewards,
        next_obs: &next_obs,
        dones: &dones,
        expert: &[],
    };
    let mut bufs = StepBuffers::default();
    let mut stats = Vec::new();
    let plain = StepConfig::default();
    let double = StepConfig {
        double_dqn: true,
        loss: rearrange::dqn::TdLoss::Huber,
        ..StepConfig::default()
    };
    for cfg in [plain; 5].iter().chain(&[double; 2]) {
        let s = train_step_with(
            &mut primary,
            &mut target,
            &mut adam,
            &batch,
            &StepExtras::default(),
            cfg,
            &mut bufs,
        );
        stats.push(s.loss);
        stats.push(s.mean_max_q);
    }
    assert!(stats.iter().all(|v| v.is_finite()));
    Hashes {
        primary: sha256(primary.params()),
        target: sha256(target.params()),
        moments: sha256(&[adam.first_moments(), adam.second_moments()].concat()),
        stats: sha256(&stats),
    }
}

const PRIMARY: &str = "839a9b0b6a2be9c8fdceb1a8b3605c71c1770d3cf75bb89f07322f06ef35b6c8";
const TARGET: &str = "59f465c929eb59c012563a7eb02e3652316c8357ee6fcb7eb99faa14377794b7";
const MOMENTS: &str = "076d18504a47d6e8bd48df221486d4e3e90b94ebdd63ccc00a6971afa8cebf64";
const STATS: &str = "0251f1637543e8824ead7eedc0fed8bf854ab6ce0be0b76b50021052a910bda2";

#[test]
fn seven_learning_steps_give_the_committed_bits() {
    let h = run();
    let all = format!(
        "const PRIMARY: &str = \"{}\";\nconst TARGET: &str = \"{}\";\nconst MOMENTS: &str = \
         \"{}\";\nconst STATS: &str = \"{}\";",
        h.primary, h.target, h.moments, h.stats
    );
    for (name, got, want) in [
        ("primary parameters", &h.primary, PRIMARY),
        ("target parameters", &h.target, TARGET),
        ("Adam moments", &h.moments, MOMENTS),
        ("losses and mean max-Q", &h.stats, STATS),
    ] {
        assert_eq!(
            got, want,
            "the bits of the {name} changed. If that is intended (and the shipped models' \
             figures are re-measured), the new constants are:\n{all}"
        );
    }
}
