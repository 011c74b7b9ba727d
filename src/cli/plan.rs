//! `rearrange plan`: the full-knowledge planner baseline (best-first search over simulator
//! states), on one scene file or on the evaluation scene sets.
//!
//! ```text
//! rearrange plan --scene scene.json --budget 3000        # prints the plan and whether it solved
//! rearrange plan --obstacles 2,3,4 --scenes 300 --distribution test --json plans.json
//! ```
//!
//! The scene sets are the ones `eval` uses (same seed, same scenes), so `--json` output can be
//! compared with `eval --episodes-jsonl` scene by scene.

use std::path::PathBuf;
use std::time::Instant;

use anyhow::{Context, bail};
use clap::Args;
use serde::Serialize;

use rearrange::eval::{Distribution, eval_scenes};
use rearrange::plan::{PlanConfig, PlanResult, plan_all, plan_with};
use rearrange::sim::{EnvConfig, Scene};
use rearrange::util::write_atomic;

/// Arguments of `rearrange plan`.
#[derive(Debug, Args)]
pub struct PlanArgs {
    /// Plan this scene file (JSON scene) instead of the generated evaluation sets.
    #[arg(long, value_name = "FILE")]
    pub scene: Option<PathBuf>,
    /// Node expansions per scene before giving up (one expansion = 5 simulator steps).
    #[arg(long, default_value_t = 3000, value_name = "N")]
    pub budget: usize,
    /// Heuristic weight w of the weighted A* (1 = plain A*).
    #[arg(long, default_value_t = 2.0, value_name = "W")]
    pub weight: f32,
    /// Clearance margin m, cm: each step costs 1 + K · (cm the tool and the object are inside m
    /// of an obstacle), so plans keep away from obstacles where it is cheap (0 = off).
    #[arg(long, default_value_t = 0.0, value_name = "M")]
    pub clearance: f32,
    /// K, the extra step cost per cm inside the clearance margin.
    #[arg(long, default_value_t = 1.0, value_name = "K")]
    pub clearance_penalty: f32,
    /// Obstacle counts of the generated sets, comma-separated.
    #[arg(long, value_delimiter = ',', default_values_t = [2usize, 3, 4], value_name = "N,..", conflicts_with = "scene")]
    pub obstacles: Vec<usize>,
    /// Scenes per obstacle count.
    #[arg(
        long,
        default_value_t = 300,
        value_name = "N",
        conflicts_with = "scene"
    )]
    pub scenes: usize,
    /// Evaluation seed (the same scene sets as `eval --seed`).
    #[arg(long, default_value_t = 0, value_name = "S", conflicts_with = "scene")]
    pub seed: u64,
    /// Scene generator of the sets.
    #[arg(long, value_enum, default_value_t = Distribution::Test, conflicts_with = "scene")]
    pub distribution: Distribution,
    /// Write the results as JSON (one plan, or one list of plans per obstacle count).
    #[arg(long, value_name = "FILE")]
    pub json: Option<PathBuf>,
    /// Worker threads (default: all cores). Results do not depend on it.
    #[arg(long, value_name = "N")]
    pub threads: Option<usize>,
}

#[derive(Serialize)]
struct SetReport {
    obstacles: usize,
    distribution: Distribution,
    seed: u64,
    budget: usize,
    solved: usize,
    scenes: usize,
    seconds: f64,
    plans: Vec<PlanResult>,
}

/// Runs `rearrange plan`.
pub fn run(args: PlanArgs) -> anyhow::Result<()> {
    super::common::init_threads(args.threads)?;
    if !(1..=10_000_000).contains(&args.budget) {
        bail!("--budget {}: must lie in 1..=10000000", args.budget);
    }
    if !(args.weight.is_finite() && (1.0..=100.0).contains(&args.weight)) {
        bail!("--weight {}: must lie in [1, 100]", args.weight);
    }
    if !(0.0..=10.0).contains(&args.clearance) {
        bail!("--clearance {}: must lie in [0, 10] cm", args.clearance);
    }
    if !(0.0..=100.0).contains(&args.clearance_penalty) {
        bail!(
            "--clearance-penalty {}: must lie in [0, 100]",
            args.clearance_penalty
        );
    }
    let cfg = PlanConfig {
        budget: args.budget,
        weight: args.weight,
        clearance: args.clearance,
        clearance_penalty: args.clearance_penalty,
        ..PlanConfig::default()
    };
    if let Some(path) = &args.scene {
        let scene = Scene::load(path)?;
        let t = Instant::now();
        let result =
            plan_with(&scene, &cfg).with_context(|| format!("scene file {}", path.display()))?;
        let secs = t.elapsed().as_secs_f64();
        let actions: Vec<String> = result
            .paper_actions()
            .iter()
            .map(|a| a.to_string())
            .collect();
        if result.solved {
            println!(
                "solved: yes (within the budget of {} expansions)",
                args.budget
            );
            println!("length: {} actions", result.actions.len());
            println!("plan:   {}", actions.join(" "));
            if let Some(d) = result.min_separation {
                println!("closest approach to an obstacle: {d:.2} cm");
            }
        } else {
            println!(
                "solved: no (budget of {} expansions used up; closest object-target distance {:.2} cm)",
                args.budget, result.best_distance
            );
        }
        println!(
            "search: {} expansions, {} simulator steps, {:.2} s",
            result.expansions, result.sim_steps, secs
        );
        if let Some(json) = &args.json {
            write_atomic(json, serde_json::to_string_pretty(&result)?.as_bytes())
                .with_context(|| format!("cannot write {}", json.display()))?;
        }
        return Ok(());
    }

    if !(1..=100_000).contains(&args.scenes) {
        bail!("--scenes {}: must lie in 1..=100000", args.scenes);
    }
    for &n in &args.obstacles {
        if n > 4 {
            bail!("--obstacles {n}: each count must lie in 0..=4");
        }
        if n == 0 && args.distribution == Distribution::Train {
            bail!("--obstacles 0: the training distribution needs at least 1 obstacle");
        }
    }
    let env_cfg = EnvConfig::default();
    println!(
        "obstacles  scenes  solved            mean length  mean expansions  closest < 0.5 cm  seconds"
    );
    let mut reports = Vec::new();
    for &n in &args.obstacles {
        let scenes = eval_scenes(
            args.seed,
            args.scenes,
            n,
            args.distribution,
            &env_cfg.scenes,
        );
        let t = Instant::now();
        let plans = plan_all(&scenes, &cfg)?;
        let seconds = t.elapsed().as_secs_f64();
        let solved = plans.iter().filter(|p| p.solved).count();
        let lengths: Vec<usize> = plans.iter().filter_map(PlanResult::length).collect();
        let mean_len = (!lengths.is_empty())
            .then(|| lengths.iter().sum::<usize>() as f64 / lengths.len() as f64);
        let mean_exp =
            plans.iter().map(|p| p.expansions).sum::<usize>() as f64 / plans.len() as f64;
        // Solved plans that pass within 0.5 cm of an obstacle (tool or object).
        let close = plans
            .iter()
            .filter(|p| p.min_separation.is_some_and(|d| d < 0.5))
            .count();
        println!(
            "{:>9}  {:>6}  {:>4} ({:>5.1} %)  {:>11}  {:>15.0}  {:>16}  {:>7.1}",
            n,
            scenes.len(),
            solved,
            100.0 * solved as f64 / scenes.len() as f64,
            mean_len.map_or("-".into(), |m| format!("{m:.1}")),
            mean_exp,
            format!("{close} of {solved}"),
            seconds
        );
        reports.push(SetReport {
            obstacles: n,
            distribution: args.distribution,
            seed: args.seed,
            budget: args.budget,
            solved,
            scenes: scenes.len(),
            seconds,
            plans,
        });
    }
    if let Some(json) = &args.json {
        write_atomic(json, serde_json::to_string_pretty(&reports)?.as_bytes())
            .with_context(|| format!("cannot write {}", json.display()))?;
    }
    Ok(())
}
