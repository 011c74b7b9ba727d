//! Fully connected layer over a batch (PyTorch `nn.Linear`): `Y[N, O] = X[N, I] · Wᵀ + b`,
//! `W` row-major `[O, I]`. Every product is a [`Gemm`](super::gemm), so every element's sum
//! runs in an order the math fixes, on every instruction set:
//!
//! - `y[b, o] = b_o`, then `fma(W[o, l], x[b, l], ·)` for `l = 0, 1, …, I − 1`;
//! - `dW[o, l]` continues its chain with `fma(dy[b, o], x[b, l], ·)` for `b = 0, 1, …` (batch
//!   order), and `dx[b, l]` sums `fma(dy[b, o], W[o, l], ·)` over `o` from 0.

use super::conv::grow;
use super::gemm::{AView, Gemm};
use super::transpose::transpose_into;

/// Forward: `y = x · Wᵀ + b`, then `max(·, 0)` if `relu`. `x` `[n, fin]`, `y` `[n, fout]`.
///
/// Computed as `yᵀ = W · xᵀ` (bias and ReLU fused), with `xᵀ`'s rows padded to a multiple of
/// 8 columns (zeros) so that even one observation runs on whole vectors.
#[allow(clippy::too_many_arguments)]
pub fn linear_forward(
    x: &[f32],
    weight: &[f32],
    bias: &[f32],
    n: usize,
    fin: usize,
    fout: usize,
    y: &mut [f32],
    relu: bool,
) {
    let np = n.div_ceil(8) * 8;
    // The scratch is taken out of the thread-local for the call, not borrowed across it: the
    // product's join (`ftz::join`) may run another task on this thread while it waits, and that
    // task may be another layer's forward (it then finds empty buffers and grows its own).
    let (mut xt, mut yt) = SCRATCH.take();
    grow(&mut xt, fin * np);
    grow(&mut yt, fout * np);
    transpose_into(&x[..n * fin], n, fin, fin, &mut xt, np);
    Gemm {
        m: fout,
        n: np,
        k: fin,
        a: AView {
            data: weight,
            rs: fin,
            cs: 1,
        },
        b: &xt,
        ldb: np,
        ldc: np,
        init: &bias[..fout],
        relu,
        accumulate: false,
    }
    .run_halves(&mut yt[..fout * np]);
    for (b, row) in y[..n * fout].chunks_exact_mut(fout).enumerate() {
        for (o, v) in row.iter_mut().enumerate() {
            *v = yt[o * np + b];
        }
    }
    SCRATCH.set((xt, yt));
}

/// Backward. If `relu_out` is given, `dy` is first masked in place by `y > 0`. Accumulates
/// `dweight += dyᵀ · x`, `dbias += Σ_n dy` (in batch order) and, if `dx` is given, overwrites
/// it with `dy · W` (`[n, fin]`).
#[allow(clippy::too_many_arguments)]
pub fn linear_backward(
    x: &[f32],
    weight: &[f32],
    n: usize,
    fin: usize,
    fout: usize,
    relu_out: Option<&[f32]>,
    dy: &mut [f32],
    dweight: &mut [f32],
    dbias: &mut [f32],
    dx: Option<&mut [f32]>,
) {
    let dy = &mut dy[..n * fout];
    if let Some(y) = relu_out {
        for (d, &y) in dy.iter_mut().zip(y) {
            if y <= 0.0 {
                *d = 0.0;
            }
        }
    }
    for row in dy.chunks_exact(fout) {
        for (b, g) in dbias.iter_mut().zip(row) {
            *b += g;
        }
    }
    let dy = &*dy;
    // dW += dyᵀ · x: A(o, b) = dy[b, o].
    Gemm {
        m: fout,
        n: fin,
        k: n,
        a: AView {
            data: dy,
            rs: 1,
            cs: fout,
        },
        b: x,
        ldb: fin,
        ldc: fin,
        init: &[],
        relu: false,
        accumulate: true,
    }
    .run_halves(&mut dweight[..fout * fin]);
    if let Some(dx) = dx {
        // dx = dy · W.
        Gemm {
            m: n,
            n: fin,
            k: fout,
            a: AView {
                data: dy,
                rs: fout,
                cs: 1,
            },
            b: weight,
            ldb: fin,
            ldc: fin,
            init: &[],
            relu: false,
            accumulate: false,
        }
        .run_halves(&mut dx[..n * fin]);
    }
}

thread_local! {
    /// [`linear_forward`]'s `xᵀ` and `yᵀ` (reused: no allocation per call).
    static SCRATCH: std::cell::Cell<(Vec<f32>, Vec<f32>)> =
        const { std::cell::Cell::new((Vec::new(), Vec::new())) };
}
