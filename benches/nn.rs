//! Benchmarks of the Q-network's two hot paths, comparable with
//! `shared/bench/torch_qnet_bench.py` (run it in the same sitting):
//! - `train_step_b32`: target forward on 32 next observations, primary forward + backward on
//!   32 observations, Adam, soft update ([`rearrange::dqn::train_step`]);
//! - `forward_b1`: Q-values of one observation (greedy action choice);
//! - `conv{1..6}/{forward,backward}_1thread`: per-layer profile on one image, one thread
//!   (criterion reports elements/s = FLOP/s);
//! - `fma_peak/1thread`: the core's f32 FMA peak, to read the layer figures against.

use std::time::Duration;

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use rand_core::{Rng, SeedableRng};
use rand_pcg::Pcg64;
use rearrange::dqn::{Batch, StepBuffers, StepConfig, train_step};
use rearrange::nn::conv::{ConvGeom, conv_backward, conv_forward, scratch_len};
use rearrange::nn::{Adam, AdamConfig, Arch, QNet};

fn uniform(rng: &mut Pcg64, n: usize) -> Vec<f32> {
    (0..n)
        .map(|_| (rng.next_u32() >> 8) as f32 / (1u32 << 24) as f32)
        .collect()
}

fn benches(c: &mut Criterion) {
    let arch = Arch::default();
    let mut primary = QNet::new(&arch, 0).unwrap();
    let mut target = QNet::with_params(&arch, primary.params().to_vec()).unwrap();
    let mut adam = Adam::new(AdamConfig::default(), primary.params().len());
    let mut rng = Pcg64::seed_from_u64(1);
    let n = 32;
    let len = primary.input_len();
    let obs = uniform(&mut rng, n * len);
    let next_obs = uniform(&mut rng, n * len);
    let actions: Vec<usize> = (0..n).map(|_| (rng.next_u32() % 5) as usize).collect();
    let rewards = uniform(&mut rng, n);
    let dones = vec![false; n];
    let batch = Batch {
        obs: &obs,
        actions: &actions,
        rewards: &rewards,
        next_obs: &next_obs,
        dones: &dones,
        expert: &[],
    };
    let cfg = StepConfig::default();
    let mut bufs = StepBuffers::default();
    c.bench_function("train_step_b32", |b| {
        b.iter(|| {
            train_step(
                &mut primary,
                &mut target,
                &mut adam,
                &batch,
                &cfg,
                &mut bufs,
            )
        })
    });
    let one = uniform(&mut rng, len);
    c.bench_function("forward_b1", |b| b.iter(|| primary.forward(&one, 1)[0]));
}

/// Per-layer profile: forward and backward of each production convolution on one image, on a
/// 1-thread pool (GFLOP/s = 2·Cout·K·Ho·Wo per pass, twice that for a backward with dx).
fn layers(c: &mut Criterion) {
    let shapes = [
        (3, 128, 128, 16, 5, 2, 2),
        (16, 32, 32, 32, 3, 1, 1),
        (32, 32, 32, 32, 3, 1, 1),
        (32, 16, 16, 64, 3, 1, 1),
        (64, 16, 16, 64, 3, 1, 1),
        (64, 8, 8, 64, 3, 1, 1),
    ];
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .unwrap();
    let mut rng = Pcg64::seed_from_u64(2);
    for (i, &(cin, h, w, cout, k, s, p)) in shapes.iter().enumerate() {
        let g = ConvGeom::new(cin, h, w, cout, k, s, p);
        let (part, block) = scratch_len(&g);
        let mut cols = [vec![0.0; part], vec![0.0; part]];
        let x = uniform(&mut rng, g.in_len());
        let wt: Vec<f32> = uniform(&mut rng, cout * g.kdim())
            .iter()
            .map(|v| v - 0.5)
            .collect();
        let bias = vec![0.01f32; cout];
        let mut y = vec![0.0; g.out_len()];
        let mut group = c.benchmark_group(format!("conv{}", i + 1));
        group.throughput(Throughput::Elements((2 * g.out_len() * g.kdim()) as u64));
        group.bench_function("forward_1thread", |b| {
            b.iter(|| pool.install(|| conv_forward(&x, &wt, &bias, &g, &mut cols, &mut y, true)))
        });
        let (mut col, mut dcol) = (vec![0.0; block], vec![0.0; block]);
        let (mut dw, mut db, mut dx) = (vec![0.0; wt.len()], vec![0.0; cout], vec![0.0; x.len()]);
        let mut dy = uniform(&mut rng, g.out_len());
        group.bench_function("backward_1thread", |b| {
            b.iter(|| {
                let dx = (i > 0).then_some(&mut dx[..]);
                conv_backward(
                    &x, &wt, &g, None, &mut dy, &mut col, &mut dcol, &mut dw, &mut db, dx,
                )
            })
        });
        group.finish();
    }
}

/// The machine's single-core f32 FMA peak, the yardstick for the GFLOP/s above: 12 independent
/// 8-lane FMA chains (enough to hide the FMA latency), 2·8·12 FLOP per iteration, on one thread.
/// Run two copies at once (two shells) to see the 2-core figure.
#[cfg(target_arch = "x86_64")]
fn fma_peak(c: &mut Criterion) {
    use std::arch::x86_64::*;
    const ITERS: u64 = 1 << 20;
    #[target_feature(enable = "avx2,fma")]
    unsafe fn chains(x: f32) -> f32 {
        let mut acc = [_mm256_set1_ps(x); 12];
        let (b, d) = (_mm256_set1_ps(0.999_999), _mm256_set1_ps(1e-7));
        for _ in 0..ITERS {
            for a in &mut acc {
                *a = _mm256_fmadd_ps(*a, b, d);
            }
        }
        let mut out = [0.0f32; 8];
        let mut s = _mm256_setzero_ps();
        for a in acc {
            s = _mm256_add_ps(s, a);
        }
        // SAFETY: `out` holds 8 floats.
        unsafe { _mm256_storeu_ps(out.as_mut_ptr(), s) };
        out[0]
    }
    if !rearrange::nn::gemm::avx2_fma() {
        return;
    }
    let mut group = c.benchmark_group("fma_peak");
    group.throughput(Throughput::Elements(ITERS * 12 * 16));
    group.bench_function("1thread", |b| {
        // SAFETY: AVX2 and FMA are present (checked above).
        b.iter(|| unsafe { chains(std::hint::black_box(1.0)) })
    });
    group.finish();
}

#[cfg(not(target_arch = "x86_64"))]
fn fma_peak(_: &mut Criterion) {}

criterion_group! {
    name = nn;
    config = Criterion::default()
        .sample_size(20)
        .warm_up_time(Duration::from_secs(1))
        .measurement_time(Duration::from_secs(4));
    targets = benches
}
criterion_group! {
    name = nn_layers;
    config = Criterion::default()
        .sample_size(20)
        .warm_up_time(Duration::from_millis(300))
        .measurement_time(Duration::from_secs(1));
    targets = layers, fma_peak
}
criterion_main!(nn, nn_layers);
