//! Results tables written from committed evaluation reports, never typed by hand.
//!
//! A table is declared by a TOML spec ([`TableSpec`]): one row per policy, each naming the
//! `eval --json` files whose sets it pools per obstacle count (or one sampler's line of an
//! `explore --json` file, or one iteration of an `imitate` run's `checkpoint-evals.csv`, or
//! quoting a published figure, or reading the planner's line of an `eval --planner-budget`
//! report), with optional text columns before and after the rates. [`results_table`]
//! writes the Markdown table; [`splice`] puts it between the markers
//! `<!-- results:NAME -->` and `<!-- /results:NAME -->` of a document, so a test can check
//! that a committed document holds exactly what the reports say. Single figures in prose
//! ([`FigureSpec`]) are written the same way between `<!-- figure:NAME -->` and
//! `<!-- /figure -->` ([`splice_figures`]).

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
    /// The first column's header (default `policy`).
    #[serde(default = "default_first")]
    pub first: String,
    /// Headers of text columns between the label and the rates; each row gives one cell per
    /// header in its `before`.
    #[serde(default)]
    pub before: Vec<String>,
    /// Headers of text columns after the last figure; each row gives one cell per header in its
    /// `after`.
    #[serde(default)]
    pub after: Vec<String>,
    /// Whether the last figure column gives the mean actions of successes (default true).
    #[serde(default = "default_true")]
    pub actions: bool,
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
    /// The rows, in order (none for a spec of figures only).
    #[serde(default)]
    pub rows: Vec<RowSpec>,
    /// Single figures for prose (`[[figures]]`), each written between the markers
    /// `<!-- figure:NAME -->` and `<!-- /figure -->` of a document.
    #[serde(default)]
    pub figures: Vec<FigureSpec>,
}

/// One figure in prose: the sets of some `eval --json` reports with one or more obstacle
/// counts, pooled.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FigureSpec {
    /// Its name in the document's markers (lower-case letters, digits and `-`).
    pub name: String,
    /// `eval --json` files (paths relative to the repository root), pooled.
    pub files: Vec<PathBuf>,
    /// The obstacle count of the sets (`2`), or the counts pooled together (`[2, 3, 4]`).
    pub obstacles: Counts,
    /// How it is written (default `rate`).
    #[serde(default)]
    pub form: FigureForm,
    /// The files are `eval --breakdown-json` files, and the figure is their band of this
    /// label (as a table row's `band`).
    #[serde(default)]
    pub band: Option<String>,
}

/// One obstacle count or several, as a spec writes them (`2` or `[2, 3, 4]`).
#[derive(Clone, Debug, Deserialize)]
#[serde(untagged)]
pub enum Counts {
    /// One count.
    One(usize),
    /// Several, pooled.
    Many(Vec<usize>),
}

impl Counts {
    /// The counts.
    pub fn as_slice(&self) -> &[usize] {
        match self {
            Counts::One(n) => std::slice::from_ref(n),
            Counts::Many(v) => v,
        }
    }
}

/// How a [`FigureSpec`] is written.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum FigureForm {
    /// `96.3 % [93.6, 97.9]`.
    #[default]
    Rate,
    /// `96.3 %`.
    Percent,
    /// `289 of 300 (96.3 % [93.6, 97.9])`.
    Count,
}

fn default_obstacles() -> Vec<usize> {
    vec![2, 3, 4]
}

fn default_first() -> String {
    "policy".to_string()
}

fn default_true() -> bool {
    true
}

/// The obstacle count of the test set in an `imitate` run's `checkpoint-evals.csv` (the
/// training count; the file does not name it).
pub const CHECKPOINT_OBSTACLES: usize = 2;

/// One row: a label and where its figures come from (exactly one of `files`, `explore`,
/// `checkpoints`, `counts`, `quoted`, `planner`).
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
    /// An `imitate` run's `checkpoint-evals.csv` (relative to the repository root): the row is
    /// its `iteration`'s test set, which has [`CHECKPOINT_OBSTACLES`] obstacles; the other
    /// counts' cells are `–`, and so is the mean action count, which the file lacks.
    #[serde(default)]
    pub checkpoints: Option<PathBuf>,
    /// With `checkpoints`: which iteration's line.
    #[serde(default)]
    pub iteration: Option<usize>,
    /// A CSV of success counts with the columns `run`, `model` and `test{N}_successes` for
    /// each of the table's obstacle counts N (relative to the repository root): the row is the
    /// line of `run` and `model`, each count out of `scenes`. Outcomes and actions are `–`.
    #[serde(default)]
    pub counts: Option<PathBuf>,
    /// With `counts`: the `run` column's value.
    #[serde(default)]
    pub run: Option<String>,
    /// With `counts`: the `model` column's value.
    #[serde(default)]
    pub model: Option<String>,
    /// With `counts`: the scenes of each set.
    #[serde(default)]
    pub scenes: Option<usize>,
    /// With `files`: the obstacle counts its reports cover, if not all of the table's; the
    /// others' cells are `–`.
    #[serde(default)]
    pub obstacles: Option<Vec<usize>>,
    /// With `files`: they are `eval --breakdown-json` files, and the row is their band of this
    /// label (e.g. `free, < 15 cm`) for each obstacle count.
    #[serde(default)]
    pub band: Option<String>,
    /// The cells of the table's `before` columns.
    #[serde(default)]
    pub before: Vec<String>,
    /// The cells of the table's `after` columns.
    #[serde(default)]
    pub after: Vec<String>,
    /// Whether the label and the figures are set in bold.
    #[serde(default)]
    pub bold: bool,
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
        if spec.rows.is_empty() && spec.figures.is_empty() {
            return Err(ReportError::Spec {
                path: path.to_path_buf(),
                message: "has neither `[[rows]]` nor `[[figures]]`".into(),
            });
        }
        for (i, f) in spec.figures.iter().enumerate() {
            let bad = |message: String| ReportError::Spec {
                path: path.to_path_buf(),
                message: format!("figures[{i}] ({:?}): {message}", f.name),
            };
            let valid = |c: char| c.is_ascii_lowercase() || c.is_ascii_digit() || c == '-';
            if f.name.is_empty() || !f.name.chars().all(valid) {
                return Err(bad("a name is lower-case letters, digits and `-`".into()));
            }
            if spec.figures[..i].iter().any(|g| g.name == f.name) {
                return Err(bad("the name is used twice".into()));
            }
            if f.files.is_empty() {
                return Err(bad("`files` is empty".into()));
            }
            if f.obstacles.as_slice().is_empty() {
                return Err(bad("`obstacles` is empty".into()));
            }
        }
        for (i, r) in spec.rows.iter().enumerate() {
            let sources = usize::from(!r.files.is_empty())
                + usize::from(r.explore.is_some())
                + usize::from(r.checkpoints.is_some())
                + usize::from(r.counts.is_some())
                + usize::from(!r.quoted.is_empty())
                + usize::from(r.planner.is_some());
            let bad = |message: String| ReportError::Spec {
                path: path.to_path_buf(),
                message: format!("rows[{i}] ({:?}){message}", r.label),
            };
            if sources != 1 {
                return Err(bad(
                    " must have exactly one of `files`, `explore`, `checkpoints`, `counts`, `quoted`, `planner`"
                        .into(),
                ));
            }
            let with_counts = [r.run.is_some(), r.model.is_some(), r.scenes.is_some()];
            if with_counts.iter().any(|&b| b != r.counts.is_some()) {
                return Err(bad(
                    ": `counts`, `run`, `model` and `scenes` go together".into()
                ));
            }
            if r.checkpoints.is_some() != r.iteration.is_some() {
                return Err(bad(": `checkpoints` and `iteration` go together".into()));
            }
            if r.checkpoints.is_some() && !spec.obstacles.contains(&CHECKPOINT_OBSTACLES) {
                return Err(bad(format!(
                    ": a `checkpoints` row has {CHECKPOINT_OBSTACLES} obstacles, a count the table lacks"
                )));
            }
            if let Some(counts) = &r.obstacles {
                if r.files.is_empty() {
                    return Err(bad(": `obstacles` goes only with `files`".into()));
                }
                if let Some(n) = counts.iter().find(|n| !spec.obstacles.contains(n)) {
                    return Err(bad(format!(
                        ".obstacles has {n}, which is not one of the table's {:?}",
                        spec.obstacles
                    )));
                }
            }
            for (cells, headers, field) in [
                (&r.before, &spec.before, "before"),
                (&r.after, &spec.after, "after"),
            ] {
                if cells.len() != headers.len() {
                    return Err(bad(format!(
                        ".{field} has {} cells; the table's `{field}` has {} headers",
                        cells.len(),
                        headers.len()
                    )));
                }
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
            let figures = spec.figures();
            if !r.quoted.is_empty() && r.quoted.len() != figures {
                return Err(ReportError::Spec {
                    path: path.to_path_buf(),
                    message: format!(
                        "rows[{i}].quoted has {} cells; the table has {} (one per obstacle count{}{}{})",
                        r.quoted.len(),
                        figures,
                        if spec.all { ", one for `all`" } else { "" },
                        if spec.outcomes {
                            ", one for `outcomes`"
                        } else {
                            ""
                        },
                        if spec.actions { " and the actions" } else { "" }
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

    /// The number of figure columns: [`Self::columns`] and the actions, if the table has them.
    fn figures(&self) -> usize {
        self.columns() + usize::from(self.actions)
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
    let mut headers = vec![spec.first.clone()];
    headers.extend(spec.before.iter().cloned());
    headers.extend(spec.obstacles.iter().map(|n| format!("{n} obstacles")));
    if spec.all {
        headers.push("all".into());
    }
    if spec.outcomes {
        headers.push("collisions / tool off / object off / timeouts".into());
    }
    if spec.actions {
        headers.push("mean actions of successes".into());
    }
    headers.extend(spec.after.iter().cloned());
    let mut out = format!("| {} |\n|", headers.join(" | "));
    for _ in &headers {
        out.push_str("---|");
    }
    out.push('\n');
    for row in &spec.rows {
        let mut figures = if !row.quoted.is_empty() {
            row.quoted.clone()
        } else if let Some(p) = &row.planner {
            let mut cells = planner_cells(&root.join(p), &spec.obstacles, &row.agent)?;
            if !spec.actions {
                cells.pop();
            }
            cells
        } else if let (Some(p), Some(sampler)) = (&row.explore, &row.sampler) {
            pooled_cells(
                &explore_sets(&root.join(p), sampler, &spec.obstacles)?,
                &spec.obstacles,
                Known::All,
                spec,
            )
        } else if let (Some(p), Some(run), Some(model), Some(scenes)) =
            (&row.counts, &row.run, &row.model, row.scenes)
        {
            let sets = counted_sets(&root.join(p), run, model, scenes, &spec.obstacles)?;
            pooled_cells(&sets, &spec.obstacles, Known::SuccessesOnly, spec)
        } else if let (Some(p), Some(it)) = (&row.checkpoints, row.iteration) {
            pooled_cells(
                &[checkpoint_set(&root.join(p), it)?],
                &[CHECKPOINT_OBSTACLES],
                Known::NoActions,
                spec,
            )
        } else {
            let counts = row.obstacles.as_deref().unwrap_or(&spec.obstacles);
            pooled_cells(
                &eval_sets(&row.files, root, counts, row.band.as_deref())?,
                counts,
                Known::All,
                spec,
            )
        };
        let mut label = row.label.clone();
        if row.bold {
            label = bold(&label);
            for c in figures.iter_mut().filter(|c| c.as_str() != DASH) {
                *c = bold(c);
            }
        }
        let mut cells = vec![label];
        cells.extend(row.before.iter().cloned());
        cells.extend(figures);
        cells.extend(row.after.iter().cloned());
        out.push_str(&format!("| {} |\n", cells.join(" | ")));
    }
    Ok(out)
}

/// What a row's sets hold beyond successes and scenes: `eval` and `explore` reports hold
/// everything, `checkpoint-evals.csv` no action counts, a file of success counts nothing more.
/// (Pooling would turn a missing action count into 0, so the cells say `–` instead.)
#[derive(Clone, Copy, PartialEq, Eq)]
enum Known {
    All,
    NoActions,
    SuccessesOnly,
}

/// The cell of a figure a row does not have.
const DASH: &str = "–";

fn bold(cell: &str) -> String {
    format!("**{cell}**")
}

/// `counts` with the rate and Wilson interval of its counts, and no mean action count (for
/// files that have none).
fn without_actions(counts: &Summary) -> Summary {
    Summary {
        mean_steps_success: None,
        ..pool([counts])
    }
}

/// The sets of the line of `run` and `model` in a CSV of success counts, one per obstacle
/// count of `obstacles`, each out of `scenes` (outcomes not known, left at 0).
fn counted_sets(
    path: &Path,
    run: &str,
    model: &str,
    scenes: usize,
    obstacles: &[usize],
) -> Result<Vec<Summary>, ReportError> {
    let bad = |message: String| ReportError::Report {
        path: path.to_path_buf(),
        message,
    };
    let text = read(path)?;
    let mut reader = csv::Reader::from_reader(text.as_bytes());
    let headers = reader
        .headers()
        .map_err(|e| bad(format!("not a CSV file: {e}")))?
        .clone();
    let column = |name: &str| {
        headers
            .iter()
            .position(|h| h == name)
            .ok_or_else(|| bad(format!("has no column `{name}`")))
    };
    let (run_at, model_at) = (column("run")?, column("model")?);
    let count_at: Vec<usize> = obstacles
        .iter()
        .map(|n| column(&format!("test{n}_successes")))
        .collect::<Result<_, _>>()?;
    for record in reader.records() {
        let record = record.map_err(|e| bad(format!("not a CSV file: {e}")))?;
        if record.get(run_at) != Some(run) || record.get(model_at) != Some(model) {
            continue;
        }
        return obstacles
            .iter()
            .zip(&count_at)
            .map(|(&n, &at)| {
                let successes: usize = record
                    .get(at)
                    .and_then(|c| c.parse().ok())
                    .filter(|&k| k <= scenes)
                    .ok_or_else(|| {
                        bad(format!(
                            "{run:?}, {model:?}: test{n}_successes is not a count of 0 to {scenes}"
                        ))
                    })?;
                let counts = Summary {
                    obstacles: n,
                    scenes,
                    successes,
                    ..Summary::default()
                };
                Ok(without_actions(&counts))
            })
            .collect();
    }
    Err(bad(format!(
        "has no line of run {run:?} and model {model:?}"
    )))
}

/// The test set of iteration `iteration` of an `imitate` run's `checkpoint-evals.csv`, as a
/// set of [`CHECKPOINT_OBSTACLES`] obstacles without a mean action count; its rate must be
/// that of its counts.
fn checkpoint_set(path: &Path, iteration: usize) -> Result<Summary, ReportError> {
    #[derive(Deserialize)]
    struct Line {
        iteration: usize,
        test_successes: usize,
        test_rate: f64,
        test_collisions: usize,
        test_tool_out: usize,
        test_object_out: usize,
        test_timeouts: usize,
    }
    let bad = |message: String| ReportError::Report {
        path: path.to_path_buf(),
        message,
    };
    let text = read(path)?;
    let mut reader = csv::Reader::from_reader(text.as_bytes());
    for line in reader.deserialize::<Line>() {
        let l = line.map_err(|e| bad(format!("not a `checkpoint-evals.csv` file: {e}")))?;
        if l.iteration != iteration {
            continue;
        }
        let counts = Summary {
            obstacles: CHECKPOINT_OBSTACLES,
            scenes: l.test_successes
                + l.test_collisions
                + l.test_tool_out
                + l.test_object_out
                + l.test_timeouts,
            successes: l.test_successes,
            collisions: l.test_collisions,
            tool_out_of_bounds: l.test_tool_out,
            object_out_of_bounds: l.test_object_out,
            timeouts: l.test_timeouts,
            ..Summary::default()
        };
        let set = without_actions(&counts);
        if (set.success_rate - l.test_rate).abs() > 5e-5 {
            return Err(bad(format!(
                "iteration {iteration}: test_rate {} is not {} of {} scenes",
                l.test_rate, set.successes, set.scenes
            )));
        }
        return Ok(set);
    }
    Err(bad(format!("has no iteration {iteration}")))
}

/// The sets of `files`' `eval --json` reports, each of which must have every obstacle count;
/// with `band`, of their `eval --breakdown-json` bands of that label.
fn eval_sets(
    files: &[PathBuf],
    root: &Path,
    obstacles: &[usize],
    band: Option<&str>,
) -> Result<Vec<Summary>, ReportError> {
    let mut sets: Vec<Summary> = Vec::new();
    for f in files {
        let path = root.join(f);
        let text = read(&path)?;
        let summaries: Vec<Summary> = match band {
            None => serde_json::from_str(&text).map_err(|e| ReportError::Report {
                path: path.clone(),
                message: format!("not an `eval --json` file: {e}"),
            })?,
            Some(label) => {
                let bands: Vec<crate::eval::Band> =
                    serde_json::from_str(&text).map_err(|e| ReportError::Report {
                        path: path.clone(),
                        message: format!("not an `eval --breakdown-json` file: {e}"),
                    })?;
                bands
                    .into_iter()
                    .filter(|b| b.band == label)
                    .map(|b| b.summary)
                    .collect()
            }
        };
        for &n in obstacles {
            if !summaries.iter().any(|s| s.obstacles == n) {
                let what = band.map_or(String::new(), |b| format!(" in band `{b}`"));
                return Err(ReportError::Report {
                    path: path.clone(),
                    message: format!("has no set{what} with {n} obstacles"),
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

/// A row's cells from its sets, which cover the obstacle counts `have`: each of the table's
/// counts' pooled rate (`–` for a count not in `have`), then `all` and the outcomes if the
/// table has them, then the mean actions if it has them (`–` where `known` lacks them).
fn pooled_cells(sets: &[Summary], have: &[usize], known: Known, spec: &TableSpec) -> Vec<String> {
    let obstacles = &spec.obstacles;
    let pooled: Vec<Option<Summary>> = obstacles
        .iter()
        .map(|&n| {
            have.contains(&n)
                .then(|| pool(sets.iter().filter(|s| s.obstacles == n)))
        })
        .collect();
    let or_dash = |f: &dyn Fn(&Summary) -> String| -> Vec<String> {
        pooled
            .iter()
            .map(|p| p.as_ref().map_or(DASH.to_string(), f))
            .collect()
    };
    let mut cells = or_dash(&percent_interval);
    if spec.all {
        let every = pool(
            sets.iter()
                .filter(|s| obstacles.contains(&s.obstacles) && have.contains(&s.obstacles)),
        );
        cells.push(format!(
            "{} of {} ({})",
            thousands(every.successes as u64),
            thousands(every.scenes as u64),
            percent_interval(&every)
        ));
    }
    if spec.outcomes {
        let ends = or_dash(&|s: &Summary| match known {
            Known::All | Known::NoActions => format!(
                "{} / {} / {} / {}",
                s.collisions, s.tool_out_of_bounds, s.object_out_of_bounds, s.timeouts
            ),
            Known::SuccessesOnly => DASH.into(),
        });
        cells.push(ends.join("; "));
    }
    if spec.actions {
        let actions = or_dash(&|s: &Summary| match (known, s.mean_steps_success) {
            (Known::All, Some(m)) => format!("{m:.1}"),
            _ => DASH.into(),
        });
        cells.push(actions.join(" / "));
    }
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

/// The text of `figure`, every path relative to `root`.
pub fn figure_text(figure: &FigureSpec, root: &Path) -> Result<String, ReportError> {
    let counts = figure.obstacles.as_slice();
    let sets = eval_sets(&figure.files, root, counts, figure.band.as_deref())?;
    let s = pool(sets.iter().filter(|s| counts.contains(&s.obstacles)));
    Ok(match figure.form {
        FigureForm::Rate => percent_interval(&s),
        FigureForm::Percent => format!("{:.1} %", 100.0 * s.success_rate),
        FigureForm::Count => format!(
            "{} of {} ({})",
            thousands(s.successes as u64),
            thousands(s.scenes as u64),
            percent_interval(&s)
        ),
    })
}

/// `doc` with every figure of `spec` written between its markers `<!-- figure:NAME -->` and
/// `<!-- /figure -->` (each must appear at least once; every occurrence is rewritten).
pub fn splice_figures(
    doc: &str,
    doc_name: &str,
    spec: &TableSpec,
    root: &Path,
) -> Result<String, ReportError> {
    let mut out = doc.to_string();
    for f in &spec.figures {
        let text = figure_text(f, root)?;
        let open = figure_marker(&f.name);
        let mut next = String::with_capacity(out.len());
        let mut rest = out.as_str();
        let mut seen = false;
        while let Some(a) = rest.find(&open) {
            let after = &rest[a + open.len()..];
            let b = after
                .find(FIGURE_CLOSE)
                .ok_or_else(|| ReportError::Markers {
                    doc: doc_name.to_string(),
                    message: format!("the figure `{}` has no {FIGURE_CLOSE}", f.name),
                })?;
            next.push_str(&rest[..a + open.len()]);
            next.push_str(&text);
            rest = &after[b..];
            seen = true;
        }
        if !seen {
            return Err(ReportError::Markers {
                doc: doc_name.to_string(),
                message: format!("no {open} marker for the figure `{}`", f.name),
            });
        }
        next.push_str(rest);
        out = next;
    }
    Ok(out)
}

/// `doc` with what `spec` writes into it: its table (if it has rows) in the block named
/// `name`, and every one of its figures ([`splice`], [`splice_figures`]).
pub fn write_spec(
    doc: &str,
    doc_name: &str,
    spec: &TableSpec,
    name: &str,
    root: &Path,
) -> Result<String, ReportError> {
    let with_table = if spec.rows.is_empty() {
        doc.to_string()
    } else {
        splice(doc, doc_name, name, &results_table(spec, root)?)?
    };
    splice_figures(&with_table, doc_name, spec, root)
}

const FIGURE_CLOSE: &str = "<!-- /figure -->";

fn figure_marker(name: &str) -> String {
    format!("<!-- figure:{name} -->")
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
