//! Argument structs, their validation into library configs, and one module per subcommand.
//!
//! The library returns typed errors; here they get `anyhow` context (the file, the value) and
//! travel up to `main`, which prints them once.

pub mod render;

use clap::{Parser, Subcommand};

pub mod sampler;
pub mod scene;

/// Learn nonprehensile rearrangement from pixels: push a blue cube to a green target around red
/// obstacles, seeing only a 128×128 camera image (Yuan et al., ICRA 2018), on the CPU.
#[derive(Debug, Parser)]
#[command(name = "rearrange", version, about, long_about = None)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Command,
}

#[derive(Debug, Subcommand)]
pub enum Command {
    /// Write a generated scene as JSON, or check a scene file.
    Scene(scene::SceneArgs),
    /// Draw a scene to a PNG with the observation camera (or from above).
    Render(render::RenderArgs),
    /// Informed action sampling probabilities of a scene, as JSON (paper Sec. IV-C).
    Sampler(sampler::SamplerArgs),
}

/// Runs one parsed command line.
pub fn run(cli: Cli) -> anyhow::Result<()> {
    match cli.command {
        Command::Scene(args) => scene::run(args),
        Command::Render(args) => render::run(args),
        Command::Sampler(args) => sampler::run(args),
    }
}
