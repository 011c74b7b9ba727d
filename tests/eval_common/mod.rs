//! Reading committed `eval --json` files and writing their figures as the READMEs do, shared
//! by the tests that check a README's pooled figures (`shipped_model`, `exp_cli`, `readme`);
//! and the check that an `eval` command line is refused cleanly.

use std::path::Path;

use rearrange::eval::Summary;

/// Every evaluation set of the committed `eval --json` files `files` (paths under `fixtures/`,
/// the shipped models, or `experiments/`, the studies), each file holding the sets with 2, 3
/// and 4 obstacles, in file order.
pub fn committed_sets(files: &[String]) -> Vec<Summary> {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let mut sets = Vec::new();
    for f in files {
        let path = [
            root.join("fixtures").join(f),
            root.join("experiments").join(f),
        ]
        .into_iter()
        .find(|p| p.exists())
        .unwrap_or_else(|| panic!("{f}: in neither fixtures/ nor experiments/"));
        let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{f}: {e}"));
        let summaries: Vec<Summary> =
            serde_json::from_str(&text).unwrap_or_else(|e| panic!("{f}: {e}"));
        let counts: Vec<usize> = summaries.iter().map(|s| s.obstacles).collect();
        assert_eq!(counts, [2, 3, 4], "{f}");
        sets.extend(summaries);
    }
    sets
}

/// The sets with 2, 3 and 4 obstacles among `sets`, each count's pooled
/// (`rearrange::eval::pool`).
pub fn pooled_per_count(sets: &[Summary]) -> [Summary; 3] {
    [2, 3, 4].map(|n| {
        let of_n: Vec<Summary> = sets.iter().filter(|s| s.obstacles == n).cloned().collect();
        rearrange::eval::pool(&of_n)
    })
}

/// A run's test-set evaluation (`RUN/final-eval.json`) and then its four fresh sets
/// (`FRESH/NAME/eval-seed-{1,2,3,4}.json`, NAME the last component of RUN).
pub fn test_and_fresh_sets(run: &str, fresh: &str) -> Vec<String> {
    let name = run.rsplit('/').next().unwrap();
    let mut files = vec![format!("{run}/final-eval.json")];
    files.extend((1..=4).map(|s| format!("{fresh}/{name}/eval-seed-{s}.json")));
    files
}

/// `r % [l, h]`: a summary's success rate and 95 % interval in percent, to one decimal, as
/// the results tables write it.
pub use rearrange::report::tables::percent_interval;

/// The standard error of a command that must fail cleanly: a non-zero exit and no panic.
pub fn refused_stderr(out: &std::process::Output) -> String {
    let stderr = String::from_utf8_lossy(&out.stderr).into_owned();
    assert!(!out.status.success(), "{stderr}");
    assert!(!stderr.contains("panicked"), "{stderr}");
    stderr
}
