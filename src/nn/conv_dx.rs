//! The input gradient of a same-size, stride-1 convolution (conv2–conv6 of the paper's network)
//! as a direct correlation of the zero-padded output gradient with the weights: no `dcol`
//! block, no col2im.
//!
//! The reference is [`conv_backward`](super::conv::conv_backward)'s product-and-scatter path,
//! `dx = col2im(Wᵀ · dy)` over column blocks of [`BACKWARD_BLOCK`] output pixels. There, each
//! tap value is one chain
//!
//! ```text
//! dcol[(ci, ky, kx), p] = 0;  for co in 0..Cout { dcol = fma(W[co, ci, ky, kx], dy[co, p], dcol) }
//! ```
//!
//! and `dx[ci, q]` starts from 0 and adds the values of its taps (output `p` at row
//! `oy = qy + pad − ky`, column `ox = qx + pad − kx`) block by block, in each block in `(ky, kx)`
//! order. This module computes every tap value by the same chain and adds it in the same order
//! (taps sorted by the block of their output row, then `ky`, then `kx`), on every path
//! ([`Isa`]), so `dx` has the same bits. A tap whose output row is outside the image is skipped,
//! as there; a lane whose output column is outside the row reads the zero padding, so its chain
//! is +0 and it adds +0 (as [`col2im_add_scratch`](super::conv) does for taps that wrapped round a
//! row edge; an add of +0 changes nothing but a partial sum of −0, which only a flushed
//! subnormal can make).
//!
//! The work: tiles of `R` input channels × `NV` 8-pixel vectors (6 × 2 = 12 accumulators, 2
//! loads of `dy` and one broadcast of `W` at a time: the 16 AVX registers), one tap at a time,
//! the chain over `co` in registers, then added into `dx`. On the AVX-512 path, where rows are
//! whole 16-pixel vectors (conv2–5), the tiles hold up to 12 channels × 2 such vectors (24 of
//! the 32 registers); conv6's rows of 8 take the AVX2 tiles there.

use super::conv::{BACKWARD_BLOCK, ConvGeom, grow, pad_input, padded_len};
use super::gemm::{Isa, current_isa, tall_height, tile_height};

/// Whether [`input_grad`] computes this layer's input gradient: stride 1, output the input's
/// size, rows a whole number of 8-lane vectors, an even channel count, and column blocks of whole
/// output rows (or a single block), so that each row of `dx` adds its taps in one order.
pub fn applies(g: &ConvGeom) -> bool {
    g.stride == 1
        && g.ho == g.h
        && g.wo == g.w
        && g.w > 0
        && g.w.is_multiple_of(8)
        && g.cin.is_multiple_of(2)
        && g.cout > 0
        && (g.hw_out() <= BACKWARD_BLOCK || BACKWARD_BLOCK.is_multiple_of(g.w))
}

/// Overwrites `dx` (`Cin×H×W`) with the input gradient of `dy` (`Cout×H×W`) through `weight`
/// (`[Cout, Cin, k, k]`), with the bits of `col2im(Wᵀ · dy)` (module docs). `dyp` is scratch,
/// grown to hold `dy` zero-padded ([`pad_input`]).
///
/// # Panics
/// If [`applies`] does not hold or a slice is too short.
pub fn input_grad(weight: &[f32], g: &ConvGeom, dy: &[f32], dyp: &mut Vec<f32>, dx: &mut [f32]) {
    assert!(applies(g), "input_grad: unsupported geometry {g:?}");
    assert!(weight.len() >= g.cout * g.kdim(), "weight too short");
    assert!(dy.len() >= g.out_len(), "dy too short");
    assert!(dx.len() >= g.in_len(), "dx too short");
    let (h, w, pad, k) = (g.h, g.w, g.pad, g.k);
    let (hp, wp) = (h + 2 * pad, w + 2 * pad);
    let plane_p = hp * wp;
    // The zero-padded dy: `dy` as the input of a stride-1 layer with Cout channels.
    let gy = ConvGeom { cin: g.cout, ..*g };
    grow(dyp, padded_len(&gy));
    let dyp = &mut dyp[..padded_len(&gy)];
    pad_input(dy, &gy, dyp);
    // Every pixel's first tap is stored as 0 + value (the first add of col2im into its zeroed
    // dx), so dx is not zeroed first; each row has a tap (its own, ky = pad).
    let dx = &mut dx[..g.in_len()];
    // Each row's taps, in the order col2im adds them: (block of the output row, ky, kx).
    let taps_of = |qy: usize| -> Vec<Tap> {
        let mut taps = Vec::with_capacity(k * k);
        for ky in 0..k {
            let oy = (qy + pad) as isize - ky as isize;
            if oy < 0 || oy >= h as isize {
                continue;
            }
            let block = oy as usize * w / BACKWARD_BLOCK;
            for kx in 0..k {
                taps.push((
                    block,
                    Tap {
                        t: ky * k + kx,
                        off: (2 * pad - ky) * wp + (2 * pad - kx),
                    },
                ));
            }
        }
        // Stable: within a block the (ky, kx) order they were pushed in.
        taps.sort_by_key(|&(block, _)| block);
        taps.into_iter().map(|(_, t)| t).collect()
    };
    let orders: Vec<Vec<Tap>> = (0..h).map(taps_of).collect();
    let isa = current_isa();
    // Vectors of 16 pixels on the AVX-512 path where rows hold whole ones (conv2–5), else of 8.
    let lanes = if isa == Isa::Avx512 && w.is_multiple_of(16) {
        16
    } else {
        8
    };
    // The vectors (row, column) in row order, paired within each run of rows that add the taps
    // in one order.
    let vecs: Vec<(usize, usize)> = (0..h)
        .flat_map(|qy| (0..w).step_by(lanes).map(move |qx| (qy, qx)))
        .collect();
    let groups: Vec<Group> = vecs
        .chunk_by(|a, b| orders[a.0] == orders[b.0])
        .flat_map(|run| run.chunks(2))
        .map(|pair| Group {
            row: pair[0].0,
            vecs: [pair[0], pair[pair.len() - 1]],
            nv: pair.len(),
        })
        .collect();
    let ctx = Ctx {
        weight,
        kd: g.kdim(),
        kk: k * k,
        cout: g.cout,
        dyp,
        plane_p,
        wp,
        plane: h * w,
        w,
        lanes,
    };
    // The unsafe tiles' bounds, once for every channel.
    for grp in &groups {
        assert!(
            ctx.fits(grp, &orders[grp.row], g.cin, dx.len()),
            "tile out of bounds"
        );
    }
    let mut ci0 = 0;
    while ci0 < g.cin {
        // The channel-tile heights of the product (the channel count is even, so every tile is
        // whole): its AVX2 tiles' with 8-pixel vectors, 16 = 6 + 6 + 4, 32 = 4 × 6 + 2 × 4,
        // 64 = 10 × 6 + 4; its AVX-512 tall tiles' with 16-pixel vectors, 16 = 12 + 4,
        // 32 = 12 + 12 + 8, 64 = 5 × 12 + 4.
        let r = if lanes == 16 {
            tall_height(g.cin - ci0)
        } else {
            tile_height(g.cin - ci0)
        };
        for grp in &groups {
            ctx.tile(isa, r, ci0, grp, &orders[grp.row], dx);
        }
        ci0 += r;
    }
}

/// One tap of a row: its index `ky·k + kx` in the weights, and the offset of its first `dy`
/// value from the padded position of the pixel.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
struct Tap {
    t: usize,
    off: usize,
}

/// One or two vectors of [`Ctx::lanes`] pixels `(row, column)` whose rows add the taps of `row`
/// in one order.
struct Group {
    row: usize,
    vecs: [(usize, usize); 2],
    nv: usize,
}

/// What every tile reads.
struct Ctx<'a> {
    weight: &'a [f32],
    /// `Cin·k·k`, the stride of `co` in the weights.
    kd: usize,
    /// `k·k`, the stride of `ci`.
    kk: usize,
    cout: usize,
    dyp: &'a [f32],
    /// Floats per padded channel plane, and per padded row.
    plane_p: usize,
    wp: usize,
    /// Floats per channel plane of `dx`, and per row.
    plane: usize,
    w: usize,
    /// Pixels per vector: 16 (the AVX-512 tiles) or 8.
    lanes: usize,
}

impl Ctx<'_> {
    /// Channels `ci0..ci0 + r` of the group's pixels: for each tap, the chain over `co`, then
    /// added into `dx`.
    fn tile(&self, isa: Isa, r: usize, ci0: usize, grp: &Group, taps: &[Tap], dx: &mut [f32]) {
        debug_assert!(self.fits(grp, taps, ci0 + r, dx.len()));
        let dxp = dx.as_mut_ptr();
        match isa {
            #[cfg(target_arch = "x86_64")]
            // SAFETY: the CPU has AVX-512F (`current_isa` admits only available paths); every
            // access is inside the bounds [`input_grad`] checked ([`Ctx::fits`]) for all channels.
            Isa::Avx512 if self.lanes == 16 => unsafe {
                match (r, grp.nv) {
                    (12, 2) => x512::tile::<12, 2>(self, ci0, grp, taps, dxp),
                    (12, _) => x512::tile::<12, 1>(self, ci0, grp, taps, dxp),
                    (8, 2) => x512::tile::<8, 2>(self, ci0, grp, taps, dxp),
                    (8, _) => x512::tile::<8, 1>(self, ci0, grp, taps, dxp),
                    (4, 2) => x512::tile::<4, 2>(self, ci0, grp, taps, dxp),
                    (4, _) => x512::tile::<4, 1>(self, ci0, grp, taps, dxp),
                    (_, 2) => x512::tile::<2, 2>(self, ci0, grp, taps, dxp),
                    _ => x512::tile::<2, 1>(self, ci0, grp, taps, dxp),
                }
            },
            #[cfg(target_arch = "x86_64")]
            // SAFETY: the CPU has AVX2 and FMA (`current_isa` admits only available paths, and
            // the AVX-512 path has both); every access is inside the bounds [`input_grad`]
            // checked ([`Ctx::fits`]) for all channels.
            Isa::Avx2Fma | Isa::Avx512 => unsafe {
                match (r, grp.nv) {
                    (6, 2) => x86::tile::<6, 2>(self, ci0, grp, taps, dxp),
                    (6, _) => x86::tile::<6, 1>(self, ci0, grp, taps, dxp),
                    (4, 2) => x86::tile::<4, 2>(self, ci0, grp, taps, dxp),
                    (4, _) => x86::tile::<4, 1>(self, ci0, grp, taps, dxp),
                    (_, 2) => x86::tile::<2, 2>(self, ci0, grp, taps, dxp),
                    _ => x86::tile::<2, 1>(self, ci0, grp, taps, dxp),
                }
            },
            _ => self.tile_portable(r, ci0, grp, taps, dx),
        }
    }

    /// Whether every `weight`, `dyp` and `dx` element the group's tiles of channels below
    /// `ci_end` touch is inside its slice (`dx` of `dx_len` floats).
    fn fits(&self, grp: &Group, taps: &[Tap], ci_end: usize, dx_len: usize) -> bool {
        let last_ci = ci_end - 1;
        let weights = (self.cout - 1) * self.kd + last_ci * self.kk + self.kk <= self.weight.len();
        weights
            && grp.vecs[..grp.nv].iter().all(|&(qy, qx)| {
                last_ci * self.plane + qy * self.w + qx + self.lanes <= dx_len
                    && taps.iter().all(|tap| {
                        let base = qy * self.wp + qx + tap.off;
                        (self.cout - 1) * self.plane_p + base + self.lanes <= self.dyp.len()
                    })
            })
    }

    /// Scalar fused multiply-adds in the same order: any CPU.
    fn tile_portable(&self, r: usize, ci0: usize, grp: &Group, taps: &[Tap], dx: &mut [f32]) {
        for &(qy, qx) in &grp.vecs[..grp.nv] {
            for ci in ci0..ci0 + r {
                for (ti, tap) in taps.iter().enumerate() {
                    let base = qy * self.wp + qx + tap.off;
                    let wi = ci * self.kk + tap.t;
                    let mut acc = [0.0f32; 16];
                    let acc = &mut acc[..self.lanes];
                    for co in 0..self.cout {
                        let wv = self.weight[co * self.kd + wi];
                        let d = &self.dyp[co * self.plane_p + base..][..self.lanes];
                        for (a, &dv) in acc.iter_mut().zip(d) {
                            *a = wv.mul_add(dv, *a);
                        }
                    }
                    let o = ci * self.plane + qy * self.w + qx;
                    for (x, &a) in dx[o..o + self.lanes].iter_mut().zip(&*acc) {
                        *x = if ti == 0 { 0.0 + a } else { *x + a };
                    }
                }
            }
        }
    }
}

/// One tile function for each vector width: `R` channels × `NV` vectors of the width's pixels,
/// `R·NV` chains per tap over `co` in registers, then added into `dx` (the first tap as 0 +
/// value, as added into a zeroed dx). The AVX2 one (8 pixels) holds 12 chains in the 16
/// registers; the AVX-512 one (16 pixels) up to 24 in the 32.
macro_rules! tile_fn {
    ($module:ident, $features:literal, $lanes:literal, $zero:ident, $load:ident, $set1:ident,
     $fma:ident, $add:ident, $store:ident) => {
        #[cfg(target_arch = "x86_64")]
        mod $module {
            use super::{Ctx, Group, Tap};
            use std::arch::x86_64::*;

            #[doc = concat!("`R` channels × `NV` vectors of ", $lanes, " pixels (see `tile_fn`).")]
            ///
            /// # Safety
            #[doc = concat!("The CPU has ", $features, "; every access is inside the slices")]
            /// (checked by the caller for vectors of this width).
            #[target_feature(enable = $features)]
            pub(super) unsafe fn tile<const R: usize, const NV: usize>(
                c: &Ctx,
                ci0: usize,
                grp: &Group,
                taps: &[Tap],
                dx: *mut f32,
            ) {
                let wpt = c.weight.as_ptr();
                let dpt = c.dyp.as_ptr();
                let dxo: [usize; NV] = std::array::from_fn(|v| grp.vecs[v].0 * c.w + grp.vecs[v].1);
                let dyo: [usize; NV] =
                    std::array::from_fn(|v| grp.vecs[v].0 * c.wp + grp.vecs[v].1);
                for (ti, tap) in taps.iter().enumerate() {
                    let mut acc = [[$zero(); NV]; R];
                    // SAFETY (the whole block): inside the bounds the caller checked.
                    unsafe {
                        let wrow = wpt.add(ci0 * c.kk + tap.t);
                        let drow = dpt.add(tap.off);
                        for co in 0..c.cout {
                            let d = drow.add(co * c.plane_p);
                            let mut dv = [$zero(); NV];
                            for (v, x) in dv.iter_mut().enumerate() {
                                *x = $load(d.add(dyo[v]));
                            }
                            let wr = wrow.add(co * c.kd);
                            for (j, row) in acc.iter_mut().enumerate() {
                                let b = $set1(*wr.add(j * c.kk));
                                for (a, &x) in row.iter_mut().zip(&dv) {
                                    *a = $fma(b, x, *a);
                                }
                            }
                        }
                        for (j, row) in acc.iter().enumerate() {
                            for (v, &a) in row.iter().enumerate() {
                                let p = dx.add((ci0 + j) * c.plane + dxo[v]);
                                let before = if ti == 0 { $zero() } else { $load(p) };
                                $store(p, $add(before, a));
                            }
                        }
                    }
                }
            }
        }
    };
}

tile_fn!(
    x86,
    "avx2,fma",
    8,
    _mm256_setzero_ps,
    _mm256_loadu_ps,
    _mm256_set1_ps,
    _mm256_fmadd_ps,
    _mm256_add_ps,
    _mm256_storeu_ps
);
tile_fn!(
    x512,
    "avx512f,avx2,fma",
    16,
    _mm512_setzero_ps,
    _mm512_loadu_ps,
    _mm512_set1_ps,
    _mm512_fmadd_ps,
    _mm512_add_ps,
    _mm512_storeu_ps
);
