//! `rearrange eval`: success rate of a trained policy on fixed scene sets (paper Sec. V-E).

use std::path::PathBuf;

use anyhow::{Context, bail};
use clap::Args;

use super::common::check_mirror;
use rearrange::eval::{
    Distribution, EvalSet, Summary, TABLE_HEADER, band_header, band_row, breakdown, evaluate_set,
    summarize, table_row,
};
use rearrange::util::write_atomic;

/// Arguments of `rearrange eval`.
#[derive(Debug, Args)]
pub struct EvalArgs {
    /// The policy: a safetensors checkpoint written by `train`, `imitate` or `average`.
    /// Repeat it for an ensemble that acts on the mean of the networks' outputs (all of one
    /// architecture).
    #[arg(long, value_name = "FILE", required = true)]
    pub model: Vec<PathBuf>,
    /// Obstacle counts to evaluate, comma-separated.
    #[arg(long, value_delimiter = ',', default_values_t = [2usize, 3, 4], value_name = "N,..")]
    pub obstacles: Vec<usize>,
    /// Scenes per obstacle count (paper: 300).
    #[arg(long, default_value_t = 300, value_name = "N")]
    pub scenes: usize,
    /// Evaluation seed (scene seeds are disjoint from training scene seeds for every seed).
    #[arg(long, default_value_t = 0, value_name = "S")]
    pub seed: u64,
    /// Scene generator: random obstacles (test), or the training rule with one obstacle
    /// between object and target (train).
    #[arg(long, value_enum, default_value_t = Distribution::Test)]
    pub distribution: Distribution,
    /// Write the summaries as JSON.
    #[arg(long, value_name = "FILE")]
    pub json: Option<PathBuf>,
    /// Write one JSON line per episode (with its actions).
    #[arg(long, value_name = "FILE")]
    pub episodes_jsonl: Option<PathBuf>,
    /// Also run the full-knowledge planner on every scene with this expansion budget (0: off)
    /// and report success on planner-solvable scenes and the agent/planner action ratio.
    #[arg(long, default_value_t = 0, value_name = "N")]
    pub planner_budget: usize,
    /// Also play the agent on the first N scenes of each set and ask the planner (budget from
    /// --planner-budget) for its next action at every second state the agent visits: how many
    /// of the agent's own states are still solvable, and how often its action is the
    /// planner's there (0: off). About one plan per two actions, so keep N small.
    #[arg(
        long,
        default_value_t = 0,
        value_name = "N",
        requires = "planner_budget"
    )]
    pub on_policy: usize,
    /// Worker threads (default: all cores). Results do not depend on it.
    #[arg(long, value_name = "N")]
    pub threads: Option<usize>,
    /// The camera the model sees through (default: the one its checkpoint records, from
    /// config `task.camera`; oblique for checkpoints that record none).
    #[arg(long, value_enum)]
    pub camera: Option<super::common::CameraChoice>,
    /// Also run the network on the image mirrored left-right and act on the mean of the two
    /// outputs, the mirror's with actions 1 ↔ 5 and 2 ↔ 4 swapped back: a policy symmetric by
    /// construction, from the image alone, at twice the cost per action. Top-down camera only.
    #[arg(long)]
    pub mirror: bool,
    /// Act ε-greedily: each action uniformly random with probability E, else the greedy one
    /// (ours; the paper evaluates the greedy policy, E = 0; Mnih et al. 2015 evaluate DQN with
    /// E = 0.05). Each episode draws from its own stream of the eval seed, so the results are
    /// reproducible and the same on any thread count.
    #[arg(long, value_name = "E", default_value_t = 0.0)]
    pub epsilon: f64,
    /// On an image seen before in the episode, take the action of highest value not yet taken
    /// from it (after all five, start over from the greedy one): breaks the cycles a greedy
    /// policy falls into in this deterministic simulator with the network's own ranking (ours,
    /// beyond the paper; off: the paper's greedy policy).
    #[arg(long)]
    pub avoid_repeats: bool,
    /// Also print each set's success split by the scene's straight object→target path (free
    /// of obstacles or blocked) and its length (below 15, 15–20, 20–25, 25 cm or more): which
    /// scenes the policy fails on (ours, beyond the paper).
    #[arg(long)]
    pub breakdown: bool,
    /// Write those bands as JSON (each band one `eval --json` summary with its `band` label,
    /// `path_free`, `min_cm` and `max_cm`), for `report` tables (a row's `band`).
    #[arg(long, value_name = "FILE")]
    pub breakdown_json: Option<PathBuf>,
}

/// Runs `rearrange eval`.
pub fn run(args: EvalArgs) -> anyhow::Result<()> {
    super::common::init_threads(args.threads)?;
    if !(1..=100_000).contains(&args.scenes) {
        bail!("--scenes {}: must lie in 1..=100000", args.scenes);
    }
    if !(0.0..=1.0).contains(&args.epsilon) {
        bail!("--epsilon {}: must lie in [0, 1]", args.epsilon);
    }
    for &n in &args.obstacles {
        if !(0..=4).contains(&n) {
            bail!("--obstacles {n}: each count must lie in 0..=4");
        }
    }
    // One network, or the members of an ensemble (the first one's architecture).
    // `load_all` checked that the members record one camera (their common tags).
    let (arch, owned, tags) =
        rearrange::nn::load_all(&args.model).context("cannot load the models")?;
    let members: Vec<&[f32]> = owned.iter().map(Vec::as_slice).collect();
    let camera = super::common::model_camera(args.model[0].display(), &tags, args.camera)?;
    if args.mirror {
        check_mirror(camera)?;
    }
    if args.epsilon > 0.0 {
        eprintln!(
            "acting ε-greedily: a uniformly random action with probability {} at each step (the paper's greedy policy: --epsilon 0)",
            args.epsilon
        );
    }
    let mut summaries: Vec<Summary> = Vec::new();
    let mut lines = String::new();
    let mut bands = Vec::new();
    println!("{TABLE_HEADER}");
    for &n in &args.obstacles {
        let set = EvalSet {
            seed: args.seed,
            scenes: args.scenes,
            obstacles: n,
            distribution: args.distribution,
            camera,
            mirror: args.mirror,
            epsilon: args.epsilon,
            avoid_repeats: args.avoid_repeats,
        };
        let (scenes, records) = evaluate_set(&arch, &members, &set, args.episodes_jsonl.is_some())?;
        let s = summarize(n, &records);
        // With a planner budget: the planner's plans, and the agent judged against them on the
        // planner's trajectories and (`--on-policy`) on its own.
        let (planner, on_policy) = if args.planner_budget > 0 {
            let cfg = rearrange::plan::PlanConfig {
                budget: args.planner_budget,
                ..Default::default()
            };
            let plans = rearrange::plan::plan_all(&scenes, &cfg)?;
            let mut policy = set.policy(&arch, &members)?;
            let agreement =
                rearrange::eval::planner::agreement(&mut policy, &scenes, &plans, &cfg.env)?;
            let on_policy = if args.on_policy > 0 {
                let first = &scenes[..args.on_policy.min(scenes.len())];
                Some(rearrange::eval::planner::on_policy(
                    &mut policy,
                    first,
                    &cfg,
                    2,
                )?)
            } else {
                None
            };
            (
                Some((
                    rearrange::eval::planner::compare(&records, &plans),
                    agreement,
                )),
                on_policy,
            )
        } else {
            (None, None)
        };
        println!("{}", table_row(&s));
        if let Some((c, a)) = &planner {
            println!(
                "           planner solved {}/{}; agent {}/{} on those ({}); agent/planner actions {}",
                c.planner_solved,
                c.scenes,
                c.agent_successes_on_solvable,
                c.planner_solved,
                c.success_rate_on_solvable
                    .map_or("-".into(), |r| format!("{:.1} %", 100.0 * r)),
                c.mean_action_ratio
                    .map_or("-".into(), |r| format!("{r:.2}"))
            );
            println!(
                "           agent picks the planner's action in {}/{} of the planner's states ({})",
                a.agree,
                a.states,
                a.rate()
                    .map_or("-".into(), |r| format!("{:.1} %", 100.0 * r))
            );
        }
        if let Some(o) = &on_policy {
            let lost = o.first_unsolvable.iter().filter(|l| l.is_some()).count();
            println!(
                "           on its own states (first {} scenes, every 2nd state): planner-solvable {}/{} ({}), agent picks the planner's action in {}/{} of those ({}); {} of {} episodes reach an unsolvable state",
                o.episodes,
                o.solvable,
                o.states,
                o.solvable_rate()
                    .map_or("-".into(), |r| format!("{:.1} %", 100.0 * r)),
                o.agree,
                o.solvable,
                o.agreement_rate()
                    .map_or("-".into(), |r| format!("{:.1} %", 100.0 * r)),
                lost,
                o.episodes
            );
        }
        if args.breakdown || args.breakdown_json.is_some() {
            let gen_cfg = rearrange::sim::EnvConfig::default().scenes;
            let set_bands = breakdown(n, &scenes, &records, &gen_cfg);
            if args.breakdown {
                println!("           {}", band_header());
                for b in &set_bands {
                    println!("           {}", band_row(b));
                }
            }
            bands.extend(set_bands);
        }
        for r in &records {
            lines.push_str(&serde_json::to_string(r)?);
            lines.push('\n');
        }
        summaries.push(s);
    }
    if let Some(path) = &args.json {
        let text = serde_json::to_string_pretty(&summaries)?;
        write_atomic(path, text.as_bytes())
            .with_context(|| format!("cannot write {}", path.display()))?;
    }
    if let Some(path) = &args.breakdown_json {
        let text = serde_json::to_string_pretty(&bands)?;
        write_atomic(path, text.as_bytes())
            .with_context(|| format!("cannot write {}", path.display()))?;
    }
    if let Some(path) = &args.episodes_jsonl {
        write_atomic(path, lines.as_bytes())
            .with_context(|| format!("cannot write {}", path.display()))?;
    }
    Ok(())
}
