//! The weight gradient of a convolution whose kernel row of every input channel fits one 16-lane
//! vector (`k · Cin ≤ 16`, conv1 of the paper's network: 5 × 3 = 15), on the AVX-512 path, over
//! the input in channels-last order: no transpose of `dy`, no row of `A` broadcast a lane at a
//! time.
//!
//! The reference is [`conv_backward`](super::conv::conv_backward)'s product
//! `dWᵀ += col · dyᵀ`, where each element is one chain over the output pixels in order,
//!
//! ```text
//! for p in 0..Ho·Wo { dWᵀ[(ci, ky, kx), co] = fma(col[(ci, ky, kx), p], dy[co, p], dWᵀ[(ci, ky, kx), co]) }
//! ```
//!
//! from the value the caller's buffer holds (the chain continues over the images of a group).
//! Here the input is copied once, zero-padded, as `(H + 2·pad) × (W + 2·pad) × Cin`
//! ([`pad_hwc`]), where the taps `(kx, ci)` of one kernel row `ky` of output pixel `p` are
//! `k · Cin` consecutive floats. A tile of 4 output channels × `k` kernel rows keeps `4k`
//! accumulators of 16 lanes (lane `kx · Cin + ci`, the lanes past `k · Cin` unused); per pixel it
//! loads the `k` rows (masked) and broadcasts `dy[co, p]` of its 4 channels, and each lane's chain
//! is the reference's element's, the same fused multiply-adds in the same order, so the bits are
//! the reference's (`tests/nn_isa.rs`, `tests/nn_kernels.rs`). For conv1 that is 20
//! accumulators, 9 loads per 20 FMAs, against 13 per 12 in the product's tiles.

use super::conv::ConvGeom;
use super::gemm::{Isa, current_isa};

/// Output channels of one tile (`4 · k ≤ 20` accumulators of the 32 registers).
const TILE_CHANNELS: usize = 4;

/// Whether [`weight_grad`] computes this layer's weight gradient on `isa`: the AVX-512 path, a
/// kernel of at most 5 rows whose row of taps over every input channel fits one vector
/// (`k · Cin ≤ 16`), and at least one output pixel.
pub fn applies(g: &ConvGeom, isa: Isa) -> bool {
    isa == Isa::Avx512
        && (1..=5).contains(&g.k)
        && g.k * g.cin <= 16
        && g.cin > 0
        && g.cout > 0
        && g.hw_out() > 0
}

/// Length of [`pad_hwc`]'s output: `(H + 2·pad) · (W + 2·pad) · Cin`.
pub fn hwc_len(g: &ConvGeom) -> usize {
    (g.h + 2 * g.pad) * (g.w + 2 * g.pad) * g.cin
}

/// Copies `x` (`Cin×H×W`) into `dst` ([`hwc_len`] floats) as `(H + 2·pad) × (W + 2·pad) × Cin`,
/// channels last, with a border of `pad` zeros. Three channels on the AVX-512 path
/// ([`current_isa`]) interleave 16 pixels at a time by permutes; else one float at a time.
pub fn pad_hwc(x: &[f32], g: &ConvGeom, dst: &mut [f32]) {
    let (h, w, c, p) = (g.h, g.w, g.cin, g.pad);
    let wp = w + 2 * p;
    let dst = &mut dst[..hwc_len(g)];
    let x = &x[..g.in_len()];
    let row_len = wp * c;
    for (yy, row) in dst.chunks_exact_mut(row_len).enumerate() {
        if yy < p || yy >= p + h {
            row.fill(0.0);
            continue;
        }
        let y = yy - p;
        row[..p * c].fill(0.0);
        row[(p + w) * c..].fill(0.0);
        let inner = &mut row[p * c..(p + w) * c];
        #[cfg(target_arch = "x86_64")]
        if c == 3 && current_isa() == Isa::Avx512 {
            let src = |ci: usize| &x[(ci * h + y) * w..(ci * h + y + 1) * w];
            // SAFETY: AVX-512F was detected; the three rows and `inner` are `w` and `3w` long.
            unsafe { x512::interleave3(src(0), src(1), src(2), inner) };
            continue;
        }
        for ci in 0..c {
            let src = &x[(ci * h + y) * w..(ci * h + y + 1) * w];
            for (d, &v) in inner[ci..].iter_mut().step_by(c).zip(src) {
                *d = v;
            }
        }
    }
}

/// `dWᵀ += col · dyᵀ` (module docs) into `dweight_t` (`K × ldc`, element `(ci, ky, kx)` of
/// output channel `co` at `((ci·k + ky)·k + kx)·ldc + co`), from the input `xh` as [`pad_hwc`]
/// wrote it and `dy` (`Cout × Ho·Wo`).
///
/// # Panics
/// If [`applies`] does not hold on this CPU's AVX-512 path or a slice is too short.
pub fn weight_grad(g: &ConvGeom, xh: &[f32], dy: &[f32], dweight_t: &mut [f32], ldc: usize) {
    assert!(
        applies(g, Isa::Avx512) && crate::nn::gemm::avx512(),
        "conv_dw::weight_grad: unsupported geometry {g:?} or CPU"
    );
    assert!(ldc >= g.cout, "ldc below Cout");
    assert!(xh.len() >= hwc_len(g), "xh too short");
    assert!(dy.len() >= g.out_len(), "dy too short");
    assert!(dweight_t.len() >= g.kdim() * ldc, "dweight_t too short");
    #[cfg(target_arch = "x86_64")]
    {
        let mut c0 = 0;
        while c0 < g.cout {
            let n = TILE_CHANNELS.min(g.cout - c0);
            // SAFETY: AVX-512F, AVX2 and FMA were detected above; the lengths were checked, and
            // every read of `xh` is masked to the `k · Cin` lanes inside the padded input.
            unsafe { x512::tile_dispatch(g, xh, dy, dweight_t, ldc, c0, n) };
            c0 += n;
        }
    }
}

#[cfg(target_arch = "x86_64")]
mod x512 {
    use super::ConvGeom;
    use std::arch::x86_64::*;

    /// `out[3i + c] = rows[c][i]` for the `w` pixels of three channel rows (`out` 3w long): 16
    /// pixels at a time by two permutes a vector (lanes of channels 0 and 1 from a two-source
    /// permute, then channel 2's lanes from a masked one), the last pixels one at a time.
    #[target_feature(enable = "avx512f,avx2,fma")]
    pub(super) unsafe fn interleave3(r0: &[f32], r1: &[f32], r2: &[f32], out: &mut [f32]) {
        let w = r0.len();
        assert!(r1.len() == w && r2.len() == w && out.len() == 3 * w);
        let (mut idx01, mut idx2, mut mask2) = ([[0i32; 16]; 3], [[0i32; 16]; 3], [0u16; 3]);
        for v in 0..3 {
            for l in 0..16 {
                let (i, c) = ((16 * v + l) / 3, (16 * v + l) % 3);
                idx01[v][l] = (i + if c == 1 { 16 } else { 0 }) as i32;
                idx2[v][l] = i as i32;
                if c == 2 {
                    mask2[v] |= 1 << l;
                }
            }
        }
        let load = |a: &[i32; 16]| unsafe { _mm512_loadu_si512(a.as_ptr().cast()) };
        let (i01, i2) = (idx01.map(|a| load(&a)), idx2.map(|a| load(&a)));
        let whole = w / 16 * 16;
        for i0 in (0..whole).step_by(16) {
            // SAFETY: i0 + 16 ≤ w, and 3·i0 + 48 ≤ 3w.
            unsafe {
                let a = _mm512_loadu_ps(r0.as_ptr().add(i0));
                let b = _mm512_loadu_ps(r1.as_ptr().add(i0));
                let c = _mm512_loadu_ps(r2.as_ptr().add(i0));
                for v in 0..3 {
                    let t = _mm512_permutex2var_ps(a, i01[v], b);
                    let o = _mm512_mask_permutexvar_ps(t, mask2[v], i2[v], c);
                    _mm512_storeu_ps(out.as_mut_ptr().add(3 * i0 + 16 * v), o);
                }
            }
        }
        for i in whole..w {
            out[3 * i] = r0[i];
            out[3 * i + 1] = r1[i];
            out[3 * i + 2] = r2[i];
        }
    }

    /// [`tile`] for `k` kernel rows and `n` channels from `c0`.
    #[target_feature(enable = "avx512f,avx2,fma")]
    pub(super) unsafe fn tile_dispatch(
        g: &ConvGeom,
        xh: &[f32],
        dy: &[f32],
        dwt: &mut [f32],
        ldc: usize,
        c0: usize,
        n: usize,
    ) {
        macro_rules! by_channels {
            ($k:literal) => {
                match n {
                    1 => unsafe { tile::<$k, 1>(g, xh, dy, dwt, ldc, c0) },
                    2 => unsafe { tile::<$k, 2>(g, xh, dy, dwt, ldc, c0) },
                    3 => unsafe { tile::<$k, 3>(g, xh, dy, dwt, ldc, c0) },
                    _ => unsafe { tile::<$k, 4>(g, xh, dy, dwt, ldc, c0) },
                }
            };
        }
        match g.k {
            1 => by_channels!(1),
            2 => by_channels!(2),
            3 => by_channels!(3),
            4 => by_channels!(4),
            _ => by_channels!(5),
        }
    }

    /// Channels `c0 .. c0 + N` of the weight gradient, `K = k` kernel rows: the `N × K`
    /// accumulators are loaded from `dwt`, run over every output pixel in order, and stored.
    #[target_feature(enable = "avx512f,avx2,fma")]
    unsafe fn tile<const K: usize, const N: usize>(
        g: &ConvGeom,
        xh: &[f32],
        dy: &[f32],
        dwt: &mut [f32],
        ldc: usize,
        c0: usize,
    ) {
        let (cin, s) = (g.cin, g.stride);
        let lanes = K * cin;
        let mask: __mmask16 = ((1u32 << lanes) - 1) as __mmask16;
        let elem = |ky: usize, j: usize, c: usize| {
            let (kx, ci) = (j / cin, j % cin);
            ((ci * K + ky) * K + kx) * ldc + c0 + c
        };
        let mut acc = [[_mm512_setzero_ps(); K]; N];
        let mut buf = [0.0f32; 16];
        for (c, row) in acc.iter_mut().enumerate() {
            for (ky, a) in row.iter_mut().enumerate() {
                for (j, b) in buf.iter_mut().enumerate().take(lanes) {
                    *b = dwt[elem(ky, j, c)];
                }
                *a = unsafe { _mm512_loadu_ps(buf.as_ptr()) };
            }
        }
        let wpc = (g.w + 2 * g.pad) * cin;
        let hw = g.hw_out();
        let (xp, dp) = (xh.as_ptr(), dy.as_ptr());
        for oy in 0..g.ho {
            let row0 = s * oy * wpc;
            for ox in 0..g.wo {
                let p = oy * g.wo + ox;
                let base = row0 + s * ox * cin;
                // SAFETY: base + ky·wpc + lanes ≤ hwc_len (the last tap of the last pixel is
                // inside the padded input); the lanes past `lanes` are masked off.
                let xv: [__m512; K] = std::array::from_fn(|ky| unsafe {
                    _mm512_maskz_loadu_ps(mask, xp.add(base + ky * wpc))
                });
                for (c, row) in acc.iter_mut().enumerate() {
                    // SAFETY: (c0 + c)·hw + p < Cout·Ho·Wo ≤ dy.len().
                    let d = _mm512_set1_ps(unsafe { *dp.add((c0 + c) * hw + p) });
                    for (a, &x) in row.iter_mut().zip(&xv) {
                        *a = _mm512_fmadd_ps(x, d, *a);
                    }
                }
            }
        }
        for (c, row) in acc.iter().enumerate() {
            for (ky, a) in row.iter().enumerate() {
                unsafe { _mm512_storeu_ps(buf.as_mut_ptr(), *a) };
                for (j, &b) in buf.iter().enumerate().take(lanes) {
                    dwt[elem(ky, j, c)] = b;
                }
            }
        }
    }
}
