//! The temporal-difference loss of the paper's Eq. 2 and its gradient.
//!
//! For a batch of `n` transitions `(x, a, r, x', done)`:
//! `y_i = r_i + γ (1 − done_i) max_a' Q_target(x'_i, a')` (a constant: no gradient), and
//! `L = (1/n) Σ_i ℓ(Q(x_i, a_i) − y_i)` with `ℓ(d) = d²` (the paper) or Huber
//! (`½d²` for `|d| < 1`, `|d| − ½` otherwise, PyTorch's `HuberLoss(delta=1)`). The gradient
//! flows only into the taken action's output: `dL/dQ(x_i, a) = 0` for `a ≠ a_i`.

use serde::{Deserialize, Serialize};

use crate::nn::row_max;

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

/// TD targets with the extensions (ours): `y_i = r_i + d_i (1 − done_i) Q'_i`, where the
/// discount `d_i` is `discounts[i]` (γ^h of an n-step return; `gamma` for every i when
/// `discounts` is empty) and `Q'_i` is `q_next[i, chosen[i]]` when `chosen` is given (Double
/// DQN: the action the primary network picks, valued by the target network's `q_next`), else
/// `max_a q_next[i, a]`. With `discounts` empty and `chosen` `None` it is [`td_targets`].
#[allow(clippy::too_many_arguments)]
pub fn td_targets_general(
    q_next: &[f32],
    num_actions: usize,
    rewards: &[f32],
    dones: &[bool],
    discounts: &[f32],
    gamma: f32,
    chosen: Option<&[usize]>,
    y: &mut [f32],
) {
    let n = rewards.len();
    assert!(dones.len() == n && y.len() >= n && q_next.len() >= n * num_actions);
    assert!(discounts.is_empty() || discounts.len() == n);
    assert!(chosen.is_none_or(|c| c.len() == n));
    for i in 0..n {
        let row = &q_next[i * num_actions..(i + 1) * num_actions];
        let value = match chosen {
            Some(c) => row[c[i]],
            None => row_max(row),
        };
        let d = if discounts.is_empty() {
            gamma
        } else {
            discounts[i]
        };
        let not_done = if dones[i] { 0.0 } else { 1.0 };
        y[i] = rewards[i] + d * not_done * value;
    }
}

/// The advantage-learning operator's targets (ours; Bellemare et al., AAAI 2016, with the
/// target network as the current estimate): `y_i += α (q_here[i, a_i] − max_b q_here[i, b])`
/// in place, where `q_here` (`[n, num_actions]`) is the target network's values of the
/// experience's own state `x_i`. The term is at most 0, and 0 for the greedy action, so a
/// non-greedy action's target falls by α times its gap; terminal experiences get it too (it
/// concerns `x_i`, not the next state).
pub fn advantage_learning_targets(
    q_here: &[f32],
    num_actions: usize,
    actions: &[usize],
    alpha: f32,
    y: &mut [f32],
) {
    let n = actions.len();
    assert!(y.len() >= n && q_here.len() >= n * num_actions);
    for i in 0..n {
        let row = &q_here[i * num_actions..(i + 1) * num_actions];
        y[i] += alpha * (row[actions[i]] - row_max(row));
    }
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
    td_loss_weighted(q, num_actions, actions, y, kind, &[], dq, None)
}

/// [`td_loss`] with a weight per transition (ours, prioritized replay's importance-sampling
/// weights; empty: all 1, which is [`td_loss`] bit for bit): `L = (1/n) Σ_i w_i ℓ(d_i)` and
/// `dq[i, a_i] = w_i ℓ'(d_i) / n`, `d_i = q[i, a_i] − y_i`. With `errors`, it is overwritten
/// with the `d_i`.
#[allow(clippy::too_many_arguments)]
pub fn td_loss_weighted(
    q: &[f32],
    num_actions: usize,
    actions: &[usize],
    y: &[f32],
    kind: TdLoss,
    weights: &[f32],
    dq: &mut [f32],
    mut errors: Option<&mut Vec<f32>>,
) -> f32 {
    let n = actions.len();
    assert!(y.len() >= n && q.len() >= n * num_actions && dq.len() >= n * num_actions);
    assert!(
        weights.is_empty() || weights.len() == n,
        "one weight per transition"
    );
    dq[..n * num_actions].fill(0.0);
    if let Some(e) = errors.as_deref_mut() {
        e.clear();
    }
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
        // A weight of 1 multiplies exactly, so the unweighted loss keeps its bits.
        let w = weights.get(i).copied().unwrap_or(1.0);
        total += w * l;
        dq[i * num_actions + a] = w * g * inv_n;
        if let Some(e) = errors.as_deref_mut() {
            e.push(d);
        }
    }
    total * inv_n
}

/// The large-margin imitation loss of DQfD (Hester et al., AAAI 2018, Eq. 2), *added* to `dq`.
///
/// For every transition with `expert[i]` (its action `a_E = actions[i]` came from a
/// demonstrator), `J_i = max_a [Q(x_i, a) + l(a_E, a)] − Q(x_i, a_E)` with `l(a_E, a) = margin`
/// for `a ≠ a_E` and 0 for `a = a_E`; `J = weight · (1/n) Σ_i J_i` over all `n` transitions (the
/// non-expert ones contribute 0). `J_i ≥ 0`, and it is 0 exactly when the expert's action leads
/// every other by at least `margin`, so the greedy policy imitates the demonstrator on its
/// states. Its (sub)gradient is `+weight/n` at the maximising action `a*` (the first maximum)
/// and `−weight/n` at `a_E`, which cancel when `a* = a_E`. `q` and `dq` are `[n, num_actions]`.
pub fn margin_loss(
    q: &[f32],
    num_actions: usize,
    actions: &[usize],
    expert: &[bool],
    margin: f32,
    weight: f32,
    dq: &mut [f32],
) -> f32 {
    let n = actions.len();
    assert!(expert.len() == n && q.len() >= n * num_actions && dq.len() >= n * num_actions);
    let scale = weight / n as f32;
    let mut total = 0.0f32;
    for i in 0..n {
        if !expert[i] {
            continue;
        }
        let row = &q[i * num_actions..(i + 1) * num_actions];
        let a_e = actions[i];
        let mut best = 0;
        let mut best_v = f32::NEG_INFINITY;
        for (a, &v) in row.iter().enumerate() {
            let v = if a == a_e { v } else { v + margin };
            if v > best_v {
                best_v = v;
                best = a;
            }
        }
        total += best_v - row[a_e];
        dq[i * num_actions + best] += scale;
        dq[i * num_actions + a_e] -= scale;
    }
    total * scale
}
