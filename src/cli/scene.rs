//! `rearrange scene`: write a generated scene as JSON, or check a scene file.
//!
//! ```text
//! rearrange scene --seed 7                                   # a training scene on stdout
//! rearrange scene --seed 7 --distribution test --obstacles 4 --out scene.json
//! rearrange scene --check scene.json                         # exit 0 and a one-line summary
//! ```

use anyhow::{Context, bail};
use clap::Args;
pub use rearrange::sim::generate::Distribution;
use rearrange::sim::{Scene, reward};
use rearrange::util::write_atomic;
use std::path::PathBuf;

/// Largest `--obstacles`.
use super::common::{MAX_CLI_OBSTACLES, generated};

/// Arguments of `rearrange scene`.
#[derive(Debug, Args)]
pub struct SceneArgs {
    /// Seed of the scene generator (same seed, same scene, on every machine).
    #[arg(long, required_unless_present = "check")]
    pub seed: Option<u64>,
    /// Number of obstacles [default: 2]; at least 1 for the training distribution.
    #[arg(long, value_parser = clap::value_parser!(u64).range(0..=MAX_CLI_OBSTACLES))]
    pub obstacles: Option<u64>,
    /// Scene distribution.
    #[arg(long, value_enum, default_value_t = Distribution::Train)]
    pub distribution: Distribution,
    /// Write the scene to this file (atomically) instead of stdout.
    #[arg(long, value_name = "FILE")]
    pub out: Option<PathBuf>,
    /// Validate this scene file instead of generating one: prints a one-line summary, or the
    /// error and exits non-zero.
    #[arg(long, value_name = "FILE", conflicts_with_all = ["seed", "obstacles", "distribution", "out"])]
    pub check: Option<PathBuf>,
}

/// Runs `rearrange scene`.
pub fn run(args: SceneArgs) -> anyhow::Result<()> {
    if let Some(path) = &args.check {
        let scene = Scene::load(path)?;
        println!("{}: ok: {}", path.display(), summary(&scene));
        return Ok(());
    }
    let Some(seed) = args.seed else {
        bail!("--seed is required unless --check is given");
    };
    let scene = generated(seed, args.obstacles, args.distribution)?;
    let mut json = scene.to_json();
    json.push('\n');
    match &args.out {
        Some(path) => write_atomic(path, json.as_bytes())
            .with_context(|| format!("cannot write scene file {}", path.display()))?,
        None => print!("{json}"),
    }
    Ok(())
}

/// One line describing a valid scene.
fn summary(s: &Scene) -> String {
    let distractor = if s.distractor.is_some() {
        "a distractor"
    } else {
        "no distractor"
    };
    format!(
        "{}×{} cm surface, {} obstacle(s), {distractor}; tool ({:.2}, {:.2}), object ({:.2}, {:.2}) → target ({:.2}, {:.2}), {:.2} cm apart; table friction {}",
        s.surface.x,
        s.surface.y,
        s.obstacles.len(),
        s.tool.x,
        s.tool.y,
        s.object.pos.x,
        s.object.pos.y,
        s.target.x,
        s.target.y,
        reward::dist(s.object.pos, s.target),
        s.physics.table_friction,
    )
}
