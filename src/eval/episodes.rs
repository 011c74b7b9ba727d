//! Running the greedy policy on fixed scene sets and summarising the outcomes (paper Sec. V-E).

use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::nn::Arch;
use crate::pixels::CameraView;
pub use crate::sim::generate::Distribution;
use crate::sim::generate::{GenConfig, try_scene};
use crate::sim::{Env, EnvConfig, Outcome, Scene};
use crate::task::seeds::eval_scene_seed;

use super::EvalError;
use super::policy::GreedyPolicy;
use super::stats::{Interval, Z95, wilson};

/// The seed of the evaluation set of eval seed `seed` with `obstacles` obstacles: each
/// obstacle count's set has scenes (and ε-greedy streams) of its own.
pub fn set_seed(seed: u64, obstacles: usize) -> u64 {
    seed ^ (obstacles as u64) << 56
}

/// The `n` evaluation scenes of eval seed `seed` with `obstacles` obstacles. Scene `i` comes
/// from [`eval_scene_seed`]`(`[`set_seed`]`(seed, obstacles), i)`, disjoint from every
/// training scene seed.
pub fn eval_scenes(
    seed: u64,
    n: usize,
    obstacles: usize,
    distribution: Distribution,
    scene_gen: &GenConfig,
) -> Vec<Scene> {
    (0..n as u64)
        .map(|i| {
            let s = eval_scene_seed(set_seed(seed, obstacles), i);
            try_scene(distribution, s, obstacles, scene_gen).unwrap_or_else(|e| panic!("{e}"))
        })
        .collect()
}

/// The episode `demo` draws, as (set, episode index, why), from the records of sets ordered
/// by obstacle count: the first success of the set with the most obstacles that has one;
/// without any success, the first episode of the first set.
pub fn demo_episode(sets: &[&[EpisodeRecord]]) -> (usize, usize, &'static str) {
    for (set, records) in sets.iter().enumerate().rev() {
        if let Some(i) = records.iter().position(|r| r.outcome == Outcome::Success) {
            return (set, i, "the first success with the most obstacles");
        }
    }
    (0, 0, "no episode succeeded; the first scene")
}

/// One evaluation episode.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct EpisodeRecord {
    /// Index of the scene in its set.
    pub scene: usize,
    /// Obstacles in the scene.
    pub obstacles: usize,
    /// How it ended.
    pub outcome: Outcome,
    /// Actions taken.
    pub steps: u32,
    /// Undiscounted return.
    pub episode_return: f32,
    /// The actions, 1-based as in the paper (only when asked for).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub actions: Option<Vec<u8>>,
}

/// Runs `policy` in `env` from `scene`, the `index`th of its set, until the episode ends
/// (greedily, or ε-greedily from episode `index`'s stream: [`GreedyPolicy::begin_episode`]).
pub fn run_episode(
    policy: &mut GreedyPolicy,
    env: &mut Env,
    scene: &Scene,
    index: usize,
    keep_actions: bool,
) -> Result<EpisodeRecord, EvalError> {
    env.reset_to(scene).map_err(EvalError::Scene)?;
    policy.begin_episode(index as u64);
    let mut actions = keep_actions.then(Vec::new);
    let mut ret = 0.0f32;
    loop {
        let a = policy.act(env.state());
        let step = env.step(a);
        ret += step.reward.total;
        if let Some(list) = actions.as_mut() {
            list.push(a.index() as u8 + 1);
        }
        if let Some(outcome) = step.outcome {
            return Ok(EpisodeRecord {
                scene: index,
                obstacles: scene.obstacles.len(),
                outcome,
                steps: env.steps(),
                episode_return: ret,
                actions,
            });
        }
    }
}

/// Evaluates the greedy policy of `params` on every scene, in parallel over scenes on the
/// current rayon pool. Each episode is a pure function of its scene and the parameters, so the
/// records (in scene order) are the same whatever the number of threads.
pub fn evaluate(
    arch: &Arch,
    params: &[f32],
    view: CameraView,
    env_cfg: &EnvConfig,
    scenes: &[Scene],
    keep_actions: bool,
) -> Result<Vec<EpisodeRecord>, EvalError> {
    evaluate_ensemble(arch, &[params], view, env_cfg, scenes, keep_actions)
}

/// Like [`evaluate`], for the ensemble of the networks `members` (each flat, `arch`'s layout;
/// see [`GreedyPolicy::ensemble`]). One member is [`evaluate`].
pub fn evaluate_ensemble(
    arch: &Arch,
    members: &[&[f32]],
    view: CameraView,
    env_cfg: &EnvConfig,
    scenes: &[Scene],
    keep_actions: bool,
) -> Result<Vec<EpisodeRecord>, EvalError> {
    let policy = || {
        let members = members.iter().map(|p| p.to_vec()).collect();
        GreedyPolicy::ensemble(arch, members, view, &env_cfg.scenes.geometry)
    };
    evaluate_policy(policy, env_cfg, scenes, keep_actions)
}

/// Like [`evaluate`], for the policies `policy` makes (one per worker; each call must make
/// the same policy, e.g. [`GreedyPolicy::mirrored`] ones).
pub fn evaluate_policy(
    policy: impl Fn() -> Result<GreedyPolicy, EvalError> + Sync,
    env_cfg: &EnvConfig,
    scenes: &[Scene],
    keep_actions: bool,
) -> Result<Vec<EpisodeRecord>, EvalError> {
    // Fail early (and once) on a bad architecture rather than in every worker.
    policy()?;
    scenes
        .par_iter()
        .enumerate()
        .map_init(
            || (policy().expect("checked above"), Env::new(env_cfg.clone())),
            |(policy, env), (i, scene)| run_episode(policy, env, scene, i, keep_actions),
        )
        .collect()
}

/// Success rate, its 95 % Wilson interval, mean actions of successes and failure counts.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Summary {
    pub obstacles: usize,
    pub scenes: usize,
    pub successes: usize,
    pub success_rate: f64,
    pub wilson_low: f64,
    pub wilson_high: f64,
    /// Mean actions of the successful episodes (`None` if there were none).
    pub mean_steps_success: Option<f64>,
    pub collisions: usize,
    pub tool_out_of_bounds: usize,
    pub object_out_of_bounds: usize,
    pub timeouts: usize,
    pub mean_return: f64,
}

/// Summarises `records` (all with the same obstacle count `obstacles`).
pub fn summarize(obstacles: usize, records: &[EpisodeRecord]) -> Summary {
    let n = records.len();
    let count = |o: Outcome| records.iter().filter(|r| r.outcome == o).count();
    let successes = count(Outcome::Success);
    let (success_rate, interval) = rate_and_interval(successes, n);
    let success_steps: Vec<f64> = records
        .iter()
        .filter(|r| r.outcome == Outcome::Success)
        .map(|r| f64::from(r.steps))
        .collect();
    let mean = |v: &[f64]| (!v.is_empty()).then(|| v.iter().sum::<f64>() / v.len() as f64);
    let returns: Vec<f64> = records
        .iter()
        .map(|r| f64::from(r.episode_return))
        .collect();
    Summary {
        obstacles,
        scenes: n,
        successes,
        success_rate,
        wilson_low: interval.low,
        wilson_high: interval.high,
        mean_steps_success: mean(&success_steps),
        collisions: count(Outcome::Collision),
        tool_out_of_bounds: count(Outcome::ToolOutOfBounds),
        object_out_of_bounds: count(Outcome::ObjectOutOfBounds),
        timeouts: count(Outcome::Timeout),
        mean_return: mean(&returns).unwrap_or(0.0),
    }
}

/// The success rate of `successes` out of `n` (0 for `n = 0`) and its 95 % Wilson interval.
fn rate_and_interval(successes: usize, n: usize) -> (f64, Interval) {
    let rate = if n == 0 {
        0.0
    } else {
        successes as f64 / n as f64
    };
    (rate, wilson(successes as u64, n as u64, Z95))
}

/// How a [`Summary`]'s figures disagree with each other (a file edited by hand, or not
/// written by `eval`).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SummaryMismatch {
    /// Successes and the four failures do not add up to the scenes.
    #[error("successes and failures add up to {outcomes}, not to its {scenes} scenes")]
    Outcomes { outcomes: usize, scenes: usize },
    /// The rate or its interval is not that of the counts.
    #[error(
        "success_rate {rate} and interval [{low}, {high}] are not those of {successes} of {scenes}"
    )]
    Rate {
        rate: f64,
        low: f64,
        high: f64,
        successes: usize,
        scenes: usize,
    },
    /// A mean action count without successes, or successes without one.
    #[error("mean_steps_success is {mean:?} with {successes} successes")]
    MeanActions { mean: Option<f64>, successes: usize },
}

impl Summary {
    /// Whether the summary's figures agree with each other, as every [`summarize`] does:
    /// successes and the four failures add up to `scenes`, the rate and its Wilson interval
    /// are those of the counts (to 1e-9), and there is a mean action count exactly when there
    /// are successes. `Err` is the first disagreement.
    pub fn check(&self) -> Result<(), SummaryMismatch> {
        let outcomes = self.successes
            + self.collisions
            + self.tool_out_of_bounds
            + self.object_out_of_bounds
            + self.timeouts;
        if outcomes != self.scenes {
            return Err(SummaryMismatch::Outcomes {
                outcomes,
                scenes: self.scenes,
            });
        }
        let (rate, interval) = rate_and_interval(self.successes, self.scenes);
        let near = |a: f64, b: f64| (a - b).abs() <= 1e-9;
        if !near(self.success_rate, rate)
            || !near(self.wilson_low, interval.low)
            || !near(self.wilson_high, interval.high)
        {
            return Err(SummaryMismatch::Rate {
                rate: self.success_rate,
                low: self.wilson_low,
                high: self.wilson_high,
                successes: self.successes,
                scenes: self.scenes,
            });
        }
        if self.mean_steps_success.is_some() != (self.successes > 0) {
            return Err(SummaryMismatch::MeanActions {
                mean: self.mean_steps_success,
                successes: self.successes,
            });
        }
        Ok(())
    }
}

/// The summary of the union of the scene sets summarised by `parts` (all with one obstacle
/// count, which the result takes from the first part; empty `parts` give an empty summary):
/// the counts added, the rate and its Wilson interval of the sums, and the means weighted by
/// their counts.
///
/// For summaries made by [`summarize`] this is [`summarize`] of the union of their records,
/// exactly but for `mean_return` (a weighted mean of means, equal up to rounding): a set's
/// mean action count times its successes is the whole number of actions it summed.
pub fn pool<'a>(parts: impl IntoIterator<Item = &'a Summary>) -> Summary {
    let mut pooled = Summary::default();
    let (mut actions, mut returns) = (0.0f64, 0.0f64);
    for (i, s) in parts.into_iter().enumerate() {
        if i == 0 {
            pooled.obstacles = s.obstacles;
        }
        pooled.scenes += s.scenes;
        pooled.successes += s.successes;
        pooled.collisions += s.collisions;
        pooled.tool_out_of_bounds += s.tool_out_of_bounds;
        pooled.object_out_of_bounds += s.object_out_of_bounds;
        pooled.timeouts += s.timeouts;
        actions += (s.mean_steps_success.unwrap_or(0.0) * s.successes as f64).round();
        returns += s.mean_return * s.scenes as f64;
    }
    let (n, k) = (pooled.scenes, pooled.successes);
    let (rate, interval) = rate_and_interval(k, n);
    pooled.success_rate = rate;
    pooled.wilson_low = interval.low;
    pooled.wilson_high = interval.high;
    pooled.mean_steps_success = (k > 0).then(|| actions / k as f64);
    pooled.mean_return = if n == 0 { 0.0 } else { returns / n as f64 };
    pooled
}

/// The snake_case name of an outcome, as in the metrics files.
pub fn outcome_name(o: Outcome) -> &'static str {
    match o {
        Outcome::Success => "success",
        Outcome::Collision => "collision",
        Outcome::ToolOutOfBounds => "tool_out_of_bounds",
        Outcome::ObjectOutOfBounds => "object_out_of_bounds",
        Outcome::Timeout => "timeout",
    }
}
