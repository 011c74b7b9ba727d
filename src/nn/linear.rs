//! Fully connected layer over a batch (PyTorch `nn.Linear`): `Y[N, O] = X[N, I] · Wᵀ + b`,
//! `W` row-major `[O, I]`. One sequential faer GEMM per product: the reduction order is fixed.

use faer::linalg::matmul::matmul;
use faer::{Accum, Par};

use super::conv::{mat, mat_mut};

/// Forward: `y = x · Wᵀ + b`, then `max(·, 0)` if `relu`. `x` `[n, fin]`, `y` `[n, fout]`.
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
    let y = &mut y[..n * fout];
    for row in y.chunks_exact_mut(fout) {
        row.copy_from_slice(&bias[..fout]);
    }
    matmul(
        mat_mut(y, n, fout),
        Accum::Add,
        mat(x, n, fin),
        mat(weight, fout, fin).transpose(),
        1.0f32,
        Par::Seq,
    );
    if relu {
        for v in y.iter_mut() {
            *v = v.max(0.0);
        }
    }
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
    matmul(
        mat_mut(dweight, fout, fin),
        Accum::Add,
        mat(dy, n, fout).transpose(),
        mat(x, n, fin),
        1.0f32,
        Par::Seq,
    );
    if let Some(dx) = dx {
        matmul(
            mat_mut(dx, n, fin),
            Accum::Replace,
            mat(dy, n, fout),
            mat(weight, fout, fin),
            1.0f32,
            Par::Seq,
        );
    }
}
