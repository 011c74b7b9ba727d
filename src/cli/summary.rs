//! `rearrange summary`: the table of training runs as they stand, of any lengths, from their
//! logs alone (no model is loaded, nothing is written).
//!
//! ```text
//! rearrange summary --runs experiments/ablation-resumed/*-seed-? --at 5000,7000,10000
//! ```
//!
//! One row per run: the buffer's success share after each `--at` episode and at its largest,
//! the first episode at which it reached one half (the paper's Fig. 5a claim, Sec. V-D), the
//! training successes, the evaluations during training that had a success, the final success
//! rates of `final-eval.json` (`rearrange eval --json`), the minibatch steps and the wall time
//! of `timing.json`. Then one row per configuration (runs whose `config.toml` agree on
//! everything but seed and episodes, as in `rearrange plot`): the seed mean of each share and
//! the final successes pooled over seeds and obstacle counts, with a 95 % Wilson interval.
//! Both tables are Markdown, padded so that they also read in a terminal.

use std::path::PathBuf;

use anyhow::bail;
use clap::Args;

use rearrange::report::runs::{load_run, tell_apart};
use rearrange::report::summary::{configuration_table, run_table};

/// Arguments of `rearrange summary`.
#[derive(Debug, Args)]
pub struct SummaryArgs {
    /// Run directories (each with config.toml, metrics.csv and eval.csv; final-eval.json and
    /// timing.json are read when present).
    #[arg(long, num_args = 1.., required = true, value_name = "DIR")]
    pub runs: Vec<PathBuf>,
    /// Episodes after which to read the buffer's success share, comma-separated and
    /// increasing; training successes are also counted after the first of them.
    #[arg(long, value_delimiter = ',', value_name = "E,..")]
    pub at: Vec<u32>,
}

/// Runs `rearrange summary`.
pub fn run(args: SummaryArgs) -> anyhow::Result<()> {
    if let Some(w) = args.at.windows(2).find(|w| w[0] >= w[1]) {
        bail!(
            "--at {}: the episodes must increase ({} then {})",
            args.at
                .iter()
                .map(|e| e.to_string())
                .collect::<Vec<_>>()
                .join(","),
            w[0],
            w[1]
        );
    }
    if args.at.contains(&0) {
        bail!("--at 0: episodes count from 1");
    }
    let mut runs = args
        .runs
        .iter()
        .map(|dir| {
            if !dir.is_dir() {
                bail!("run {}: not a directory", dir.display());
            }
            Ok((dir.clone(), load_run(dir)?))
        })
        .collect::<anyhow::Result<Vec<_>>>()?;
    tell_apart(runs.iter_mut().map(|(_, r)| r));
    print!("{}", run_table(&runs, &args.at));
    println!();
    print!("{}", configuration_table(&runs, &args.at));
    Ok(())
}
