//! Seeded scene generators (paper Sec. V-A, V-C). The same seed gives the same scene on every
//! machine: randomness comes from `rand_pcg::Pcg64` seeded with the seed and a per-distribution
//! constant, and uniform numbers are made from raw integer draws with `f32` arithmetic only.
//!
//! Both generators draw one candidate scene per attempt and reject it unless it meets the
//! guarantees below; the attempts of one seed form one fixed stream, so a caller-supplied
//! rejection predicate ([`train_scene_where`], [`test_scene_where`], e.g. "a planner solves
//! it") keeps the result a pure function of the seed. Positions are rounded to 0.01 cm.
//!
//! # What every generated scene guarantees (both distributions)
//! - The tool starts at the middle of the near edge, touching it: `(W/2, r)`.
//! - The object (axis-aligned) is in front of the tool: its centre `x` is within
//!   `object_lateral` (10 cm) of the tool's and its centre `y` in `object_y` (`[7, 13]` cm).
//! - The target is ahead of the object: `target.y − object.y ≥ target_ahead` (10 cm), so the
//!   object only ever has to move forward or sideways; reaching it never needs a backward move.
//! - Every cube lies on the surface at least `edge_clearance` (2 cm) from the edges; so does
//!   the target marker.
//! - Any two cubes, and the tool and any cube, are at least `body_clearance` (1 cm) apart;
//!   obstacles are at least `body_clearance` from the target marker (the marker is free).
//!
//! # Training distribution ([`train_scene`]), additionally
//! - Exactly `train_obstacles` (2) obstacles.
//! - At least one obstacle is *directly between* object and target: its centre lies on the
//!   object→target segment at a fraction in `[0.3, 0.7]` of its length, offset sideways by at
//!   most `cube_size / 2`, so the straight push is blocked and the path must bend.
//! - Room to go around: any two obstacles are at least `lane` apart (edge to edge), and the
//!   blocking obstacle has at least `lane` of free space to the left or right surface edge;
//!   `lane` defaults to `cube_size + 2·tool_radius + 1` (7 cm). This makes a detour likely but
//!   does not prove one exists; a planner can reject scenes through [`train_scene_where`].
//!
//! # Test distribution ([`test_scene`])
//! - `n` obstacles placed uniformly at random (no "between" rule and no lane rule), so the
//!   target may be blocked, as in the paper's 3- and 4-obstacle tests.
//!
//! # Near distribution ([`near_scene`]; ours, beyond the paper, issue 43)
//! Easy scenes, which the paper's Fig. 5c implies its training distribution had ("only in very
//! simple scenes" at first) and the training distribution above has none of (its object–target
//! distance is 11.6–32.6 cm, since a blocker between them needs about 11 cm). It does *not*
//! follow the "target ahead" guarantee above; instead:
//! - Tool and object as in both distributions.
//! - The target centre is `d` from the object's, `d` uniform in `near_distance` (`[3, 12]` cm),
//!   in a direction uniform within `near_angle` (45°) of straight ahead (+y); so the object
//!   always has to move forward, at most 45° sideways.
//! - `train_obstacles` (2) obstacles, placed uniformly as in test scenes, but none on the
//!   straight path: every obstacle centre is at least `cube_size + body_clearance` (5 cm) from
//!   the object→target segment, so the straight push is free.
//! - Its own seed domain: the near scene of seed S has nothing to do with the training or test
//!   scene of S, and adding this distribution changed neither of those.

use crate::sim::geom::{self, square_square_separation, squares_separation};
use crate::sim::scene::{Cube, Scene, ScenePhysics};
use crate::sim::state::Geometry;
use glam::Vec2;
use rand_core::{Rng, SeedableRng};
use rand_pcg::Pcg64;
use serde::{Deserialize, Serialize};

/// Mixed into the seed of the training generator.
const TRAIN_DOMAIN: u64 = 0x7452_4149_4e5f_5343; // "tRAIN_SC"
/// Mixed into the seed of the test generator (with the obstacle count).
const TEST_DOMAIN: u64 = 0x5445_5354_5f53_4345; // "TEST_SCE"
/// Mixed into the seed of the near generator (with the obstacle count).
const NEAR_DOMAIN: u64 = 0x4e45_4152_5f53_4345; // "NEAR_SCE"

/// Parameters of the generators. `Default` gives the distributions described in the module docs.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct GenConfig {
    /// Surface, tool and cube sizes.
    pub geometry: Geometry,
    /// Friction and masses written into every scene.
    pub physics: ScenePhysics,
    /// Number of obstacles in training scenes (2).
    pub train_obstacles: usize,
    /// Largest sideways offset of the object's centre from the tool's, cm (10).
    pub object_lateral: f32,
    /// Range of the object's centre `y`, cm (`[7, 13]`).
    pub object_y: [f32; 2],
    /// Least `target.y − object.y`, cm (10).
    pub target_ahead: f32,
    /// Least distance from cubes and marker to the surface edges, cm (2).
    pub edge_clearance: f32,
    /// Least gap between two bodies, and between an obstacle and the marker, cm (1).
    pub body_clearance: f32,
    /// Least gap between two obstacles, and beside the blocking obstacle, in training scenes;
    /// `None` means `cube_size + 2·tool_radius + 1` cm.
    pub lane: Option<f32>,
    /// Attempts before giving up (10 000).
    pub max_attempts: u32,
    /// Near distribution only: range of the object–target distance, cm (`[3, 12]`).
    pub near_distance: [f32; 2],
    /// Near distribution only: largest angle of the object→target direction from straight
    /// ahead (+y), degrees (45).
    pub near_angle: f32,
}

impl Default for GenConfig {
    fn default() -> Self {
        GenConfig {
            geometry: Geometry::default(),
            physics: ScenePhysics::default(),
            train_obstacles: 2,
            object_lateral: 10.0,
            object_y: [7.0, 13.0],
            target_ahead: 10.0,
            edge_clearance: 2.0,
            body_clearance: 1.0,
            lane: None,
            max_attempts: 10_000,
            near_distance: [3.0, 12.0],
            near_angle: 45.0,
        }
    }
}

impl GenConfig {
    /// The lane width, cm.
    pub fn lane(&self) -> f32 {
        self.lane
            .unwrap_or(self.geometry.cube_size + 2.0 * self.geometry.tool_radius + 1.0)
    }
}

/// The generator found no acceptable scene within `max_attempts`.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[error(
    "no acceptable {distribution} scene for seed {seed} in {attempts} attempts: the generator configuration (or the rejection predicate) admits (almost) none"
)]
pub struct GenError {
    /// `"training"`, `"test"` or `"near"`.
    pub distribution: &'static str,
    /// The seed.
    pub seed: u64,
    /// Attempts made.
    pub attempts: u32,
}

/// A uniform `f32` in `[lo, hi)` from 24 random bits.
fn uniform(rng: &mut Pcg64, lo: f32, hi: f32) -> f32 {
    let u = (rng.next_u32() >> 8) as f32 * (1.0 / (1u32 << 24) as f32);
    lo + (hi - lo) * u
}

/// A uniform index in `0..n` (n ≥ 1), by rejection (no modulo bias).
fn index(rng: &mut Pcg64, n: usize) -> usize {
    let n = n as u64;
    let zone = u64::MAX - u64::MAX % n;
    loop {
        let v = rng.next_u64();
        if v < zone {
            return (v % n) as usize;
        }
    }
}

/// Rounds to 0.01 cm.
fn round_cm(v: Vec2) -> Vec2 {
    (v * 100.0).round() / 100.0
}

fn rng_for(seed: u64, domain: u64) -> Pcg64 {
    Pcg64::seed_from_u64(seed ^ domain)
}

/// The two scene distributions.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "snake_case")]
pub enum Distribution {
    /// Training scenes (paper Sec. V-C): an obstacle directly between object and target.
    Train,
    /// Test scenes: obstacles placed at random, without the "between" rule (Sec. V-E.4).
    Test,
    /// Ours, beyond the paper: easy scenes, the target 3–12 cm from the object with a free
    /// straight path (see the module docs).
    Near,
}

/// The scene of `seed` with `n_obstacles` obstacles from `distribution` (for the training
/// distribution, `n_obstacles` replaces `cfg.train_obstacles`), or an error if `cfg` admits none.
pub fn try_scene(
    distribution: Distribution,
    seed: u64,
    n_obstacles: usize,
    cfg: &GenConfig,
) -> Result<Scene, GenError> {
    match distribution {
        Distribution::Train => {
            let cfg = GenConfig {
                train_obstacles: n_obstacles,
                ..cfg.clone()
            };
            try_train_scene(seed, &cfg)
        }
        Distribution::Test => try_test_scene(seed, n_obstacles, cfg),
        Distribution::Near => {
            let cfg = GenConfig {
                train_obstacles: n_obstacles,
                ..cfg.clone()
            };
            try_near_scene(seed, &cfg)
        }
    }
}

/// A near-distribution scene with `cfg.train_obstacles` obstacles (see the module docs).
///
/// # Panics
/// If `cfg` admits no scene (see [`try_near_scene`]).
pub fn near_scene(seed: u64, cfg: &GenConfig) -> Scene {
    try_near_scene(seed, cfg).unwrap_or_else(|e| panic!("{e}"))
}

/// [`near_scene`], or an error if `cfg` admits no scene.
pub fn try_near_scene(seed: u64, cfg: &GenConfig) -> Result<Scene, GenError> {
    let n = cfg.train_obstacles;
    let mut rng = rng_for(seed, NEAR_DOMAIN.wrapping_add(n as u64));
    for _ in 0..cfg.max_attempts {
        if let Some(scene) = sample_near(&mut rng, n, cfg) {
            return Ok(scene);
        }
    }
    Err(GenError {
        distribution: "near",
        seed,
        attempts: cfg.max_attempts,
    })
}

/// A training-distribution scene (see the module docs).
///
/// # Panics
/// If `cfg` admits no scene (see [`try_train_scene`] for the fallible version).
pub fn train_scene(seed: u64, cfg: &GenConfig) -> Scene {
    try_train_scene(seed, cfg).unwrap_or_else(|e| panic!("{e}"))
}

/// A test-distribution scene with `n_obstacles` random obstacles (see the module docs).
///
/// # Panics
/// If `cfg` admits no scene (see [`try_test_scene`]).
pub fn test_scene(seed: u64, n_obstacles: usize, cfg: &GenConfig) -> Scene {
    try_test_scene(seed, n_obstacles, cfg).unwrap_or_else(|e| panic!("{e}"))
}

/// [`train_scene`], or an error if `cfg` admits no scene.
pub fn try_train_scene(seed: u64, cfg: &GenConfig) -> Result<Scene, GenError> {
    train_scene_where(seed, cfg, |_| true)
}

/// [`test_scene`], or an error if `cfg` admits no scene.
pub fn try_test_scene(seed: u64, n_obstacles: usize, cfg: &GenConfig) -> Result<Scene, GenError> {
    test_scene_where(seed, n_obstacles, cfg, |_| true)
}

/// The first training scene of `seed`'s attempt stream that meets the guarantees and that
/// `accept` accepts.
pub fn train_scene_where(
    seed: u64,
    cfg: &GenConfig,
    mut accept: impl FnMut(&Scene) -> bool,
) -> Result<Scene, GenError> {
    let mut rng = rng_for(seed, TRAIN_DOMAIN);
    for _ in 0..cfg.max_attempts {
        if let Some(scene) = sample_train(&mut rng, cfg)
            && accept(&scene)
        {
            return Ok(scene);
        }
    }
    Err(GenError {
        distribution: "training",
        seed,
        attempts: cfg.max_attempts,
    })
}

/// The first test scene of `seed`'s attempt stream that meets the guarantees and that `accept`
/// accepts.
pub fn test_scene_where(
    seed: u64,
    n_obstacles: usize,
    cfg: &GenConfig,
    mut accept: impl FnMut(&Scene) -> bool,
) -> Result<Scene, GenError> {
    let mut rng = rng_for(seed, TEST_DOMAIN.wrapping_add(n_obstacles as u64));
    for _ in 0..cfg.max_attempts {
        if let Some(scene) = sample_test(&mut rng, n_obstacles, cfg)
            && accept(&scene)
        {
            return Ok(scene);
        }
    }
    Err(GenError {
        distribution: "test",
        seed,
        attempts: cfg.max_attempts,
    })
}

/// Tool, object and target as both distributions place them, or `None` if they do not fit.
fn sample_base(rng: &mut Pcg64, cfg: &GenConfig) -> Option<Scene> {
    let g = cfg.geometry;
    let tool = Vec2::new(0.5 * g.surface.x, g.tool_radius);
    let object = round_cm(Vec2::new(
        tool.x + uniform(rng, -cfg.object_lateral, cfg.object_lateral),
        uniform(rng, cfg.object_y[0], cfg.object_y[1]),
    ));
    let te = 0.5 * g.target_size + cfg.edge_clearance;
    let target_y_lo = object.y + cfg.target_ahead;
    let target_y_hi = g.surface.y - te;
    if target_y_lo > target_y_hi {
        return None;
    }
    let target = round_cm(Vec2::new(
        uniform(rng, te, g.surface.x - te),
        uniform(rng, target_y_lo, target_y_hi),
    ));
    let scene = Scene::new(&g, cfg.physics, tool, Cube::at(object), target);
    let ok = cube_on_surface(&scene, object, cfg)
        && target.y - object.y >= cfg.target_ahead
        && geom::disc_square_separation(tool, g.tool_radius, object, 0.0, g.cube_size)
            >= cfg.body_clearance;
    ok.then_some(scene)
}

fn cube_on_surface(scene: &Scene, p: Vec2, cfg: &GenConfig) -> bool {
    let e = 0.5 * scene.cube_size + cfg.edge_clearance;
    p.x >= e && p.x <= scene.surface.x - e && p.y >= e && p.y <= scene.surface.y - e
}

/// A uniformly placed obstacle centre (on the surface with edge clearance).
fn random_obstacle(rng: &mut Pcg64, scene: &Scene, cfg: &GenConfig) -> Vec2 {
    let e = 0.5 * scene.cube_size + cfg.edge_clearance;
    round_cm(Vec2::new(
        uniform(rng, e, scene.surface.x - e),
        uniform(rng, e, scene.surface.y - e),
    ))
}

/// Whether obstacle `p` keeps its clearances to the tool, the object, the target marker and the
/// obstacles already placed.
fn obstacle_fits(scene: &Scene, p: Vec2, cfg: &GenConfig) -> bool {
    let s = scene.cube_size;
    let c = cfg.body_clearance;
    cube_on_surface(scene, p, cfg)
        && geom::disc_square_separation(scene.tool, scene.tool_radius, p, 0.0, s) >= c
        && square_square_separation(scene.object.pos, 0.0, p, 0.0, s) >= c
        && squares_separation(scene.target, 0.0, scene.target_size, p, 0.0, s) >= c
        && scene
            .obstacles
            .iter()
            .all(|o| square_square_separation(o.pos, 0.0, p, 0.0, s) >= c)
}

/// `true` if obstacle centre `p` is directly between object and target (module docs).
pub fn is_between(scene: &Scene, p: Vec2) -> bool {
    let a = scene.object.pos;
    let ab = scene.target - a;
    let len2 = ab.length_squared();
    if len2 == 0.0 {
        return false;
    }
    let t = (p - a).dot(ab) / len2;
    let offset = (p - a).perp_dot(ab).abs() / len2.sqrt();
    (0.3 - 1e-4..=0.7 + 1e-4).contains(&t) && offset <= 0.5 * scene.cube_size + 1e-4
}

fn sample_train(rng: &mut Pcg64, cfg: &GenConfig) -> Option<Scene> {
    let mut scene = sample_base(rng, cfg)?;
    let n = cfg.train_obstacles.max(1);
    let s = scene.cube_size;
    let lane = cfg.lane();

    // Step 1: the blocking obstacle, on the object→target segment.
    let a = scene.object.pos;
    let ab = scene.target - a;
    let normal = ab.perp().normalize_or_zero();
    let t = uniform(rng, 0.3, 0.7);
    let offset = uniform(rng, -0.5 * s, 0.5 * s);
    let blocker = round_cm(a + ab * t + normal * offset);
    if !obstacle_fits(&scene, blocker, cfg) || !is_between(&scene, blocker) {
        return None;
    }
    let side_room = (blocker.x - 0.5 * s).max(scene.surface.x - blocker.x - 0.5 * s);
    if side_room < lane {
        return None;
    }

    // Step 2: the others, anywhere, keeping a lane to every other obstacle.
    let mut obstacles = vec![blocker];
    for _ in 1..n {
        let p = random_obstacle(rng, &scene, cfg);
        scene.obstacles = obstacles.iter().map(|&o| Cube::at(o)).collect();
        let lane_ok = obstacles
            .iter()
            .all(|&o| square_square_separation(o, 0.0, p, 0.0, s) >= lane);
        if !obstacle_fits(&scene, p, cfg) || !lane_ok {
            return None;
        }
        obstacles.push(p);
    }

    // Step 3: the blocker goes to a random place in the list, so the order carries no meaning.
    let k = index(rng, n);
    obstacles.swap(0, k);
    scene.obstacles = obstacles.into_iter().map(Cube::at).collect();
    debug_assert!(scene.validate().is_ok());
    Some(scene)
}

fn sample_test(rng: &mut Pcg64, n: usize, cfg: &GenConfig) -> Option<Scene> {
    let mut scene = sample_base(rng, cfg)?;
    for _ in 0..n {
        let p = random_obstacle(rng, &scene, cfg);
        if !obstacle_fits(&scene, p, cfg) {
            return None;
        }
        scene.obstacles.push(Cube::at(p));
    }
    debug_assert!(scene.validate().is_ok());
    Some(scene)
}

/// Distance from `p` to the segment `a`–`b`.
fn segment_distance(p: Vec2, a: Vec2, b: Vec2) -> f32 {
    let ab = b - a;
    let len2 = ab.length_squared();
    let t = if len2 == 0.0 {
        0.0
    } else {
        ((p - a).dot(ab) / len2).clamp(0.0, 1.0)
    };
    (p - (a + ab * t)).length()
}

/// `true` if obstacle centre `p` keeps the near distribution's straight path free: at least
/// `cube_size + body_clearance` from the object→target segment.
pub fn off_near_path(scene: &Scene, p: Vec2, cfg: &GenConfig) -> bool {
    segment_distance(p, scene.object.pos, scene.target) >= scene.cube_size + cfg.body_clearance
}

/// `true` if the straight push is free in `scene`: every obstacle keeps [`off_near_path`]'s
/// clearance from the object→target segment. Near scenes always have it, training scenes
/// never (their blocker lies on the segment); test scenes may or may not. A measurement of
/// how hard a scene is (`eval --breakdown`), not a guarantee that the straight push succeeds.
pub fn straight_path_free(scene: &Scene, cfg: &GenConfig) -> bool {
    scene
        .obstacles
        .iter()
        .all(|o| off_near_path(scene, o.pos, cfg))
}

fn sample_near(rng: &mut Pcg64, n: usize, cfg: &GenConfig) -> Option<Scene> {
    let g = cfg.geometry;
    let tool = Vec2::new(0.5 * g.surface.x, g.tool_radius);
    let object = round_cm(Vec2::new(
        tool.x + uniform(rng, -cfg.object_lateral, cfg.object_lateral),
        uniform(rng, cfg.object_y[0], cfg.object_y[1]),
    ));
    let d = uniform(rng, cfg.near_distance[0], cfg.near_distance[1]);
    let angle = uniform(rng, -cfg.near_angle, cfg.near_angle).to_radians();
    // The angle is measured from +y: positive turns towards +x. `libm`'s sine and cosine give
    // the same bits on every platform (the system's need not).
    let target = round_cm(object + d * Vec2::new(libm::sinf(angle), libm::cosf(angle)));
    let te = 0.5 * g.target_size + cfg.edge_clearance;
    if target.x < te || target.x > g.surface.x - te || target.y < te || target.y > g.surface.y - te
    {
        return None;
    }
    let mut scene = Scene::new(&g, cfg.physics, tool, Cube::at(object), target);
    let ok = cube_on_surface(&scene, object, cfg)
        && geom::disc_square_separation(tool, g.tool_radius, object, 0.0, g.cube_size)
            >= cfg.body_clearance;
    if !ok {
        return None;
    }
    for _ in 0..n {
        let p = random_obstacle(rng, &scene, cfg);
        if !obstacle_fits(&scene, p, cfg) || !off_near_path(&scene, p, cfg) {
            return None;
        }
        scene.obstacles.push(Cube::at(p));
    }
    debug_assert!(scene.validate().is_ok());
    Some(scene)
}
