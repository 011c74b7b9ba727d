//! 2×2 max pooling with stride 2 on one `C×H×W` image (PyTorch `F.max_pool2d(x, 2)`):
//! output `C×⌊H/2⌋×⌊W/2⌋`; within a window the first maximum in row-major order wins.
//!
//! The network's pooling ([`maxpool_forward_argmax`], [`maxpool_backward_argmax`]) takes 8
//! windows at a time with AVX2 on the AVX2 and AVX-512 paths ([`Isa`](super::gemm::Isa), [`current_isa`]): the same
//! comparisons and selects as the scalar code, so the same bits (`tests/nn_isa.rs` compares
//! the paths).

use super::ftz;
use super::gemm::current_isa;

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

/// [`maxpool_forward_argmax`] with the channels in two halves on the two sides of a join
/// ([`ftz::join`]): each window lies in one channel, so the halves make the same comparisons.
/// For a batch of one image, where no other image has work for the second core.
pub fn maxpool_forward_argmax_halves(
    x: &[f32],
    c: usize,
    h: usize,
    w: usize,
    out: &mut [f32],
    idx: &mut [u8],
) {
    let (c0, per_out) = (c / 2, (h / 2) * (w / 2));
    let (x0, x1) = x[..c * h * w].split_at(c0 * h * w);
    let (o0, o1) = out.split_at_mut(c0 * per_out);
    let (i0, i1) = idx.split_at_mut(c0 * per_out);
    ftz::join(
        || maxpool_forward_argmax(x0, c0, h, w, o0, i0),
        || maxpool_forward_argmax(x1, c - c0, h, w, o1, i1),
    );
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
    let isa = current_isa();
    let (ho, wo) = (h / 2, w / 2);
    assert!(x.len() >= c * h * w && out.len() >= c * ho * wo && idx.len() >= c * ho * wo);
    for ch in 0..c {
        let plane = &x[ch * h * w..(ch + 1) * h * w];
        let dst = &mut out[ch * ho * wo..(ch + 1) * ho * wo];
        let di = &mut idx[ch * ho * wo..(ch + 1) * ho * wo];
        for oy in 0..ho {
            let r0 = &plane[2 * oy * w..2 * oy * w + w];
            let r1 = &plane[(2 * oy + 1) * w..(2 * oy + 1) * w + w];
            let row = oy * wo..(oy + 1) * wo;
            let (dst, di) = (&mut dst[row.clone()], &mut di[row]);
            let mut done = 0;
            #[cfg(target_arch = "x86_64")]
            if isa.has_avx2() {
                // SAFETY: `current_isa` gives only paths this CPU runs; the rows hold
                // 2·wo ≤ w inputs.
                done = unsafe { x86::forward_row(r0, r1, dst, di) };
            }
            for (ox, (d, k)) in dst.iter_mut().zip(di.iter_mut()).enumerate().skip(done) {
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
    let isa = current_isa();
    let (ho, wo) = (h / 2, w / 2);
    let len = c * ho * wo;
    assert!(idx.len() >= len && dy.len() >= len && dx.len() >= c * h * w);
    assert!(relu_out.is_none_or(|y| y.len() >= len));
    for ch in 0..c {
        let dplane = &mut dx[ch * h * w..(ch + 1) * h * w];
        let base = ch * ho * wo;
        for oy in 0..ho {
            let (d0, d1) = dplane[2 * oy * w..(2 * oy + 2) * w].split_at_mut(w);
            let row = base + oy * wo..base + (oy + 1) * wo;
            let g = &dy[row.clone()];
            let k = &idx[row.clone()];
            let y = relu_out.map(|y| &y[row.clone()]);
            let mut done = 0;
            #[cfg(target_arch = "x86_64")]
            if isa.has_avx2() {
                // SAFETY: `current_isa` gives only paths this CPU runs; g, k, y hold wo entries and
                // d0, d1 w ≥ 2·wo.
                done = unsafe { x86::backward_row(g, k, y, d0, d1) };
            }
            for ox in done..wo {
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

#[cfg(target_arch = "x86_64")]
mod x86 {
    use std::arch::x86_64::*;

    /// The even and the odd elements of the 16 floats at `p`, in order.
    #[target_feature(enable = "avx2")]
    #[inline]
    unsafe fn deinterleave(p: *const f32) -> (__m256, __m256) {
        // SAFETY: the caller guarantees 16 readable floats at `p`.
        unsafe {
            let (v0, v1) = (_mm256_loadu_ps(p), _mm256_loadu_ps(p.add(8)));
            // Per 128-bit lane (0 2 8 10 | 4 6 12 14), then the 64-bit pairs put in order.
            let even = _mm256_shuffle_ps::<0x88>(v0, v1);
            let odd = _mm256_shuffle_ps::<0xDD>(v0, v1);
            let order =
                |v: __m256| _mm256_castpd_ps(_mm256_permute4x64_pd::<0xD8>(_mm256_castps_pd(v)));
            (order(even), order(odd))
        }
    }

    /// Windows `0..8·⌊wo/8⌋` of one output row (`wo = out.len()`): top inputs `r0`, bottom
    /// `r1`. The scalar code's selects: `b > a`, then `e > m1`, then `f > m2` (ordered, false
    /// on NaN), each keeping the earlier entry on ties. Returns the windows done.
    ///
    /// # Safety
    /// AVX2 must be present; `r0`, `r1` hold `2·out.len()` floats and `idx` `out.len()`.
    #[target_feature(enable = "avx2")]
    pub(super) unsafe fn forward_row(
        r0: &[f32],
        r1: &[f32],
        out: &mut [f32],
        idx: &mut [u8],
    ) -> usize {
        let full = out.len() / 8 * 8;
        assert!(r0.len() >= 2 * full && r1.len() >= 2 * full && idx.len() >= full);
        let (one, two, three) = (
            _mm256_set1_epi32(1),
            _mm256_set1_epi32(2),
            _mm256_set1_epi32(3),
        );
        for o in (0..full).step_by(8) {
            // SAFETY: inputs 2o..2o + 16 ≤ 2·full and outputs o..o + 8 ≤ full (asserted).
            unsafe {
                let (a, b) = deinterleave(r0.as_ptr().add(2 * o));
                let (e, f) = deinterleave(r1.as_ptr().add(2 * o));
                let mb = _mm256_cmp_ps::<_CMP_GT_OQ>(b, a);
                let m1 = _mm256_blendv_ps(a, b, mb);
                let k1 = _mm256_and_si256(_mm256_castps_si256(mb), one);
                let me = _mm256_cmp_ps::<_CMP_GT_OQ>(e, m1);
                let m2 = _mm256_blendv_ps(m1, e, me);
                let k2 = _mm256_blendv_epi8(k1, two, _mm256_castps_si256(me));
                let mf = _mm256_cmp_ps::<_CMP_GT_OQ>(f, m2);
                let m3 = _mm256_blendv_ps(m2, f, mf);
                let k3 = _mm256_blendv_epi8(k2, three, _mm256_castps_si256(mf));
                _mm256_storeu_ps(out.as_mut_ptr().add(o), m3);
                // Indices 0..4 as bytes: each lane packs its four to its low 4 bytes.
                let p16 = _mm256_packus_epi32(k3, k3);
                let p8 = _mm256_packus_epi16(p16, p16);
                let lo = _mm_cvtsi128_si32(_mm256_castsi256_si128(p8)) as u32;
                let hi = _mm_cvtsi128_si32(_mm256_extracti128_si256::<1>(p8)) as u32;
                idx[o..o + 4].copy_from_slice(&lo.to_le_bytes());
                idx[o + 4..o + 8].copy_from_slice(&hi.to_le_bytes());
            }
        }
        full
    }

    /// Windows `0..8·⌊wo/8⌋` of one output row's backward (`wo = g.len()`): the gradient `g`
    /// (zeroed where `y ≤ 0`, if given) to the recorded entry `k` of each window in rows `d0`
    /// (top) and `d1` (bottom), 0 to the other three. Returns the windows done.
    ///
    /// # Safety
    /// AVX2 must be present; `k` and `y` hold `g.len()` entries, `d0` and `d1` `2·g.len()`.
    #[target_feature(enable = "avx2")]
    pub(super) unsafe fn backward_row(
        g: &[f32],
        k: &[u8],
        y: Option<&[f32]>,
        d0: &mut [f32],
        d1: &mut [f32],
    ) -> usize {
        let full = g.len() / 8 * 8;
        assert!(k.len() >= full && d0.len() >= 2 * full && d1.len() >= 2 * full);
        assert!(y.is_none_or(|y| y.len() >= full));
        let zero = _mm256_setzero_ps();
        for o in (0..full).step_by(8) {
            // SAFETY: entries o..o + 8 ≤ full and outputs 2o..2o + 16 ≤ 2·full (asserted).
            unsafe {
                let mut gv = _mm256_loadu_ps(g.as_ptr().add(o));
                if let Some(y) = y {
                    let pass =
                        _mm256_cmp_ps::<_CMP_GT_OQ>(_mm256_loadu_ps(y.as_ptr().add(o)), zero);
                    gv = _mm256_and_ps(gv, pass);
                }
                let kk = _mm256_cvtepu8_epi32(_mm_loadl_epi64(k.as_ptr().add(o).cast()));
                let pick = |j: i32| {
                    _mm256_and_ps(
                        gv,
                        _mm256_castsi256_ps(_mm256_cmpeq_epi32(kk, _mm256_set1_epi32(j))),
                    )
                };
                let store = |d: &mut [f32], left: __m256, right: __m256| {
                    let lo = _mm256_unpacklo_ps(left, right);
                    let hi = _mm256_unpackhi_ps(left, right);
                    _mm256_storeu_ps(
                        d.as_mut_ptr().add(2 * o),
                        _mm256_permute2f128_ps::<0x20>(lo, hi),
                    );
                    _mm256_storeu_ps(
                        d.as_mut_ptr().add(2 * o + 8),
                        _mm256_permute2f128_ps::<0x31>(lo, hi),
                    );
                };
                store(d0, pick(0), pick(1));
                store(d1, pick(2), pick(3));
            }
        }
        full
    }
}
