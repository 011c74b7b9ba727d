//! A full-knowledge planner: the classic-planning baseline the paper's introduction contrasts
//! with learning, and the labeller of solvable scenes.
//!
//! The planner sees the true [`SimState`] (not the camera image) and uses the simulator itself
//! as its model: it runs a weighted best-first search (weighted A*) over simulator states,
//! cloning the whole physics state ([`Env`] is `Clone`) for every successor. Each node is one
//! state after `g` actions; its priority is `f = g + w·h` with the heuristic
//!
//! ```text
//! h = max(0, L − ε_suc)                        push still needed, cm (≈ actions)
//!   + |p − tool|                              approach to the pushing point, cm
//!   + k_back · max(0, tool.y − p.y)           the tool cannot move back (−Y)
//!   + k_contact · Σ_i |obstacle_i − ref_i|    any obstacle contact, cm of displacement
//! p = o − (q − o)/|q − o| · (s/2 + r)         where the tool must be to push o towards q
//! ```
//!
//! (`o` object, `t` target, `s` cube edge, `r` tool radius; all in cm, so `h` counts 1 cm
//! actions.) The path cost `g` counts actions; with a clearance margin `m > 0`
//! ([`PlanConfig::clearance`], off by default) each step instead costs
//!
//! ```text
//! 1 + k_clear · Σ_i ( max(0, m − d(tool, obstacle_i)) + max(0, m − d(object, obstacle_i)) )
//! ```
//!
//! at the state it reaches (`d` the separation of the footprints, cm; [`clearance`]), so of
//! two plans of about the same length the search prefers the one that keeps `m` away from the
//! obstacles. `q` and `L` come from [`object_path`]: `q = t` and `L = |t − o|` when no obstacle
//! is near the straight segment from `o` to `t`, otherwise `q` is a waypoint beside the first
//! obstacle in the way and `L` the length of the path through it. Successors whose step ends the episode in failure (collision, out of bounds,
//! timeout) are dropped; the first successor that succeeds ends the search. States are merged
//! when the tool (0.05 cm), the object (0.25 cm, 0.1 rad) and every obstacle (0.1 cm) fall in the
//! same cells, so pushes that differ by rounding are not searched twice.
//!
//! The search is sequential and has no random choices (ties go to the shallower, then the earlier node), so a plan
//! is a pure function of the scene, the configuration and the budget. Labelling many scenes runs
//! one search per scene in parallel ([`plan_all`]); the results do not depend on the thread
//! count.
//!
//! The plan is "solved" only if the search found a successful action sequence within
//! `budget` node expansions; a scene it does not solve may still be solvable (the search is
//! incomplete and weighted, so plans are short but not always the shortest).

use std::cmp::Reverse;
use std::collections::{BinaryHeap, HashSet};

use glam::Vec2;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::sim::{Action, Env, EnvConfig, Outcome, Scene, SceneError, SimState, geom};

/// How the planner searches.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PlanConfig {
    /// Node expansions before giving up (default 3000). One expansion steps the simulator
    /// five times.
    pub budget: usize,
    /// Weight `w` of the heuristic (default 2: plans at most about twice the shortest, found
    /// much faster than with plain A*, `w = 1`).
    pub weight: f32,
    /// `k_contact`: heuristic cost per cm of obstacle displacement (default 200, i.e. a
    /// contact that moves an obstacle 0.1 cm costs as much as 20 actions).
    pub contact_penalty: f32,
    /// `k_back`: heuristic cost per cm the tool is ahead (+Y) of the pushing point (default 3).
    pub back_penalty: f32,
    /// `m`: the clearance margin, cm (default 0: off, every step costs 1). See the module docs.
    pub clearance: f32,
    /// `k_clear`: the extra step cost per cm a body is inside the margin of an obstacle
    /// (default 1).
    pub clearance_penalty: f32,
    /// The task (episode limit, thresholds, physics).
    pub env: EnvConfig,
}

impl Default for PlanConfig {
    fn default() -> Self {
        PlanConfig {
            budget: 3000,
            weight: 2.0,
            contact_penalty: 200.0,
            back_penalty: 3.0,
            clearance: 0.0,
            clearance_penalty: 1.0,
            env: EnvConfig::default(),
        }
    }
}

/// What one search found.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PlanResult {
    /// A successful action sequence was found within the budget.
    pub solved: bool,
    /// The successful plan (empty if not solved), in order.
    pub actions: Vec<Action>,
    /// Node expansions used.
    pub expansions: usize,
    /// Simulator steps run (successors generated).
    pub sim_steps: usize,
    /// Smallest object–target distance reached by any searched state, cm.
    pub best_distance: f32,
    /// The smallest separation, cm, between the tool or the object and any obstacle along the
    /// plan (every state after the start; [`clearance`]); `None` if not solved or with no
    /// obstacles.
    #[serde(default)]
    pub min_separation: Option<f32>,
}

impl PlanResult {
    /// The plan's length in actions, if solved.
    pub fn length(&self) -> Option<usize> {
        self.solved.then_some(self.actions.len())
    }

    /// The plan's actions numbered 1..=5 as in the paper.
    pub fn paper_actions(&self) -> Vec<u8> {
        self.actions.iter().map(|a| a.index() as u8 + 1).collect()
    }
}

/// Plans `scene` with the default configuration and `budget` expansions.
pub fn plan(scene: &Scene, budget: usize) -> Result<PlanResult, SceneError> {
    plan_with(
        scene,
        &PlanConfig {
            budget,
            ..PlanConfig::default()
        },
    )
}

/// `true` if the planner solves `scene` within `budget` expansions.
pub fn solvable(scene: &Scene, budget: usize) -> Result<bool, SceneError> {
    Ok(plan(scene, budget)?.solved)
}

/// Plans every scene (in parallel over scenes on the current rayon pool; results in scene
/// order and independent of the thread count).
pub fn plan_all(scenes: &[Scene], cfg: &PlanConfig) -> Result<Vec<PlanResult>, SceneError> {
    scenes.par_iter().map(|s| plan_with(s, cfg)).collect()
}

/// One search node. The physics state is dropped once the node is expanded.
struct Node {
    env: Option<Env>,
    parent: u32,
    action: Action,
    /// Path cost `g` from the root (actions, plus clearance costs).
    cost: f64,
    /// Smallest tool/object–obstacle separation along the path, cm.
    min_sep: f32,
}

/// The separations of `state`: `(smallest, intrusion)`, where `smallest` is the smallest
/// separation, cm, between the tool (a disc) or the object (a square) and any obstacle
/// (squares; touching is 0), and `intrusion = Σ_i max(0, m − d_tool,i) + max(0, m − d_obj,i)`
/// for the margin `margin` (cm). With no obstacles, `(∞, 0)`.
pub fn clearance(state: &SimState, margin: f32) -> (f32, f32) {
    let g = state.geometry;
    let mut smallest = f32::INFINITY;
    let mut intrusion = 0.0;
    for ob in &state.obstacles {
        let d_tool =
            geom::disc_square_separation(state.tool, g.tool_radius, ob.pos, ob.yaw, g.cube_size);
        let d_obj = geom::square_square_separation(
            state.object.pos,
            state.object.yaw,
            ob.pos,
            ob.yaw,
            g.cube_size,
        );
        for d in [d_tool, d_obj] {
            smallest = smallest.min(d);
            intrusion += (margin - d).max(0.0);
        }
    }
    (smallest, intrusion)
}

/// The heuristic `h` of the module docs for `state`, with `obstacle_ref` the collision
/// references of the obstacles.
pub fn heuristic(state: &SimState, obstacle_ref: &[Vec2], cfg: &PlanConfig) -> f32 {
    let g = state.geometry;
    let o = state.object.pos;
    let (goal, path) = object_path(state);
    let push = (path - cfg.env.eps_suc).max(0.0);
    let to_goal = goal - o;
    let d = to_goal.length();
    let approach = if d > 1e-6 {
        let p = o - to_goal / d * (0.5 * g.cube_size + g.tool_radius);
        (p - state.tool).length() + cfg.back_penalty * (state.tool.y - p.y).max(0.0)
    } else {
        0.0
    };
    let moved: f32 = state
        .obstacles
        .iter()
        .zip(obstacle_ref)
        .map(|(p, r)| (p.pos - *r).length())
        .sum();
    push + approach + cfg.contact_penalty * moved
}

/// The object's way to the target, as `(first goal, path length in cm)`: straight to the
/// target, or, if an obstacle lies within `1.2·s` of the straight segment, via a waypoint
/// `1.2·s + 1` cm beside the first such obstacle (on the side with the shorter path that stays
/// on the surface). One waypoint only: a cheap, obstacle-aware estimate, not a shortest path.
pub fn object_path(state: &SimState) -> (Vec2, f32) {
    let g = state.geometry;
    let o = state.object.pos;
    let t = state.target;
    let seg = t - o;
    let len = seg.length();
    if len < 1e-6 {
        return (t, 0.0);
    }
    let dir = seg / len;
    let clearance = 1.2 * g.cube_size;
    // Step 1: the first obstacle (along the segment) that blocks the straight push.
    let blocking = state
        .obstacles
        .iter()
        .map(|ob| ob.pos)
        .filter(|&c| geom::point_segment_distance(c, o, t) < clearance)
        .map(|c| ((c - o).dot(dir), c))
        .filter(|&(along, _)| along > 0.0)
        .min_by(|a, b| a.0.total_cmp(&b.0));
    let Some((_, c)) = blocking else {
        return (t, len);
    };
    // Step 2: a waypoint beside it, on the side with the shorter path on the surface.
    let perp = Vec2::new(-dir.y, dir.x);
    let margin = 0.5 * g.cube_size;
    let on_surface = |w: Vec2| {
        w.x >= margin && w.x <= g.surface.x - margin && w.y >= margin && w.y <= g.surface.y - margin
    };
    [1.0f32, -1.0]
        .into_iter()
        .map(|side| c + perp * side * (clearance + 1.0))
        .filter(|&w| on_surface(w))
        .map(|w| (w, (w - o).length() + (t - w).length()))
        .min_by(|a, b| a.1.total_cmp(&b.1))
        .unwrap_or((t, len))
}

/// The merge key of a state (see the module docs).
fn state_key(state: &SimState) -> Vec<i32> {
    let q = |v: f32, cell: f32| (v / cell).round() as i32;
    let mut key = vec![
        q(state.tool.x, 0.05),
        q(state.tool.y, 0.05),
        q(state.object.pos.x, 0.25),
        q(state.object.pos.y, 0.25),
        q(state.object.yaw, 0.1),
    ];
    for ob in &state.obstacles {
        key.push(q(ob.pos.x, 0.1));
        key.push(q(ob.pos.y, 0.1));
    }
    key
}

/// Integer priority (f in 1/1000 action) so the heap has a total order without float keys.
fn priority(g: f64, h: f32, w: f32) -> i64 {
    ((g + w as f64 * h as f64) * 1000.0).round() as i64
}

/// Plans `scene` with `cfg` (see the module docs).
pub fn plan_with(scene: &Scene, cfg: &PlanConfig) -> Result<PlanResult, SceneError> {
    let mut root = Env::new(cfg.env.clone());
    root.reset_to(scene)?;
    Ok(plan_from(root, cfg))
}

/// Plans onwards from `root`, an episode in progress: its simulator state (contacts included)
/// and its step count carry over, so the plan is exact for that very episode and respects its
/// remaining step limit. `cfg.env` is not used; `root` has its own.
pub fn plan_from(root: Env, cfg: &PlanConfig) -> PlanResult {
    let mut best_distance = (root.state().object.pos - root.state().target).length();
    let mut seen: HashSet<Vec<i32>> = HashSet::new();
    seen.insert(state_key(root.state()));
    let h0 = heuristic(root.state(), root.obstacle_reference(), cfg);
    let mut nodes = vec![Node {
        env: Some(root),
        parent: u32::MAX,
        action: Action::FORWARD,
        cost: 0.0,
        min_sep: f32::INFINITY,
    }];
    // Min-heap on (f, depth, insertion order): ties go to the shallower, then the earlier node.
    let mut open = BinaryHeap::new();
    open.push(Reverse((priority(0.0, h0, cfg.weight), 0u32, 0u32)));
    let mut expansions = 0;
    let mut sim_steps = 0;

    while let Some(Reverse((_, g, index))) = open.pop() {
        if expansions >= cfg.budget {
            break;
        }
        expansions += 1;
        let env = nodes[index as usize].env.take().expect("expanded once");
        let (parent_cost, parent_sep) = (nodes[index as usize].cost, nodes[index as usize].min_sep);
        for a in Action::ALL {
            let mut child = env.clone();
            let step = child.step(a);
            sim_steps += 1;
            let s = child.state();
            best_distance = best_distance.min((s.object.pos - s.target).length());
            match step.outcome {
                Some(Outcome::Success) => {
                    let mut actions = vec![a];
                    let mut i = index;
                    while nodes[i as usize].parent != u32::MAX {
                        actions.push(nodes[i as usize].action);
                        i = nodes[i as usize].parent;
                    }
                    actions.reverse();
                    let min_sep = parent_sep.min(clearance(s, 0.0).0);
                    return PlanResult {
                        solved: true,
                        actions,
                        expansions,
                        sim_steps,
                        best_distance,
                        min_separation: min_sep.is_finite().then_some(min_sep),
                    };
                }
                Some(_) => continue,
                None => {}
            }
            if !seen.insert(state_key(s)) {
                continue;
            }
            // Separations only for the successors that are kept (not for failures or merges).
            let (sep, intrusion) = clearance(s, cfg.clearance);
            let min_sep = parent_sep.min(sep);
            let h = heuristic(s, child.obstacle_reference(), cfg);
            let step_cost = if cfg.clearance > 0.0 {
                1.0 + cfg.clearance_penalty as f64 * intrusion as f64
            } else {
                1.0
            };
            let cost = parent_cost + step_cost;
            let id = nodes.len() as u32;
            open.push(Reverse((priority(cost, h, cfg.weight), g + 1, id)));
            nodes.push(Node {
                env: Some(child),
                parent: index,
                action: a,
                cost,
                min_sep,
            });
        }
    }
    PlanResult {
        solved: false,
        actions: Vec::new(),
        expansions,
        sim_steps,
        best_distance,
        min_separation: None,
    }
}

/// The planner's ties at `root`: a bit mask (bit `a` for action `a`) of the first actions
/// after which the task is solved in the fewest actions ([`first_action_lengths`]). The mask
/// holds every action of the shortest length found, so it is never empty, and it may leave out
/// the plan's own first action when a successor finds a shorter way (the planner is weighted
/// A*, not optimal). Costs up to `NUM_ACTIONS − 1` more plans. Deterministic.
///
/// # Panics
/// If `plan` is not solved.
pub fn shortest_first_actions(root: &Env, plan: &PlanResult, cfg: &PlanConfig) -> u8 {
    shortest_mask(&first_action_lengths(root, plan, cfg))
}

/// The length of the shortest way found to solve the task from `root` through each first
/// action, indexed by action: `plan` must be [`plan_from`]`(root)` and solved; its first action
/// counts its length, and every other action is stepped once and planned onwards from there
/// with [`successor_budget`] expansions (a success in that one step counts 1). `None`: the step
/// ends the episode otherwise, or the successor is not solved within that budget (a dead end,
/// or a way much harder than the root's). Costs up to `NUM_ACTIONS − 1` more plans.
/// Deterministic.
///
/// # Panics
/// If `plan` is not solved.
pub fn first_action_lengths(
    root: &Env,
    plan: &PlanResult,
    cfg: &PlanConfig,
) -> [Option<usize>; crate::sim::NUM_ACTIONS] {
    let first = *plan
        .actions
        .first()
        .filter(|_| plan.solved)
        .expect("a solved plan");
    let successor_cfg = PlanConfig {
        budget: successor_budget(plan, cfg),
        ..cfg.clone()
    };
    let mut lengths = [None; crate::sim::NUM_ACTIONS];
    lengths[first.index()] = Some(plan.actions.len());
    for a in Action::ALL {
        if a == first {
            continue;
        }
        let mut child = root.clone();
        lengths[a.index()] = match child.step(a).outcome {
            Some(Outcome::Success) => Some(1),
            Some(_) => None,
            None => plan_from(child, &successor_cfg).length().map(|n| n + 1),
        };
    }
    lengths
}

/// The bit mask of the shortest entries of [`first_action_lengths`] (never empty: the plan's
/// own first action has a length).
pub fn shortest_mask(lengths: &[Option<usize>]) -> u8 {
    let Some(best) = lengths.iter().flatten().min().copied() else {
        return 0;
    };
    (0..lengths.len())
        .filter(|&a| lengths[a] == Some(best))
        .fold(0u8, |m, a| m | 1 << a)
}

/// The bit mask of the dead ends of [`first_action_lengths`]: the actions with no length.
pub fn dead_end_mask(lengths: &[Option<usize>]) -> u8 {
    (0..lengths.len())
        .filter(|&a| lengths[a].is_none())
        .fold(0u8, |m, a| m | 1 << a)
}

/// The actions that end the episode in failure at once from `env`: a bit mask (bit `a` for
/// action `a`) of the actions whose one step ends it with a collision, the tool out of bounds
/// or the object out of bounds. A timeout is not counted (at the last step every action times
/// out alike). Costs one simulator step per action; deterministic.
pub fn fatal_actions(env: &Env) -> u8 {
    Action::ALL
        .iter()
        .filter(|&&a| {
            let mut child = env.clone();
            matches!(
                child.step(a).outcome,
                Some(Outcome::Collision | Outcome::ToolOutOfBounds | Outcome::ObjectOutOfBounds)
            )
        })
        .fold(0u8, |m, a| m | 1 << a.index())
}

/// The expansion budget of each successor's plan in [`shortest_first_actions`]: twice what
/// the root's plan took, at least 100, at most `cfg.budget`. A successor on an equally short
/// way is about as easy to solve as the root, while a dead end (a step towards an obstacle,
/// say) would otherwise burn the whole budget. With the full 3000 for every successor, one
/// `imitate` iteration's rollouts and labels (150 episodes) took about 14 minutes instead of
/// 2–3 without ties (one thread, on a machine shared by three runs).
pub fn successor_budget(plan: &PlanResult, cfg: &PlanConfig) -> usize {
    (2 * plan.expansions).max(100).min(cfg.budget)
}

/// Replays `actions` from `scene` and returns how the episode ended (`None` if it had not
/// ended after the last action) and the number of steps taken.
pub fn replay(
    scene: &Scene,
    actions: &[Action],
    env_cfg: &EnvConfig,
) -> Result<(Option<Outcome>, u32), SceneError> {
    let mut env = Env::new(env_cfg.clone());
    env.reset_to(scene)?;
    for &a in actions {
        if let Some(o) = env.step(a).outcome {
            return Ok((Some(o), env.steps()));
        }
    }
    Ok((None, env.steps()))
}
