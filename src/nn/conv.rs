//! 2-D convolution (PyTorch `nn.Conv2d` semantics) as im2col + GEMM, one image at a time: the
//! forward product, the input gradient's and the weight gradient's all use
//! [`gemm`](super::gemm), whose sum order is fixed by the math on every instruction set. The
//! input gradient of a same-size stride-1 convolution (conv2–6) is computed without its
//! product, as a direct correlation in the same order ([`conv_dx`]), so with
//! the same bits as [`input_grad_by_blocks`].
//!
//! Tensors are row-major `C×H×W` per image. For one image the convolution is the matrix product
//! `out[Cout, Ho·Wo] = W[Cout, K] · col[K, Ho·Wo] + b`, with `K = Cin·k·k` and `col` the im2col
//! matrix: row `(ci·k + ky)·k + kx`, column `p = oy·Wo + ox` holds
//! `x[ci, oy·s − pad + ky, ox·s − pad + kx]` (0 outside the image).
//!
//! A convolution at least 16 outputs wide ([`implicit_im2col`]) never writes its forward
//! im2col matrix: the product reads each row from a zero-padded copy of the input, split into
//! `stride` column phases ([`pad_input`]), where an output-row segment's row is contiguous
//! ([`GemmRows`]), in the same sum order, so with the same bits as [`conv_forward_im2col`]:
//! where a column part is whole output rows 16-lane vectors long, one product reads them all,
//! its columns in segments of a row ([`Seg`]), else one product per output-row segment. A
//! narrower stride-1 convolution (conv6, 8 wide: [`padded_width`]) does without it too: its
//! product runs over the padded width and drops the columns past each output row. The
//! backward pass reads every weight gradient's im2col rows from the same phases in place too
//! ([`GemmARows`], one product per column block, `A`'s columns in segments of a row), except
//! conv1's on the AVX-512 path, which runs over the input channels-last ([`conv_dw`], the same
//! chains).
//!
//! The forward pass splits the output columns of each image into [`FORWARD_PARTS`] fixed parts
//! that run in parallel (so one image uses both cores), except where the caller says the image
//! is one of a batch ([`Split::Whole`]: the images run in parallel instead). Each output's sum
//! is the same whatever the split, so results are bit-identical with 1 or 2 threads and with
//! either split.

use super::conv_dw;
use super::conv_dx;
use super::ftz;
use super::gemm::{AView, Gemm, GemmARows, GemmRows, RowStarts, Seg, current_isa};
use super::transpose::{deinterleave, transpose_into};

/// Number of column parts of the forward GEMM of one image (fixed: results never depend on the
/// thread count).
pub const FORWARD_PARTS: usize = 2;

/// Largest column block of one forward GEMM (keeps the im2col block in L2).
pub const BLOCK: usize = 512;

/// Largest column block of the backward GEMMs. With 512 the col and dcol blocks of the wider
/// layers (K = 288, 576) no longer fit in L2 together. Against 256, in one sitting
/// (`conv*/backward_1thread`): conv1 2–3 % faster, conv3 the same (1.12 ms), conv5 5–6 % slower;
/// 128 was slower on all three (measured when faer computed the weight gradient; with ours,
/// 256 and 512 were within 2 % on every layer). The block fixes the order in which `col2im`
/// adds the overlapping contributions of neighbouring blocks to the input gradient, so
/// changing it changes results in the last bits; the weight gradient's order is the pixels'
/// whatever the block.
pub const BACKWARD_BLOCK: usize = 512;

/// Geometry of one convolution layer.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct ConvGeom {
    pub cin: usize,
    pub h: usize,
    pub w: usize,
    pub cout: usize,
    pub k: usize,
    pub stride: usize,
    pub pad: usize,
    pub ho: usize,
    pub wo: usize,
}

impl ConvGeom {
    /// Geometry with the output size computed as PyTorch does: `(h + 2·pad − k) / stride + 1`.
    pub fn new(
        cin: usize,
        h: usize,
        w: usize,
        cout: usize,
        k: usize,
        stride: usize,
        pad: usize,
    ) -> Self {
        let ho = (h + 2 * pad - k) / stride + 1;
        let wo = (w + 2 * pad - k) / stride + 1;
        ConvGeom {
            cin,
            h,
            w,
            cout,
            k,
            stride,
            pad,
            ho,
            wo,
        }
    }
    /// Rows of the im2col matrix: `Cin·k·k`.
    pub fn kdim(&self) -> usize {
        self.cin * self.k * self.k
    }
    /// Output positions per channel: `Ho·Wo`.
    pub fn hw_out(&self) -> usize {
        self.ho * self.wo
    }
    pub fn in_len(&self) -> usize {
        self.cin * self.h * self.w
    }
    pub fn out_len(&self) -> usize {
        self.cout * self.hw_out()
    }
    /// Column range `[p0, p1)` of forward part `j` of [`FORWARD_PARTS`].
    pub fn part(&self, j: usize) -> (usize, usize) {
        let n = self.hw_out();
        (j * n / FORWARD_PARTS, (j + 1) * n / FORWARD_PARTS)
    }
}

/// Output columns `ox` whose tap `ix = ox·s + shift` falls inside a row of width `w`:
/// `[lo, hi)`, clamped to `[0, wo)`. The same for every output row, so computed once per tap.
fn valid_columns(shift: isize, s: usize, w: usize, wo: usize) -> (usize, usize) {
    let si = s as isize;
    // lo = ⌈−shift / s⌉, hi = ⌊(w − 1 − shift) / s⌋ + 1.
    let lo = (-shift + si - 1).div_euclid(si).clamp(0, wo as isize) as usize;
    let hi = ((w as isize - 1 - shift).div_euclid(si) + 1).clamp(0, wo as isize) as usize;
    (lo, hi.max(lo))
}

/// Calls `f(offset, oy, ox0, ox1)` for each output-row segment of the columns `[p0, p1)`:
/// output row `oy`, columns `ox0..ox1`, starting at `offset` within the block.
#[inline(always)]
fn for_each_segment(
    wo: usize,
    p0: usize,
    p1: usize,
    mut f: impl FnMut(usize, usize, usize, usize),
) {
    let (mut oy, mut ox0) = (p0 / wo, p0 % wo);
    let n = p1 - p0;
    let mut off = 0;
    while off < n {
        let ox1 = wo.min(ox0 + (n - off));
        f(off, oy, ox0, ox1);
        off += ox1 - ox0;
        ox0 = 0;
        oy += 1;
    }
}

/// Row stride of an im2col block of `n` columns: for blocks of at least 64 columns, `n` plus
/// [`COL_PAD`], so that the rows of a block whose width is a power of two do not all map to the
/// same few L1 cache sets (with a 2 KiB stride, only 2 of 64 sets are used). Narrow blocks stay
/// dense: they fit in L1 anyway.
pub fn col_ld(n: usize) -> usize {
    if n >= 64 { n + COL_PAD } else { n }
}

/// Padding of an im2col row (floats; one 64-byte cache line).
pub const COL_PAD: usize = 16;

/// im2col for output columns `[p0, p1)`: fills `col` (row-major `[K, p1 − p0]`, row stride
/// [`col_ld`]`(p1 − p0)`) from the image `x` (`Cin×H×W`).
pub fn im2col(x: &[f32], g: &ConvGeom, p0: usize, p1: usize, col: &mut [f32]) {
    let n = p1 - p0;
    let ld = col_ld(n);
    let (k, s, pad) = (g.k, g.stride, g.pad as isize);
    debug_assert!(x.len() >= g.in_len() && col.len() >= g.kdim() * ld);
    for ci in 0..g.cin {
        let plane = &x[ci * g.h * g.w..(ci + 1) * g.h * g.w];
        for ky in 0..k {
            for kx in 0..k {
                let r = (ci * k + ky) * k + kx;
                let row = &mut col[r * ld..r * ld + n];
                let shift = kx as isize - pad; // ix = ox·s + shift
                let (lo, hi) = valid_columns(shift, s, g.w, g.wo);
                if s == 1 && g.wo == g.w {
                    same_size_tap(
                        plane,
                        g,
                        (ky as isize - pad) * g.w as isize + shift,
                        lo,
                        hi,
                        p0,
                        row,
                    );
                    continue;
                }
                for_each_segment(g.wo, p0, p1, |off, oy, ox0, ox1| {
                    let dst = &mut row[off..off + (ox1 - ox0)];
                    let iy = (oy * s + ky) as isize - pad;
                    if iy < 0 || iy >= g.h as isize {
                        dst.fill(0.0);
                        return;
                    }
                    let xrow = &plane[iy as usize * g.w..(iy as usize + 1) * g.w];
                    let a = lo.clamp(ox0, ox1);
                    let b = hi.clamp(ox0, ox1).max(a);
                    dst[..a - ox0].fill(0.0);
                    dst[b - ox0..].fill(0.0);
                    if b > a {
                        let src0 = ((a * s) as isize + shift) as usize;
                        let dst = &mut dst[a - ox0..b - ox0];
                        let cnt = dst.len();
                        let src = &xrow[src0..src0 + (cnt - 1) * s + 1];
                        match s {
                            1 => dst.copy_from_slice(src),
                            2 => {
                                // Pairs (even, odd); the last tap may lack its odd partner.
                                let (pairs, last) = src.split_at(cnt - 1 + (cnt - 1));
                                let (body, tail) = dst.split_at_mut(cnt - 1);
                                for (d, pair) in body.iter_mut().zip(pairs.chunks_exact(2)) {
                                    *d = pair[0];
                                }
                                tail[0] = last[0];
                            }
                            _ => {
                                for (d, chunk) in dst.iter_mut().zip(src.chunks(s)) {
                                    *d = chunk[0];
                                }
                            }
                        }
                    }
                });
            }
        }
    }
}

/// One im2col row for a stride-1 convolution whose output has the input's width: output `p`
/// reads `plane[p + delta]`, one contiguous copy, after which the taps that wrapped around a
/// row edge (columns outside `[lo, hi)`) are zeroed. An element whose source index is inside
/// the plane and whose column is valid has a valid source row, so the rest is zero.
fn same_size_tap(
    plane: &[f32],
    g: &ConvGeom,
    delta: isize,
    lo: usize,
    hi: usize,
    p0: usize,
    row: &mut [f32],
) {
    let n = row.len();
    let p1 = p0 + n;
    let len = (g.h * g.w) as isize;
    let a = (-delta).clamp(p0 as isize, p1 as isize) as usize;
    let b = (len - delta).clamp(p0 as isize, p1 as isize) as usize;
    let b = b.max(a);
    row[..a - p0].fill(0.0);
    if b > a {
        let src0 = (a as isize + delta) as usize;
        row[a - p0..b - p0].copy_from_slice(&plane[src0..src0 + (b - a)]);
    }
    row[b - p0..].fill(0.0);
    if lo > 0 || hi < g.wo {
        zero_wrapped(row, g.wo, p0, lo, hi);
    }
}

/// Zeroes the entries of `row` (output columns `[p0, p0 + row.len())`) whose column within
/// its output row, `p mod wo`, lies outside `[lo, hi)`.
fn zero_wrapped(row: &mut [f32], wo: usize, p0: usize, lo: usize, hi: usize) {
    let p1 = p0 + row.len();
    let mut base = p0 / wo * wo; // first output row touching the block
    while base < p1 {
        for ox in (0..lo).chain(hi..wo) {
            let p = base + ox;
            if p >= p0 && p < p1 {
                row[p - p0] = 0.0;
            }
        }
        base += wo;
    }
}

/// col2im, the adjoint of [`im2col`] over all columns: `dx = scatter(dcol)`; overwrites `dx`
/// (`Cin×H×W`). `dcol` is row-major `[K, Ho·Wo]` with row stride [`col_ld`]`(Ho·Wo)`.
pub fn col2im(dcol: &[f32], g: &ConvGeom, dx: &mut [f32]) {
    dx[..g.in_len()].fill(0.0);
    col2im_add(dcol, g, 0, g.hw_out(), dx);
}

/// Adjoint of [`im2col`] for output columns `[p0, p1)`: adds the scattered `dcol` (row-major
/// `[K, p1 − p0]`, row stride [`col_ld`]`(p1 − p0)`) into `dx` (`Cin×H×W`).
pub fn col2im_add(dcol: &[f32], g: &ConvGeom, p0: usize, p1: usize, dx: &mut [f32]) {
    let n = p1 - p0;
    let ld = col_ld(n);
    let (k, s, pad) = (g.k, g.stride, g.pad as isize);
    for ci in 0..g.cin {
        let plane = &mut dx[ci * g.h * g.w..(ci + 1) * g.h * g.w];
        for ky in 0..k {
            for kx in 0..k {
                let r = (ci * k + ky) * k + kx;
                let row = &dcol[r * ld..r * ld + n];
                let shift = kx as isize - pad;
                let (lo, hi) = valid_columns(shift, s, g.w, g.wo);
                for_each_segment(g.wo, p0, p1, |off, oy, ox0, ox1| {
                    let iy = (oy * s + ky) as isize - pad;
                    let (a, b) = (lo.clamp(ox0, ox1), hi.clamp(ox0, ox1));
                    if iy < 0 || iy >= g.h as isize || b <= a {
                        return;
                    }
                    let xrow = &mut plane[iy as usize * g.w..(iy as usize + 1) * g.w];
                    let vals = &row[off + (a - ox0)..off + (b - ox0)];
                    let d0 = ((a * s) as isize + shift) as usize;
                    let dst = &mut xrow[d0..d0 + (vals.len() - 1) * s + 1];
                    if s == 1 {
                        for (d, v) in dst.iter_mut().zip(vals) {
                            *d += v;
                        }
                    } else {
                        for (chunk, v) in dst.chunks_mut(s).zip(vals) {
                            chunk[0] += v;
                        }
                    }
                });
            }
        }
    }
}

/// [`col2im_add`] that may overwrite `dcol`. For stride-1 convolutions whose output has the
/// input's width, output `p` of tap `r` adds into `plane[p + delta]`: the taps that wrapped
/// around a row edge are zeroed in `dcol` (adding 0 changes nothing), then each row is one
/// contiguous add.
fn col2im_add_scratch(dcol: &mut [f32], g: &ConvGeom, p0: usize, p1: usize, dx: &mut [f32]) {
    if !(g.stride == 1 && g.wo == g.w) {
        return col2im_add(dcol, g, p0, p1, dx);
    }
    let n = p1 - p0;
    let ld = col_ld(n);
    let (k, pad) = (g.k, g.pad as isize);
    let len = (g.h * g.w) as isize;
    for ci in 0..g.cin {
        let plane = &mut dx[ci * g.h * g.w..(ci + 1) * g.h * g.w];
        for ky in 0..k {
            for kx in 0..k {
                let r = (ci * k + ky) * k + kx;
                let row = &mut dcol[r * ld..r * ld + n];
                let shift = kx as isize - pad;
                let (lo, hi) = valid_columns(shift, 1, g.w, g.wo);
                if lo > 0 || hi < g.wo {
                    zero_wrapped(row, g.wo, p0, lo, hi);
                }
                let delta = (ky as isize - pad) * g.w as isize + shift;
                let a = (-delta).clamp(p0 as isize, p1 as isize) as usize;
                let b = ((len - delta).clamp(p0 as isize, p1 as isize) as usize).max(a);
                if b > a {
                    let d0 = (a as isize + delta) as usize;
                    for (d, v) in plane[d0..d0 + (b - a)].iter_mut().zip(&row[a - p0..b - p0]) {
                        *d += v;
                    }
                }
            }
        }
    }
}

/// A raw pointer that may cross threads; used only where the two users touch disjoint elements.
#[derive(Clone, Copy)]
struct SendPtr(*mut f32);
unsafe impl Send for SendPtr {}
unsafe impl Sync for SendPtr {}

impl SendPtr {
    /// The pointer (a method, so closures capture the whole `Send` wrapper).
    fn get(self) -> *mut f32 {
        self.0
    }
}

/// How [`conv_forward`] divides one image's output: no output's bits depend on it.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Split {
    /// In [`FORWARD_PARTS`] fixed parts, run in parallel: a lone image uses both cores.
    Parts,
    /// The padded-width path ([`padded_width`], conv6) as one product over all output rows: for
    /// an image of a batch, whose images run in parallel instead. Two parts of 4 rows of conv6
    /// compute 38 columns each, a 32-wide tile and a 16-lane one for 6; one product computes 78
    /// (64 and 14), so fewer lanes are wasted. The other paths split as with `Parts`.
    Whole,
}

/// Forward pass of one image: `out = W · im2col(x) + b`, then `max(·, 0)` if `relu`.
///
/// Shapes: `x` `Cin×H×W`, `weight` `[Cout, Cin, k, k]`, `bias` `[Cout]`, `out` `Cout×Ho×Wo`.
/// `cols` is scratch of at least [`scratch_len`]`(g).0` floats each. The two column parts
/// ([`ConvGeom::part`]) run in parallel ([`ftz::join`]), or the padded-width path's rows as one
/// product with [`Split::Whole`]. Where [`implicit_im2col`] holds,
/// the input is copied once, zero-padded, into `cols[0]` and the products read their im2col rows
/// from it in place ([`GemmRows`]); else [`conv_forward_im2col`]. Both give the same bits: each
/// output is `fma` over the same `(ci, ky, kx)` order from the bias.
#[allow(clippy::too_many_arguments)]
pub fn conv_forward(
    x: &[f32],
    weight: &[f32],
    bias: &[f32],
    g: &ConvGeom,
    cols: &mut [Vec<f32>; FORWARD_PARTS],
    out: &mut [f32],
    relu: bool,
    split: Split,
) {
    if padded_width(g) {
        return conv_forward_padded_width(x, weight, bias, g, cols, out, relu, split);
    }
    if !implicit_im2col(g) {
        return conv_forward_im2col(x, weight, bias, g, cols, out, relu);
    }
    let (hw, kd) = (g.hw_out(), g.kdim());
    assert!(out.len() >= g.out_len() && weight.len() >= g.cout * kd && bias.len() >= g.cout);
    let padded = &mut cols[0][..padded_len(g)];
    pad_input(x, g, padded);
    let padded = &*padded;
    let row_step = g.stride * phase_width(g);
    let base = SendPtr(out.as_mut_ptr());
    let run = |j: usize| {
        let (q0, q1) = g.part(j);
        let base = base.get();
        OFFSETS.with(|offs| {
            let mut offs = offs.borrow_mut();
            let offs = offs.of(g);
            let product = |b0: usize, cols: Seg, n: usize| {
                padded_product(g, weight, bias, &padded[b0..], offs, cols, n, hw, relu)
            };
            if q0.is_multiple_of(g.wo) && q1.is_multiple_of(g.wo) && g.wo.is_multiple_of(16) {
                // The part's whole output rows as one product: B's columns in segments of `wo`
                // pixels, a padded row apart, so its tiles span output rows.
                let p = product((q0 / g.wo) * row_step, Seg::new(g.wo, row_step), q1 - q0);
                // SAFETY: this product only writes columns [q0, q1) of each of the Cout rows of
                // `out` (row stride hw, at least Cout·hw long: asserted above); the parts'
                // column ranges are disjoint, and `out` is exclusively borrowed during the join.
                unsafe { p.run_raw(base.add(q0)) };
                return;
            }
            // One product per output-row segment: its im2col rows are contiguous in `padded`.
            for_each_segment(g.wo, q0, q1, |_, oy, ox0, ox1| {
                let p = product(oy * row_step + ox0, Seg::WHOLE, ox1 - ox0);
                // SAFETY: this segment only writes columns [oy·wo + ox0, oy·wo + ox1) of each
                // of the Cout rows of `out` (as above).
                unsafe { p.run_raw(base.add(oy * g.wo + ox0)) };
            });
        });
    };
    ftz::join(|| run(0), || run(1));
}

/// Whether [`conv_forward`] reads the im2col matrix in place from the zero-padded phases of the
/// input ([`pad_input`], where each im2col row of an output-row segment is contiguous): outputs
/// at least 16 wide (one 16-column tile of the product per segment at least; narrower rows, as
/// conv6's 8, keep the wider tiles of an explicit block).
pub fn implicit_im2col(g: &ConvGeom) -> bool {
    g.wo >= 16
}

/// The forward product `W · B + b` over `n` columns of `B` whose rows start at `offs` in `b`
/// (the zero-padded input from a part's first output), laid out by `cols`, into a `C` of row
/// stride `ldc`: the product of [`conv_forward`]'s implicit and padded-width paths.
#[allow(clippy::too_many_arguments)]
fn padded_product<'a>(
    g: &ConvGeom,
    weight: &'a [f32],
    bias: &'a [f32],
    b: &'a [f32],
    offs: &'a RowStarts,
    cols: Seg,
    n: usize,
    ldc: usize,
    relu: bool,
) -> GemmRows<'a> {
    let kd = g.kdim();
    GemmRows {
        m: g.cout,
        n,
        k: kd,
        a: AView {
            data: weight,
            rs: kd,
            cs: 1,
        },
        b,
        offs,
        cols,
        ldc,
        init: &bias[..g.cout],
        relu,
        accumulate: false,
    }
}

/// Whether [`conv_forward`] computes the convolution over the padded width (each part one
/// product over consecutive output rows of the padded input, the columns past each output row
/// dropped): stride 1 and outputs narrower than [`implicit_im2col`]'s 16 (conv6's 8), where an
/// output-row segment is too short for a product of its own.
pub fn padded_width(g: &ConvGeom) -> bool {
    g.stride == 1 && !implicit_im2col(g)
}

/// Output rows of each of [`conv_forward_padded_width`]'s parts under `split`, and the columns
/// its product computes for a part of that many rows: `(rows − 1)·Wp + Wo`, `Wp` the padded
/// width.
fn padded_width_part(g: &ConvGeom, split: Split) -> (usize, usize) {
    // `ho` is at least 1 (ConvGeom::new), so is `rows`.
    let rows = match split {
        Split::Parts => g.ho.div_ceil(FORWARD_PARTS),
        Split::Whole => g.ho,
    };
    (rows, (rows - 1) * phase_width(g) + g.wo)
}

/// [`conv_forward`] of a stride-1 convolution narrower than 16 outputs ([`padded_width`]),
/// without an im2col matrix: the input is copied once, zero-padded, into `cols[0]`, and each of
/// the [`FORWARD_PARTS`] parts (consecutive output rows `[r0, r1)`, in parallel; with
/// [`Split::Whole`], one part of all the rows) is one product
/// whose `B` columns run over the padded width, `p' = (oy − r0)·Wp + ox`: there the im2col row
/// `(ci, ky, kx)` is contiguous from output row `r0`'s start (it reads the padded input at
/// `(oy + ky, ox + kx)`). The `Wp − Wo` columns past each output row's end are computed and
/// dropped: the product writes into `cols[1]`, and each row's first `Wo` columns are copied to
/// `out`. Each output is `fma` over the same `(ci, ky, kx)` order from the bias as by
/// [`conv_forward_im2col`], so the bits are the same (`tests/nn_kernels.rs`).
#[allow(clippy::too_many_arguments)]
fn conv_forward_padded_width(
    x: &[f32],
    weight: &[f32],
    bias: &[f32],
    g: &ConvGeom,
    cols: &mut [Vec<f32>; FORWARD_PARTS],
    out: &mut [f32],
    relu: bool,
    split: Split,
) {
    let (hw, kd, wp) = (g.hw_out(), g.kdim(), phase_width(g));
    assert!(out.len() >= g.out_len() && weight.len() >= g.cout * kd && bias.len() >= g.cout);
    let [c0, c1] = cols;
    let padded = &mut c0[..padded_len(g)];
    pad_input(x, g, padded);
    let padded = &*padded;
    let (rows, ldt) = padded_width_part(g, split);
    let (t0, t1) = c1[..2 * g.cout * ldt].split_at_mut(g.cout * ldt);
    let base = SendPtr(out.as_mut_ptr());
    let run = |j: usize, tmp: &mut [f32]| {
        let (r0, r1) = ((j * rows).min(g.ho), ((j + 1) * rows).min(g.ho));
        if r0 == r1 {
            return;
        }
        let base = base.get();
        OFFSETS.with(|offs| {
            let (b, n) = (&padded[r0 * wp..], (r1 - r0 - 1) * wp + g.wo);
            padded_product(
                g,
                weight,
                bias,
                b,
                offs.borrow_mut().of(g),
                Seg::WHOLE,
                n,
                ldt,
                relu,
            )
            .run(tmp);
        });
        for co in 0..g.cout {
            for oy in r0..r1 {
                let src = &tmp[co * ldt + (oy - r0) * wp..][..g.wo];
                // SAFETY: row `co`, output row `oy` of `out` (at least Cout·hw long: asserted
                // above); the parts' output rows are disjoint, and `out` is exclusively
                // borrowed during the join. By `copy`: a `memcpy` call per row of 8 floats
                // cost more than the row.
                let dst =
                    unsafe { std::slice::from_raw_parts_mut(base.add(co * hw + oy * g.wo), g.wo) };
                copy(dst, src);
            }
        }
    };
    match split {
        Split::Parts => {
            ftz::join(|| run(0, t0), || run(1, t1));
        }
        Split::Whole => run(0, t0),
    }
}

/// Width of each column phase of [`pad_input`]: `⌈(W + 2·pad) / stride⌉`.
pub fn phase_width(g: &ConvGeom) -> usize {
    (g.w + 2 * g.pad).div_ceil(g.stride)
}

/// Length of [`pad_input`]'s output: `Cin · stride` planes of `(H + 2·pad) × `[`phase_width`].
pub fn padded_len(g: &ConvGeom) -> usize {
    g.cin * g.stride * (g.h + 2 * g.pad) * phase_width(g)
}

/// Where im2col row `(ci, ky, kx)` (in row order) starts in [`pad_input`]'s output for output
/// row 0, column 0: plane `(ci, kx mod s)`, row `ky`, column `⌊kx / s⌋`. Output row `oy`,
/// column `ox` of that row is `stride · `[`phase_width`]` · oy + ox` further on.
pub fn implicit_offsets(g: &ConvGeom, offs: &mut Vec<usize>) {
    let (s, wq) = (g.stride, phase_width(g));
    let plane = (g.h + 2 * g.pad) * wq;
    offs.clear();
    for ci in 0..g.cin {
        for ky in 0..g.k {
            for kx in 0..g.k {
                offs.push((ci * s + kx % s) * plane + ky * wq + kx / s);
            }
        }
    }
}

/// The im2col row starts ([`implicit_offsets`]) of the geometries asked for lately, computed
/// once per geometry rather than once per call: the network's layers take turns on each thread,
/// so it keeps up to [`GeomOffsets::KEEP`] of them (the oldest goes first).
#[derive(Default)]
pub struct GeomOffsets {
    tables: Vec<(ConvGeom, RowStarts)>,
}

impl GeomOffsets {
    /// Geometries kept (the paper's network has six convolutions).
    pub const KEEP: usize = 8;

    /// [`implicit_offsets`]`(g)`, as a row-start table.
    pub fn of(&mut self, g: &ConvGeom) -> &RowStarts {
        let i = match self.tables.iter().position(|(h, _)| h == g) {
            Some(i) => i,
            None => {
                if self.tables.len() == Self::KEEP {
                    self.tables.remove(0);
                }
                let mut starts = RowStarts::default();
                starts.refill(|v| implicit_offsets(g, v));
                self.tables.push((*g, starts));
                self.tables.len() - 1
            }
        };
        &self.tables[i].1
    }
}

thread_local! {
    /// The im2col row starts of [`conv_forward`]'s implicit path (reused: no allocation per call).
    static OFFSETS: std::cell::RefCell<GeomOffsets> = std::cell::RefCell::new(GeomOffsets::default());
}

/// Copies `x` (`Cin×H×W`) into `dst` ([`padded_len`] floats) as the input with a border of `p`
/// zeros, `(H+2p)×(W+2p)` per channel, split into `s = stride` column phases: plane `(ci, q)`
/// (at `(ci·s + q)·(H+2p)·wq`, `wq` = [`phase_width`]) holds padded column `s·j + q` at `j`
/// (0 past the padded width). With stride 1 that is the padded input itself.
pub fn pad_input(x: &[f32], g: &ConvGeom, dst: &mut [f32]) {
    if g.stride == 2 {
        return pad_input_stride2(x, g, dst);
    }
    if g.stride > 2 {
        return pad_input_phases(x, g, dst);
    }
    let (h, w, p) = (g.h, g.w, g.pad);
    let (hp, wp) = (h + 2 * p, w + 2 * p);
    // Every float written once, by inline stores: a `memcpy` or `memset` call per row (rows of
    // 8–32 floats, borders of 1 or 2) cost more than the copy itself.
    let dst = &mut dst[..g.cin * hp * wp];
    for (ci, plane) in dst.chunks_exact_mut(hp * wp).enumerate() {
        let src = &x[ci * h * w..(ci + 1) * h * w];
        let (top, rest) = plane.split_at_mut(p * wp);
        zero(top);
        for (y, row) in src.chunks_exact(w).enumerate() {
            let d = &mut rest[y * wp..(y + 1) * wp];
            zero(&mut d[..p]);
            copy(&mut d[p..p + w], row);
            zero(&mut d[p + w..]);
        }
        zero(&mut rest[h * wp..]);
    }
}

/// `dst = src` (equal lengths) by inline stores that LLVM cannot turn into a `memcpy` call (it
/// does, for a length it cannot see), which for rows of 8–32 floats and borders of 1–2 cost
/// more than the copy: on x86-64 one 4-float SSE store of inline assembly at a time ([`store4`];
/// a volatile `[f32; 16]` compiled to 16 scalar stores, a volatile unaligned vector to a trip
/// through the stack), the last 1–3 floats, and every float elsewhere, as volatile stores.
#[inline]
fn copy(dst: &mut [f32], src: &[f32]) {
    assert_eq!(dst.len(), src.len());
    let (mut d, mut s) = (dst.chunks_exact_mut(4), src.chunks_exact(4));
    for (a, b) in (&mut d).zip(&mut s) {
        #[cfg(target_arch = "x86_64")]
        // SAFETY: `a` and `b` are 4 floats, `a` exclusively borrowed; SSE is x86-64's baseline.
        unsafe {
            store4(a, std::arch::x86_64::_mm_loadu_ps(b.as_ptr()))
        }
        #[cfg(not(target_arch = "x86_64"))]
        for (x, y) in a.iter_mut().zip(b) {
            // SAFETY: a valid, exclusively borrowed float.
            unsafe { std::ptr::write_volatile(x, *y) };
        }
    }
    for (a, b) in d.into_remainder().iter_mut().zip(s.remainder()) {
        // SAFETY: a valid, exclusively borrowed float.
        unsafe { std::ptr::write_volatile(a, *b) };
    }
}

/// `dst = 0` by inline stores (volatile, as in [`copy`], so no `memset` call).
#[inline]
fn zero(dst: &mut [f32]) {
    let mut d = dst.chunks_exact_mut(4);
    for a in &mut d {
        #[cfg(target_arch = "x86_64")]
        // SAFETY: `a` is 4 floats, exclusively borrowed.
        unsafe {
            store4(a, std::arch::x86_64::_mm_setzero_ps())
        }
        #[cfg(not(target_arch = "x86_64"))]
        for x in a.iter_mut() {
            // SAFETY: a valid, exclusively borrowed float.
            unsafe { std::ptr::write_volatile(x, 0.0) };
        }
    }
    for a in d.into_remainder() {
        // SAFETY: a valid, exclusively borrowed float.
        unsafe { std::ptr::write_volatile(a, 0.0) };
    }
}

/// Stores `v` into the 4 floats of `a` by one unaligned SSE store (`movups`), written as inline
/// assembly, which LLVM cannot merge into a `memcpy` or `memset` call ([`copy`]).
///
/// # Safety
/// `a` must be 4 floats long.
#[cfg(target_arch = "x86_64")]
#[inline(always)]
unsafe fn store4(a: &mut [f32], v: std::arch::x86_64::__m128) {
    debug_assert_eq!(a.len(), 4);
    // SAFETY: `a` is 4 valid, exclusively borrowed floats; `movups` needs no alignment, and SSE
    // is x86-64's baseline.
    unsafe {
        std::arch::asm!(
            "movups xmmword ptr [{p}], {v}",
            p = in(reg) a.as_mut_ptr(),
            v = in(xmm_reg) v,
            options(nostack, preserves_flags),
        )
    };
}

/// [`pad_input`] for `stride > 2` (`tests/nn_kernels.rs` checks every stride against the
/// formula).
fn pad_input_phases(x: &[f32], g: &ConvGeom, dst: &mut [f32]) {
    let (h, w, p, s) = (g.h, g.w, g.pad, g.stride);
    let (hp, wq) = (h + 2 * p, phase_width(g));
    for (pi, plane) in dst[..padded_len(g)].chunks_exact_mut(hp * wq).enumerate() {
        let (ci, q) = (pi / s, pi % s);
        let src = &x[ci * h * w..(ci + 1) * h * w];
        plane[..p * wq].fill(0.0);
        plane[(p + h) * wq..].fill(0.0);
        // Phase columns j whose padded column s·j + q is an input column: p ≤ s·j + q < p + w.
        let j0 = p.saturating_sub(q).div_ceil(s).min(wq);
        let j1 = (p + w).saturating_sub(q).div_ceil(s).clamp(j0, wq);
        for (y, row) in src.chunks_exact(w).enumerate() {
            let d = &mut plane[(p + y) * wq..(p + y + 1) * wq];
            d[..j0].fill(0.0);
            let first = s * j0 + q - p; // input column of phase column j0
            for (o, v) in d[j0..j1].iter_mut().zip(row[first..].iter().step_by(s)) {
                *o = *v;
            }
            d[j1..].fill(0.0);
        }
    }
}

/// [`pad_input_phases`] for stride 2: each input row's column pairs are split with
/// [`deinterleave`] straight into its two phase rows (the same values).
fn pad_input_stride2(x: &[f32], g: &ConvGeom, dst: &mut [f32]) {
    let (h, w, p) = (g.h, g.w, g.pad);
    let (hp, wq) = (h + 2 * p, phase_width(g));
    let plane = hp * wq;
    // Input column c is padded column c + p: phase (c + p) mod 2, column ⌊(c + p) / 2⌋. The
    // even input columns go to phase p mod 2 from column ⌊p/2⌋, the odd ones to the other
    // phase from ⌊(p + 1)/2⌋.
    let (pe, je, jo) = (p % 2, p / 2, p.div_ceil(2));
    let pairs = w / 2;
    // Zeros by inline stores, as in [`pad_input`]: the borders are 1–2 floats a row, where a
    // `memset` call costs more than the stores.
    for ci in 0..g.cin {
        let planes = &mut dst[2 * ci * plane..2 * (ci + 1) * plane];
        let (first, second) = planes.split_at_mut(plane);
        let (even_plane, odd_plane) = if pe == 0 {
            (first, second)
        } else {
            (second, first)
        };
        zero(&mut even_plane[..p * wq]);
        zero(&mut even_plane[(p + h) * wq..]);
        zero(&mut odd_plane[..p * wq]);
        zero(&mut odd_plane[(p + h) * wq..]);
        let src = &x[ci * h * w..(ci + 1) * h * w];
        for (y, row) in src.chunks_exact(w).enumerate() {
            let de = &mut even_plane[(p + y) * wq..(p + y + 1) * wq];
            let dodd = &mut odd_plane[(p + y) * wq..(p + y + 1) * wq];
            // Even columns: ⌈w/2⌉ of them; odd: ⌊w/2⌋.
            let (ne, no) = (w.div_ceil(2), pairs);
            zero(&mut de[..je]);
            zero(&mut de[je + ne..]);
            zero(&mut dodd[..jo]);
            zero(&mut dodd[jo + no..]);
            deinterleave(
                &row[..2 * pairs],
                &mut de[je..je + pairs],
                &mut dodd[jo..jo + pairs],
            );
            if w % 2 == 1 {
                de[je + pairs] = row[w - 1];
            }
        }
    }
}

/// [`conv_forward`] through an explicit im2col block per column block, for every geometry: the
/// path of the convolutions [`implicit_im2col`] excludes, and the reference the implicit path
/// is tested against bit for bit (`out = W · im2col(x) + b`, then `max(·, 0)` if `relu`).
///
/// Shapes: `x` `Cin×H×W`, `weight` `[Cout, Cin, k, k]`, `bias` `[Cout]`, `out` `Cout×Ho×Wo`.
/// `cols[j]` is the im2col scratch of part `j` (at least `K · part_len` floats). The parts run
/// in parallel ([`ftz::join`]).
pub fn conv_forward_im2col(
    x: &[f32],
    weight: &[f32],
    bias: &[f32],
    g: &ConvGeom,
    cols: &mut [Vec<f32>; FORWARD_PARTS],
    out: &mut [f32],
    relu: bool,
) {
    let hw = g.hw_out();
    assert!(out.len() >= g.out_len() && weight.len() >= g.cout * g.kdim() && bias.len() >= g.cout);
    let base = SendPtr(out.as_mut_ptr());
    let [c0, c1] = cols;
    let run = |j: usize, col: &mut Vec<f32>| {
        let (q0, q1) = g.part(j);
        let base = base.get();
        // Column blocks of at most BLOCK outputs keep the im2col block in cache.
        let mut p0 = q0;
        while p0 < q1 {
            let p1 = q1.min(p0 + BLOCK);
            let n = p1 - p0;
            im2col(x, g, p0, p1, col);
            let product = Gemm {
                m: g.cout,
                n,
                k: g.kdim(),
                a: AView {
                    data: weight,
                    rs: g.kdim(),
                    cs: 1,
                },
                b: col,
                ldb: col_ld(n),
                ldc: hw,
                init: &bias[..g.cout],
                relu,
                accumulate: false,
            };
            // SAFETY: this block only writes columns [p0, p1) of each of the Cout rows of
            // `out` (row stride hw), which is at least Cout·hw long (asserted above); the parts'
            // column ranges are disjoint, and `out` is exclusively borrowed during the join.
            unsafe { product.run_raw(base.add(p0)) };
            p0 = p1;
        }
    };
    ftz::join(|| run(0, c0), || run(1, c1));
}

/// Scratch sizes for one conv layer: each forward buffer of [`conv_forward`] (and of
/// [`conv_forward_im2col`]), and the im2col block of [`conv_backward`].
pub fn scratch_len(g: &ConvGeom) -> (usize, usize) {
    let part = (0..FORWARD_PARTS)
        .map(|j| g.part(j))
        .map(|(a, b)| (b - a).min(BLOCK))
        .max()
        .unwrap_or(0);
    let full = g.hw_out().min(BACKWARD_BLOCK);
    // The implicit path needs the padded input in the first buffer instead; the explicit one
    // (also [`conv_forward_im2col`]'s, which tests call on every geometry) its blocks.
    let padded = padded_len(g);
    let explicit = g.kdim() * col_ld(part);
    let forward = if implicit_im2col(g) {
        explicit.max(padded)
    } else if padded_width(g) {
        // The padded input in the first buffer, the two parts' products (or, whole, two
        // products' room) in the second.
        let widest = padded_width_part(g, Split::Parts)
            .1
            .max(padded_width_part(g, Split::Whole).1);
        explicit.max(padded).max(FORWARD_PARTS * g.cout * widest)
    } else {
        explicit
    };
    (forward, g.kdim() * col_ld(full))
}

/// Backward pass of one image.
///
/// `dy` (`Cout×Ho×Wo`) is the gradient with respect to the layer output; if `relu_out` is given
/// (the fused ReLU's output `y`), `dy` is first masked in place by `y > 0`. Accumulates the
/// weight gradient into `dweight_t`, **transposed and padded**: `dweight_t[kk·cp + co]` is
/// `∂/∂W[co, kk]`, with `cp = `[`dw_ld`]`(Cout)` and `kk = (ci·k + ky)·k + kx`, `K × cp` floats
/// whose padding columns must be 0 (they stay 0; [`weight_grad_to_t`] and [`weight_grad_from_t`]
/// convert). Each element is one fma chain from its current value over the pixels `p = 0, 1, …`
/// in order, so a caller that keeps `dweight_t` over several images (as the network does over
/// a group's) gets one chain over all their pixels (computed by [`conv_dw::weight_grad`] where
/// it applies, conv1 on the AVX-512 path: the same chains). Also accumulates `dbias += Σ_p dy`
/// (each channel in [`mask_and_sum`]'s order, four channels at a time) and, if
/// `dx` is given, overwrites it with the input gradient `col2im(Wᵀ · dy)` in the order of
/// [`input_grad_by_blocks`] (computed by [`conv_dx::input_grad`] where it applies, the same
/// bits). `col` and `dcol` are scratch of at least `K · min(Ho·Wo, BACKWARD_BLOCK)` floats
/// ([`scratch_len`]).
#[allow(clippy::too_many_arguments)]
pub fn conv_backward(
    x: &[f32],
    weight: &[f32],
    g: &ConvGeom,
    relu_out: Option<&[f32]>,
    dy: &mut [f32],
    col: &mut [f32],
    dcol: &mut [f32],
    dweight_t: &mut [f32],
    dbias: &mut [f32],
    dx: Option<&mut [f32]>,
) {
    let (hw, kd) = (g.hw_out(), g.kdim());
    let cp = dw_ld(g.cout);
    let dy = &mut dy[..g.out_len()];
    // ReLU mask and bias gradient in one pass over each output channel.
    mask_and_sum_channels(dy, relu_out, hw, &mut dbias[..g.cout]);
    // Column blocks of at most BACKWARD_BLOCK outputs keep col in cache; the weight gradient's
    // chains continue from block to block, so its sums run over the pixels in order. The input
    // gradient follows, for the whole image.
    // The weight-gradient product reads its im2col rows in place from the input's zero-padded
    // phases ([`GemmARows`]): a block that starts at an output row's start as one product whose
    // `A` columns run over its whole output rows ([`Seg`]: `wo` pixels, a padded row apart);
    // else one product per output-row segment (strided layers) or `im2col`'s row copies.
    BACKWARD_SCRATCH.with(|scratch| {
        let (dyt, padded, offs) = &mut *scratch.borrow_mut();
        if conv_dw::applies(g, current_isa()) {
            // conv1 on the AVX-512 path: the same chains over the input channels-last.
            grow(padded, conv_dw::hwc_len(g));
            conv_dw::pad_hwc(x, g, padded);
            conv_dw::weight_grad(g, padded, dy, &mut dweight_t[..kd * cp], cp);
            if let Some(dx) = dx {
                // Neither input-gradient path reads the padded input (`padded` is scratch).
                input_grad(weight, g, dy, padded, dcol, dx);
            }
            return;
        }
        grow(dyt, BACKWARD_BLOCK.min(hw) * cp);
        grow(padded, padded_len(g));
        pad_input(x, g, padded);
        let row_step = g.stride * phase_width(g);
        let (xp, xoffs) = (&padded[..], offs.of(g));
        let mut p0 = 0;
        while p0 < hw {
            let p1 = hw.min(p0 + BACKWARD_BLOCK);
            let n = p1 - p0;
            // dyᵀ of the block (n × cp): the B of the weight-gradient product.
            transpose_into(&dy[p0..], g.cout, n, hw, dyt, cp);
            // dWᵀ += col · dyᵀ: each element's fma chain runs over the pixels in order.
            let product = |a0: usize, a_cols: Seg, off: usize, k: usize| GemmARows {
                m: kd,
                n: cp,
                k,
                a: &xp[a0..],
                a_offs: xoffs,
                a_cols,
                b: &dyt[off * cp..],
                ldb: cp,
                ldc: cp,
                init: &[],
                relu: false,
                accumulate: true,
            };
            if p0.is_multiple_of(g.wo) {
                product((p0 / g.wo) * row_step, Seg::new(g.wo, row_step), 0, n)
                    .run(&mut dweight_t[..kd * cp]);
            } else if g.stride > 1 {
                for_each_segment(g.wo, p0, p1, |off, oy, ox0, ox1| {
                    product(oy * row_step + ox0, Seg::WHOLE, off, ox1 - ox0)
                        .run(&mut dweight_t[..kd * cp]);
                });
            } else {
                im2col(x, g, p0, p1, col);
                Gemm {
                    m: kd,
                    n: cp,
                    k: n,
                    a: AView {
                        data: col,
                        rs: col_ld(n),
                        cs: 1,
                    },
                    b: dyt,
                    ldb: cp,
                    ldc: cp,
                    init: &[],
                    relu: false,
                    accumulate: true,
                }
                .run(&mut dweight_t[..kd * cp]);
            }
            p0 = p1;
        }
        if let Some(dx) = dx {
            input_grad(weight, g, dy, padded, dcol, dx);
        }
    });
}

/// [`conv_backward`]'s input gradient: [`conv_dx::input_grad`] where it applies (the same bits
/// as the product and scatter, without `dcol`), else [`input_grad_by_blocks`].
fn input_grad(
    weight: &[f32],
    g: &ConvGeom,
    dy: &[f32],
    scratch: &mut Vec<f32>,
    dcol: &mut [f32],
    dx: &mut [f32],
) {
    if conv_dx::applies(g) {
        conv_dx::input_grad(weight, g, dy, scratch, dx);
    } else {
        input_grad_by_blocks(weight, g, dy, dcol, dx);
    }
}

/// The input gradient `dx = col2im(Wᵀ · dy)` (overwrites `dx`), by column blocks of at most
/// [`BACKWARD_BLOCK`] output pixels: `dcol = Wᵀ · dy` of the block, then scattered into `dx`.
/// This fixes the order of the sums that [`conv_dx::input_grad`] reproduces where it applies
/// (the production layers conv2–6); [`conv_backward`] runs it elsewhere. `dcol` is scratch of at
/// least `K · min(Ho·Wo, BACKWARD_BLOCK)` floats ([`scratch_len`]).
pub fn input_grad_by_blocks(
    weight: &[f32],
    g: &ConvGeom,
    dy: &[f32],
    dcol: &mut [f32],
    dx: &mut [f32],
) {
    let (hw, kd) = (g.hw_out(), g.kdim());
    dx[..g.in_len()].fill(0.0);
    let mut p0 = 0;
    while p0 < hw {
        let p1 = hw.min(p0 + BACKWARD_BLOCK);
        let (n, ld) = (p1 - p0, col_ld(p1 - p0));
        // dcol = Wᵀ · dy: A(i, l) = W[l, i].
        Gemm {
            m: kd,
            n,
            k: g.cout,
            a: AView {
                data: weight,
                rs: 1,
                cs: kd,
            },
            b: &dy[p0..],
            ldb: hw,
            ldc: ld,
            init: &[],
            relu: false,
            accumulate: false,
        }
        .run(dcol);
        col2im_add_scratch(&mut dcol[..kd * ld], g, p0, p1, dx);
        p0 = p1;
    }
}

/// Row stride of [`conv_backward`]'s transposed weight gradient (`K × cp`) and of its `dyᵀ`:
/// `Cout` rounded up to 8, so the product's tiles are whole 8-lane vectors (the padding
/// columns are 0 in `dyᵀ`, so they stay 0 in `dWᵀ`).
pub fn dw_ld(cout: usize) -> usize {
    cout.div_ceil(8) * 8
}

/// Length of [`conv_backward`]'s transposed weight gradient: `K · dw_ld(Cout)`.
pub fn dw_t_len(g: &ConvGeom) -> usize {
    g.kdim() * dw_ld(g.cout)
}

/// `dweight` (`[Cout, K]`, the parameters' layout) → the transposed, padded form of
/// [`conv_backward`] (`dweight_t`, [`dw_t_len`] floats; padding 0). Exact copies.
pub fn weight_grad_to_t(dweight: &[f32], g: &ConvGeom, dweight_t: &mut [f32]) {
    let kd = g.kdim();
    transpose_into(
        &dweight[..g.cout * kd],
        g.cout,
        kd,
        kd,
        dweight_t,
        dw_ld(g.cout),
    );
}

/// The transposed, padded weight gradient of [`conv_backward`] → `dweight` (`[Cout, K]`).
/// Exact copies.
pub fn weight_grad_from_t(dweight_t: &[f32], g: &ConvGeom, dweight: &mut [f32]) {
    let kd = g.kdim();
    transpose_into(
        dweight_t,
        kd,
        g.cout,
        dw_ld(g.cout),
        &mut dweight[..g.cout * kd],
        kd,
    );
}

/// Lengthens `v` to at least `len` (zeros); never shortens it.
pub(crate) fn grow(v: &mut Vec<f32>, len: usize) {
    if v.len() < len {
        v.resize(len, 0.0);
    }
}

/// [`conv_backward`]'s scratch: `dyᵀ`, the padded input phases and their im2col row starts.
type BackwardScratch = (Vec<f32>, Vec<f32>, GeomOffsets);

thread_local! {
    /// [`conv_backward`]'s scratch (reused: no allocation per call).
    static BACKWARD_SCRATCH: std::cell::RefCell<BackwardScratch> =
        std::cell::RefCell::new((Vec::new(), Vec::new(), GeomOffsets::default()));
}

/// Number of interleaved partial sums of [`mask_and_sum`] (breaks the add latency chain).
pub const SUM_LANES: usize = 8;

/// Zeroes `dy[i]` where `y[i] <= 0` (if `y` is given) and returns `Σ dy` in a fixed order:
/// lane `j` of [`SUM_LANES`] sums elements `j, j + 8, j + 16, …` of the whole chunks, the lanes
/// are combined pairwise (`(l0 + l4) + (l2 + l6)` and so on), then the tail is added in order.
/// On the calling thread's path ([`current_isa`]): with AVX2 the same code compiled for 8-lane
/// vectors (each lane's adds are the same, so the bits are the same on every path).
pub fn mask_and_sum(dy: &mut [f32], y: Option<&[f32]>) -> f32 {
    let n = dy.len();
    mask_and_sum_rows::<1>(dy, y, n)[0]
}

/// [`mask_and_sum`] of each of the `dbias.len()` channels of `dy` (rows of `hw`, `y`'s rows the
/// same), added to its `dbias`: [`CHANNEL_ROWS`] rows at a time, their chains interleaved (each
/// row's adds the same as [`mask_and_sum`]'s, so the same bits, but four independent vector
/// chains instead of one waiting on each add), the last 1–3 rows one at a time.
pub fn mask_and_sum_channels(dy: &mut [f32], y: Option<&[f32]>, hw: usize, dbias: &mut [f32]) {
    let c = dbias.len();
    let dy = &mut dy[..c * hw];
    let whole = c / CHANNEL_ROWS * CHANNEL_ROWS;
    for (r, db) in dbias[..whole].chunks_exact_mut(CHANNEL_ROWS).enumerate() {
        let rows = r * CHANNEL_ROWS * hw..(r + 1) * CHANNEL_ROWS * hw;
        let y = y.map(|y| &y[rows.clone()]);
        let sums = mask_and_sum_rows::<CHANNEL_ROWS>(&mut dy[rows], y, hw);
        for (b, s) in db.iter_mut().zip(sums) {
            *b += s;
        }
    }
    for co in whole..c {
        let y = y.map(|y| &y[co * hw..(co + 1) * hw]);
        dbias[co] += mask_and_sum(&mut dy[co * hw..(co + 1) * hw], y);
    }
}

/// Rows of [`mask_and_sum_channels`]' interleaved chains.
pub const CHANNEL_ROWS: usize = 4;

/// [`mask_and_sum`] of each of the `R` rows of `dy` (`hw` each), on the calling thread's path
/// ([`current_isa`]).
fn mask_and_sum_rows<const R: usize>(dy: &mut [f32], y: Option<&[f32]>, hw: usize) -> [f32; R] {
    #[cfg(target_arch = "x86_64")]
    if current_isa().has_avx2() {
        // SAFETY: `current_isa` gives only paths this CPU runs.
        return unsafe { mask_and_sum_rows_avx2::<R>(dy, y, hw) };
    }
    mask_and_sum_rows_body::<R>(dy, y, hw)
}

/// [`mask_and_sum_rows_body`] compiled with AVX2: a chunk of [`SUM_LANES`] is one vector (the
/// baseline x86-64 build has only 4-lane SSE vectors).
///
/// # Safety
/// The CPU must run AVX2.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn mask_and_sum_rows_avx2<const R: usize>(
    dy: &mut [f32],
    y: Option<&[f32]>,
    hw: usize,
) -> [f32; R] {
    mask_and_sum_rows_body::<R>(dy, y, hw)
}

/// The body of [`mask_and_sum_rows`], inlined into each path: one pass over the chunks of
/// [`SUM_LANES`], the `R` rows' chunks side by side (each chunk masked and added while it is in
/// registers), then each row's lanes combined and its tail added.
#[inline(always)]
fn mask_and_sum_rows_body<const R: usize>(
    dy: &mut [f32],
    y: Option<&[f32]>,
    hw: usize,
) -> [f32; R] {
    let mut rest = &mut dy[..R * hw];
    let mut rows: [&mut [f32]; R] = std::array::from_fn(|_| {
        let (row, more) = std::mem::take(&mut rest).split_at_mut(hw);
        rest = more;
        row
    });
    let mut acc = [[0.0f32; SUM_LANES]; R];
    let split = hw / SUM_LANES * SUM_LANES;
    if let Some(y) = y {
        let y = &y[..R * hw];
        let yrows: [&[f32]; R] = std::array::from_fn(|r| &y[r * hw..(r + 1) * hw]);
        for i in (0..split).step_by(SUM_LANES) {
            for (r, a) in acc.iter_mut().enumerate() {
                let d: &mut [f32; SUM_LANES] = (&mut rows[r][i..i + SUM_LANES]).try_into().unwrap();
                let yv: &[f32; SUM_LANES] = yrows[r][i..i + SUM_LANES].try_into().unwrap();
                // Whole arrays and a select, not a conditional store per element (per
                // element, the compiler kept scalar loads, branches and stores).
                let mut v = *d;
                for j in 0..SUM_LANES {
                    v[j] = if yv[j] > 0.0 { v[j] } else { 0.0 };
                    a[j] += v[j];
                }
                *d = v;
            }
        }
        for (row, yr) in rows.iter_mut().zip(yrows) {
            for (d, &yv) in row[split..].iter_mut().zip(&yr[split..]) {
                if yv <= 0.0 {
                    *d = 0.0;
                }
            }
        }
    } else {
        for i in (0..split).step_by(SUM_LANES) {
            for (r, a) in acc.iter_mut().enumerate() {
                let d: &[f32; SUM_LANES] = rows[r][i..i + SUM_LANES].try_into().unwrap();
                for j in 0..SUM_LANES {
                    a[j] += d[j];
                }
            }
        }
    }
    std::array::from_fn(|r| {
        // The lanes combined pairwise (`(l0 + l4) + (l2 + l6)` and so on), then the tail in
        // order.
        let a = &mut acc[r];
        let mut half = SUM_LANES / 2;
        while half > 0 {
            for j in 0..half {
                a[j] += a[j + half];
            }
            half /= 2;
        }
        let mut s = a[0];
        for v in &rows[r][split..] {
            s += v;
        }
        s
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn geom_offsets_give_each_geometry_its_own_row_starts_however_many_take_turns() {
        // More geometries than are kept, asked for in turns, so that some are computed again.
        let geoms: Vec<ConvGeom> = (1..=GeomOffsets::KEEP + 3)
            .map(|c| ConvGeom::new(c, 9 + c % 4, 11, 4, 3, 1 + c % 2, 1))
            .collect();
        let mut cache = GeomOffsets::default();
        for _round in 0..3 {
            for g in geoms.iter().chain(geoms.iter().rev()) {
                let mut want = Vec::new();
                implicit_offsets(g, &mut want);
                assert_eq!(cache.of(g).as_slice(), &want[..], "{g:?}");
            }
        }
        assert_eq!(cache.tables.len(), GeomOffsets::KEEP);
    }
}
