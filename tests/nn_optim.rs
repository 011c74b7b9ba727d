//! Contract: Adam follows PyTorch's update rule (checked against steps computed by hand), its
//! state (moments, step count) can be exported and restored without changing the trajectory;
//! the soft target update is `θ_t ← (1 − τ) θ_t + τ θ_p`; TD targets are `r + γ (1 − done) max Q'`.

use rearrange::dqn::td_targets;
use rearrange::nn::{Adam, AdamConfig, soft_update};

const CFG: AdamConfig = AdamConfig {
    lr: 0.01,
    beta1: 0.9,
    beta2: 0.999,
    eps: 1e-8,
};

/// Adam by the textbook formula in f64 (Kingma & Ba, PyTorch's form of ε).
fn adam_f64(params: &mut [f64], m: &mut [f64], v: &mut [f64], grad: &[f64], t: i32) {
    let (b1, b2, lr, eps) = (0.9f64, 0.999f64, 0.01f64, 1e-8f64);
    for i in 0..params.len() {
        m[i] = b1 * m[i] + (1.0 - b1) * grad[i];
        v[i] = b2 * v[i] + (1.0 - b2) * grad[i] * grad[i];
        let m_hat = m[i] / (1.0 - b1.powi(t));
        let v_hat_sqrt = v[i].sqrt() / (1.0 - b2.powi(t)).sqrt();
        params[i] -= lr * m_hat / (v_hat_sqrt + eps);
    }
}

#[test]
fn first_adam_step_moves_by_lr_times_sign() {
    // After bias correction, step 1 is lr · g / (|g| + ε): ±lr for any g ≠ 0, and 0 for g = 0.
    let mut p = vec![1.0f32, -1.0, 0.5, 0.0];
    let g = [0.5f32, -0.1, 0.0, 2.0];
    let mut adam = Adam::new(CFG, 4);
    adam.step(&mut p, &g);
    let want = [1.0 - 0.01, -1.0 + 0.01, 0.5, -0.01];
    for (a, b) in p.iter().zip(want) {
        assert!((a - b).abs() < 1e-7, "{p:?} vs {want:?}");
    }
    assert_eq!(adam.steps(), 1);
}

#[test]
fn adam_matches_hand_computed_steps() {
    let grads = [
        [0.5f32, -0.1, 0.0, 2.0],
        [0.3, 0.2, -1.0, 2.0],
        [-0.4, 0.05, 1e-3, -3.0],
    ];
    let mut p = vec![1.0f32, -1.0, 0.5, 0.0];
    let mut p64: Vec<f64> = p.iter().map(|&x| x as f64).collect();
    let (mut m, mut v) = (vec![0.0; 4], vec![0.0; 4]);
    let mut adam = Adam::new(CFG, 4);
    for (t, g) in grads.iter().enumerate() {
        adam.step(&mut p, g);
        let g64: Vec<f64> = g.iter().map(|&x| x as f64).collect();
        adam_f64(&mut p64, &mut m, &mut v, &g64, t as i32 + 1);
        for i in 0..4 {
            assert!(
                (p[i] as f64 - p64[i]).abs() < 2e-7,
                "step {}: {:?} vs {:?}",
                t + 1,
                p,
                p64
            );
            assert!((adam.first_moments()[i] as f64 - m[i]).abs() < 1e-7);
            assert!((adam.second_moments()[i] as f64 - v[i]).abs() < 1e-7);
        }
    }
}

#[test]
fn adam_state_round_trip_continues_identically() {
    let g1 = [0.5f32, -0.1, 0.7];
    let g2 = [0.2f32, 0.3, -0.9];
    let mut a = Adam::new(CFG, 3);
    let mut pa = vec![0.1f32, 0.2, 0.3];
    a.step(&mut pa, &g1);
    let mut b = Adam::from_state(
        CFG,
        a.first_moments().to_vec(),
        a.second_moments().to_vec(),
        a.steps(),
    );
    let mut pb = pa.clone();
    a.step(&mut pa, &g2);
    b.step(&mut pb, &g2);
    assert_eq!(pa, pb);
    assert_eq!(a, b);
}

#[test]
fn soft_update_formula() {
    let primary = [1.0f32, -2.0, 0.5, 3.0];
    let mut target = [0.0f32, 1.0, 0.5, -3.0];
    soft_update(&mut target, &primary, 0.001);
    let want = [0.001f32, 0.999 - 0.002, 0.5, -2.997 + 0.003];
    for (a, b) in target.iter().zip(want) {
        assert!((a - b).abs() < 1e-6, "{target:?} vs {want:?}");
    }
    let mut t = [0.25f32, 7.0];
    soft_update(&mut t, &[1.0, 2.0], 0.0);
    assert_eq!(t, [0.25, 7.0], "τ = 0 keeps the target");
    soft_update(&mut t, &[1.0, 2.0], 1.0);
    assert_eq!(t, [1.0, 2.0], "τ = 1 copies the primary");
}

#[test]
fn td_targets_formula() {
    let q_next = [
        0.1f32, 0.7, -0.2, /**/ -1.0, -0.5, -2.0, /**/ 3.0, 0.0, 1.0,
    ];
    let rewards = [1.0f32, -0.5, 2.0];
    let dones = [false, false, true];
    let mut y = [0.0f32; 3];
    td_targets(&q_next, 3, &rewards, &dones, 0.9, &mut y);
    let want = [1.0 + 0.9 * 0.7, -0.5 + 0.9 * -0.5, 2.0];
    for (a, b) in y.iter().zip(want) {
        assert!((a - b).abs() < 1e-6, "{y:?} vs {want:?}");
    }
}
