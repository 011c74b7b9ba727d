//! ReLU, `max(x, 0)`, elementwise (after a convolution or a linear layer it is fused into that
//! layer's output; this standalone form serves other positions in a layer list), and the
//! dueling aggregation of Q-values ([`Layer::Dueling`](super::Layer::Dueling)).

/// Forward: `out = max(x, 0)`.
pub fn relu_forward(x: &[f32], out: &mut [f32]) {
    for (o, &v) in out.iter_mut().zip(x) {
        *o = v.max(0.0);
    }
}

/// Backward from the output: `dx = dy · [y > 0]` (PyTorch's convention: gradient 0 at 0).
pub fn relu_backward(y: &[f32], dy: &[f32], dx: &mut [f32]) {
    for ((d, &g), &y) in dx.iter_mut().zip(dy).zip(y) {
        *d = if y > 0.0 { g } else { 0.0 };
    }
}

/// [`Layer::Dueling`](super::Layer::Dueling) on `rows` inputs of `n + 1` values (`x`,
/// row-major) into `rows × n` Q-values (`q`): `q_i = (v + a_i) − mean(a)`, the mean summed in
/// order and divided by `n`.
pub fn dueling_forward(x: &[f32], rows: usize, n: usize, q: &mut [f32]) {
    for (x, q) in x.chunks_exact(n + 1).zip(q.chunks_exact_mut(n)).take(rows) {
        let (v, a) = (x[0], &x[1..]);
        let mut sum = 0.0f32;
        for &ai in a {
            sum += ai;
        }
        let mean = sum / n as f32;
        for (qi, &ai) in q.iter_mut().zip(a) {
            *qi = (v + ai) - mean;
        }
    }
}

/// The adjoint of [`dueling_forward`]: from `dq` (`rows × n`) into `dx` (`rows × (n + 1)`,
/// overwritten): `∂/∂v = Σ_i dq_i`, `∂/∂a_j = dq_j − (Σ_i dq_i) / n`, the sums in order.
pub fn dueling_backward(dq: &[f32], rows: usize, n: usize, dx: &mut [f32]) {
    for (dq, dx) in dq
        .chunks_exact(n)
        .zip(dx.chunks_exact_mut(n + 1))
        .take(rows)
    {
        let mut sum = 0.0f32;
        for &d in dq {
            sum += d;
        }
        let mean = sum / n as f32;
        dx[0] = sum;
        for (dxj, &d) in dx[1..].iter_mut().zip(dq) {
            *dxj = d - mean;
        }
    }
}
