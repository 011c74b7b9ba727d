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

use rearrange::report::tables::{TableSpec, figure_text, results_table, write_spec};
use rearrange::util::write_atomic;

/// Arguments of `rearrange report`.
#[derive(Debug, Args)]
pub struct ReportArgs {
    /// The table's spec: TOML `[[rows]]`, each with a `label` and one source: `files` (eval
    /// --json reports pooled per obstacle count; `obstacles` if they cover only some; with `band`,
    /// eval --breakdown-json files and that band of them),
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
    let name = args
        .spec
        .file_stem()
        .and_then(|s| s.to_str())
        .context("--spec has no file name")?
        .to_string();
    // The document as it is, and with this spec's table and figures written in.
    let written = |doc: &PathBuf| -> anyhow::Result<(String, String)> {
        let text = std::fs::read_to_string(doc)
            .with_context(|| format!("cannot read {}", doc.display()))?;
        let new = write_spec(&text, &doc.display().to_string(), &spec, &name, &args.root)?;
        Ok((text, new))
    };
    let figures = match spec.figures.len() {
        1 => "1 figure".to_string(),
        n => format!("{n} figures"),
    };
    let what = match (spec.rows.is_empty(), spec.figures.len()) {
        (false, 0) => format!("the table `{name}`"),
        (false, _) => format!("the table `{name}` and {figures}"),
        (true, _) => format!("{figures} of `{name}`"),
    };
    match (&args.into, &args.check) {
        (Some(doc), _) => {
            let (_, new) = written(doc)?;
            write_atomic(doc, new.as_bytes())
                .with_context(|| format!("cannot write {}", doc.display()))?;
            eprintln!("wrote {what} into {}", doc.display());
        }
        (None, Some(doc)) => {
            let (old, new) = written(doc)?;
            if old != new {
                bail!(
                    "{} differs from what the reports give ({what}); run `rearrange report --spec {} --into {}`",
                    doc.display(),
                    args.spec.display(),
                    doc.display()
                );
            }
            eprintln!("{}: {what}: as the reports give", doc.display());
        }
        (None, None) => {
            if !spec.rows.is_empty() {
                print!("{}", results_table(&spec, &args.root)?);
            }
            for f in &spec.figures {
                println!("{}: {}", f.name, figure_text(f, &args.root)?);
            }
        }
    }
    Ok(())
}
