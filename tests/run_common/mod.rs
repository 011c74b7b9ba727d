//! Tiny training runs shared by the DQN test files (`dqn_train`, `dqn_options`, `dqn_her`): a
//! config small enough for a test, run directories in the temp dir, reading back everything in
//! a run directory that must be reproducible, and a run interrupted and resumed.

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};

use rearrange::dqn::TrainConfig;
use rearrange::dqn::run::{self, Event, RunError, RunOptions};
use rearrange::dqn::train::Trainer;

/// A run small enough for a test, that still explores, exploits, stores, learns and evaluates.
pub fn tiny_config() -> TrainConfig {
    let mut c = TrainConfig {
        seed: 7,
        episodes: 8,
        // Without buffer control every episode gets a round, so every run here learns.
        buffer_control: false,
        ..TrainConfig::default()
    };
    c.task.max_steps = 30;
    c.schedule.k1 = 2;
    c.schedule.k2 = 6;
    c.learning.batch_size = 4;
    c.update.min_buffer = 16;
    c.update.round_steps = 2;
    c.replay.capacity = 5000;
    c.eval.every = 4;
    c.eval.scenes = 2;
    c
}

/// A short run with near scenes, n-step returns, truncation and steps per action (the
/// options of issue 43 that `dqn_options` and `dqn_her` build on).
pub fn short_options_config() -> TrainConfig {
    let mut c = TrainConfig {
        seed: 5,
        episodes: 8,
        ..TrainConfig::default()
    };
    c.task.max_steps = 20;
    c.schedule.k1 = 2;
    c.schedule.k2 = 6;
    c.learning.batch_size = 4;
    c.learning.n_step = 3;
    c.learning.timeout_bootstrap = true;
    c.update.min_buffer = 16;
    c.update.steps_per_action = 0.25;
    c.replay.capacity = 3000;
    c.eval.every = 4;
    c.eval.scenes = 2;
    c.scenes.near_share = 0.5;
    c
}

/// Each `(toml, field, range)`: the config text is refused with an error that names the field
/// and its allowed range.
pub fn assert_configs_rejected(cases: &[(&str, &str, &str)]) {
    use rearrange::dqn::ConfigFile;
    for (bad, field, range) in cases {
        let e = TrainConfig::from_toml_str(bad).unwrap_err().to_string();
        assert!(e.contains(field) && e.contains(range), "{bad}: {e}");
    }
}

/// A trainer that has played every episode of `config` (in memory, on the calling thread's
/// pool).
pub fn trained(config: TrainConfig) -> Trainer {
    let mut t = Trainer::new(config).unwrap();
    while !t.finished() {
        t.run_episode().unwrap();
    }
    t
}

/// An empty run directory path of the temp dir, unique to this process, `tag` and `name`.
pub fn temp_dir(tag: &str, name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("rearrange-{tag}-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    dir
}

/// Run options for `dir` with a checkpoint every 3 episodes.
pub fn opts(dir: &Path) -> RunOptions {
    RunOptions {
        dir: dir.to_path_buf(),
        checkpoint_every: 3,
    }
}

/// `metrics.csv` / `eval.csv` without their wall-time column (the last one).
pub fn csv_without_wall_time(path: &Path) -> Vec<String> {
    std::fs::read_to_string(path)
        .unwrap()
        .lines()
        .map(|l| l.rsplit_once(',').unwrap().0.to_string())
        .collect()
}

/// Everything in a run directory that must be reproducible.
#[derive(Debug, PartialEq)]
pub struct RunFiles {
    pub metrics: Vec<String>,
    pub eval: Vec<String>,
    pub policy: Vec<u8>,
    pub state: Vec<u8>,
    pub config: String,
}

pub fn read_run(dir: &Path) -> RunFiles {
    RunFiles {
        metrics: csv_without_wall_time(&dir.join(run::METRICS_FILE)),
        eval: csv_without_wall_time(&dir.join(run::EVAL_FILE)),
        policy: std::fs::read(dir.join(run::POLICY_FILE)).unwrap(),
        state: std::fs::read(dir.join(run::STATE_FILE)).unwrap(),
        config: std::fs::read_to_string(dir.join(run::CONFIG_FILE)).unwrap(),
    }
}

/// Asserts that two runs wrote the same files, naming the first that differs.
pub fn assert_same(a: &RunFiles, b: &RunFiles, what: &str) {
    assert_eq!(a.config, b.config, "{what}: config.toml");
    assert_eq!(a.metrics, b.metrics, "{what}: metrics.csv");
    assert_eq!(a.eval, b.eval, "{what}: eval.csv");
    assert!(a.policy == b.policy, "{what}: policy.safetensors differs");
    assert!(a.state == b.state, "{what}: train-state.bin differs");
}

/// Trains `config` into `dir` on a pool of `threads` workers and returns its files (the
/// directory is removed).
pub fn train_in_pool(config: TrainConfig, dir: &Path, threads: usize) -> RunFiles {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap();
    let stop = AtomicBool::new(false);
    pool.install(|| run::start(config, &opts(dir), &stop, &mut |_| {}))
        .unwrap();
    let files = read_run(dir);
    std::fs::remove_dir_all(dir).unwrap();
    files
}

/// Trains `config` into `dir` and stops it after episode `k`, as Ctrl-C does (the flag is seen
/// at the end of an episode); returns the stop's error. The directory is kept.
pub fn stopped_after(config: TrainConfig, dir: &Path, k: u32) -> RunError {
    let stop = AtomicBool::new(false);
    run::start(config, &opts(dir), &stop, &mut |e| {
        if let Event::Episode(row, _) = e
            && row.episode == k
        {
            stop.store(true, Ordering::SeqCst);
        }
    })
    .unwrap_err()
}

/// Trains `config` into `dir`, stopped after episode `k` (as Ctrl-C does: the flag is seen at
/// the end of an episode), then resumed to the end; returns its files (the directory is
/// removed).
pub fn interrupted_and_resumed(config: TrainConfig, dir: &Path, k: u32) -> RunFiles {
    let err = stopped_after(config, dir, k);
    assert!(
        matches!(err, RunError::Interrupted { episodes, .. } if episodes == k),
        "{err}"
    );
    let stop = AtomicBool::new(false);
    run::resume(None, &opts(dir), &stop, &mut |_| {}).unwrap();
    let files = read_run(dir);
    std::fs::remove_dir_all(dir).unwrap();
    files
}
