//! Argument structs, their validation into library configs, and one module per subcommand.
//!
//! The library returns typed errors; here they get `anyhow` context (the file, the value) and
//! travel up to `main`, which prints them once.

pub mod ablation;
pub mod act;
pub mod average;
pub mod common;
pub mod demo;
pub mod eval;
pub mod explore;
pub mod imitate;
pub mod plan;
pub mod play;
pub mod plot;
pub mod pool;
pub mod render;
pub mod report;
pub mod robustness;
pub mod rollout;

use clap::{Parser, Subcommand};

pub mod sampler;
pub mod scene;
pub mod summary;
pub mod train;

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
    /// Train into a run directory: by default ours, deep Q-learning from the image without an
    /// expert (`--method rl`, 8,000 episodes); `--method dqn` is the paper's Algorithm 1 and
    /// `--method dagger` our imitation of the planner (about an hour on 2 cores).
    Train(train::TrainArgs),
    /// Ours, beyond the paper: DAgger with the planner as the expert (the network drives, the
    /// planner labels the states it reaches), into a run directory.
    Imitate(imitate::ImitateArgs),
    /// Evaluate a trained policy on fixed scene sets with 2, 3 and 4 obstacles.
    Eval(eval::EvalArgs),
    /// Q-values and greedy action of a trained policy for one camera image (JSON).
    Act(act::ActArgs),
    /// One checkpoint with the mean parameters of several (e.g. a run's last iterations).
    Average(average::AverageArgs),
    /// Write a generated scene as JSON, or check a scene file.
    Scene(scene::SceneArgs),
    /// Draw a scene to a PNG with the observation camera (or from above).
    Render(render::RenderArgs),
    /// Informed action sampling probabilities of a scene, as JSON (paper Sec. IV-C).
    Sampler(sampler::SamplerArgs),
    /// Full-knowledge planner baseline: best-first search over simulator states.
    Plan(plan::PlanArgs),
    /// One episode of a model as an animated GIF and a filmstrip, with the paths from above.
    Rollout(rollout::RolloutArgs),
    /// The paper's robustness scenarios (Sec. V-F) next to the unperturbed success rate.
    Robustness(robustness::RobustnessArgs),
    /// The paper's Fig. 5 (a-d) from run directories, as PNGs.
    Plot(plot::PlotArgs),
    /// Play the task in the terminal with the agent's view (human baseline, paper Fig. 5c).
    Play(play::PlayArgs),
    /// Success over several evaluation sets of one policy (e.g. the test set and fresh sets),
    /// from their `eval --json` files: pooled per obstacle count, with 95 % intervals.
    Pool(pool::PoolArgs),
    /// The table of training runs as they stand (any lengths): buffer share, successes, final
    /// success rates, minibatch steps and time per run, and per configuration.
    Summary(summary::SummaryArgs),
    /// A results table written from committed `eval --json` reports, on stdout or into a Markdown file's marked block
    Report(report::ReportArgs),
    /// The paper's ablation (Sec. V-D): 3 configurations x seeds, resumable, then eval + plots.
    Ablation(ablation::AblationArgs),
    /// Pure-exploration success on a scene distribution, uniform and informed, with 95 % intervals.
    Explore(explore::ExploreArgs),
    /// The shipped trained model, without training: success on a few test scenes with 2, 3
    /// and 4 obstacles, and one episode as an animated GIF and a filmstrip.
    Demo(demo::DemoArgs),
}

/// Runs one parsed command line.
pub fn run(cli: Cli) -> anyhow::Result<()> {
    match cli.command {
        Command::Train(args) => train::run(args),
        Command::Imitate(args) => imitate::run(args),
        Command::Eval(args) => eval::run(args),
        Command::Act(args) => act::run(args),
        Command::Average(args) => average::run(args),
        Command::Scene(args) => scene::run(args),
        Command::Render(args) => render::run(args),
        Command::Sampler(args) => sampler::run(args),
        Command::Plan(args) => plan::run(args),
        Command::Rollout(args) => rollout::run(args),
        Command::Robustness(args) => robustness::run(args),
        Command::Plot(args) => plot::run(args),
        Command::Play(args) => play::run(args),
        Command::Pool(args) => pool::run(args),
        Command::Summary(args) => summary::run(args),
        Command::Report(args) => report::run(args),
        Command::Ablation(args) => ablation::run(args),
        Command::Demo(args) => demo::run(args),
        Command::Explore(args) => explore::run(args),
    }
}
