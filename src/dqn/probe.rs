//! A physics-free stand-in scene for measuring exploration samplers before (and beside) the
//! simulator: [`KinematicProbe`] implements [`ExploreEnv`].
//!
//! It keeps only what decides whether a pure-exploration tool path ends in a collision: the
//! disc-shaped tool moves exactly `step_cm` per action, and the episode ends when the disc
//! overlaps an obstacle square (collision), the tool centre leaves the surface, or after
//! `max_steps` actions. The object and the target are placed (so the scene has the paper's
//! structure: two obstacles, one of them between object and target) but the object is not pushed
//! and success never happens. Collision rates measured here are therefore rates of the tool
//! running into obstacles, not the simulator's full rate, which also counts obstacles hit by
//! the pushed object; the simulator measurement ([`measure_collisions`] on `sim::Env`) is the
//! authoritative one.
//!
//! [`measure_collisions`]: crate::dqn::sampler::measure_collisions

use crate::dqn::sampler::{ExploreEnd, ExploreEnv};
use crate::sim::{Action, Geometry, Pose, SimState};
use crate::task::seeds::splitmix64;
use glam::Vec2;
use rand::{RngExt, SeedableRng};
use rand_pcg::Pcg64;

/// Kinematic tool among fixed obstacle squares (see the module documentation).
#[derive(Clone, Debug)]
pub struct KinematicProbe {
    /// Length of one move, cm.
    pub step_cm: f32,
    /// Episode limit.
    pub max_steps: u32,
    state: SimState,
    steps: u32,
}

impl KinematicProbe {
    /// A probe with the paper's d_a = 1 cm and n_steps = 150.
    pub fn new() -> Self {
        KinematicProbe {
            step_cm: 1.0,
            max_steps: 150,
            state: Self::scene(0),
            steps: 0,
        }
    }

    /// The probe scene of `seed` on the default 50 × 30 cm surface: the tool at (25, 1.5);
    /// the object at x ∈ [10, 40], y ∈ [7, 13]; the target at x ∈ [8, 42], y ∈ [21, 26];
    /// obstacle 1 on the object–target segment (40–60 % of the way, ±1 cm jitter); obstacle 2
    /// anywhere in x ∈ [4, 46], y ∈ [6, 26], at least one cube size from the other cubes and
    /// the target.
    pub fn scene(seed: u64) -> SimState {
        let g = Geometry::default();
        let mut rng = Pcg64::seed_from_u64(splitmix64(seed));
        let mut uniform = |lo: f32, hi: f32| lo + (hi - lo) * rng.random::<f32>();
        let object = Vec2::new(uniform(10.0, 40.0), uniform(7.0, 13.0));
        let target = Vec2::new(uniform(8.0, 42.0), uniform(21.0, 26.0));
        let t = uniform(0.4, 0.6);
        let jitter = Vec2::new(uniform(-1.0, 1.0), uniform(-1.0, 1.0));
        let first = object + (target - object) * t + jitter;
        let mut second = Vec2::new(uniform(4.0, 46.0), uniform(6.0, 26.0));
        let min_gap = 1.5 * g.cube_size;
        for _ in 0..100 {
            let clear = [object, first, target]
                .iter()
                .all(|c| c.distance(second) >= min_gap);
            if clear {
                break;
            }
            second = Vec2::new(uniform(4.0, 46.0), uniform(6.0, 26.0));
        }
        SimState {
            geometry: g,
            tool: Vec2::new(25.0, 1.5),
            object: Pose {
                pos: object,
                yaw: 0.0,
            },
            target,
            obstacles: vec![
                Pose {
                    pos: first,
                    yaw: 0.0,
                },
                Pose {
                    pos: second,
                    yaw: 0.0,
                },
            ],
            distractor: None,
        }
    }

    /// Whether the tool disc at `tool` overlaps the axis-aligned square obstacle `o`.
    fn touches(g: &Geometry, tool: Vec2, o: &Pose) -> bool {
        let half = 0.5 * g.cube_size;
        let d = ((tool - o.pos).abs() - Vec2::splat(half)).max(Vec2::ZERO);
        d.length_squared() < g.tool_radius * g.tool_radius
    }
}

impl Default for KinematicProbe {
    fn default() -> Self {
        Self::new()
    }
}

impl ExploreEnv for KinematicProbe {
    fn reset(&mut self, seed: u64) -> SimState {
        self.state = Self::scene(seed);
        self.steps = 0;
        self.state.clone()
    }

    fn step(&mut self, action: Action) -> (SimState, Option<ExploreEnd>) {
        let s = &mut self.state;
        s.tool += action.direction() * self.step_cm;
        self.steps += 1;
        let g = s.geometry;
        let outside =
            s.tool.x < 0.0 || s.tool.y < 0.0 || s.tool.x > g.surface.x || s.tool.y > g.surface.y;
        let end = if s.obstacles.iter().any(|o| Self::touches(&g, s.tool, o)) {
            Some(ExploreEnd::Collision)
        } else if outside || self.steps >= self.max_steps {
            Some(ExploreEnd::OtherFailure)
        } else {
            None
        };
        (s.clone(), end)
    }
}
