//! What a training run records: one [`EpisodeRow`] per episode in `metrics.csv`, one
//! [`EvalRow`] per evaluation in `eval.csv`, and the append-safe [`CsvLog`] that writes them.
//!
//! The logs are append-only: each row is written as one complete line and flushed, so a crash
//! loses at most the line being written. They are not rewritten atomically per row (that would
//! copy the whole file every episode); instead, on resume, [`CsvLog::resume`] cuts the file back
//! to the rows the checkpoint covers (dropping a torn last line and rows written after the
//! checkpoint), so the log always matches the training state.

use serde::{Deserialize, Serialize, de::DeserializeOwned};
use std::fs::{File, OpenOptions};
use std::io::{self, BufRead, BufReader, Seek, Write};
use std::marker::PhantomData;
use std::path::{Path, PathBuf};

/// One row of `metrics.csv`: what happened in training episode `episode`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct EpisodeRow {
    /// Episode number k, 1-based.
    pub episode: u32,
    /// Actions taken.
    pub steps: u32,
    /// How the episode ended, in snake_case: `success`, `collision`, `tool_out_of_bounds`,
    /// `object_out_of_bounds` or `timeout` (the simulator's `Outcome`).
    pub outcome: String,
    /// Undiscounted sum of rewards.
    pub episode_return: f32,
    /// P_exploit of this episode (Eq. 8).
    pub p_exploit: f64,
    /// The planner drove this episode (a demonstration; always false with demonstrations off).
    /// Missing in logs written before demonstrations existed, and read as false there.
    #[serde(default)]
    pub demo: bool,
    /// Actions chosen greedily by the network (the rest were exploration samples).
    pub exploit_actions: u32,
    /// Experiences of this episode that were stored (P_store).
    pub stored: u32,
    /// Buffer length after storing.
    pub buffer_len: u32,
    /// Buffer success ratio after storing.
    pub buffer_success_ratio: f64,
    /// Learning rounds run after this episode.
    pub rounds: u32,
    /// Minibatch steps run after this episode.
    pub learning_steps: u32,
    /// Mean loss (Eq. 2) over those steps; empty if there were none.
    pub mean_loss: Option<f32>,
    /// Mean over those steps' minibatches of max_a Q(x, a; θᵖ); empty if there were none.
    pub mean_max_q: Option<f32>,
    /// Seconds since the start of training (wall clock; the only non-reproducible column).
    pub wall_time_s: f64,
}

/// One row of `eval.csv`: the greedy policy after `episode` training episodes on the fixed
/// evaluation scenes.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct EvalRow {
    /// Training episodes done when evaluated.
    pub episode: u32,
    /// Obstacles per evaluation scene.
    pub obstacles: u32,
    /// Scenes evaluated.
    pub scenes: u32,
    /// Scenes solved.
    pub successes: u32,
    /// successes / scenes.
    pub success_rate: f64,
    /// Lower end of the 95 % Wilson interval of the success rate.
    pub wilson_low: f64,
    /// Upper end of the 95 % Wilson interval.
    pub wilson_high: f64,
    /// Mean actions of the successful episodes; empty if none succeeded.
    pub mean_steps_success: Option<f64>,
    /// Episodes ending in a collision.
    pub collisions: u32,
    /// Episodes ending with the tool out of bounds.
    pub tool_out_of_bounds: u32,
    /// Episodes ending with the object out of bounds.
    pub object_out_of_bounds: u32,
    /// Episodes ending by timeout.
    pub timeouts: u32,
    /// Mean undiscounted return over all scenes.
    pub mean_return: f64,
    /// Seconds since the start of training.
    pub wall_time_s: f64,
}

impl EvalRow {
    /// The row of an evaluation summary `s` (of one obstacle count) after `episode` training
    /// episodes, `wall_time_s` into the run.
    pub fn of_summary(episode: u32, s: &crate::eval::Summary, wall_time_s: f64) -> Self {
        EvalRow {
            episode,
            obstacles: s.obstacles as u32,
            scenes: s.scenes as u32,
            successes: s.successes as u32,
            success_rate: s.success_rate,
            wilson_low: s.wilson_low,
            wilson_high: s.wilson_high,
            mean_steps_success: s.mean_steps_success,
            collisions: s.collisions as u32,
            tool_out_of_bounds: s.tool_out_of_bounds as u32,
            object_out_of_bounds: s.object_out_of_bounds as u32,
            timeouts: s.timeouts as u32,
            mean_return: s.mean_return,
            wall_time_s,
        }
    }
}

/// What a run's `metrics.csv` says about the paper's Fig. 5a claim (Sec. V-D): when, if ever,
/// the replay buffer's success share reached one half.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct BufferSummary {
    /// Episodes logged.
    pub episodes: u32,
    /// Training episodes that ended in a success.
    pub successes: u32,
    /// The first episode after which the buffer's success share was at least 0.5; empty if it
    /// never was (the paper: episode 3,000 with buffer control and informed sampling, 5,000 with
    /// buffer control only, 7,000 with neither).
    pub first_half_share: Option<u32>,
    /// The largest success share after any episode.
    pub max_share: f64,
    /// The first episode after which the share was [`max_share`](Self::max_share); empty for
    /// no rows.
    pub max_share_episode: Option<u32>,
    /// The success share after the last episode.
    pub final_share: f64,
    /// Minibatch steps over the whole run.
    pub learning_steps: u64,
}

impl BufferSummary {
    /// Summarises the rows of one run, in episode order (shares in [0, 1]; all zero for no rows).
    pub fn of(rows: &[EpisodeRow]) -> Self {
        let max_share = rows
            .iter()
            .map(|r| r.buffer_success_ratio)
            .fold(0.0, f64::max);
        Self {
            episodes: rows.len() as u32,
            successes: rows.iter().filter(|r| r.outcome == "success").count() as u32,
            first_half_share: rows
                .iter()
                .find(|r| r.buffer_success_ratio >= 0.5)
                .map(|r| r.episode),
            max_share,
            max_share_episode: rows
                .iter()
                .find(|r| r.buffer_success_ratio == max_share)
                .map(|r| r.episode),
            final_share: rows.last().map_or(0.0, |r| r.buffer_success_ratio),
            learning_steps: rows.iter().map(|r| u64::from(r.learning_steps)).sum(),
        }
    }
}

/// The buffer's success share after episode `episode`; empty if the rows do not reach it.
pub fn share_after(rows: &[EpisodeRow], episode: u32) -> Option<f64> {
    rows.iter()
        .find(|r| r.episode == episode)
        .map(|r| r.buffer_success_ratio)
}

/// Why a log could not be opened or written.
#[derive(Debug, thiserror::Error)]
pub enum CsvLogError {
    /// File-system error.
    #[error("{path}: {source}")]
    Io {
        /// The log file.
        path: PathBuf,
        /// The cause.
        source: io::Error,
    },
    /// The row could not be encoded.
    #[error("{path}: {source}")]
    Csv {
        /// The log file.
        path: PathBuf,
        /// The cause.
        source: csv::Error,
    },
    /// The existing file is not a log of this row type or has too few rows.
    #[error("{path}: {reason}")]
    Mismatch {
        /// The log file.
        path: PathBuf,
        /// What did not match.
        reason: String,
    },
}

/// An append-only CSV log of rows of type `T` with a header line.
pub struct CsvLog<T> {
    path: PathBuf,
    file: File,
    rows: u64,
    line: Vec<u8>,
    _row: PhantomData<T>,
}

impl<T: Serialize + DeserializeOwned + Default> CsvLog<T> {
    /// Creates `path` (which must not exist) with the header of `T`.
    pub fn create(path: &Path) -> Result<Self, CsvLogError> {
        let io_err = |source| CsvLogError::Io {
            path: path.to_path_buf(),
            source,
        };
        let file = OpenOptions::new()
            .write(true)
            .create_new(true)
            .open(path)
            .map_err(io_err)?;
        let mut log = CsvLog {
            path: path.to_path_buf(),
            file,
            rows: 0,
            line: Vec::new(),
            _row: PhantomData,
        };
        let header = header_line::<T>().map_err(|reason| log.mismatch(reason))?;
        log.file
            .write_all(header.as_bytes())
            .and_then(|_| log.file.flush())
            .map_err(io_err)?;
        Ok(log)
    }

    /// Reopens an existing log for a resumed run, keeping exactly its first `keep_rows` rows:
    /// a torn last line and rows written after the checkpoint are cut off. Fails if the header
    /// is not `T`'s, a kept row does not parse, or there are fewer than `keep_rows` full rows.
    pub fn resume(path: &Path, keep_rows: u64) -> Result<Self, CsvLogError> {
        let io_err = |source| CsvLogError::Io {
            path: path.to_path_buf(),
            source,
        };
        let mut file = OpenOptions::new()
            .read(true)
            .write(true)
            .open(path)
            .map_err(io_err)?;
        let expected = header_line::<T>().map_err(|reason| CsvLogError::Mismatch {
            path: path.to_path_buf(),
            reason,
        })?;
        let mut reader = BufReader::new(&file);
        let mut line = String::new();
        reader.read_line(&mut line).map_err(io_err)?;
        if line != expected {
            return Err(CsvLogError::Mismatch {
                path: path.to_path_buf(),
                reason: format!(
                    "header {:?} is not the expected {:?}",
                    line.trim_end(),
                    expected.trim_end()
                ),
            });
        }
        let mut end = line.len() as u64;
        for row in 0..keep_rows {
            line.clear();
            let n = reader.read_line(&mut line).map_err(io_err)?;
            if n == 0 || !line.ends_with('\n') {
                return Err(CsvLogError::Mismatch {
                    path: path.to_path_buf(),
                    reason: format!("has {row} complete rows, the checkpoint needs {keep_rows}"),
                });
            }
            let text = format!("{expected}{line}");
            let mut rdr = csv::Reader::from_reader(text.as_bytes());
            let parsed: Option<Result<T, csv::Error>> = rdr.deserialize().next();
            if !matches!(parsed, Some(Ok(_))) {
                return Err(CsvLogError::Mismatch {
                    path: path.to_path_buf(),
                    reason: format!("row {} does not parse: {:?}", row + 1, line.trim_end()),
                });
            }
            end += n as u64;
        }
        drop(reader);
        file.set_len(end).map_err(io_err)?;
        file.seek(io::SeekFrom::End(0)).map_err(io_err)?;
        Ok(CsvLog {
            path: path.to_path_buf(),
            file,
            rows: keep_rows,
            line: Vec::new(),
            _row: PhantomData,
        })
    }

    /// Appends one row as one complete line and flushes it.
    pub fn append(&mut self, row: &T) -> Result<(), CsvLogError> {
        self.line.clear();
        {
            let mut w = csv::WriterBuilder::new()
                .has_headers(false)
                .from_writer(&mut self.line);
            w.serialize(row).map_err(|source| CsvLogError::Csv {
                path: self.path.clone(),
                source,
            })?;
            w.flush().map_err(|source| CsvLogError::Io {
                path: self.path.clone(),
                source,
            })?;
        }
        self.file
            .write_all(&self.line)
            .and_then(|_| self.file.flush())
            .map_err(|source| CsvLogError::Io {
                path: self.path.clone(),
                source,
            })?;
        self.rows += 1;
        Ok(())
    }

    /// Rows in the log.
    pub fn rows(&self) -> u64 {
        self.rows
    }

    fn mismatch(&self, reason: String) -> CsvLogError {
        CsvLogError::Mismatch {
            path: self.path.clone(),
            reason,
        }
    }
}

/// Reads every row of a log written by [`CsvLog`].
pub fn read_rows<T: DeserializeOwned>(path: &Path) -> Result<Vec<T>, CsvLogError> {
    let mut rdr = csv::Reader::from_path(path).map_err(|source| CsvLogError::Csv {
        path: path.to_path_buf(),
        source,
    })?;
    rdr.deserialize()
        .collect::<Result<Vec<T>, _>>()
        .map_err(|source| CsvLogError::Csv {
            path: path.to_path_buf(),
            source,
        })
}

/// `T`'s CSV header line (serde field names, comma-separated, newline-terminated), taken from
/// serialising `T::default()` with headers.
fn header_line<T: Serialize + Default>() -> Result<String, String> {
    let mut w = csv::Writer::from_writer(Vec::new());
    w.serialize(T::default())
        .map_err(|e| format!("cannot encode a row: {e}"))?;
    let bytes = w
        .into_inner()
        .map_err(|e| format!("cannot encode a row: {e}"))?;
    let text = String::from_utf8(bytes).map_err(|e| e.to_string())?;
    let end = text.find('\n').ok_or("no header line")?;
    Ok(text[..=end].to_string())
}
