//! Reading committed `eval --json` files and writing their figures as the READMEs do, shared
//! by the tests that check a README's pooled figures (`shipped_model`, `exp_cli`).

use std::path::Path;

use rearrange::eval::Summary;

/// Every evaluation set of the committed `eval --json` files `files` (paths under
/// `fixtures/`), each file holding the sets with 2, 3 and 4 obstacles, in file order.
pub fn committed_sets(files: &[String]) -> Vec<Summary> {
    let fixtures = Path::new(env!("CARGO_MANIFEST_DIR")).join("fixtures");
    let mut sets = Vec::new();
    for f in files {
        let text = std::fs::read_to_string(fixtures.join(f)).unwrap_or_else(|e| panic!("{f}: {e}"));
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

/// `r % [l, h]`: a summary's success rate and 95 % interval in percent, to one decimal.
pub fn percent_interval(s: &Summary) -> String {
    format!(
        "{:.1} % [{:.1}, {:.1}]",
        100.0 * s.success_rate,
        100.0 * s.wilson_low,
        100.0 * s.wilson_high
    )
}
