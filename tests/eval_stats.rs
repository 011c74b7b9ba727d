//! Contract of the Wilson score interval (`rearrange::eval::stats`): it reproduces published
//! values (Newcombe 1998, Table I, method 3), contains p̂, stays in [0, 1], and narrows with n.

use rearrange::eval::{Z95, wilson};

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
