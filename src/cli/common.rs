//! Helpers the subcommands share: the worker threads, Ctrl-C, the camera a model sees through,
//! `eval --json` files, and the progress lines of imitation runs. No subcommand's file imports
//! another's; what two of them need lives here.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

use anyhow::{Context, bail};
use clap::ValueEnum;
use indicatif::{ProgressBar, ProgressStyle};

use rearrange::eval::Summary;
use rearrange::imitate::{self, Event, ImitateConfig};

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

/// The summaries of an `eval --json` file (a run's `final-eval.json`, or any `--json` of
/// `eval` and `pool`), as written: one per obstacle count evaluated. Errors name the file.
pub fn read_eval_json(path: &std::path::Path) -> anyhow::Result<Vec<Summary>> {
    let text =
        std::fs::read_to_string(path).with_context(|| format!("cannot read {}", path.display()))?;
    serde_json::from_str(&text)
        .with_context(|| format!("{}: not an `eval --json` file", path.display()))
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
