//! Helpers the subcommands share: the worker threads, Ctrl-C, the camera a model sees through,
//! the progress lines of imitation runs, a generated scene, one greedy episode shown with its
//! figures, and the paper's Fig. 5 written from run directories. No subcommand's file imports
//! another's; what two of them need lives here.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

use anyhow::{Context, bail};
use clap::ValueEnum;
use indicatif::{ProgressBar, ProgressStyle};

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

use rearrange::eval::robustness::{Scenario, Trace, run_traced};
use rearrange::eval::{GreedyPolicy, outcome_name};
use rearrange::imitate::{self, Event, ImitateConfig};
use rearrange::nn::Arch;
use rearrange::report::figures::{encode_gif, episode_filmstrip, episode_frames};
use rearrange::report::plots::{Group, fig5};
use rearrange::report::runs::{
    human_mean_steps, load_run, planner_mean_length, read_eval_json, read_eval_series, tell_apart,
};
use rearrange::sim::generate::{self, Distribution, GenConfig};
use rearrange::sim::{Env, EnvConfig, Scene};
use rearrange::util::write_atomic;

/// Builds the global rayon pool with `threads` workers (default: all cores).
pub fn init_threads(threads: Option<usize>) -> anyhow::Result<()> {
    if let Some(n) = threads {
        if !(1..=256).contains(&n) {
            bail!("--threads {n}: must lie in 1..=256");
        }
        rayon::ThreadPoolBuilder::new()
            .num_threads(n)
            .build_global()
            .context("cannot start the thread pool")?;
    }
    Ok(())
}

/// The worker-thread count of the global pool in words: `1 thread`, `2 threads`.
pub fn threads_in_words() -> String {
    match rayon::current_num_threads() {
        1 => "1 thread".to_string(),
        n => format!("{n} threads"),
    }
}

/// A flag raised by the first Ctrl-C, which prints `Ctrl-C: {first} (Ctrl-C again to abort)`;
/// a second Ctrl-C prints `second Ctrl-C: {second}` and exits with status 130.
pub fn stop_on_ctrl_c(
    first: &'static str,
    second: &'static str,
) -> anyhow::Result<Arc<AtomicBool>> {
    let stop = Arc::new(AtomicBool::new(false));
    let flag = stop.clone();
    ctrlc::set_handler(move || {
        if flag.swap(true, Ordering::SeqCst) {
            eprintln!("\nsecond Ctrl-C: {second}");
            std::process::exit(130);
        }
        eprintln!("\nCtrl-C: {first} (Ctrl-C again to abort)");
    })
    .context("cannot install the Ctrl-C handler")?;
    Ok(stop)
}

/// The camera choices of `--camera`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum CameraChoice {
    /// The default observation camera beside the robot (perspective).
    Oblique,
    /// Orthographic, straight above the work surface.
    TopDown,
}

impl CameraChoice {
    /// The library's name of this view.
    pub fn view(self) -> rearrange::pixels::CameraView {
        match self {
            CameraChoice::Oblique => rearrange::pixels::CameraView::Oblique,
            CameraChoice::TopDown => rearrange::pixels::CameraView::TopDown,
        }
    }
}

/// The camera the policy of the checkpoint `model` (named so in messages) sees through: the one
/// its `tags` record (`nn::load_tagged`; the `camera` tag, oblique when there is none), or
/// `flag` (a `--camera` given on the command line), which wins with a warning when it differs.
pub fn model_camera(
    model: impl std::fmt::Display,
    tags: &rearrange::nn::Tags,
    flag: Option<CameraChoice>,
) -> anyhow::Result<rearrange::pixels::CameraView> {
    let recorded = rearrange::pixels::CameraView::from_tags(tags)
        .map_err(|e| anyhow::anyhow!("{model}: {e}"))?;
    let Some(flag) = flag else {
        return Ok(recorded);
    };
    if flag.view() != recorded {
        eprintln!(
            "warning: {model} was trained through the {} camera; seeing it through the {} camera, as --camera asks",
            recorded.name(),
            flag.view().name()
        );
    }
    Ok(flag.view())
}

/// Refuses `--mirror` for a camera whose mirrored image is not the image of the mirrored
/// scene.
pub fn check_mirror(camera: rearrange::pixels::CameraView) -> anyhow::Result<()> {
    if camera != rearrange::pixels::CameraView::TopDown {
        bail!(
            "--mirror needs the top-down camera (--camera top-down); this model sees through \
             the {} camera, which stands to the robot's left, so its mirrored image is not the \
             image of the mirrored scene",
            camera.name()
        );
    }
    Ok(())
}

/// The table of a run's iterations, on stdout.
pub fn print_rows(rows: &[imitate::IterationRow]) {
    println!(
        "iteration  data (on-policy)  rollout success  solvable  agree  fatal  loss  batch acc  seconds"
    );
    for r in rows {
        let pct = |a: u64, b: u64| {
            if b == 0 {
                "-".to_string()
            } else {
                format!("{:.1} %", 100.0 * a as f64 / b as f64)
            }
        };
        println!(
            "{:>9}  {:>7} ({:>6})  {:>15}  {:>8}  {:>5}  {:>5}  {:.3}  {:.1} %  {:.0}",
            r.iteration,
            r.data,
            r.on_policy_data,
            format!("{}/{}", r.rollout_successes, r.rollouts),
            pct(r.solvable, r.asked),
            pct(r.agree, r.solvable),
            pct(r.fatal_chosen, r.asked),
            r.loss,
            100.0 * r.batch_accuracy,
            r.seconds
        );
    }
}

/// Progress: a bar per phase on a terminal; otherwise a line per phase and one a minute.
#[derive(Default)]
pub struct Lines {
    /// The current phase's bar, on a terminal.
    pub bar: Option<ProgressBar>,
    name: &'static str,
    done: u64,
    total: u64,
    last_line: Option<Instant>,
}

impl Lines {
    /// Shows one event; `terminal`: stderr is a terminal.
    pub fn on(&mut self, e: Event, terminal: bool) {
        match e {
            Event::Phase { name, total } => {
                if let Some(b) = self.bar.take() {
                    b.finish_and_clear();
                }
                (self.name, self.done, self.total) = (name, 0, total);
                if terminal {
                    let b = ProgressBar::new(total);
                    b.set_style(
                        ProgressStyle::with_template(&format!(
                            "{{bar:30}} {{pos}}/{{len}} {name}  [{{elapsed_precise}}, ETA {{eta}}]"
                        ))
                        .expect("valid template"),
                    );
                    self.bar = Some(b);
                } else {
                    eprintln!("{name}: {total}");
                    self.last_line = Some(Instant::now());
                }
            }
            Event::Tick => {
                self.done += 1;
                if let Some(b) = self.bar.as_ref() {
                    b.inc(1);
                } else if self.last_line.is_some_and(|t| t.elapsed().as_secs() >= 60) {
                    eprintln!("{}: {}/{}", self.name, self.done, self.total);
                    self.last_line = Some(Instant::now());
                }
            }
        }
    }
}

/// The expert's clearance margin as the progress lines name it ("expert clearance 1 cm
/// (penalty 2)"), or `None` for the plain expert (no margin).
pub fn expert_clearance(config: &ImitateConfig) -> Option<String> {
    (config.planner_clearance > 0.0).then(|| {
        format!(
            "expert clearance {} cm (penalty {})",
            config.planner_clearance, config.planner_clearance_penalty
        )
    })
}

/// The largest `--obstacles` of `scene` and `render`.
pub const MAX_CLI_OBSTACLES: u64 = 8;

/// The generated scene of `seed` with `obstacles` obstacles (default 2) from `distribution`.
pub fn generated(
    seed: u64,
    obstacles: Option<u64>,
    distribution: Distribution,
) -> anyhow::Result<Scene> {
    let n = obstacles.unwrap_or(2) as usize;
    if distribution == Distribution::Train && n == 0 {
        bail!(
            "--obstacles 0: training scenes need at least 1 obstacle (allowed 1..={MAX_CLI_OBSTACLES})"
        );
    }
    Ok(generate::try_scene(
        distribution,
        seed,
        n,
        &GenConfig::default(),
    )?)
}

/// Where [`show_episode`] draws an episode.
pub struct Figures<'a> {
    /// Animated GIF: the agent's view beside the top-down view with the paths so far.
    pub gif: Option<&'a Path>,
    /// Filmstrip PNG: the agent's view at up to 10 steps, then the top-down view with the paths.
    pub filmstrip: Option<&'a Path>,
    /// Side of each view in the GIF, pixels (64..=2048).
    pub size: usize,
    /// The camera the policy sees through, drawn as the agent's view.
    pub view: rearrange::pixels::CameraView,
    /// Whether the policy also sees the mirrored image ([`GreedyPolicy::mirrored`]).
    pub mirror: bool,
}

/// Runs one greedy episode of the network `arch`/`params` from `scene` (unperturbed), prints
/// its outcome, length and actions, and writes the figures asked for (atomically), printing
/// where they went. Returns the trace.
pub fn show_episode(
    arch: &Arch,
    params: Vec<f32>,
    scene: &Scene,
    figures: &Figures,
) -> anyhow::Result<Trace> {
    let env_cfg = EnvConfig::default();
    let geometry = env_cfg.scenes.geometry;
    let camera = figures.view.camera(&geometry);
    let mut policy =
        GreedyPolicy::new(arch, params, figures.view, &geometry)?.mirrored(figures.mirror);
    let mut env = Env::new(env_cfg);
    let trace = run_traced(&mut policy, &mut env, scene, Scenario::Unperturbed)?;
    let actions: Vec<String> = trace.actions.iter().map(|a| a.to_string()).collect();
    println!("outcome: {}", outcome_name(trace.outcome));
    println!("steps:   {}", trace.actions.len());
    println!("actions: {}", actions.join(" "));
    let caption = format!(
        "{} AFTER {} STEPS",
        outcome_name(trace.outcome),
        trace.actions.len()
    )
    .replace('_', " ");
    if let Some(path) = figures.gif {
        let frames = episode_frames(&trace.states, camera, figures.size, &caption)?;
        let bytes = encode_gif(&frames, 8)?;
        write_atomic(path, &bytes).with_context(|| format!("cannot write {}", path.display()))?;
        println!("gif:     {} ({} frames)", path.display(), frames.len());
    }
    if let Some(path) = figures.filmstrip {
        let strip = episode_filmstrip(&trace.states, camera, 10, &caption)?;
        strip
            .save_png(path)
            .with_context(|| format!("cannot write {}", path.display()))?;
        println!(
            "filmstrip: {} ({}x{})",
            path.display(),
            strip.width,
            strip.height
        );
    }
    Ok(trace)
}

/// What [`write_fig5`] draws, from which runs, and where.
pub struct Fig5<'a> {
    /// Run directories of `train --method dqn`.
    pub runs: &'a [PathBuf],
    /// Output directory for fig5a.png .. fig5d.png.
    pub out: &'a Path,
    /// Human play records: a line in (c) at their mean actions per success.
    pub human: Option<&'a Path>,
    /// Planner results (`plan --json`): a line in (c) at the mean plan length.
    pub planner: Option<&'a Path>,
    /// (b) and (c) from each run's `eval --json` reports named by this pattern
    /// ([`read_eval_series`]) instead of its `eval.csv`.
    pub evals: Option<&'a str>,
    /// (d) from this `eval --json` report of each run instead of its `final-eval.json`.
    pub final_eval: Option<&'a str>,
    /// Width of each figure, pixels.
    pub width: usize,
    /// Height of each figure, pixels.
    pub height: usize,
}

/// Draws the paper's Fig. 5 from run directories as fig5a.png .. fig5d.png (`plot`,
/// `ablation`): runs whose configs differ only in seed and episodes are one configuration.
pub fn write_fig5(args: &Fig5) -> anyhow::Result<()> {
    if !(200..=4000).contains(&args.width) || !(150..=4000).contains(&args.height) {
        bail!(
            "--width/--height {}x{}: must lie in 200..=4000 x 150..=4000",
            args.width,
            args.height
        );
    }
    let mut runs = Vec::with_capacity(args.runs.len());
    for dir in args.runs {
        let mut run = load_run(dir)?;
        if let Some(pattern) = args.evals {
            run.eval = read_eval_series(dir, pattern)?;
            let episodes: BTreeSet<u32> = run.eval.iter().map(|r| r.episode).collect();
            println!(
                "{}: {} evaluations ({pattern}), episodes {}",
                dir.display(),
                episodes.len(),
                episodes
                    .iter()
                    .map(u32::to_string)
                    .collect::<Vec<_>>()
                    .join(", ")
            );
        }
        if let Some(name) = args.final_eval {
            run.final_eval = Some(read_eval_json(&dir.join(name))?);
        }
        runs.push(run);
    }
    tell_apart(&mut runs);
    let mut groups: BTreeMap<String, Group> = BTreeMap::new();
    let mut order: Vec<String> = Vec::new();
    for run in runs {
        if !groups.contains_key(&run.key) {
            order.push(run.key.clone());
        }
        let g = groups.entry(run.key).or_insert_with(|| Group {
            label: run.label,
            metrics: Vec::new(),
            eval: Vec::new(),
            final_eval: Vec::new(),
        });
        g.metrics.push(run.metrics);
        g.eval.push(run.eval);
        g.final_eval.extend(run.final_eval);
    }
    let groups: Vec<Group> = order.iter().map(|k| groups[k].clone()).collect();
    let human = args.human.map(human_mean_steps).transpose()?.flatten();
    let planner = args.planner.map(planner_mean_length).transpose()?.flatten();
    std::fs::create_dir_all(args.out)
        .with_context(|| format!("cannot create {}", args.out.display()))?;
    let figs = fig5(&groups, human, planner, args.width, args.height);
    for (img, name) in figs.iter().zip(["fig5a", "fig5b", "fig5c", "fig5d"]) {
        let path = args.out.join(format!("{name}.png"));
        img.save_png(&path)
            .with_context(|| format!("cannot write {}", path.display()))?;
        println!("wrote {}", path.display());
    }
    for g in &groups {
        println!("{}: {} run(s)", g.label, g.metrics.len());
    }
    Ok(())
}
