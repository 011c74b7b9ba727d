//! Contract: the engine computes what PyTorch computes. Reference values come from
//! `fixtures/torch/make_reference.py` (PyTorch 2.15, committed output
//! `fixtures/torch/reference.safetensors`); inputs and parameters are regenerated here from the
//! same integer hash, so PyTorch is not needed to run this test.
//!
//! Tolerances: f32 results that differ only in summation order, relative to the largest
//! magnitude of the reference tensor (1e-5 for layers, 1e-4 through the whole network:
//! accumulated rounding of reductions with up to ~65k terms).

use rearrange::dqn::{TdLoss, td_loss, td_targets};
use rearrange::nn::conv::{
    ConvGeom, Split, conv_backward, conv_forward, dw_t_len, scratch_len, weight_grad_from_t,
    weight_grad_to_t,
};
use rearrange::nn::linear::{linear_backward, linear_forward};
use rearrange::nn::pool::{maxpool_backward, maxpool_forward};
use rearrange::nn::{Adam, AdamConfig, Arch, QNet};
use safetensors::SafeTensors;

/// Same as `hash_values` in make_reference.py.
fn hash_values(n: usize, salt: u64, lo: f64, hi: f64) -> Vec<f32> {
    (0..n as u64)
        .map(|k| {
            let x = k.wrapping_mul(2654435761).wrapping_add(salt * 40503) & 0xffff_ffff;
            let u = x as f64 / (1u64 << 32) as f64;
            (lo + (hi - lo) * u) as f32
        })
        .collect()
}

/// Weight then bias, as `fill_params` does for one layer (`salt`, `salt + 1`).
fn layer_params(cout: usize, fan_in: usize, salt: u64) -> (Vec<f32>, Vec<f32>) {
    let b = 1.0 / (fan_in as f64).sqrt();
    (
        hash_values(cout * fan_in, salt, -b, b),
        hash_values(cout, salt + 1, -b, b),
    )
}

fn net_params(arch: &Arch, salt: u64) -> Vec<f32> {
    let layout = arch.layout().unwrap();
    let mut p = vec![0.0; layout.len];
    for (j, e) in layout.entries.iter().enumerate() {
        let b = 1.0 / (e.fan_in as f64).sqrt();
        p[e.offset..e.offset + e.len].copy_from_slice(&hash_values(e.len, salt + j as u64, -b, b));
    }
    p
}

struct Fixture(Vec<u8>);

impl Fixture {
    fn load() -> Self {
        let path = concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/fixtures/torch/reference.safetensors"
        );
        Fixture(std::fs::read(path).expect("fixture file"))
    }
    fn get(&self, name: &str) -> Vec<f32> {
        let st = SafeTensors::deserialize(&self.0).unwrap();
        let t = st
            .tensor(name)
            .unwrap_or_else(|_| panic!("fixture tensor {name}"));
        t.data()
            .chunks_exact(4)
            .map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]]))
            .collect()
    }
}

/// Asserts `got ≈ want` relative to the largest |want|, reporting the worst element.
fn assert_close(what: &str, got: &[f32], want: &[f32], rel: f32) {
    assert_eq!(got.len(), want.len(), "{what}: length");
    let scale = want.iter().fold(0.0f32, |m, v| m.max(v.abs())).max(1e-12);
    let (i, d) = got
        .iter()
        .zip(want)
        .map(|(a, b)| (a - b).abs())
        .enumerate()
        .fold(
            (0, 0.0f32),
            |best, (i, d)| if d > best.1 { (i, d) } else { best },
        );
    assert!(
        d <= rel * scale,
        "{what}: largest difference {d:e} at {i} (got {}, want {}), allowed {:e}",
        got[i],
        want[i],
        rel * scale
    );
}

fn conv_case(fx: &Fixture, tag: &str, g: ConvGeom, salt: u64) {
    let (w, b) = layer_params(g.cout, g.kdim(), salt);
    let x = hash_values(g.in_len(), salt + 100, 0.0, 1.0);
    let mut cols = [Vec::new(), Vec::new()];
    let (part, full) = scratch_len(&g);
    for c in &mut cols {
        c.resize(part, 0.0);
    }
    let mut y = vec![0.0; g.out_len()];
    conv_forward(&x, &w, &b, &g, &mut cols, &mut y, false, Split::Parts);
    assert_close(&format!("{tag}.y"), &y, &fx.get(&format!("{tag}.y")), 1e-5);
    let mut dy = hash_values(g.out_len(), salt + 200, -1.0, 1.0);
    let (mut col, mut dcol) = (vec![0.0; full], vec![0.0; full]);
    let (mut dw, mut db, mut dx) = (vec![0.0; w.len()], vec![0.0; b.len()], vec![0.0; x.len()]);
    let mut dwt = vec![0.0; dw_t_len(&g)];
    weight_grad_to_t(&dw, &g, &mut dwt);
    conv_backward(
        &x,
        &w,
        &g,
        None,
        &mut dy,
        &mut col,
        &mut dcol,
        &mut dwt,
        &mut db,
        Some(&mut dx),
    );
    weight_grad_from_t(&dwt, &g, &mut dw);
    assert_close(
        &format!("{tag}.dx"),
        &dx,
        &fx.get(&format!("{tag}.dx")),
        1e-5,
    );
    assert_close(
        &format!("{tag}.dweight"),
        &dw,
        &fx.get(&format!("{tag}.dweight")),
        1e-5,
    );
    assert_close(
        &format!("{tag}.dbias"),
        &db,
        &fx.get(&format!("{tag}.dbias")),
        1e-5,
    );
}

#[test]
fn conv_layers_match_pytorch() {
    let fx = Fixture::load();
    conv_case(&fx, "conv_a", ConvGeom::new(3, 11, 9, 4, 3, 2, 1), 1);
    conv_case(&fx, "conv_b", ConvGeom::new(2, 7, 6, 3, 5, 1, 2), 2);
    conv_case(&fx, "conv_c", ConvGeom::new(3, 128, 128, 16, 5, 2, 2), 3);
}

#[test]
fn pool_and_linear_match_pytorch() {
    let fx = Fixture::load();
    let x = hash_values(3 * 7 * 9, 4, -1.0, 1.0);
    let mut y = vec![0.0; 3 * 3 * 4];
    maxpool_forward(&x, 3, 7, 9, &mut y);
    assert_eq!(y, fx.get("pool.y"), "max pooling selects values: exact");
    let dy = hash_values(y.len(), 5, -1.0, 1.0);
    let mut dx = vec![0.0; x.len()];
    maxpool_backward(&x, 3, 7, 9, &dy, &mut dx);
    assert_eq!(
        dx,
        fx.get("pool.dx"),
        "pooling gradient routes values: exact"
    );

    let (w, b) = layer_params(7, 10, 6);
    let x = hash_values(30, 7, -1.0, 1.0);
    let mut y = vec![0.0; 21];
    linear_forward(&x, &w, &b, 3, 10, 7, &mut y, false);
    assert_close("linear.y", &y, &fx.get("linear.y"), 1e-6);
    let mut dy = hash_values(21, 8, -1.0, 1.0);
    let (mut dw, mut db, mut dx) = (vec![0.0; 70], vec![0.0; 7], vec![0.0; 30]);
    linear_backward(
        &x,
        &w,
        3,
        10,
        7,
        None,
        &mut dy,
        &mut dw,
        &mut db,
        Some(&mut dx),
    );
    assert_close("linear.dx", &dx, &fx.get("linear.dx"), 1e-6);
    assert_close("linear.dweight", &dw, &fx.get("linear.dweight"), 1e-6);
    assert_close("linear.dbias", &db, &fx.get("linear.dbias"), 1e-6);
}

#[test]
fn default_network_step_matches_pytorch() {
    let fx = Fixture::load();
    let arch = Arch::default();
    let mut primary = QNet::with_params(&arch, net_params(&arch, 10)).unwrap();
    let mut target = QNet::with_params(&arch, net_params(&arch, 50)).unwrap();
    let n = 2;
    let obs = hash_values(n * 3 * 128 * 128, 90, 0.0, 1.0);
    let next_obs = hash_values(n * 3 * 128 * 128, 91, 0.0, 1.0);
    let (actions, rewards, dones) = ([1usize, 3], [0.5f32, -1.0], [false, true]);

    let q_next = target.forward(&next_obs, n).to_vec();
    assert_close("net.q_next", &q_next, &fx.get("net.q_next"), 1e-4);
    let mut y = [0.0f32; 2];
    td_targets(&q_next, 5, &rewards, &dones, 0.99, &mut y);
    let q = primary.forward(&obs, n).to_vec();
    assert_close("net.q", &q, &fx.get("net.q"), 1e-4);
    let mut dq = vec![0.0; 10];
    let huber = td_loss(&q, 5, &actions, &y, TdLoss::Huber, &mut dq);
    assert_close("net.huber", &[huber], &fx.get("net.huber"), 1e-4);
    let loss = td_loss(&q, 5, &actions, &y, TdLoss::Squared, &mut dq);
    assert_close("net.loss", &[loss], &fx.get("net.loss"), 1e-4);

    primary.zero_grad();
    primary.backward(&obs, n, &dq);
    for e in primary.layout().entries.clone() {
        let got = &primary.grad()[e.offset..e.offset + e.len];
        assert_close(
            &format!("grad {}", e.name),
            got,
            &fx.get(&format!("net.grad.{}", e.name)),
            1e-4,
        );
    }

    let mut adam = Adam::new(AdamConfig::default(), primary.params().len());
    for _ in 0..2 {
        let (p, g) = primary.params_and_grad();
        adam.step(p, g);
    }
    for name in ["conv1.weight", "conv1.bias", "fc2.weight", "fc2.bias"] {
        let e = primary.layout().get(name).unwrap().clone();
        let got = &primary.params()[e.offset..e.offset + e.len];
        // Two steps move each parameter by about 2e-4; compare absolutely at 1e-6 (1 % of it).
        let want = fx.get(&format!("net.adam2.{name}"));
        let worst = got
            .iter()
            .zip(&want)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f32::max);
        assert!(worst <= 1e-6, "Adam {name}: largest difference {worst:e}");
    }
}
