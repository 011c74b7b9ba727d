//! The convolutions' matrix product, `C = init + A · B`, with an AVX2 + FMA microkernel.
//!
//! Shapes: `A` is `m × k` with element `(i, l)` at `a[i·rs + l·cs]` (so both `W` `[Cout, K]` and
//! its transpose are read in place, without packing); `B` is row-major `k × n` with row stride
//! `ldb`; `C` is row-major `m × n` with row stride `ldc`. Every element of `C` is computed as
//!
//! ```text
//! c = init[i];  for l in 0..k { c = fma(a[i, l], b[l, j], c) };  if relu { c = max(c, 0) }
//! ```
//!
//! in exactly that order, by every code path (the AVX2 tiles of 6, 4 or 2 rows by 16 or 8 columns, the scalar edge,
//! the portable fallback and [`gemm_naive`]), so the result is bit-identical whichever path or
//! blocking computes an element. The convolutions call it once per column block of one image;
//! it is single-threaded (the callers split work across threads).
//!
//! Why not faer here: these products are short and wide (`m` = 16–64 output channels, `k` =
//! 75–576), and faer's general kernels reached about 45 % of one core's FMA peak on them,
//! 60 % of that in the microkernel (`cargo bench --bench nn`, `conv*/forward_1thread`). faer
//! keeps the weight-gradient product, whose reduction runs over the pixels.

/// Rows of `C` per main microkernel tile (broadcasts of `A`).
pub const MR: usize = 6;
/// Columns of `C` per main tile (two 8-lane vectors of `B`): 6 × 2 = 12 accumulators.
pub const NR: usize = 16;

/// `A` as a strided view: element `(i, l)` at `data[i·rs + l·cs]`.
#[derive(Clone, Copy, Debug)]
pub struct AView<'a> {
    pub data: &'a [f32],
    pub rs: usize,
    pub cs: usize,
}

/// Checks that every element the product touches is inside its slice.
#[allow(clippy::too_many_arguments)]
fn check(m: usize, n: usize, k: usize, a: &AView, b: &[f32], ldb: usize, c_len: usize, ldc: usize) {
    if m == 0 || n == 0 {
        return;
    }
    assert!(n <= ldb && n <= ldc, "row stride shorter than a row");
    if k > 0 {
        let a_last = (m - 1) * a.rs + (k - 1) * a.cs;
        assert!(a_last < a.data.len(), "A view out of bounds");
        assert!((k - 1) * ldb + n <= b.len(), "B out of bounds");
    }
    assert!((m - 1) * ldc + n <= c_len, "C out of bounds");
}

/// `C = init + A · B` (then `max(·, 0)` if `relu`); `init` holds one value per row of `C` or is
/// empty for zeros. See the module docs for the shapes and the order of the sums.
#[allow(clippy::too_many_arguments)]
pub fn gemm(
    m: usize,
    n: usize,
    k: usize,
    a: AView,
    b: &[f32],
    ldb: usize,
    c: &mut [f32],
    ldc: usize,
    init: &[f32],
    relu: bool,
) {
    check(m, n, k, &a, b, ldb, c.len(), ldc);
    assert!(init.is_empty() || init.len() >= m, "init shorter than m");
    // SAFETY: bounds checked above; `c` is exclusively borrowed.
    unsafe { gemm_raw(m, n, k, a, b, ldb, c.as_mut_ptr(), ldc, init, relu) }
}

/// [`gemm`] into a raw `C` (for callers that write disjoint column ranges of one output from
/// two threads).
///
/// # Safety
/// `c` must be valid for writes of rows `0..m`, columns `0..n` with row stride `ldc`, and no
/// other thread may access those elements during the call. `A` and `B` are bounds-checked.
#[allow(clippy::too_many_arguments)]
pub unsafe fn gemm_raw(
    m: usize,
    n: usize,
    k: usize,
    a: AView,
    b: &[f32],
    ldb: usize,
    c: *mut f32,
    ldc: usize,
    init: &[f32],
    relu: bool,
) {
    check(m, n, k, &a, b, ldb, usize::MAX, ldc);
    assert!(init.is_empty() || init.len() >= m, "init shorter than m");
    if m == 0 || n == 0 {
        return;
    }
    #[cfg(target_arch = "x86_64")]
    {
        if avx2_fma() {
            // SAFETY: the CPU has AVX2 and FMA; bounds as documented and checked.
            unsafe { x86::gemm(m, n, k, a, b, ldb, c, ldc, init, relu) };
            return;
        }
    }
    // SAFETY: as above.
    unsafe { portable(m, n, k, a, b, ldb, c, ldc, init, relu) }
}

/// Whether the AVX2 + FMA path runs on this CPU.
pub fn avx2_fma() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        std::is_x86_feature_detected!("avx2") && std::is_x86_feature_detected!("fma")
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        false
    }
}

/// The naive reference: the module's formula, one element at a time.
#[allow(clippy::too_many_arguments)]
pub fn gemm_naive(
    m: usize,
    n: usize,
    k: usize,
    a: AView,
    b: &[f32],
    ldb: usize,
    c: &mut [f32],
    ldc: usize,
    init: &[f32],
    relu: bool,
) {
    check(m, n, k, &a, b, ldb, c.len(), ldc);
    for i in 0..m {
        for j in 0..n {
            let mut s = init.get(i).copied().unwrap_or(0.0);
            for l in 0..k {
                s = a.data[i * a.rs + l * a.cs].mul_add(b[l * ldb + j], s);
            }
            c[i * ldc + j] = if relu { s.max(0.0) } else { s };
        }
    }
}

/// Scalar path for machines without AVX2 + FMA: the same formula, row by row.
///
/// # Safety
/// As [`gemm_raw`].
#[allow(clippy::too_many_arguments)]
unsafe fn portable(
    m: usize,
    n: usize,
    k: usize,
    a: AView,
    b: &[f32],
    ldb: usize,
    c: *mut f32,
    ldc: usize,
    init: &[f32],
    relu: bool,
) {
    for i in 0..m {
        // SAFETY: row i of C, n elements (caller's contract).
        let row = unsafe { std::slice::from_raw_parts_mut(c.add(i * ldc), n) };
        row.fill(init.get(i).copied().unwrap_or(0.0));
        for l in 0..k {
            let av = a.data[i * a.rs + l * a.cs];
            for (cv, &bv) in row.iter_mut().zip(&b[l * ldb..l * ldb + n]) {
                *cv = av.mul_add(bv, *cv);
            }
        }
        if relu {
            for v in row {
                *v = v.max(0.0);
            }
        }
    }
}

#[cfg(target_arch = "x86_64")]
mod x86 {
    use super::{AView, MR, NR};
    use std::arch::x86_64::*;

    /// Tiles of up to `MR` rows × (`NR`, then 8, then single) columns. Column strips outermost,
    /// so a strip of `B` (`k × 16` floats) stays in L1 while every row tile of `A` passes over it.
    #[target_feature(enable = "avx2,fma")]
    #[allow(clippy::too_many_arguments)]
    pub(super) unsafe fn gemm(
        m: usize,
        n: usize,
        k: usize,
        a: AView,
        b: &[f32],
        ldb: usize,
        c: *mut f32,
        ldc: usize,
        init: &[f32],
        relu: bool,
    ) {
        let mut j = 0;
        while j < n {
            let w = if n - j >= NR {
                NR
            } else if n - j >= 8 {
                8
            } else {
                n - j
            };
            let mut i = 0;
            while i < m {
                let rem = m - i;
                // Tile height: 6 (the main tile), else 4 or 2 with the last rows repeated.
                let h = if rem >= 5 {
                    MR
                } else if rem >= 3 {
                    4
                } else {
                    2
                };
                let mr = h.min(rem);
                // Rows past m repeat the last row (loaded, never stored).
                let rows: [usize; MR] = std::array::from_fn(|r| (i + r.min(mr - 1)) * a.rs);
                let start: [f32; MR] =
                    std::array::from_fn(|r| init.get(i + r.min(mr - 1)).copied().unwrap_or(0.0));
                // SAFETY: A rows and B columns j..j+w are in bounds (checked by the caller);
                // C rows i..i+mr, columns j..j+w are the caller's.
                unsafe {
                    let cp = c.add(i * ldc + j);
                    let bp = b.as_ptr().add(j);
                    match (h, w) {
                        (MR, NR) => tile::<MR, 2>(k, a, rows, bp, ldb, cp, ldc, start, mr, relu),
                        (4, NR) => tile::<4, 2>(k, a, rows, bp, ldb, cp, ldc, start, mr, relu),
                        (_, NR) => tile::<2, 2>(k, a, rows, bp, ldb, cp, ldc, start, mr, relu),
                        (MR, 8) => tile::<MR, 1>(k, a, rows, bp, ldb, cp, ldc, start, mr, relu),
                        (4, 8) => tile::<4, 1>(k, a, rows, bp, ldb, cp, ldc, start, mr, relu),
                        (_, 8) => tile::<2, 1>(k, a, rows, bp, ldb, cp, ldc, start, mr, relu),
                        _ => edge(k, a, rows, bp, ldb, cp, ldc, start, mr, w, relu),
                    }
                }
                i += mr;
            }
            j += w;
        }
    }

    /// One `R × 8·NV` tile: `NV` vectors of `B` per row `l`, one broadcast of `A` per tile row
    /// (`R·NV` accumulators: 12 for the main 6 × 16 tile, which with 2 vectors of `B` and one
    /// broadcast fits the 16 AVX registers without spilling).
    #[target_feature(enable = "avx2,fma")]
    #[inline]
    #[allow(clippy::too_many_arguments)]
    unsafe fn tile<const R: usize, const NV: usize>(
        k: usize,
        a: AView,
        rows: [usize; MR],
        b: *const f32,
        ldb: usize,
        c: *mut f32,
        ldc: usize,
        start: [f32; MR],
        mr: usize,
        relu: bool,
    ) {
        let ap = a.data.as_ptr();
        let mut acc = [[_mm256_setzero_ps(); NV]; R];
        for (row, &s) in acc.iter_mut().zip(&start) {
            *row = [_mm256_set1_ps(s); NV];
        }
        let rows: [*const f32; R] = std::array::from_fn(|r| ap.wrapping_add(rows[r]));
        for l in 0..k {
            // SAFETY: row l of B has the tile's columns; A(rows[r], l) is in bounds.
            unsafe {
                let brow = b.add(l * ldb);
                let mut bv = [_mm256_setzero_ps(); NV];
                for (v, x) in bv.iter_mut().enumerate() {
                    *x = _mm256_loadu_ps(brow.add(8 * v));
                }
                let off = l * a.cs;
                for r in 0..R {
                    let av = _mm256_broadcast_ss(&*rows[r].add(off));
                    for v in 0..NV {
                        acc[r][v] = _mm256_fmadd_ps(av, bv[v], acc[r][v]);
                    }
                }
            }
        }
        let zero = _mm256_setzero_ps();
        for (r, row) in acc.iter().enumerate().take(mr) {
            for (v, &x) in row.iter().enumerate() {
                // max(x, 0) returns 0 for NaN, as f32::max(x, 0.0) does.
                let y = if relu { _mm256_max_ps(x, zero) } else { x };
                // SAFETY: C row r, columns 8v..8v+8 of the tile.
                unsafe { _mm256_storeu_ps(c.add(r * ldc + 8 * v), y) };
            }
        }
    }

    /// Fewer than 8 columns: scalar FMAs in the same order.
    #[target_feature(enable = "avx2,fma")]
    #[allow(clippy::too_many_arguments)]
    unsafe fn edge(
        k: usize,
        a: AView,
        rows: [usize; MR],
        b: *const f32,
        ldb: usize,
        c: *mut f32,
        ldc: usize,
        start: [f32; MR],
        mr: usize,
        w: usize,
        relu: bool,
    ) {
        for r in 0..mr {
            for jj in 0..w {
                let mut s = start[r];
                for l in 0..k {
                    // SAFETY: as in `tile`.
                    let bv = unsafe { *b.add(l * ldb + jj) };
                    s = a.data[rows[r] + l * a.cs].mul_add(bv, s);
                }
                // SAFETY: C row r, column jj of the tile.
                unsafe { *c.add(r * ldc + jj) = if relu { s.max(0.0) } else { s } };
            }
        }
    }
}
