//! The logs of training runs as `rearrange plot`, `summary` and `ablation` read them: a run
//! directory of `train --method dqn` (its config, per-episode and evaluation logs, and the
//! final evaluation when there is one), grouped into configurations (runs that differ only in
//! seed and episode count), with legend labels that tell configurations apart.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

use crate::dqn::config::LearningConfig;
use crate::dqn::metrics::{CsvLogError, EpisodeRow, EvalRow, read_rows};
use crate::dqn::run::{CONFIG_FILE, EVAL_FILE, FINAL_EVAL_FILE, METRICS_FILE, POLICY_FILE};
use crate::dqn::{ConfigError, ConfigFile, TrainConfig};
use crate::eval::Summary;
use crate::pixels::CameraView;

/// Why a run directory or a record file could not be read. Each names the run or the file.
#[derive(Debug, thiserror::Error)]
pub enum RunLogError {
    /// The directory holds no per-episode log of `train --method dqn`.
    #[error(
        "run {}: no metrics.csv; this reads the run directories of `train --method dqn`{}",
        dir.display(),
        if *imitate { " (this is an `imitate` run: its checkpoints are compared with `eval`)" } else { "" }
    )]
    NotADqnRun {
        /// The run directory.
        dir: PathBuf,
        /// Whether it is an `imitate` run directory instead.
        imitate: bool,
    },
    /// The run's `config.toml` is missing or invalid.
    #[error("run {}", dir.display())]
    Config {
        /// The run directory.
        dir: PathBuf,
        /// The cause.
        #[source]
        source: ConfigError,
    },
    /// One of the run's CSV logs could not be read.
    #[error("run {}", dir.display())]
    Log {
        /// The run directory.
        dir: PathBuf,
        /// The cause.
        #[source]
        source: CsvLogError,
    },
    /// A file could not be read or is not what it should be.
    #[error("{}: {what}", path.display())]
    File {
        /// The file.
        path: PathBuf,
        /// What went wrong, in words.
        what: String,
        /// The cause, when there is one.
        #[source]
        source: Option<Box<dyn std::error::Error + Send + Sync>>,
    },
}

impl RunLogError {
    fn file(
        path: &Path,
        what: &str,
        source: impl std::error::Error + Send + Sync + 'static,
    ) -> Self {
        RunLogError::File {
            path: path.to_path_buf(),
            what: what.to_string(),
            source: Some(Box::new(source)),
        }
    }
}

/// The configuration of a run without its seed and episode count (runs that differ only in
/// those are seeds of one configuration), and a legend label.
pub fn config_key(config: &TrainConfig) -> (String, String) {
    let mut config = config.clone();
    let mut label = match (config.buffer_control, config.informed_exploration) {
        (true, true) => "BUFFER CONTROL + INFORMED",
        (true, false) => "BUFFER CONTROL ONLY",
        (false, true) => "INFORMED ONLY",
        (false, false) => "NEITHER",
    }
    .to_string();
    // Our additions beyond the paper, so that their runs are told apart in the legend.
    let pre = &config.demonstrations;
    if pre.pretrain_episodes > 0 {
        label.push_str(&format!(
            " + PRETRAIN {}x{}",
            pre.pretrain_episodes, pre.pretrain_steps
        ));
    }
    let p = config.demonstrations.probability;
    if p > 0.0 {
        label.push_str(&format!(" + DEMOS {p}"));
        let q = config.demonstrations.agent_share;
        if q > 0.0 {
            label.push_str(&format!(" (AGENT {q})"));
        }
    }
    let lr = config.learning.learning_rate;
    if lr != LearningConfig::default().learning_rate {
        label.push_str(&format!(" LR {lr:.0e}").to_uppercase());
    }
    if config.task.camera == CameraView::TopDown {
        label.push_str(" TOP-DOWN");
    }
    config.seed = 0;
    config.episodes = 0;
    (config.to_toml_string(), label)
}

/// Appends to the labels of configurations that `config_key` labels alike but that differ in
/// other settings the TOML keys and values they differ in (up to three, then a count), e.g.
/// `BUFFER CONTROL + INFORMED UPDATE.RARE_PROBABILITY = 1.0`, so that no two configurations
/// share a row label or a legend entry. Runs of one configuration (one key) keep one label.
pub fn tell_apart<'a>(runs: impl IntoIterator<Item = &'a mut RunLogs>) {
    let runs: Vec<&mut RunLogs> = runs.into_iter().collect();
    // Each label's configurations (a label is a function of the key), in order of first run.
    let mut keys_of: BTreeMap<&str, Vec<&str>> = BTreeMap::new();
    for r in &runs {
        let keys = keys_of.entry(&r.label).or_default();
        if !keys.contains(&r.key.as_str()) {
            keys.push(&r.key);
        }
    }
    // What to append to the label of each configuration that shares its label.
    let mut suffix: BTreeMap<String, String> = BTreeMap::new();
    for keys in keys_of.values().filter(|keys| keys.len() > 1) {
        let settings: Vec<BTreeMap<String, String>> = keys.iter().map(|k| flatten(k)).collect();
        let names: BTreeSet<&String> = settings.iter().flat_map(|s| s.keys()).collect();
        let differing: Vec<&String> = names
            .into_iter()
            .filter(|n| settings.iter().any(|s| s.get(*n) != settings[0].get(*n)))
            .collect();
        for (key, s) in keys.iter().zip(&settings) {
            let mut parts: Vec<String> = differing
                .iter()
                .take(3)
                .map(|n| {
                    let value = s.get(*n).map_or("(UNSET)", String::as_str);
                    format!("{n} = {value}").to_uppercase()
                })
                .collect();
            if differing.len() > 3 {
                parts.push(format!("+{} MORE", differing.len() - 3));
            }
            suffix.insert(key.to_string(), parts.join(", "));
        }
    }
    for r in runs {
        if let Some(s) = suffix.get(&r.key) {
            r.label = format!("{} {s}", r.label);
        }
    }
}

/// A configuration's TOML as `dotted.key → value` for every leaf setting.
fn flatten(toml_text: &str) -> BTreeMap<String, String> {
    fn walk(prefix: &str, table: &toml::Table, out: &mut BTreeMap<String, String>) {
        for (k, v) in table {
            let name = if prefix.is_empty() {
                k.clone()
            } else {
                format!("{prefix}.{k}")
            };
            match v {
                toml::Value::Table(t) => walk(&name, t, out),
                v => {
                    out.insert(name, v.to_string());
                }
            }
        }
    }
    let table: toml::Table = toml_text
        .parse()
        .expect("the key is a config serialised by to_toml_string");
    let mut out = BTreeMap::new();
    walk("", &table, &mut out);
    out
}

/// What `plot` and `summary` read from one run directory.
pub struct RunLogs {
    /// The configuration without seed and episodes ([`config_key`]): runs with the same key are
    /// seeds of one configuration.
    pub key: String,
    /// The configuration's legend label, in capitals (the figures' font has no lower case).
    pub label: String,
    /// The run's `config.toml`.
    pub config: TrainConfig,
    /// `metrics.csv`, one row per episode.
    pub metrics: Vec<EpisodeRow>,
    /// `eval.csv`, one row per evaluation during training.
    pub eval: Vec<EvalRow>,
    /// `final-eval.json` (`rearrange eval --json`), if the run has one.
    pub final_eval: Option<Vec<Summary>>,
}

/// Reads a run directory: `config.toml`, `metrics.csv` (or, in an archived run of
/// `experiments/`, `metrics.csv.gz`), `eval.csv` and, if present, `final-eval.json`. Errors
/// name the run and the file.
pub fn load_run(dir: &Path) -> Result<RunLogs, RunLogError> {
    let metrics_gz = dir.join(format!("{METRICS_FILE}.gz"));
    if !dir.join(METRICS_FILE).exists() && !metrics_gz.exists() {
        return Err(RunLogError::NotADqnRun {
            dir: dir.to_path_buf(),
            imitate: dir.join(crate::imitate::ITERATIONS_FILE).exists(),
        });
    }
    let config =
        TrainConfig::load(&dir.join(CONFIG_FILE)).map_err(|source| RunLogError::Config {
            dir: dir.to_path_buf(),
            source,
        })?;
    let (key, label) = config_key(&config);
    let log = |source| RunLogError::Log {
        dir: dir.to_path_buf(),
        source,
    };
    let metrics: Vec<EpisodeRow> = if dir.join(METRICS_FILE).exists() {
        read_rows(&dir.join(METRICS_FILE)).map_err(log)?
    } else {
        read_gzipped_rows(&metrics_gz)?
    };
    let eval: Vec<EvalRow> = read_rows(&dir.join(EVAL_FILE)).map_err(log)?;
    let final_path = dir.join(FINAL_EVAL_FILE);
    let final_eval = if final_path.exists() {
        Some(read_eval_json(&final_path)?)
    } else {
        None
    };
    Ok(RunLogs {
        key,
        label,
        config,
        metrics,
        eval,
        final_eval,
    })
}

/// Whether the run's `final-eval.json` is older than its policy, so that the run went on after
/// it was evaluated; `None` when either file is missing. `ablation` evaluates again unless it
/// is `Some(false)`; `summary` marks the final success rates when it is `Some(true)`.
pub fn final_eval_older_than_policy(dir: &Path) -> Option<bool> {
    let modified = |name| {
        std::fs::metadata(dir.join(name))
            .and_then(|m| m.modified())
            .ok()
    };
    Some(modified(FINAL_EVAL_FILE)? < modified(POLICY_FILE)?)
}

/// Mean actions of the successful episodes in a play record file.
pub fn human_mean_steps(path: &Path) -> Result<Option<f64>, RunLogError> {
    let text = read_text(path)?;
    let mut steps = Vec::new();
    for (i, line) in text
        .lines()
        .enumerate()
        .filter(|(_, l)| !l.trim().is_empty())
    {
        let v: serde_json::Value = serde_json::from_str(line)
            .map_err(|e| RunLogError::file(path, &format!("line {}: not JSON", i + 1), e))?;
        if v.get("outcome").and_then(|o| o.as_str()) == Some("success") {
            let s = v
                .get("steps")
                .and_then(|s| s.as_f64())
                .ok_or_else(|| RunLogError::File {
                    path: path.to_path_buf(),
                    what: format!("line {}: no \"steps\" number", i + 1),
                    source: None,
                })?;
            steps.push(s);
        }
    }
    Ok((!steps.is_empty()).then(|| steps.iter().sum::<f64>() / steps.len() as f64))
}

/// Mean plan length of the solved scenes in a `plan --json` file (one plan or sets of plans).
pub fn planner_mean_length(path: &Path) -> Result<Option<f64>, RunLogError> {
    let v: serde_json::Value = serde_json::from_str(&read_text(path)?)
        .map_err(|e| RunLogError::file(path, "not JSON", e))?;
    let mut plans = Vec::new();
    match &v {
        serde_json::Value::Array(sets) => {
            for s in sets {
                if let Some(p) = s.get("plans").and_then(|p| p.as_array()) {
                    plans.extend(p.iter().cloned());
                }
            }
        }
        one => plans.push(one.clone()),
    }
    let lengths: Vec<f64> = plans
        .iter()
        .filter(|p| p.get("solved").and_then(|s| s.as_bool()) == Some(true))
        .filter_map(|p| {
            p.get("actions")
                .and_then(|a| a.as_array())
                .map(|a| a.len() as f64)
        })
        .collect();
    Ok((!lengths.is_empty()).then(|| lengths.iter().sum::<f64>() / lengths.len() as f64))
}

/// The rows of a gzip-compressed CSV log (an archived `metrics.csv.gz`).
fn read_gzipped_rows<T: serde::de::DeserializeOwned>(path: &Path) -> Result<Vec<T>, RunLogError> {
    use std::io::Read;
    let file = std::fs::File::open(path).map_err(|e| RunLogError::file(path, "cannot read", e))?;
    let not_metrics = "not a gzip-compressed metrics.csv";
    // Decompressed whole before parsing, so that a damaged archive is refused rather than read
    // as a shorter log.
    let mut text = String::new();
    flate2::read::GzDecoder::new(file)
        .read_to_string(&mut text)
        .map_err(|e| RunLogError::file(path, not_metrics, e))?;
    let mut rdr = csv::Reader::from_reader(text.as_bytes());
    rdr.deserialize()
        .collect::<Result<Vec<T>, _>>()
        .map_err(|e| RunLogError::file(path, not_metrics, e))
}

/// A file's text, or [`RunLogError::File`] naming it.
fn read_text(path: &Path) -> Result<String, RunLogError> {
    std::fs::read_to_string(path).map_err(|e| RunLogError::file(path, "cannot read", e))
}

/// The placeholder of a training episode in [`read_eval_series`]'s file-name pattern.
pub const EPISODE_PLACEHOLDER: &str = "{episode}";

/// The evaluations a run directory holds as one `eval --json` report per checkpoint, named by
/// `pattern` with [`EPISODE_PLACEHOLDER`] standing for the checkpoint's training episodes (e.g.
/// `eval-test-target-ep{episode}.json` matches `eval-test-target-ep004000.json`): one row per
/// summary, in episode order, as `eval.csv` holds the evaluations made during training (its
/// wall time, which the reports do not record, is NaN). Errors name the run and the pattern: a
/// pattern without the placeholder once, or one no file of the run matches.
pub fn read_eval_series(dir: &Path, pattern: &str) -> Result<Vec<EvalRow>, RunLogError> {
    let bad = |what: String| RunLogError::File {
        path: dir.to_path_buf(),
        what,
        source: None,
    };
    let (prefix, suffix) = match pattern.split_once(EPISODE_PLACEHOLDER) {
        Some((p, s))
            if !s.contains(EPISODE_PLACEHOLDER) && !p.contains('/') && !s.contains('/') =>
        {
            (p, s)
        }
        _ => {
            return Err(bad(format!(
                "evaluation file pattern {pattern:?}: must be a file name holding \
                 {EPISODE_PLACEHOLDER} once (e.g. \"eval-test-target-ep{EPISODE_PLACEHOLDER}.json\")"
            )));
        }
    };
    let entries = std::fs::read_dir(dir).map_err(|e| RunLogError::file(dir, "cannot list", e))?;
    let mut found: Vec<(u32, PathBuf)> = Vec::new();
    for entry in entries {
        let entry = entry.map_err(|e| RunLogError::file(dir, "cannot list", e))?;
        let name = entry.file_name();
        let Some(name) = name.to_str() else { continue };
        let middle = name
            .strip_prefix(prefix)
            .and_then(|rest| rest.strip_suffix(suffix));
        if let Some(digits) =
            middle.filter(|m| !m.is_empty() && m.bytes().all(|b| b.is_ascii_digit()))
        {
            let episode = digits
                .parse()
                .map_err(|_| bad(format!("{name}: episode {digits} out of range")))?;
            found.push((episode, entry.path()));
        }
    }
    if found.is_empty() {
        return Err(bad(format!("no file matches {pattern:?}")));
    }
    found.sort();
    if let Some(w) = found.windows(2).find(|w| w[0].0 == w[1].0) {
        return Err(bad(format!(
            "{} and {} both hold episode {}",
            w[0].1.display(),
            w[1].1.display(),
            w[0].0
        )));
    }
    let mut rows = Vec::new();
    for (episode, path) in found {
        for s in read_eval_json(&path)? {
            rows.push(EvalRow::of_summary(episode, &s, f64::NAN));
        }
    }
    Ok(rows)
}

/// The summaries of an `eval --json` file (e.g. a run's `final-eval.json`).
pub fn read_eval_json(path: &Path) -> Result<Vec<Summary>, RunLogError> {
    serde_json::from_str(&read_text(path)?)
        .map_err(|e| RunLogError::file(path, "not an `eval --json` file", e))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn run(config: TrainConfig) -> RunLogs {
        let (key, label) = config_key(&config);
        RunLogs {
            key,
            label,
            config,
            metrics: Vec::new(),
            eval: Vec::new(),
            final_eval: None,
        }
    }

    /// An `eval --json` report of one summary per obstacle count in `counts`, success rate
    /// `rate` and mean actions `steps`.
    fn report(counts: &[usize], rate: f64, steps: f64) -> String {
        let summaries: Vec<Summary> = counts
            .iter()
            .map(|&obstacles| Summary {
                obstacles,
                scenes: 300,
                success_rate: rate,
                mean_steps_success: Some(steps),
                ..Summary::default()
            })
            .collect();
        serde_json::to_string(&summaries).unwrap()
    }

    #[test]
    fn eval_series_reads_the_reports_a_pattern_names_in_episode_order() {
        let dir =
            std::env::temp_dir().join(format!("rearrange-eval-series-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let write = |name: &str, text: String| std::fs::write(dir.join(name), text).unwrap();
        write("eval-test-target-ep001000.json", report(&[2], 0.5, 30.0));
        write(
            "eval-test-target-ep000500.json",
            report(&[2, 3], 0.25, 40.0),
        );
        // Not of the pattern: another prefix, more after the number, no number.
        write("eval-test-ep000700.json", report(&[2], 0.9, 10.0));
        write(
            "eval-test-target-ep001500-seed3.json",
            report(&[2], 0.9, 10.0),
        );
        write("eval-test-target-ep.json", report(&[2], 0.9, 10.0));
        let rows = read_eval_series(&dir, "eval-test-target-ep{episode}.json").unwrap();
        let got: Vec<(u32, u32, f64, Option<f64>)> = rows
            .iter()
            .map(|r| (r.episode, r.obstacles, r.success_rate, r.mean_steps_success))
            .collect();
        assert_eq!(
            got,
            [
                (500, 2, 0.25, Some(40.0)),
                (500, 3, 0.25, Some(40.0)),
                (1000, 2, 0.5, Some(30.0))
            ]
        );
        assert!(
            rows.iter()
                .all(|r| r.scenes == 300 && r.wall_time_s.is_nan())
        );

        let err = |pattern: &str| read_eval_series(&dir, pattern).unwrap_err().to_string();
        for pattern in [
            "eval.json",
            "a{episode}b{episode}.json",
            "sub/ep{episode}.json",
        ] {
            assert!(
                err(pattern).contains("holding {episode} once"),
                "{pattern}: {}",
                err(pattern)
            );
        }
        let none = err("eval-near-ep{episode}.json");
        assert!(
            none.contains("no file matches") && none.contains("rearrange-eval-series"),
            "{none}"
        );
        // Two files of one episode (written with and without the zeros).
        write("eval-test-target-ep500.json", report(&[2], 0.9, 10.0));
        let twice = err("eval-test-target-ep{episode}.json");
        assert!(twice.contains("both hold episode 500"), "{twice}");
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn tell_apart_names_at_most_three_settings_and_counts_the_rest() {
        let plain = TrainConfig::default();
        let mut other = plain.clone();
        other.update.rare_probability = 1.0;
        other.learning.gamma = 0.9;
        other.learning.batch_size = 16;
        other.replay.capacity = 1000;
        // A seed of the plain configuration: its own key, so the same label as the first.
        let mut seed_8 = plain.clone();
        seed_8.seed = 8;
        let mut runs = vec![run(plain), run(other), run(seed_8)];
        tell_apart(&mut runs);
        assert_eq!(
            runs[0].label,
            "BUFFER CONTROL + INFORMED LEARNING.BATCH_SIZE = 32, LEARNING.GAMMA = 0.99, \
             REPLAY.CAPACITY = 200000, +1 MORE"
        );
        assert_eq!(
            runs[1].label,
            "BUFFER CONTROL + INFORMED LEARNING.BATCH_SIZE = 16, LEARNING.GAMMA = 0.9, \
             REPLAY.CAPACITY = 1000, +1 MORE"
        );
        assert_eq!(runs[2].label, runs[0].label);
        // Labels already apart are left alone.
        let neither = TrainConfig {
            buffer_control: false,
            informed_exploration: false,
            ..TrainConfig::default()
        };
        let mut runs = vec![run(TrainConfig::default()), run(neither)];
        tell_apart(&mut runs);
        assert_eq!(runs[0].label, "BUFFER CONTROL + INFORMED");
        assert_eq!(runs[1].label, "NEITHER");
    }
}
