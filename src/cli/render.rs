//! `rearrange render`: draws one scene to a PNG with the observation camera (or from above).
//!
//! The scene comes from a [`SourceArgs`]: a generated scene (`--seed S [--obstacles N]
//! [--distribution train|test]`), a scene file (`--scene FILE.json`) or a serialized
//! [`SimState`] (`--state FILE.json`); [`load_state`] is the one place that turns a source into
//! a `SimState`.

use std::path::{Path, PathBuf};

use anyhow::{Context, bail};
use clap::Args;

use super::common::CameraChoice;
use rearrange::render::{Image, MAX_SUPERSAMPLE, Renderer};
use rearrange::sim::{Scene, SimState};

use super::common::generated;
use rearrange::sim::generate::Distribution;

/// Allowed `--size` range, pixels.
pub const SIZES: std::ops::RangeInclusive<usize> = 16..=2048;

/// Arguments of `rearrange render`.
#[derive(Debug, Args)]
pub struct RenderArgs {
    #[command(flatten)]
    pub source: SourceArgs,
    /// PNG file to write (atomically).
    #[arg(long, value_name = "FILE.png")]
    pub out: PathBuf,
    /// Width and height of the image, pixels (16..=2048). The observation is 128; 512 gives a
    /// human-sized view of the same camera.
    #[arg(long, default_value_t = 128, value_name = "PX")]
    pub size: usize,
    /// Which camera: the agent's oblique view, or orthographic from straight above.
    #[arg(long, value_enum, default_value_t = CameraChoice::Oblique)]
    pub camera: CameraChoice,
    /// With --seed: number of obstacles [default: 2].
    #[arg(long, requires = "seed", value_parser = clap::value_parser!(u64).range(0..=8))]
    pub obstacles: Option<u64>,
    /// With --seed: the scene distribution.
    #[arg(long, value_enum, requires = "seed", default_value_t = Distribution::Train)]
    pub distribution: Distribution,
    /// Supersampling factor for anti-aliasing (1 = off, as the agent sees it; at most 4).
    #[arg(long, default_value_t = 1, value_name = "N")]
    pub supersample: usize,
}

/// Where the scene comes from (exactly one).
#[derive(Debug, Args)]
#[group(required = true, multiple = false)]
pub struct SourceArgs {
    /// A generated scene: the seed of the scene generator.
    #[arg(long, value_name = "S")]
    pub seed: Option<u64>,
    /// A scene file (JSON, as written by `rearrange scene`).
    #[arg(long, value_name = "FILE.json")]
    pub scene: Option<PathBuf>,
    /// A serialized `SimState` (JSON, cm, surface frame).
    #[arg(long, value_name = "FILE.json")]
    pub state: Option<PathBuf>,
}

/// Runs `rearrange render`.
pub fn run(args: RenderArgs) -> anyhow::Result<()> {
    if !SIZES.contains(&args.size) {
        bail!(
            "--size {}: must lie in {}..={} pixels",
            args.size,
            SIZES.start(),
            SIZES.end()
        );
    }
    if !(1..=MAX_SUPERSAMPLE).contains(&args.supersample) {
        bail!(
            "--supersample {}: must lie in 1..={MAX_SUPERSAMPLE}",
            args.supersample
        );
    }
    let state = load_state(&args)?;
    let camera = args.camera.view().camera(&state.geometry);
    let mut renderer = Renderer::try_new(camera, args.size, args.size, args.supersample)?;
    let mut image = Image::new(args.size, args.size);
    renderer.render(&state, &mut image);
    image
        .save_png(&args.out)
        .with_context(|| format!("writing --out {}", args.out.display()))?;
    Ok(())
}

/// Turns the scene source into a state: the one place that knows the sources.
fn load_state(args: &RenderArgs) -> anyhow::Result<SimState> {
    let source = &args.source;
    if let Some(seed) = source.seed {
        return Ok(generated(seed, args.obstacles, args.distribution)?.initial_state());
    }
    if let Some(path) = &source.scene {
        return Ok(Scene::load(path)?.initial_state());
    }
    match &source.state {
        Some(path) => read_state(path),
        None => {
            bail!("give the scene to draw with --seed S, --scene FILE.json or --state FILE.json")
        }
    }
}

/// Reads and checks a JSON `SimState`.
fn read_state(path: &Path) -> anyhow::Result<SimState> {
    let text = std::fs::read_to_string(path)
        .with_context(|| format!("reading --state {}", path.display()))?;
    let state: SimState = serde_json::from_str(&text)
        .with_context(|| format!("parsing --state {} as a SimState", path.display()))?;
    check_geometry(&state).with_context(|| format!("--state {}", path.display()))?;
    Ok(state)
}

/// Sizes must be positive (and every value finite, which JSON guarantees).
fn check_geometry(state: &SimState) -> anyhow::Result<()> {
    let g = &state.geometry;
    let fields = [
        ("geometry.surface[0]", g.surface.x),
        ("geometry.surface[1]", g.surface.y),
        ("geometry.tool_radius", g.tool_radius),
        ("geometry.cube_size", g.cube_size),
        ("geometry.target_size", g.target_size),
    ];
    for (name, v) in fields {
        if !(v > 0.0 && v.is_finite()) {
            bail!("field {name} = {v}: must be a positive number of cm");
        }
    }
    Ok(())
}
