//! Contract of the Wilson score interval (`rearrange::eval::stats`): it reproduces published
//! values (Newcombe 1998, Table I, method 3), contains p̂, stays in [0, 1], and narrows with n.
//! Pooling summaries of evaluation sets (`rearrange::eval::pool`) is summarising the union of
//! their episodes, and `Summary::check` accepts every summary and refuses altered ones.

use proptest::prelude::*;
use rearrange::eval::{EpisodeRecord, Summary, SummaryMismatch, Z95, pool, summarize, wilson};
use rearrange::sim::Outcome;

#[test]
fn matches_newcombe_1998() {
    // (successes, n, lower, upper), to the 4 decimals published.
    for (r, n, lo, hi) in [
        (81, 263, 0.2553, 0.3662),
        (15, 148, 0.0624, 0.1605),
        (0, 20, 0.0, 0.1611),
        (1, 29, 0.0061, 0.1718),
    ] {
        let ci = wilson(r, n, Z95);
        assert!(
            (ci.low - lo).abs() < 5e-5 && (ci.high - hi).abs() < 5e-5,
            "{r}/{n}: {ci:?}"
        );
    }
}

#[test]
fn closed_form_values() {
    // 5/10 at z = 2: centre 0.5, half-width 2/1.4·√(0.025 + 0.01) (exact arithmetic).
    let ci = wilson(5, 10, 2.0);
    let half = 2.0 / 1.4 * 0.035f64.sqrt();
    assert!((ci.low - (0.5 - half)).abs() < 1e-15 && (ci.high - (0.5 + half)).abs() < 1e-15);
    // All successes out of n: the lower end is n / (n + z²).
    let ci = wilson(300, 300, Z95);
    assert_eq!(ci.high, 1.0);
    assert!(
        (ci.low - 300.0 / (300.0 + Z95 * Z95)).abs() < 1e-12,
        "{ci:?}"
    );
    assert_eq!((wilson(0, 0, Z95).low, wilson(0, 0, Z95).high), (0.0, 1.0));
}

#[test]
fn contains_the_estimate_and_narrows_with_n() {
    for n in [1u64, 2, 7, 30, 300, 10_000] {
        for r in 0..=n.min(40) {
            let ci = wilson(r, n, Z95);
            let p = r as f64 / n as f64;
            assert!(
                0.0 <= ci.low && ci.low <= p && p <= ci.high && ci.high <= 1.0,
                "{r}/{n}: {ci:?}"
            );
        }
    }
    let w = |r, n| {
        let ci = wilson(r, n, Z95);
        ci.high - ci.low
    };
    assert!(w(85, 100) > w(255, 300) && w(255, 300) > w(8500, 10_000));
}

/// Episodes of one obstacle count: (outcome index, actions, return in hundredths).
fn records(episodes: &[(usize, u32, i32)]) -> Vec<EpisodeRecord> {
    episodes
        .iter()
        .enumerate()
        .map(|(i, &(o, steps, ret))| EpisodeRecord {
            scene: i,
            obstacles: 3,
            outcome: Outcome::ALL[o],
            steps,
            episode_return: ret as f32 / 100.0,
            actions: None,
        })
        .collect()
}

proptest! {
    /// Sets cut from one list of episodes at arbitrary points (some empty) pool to the
    /// summary of the whole list: every count, the rate, the interval and the mean action
    /// count exactly, the mean return up to rounding.
    #[test]
    fn pooling_sets_is_summarising_their_union(
        episodes in prop::collection::vec((0usize..5, 1u32..=150, -300i32..300), 0..400),
        cuts in prop::collection::vec(0usize..400, 0..5),
    ) {
        let all = records(&episodes);
        let mut cuts: Vec<usize> = cuts.into_iter().map(|c| c.min(all.len())).collect();
        cuts.push(0);
        cuts.push(all.len());
        cuts.sort_unstable();
        let parts: Vec<Summary> = cuts
            .windows(2)
            .map(|w| summarize(3, &all[w[0]..w[1]]))
            .collect();
        for p in &parts {
            prop_assert!(p.check().is_ok(), "{:?}", p.check());
        }
        let whole = summarize(3, &all);
        let pooled = pool(&parts);
        prop_assert!((pooled.mean_return - whole.mean_return).abs() < 1e-9);
        prop_assert_eq!(
            Summary { mean_return: 0.0, ..pooled },
            Summary { mean_return: 0.0, ..whole }
        );
    }
}

#[test]
fn check_refuses_summaries_whose_figures_disagree() {
    let good = summarize(2, &records(&[(0, 30, 100), (1, 12, -50), (4, 150, 20)]));
    assert_eq!(good.check(), Ok(()));
    let bad = [
        Summary {
            scenes: 4,
            ..good.clone()
        },
        Summary {
            timeouts: 0,
            ..good.clone()
        },
        Summary {
            success_rate: 0.5,
            ..good.clone()
        },
        Summary {
            wilson_high: 0.9,
            ..good.clone()
        },
        Summary {
            mean_steps_success: None,
            ..good.clone()
        },
    ];
    let kinds = bad.map(|s| match s.check() {
        Err(SummaryMismatch::Outcomes { .. }) => "outcomes",
        Err(SummaryMismatch::Rate { .. }) => "rate",
        Err(SummaryMismatch::MeanActions { .. }) => "mean actions",
        Ok(()) => "accepted",
    });
    assert_eq!(
        kinds,
        ["outcomes", "outcomes", "rate", "rate", "mean actions"]
    );
    // No success and a mean action count: refused; no success and none: accepted.
    let none = summarize(2, &records(&[(1, 12, -50)]));
    assert_eq!(none.check(), Ok(()));
    let with_mean = Summary {
        mean_steps_success: Some(12.0),
        ..none
    };
    assert_eq!(
        with_mean.check(),
        Err(SummaryMismatch::MeanActions {
            mean: Some(12.0),
            successes: 0
        })
    );
}
