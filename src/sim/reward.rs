//! Episode ends and the shaped reward (paper Sec. II-B and IV-B, Eq. (4)–(7)).
//!
//! Both are pure functions of plain positions, so they can be tested without physics.
//!
//! **Episode end.** After each step, in this order (the first that holds wins):
//! 1. [`Outcome::Collision`]: some obstacle is more than `ε_fail` (0.5 cm) from its reference
//!    position (its position at the start of the episode, or where a perturbation last put it);
//! 2. [`Outcome::ToolOutOfBounds`]: the tool's centre is outside the work surface;
//! 3. [`Outcome::ObjectOutOfBounds`]: the object's centre is outside the work surface (our
//!    addition: the paper does not say what happens when the object is pushed off the table);
//! 4. [`Outcome::Timeout`]: `n_steps` (150) steps have been taken;
//! 5. [`Outcome::Success`]: `‖p_man − p_target‖ < ε_suc` (2 cm).
//!
//! Failures are checked before success on the same step: a push that brings the object onto the
//! target while knocking an obstacle, or on the 150th step, is a failure. "Outside" means
//! strictly outside the closed rectangle `[0, W] × [0, H]`.
//!
//! **Reward.** `r_t = α1·r_tool + α2·r_target + α3·r_term` with `α = (0.1, 0.2, 1)`,
//! - `r_tool = (‖p_tool,t−1 − p_man,t−1‖ − ‖p_tool,t − p_man,t‖) / d_a`,
//! - `r_target = (‖p_man,t−1 − p_target,t−1‖ − ‖p_man,t − p_target,t‖) / d_a`,
//! - `r_term = +1` on success, `−1` on any failure, `0` on every non-terminal step.
//!
//! "t − 1" is the state the action was chosen in, i.e. after any perturbation applied between
//! steps; so a perturbation itself is never rewarded or punished. Distances are computed in
//! `f64` and the terms rounded to `f32`.

use crate::sim::state::SimState;
use glam::Vec2;
use serde::{Deserialize, Serialize};

/// How an episode ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum Outcome {
    /// The object's centre is within `ε_suc` of the target's.
    Success,
    /// An obstacle moved more than `ε_fail` from its reference position.
    Collision,
    /// The tool's centre left the work surface.
    ToolOutOfBounds,
    /// The object's centre left the work surface (not in the paper).
    ObjectOutOfBounds,
    /// `n_steps` steps without another outcome.
    Timeout,
}

impl Outcome {
    /// Every outcome, in declaration order (the order of their codes in binary forms).
    pub const ALL: [Outcome; 5] = [
        Outcome::Success,
        Outcome::Collision,
        Outcome::ToolOutOfBounds,
        Outcome::ObjectOutOfBounds,
        Outcome::Timeout,
    ];

    /// `true` for [`Outcome::Success`].
    pub fn is_success(self) -> bool {
        self == Outcome::Success
    }

    /// The terminal reward `r_term`: +1 for success, −1 for every failure.
    pub fn term_reward(self) -> f32 {
        if self.is_success() { 1.0 } else { -1.0 }
    }
}

/// The weights `α1, α2, α3` of the reward terms.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RewardWeights {
    /// `α1`, weight of `r_tool` (paper: 0.1).
    pub tool: f32,
    /// `α2`, weight of `r_target` (paper: 0.2).
    pub target: f32,
    /// `α3`, weight of `r_term` (paper: 1).
    pub term: f32,
    /// A cost subtracted from every step's reward (ours, beyond the paper; 0 there). With it,
    /// moving back and forth until the timeout is worth less than any ending of the episode.
    #[serde(default, skip_serializing_if = "is_zero")]
    pub step: f32,
}

/// `true` for 0 (the type's default), whose field is left out of the serialised form, so
/// files written before the field existed stay the same (`skip_serializing_if`).
pub(crate) fn is_zero<T: Default + PartialEq>(v: &T) -> bool {
    *v == T::default()
}

impl Default for RewardWeights {
    fn default() -> Self {
        RewardWeights {
            tool: 0.1,
            target: 0.2,
            term: 1.0,
            step: 0.0,
        }
    }
}

/// The reward of one step, term by term (unweighted) and the weighted sum.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Reward {
    /// `r_tool`: decrease of the tool–object distance, in units of `d_a`.
    pub tool: f32,
    /// `r_target`: decrease of the object–target distance, in units of `d_a`.
    pub target: f32,
    /// `r_term`: +1 on success, −1 on failure, 0 otherwise.
    pub term: f32,
    /// `α1·tool + α2·target + α3·term − step` (`step` the weights' step cost, 0 in the paper).
    pub total: f32,
}

impl Reward {
    /// All zero (the result of a refused step).
    pub const ZERO: Reward = Reward {
        tool: 0.0,
        target: 0.0,
        term: 0.0,
        total: 0.0,
    };
}

/// The positions the reward depends on, cm.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RewardPoints {
    /// Tool centre.
    pub tool: Vec2,
    /// Object centre.
    pub object: Vec2,
    /// Target centre.
    pub target: Vec2,
}

impl RewardPoints {
    /// The points of `state`.
    pub fn of(state: &SimState) -> RewardPoints {
        RewardPoints {
            tool: state.tool,
            object: state.object.pos,
            target: state.target,
        }
    }
}

/// Euclidean distance in `f64`.
pub fn dist(a: Vec2, b: Vec2) -> f64 {
    let dx = a.x as f64 - b.x as f64;
    let dy = a.y as f64 - b.y as f64;
    (dx * dx + dy * dy).sqrt()
}

/// The reward for going from `prev` (time t − 1) to `next` (time t), with `outcome` the episode
/// end decided at `next`, if any. `d_a` is the action length in cm.
pub fn reward(
    prev: RewardPoints,
    next: RewardPoints,
    outcome: Option<Outcome>,
    d_a: f32,
    w: RewardWeights,
) -> Reward {
    let d_a = d_a as f64;
    let tool = ((dist(prev.tool, prev.object) - dist(next.tool, next.object)) / d_a) as f32;
    let target = ((dist(prev.object, prev.target) - dist(next.object, next.target)) / d_a) as f32;
    let term = outcome.map_or(0.0, Outcome::term_reward);
    // Minus a zero step cost is the paper's sum bit for bit.
    let total = w.tool * tool + w.target * target + w.term * term - w.step;
    Reward {
        tool,
        target,
        term,
        total,
    }
}

/// The thresholds that decide an episode's end.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EndRule {
    /// `ε_suc`, cm.
    pub eps_suc: f32,
    /// `ε_fail`, cm.
    pub eps_fail: f32,
    /// `n_steps`.
    pub n_steps: u32,
}

/// `true` if `p` is inside the closed rectangle `[0, size.x] × [0, size.y]`.
pub fn on_surface(p: Vec2, size: Vec2) -> bool {
    p.x >= 0.0 && p.x <= size.x && p.y >= 0.0 && p.y <= size.y
}

/// The episode end at `state` after `steps` steps, with `obstacle_ref[i]` the reference
/// position of obstacle `i` (see the module docs for the order of the checks).
pub fn episode_end(
    state: &SimState,
    obstacle_ref: &[Vec2],
    steps: u32,
    rule: EndRule,
) -> Option<Outcome> {
    let surface = state.geometry.surface;
    let moved = state
        .obstacles
        .iter()
        .zip(obstacle_ref)
        .any(|(o, r)| dist(o.pos, *r) > rule.eps_fail as f64);
    if moved {
        Some(Outcome::Collision)
    } else if !on_surface(state.tool, surface) {
        Some(Outcome::ToolOutOfBounds)
    } else if !on_surface(state.object.pos, surface) {
        Some(Outcome::ObjectOutOfBounds)
    } else if steps >= rule.n_steps {
        Some(Outcome::Timeout)
    } else if reached(state.object.pos, state.target, rule.eps_suc) {
        Some(Outcome::Success)
    } else {
        None
    }
}

/// The success test of [`episode_end`]: the object's centre is closer than `eps_suc` to the
/// target's, `‖p_man − p_target‖ < ε_suc`.
pub fn reached(object: Vec2, target: Vec2, eps_suc: f32) -> bool {
    dist(object, target) < eps_suc as f64
}

/// The episode end [`episode_end`] would have decided at a step whose recorded end was
/// `recorded`, had the target been `target` (hindsight relabelling, ours): every failure
/// (collision, tool or object off the table, timeout) stays what it was, since none of them
/// depends on the target and all are checked before success; otherwise (no end, or a success
/// at the old target) it is a success exactly when the object's centre `object` passes
/// [`reached`] at the new target, and no end if not. So a relabel never turns a failure into a
/// success, and a success always means what the simulator's test means.
pub fn relabelled_end(
    recorded: Option<Outcome>,
    object: Vec2,
    target: Vec2,
    eps_suc: f32,
) -> Option<Outcome> {
    match recorded {
        None | Some(Outcome::Success) => {
            reached(object, target, eps_suc).then_some(Outcome::Success)
        }
        failure => failure,
    }
}
