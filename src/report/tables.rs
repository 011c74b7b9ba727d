//! Results tables written from committed evaluation reports, never typed by hand.
//!
//! A table is declared by a TOML spec ([`TableSpec`]): one row per policy, each naming the
//! `eval --json` files whose sets it pools per obstacle count (or one sampler's line of an
//! `explore --json` file, or quoting a published figure, or reading the planner's line of an
//! `eval --planner-budget` report). [`results_table`]
//! writes the Markdown table; [`splice`] puts it between the markers
//! `<!-- results:NAME -->` and `<!-- /results:NAME -->` of a document, so a test can check
//! that a committed document holds exactly what the reports say.

use std::path::{Path, PathBuf};

use serde::Deserialize;

use super::summary::thousands;
use crate::dqn::explore::ExploreOutcomes;
use crate::eval::{Summary, pool};

/// Why a table could not be written.
#[derive(Debug, thiserror::Error)]
pub enum ReportError {
    /// A file could not be read.
    #[error("cannot read {path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
    /// The spec is not valid TOML of the expected shape.
    #[error("{path}: invalid table spec: {message}")]
    Spec {
        /// The spec file.
        path: PathBuf,
        /// What was wrong.
        message: String,
    },
    /// An evaluation report is not an `eval --json` file, or lacks an obstacle count.
    #[error("{path}: {message}")]
    Report {
        /// The report.
        path: PathBuf,
        /// What was wrong.
        message: String,
    },
    /// The document has no block of that name, or an unclosed one.
    #[error("{doc}: {message}")]
    Markers {
        /// The document.
        doc: String,
        /// What was wrong.
        message: String,
    },
}

/// The rows of one table (`[[rows]]` in TOML).
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TableSpec {
    /// The obstacle counts of the columns (default 2, 3, 4).
    #[serde(default = "default_obstacles")]
    pub obstacles: Vec<usize>,
    /// Whether a column pools every obstacle count's sets of a row (`all`, after the obstacle
    /// counts; default false).
    #[serde(default)]
    pub all: bool,
    /// Whether a column gives how the failures ended, `collisions / tool off / object off /
    /// timeouts` (pooled counts, one group per obstacle count, joined by `;`), before the
    /// actions (default false).
    #[serde(default)]
    pub outcomes: bool,
    /// The rows, in order.
    pub rows: Vec<RowSpec>,
}

fn default_obstacles() -> Vec<usize> {
    vec![2, 3, 4]
}

/// One row: a label and where its figures come from (exactly one of `files`, `explore`,
/// `quoted`, `planner`).
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RowSpec {
    /// The first cell.
    pub label: String,
    /// `eval --json` files (paths relative to the repository root), pooled per obstacle count.
    #[serde(default)]
    pub files: Vec<PathBuf>,
    /// An `explore --json` file (relative to the repository root): the row is its `sampler`
    /// line's episodes, per obstacle count.
    #[serde(default)]
    pub explore: Option<PathBuf>,
    /// With `explore`: which sampler's line (`uniform` or `informed`).
    #[serde(default)]
    pub sampler: Option<String>,
    /// Published figures, one cell per obstacle count (and one for `all` and one for the
    /// outcomes, if the table has them) and one for the actions.
    #[serde(default)]
    pub quoted: Vec<String>,
    /// An `eval --planner-budget` text report whose planner lines give the planner's row.
    #[serde(default)]
    pub planner: Option<PathBuf>,
    /// With `planner`: what to call the agent of that report in the actions cell.
    #[serde(default = "default_agent")]
    pub agent: String,
}

fn default_agent() -> String {
    "the agent".to_string()
}

impl TableSpec {
    /// Reads a spec file.
    pub fn load(path: &Path) -> Result<TableSpec, ReportError> {
        let text = read(path)?;
        let spec: TableSpec = toml::from_str(&text).map_err(|e| ReportError::Spec {
            path: path.to_path_buf(),
            message: e.to_string(),
        })?;
        for (i, r) in spec.rows.iter().enumerate() {
            let sources = usize::from(!r.files.is_empty())
                + usize::from(r.explore.is_some())
                + usize::from(!r.quoted.is_empty())
                + usize::from(r.planner.is_some());
            if sources != 1 {
                return Err(ReportError::Spec {
                    path: path.to_path_buf(),
                    message: format!(
                        "rows[{i}] ({:?}) must have exactly one of `files`, `explore`, `quoted`, `planner`",
                        r.label
                    ),
                });
            }
            if r.explore.is_some() != r.sampler.is_some() {
                return Err(ReportError::Spec {
                    path: path.to_path_buf(),
                    message: format!(
                        "rows[{i}] ({:?}): `explore` and `sampler` go together",
                        r.label
                    ),
                });
            }
            let columns = spec.columns();
            if !r.quoted.is_empty() && r.quoted.len() != columns + 1 {
                return Err(ReportError::Spec {
                    path: path.to_path_buf(),
                    message: format!(
                        "rows[{i}].quoted has {} cells; the table has {} (one per obstacle count{}{} and the actions)",
                        r.quoted.len(),
                        columns + 1,
                        if spec.all { ", one for `all`" } else { "" },
                        if spec.outcomes {
                            ", one for `outcomes`"
                        } else {
                            ""
                        }
                    ),
                });
            }
            for (on, column) in [(spec.all, "all"), (spec.outcomes, "outcomes")] {
                if on && r.planner.is_some() {
                    return Err(ReportError::Spec {
                        path: path.to_path_buf(),
                        message: format!(
                            "rows[{i}] ({:?}): a `planner` row cannot fill the `{column}` column",
                            r.label
                        ),
                    });
                }
            }
        }
        Ok(spec)
    }

    /// The number of columns before the actions: one per obstacle count, `all` and
    /// `outcomes`.
    fn columns(&self) -> usize {
        self.obstacles.len() + usize::from(self.all) + usize::from(self.outcomes)
    }
}

fn read(path: &Path) -> Result<String, ReportError> {
    std::fs::read_to_string(path).map_err(|source| ReportError::Io {
        path: path.to_path_buf(),
        source,
    })
}

/// `r % [l, h]`, one decimal, as every table here writes a success rate.
pub fn percent_interval(s: &Summary) -> String {
    format!(
        "{:.1} % [{:.1}, {:.1}]",
        100.0 * s.success_rate,
        100.0 * s.wilson_low,
        100.0 * s.wilson_high
    )
}

/// The Markdown table of `spec`, every path relative to `root`.
pub fn results_table(spec: &TableSpec, root: &Path) -> Result<String, ReportError> {
    let mut out = String::from("| policy |");
    for n in &spec.obstacles {
        out.push_str(&format!(" {n} obstacles |"));
    }
    if spec.all {
        out.push_str(" all |");
    }
    if spec.outcomes {
        out.push_str(" collisions / tool off / object off / timeouts |");
    }
    out.push_str(" mean actions of successes |\n|---|");
    for _ in 0..spec.columns() {
        out.push_str("---|");
    }
    out.push_str("---|\n");
    for row in &spec.rows {
        let cells = if !row.quoted.is_empty() {
            row.quoted.clone()
        } else if let Some(p) = &row.planner {
            planner_cells(&root.join(p), &spec.obstacles, &row.agent)?
        } else if let (Some(p), Some(sampler)) = (&row.explore, &row.sampler) {
            pooled_cells(
                &explore_sets(&root.join(p), sampler, &spec.obstacles)?,
                spec,
            )
        } else {
            pooled_cells(&eval_sets(&row.files, root, &spec.obstacles)?, spec)
        };
        out.push_str(&format!("| {} | {} |\n", row.label, cells.join(" | ")));
    }
    Ok(out)
}

/// The sets of `files`' `eval --json` reports, each of which must have every obstacle count.
fn eval_sets(
    files: &[PathBuf],
    root: &Path,
    obstacles: &[usize],
) -> Result<Vec<Summary>, ReportError> {
    let mut sets: Vec<Summary> = Vec::new();
    for f in files {
        let path = root.join(f);
        let summaries: Vec<Summary> =
            serde_json::from_str(&read(&path)?).map_err(|e| ReportError::Report {
                path: path.clone(),
                message: format!("not an `eval --json` file: {e}"),
            })?;
        for &n in obstacles {
            if !summaries.iter().any(|s| s.obstacles == n) {
                return Err(ReportError::Report {
                    path: path.clone(),
                    message: format!("has no set with {n} obstacles"),
                });
            }
        }
        sets.extend(summaries);
    }
    Ok(sets)
}

/// One line of an `explore --json` file (the fields a table uses): the sampler, the obstacle
/// count, and the counts as `explore` writes them.
#[derive(Deserialize)]
struct ExploreLine {
    sampler: String,
    obstacles: usize,
    #[serde(flatten)]
    counts: ExploreOutcomes,
}

/// `sampler`'s lines of an `explore --json` file as sets, one per obstacle count
/// ([`ExploreOutcomes::summary`]).
fn explore_sets(
    path: &Path,
    sampler: &str,
    obstacles: &[usize],
) -> Result<Vec<Summary>, ReportError> {
    let lines: Vec<ExploreLine> =
        serde_json::from_str(&read(path)?).map_err(|e| ReportError::Report {
            path: path.to_path_buf(),
            message: format!("not an `explore --json` file: {e}"),
        })?;
    obstacles
        .iter()
        .map(|&n| {
            lines
                .iter()
                .find(|l| l.sampler == sampler && l.obstacles == n)
                .map(|l| l.counts.summary(n))
                .ok_or_else(|| ReportError::Report {
                    path: path.to_path_buf(),
                    message: format!("has no `{sampler}` line with {n} obstacles"),
                })
        })
        .collect()
}

/// A row's cells from its sets: each obstacle count's pooled rate, then `all` and the
/// outcomes if the table has them, then the mean actions.
fn pooled_cells(sets: &[Summary], spec: &TableSpec) -> Vec<String> {
    let obstacles = &spec.obstacles;
    let pooled: Vec<Summary> = obstacles
        .iter()
        .map(|&n| pool(sets.iter().filter(|s| s.obstacles == n)))
        .collect();
    let mut cells: Vec<String> = pooled.iter().map(percent_interval).collect();
    if spec.all {
        let every = pool(sets.iter().filter(|s| obstacles.contains(&s.obstacles)));
        cells.push(format!(
            "{} of {} ({})",
            thousands(every.successes as u64),
            thousands(every.scenes as u64),
            percent_interval(&every)
        ));
    }
    if spec.outcomes {
        let ends: Vec<String> = pooled
            .iter()
            .map(|s| {
                format!(
                    "{} / {} / {} / {}",
                    s.collisions, s.tool_out_of_bounds, s.object_out_of_bounds, s.timeouts
                )
            })
            .collect();
        cells.push(ends.join("; "));
    }
    let actions: Vec<String> = pooled
        .iter()
        .map(|s| {
            s.mean_steps_success
                .map_or("–".into(), |m| format!("{m:.1}"))
        })
        .collect();
    cells.push(actions.join(" / "));
    cells
}

/// The planner's success per obstacle count from the `planner solved k/n` lines of an
/// `eval --planner-budget` report, and the agent's action ratios on the scenes both solve.
fn planner_cells(
    path: &Path,
    obstacles: &[usize],
    agent: &str,
) -> Result<Vec<String>, ReportError> {
    let text = read(path)?;
    let bad = |message: String| ReportError::Report {
        path: path.to_path_buf(),
        message,
    };
    let mut solved = Vec::new();
    let mut ratios = Vec::new();
    for line in text.lines().map(str::trim) {
        let Some(rest) = line.strip_prefix("planner solved ") else {
            continue;
        };
        let (k_n, tail) = rest
            .split_once(';')
            .ok_or_else(|| bad(format!("unexpected planner line {line:?}")))?;
        let (k, n) = k_n
            .split_once('/')
            .and_then(|(k, n)| Some((k.parse::<f64>().ok()?, n.parse::<f64>().ok()?)))
            .ok_or_else(|| bad(format!("unexpected planner count in {line:?}")))?;
        solved.push(format!("{:.1} %", 100.0 * k / n));
        let ratio = tail
            .rsplit_once("agent/planner actions ")
            .map(|(_, r)| r.trim().to_string())
            .ok_or_else(|| bad(format!("no action ratio in {line:?}")))?;
        ratios.push(ratio);
    }
    if solved.len() != obstacles.len() {
        return Err(bad(format!(
            "{} planner lines; the table has {} obstacle counts",
            solved.len(),
            obstacles.len()
        )));
    }
    solved.push(format!(
        "{agent} takes {} × its actions on scenes both solve",
        ratios.join(" / ")
    ));
    Ok(solved)
}

/// `doc` with the block between `<!-- results:NAME -->` and `<!-- /results:NAME -->` replaced
/// by `table` (`doc_name` names the document in errors).
pub fn splice(doc: &str, doc_name: &str, name: &str, table: &str) -> Result<String, ReportError> {
    let (a, b) = block_range(doc, doc_name, name)?;
    Ok(format!("{}\n{}{}", &doc[..a], table, &doc[b..]))
}

/// The block between the markers of `name` in `doc`, as [`splice`] writes it.
pub fn block<'a>(doc: &'a str, doc_name: &str, name: &str) -> Result<&'a str, ReportError> {
    let (a, b) = block_range(doc, doc_name, name)?;
    Ok(doc[a..b].strip_prefix('\n').unwrap_or(&doc[a..b]))
}

/// The byte range between the end of the opening marker of `name` and the start of its
/// closing one.
fn block_range(doc: &str, doc_name: &str, name: &str) -> Result<(usize, usize), ReportError> {
    let (open, close) = markers(name);
    let missing = |what: &str| ReportError::Markers {
        doc: doc_name.to_string(),
        message: format!("no {what} marker for the table `{name}`"),
    };
    let a = doc.find(&open).ok_or_else(|| missing(&open))? + open.len();
    let b = a + doc[a..].find(&close).ok_or_else(|| missing(&close))?;
    Ok((a, b))
}

fn markers(name: &str) -> (String, String) {
    (
        format!("<!-- results:{name} -->"),
        format!("<!-- /results:{name} -->"),
    )
}
