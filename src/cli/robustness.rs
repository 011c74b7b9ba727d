//! `rearrange robustness`: the paper's robustness scenarios (Sec. V-F, Fig. 6 c–j) for a model,
//! each next to the unperturbed success rate on the same scenes, with a filmstrip PNG and an
//! animated GIF of one representative episode per scenario.
//!
//! Scenarios 1–5 run on 2-obstacle scenes of the training distribution (the situation the
//! model was trained for); scenario 6 runs on test-distribution scenes with 3 and 4 obstacles,
//! next to the 2-obstacle test scenes of the same seed. See
//! [`rearrange::eval::robustness`] for each trigger.

use std::path::PathBuf;

use anyhow::{Context, bail};
use clap::Args;

use rearrange::eval::robustness::{Scenario, ScenarioReport, Trace, report, run_scenario};
use rearrange::eval::{Distribution, eval_scenes, outcome_name};
use rearrange::report::figures::{encode_gif, episode_filmstrip, episode_frames};
use rearrange::sim::EnvConfig;
use rearrange::util::write_atomic;

/// Arguments of `rearrange robustness`.
#[derive(Debug, Args)]
pub struct RobustnessArgs {
    /// The policy: a safetensors checkpoint.
    #[arg(long, value_name = "FILE")]
    pub model: PathBuf,
    /// Seeded scenes per scenario.
    #[arg(long, default_value_t = 50, value_name = "N")]
    pub scenes: usize,
    /// Evaluation seed of the scenes (as in `eval --seed`).
    #[arg(long, default_value_t = 0, value_name = "S")]
    pub seed: u64,
    /// Output directory for report.json, the filmstrips and the GIFs.
    #[arg(long, default_value = "robustness", value_name = "DIR")]
    pub out: PathBuf,
    /// Side of each view in the GIFs, pixels.
    #[arg(long, default_value_t = 128, value_name = "PX")]
    pub size: usize,
    /// Worker threads (default: all cores). Results do not depend on it.
    #[arg(long, value_name = "N")]
    pub threads: Option<usize>,
    /// The camera the model sees through (default: the one its checkpoint records, from
    /// config `task.camera`; oblique for checkpoints that record none).
    #[arg(long, value_enum)]
    pub camera: Option<super::common::CameraChoice>,
}

/// Runs `rearrange robustness`.
pub fn run(args: RobustnessArgs) -> anyhow::Result<()> {
    super::common::init_threads(args.threads)?;
    if !(1..=10_000).contains(&args.scenes) {
        bail!("--scenes {}: must lie in 1..=10000", args.scenes);
    }
    if !(64..=2048).contains(&args.size) {
        bail!("--size {}: must lie in 64..=2048", args.size);
    }
    let (arch, params, tags) = rearrange::nn::load_tagged(&args.model)
        .with_context(|| format!("cannot load the model {}", args.model.display()))?;
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("cannot create {}", args.out.display()))?;
    let env_cfg = EnvConfig::default();
    let view = super::common::model_camera(args.model.display(), &tags, args.camera)?;
    let camera = view.camera(&env_cfg.scenes.geometry);
    let run = |scenes: &[rearrange::sim::Scene], s: Scenario| {
        run_scenario(&arch, &params, view, &env_cfg, scenes, s)
    };

    let train2 = eval_scenes(
        args.seed,
        args.scenes,
        2,
        Distribution::Train,
        &env_cfg.scenes,
    );
    let reference = run(&train2, Scenario::Unperturbed)?;
    let test2 = eval_scenes(
        args.seed,
        args.scenes,
        2,
        Distribution::Test,
        &env_cfg.scenes,
    );
    let test_reference = run(&test2, Scenario::Unperturbed)?;

    println!(
        "scenario        scenes  perturbed  success          unperturbed      success|perturbed  distractor pushed"
    );
    let mut reports: Vec<ScenarioReport> = Vec::new();
    let mut all: Vec<(Scenario, Vec<Trace>, &[Trace])> = Vec::new();
    for s in Scenario::PERTURBATIONS {
        all.push((s, run(&train2, s)?, &reference));
    }
    for n in [3, 4] {
        let scenes = eval_scenes(
            args.seed,
            args.scenes,
            n,
            Distribution::Test,
            &env_cfg.scenes,
        );
        all.push((
            Scenario::Obstacles(n),
            run(&scenes, Scenario::Obstacles(n))?,
            &test_reference,
        ));
    }
    for (scenario, traces, reference) in &all {
        let r = report(*scenario, traces, reference);
        let pct = |k: usize, n: usize| 100.0 * k as f64 / n.max(1) as f64;
        println!(
            "{:<14}  {:>6}  {:>9}  {:>4} ({:>5.1} %)  {:>4} ({:>5.1} %)  {:>4} of {:<4}       {}",
            r.scenario,
            r.scenes,
            r.perturbed,
            r.successes,
            pct(r.successes, r.scenes),
            r.unperturbed_successes,
            pct(r.unperturbed_successes, reference.len()),
            r.successes_when_perturbed,
            r.perturbed,
            if *scenario == Scenario::Distractor {
                r.distractor_pushed.to_string()
            } else {
                "-".into()
            }
        );
        // The representative episode as a filmstrip and a GIF.
        let t = &traces[r.representative];
        let title = format!(
            "{} SCENE {}: {} AFTER {} STEPS{}",
            r.scenario,
            r.representative,
            outcome_name(t.outcome),
            t.actions.len(),
            t.perturbed_at
                .map_or(String::new(), |k| format!(", CHANGED AT T={k}"))
        )
        .replace('_', " ");
        let strip = episode_filmstrip(&t.states, camera, 10, &title)?;
        let png = args.out.join(format!("{}.png", r.scenario));
        strip
            .save_png(&png)
            .with_context(|| format!("cannot write {}", png.display()))?;
        let frames = episode_frames(&t.states, camera, args.size, &r.scenario.to_uppercase())?;
        let gif = args.out.join(format!("{}.gif", r.scenario));
        write_atomic(&gif, &encode_gif(&frames, 8)?)
            .with_context(|| format!("cannot write {}", gif.display()))?;
        reports.push(r);
    }
    println!(
        "(scenarios 1-5: 2-obstacle training-distribution scenes; obstacles-3/4: test scenes, next to 2-obstacle test scenes)"
    );
    let json = args.out.join("report.json");
    write_atomic(&json, serde_json::to_string_pretty(&reports)?.as_bytes())
        .with_context(|| format!("cannot write {}", json.display()))?;
    println!("wrote {}", args.out.display());
    Ok(())
}
