//! Contract: the results tables in documents are written from the committed evaluation reports
//! (`rearrange::report::tables`, `rearrange report`), never typed by hand: the README's block
//! is exactly what `docs/results.toml` gives, a changed report changes the table, and a bad
//! spec or document is refused with an error naming what is wrong.

use std::path::{Path, PathBuf};

use rearrange::report::tables::{
    ReportError, TableSpec, block, figure_text, results_table, splice, splice_figures,
};

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn temp_dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("rearrange-report-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

#[test]
fn readme_results_table_is_what_its_reports_give() {
    let spec = TableSpec::load(&root().join("docs/results.toml")).unwrap();
    let table = results_table(&spec, &root()).unwrap();
    let readme = std::fs::read_to_string(root().join("README.md")).unwrap();
    let found = block(&readme, "README.md", "results").unwrap();
    assert_eq!(
        found, table,
        "README.md's results table is stale: run `rearrange report --spec docs/results.toml --into README.md`"
    );
    // The rows it covers, so a spec that lost a row cannot pass unseen.
    assert_eq!(spec.rows.len(), 9);
    assert!(table.contains("| ours, shipped (`demo`; `fixtures/model/`) | 96.3 % [93.6, 97.9] |"));
    // Reinforcement learning without an expert (`train`'s default recipe: HER + augmentation
    // with test-generator scenes in the mixture, the learning rate raised eightfold from episode
    // 1,500 and a discount of 0.95), its target networks at 8,000 episodes, 3 seeds pooled, on
    // the test set and on 1,500 scenes a seed, and at 4,000 episodes on 1,500 scenes a seed.
    assert!(table.contains("| 85.7 % [83.2, 87.8] | 79.8 % [77.0, 82.3] | 67.8 % [64.7, 70.7] |"));
    assert!(table.contains("| 86.6 % [85.5, 87.5] | 78.2 % [77.0, 79.4] | 69.7 % [68.3, 71.0] |"));
    assert!(table.contains("| 80.5 % [79.4, 81.7] | 74.4 % [73.1, 75.7] | 64.0 % [62.6, 65.4] |"));
    // The figures of its prose too: the 1,500 scenes at 8,000 episodes with 2, 3 and 4
    // obstacles, seed 9 alone, and 4,000 episodes.
    assert_eq!(spec.figures.len(), 5);
    assert_eq!(
        splice_figures(&readme, "README.md", &spec, &root()).unwrap(),
        readme,
        "README.md's figures are stale: run `rearrange report --spec docs/results.toml --into README.md`"
    );
}

/// `spec`'s table, after checking that each of `docs` holds exactly it in its block (named
/// after the spec's file).
fn checked_table(spec: &str, docs: &[&str]) -> (TableSpec, String) {
    let name = Path::new(spec).file_stem().unwrap().to_str().unwrap();
    let loaded = TableSpec::load(&root().join(spec)).unwrap();
    let table = results_table(&loaded, &root()).unwrap();
    for doc in docs {
        let text = std::fs::read_to_string(root().join(doc)).unwrap();
        let found = block(&text, doc, name).unwrap();
        assert_eq!(
            found, table,
            "{doc}'s table `{name}` is stale: run `rearrange report --spec {spec} --into {doc}`"
        );
    }
    (loaded, table)
}

/// The shipped model's page and its SOURCE.md hold the same generated table (the pooled rates
/// over the test set and the fresh sets, beside the 1.5 cm model's).
#[test]
fn shipped_model_tables_are_what_their_reports_give() {
    let (spec, table) = checked_table(
        "docs/experiments/shipped-model.toml",
        &[
            "docs/experiments/shipped-model.md",
            "fixtures/model/SOURCE.md",
        ],
    );
    assert_eq!(spec.rows.len(), 6);
    // 1,500 and 3,300 scenes of each obstacle count: the pooled figures the page discusses.
    assert!(table.contains("| 96.6 % [95.6, 97.4] | 91.8 % [90.3, 93.1] | 87.1 % [85.3, 88.7] |"));
    assert!(table.contains("| 96.3 % [95.6, 96.9] | 91.4 % [90.4, 92.3] | 87.8 % [86.6, 88.9] |"));
}

/// The reinforcement-learning model's SOURCE.md holds its generated tables (greedy over the
/// test set and the fresh sets; with `--avoid-repeats`, 2 obstacles).
#[test]
fn shipped_rl_model_tables_are_what_their_reports_give() {
    let (spec, table) = checked_table(
        "docs/experiments/shipped-model-rl.toml",
        &["fixtures/model-rl/SOURCE.md"],
    );
    assert_eq!(spec.rows.len(), 2);
    assert!(table.contains("| 89.6 % [88.0, 91.0] | 83.2 % [81.2, 85.0] | 74.2 % [71.9, 76.4] |"));
    let (spec, table) = checked_table(
        "docs/experiments/shipped-model-rl-avoid.toml",
        &["fixtures/model-rl/SOURCE.md"],
    );
    assert_eq!(spec.obstacles, [2]);
    assert_eq!(spec.rows.len(), 1);
    assert!(table.contains("| 89.7 % [88.1, 91.2] |"));
}

/// The reinforcement-learning page's comparison of its recipes (seeds pooled, one obstacle
/// count) is generated too.
#[test]
fn rl_recipe_table_is_what_its_reports_give() {
    let (spec, table) = checked_table(
        "docs/experiments/rl-recipes.toml",
        &["docs/experiments/rl.md"],
    );
    assert_eq!(spec.obstacles, [2]);
    assert!(spec.rows.len() >= 10);
    // HER at 1,000 episodes: 60 of 600 near scenes.
    assert!(
        table.contains("| quarter width + HER, 1,000 episodes: near scenes | 10.0 % [7.8, 12.7] |")
    );
}

/// The reinforcement-learning page's per-seed tables (each run's evaluations, with how the
/// failures ended) are generated too.
#[test]
fn rl_per_seed_tables_are_what_their_reports_give() {
    let mut rows = 0;
    for name in [
        "rl-recipe-a",
        "rl-quarter",
        "rl-her",
        "rl-her-long",
        "rl-her-test",
        "rl-step",
        "rl-wide",
        "rl-eps",
        "rl-a-her",
        "rl-a-her-avg",
        "rl-a-her-eps",
        "rl-a-her-ens",
        "rl-a-her-aug",
        "rl-aug-final",
        "rl-testbase",
        "rl-testbase-9",
        "rl-testbase-anneal",
        "rl-testbase-final",
        "rl-forks",
        "rl-paper-configs",
        "rl-breakdown",
        "rl-explore",
        "rl-explore-0",
    ] {
        let (spec, _) = checked_table(
            &format!("docs/experiments/{name}.toml"),
            &["docs/experiments/rl.md"],
        );
        assert!(spec.outcomes, "{name}");
        rows += spec.rows.len();
    }
    assert!(rows >= 40, "{rows} rows");
    let (_, explore) = checked_table("docs/experiments/rl-explore.toml", &[]);
    assert!(explore.contains(
        "| `train` (`--distribution train`), informed | 0.0 % [0.0, 0.4] | 51 / 949 / 0 / 0 | – |"
    ));
    let (_, her) = checked_table("docs/experiments/rl-her-long.toml", &[]);
    // Seed 8 at 3,000 episodes: 114 of 300 near scenes, and how the other 186 ended.
    assert!(
        her.contains(
            "| HER, seed 8, 3,000 episodes: near scenes | 38.0 % [32.7, 43.6] | 22 / 1 / 0 / 163 |"
        ),
        "{her}"
    );
}

/// The paper's method and its ablation: the final success of every configuration, seeds and
/// obstacle counts pooled, generated from the runs' final evaluations.
#[test]
fn paper_method_ablation_table_is_what_its_reports_give() {
    let (spec, table) = checked_table(
        "docs/experiments/paper-method-ablation.toml",
        &["docs/experiments/paper-method-ablation.md"],
    );
    assert!(spec.all && spec.rows.len() == 10);
    let (seeds, per_seed) = checked_table(
        "docs/experiments/paper-method-ablation-seeds.toml",
        &["docs/experiments/paper-method-ablation.md"],
    );
    assert_eq!(seeds.rows.len(), 15);
    // Informed sampling without buffer control, seed 7: 149 of 900, as its section says.
    assert!(per_seed.contains(
        "| informed sampling without buffer control, seed 7 | 21.3 % [17.1, 26.3] | 18.7 % [14.7, 23.5] | 9.7 % [6.8, 13.5] | 149 of 900 (16.6 % [14.3, 19.1]) |"
    ), "{per_seed}");
    for (row, all) in [
        (
            "both methods, seeds 7, 8 |",
            "63 of 1,800 (3.5 % [2.7, 4.5])",
        ),
        ("neither, seeds 7, 8 |", "168 of 1,800 (9.3 % [8.1, 10.8])"),
        (
            "neither, seeds 7, 8, 9 |",
            "293 of 2,700 (10.9 % [9.7, 12.1])",
        ),
        (
            "both methods, seeds 7, 8, 9 |",
            "82 of 2,700 (3.0 % [2.5, 3.8])",
        ),
    ] {
        let line = table.lines().find(|l| l.starts_with(&format!("| {row}")));
        assert!(
            line.is_some_and(|l| l.contains(&format!("| {all} |"))),
            "{row} {all}\n{table}"
        );
    }
}

/// The demonstration recipes' results (docs/experiments/demonstrations.md) are generated from
/// each run's final evaluation.
#[test]
fn demonstration_tables_are_what_their_reports_give() {
    let doc = ["docs/experiments/demonstrations.md"];
    let (full, table) = checked_table("docs/experiments/demonstrations.toml", &doc);
    let (two, _) = checked_table("docs/experiments/demonstrations-2.toml", &doc);
    assert_eq!((full.rows.len(), two.rows.len()), (4, 2));
    // DQfD pre-training then 250 episodes of the demonstrations recipe: 40, 48 and 35 of 300.
    assert!(table.contains("| 13.3 % [9.9, 17.6] | 16.0 % [12.3, 20.6] | 11.7 % [8.5, 15.8] |"));
}

#[test]
fn a_changed_report_changes_the_table() {
    let d = temp_dir("changed");
    let mut summaries: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(root().join("fixtures/model/eval.json")).unwrap(),
    )
    .unwrap();
    let spec_text = "[[rows]]\nlabel = \"m\"\nfiles = [\"eval.json\"]\n";
    std::fs::write(d.join("spec.toml"), spec_text).unwrap();
    std::fs::write(d.join("eval.json"), summaries.to_string()).unwrap();
    let spec = TableSpec::load(&d.join("spec.toml")).unwrap();
    let before = results_table(&spec, &d).unwrap();
    assert!(
        before.contains("| m | 96.3 % [93.6, 97.9] | 91.7 % [88.0, 94.3] |"),
        "{before}"
    );
    // One success fewer with 2 obstacles: the rate and its interval are recomputed.
    let s = &mut summaries[0];
    s["successes"] = serde_json::json!(288);
    s["collisions"] = serde_json::json!(12);
    std::fs::write(d.join("eval.json"), summaries.to_string()).unwrap();
    let after = results_table(&spec, &d).unwrap();
    assert_ne!(before, after);
    assert!(after.contains("| m | 96.0 % ["), "{after}");
    // Written into a document between its markers, and read back the same.
    let doc = "intro\n<!-- results:spec -->\nold\n<!-- /results:spec -->\nend\n";
    let new = splice(doc, "doc.md", "spec", &after).unwrap();
    assert!(
        new.starts_with("intro\n<!-- results:spec -->\n| policy |")
            && new.ends_with("<!-- /results:spec -->\nend\n")
    );
    assert_eq!(block(&new, "doc.md", "spec").unwrap(), after);
    let _ = std::fs::remove_dir_all(&d);
}

/// The ablations' READMEs set each run's test-set figure beside its four fresh sets' (every
/// obstacle count and all pooled) in generated tables.
#[test]
fn fresh_set_tables_are_what_their_reports_give() {
    let (spec, table) = checked_table(
        "experiments/ablation-factorial/fresh-sets.toml",
        &["experiments/ablation-factorial/README.md"],
    );
    assert!(spec.all && spec.rows.len() == 16);
    // Neither's two runs, the ones that do worse on the fresh sets.
    for (run, all) in [
        (
            "neither, seed 7, test set",
            "97 of 900 (10.8 % [8.9, 13.0])",
        ),
        (
            "neither, seed 7, four fresh sets",
            "287 of 3,600 (8.0 % [7.1, 8.9])",
        ),
        ("neither, seed 8, test set", "71 of 900 (7.9 % [6.3, 9.8])"),
        (
            "neither, seed 8, four fresh sets",
            "236 of 3,600 (6.6 % [5.8, 7.4])",
        ),
    ] {
        let line = table.lines().find(|l| l.starts_with(&format!("| {run} |")));
        assert!(
            line.is_some_and(|l| l.contains(&format!("| {all} |"))),
            "{run}: {table}"
        );
    }
    let (spec, table) = checked_table(
        "experiments/ablation-seed-9/fresh-sets.toml",
        &["experiments/ablation-seed-9/README.md"],
    );
    assert!(spec.all && spec.rows.len() == 6);
    assert!(
        table.contains("| 439 of 3,600 (12.2 % [11.2, 13.3]) |"),
        "{table}"
    );
    assert!(
        table.contains("| 125 of 900 (13.9 % [11.8, 16.3]) |"),
        "{table}"
    );
}

/// The shipped model's `eval --json` report in a fresh directory, and its summaries.
fn fixture_report(name: &str) -> (PathBuf, Vec<serde_json::Value>) {
    let d = temp_dir(name);
    std::fs::copy(root().join("fixtures/model/eval.json"), d.join("eval.json")).unwrap();
    let summaries =
        serde_json::from_str(&std::fs::read_to_string(d.join("eval.json")).unwrap()).unwrap();
    (d, summaries)
}

/// The lines of the table that `spec` (TOML text, written into `d`) gives.
fn table_lines(d: &Path, spec: &str) -> Vec<String> {
    std::fs::write(d.join("spec.toml"), spec).unwrap();
    let spec = TableSpec::load(&d.join("spec.toml")).unwrap();
    let table = results_table(&spec, d).unwrap();
    table.lines().map(str::to_string).collect()
}

/// `text` written as the spec `s.toml` in `d`, and loaded.
fn load_spec(d: &Path, text: &str) -> Result<TableSpec, ReportError> {
    std::fs::write(d.join("s.toml"), text).unwrap();
    TableSpec::load(&d.join("s.toml"))
}

/// With `header` (top-level keys turning on `column`, giving `cells` cells before the
/// actions), a quoted row needs exactly `cells + 1` cells, and a planner row is refused.
fn quoted_and_planner_rows_need(d: &Path, header: &str, column: &str, cells: usize) {
    let load = |text: &str| load_spec(d, &format!("{header}{text}"));
    let quoted = |n: usize| {
        let cells: Vec<String> = (1..=n).map(|i| format!("\"{i}\"")).collect();
        format!("[[rows]]\nlabel = \"q\"\nquoted = [{}]\n", cells.join(", "))
    };
    let err = load(&quoted(cells)).unwrap_err().to_string();
    assert!(
        err.contains(&format!("has {cells} cells; the table has {}", cells + 1))
            && err.contains(&format!("`{column}`")),
        "{err}"
    );
    assert!(load(&quoted(cells + 1)).is_ok());
    let err = load("[[rows]]\nlabel = \"p\"\nplanner = \"r.txt\"\n")
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("rows[0]") && err.contains(&format!("`{column}`")),
        "{err}"
    );
}

/// The page that lists every model measured is generated too: earlier shipped models from the
/// reports kept in `experiments/imitate/earlier-shipped/`, 2-obstacle-only runs from their
/// `checkpoint-evals.csv`.
#[test]
fn every_model_table_is_what_its_reports_give() {
    let (spec, table) = checked_table(
        "docs/experiments/models.toml",
        &["docs/experiments/README.md"],
    );
    assert_eq!(spec.rows.len(), 37);
    assert!(table.starts_with(
        "| model | how it was made | 2 obstacles | 3 obstacles | 4 obstacles | archive |\n"
    ));
    assert!(table.contains(
        "| **96.3 % [93.6, 97.9]** | **91.7 % [88.0, 94.3]** | **85.3 % [80.9, 88.9]** | `fixtures/model/`"
    ));
    // The first two-run soup, from the report of the commit that shipped it.
    assert!(table.contains("| 82.7 % [78.0, 86.5] | 76.3 % [71.2, 80.8] | 64.0 % [58.4, 69.2] |"));
    // DAgger seed 8 → 10 at iteration 10, from its checkpoint evaluations (221 of 300).
    assert!(table.contains("| 73.7 % [68.4, 78.3] | – | – |"));
    // The planner's line of the shipped model's report.
    assert!(table.contains("| 99.3 % | 97.0 % | 93.0 % |"));
}

/// The shipped model's lineage on its page, one row read from a CSV of success counts.
#[test]
fn lineage_table_is_what_its_reports_give() {
    let (spec, table) = checked_table(
        "docs/experiments/lineage.toml",
        &["docs/experiments/shipped-model.md"],
    );
    assert_eq!(spec.rows.len(), 6);
    // The seed-33 pair's average: 282, 265 and 253 of 300.
    assert!(table.contains("| 94.0 % [90.7, 96.2] | 88.3 % [84.2, 91.5] | 84.3 % [79.8, 88.0] |"));
}

/// The imitation page's table of which change gave which gain.
#[test]
fn dagger_gains_table_is_what_its_reports_give() {
    let (spec, table) = checked_table(
        "docs/experiments/dagger-gains.toml",
        &["docs/experiments/dagger.md"],
    );
    assert_eq!(spec.rows.len(), 21);
    assert!(table.contains(
        "| seed 7, iteration 6 | 59.0 % [53.4, 64.4] | 58.3 % [52.7, 63.8] | 45.7 % [40.1, 51.3] |"
    ));
}

/// The figures in the prose of the experiments overview, the shipped model's page, the paper's
/// method's ablation, the imitation, demonstrations and RL pages are what their reports give.
#[test]
fn prose_figures_are_what_their_reports_give() {
    for (spec, doc, figures) in [
        (
            "docs/experiments/overview.toml",
            "docs/experiments/README.md",
            22,
        ),
        (
            "docs/experiments/shipped-model-prose.toml",
            "docs/experiments/shipped-model.md",
            24,
        ),
        (
            "docs/experiments/paper-method-ablation-prose.toml",
            "docs/experiments/paper-method-ablation.md",
            28,
        ),
        (
            "docs/experiments/dagger-prose.toml",
            "docs/experiments/dagger.md",
            32,
        ),
        (
            "docs/experiments/demonstrations-prose.toml",
            "docs/experiments/demonstrations.md",
            1,
        ),
        (
            "docs/experiments/rl-prose.toml",
            "docs/experiments/rl.md",
            307,
        ),
    ] {
        let loaded = TableSpec::load(&root().join(spec)).unwrap();
        let text = std::fs::read_to_string(root().join(doc)).unwrap();
        let written = splice_figures(&text, doc, &loaded, &root()).unwrap();
        assert!(
            written == text,
            "{doc}'s figures are stale: run `rearrange report --spec {spec} --into {doc}`"
        );
        assert_eq!(loaded.figures.len(), figures, "{spec}");
    }
    let overview = std::fs::read_to_string(root().join("docs/experiments/README.md")).unwrap();
    assert!(overview.contains("<!-- figure:shipped-1500-2 -->96.6 % [95.6, 97.4]<!-- /figure -->"));
}

/// A figure is one obstacle count's sets pooled, in one of three forms; every occurrence of
/// its markers is rewritten, and a missing or unclosed marker or a bad name is refused.
#[test]
fn figures_are_written_between_their_markers() {
    let (d, summaries) = fixture_report("figures");
    let s4 = summaries.iter().find(|s| s["obstacles"] == 4).unwrap();
    let (k, n) = (
        s4["successes"].as_u64().unwrap(),
        s4["scenes"].as_u64().unwrap(),
    );
    // The same report twice: the counts double, the rate stays.
    let spec = load_spec(
        &d,
        "[[figures]]\nname = \"a\"\nfiles = [\"eval.json\"]\nobstacles = 4\n\
         [[figures]]\nname = \"b-2\"\nfiles = [\"eval.json\", \"eval.json\"]\nobstacles = 4\nform = \"count\"\n\
         [[figures]]\nname = \"c\"\nfiles = [\"eval.json\"]\nobstacles = 4\nform = \"percent\"\n",
    )
    .unwrap();
    let i = rearrange::eval::wilson(k, n, rearrange::eval::Z95);
    let i2 = rearrange::eval::wilson(2 * k, 2 * n, rearrange::eval::Z95);
    let pct = 100.0 * k as f64 / n as f64;
    let rate = format!("{pct:.1} % [{:.1}, {:.1}]", 100.0 * i.low, 100.0 * i.high);
    assert_eq!(figure_text(&spec.figures[0], &d).unwrap(), rate);
    assert_eq!(
        figure_text(&spec.figures[1], &d).unwrap(),
        format!(
            "{} of {} ({pct:.1} % [{:.1}, {:.1}])",
            2 * k,
            2 * n,
            100.0 * i2.low,
            100.0 * i2.high
        )
    );
    let doc = "x <!-- figure:a -->old<!-- /figure --> y <!-- figure:a --><!-- /figure -->\n\
               <!-- figure:b-2 -->?<!-- /figure --> <!-- figure:c -->1 %<!-- /figure -->";
    let out = splice_figures(doc, "d.md", &spec, &d).unwrap();
    assert_eq!(
        out,
        format!(
            "x <!-- figure:a -->{rate}<!-- /figure --> y <!-- figure:a -->{rate}<!-- /figure -->\n\
             <!-- figure:b-2 -->{}<!-- /figure --> <!-- figure:c -->{pct:.1} %<!-- /figure -->",
            figure_text(&spec.figures[1], &d).unwrap()
        )
    );
    // Written again, nothing changes.
    assert_eq!(splice_figures(&out, "d.md", &spec, &d).unwrap(), out);
    let err = splice_figures("<!-- figure:a -->1<!-- /figure -->", "d.md", &spec, &d)
        .unwrap_err()
        .to_string();
    assert!(err.contains("d.md") && err.contains("figure:b-2"), "{err}");
    let err = splice_figures(&format!("{doc} <!-- figure:c -->"), "d.md", &spec, &d)
        .unwrap_err()
        .to_string();
    assert!(err.contains("`c` has no <!-- /figure -->"), "{err}");
    for (text, says) in [
        (
            "[[figures]]\nname = \"A b\"\nfiles = [\"eval.json\"]\nobstacles = 2\n",
            "lower-case",
        ),
        (
            "[[figures]]\nname = \"a\"\nfiles = [\"eval.json\"]\nobstacles = 2\n[[figures]]\nname = \"a\"\nfiles = [\"eval.json\"]\nobstacles = 3\n",
            "figures[1] (\"a\"): the name is used twice",
        ),
        (
            "[[figures]]\nname = \"a\"\nfiles = []\nobstacles = 2\n",
            "`files` is empty",
        ),
        ("obstacles = [2]\n", "neither `[[rows]]` nor `[[figures]]`"),
    ] {
        let err = load_spec(&d, text).unwrap_err().to_string();
        assert!(err.contains(says), "{err}");
    }
    // Several counts pooled: all three sets of the report, 900 scenes.
    let all = load_spec(
        &d,
        "[[figures]]\nname = \"all\"\nfiles = [\"eval.json\"]\nobstacles = [2, 3, 4]\nform = \"count\"\n",
    )
    .unwrap();
    let k_all: u64 = summaries
        .iter()
        .map(|s| s["successes"].as_u64().unwrap())
        .sum();
    let i_all = rearrange::eval::wilson(k_all, 900, rearrange::eval::Z95);
    assert_eq!(
        figure_text(&all.figures[0], &d).unwrap(),
        format!(
            "{k_all} of 900 ({:.1} % [{:.1}, {:.1}])",
            100.0 * k_all as f64 / 900.0,
            100.0 * i_all.low,
            100.0 * i_all.high
        )
    );
    let seven = load_spec(
        &d,
        "[[figures]]\nname = \"a\"\nfiles = [\"eval.json\"]\nobstacles = 7\n",
    )
    .unwrap();
    let err = figure_text(&seven.figures[0], &d).unwrap_err().to_string();
    assert!(err.contains("no set with 7 obstacles"), "{err}");
    let _ = std::fs::remove_dir_all(&d);
}

/// A `counts` row reads one line of a CSV of success counts; outcomes and actions are `–`.
#[test]
fn a_counts_row_reads_successes_out_of_its_scenes() {
    let d = temp_dir("counts");
    std::fs::write(
        d.join("c.csv"),
        "run,model,test2_successes,test3_successes\nr1,m1,30,301\nr1,m2,30,15\n",
    )
    .unwrap();
    let spec = |model: &str| {
        format!(
            "obstacles = [2, 3]\noutcomes = true\n[[rows]]\nlabel = \"x\"\ncounts = \"c.csv\"\nrun = \"r1\"\nmodel = \"{model}\"\nscenes = 300\n"
        )
    };
    let lines = table_lines(&d, &spec("m2"));
    let rate = |k: u64| {
        let i = rearrange::eval::wilson(k, 300, rearrange::eval::Z95);
        format!(
            "{:.1} % [{:.1}, {:.1}]",
            k as f64 / 3.0,
            100.0 * i.low,
            100.0 * i.high
        )
    };
    assert_eq!(
        lines[2],
        format!("| x | {} | {} | –; – | – / – |", rate(30), rate(15)),
        "{lines:?}"
    );
    let table = |text: &str| load_spec(&d, text).and_then(|s| results_table(&s, &d));
    let err = table(&spec("m1")).unwrap_err().to_string();
    assert!(
        err.contains("c.csv") && err.contains("test3_successes is not a count of 0 to 300"),
        "{err}"
    );
    let err = table(&spec("m9")).unwrap_err().to_string();
    assert!(
        err.contains("no line of run \"r1\" and model \"m9\""),
        "{err}"
    );
    let err = table(&spec("m2").replace("[2, 3]", "[2, 4]"))
        .unwrap_err()
        .to_string();
    assert!(err.contains("no column `test4_successes`"), "{err}");
    let err = load_spec(&d, &spec("m2").replace("scenes = 300\n", ""))
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("rows[0]") && err.contains("go together"),
        "{err}"
    );
    let _ = std::fs::remove_dir_all(&d);
}

/// Text columns before and after the figures, a table without the actions column, bold rows,
/// rows that cover only some obstacle counts, and rows read from `checkpoint-evals.csv`.
#[test]
fn text_columns_partial_rows_and_checkpoint_rows() {
    let (d, summaries) = fixture_report("columns");
    let two = summaries.iter().find(|s| s["obstacles"] == 2).unwrap();
    let k = two["successes"].as_u64().unwrap();
    let n = two["scenes"].as_u64().unwrap();
    let interval = rearrange::eval::wilson(k, n, rearrange::eval::Z95);
    let rate = |k: u64, n: u64, i: rearrange::eval::Interval| {
        format!(
            "{:.1} % [{:.1}, {:.1}]",
            100.0 * k as f64 / n as f64,
            100.0 * i.low,
            100.0 * i.high
        )
    };
    std::fs::write(
        d.join("ck.csv"),
        "iteration,steps,validation_successes,validation_rate,test_successes,test_rate,test_wilson_low,test_wilson_high,test_collisions,test_tool_out,test_object_out,test_timeouts\n\
         0,0,1,0.0100,30,0.1000,0.07,0.14,200,50,10,10\n\
         3,9,2,0.0200,45,0.2000,0.15,0.26,150,20,5,5\n",
    )
    .unwrap();
    let header = "first = \"model\"\nbefore = [\"how\"]\nafter = [\"where\"]\nactions = false\n";
    let lines = table_lines(
        &d,
        &format!(
            "{header}[[rows]]\nlabel = \"m\"\nbold = true\nbefore = [\"h\"]\nafter = [\"w\"]\nfiles = [\"eval.json\"]\nobstacles = [2]\n\
             [[rows]]\nlabel = \"c\"\nbefore = [\"h2\"]\nafter = [\"w2\"]\ncheckpoints = \"ck.csv\"\niteration = 0\n"
        ),
    );
    assert_eq!(
        lines[..2],
        [
            "| model | how | 2 obstacles | 3 obstacles | 4 obstacles | where |",
            "|---|---|---|---|---|---|"
        ],
        "{lines:?}"
    );
    assert_eq!(
        lines[2],
        format!("| **m** | h | **{}** | – | – | w |", rate(k, n, interval)),
        "{lines:?}"
    );
    // 30 of 300 (the counts add up to the scenes); the rate column agrees.
    let i = rearrange::eval::wilson(30, 300, rearrange::eval::Z95);
    assert_eq!(
        lines[3],
        format!("| c | h2 | {} | – | – | w2 |", rate(30, 300, i))
    );

    let load = |text: &str| load_spec(&d, &format!("{header}{text}"));
    let table = |text: &str| load(text).and_then(|s| results_table(&s, &d));
    let row = "[[rows]]\nlabel = \"r\"\nbefore = [\"h\"]\nafter = [\"w\"]\n";
    // Iteration 3: 45 of 225 scenes, and the file's rate (0.2) agrees.
    let err = table(&format!("{row}checkpoints = \"ck.csv\"\niteration = 3\n"));
    assert!(err.is_ok(), "{err:?}");
    std::fs::write(
        d.join("bad.csv"),
        "iteration,test_successes,test_rate,test_collisions,test_tool_out,test_object_out,test_timeouts\n1,45,0.3000,150,20,5,5\n",
    )
    .unwrap();
    let err = table(&format!("{row}checkpoints = \"bad.csv\"\niteration = 1\n"))
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("bad.csv") && err.contains("test_rate 0.3 is not 45 of 225"),
        "{err}"
    );
    let err = table(&format!("{row}checkpoints = \"ck.csv\"\niteration = 7\n"))
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("ck.csv") && err.contains("no iteration 7"),
        "{err}"
    );
    for (text, says) in [
        (
            "checkpoints = \"ck.csv\"\n",
            "`checkpoints` and `iteration` go together",
        ),
        (
            "quoted = [\"1\", \"2\", \"3\"]\nobstacles = [2]\n",
            "`obstacles` goes only with `files`",
        ),
        (
            "files = [\"eval.json\"]\nobstacles = [5]\n",
            "obstacles has 5",
        ),
    ] {
        let err = load(&format!("{row}{text}")).unwrap_err().to_string();
        assert!(err.contains("rows[0]") && err.contains(says), "{err}");
    }
    let err = load("[[rows]]\nlabel = \"r\"\nbefore = [\"h\", \"x\"]\nafter = [\"w\"]\nquoted = [\"1\", \"2\", \"3\"]\n")
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("before has 2 cells; the table's `before` has 1"),
        "{err}"
    );
    // Without the actions column a quoted row has one cell per obstacle count.
    let err = load(&format!("{row}quoted = [\"1\", \"2\", \"3\", \"4\"]\n"))
        .unwrap_err()
        .to_string();
    assert!(err.contains("has 4 cells; the table has 3"), "{err}");
    let err = load_spec(
        &d,
        "obstacles = [3]\n[[rows]]\nlabel = \"r\"\ncheckpoints = \"ck.csv\"\niteration = 0\n",
    )
    .unwrap_err()
    .to_string();
    assert!(err.contains("a count the table lacks"), "{err}");
    let _ = std::fs::remove_dir_all(&d);
}

/// With `all = true` a column pools every listed obstacle count's sets: the successes and
/// scenes added up, the rate and its Wilson interval recomputed from them.
#[test]
fn an_all_column_pools_every_obstacle_count() {
    let (d, summaries) = fixture_report("all");
    let count = |n: u64, key: &str| {
        let s = summaries.iter().find(|s| s["obstacles"] == n).unwrap();
        s[key].as_u64().unwrap()
    };
    let (k, n) = (
        count(2, "successes") + count(4, "successes"),
        count(2, "scenes") + count(4, "scenes"),
    );
    let interval = rearrange::eval::wilson(k, n, rearrange::eval::Z95);
    let cell = format!(
        "{k} of {n} ({:.1} % [{:.1}, {:.1}])",
        100.0 * k as f64 / n as f64,
        100.0 * interval.low,
        100.0 * interval.high
    );
    let lines = table_lines(
        &d,
        "obstacles = [2, 4]\nall = true\n[[rows]]\nlabel = \"m\"\nfiles = [\"eval.json\"]\n",
    );
    assert_eq!(
        lines[..2],
        [
            "| policy | 2 obstacles | 4 obstacles | all | mean actions of successes |",
            "|---|---|---|---|---|"
        ],
        "{lines:?}"
    );
    assert!(lines[2].contains(&format!("| {cell} |")), "{lines:?}");
    // 3 obstacle counts and `all`.
    quoted_and_planner_rows_need(&d, "all = true\n", "all", 4);
    let _ = std::fs::remove_dir_all(&d);
}

/// With `outcomes = true` a column gives the pooled counts of every failure kind, one group
/// per obstacle count, from the reports' own counts.
#[test]
fn an_outcomes_column_counts_how_the_failures_ended() {
    let (d, summaries) = fixture_report("outcomes");
    let group = |n: u64| {
        let s = summaries.iter().find(|s| s["obstacles"] == n).unwrap();
        let c = |key: &str| s[key].as_u64().unwrap();
        // Pooling the file with itself doubles every count.
        format!(
            "{} / {} / {} / {}",
            2 * c("collisions"),
            2 * c("tool_out_of_bounds"),
            2 * c("object_out_of_bounds"),
            2 * c("timeouts")
        )
    };
    assert_ne!(
        group(2),
        "0 / 0 / 0 / 0",
        "the fixture should have failures to count"
    );
    let lines = table_lines(
        &d,
        "obstacles = [2, 3]\noutcomes = true\n[[rows]]\nlabel = \"m\"\nfiles = [\"eval.json\", \"eval.json\"]\n",
    );
    assert_eq!(
        lines[..2],
        [
            "| policy | 2 obstacles | 3 obstacles | collisions / tool off / object off / timeouts | mean actions of successes |",
            "|---|---|---|---|---|"
        ],
        "{lines:?}"
    );
    let cell = format!("{}; {}", group(2), group(3));
    assert!(lines[2].contains(&format!("| {cell} |")), "{lines:?}");
    // 1 obstacle count and the outcomes.
    quoted_and_planner_rows_need(&d, "obstacles = [2]\noutcomes = true\n", "outcomes", 2);
    let _ = std::fs::remove_dir_all(&d);
}

/// An `explore` row is one sampler's line of an `explore --json` file: its counts, the rate and
/// interval recomputed from them, and the mean actions from the successes' actions; a missing
/// sampler or obstacle count, or `explore` without `sampler`, is refused by name.
#[test]
fn an_explore_row_reads_one_samplers_line() {
    let d = temp_dir("explore");
    let line = |sampler: &str, successes: u64, actions: u64| {
        format!(
            r#"{{"sampler": "{sampler}", "distribution": "near", "obstacles": 2, "success_rate": 0.5, "wilson_low": 0.0, "wilson_high": 1.0, "episodes": 40, "successes": {successes}, "collisions": 3, "tool_out_of_bounds": 5, "object_out_of_bounds": 1, "timeouts": 2, "actions": 999, "success_actions": {actions}}}"#
        )
    };
    std::fs::write(
        d.join("x.json"),
        format!(
            "[{}, {}]",
            line("uniform", 29, 290),
            line("informed", 12, 300)
        ),
    )
    .unwrap();
    let row = |sampler: &str| {
        format!("[[rows]]\nlabel = \"r\"\nexplore = \"x.json\"\nsampler = \"{sampler}\"\n")
    };
    let lines = table_lines(
        &d,
        &format!("obstacles = [2]\noutcomes = true\n{}", row("informed")),
    );
    let interval = rearrange::eval::wilson(12, 40, rearrange::eval::Z95);
    let rate = format!(
        "30.0 % [{:.1}, {:.1}]",
        100.0 * interval.low,
        100.0 * interval.high
    );
    assert_eq!(
        lines[2],
        format!("| r | {rate} | 3 / 5 / 1 / 2 | 25.0 |"),
        "{lines:?}"
    );
    let load = |text: &str| load_spec(&d, text).and_then(|s| results_table(&s, &d));
    let err = load(&format!("obstacles = [2]\n{}", row("greedy")))
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("x.json") && err.contains("no `greedy` line"),
        "{err}"
    );
    let err = load(&format!("obstacles = [3]\n{}", row("uniform")))
        .unwrap_err()
        .to_string();
    assert!(err.contains("with 3 obstacles"), "{err}");
    let err = load("[[rows]]\nlabel = \"r\"\nexplore = \"x.json\"\n")
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("rows[0]") && err.contains("`sampler`"),
        "{err}"
    );
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn bad_specs_reports_and_documents_are_refused_by_name() {
    let d = temp_dir("bad");
    let load = |text: &str| load_spec(&d, text);
    let two = load(
        "[[rows]]\nlabel = \"x\"\nfiles = [\"a.json\"]\nquoted = [\"1\", \"2\", \"3\", \"4\"]\n",
    );
    let err = two.unwrap_err().to_string();
    assert!(
        err.contains("rows[0]") && err.contains("exactly one"),
        "{err}"
    );
    let short = load("[[rows]]\nlabel = \"x\"\nquoted = [\"1\"]\n")
        .unwrap_err()
        .to_string();
    assert!(short.contains("rows[0].quoted has 1 cells"), "{short}");
    let unknown = load("[[rows]]\nlabel = \"x\"\nfile = [\"a.json\"]\n")
        .unwrap_err()
        .to_string();
    assert!(
        unknown.contains("s.toml") && unknown.contains("file"),
        "{unknown}"
    );

    let missing = load("[[rows]]\nlabel = \"x\"\nfiles = [\"nope.json\"]\n").unwrap();
    match results_table(&missing, &d) {
        Err(ReportError::Io { path, .. }) => assert!(path.ends_with("nope.json")),
        other => panic!("{other:?}"),
    }
    std::fs::write(d.join("two.json"), r#"[{"obstacles": 2, "scenes": 1, "successes": 1, "success_rate": 1.0, "wilson_low": 0.2, "wilson_high": 1.0, "mean_steps_success": 3.0, "collisions": 0, "tool_out_of_bounds": 0, "object_out_of_bounds": 0, "timeouts": 0, "mean_return": 1.0}]"#).unwrap();
    let lacking = load("[[rows]]\nlabel = \"x\"\nfiles = [\"two.json\"]\n").unwrap();
    let err = results_table(&lacking, &d).unwrap_err().to_string();
    assert!(
        err.contains("two.json") && err.contains("no set with 3 obstacles"),
        "{err}"
    );

    let err = block("no markers here", "doc.md", "results")
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("doc.md") && err.contains("<!-- results:results -->"),
        "{err}"
    );
    let _ = std::fs::remove_dir_all(Path::new(&d));
}

#[test]
fn report_command_checks_and_writes_a_document() {
    let bin = env!("CARGO_BIN_EXE_rearrange");
    let ok = std::process::Command::new(bin)
        .args([
            "report",
            "--spec",
            "docs/results.toml",
            "--check",
            "README.md",
        ])
        .current_dir(root())
        .output()
        .unwrap();
    assert!(
        ok.status.success(),
        "{}",
        String::from_utf8_lossy(&ok.stderr)
    );

    let d = temp_dir("cli");
    let doc = d.join("doc.md");
    std::fs::write(
        &doc,
        "# t\n<!-- results:results -->\nstale\n<!-- /results:results -->\n\
         <!-- figure:rl-8000-1500 -->stale<!-- /figure --> <!-- figure:rl-4000-1500 --><!-- /figure -->\n\
         <!-- figure:rl-8000-9-1500 --><!-- /figure --> <!-- figure:rl-8000-1500-3 --><!-- /figure -->\n\
         <!-- figure:rl-8000-1500-4 --><!-- /figure -->\n",
    )
    .unwrap();
    let stale = std::process::Command::new(bin)
        .args(["report", "--spec", "docs/results.toml", "--check"])
        .arg(&doc)
        .current_dir(root())
        .output()
        .unwrap();
    assert!(!stale.status.success());
    let err = String::from_utf8_lossy(&stale.stderr);
    assert!(err.contains("doc.md") && err.contains("differs"), "{err}");
    let write = std::process::Command::new(bin)
        .args(["report", "--spec", "docs/results.toml", "--into"])
        .arg(&doc)
        .current_dir(root())
        .output()
        .unwrap();
    assert!(
        write.status.success(),
        "{}",
        String::from_utf8_lossy(&write.stderr)
    );
    let text = std::fs::read_to_string(&doc).unwrap();
    assert!(
        text.starts_with("# t\n<!-- results:results -->\n| policy |") && !text.contains("stale")
    );
    assert!(text.contains("<!-- figure:rl-4000-1500 -->") && text.contains(" %"));
    let _ = std::fs::remove_dir_all(&d);
}
