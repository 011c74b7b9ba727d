//! Pure-exploration episodes on a scene distribution, counted by outcome (issue 43).
//!
//! Before any learning, how often does exploration alone reach the target? That decides
//! whether the replay buffer will ever hold a success to learn from. [`explore`] plays
//! `episodes` episodes with P_exploit = 0: every action comes from the exploration sampler
//! (uniform or informed, Sec. IV-C), under the task's episode limit, and counts how they end.
//!
//! Episode i (0-based) plays the scene of seed [`seeds::train_scene_seed`]`(seed, i + 1)` from
//! the chosen distribution (so with the training distribution it is the scene a training run
//! of seed `seed` plays in episode i + 1), and draws its actions from its own stream
//! ([`seeds::episode_stream`] of [`Stream::ExploreMeasure`]). Episodes are independent, so they
//! run in parallel and the counts do not depend on the number of threads.

use rand_pcg::Pcg64;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::dqn::sampler::ExplorationSampler;
use crate::eval::{Summary, pool};
use crate::sim::generate::{Distribution, GenConfig, GenError, try_scene};
use crate::sim::{Env, EnvConfig, Outcome};
use crate::task::seeds::{self, Stream};

/// How the episodes of [`explore`] ended.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct ExploreOutcomes {
    /// Episodes played.
    pub episodes: u32,
    /// Ended in success.
    pub successes: u32,
    /// Ended with an obstacle moved.
    pub collisions: u32,
    /// Ended with the tool off the table.
    pub tool_out_of_bounds: u32,
    /// Ended with the object off the table.
    pub object_out_of_bounds: u32,
    /// Ran out of steps.
    pub timeouts: u32,
    /// Actions in all episodes.
    pub actions: u64,
    /// Actions in the successful episodes.
    pub success_actions: u64,
}

impl ExploreOutcomes {
    /// These episodes as an evaluation [`Summary`] with `obstacles` obstacles: the same counts,
    /// the success rate and its Wilson interval computed from them as [`pool`] computes every
    /// pooled figure, and the mean actions of the successes (no returns: 0).
    pub fn summary(&self, obstacles: usize) -> Summary {
        let raw = Summary {
            obstacles,
            scenes: self.episodes as usize,
            successes: self.successes as usize,
            mean_steps_success: (self.successes > 0)
                .then(|| self.success_actions as f64 / f64::from(self.successes)),
            collisions: self.collisions as usize,
            tool_out_of_bounds: self.tool_out_of_bounds as usize,
            object_out_of_bounds: self.object_out_of_bounds as usize,
            timeouts: self.timeouts as usize,
            ..Summary::default()
        };
        pool([&raw])
    }

    fn add(&mut self, outcome: Outcome, steps: u32) {
        self.episodes += 1;
        self.actions += u64::from(steps);
        match outcome {
            Outcome::Success => {
                self.successes += 1;
                self.success_actions += u64::from(steps);
            }
            Outcome::Collision => self.collisions += 1,
            Outcome::ToolOutOfBounds => self.tool_out_of_bounds += 1,
            Outcome::ObjectOutOfBounds => self.object_out_of_bounds += 1,
            Outcome::Timeout => self.timeouts += 1,
        }
    }
}

/// One pure-exploration episode in `scene` from `env`'s config: its outcome and length.
fn episode(
    env: &mut Env,
    scene: &crate::sim::Scene,
    sampler: &ExplorationSampler,
    rng: &mut Pcg64,
) -> Result<(Outcome, u32), crate::sim::SceneError> {
    env.reset_to(scene)?;
    loop {
        let action = sampler.sample(env.state(), rng);
        if let Some(outcome) = env.step(action).outcome {
            return Ok((outcome, env.steps()));
        }
    }
}

/// Why [`explore`] could not run.
#[derive(Debug, thiserror::Error)]
pub enum ExploreError {
    /// The generator admits no scene.
    #[error(transparent)]
    Gen(#[from] GenError),
    /// A generated scene failed validation (a generator bug).
    #[error("scene: {0}")]
    Scene(#[from] crate::sim::SceneError),
}

/// Plays `episodes` pure-exploration episodes with `sampler` on scenes of `distribution` with
/// `obstacles` obstacles (generator `gen`), under `env_cfg` (episode limit, step, rewards), and
/// counts their outcomes (see the module docs for the seeds).
pub fn explore(
    distribution: Distribution,
    obstacles: usize,
    gen_cfg: &GenConfig,
    env_cfg: &EnvConfig,
    sampler: &ExplorationSampler,
    episodes: u32,
    seed: u64,
) -> Result<ExploreOutcomes, ExploreError> {
    let ends: Vec<Result<(Outcome, u32), ExploreError>> = (0..episodes)
        .into_par_iter()
        .map_init(
            || Env::new(env_cfg.clone()),
            |env, i| {
                let k = u64::from(i) + 1;
                let scene = try_scene(
                    distribution,
                    seeds::train_scene_seed(seed, k),
                    obstacles,
                    gen_cfg,
                )?;
                let mut rng = seeds::episode_stream(seed, Stream::ExploreMeasure, k);
                Ok(episode(env, &scene, sampler, &mut rng)?)
            },
        )
        .collect();
    let mut counts = ExploreOutcomes::default();
    for end in ends {
        let (outcome, steps) = end?;
        counts.add(outcome, steps);
    }
    Ok(counts)
}
