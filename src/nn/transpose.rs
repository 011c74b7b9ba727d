//! Matrix transposes: exact copies (a layout change, no arithmetic), so every path gives the
//! same bits. The weight gradient of a convolution reads `dyᵀ` (one per image and column
//! block) and the dense layers read `xᵀ`; as a scalar strided gather these copies took about
//! 7 % of a learning step's samples (`perf record` on `train_step_b32`).
//!
//! [`transpose_into`] copies 8 × 8 blocks with AVX2 shuffles where the CPU has AVX2 (the
//! vectors of [`gemm`](super::gemm)'s path; [`Isa`]), the edges and every other CPU one element
//! at a time; [`transpose_naive`] is the reference. [`deinterleave`] splits a row into its even
//! and odd elements (a stride-2 convolution's input phases), 16 at a time with AVX2.

use super::gemm::{Isa, current_isa};

/// `dst[c·ldd + r] = src[r·lds + c]` for `r < rows`, `c < cols`, and zeros in the columns
/// `rows..ldd` of each of `dst`'s `cols` rows, on the calling thread's path
/// ([`current_isa`]; tests set it with [`force_isa`](super::gemm::force_isa)).
///
/// # Panics
/// If `ldd < rows`, `lds < cols` (with `rows > 1`) or a slice is too short.
pub fn transpose_into(
    src: &[f32],
    rows: usize,
    cols: usize,
    lds: usize,
    dst: &mut [f32],
    ldd: usize,
) {
    let isa = current_isa();
    check(src, rows, cols, lds, dst, ldd);
    if ldd == 0 || cols == 0 {
        return;
    }
    let dst = &mut dst[..cols * ldd];
    match isa {
        Isa::Portable => blocked_scalar(src, rows, cols, lds, dst, ldd),
        #[cfg(target_arch = "x86_64")]
        // SAFETY: `current_isa` gives only paths this CPU runs; the bounds were checked by `check`.
        Isa::Avx2Fma | Isa::Avx512 => unsafe { x86::transpose(src, rows, cols, lds, dst, ldd) },
        #[cfg(not(target_arch = "x86_64"))]
        Isa::Avx2Fma | Isa::Avx512 => unreachable!("no AVX2 path off x86-64"),
    }
    for out in dst.chunks_exact_mut(ldd) {
        out[rows..].fill(0.0);
    }
}

/// The reference: the formula of [`transpose_into`], one element at a time.
pub fn transpose_naive(
    src: &[f32],
    rows: usize,
    cols: usize,
    lds: usize,
    dst: &mut [f32],
    ldd: usize,
) {
    check(src, rows, cols, lds, dst, ldd);
    if ldd == 0 {
        return;
    }
    for (c, out) in dst[..cols * ldd].chunks_exact_mut(ldd).enumerate() {
        for (r, o) in out[..rows].iter_mut().enumerate() {
            *o = src[r * lds + c];
        }
        out[rows..].fill(0.0);
    }
}

/// `even[i] = src[2i]`, `odd[i] = src[2i + 1]` for `i < even.len()` (`odd` as long, `src` twice
/// as long), on the calling thread's path ([`current_isa`]).
///
/// # Panics
/// If the lengths disagree.
pub fn deinterleave(src: &[f32], even: &mut [f32], odd: &mut [f32]) {
    let isa = current_isa();
    let n = even.len();
    assert!(
        odd.len() == n && src.len() == 2 * n,
        "deinterleave: lengths disagree"
    );
    let mut done = 0;
    #[cfg(target_arch = "x86_64")]
    if isa.has_avx2() {
        // SAFETY: `current_isa` gives only paths this CPU runs; the lengths were checked.
        done = unsafe { x86::deinterleave(src, even, odd) };
    }
    for i in done..n {
        even[i] = src[2 * i];
        odd[i] = src[2 * i + 1];
    }
}

fn check(src: &[f32], rows: usize, cols: usize, lds: usize, dst: &[f32], ldd: usize) {
    assert!(ldd >= rows, "transpose: ldd {ldd} < rows {rows}");
    assert!(dst.len() >= cols * ldd, "transpose: dst too short");
    if rows > 0 && cols > 0 {
        assert!(
            rows == 1 || lds >= cols,
            "transpose: lds {lds} < cols {cols}"
        );
        assert!(
            src.len() >= (rows - 1) * lds + cols,
            "transpose: src too short"
        );
    }
}

/// Side of the blocks of both paths.
const B: usize = 8;

/// 8 × 8 blocks one element at a time (the portable path; the blocks keep the strided reads
/// of one block in a few cache lines).
fn blocked_scalar(src: &[f32], rows: usize, cols: usize, lds: usize, dst: &mut [f32], ldd: usize) {
    for r0 in (0..rows).step_by(B) {
        let r1 = rows.min(r0 + B);
        for c0 in (0..cols).step_by(B) {
            let c1 = cols.min(c0 + B);
            for c in c0..c1 {
                for r in r0..r1 {
                    dst[c * ldd + r] = src[r * lds + c];
                }
            }
        }
    }
}

#[cfg(target_arch = "x86_64")]
mod x86 {
    use super::B;
    use std::arch::x86_64::*;

    /// Whole 8 × 8 blocks as eight row loads, three rounds of shuffles and eight column stores;
    /// the rows and columns that do not fill a block one element at a time.
    ///
    /// # Safety
    /// AVX2 must be present; the bounds of `super::check` must hold.
    #[target_feature(enable = "avx2")]
    pub(super) unsafe fn transpose(
        src: &[f32],
        rows: usize,
        cols: usize,
        lds: usize,
        dst: &mut [f32],
        ldd: usize,
    ) {
        let (rb, cb) = (rows / B * B, cols / B * B);
        let (s, d) = (src.as_ptr(), dst.as_mut_ptr());
        for r0 in (0..rb).step_by(B) {
            for c0 in (0..cb).step_by(B) {
                // SAFETY: rows r0..r0 + 8 < rows and columns c0..c0 + 8 ≤ cols are in `src`
                // ((rows − 1)·lds + cols elements) and their images in `dst` (cols·ldd).
                unsafe { block(s.add(r0 * lds + c0), lds, d.add(c0 * ldd + r0), ldd) };
            }
        }
        for c in 0..cols {
            let r_start = if c < cb { rb } else { 0 };
            for r in r_start..rows {
                dst[c * ldd + r] = src[r * lds + c];
            }
        }
    }

    /// Elements `0..8·⌊n/8⌋` of [`super::deinterleave`] (`n = even.len()`); returns how many.
    ///
    /// # Safety
    /// AVX2 must be present; `odd` is as long as `even`, `src` twice as long.
    #[target_feature(enable = "avx2")]
    pub(super) unsafe fn deinterleave(src: &[f32], even: &mut [f32], odd: &mut [f32]) -> usize {
        let full = even.len() / 8 * 8;
        assert!(odd.len() >= full && src.len() >= 2 * full);
        for o in (0..full).step_by(8) {
            // SAFETY: inputs 2o..2o + 16 and outputs o..o + 8 are in bounds (asserted).
            unsafe {
                let p = src.as_ptr().add(2 * o);
                let (v0, v1) = (_mm256_loadu_ps(p), _mm256_loadu_ps(p.add(8)));
                // Per 128-bit lane (0 2 8 10 | 4 6 12 14), then the 64-bit pairs put in order.
                let order = |v: __m256| {
                    _mm256_castpd_ps(_mm256_permute4x64_pd::<0xD8>(_mm256_castps_pd(v)))
                };
                let e = order(_mm256_shuffle_ps::<0x88>(v0, v1));
                let d = order(_mm256_shuffle_ps::<0xDD>(v0, v1));
                _mm256_storeu_ps(even.as_mut_ptr().add(o), e);
                _mm256_storeu_ps(odd.as_mut_ptr().add(o), d);
            }
        }
        full
    }

    /// One 8 × 8 block: `d[j·ldd + i] = s[i·lds + j]`.
    #[target_feature(enable = "avx2")]
    #[inline]
    unsafe fn block(s: *const f32, lds: usize, d: *mut f32, ldd: usize) {
        // SAFETY (whole function): the caller guarantees the 8 rows of 8 elements at `s` and
        // the 8 rows of 8 elements at `d` are in bounds.
        unsafe {
            let r: [__m256; 8] = std::array::from_fn(|i| _mm256_loadu_ps(s.add(i * lds)));
            // Pairs of rows interleaved: (a0 b0 a1 b1 | a4 b4 a5 b5), (a2 b2 a3 b3 | a6 b6 a7 b7).
            let t0 = _mm256_unpacklo_ps(r[0], r[1]);
            let t1 = _mm256_unpackhi_ps(r[0], r[1]);
            let t2 = _mm256_unpacklo_ps(r[2], r[3]);
            let t3 = _mm256_unpackhi_ps(r[2], r[3]);
            let t4 = _mm256_unpacklo_ps(r[4], r[5]);
            let t5 = _mm256_unpackhi_ps(r[4], r[5]);
            let t6 = _mm256_unpacklo_ps(r[6], r[7]);
            let t7 = _mm256_unpackhi_ps(r[6], r[7]);
            // Quadruples: (a0 b0 c0 d0 | a4 b4 c4 d4) and so on.
            let u0 = _mm256_shuffle_ps::<0x44>(t0, t2);
            let u1 = _mm256_shuffle_ps::<0xEE>(t0, t2);
            let u2 = _mm256_shuffle_ps::<0x44>(t1, t3);
            let u3 = _mm256_shuffle_ps::<0xEE>(t1, t3);
            let u4 = _mm256_shuffle_ps::<0x44>(t4, t6);
            let u5 = _mm256_shuffle_ps::<0xEE>(t4, t6);
            let u6 = _mm256_shuffle_ps::<0x44>(t5, t7);
            let u7 = _mm256_shuffle_ps::<0xEE>(t5, t7);
            // Columns: the low halves give columns 0–3, the high halves 4–7.
            let cols = [
                _mm256_permute2f128_ps::<0x20>(u0, u4),
                _mm256_permute2f128_ps::<0x20>(u1, u5),
                _mm256_permute2f128_ps::<0x20>(u2, u6),
                _mm256_permute2f128_ps::<0x20>(u3, u7),
                _mm256_permute2f128_ps::<0x31>(u0, u4),
                _mm256_permute2f128_ps::<0x31>(u1, u5),
                _mm256_permute2f128_ps::<0x31>(u2, u6),
                _mm256_permute2f128_ps::<0x31>(u3, u7),
            ];
            for (j, v) in cols.into_iter().enumerate() {
                _mm256_storeu_ps(d.add(j * ldd), v);
            }
        }
    }
}
