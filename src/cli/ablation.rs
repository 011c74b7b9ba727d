//! `rearrange ablation`: the paper's ablation (Sec. V-D): three configurations (buffer control
//! with informed sampling; buffer control only; neither) × the given seeds, each an independent
//! training run in its own directory, then a final evaluation on 2, 3 and 4 obstacles and the
//! Fig. 5 plots.
//!
//! ```text
//! rearrange ablation --seeds 7,8,9 --episodes 10000 --out ablation
//! ```
//!
//! Resumable: a run that has a checkpoint is continued (a finished run costs nothing), a run
//! directory without one is started again, and a run's `final-eval.json` is kept when it is
//! no older than the run's policy and covers the same scenes (as `rearrange eval --model
//! DIR/policy.safetensors --json DIR/final-eval.json` writes it). It prints the tables of
//! `rearrange summary` for the runs, and writes per run to `OUT/ablation.csv` what the paper's
//! Fig. 5a claims (the first episode at which the buffer's success share reached one half,
//! and its largest share) beside the final success rates. Each run is an independent
//! process-sized job with its own seed and directory (`OUT/<config>-seed-<S>`), so on a
//! cluster the same runs can be spread as separate `rearrange train --method dqn --seed S
//! [--no-buffer-control] [--uniform-exploration] --out OUT/<config>-seed-<S>` jobs, followed
//! by one `rearrange ablation` (which then only evaluates and plots) or `rearrange plot --runs
//! OUT/*`.

use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;
use std::time::Instant;

use anyhow::{Context, bail};
use clap::Args;
use serde::Serialize;

use rearrange::dqn::metrics::BufferSummary;
use rearrange::dqn::run::{self, FINAL_EVAL_FILE, POLICY_FILE, RunOptions, STATE_FILE};
use rearrange::dqn::{ConfigFile, TrainConfig};
use rearrange::eval::{Distribution, Summary, summarize};
use rearrange::report::runs::{final_eval_older_than_policy, load_run, tell_apart};
use rearrange::report::summary::{configuration_table, run_table};
use rearrange::util::write_atomic;

use rearrange::eval::{EvalSet, evaluate_set};

use super::common::{Fig5, write_fig5};

/// The three configurations: (directory name, buffer control, informed exploration).
pub const CONFIGS: [(&str, bool, bool); 3] = [
    ("bc-informed", true, true),
    ("bc-only", true, false),
    ("neither", false, false),
];

/// Arguments of `rearrange ablation`.
#[derive(Debug, Args)]
pub struct AblationArgs {
    /// Run seeds, comma-separated.
    #[arg(long, value_delimiter = ',', default_values_t = [7u64, 8, 9], value_name = "S,..")]
    pub seeds: Vec<u64>,
    /// Training episodes per run (paper: 10,000).
    #[arg(long, value_name = "N")]
    pub episodes: Option<u32>,
    /// Base TOML config for every run (the ablation flags are set per configuration).
    #[arg(long, value_name = "FILE.toml")]
    pub config: Option<PathBuf>,
    /// Output directory: one run directory per configuration and seed, plus figures/.
    #[arg(long, default_value = "ablation", value_name = "DIR")]
    pub out: PathBuf,
    /// Scenes per obstacle count in the final evaluation (paper: 300).
    #[arg(long, default_value_t = 300, value_name = "N")]
    pub eval_scenes: usize,
    /// Save the training state every N episodes.
    #[arg(long, default_value_t = 500, value_name = "N")]
    pub checkpoint_every: u32,
    /// Worker threads (default: all cores). Results do not depend on it.
    #[arg(long, value_name = "N")]
    pub threads: Option<usize>,
}

/// Trains (or continues, or skips) one run.
fn train_one(config: TrainConfig, dir: &Path, checkpoint_every: u32) -> anyhow::Result<()> {
    let stop = AtomicBool::new(false);
    let opts = RunOptions {
        dir: dir.to_path_buf(),
        checkpoint_every,
    };
    let t = Instant::now();
    let mut last = 0;
    let mut on_event = |e: run::Event<'_>| {
        if let run::Event::Episode(row, _) = e {
            last = row.episode;
        }
    };
    let result = if dir.join(STATE_FILE).exists() {
        run::resume(Some(config.episodes), &opts, &stop, &mut on_event)
    } else {
        if dir.exists() {
            // Stopped before its first checkpoint: nothing to keep.
            std::fs::remove_dir_all(dir)
                .with_context(|| format!("cannot clear {}", dir.display()))?;
        }
        run::start(config, &opts, &stop, &mut on_event)
    };
    let report = result.with_context(|| format!("run {}", dir.display()))?;
    eprintln!(
        "  {}: {} episodes done ({} this time) in {:.1} s",
        dir.display(),
        report.counters.episodes,
        last,
        t.elapsed().as_secs_f64()
    );
    Ok(())
}

/// The obstacle counts of the final evaluation.
const FINAL_OBSTACLES: [usize; 3] = [2, 3, 4];

/// The run's `final-eval.json` if it is still good: no older than the run's policy, and on
/// `scenes` scenes of each of [`FINAL_OBSTACLES`]. Anything else (missing, older, unreadable,
/// other scenes) is `None`, and the run is evaluated again.
fn kept_final_eval(dir: &Path, scenes: usize) -> Option<Vec<Summary>> {
    if final_eval_older_than_policy(dir) != Some(false) {
        return None;
    }
    let path = dir.join(FINAL_EVAL_FILE);
    let summaries = rearrange::report::runs::read_eval_json(&path).ok()?;
    let same = summaries.len() == FINAL_OBSTACLES.len()
        && summaries
            .iter()
            .zip(FINAL_OBSTACLES)
            .all(|(s, n)| s.obstacles == n && s.scenes == scenes);
    same.then_some(summaries)
}

/// One row of `ablation.csv`: a run's buffer statistics ([`BufferSummary`]) and final success
/// rates.
#[derive(Debug, Serialize)]
struct AblationRow<'a> {
    configuration: &'a str,
    seed: u64,
    episodes: u32,
    training_successes: u32,
    first_half_share: Option<u32>,
    max_share: f64,
    final_share: f64,
    learning_steps: u64,
    success_2: f64,
    success_3: f64,
    success_4: f64,
}

/// Evaluates the run's final policy on 2, 3 and 4 obstacles (test distribution), as `rearrange
/// eval` does.
fn final_eval(dir: &Path, scenes: usize) -> anyhow::Result<Vec<Summary>> {
    let model = dir.join(POLICY_FILE);
    let (arch, params, tags) = rearrange::nn::load_tagged(&model)
        .with_context(|| format!("cannot load the model {}", model.display()))?;
    let camera = super::common::model_camera(model.display(), &tags, None)?;
    FINAL_OBSTACLES
        .into_iter()
        .map(|obstacles| {
            let set = EvalSet {
                seed: 0,
                scenes,
                obstacles,
                distribution: Distribution::Test,
                camera,
                mirror: false,
                epsilon: 0.0,
                avoid_repeats: false,
            };
            let (_, records) = evaluate_set(&arch, &[&params], &set, false)?;
            Ok(summarize(obstacles, &records))
        })
        .collect()
}

/// Runs `rearrange ablation`.
pub fn run(args: AblationArgs) -> anyhow::Result<()> {
    super::common::init_threads(args.threads)?;
    if args.seeds.is_empty() {
        bail!("--seeds: give at least one seed");
    }
    if !(1..=100_000).contains(&args.eval_scenes) {
        bail!("--eval-scenes {}: must lie in 1..=100000", args.eval_scenes);
    }
    if args.checkpoint_every == 0 {
        bail!("--checkpoint-every 0: must be at least 1");
    }
    let base = match &args.config {
        Some(path) => {
            TrainConfig::load(path).with_context(|| format!("config {}", path.display()))?
        }
        None => TrainConfig::default(),
    };
    let t = Instant::now();
    let mut dirs = Vec::new();
    for &(name, buffer_control, informed) in &CONFIGS {
        for &seed in &args.seeds {
            let mut config = base.clone();
            config.seed = seed;
            config.buffer_control = buffer_control;
            config.informed_exploration = informed;
            if let Some(e) = args.episodes {
                config.episodes = e;
            }
            config
                .validate()
                .with_context(|| format!("configuration {name}, seed {seed}"))?;
            let dir = args.out.join(format!("{name}-seed-{seed}"));
            eprintln!("training {name}, seed {seed}");
            train_one(config, &dir, args.checkpoint_every)?;
            dirs.push((name, seed, dir));
        }
    }
    let trained = t.elapsed().as_secs_f64();
    let mut table = csv::Writer::from_writer(Vec::new());
    let mut logs = Vec::new();
    for (name, seed, dir) in &dirs {
        let summaries = match kept_final_eval(dir, args.eval_scenes) {
            Some(kept) => kept,
            None => {
                let summaries = final_eval(dir, args.eval_scenes)?;
                let path = dir.join(FINAL_EVAL_FILE);
                write_atomic(&path, serde_json::to_string_pretty(&summaries)?.as_bytes())
                    .with_context(|| format!("cannot write {}", path.display()))?;
                summaries
            }
        };
        let run = load_run(dir)?;
        let buffer = BufferSummary::of(&run.metrics);
        table.serialize(AblationRow {
            configuration: name,
            seed: *seed,
            episodes: buffer.episodes,
            training_successes: buffer.successes,
            first_half_share: buffer.first_half_share,
            max_share: buffer.max_share,
            final_share: buffer.final_share,
            learning_steps: buffer.learning_steps,
            success_2: summaries[0].success_rate,
            success_3: summaries[1].success_rate,
            success_4: summaries[2].success_rate,
        })?;
        logs.push((dir.clone(), run));
    }
    tell_apart(logs.iter_mut().map(|(_, r)| r));
    // The same tables as `rearrange summary --runs OUT/*-seed-*`.
    print!("{}", run_table(&logs, &[]));
    println!();
    print!("{}", configuration_table(&logs, &[]));
    let path = args.out.join("ablation.csv");
    write_atomic(&path, &table.into_inner()?)
        .with_context(|| format!("cannot write {}", path.display()))?;
    let runs: Vec<PathBuf> = dirs.iter().map(|d| d.2.clone()).collect();
    write_fig5(&Fig5 {
        runs: &runs,
        out: &args.out.join("figures"),
        human: None,
        planner: None,
        evals: None,
        final_eval: None,
        width: 720,
        height: 440,
    })?;
    println!(
        "training {:.1} s, total {:.1} s for {} runs",
        trained,
        t.elapsed().as_secs_f64(),
        dirs.len()
    );
    Ok(())
}
