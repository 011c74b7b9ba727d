//! Contract: every optimised f32 kernel (im2col + GEMM convolution, pooling, linear, the whole
//! compiled network) computes what the naive f64 reference kernels in `nn::reference` compute,
//! on awkward shapes (1, odd, 15/16/17, stride 2, padding 0/1/2) and on the production shapes;
//! and a batch gives, image by image, the outputs of single-image calls.
//!
//! Tolerance: relative to the largest reference magnitude, 1e-5 for single layers (f32 rounding
//! of sums of at most 1600 terms) and 1e-4 through the whole network.

use rand_core::{Rng, SeedableRng};
use rand_pcg::Pcg64;
use rearrange::nn::conv::{
    ConvGeom, Split, conv_backward, conv_forward, dw_t_len, scratch_len, weight_grad_from_t,
    weight_grad_to_t,
};
use rearrange::nn::linear::{linear_backward, linear_forward};
use rearrange::nn::pool::{maxpool_backward, maxpool_forward};
use rearrange::nn::reference::{self, Conv};
use rearrange::nn::{Arch, Layer, QNet};

fn uniform(rng: &mut Pcg64, n: usize, lo: f32, hi: f32) -> Vec<f32> {
    (0..n)
        .map(|_| lo + (hi - lo) * ((rng.next_u32() >> 8) as f32 / (1u32 << 24) as f32))
        .collect()
}

fn f64s(v: &[f32]) -> Vec<f64> {
    v.iter().map(|&x| x as f64).collect()
}

fn assert_close(what: &str, got: &[f32], want: &[f64], rel: f64) {
    assert_eq!(got.len(), want.len(), "{what}: length");
    let scale = want.iter().fold(0.0f64, |m, v| m.max(v.abs())).max(1e-30);
    let mut worst = (0, 0.0);
    for (i, (a, b)) in got.iter().zip(want).enumerate() {
        let d = (*a as f64 - b).abs();
        if d > worst.1 {
            worst = (i, d);
        }
    }
    assert!(
        worst.1 <= rel * scale,
        "{what}: largest difference {:e} at {} (got {}, want {}), allowed {:e}",
        worst.1,
        worst.0,
        got[worst.0],
        want[worst.0],
        rel * scale
    );
}

/// (cin, h, w, cout, k, stride, pad)
const CONV_SHAPES: &[(usize, usize, usize, usize, usize, usize, usize)] = &[
    (1, 1, 1, 1, 1, 1, 0),
    (1, 5, 7, 1, 3, 1, 1),
    (3, 15, 17, 5, 3, 1, 1),
    (2, 16, 16, 3, 5, 2, 2),
    (4, 17, 15, 7, 3, 2, 0),
    (2, 9, 8, 3, 3, 2, 2),
    (5, 16, 17, 17, 5, 1, 2),
    (3, 4, 4, 2, 4, 3, 1),
    // Column blocks (forward 512, backward 256) that cut output rows at odd places.
    (2, 70, 45, 3, 3, 1, 1),
    (1, 67, 81, 2, 5, 2, 2),
    // Production shapes (conv1..conv6 of the default network).
    (3, 128, 128, 16, 5, 2, 2),
    (16, 32, 32, 32, 3, 1, 1),
    (32, 32, 32, 32, 3, 1, 1),
    (32, 16, 16, 64, 3, 1, 1),
    (64, 16, 16, 64, 3, 1, 1),
    (64, 8, 8, 64, 3, 1, 1),
];

#[test]
fn conv_matches_reference() {
    let mut rng = Pcg64::seed_from_u64(11);
    for &(cin, h, w, cout, k, s, p) in CONV_SHAPES {
        let g = ConvGeom::new(cin, h, w, cout, k, s, p);
        let tag = format!("conv {cin}x{h}x{w} -> {cout} k{k} s{s} p{p}");
        let x = uniform(&mut rng, g.in_len(), -1.0, 1.0);
        let wt = uniform(&mut rng, cout * g.kdim(), -0.5, 0.5);
        let b = uniform(&mut rng, cout, -0.5, 0.5);
        let r = Conv {
            cin,
            h,
            w,
            cout,
            k,
            stride: s,
            pad: p,
        };
        let want = r.forward(&f64s(&x), &f64s(&wt), &f64s(&b));

        let (part, full) = scratch_len(&g);
        let mut cols = [vec![0.0; part], vec![0.0; part]];
        for relu in [false, true] {
            let mut y = vec![f32::NAN; g.out_len()];
            conv_forward(&x, &wt, &b, &g, &mut cols, &mut y, relu, Split::Parts);
            let want_y: Vec<f64> = if relu {
                reference::relu_forward(&want)
            } else {
                want.clone()
            };
            assert_close(&format!("{tag} forward relu={relu}"), &y, &want_y, 1e-5);
        }

        let dy = uniform(&mut rng, g.out_len(), -1.0, 1.0);
        let (dx_r, dw_r, db_r) = r.backward(&f64s(&x), &f64s(&wt), &f64s(&dy));
        let (mut col, mut dcol) = (vec![0.0; full], vec![0.0; full]);
        // Accumulation: start from a non-zero gradient and check it is added to.
        let mut dw = vec![1.0; wt.len()];
        let mut db = vec![1.0; cout];
        let mut dx = vec![f32::NAN; x.len()];
        let mut dy_m = dy.clone();
        let mut dwt = vec![0.0; dw_t_len(&g)];
        weight_grad_to_t(&dw, &g, &mut dwt);
        conv_backward(
            &x,
            &wt,
            &g,
            None,
            &mut dy_m,
            &mut col,
            &mut dcol,
            &mut dwt,
            &mut db,
            Some(&mut dx),
        );
        weight_grad_from_t(&dwt, &g, &mut dw);
        let plus1 = |v: &[f64]| v.iter().map(|a| a + 1.0).collect::<Vec<_>>();
        assert_close(&format!("{tag} dx"), &dx, &dx_r, 1e-5);
        assert_close(&format!("{tag} dw (accumulated)"), &dw, &plus1(&dw_r), 1e-5);
        assert_close(&format!("{tag} db (accumulated)"), &db, &plus1(&db_r), 1e-5);
    }
}

#[test]
fn pool_matches_reference() {
    let mut rng = Pcg64::seed_from_u64(12);
    for &(c, h, w) in &[(1, 2, 2), (3, 7, 9), (2, 16, 17), (16, 64, 64), (64, 8, 8)] {
        let x = uniform(&mut rng, c * h * w, -1.0, 1.0);
        let mut y = vec![0.0; c * (h / 2) * (w / 2)];
        maxpool_forward(&x, c, h, w, &mut y);
        assert_close(
            &format!("pool {c}x{h}x{w}"),
            &y,
            &reference::maxpool_forward(&f64s(&x), c, h, w),
            0.0,
        );
        let dy = uniform(&mut rng, y.len(), -1.0, 1.0);
        let mut dx = vec![f32::NAN; x.len()];
        maxpool_backward(&x, c, h, w, &dy, &mut dx);
        let want = reference::maxpool_backward(&f64s(&x), c, h, w, &f64s(&dy));
        assert_close(&format!("pool {c}x{h}x{w} backward"), &dx, &want, 0.0);
    }
}

#[test]
fn linear_matches_reference() {
    let mut rng = Pcg64::seed_from_u64(13);
    for &(n, fin, fout) in &[
        (1, 1, 1),
        (1, 1024, 256),
        (32, 1024, 256),
        (32, 256, 5),
        (3, 17, 15),
        (16, 16, 16),
    ] {
        let x = uniform(&mut rng, n * fin, -1.0, 1.0);
        let w = uniform(&mut rng, fin * fout, -0.5, 0.5);
        let b = uniform(&mut rng, fout, -0.5, 0.5);
        let mut y = vec![0.0; n * fout];
        linear_forward(&x, &w, &b, n, fin, fout, &mut y, false);
        let dy = uniform(&mut rng, n * fout, -1.0, 1.0);
        let (mut dw, mut db, mut dx) = (vec![0.0; w.len()], vec![0.0; fout], vec![0.0; x.len()]);
        let mut dy_m = dy.clone();
        linear_backward(
            &x,
            &w,
            n,
            fin,
            fout,
            None,
            &mut dy_m,
            &mut dw,
            &mut db,
            Some(&mut dx),
        );
        let (mut dw_r, mut db_r, mut dx_r) = (vec![0.0; w.len()], vec![0.0; fout], Vec::new());
        let mut y_r = Vec::new();
        for i in 0..n {
            let xi = f64s(&x[i * fin..(i + 1) * fin]);
            y_r.extend(reference::linear_forward(
                &xi,
                &f64s(&w),
                &f64s(&b),
                fin,
                fout,
            ));
            let (dxi, dwi, dbi) = reference::linear_backward(
                &xi,
                &f64s(&w),
                &f64s(&dy[i * fout..(i + 1) * fout]),
                fin,
                fout,
            );
            dx_r.extend(dxi);
            dw_r.iter_mut().zip(dwi).for_each(|(a, b)| *a += b);
            db_r.iter_mut().zip(dbi).for_each(|(a, b)| *a += b);
        }
        let tag = format!("linear n{n} {fin}->{fout}");
        assert_close(&format!("{tag} y"), &y, &y_r, 1e-5);
        assert_close(&format!("{tag} dx"), &dx, &dx_r, 1e-5);
        assert_close(&format!("{tag} dw"), &dw, &dw_r, 1e-5);
        assert_close(&format!("{tag} db"), &db, &db_r, 1e-5);
    }
}

/// A small but awkward network: stride 2, padding 0/2, odd sizes, a standalone ReLU after a
/// pooling, ReLU-less convolution, two linear layers.
fn awkward_arch() -> Arch {
    use Layer::*;
    Arch {
        input: [3, 17, 15],
        layers: vec![
            Conv2d {
                out_channels: 4,
                kernel: 3,
                stride: 2,
                padding: 2,
            },
            Relu,
            Conv2d {
                out_channels: 5,
                kernel: 3,
                stride: 1,
                padding: 0,
            },
            MaxPool2d,
            Relu,
            Conv2d {
                out_channels: 6,
                kernel: 1,
                stride: 1,
                padding: 0,
            },
            Flatten,
            Linear { out_features: 7 },
            Relu,
            Linear { out_features: 3 },
        ],
    }
}

fn check_network(arch: &Arch, n: usize, seed: u64) {
    let mut net = QNet::new(arch, seed).unwrap();
    let mut rng = Pcg64::seed_from_u64(seed + 1);
    let len = net.input_len();
    let x = uniform(&mut rng, n * len, 0.0, 1.0);
    let na = net.num_actions();
    let dq = uniform(&mut rng, n * na, -1.0, 1.0);
    let q = net.forward(&x, n).to_vec();
    net.zero_grad();
    net.backward(&x, n, &dq);
    let p64 = f64s(net.params());
    let mut grad_r = vec![0.0; p64.len()];
    let mut q_r = Vec::new();
    for i in 0..n {
        let xi = f64s(&x[i * len..(i + 1) * len]);
        q_r.extend(
            reference::net_forward(arch, &p64, &xi)
                .unwrap()
                .pop()
                .unwrap(),
        );
        let gi =
            reference::net_backward(arch, &p64, &xi, &f64s(&dq[i * na..(i + 1) * na])).unwrap();
        grad_r.iter_mut().zip(gi).for_each(|(a, b)| *a += b);
    }
    assert_close("network q", &q, &q_r, 1e-4);
    for e in &net.layout().entries {
        let got = &net.grad()[e.offset..e.offset + e.len];
        assert_close(
            &format!("network grad {}", e.name),
            got,
            &grad_r[e.offset..e.offset + e.len],
            1e-4,
        );
    }
}

#[test]
fn awkward_network_matches_reference() {
    for n in [1, 3, 5] {
        check_network(&awkward_arch(), n, 21 + n as u64);
    }
}

/// The dueling head (ours, `network.dueling`): the engine's forward and backward through
/// [`Layer::Dueling`] equal the f64 reference's, on the awkward network and on the paper's with
/// the head; the aggregation is refused anywhere but last after a linear layer of 2 or more.
#[test]
fn dueling_network_matches_reference() {
    let mut arch = awkward_arch();
    if let Some(Layer::Linear { out_features }) = arch.layers.last_mut() {
        *out_features += 1;
    }
    arch.layers.push(Layer::Dueling);
    assert_eq!(arch.num_outputs().unwrap(), 3);
    for n in [1, 4] {
        check_network(&arch, n, 41 + n as u64);
    }
    let paper = Arch::paper_shape_with(rearrange::nn::PAPER_CHANNELS, 256, 5, true);
    assert_eq!(paper.num_outputs().unwrap(), 5);
    check_network(&paper, 2, 51);
    let mut bad = awkward_arch();
    bad.layers.insert(bad.layers.len() - 1, Layer::Dueling);
    assert!(
        bad.validate().is_err(),
        "dueling before the last linear layer"
    );
    let mut bad = awkward_arch();
    if let Some(Layer::Linear { out_features }) = bad.layers.last_mut() {
        *out_features = 1;
    }
    bad.layers.push(Layer::Dueling);
    assert!(bad.validate().is_err(), "dueling over a single output");
    let mut bad = awkward_arch();
    bad.layers.push(Layer::Relu);
    bad.layers.push(Layer::Dueling);
    assert!(bad.validate().is_err(), "dueling after a ReLU");
}

#[test]
fn default_network_matches_reference() {
    check_network(&Arch::default(), 2, 31);
}

/// Every output is one chain in an order the math fixes (`nn::gemm`), whatever the batch and
/// whichever path a batch of one takes (its poolings split over both cores), so a batch's
/// outputs and each image's alone agree bit for bit.
#[test]
fn batch_agrees_with_single_images() {
    let arch = Arch::default();
    let mut net = QNet::new(&arch, 5).unwrap();
    let mut rng = Pcg64::seed_from_u64(6);
    let n = 7;
    let len = net.input_len();
    let x = uniform(&mut rng, n * len, 0.0, 1.0);
    let batch = net.forward(&x, n).to_vec();
    for i in 0..n {
        let single = net.forward(&x[i * len..(i + 1) * len], 1).to_vec();
        let bits = |v: &[f32]| v.iter().map(|q| q.to_bits()).collect::<Vec<_>>();
        assert_eq!(bits(&single), bits(&batch[i * 5..(i + 1) * 5]), "image {i}");
    }
    assert_eq!(net.forward(&x, n), &batch[..], "same batch twice");
}

#[test]
fn conv_backward_with_fused_relu_matches_reference() {
    // The fused ReLU mask of the backward pass: dy is zeroed where the forward output y <= 0.
    let mut rng = Pcg64::seed_from_u64(17);
    for &(cin, h, w, cout, k, s, p) in CONV_SHAPES {
        let g = ConvGeom::new(cin, h, w, cout, k, s, p);
        let tag = format!("conv {cin}x{h}x{w} -> {cout} k{k} s{s} p{p} relu");
        let x = uniform(&mut rng, g.in_len(), -1.0, 1.0);
        let wt = uniform(&mut rng, cout * g.kdim(), -0.5, 0.5);
        let b = uniform(&mut rng, cout, -0.5, 0.5);
        let (part, full) = scratch_len(&g);
        let mut cols = [vec![0.0; part], vec![0.0; part]];
        let mut y = vec![0.0; g.out_len()];
        conv_forward(&x, &wt, &b, &g, &mut cols, &mut y, true, Split::Parts);
        let dy = uniform(&mut rng, g.out_len(), -1.0, 1.0);
        let dy_masked: Vec<f64> = dy
            .iter()
            .zip(&y)
            .map(|(&d, &y)| if y > 0.0 { d as f64 } else { 0.0 })
            .collect();
        let r = Conv {
            cin,
            h,
            w,
            cout,
            k,
            stride: s,
            pad: p,
        };
        let (dx_r, dw_r, db_r) = r.backward(&f64s(&x), &f64s(&wt), &dy_masked);
        let (mut col, mut dcol) = (vec![0.0; full], vec![0.0; full]);
        let (mut dw, mut db) = (vec![0.0; wt.len()], vec![0.0; cout]);
        let mut dx = vec![f32::NAN; x.len()];
        let mut dy_m = dy.clone();
        let mut dwt = vec![0.0; dw_t_len(&g)];
        weight_grad_to_t(&dw, &g, &mut dwt);
        conv_backward(
            &x,
            &wt,
            &g,
            Some(&y),
            &mut dy_m,
            &mut col,
            &mut dcol,
            &mut dwt,
            &mut db,
            Some(&mut dx),
        );
        weight_grad_from_t(&dwt, &g, &mut dw);
        assert_close(&format!("{tag} masked dy"), &dy_m, &dy_masked, 0.0);
        assert_close(&format!("{tag} dx"), &dx, &dx_r, 1e-5);
        assert_close(&format!("{tag} dw"), &dw, &dw_r, 1e-5);
        assert_close(&format!("{tag} db"), &db, &db_r, 1e-5);
    }
}

#[test]
fn mask_and_sum_matches_naive() {
    use rearrange::nn::conv::mask_and_sum;
    let mut rng = Pcg64::seed_from_u64(18);
    for n in [0, 1, 7, 8, 9, 15, 16, 17, 64, 1023, 4096] {
        let dy = uniform(&mut rng, n, -1.0, 1.0);
        let y = uniform(&mut rng, n, -1.0, 1.0);
        let want_masked: Vec<f64> = dy
            .iter()
            .zip(&y)
            .map(|(&d, &y)| if y > 0.0 { d as f64 } else { 0.0 })
            .collect();
        let mut got = dy.clone();
        let s = mask_and_sum(&mut got, Some(&y));
        assert_close(&format!("mask n={n}"), &got, &want_masked, 0.0);
        let want: f64 = want_masked.iter().sum();
        let bound = 1e-6 * (n as f64 + 1.0);
        assert!(
            (s as f64 - want).abs() <= bound,
            "masked sum n={n}: {s} vs {want}"
        );
        // Bit for bit the documented order: 8 lanes over the whole chunks, combined pairwise
        // ((l0 + l4) + (l2 + l6)) + ((l1 + l5) + (l3 + l7)), then the tail in order.
        let ordered = |v: &[f32]| {
            let split = v.len() / 8 * 8;
            let mut l = [0.0f32; 8];
            for c in v[..split].chunks_exact(8) {
                for j in 0..8 {
                    l[j] += c[j];
                }
            }
            let mut t = ((l[0] + l[4]) + (l[2] + l[6])) + ((l[1] + l[5]) + (l[3] + l[7]));
            for x in &v[split..] {
                t += x;
            }
            t
        };
        assert_eq!(
            s.to_bits(),
            ordered(&got).to_bits(),
            "masked sum order n={n}"
        );
        let mut plain = dy.clone();
        let s = mask_and_sum(&mut plain, None);
        assert_eq!(s.to_bits(), ordered(&dy).to_bits(), "sum order n={n}");
        assert_eq!(plain, dy, "no mask: dy unchanged");
        let want: f64 = dy.iter().map(|&v| v as f64).sum();
        assert!((s as f64 - want).abs() <= bound, "sum n={n}: {s} vs {want}");
    }
}

#[test]
fn pool_with_ties_matches_reference() {
    // After a ReLU many windows hold equal values (zeros); the first maximum in row-major order
    // must get the gradient, as in the forward pass and PyTorch.
    let mut rng = Pcg64::seed_from_u64(19);
    for &(c, h, w) in &[(1, 2, 2), (3, 7, 9), (2, 16, 17), (16, 64, 64)] {
        let x: Vec<f32> = (0..c * h * w)
            .map(|_| ((rng.next_u32() % 3) as f32 - 1.0).max(0.0))
            .collect();
        let mut y = vec![0.0; c * (h / 2) * (w / 2)];
        maxpool_forward(&x, c, h, w, &mut y);
        let dy = uniform(&mut rng, y.len(), -1.0, 1.0);
        let mut dx = vec![f32::NAN; x.len()];
        maxpool_backward(&x, c, h, w, &dy, &mut dx);
        let want = reference::maxpool_backward(&f64s(&x), c, h, w, &f64s(&dy));
        assert_close(&format!("pool ties {c}x{h}x{w} backward"), &dx, &want, 0.0);
    }
}

#[test]
fn pool_argmax_matches_reference() {
    // Recorded window maxima, with and without the ReLU that precedes the pooling in the
    // network (ties included: values after a ReLU are often 0).
    use rearrange::nn::pool::{maxpool_backward_argmax, maxpool_forward_argmax};
    let mut rng = Pcg64::seed_from_u64(20);
    for &(c, h, w) in &[(1, 2, 2), (3, 7, 9), (2, 16, 17), (16, 64, 64), (64, 8, 8)] {
        for ties in [false, true] {
            let x: Vec<f32> = if ties {
                (0..c * h * w)
                    .map(|_| ((rng.next_u32() % 3) as f32 - 1.0).max(0.0))
                    .collect()
            } else {
                uniform(&mut rng, c * h * w, -1.0, 1.0)
            };
            let tag = format!("pool argmax {c}x{h}x{w} ties={ties}");
            let mut y = vec![0.0; c * (h / 2) * (w / 2)];
            let mut idx = vec![9u8; y.len()];
            maxpool_forward_argmax(&x, c, h, w, &mut y, &mut idx);
            let want_y = reference::maxpool_forward(&f64s(&x), c, h, w);
            assert_close(&tag, &y, &want_y, 0.0);
            let dy = uniform(&mut rng, y.len(), -1.0, 1.0);
            let mut dx = vec![f32::NAN; x.len()];
            maxpool_backward_argmax(&idx, c, h, w, &dy, None, &mut dx);
            let want = reference::maxpool_backward(&f64s(&x), c, h, w, &f64s(&dy));
            assert_close(&format!("{tag} backward"), &dx, &want, 0.0);
            // With the ReLU: x → relu(x) → pool; the gradient passes where relu(x) > 0.
            let xr: Vec<f32> = x.iter().map(|v| v.max(0.0)).collect();
            maxpool_forward_argmax(&xr, c, h, w, &mut y, &mut idx);
            let mut dx = vec![f32::NAN; x.len()];
            maxpool_backward_argmax(&idx, c, h, w, &dy, Some(&y), &mut dx);
            let dxr = reference::maxpool_backward(&f64s(&xr), c, h, w, &f64s(&dy));
            let want: Vec<f64> = dxr
                .iter()
                .zip(&xr)
                .map(|(&d, &v)| if v > 0.0 { d } else { 0.0 })
                .collect();
            assert_close(&format!("{tag} backward through relu"), &dx, &want, 0.0);
        }
    }
}

/// The AVX2 GEMM of the convolutions against its naive reference (`Gemm::naive`, the same
/// formula one element at a time): bit-identical, since every path sums in the same order with
/// fused multiply-adds; and within f32 rounding of an f64 product. Shapes cover every tile
/// (6/4/2 rows × 16/8 columns, the scalar edge), row counts that leave 1–5 rows, both views of
/// `A` (`W` and `Wᵀ`), padded strides, `k` = 0 and 1, with and without bias and ReLU.
#[test]
fn gemm_matches_naive() {
    use rearrange::nn::gemm::{AView, Gemm};
    let mut rng = Pcg64::seed_from_u64(21);
    let ms = [1, 2, 3, 5, 6, 7, 16, 17, 32];
    let ns = [1, 7, 8, 9, 15, 16, 17, 24, 33, 300];
    let ks = [0, 1, 2, 9, 75, 144];
    let mut cases = 0;
    for &m in &ms {
        for &n in &ns {
            for &k in &ks {
                let transposed = (m + n + k) % 2 == 1;
                let relu = (m * n + k) % 3 == 0;
                let biased = (m + k) % 2 == 0;
                let (ldb, ldc) = (n + (k % 3), n + (m % 4));
                let a = uniform(&mut rng, (m * k).max(1), -1.0, 1.0);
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
                let b = uniform(&mut rng, (k.max(1) - 1) * ldb + n, -1.0, 1.0);
                let init = if biased {
                    uniform(&mut rng, m, -1.0, 1.0)
                } else {
                    Vec::new()
                };
                let clen = (m - 1) * ldc + n;
                let (mut fast, mut slow) = (vec![f32::NAN; clen], vec![f32::NAN; clen]);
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
                product.run(&mut fast);
                product.naive(&mut slow);
                let mut want = Vec::with_capacity(m * n);
                let mut got = Vec::with_capacity(m * n);
                for i in 0..m {
                    for j in 0..n {
                        let (f, s) = (fast[i * ldc + j], slow[i * ldc + j]);
                        assert_eq!(
                            f.to_bits(),
                            s.to_bits(),
                            "m {m} n {n} k {k} transposed {transposed} relu {relu}: C[{i}, {j}] = {f}, naive {s}"
                        );
                        let mut e = init.get(i).copied().unwrap_or(0.0) as f64;
                        for l in 0..k {
                            e +=
                                view.data[i * view.rs + l * view.cs] as f64 * b[l * ldb + j] as f64;
                        }
                        want.push(if relu { e.max(0.0) } else { e });
                        got.push(f);
                    }
                }
                assert_close(&format!("gemm m {m} n {n} k {k}"), &got, &want, 1e-5);
                // Padding between rows is never written.
                for i in 0..m.saturating_sub(1) {
                    for j in n..ldc {
                        assert!(fast[i * ldc + j].is_nan(), "wrote padding at ({i}, {j})");
                    }
                }
                cases += 1;
            }
        }
    }
    assert_eq!(cases, ms.len() * ns.len() * ks.len());
}

/// The forward pass that reads its im2col rows in place from the padded input phases (outputs
/// at least 16 wide, or narrower at stride 1 over the padded width) against the explicit im2col
/// path, bit for bit, on every conv shape above and on more awkward ones (kernels 1, 2 and 4,
/// padding 0 to 3, strides 2 and 3 with odd padded widths, rows cut by the column parts, 1 and
/// 17 channels, one output row), with and without ReLU.
#[test]
fn conv_forward_implicit_matches_im2col_bits() {
    use rearrange::nn::conv::{conv_forward_im2col, implicit_im2col};
    let extra: &[(usize, usize, usize, usize, usize, usize, usize)] = &[
        (1, 16, 16, 1, 1, 1, 0),
        (3, 5, 16, 2, 1, 1, 0),
        (2, 7, 19, 3, 2, 1, 1),
        (17, 9, 21, 5, 4, 1, 3),
        (4, 3, 30, 7, 3, 1, 0),
        (6, 11, 18, 17, 3, 1, 2),
        (3, 33, 33, 9, 5, 1, 2),
        (2, 35, 37, 3, 3, 2, 1),
        (3, 20, 50, 4, 4, 3, 2),
        (1, 40, 41, 2, 5, 2, 0),
        // Narrower than 16 at stride 1 (the padded-width path, with conv6 and two shapes
        // above): one output row, rows split unevenly between the parts, a kernel wider than
        // the image, an even kernel, 1×1.
        (3, 1, 9, 4, 1, 1, 0),
        (5, 7, 6, 9, 3, 1, 1),
        (2, 3, 4, 3, 5, 1, 3),
        (17, 9, 13, 5, 2, 1, 0),
    ];
    let mut rng = Pcg64::seed_from_u64(12);
    let (mut implicit, mut padded_width) = (0, 0);
    for &(cin, h, w, cout, k, s, p) in CONV_SHAPES.iter().chain(extra) {
        let g = ConvGeom::new(cin, h, w, cout, k, s, p);
        implicit += usize::from(implicit_im2col(&g));
        padded_width += usize::from(rearrange::nn::conv::padded_width(&g));
        let x = uniform(&mut rng, g.in_len(), -1.0, 1.0);
        let wt = uniform(&mut rng, cout * g.kdim(), -0.5, 0.5);
        let b = uniform(&mut rng, cout, -0.5, 0.5);
        let (part, _) = scratch_len(&g);
        // Scratch full of NaN: a padding the implicit path forgot to write would show.
        let mut cols = [vec![f32::NAN; part], vec![f32::NAN; part]];
        for (relu, split) in [false, true]
            .into_iter()
            .flat_map(|r| [(r, Split::Parts), (r, Split::Whole)])
        {
            let mut y = vec![f32::NAN; g.out_len()];
            let mut y_ref = vec![f32::NAN; g.out_len()];
            conv_forward(&x, &wt, &b, &g, &mut cols, &mut y, relu, split);
            conv_forward_im2col(&x, &wt, &b, &g, &mut cols, &mut y_ref, relu);
            for (i, (a, r)) in y.iter().zip(&y_ref).enumerate() {
                assert_eq!(
                    a.to_bits(),
                    r.to_bits(),
                    "conv {cin}x{h}x{w} -> {cout} k{k} s{s} p{p} relu {relu} {split:?}: \
                     out[{i}] = {a}, im2col {r}"
                );
            }
        }
    }
    assert!(
        implicit >= 8,
        "only {implicit} shapes took the implicit path"
    );
    assert!(
        padded_width >= 6,
        "only {padded_width} shapes took the padded-width path"
    );
}

/// The weight gradient's sum order is the math's, not the kernel's: each `dW[co, (ci, ky, kx)]`
/// is one fused-multiply-add chain from its value before the call over the output pixels
/// `p = 0, 1, …` in order, bit for bit, whatever the column blocks (shapes wider than
/// `BACKWARD_BLOCK` cross blocks), `Cout` (not a multiple of 8: padded tiles), stride or padding.
#[test]
fn conv_weight_gradient_is_one_chain_over_the_pixels() {
    use rearrange::nn::conv::BACKWARD_BLOCK;
    let mut rng = Pcg64::seed_from_u64(17);
    let mut crossed = false;
    for &(cin, h, w, cout, k, s, p) in CONV_SHAPES.iter().chain(&[
        (2, 40, 30, 9, 3, 1, 1),
        (3, 64, 64, 4, 5, 2, 2),
        (4, 32, 32, 8, 3, 1, 1),
        (5, 9, 13, 17, 3, 1, 0),
        // Strided, copied from the padded phases: odd padded widths, stride 3, no padding.
        (2, 35, 37, 3, 3, 2, 1),
        (3, 20, 50, 4, 4, 3, 2),
        (1, 40, 41, 2, 5, 2, 0),
    ]) {
        let g = ConvGeom::new(cin, h, w, cout, k, s, p);
        crossed |= g.hw_out() > BACKWARD_BLOCK;
        let tag = format!("conv {cin}x{h}x{w} -> {cout} k{k} s{s} p{p}");
        let x = uniform(&mut rng, g.in_len(), -1.0, 1.0);
        let wt = uniform(&mut rng, cout * g.kdim(), -0.5, 0.5);
        let dy = uniform(&mut rng, g.out_len(), -1.0, 1.0);
        let dw0 = uniform(&mut rng, wt.len(), -2.0, 2.0);
        // The naive chain.
        let (hw, kd) = (g.hw_out(), g.kdim());
        let mut want = dw0.clone();
        for co in 0..cout {
            for ci in 0..cin {
                for ky in 0..k {
                    for kx in 0..k {
                        let kk = (ci * k + ky) * k + kx;
                        let mut acc = want[co * kd + kk];
                        for q in 0..hw {
                            let (oy, ox) = (q / g.wo, q % g.wo);
                            let iy = (oy * s + ky) as isize - p as isize;
                            let ix = (ox * s + kx) as isize - p as isize;
                            let inside =
                                (0..h as isize).contains(&iy) && (0..w as isize).contains(&ix);
                            let xv = if inside {
                                x[(ci * h + iy as usize) * w + ix as usize]
                            } else {
                                0.0
                            };
                            acc = xv.mul_add(dy[co * hw + q], acc);
                        }
                        want[co * kd + kk] = acc;
                    }
                }
            }
        }
        let (_, full) = scratch_len(&g);
        let (mut col, mut dcol) = (vec![0.0; full], vec![0.0; full]);
        let (mut dw, mut db) = (dw0.clone(), vec![0.0; cout]);
        let mut dy_m = dy.clone();
        let mut dwt = vec![0.0; dw_t_len(&g)];
        weight_grad_to_t(&dw, &g, &mut dwt);
        conv_backward(
            &x, &wt, &g, None, &mut dy_m, &mut col, &mut dcol, &mut dwt, &mut db, None,
        );
        weight_grad_from_t(&dwt, &g, &mut dw);
        for (i, (a, b)) in dw.iter().zip(&want).enumerate() {
            assert_eq!(
                a.to_bits(),
                b.to_bits(),
                "{tag}: dW[{i}] = {a}, the chain gives {b}"
            );
        }
    }
    assert!(crossed, "no shape crosses a column block");
}

/// The zero-padded column phases a convolution's implicit products read: every element of
/// `pad_input`'s output equals the formula (padded column `s·j + q` of row `y` at `j` in plane
/// `(ci, q)`, 0 in the border and past the padded width), for strides 1 to 3, odd and even
/// widths and paddings 0 to 3; scratch full of NaN first, so an element never written shows.
#[test]
fn pad_input_phases_match_the_formula() {
    use rearrange::nn::conv::{pad_input, padded_len, phase_width};
    let mut rng = Pcg64::seed_from_u64(21);
    for (cin, h, w) in [(1, 3, 4), (2, 5, 7), (3, 8, 9), (2, 6, 16), (1, 4, 33)] {
        for s in 1..=3 {
            for p in 0..=3 {
                let g = ConvGeom::new(cin, h, w, 1, 1, s, p);
                let x = uniform(&mut rng, g.in_len(), -1.0, 1.0);
                let mut dst = vec![f32::NAN; padded_len(&g)];
                pad_input(&x, &g, &mut dst);
                let (hp, wq) = (h + 2 * p, phase_width(&g));
                assert_eq!(dst.len(), cin * s * hp * wq);
                for ci in 0..cin {
                    for q in 0..s {
                        for y in 0..hp {
                            for j in 0..wq {
                                let col = s * j + q; // padded column
                                let want = if y >= p && y < p + h && col >= p && col < p + w {
                                    x[(ci * h + y - p) * w + col - p]
                                } else {
                                    0.0
                                };
                                let got = dst[((ci * s + q) * hp + y) * wq + j];
                                assert_eq!(
                                    got.to_bits(),
                                    want.to_bits(),
                                    "{cin}x{h}x{w} s{s} p{p}: plane ({ci}, {q}) row {y} col {j}"
                                );
                            }
                        }
                    }
                }
            }
        }
    }
}
