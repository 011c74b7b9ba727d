//! 2×2 max pooling with stride 2 on one `C×H×W` image (PyTorch `F.max_pool2d(x, 2)`):
//! output `C×⌊H/2⌋×⌊W/2⌋`; within a window the first maximum in row-major order wins.

/// Forward: `out[c, oy, ox] = max(x[c, 2oy + dy, 2ox + dx])`.
pub fn maxpool_forward(x: &[f32], c: usize, h: usize, w: usize, out: &mut [f32]) {
    let (ho, wo) = (h / 2, w / 2);
    for ch in 0..c {
        let plane = &x[ch * h * w..(ch + 1) * h * w];
        let dst = &mut out[ch * ho * wo..(ch + 1) * ho * wo];
        for oy in 0..ho {
            let r0 = &plane[2 * oy * w..2 * oy * w + w];
            let r1 = &plane[(2 * oy + 1) * w..(2 * oy + 1) * w + w];
            for (ox, d) in dst[oy * wo..(oy + 1) * wo].iter_mut().enumerate() {
                let (a, b) = (r0[2 * ox], r0[2 * ox + 1]);
                let (e, f) = (r1[2 * ox], r1[2 * ox + 1]);
                let mut m = a;
                if b > m {
                    m = b;
                }
                if e > m {
                    m = e;
                }
                if f > m {
                    m = f;
                }
                *d = m;
            }
        }
    }
}

/// Backward: overwrites `dx` (`C×H×W`) with `dy` routed to each window's first maximum of `x`.
pub fn maxpool_backward(x: &[f32], c: usize, h: usize, w: usize, dy: &[f32], dx: &mut [f32]) {
    let (ho, wo) = (h / 2, w / 2);
    dx[..c * h * w].fill(0.0);
    for ch in 0..c {
        let plane = &x[ch * h * w..(ch + 1) * h * w];
        let dplane = &mut dx[ch * h * w..(ch + 1) * h * w];
        let g = &dy[ch * ho * wo..(ch + 1) * ho * wo];
        for oy in 0..ho {
            for ox in 0..wo {
                let i0 = 2 * oy * w + 2 * ox;
                let mut best = i0;
                for i in [i0 + 1, i0 + w, i0 + w + 1] {
                    if plane[i] > plane[best] {
                        best = i;
                    }
                }
                dplane[best] += g[oy * wo + ox];
            }
        }
    }
}
