//! `rearrange pool`: success over several evaluation sets of one policy, from their
//! `eval --json` files (e.g. the test set and fresh sets of `eval --seed 1`, `--seed 2`, …).

use std::collections::BTreeMap;
use std::path::PathBuf;

use anyhow::{Context, bail};
use clap::Args;

use rearrange::eval::{Summary, pool};
use rearrange::util::write_atomic;

use rearrange::eval::{TABLE_HEADER, table_row, table_row_labelled};
use rearrange::report::runs::read_eval_json;

/// Arguments of `rearrange pool`.
#[derive(Debug, Args)]
pub struct PoolArgs {
    /// `eval --json` files, each of one policy's scene sets (one per obstacle count), e.g. of
    /// `eval --seed 0` … `eval --seed 4`. Sets of one obstacle count are pooled; a file given
    /// twice is refused, since its sets would count twice.
    #[arg(required = true, value_name = "FILE")]
    pub files: Vec<PathBuf>,
    /// Write the pooled summaries as JSON, in the format of `eval --json` (so that pooled
    /// files can be pooled again).
    #[arg(long, value_name = "FILE")]
    pub json: Option<PathBuf>,
}

/// Runs `rearrange pool`: one row per obstacle count, and a row of all of them when there are
/// several.
pub fn run(args: PoolArgs) -> anyhow::Result<()> {
    let mut by_obstacles: BTreeMap<usize, Vec<Summary>> = BTreeMap::new();
    // The same file by two names counts as given twice.
    let same = |p: &PathBuf| std::fs::canonicalize(p).unwrap_or_else(|_| p.clone());
    let canonical: Vec<PathBuf> = args.files.iter().map(same).collect();
    for (i, path) in args.files.iter().enumerate() {
        if canonical[..i].contains(&canonical[i]) {
            bail!(
                "{}: given twice; its sets would count twice",
                path.display()
            );
        }
        for s in read_summaries(path)? {
            by_obstacles.entry(s.obstacles).or_default().push(s);
        }
    }
    let pooled: Vec<Summary> = by_obstacles.values().map(pool).collect();
    let plural =
        |n: usize, one: &str, many: &str| format!("{n} {}", if n == 1 { one } else { many });
    println!(
        "{} in {}",
        plural(by_obstacles.values().map(Vec::len).sum(), "set", "sets"),
        plural(args.files.len(), "file", "files")
    );
    println!("{TABLE_HEADER}");
    for s in &pooled {
        println!("{}", table_row(s));
    }
    if pooled.len() > 1 {
        println!("{}", table_row_labelled("all", &pool(&pooled)));
    }
    if let Some(path) = &args.json {
        let text = serde_json::to_string_pretty(&pooled)?;
        write_atomic(path, text.as_bytes())
            .with_context(|| format!("cannot write {}", path.display()))?;
    }
    Ok(())
}

/// The summaries of an `eval --json` file, each checked ([`Summary::check`]), with at most
/// one per obstacle count.
fn read_summaries(path: &std::path::Path) -> anyhow::Result<Vec<Summary>> {
    let summaries = read_eval_json(path)?;
    if summaries.is_empty() {
        bail!("{}: holds no evaluation set", path.display());
    }
    for (i, s) in summaries.iter().enumerate() {
        if summaries[..i].iter().any(|o| o.obstacles == s.obstacles) {
            bail!(
                "{}: two sets with {} obstacles; one file holds one set per obstacle count",
                path.display(),
                s.obstacles
            );
        }
        s.check().map_err(|e| {
            anyhow::anyhow!(
                "{}: the set with {} obstacles: {e}",
                path.display(),
                s.obstacles
            )
        })?;
    }
    Ok(summaries)
}
