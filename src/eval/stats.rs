//! Statistics of evaluation results.

use serde::{Deserialize, Serialize};

/// z of a two-sided 95 % interval: Φ⁻¹(0.975).
pub const Z95: f64 = 1.959_963_984_540_054;

/// A closed interval [low, high] of proportions.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Interval {
    /// Lower end.
    pub low: f64,
    /// Upper end.
    pub high: f64,
}

/// Wilson score interval (Wilson 1927) of a proportion: `successes` out of `n` trials, at the
/// normal quantile `z` ([`Z95`] for 95 %):
///
/// ```text
/// centre = (p̂ + z²/2n) / (1 + z²/n)
/// half   = z / (1 + z²/n) · √(p̂(1 − p̂)/n + z²/4n²)          p̂ = successes / n
/// ```
///
/// Unlike the normal-approximation interval it stays inside [0, 1] and is not degenerate at
/// 0 or n successes. With `n = 0` nothing is known and the interval is [0, 1].
/// Panics if `successes > n`.
pub fn wilson(successes: u64, n: u64, z: f64) -> Interval {
    assert!(successes <= n, "{successes} successes out of {n} trials");
    if n == 0 {
        return Interval {
            low: 0.0,
            high: 1.0,
        };
    }
    let nf = n as f64;
    let p = successes as f64 / nf;
    let z2 = z * z;
    let denom = 1.0 + z2 / nf;
    let centre = (p + z2 / (2.0 * nf)) / denom;
    let half = z / denom * (p * (1.0 - p) / nf + z2 / (4.0 * nf * nf)).sqrt();
    // The exact ends at 0 and n successes are 0 and 1; clamp away rounding just outside.
    let low = if successes == 0 {
        0.0
    } else {
        (centre - half).max(0.0)
    };
    let high = if successes == n {
        1.0
    } else {
        (centre + half).min(1.0)
    };
    Interval { low, high }
}
