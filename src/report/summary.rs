//! The tables of training runs as they stand, from their logs alone (`rearrange summary`,
//! `rearrange ablation`): one row per run (the buffer's success share after given episodes and
//! at its largest, the first episode at which it reached one half, the training successes, the
//! evaluations during training with a success, the final success rates, the minibatch steps and
//! the wall time), then one row per configuration (the seed mean of each share and the final
//! successes pooled over seeds and obstacle counts, with a 95 % Wilson interval). Markdown,
//! padded so that the tables also read in a terminal.

use std::path::PathBuf;

use crate::dqn::metrics::{BufferSummary, share_after};
use crate::dqn::run::read_timing;
use crate::eval::pool;

use super::runs::{RunLogs, final_eval_older_than_policy};

/// `n` with a comma between groups of three digits: 10000 → "10,000".
pub fn thousands(n: u64) -> String {
    let digits = n.to_string();
    let mut out = String::new();
    for (i, c) in digits.chars().enumerate() {
        if i > 0 && (digits.len() - i).is_multiple_of(3) {
            out.push(',');
        }
        out.push(c);
    }
    out
}

/// A share in [0, 1] as a percentage with three decimals, or "–" when there is none.
fn share_cell(share: Option<f64>) -> String {
    share.map_or_else(|| "–".to_string(), |s| format!("{:.3} %", 100.0 * s))
}

/// A table as Markdown, each column padded to its widest cell.
fn markdown(header: &[String], rows: &[Vec<String>]) -> String {
    let width = |j: usize| {
        rows.iter()
            .map(|r| r[j].chars().count())
            .chain([header[j].chars().count(), 3])
            .max()
            .unwrap_or(3)
    };
    let widths: Vec<usize> = (0..header.len()).map(width).collect();
    let line = |cells: &[String]| {
        let padded: Vec<String> = cells
            .iter()
            .zip(&widths)
            .map(|(c, &w)| format!("{c}{}", " ".repeat(w - c.chars().count())))
            .collect();
        format!("| {} |\n", padded.join(" | "))
    };
    let mut out = line(header);
    let rule: Vec<String> = widths.iter().map(|&w| "-".repeat(w)).collect();
    out.push_str(&line(&rule));
    for r in rows {
        out.push_str(&line(r));
    }
    out
}

/// The obstacle counts of a run's final evaluation, in file order.
fn final_obstacles(run: &RunLogs) -> Option<Vec<usize>> {
    run.final_eval
        .as_ref()
        .map(|s| s.iter().map(|s| s.obstacles).collect())
}

/// The per-run table (Markdown) of `runs`, with shares after each episode of `at`.
pub fn run_table(runs: &[(PathBuf, RunLogs)], at: &[u32]) -> String {
    let obstacles = runs.iter().find_map(|(_, r)| final_obstacles(r));
    let list = |v: &[usize]| {
        v.iter()
            .map(|n| n.to_string())
            .collect::<Vec<_>>()
            .join(" / ")
    };
    let at_list = at
        .iter()
        .map(|&e| thousands(u64::from(e)))
        .collect::<Vec<_>>()
        .join(" / ");
    let mut header = vec![
        "configuration".to_string(),
        "seed".to_string(),
        "episodes".to_string(),
    ];
    header.push(match at.first() {
        Some(&e) => format!("training successes (after {})", thousands(u64::from(e))),
        None => "training successes".to_string(),
    });
    if !at.is_empty() {
        header.push(format!("share at {at_list}"));
    }
    header.extend([
        "largest share (episode)".to_string(),
        "share ≥ ½ at".to_string(),
        "evaluations with a success".to_string(),
        match &obstacles {
            Some(o) => format!("final success ({})", list(o)),
            None => "final success".to_string(),
        },
        "minibatch steps".to_string(),
        "training time".to_string(),
    ]);
    let rows: Vec<Vec<String>> = runs
        .iter()
        .map(|(dir, run)| {
            let b = BufferSummary::of(&run.metrics);
            let mut row = vec![
                run.label.to_lowercase(),
                run.config.seed.to_string(),
                thousands(u64::from(b.episodes)),
            ];
            let mut successes = thousands(u64::from(b.successes));
            if let Some(&e) = at.first() {
                let after = run
                    .metrics
                    .iter()
                    .filter(|r| r.episode > e && r.outcome == "success")
                    .count();
                successes.push_str(&format!(" ({})", thousands(after as u64)));
            }
            row.push(successes);
            if !at.is_empty() {
                let shares: Vec<String> = at
                    .iter()
                    .map(|&e| share_cell(share_after(&run.metrics, e)))
                    .collect();
                row.push(shares.join(" / "));
            }
            row.push(match b.max_share_episode {
                Some(e) => format!(
                    "{} ({})",
                    share_cell(Some(b.max_share)),
                    thousands(u64::from(e))
                ),
                None => "–".to_string(),
            });
            row.push(
                b.first_half_share
                    .map_or_else(|| "never".to_string(), |e| thousands(u64::from(e))),
            );
            let with = run.eval.iter().filter(|e| e.successes > 0).count();
            let total: u64 = run.eval.iter().map(|e| u64::from(e.successes)).sum();
            let mut evals = format!("{with} of {}", run.eval.len());
            if total > 0 {
                let plural = if total == 1 { "" } else { "es" };
                evals.push_str(&format!(" ({} success{plural})", thousands(total)));
            }
            row.push(evals);
            row.push(match &run.final_eval {
                None => "–".to_string(),
                Some(summaries) => {
                    let rates: Vec<String> = summaries
                        .iter()
                        .map(|s| format!("{:.1}", 100.0 * s.success_rate))
                        .collect();
                    let mut cell = format!("{} %", rates.join(" / "));
                    if final_obstacles(run) != obstacles {
                        let o: Vec<usize> = summaries.iter().map(|s| s.obstacles).collect();
                        cell.push_str(&format!(" ({} obstacles)", list(&o)));
                    }
                    if final_eval_older_than_policy(dir) == Some(true) {
                        cell.push_str(" (older than the policy)");
                    }
                    cell
                }
            });
            row.push(thousands(b.learning_steps));
            row.push(match read_timing(dir) {
                Some(t) => format!("{:.0} min", t.wall_time_s / 60.0),
                None => "–".to_string(),
            });
            row
        })
        .collect();
    markdown(&header, &rows)
}

/// The per-configuration table (Markdown): runs whose configurations differ only in seed and
/// episodes are one configuration, in the order of their first run.
pub fn configuration_table(runs: &[(PathBuf, RunLogs)], at: &[u32]) -> String {
    let mut keys: Vec<&str> = Vec::new();
    for (_, r) in runs {
        if !keys.contains(&r.key.as_str()) {
            keys.push(&r.key);
        }
    }
    let mut header = vec!["configuration".to_string(), "runs (seeds)".to_string()];
    header.extend(
        at.iter()
            .map(|&e| format!("mean share at {}", thousands(u64::from(e)))),
    );
    header.push("final successes, pooled (95 % interval)".to_string());
    let rows: Vec<Vec<String>> = keys
        .iter()
        .map(|&key| {
            let group: Vec<&RunLogs> = runs
                .iter()
                .map(|(_, r)| r)
                .filter(|r| r.key == key)
                .collect();
            let seeds: Vec<String> = group.iter().map(|r| r.config.seed.to_string()).collect();
            let mut row = vec![
                group[0].label.to_lowercase(),
                format!("{} ({})", group.len(), seeds.join(", ")),
            ];
            for &e in at {
                // The mean over the runs that reached episode e, in run order.
                let shares: Vec<f64> = group
                    .iter()
                    .filter_map(|r| share_after(&r.metrics, e))
                    .collect();
                let mean =
                    (!shares.is_empty()).then(|| shares.iter().sum::<f64>() / shares.len() as f64);
                let mut cell = share_cell(mean);
                if !shares.is_empty() && shares.len() < group.len() {
                    cell.push_str(&format!(" ({} of {} runs)", shares.len(), group.len()));
                }
                row.push(cell);
            }
            let finals = pool(group.iter().filter_map(|r| r.final_eval.as_ref()).flatten());
            row.push(if finals.scenes == 0 {
                "–".to_string()
            } else {
                format!(
                    "{} of {} ({:.1} % [{:.1}, {:.1}])",
                    thousands(finals.successes as u64),
                    thousands(finals.scenes as u64),
                    100.0 * finals.success_rate,
                    100.0 * finals.wilson_low,
                    100.0 * finals.wilson_high
                )
            });
            row
        })
        .collect();
    markdown(&header, &rows)
}
