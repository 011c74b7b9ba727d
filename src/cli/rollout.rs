//! `rearrange rollout`: one greedy episode of a model, as an animated GIF (agent view beside a
//! top-down view with the tool's and object's paths) and a filmstrip PNG.
//!
//! ```text
//! rearrange rollout --model runs/seed-7/policy.safetensors --seed 3 --gif ep.gif --filmstrip ep.png
//! rearrange rollout --model policy.safetensors --scene scene.json --size 256
//! ```

use std::path::PathBuf;

use anyhow::{Context, bail};
use clap::Args;

use super::common::{Figures, show_episode};
use rearrange::sim::generate::{test_scene, train_scene};
use rearrange::sim::{EnvConfig, Scene};

/// Arguments of `rearrange rollout`.
#[derive(Debug, Args)]
pub struct RolloutArgs {
    /// The policy: a safetensors checkpoint.
    #[arg(long, value_name = "FILE")]
    pub model: PathBuf,
    /// Generate the scene from this seed (training distribution, or test with --obstacles).
    #[arg(
        long,
        value_name = "S",
        required_unless_present = "scene",
        conflicts_with = "scene"
    )]
    pub seed: Option<u64>,
    /// Obstacles of the generated scene: with it, the test distribution (random placement);
    /// without it, the training distribution (2 obstacles, one in the way).
    #[arg(long, value_name = "N", requires = "seed")]
    pub obstacles: Option<usize>,
    /// Run on this scene file instead.
    #[arg(long, value_name = "FILE")]
    pub scene: Option<PathBuf>,
    /// Write an animated GIF of the episode.
    #[arg(long, value_name = "FILE")]
    pub gif: Option<PathBuf>,
    /// Write a filmstrip PNG of the episode.
    #[arg(long, value_name = "FILE")]
    pub filmstrip: Option<PathBuf>,
    /// Side of each view in the GIF, pixels (64..=2048).
    #[arg(long, default_value_t = 256, value_name = "PX")]
    pub size: usize,
    /// The camera the model sees through (default: the one its checkpoint records, from
    /// config `task.camera`; oblique for checkpoints that record none).
    #[arg(long, value_enum)]
    pub camera: Option<super::common::CameraChoice>,
    /// Act on the mean of the network's outputs on the image and on the image mirrored
    /// left-right (as `eval --mirror`). Top-down camera only.
    #[arg(long)]
    pub mirror: bool,
}

/// Runs `rearrange rollout`.
pub fn run(args: RolloutArgs) -> anyhow::Result<()> {
    if !(64..=2048).contains(&args.size) {
        bail!("--size {}: must lie in 64..=2048", args.size);
    }
    let env_cfg = EnvConfig::default();
    let scene = match (&args.scene, args.seed) {
        (Some(path), _) => Scene::load(path)?,
        (None, Some(seed)) => match args.obstacles {
            Some(n) if n > 4 => bail!("--obstacles {n}: must lie in 0..=4"),
            Some(n) => test_scene(seed, n, &env_cfg.scenes),
            None => train_scene(seed, &env_cfg.scenes),
        },
        (None, None) => bail!("give --seed S or --scene FILE"),
    };
    let (arch, params, tags) = rearrange::nn::load_tagged(&args.model)
        .with_context(|| format!("cannot load the model {}", args.model.display()))?;
    let view = super::common::model_camera(args.model.display(), &tags, args.camera)?;
    if args.mirror {
        super::common::check_mirror(view)?;
    }
    let figures = Figures {
        gif: args.gif.as_deref(),
        filmstrip: args.filmstrip.as_deref(),
        size: args.size,
        view,
        mirror: args.mirror,
    };
    show_episode(&arch, params, &scene, &figures)?;
    Ok(())
}
