//! `rearrange demo`: the shipped trained model, without training. Evaluates it on a few test
//! scenes with 2, 3 and 4 obstacles (success rates with 95 % Wilson intervals), then shows one
//! episode as an animated GIF and a filmstrip PNG.
//!
//! ```text
//! rearrange demo                              # built-in model, 20 scenes per count, into demo/
//! rearrange demo --scenes 50 --out /tmp/demo --model runs/seed-7/policy.safetensors
//! ```
//!
//! The model (`fixtures/model/policy.safetensors`) is compiled into the binary, so the command
//! works from any directory. The table is the one of `rearrange eval`, the episode the one of
//! `rearrange rollout`: this command only chains them.

use std::path::{Path, PathBuf};

use anyhow::{Context, bail};
use clap::Args;

use rearrange::eval::{Distribution, EpisodeRecord, demo_episode, outcome_name, summarize};
use rearrange::nn::{Arch, METHOD_TAG, Tags};
use rearrange::sim::Scene;

use super::common::{Figures, show_episode};
use rearrange::eval::{EvalSet, TABLE_HEADER, evaluate_set, table_row};

/// The shipped model, compiled in: `fixtures/model/policy.safetensors`.
const BUILT_IN_MODEL: &[u8] = include_bytes!(concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/fixtures/model/policy.safetensors"
));

/// What errors and the output call the built-in model.
const BUILT_IN_NAME: &str = "<built-in fixtures/model/policy.safetensors>";

/// Obstacle counts of the evaluation (the paper's test sets).
const OBSTACLES: [usize; 3] = [2, 3, 4];

/// Allowed `--scenes`: a demo is a quick look; `rearrange eval` runs the paper's 300.
const SCENES: std::ops::RangeInclusive<usize> = 1..=1000;

/// Side of each view in the GIF, pixels (as `rollout`'s default).
const GIF_SIZE: usize = 256;

/// Arguments of `rearrange demo`.
#[derive(Debug, Args)]
pub struct DemoArgs {
    /// Directory for the figures (created if missing): episode.gif and episode.png.
    #[arg(long, default_value = "demo", value_name = "DIR")]
    pub out: PathBuf,
    /// Test scenes per obstacle count (2, 3 and 4 obstacles), 1..=1000.
    #[arg(long, default_value_t = 20, value_name = "N")]
    pub scenes: usize,
    /// Show this safetensors checkpoint instead of the built-in model.
    #[arg(long, value_name = "FILE")]
    pub model: Option<PathBuf>,
    /// Evaluation seed (as `rearrange eval --seed`; disjoint from every training scene).
    #[arg(long, default_value_t = 0, value_name = "S")]
    pub seed: u64,
    /// Act on the mean of the network's outputs on the image and on the image mirrored
    /// left-right (as `eval --mirror`; twice the cost per action). Top-down models only.
    #[arg(long)]
    pub mirror: bool,
}

/// Runs `rearrange demo`.
pub fn run(args: DemoArgs) -> anyhow::Result<()> {
    if !SCENES.contains(&args.scenes) {
        bail!(
            "--scenes {}: must lie in {}..={} (use `rearrange eval` for more)",
            args.scenes,
            SCENES.start(),
            SCENES.end()
        );
    }
    let (name, (arch, params, tags)) = load_model(args.model.as_deref())?;
    // The camera the model was trained through, as its checkpoint records.
    let camera = super::common::model_camera(&name, &tags, None)?;
    if args.mirror {
        super::common::check_mirror(camera)?;
    }
    // Fail on a bad --out before spending time on the evaluation.
    create_out_dir(&args.out)?;
    println!("model:  {name} ({} parameters)", params.len());
    println!("method: {}", method_line(&tags));
    println!(
        "scenes: {} per obstacle count, test distribution, eval seed {}",
        args.scenes, args.seed
    );
    if args.mirror {
        println!("policy: the mean of the network's outputs on the image and on its mirror image");
    }
    println!();

    // --- The table of `rearrange eval` ---
    let mut sets: Vec<(Vec<Scene>, Vec<EpisodeRecord>)> = Vec::new();
    println!("{TABLE_HEADER}");
    for n in OBSTACLES {
        let set = EvalSet {
            seed: args.seed,
            scenes: args.scenes,
            obstacles: n,
            distribution: Distribution::Test,
            camera,
            mirror: args.mirror,
            epsilon: 0.0,
            avoid_repeats: false,
        };
        let (scenes, records) = evaluate_set(&arch, &[&params], &set, false)?;
        println!("{}", table_row(&summarize(n, &records)));
        sets.push((scenes, records));
    }
    println!();

    // --- One episode of `rearrange rollout` ---
    let records: Vec<&[EpisodeRecord]> = sets.iter().map(|(_, r)| r.as_slice()).collect();
    let (set, index, why) = demo_episode(&records);
    let (scene, record) = (&sets[set].0[index], &sets[set].1[index]);
    println!(
        "episode: {} obstacles, scene {index} ({why})",
        record.obstacles
    );
    let (gif, filmstrip) = (args.out.join("episode.gif"), args.out.join("episode.png"));
    let figures = Figures {
        gif: Some(&gif),
        filmstrip: Some(&filmstrip),
        size: GIF_SIZE,
        view: camera,
        mirror: args.mirror,
    };
    let trace = show_episode(&arch, params, scene, &figures)?;
    // Episodes are pure functions of scene and parameters: the replay must be the evaluated one.
    if trace.outcome != record.outcome || trace.actions.len() != record.steps as usize {
        bail!(
            "internal error: the replayed episode ({}, {} steps) differs from the evaluated one \
             ({}, {} steps); please report this",
            outcome_name(trace.outcome),
            trace.actions.len(),
            outcome_name(record.outcome),
            record.steps
        );
    }
    println!();
    println!("wrote {} and {}", gif.display(), filmstrip.display());
    Ok(())
}

/// What the demo says of the learner that trained a model, from its checkpoint's
/// [`METHOD_TAG`].
fn method_line(tags: &Tags) -> String {
    match tags.get(METHOD_TAG).map(String::as_str) {
        Some(rearrange::dqn::METHOD) => {
            "dqn, deep Q-learning from the camera image and rewards (`train --method dqn`)".into()
        }
        Some(rearrange::imitate::METHOD) => "dagger, imitation of the full-state planner \
             (`train --method dagger`), not reinforcement learning"
            .into(),
        Some(other) => format!("{other} (as the checkpoint names it)"),
        None => "not recorded (the checkpoint has no `method` tag)".into(),
    }
}

/// A checkpoint's architecture, parameters and tags (`nn::load_tagged`).
type Checkpoint = (Arch, Vec<f32>, Tags);

/// The model to show and its name: `--model FILE`, or the built-in one.
fn load_model(model: Option<&Path>) -> anyhow::Result<(String, Checkpoint)> {
    match model {
        Some(path) => {
            let loaded = rearrange::nn::load_tagged(path)
                .with_context(|| format!("--model {}: cannot load the model", path.display()))?;
            Ok((path.display().to_string(), loaded))
        }
        None => {
            let loaded = rearrange::nn::load_tagged_bytes(Path::new(BUILT_IN_NAME), BUILT_IN_MODEL)
                .context("the built-in model is broken; rebuild with a valid fixtures/model/policy.safetensors")?;
            Ok((BUILT_IN_NAME.to_string(), loaded))
        }
    }
}

/// Creates `--out` (and its parents) unless it is already a directory.
fn create_out_dir(out: &Path) -> anyhow::Result<()> {
    if out.exists() && !out.is_dir() {
        bail!("--out {}: exists and is not a directory", out.display());
    }
    std::fs::create_dir_all(out)
        .with_context(|| format!("--out {}: cannot create the directory", out.display()))
}
