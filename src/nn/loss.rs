//! The temporal-difference loss of the paper's Eq. 2 and its gradient.
//!
//! For a batch of `n` transitions `(x, a, r, x', done)`:
//! `y_i = r_i + γ (1 − done_i) max_a' Q_target(x'_i, a')` (a constant: no gradient), and
//! `L = (1/n) Σ_i ℓ(Q(x_i, a_i) − y_i)` with `ℓ(d) = d²` (the paper) or Huber
//! (`½d²` for `|d| < 1`, `|d| − ½` otherwise, PyTorch's `HuberLoss(delta=1)`). The gradient
//! flows only into the taken action's output: `dL/dQ(x_i, a) = 0` for `a ≠ a_i`.

use serde::{Deserialize, Serialize};

/// Which per-sample loss `ℓ` to use.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum TdLoss {
    /// `ℓ(d) = d²` (paper, Eq. 2).
    #[default]
    Squared,
    /// Huber with `δ = 1`.
    Huber,
}

/// TD targets `y_i = r_i + γ (1 − done_i) max_a q_next[i, a]`.
///
/// `q_next` is `[n, num_actions]` row-major; `y` gets `n` values.
pub fn td_targets(
    q_next: &[f32],
    num_actions: usize,
    rewards: &[f32],
    dones: &[bool],
    gamma: f32,
    y: &mut [f32],
) {
    let n = rewards.len();
    assert!(dones.len() == n && y.len() >= n && q_next.len() >= n * num_actions);
    for i in 0..n {
        let best = row_max(&q_next[i * num_actions..(i + 1) * num_actions]);
        let not_done = if dones[i] { 0.0 } else { 1.0 };
        y[i] = rewards[i] + gamma * not_done * best;
    }
}

/// Largest value of a row (first maximum; a row is never empty).
pub fn row_max(row: &[f32]) -> f32 {
    row.iter().copied().fold(f32::NEG_INFINITY, f32::max)
}

/// Index of the first largest value of a row (the greedy action).
pub fn argmax(row: &[f32]) -> usize {
    let mut best = 0;
    for (i, &v) in row.iter().enumerate() {
        if v > row[best] {
            best = i;
        }
    }
    best
}

/// The loss `L` and its gradient. `q` is `[n, num_actions]`; `dq` (same shape) is
/// overwritten: zero except `dq[i, actions[i]] = ℓ'(q[i, a_i] − y_i) / n`.
pub fn td_loss(
    q: &[f32],
    num_actions: usize,
    actions: &[usize],
    y: &[f32],
    kind: TdLoss,
    dq: &mut [f32],
) -> f32 {
    let n = actions.len();
    assert!(y.len() >= n && q.len() >= n * num_actions && dq.len() >= n * num_actions);
    dq[..n * num_actions].fill(0.0);
    let inv_n = 1.0 / n as f32;
    let mut total = 0.0f32;
    for i in 0..n {
        let a = actions[i];
        assert!(a < num_actions, "action {a} out of range 0..{num_actions}");
        let d = q[i * num_actions + a] - y[i];
        let (l, g) = match kind {
            TdLoss::Squared => (d * d, 2.0 * d),
            TdLoss::Huber if d.abs() < 1.0 => (0.5 * d * d, d),
            TdLoss::Huber => (d.abs() - 0.5, d.signum()),
        };
        total += l;
        dq[i * num_actions + a] = g * inv_n;
    }
    total * inv_n
}
