//! The network's matrix product, `C = init + A · B`, with AVX2 + FMA and AVX-512 microkernels.
//!
//! Shapes: `A` is `m × k` with element `(i, l)` at `a[i·rs + l·cs]` (so both `W` `[Cout, K]` and
//! its transpose are read in place, without packing); `B` is row-major `k × n` with row stride
//! `ldb`; `C` is row-major `m × n` with row stride `ldc`. Every element of `C` is computed as
//!
//! ```text
//! c = init[i];  for l in 0..k { c = fma(a[i, l], b[l, j], c) };  if relu { c = max(c, 0) }
//! ```
//!
//! (with `accumulate`, `c` starts from `C`'s own value instead of `init[i]`, so the sums of
//! successive products into one `C` form one chain per element, whatever their split)
//!
//! in exactly that order, by every code path (the AVX2 tiles of 6, 4 or 2 rows by 16 or 8
//! columns and their scalar edge, the AVX-512 tiles of up to 12 rows by up to 64 columns, the
//! portable fallback and [`Gemm::naive`]), so the result is
//! bit-identical whichever path or blocking computes an element ([`Isa`] names the paths;
//! `tests/nn_isa.rs` compares them). Every product of the network is one: the convolutions'
//! forward (`W · col`), input gradient (`Wᵀ · dy`) and weight gradient (`dWᵀ += col · dyᵀ`,
//! `accumulate`, summing over the pixels in order), and the dense layers'
//! ([`linear`](super::linear)). It is single-threaded (the callers split work across threads).
//!
//! Why not faer (the crate's first matrix library): its blocking follows the cache sizes it
//! detects at run time, and it has AVX-512 kernels of its own, so its sum order, hence the
//! last bits of a training run, depended on the CPU (issue 44's rule is bit-identical results
//! on every instruction set). These products are short and wide (`m` = 16–64 output channels,
//! `k` = 75–576); this kernel reads `A` in place and fuses the bias and the ReLU into the
//! stores; with the padded im2col rows of [`conv`](super::conv) it made each layer's forward
//! 3–12 % faster than faer on unpadded rows (`cargo bench --bench nn`,
//! `conv*/forward_1thread`, one sitting: 55–82 % of the core's `fma_peak`, against 49–77 %).
//! The AVX-512 path (Zen 5) took `train_step_b32` from 55.0 to 37.6 ms, and reading columns in
//! [`Seg`]ments (whole output rows as one product) to 31.4 ms (docs/speed.md).

use super::ftz;
use std::cell::Cell;

/// Rows of `C` per main microkernel tile (broadcasts of `A`).
pub const MR: usize = 6;
/// Columns of `C` per main tile (two 8-lane vectors of `B`): 6 × 2 = 12 accumulators.
pub const NR: usize = 16;

/// The AVX2 path's loop order (no result depends on it): products at most this many columns
/// wide and taller than wide, and every `accumulate` product (whose `C` tiles are loaded and
/// stored, so walking `C` row by row keeps them contiguous: fc1's weight gradient, `C` 256 ×
/// 1,024, measured 48 → 51 GFLOP/s, within the run-to-run spread), run row tile by row tile
/// instead of column strip by column strip.
pub const ROW_MAJOR_ORDER_MAX_N: usize = 4 * NR;

/// `A` as a strided view: element `(i, l)` at `data[i·rs + l·cs]`.
#[derive(Clone, Copy, Debug)]
pub struct AView<'a> {
    pub data: &'a [f32],
    pub rs: usize,
    pub cs: usize,
}

/// One product `C = init + A · B` (then `max(·, 0)` if `relu`): everything but `C`. `init`
/// holds one value per row of `C`, or is empty for zeros. See the module docs for the shapes
/// and the order of the sums.
#[derive(Clone, Copy, Debug)]
pub struct Gemm<'a> {
    /// Rows of `A` and `C`.
    pub m: usize,
    /// Columns of `B` and `C`.
    pub n: usize,
    /// Columns of `A`, rows of `B` (the reduction).
    pub k: usize,
    pub a: AView<'a>,
    /// Row-major `k × n`, row stride `ldb`.
    pub b: &'a [f32],
    pub ldb: usize,
    /// Row stride of `C`.
    pub ldc: usize,
    pub init: &'a [f32],
    pub relu: bool,
    /// Start every element from `C`'s current value instead of `init` (which must then be
    /// empty): `C += A · B`, each element's sum continuing its own chain.
    pub accumulate: bool,
}

/// [`Gemm`] with `B` given by a table of row starts: row `l` of `B` is
/// `b[offs[l]..offs[l] + n]`. A convolution reads its im2col matrix this way straight from the
/// zero-padded input phases (at stride 1, row `(ci, ky, kx)` of the block at output row `oy`,
/// columns `ox0..`, starts at `ci·Hp·Wp + (oy + ky)·Wp + ox0 + kx`; in general see
/// [`implicit_offsets`](super::conv::implicit_offsets)), without writing it. Every element is
/// summed in the same order as by [`Gemm`], on every path.
#[derive(Clone, Copy, Debug)]
pub struct GemmRows<'a> {
    /// Rows of `A` and `C`.
    pub m: usize,
    /// Columns of `B` and `C`.
    pub n: usize,
    /// Columns of `A`, rows of `B` (the reduction).
    pub k: usize,
    pub a: AView<'a>,
    pub b: &'a [f32],
    /// Start of each row of `B` in `b` (at least `k` entries).
    pub offs: &'a RowStarts,
    /// Where column `j` of a row of `B` lies from the row's start: a convolution reads whole
    /// output rows of its padded input at once this way ([`Seg::WHOLE`]: at `j`). A segment
    /// length other than [`Seg::WHOLE`]'s must be a multiple of 16 (the vectors of a tile then
    /// never straddle two segments).
    pub cols: Seg,
    /// Row stride of `C`.
    pub ldc: usize,
    pub init: &'a [f32],
    pub relu: bool,
    /// As [`Gemm::accumulate`].
    pub accumulate: bool,
}

/// [`Gemm`] with `A` given by a table of row starts instead of a row stride: element `(i, l)` of
/// `A` is `a[a_offs[i] + l]`. conv1's weight gradient (`dWᵀ += col · dyᵀ`, `A` = the im2col
/// matrix) reads the rows of an output-row segment this way straight from the zero-padded input
/// phases, one product per segment (`accumulate`, so each element's chain runs over the pixels
/// in order, as with the im2col block). Every element is summed in the same order as by
/// [`Gemm`], on every path.
#[derive(Clone, Copy, Debug)]
pub struct GemmARows<'a> {
    /// Rows of `A` and `C`.
    pub m: usize,
    /// Columns of `B` and `C`.
    pub n: usize,
    /// Columns of `A`, rows of `B` (the reduction).
    pub k: usize,
    pub a: &'a [f32],
    /// Start of each row of `A` in `a` (at least `m` entries).
    pub a_offs: &'a RowStarts,
    /// Where column `l` of a row of `A` lies from the row's start ([`Seg::WHOLE`]: at `l`): a
    /// convolution's weight gradient reads the im2col rows of whole output rows at once this
    /// way, straight from the padded input.
    pub a_cols: Seg,
    /// Row-major `k × n`, row stride `ldb`.
    pub b: &'a [f32],
    pub ldb: usize,
    /// Row stride of `C`.
    pub ldc: usize,
    pub init: &'a [f32],
    pub relu: bool,
    /// As [`Gemm::accumulate`].
    pub accumulate: bool,
}

/// The row starts of a [`GemmRows`] with their largest value, found once when the table is
/// made: a convolution makes one table per image and runs one product per output row with it,
/// and the bounds check of each product then costs nothing per row of `B` (a pass over the
/// table per product was about 1 % of a learning step's samples).
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct RowStarts {
    offs: Vec<usize>,
    max: usize,
}

impl RowStarts {
    /// The table `offs`.
    pub fn new(offs: Vec<usize>) -> Self {
        let max = largest(&offs);
        RowStarts { offs, max }
    }

    /// The row starts.
    pub fn as_slice(&self) -> &[usize] {
        &self.offs
    }

    /// Refills the table in place with what `fill` leaves in its (cleared) buffer.
    pub fn refill(&mut self, fill: impl FnOnce(&mut Vec<usize>)) {
        self.offs.clear();
        fill(&mut self.offs);
        self.max = largest(&self.offs);
    }
}

/// The largest of `offs` (0 for none): the bound [`RowStarts`] keeps and [`Table`] checks.
fn largest(offs: &[usize]) -> usize {
    offs.iter().copied().max().unwrap_or(0)
}

/// Columns in segments: column `j` of a row lies at `(j / len)·step + j % len` from the row's
/// start, so a product can read several output rows of a convolution at once (each `len`
/// pixels wide, `step` floats apart in the zero-padded input). [`Seg::WHOLE`] is one unbroken
/// row (`j` at `j`). No element's sum depends on it: it only says where an element is.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Seg {
    /// Columns per segment (at least 1).
    pub len: usize,
    /// Floats from the start of one segment to the next.
    pub step: usize,
}

impl Seg {
    /// One segment: column `j` at `j`.
    pub const WHOLE: Seg = Seg {
        len: usize::MAX,
        step: 0,
    };

    /// Segments of `len` columns, `step` floats apart.
    pub fn new(len: usize, step: usize) -> Seg {
        assert!(len > 0, "a segment holds at least one column");
        Seg { len, step }
    }

    /// Where column `j` lies from the row's start.
    #[inline(always)]
    pub fn at(self, j: usize) -> usize {
        (j / self.len) * self.step + j % self.len
    }
}

/// Where row `l` of `B` (or row `i` of `A`) starts in its slice.
trait Rows: Copy {
    /// The start of row `l < k` (checked by [`Spec::check`]).
    fn at(self, l: usize) -> usize;
    /// The largest start of rows `0..k` (for the bounds check).
    fn last(self, k: usize) -> usize;
    /// The number of rows a table holds (`None`: any number, rows a stride apart).
    fn table_len(self) -> Option<usize>;
}

/// Rows a stride apart (`B` of [`Gemm`] at `ldb`, `A` of [`Gemm`] and [`GemmRows`] at `rs`).
#[derive(Clone, Copy)]
struct Strided(usize);

impl Rows for Strided {
    #[inline(always)]
    fn at(self, l: usize) -> usize {
        l * self.0
    }
    fn last(self, k: usize) -> usize {
        (k - 1) * self.0
    }
    fn table_len(self) -> Option<usize> {
        None
    }
}

/// Rows from a table (`B` of [`GemmRows`], `A` of [`GemmARows`]).
#[derive(Clone, Copy)]
struct Table<'a>(&'a RowStarts);

impl Rows for Table<'_> {
    #[inline(always)]
    fn at(self, l: usize) -> usize {
        debug_assert!(l < self.0.offs.len());
        // SAFETY: `Spec::check` asserted that the table covers the rows read (`k` of `B`'s,
        // `m` of `A`'s), and callers pass a row below that.
        unsafe { *self.0.offs.get_unchecked(l) }
    }
    fn last(self, k: usize) -> usize {
        let offs = &self.0.offs;
        assert!(offs.len() >= k, "fewer row offsets than k");
        if k == offs.len() {
            self.0.max
        } else {
            largest(&offs[..k])
        }
    }
    fn table_len(self) -> Option<usize> {
        Some(self.0.offs.len())
    }
}

/// A product of any kind, as every path computes it: `A(i, l)` at `a[arows.at(i) + l·acs]`,
/// `B(l, j)` at `b[rows.at(l) + j]`.
#[derive(Clone, Copy)]
struct Spec<'a, RA, RB> {
    m: usize,
    n: usize,
    k: usize,
    a: &'a [f32],
    arows: RA,
    acs: usize,
    /// `A(i, l)` at `arows.at(i) + acs·aseg.at(l)`.
    aseg: Seg,
    b: &'a [f32],
    rows: RB,
    /// `B(l, j)` at `rows.at(l) + bseg.at(j)`.
    bseg: Seg,
    ldc: usize,
    init: &'a [f32],
    relu: bool,
    accumulate: bool,
}

impl<RA: Rows, RB: Rows> Spec<'_, RA, RB> {
    /// Checks that every element the product touches is inside its slice (`C` of `c_len`).
    fn check(&self, c_len: usize, ldb: Option<usize>) {
        let (m, n, k) = (self.m, self.n, self.k);
        assert!(
            self.init.is_empty() || self.init.len() >= m,
            "init shorter than m"
        );
        assert!(
            !self.accumulate || self.init.is_empty(),
            "accumulate starts from C: init must be empty"
        );
        if m == 0 || n == 0 {
            return;
        }
        assert!(
            n <= ldb.unwrap_or(n) && n <= self.ldc,
            "row stride shorter than a row"
        );
        // Every tile reads its rows' starts, even with k = 0 (`Table::at` does not check).
        if let Some(len) = self.arows.table_len() {
            assert!(len >= m, "fewer A row offsets than m");
        }
        assert!(
            self.bseg == Seg::WHOLE || (self.bseg.len.is_multiple_of(16) && self.bseg.len > 0),
            "B's column segments must be a multiple of 16 long"
        );
        assert!(
            self.aseg.len > 0,
            "A's column segments must be at least 1 long"
        );
        if k > 0 {
            // Both segment maps increase with the column, so the last column is the farthest.
            let a_last = self.arows.last(m) + self.aseg.at(k - 1) * self.acs;
            assert!(a_last < self.a.len(), "A view out of bounds");
            assert!(
                self.rows.last(k) + self.bseg.at(n - 1) < self.b.len(),
                "B out of bounds"
            );
        }
        assert!((m - 1) * self.ldc + n <= c_len, "C out of bounds");
    }

    /// The initial value of row `i`.
    fn start(&self, i: usize) -> f32 {
        self.init.get(i).copied().unwrap_or(0.0)
    }

    /// The path [`force_isa`] set on this thread, else the detected one ([`Isa::detected`]):
    /// the widest the CPU has.
    ///
    /// # Safety
    /// [`Spec::check`] has passed, and `c` is valid as [`Gemm::run_raw`] requires.
    unsafe fn dispatch(&self, c: *mut f32) {
        let isa = current_isa();
        // SAFETY: the caller's contract; `force_isa` admits only available paths.
        unsafe { self.run_on(isa, c) }
    }

    /// # Safety
    /// As [`Spec::dispatch`], and this CPU can run `isa`.
    unsafe fn run_on(&self, isa: Isa, c: *mut f32) {
        if self.m == 0 || self.n == 0 {
            return;
        }
        match isa {
            #[cfg(target_arch = "x86_64")]
            // SAFETY: the CPU has AVX2 and FMA; bounds as documented and checked.
            Isa::Avx2Fma => unsafe { x86::gemm(self, c) },
            #[cfg(target_arch = "x86_64")]
            // SAFETY: the CPU has AVX-512F; bounds as documented and checked.
            Isa::Avx512 => unsafe { x512::gemm(self, c) },
            // SAFETY: as above.
            _ => unsafe { self.portable(c) },
        }
    }

    /// The naive reference: the module's formula, one element at a time.
    fn naive(&self, c: &mut [f32]) {
        for i in 0..self.m {
            for j in 0..self.n {
                let mut s = if self.accumulate {
                    c[i * self.ldc + j]
                } else {
                    self.start(i)
                };
                for l in 0..self.k {
                    let av = self.a[self.arows.at(i) + self.aseg.at(l) * self.acs];
                    s = av.mul_add(self.b[self.rows.at(l) + self.bseg.at(j)], s);
                }
                c[i * self.ldc + j] = if self.relu { s.max(0.0) } else { s };
            }
        }
    }

    /// Scalar path for machines without AVX2 + FMA: the same formula, row by row.
    ///
    /// # Safety
    /// As [`Gemm::run_raw`].
    unsafe fn portable(&self, c: *mut f32) {
        let n = self.n;
        for i in 0..self.m {
            // SAFETY: row i of C, n elements (caller's contract).
            let row = unsafe { std::slice::from_raw_parts_mut(c.add(i * self.ldc), n) };
            if !self.accumulate {
                row.fill(self.start(i));
            }
            for l in 0..self.k {
                let av = self.a[self.arows.at(i) + self.aseg.at(l) * self.acs];
                let b0 = self.rows.at(l);
                for (j, cv) in row.iter_mut().enumerate() {
                    *cv = av.mul_add(self.b[b0 + self.bseg.at(j)], *cv);
                }
            }
            if self.relu {
                for v in row {
                    *v = v.max(0.0);
                }
            }
        }
    }
}

/// The entry points shared by [`Gemm`] and [`GemmRows`].
macro_rules! entry_points {
    ($t:ident) => {
        impl $t<'_> {
            /// Computes `C` (row-major `m × n`, row stride `ldc`), on the AVX2 path where the
            /// CPU has it.
            pub fn run(&self, c: &mut [f32]) {
                let (s, ldb) = self.spec();
                s.check(c.len(), ldb);
                // SAFETY: bounds checked above; `c` is exclusively borrowed.
                unsafe { s.dispatch(c.as_mut_ptr()) }
            }

            /// `run` into a raw `C` (for callers that write disjoint column ranges of one
            /// output from two threads).
            ///
            /// # Safety
            /// `c` must be valid for writes of rows `0..m`, columns `0..n` with row stride
            /// `ldc`, and no other thread may access those elements during the call. `A` and
            /// `B` are bounds-checked.
            pub unsafe fn run_raw(&self, c: *mut f32) {
                let (s, ldb) = self.spec();
                s.check(usize::MAX, ldb);
                // SAFETY: the caller's contract for `c`; `A` and `B` checked above.
                unsafe { s.dispatch(c) }
            }

            /// `run` on the given instruction-set path instead of the detected one (for tests
            /// that compare the paths bit for bit).
            ///
            /// # Panics
            /// If this CPU cannot run `isa` ([`Isa::available`]).
            pub fn run_isa(&self, isa: Isa, c: &mut [f32]) {
                assert!(isa.is_available(), "{isa:?} is not available on this CPU");
                let (s, ldb) = self.spec();
                s.check(c.len(), ldb);
                // SAFETY: bounds checked above; `c` is exclusively borrowed; `isa` runs here.
                unsafe { s.run_on(isa, c.as_mut_ptr()) }
            }

            /// The naive reference: the module's formula, one element at a time.
            pub fn naive(&self, c: &mut [f32]) {
                let (s, ldb) = self.spec();
                s.check(c.len(), ldb);
                s.naive(c);
            }
        }
    };
}

impl Gemm<'_> {
    fn spec(&self) -> (Spec<'_, Strided, Strided>, Option<usize>) {
        let s = Spec {
            m: self.m,
            n: self.n,
            k: self.k,
            a: self.a.data,
            arows: Strided(self.a.rs),
            acs: self.a.cs,
            aseg: Seg::WHOLE,
            b: self.b,
            rows: Strided(self.ldb),
            bseg: Seg::WHOLE,
            ldc: self.ldc,
            init: self.init,
            relu: self.relu,
            accumulate: self.accumulate,
        };
        (s, Some(self.ldb))
    }
}

/// Products of fewer multiply-adds than this run on one thread ([`Gemm::run_halves`]): below
/// it a `rayon::join` costs about what it saves (fc2's products, 5 × 256 × 32,
/// run whole).
const SPLIT_MIN_MACS: usize = 1 << 18;

impl Gemm<'_> {
    /// [`Gemm::run`] with `C`'s rows split in two halves (at a multiple of the tile's [`MR`]
    /// rows) that run on the two sides of a join ([`ftz::join`]), where the product is large
    /// enough to pay for it. The same bits as `run`: each element of `C` is its own chain,
    /// whichever rows run beside it. Without it the dense layers ran on one core while the other
    /// waited (fc1's forward of one observation, a 256 × 8 × 1,024 product, was 4 % of
    /// `forward_b1`).
    pub fn run_halves(&self, c: &mut [f32]) {
        let m0 = (self.m / 2).next_multiple_of(MR);
        if self.m * self.n * self.k < SPLIT_MIN_MACS || m0 >= self.m {
            return self.run(c);
        }
        let (c0, c1) = c.split_at_mut(m0 * self.ldc);
        let top = Gemm { m: m0, ..*self };
        let bottom = Gemm {
            m: self.m - m0,
            a: AView {
                data: &self.a.data[m0 * self.a.rs..],
                ..self.a
            },
            init: self.init.get(m0..).unwrap_or(&[]),
            ..*self
        };
        ftz::join(|| top.run(c0), || bottom.run(c1));
    }
}

impl GemmRows<'_> {
    fn spec(&self) -> (Spec<'_, Strided, Table<'_>>, Option<usize>) {
        let s = Spec {
            m: self.m,
            n: self.n,
            k: self.k,
            a: self.a.data,
            arows: Strided(self.a.rs),
            acs: self.a.cs,
            aseg: Seg::WHOLE,
            b: self.b,
            rows: Table(self.offs),
            bseg: self.cols,
            ldc: self.ldc,
            init: self.init,
            relu: self.relu,
            accumulate: self.accumulate,
        };
        (s, None)
    }
}

impl GemmARows<'_> {
    fn spec(&self) -> (Spec<'_, Table<'_>, Strided>, Option<usize>) {
        let s = Spec {
            m: self.m,
            n: self.n,
            k: self.k,
            a: self.a,
            arows: Table(self.a_offs),
            acs: 1,
            aseg: self.a_cols,
            b: self.b,
            rows: Strided(self.ldb),
            bseg: Seg::WHOLE,
            ldc: self.ldc,
            init: self.init,
            relu: self.relu,
            accumulate: self.accumulate,
        };
        (s, Some(self.ldb))
    }
}

entry_points!(Gemm);
entry_points!(GemmRows);
entry_points!(GemmARows);

/// The height of the next row tile when `rem` rows are left: [`MR`], else 4 or 2 (a tile of 4
/// holding 3 rows, or of 2 holding 1, repeats its last row). The heights end in tiles of 4
/// rather than one of 2 where they can, since 2 rows × 2 vectors are 4 chains, too few to hide
/// the FMA latency: 32 = 4 × 6 + 2 × 4, 13 = 6 + 4 + 4 (the last with 3 rows). No sum depends
/// on it. [`conv_dx`](super::conv_dx)'s channel tiles take the same heights.
pub(crate) fn tile_height(rem: usize) -> usize {
    if rem >= 9 || rem == 5 || rem == 6 {
        MR
    } else if rem >= 3 {
        4
    } else {
        2
    }
}

/// The height of the next row tile of the AVX-512 path's tall tiles (up to 12 rows × 2
/// vectors) when `rem` rows are left: 12, 8, 4 or 2 (the last row repeated in a tile that
/// holds fewer). No sum depends on it. [`conv_dx`](super::conv_dx)'s 16-pixel channel tiles take
/// the same heights (16 = 12 + 4, 32 = 12 + 12 + 8, 64 = 5 × 12 + 4).
pub(crate) fn tall_height(rem: usize) -> usize {
    if rem >= 12 {
        12
    } else if rem >= 7 {
        8
    } else if rem >= 3 {
        4
    } else {
        2
    }
}

/// An instruction-set path of [`Gemm`]. Every path computes every element in the order of the
/// module docs, so they agree bit for bit.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Isa {
    /// Scalar fused multiply-adds, row by row: any CPU.
    Portable,
    /// The AVX2 + FMA microkernels (x86-64 with both features).
    Avx2Fma,
    /// The AVX-512 microkernels (x86-64 with AVX-512F besides AVX2 + FMA): 16-lane vectors in
    /// 32 registers, the last vector of a tile masked to the columns left (so no scalar edge).
    /// The transposes, the pooling and conv6's input gradient (rows of 8) take the AVX2 code.
    Avx512,
}

impl Isa {
    /// Every path, portable first.
    pub const ALL: [Isa; 3] = [Isa::Portable, Isa::Avx2Fma, Isa::Avx512];

    /// The path production code takes on this CPU: the widest it has (AVX-512, else AVX2 + FMA,
    /// else portable).
    pub fn detected() -> Isa {
        if avx512() {
            Isa::Avx512
        } else if avx2_fma() {
            Isa::Avx2Fma
        } else {
            Isa::Portable
        }
    }

    /// Whether this CPU can run the path.
    pub fn is_available(self) -> bool {
        match self {
            Isa::Portable => true,
            Isa::Avx2Fma => avx2_fma(),
            Isa::Avx512 => avx512(),
        }
    }

    /// Whether the path may run the AVX2 code (the AVX2 and AVX-512 paths; the kernels without
    /// an AVX-512 version of their own run it on both).
    pub fn has_avx2(self) -> bool {
        matches!(self, Isa::Avx2Fma | Isa::Avx512)
    }

    /// The paths this CPU can run, portable first.
    pub fn available() -> Vec<Isa> {
        Isa::ALL.into_iter().filter(|i| i.is_available()).collect()
    }
}

thread_local! {
    /// The path [`force_isa`] set on this thread (`None`: [`Isa::detected`]).
    static FORCED: Cell<Option<Isa>> = const { Cell::new(None) };
}

/// Test hook: every [`Gemm::run`] / [`Gemm::run_raw`], transpose and pooling on the calling
/// thread takes `isa` (`None`: back to detection, the default); returns the previous setting.
/// To run a whole network on one path, set it on every thread of a rayon pool
/// (`start_handler`) and work inside that pool. Production code never calls it.
///
/// # Panics
/// If this CPU cannot run `isa`.
pub fn force_isa(isa: Option<Isa>) -> Option<Isa> {
    if let Some(i) = isa {
        assert!(i.is_available(), "{i:?} is not available on this CPU");
    }
    FORCED.with(|f| f.replace(isa))
}

/// The path the kernels take on the calling thread: the one [`force_isa`] set, else
/// [`Isa::detected`]. The matrix product, the transposes and the pooling all follow it.
pub fn current_isa() -> Isa {
    FORCED.with(Cell::get).unwrap_or_else(Isa::detected)
}

/// Whether the AVX-512 path runs on this CPU (AVX-512F, AVX2 and FMA).
pub fn avx512() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        std::is_x86_feature_detected!("avx512f") && avx2_fma()
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        false
    }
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

/// Calls `tile(i, h, mr, j, w)` for every tile of an `m × n` product: rows `i..i + mr` (a tile
/// of height `h = height(m − i)`, holding `mr = min(h, m − i)` rows) and columns `j..j + w`
/// (`w = strip(j)`), in one of two orders (the order changes no element's sum, only what stays
/// in cache). Tall and narrow products (the weight gradient `dWᵀ += col · dyᵀ`, m = K ≫ n =
/// Cout), and accumulating ones, run row tiles outermost, so the tile's rows of A (k long) stay
/// in L1 while it passes over the column strips of B, A is read once, and C is walked in its own
/// row order; the rest column strips outermost, so a strip of B stays in cache while every row
/// tile of A passes over it. Both paths' tiles take this walk.
#[inline(always)]
fn walk_tiles(
    m: usize,
    n: usize,
    accumulate: bool,
    strip: impl Fn(usize) -> usize,
    height: impl Fn(usize) -> usize,
    mut tile: impl FnMut(usize, usize, usize, usize, usize),
) {
    let height = |i: usize| {
        let h = height(m - i);
        (h, h.min(m - i))
    };
    if accumulate || (n <= ROW_MAJOR_ORDER_MAX_N && m > n) {
        let mut i = 0;
        while i < m {
            let (h, mr) = height(i);
            let mut j = 0;
            while j < n {
                let w = strip(j);
                tile(i, h, mr, j, w);
                j += w;
            }
            i += mr;
        }
    } else {
        let mut j = 0;
        while j < n {
            let w = strip(j);
            let mut i = 0;
            while i < m {
                let (h, mr) = height(i);
                tile(i, h, mr, j, w);
                i += mr;
            }
            j += w;
        }
    }
}

/// One tile of `C` as both paths' microkernels read it: rows `rows` of `A` (offsets; the last
/// valid one repeated past `mr`), the vectors of its columns at `voff` from the start of a row of
/// `B`, and `c` its first element in `C`. `ROWS` and `VECS` are the path's largest tile.
#[derive(Clone, Copy)]
struct Tile<'a, R, const ROWS: usize, const VECS: usize> {
    k: usize,
    a: &'a [f32],
    /// `A`'s column stride.
    acs: usize,
    rows: [usize; ROWS],
    aseg: Seg,
    b: *const f32,
    /// Where each vector of the tile's columns lies from the start of a row of `B`.
    voff: [usize; VECS],
    brows: R,
    c: *mut f32,
    ldc: usize,
    start: [f32; ROWS],
    mr: usize,
    relu: bool,
    /// Start from `C` (rows past `mr` from row `mr − 1`, never stored).
    accumulate: bool,
}

impl<'a, R: Rows, const ROWS: usize, const VECS: usize> Tile<'a, R, ROWS, VECS> {
    /// The tile at rows `i..i + mr` and columns from `j` of the product, with vectors of `lanes`
    /// columns.
    ///
    /// # Safety
    /// Row `i`, column `j` is inside `C` (the tile is part of the product).
    #[inline(always)]
    unsafe fn new<RA: Rows>(
        g: &Spec<'a, RA, R>,
        c: *mut f32,
        i: usize,
        mr: usize,
        j: usize,
        lanes: usize,
    ) -> Self {
        Tile {
            k: g.k,
            a: g.a,
            acs: g.acs,
            // Rows past m repeat the last row (loaded, never stored).
            rows: std::array::from_fn(|r| g.arows.at(i + r.min(mr - 1))),
            aseg: g.aseg,
            b: g.b.as_ptr(),
            // Each vector lies inside one segment of B's columns (j is a multiple of the
            // vector width, and so is a segment's length).
            voff: std::array::from_fn(|v| g.bseg.at(j + lanes * v)),
            brows: g.rows,
            // SAFETY: the caller's contract.
            c: unsafe { c.add(i * g.ldc + j) },
            ldc: g.ldc,
            start: std::array::from_fn(|r| g.start(i + r.min(mr - 1))),
            mr,
            relu: g.relu,
            accumulate: g.accumulate,
        }
    }
}

#[cfg(target_arch = "x86_64")]
mod x86 {
    use super::{MR, NR, Rows, Spec, Tile, tile_height, walk_tiles};
    use std::arch::x86_64::*;

    /// Tiles of up to `MR` rows × (`NR`, then 8, then single) columns, walked by [`walk_tiles`].
    #[target_feature(enable = "avx2,fma")]
    pub(super) unsafe fn gemm<RA: Rows, R: Rows>(g: &Spec<RA, R>, c: *mut f32) {
        let Spec {
            m, n, accumulate, ..
        } = *g;
        // Column strips of 16, then 8, then the scalar edge; row tiles of 6, else 4 or 2 with
        // the last rows repeated.
        let strip = |j: usize| {
            if n - j >= NR {
                NR
            } else if n - j >= 8 {
                8
            } else {
                n - j
            }
        };
        // SAFETY (the tiles): each is inside `C`, as `walk_tiles` promises.
        walk_tiles(
            m,
            n,
            accumulate,
            strip,
            tile_height,
            |i, h, mr, j, w| unsafe { run_tile(g, c, i, h, mr, j, w) },
        );
    }

    /// The tile of `C` at rows `i..i + mr` (height `h`, the last row repeated past `mr`) and
    /// columns `j..j + w`.
    ///
    /// # Safety
    /// As [`gemm`]; the tile is inside `C`.
    #[target_feature(enable = "avx2,fma")]
    #[inline]
    #[allow(clippy::too_many_arguments)]
    unsafe fn run_tile<RA: Rows, R: Rows>(
        g: &Spec<RA, R>,
        c: *mut f32,
        i: usize,
        h: usize,
        mr: usize,
        j: usize,
        w: usize,
    ) {
        // SAFETY: the tile is inside `C` (the caller's contract).
        let t: Tile<R, MR, 2> = unsafe { Tile::new(g, c, i, mr, j, 8) };
        // SAFETY: A rows and B columns j..j+w are in bounds (checked by the caller);
        // C rows i..i+mr, columns j..j+w are the caller's; this CPU has AVX2 and FMA
        // (the caller's contract).
        unsafe {
            match (h, w) {
                (MR, NR) => tile::<R, MR, 2>(&t),
                (4, NR) => tile::<R, 4, 2>(&t),
                (_, NR) => tile::<R, 2, 2>(&t),
                (MR, 8) => tile::<R, MR, 1>(&t),
                (4, 8) => tile::<R, 4, 1>(&t),
                (_, 8) => tile::<R, 2, 1>(&t),
                _ => edge(&t, w, |jj| g.bseg.at(j + jj)),
            }
        }
    }

    /// One `R × 8·NV` tile: `NV` vectors of `B` per row `l`, one broadcast of `A` per tile row
    /// (`R·NV` accumulators: 12 for the main 6 × 16 tile, which with 2 vectors of `B` and one
    /// broadcast fits the 16 AVX registers without spilling).
    #[target_feature(enable = "avx2,fma")]
    #[inline]
    unsafe fn tile<B: Rows, const R: usize, const NV: usize>(t: &Tile<B, MR, 2>) {
        let Tile {
            k,
            a,
            acs,
            rows,
            aseg,
            b,
            brows,
            voff,
            c,
            ldc,
            start,
            mr,
            relu,
            accumulate,
        } = *t;
        let ap = a.as_ptr();
        let mut acc = [[_mm256_setzero_ps(); NV]; R];
        for (r, (row, &s)) in acc.iter_mut().zip(&start).enumerate() {
            if accumulate {
                let cr = c.wrapping_add(r.min(mr - 1) * ldc);
                for (v, x) in row.iter_mut().enumerate() {
                    // SAFETY: C row min(r, mr − 1), columns 8v..8v+8 of the tile.
                    *x = unsafe { _mm256_loadu_ps(cr.add(8 * v)) };
                }
            } else {
                *row = [_mm256_set1_ps(s); NV];
            }
        }
        let rows: [*const f32; R] = std::array::from_fn(|r| ap.wrapping_add(rows[r]));
        // The reduction segment by segment of A's columns (one segment unless `aseg` says
        // otherwise), l in order.
        let (mut l0, mut seg_base) = (0, 0);
        while l0 < k {
            let l1 = k.min(l0.saturating_add(aseg.len));
            for l in l0..l1 {
                // SAFETY: row l of B has the tile's columns; A(rows[r], l) is in bounds.
                unsafe {
                    let brow = b.add(brows.at(l));
                    let mut bv = [_mm256_setzero_ps(); NV];
                    for (v, x) in bv.iter_mut().enumerate() {
                        *x = _mm256_loadu_ps(brow.add(voff[v]));
                    }
                    let off = seg_base + (l - l0) * acs;
                    for r in 0..R {
                        let av = _mm256_broadcast_ss(&*rows[r].add(off));
                        for v in 0..NV {
                            acc[r][v] = _mm256_fmadd_ps(av, bv[v], acc[r][v]);
                        }
                    }
                }
            }
            seg_base += aseg.step * acs;
            l0 = l1;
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
    unsafe fn edge<B: Rows>(t: &Tile<B, MR, 2>, w: usize, bcol: impl Fn(usize) -> usize) {
        for r in 0..t.mr {
            for jj in 0..w {
                let mut s = if t.accumulate {
                    // SAFETY: C row r, column jj of the tile.
                    unsafe { *t.c.add(r * t.ldc + jj) }
                } else {
                    t.start[r]
                };
                let bj = bcol(jj);
                for l in 0..t.k {
                    // SAFETY: as in `tile`.
                    let bv = unsafe { *t.b.add(t.brows.at(l) + bj) };
                    s = t.a[t.rows[r] + t.aseg.at(l) * t.acs].mul_add(bv, s);
                }
                // SAFETY: C row r, column jj of the tile.
                unsafe { *t.c.add(r * t.ldc + jj) = if t.relu { s.max(0.0) } else { s } };
            }
        }
    }
}

#[cfg(target_arch = "x86_64")]
mod x512 {
    use super::{Rows, Spec, Tile, tall_height, tile_height, walk_tiles};
    use std::arch::x86_64::*;

    /// The most rows of a tile (12 × 2 vectors = 24 accumulators).
    const MR: usize = 12;

    /// Whether a product this wide takes the tall tiles (up to 12 rows × 2 vectors, 32 columns)
    /// rather than the wide ones (up to 6 rows × 4 vectors, 64 columns): each keeps 24 of the 32
    /// registers accumulating.
    fn tall(n: usize) -> bool {
        n <= 32
    }

    /// Tiles of 16-lane vectors, the last masked to the columns left, walked by [`walk_tiles`].
    ///
    /// # Safety
    /// AVX-512F is present; [`Spec::check`] has passed; `c` as [`super::Gemm::run_raw`] requires.
    #[target_feature(enable = "avx512f,avx2,fma")]
    pub(super) unsafe fn gemm<RA: Rows, R: Rows>(g: &Spec<RA, R>, c: *mut f32) {
        let Spec {
            m, n, accumulate, ..
        } = *g;
        let tall = tall(n);
        let width = if tall { 32 } else { 64 };
        let strip = |j: usize| width.min(n - j);
        let height = if tall { tall_height } else { tile_height };
        // SAFETY (the tiles): each is inside `C`, as `walk_tiles` promises.
        walk_tiles(m, n, accumulate, strip, height, |i, h, mr, j, w| unsafe {
            run_tile(g, c, i, h, mr, j, w)
        });
    }

    /// The tile of `C` at rows `i..i + mr` (height `h`) and columns `j..j + w` (`w` ≤ 64).
    ///
    /// # Safety
    /// As [`gemm`]; the tile is inside `C`.
    #[target_feature(enable = "avx512f,avx2,fma")]
    #[inline]
    #[allow(clippy::too_many_arguments)]
    unsafe fn run_tile<RA: Rows, R: Rows>(
        g: &Spec<RA, R>,
        c: *mut f32,
        i: usize,
        h: usize,
        mr: usize,
        j: usize,
        w: usize,
    ) {
        let tail = w % 16;
        // The columns of the last vector that the tile holds (all 16 if the width is whole).
        let mask: u16 = if tail == 0 { !0 } else { (1u16 << tail) - 1 };
        // SAFETY: the tile is inside `C` (the caller's contract).
        let t: Tile<R, MR, 4> = unsafe { Tile::new(g, c, i, mr, j, 16) };
        let nv = w.div_ceil(16);
        // SAFETY: A rows and B columns j..j+w are in bounds (checked by the caller), and the
        // masked last vector touches no column past w; C rows i..i+mr, columns j..j+w are the
        // caller's; this CPU has AVX-512F (the caller's contract).
        unsafe {
            match (h, nv) {
                (12, 2) => tile::<R, 12, 2>(&t, mask),
                (12, _) => tile::<R, 12, 1>(&t, mask),
                (8, 2) => tile::<R, 8, 2>(&t, mask),
                (8, _) => tile::<R, 8, 1>(&t, mask),
                (6, 4) => tile::<R, 6, 4>(&t, mask),
                (6, 3) => tile::<R, 6, 3>(&t, mask),
                (6, 2) => tile::<R, 6, 2>(&t, mask),
                (6, _) => tile::<R, 6, 1>(&t, mask),
                (4, 4) => tile::<R, 4, 4>(&t, mask),
                (4, 3) => tile::<R, 4, 3>(&t, mask),
                (4, 2) => tile::<R, 4, 2>(&t, mask),
                (4, _) => tile::<R, 4, 1>(&t, mask),
                (_, 4) => tile::<R, 2, 4>(&t, mask),
                (_, 3) => tile::<R, 2, 3>(&t, mask),
                (_, 2) => tile::<R, 2, 2>(&t, mask),
                _ => tile::<R, 2, 1>(&t, mask),
            }
        }
    }

    /// One `R × 16·NV` tile (at most 16·NV columns: the last vector masked): `NV` vectors of `B`
    /// per row `l`, one broadcast of `A` per tile row, `R·NV` accumulators (at most 24, with
    /// `NV` loads and a broadcast: within the 32 registers).
    #[target_feature(enable = "avx512f,avx2,fma")]
    #[inline]
    unsafe fn tile<B: Rows, const R: usize, const NV: usize>(t: &Tile<B, MR, 4>, mask: u16) {
        let Tile {
            k,
            a,
            acs,
            rows,
            aseg,
            b,
            brows,
            voff,
            c,
            ldc,
            start,
            mr,
            relu,
            accumulate,
        } = *t;
        let masks: [u16; NV] = std::array::from_fn(|v| if v + 1 == NV { mask } else { !0 });
        let ap = a.as_ptr();
        let mut acc = [[_mm512_setzero_ps(); NV]; R];
        for (r, (row, &s)) in acc.iter_mut().zip(&start).enumerate() {
            if accumulate {
                let cr = c.wrapping_add(r.min(mr - 1) * ldc);
                for (v, x) in row.iter_mut().enumerate() {
                    // SAFETY: C row min(r, mr − 1), the tile's columns of vector v.
                    *x = unsafe { _mm512_maskz_loadu_ps(masks[v], cr.add(16 * v)) };
                }
            } else {
                *row = [_mm512_set1_ps(s); NV];
            }
        }
        let rows: [*const f32; R] = std::array::from_fn(|r| ap.wrapping_add(rows[r]));
        // The reduction segment by segment of A's columns, l in order (as the AVX2 tile).
        let (mut l0, mut seg_base) = (0, 0);
        while l0 < k {
            let l1 = k.min(l0.saturating_add(aseg.len));
            for l in l0..l1 {
                // SAFETY: row l of B has the tile's columns (the last vector masked to them);
                // A(rows[r], l) is in bounds.
                unsafe {
                    let brow = b.add(brows.at(l));
                    let mut bv = [_mm512_setzero_ps(); NV];
                    for (v, x) in bv.iter_mut().enumerate() {
                        *x = if v + 1 == NV {
                            _mm512_maskz_loadu_ps(mask, brow.add(voff[v]))
                        } else {
                            _mm512_loadu_ps(brow.add(voff[v]))
                        };
                    }
                    let off = seg_base + (l - l0) * acs;
                    for r in 0..R {
                        let av = _mm512_set1_ps(*rows[r].add(off));
                        for v in 0..NV {
                            acc[r][v] = _mm512_fmadd_ps(av, bv[v], acc[r][v]);
                        }
                    }
                }
            }
            seg_base += aseg.step * acs;
            l0 = l1;
        }
        let zero = _mm512_setzero_ps();
        for (r, row) in acc.iter().enumerate().take(mr) {
            for (v, &x) in row.iter().enumerate() {
                // max(x, 0) returns 0 for NaN, as f32::max(x, 0.0) does.
                let y = if relu { _mm512_max_ps(x, zero) } else { x };
                // SAFETY: C row r, the tile's columns of vector v.
                unsafe { _mm512_mask_storeu_ps(c.add(r * ldc + 16 * v), masks[v], y) };
            }
        }
    }
}
