//! The integration tests, compiled as one test binary.
//!
//! Each file in `tests/` is a module of this crate (`tests/nn_kernels.rs` is `nn_kernels`), so
//! the library's generic code is compiled and linked once rather than once per file: with 39
//! binaries, linking and re-instantiating the same kernels was a large share of the test build.
//! Run one file's tests with `cargo test --test all nn_kernels::`.
//!
//! `render_alloc` stays a binary of its own: it installs a counting global allocator, which
//! would otherwise count (and slow) every other test in the process.

// Helpers shared by several test modules.
mod arch_common;
mod eval_common;
mod render_common;
mod run_common;
mod state_common;

/// The bit patterns of `v`: what the bit-identity tests compare.
pub fn bits(v: &[f32]) -> Vec<u32> {
    v.iter().map(|x| x.to_bits()).collect()
}

mod checkpoint_bytes;
mod cli_errors;
mod cli_train;
mod demo_cli;
mod dqn_augment;
mod dqn_cli_sampler;
mod dqn_config;
mod dqn_explore;
mod dqn_her;
mod dqn_metrics;
mod dqn_options;
mod dqn_priority;
mod dqn_replay;
mod dqn_sampler;
mod dqn_schedule;
mod dqn_train;
mod eval_breakdown;
mod eval_ensemble;
mod eval_epsilon;
mod eval_stats;
mod exp_cli;
mod exp_figures;
mod exp_plan;
mod exp_play;
mod exp_plots;
mod exp_robustness;
mod imitate;
mod imitate_chain;
mod mirror;
mod nn_bits;
mod nn_checkpoint;
mod nn_determinism;
mod nn_gradcheck;
mod nn_isa;
mod nn_kernels;
mod nn_optim;
mod nn_torch_reference;
mod pixels_vec;
mod render_cli;
mod render_determinism;
mod render_raster;
mod render_semantics;
mod render_snapshots;
mod report_tables;
mod shipped_model;
mod sim_cli;
mod sim_determinism;
mod sim_generate;
mod sim_generate_near;
mod sim_reward;
mod sim_scenarios;
mod sim_scene_errors;
