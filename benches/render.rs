//! Renderer throughput (issue 3): 128×128 frames of a 2-obstacle scene with the default camera.
//! Target: ≥ 20,000 frames/s on one core without supersampling. Criterion reports
//! elements/s = frames/s.
//!
//! `cargo bench --bench render` (add `-- --measurement-time 3` on a busy machine).

use std::hint::black_box;

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use rearrange::render::{BatchRenderer, Camera, Image, Renderer};
use rearrange::sim::SimState;

/// The render tests' scenes; the benchmark draws their canonical 2-obstacle scene.
#[path = "../tests/render_common/mod.rs"]
mod render_common;

fn bench(c: &mut Criterion) {
    let state = render_common::canonical();
    let mut g = c.benchmark_group("render");
    g.throughput(Throughput::Elements(1));

    let cases = [
        ("oblique_128", Camera::oblique_default(), 1),
        ("oblique_128_ss2", Camera::oblique_default(), 2),
        ("top_down_128", Camera::top_down(&state.geometry), 1),
    ];
    for (name, camera, ss) in cases {
        let mut r = Renderer::try_new(camera, 128, 128, ss).unwrap();
        let mut img = Image::new(128, 128);
        g.bench_function(name, |b| b.iter(|| r.render(black_box(&state), &mut img)));
    }

    // What the training calls per observation: the network's input, straight from the state...
    let mut r = Renderer::new(Camera::oblique_default(), 128, 128);
    let mut chw = vec![0.0f32; 3 * 128 * 128];
    g.bench_function("oblique_128_chw", |b| {
        b.iter(|| r.render_chw(black_box(&state), &mut chw))
    });
    // ... and the same through the RGB image (render, then Image::write_chw_f32).
    let mut img = Image::new(128, 128);
    g.bench_function("oblique_128_image_then_chw", |b| {
        b.iter(|| {
            r.render(black_box(&state), &mut img);
            img.write_chw_f32(&mut chw)
        })
    });
    g.finish();

    // A replay minibatch: 64 frames into one CHW buffer, on one worker (one core).
    let mut g = c.benchmark_group("render_batch");
    g.throughput(Throughput::Elements(64));
    let states: Vec<SimState> = (0..64)
        .map(|k| {
            let mut s = render_common::canonical();
            s.object.pos.x += (k % 8) as f32;
            s.tool.y += (k / 8) as f32;
            s
        })
        .collect();
    let refs: Vec<&SimState> = states.iter().collect();
    let mut batch = BatchRenderer::new(Camera::oblique_default(), 128, 128, 1, 1).unwrap();
    let mut out = vec![0.0f32; 64 * batch.frame_len()];
    g.bench_function("oblique_128_x64_1worker", |b| {
        b.iter(|| batch.render_chw(black_box(&refs), &mut out))
    });
    g.finish();
}

criterion_group! {
    name = benches;
    config = Criterion::default().warm_up_time(std::time::Duration::from_secs(1));
    targets = bench
}
criterion_main!(benches);
