//! Exploration actions: informed action sampling (paper Sec. IV-C) and the uniform ablation.
//!
//! Obstacles are modelled as a Gaussian potential field over the surface (cm):
//!
//! ```text
//! U(p)   = (1/N) Σ_i U_i(p),        U(p) = 0 without obstacles
//! U_i(p) = φ(p_x; μ_x, σ) · φ_α(p_y; μ_y, σ)      μ = obstacle i's centre
//! φ(x; μ, σ)   = ϕ(z) / σ,                 z = (x − μ)/σ, ϕ the standard normal pdf
//! φ_α(y; μ, σ) = 2 ϕ(z) Φ(α z) / σ,        z = (y − μ)/σ, Φ the standard normal cdf
//! ```
//!
//! With α > 0 the skew-normal factor rises steeply on the tool's side of an obstacle (y < μ_y;
//! the tool starts near y = 0 and never moves backwards) and decays slowly behind it; α < 0
//! does the opposite. The default, α = −2, was chosen by measurement ([`SamplerConfig`]).
//!
//! The potential change of action a, with sector I_a = [θ_a − π/8, θ_a + π/8] (the five sectors
//! tile −π/8 … 9π/8, Fig. 2), is the integral of the directional derivative over the sector:
//!
//! ```text
//! Δ(a, p) = ∫_{I_a} ∇U(p) · [cos θ, sin θ] dθ = 2 sin(π/8) · ∇U(p) · [cos θ_a, sin θ_a]
//! ```
//!
//! (the integral of [cos θ, sin θ] over a sector of width π/4 centred on θ_a is
//! 2 sin(π/8)·[cos θ_a, sin θ_a]), and the exploration distribution is the softmax
//! P(a | p) ∝ exp(−β·Δ(a, p)). The paper writes it without the gain β, but the potential is a
//! density in cm⁻²: with σ = 4 cm, |Δ| never exceeds 3.1·10⁻³ cm⁻¹, and exp(−Δ) would be
//! uniform to within 0.7 %.
//!
//! The paper writes v_θ = [sin θ, cos θ]; we use [cos θ, sin θ], matching [`Action::direction`]
//! (see `sim/action.rs`).

use crate::dqn::config::{SamplerConfig, TrainConfig};
use crate::sim::{Action, NUM_ACTIONS, Pose, SimState};
use glam::{DVec2, Vec2};
use rand::{Rng, RngExt};
use std::f64::consts::{FRAC_1_SQRT_2, PI};

/// Unit directions of the five actions in f64, exact for the axis-aligned ones (and exactly
/// mirror-symmetric: action i and 4 − i differ only in the sign of x).
const DIRECTIONS: [[f64; 2]; NUM_ACTIONS] = [
    [1.0, 0.0],
    [FRAC_1_SQRT_2, FRAC_1_SQRT_2],
    [0.0, 1.0],
    [-FRAC_1_SQRT_2, FRAC_1_SQRT_2],
    [-1.0, 0.0],
];

/// 1/√(2π).
const INV_SQRT_2PI: f64 = 0.398_942_280_401_432_7;

/// Standard normal pdf ϕ(z). (`libm`'s pure-Rust `exp` and `erfc` give the same bits on every
/// platform, unlike the system math library behind `f64::exp`.)
pub fn normal_pdf(z: f64) -> f64 {
    INV_SQRT_2PI * libm::exp(-0.5 * z * z)
}

/// Standard normal cdf Φ(z) = erfc(−z/√2)/2 (accurate in both tails).
pub fn normal_cdf(z: f64) -> f64 {
    0.5 * libm::erfc(-z * FRAC_1_SQRT_2)
}

/// The informed action sampler's model (Sec. IV-C): σ, α and the softmax gain β.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct InformedSampler {
    /// σ of both factors of each obstacle potential, cm.
    pub sigma: f64,
    /// Skew-normal shape α along Y (positive: steeper for y < μ_y).
    pub skew: f64,
    /// Softmax gain β, cm (Δ is in cm⁻¹).
    pub beta: f64,
}

impl InformedSampler {
    /// From the `sampler` config section.
    pub fn from_config(config: &SamplerConfig) -> Self {
        InformedSampler {
            sigma: config.sigma,
            skew: config.skew,
            beta: config.beta,
        }
    }

    /// U(p), cm⁻²: the mean over `obstacles` of the obstacle potentials, 0 without obstacles.
    pub fn potential(&self, obstacles: &[Pose], p: Vec2) -> f64 {
        let (s, a) = (self.sigma, self.skew);
        let p = p.as_dvec2();
        let mut sum = 0.0;
        for o in obstacles {
            let z = (p - o.pos.as_dvec2()) / s;
            sum += normal_pdf(z.x) / s * (2.0 * normal_pdf(z.y) * normal_cdf(a * z.y) / s);
        }
        if obstacles.is_empty() {
            0.0
        } else {
            sum / obstacles.len() as f64
        }
    }

    /// ∇U(p), cm⁻³, analytically:
    /// ∂U_i/∂x = −(z_x/σ)·φ(x)·φ_α(y) and
    /// ∂U_i/∂y = φ(x) · (2/σ²)·ϕ(z_y)·(α ϕ(α z_y) − z_y Φ(α z_y)).
    pub fn gradient(&self, obstacles: &[Pose], p: Vec2) -> DVec2 {
        let (s, a) = (self.sigma, self.skew);
        let p = p.as_dvec2();
        let mut sum = DVec2::ZERO;
        for o in obstacles {
            let z = (p - o.pos.as_dvec2()) / s;
            let fx = normal_pdf(z.x) / s;
            let (pdf_y, cdf_ay) = (normal_pdf(z.y), normal_cdf(a * z.y));
            let fy = 2.0 * pdf_y * cdf_ay / s;
            let dfx = -z.x / s * fx;
            let dfy = 2.0 / (s * s) * pdf_y * (a * normal_pdf(a * z.y) - z.y * cdf_ay);
            sum += DVec2::new(dfx * fy, fx * dfy);
        }
        if obstacles.is_empty() {
            DVec2::ZERO
        } else {
            sum / obstacles.len() as f64
        }
    }

    /// Δ(a, p) for the five actions, cm⁻¹: the potential change integrated over each action's
    /// sector, in closed form `2 sin(π/8) · ∇U(p) · [cos θ_a, sin θ_a]`.
    pub fn deltas(&self, obstacles: &[Pose], p: Vec2) -> [f64; NUM_ACTIONS] {
        let g = self.gradient(obstacles, p);
        let width = 2.0 * (PI / 8.0).sin();
        DIRECTIONS.map(|[dx, dy]| width * (g.x * dx + g.y * dy))
    }

    /// P(a | p) ∝ exp(−β·Δ(a, p)) for the five actions; positive and summing to 1.
    pub fn probabilities(&self, obstacles: &[Pose], p: Vec2) -> [f64; NUM_ACTIONS] {
        softmax(self.deltas(obstacles, p).map(|d| -self.beta * d))
    }
}

/// Softmax with the maximum subtracted first (so no term overflows and the largest is exp(0)).
fn softmax(logits: [f64; NUM_ACTIONS]) -> [f64; NUM_ACTIONS] {
    let max = logits.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    let e = logits.map(|l| libm::exp(l - max));
    let total: f64 = e.iter().sum();
    e.map(|x| x / total)
}

/// Draws an action from `probs` (non-negative, summing to 1) with one uniform draw from `rng`.
pub fn sample_categorical<R: Rng + ?Sized>(probs: &[f64; NUM_ACTIONS], rng: &mut R) -> Action {
    let u: f64 = rng.random();
    let mut cumulative = 0.0;
    for (i, p) in probs.iter().enumerate() {
        cumulative += p;
        if u < cumulative {
            return Action::ALL[i];
        }
    }
    // Rounding left the total just below u: the last action with non-zero probability.
    let last = probs
        .iter()
        .rposition(|&p| p > 0.0)
        .unwrap_or(NUM_ACTIONS - 1);
    Action::ALL[last]
}

/// The exploration policy of Alg. 1 line 8: informed (Sec. IV-C) or uniform (the ablation).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum ExplorationSampler {
    /// Every action with probability 1/5.
    Uniform,
    /// Informed action sampling at the tool position.
    Informed(InformedSampler),
}

impl ExplorationSampler {
    /// Informed if `informed_exploration`, else uniform.
    pub fn from_config(config: &TrainConfig) -> Self {
        if config.informed_exploration {
            ExplorationSampler::Informed(InformedSampler::from_config(&config.sampler))
        } else {
            ExplorationSampler::Uniform
        }
    }

    /// P(a | p) at point `p` among `obstacles`.
    pub fn probabilities_at(&self, obstacles: &[Pose], p: Vec2) -> [f64; NUM_ACTIONS] {
        match self {
            ExplorationSampler::Uniform => [1.0 / NUM_ACTIONS as f64; NUM_ACTIONS],
            ExplorationSampler::Informed(s) => s.probabilities(obstacles, p),
        }
    }

    /// P(a | p_tool) in `state` (its obstacles' current positions; the distractor is not an
    /// obstacle).
    pub fn probabilities(&self, state: &SimState) -> [f64; NUM_ACTIONS] {
        self.probabilities_at(&state.obstacles, state.tool)
    }

    /// Samples an exploration action for `state`, with exactly one draw from `rng`.
    pub fn sample<R: Rng + ?Sized>(&self, state: &SimState, rng: &mut R) -> Action {
        sample_categorical(&self.probabilities(state), rng)
    }
}

/// How a pure-exploration episode ended, as far as [`measure_collisions`] cares.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ExploreEnd {
    /// The object reached the target.
    Success,
    /// An obstacle was moved.
    Collision,
    /// Any other failure (tool or object out of bounds, timeout).
    OtherFailure,
}

/// What [`measure_collisions`] needs from an environment. Tests use the kinematic stand-in
/// [`crate::dqn::probe::KinematicProbe`]; the simulator's `sim::Env` (API as announced, not yet
/// merged) gets this adapter:
///
/// ```ignore
/// impl ExploreEnv for sim::Env {
///     fn reset(&mut self, seed: u64) -> SimState {
///         sim::Env::reset(self, seed);
///         self.state().clone()
///     }
///     fn step(&mut self, action: Action) -> (SimState, Option<ExploreEnd>) {
///         let end = sim::Env::step(self, action).outcome.map(|o| match o {
///             sim::Outcome::Success => ExploreEnd::Success,
///             sim::Outcome::Collision => ExploreEnd::Collision,
///             _ => ExploreEnd::OtherFailure,
///         });
///         (self.state().clone(), end)
///     }
/// }
/// ```
pub trait ExploreEnv {
    /// Starts the episode of scene seed `seed`; returns its first state.
    fn reset(&mut self, seed: u64) -> SimState;
    /// Executes `action`; returns the new state and, if the episode ended, how.
    fn step(&mut self, action: Action) -> (SimState, Option<ExploreEnd>);
}

/// Outcome counts of [`measure_collisions`].
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct ExploreCounts {
    /// Episodes run.
    pub episodes: u32,
    /// Episodes ending in success.
    pub successes: u32,
    /// Episodes ending in collision.
    pub collisions: u32,
    /// Episodes ending otherwise.
    pub other: u32,
    /// Actions taken in all episodes.
    pub actions: u64,
}

impl ExploreCounts {
    /// Fraction of episodes that ended in collision.
    pub fn collision_rate(&self) -> f64 {
        f64::from(self.collisions) / f64::from(self.episodes.max(1))
    }
}

/// Runs `episodes` pure-exploration episodes (P_exploit = 0) with `sampler`, scene `i` reset
/// with `scene_seed(i)`, actions drawn from `rng`, and counts how they end. This is the
/// measurement by which σ, α, β are chosen: the informed sampler should end fewer episodes in
/// collision than the uniform one on the same scenes.
pub fn measure_collisions<E: ExploreEnv, R: Rng + ?Sized>(
    env: &mut E,
    sampler: &ExplorationSampler,
    episodes: u32,
    scene_seed: impl Fn(u32) -> u64,
    rng: &mut R,
) -> ExploreCounts {
    let mut counts = ExploreCounts {
        episodes,
        ..Default::default()
    };
    for i in 0..episodes {
        let mut state = env.reset(scene_seed(i));
        loop {
            let action = sampler.sample(&state, rng);
            let (next, end) = env.step(action);
            counts.actions += 1;
            state = next;
            match end {
                None => continue,
                Some(ExploreEnd::Success) => counts.successes += 1,
                Some(ExploreEnd::Collision) => counts.collisions += 1,
                Some(ExploreEnd::OtherFailure) => counts.other += 1,
            }
            break;
        }
    }
    counts
}
