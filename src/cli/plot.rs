//! `rearrange plot`: the paper's Fig. 5 from run directories, as PNGs.
//!
//! ```text
//! rearrange plot --runs runs/seed-7 runs/seed-8 runs/ablation/* --out figures \
//!     [--human human.jsonl] [--planner plans.json] \
//!     [--evals 'eval-test-target-ep{episode}.json'] [--final eval-all-target-ep004000.json]
//! ```
//!
//! Runs whose config.toml agree on everything but the seed form one configuration, drawn as the
//! mean over seeds with a band from the lowest to the highest seed. Writes fig5a.png ... fig5d.png.

use std::path::PathBuf;

use clap::Args;

use super::common::{Fig5, write_fig5};

/// Arguments of `rearrange plot`.
#[derive(Debug, Args)]
pub struct PlotArgs {
    /// Run directories (each with config.toml, metrics.csv, eval.csv).
    #[arg(long, num_args = 1.., required = true, value_name = "DIR")]
    pub runs: Vec<PathBuf>,
    /// Output directory for fig5a.png .. fig5d.png.
    #[arg(long, value_name = "DIR")]
    pub out: PathBuf,
    /// Human play records (`rearrange play --out`, JSON lines): a horizontal line in (c) at
    /// their mean actions per success.
    #[arg(long, value_name = "FILE")]
    pub human: Option<PathBuf>,
    /// Planner results (`rearrange plan --json`): a horizontal line in (c) at the mean plan
    /// length of the solved scenes.
    #[arg(long, value_name = "FILE")]
    pub planner: Option<PathBuf>,
    /// Draw (b) and (c) from each run's `eval --json` reports named by this pattern, with
    /// `{episode}` for the checkpoint's episodes (e.g. `eval-test-target-ep{episode}.json`,
    /// as `eval --json` wrote them beside the checkpoints), instead of the run's `eval.csv`
    /// (its evaluations during training). Each run must hold at least one such file.
    #[arg(long, value_name = "PATTERN")]
    pub evals: Option<String>,
    /// Draw (d) from this `eval --json` report in each run (e.g. `eval-all-target-ep004000.json`)
    /// instead of its `final-eval.json` or last `eval.csv` rows.
    #[arg(long = "final", value_name = "FILE")]
    pub final_eval: Option<String>,
    /// Width of each figure, pixels.
    #[arg(long, default_value_t = 720, value_name = "PX")]
    pub width: usize,
    /// Height of each figure, pixels.
    #[arg(long, default_value_t = 440, value_name = "PX")]
    pub height: usize,
}

/// Runs `rearrange plot`.
pub fn run(args: PlotArgs) -> anyhow::Result<()> {
    write_fig5(&Fig5 {
        runs: &args.runs,
        out: &args.out,
        human: args.human.as_deref(),
        planner: args.planner.as_deref(),
        evals: args.evals.as_deref(),
        final_eval: args.final_eval.as_deref(),
        width: args.width,
        height: args.height,
    })
}
