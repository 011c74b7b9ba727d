//! `rearrange report`: a results table written from committed `eval --json` reports.
//!
//! ```text
//! rearrange report --spec docs/results.toml                  # the table on stdout
//! rearrange report --spec docs/results.toml --into README.md # replace its marked block
//! rearrange report --spec docs/results.toml --check README.md
//! ```

use std::path::PathBuf;

use anyhow::{Context, bail};
use clap::Args;

use rearrange::report::tables::{TableSpec, block, results_table, splice};
use rearrange::util::write_atomic;

/// Arguments of `rearrange report`.
#[derive(Debug, Args)]
pub struct ReportArgs {
    /// The table's spec: TOML `[[rows]]`, each with a `label` and one source: `files` (eval
    /// --json reports pooled per obstacle count; `obstacles` if they cover only some),
    /// `explore` and `sampler` (one sampler's line of an explore --json file), `checkpoints`
    /// and `iteration` (one line of an imitate run's checkpoint-evals.csv), `counts`, `run`,
    /// `model` and `scenes` (a CSV of success counts), `quoted` (published figures) or
    /// `planner` (an `eval --planner-budget` text report); optional `before`, `after` (text
    /// cells) and `bold`. Top-level: `obstacles` (the columns, default [2, 3, 4]), `all = true`
    /// (a column pooling them), `outcomes = true` (collisions / tool off / object off /
    /// timeouts), `actions = false` (no mean-actions column), `first`, `before`, `after`
    /// (headers). The block it fills in a document is named after the file (`results.toml`
    /// fills `<!-- results:results -->` … `<!-- /results:results -->`).
    #[arg(long, value_name = "FILE.toml")]
    pub spec: PathBuf,
    /// Paths in the spec are relative to this directory (default: the current one).
    #[arg(long, value_name = "DIR", default_value = ".")]
    pub root: PathBuf,
    /// Write the table into this Markdown file's block (atomically; the rest is kept).
    #[arg(long, value_name = "FILE.md", conflicts_with = "check")]
    pub into: Option<PathBuf>,
    /// Exit non-zero unless this Markdown file's block is exactly the table.
    #[arg(long, value_name = "FILE.md")]
    pub check: Option<PathBuf>,
}

/// Runs `rearrange report`.
pub fn run(args: ReportArgs) -> anyhow::Result<()> {
    let spec = TableSpec::load(&args.spec)?;
    let table = results_table(&spec, &args.root)?;
    let name = args
        .spec
        .file_stem()
        .and_then(|s| s.to_str())
        .context("--spec has no file name")?
        .to_string();
    match (&args.into, &args.check) {
        (Some(doc), _) => {
            let text = std::fs::read_to_string(doc)
                .with_context(|| format!("cannot read {}", doc.display()))?;
            let new = splice(&text, &doc.display().to_string(), &name, &table)?;
            write_atomic(doc, new.as_bytes())
                .with_context(|| format!("cannot write {}", doc.display()))?;
            eprintln!("wrote the table `{name}` into {}", doc.display());
        }
        (None, Some(doc)) => {
            let text = std::fs::read_to_string(doc)
                .with_context(|| format!("cannot read {}", doc.display()))?;
            let found = block(&text, &doc.display().to_string(), &name)?;
            if found != table {
                bail!(
                    "{}: the table `{name}` differs from what its reports give; run `rearrange report --spec {} --into {}`",
                    doc.display(),
                    args.spec.display(),
                    doc.display()
                );
            }
            eprintln!("{}: the table `{name}` is its reports'", doc.display());
        }
        (None, None) => print!("{table}"),
    }
    Ok(())
}
