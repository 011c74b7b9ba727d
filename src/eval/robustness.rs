//! Robustness scenarios (paper Sec. V-F, Fig. 6 c–j): the greedy policy under sudden changes
//! it never saw in training, next to its success on the same scenes without them.
//!
//! Every trigger is a deterministic function of the episode's states, so a scenario's
//! results are a pure function of the model and the scenes:
//! 1. [`Scenario::MoveObject`]: the first time the tool comes within 3 cm (edge to edge) of
//!    the object, the object jumps 5 cm sideways (+X, else −X, else 3 cm forward: the first
//!    valid placement).
//! 2. [`Scenario::MoveObstacle`]: the first time the object has moved 1 cm from its start (the
//!    push has begun), the obstacle nearest to the object–target segment is put on that
//!    segment, half-way (else at 40 % or 60 %), blocking the direct path.
//! 3. [`Scenario::MoveTarget`]: the first time the object is within `ε_suc + 2` cm of the
//!    target (shortly before success), the target jumps 8 cm sideways (+X, else −X), to the
//!    side that stays on the surface and keeps the marker 1 cm clear of every obstacle.
//! 4. [`Scenario::LowFriction`]: table friction `μ = 0.02` from the start (default 0.5), so
//!    the object slides after each push (≈ 3.7 cm).
//! 5. [`Scenario::Distractor`]: a yellow cube stands in the scene from the start, at the first
//!    free place of a fixed grid at least 6 cm from the object–target segment and 4 cm from
//!    the tool; it counts as pushed if it ends more than 0.5 cm from where it stood.
//! 6. [`Scenario::Obstacles`]: no perturbation, but test scenes with more obstacles than the
//!    model was trained with (compared with the 2-obstacle scenes of the same seed).
//!
//! A perturbation that cannot be placed (every candidate refused by [`Env::perturb`]) is
//! skipped, and the episode counts as not perturbed.

use glam::Vec2;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::nn::Arch;
use crate::pixels::CameraView;
use crate::sim::geom;
use crate::sim::{Action, Env, EnvConfig, Outcome, Perturbation, Pose, Scene, SimState};

use super::EvalError;
use super::policy::GreedyPolicy;

/// One robustness scenario.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Scenario {
    /// No change (the reference).
    Unperturbed,
    /// 1: the object moves while the tool approaches it.
    MoveObject,
    /// 2: an obstacle moves onto the direct path.
    MoveObstacle,
    /// 3: the target moves shortly before success.
    MoveTarget,
    /// 4: low table friction.
    LowFriction,
    /// 5: a yellow distractor cube.
    Distractor,
    /// 6: this many obstacles (test distribution), for a model trained with 2.
    Obstacles(usize),
}

impl Scenario {
    /// The five perturbation scenarios (1–5), in the order.
    pub const PERTURBATIONS: [Scenario; 5] = [
        Scenario::MoveObject,
        Scenario::MoveObstacle,
        Scenario::MoveTarget,
        Scenario::LowFriction,
        Scenario::Distractor,
    ];

    /// A short file-name-friendly name.
    pub fn name(self) -> String {
        match self {
            Scenario::Unperturbed => "unperturbed".into(),
            Scenario::MoveObject => "move-object".into(),
            Scenario::MoveObstacle => "move-obstacle".into(),
            Scenario::MoveTarget => "move-target".into(),
            Scenario::LowFriction => "low-friction".into(),
            Scenario::Distractor => "distractor".into(),
            Scenario::Obstacles(n) => format!("obstacles-{n}"),
        }
    }
}

/// Table friction of [`Scenario::LowFriction`].
pub const LOW_FRICTION: f32 = 0.02;

/// One episode with every state.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Trace {
    /// The states, from the start (index 0) to the end (index = steps).
    pub states: Vec<SimState>,
    /// The actions taken.
    pub actions: Vec<Action>,
    /// How the episode ended.
    pub outcome: Outcome,
    /// The step before which the perturbation was applied (`Some(0)`: from the start).
    pub perturbed_at: Option<u32>,
    /// The distractor ended more than 0.5 cm from where it stood (scenario 5).
    pub distractor_pushed: bool,
}

/// Runs `policy` greedily from `scene` under `scenario`, keeping every state.
pub fn run_traced(
    policy: &mut GreedyPolicy,
    env: &mut Env,
    scene: &Scene,
    scenario: Scenario,
) -> Result<Trace, EvalError> {
    run_traced_with(&mut |s: &SimState| policy.act(s), env, scene, scenario)
}

/// Runs any policy `act` (state → action; the agent's sees only the image of the state) from
/// `scene` under `scenario`, keeping every state.
pub fn run_traced_with(
    act: &mut dyn FnMut(&SimState) -> Action,
    env: &mut Env,
    scene: &Scene,
    scenario: Scenario,
) -> Result<Trace, EvalError> {
    env.reset_to(scene).map_err(EvalError::Scene)?;
    let mut perturbed_at = None;
    match scenario {
        Scenario::LowFriction => {
            env.perturb(Perturbation::SetTableFriction(LOW_FRICTION))
                .map_err(EvalError::Scene)?;
            perturbed_at = Some(0);
        }
        Scenario::Distractor => {
            if let Some(pose) = distractor_place(env) {
                env.perturb(Perturbation::AddDistractor(pose))
                    .map_err(EvalError::Scene)?;
                perturbed_at = Some(0);
            }
        }
        _ => {}
    }
    let start = env.state().clone();
    let mut states = vec![start.clone()];
    let mut actions = Vec::new();
    loop {
        if perturbed_at.is_none() && try_trigger(env, scenario, &start) {
            perturbed_at = Some(env.steps());
            // The perturbed state is what the agent sees next: replace the last state.
            *states.last_mut().expect("not empty") = env.state().clone();
        }
        let a = act(env.state());
        let step = env.step(a);
        actions.push(a);
        states.push(env.state().clone());
        if let Some(outcome) = step.outcome {
            let distractor_pushed = match (start.distractor, env.state().distractor) {
                (Some(a), Some(b)) => (a.pos - b.pos).length() > 0.5,
                _ => false,
            };
            return Ok(Trace {
                states,
                actions,
                outcome,
                perturbed_at,
                distractor_pushed,
            });
        }
    }
}

/// Applies the scenario's mid-episode perturbation if its trigger holds now; `true` if applied.
fn try_trigger(env: &mut Env, scenario: Scenario, start: &SimState) -> bool {
    let s = env.state().clone();
    let g = s.geometry;
    let candidates: Vec<Perturbation> = match scenario {
        Scenario::MoveObject => {
            let gap = geom::disc_square_separation(
                s.tool,
                g.tool_radius,
                s.object.pos,
                s.object.yaw,
                g.cube_size,
            );
            if gap > 3.0 {
                return false;
            }
            [
                Vec2::new(5.0, 0.0),
                Vec2::new(-5.0, 0.0),
                Vec2::new(0.0, 3.0),
            ]
            .into_iter()
            .map(|d| {
                Perturbation::MoveObject(Pose {
                    pos: s.object.pos + d,
                    yaw: s.object.yaw,
                })
            })
            .collect()
        }
        Scenario::MoveObstacle => {
            if (s.object.pos - start.object.pos).length() < 1.0 || s.obstacles.is_empty() {
                return false;
            }
            let (o, t) = (s.object.pos, s.target);
            let nearest = (0..s.obstacles.len())
                .min_by(|&i, &j| {
                    let d = |k: usize| geom::point_segment_distance(s.obstacles[k].pos, o, t);
                    d(i).total_cmp(&d(j))
                })
                .expect("not empty");
            [0.5f32, 0.4, 0.6]
                .into_iter()
                .map(|f| Perturbation::MoveObstacle {
                    index: nearest,
                    pose: Pose {
                        pos: o + (t - o) * f,
                        yaw: 0.0,
                    },
                })
                .collect()
        }
        Scenario::MoveTarget => {
            if (s.object.pos - s.target).length() > env.config().eps_suc + 2.0 {
                return false;
            }
            let half = 0.5 * g.target_size;
            [Vec2::new(8.0, 0.0), Vec2::new(-8.0, 0.0)]
                .into_iter()
                .map(|d| s.target + d)
                .filter(|&p| {
                    s.obstacles.iter().all(|ob| {
                        geom::squares_separation(p, 0.0, half * 2.0, ob.pos, ob.yaw, g.cube_size)
                            >= 1.0
                    })
                })
                .map(Perturbation::MoveTarget)
                .collect()
        }
        _ => return false,
    };
    candidates.into_iter().any(|p| env.perturb(p).is_ok())
}

/// Where scenario 5 puts the distractor: the first valid cell of a 2 cm grid (row by row from
/// the near edge) at least 6 cm from the object–target segment, 4 cm from the tool and
/// 1 cm clear of every cube.
fn distractor_place(env: &Env) -> Option<Pose> {
    let s = env.state();
    let g = s.geometry;
    let half = 0.5 * g.cube_size;
    let mut y = half + 2.0;
    while y <= g.surface.y - half - 2.0 {
        let mut x = half + 2.0;
        while x <= g.surface.x - half - 2.0 {
            let p = Vec2::new(x, y);
            let clear_path = geom::point_segment_distance(p, s.object.pos, s.target) >= 6.0;
            let clear_tool = (p - s.tool).length() >= 4.0 + half;
            let clear_cubes = std::iter::once(s.object)
                .chain(s.obstacles.iter().copied())
                .all(|c| geom::square_square_separation(p, 0.0, c.pos, c.yaw, g.cube_size) >= 1.0);
            if clear_path && clear_tool && clear_cubes {
                return Some(Pose::at(x, y));
            }
            x += 2.0;
        }
        y += 2.0;
    }
    None
}

/// Runs `scenario` on every scene in parallel, the policy seeing through `view` (results in
/// scene order, independent of the thread count).
pub fn run_scenario(
    arch: &Arch,
    params: &[f32],
    view: CameraView,
    env_cfg: &EnvConfig,
    scenes: &[Scene],
    scenario: Scenario,
) -> Result<Vec<Trace>, EvalError> {
    let geometry = env_cfg.scenes.geometry;
    GreedyPolicy::new(arch, params.to_vec(), view, &geometry)?;
    scenes
        .par_iter()
        .map_init(
            || {
                let policy = GreedyPolicy::new(arch, params.to_vec(), view, &geometry)
                    .expect("checked above");
                (policy, Env::new(env_cfg.clone()))
            },
            |(policy, env), scene| run_traced(policy, env, scene, scenario),
        )
        .collect()
}

/// A scenario's results next to the unperturbed run on the same scenes.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ScenarioReport {
    /// The scenario's name.
    pub scenario: String,
    /// Scenes run.
    pub scenes: usize,
    /// Episodes in which the perturbation was applied.
    pub perturbed: usize,
    /// Successes under the scenario.
    pub successes: usize,
    /// Successes without it, on the reference scenes.
    pub unperturbed_successes: usize,
    /// Successes among the perturbed episodes.
    pub successes_when_perturbed: usize,
    /// Episodes that pushed the distractor (scenario 5; 0 otherwise).
    pub distractor_pushed: usize,
    /// Index of the episode shown in the pictures.
    pub representative: usize,
}

/// Summarises `traces` against `reference` (the unperturbed traces of the same or reference
/// scenes).
pub fn report(scenario: Scenario, traces: &[Trace], reference: &[Trace]) -> ScenarioReport {
    let ok = |t: &Trace| t.outcome == Outcome::Success;
    let perturbed =
        |t: &Trace| t.perturbed_at.is_some() || matches!(scenario, Scenario::Obstacles(_));
    ScenarioReport {
        scenario: scenario.name(),
        scenes: traces.len(),
        perturbed: traces.iter().filter(|t| perturbed(t)).count(),
        successes: traces.iter().filter(|t| ok(t)).count(),
        unperturbed_successes: reference.iter().filter(|t| ok(t)).count(),
        successes_when_perturbed: traces.iter().filter(|t| perturbed(t) && ok(t)).count(),
        distractor_pushed: traces.iter().filter(|t| t.distractor_pushed).count(),
        representative: representative(traces, scenario),
    }
}

/// The episode to show: the first perturbed success, else the first perturbed episode, else 0.
pub fn representative(traces: &[Trace], scenario: Scenario) -> usize {
    let perturbed =
        |t: &Trace| t.perturbed_at.is_some() || matches!(scenario, Scenario::Obstacles(_));
    traces
        .iter()
        .position(|t| perturbed(t) && t.outcome == Outcome::Success)
        .or_else(|| traces.iter().position(perturbed))
        .unwrap_or(0)
}
