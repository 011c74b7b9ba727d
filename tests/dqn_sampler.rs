//! Contract of informed action sampling (paper Sec. IV-C, `rearrange::dqn::sampler`):
//! the probabilities are positive and sum to 1; they are uniform without obstacles; mirroring
//! the scene left–right mirrors them; moving straight into a near obstacle is less likely than
//! the mirror-image move away from it; the closed-form Δ equals the numerically integrated
//! directional derivative of U; sampling follows the probabilities; and over 1,000
//! pure-exploration episodes informed sampling collides less often than uniform sampling.

use glam::{DVec2, Vec2};
use proptest::prelude::*;
use proptest::test_runner::FileFailurePersistence;
use rearrange::dqn::TrainConfig;
use rearrange::dqn::probe::KinematicProbe;
use rearrange::dqn::sampler::{
    ExplorationSampler, InformedSampler, measure_collisions, normal_cdf, sample_categorical,
};
use rearrange::dqn::seeds::{Stream, stream};
use rearrange::sim::{Action, Pose};
use std::f64::consts::{FRAC_PI_4, PI};

fn default_sampler() -> InformedSampler {
    InformedSampler::from_config(&TrainConfig::default().sampler)
}

/// A sampler with parameters drawn around the defaults (σ = 4, α = −2, β = 2000).
///
/// β is capped at `300·σ³`: |Δ| is at most of order `σ⁻³` (a density in cm⁻² differentiated
/// once), so the cap keeps the softmax's logit spread `β·|ΔΔ|` below a few hundred and every
/// probability a normal f64. Beyond it `exp` underflows to exactly 0 and "positive" and
/// "strictly less likely" stop being questions about the sampler. The default β = 2000 at
/// σ = 4 is well inside (cap 19,200).
fn sampler_strategy() -> impl Strategy<Value = InformedSampler> {
    (1.0f64..8.0, -5.0f64..5.0, 0.0f64..1.0).prop_map(|(sigma, skew, beta_frac)| InformedSampler {
        sigma,
        skew,
        beta: beta_frac * (300.0 * sigma.powi(3)).min(5000.0),
    })
}

/// A point on a 1/64 cm grid in [0, 50] × [0, 30], so that the mirror image 50 − x is exact.
fn grid_point() -> impl Strategy<Value = Vec2> {
    (0u32..=3200, 0u32..=1920).prop_map(|(x, y)| Vec2::new(x as f32 / 64.0, y as f32 / 64.0))
}

fn obstacles_strategy() -> impl Strategy<Value = Vec<Pose>> {
    prop::collection::vec(grid_point().prop_map(|p| Pose { pos: p, yaw: 0.3 }), 0..5)
}

proptest! {
    #![proptest_config(ProptestConfig {
        cases: 512,
        failure_persistence: Some(Box::new(FileFailurePersistence::Direct(
            "tests/proptest-regressions/dqn_sampler.txt"
        ))),
        ..ProptestConfig::default()
    })]

    #[test]
    fn probabilities_are_positive_and_sum_to_one(
        s in sampler_strategy(), obstacles in obstacles_strategy(), p in grid_point()
    ) {
        let probs = s.probabilities(&obstacles, p);
        for q in probs {
            prop_assert!(q > 0.0 && q.is_finite(), "{probs:?}");
        }
        prop_assert!((probs.iter().sum::<f64>() - 1.0).abs() < 1e-12, "{probs:?}");
    }

    #[test]
    fn uniform_without_obstacles(s in sampler_strategy(), p in grid_point()) {
        prop_assert_eq!(s.probabilities(&[], p), [0.2; 5]);
        prop_assert_eq!(s.potential(&[], p), 0.0);
    }

    #[test]
    fn mirroring_the_scene_mirrors_the_probabilities(
        s in sampler_strategy(), obstacles in obstacles_strategy(), p in grid_point()
    ) {
        let mirror = |v: Vec2| Vec2::new(50.0 - v.x, v.y);
        let mirrored: Vec<Pose> =
            obstacles.iter().map(|o| Pose { pos: mirror(o.pos), yaw: -o.yaw }).collect();
        let a = s.probabilities(&obstacles, p);
        let b = s.probabilities(&mirrored, mirror(p));
        for i in 0..5 {
            // Action i (angle iπ/4) mirrors to action 4 − i (angle π − iπ/4).
            prop_assert!((a[i] - b[4 - i]).abs() <= 1e-12 * a[i], "{a:?} vs {b:?}");
        }
    }

    /// One obstacle at distance d ≤ 3σ straight along a non-vertical action's direction (and
    /// optionally a second one more than 12σ away): moving that way raises the potential more
    /// than the mirror-image move (strictly, Δ(a) > Δ(mirror a)), so it is less likely. The
    /// probabilities are compared only where β·(Δ(a) − Δ(mirror a)) ≥ 1e-12: below that (e.g.
    /// an obstacle far in front with a large positive α, whose potential there is < 1e-16 of
    /// its peak) the two are equal to the last bit of an f64.
    #[test]
    fn heading_into_a_near_obstacle_is_less_likely_than_its_mirror(
        s in sampler_strategy(),
        k in prop::sample::select(vec![0usize, 1, 3, 4]),
        d_over_sigma in 0.2f64..3.0,
        p in grid_point(),
        far in prop::bool::ANY,
    ) {
        let a = Action::ALL[k];
        let d = (d_over_sigma * s.sigma) as f32;
        let mut obstacles = vec![Pose { pos: p + a.direction() * d, yaw: 0.0 }];
        if far {
            obstacles.push(Pose::at(p.x + 13.0 * s.sigma as f32, p.y - 13.0 * s.sigma as f32));
        }
        let deltas = s.deltas(&obstacles, p);
        prop_assert!(deltas[k] > deltas[4 - k], "action {a}: {deltas:?}");
        if s.beta * (deltas[k] - deltas[4 - k]) >= 1e-12 {
            let probs = s.probabilities(&obstacles, p);
            prop_assert!(probs[k] < probs[4 - k], "action {a}: {probs:?}");
        }
    }

    #[test]
    fn closed_form_delta_matches_numerical_integration(
        s in sampler_strategy(), obstacles in obstacles_strategy(), p in grid_point()
    ) {
        prop_assume!(!obstacles.is_empty());
        let closed = s.deltas(&obstacles, p);
        let numeric = numerical_deltas(&s, &obstacles, p);
        // The natural scale of a derivative of U is U/σ; where ∇U ≈ 0 (at a potential's peak)
        // the finite differences' rounding error is of order 1e-16·U/h on that scale.
        let u_scale = potential_f64(&s, &obstacles, p.as_dvec2()) / s.sigma;
        let scale = closed.iter().chain(&numeric).fold(u_scale, |m, d| m.max(d.abs()));
        // Far from every obstacle (tens of σ) U is subnormal (< 1e-300) and carries only a few
        // significant bits, so no relative comparison means anything there.
        prop_assume!(scale > 1e-250);
        for i in 0..5 {
            prop_assert!(
                (closed[i] - numeric[i]).abs() <= 1e-6 * scale,
                "action {i}: closed {closed:?} numeric {numeric:?}"
            );
        }
    }
}

/// Δ(a, p) = ∫_{θ_a − π/8}^{θ_a + π/8} ∇_{v_θ} U(p) dθ, with the directional derivative taken
/// by a central difference of U itself (not of the analytic gradient) and the integral by
/// composite Simpson's rule with 64 intervals. The step h = 1e-6·σ keeps the difference's
/// truncation error (≈ h²·z²/6σ² relative, z up to ~30 standard deviations here) below 1e-9.
fn numerical_deltas(s: &InformedSampler, obstacles: &[Pose], p: Vec2) -> [f64; 5] {
    let h = 1e-6 * s.sigma;
    let p = p.as_dvec2();
    let directional = |theta: f64| {
        let v = DVec2::new(theta.cos(), theta.sin());
        (potential_f64(s, obstacles, p + v * h) - potential_f64(s, obstacles, p - v * h))
            / (2.0 * h)
    };
    let n = 64;
    std::array::from_fn(|i| {
        let centre = i as f64 * FRAC_PI_4;
        let (lo, hi) = (centre - PI / 8.0, centre + PI / 8.0);
        let step = (hi - lo) / n as f64;
        let mut sum = directional(lo) + directional(hi);
        for j in 1..n {
            sum += directional(lo + j as f64 * step) * if j % 2 == 1 { 4.0 } else { 2.0 };
        }
        sum * step / 3.0
    })
}

/// U(q) at a query point in f64, written out independently of the library.
fn potential_f64(s: &InformedSampler, obstacles: &[Pose], q: DVec2) -> f64 {
    let pdf = |z: f64| (-0.5 * z * z).exp() / (2.0 * PI).sqrt();
    let sum: f64 = obstacles
        .iter()
        .map(|o| {
            let zx = (q.x - o.pos.x as f64) / s.sigma;
            let zy = (q.y - o.pos.y as f64) / s.sigma;
            pdf(zx) / s.sigma * 2.0 * pdf(zy) * normal_cdf(s.skew * zy) / s.sigma
        })
        .sum();
    sum / obstacles.len() as f64
}

#[test]
fn library_potential_matches_the_independent_formula() {
    let s = default_sampler();
    let obstacles = [Pose::at(20.0, 15.0), Pose::at(31.5, 9.25)];
    for p in [
        Vec2::new(21.0, 12.0),
        Vec2::new(30.0, 10.0),
        Vec2::new(5.0, 5.0),
    ] {
        let a = s.potential(&obstacles, p);
        let b = potential_f64(&s, &obstacles, p.as_dvec2());
        assert!(a > 0.0 && (a - b).abs() <= 1e-14 * a, "{a} vs {b}");
    }
}

#[test]
fn normal_cdf_known_values() {
    // Φ(0), Φ(1), Φ(−2), Φ(−6) from standard tables.
    for (z, phi) in [
        (0.0, 0.5),
        (1.0, 0.841_344_746_068_542_9),
        (-2.0, 0.022_750_131_948_179_2),
        (-6.0, 9.865_876_450_377e-10),
    ] {
        assert!(
            (normal_cdf(z) - phi).abs() <= 1e-12 * phi,
            "Φ({z}) = {} ≠ {phi}",
            normal_cdf(z)
        );
    }
}

#[test]
fn skew_makes_the_front_of_an_obstacle_differ_from_its_back() {
    // Positive α: steep, short flank in front (y < μ_y): 3σ in front the potential is smaller
    // than 3σ behind. Negative α: the reverse. Zero: symmetric.
    let at = |skew: f64, dy: f32| {
        InformedSampler {
            sigma: 3.0,
            skew,
            beta: 1.0,
        }
        .potential(&[Pose::at(25.0, 15.0)], Vec2::new(25.0, 15.0 + dy))
    };
    assert!(at(4.0, -9.0) < at(4.0, 9.0));
    assert!(at(-2.0, -9.0) > at(-2.0, 9.0));
    assert_eq!(at(0.0, -9.0), at(0.0, 9.0));
}

#[test]
fn sampling_follows_the_probabilities() {
    let probs = [0.05, 0.1, 0.15, 0.3, 0.4];
    let mut rng = stream(11, Stream::Explore);
    let n = 100_000;
    let mut counts = [0u32; 5];
    for _ in 0..n {
        counts[sample_categorical(&probs, &mut rng).index()] += 1;
    }
    for i in 0..5 {
        let f = f64::from(counts[i]) / f64::from(n);
        // 5 standard deviations of a binomial frequency.
        let tol = 5.0 * (probs[i] * (1.0 - probs[i]) / f64::from(n)).sqrt();
        assert!(
            (f - probs[i]).abs() < tol,
            "action {i}: {f} vs {}",
            probs[i]
        );
    }
    // A zero-probability action is never drawn.
    let mut rng = stream(12, Stream::Explore);
    for _ in 0..10_000 {
        assert_ne!(
            sample_categorical(&[0.5, 0.0, 0.5, 0.0, 0.0], &mut rng).index(),
            1
        );
    }
}

#[test]
fn uniform_ablation_and_informed_switch() {
    let mut c = TrainConfig::default();
    assert!(matches!(
        ExplorationSampler::from_config(&c),
        ExplorationSampler::Informed(_)
    ));
    c.informed_exploration = false;
    let u = ExplorationSampler::from_config(&c);
    assert_eq!(u, ExplorationSampler::Uniform);
    assert_eq!(u.probabilities(&KinematicProbe::scene(3)), [0.2; 5]);
}

/// The measurement, on the kinematic probe (the simulator is not merged yet): 1,000
/// pure-exploration episodes on the same scenes with the same seed; informed sampling with the
/// default σ, α, β must end fewer of them in collision than uniform sampling.
#[test]
fn informed_sampling_collides_less_than_uniform_over_1000_episodes() {
    let run = |sampler: ExplorationSampler| {
        let mut env = KinematicProbe::new();
        let mut rng = stream(7, Stream::Explore);
        measure_collisions(&mut env, &sampler, 1000, u64::from, &mut rng)
    };
    let informed = run(ExplorationSampler::Informed(default_sampler()));
    let uniform = run(ExplorationSampler::Uniform);
    eprintln!(
        "collision rate over 1000 probe episodes: informed {:.3}, uniform {:.3}",
        informed.collision_rate(),
        uniform.collision_rate()
    );
    assert_eq!(informed.episodes, 1000);
    assert_eq!(
        informed.collisions + informed.successes + informed.other,
        1000
    );
    assert!(
        informed.collisions < uniform.collisions,
        "{informed:?} vs {uniform:?}"
    );
}
