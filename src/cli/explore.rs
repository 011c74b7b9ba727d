//! `rearrange explore`: how often pure exploration reaches the target on a scene distribution
//! (issue 43), with uniform and informed action sampling.
//!
//! ```text
//! rearrange explore --distribution train --episodes 1000          # both samplers
//! rearrange explore --distribution near --near-distance 3,6 --sampler uniform --json out.json
//! ```

use anyhow::{Context, bail};
use clap::{Args, ValueEnum};
use rearrange::dqn::TrainConfig;
use rearrange::dqn::explore::{ExploreOutcomes, explore};
use rearrange::dqn::sampler::{ExplorationSampler, InformedSampler};
use rearrange::sim::generate::{Distribution, GenConfig};
use serde::Serialize;
use std::path::PathBuf;

/// Which exploration samplers to measure.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum SamplerChoice {
    /// Every action with probability 1/5.
    Uniform,
    /// Informed action sampling (Sec. IV-C) with Table I's config defaults.
    Informed,
    /// Both, on the same scenes.
    Both,
}

/// Arguments of `rearrange explore`.
#[derive(Debug, Args)]
pub struct ExploreArgs {
    /// Scene distribution.
    #[arg(long, value_enum, default_value_t = Distribution::Train)]
    pub distribution: Distribution,
    /// Obstacles per scene.
    #[arg(long, default_value_t = 2, value_parser = clap::value_parser!(u64).range(0..=4))]
    pub obstacles: u64,
    /// Episodes per sampler (1..=1000000).
    #[arg(long, default_value_t = 1000)]
    pub episodes: u32,
    /// Seed: episode i plays the scene of `train_scene_seed(seed, i + 1)` and draws its own
    /// action stream.
    #[arg(long, default_value_t = 7)]
    pub seed: u64,
    /// Samplers to measure.
    #[arg(long, value_enum, default_value_t = SamplerChoice::Both)]
    pub sampler: SamplerChoice,
    /// (near) Range of the object–target distance, cm, as LO,HI (default 3,12).
    #[arg(long, value_name = "LO,HI", value_delimiter = ',')]
    pub near_distance: Option<Vec<f32>>,
    /// (near) Largest angle of the object→target direction from straight ahead, degrees
    /// (default 45).
    #[arg(long)]
    pub near_angle: Option<f32>,
    /// Largest sideways offset of the object from the tool, cm, for every distribution
    /// (default 10, `GenConfig::object_lateral`; a measurement knob, training keeps 10).
    #[arg(long)]
    pub object_lateral: Option<f32>,
    /// Episode limit (default: Table I's 150, `task.max_steps`).
    #[arg(long)]
    pub max_steps: Option<u32>,
    /// Worker threads (default: all cores). Results do not depend on it.
    #[arg(long)]
    pub threads: Option<usize>,
    /// Also write the results as JSON to this file.
    #[arg(long, value_name = "FILE")]
    pub json: Option<PathBuf>,
}

/// One sampler's line of the report.
#[derive(Debug, Serialize)]
struct Row {
    sampler: &'static str,
    distribution: String,
    obstacles: u64,
    success_rate: f64,
    wilson_low: f64,
    wilson_high: f64,
    #[serde(flatten)]
    counts: ExploreOutcomes,
}

/// Runs `rearrange explore`.
pub fn run(args: ExploreArgs) -> anyhow::Result<()> {
    if !(1..=1_000_000).contains(&args.episodes) {
        bail!(
            "--episodes {}: out of range, allowed 1..=1000000",
            args.episodes
        );
    }
    let mut gen_cfg = GenConfig::default();
    if let Some(d) = &args.near_distance {
        let &[lo, hi] = d.as_slice() else {
            bail!("--near-distance: expected LO,HI (two numbers, cm), got {d:?}");
        };
        if !(lo.is_finite() && hi.is_finite() && lo > 0.0 && lo <= hi && hi <= 40.0) {
            bail!("--near-distance {lo},{hi}: allowed LO,HI with 0 < LO <= HI <= 40 (cm)");
        }
        gen_cfg.near_distance = [lo, hi];
    }
    if let Some(a) = args.near_angle {
        if !(a.is_finite() && (0.0..=90.0).contains(&a)) {
            bail!("--near-angle {a}: allowed 0..=90 (degrees)");
        }
        gen_cfg.near_angle = a;
    }
    if let Some(l) = args.object_lateral {
        if !(l.is_finite() && (0.0..=20.0).contains(&l)) {
            bail!("--object-lateral {l}: allowed 0..=20 (cm)");
        }
        gen_cfg.object_lateral = l;
    }
    let mut config = TrainConfig::default();
    if let Some(m) = args.max_steps {
        if !(1..=100_000).contains(&m) {
            bail!("--max-steps {m}: allowed 1..=100000");
        }
        config.task.max_steps = m;
    }
    let env_cfg = config.task.env_config();
    let informed = ExplorationSampler::Informed(InformedSampler::from_config(&config.sampler));
    let samplers: Vec<(&'static str, ExplorationSampler)> = match args.sampler {
        SamplerChoice::Uniform => vec![("uniform", ExplorationSampler::Uniform)],
        SamplerChoice::Informed => vec![("informed", informed)],
        SamplerChoice::Both => vec![
            ("uniform", ExplorationSampler::Uniform),
            ("informed", informed),
        ],
    };
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(args.threads.unwrap_or(0))
        .build()
        .context("cannot start the worker threads")?;
    let distribution = format!("{:?}", args.distribution).to_lowercase();
    let mut rows = Vec::new();
    for (name, sampler) in samplers {
        let counts = pool.install(|| {
            explore(
                args.distribution,
                args.obstacles as usize,
                &gen_cfg,
                &env_cfg,
                &sampler,
                args.episodes,
                args.seed,
            )
        })?;
        let summary = counts.summary(args.obstacles as usize);
        rows.push(Row {
            sampler: name,
            distribution: distribution.clone(),
            obstacles: args.obstacles,
            success_rate: summary.success_rate,
            wilson_low: summary.wilson_low,
            wilson_high: summary.wilson_high,
            counts,
        });
    }
    println!(
        "{} episodes a sampler, {distribution} scenes with {} obstacles, seed {}, episode limit {}",
        args.episodes, args.obstacles, args.seed, env_cfg.n_steps
    );
    println!(
        "sampler   successes  rate [95 % Wilson]        collision  tool_out  object_out  timeout  mean actions (successes)"
    );
    for r in &rows {
        let c = &r.counts;
        let mean = if c.successes > 0 {
            format!("{:.1}", c.success_actions as f64 / f64::from(c.successes))
        } else {
            "-".into()
        };
        println!(
            "{:<9} {:>9}  {:>5.1} % [{:.1}, {:.1}]  {:>11} {:>9} {:>11} {:>8}  {}",
            r.sampler,
            c.successes,
            100.0 * r.success_rate,
            100.0 * r.wilson_low,
            100.0 * r.wilson_high,
            c.collisions,
            c.tool_out_of_bounds,
            c.object_out_of_bounds,
            c.timeouts,
            mean
        );
    }
    if let Some(path) = &args.json {
        let text = serde_json::to_string_pretty(&rows).expect("plain data");
        rearrange::util::write_atomic(path, text.as_bytes())
            .with_context(|| format!("cannot write {}", path.display()))?;
    }
    Ok(())
}
