//! ReLU, `max(x, 0)`, elementwise. (After a convolution or a linear layer it is fused into that
//! layer's output; this standalone form serves other positions in a layer list.)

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
