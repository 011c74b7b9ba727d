//! Hindsight experience replay (Andrychowicz et al., NeurIPS 2017; ours, `her`, off by
//! default): relabelling a stored experience with a target the object actually reached later
//! in its episode.
//!
//! The replay buffer keeps, for every episode it holds experiences of, an [`EpisodeTrack`]:
//! the tool's and the object's position before the first step and after every step, and how
//! the episode ended. That is all the reward (Eq. 7) and the episode end need apart from the
//! target, so an experience e_t of horizon h can be rewarded again for any target g:
//!
//! ```text
//! for i in t .. t + h:
//!     end_i = relabelled_end(recorded end of step i, object_{i+1}, g)   failures stay failures
//!     r_i   = reward(tool_i, object_i, g  →  tool_{i+1}, object_{i+1}, g, end_i)
//!     stop after the first i with an end (the episode would have ended there)
//! R = Σ γ^(i−t) r_i (summed in f32 from i = t, as `n_step_returns` does)
//! ```
//!
//! With the experience's own target this gives back its stored reward, terminal flag and
//! horizon bit for bit (tested), so the relabelled value is the one the simulator would have
//! given had the target been g.

use glam::Vec2;
use rand::{Rng, RngExt};

use crate::dqn::config::HerStrategy;
use crate::sim::reward::{self, Outcome, RewardPoints, RewardWeights, on_surface};
use crate::sim::{EnvConfig, Geometry};

/// What relabelling needs of one episode: positions at every step and how it ended.
#[derive(Clone, Debug, PartialEq)]
pub struct EpisodeTrack {
    /// Tool centre before the first step (index 0) and after each step j (index j): T + 1
    /// positions for an episode of T steps.
    pub tool: Vec<Vec2>,
    /// Object centre, indexed like `tool`.
    pub object: Vec<Vec2>,
    /// How the episode ended (at step T).
    pub outcome: Outcome,
}

impl EpisodeTrack {
    /// An empty track (positions are pushed as the episode goes on).
    pub fn new() -> Self {
        EpisodeTrack {
            tool: Vec::new(),
            object: Vec::new(),
            outcome: Outcome::Timeout,
        }
    }

    /// Steps T of the episode.
    pub fn steps(&self) -> usize {
        self.tool.len().saturating_sub(1)
    }

    /// Clears the track for the next episode.
    pub fn clear(&mut self) {
        self.tool.clear();
        self.object.clear();
    }

    /// Appends the positions of a state.
    pub fn push(&mut self, tool: Vec2, object: Vec2) {
        self.tool.push(tool);
        self.object.push(object);
    }

    /// The recorded end of step `i` (0-based: the step from index i to i + 1).
    fn recorded_end(&self, i: usize) -> Option<Outcome> {
        (i + 1 == self.steps()).then_some(self.outcome)
    }
}

impl Default for EpisodeTrack {
    fn default() -> Self {
        Self::new()
    }
}

/// The simulator's settings a relabel needs.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RelabelRule {
    /// `ε_suc`, cm.
    pub eps_suc: f32,
    /// `d_a`, cm.
    pub d_a: f32,
    /// α1, α2, α3.
    pub weights: RewardWeights,
    /// γ of the n-step sum.
    pub gamma: f32,
    /// `learning.timeout_bootstrap`: a timeout is not terminal.
    pub timeout_bootstrap: bool,
    /// The work surface (no target off it).
    pub geometry: Geometry,
}

impl RelabelRule {
    /// From the simulator's config, γ and the timeout option.
    pub fn new(env: &EnvConfig, gamma: f32, timeout_bootstrap: bool) -> Self {
        RelabelRule {
            eps_suc: env.eps_suc,
            d_a: env.d_a,
            weights: env.weights,
            gamma,
            timeout_bootstrap,
            geometry: env.scenes.geometry,
        }
    }
}

/// An experience's reward, terminal flag and horizon for a new target.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Relabelled {
    /// `Σ_{i<h} γ^i r_{t+i}` for the new target.
    pub reward: f32,
    /// No bootstrap: the return ended in an episode end (a timeout only without
    /// `timeout_bootstrap`).
    pub terminal: bool,
    /// Steps summed: the stored horizon, or fewer when the new target is reached earlier.
    pub horizon: u8,
    /// How the return ended under the new target, if it did.
    pub outcome: Option<Outcome>,
}

/// Experience `t` (its state is the track's index t) of stored horizon `horizon`, rewarded
/// for `target` (see the module docs).
///
/// # Panics
/// If `t + horizon` is beyond the track.
pub fn relabel(
    track: &EpisodeTrack,
    t: usize,
    horizon: usize,
    target: Vec2,
    rule: &RelabelRule,
) -> Relabelled {
    assert!(
        horizon >= 1 && t + horizon <= track.steps(),
        "step {t}+{horizon}"
    );
    let points = |j: usize| RewardPoints {
        tool: track.tool[j],
        object: track.object[j],
        target,
    };
    let (mut sum, mut discount) = (0.0f32, 1.0f32);
    for i in t..t + horizon {
        let end = reward::relabelled_end(
            track.recorded_end(i),
            track.object[i + 1],
            target,
            rule.eps_suc,
        );
        let r = reward::reward(points(i), points(i + 1), end, rule.d_a, rule.weights);
        sum += discount * r.total;
        discount *= rule.gamma;
        if let Some(o) = end {
            let terminal = !(o == Outcome::Timeout && rule.timeout_bootstrap);
            return Relabelled {
                reward: sum,
                terminal,
                horizon: (i + 1 - t) as u8,
                outcome: Some(o),
            };
        }
    }
    Relabelled {
        reward: sum,
        terminal: false,
        horizon: horizon as u8,
        outcome: None,
    }
}

/// The track indices whose object position may become experience `t`'s new target under
/// `strategy` (see [`HerStrategy`]), in increasing order, written to `out`.
pub fn future_candidates(
    track: &EpisodeTrack,
    t: usize,
    strategy: HerStrategy,
    rule: &RelabelRule,
    out: &mut Vec<usize>,
) {
    out.clear();
    let here = track.object[t];
    out.extend((t + 1..=track.steps()).filter(|&j| {
        let g = track.object[j];
        on_surface(g, rule.geometry.surface)
            && match strategy {
                HerStrategy::Future => true,
                HerStrategy::FutureMoved => !reward::reached(here, g, rule.eps_suc),
            }
    }));
}

/// Draws experience `t`'s new target: a uniform index among [`future_candidates`] (one draw
/// from `rng`, only when there is a candidate), and the object's position there. `None` when
/// there is no candidate.
pub fn draw_target<R: Rng + ?Sized>(
    track: &EpisodeTrack,
    t: usize,
    strategy: HerStrategy,
    rule: &RelabelRule,
    scratch: &mut Vec<usize>,
    rng: &mut R,
) -> Option<Vec2> {
    future_candidates(track, t, strategy, rule, scratch);
    if scratch.is_empty() {
        return None;
    }
    let j = scratch[rng.random_range(0..scratch.len())];
    Some(track.object[j])
}

/// How the TD targets of sampled minibatches were made, for the measurement of how much
/// success signal relabelling adds (counted since the trainer was created or restored; not
/// part of the training state).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct TargetStats {
    /// Experiences sampled into minibatches.
    pub sampled: u64,
    /// Of them, targets holding a success's terminal reward (relabelled ones included); an
    /// unrelabelled experience counts when it is terminal and its episode succeeded.
    pub successes: u64,
    /// Sampled experiences that were relabelled.
    pub relabelled: u64,
    /// Relabelled ones that are successes under their new target.
    pub relabelled_successes: u64,
    /// Relabelled successes whose x_t already had the object within `ε_suc` of the new
    /// target (no push was needed: the object only had to stay there for one step).
    pub relabelled_trivial: u64,
}
