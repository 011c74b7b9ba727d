//! A training run on disk: the run directory, periodic evaluation and checkpoints, resuming.
//!
//! ```text
//! DIR/config.toml             the resolved config (written once, atomically)
//! DIR/metrics.csv             one row per episode (EpisodeRow)
//! DIR/eval.csv                one row per evaluation (EvalRow)
//! DIR/policy-epNNNNNN.safetensors   the primary network at each evaluation
//! DIR/target-epNNNNNN.safetensors   the target network (θ⁻, the soft-updated copy) then
//! DIR/average-epNNNNNN.safetensors  the running mean of the primary then (`learning.average_tau`)
//! DIR/policy.safetensors      the latest primary network (PyTorch-loadable)
//! DIR/train-state.bin         everything needed to continue: networks, Adam, streams, buffer
//! DIR/timing.json             wall time and where it went (the one non-reproducible file)
//! DIR/final-eval.json         the final policy's test evaluation, if made (`eval --json`)
//! ```
//!
//! A run can also start from another run's state with another `[scenes]` section
//! ([`fork`]), when that changes no scene already played.
//!
//! Every file but the two logs is written atomically; the logs are append-only and are cut
//! back to the rows the training state covers when a run resumes, so a crash or Ctrl-C at any
//! moment leaves a directory that `--resume` continues bit for bit.

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

use crate::dqn::config::{ConfigError, ConfigFile, TrainConfig};
use crate::dqn::metrics::{CsvLog, CsvLogError, EpisodeRow, EvalRow};
use crate::dqn::train::{Counters, Timing, TrainError, Trainer, env_config};
use crate::eval::{Distribution, EvalError, eval_scenes, evaluate, summarize};
use crate::nn::CheckpointError;
use crate::util::write_atomic;

/// File names inside a run directory.
pub const CONFIG_FILE: &str = "config.toml";
pub const METRICS_FILE: &str = "metrics.csv";
pub const EVAL_FILE: &str = "eval.csv";
pub const STATE_FILE: &str = "train-state.bin";
pub const POLICY_FILE: &str = "policy.safetensors";
pub const TIMING_FILE: &str = "timing.json";
/// Not written by training: the final policy's evaluation on the test sets (`rearrange eval
/// --json DIR/final-eval.json`, or `rearrange ablation`), read by `ablation`, `plot` and
/// `summary`.
pub const FINAL_EVAL_FILE: &str = "final-eval.json";

/// Obstacle count of the evaluation scenes during training (the training distribution's).
pub const EVAL_OBSTACLES: usize = 2;

/// Why a run stopped with an error.
#[derive(Debug, thiserror::Error)]
pub enum RunError {
    #[error(transparent)]
    Train(#[from] TrainError),
    #[error(transparent)]
    Log(#[from] CsvLogError),
    #[error(transparent)]
    Checkpoint(#[from] CheckpointError),
    #[error("evaluation: {0}")]
    Eval(#[from] EvalError),
    #[error(transparent)]
    Config(#[from] ConfigError),
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("{path}: {reason}")]
    RunDir { path: PathBuf, reason: String },
    /// Stopped on request (Ctrl-C) after saving a consistent checkpoint.
    #[error(
        "interrupted after episode {episodes}; the run was saved, continue it with --resume {dir}"
    )]
    Interrupted { episodes: u32, dir: PathBuf },
}

/// How to run (nothing here changes the results).
#[derive(Clone, Debug)]
pub struct RunOptions {
    /// The run directory.
    pub dir: PathBuf,
    /// Save the training state after every episode whose number is a multiple of this (and at
    /// the end, and on Ctrl-C).
    pub checkpoint_every: u32,
}

/// What a run reports as it goes.
pub enum Event<'a> {
    /// The run starts (or resumes) after `done` episodes.
    Start {
        done: u32,
        total: u32,
    },
    Episode(&'a EpisodeRow, &'a Trainer),
    Eval(&'a EvalRow),
    Checkpoint(&'a Path),
}

/// Totals at the end of a run.
#[derive(Clone, Copy, Debug)]
pub struct RunReport {
    pub counters: Counters,
    pub timing: Timing,
    pub last_eval: Option<f64>,
    /// How this session's minibatch targets were made (ours; see
    /// [`crate::dqn::her::TargetStats`]).
    pub targets: crate::dqn::her::TargetStats,
}

fn io_err(path: &Path) -> impl FnOnce(std::io::Error) -> RunError + '_ {
    move |source| RunError::Io {
        path: path.to_path_buf(),
        source,
    }
}

/// Starts a new run in `opts.dir`, which must not exist or be empty (an existing run is never
/// overwritten).
pub fn start(
    config: TrainConfig,
    opts: &RunOptions,
    stop: &AtomicBool,
    on_event: &mut dyn FnMut(Event<'_>),
) -> Result<RunReport, RunError> {
    config.validate()?;
    let dir = &opts.dir;
    require_empty(
        dir,
        "exists and is not empty: continue it with --resume, or choose another --out",
    )?;
    std::fs::create_dir_all(dir).map_err(io_err(dir))?;
    let cfg_path = dir.join(CONFIG_FILE);
    write_atomic(&cfg_path, config.to_toml_string().as_bytes()).map_err(io_err(&cfg_path))?;
    let metrics = CsvLog::create(&dir.join(METRICS_FILE))?;
    let evals = CsvLog::create(&dir.join(EVAL_FILE))?;
    let trainer = Trainer::new(config)?;
    drive(trainer, metrics, evals, opts, stop, on_event)
}

/// Ours: starts a new run in `opts.dir` (which must not exist or be empty) from the last
/// training state of the run in `src`, going on with `config`, which may differ from `src`'s
/// config only in the fields [`TrainConfig::with_fork_fields_of`] names (`[scenes]`, the
/// episode budget, the learning-rate changes, the repeat-avoiding greedy steps, the
/// minibatches' share of terminal failures, the late minibatch steps an action). Allowed only
/// when every episode `src` has played has the same scene, learning rate, greedy rule,
/// minibatch draws and steps an action under `config`
/// ([`Trainer::fork_into`]), so the new run is, bit for bit, the run `config` makes from
/// nothing (its `timing.json` aside), for a fraction of the time: a variant of a curriculum
/// that acts from episode N on can branch off a run saved at N. The new directory
/// gets the logs cut back to that state and the evaluation checkpoints up to it; `src` is only
/// read.
pub fn fork(
    src: &Path,
    config: TrainConfig,
    opts: &RunOptions,
    stop: &AtomicBool,
    on_event: &mut dyn FnMut(Event<'_>),
) -> Result<RunReport, RunError> {
    config.validate()?;
    let dir = &opts.dir;
    let src_config = run_config(src)?;
    let same = src_config.with_fork_fields_of(&config);
    if same != config {
        let (a, b) = (same.to_toml_string(), config.to_toml_string());
        let line = b
            .lines()
            .zip(a.lines())
            .find(|(x, y)| x != y)
            .map_or_else(|| "a line left out".to_string(), |(x, _)| x.to_string());
        return Err(RunError::RunDir {
            path: src.to_path_buf(),
            reason: format!(
                "the new config differs from this run's config.toml in more than [scenes], \
                 episodes, the learning-rate decay and the late minibatch steps an action \
                 (first difference: `{line}`), so it cannot go on from this run"
            ),
        });
    }
    let state = src.join(STATE_FILE);
    if !state.exists() {
        return Err(RunError::RunDir {
            path: src.to_path_buf(),
            reason: format!("has no {STATE_FILE} to fork from"),
        });
    }
    require_empty(dir, "exists and is not empty: choose another --out")?;
    let mut trainer = Trainer::load_state(&state, &src_config)?;
    let c = trainer.counters();
    if config.episodes < c.episodes {
        return Err(RunError::RunDir {
            path: src.to_path_buf(),
            reason: format!(
                "already has {} episodes, more than the new config's {}",
                c.episodes, config.episodes
            ),
        });
    }
    trainer.fork_into(config.clone())?;
    if let Some(t) = read_timing(src) {
        trainer.set_timing(t);
    }
    std::fs::create_dir_all(dir).map_err(io_err(dir))?;
    let cfg_path = dir.join(CONFIG_FILE);
    write_atomic(&cfg_path, config.to_toml_string().as_bytes()).map_err(io_err(&cfg_path))?;
    // The evaluation checkpoints the state covers, then the logs, cut back to it.
    let done = c.episodes;
    let every = config.eval.every;
    for k in (1..=done).filter(|k| every > 0 && k % every == 0) {
        for network in EVAL_NETWORKS {
            let name = eval_checkpoint(network, k);
            if src.join(&name).exists() {
                copy_atomic(&src.join(&name), &dir.join(&name))?;
            }
        }
    }
    for name in [METRICS_FILE, EVAL_FILE] {
        copy_atomic(&src.join(name), &dir.join(name))?;
    }
    let metrics = CsvLog::resume(&dir.join(METRICS_FILE), u64::from(done))?;
    let evals = CsvLog::resume(&dir.join(EVAL_FILE), u64::from(c.evaluations))?;
    // Its own state and latest policy from the start, so it can be resumed at once.
    checkpoint(&trainer, dir)?;
    drive(trainer, metrics, evals, opts, stop, on_event)
}

/// The networks saved at each evaluation (see the module docs), as [`eval_checkpoint`] names
/// them: the primary, the target network and (when on) the running mean.
const EVAL_NETWORKS: [&str; 3] = ["policy", "target", "average"];

/// `NETWORK-epNNNNNN.safetensors`: the file of `network` saved at the evaluation after episode
/// `k`.
fn eval_checkpoint(network: &str, k: u32) -> String {
    format!("{network}-ep{k:06}.safetensors")
}

/// An error saying `reason` unless `dir` is missing or empty (a run never overwrites one).
fn require_empty(dir: &Path, reason: &str) -> Result<(), RunError> {
    if crate::util::is_nonempty_dir(dir).map_err(io_err(dir))? {
        return Err(RunError::RunDir {
            path: dir.to_path_buf(),
            reason: reason.into(),
        });
    }
    Ok(())
}

/// Copies `from` to `to` atomically (a reader sees the whole file or none).
fn copy_atomic(from: &Path, to: &Path) -> Result<(), RunError> {
    let bytes = std::fs::read(from).map_err(io_err(from))?;
    write_atomic(to, &bytes).map_err(io_err(to))
}

/// The config of the run in `dir`.
pub fn run_config(dir: &Path) -> Result<TrainConfig, RunError> {
    let path = dir.join(CONFIG_FILE);
    if !path.exists() {
        return Err(RunError::RunDir {
            path: dir.to_path_buf(),
            reason: format!("is not a run directory (no {CONFIG_FILE})"),
        });
    }
    Ok(TrainConfig::load(&path)?)
}

/// Continues the run in `opts.dir` from its last training state, up to `episodes` episodes
/// (`None`: the run's own budget; fewer than the run has done is an error, and changes
/// nothing). Results are bit-identical to an uninterrupted run.
pub fn resume(
    episodes: Option<u32>,
    opts: &RunOptions,
    stop: &AtomicBool,
    on_event: &mut dyn FnMut(Event<'_>),
) -> Result<RunReport, RunError> {
    let dir = &opts.dir;
    let mut config = run_config(dir)?;
    let state = dir.join(STATE_FILE);
    if !state.exists() {
        return Err(RunError::RunDir {
            path: dir.clone(),
            reason: format!(
                "has no {STATE_FILE} yet (stopped before its first checkpoint): start it again"
            ),
        });
    }
    let mut trainer = Trainer::load_state(&state, &config)?;
    if let Some(e) = episodes {
        let done = trainer.counters().episodes;
        if e < done {
            // Its config would then say fewer episodes than its logs hold.
            return Err(RunError::RunDir {
                path: dir.clone(),
                reason: format!(
                    "already has {done} episodes, more than the {e} asked for: \
                     a run is never shortened, ask for at least {done}"
                ),
            });
        }
        config.episodes = e;
        config.validate()?;
        trainer.set_episodes(e);
        let cfg_path = dir.join(CONFIG_FILE);
        write_atomic(&cfg_path, config.to_toml_string().as_bytes()).map_err(io_err(&cfg_path))?;
    }
    // Only wall-clock accounting: a missing or unreadable file restarts it from zero.
    if let Some(t) = read_timing(dir) {
        trainer.set_timing(t);
    }
    let c = trainer.counters();
    let metrics = CsvLog::resume(&dir.join(METRICS_FILE), u64::from(c.episodes))?;
    let evals = CsvLog::resume(&dir.join(EVAL_FILE), u64::from(c.evaluations))?;
    drive(trainer, metrics, evals, opts, stop, on_event)
}

fn drive(
    mut trainer: Trainer,
    mut metrics: CsvLog<EpisodeRow>,
    mut evals: CsvLog<EvalRow>,
    opts: &RunOptions,
    stop: &AtomicBool,
    on_event: &mut dyn FnMut(Event<'_>),
) -> Result<RunReport, RunError> {
    let dir = &opts.dir;
    let cfg = trainer.config().clone();
    let env_cfg = env_config(&cfg);
    let scenes = eval_scenes(
        cfg.eval.seed,
        cfg.eval.scenes as usize,
        EVAL_OBSTACLES,
        Distribution::Train,
        &env_cfg.scenes,
    );
    on_event(Event::Start {
        done: trainer.counters().episodes,
        total: cfg.episodes,
    });
    let mut last_eval = None;
    while !trainer.finished() {
        let row = trainer.run_episode()?;
        metrics.append(&row)?;
        on_event(Event::Episode(&row, &trainer));
        let k = row.episode;

        // Evaluation on the fixed scenes (Sec. V-E.2), with the primary network.
        if cfg.eval.every > 0 && k % cfg.eval.every == 0 {
            let t = Instant::now();
            let records = evaluate(
                trainer.arch(),
                trainer.primary_params(),
                cfg.task.camera,
                &env_cfg,
                &scenes,
                false,
            )?;
            let s = summarize(EVAL_OBSTACLES, &records);
            trainer.record_evaluation(t.elapsed().as_secs_f64());
            let eval_row = EvalRow::of_summary(k, &s, trainer.timing().wall_time_s);
            evals.append(&eval_row)?;
            last_eval = Some(s.success_rate);
            on_event(Event::Eval(&eval_row));
            let tags = checkpoint_tags(&trainer);
            let path = dir.join(eval_checkpoint("policy", k));
            crate::nn::save_tagged(&path, trainer.arch(), trainer.primary_params(), &tags)?;
            // The target network too: a running mean of the primary, which may act better
            // (docs/experiments/rl.md, "Which scenes each checkpoint solves"). Training never
            // reads it back; the state file holds the networks it resumes from.
            let path = dir.join(eval_checkpoint("target", k));
            crate::nn::save_tagged(&path, trainer.arch(), trainer.target_params(), &tags)?;
            // Ours, `learning.average_tau`: the running mean of the primary, when on.
            if let Some(avg) = trainer.average_params() {
                let path = dir.join(eval_checkpoint("average", k));
                crate::nn::save_tagged(&path, trainer.arch(), avg, &tags)?;
            }
        }

        let interrupted = stop.load(Ordering::SeqCst);
        // At multiples of `checkpoint_every` of the episode number, not of the episodes since
        // a resume, so that a resumed run's states are saved at the same episodes as the
        // uninterrupted run's (a run saved at episode N can fork at N).
        if interrupted || trainer.finished() || k % opts.checkpoint_every.max(1) == 0 {
            checkpoint(&trainer, dir)?;
            on_event(Event::Checkpoint(dir));
        }
        if interrupted && !trainer.finished() {
            return Err(RunError::Interrupted {
                episodes: k,
                dir: dir.clone(),
            });
        }
    }
    Ok(RunReport {
        counters: trainer.counters(),
        timing: trainer.timing(),
        last_eval,
        targets: trainer.target_stats(),
    })
}

/// The run's `timing.json`, if it has a readable one. It is only wall-clock accounting, so a
/// missing or unreadable file is no error: `None`.
pub fn read_timing(dir: &Path) -> Option<Timing> {
    let text = std::fs::read_to_string(dir.join(TIMING_FILE)).ok()?;
    serde_json::from_str(&text).ok()
}

/// The tags of the run's checkpoints: the camera its policy sees and [`super::METHOD`].
fn checkpoint_tags(trainer: &Trainer) -> crate::nn::Tags {
    crate::nn::with_method(trainer.config().task.camera.tags(), super::METHOD)
}

/// The latest policy, then the full state (last, so a state on disk always has its policy).
fn checkpoint(trainer: &Trainer, dir: &Path) -> Result<(), RunError> {
    crate::nn::save_tagged(
        &dir.join(POLICY_FILE),
        trainer.arch(),
        trainer.primary_params(),
        &checkpoint_tags(trainer),
    )?;
    trainer.save_state(&dir.join(STATE_FILE))?;
    let timing = dir.join(TIMING_FILE);
    let text = serde_json::to_string_pretty(&trainer.timing()).expect("plain data");
    write_atomic(&timing, text.as_bytes()).map_err(io_err(&timing))?;
    Ok(())
}
