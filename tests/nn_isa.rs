//! Contract: every instruction-set path of every kernel that chooses one at run time gives the
//! same bits. Those kernels are the network's matrix product ([`Gemm`]: the convolutions'
//! forward product `W · col`, input gradient `Wᵀ · dy` and weight gradient `dWᵀ += col · dyᵀ`,
//! and the dense layers' products), conv2–6's input gradient as a direct correlation
//! (`nn::conv_dx`, which must also equal the product and scatter), conv1's weight gradient over
//! its input channels-last (`nn::conv_dw`, AVX-512 only, which must equal the product) and its
//! channels-last padding, the transposes and the even/odd split the products read
//! (`nn::transpose`), the pooling (`nn::pool`) and the backward's ReLU mask and bias sum
//! (`nn::conv::mask_and_sum`, and four channels at a time); their paths are [`Isa::ALL`]: portable
//! (scalar), AVX2 (+ FMA for the product) and AVX-512 (the product and `conv_dx` with 16-lane
//! vectors; the rest runs the AVX2 code there). The tests compare the paths this CPU has and
//! print which those are, so a note on a machine without AVX-512F can say that path ran nowhere.
//!
//! Each path is compared with [`Gemm::naive`] on the production shapes (each convolution's
//! forward blocks and input-gradient blocks, with the strides the network uses) and on awkward
//! ones, and whole forward + backward passes of the production and an awkward network are
//! compared with every kernel of the pass (products, transposes, pooling) forced onto each
//! path ([`force_isa`]).

use crate::bits;
use rand_core::{Rng, SeedableRng};
use rand_pcg::Pcg64;
use rearrange::nn::conv::{BACKWARD_BLOCK, BLOCK, ConvGeom, col_ld, dw_ld};
use rearrange::nn::gemm::{AView, Gemm, GemmARows, GemmRows, Isa, RowStarts, Seg, force_isa};
use rearrange::nn::transpose::{transpose_into, transpose_naive};
use rearrange::nn::{Arch, Layer, QNet};

fn uniform(rng: &mut Pcg64, n: usize, lo: f32, hi: f32) -> Vec<f32> {
    (0..n)
        .map(|_| lo + (hi - lo) * ((rng.next_u32() >> 8) as f32 / (1u32 << 24) as f32))
        .collect()
}

/// Says which paths run here and which this CPU cannot run (compared nowhere in this run).
fn note_paths() -> Vec<Isa> {
    let available = Isa::available();
    eprintln!(
        "gemm paths compared: {available:?} (detected: {:?}); not on this CPU, so not compared: \
         {:?}",
        Isa::detected(),
        Isa::ALL
            .iter()
            .filter(|i| !available.contains(i))
            .collect::<Vec<_>>(),
    );
    available
}

/// `n` uniform values in [−1, 1) of which about a quarter are +0 and an eighth −0, as a
/// ReLU-masked gradient holds.
fn gradient_with_zeros(rng: &mut Pcg64, n: usize) -> Vec<f32> {
    let mut dy = uniform(rng, n, -1.0, 1.0);
    for (i, v) in dy.iter_mut().enumerate() {
        match rng.next_u32() % 4 {
            0 => *v = 0.0,
            1 if i % 2 == 0 => *v = -0.0,
            _ => {}
        }
    }
    dy
}

/// Runs `f` with every kernel on the calling thread forced onto `isa`, then restores the path.
fn on_path<T>(isa: Isa, f: impl FnOnce() -> T) -> T {
    let before = force_isa(Some(isa));
    let out = f();
    force_isa(before);
    out
}

/// The three kinds of product, for [`check_paths`].
trait Product {
    fn dims(&self) -> (usize, usize, usize);
    fn naive(&self, c: &mut [f32]);
    fn run_isa(&self, isa: Isa, c: &mut [f32]);
}

/// [`Product`] for each kind (the same three methods, the type's own).
macro_rules! product {
    ($($t:ident),*) => {$(
        impl Product for $t<'_> {
            fn dims(&self) -> (usize, usize, usize) {
                (self.m, self.n, self.ldc)
            }
            fn naive(&self, c: &mut [f32]) {
                $t::naive(self, c)
            }
            fn run_isa(&self, isa: Isa, c: &mut [f32]) {
                $t::run_isa(self, isa, c)
            }
        }
    )*};
}

product!(Gemm, GemmRows, GemmARows);

/// Runs `product` on every available path and naively; all must agree bit for bit (`C`
/// starts as NaN, so an element no path writes is seen too).
fn check_paths(tag: &str, product: &impl Product, clen: usize, paths: &[Isa]) {
    check_paths_from(tag, product, &vec![f32::NAN; clen], paths)
}

/// [`check_paths`] with `C` starting as `c0` (an `accumulate` product continues from it).
fn check_paths_from(tag: &str, product: &impl Product, c0: &[f32], paths: &[Isa]) {
    let (m, n, ldc) = product.dims();
    let mut want = c0.to_vec();
    product.naive(&mut want);
    for &isa in paths {
        let mut got = c0.to_vec();
        product.run_isa(isa, &mut got);
        for i in 0..m {
            for j in 0..n {
                let (g, w) = (got[i * ldc + j], want[i * ldc + j]);
                assert_eq!(
                    g.to_bits(),
                    w.to_bits(),
                    "{tag} on {isa:?}: C[{i}, {j}] = {g}, naive {w}"
                );
            }
        }
    }
}

/// The production convolutions (conv1–conv6 of [`Arch::default`]).
fn production_convs() -> Vec<ConvGeom> {
    vec![
        ConvGeom::new(3, 128, 128, 16, 5, 2, 2),
        ConvGeom::new(16, 32, 32, 32, 3, 1, 1),
        ConvGeom::new(32, 32, 32, 32, 3, 1, 1),
        ConvGeom::new(32, 16, 16, 64, 3, 1, 1),
        ConvGeom::new(64, 16, 16, 64, 3, 1, 1),
        ConvGeom::new(64, 8, 8, 64, 3, 1, 1),
    ]
}

/// Every forward block (`W · col`, bias, ReLU, written into the `Cout × Ho·Wo` output) and
/// every input-gradient block (`Wᵀ · dy` into the padded `dcol`) of each production
/// convolution, with the widths, strides and views the network uses.
#[test]
fn gemm_paths_agree_on_production_shapes() {
    let paths = note_paths();
    let mut rng = Pcg64::seed_from_u64(44);
    for (li, g) in production_convs().iter().enumerate() {
        let (hw, kd) = (g.hw_out(), g.kdim());
        let w = uniform(&mut rng, g.cout * kd, -0.2, 0.2);
        let bias = uniform(&mut rng, g.cout, -0.1, 0.1);
        // Forward: the distinct block widths of the fixed column parts.
        let mut widths: Vec<usize> = (0..2)
            .flat_map(|j| {
                let (q0, q1) = g.part(j);
                (q0..q1)
                    .step_by(BLOCK)
                    .map(move |p0| q1.min(p0 + BLOCK) - p0)
            })
            .collect();
        widths.dedup();
        for n in widths {
            let ld = col_ld(n);
            let col = uniform(&mut rng, kd * ld, 0.0, 1.0);
            let fwd = Gemm {
                m: g.cout,
                n,
                k: kd,
                a: AView {
                    data: &w,
                    rs: kd,
                    cs: 1,
                },
                b: &col,
                ldb: ld,
                ldc: hw,
                init: &bias,
                relu: true,
                accumulate: false,
            };
            check_paths(
                &format!("conv{} forward n {n}", li + 1),
                &fwd,
                (g.cout - 1) * hw + n,
                &paths,
            );
        }
        // Input gradient: dcol = Wᵀ · dy over blocks of BACKWARD_BLOCK columns of dy.
        let n = hw.min(BACKWARD_BLOCK);
        let dy = uniform(&mut rng, g.cout * hw, -1.0, 1.0);
        let ld = col_ld(n);
        let bwd = Gemm {
            m: kd,
            n,
            k: g.cout,
            a: AView {
                data: &w,
                rs: 1,
                cs: kd,
            },
            b: &dy,
            ldb: hw,
            ldc: ld,
            init: &[],
            relu: false,
            accumulate: false,
        };
        check_paths(
            &format!("conv{} input gradient n {n}", li + 1),
            &bwd,
            (kd - 1) * ld + n,
            &paths,
        );
        // Weight gradient: dWᵀ (K × cp) += col · dyᵀ, continuing from a non-zero dWᵀ.
        let cp = dw_ld(g.cout);
        let col = uniform(&mut rng, kd * ld, 0.0, 1.0);
        let dyt = uniform(&mut rng, n * cp, -1.0, 1.0);
        let dwt = Gemm {
            m: kd,
            n: cp,
            k: n,
            a: AView {
                data: &col,
                rs: ld,
                cs: 1,
            },
            b: &dyt,
            ldb: cp,
            ldc: cp,
            init: &[],
            relu: false,
            accumulate: true,
        };
        let c0 = uniform(&mut rng, kd * cp, -1.0, 1.0);
        check_paths_from(
            &format!("conv{} weight gradient n {n}", li + 1),
            &dwt,
            &c0,
            &paths,
        );
    }
}

/// Awkward shapes: every tile (6/4/2 rows × 16/8 columns and the scalar edge), row counts that
/// leave 1–5 rows, both views of `A`, padded strides, `k` = 0 and 1, with and without bias and
/// ReLU, and inputs with negative zeros, ties at zero for the ReLU, and huge and tiny values.
#[test]
fn gemm_paths_agree_on_awkward_shapes() {
    let paths = note_paths();
    let mut rng = Pcg64::seed_from_u64(45);
    // n: the AVX2 strips (16, 8, the scalar edge) and the AVX-512 ones (tall up to 32, wide up
    // to 64, the last vector masked); m: both paths' tile heights (up to 6, and up to 12).
    for m in [1, 2, 3, 4, 5, 6, 7, 11, 13, 25, 64, 65] {
        for n in [1, 5, 8, 9, 16, 17, 23, 31, 32, 33, 40, 64, 65, 129] {
            for k in [0, 1, 2, 3, 27, 75, 577] {
                let transposed = (m + n + k) % 2 == 1;
                let relu = (m + 2 * n + k) % 3 != 0;
                let biased = (m * k + n) % 2 == 0;
                let (ldb, ldc) = (n + (k % 5), n + (m % 3));
                let mut a = uniform(&mut rng, (m * k).max(1), -1.0, 1.0);
                let mut b = uniform(&mut rng, (k.max(1) - 1) * ldb + n, -1.0, 1.0);
                // A few special values: −0, huge and tiny magnitudes.
                for (i, v) in a.iter_mut().enumerate().step_by(7) {
                    *v = [-0.0, 1e17, 1e-30, -3.5][i % 4];
                }
                for (i, v) in b.iter_mut().enumerate().step_by(11) {
                    *v = [-0.0, 0.0, 1e-20, 2e17][i % 4];
                }
                let init = if biased {
                    uniform(&mut rng, m, -1.0, 1.0)
                } else {
                    Vec::new()
                };
                let view = if transposed {
                    AView {
                        data: &a,
                        rs: 1,
                        cs: m,
                    }
                } else {
                    AView {
                        data: &a,
                        rs: k,
                        cs: 1,
                    }
                };
                let product = Gemm {
                    m,
                    n,
                    k,
                    a: view,
                    b: &b,
                    ldb,
                    ldc,
                    init: &init,
                    relu,
                    accumulate: false,
                };
                check_paths(
                    &format!("m {m} n {n} k {k} transposed {transposed} relu {relu}"),
                    &product,
                    (m - 1) * ldc + n,
                    &paths,
                );
                // The same product continuing from a `C` with special values.
                let mut c0 = uniform(&mut rng, (m - 1) * ldc + n, -1.0, 1.0);
                for (i, v) in c0.iter_mut().enumerate().step_by(5) {
                    *v = [-0.0, 1e17, 1e-30, 0.0][i % 4];
                }
                let acc = Gemm {
                    init: &[],
                    accumulate: true,
                    ..product
                };
                check_paths_from(
                    &format!("m {m} n {n} k {k} transposed {transposed} relu {relu} accumulate"),
                    &acc,
                    &c0,
                    &paths,
                );
            }
        }
    }
}

/// [`GemmRows`] (`B` by a table of row starts): the implicit-im2col forward segments of the
/// production convolutions that take that path (conv1–conv5: padded input phases, one output
/// row of 64, 32 or 16 columns, and each column part's whole rows as one product with
/// [`Seg`]mented columns, as the network runs them), and awkward shapes with scattered, repeated
/// and descending row starts and with segments of 16 or 32 columns.
#[test]
fn gemm_rows_paths_agree() {
    use rearrange::nn::conv::{implicit_im2col, implicit_offsets, padded_len, phase_width};
    let paths = note_paths();
    let mut rng = Pcg64::seed_from_u64(46);
    let mut production = 0;
    for g in production_convs().iter().filter(|g| implicit_im2col(g)) {
        let kd = g.kdim();
        let padded = uniform(&mut rng, padded_len(g), 0.0, 1.0);
        let w = uniform(&mut rng, g.cout * kd, -0.2, 0.2);
        let bias = uniform(&mut rng, g.cout, -0.1, 0.1);
        let mut offs = Vec::new();
        implicit_offsets(g, &mut offs);
        let offs = RowStarts::new(offs);
        let row_step = g.stride * phase_width(g);
        // (what, B's first row start, n, B's column segments): single output rows, and each
        // column part's whole output rows as one product (B's columns in segments of `wo`, a
        // padded row apart), as the network's forward runs them.
        let rows = [0, g.ho / 2, g.ho - 1]
            .map(|oy| (format!("row {oy}"), oy * row_step, g.wo, Seg::WHOLE));
        let parts = [0, 1].map(|part| {
            let (q0, q1) = g.part(part);
            assert!(
                q0 % g.wo == 0 && q1 % g.wo == 0,
                "{g:?} parts are whole rows"
            );
            let cols = Seg::new(g.wo, row_step);
            (
                format!("part {part}"),
                (q0 / g.wo) * row_step,
                q1 - q0,
                cols,
            )
        });
        for (what, b0, n, cols) in rows.into_iter().chain(parts) {
            let product = GemmRows {
                m: g.cout,
                n,
                k: kd,
                a: AView {
                    data: &w,
                    rs: kd,
                    cs: 1,
                },
                b: &padded[b0..],
                offs: &offs,
                cols,
                ldc: g.hw_out(),
                init: &bias,
                relu: true,
                accumulate: false,
            };
            check_paths(
                &format!("conv {g:?} implicit {what}"),
                &product,
                (g.cout - 1) * g.hw_out() + n,
                &paths,
            );
            production += 1;
        }
    }
    assert_eq!(production, 5 * 5, "conv1–conv5 take the implicit path");
    // Columns in one segment, or in segments of 16 or 32, packed or apart (n ending inside a
    // segment or a vector).
    let segments = [
        Seg::WHOLE,
        Seg::new(16, 16),
        Seg::new(16, 19),
        Seg::new(32, 53),
    ];
    for m in [1, 2, 5, 6, 7, 16, 33] {
        for n in [1, 7, 8, 9, 16, 17, 32, 41, 65] {
            for (k, cols) in [0, 1, 3, 9, 50]
                .into_iter()
                .flat_map(|k| segments.map(|cols| (k, cols)))
            {
                let span = cols.at(n - 1) + 1;
                let blen = 200 + span;
                let b = uniform(&mut rng, blen, -1.0, 1.0);
                // Scattered starts, some repeated, some descending.
                let offs: Vec<usize> = (0..k)
                    .map(|l| (l * 37 + (l % 3) * 11) % (blen - span + 1))
                    .collect();
                // Sometimes a longer table than k: the bounds check takes the first k only.
                let mut offs = offs;
                if k % 2 == 1 {
                    offs.push(blen * 10);
                }
                let offs = RowStarts::new(offs);
                let a = uniform(&mut rng, (m * k).max(1), -1.0, 1.0);
                let init = if (m + n) % 2 == 0 {
                    uniform(&mut rng, m, -1.0, 1.0)
                } else {
                    Vec::new()
                };
                let ldc = n + (k % 4);
                let product = GemmRows {
                    m,
                    n,
                    k,
                    a: AView {
                        data: &a,
                        rs: k,
                        cs: 1,
                    },
                    b: &b,
                    offs: &offs,
                    cols,
                    ldc,
                    init: &init,
                    relu: (m + k) % 2 == 0,
                    accumulate: false,
                };
                check_paths(
                    &format!("rows m {m} n {n} k {k} {cols:?}"),
                    &product,
                    (m - 1) * ldc + n,
                    &paths,
                );
            }
        }
    }
}

/// [`GemmARows`] (`A` by a table of row starts): conv1's weight-gradient segments (`dWᵀ += col ·
/// dyᵀ`, `A`'s rows read from the padded input phases, one output row of 64 pixels, accumulating
/// into a nonzero `dWᵀ`), every layer's whole-block product as the network runs it (`A`'s
/// columns in [`Seg`]ments of a row), and awkward shapes (heights
/// that end in tiles of 4, 2 or a repeated row; widths with 8-wide strips and a scalar edge)
/// with scattered, repeated and descending row starts, starting from `init`, zero or `C`.
#[test]
fn gemm_a_rows_paths_agree() {
    use rearrange::nn::conv::{dw_ld, implicit_offsets, padded_len, phase_width};
    let paths = note_paths();
    let mut rng = Pcg64::seed_from_u64(47);
    for g in production_convs() {
        let (kd, cp) = (g.kdim(), dw_ld(g.cout));
        let padded = uniform(&mut rng, padded_len(&g), 0.0, 1.0);
        let mut offs = Vec::new();
        implicit_offsets(&g, &mut offs);
        let offs = RowStarts::new(offs);
        let row_step = g.stride * phase_width(&g);
        let n = g.hw_out().min(BACKWARD_BLOCK);
        let dyt = uniform(&mut rng, n * cp, -1.0, 1.0);
        let c0 = uniform(&mut rng, kd * cp, -1.0, 1.0);
        // (what, A's first row start, k, A's column segments): conv1's single output rows (the
        // strided layers' product per row segment), and every layer's first and last block of
        // whole output rows as one product (A's columns in segments of `wo`, a padded row
        // apart), as the network's backward runs them.
        let rows = [0, g.ho / 2, g.ho - 1]
            .into_iter()
            .filter(|_| g.stride > 1)
            .map(|oy| (format!("row {oy}"), oy * row_step, g.wo, Seg::WHOLE));
        let blocks = [0, g.hw_out() - n].into_iter().map(|p0| {
            let cols = Seg::new(g.wo, row_step);
            (format!("block at {p0}"), (p0 / g.wo) * row_step, n, cols)
        });
        for (what, a0, k, a_cols) in rows.chain(blocks) {
            let product = GemmARows {
                m: kd,
                n: cp,
                k,
                a: &padded[a0..],
                a_offs: &offs,
                a_cols,
                b: &dyt,
                ldb: cp,
                ldc: cp,
                init: &[],
                relu: false,
                accumulate: true,
            };
            check_paths_from(
                &format!("{g:?} weight gradient, {what}"),
                &product,
                &c0,
                &paths,
            );
        }
    }
    for m in [1, 2, 5, 6, 7, 8, 13, 16, 33] {
        for n in [1, 7, 8, 9, 16, 17, 32] {
            for k in [0, 1, 3, 9, 50] {
                // Segments of A's columns: one, or of 1, 3 or 8 columns with gaps.
                let a_cols =
                    [Seg::WHOLE, Seg::new(1, 2), Seg::new(3, 8), Seg::new(8, 8)][(m + n + k) % 4];
                let span = if k == 0 { 0 } else { a_cols.at(k - 1) + 1 };
                let alen = 300 + span;
                let a = uniform(&mut rng, alen, -1.0, 1.0);
                let a_offs: Vec<usize> = (0..m)
                    .map(|i| (i * 41 + (i % 3) * 7) % (alen - span + 1))
                    .collect();
                let a_offs = RowStarts::new(a_offs);
                let ldb = n + (m % 3);
                let b = uniform(&mut rng, (k.max(1) - 1) * ldb + n, -1.0, 1.0);
                let ldc = n + (k % 4);
                let clen = (m - 1) * ldc + n;
                for (start, accumulate) in [("init", false), ("zero", false), ("C", true)] {
                    let init = if start == "init" {
                        uniform(&mut rng, m, -1.0, 1.0)
                    } else {
                        Vec::new()
                    };
                    let product = GemmARows {
                        m,
                        n,
                        k,
                        a: &a,
                        a_offs: &a_offs,
                        a_cols,
                        b: &b,
                        ldb,
                        ldc,
                        init: &init,
                        relu: (m + k) % 2 == 0,
                        accumulate,
                    };
                    let c0 = if accumulate {
                        uniform(&mut rng, clen, -1.0, 1.0)
                    } else {
                        vec![f32::NAN; clen]
                    };
                    check_paths_from(
                        &format!("a rows m {m} n {n} k {k} {a_cols:?} from {start}"),
                        &product,
                        &c0,
                        &paths,
                    );
                }
            }
        }
    }
}

/// B's column segments must be whole 16-lane vectors (a tile's vector never straddles two).
#[test]
#[should_panic(expected = "B's column segments must be a multiple of 16 long")]
fn gemm_rows_refuses_segments_of_part_vectors() {
    let (b, offs) = (vec![0.0f32; 64], RowStarts::new(vec![0]));
    let mut c = vec![0.0f32; 24];
    GemmRows {
        m: 1,
        n: 24,
        k: 1,
        a: AView {
            data: &[1.0],
            rs: 1,
            cs: 1,
        },
        b: &b,
        offs: &offs,
        cols: Seg::new(12, 14),
        ldc: 24,
        init: &[],
        relu: false,
        accumulate: false,
    }
    .run(&mut c);
}

/// A row table shorter than `m` is refused, with `k = 0` too (the tiles read every row's start).
#[test]
#[should_panic(expected = "fewer A row offsets than m")]
fn gemm_a_rows_refuses_a_short_row_table() {
    let a_offs = RowStarts::new(vec![0, 1]);
    let mut c = vec![0.0f32; 3 * 8];
    GemmARows {
        m: 3,
        n: 8,
        k: 0,
        a: &[0.0; 4],
        a_offs: &a_offs,
        a_cols: Seg::WHOLE,
        b: &[],
        ldb: 8,
        ldc: 8,
        init: &[],
        relu: false,
        accumulate: false,
    }
    .run(&mut c);
}

/// Forward (Q-values) and backward (gradient) of `n` random inputs, every `Gemm` on `isa`, on
/// a 2-thread pool whose threads all have the path forced.
fn pass_on(arch: &Arch, n: usize, isa: Isa) -> (Vec<u32>, Vec<u32>) {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(2)
        .start_handler(move |_| {
            force_isa(Some(isa));
        })
        .build()
        .unwrap();
    pool.install(|| {
        let mut net = QNet::new(arch, 5).unwrap();
        let mut rng = Pcg64::seed_from_u64(6);
        let x = uniform(&mut rng, n * net.input_len(), 0.0, 1.0);
        let dq = uniform(&mut rng, n * net.num_actions(), -1.0, 1.0);
        let q = bits(net.forward(&x, n));
        net.zero_grad();
        net.backward(&x, n, &dq);
        (q, bits(net.grad()))
    })
}

fn check_network_paths(tag: &str, arch: &Arch, n: usize) {
    let paths = note_paths();
    let want = pass_on(arch, n, Isa::detected());
    for &isa in &paths {
        let got = pass_on(arch, n, isa);
        assert!(got.0 == want.0, "{tag}: Q-values on {isa:?} differ");
        let diff = got.1.iter().zip(&want.1).filter(|(a, b)| a != b).count();
        assert_eq!(diff, 0, "{tag}: {diff} gradient entries on {isa:?} differ");
    }
}

/// The production network's forward and backward on 2 images (groups of 0 and 1 image; each
/// convolution's forward in its two column parts), every path.
#[test]
fn network_pass_agrees_on_every_path() {
    check_network_paths("default network", &Arch::default(), 2);
}

/// An awkward network (stride 2, padding 0 and 2, odd sizes, a 1×1 convolution) on 3 inputs.
#[test]
fn awkward_network_pass_agrees_on_every_path() {
    use Layer::*;
    let arch = Arch {
        input: [3, 19, 13],
        layers: vec![
            Conv2d {
                out_channels: 7,
                kernel: 3,
                stride: 2,
                padding: 2,
            },
            Relu,
            Conv2d {
                out_channels: 5,
                kernel: 3,
                stride: 1,
                padding: 1,
            },
            Relu,
            MaxPool2d,
            Conv2d {
                out_channels: 9,
                kernel: 1,
                stride: 1,
                padding: 0,
            },
            Relu,
            Flatten,
            Linear { out_features: 5 },
        ],
    };
    check_network_paths("awkward network", &arch, 3);
}

/// The hook is per thread and undone by `None`.
#[test]
fn force_isa_is_per_thread_and_undone() {
    assert_eq!(force_isa(Some(Isa::Portable)), None);
    std::thread::spawn(|| assert_eq!(force_isa(None), None))
        .join()
        .unwrap();
    assert_eq!(force_isa(None), Some(Isa::Portable));
}

/// The transposes are copies: every path equals the naive one on every element, including the
/// zeroed padding columns, on the network's shapes (`dyᵀ` blocks of each convolution, `xᵀ` of
/// the dense layers) and on shapes that fill no 8 × 8 block or only some.
#[test]
fn transpose_paths_agree() {
    let paths = note_paths();
    let mut rng = Pcg64::seed_from_u64(44);
    let mut shapes: Vec<(usize, usize, usize, usize)> = Vec::new(); // rows, cols, lds, ldd
    for g in production_convs() {
        let hw = g.hw_out();
        let n = hw.min(BACKWARD_BLOCK);
        shapes.push((g.cout, n, hw, dw_ld(g.cout)));
    }
    for (n, fin) in [(1, 1024), (32, 1024), (32, 256), (5, 256)] {
        shapes.push((n, fin, fin, n.div_ceil(8) * 8));
    }
    for rows in [1, 3, 7, 8, 9, 16, 17] {
        for cols in [1, 5, 8, 13, 24, 31] {
            shapes.push((rows, cols, cols + rows % 3, rows + cols % 4));
        }
    }
    for (rows, cols, lds, ldd) in shapes {
        let src = uniform(&mut rng, (rows - 1) * lds + cols, -1.0, 1.0);
        // Garbage in `dst` first: every element must be written, the padding with zeros.
        let mut want = vec![f32::NAN; cols * ldd + 3];
        transpose_naive(&src, rows, cols, lds, &mut want, ldd);
        for c in 0..cols {
            for r in 0..ldd {
                let v = if r < rows { src[r * lds + c] } else { 0.0 };
                assert_eq!(
                    want[c * ldd + r].to_bits(),
                    v.to_bits(),
                    "naive {rows}x{cols}"
                );
            }
        }
        for &isa in &paths {
            let mut got = vec![f32::NAN; cols * ldd + 3];
            on_path(isa, || transpose_into(&src, rows, cols, lds, &mut got, ldd));
            assert_eq!(
                bits(&got[..cols * ldd]),
                bits(&want[..cols * ldd]),
                "{isa:?} rows {rows} cols {cols} lds {lds} ldd {ldd}"
            );
            assert!(
                got[cols * ldd..].iter().all(|v| v.is_nan()),
                "{isa:?} wrote past the end"
            );
        }
    }
}

/// The network's pooling on every path: forward (maxima and recorded entries) and backward
/// (with and without the ReLU mask) give the same bits, on widths that fill no 8-window chunk,
/// some, or some with a scalar tail, odd heights and widths, and values with ties, signed zeros
/// and NaN (the first maximum in row-major order must win as the scalar code picks it).
#[test]
fn maxpool_paths_agree() {
    use rearrange::nn::pool::{maxpool_backward_argmax, maxpool_forward_argmax};
    let paths = note_paths();
    let mut rng = Pcg64::seed_from_u64(45);
    let palette = [-1.0f32, -0.0, 0.0, 0.5, 1.0, 2.0, f32::NAN];
    let pick = |rng: &mut Pcg64, n: usize| -> Vec<f32> {
        (0..n)
            .map(|_| palette[rng.next_u32() as usize % palette.len()])
            .collect()
    };
    for (c, h) in [(1, 2), (3, 5), (2, 16)] {
        for w in [2, 3, 15, 16, 17, 31, 32, 33, 48, 50, 64, 65, 100] {
            let (ho, wo) = (h / 2, w / 2);
            let x = pick(&mut rng, c * h * w);
            let dy = pick(&mut rng, c * ho * wo);
            // Pooled bits, recorded entries, dx bits without and with the ReLU mask.
            type Pass = (Vec<u32>, Vec<u8>, Vec<u32>, Vec<u32>);
            let mut want: Option<Pass> = None;
            for &isa in &paths {
                let mut out = vec![f32::NAN; c * ho * wo];
                let mut idx = vec![9u8; c * ho * wo];
                on_path(isa, || {
                    maxpool_forward_argmax(&x, c, h, w, &mut out, &mut idx)
                });
                let mut dx = vec![f32::NAN; c * h * w];
                on_path(isa, || {
                    maxpool_backward_argmax(&idx, c, h, w, &dy, None, &mut dx)
                });
                let mut dx_relu = vec![f32::NAN; c * h * w];
                on_path(isa, || {
                    maxpool_backward_argmax(&idx, c, h, w, &dy, Some(&out), &mut dx_relu)
                });
                let got = (bits(&out), idx, bits(&dx), bits(&dx_relu));
                match &want {
                    None => want = Some(got),
                    Some(w0) => assert!(*w0 == got, "{isa:?} c {c} h {h} w {w}"),
                }
            }
            let (_, idx, _, _) = want.unwrap();
            assert!(
                idx.iter().all(|&k| k < 4),
                "c {c} h {h} w {w}: an entry not recorded"
            );
        }
    }
}

/// The even/odd split of a stride-2 convolution's input rows: every path, every length from 0
/// to 40 (no 8-element chunk, some, some with a tail), equals the formula.
#[test]
fn deinterleave_paths_agree() {
    use rearrange::nn::transpose::deinterleave;
    let mut rng = Pcg64::seed_from_u64(47);
    for n in 0..=40 {
        let src = uniform(&mut rng, 2 * n, -1.0, 1.0);
        for isa in Isa::available() {
            let (mut even, mut odd) = (vec![f32::NAN; n], vec![f32::NAN; n]);
            on_path(isa, || deinterleave(&src, &mut even, &mut odd));
            for i in 0..n {
                assert_eq!(
                    even[i].to_bits(),
                    src[2 * i].to_bits(),
                    "{isa:?} n {n} even {i}"
                );
                assert_eq!(
                    odd[i].to_bits(),
                    src[2 * i + 1].to_bits(),
                    "{isa:?} n {n} odd {i}"
                );
            }
        }
    }
}

/// The ReLU mask and bias-gradient sum of the convolutions' backward (`mask_and_sum`): the
/// masked `dy` and the sum's bits are the portable path's on every path, masked or not, on
/// lengths around the 8-lane chunks and with `y` holding zeros of both signs.
#[test]
fn mask_and_sum_paths_agree() {
    use rearrange::nn::conv::mask_and_sum;
    let mut rng = Pcg64::seed_from_u64(48);
    for n in (0..=41).chain([1023, 4096]) {
        let dy = uniform(&mut rng, n, -1.0, 1.0);
        let mut y = uniform(&mut rng, n, -1.0, 1.0);
        for (i, v) in y.iter_mut().enumerate() {
            match i % 5 {
                0 => *v = 0.0,
                1 => *v = -0.0,
                _ => {}
            }
        }
        let run = |isa: Isa, mask: bool| {
            let mut d = dy.clone();
            let s = on_path(isa, || mask_and_sum(&mut d, mask.then_some(&y[..])));
            (s.to_bits(), bits(&d))
        };
        for mask in [false, true] {
            let want = run(Isa::Portable, mask);
            for isa in Isa::available() {
                assert_eq!(run(isa, mask), want, "{isa:?} n {n} mask {mask}");
            }
        }
    }
}

/// A row table that reaches past `B` is refused before any product runs, whether the far start
/// is the table's last entry or not, and a longer table than `k` is checked on its first `k`.
#[test]
fn gemm_rows_refuses_a_table_past_b() {
    let b = vec![1.0f32; 40];
    let a = vec![1.0f32; 4];
    let run = |offs: Vec<usize>, k: usize| {
        let offs = RowStarts::new(offs);
        let product = GemmRows {
            m: 1,
            n: 8,
            k,
            a: AView {
                data: &a,
                rs: k.max(1),
                cs: 1,
            },
            b: &b,
            offs: &offs,
            cols: Seg::WHOLE,
            ldc: 8,
            init: &[],
            relu: false,
            accumulate: false,
        };
        let mut c = vec![0.0f32; 8];
        std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| product.run(&mut c))).is_ok()
    };
    assert!(
        run(vec![0, 32, 10], 3),
        "starts up to 32 fit 40 floats of B with n = 8"
    );
    assert!(!run(vec![0, 33, 10], 3), "a start of 33 reads past B");
    assert!(!run(vec![33, 0, 10], 3), "the far start first");
    assert!(
        run(vec![0, 10, 99], 2),
        "the third start is not a row of a k = 2 product"
    );
    assert!(!run(vec![0, 10, 99], 3));
}

/// The input gradient of a same-size stride-1 convolution as a direct correlation
/// (`nn::conv_dx`, what `conv_backward` runs for conv2–6) against the product and scatter it
/// replaces (`input_grad_by_blocks`: `Wᵀ · dy` by column blocks, then col2im), bit for bit, on
/// every path: the production layers, and awkward ones (an odd number of 8-lane vectors per row,
/// single-vector rows, channel counts that end in a tile of 4 or 2, 5 × 5 and 1 × 1 kernels,
/// and images of more than one column block, whose rows at the block edge add their taps in
/// another order). Gradients hold exact zeros (ReLU-masked) and signed zeros. Geometries the
/// kernel does not take are refused by `applies`.
#[test]
fn conv_input_gradient_paths_agree_with_the_product_and_scatter() {
    use rearrange::nn::conv::{input_grad_by_blocks, scratch_len};
    use rearrange::nn::conv_dx::{applies, input_grad};
    let paths = note_paths();
    let mut rng = Pcg64::seed_from_u64(48);
    let mut geoms: Vec<ConvGeom> = production_convs()[1..].to_vec();
    for (cin, h, w, cout, k, pad) in [
        (2, 5, 8, 3, 3, 1),
        (4, 20, 24, 5, 3, 1),
        (6, 40, 16, 7, 3, 1),
        (10, 3, 8, 1, 3, 1),
        (8, 24, 32, 9, 5, 2),
        (2, 64, 8, 2, 1, 0),
        (4, 17, 32, 3, 3, 1),
        (14, 70, 8, 4, 3, 1),
        // 16-pixel vectors (AVX-512): three to a row, and 10, 22 and 26 channels (tiles of 12,
        // 8, 6, 4 and 2).
        (10, 6, 48, 3, 3, 1),
        (26, 9, 16, 5, 3, 1),
        (22, 4, 64, 2, 5, 2),
    ] {
        geoms.push(ConvGeom::new(cin, h, w, cout, k, 1, pad));
    }
    for g in &geoms {
        assert!(applies(g), "{g:?}");
        let weight = uniform(&mut rng, g.cout * g.kdim(), -1.0, 1.0);
        let dy = gradient_with_zeros(&mut rng, g.out_len());
        let mut dcol = vec![0.0; scratch_len(g).1];
        let mut want = vec![f32::NAN; g.in_len()];
        input_grad_by_blocks(&weight, g, &dy, &mut dcol, &mut want);
        for &isa in &paths {
            let mut by_blocks = vec![f32::NAN; g.in_len()];
            on_path(isa, || {
                input_grad_by_blocks(&weight, g, &dy, &mut dcol, &mut by_blocks)
            });
            assert!(bits(&by_blocks) == bits(&want), "{isa:?} by blocks {g:?}");
            let (mut dx, mut dyp) = (vec![f32::NAN; g.in_len()], Vec::new());
            on_path(isa, || input_grad(&weight, g, &dy, &mut dyp, &mut dx));
            assert!(bits(&dx) == bits(&want), "{isa:?} direct {g:?}");
        }
    }
    for g in [
        ConvGeom::new(4, 16, 16, 4, 3, 2, 1),
        ConvGeom::new(4, 16, 12, 4, 3, 1, 1),
        ConvGeom::new(3, 16, 16, 4, 3, 1, 1),
        ConvGeom::new(4, 16, 16, 4, 3, 1, 0),
        ConvGeom::new(4, 30, 24, 4, 3, 1, 1),
    ] {
        assert!(!applies(&g), "{g:?}");
    }
}

/// conv1's weight gradient over its input channels-last (`nn::conv_dw`, what `conv_backward`
/// runs on the AVX-512 path where `k · Cin ≤ 16`) against the product `dWᵀ += col · dyᵀ` of the
/// other paths, bit for bit, through `conv_backward` itself (so the chains continue from the
/// buffer's values, as over a group's images): conv1, and awkward geometries (1–5 kernel rows,
/// 1–16 lanes, strides 1–3, no padding, channel counts that end in a tile of 1–3 channels, a
/// single output pixel, images wider than tall), with exact and signed zeros in `dy`; and one with
/// the input gradient too, which must equal the other path's. Geometries the kernel does not take
/// are refused by `applies`.
#[test]
fn conv_weight_gradient_channels_last_agrees_with_the_product() {
    use rearrange::nn::conv::{conv_backward, dw_t_len, scratch_len};
    use rearrange::nn::conv_dw::applies;
    let paths = note_paths();
    let mut rng = Pcg64::seed_from_u64(49);
    let mut geoms = vec![production_convs()[0]];
    for (cin, h, w, cout, k, s, pad) in [
        (3, 64, 64, 16, 5, 2, 2),
        (3, 21, 19, 5, 5, 2, 1),
        (1, 9, 11, 3, 3, 1, 1),
        (2, 12, 7, 6, 2, 1, 0),
        (4, 10, 13, 7, 4, 3, 2),
        (16, 6, 9, 2, 1, 1, 0),
        (8, 5, 5, 9, 2, 2, 1),
        (5, 3, 3, 1, 3, 1, 0),
        (3, 7, 40, 17, 5, 1, 2),
    ] {
        geoms.push(ConvGeom::new(cin, h, w, cout, k, s, pad));
    }
    let with_dx = ConvGeom::new(2, 16, 16, 4, 3, 1, 1);
    geoms.push(with_dx);
    for g in &geoms {
        assert!(applies(g, Isa::Avx512), "{g:?}");
        let x = uniform(&mut rng, g.in_len(), -1.0, 1.0);
        let weight = uniform(&mut rng, g.cout * g.kdim(), -1.0, 1.0);
        let dy = gradient_with_zeros(&mut rng, g.out_len());
        let dwt0 = uniform(&mut rng, dw_t_len(g), -2.0, 2.0);
        let run = |isa: Isa| {
            let (_, full) = scratch_len(g);
            let (mut col, mut dcol) = (vec![0.0; full], vec![0.0; full]);
            let (mut dwt, mut db) = (dwt0.clone(), vec![0.5; g.cout]);
            let mut dy = dy.clone();
            let mut dx = vec![f32::NAN; g.in_len()];
            let want_dx = *g == with_dx;
            on_path(isa, || {
                conv_backward(
                    &x,
                    &weight,
                    g,
                    None,
                    &mut dy,
                    &mut col,
                    &mut dcol,
                    &mut dwt,
                    &mut db,
                    want_dx.then_some(&mut dx[..]),
                )
            });
            (bits(&dwt), bits(&db), want_dx.then(|| bits(&dx)))
        };
        let want = run(Isa::Portable);
        for &isa in &paths {
            assert!(run(isa) == want, "{isa:?} {g:?}");
        }
    }
    for g in [
        ConvGeom::new(4, 16, 16, 4, 5, 2, 2),
        ConvGeom::new(2, 16, 16, 4, 6, 1, 1),
        ConvGeom::new(17, 8, 8, 4, 1, 1, 0),
    ] {
        assert!(!applies(&g, Isa::Avx512), "{g:?}");
    }
    assert!(!applies(&production_convs()[0], Isa::Avx2Fma));
}

/// `conv_dw::pad_hwc` on every path (the AVX-512 one interleaves three channels by permutes)
/// against the formula, on widths with and without a tail of 1–15 pixels, 1–4 channels and
/// paddings of 0–2; the buffer starts as NaN, so a float left unwritten is seen.
#[test]
fn pad_hwc_paths_agree_with_the_formula() {
    use rearrange::nn::conv_dw::{hwc_len, pad_hwc};
    let paths = note_paths();
    let mut rng = Pcg64::seed_from_u64(50);
    for (cin, h, w, pad) in [
        (3, 128, 128, 2),
        (3, 5, 1, 0),
        (3, 4, 15, 1),
        (3, 3, 16, 0),
        (3, 6, 33, 2),
        (1, 7, 20, 1),
        (2, 3, 17, 2),
        (4, 5, 19, 1),
    ] {
        let g = ConvGeom::new(cin, h, w, 1, 1, 1, pad);
        let x = uniform(&mut rng, g.in_len(), -1.0, 1.0);
        let (hp, wp) = (h + 2 * pad, w + 2 * pad);
        let mut want = vec![0.0f32; hwc_len(&g)];
        for ci in 0..cin {
            for y in 0..h {
                for xx in 0..w {
                    want[((y + pad) * wp + xx + pad) * cin + ci] = x[(ci * h + y) * w + xx];
                }
            }
        }
        assert_eq!(want.len(), hp * wp * cin);
        for &isa in &paths {
            let mut got = vec![f32::NAN; hwc_len(&g)];
            on_path(isa, || pad_hwc(&x, &g, &mut got));
            assert!(bits(&got) == bits(&want), "{isa:?} {g:?}");
        }
    }
}

/// The backward's per-channel mask and bias sums with four channels' chains interleaved
/// (`mask_and_sum_channels`, what `conv_backward` runs) against `mask_and_sum` row by row on
/// the portable path, bit for bit, on every path: 1–9 channels (groups of 4 and the 1–3 left),
/// rows around the 8-lane chunks, masked or not, sums added to biases that are not zero.
#[test]
fn mask_and_sum_channels_agrees_row_by_row() {
    use rearrange::nn::conv::{mask_and_sum, mask_and_sum_channels};
    let mut rng = Pcg64::seed_from_u64(51);
    for c in 1..=9 {
        for hw in [0, 1, 7, 8, 13, 16, 41, 64, 1024] {
            let dy = uniform(&mut rng, c * hw, -1.0, 1.0);
            let mut y = uniform(&mut rng, c * hw, -1.0, 1.0);
            for (i, v) in y.iter_mut().enumerate() {
                match i % 5 {
                    0 => *v = 0.0,
                    1 => *v = -0.0,
                    _ => {}
                }
            }
            let db0 = uniform(&mut rng, c, -1.0, 1.0);
            for mask in [false, true] {
                let (mut want_dy, mut want_db) = (dy.clone(), db0.clone());
                on_path(Isa::Portable, || {
                    for co in 0..c {
                        let yr = mask.then(|| &y[co * hw..(co + 1) * hw]);
                        want_db[co] += mask_and_sum(&mut want_dy[co * hw..(co + 1) * hw], yr);
                    }
                });
                for isa in Isa::available() {
                    let (mut d, mut db) = (dy.clone(), db0.clone());
                    on_path(isa, || {
                        mask_and_sum_channels(&mut d, mask.then_some(&y[..]), hw, &mut db)
                    });
                    assert!(
                        bits(&d) == bits(&want_dy) && bits(&db) == bits(&want_db),
                        "{isa:?} c {c} hw {hw} mask {mask}"
                    );
                }
            }
        }
    }
}
