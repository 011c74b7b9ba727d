//! Benchmarks of the Q-network's hot paths, comparable with
//! `shared/bench/torch_qnet_bench.py` (run it in the same sitting):
//! - `train_step_b32`, `train_step_b64`, `train_step_b128`: one learning step as `dqn::train`
//!   runs it ([`rearrange::dqn::train_step_with`]): target forward on the next observations,
//!   primary forward + backward on the observations, Adam, soft update;
//! - `train_step_b32_double`: the same with `learning.double_dqn = true` (the primary network's
//!   forward on the next observations too), as `torch_qnet_bench.py --double` times it;
//! - `train_step_b32_double_half`, `train_step_b32_double_quarter`: that step on networks of
//!   the paper's pattern with half and a quarter of its channels (`network.channels`);
//! - `forward_b1`: Q-values of one observation (greedy action choice);
//! - `conv{1..6}/{forward,backward}_1thread`: per-layer profile on one image, one thread, and
//!   `fc{1,2}/{forward,backward}_b32_1thread` on a batch of 32 (criterion reports elements/s =
//!   FLOP/s, nominal: `2·Cout·Ho·Wo·Cin·k·k` per convolution, `2·n·out·in` per linear product);
//! - `pool{1..4}/{forward,backward}_1thread`: the network's four 2×2 max poolings (with the
//!   argmax, and the backward through it and the ReLU mask) on one image, one thread;
//! - `fma_peak/1thread`: one core's f32 FMA peak at the kernels' widest vector on this CPU
//!   (AVX-512, 16 lanes, where present, else AVX2, 8 lanes),
//!   and `fma_peak/2threads`: the same loop on both threads of a 2-thread pool at once (the
//!   2-core peak the step is measured against).
//!
//! `NN_BENCH_ISA=avx2` (or `portable`, `avx512`) runs every bench's kernels on that path
//! ([`bench_isa`]), so that one sitting can set the paths of one engine side by side.
//!
//! The step benches print their nominal FLOPs ([`step_flops`]); GFLOP/s = GFLOP / time.
//! Names are regexes for the filter: `cargo bench --bench nn -- '^train_step_b32$'` runs the
//! b32 step without `train_step_b32_double`.

use std::time::Duration;

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use rand_core::{Rng, SeedableRng};
use rand_pcg::Pcg64;
use rearrange::dqn::{Batch, StepBuffers, StepConfig, StepExtras, train_step_with};
use rearrange::nn::conv::{ConvGeom, Split, conv_backward, conv_forward, dw_t_len, scratch_len};
use rearrange::nn::gemm::{Isa, force_isa};
use rearrange::nn::linear::{linear_backward, linear_forward};
use rearrange::nn::pool::{maxpool_backward_argmax, maxpool_forward_argmax};
use rearrange::nn::{Adam, AdamConfig, Arch, Layer, QNet};

fn uniform(rng: &mut Pcg64, n: usize) -> Vec<f32> {
    (0..n)
        .map(|_| (rng.next_u32() >> 8) as f32 / (1u32 << 24) as f32)
        .collect()
}

/// Nominal FLOPs of one learning step on a batch of `n`: the multiply-adds × 2 of the direct convolutions and matrix products, never of a transform
/// or padding ([`Arch::forward_flops`]: `2·Cout·Ho·Wo·Cin·k·k` per convolution, `2·out·in` per
/// linear layer). Per observation: the target forward on the next observation (`F`), the
/// primary forward (`F`), the weight gradients (`F`) and the input gradients of every layer
/// but the first, whose input needs none (`F − F₁`); a Double-DQN step adds the primary
/// forward on the next observation (`F`). `shared/bench/torch_qnet_bench.py` counts `4F` (`5F`)
/// instead, 3.4 % more than this for the default network (PyTorch skips conv1's input
/// gradient too): compare times, or scale its GFLOP/s by `(4F − F₁)/4F`.
fn step_flops(arch: &Arch, n: usize, double: bool) -> u64 {
    let f = arch.forward_flops().unwrap();
    let first = first_layer_flops(arch);
    let per_obs = 4 * f - first + if double { f } else { 0 };
    n as u64 * per_obs
}

/// Forward FLOPs of the first convolution or linear layer of `arch` (the one whose input
/// gradient is never computed).
fn first_layer_flops(arch: &Arch) -> u64 {
    let shapes = arch.validate().unwrap();
    for (i, layer) in arch.layers.iter().enumerate() {
        let cin = if i == 0 {
            arch.input[0]
        } else {
            shapes[i - 1][0]
        };
        let [cout, ho, wo] = shapes[i];
        match *layer {
            Layer::Conv2d { kernel, .. } => {
                return 2 * (cout * ho * wo * cin * kernel * kernel) as u64;
            }
            Layer::Linear { .. } => return 2 * (cout * cin) as u64,
            _ => {}
        }
    }
    0
}

/// One learning step on a batch of `n` random transitions, through the production entry point
/// ([`train_step_with`], as `dqn::train` calls it), with `double_dqn` as
/// `learning.double_dqn` sets it, on the paper's network.
fn bench_step(c: &mut Criterion, name: &str, n: usize, double_dqn: bool) {
    bench_step_of(c, name, &Arch::default(), n, double_dqn)
}

/// The instruction-set path the benches run on: `NN_BENCH_ISA=portable`, `avx2` or `avx512`
/// forces every kernel of the benches' threads onto that path ([`force_isa`]), to set the paths
/// of one engine side by side in one sitting; unset, each kernel takes the detected path, as
/// production does.
///
/// # Panics
/// On another value, or a path this CPU cannot run.
fn bench_isa() -> Option<Isa> {
    let isa = match std::env::var("NN_BENCH_ISA").as_deref() {
        Err(_) => return None,
        Ok("portable") => Isa::Portable,
        Ok("avx2") => Isa::Avx2Fma,
        Ok("avx512") => Isa::Avx512,
        Ok(other) => panic!("NN_BENCH_ISA={other}: expected portable, avx2 or avx512"),
    };
    assert!(
        isa.is_available(),
        "NN_BENCH_ISA: this CPU cannot run {isa:?}"
    );
    Some(isa)
}

/// With [`bench_isa`] set: the calling thread and every thread of the global pool (built here,
/// once, before any bench uses it) take that path.
fn force_bench_isa() {
    static GLOBAL: std::sync::Once = std::sync::Once::new();
    if let Some(isa) = bench_isa() {
        force_isa(Some(isa));
        GLOBAL.call_once(|| {
            on_bench_isa(rayon::ThreadPoolBuilder::new())
                .build_global()
                .expect("NN_BENCH_ISA: the global pool was built before the benches forced it");
        });
    }
}

/// `builder` with every thread it starts on [`bench_isa`]'s path (or the detected one).
fn on_bench_isa(builder: rayon::ThreadPoolBuilder) -> rayon::ThreadPoolBuilder {
    let isa = bench_isa();
    builder.start_handler(move |_| {
        force_isa(isa);
    })
}

/// A pool of `threads` threads on [`bench_isa`]'s path (or the detected one).
fn bench_pool(threads: usize) -> rayon::ThreadPool {
    on_bench_isa(rayon::ThreadPoolBuilder::new().num_threads(threads))
        .build()
        .unwrap()
}

/// [`bench_step`] on the network `arch`.
fn bench_step_of(c: &mut Criterion, name: &str, arch: &Arch, n: usize, double_dqn: bool) {
    force_bench_isa();
    let arch = arch.clone();
    let mut primary = QNet::new(&arch, 0).unwrap();
    let mut target = QNet::with_params(&arch, primary.params().to_vec()).unwrap();
    let mut adam = Adam::new(AdamConfig::default(), primary.params().len());
    let mut rng = Pcg64::seed_from_u64(1);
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
    let cfg = StepConfig {
        double_dqn,
        ..StepConfig::default()
    };
    let mut bufs = StepBuffers::default();
    // Criterion gives a throughput only to named functions of a group; the step keeps its bare
    // name (as in `torch_qnet_bench.py`), so its FLOPs are printed for reading the time against.
    eprintln!(
        "{name}: {:.3} GFLOP per step (nominal)",
        step_flops(&arch, n, double_dqn) as f64 * 1e-9
    );
    c.bench_function(name, |b| {
        b.iter(|| {
            train_step_with(
                &mut primary,
                &mut target,
                &mut adam,
                &batch,
                &StepExtras::default(),
                &cfg,
                &mut bufs,
            )
        })
    });
}

fn benches(c: &mut Criterion) {
    bench_step(c, "train_step_b32", 32, false);
    bench_step(c, "train_step_b32_double", 32, true);
    let arch = Arch::default();
    let mut primary = QNet::new(&arch, 0).unwrap();
    let mut rng = Pcg64::seed_from_u64(3);
    let one = uniform(&mut rng, primary.input_len());
    eprintln!(
        "forward_b1: {:.1} MFLOP (nominal)",
        arch.forward_flops().unwrap() as f64 * 1e-6
    );
    c.bench_function("forward_b1", |b| b.iter(|| primary.forward(&one, 1)[0]));
}

/// The larger batches (0.2–0.5 s a step: fewer samples, longer measurement).
fn big_batches(c: &mut Criterion) {
    bench_step(c, "train_step_b64", 64, false);
    bench_step(c, "train_step_b128", 128, false);
}

/// The Double-DQN step of the reinforcement-learning recipes on narrower networks of the
/// paper's pattern (`network.channels`, `network.hidden`): half and a quarter of the paper's
/// channels, the hidden layer kept at 256.
fn narrow(c: &mut Criterion) {
    let half = Arch::paper_shape([8, 16, 16, 32, 32, 32], 256, 5);
    let quarter = Arch::paper_shape([4, 8, 8, 16, 16, 16], 256, 5);
    bench_step_of(c, "train_step_b32_double_half", &half, 32, true);
    bench_step_of(c, "train_step_b32_double_quarter", &quarter, 32, true);
}

/// The time of `iters` calls of `f` on the thread of `pool`, entered once (the network's layers
/// run inside its pool: handing each call to the pool's thread and back cost up to half of a
/// layer's time on a machine that wakes threads slowly, AMD EPYC family 26).
fn in_pool(pool: &rayon::ThreadPool, iters: u64, mut f: impl FnMut() + Send) -> Duration {
    pool.install(|| {
        let t = std::time::Instant::now();
        for _ in 0..iters {
            f();
        }
        t.elapsed()
    })
}

/// Per-layer profile: forward and backward of each production convolution on one image, on a
/// 1-thread pool, through the same calls (and so the same column split) as the network's
/// batched steps ([`Split::Whole`]: an image of a batch; `forward_b1` times the lone image's);
/// GFLOP/s = 2·Cout·K·Ho·Wo per forward, twice that for a backward with the input gradient
/// (conv2–6), once for conv1's (weight gradient only, as in the network). Then fc1 and fc2 on a
/// batch of 32: 2·n·in·out per forward, twice per backward (weight and input gradient; the
/// network computes fc1's input gradient too, to pass it to conv6).
fn layers(c: &mut Criterion) {
    let shapes = [
        (3, 128, 128, 16, 5, 2, 2),
        (16, 32, 32, 32, 3, 1, 1),
        (32, 32, 32, 32, 3, 1, 1),
        (32, 16, 16, 64, 3, 1, 1),
        (64, 16, 16, 64, 3, 1, 1),
        (64, 8, 8, 64, 3, 1, 1),
    ];
    // Whether each convolution of the default network has a pooling after it (before the next
    // convolution): the network then applies its ReLU mask in the pooling's backward, and
    // masks the others' `dy` in their own backward (`nn::qnet`'s fused pairs).
    let layers = Arch::default().layers;
    let is_conv = |l: &Layer| matches!(l, Layer::Conv2d { .. });
    let pooled: Vec<bool> = (0..layers.len())
        .filter(|&j| is_conv(&layers[j]))
        .map(|j| {
            layers[j + 1..]
                .iter()
                .take_while(|l| !is_conv(l) && **l != Layer::Flatten)
                .any(|l| *l == Layer::MaxPool2d)
        })
        .collect();
    assert_eq!(pooled.len(), shapes.len(), "one shape per convolution");
    force_bench_isa();
    let pool = bench_pool(1);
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
        let fwd_flops = (2 * g.out_len() * g.kdim()) as u64;
        let mut group = c.benchmark_group(format!("conv{}", i + 1));
        group.throughput(Throughput::Elements(fwd_flops));
        group.bench_function("forward_1thread", |b| {
            // Inside the pool, as the network's calls: one `install` per batch of iterations.
            b.iter_custom(|iters| {
                in_pool(&pool, iters, || {
                    conv_forward(&x, &wt, &bias, &g, &mut cols, &mut y, true, Split::Whole)
                })
            })
        });
        let (mut col, mut dcol) = (vec![0.0; block], vec![0.0; block]);
        // The weight gradient in the transposed form the network accumulates over a group's
        // images (converted once per group and step, outside this per-image figure).
        let (mut dwt, mut db, mut dx) =
            (vec![0.0; dw_t_len(&g)], vec![0.0; cout], vec![0.0; x.len()]);
        let mut dy = uniform(&mut rng, g.out_len());
        let with_dx = i > 0;
        // A convolution without a pooling after it (conv2, conv4) masks its `dy` by its ReLU
        // output `y` here, as in the network. `y` is computed once more here, so that a run
        // which filters out the forward bench masks by the same values.
        pool.install(|| conv_forward(&x, &wt, &bias, &g, &mut cols, &mut y, true, Split::Whole));
        let relu_out = (!pooled[i]).then_some(&y[..]);
        group.throughput(Throughput::Elements(
            fwd_flops * if with_dx { 2 } else { 1 },
        ));
        group.bench_function("backward_1thread", |b| {
            // Single-threaded by design (the network runs it per image, in a group's task).
            b.iter(|| {
                let dx = with_dx.then_some(&mut dx[..]);
                conv_backward(
                    &x, &wt, &g, relu_out, &mut dy, &mut col, &mut dcol, &mut dwt, &mut db, dx,
                )
            })
        });
        group.finish();
    }
    // The network's four poolings (after conv1, conv3, conv5 and conv6), with the argmax the
    // backward routes through and the ReLU mask it applies; elements/s = inputs/s.
    for (i, &(ch, h)) in [(16, 64), (32, 32), (64, 16), (64, 8)].iter().enumerate() {
        let x: Vec<f32> = uniform(&mut rng, ch * h * h)
            .iter()
            .map(|v| v - 0.5)
            .collect();
        let (mut out, mut idx) = (vec![0.0; ch * h * h / 4], vec![0u8; ch * h * h / 4]);
        let dy = uniform(&mut rng, ch * h * h / 4);
        let mut dx = vec![0.0; ch * h * h];
        let mut group = c.benchmark_group(format!("pool{}", i + 1));
        group.throughput(Throughput::Elements((ch * h * h) as u64));
        group.bench_function("forward_1thread", |b| {
            b.iter_custom(|iters| {
                in_pool(&pool, iters, || {
                    maxpool_forward_argmax(&x, ch, h, h, &mut out, &mut idx)
                })
            })
        });
        group.bench_function("backward_1thread", |b| {
            b.iter_custom(|iters| {
                in_pool(&pool, iters, || {
                    maxpool_backward_argmax(&idx, ch, h, h, &dy, Some(&out), &mut dx)
                })
            })
        });
        group.finish();
    }
    let n = 32;
    for (name, fin, fout, relu) in [("fc1", 1024, 256, true), ("fc2", 256, 5, false)] {
        let x = uniform(&mut rng, n * fin);
        let wt: Vec<f32> = uniform(&mut rng, fout * fin)
            .iter()
            .map(|v| v - 0.5)
            .collect();
        let bias = vec![0.01f32; fout];
        let mut y = vec![0.0; n * fout];
        let flops = (2 * n * fin * fout) as u64;
        let mut group = c.benchmark_group(name);
        group.throughput(Throughput::Elements(flops));
        // In the 1-thread pool, as the convolutions' forward (the products' `run_halves` would
        // otherwise take both threads of the global pool).
        group.bench_function("forward_b32_1thread", |b| {
            b.iter_custom(|iters| {
                in_pool(&pool, iters, || {
                    linear_forward(&x, &wt, &bias, n, fin, fout, &mut y, relu)
                })
            })
        });
        let (mut dw, mut db, mut dx) = (vec![0.0; wt.len()], vec![0.0; fout], vec![0.0; n * fin]);
        let mut dy = uniform(&mut rng, n * fout);
        group.throughput(Throughput::Elements(2 * flops));
        group.bench_function("backward_b32_1thread", |b| {
            b.iter_custom(|iters| {
                in_pool(&pool, iters, || {
                    linear_backward(
                        &x,
                        &wt,
                        n,
                        fin,
                        fout,
                        None,
                        &mut dy,
                        &mut dw,
                        &mut db,
                        Some(&mut dx),
                    )
                })
            })
        });
        group.finish();
    }
}

/// The machine's f32 FMA peak, the yardstick for the GFLOP/s above, at the widest vector the
/// kernels use on this CPU: 24 independent 16-lane FMA chains (AVX-512, 512-bit) where the CPU
/// has AVX-512F, else 12 of 8 lanes (AVX2, 256-bit); enough to hide the FMA latency,
/// 2 · lanes · chains FLOP per iteration.
/// - `fma_peak/1thread`: on the calling thread (one core);
/// - `fma_peak/2threads`: one copy on each thread of a 2-thread pool at the same time
///   (`broadcast`), both counted: the 2-core peak that `train_step_*` is read against;
/// - `fma_peak_avx2/1thread`, where the CPU has AVX-512F: the AVX2 loop, for the ratio of the
///   two widths on this CPU.
///
/// The same 2-core figure from two processes:
/// `cargo bench --bench nn --no-run`, then run the printed `target/release/deps/nn-*` binary
/// twice at once: `B=$(ls -t target/release/deps/nn-* | grep -v '\.d$' | head -1);
/// ($B --bench '^fma_peak/1thread$' & $B --bench '^fma_peak/1thread$'; wait)`.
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
    #[target_feature(enable = "avx512f")]
    unsafe fn chains512(x: f32) -> f32 {
        let mut acc = [_mm512_set1_ps(x); 24];
        let (b, d) = (_mm512_set1_ps(0.999_999), _mm512_set1_ps(1e-7));
        for _ in 0..ITERS {
            for a in &mut acc {
                *a = _mm512_fmadd_ps(*a, b, d);
            }
        }
        let mut s = _mm512_setzero_ps();
        for a in acc {
            s = _mm512_add_ps(s, a);
        }
        _mm512_reduce_add_ps(s)
    }
    let wide = rearrange::nn::gemm::avx512();
    if !rearrange::nn::gemm::avx2_fma() {
        return;
    }
    // FLOP per call, and the loop, at the widest width.
    let flop = if wide {
        ITERS * 24 * 32
    } else {
        ITERS * 12 * 16
    };
    let run = move || {
        // SAFETY: AVX-512F where `wide`, else AVX2 and FMA (checked above).
        unsafe {
            if wide {
                chains512(std::hint::black_box(1.0))
            } else {
                chains(std::hint::black_box(1.0))
            }
        }
    };
    let mut group = c.benchmark_group("fma_peak");
    group.throughput(Throughput::Elements(flop));
    group.bench_function("1thread", |b| b.iter(run));
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(2)
        .build()
        .unwrap();
    group.throughput(Throughput::Elements(2 * flop));
    group.bench_function("2threads", |b| {
        // `broadcast` runs the closure once on each of the 2 threads.
        b.iter(|| pool.broadcast(|_| run()))
    });
    group.finish();
    if wide {
        let mut group = c.benchmark_group("fma_peak_avx2");
        group.throughput(Throughput::Elements(ITERS * 12 * 16));
        group.bench_function("1thread", |b| {
            // SAFETY: AVX2 and FMA are present (checked above).
            b.iter(|| unsafe { chains(std::hint::black_box(1.0)) })
        });
        group.finish();
    }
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
    name = nn_big;
    config = Criterion::default()
        .sample_size(10)
        .warm_up_time(Duration::from_secs(1))
        .measurement_time(Duration::from_secs(8));
    targets = big_batches
}
criterion_group! {
    name = nn_layers;
    config = Criterion::default()
        .sample_size(20)
        .warm_up_time(Duration::from_millis(300))
        .measurement_time(Duration::from_secs(1));
    targets = layers, fma_peak
}
criterion_group! {
    name = nn_narrow;
    config = Criterion::default()
        .sample_size(20)
        .warm_up_time(Duration::from_secs(1))
        .measurement_time(Duration::from_secs(4));
    targets = narrow
}
criterion_main!(nn, nn_big, nn_layers, nn_narrow);
