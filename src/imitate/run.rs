//! A run directory: its files, and the driver that runs (or continues) one DAgger run.

use crate::nn::Arch;
use crate::task::ConfigFile;
use crate::util::write_atomic;
use std::path::Path;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

use super::*;

/// File names in a run directory.
pub const CONFIG_FILE: &str = "config.toml";
/// The per-iteration table.
pub const ITERATIONS_FILE: &str = "iterations.csv";
/// The latest network.
pub const MODEL_FILE: &str = "policy.safetensors";
/// The data set `D` after the last finished iteration: one JSON [`Labelled`] per line, in the
/// order it was gathered (loaded data first, then demonstrations, then each iteration's labels).
pub const DATA_FILE: &str = "data.jsonl";

/// Runs DAgger as the module docs describe into `dir` (created; must be empty or absent):
/// `config.toml`, then after every iteration `iterations.csv`, `policy.safetensors` (the
/// latest network), `policy-itN.safetensors` and `data.jsonl` (the data set), all written
/// atomically. Raising `stop` ends the run after the current step or rollout scene; the files
/// then hold the last finished iteration.
pub fn run(
    config: ImitateConfig,
    init: Option<(Arch, Vec<f32>)>,
    dir: &Path,
    stop: &AtomicBool,
    progress: &(dyn Fn(Event) + Sync),
) -> Result<Finished, ImitateError> {
    run_from(config, init, Vec::new(), dir, stop, progress)
}

/// Whether every state of `data` has the geometry of `config`'s task (what [`run_from`]
/// checks first). The error names the first state (1-based, the line of its file) that does not.
pub fn check_data_fits(config: &ImitateConfig, data: &[Labelled]) -> Result<(), ImitateError> {
    let geometry = config.task.env_config().scenes.geometry;
    match data.iter().position(|l| l.state.geometry != geometry) {
        None => Ok(()),
        Some(i) => Err(ImitateError::DataTask(format!(
            "line {}: the state's geometry is {:?}; the task's is {geometry:?}",
            i + 1,
            data[i].state.geometry
        ))),
    }
}

/// [`run`] with `data` (e.g. an earlier run's [`DATA_FILE`], from [`load_data`]) at the start of
/// the data set, before the demonstrations: a continuation that keeps what earlier runs
/// gathered. Every state must have the task's geometry (an error names the first that does
/// not). The run's own [`DATA_FILE`] then holds `data` and what the run adds.
pub fn run_from(
    config: ImitateConfig,
    init: Option<(Arch, Vec<f32>)>,
    data: Vec<Labelled>,
    dir: &Path,
    stop: &AtomicBool,
    progress: &(dyn Fn(Event) + Sync),
) -> Result<Finished, ImitateError> {
    let start = Instant::now();
    let io = |path: &Path| {
        let path = path.to_path_buf();
        move |source| ImitateError::Io { path, source }
    };
    let mut me = Imitation::new(config.clone(), init)?;
    check_data_fits(&config, &data)?;
    me.data = data;
    if crate::util::is_nonempty_dir(dir).map_err(io(dir))? {
        return Err(ImitateError::RunDir {
            path: dir.to_path_buf(),
        });
    }
    std::fs::create_dir_all(dir).map_err(io(dir))?;
    let config_path = dir.join(CONFIG_FILE);
    write_atomic(&config_path, config.to_toml_string().as_bytes()).map_err(io(&config_path))?;
    let mut rows: Vec<IterationRow> = Vec::new();
    let mut save = |me: &Imitation, row: IterationRow| -> Result<(), ImitateError> {
        rows.push(row);
        let mut w = csv::Writer::from_writer(Vec::new());
        for r in &rows {
            w.serialize(r).expect("rows serialise");
        }
        let bytes = w.into_inner().expect("in-memory writer");
        let csv_path = dir.join(ITERATIONS_FILE);
        write_atomic(&csv_path, &bytes).map_err(io(&csv_path))?;
        let it = rows.last().map_or(0, |r| r.iteration);
        let tags = crate::nn::with_method(me.config.task.camera.tags(), super::METHOD);
        for name in [format!("policy-it{it}.safetensors"), MODEL_FILE.to_string()] {
            crate::nn::save_tagged(&dir.join(name), me.arch(), me.params(), &tags)?;
        }
        let data_path = dir.join(DATA_FILE);
        save_data(&data_path, &me.data).map_err(io(&data_path))?;
        Ok(())
    };
    let row = |me: &Imitation, iteration, r: RolloutStats, (done, loss, hits): (u32, f64, u64)| {
        let b = me.config.batch_size as f64;
        IterationRow {
            iteration,
            data: me.data.len() as u64,
            on_policy_data: me.on_policy_data(),
            fatal_data: me.data.iter().filter(|l| l.fatal != 0).count() as u64,
            rollouts: r.episodes,
            rollout_successes: r.successes,
            asked: r.asked,
            solvable: r.solvable,
            agree: r.agree,
            fatal_chosen: r.fatal_chosen,
            dead_end_chosen: r.dead_end_chosen,
            steps: me.steps,
            loss: if done > 0 {
                loss / done as f64
            } else {
                f64::NAN
            },
            batch_accuracy: if done > 0 {
                hits as f64 / (done as f64 * b)
            } else {
                f64::NAN
            },
            seconds: start.elapsed().as_secs_f64(),
        }
    };
    me.collect_demonstrations(progress)?;
    let learned = me.train(config.initial_steps, stop, progress);
    if stop.load(Ordering::Relaxed) {
        return Ok(Finished {
            rows,
            stopped: true,
        });
    }
    save(&me, row(&me, 0, RolloutStats::default(), learned))?;
    let mut next_scene = config.demo_scenes as u64 + 1;
    for iteration in 1..=config.iterations {
        let (labels, stats) = me.rollout(next_scene, config.rollouts as u64, stop, progress)?;
        next_scene += config.rollouts as u64;
        if stop.load(Ordering::Relaxed) {
            break;
        }
        if config.aggregate {
            me.aggregate(labels);
        }
        let learned = me.train(config.steps_per_iteration, stop, progress);
        if stop.load(Ordering::Relaxed) {
            break;
        }
        save(&me, row(&me, iteration, stats, learned))?;
    }
    Ok(Finished {
        stopped: stop.load(Ordering::Relaxed),
        rows,
    })
}
