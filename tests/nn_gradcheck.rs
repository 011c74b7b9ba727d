//! Contract: every layer's backward pass is the derivative of its forward pass. Checked with
//! central finite differences of `L = Σ dy · f(x, θ)` for every input and parameter:
//! - in f64 on the reference kernels (step 1e-6; error ≈ h²·f''' + ε/h ≈ 1e-10, tolerance 1e-6
//!   relative to the largest gradient), which the optimised kernels are compared with in
//!   `nn_kernels.rs`;
//! - in f32 on the optimised network itself and on the TD loss (tolerances justified below).
//!
//! Inputs are random, so no finite-difference step crosses a ReLU or pooling kink in practice.

use rand_core::{Rng, SeedableRng};
use rand_pcg::Pcg64;
use rearrange::dqn::{TdLoss, margin_loss, td_loss};
use rearrange::imitate::loss::{cross_entropy_loss, fatal_action_loss, set_cross_entropy_loss};
use rearrange::nn::reference::{self, Conv};
use rearrange::nn::{Arch, Layer, QNet};

fn uniform64(rng: &mut Pcg64, n: usize, lo: f64, hi: f64) -> Vec<f64> {
    (0..n)
        .map(|_| lo + (hi - lo) * (rng.next_u64() >> 11) as f64 / (1u64 << 53) as f64)
        .collect()
}

fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

/// Central differences of `f` at `v`, one coordinate at a time.
fn numeric_grad(v: &[f64], h: f64, mut f: impl FnMut(&[f64]) -> f64) -> Vec<f64> {
    let mut v = v.to_vec();
    (0..v.len())
        .map(|i| {
            let orig = v[i];
            v[i] = orig + h;
            let up = f(&v);
            v[i] = orig - h;
            let down = f(&v);
            v[i] = orig;
            (up - down) / (2.0 * h)
        })
        .collect()
}

/// Central differences `(L(q + h·e_i) − L(q − h·e_i)) / 2h` of a loss of the outputs, for every
/// element `i` of `q` (steps in f32, the difference in f64).
fn loss_differences(q: &[f32], h: f32, loss: impl Fn(&[f32]) -> f32) -> Vec<f64> {
    (0..q.len())
        .map(|i| {
            let mut qq = q.to_vec();
            qq[i] += h;
            let up = loss(&qq) as f64;
            qq[i] -= 2.0 * h;
            let down = loss(&qq) as f64;
            (up - down) / (2.0 * h as f64)
        })
        .collect()
}

fn assert_grad(what: &str, analytic: &[f64], numeric: &[f64], rel: f64) {
    let scale = numeric
        .iter()
        .fold(0.0f64, |m, v| m.max(v.abs()))
        .max(1e-12);
    let (mut worst, mut at) = (0.0, 0);
    for (i, (a, n)) in analytic.iter().zip(numeric).enumerate() {
        if (a - n).abs() > worst {
            worst = (a - n).abs();
            at = i;
        }
    }
    assert!(
        worst <= rel * scale,
        "{what}: largest difference {worst:e} at {at} (analytic {}, numeric {}), allowed {:e}",
        analytic[at],
        numeric[at],
        rel * scale
    );
}

const H: f64 = 1e-6;
const REL: f64 = 1e-6;

#[test]
fn conv_gradients() {
    let mut rng = Pcg64::seed_from_u64(1);
    for &(cin, h, w, cout, k, stride, pad) in &[
        (1, 1, 1, 1, 1, 1, 0),
        (2, 7, 6, 3, 3, 1, 1),
        (3, 9, 8, 2, 5, 2, 2),
        (2, 8, 9, 3, 3, 2, 0),
    ] {
        let c = Conv {
            cin,
            h,
            w,
            cout,
            k,
            stride,
            pad,
        };
        let (ho, wo) = c.out_hw();
        let x = uniform64(&mut rng, cin * h * w, -1.0, 1.0);
        let wt = uniform64(&mut rng, cout * cin * k * k, -0.5, 0.5);
        let b = uniform64(&mut rng, cout, -0.5, 0.5);
        let dy = uniform64(&mut rng, cout * ho * wo, -1.0, 1.0);
        let (dx, dw, db) = c.backward(&x, &wt, &dy);
        let tag = format!("conv {cin}x{h}x{w}->{cout} k{k} s{stride} p{pad}");
        assert_grad(
            &format!("{tag} dx"),
            &dx,
            &numeric_grad(&x, H, |x| dot(&dy, &c.forward(x, &wt, &b))),
            REL,
        );
        assert_grad(
            &format!("{tag} dw"),
            &dw,
            &numeric_grad(&wt, H, |w| dot(&dy, &c.forward(&x, w, &b))),
            REL,
        );
        assert_grad(
            &format!("{tag} db"),
            &db,
            &numeric_grad(&b, H, |b| dot(&dy, &c.forward(&x, &wt, b))),
            REL,
        );
    }
}

#[test]
fn pool_relu_linear_gradients() {
    let mut rng = Pcg64::seed_from_u64(2);
    let (c, h, w) = (3, 7, 8);
    let x = uniform64(&mut rng, c * h * w, -1.0, 1.0);
    let dy = uniform64(&mut rng, c * (h / 2) * (w / 2), -1.0, 1.0);
    let dx = reference::maxpool_backward(&x, c, h, w, &dy);
    assert_grad(
        "maxpool",
        &dx,
        &numeric_grad(&x, H, |x| dot(&dy, &reference::maxpool_forward(x, c, h, w))),
        REL,
    );

    let x = uniform64(&mut rng, 50, -1.0, 1.0);
    let dy = uniform64(&mut rng, 50, -1.0, 1.0);
    let dx = reference::relu_backward(&x, &dy);
    assert_grad(
        "relu",
        &dx,
        &numeric_grad(&x, H, |x| dot(&dy, &reference::relu_forward(x))),
        REL,
    );

    let (fin, fout) = (9, 4);
    let x = uniform64(&mut rng, fin, -1.0, 1.0);
    let wt = uniform64(&mut rng, fin * fout, -0.5, 0.5);
    let b = uniform64(&mut rng, fout, -0.5, 0.5);
    let dy = uniform64(&mut rng, fout, -1.0, 1.0);
    let (dx, dw, db) = reference::linear_backward(&x, &wt, &dy, fin, fout);
    let f =
        |x: &[f64], w: &[f64], b: &[f64]| dot(&dy, &reference::linear_forward(x, w, b, fin, fout));
    assert_grad(
        "linear dx",
        &dx,
        &numeric_grad(&x, H, |x| f(x, &wt, &b)),
        REL,
    );
    assert_grad(
        "linear dw",
        &dw,
        &numeric_grad(&wt, H, |w| f(&x, w, &b)),
        REL,
    );
    assert_grad(
        "linear db",
        &db,
        &numeric_grad(&b, H, |b| f(&x, &wt, b)),
        REL,
    );
}

fn small_arch() -> Arch {
    small_arch_with(false)
}

/// [`small_arch`], with the dueling head if `dueling` (its last linear layer one unit wider).
fn small_arch_with(dueling: bool) -> Arch {
    use Layer::*;
    let mut arch = Arch {
        input: [2, 11, 10],
        layers: vec![
            Conv2d {
                out_channels: 3,
                kernel: 3,
                stride: 2,
                padding: 1,
            },
            Relu,
            MaxPool2d,
            Conv2d {
                out_channels: 4,
                kernel: 3,
                stride: 1,
                padding: 1,
            },
            Relu,
            Flatten,
            Linear { out_features: 6 },
            Relu,
            Linear {
                out_features: 5 + usize::from(dueling),
            },
        ],
    };
    if dueling {
        arch.layers.push(Dueling);
    }
    arch
}

#[test]
fn reference_network_gradient() {
    check_reference_network_gradient(&small_arch());
}

/// The dueling aggregation (ours, `network.dueling`) against finite differences, alone and in
/// the reference and optimised networks.
#[test]
fn dueling_gradients() {
    let mut rng = Pcg64::seed_from_u64(12);
    let x = uniform64(&mut rng, 6, -1.0, 1.0);
    let dq = uniform64(&mut rng, 5, -1.0, 1.0);
    assert_grad(
        "dueling",
        &reference::dueling_backward(&dq),
        &numeric_grad(&x, H, |x| dot(&dq, &reference::dueling_forward(x))),
        REL,
    );
    let q = reference::dueling_forward(&x);
    let mean = x[1..].iter().sum::<f64>() / 5.0;
    assert!((q[2] - (x[0] + x[3] - mean)).abs() < 1e-12);
    check_reference_network_gradient(&small_arch_with(true));
    check_optimised_network_gradient(&small_arch_with(true));
}

fn check_reference_network_gradient(arch: &Arch) {
    let mut rng = Pcg64::seed_from_u64(3);
    let net = QNet::new(arch, 4).unwrap();
    let params: Vec<f64> = net.params().iter().map(|&p| p as f64).collect();
    let x = uniform64(&mut rng, 2 * 11 * 10, 0.0, 1.0);
    let dout = uniform64(&mut rng, 5, -1.0, 1.0);
    let g = reference::net_backward(arch, &params, &x, &dout).unwrap();
    let num = numeric_grad(&params, H, |p| {
        dot(
            &dout,
            reference::net_forward(arch, p, &x).unwrap().last().unwrap(),
        )
    });
    assert_grad("reference network", &g, &num, REL);
}

/// The optimised f32 network against f32 finite differences of `L = Σ dq · Q`.
/// The network is piecewise linear in each parameter (ReLU, max pooling), so away from kinks the
/// only error is f32 rounding of `L`: |L| ≲ 1 with relative rounding ≲ 1e-7 per operation over
/// a few dozen operations, divided by 2h = 2e-3, gives ≲ 1e-4 absolute; the tolerance is 1e-3
/// relative to the largest gradient (≈ 1). (h = 1e-2 is too coarse: a bias step of 0.01 moves
/// whole channels across the ReLU kink.)
#[test]
fn optimised_network_gradient_f32() {
    check_optimised_network_gradient(&small_arch());
}

fn check_optimised_network_gradient(arch: &Arch) {
    let mut net = QNet::new(arch, 8).unwrap();
    let mut rng = Pcg64::seed_from_u64(9);
    let n = 3;
    let x: Vec<f32> = uniform64(&mut rng, n * 220, 0.0, 1.0)
        .iter()
        .map(|&v| v as f32)
        .collect();
    let dq: Vec<f32> = uniform64(&mut rng, n * 5, -1.0, 1.0)
        .iter()
        .map(|&v| v as f32)
        .collect();
    net.forward(&x, n);
    net.zero_grad();
    net.backward(&x, n, &dq);
    let analytic: Vec<f64> = net.grad().iter().map(|&g| g as f64).collect();
    let h = 1e-3f32;
    let mut numeric = Vec::with_capacity(analytic.len());
    for i in 0..analytic.len() {
        let orig = net.params()[i];
        let loss = |v: f32, net: &mut QNet| {
            net.params_mut()[i] = v;
            let q = net.forward(&x, n);
            q.iter()
                .zip(&dq)
                .map(|(a, b)| (*a as f64) * (*b as f64))
                .sum::<f64>()
        };
        let up = loss(orig + h, &mut net);
        let down = loss(orig - h, &mut net);
        net.params_mut()[i] = orig;
        numeric.push((up - down) / (2.0 * h as f64));
    }
    assert_grad("optimised network (f32)", &analytic, &numeric, 1e-3);
}

/// TD loss gradient: quadratic (or linear) in `q`, so f32 central differences with h = 1e-2
/// are exact up to rounding (≲ 1e-5); tolerance 1e-4 relative.
#[test]
fn td_loss_gradient() {
    let q: Vec<f32> = vec![
        0.3, -0.2, 0.8, 0.1, 0.5, 2.0, -1.0, 0.4, 0.0, 0.2, 0.7, -0.6,
    ];
    let actions = [2usize, 0, 1, 3];
    // Huber differences: 0.4 (quadratic part), −1.5 and 2.6 (linear part), 0.1.
    let y = [0.4f32, 1.8, -1.6, 0.1];
    let (na, n) = (3, 4);
    let q = &q[..n * na];
    let actions = &[actions[0], actions[1], actions[2], 2];
    for kind in [TdLoss::Squared, TdLoss::Huber] {
        let mut dq = vec![0.0; n * na];
        td_loss(q, na, actions, &y, kind, &mut dq);
        let numeric = loss_differences(q, 1e-2, |qq| {
            td_loss(qq, na, actions, &y, kind, &mut vec![0.0; n * na])
        });
        let analytic: Vec<f64> = dq.iter().map(|&g| g as f64).collect();
        assert_grad(&format!("{kind:?} loss"), &analytic, &numeric, 1e-4);
        for (i, g) in dq.iter().enumerate() {
            if i % na != actions[i / na] {
                assert_eq!(*g, 0.0, "gradient only into the taken action");
            }
        }
    }
}

/// Large-margin loss gradient (DQfD): piecewise linear in `q`, so central differences with a
/// step smaller than every gap between the margin-shifted values are exact up to rounding.
/// Rows: the expert action loses by more than the margin, wins by more than the margin
/// (J = 0, no gradient), loses narrowly; and one non-expert row that must get nothing.
#[test]
fn margin_loss_gradient() {
    let na = 3;
    let q: Vec<f32> = vec![
        0.3, -0.2, 0.9, // expert 0; max of shifted values is action 2 (1.7)
        2.0, 0.1, 0.4, // expert 0 leads by more than 0.8: J = 0
        0.5, 0.45, -1.0, // expert 1; action 0 shifted to 1.3 wins
        0.0, 5.0, 1.0, // not an expert transition
    ];
    let actions = [0usize, 0, 1, 2];
    let expert = [true, true, true, false];
    let (margin, weight) = (0.8f32, 0.7f32);
    let mut dq = vec![0.0; q.len()];
    let loss = margin_loss(&q, na, &actions, &expert, margin, weight, &mut dq);
    // By hand: J = (1.7 − 0.3) + 0 + (1.3 − 0.45) = 2.25, times λ/n = 0.7/4.
    assert!((loss - 2.25 * 0.7 / 4.0).abs() < 1e-6, "loss {loss}");
    let numeric = loss_differences(&q, 1e-3, |qq| {
        margin_loss(
            qq,
            na,
            &actions,
            &expert,
            margin,
            weight,
            &mut vec![0.0; qq.len()],
        )
    });
    let analytic: Vec<f64> = dq.iter().map(|&g| g as f64).collect();
    assert_grad("margin loss", &analytic, &numeric, 1e-3);
    assert!(
        dq[3..6].iter().all(|&g| g == 0.0),
        "satisfied margin: no gradient"
    );
    assert!(
        dq[9..].iter().all(|&g| g == 0.0),
        "non-expert row: no gradient"
    );
}

/// The output gradient `dq` (`[n, na]`) of a softmax loss against central differences of
/// `loss` in f64 (step 1e-2, tolerance 2e-3 of the largest), and every row of `dq` summing
/// to 0, as softmax gradients do.
fn check_softmax_gradient(
    what: &str,
    q: &[f32],
    na: usize,
    dq: &[f32],
    loss: impl Fn(&[f32]) -> f32,
) {
    let numeric = loss_differences(q, 1e-2, loss);
    let analytic: Vec<f64> = dq.iter().map(|&g| g as f64).collect();
    assert_grad(what, &analytic, &numeric, 2e-3);
    for row in dq.chunks(na) {
        let s: f32 = row.iter().sum();
        assert!(
            s.abs() < 1e-6,
            "{what}: softmax gradient rows sum to 0: {s}"
        );
    }
}

/// Softmax cross-entropy gradient (behaviour cloning), against central differences in f64 of
/// the loss, including a row with outputs large enough that an unshifted `exp` would overflow.
/// Also checked by hand: uniform logits give `ln 5` per row.
#[test]
fn cross_entropy_gradient() {
    let na = 5;
    let q: Vec<f32> = vec![
        0.3, -0.2, 0.9, 0.0, 0.1, //
        2.0, 0.1, 0.4, -1.5, 0.7, //
        95.0, 94.5, 96.0, 90.0, 95.2, // exp(96) overflows f32 without the max shift
        0.0, 0.0, 0.0, 0.0, 0.0,
    ];
    let labels = [2usize, 4, 0, 3];
    let mut dq = vec![0.0; q.len()];
    let loss = cross_entropy_loss(&q, na, &labels, &mut dq);
    assert!(loss.is_finite());
    let mut uniform = vec![0.0; 5];
    let l0 = cross_entropy_loss(&[0.0; 5], na, &[1], &mut uniform);
    assert!((l0 - 5f32.ln()).abs() < 1e-6, "uniform row: {l0}");
    assert!(uniform.iter().all(|&g| g != 0.0) && (uniform[1] + 0.8).abs() < 1e-6);
    check_softmax_gradient("cross-entropy", &q, na, &dq, |qq| {
        cross_entropy_loss(qq, na, &labels, &mut vec![0.0; qq.len()])
    });
}

/// Five rows of five logits for the set-valued losses: small mixed values, and a third row
/// whose `exp` would overflow f32 unshifted.
const FIVE_ROWS: [f32; 25] = [
    0.3, -0.2, 0.9, 0.0, 0.1, //
    2.0, 0.1, 0.4, -1.5, 0.7, //
    95.0, 94.5, 96.0, 90.0, 95.2, //
    -0.4, 1.1, 0.2, 0.6, -2.0, //
    0.5, 0.2, -0.3, 0.8, 0.0,
];

/// Set-valued cross-entropy (every shortest action is a label), against central differences
/// in f64, on rows with one, two, three and all five labels and a row whose `exp` would
/// overflow unshifted. By hand: the full set costs nothing and has no gradient, two of five
/// uniform logits cost `ln 5/2`, and a one-action set is the plain cross-entropy.
#[test]
fn set_cross_entropy_gradient() {
    let na = 5;
    let q = FIVE_ROWS.to_vec();
    let masks = [0b00100u8, 0b10010, 0b00011, 0b11111, 0b01101];
    let mut dq = vec![0.0; q.len()];
    let loss = set_cross_entropy_loss(&q, na, &masks, &mut dq);
    assert!(loss.is_finite());
    check_softmax_gradient("set cross-entropy", &q, na, &dq, |qq| {
        set_cross_entropy_loss(qq, na, &masks, &mut vec![0.0; qq.len()])
    });
    assert!(
        dq[15..20].iter().all(|&g| g.abs() < 1e-7),
        "a full set has no gradient"
    );
    let mut g = vec![0.0; 5];
    let two = set_cross_entropy_loss(&[0.0; 5], na, &[0b00110], &mut g);
    assert!(
        (two - 2.5f32.ln()).abs() < 1e-6,
        "two of five uniform: {two}"
    );
    let labels = [2usize, 1, 0, 4, 3];
    let singles: Vec<u8> = labels.iter().map(|&a| 1 << a).collect();
    let (mut d1, mut d2) = (vec![0.0; q.len()], vec![0.0; q.len()]);
    let l1 = cross_entropy_loss(&q, na, &labels, &mut d1);
    let l2 = set_cross_entropy_loss(&q, na, &singles, &mut d2);
    assert!((l1 - l2).abs() < 1e-5, "{l1} vs {l2}");
    assert!(d1.iter().zip(&d2).all(|(a, b)| (a - b).abs() < 1e-6));
}

/// The fatal-action term, against central differences in f64 of the loss, on rows with one and
/// two fatal actions, none (no loss, no gradient), all five (nothing to choose: no loss, no
/// gradient) and a row whose `exp` would overflow unshifted. It adds to `dq` rather than
/// overwriting it. By hand: one fatal action of five uniform logits costs `weight · ln 5/4`;
/// each row is `−log(1 − p(fatal))` in f64; and a fatal logit 200 above the rest (where a sum
/// of exponentials shifted by the row maximum underflows to 0 on the safe actions) still gives
/// a finite loss of about `weight · 200`.
#[test]
fn fatal_action_gradient() {
    let na = 5;
    let q = FIVE_ROWS.to_vec();
    let fatal = [0b00100u8, 0b10001, 0b00000, 0b11111, 0b01000];
    let weight = 1.7f32;
    let n = fatal.len();
    let mut dq = vec![0.0; q.len()];
    let loss = fatal_action_loss(&q, na, &fatal, weight, &mut dq);
    check_softmax_gradient("fatal-action term", &q, na, &dq, |qq| {
        fatal_action_loss(qq, na, &fatal, weight, &mut vec![0.0; qq.len()])
    });
    assert!(
        dq[10..20].iter().all(|&g| g == 0.0),
        "no fatal action, or no other choice: no gradient"
    );
    let by_row: f64 = q
        .chunks(na)
        .zip(&fatal)
        .filter(|&(_, &f)| f != 0 && f != 0b11111)
        .map(|(row, &f)| {
            let e: Vec<f64> = row.iter().map(|&v| (v as f64).exp()).collect();
            let z: f64 = e.iter().sum();
            let p_fatal: f64 = (0..na).filter(|&a| f >> a & 1 == 1).map(|a| e[a] / z).sum();
            -(1.0 - p_fatal).ln()
        })
        .sum();
    let expected = weight as f64 * by_row / n as f64;
    assert!(
        ((loss as f64) - expected).abs() < 1e-5 * expected.max(1.0),
        "{loss} vs {expected}"
    );
    // Fatal logits pushed down, safe ones up.
    assert!(dq[2] > 0.0 && dq[0] < 0.0 && dq[5] > 0.0 && dq[9] > 0.0 && dq[7] < 0.0);
    let mut acc = vec![0.25; q.len()];
    fatal_action_loss(&q, na, &fatal, weight, &mut acc);
    assert!(
        acc.iter()
            .zip(&dq)
            .all(|(a, d)| (a - 0.25 - d).abs() < 1e-7)
    );
    let mut g = vec![0.0; 5];
    let one = fatal_action_loss(&[0.0; 5], na, &[0b00010], weight, &mut g);
    assert!(
        (one - weight * 1.25f32.ln()).abs() < 1e-6,
        "one of five uniform: {one}"
    );
    let mut g = vec![0.0; 5];
    let far = fatal_action_loss(&[200.0, 0.0, 0.0, 0.0, 0.0], na, &[0b00001], 1.0, &mut g);
    assert!((far - (200.0 - 4f32.ln())).abs() < 1e-3, "{far}");
    assert!((g[0] - 1.0).abs() < 1e-6 && g[1..].iter().all(|&v| (v + 0.25).abs() < 1e-6));
}
