//! The imitation losses of DAgger / behaviour cloning on the network's outputs read as logits:
//! softmax cross-entropy against one label or a set of equally good labels, and the
//! fatal-action term.

use crate::nn::row_max;

/// Softmax cross-entropy against a *set* of equally good labels: the outputs of row `i` are
/// logits, `p_i = softmax(q[i, ·])`, `S_i` is the set of actions whose bits are set in
/// `masks[i]` (bit `a` for action `a`), and `L = (1/n) Σ_i −log Σ_{a ∈ S_i} p_i[a]`: the
/// probability of picking *any* of them is what is maximised, so the network is not asked to
/// break the expert's ties the way the expert happened to. `dq` (`[n, num_actions]`, like `q`)
/// is overwritten with `dL/dq[i, a] = (p_i[a] − [a ∈ S_i] · p_i[a] / P_i) / n`, where
/// `P_i = Σ_{a ∈ S_i} p_i[a]`. With one bit per mask this is [`cross_entropy_loss`] (up to
/// rounding). The row maximum is subtracted first and sums run in row order (deterministic).
///
/// # Panics
/// If a mask is empty or names an action `>= num_actions`.
pub fn set_cross_entropy_loss(q: &[f32], num_actions: usize, masks: &[u8], dq: &mut [f32]) -> f32 {
    let n = masks.len();
    assert!(q.len() >= n * num_actions && dq.len() >= n * num_actions);
    assert!(num_actions <= 8, "masks hold at most 8 actions");
    let inv_n = 1.0 / n as f32;
    let mut total = 0.0f32;
    for (i, &mask) in masks.iter().enumerate() {
        assert!(
            mask != 0 && u32::from(mask) >> num_actions == 0,
            "label set {mask:#b} is empty or out of range 0..{num_actions}"
        );
        let row = &q[i * num_actions..(i + 1) * num_actions];
        let m = row_max(row);
        let d = &mut dq[i * num_actions..(i + 1) * num_actions];
        let (mut z, mut z_set) = (0.0f32, 0.0f32);
        for (a, (g, &v)) in d.iter_mut().zip(row).enumerate() {
            *g = (v - m).exp();
            z += *g;
            if mask >> a & 1 == 1 {
                z_set += *g;
            }
        }
        total += z.ln() - z_set.ln();
        for (a, g) in d.iter_mut().enumerate() {
            let p = *g / z;
            let in_set = if mask >> a & 1 == 1 { *g / z_set } else { 0.0 };
            *g = (p - in_set) * inv_n;
        }
    }
    total * inv_n
}

/// `ln Σ exp(v)` over the entries of `row` whose bits are set in `mask`, shifted by their own
/// maximum (so it neither overflows nor underflows); `NEG_INFINITY` for an empty mask.
fn masked_log_sum_exp(row: &[f32], mask: u8) -> f32 {
    let in_mask = || (0..row.len()).filter(move |&a| mask >> a & 1 == 1);
    let m = in_mask().map(|a| row[a]).fold(f32::NEG_INFINITY, f32::max);
    if m == f32::NEG_INFINITY {
        return m;
    }
    m + in_mask().map(|a| (row[a] - m).exp()).sum::<f32>().ln()
}

/// The fatal-action term, *added* to `dq` (ours, beyond the paper): for every row `i` with a
/// non-empty set `F_i` of fatal actions (bits of `fatal[i]`, actions that would end the
/// episode in failure at once) and at least one action outside it,
/// `J_i = −log (1 − Σ_{a ∈ F_i} p_i[a]) = −log Σ_{a ∉ F_i} p_i[a]` with
/// `p_i = softmax(q[i, ·])`, and `J = weight · (1/n) Σ_i J_i` over all `n` rows (the others
/// contribute 0). It is the probability of a fatal choice that is penalised, on top of the
/// cross-entropy's push towards the label: near zero once the fatal logits are far below the
/// others, large when a fatal action leads. Gradient:
/// `dJ/dq[i, a] = weight · (p_i[a] − [a ∉ F_i] · p_i[a] / P_i) / n` with
/// `P_i = Σ_{a ∉ F_i} p_i[a]`. Both log-sum-exps are shifted by their own maximum, so no
/// row over- or underflows. `q` and `dq` are `[n, num_actions]`. Sums run in row order
/// (deterministic).
///
/// # Panics
/// If a mask names an action `>= num_actions`.
pub fn fatal_action_loss(
    q: &[f32],
    num_actions: usize,
    fatal: &[u8],
    weight: f32,
    dq: &mut [f32],
) -> f32 {
    let n = fatal.len();
    assert!(q.len() >= n * num_actions && dq.len() >= n * num_actions);
    assert!(num_actions <= 8, "masks hold at most 8 actions");
    let all = ((1u32 << num_actions) - 1) as u8;
    let scale = weight / n as f32;
    let mut total = 0.0f32;
    for (i, &f) in fatal.iter().enumerate() {
        assert!(
            u32::from(f) >> num_actions == 0,
            "fatal set {f:#b} is out of range 0..{num_actions}"
        );
        let safe = all & !f;
        if f == 0 || safe == 0 {
            continue;
        }
        let row = &q[i * num_actions..(i + 1) * num_actions];
        let (lse_all, lse_safe) = (masked_log_sum_exp(row, all), masked_log_sum_exp(row, safe));
        total += lse_all - lse_safe;
        for (a, (g, &v)) in dq[i * num_actions..(i + 1) * num_actions]
            .iter_mut()
            .zip(row)
            .enumerate()
        {
            let p = (v - lse_all).exp();
            let in_safe = if safe >> a & 1 == 1 {
                (v - lse_safe).exp()
            } else {
                0.0
            };
            *g += (p - in_safe) * scale;
        }
    }
    total * scale
}

/// Softmax cross-entropy of the network's outputs against expert labels (behaviour cloning):
/// the outputs of row `i` are read as logits, `p_i = softmax(q[i, ·])`, and
/// `L = (1/n) Σ_i −log p_i[labels[i]]`. `dq` (same shape as `q`, `[n, num_actions]`) is
/// overwritten with `dL/dq[i, a] = (p_i[a] − [a = labels[i]]) / n`. The softmax subtracts the
/// row maximum first, so large outputs do not overflow. Sums run in row order (deterministic).
pub fn cross_entropy_loss(q: &[f32], num_actions: usize, labels: &[usize], dq: &mut [f32]) -> f32 {
    let n = labels.len();
    assert!(q.len() >= n * num_actions && dq.len() >= n * num_actions);
    let inv_n = 1.0 / n as f32;
    let mut total = 0.0f32;
    for (i, &y) in labels.iter().enumerate() {
        assert!(y < num_actions, "label {y} out of range 0..{num_actions}");
        let row = &q[i * num_actions..(i + 1) * num_actions];
        let m = row_max(row);
        let d = &mut dq[i * num_actions..(i + 1) * num_actions];
        let mut z = 0.0f32;
        for (g, &v) in d.iter_mut().zip(row) {
            *g = (v - m).exp();
            z += *g;
        }
        total += z.ln() - (row[y] - m);
        for (a, g) in d.iter_mut().enumerate() {
            let target = if a == y { 1.0 } else { 0.0 };
            *g = (*g / z - target) * inv_n;
        }
    }
    total * inv_n
}
