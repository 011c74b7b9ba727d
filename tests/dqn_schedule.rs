//! Contract of the schedules (`rearrange::dqn::schedule`): P_exploit follows Eq. 8 in its
//! affine form (0 up to K1, (k − K1)/(K2 − K1) up to K2, 1 after), and the update rule gives
//! the number of learning rounds of Sec. IV-D.2 in each regime of |r − 0.5|, with the
//! no-buffer-control ablation learning one round after every episode.

use rearrange::dqn::TrainConfig;
use rearrange::dqn::schedule::{ExploitSchedule, UpdateRegime, UpdateRule};
use rearrange::dqn::seeds::{Stream, stream};

#[test]
fn p_exploit_boundaries_follow_eq_8() {
    let s = ExploitSchedule::from_config(&TrainConfig::default());
    assert_eq!(s, ExploitSchedule { k1: 200, k2: 5000 });
    let cases = [
        (1, 0.0),
        (200, 0.0),
        (201, 1.0 / 4800.0),
        (2600, 0.5),
        (4999, 4799.0 / 4800.0),
        (5000, 1.0),
        (5001, 1.0),
        (10_000, 1.0),
    ];
    for (k, p) in cases {
        assert_eq!(s.p_exploit(k), p, "episode {k}");
    }
}

#[test]
fn p_exploit_is_monotone_and_linear_on_the_ramp() {
    let s = ExploitSchedule { k1: 3, k2: 11 };
    let p: Vec<f64> = (1..=15).map(|k| s.p_exploit(k)).collect();
    assert!(p.windows(2).all(|w| w[0] <= w[1]), "{p:?}");
    // Constant increments of 1/(K2 − K1) between K1 and K2.
    for k in 4..=11 {
        let step = s.p_exploit(k) - s.p_exploit(k - 1);
        assert!((step - 1.0 / 8.0).abs() < 1e-15, "k {k}: step {step}");
    }
}

fn rule(buffer_control: bool) -> UpdateRule {
    let c = TrainConfig {
        buffer_control,
        ..TrainConfig::default()
    };
    UpdateRule::from_config(&c)
}

#[test]
fn update_regimes_follow_the_definition() {
    let r = rule(true);
    assert_eq!((r.epsilon1, r.epsilon2), (0.4, 0.1));
    // |r − 0.5| > 0.4 → rare; 0.1 ≤ |r − 0.5| ≤ 0.4 → once; < 0.1 → several. (0.1, 0.4 and
    // most ratios are not exact in binary, so the default rule is checked off the edges.)
    let cases = [
        (0.0, UpdateRegime::Rare),
        (0.099, UpdateRegime::Rare),
        (0.101, UpdateRegime::Once),
        (0.25, UpdateRegime::Once),
        (0.399, UpdateRegime::Once),
        (0.401, UpdateRegime::Several),
        (0.5, UpdateRegime::Several),
        (0.599, UpdateRegime::Several),
        (0.601, UpdateRegime::Once),
        (0.899, UpdateRegime::Once),
        (0.901, UpdateRegime::Rare),
        (1.0, UpdateRegime::Rare),
    ];
    for (ratio, regime) in cases {
        assert_eq!(r.regime(ratio), regime, "ratio {ratio}");
    }
}

/// The edges themselves, with control points and ratios that are exact in binary:
/// |r − 0.5| = ε1 is "once" (the paper's cases leave it out), |r − 0.5| = ε2 is "once".
#[test]
fn update_regime_edges() {
    let r = UpdateRule {
        epsilon1: 0.375,
        epsilon2: 0.125,
        ..rule(true)
    };
    let cases = [
        (0.125, UpdateRegime::Once),
        (0.875, UpdateRegime::Once),
        (0.375, UpdateRegime::Once),
        (0.625, UpdateRegime::Once),
        (0.125 - 1e-12, UpdateRegime::Rare),
        (0.875 + 1e-12, UpdateRegime::Rare),
        (0.375 + 1e-12, UpdateRegime::Several),
        (0.625 - 1e-12, UpdateRegime::Several),
    ];
    for (ratio, regime) in cases {
        assert_eq!(r.regime(ratio), regime, "ratio {ratio}");
    }
}

#[test]
fn rounds_per_regime_and_rare_probability() {
    let r = rule(true);
    let mut rng = stream(1, Stream::UpdateCoin);
    let len = 5000;
    assert_eq!(r.rounds(len, 0.3, &mut rng), 1);
    assert_eq!(r.rounds(len, 0.5, &mut rng), r.several_rounds);
    assert_eq!(r.several_rounds, 3);
    // Rare regime: one round with probability 0.1, else none.
    let n = 20_000;
    let total: u32 = (0..n).map(|_| r.rounds(len, 0.02, &mut rng)).sum();
    let f = f64::from(total) / f64::from(n);
    assert!(
        (f - 0.1).abs() < 5.0 * (0.1 * 0.9 / f64::from(n)).sqrt(),
        "{f}"
    );
    // No learning before min_buffer experiences (1000 by default).
    assert_eq!(r.min_buffer, 1000);
    assert_eq!(r.rounds(999, 0.5, &mut rng), 0);
    assert_eq!(r.rounds(1000, 0.5, &mut rng), 3);
}

#[test]
fn no_buffer_control_learns_one_round_every_episode() {
    let r = rule(false);
    let mut rng = stream(2, Stream::UpdateCoin);
    for ratio in [0.0, 0.05, 0.3, 0.5, 0.95, 1.0] {
        assert_eq!(r.rounds(5000, ratio, &mut rng), 1, "ratio {ratio}");
    }
    assert_eq!(r.rounds(10, 0.5, &mut rng), 0);
}

#[test]
fn min_buffer_is_at_least_one_minibatch() {
    let mut c = TrainConfig::default();
    c.update.min_buffer = 0;
    assert_eq!(UpdateRule::from_config(&c).min_buffer, 32);
}
