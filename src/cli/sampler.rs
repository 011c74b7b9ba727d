//! `rearrange sampler`: the informed-sampling probabilities (paper Sec. IV-C) of a scene at the
//! tool position or a given point, with the σ, α, β used, as JSON on stdout; with `--plot`, the
//! paper's Fig. 4 as a PNG.

use anyhow::{Context, Result, bail};
use clap::Args;
use rearrange::dqn::sampler::InformedSampler;
use rearrange::dqn::{ConfigFile, TrainConfig};
use rearrange::report::plots::sampler_figure;
use rearrange::sim::{Scene, ScenePhysics, SimState};
use serde::Serialize;
use std::path::PathBuf;

/// Print the informed action sampling probabilities of a scene as JSON.
#[derive(Debug, Args)]
pub struct SamplerArgs {
    /// Scene file: a JSON `SimState` (tool, object, target, obstacles, distractor, geometry;
    /// cm, surface frame).
    #[arg(long)]
    pub scene: PathBuf,
    /// Evaluate at this point "X,Y" (cm) instead of the tool position.
    #[arg(long, value_name = "X,Y")]
    pub at: Option<String>,
    /// Training config whose `[sampler]` section gives σ, α, β (default: the built-in defaults).
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Draw the paper's Fig. 4 to this PNG: the potential field, P(a|p) arrows on a 5 cm grid,
    /// and 20 uniform (red) and 20 informed (blue) random walks from the scene's start with
    /// their collision counts.
    #[arg(long, value_name = "FILE.png")]
    pub plot: Option<PathBuf>,
    /// Random walks of each kind in the plot.
    #[arg(long, default_value_t = 20, value_name = "N", requires = "plot")]
    pub walks: usize,
    /// Seed of the walks' random actions.
    #[arg(long, default_value_t = 0, value_name = "S", requires = "plot")]
    pub walk_seed: u64,
    /// Side of the plot, pixels.
    #[arg(long, default_value_t = 512, value_name = "PX", requires = "plot")]
    pub size: usize,
}

#[derive(Serialize)]
struct Report {
    point: [f32; 2],
    sigma: f64,
    alpha: f64,
    beta: f64,
    obstacles: usize,
    /// U(p), cm⁻².
    potential: f64,
    /// Δ(a, p) for actions 1..=5, cm⁻¹.
    delta: [f64; 5],
    /// P(a | p) for actions 1..=5.
    probabilities: [f64; 5],
}

/// Parses "X,Y" into a finite point.
fn parse_point(text: &str) -> Result<glam::Vec2> {
    let parts: Vec<&str> = text.split(',').map(str::trim).collect();
    if parts.len() != 2 {
        bail!("--at {text:?}: expected two numbers \"X,Y\" in cm");
    }
    let mut xy = [0.0f32; 2];
    for (v, p) in xy.iter_mut().zip(&parts) {
        *v = p
            .parse()
            .with_context(|| format!("--at {text:?}: {p:?} is not a number"))?;
        if !v.is_finite() {
            bail!("--at {text:?}: coordinates must be finite");
        }
    }
    Ok(glam::Vec2::from_array(xy))
}

/// The scene whose initial state is `s` (default physics).
fn scene_of(s: &SimState) -> Scene {
    Scene::from_state(s, ScenePhysics::default())
}

/// Runs the subcommand.
pub fn run(args: SamplerArgs) -> Result<()> {
    let config = match &args.config {
        Some(path) => {
            TrainConfig::load(path).with_context(|| format!("config {}", path.display()))?
        }
        None => TrainConfig::default(),
    };
    let text = std::fs::read_to_string(&args.scene)
        .with_context(|| format!("cannot read scene file {}", args.scene.display()))?;
    // A scene file as `rearrange scene` writes it, or a plain SimState.
    let full_scene = Scene::from_json(&text).ok();
    let scene: SimState = match &full_scene {
        Some(s) => s.initial_state(),
        None => serde_json::from_str(&text).with_context(|| {
            format!(
                "scene file {} is neither a scene (rearrange scene) nor a JSON SimState",
                args.scene.display()
            )
        })?,
    };
    let point = match &args.at {
        Some(at) => parse_point(at)?,
        None => scene.tool,
    };
    let sampler = InformedSampler::from_config(&config.sampler);
    if let Some(path) = &args.plot {
        if !(1..=1000).contains(&args.walks) {
            bail!("--walks {}: must lie in 1..=1000", args.walks);
        }
        if !(128..=4096).contains(&args.size) {
            bail!("--size {}: must lie in 128..=4096", args.size);
        }
        let full = match full_scene {
            Some(s) => s,
            None => scene_of(&scene),
        };
        full.validate()
            .with_context(|| format!("scene file {}", args.scene.display()))?;
        let fig = sampler_figure(&full, &sampler, args.walks, args.walk_seed, args.size)?;
        fig.image
            .save_png(path)
            .with_context(|| format!("cannot write {}", path.display()))?;
        println!(
            "wrote {}: uniform walks {}/{} collide, informed walks {}/{} collide",
            path.display(),
            fig.uniform_collisions,
            fig.walks,
            fig.informed_collisions,
            fig.walks
        );
        return Ok(());
    }
    let report = Report {
        point: point.to_array(),
        sigma: sampler.sigma,
        alpha: sampler.skew,
        beta: sampler.beta,
        obstacles: scene.obstacles.len(),
        potential: sampler.potential(&scene.obstacles, point),
        delta: sampler.deltas(&scene.obstacles, point),
        probabilities: sampler.probabilities(&scene.obstacles, point),
    };
    println!("{}", serde_json::to_string_pretty(&report)?);
    Ok(())
}
