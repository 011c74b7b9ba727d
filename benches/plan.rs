//! The planner on generated scenes: time per scene for the training distribution (an
//! obstacle in the way) and the test distribution with 4 obstacles, with the default budget.
//! `rearrange plan --scenes 300` labels a whole evaluation set; multiply by 300 (and divide by
//! the cores) for its time.

use criterion::{Criterion, criterion_group, criterion_main};
use rearrange::plan::{PlanConfig, plan_with};
use rearrange::sim::GenConfig;
use rearrange::sim::generate::{test_scene, train_scene};
use std::hint::black_box;
use std::time::Duration;

fn bench(c: &mut Criterion) {
    let gen_cfg = GenConfig::default();
    let cfg = PlanConfig::default();
    let train: Vec<_> = (0..10).map(|s| train_scene(s, &gen_cfg)).collect();
    let test4: Vec<_> = (0..10).map(|s| test_scene(s, 4, &gen_cfg)).collect();
    let mut g = c.benchmark_group("plan");
    g.sample_size(10).measurement_time(Duration::from_secs(10));
    g.bench_function("10 train scenes (2 obstacles)", |b| {
        b.iter(|| {
            for s in &train {
                black_box(plan_with(s, &cfg).unwrap());
            }
        })
    });
    g.bench_function("10 test scenes (4 obstacles)", |b| {
        b.iter(|| {
            for s in &test4 {
                black_box(plan_with(s, &cfg).unwrap());
            }
        })
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
