//! Contract: the main README's figures for its headline models are those of their committed
//! `eval` reports. The table "At a glance", the Status paragraph and the Results section (its
//! table, its first paragraph and its mean-actions bullet) give the same figures in several
//! places; a new model must change them all, and this test fails while one of them still gives
//! the old figures.
//!
//! The models and their reports under `fixtures/`:
//! - the paper's method, `train --method dqn --seed 7`: `runs/paper-seed-7/final-eval.json`;
//! - ours from scratch, `train --seed 7`: `imitate/train-seed-7-clearance/eval-test.json`;
//! - the shipped model: `model/eval.json`, and with `model/fresh/seed-{3,4,5,6}.json` the
//!   1,500 scenes of each obstacle count no choice was made on;
//! - the planner, and the shipped model against it: the lines of `model/eval.txt` that
//!   `eval --planner-budget` prints.

use std::path::Path;

use crate::eval_common::{
    and_list, committed_sets, percent_interval, pooled_rates, shipped_model_sets, words,
};
use rearrange::eval::Summary;

fn read(path: &str) -> String {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join(path);
    std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

/// The README's lines, and its text with blockquote marks dropped and whitespace collapsed.
fn readme() -> (Vec<String>, String) {
    let text = read("README.md");
    let lines: Vec<String> = text.lines().map(str::to_string).collect();
    let unquoted: Vec<&str> = lines
        .iter()
        .map(|l| l.strip_prefix('>').unwrap_or(l))
        .collect();
    let words = words(&unquoted.join("\n"));
    (lines, words)
}

/// The cells of the one table row that starts with `start`.
fn row<'a>(lines: &'a [String], start: &str) -> Vec<&'a str> {
    let rows: Vec<&String> = lines.iter().filter(|l| l.starts_with(start)).collect();
    assert_eq!(rows.len(), 1, "rows starting with {start:?}: {rows:?}");
    let row = rows[0].trim();
    row.strip_prefix('|')
        .and_then(|r| r.strip_suffix('|'))
        .unwrap_or_else(|| panic!("not a table row: {row}"))
        .split('|')
        .map(str::trim)
        .collect()
}

/// Success with its interval per obstacle count (2, 3, 4), and the mean actions of the
/// successes as "a / b / c", as the README's tables write them.
fn figures(sets: &[Summary]) -> ([String; 3], String) {
    assert_eq!(
        sets.iter().map(|s| s.obstacles).collect::<Vec<_>>(),
        [2, 3, 4]
    );
    let rates = [0, 1, 2].map(|i| percent_interval(&sets[i]));
    let means = sets
        .iter()
        .map(|s| format!("{:.1}", s.mean_steps_success.expect("a success")))
        .collect::<Vec<_>>()
        .join(" / ");
    (rates, means)
}

/// A table row's figure cells: the three success rates, then `last`.
fn cells(rates: &[String; 3], last: &str) -> Vec<String> {
    let mut cells = rates.to_vec();
    cells.push(last.to_string());
    cells
}

fn report(file: &str) -> ([String; 3], String) {
    figures(&committed_sets(&[file.to_string()]))
}

/// Per obstacle count (2, 3, 4), from the planner lines of `model/eval.txt`: the planner's
/// success in percent to one decimal ("99.3 %"), and the shipped model's agent/planner action
/// ratio as printed ("1.02").
fn planner_lines() -> [(String, String); 3] {
    let text = read("fixtures/model/eval.txt");
    let lines: Vec<&str> = text
        .lines()
        .map(str::trim)
        .filter(|l| l.starts_with("planner solved "))
        .collect();
    assert_eq!(lines.len(), 3, "{text}");
    [0, 1, 2].map(|i| {
        // "planner solved 298/300; agent 288/298 on those (96.6 %); agent/planner actions 1.02"
        let line = lines[i];
        let solved = line["planner solved ".len()..].split(';').next().unwrap();
        let (k, n) = solved.split_once('/').unwrap();
        let (k, n): (f64, f64) = (k.parse().unwrap(), n.parse().unwrap());
        let ratio = line.rsplit(' ').next().unwrap().to_string();
        (format!("{:.1} %", 100.0 * k / n), ratio)
    })
}

#[test]
fn the_readme_gives_the_committed_figures_of_its_headline_models() {
    let (lines, words) = readme();
    let paper = report("runs/paper-seed-7/final-eval.json");
    let scratch = report("imitate/train-seed-7-clearance/eval-test.json");
    let shipped = report("model/eval.json");
    // The test set and fresh sets 3-6: 1,500 scenes of each obstacle count.
    let no_choice = pooled_rates(&shipped_model_sets(3..=6));
    let planner = planner_lines();
    let ratio_cells = planner.clone().map(|(_, r)| r);
    let ratios = ratio_cells.join(" / ");
    let bold = |rates: &[String; 3]| rates.clone().map(|r| format!("**{r}**"));

    // At a glance.
    for (start, (rates, means)) in [
        ("| the paper's method here", &paper),
        ("| ours from scratch (`train --seed 7`", &scratch),
        ("| ours, shipped (`demo`", &shipped),
    ] {
        assert_eq!(row(&lines, start)[1..], cells(rates, means), "{start}");
    }
    assert_eq!(
        row(&lines, "| the same, on 1,500 scenes no choice")[1..],
        cells(&no_choice, "–")
    );
    // The planner's row: its three success rates from cell `first` on, then the shipped
    // model's action ratios in the next cell as `ratios_phrase`.
    let planner_row = |start, first: usize, ratios_phrase: String| {
        let row = row(&lines, start);
        let rates = planner.clone().map(|(p, _)| p);
        assert_eq!(row[first..first + 3], rates, "{start}");
        assert!(
            row[first + 3].contains(&ratios_phrase),
            "{start}: {ratios_phrase}"
        );
    };
    planner_row(
        "| planner (`plan`, full state",
        1,
        format!("takes {ratios} × its actions"),
    );

    // The Results table.
    let results = |start, rates: &[String; 3], means: &String| {
        assert_eq!(row(&lines, start)[2..], cells(rates, means), "{start}");
    };
    results(
        "| ours, the paper's method (`train --method dqn --seed 7`)",
        &paper.0,
        &paper.1,
    );
    results(
        "| **ours, from scratch: `train --seed 7`,",
        &bold(&scratch.0),
        &scratch.1,
    );
    results("| **ours, shipped:", &bold(&shipped.0), &shipped.1);
    planner_row(
        "| planner (`plan`, 3000 expansions",
        2,
        format!("agent/planner {ratios}"),
    );

    // The Status paragraph and the Results paragraph, in prose.
    for claim in [
        format!(
            "in 63 minutes on this 2-core machine, a model that succeeds in {}",
            and_list(&scratch.0)
        ),
        format!("**{}**", and_list(&shipped.0)),
        format!("**{}**", and_list(&no_choice)),
        format!("and reaches, on the test set, {}", and_list(&shipped.0)),
        format!("it gets {}", and_list(&no_choice)),
        format!(
            "Its successes take {} times the planner's actions",
            and_list(&ratio_cells)
        ),
        format!(
            "the shipped agent's episodes are {} times",
            and_list(&ratio_cells)
        ),
    ] {
        assert!(words.contains(&claim), "README lacks: {claim}");
    }
}
