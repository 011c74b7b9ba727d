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
/// Each window's four entries are written directly (the gradient or 0); a last odd row or
/// column, outside every window, is set to 0.
pub fn maxpool_backward(x: &[f32], c: usize, h: usize, w: usize, dy: &[f32], dx: &mut [f32]) {
    let (ho, wo) = (h / 2, w / 2);
    for ch in 0..c {
        let plane = &x[ch * h * w..(ch + 1) * h * w];
        let dplane = &mut dx[ch * h * w..(ch + 1) * h * w];
        let g = &dy[ch * ho * wo..(ch + 1) * ho * wo];
        for oy in 0..ho {
            let r0 = &plane[2 * oy * w..2 * oy * w + w];
            let r1 = &plane[(2 * oy + 1) * w..(2 * oy + 1) * w + w];
            let (d0, d1) = dplane[2 * oy * w..(2 * oy + 2) * w].split_at_mut(w);
            for (ox, &gv) in g[oy * wo..(oy + 1) * wo].iter().enumerate() {
                let i = 2 * ox;
                // The first maximum in row-major order (a, b / e, f), as the forward pass
                // picks it, written as selects (no data-dependent branches).
                let (a, b, e, f) = (r0[i], r0[i + 1], r1[i], r1[i + 1]);
                let m1 = if b > a { b } else { a };
                let m2 = if e > m1 { e } else { m1 };
                let is_f = f > m2;
                let is_e = !is_f && e > m1;
                let is_b = !is_f && !is_e && b > a;
                let is_a = !(is_f || is_e || is_b);
                d0[i] = if is_a { gv } else { 0.0 };
                d0[i + 1] = if is_b { gv } else { 0.0 };
                d1[i] = if is_e { gv } else { 0.0 };
                d1[i + 1] = if is_f { gv } else { 0.0 };
            }
            if w % 2 == 1 {
                d0[w - 1] = 0.0;
                d1[w - 1] = 0.0;
            }
        }
        if h % 2 == 1 {
            dplane[(h - 1) * w..].fill(0.0);
        }
    }
}

/// Forward that also records, for each window, which of its four entries is the first maximum
/// (`0..4` in row-major order: top-left, top-right, bottom-left, bottom-right). `idx` has one
/// entry per output. Gives the same `out` as [`maxpool_forward`].
pub fn maxpool_forward_argmax(
    x: &[f32],
    c: usize,
    h: usize,
    w: usize,
    out: &mut [f32],
    idx: &mut [u8],
) {
    let (ho, wo) = (h / 2, w / 2);
    for ch in 0..c {
        let plane = &x[ch * h * w..(ch + 1) * h * w];
        let dst = &mut out[ch * ho * wo..(ch + 1) * ho * wo];
        let di = &mut idx[ch * ho * wo..(ch + 1) * ho * wo];
        for oy in 0..ho {
            let r0 = &plane[2 * oy * w..2 * oy * w + w];
            let r1 = &plane[(2 * oy + 1) * w..(2 * oy + 1) * w + w];
            let row = oy * wo..(oy + 1) * wo;
            for (ox, (d, k)) in dst[row.clone()].iter_mut().zip(&mut di[row]).enumerate() {
                let i = 2 * ox;
                let (a, b, e, f) = (r0[i], r0[i + 1], r1[i], r1[i + 1]);
                let (m1, k1) = if b > a { (b, 1) } else { (a, 0) };
                let (m2, k2) = if e > m1 { (e, 2) } else { (m1, k1) };
                let (m3, k3) = if f > m2 { (f, 3) } else { (m2, k2) };
                *d = m3;
                *k = k3;
            }
        }
    }
}

/// Backward from recorded window maxima ([`maxpool_forward_argmax`]): overwrites `dx`
/// (`C×H×W`) with `dy` at each window's recorded entry and 0 elsewhere. If `relu_out` (the
/// pooled output `out`) is given, the gradient also passes a ReLU that preceded the pooling:
/// it is routed only where `out > 0` (the max of ReLU outputs is positive exactly when the
/// chosen entry is).
pub fn maxpool_backward_argmax(
    idx: &[u8],
    c: usize,
    h: usize,
    w: usize,
    dy: &[f32],
    relu_out: Option<&[f32]>,
    dx: &mut [f32],
) {
    let (ho, wo) = (h / 2, w / 2);
    for ch in 0..c {
        let dplane = &mut dx[ch * h * w..(ch + 1) * h * w];
        let base = ch * ho * wo;
        for oy in 0..ho {
            let (d0, d1) = dplane[2 * oy * w..(2 * oy + 2) * w].split_at_mut(w);
            let row = base + oy * wo..base + (oy + 1) * wo;
            let g = &dy[row.clone()];
            let k = &idx[row.clone()];
            for ox in 0..wo {
                let pass = relu_out.is_none_or(|y| y[row.start + ox] > 0.0);
                let gv = if pass { g[ox] } else { 0.0 };
                let i = 2 * ox;
                d0[i] = if k[ox] == 0 { gv } else { 0.0 };
                d0[i + 1] = if k[ox] == 1 { gv } else { 0.0 };
                d1[i] = if k[ox] == 2 { gv } else { 0.0 };
                d1[i + 1] = if k[ox] == 3 { gv } else { 0.0 };
            }
            if w % 2 == 1 {
                d0[w - 1] = 0.0;
                d1[w - 1] = 0.0;
            }
        }
        if h % 2 == 1 {
            dplane[(h - 1) * w..].fill(0.0);
        }
    }
}
