//! The learning system of the paper's Algorithm 1 (issue 5).
//!
//! The pieces, in the order Algorithm 1 uses them:
//! - [`config`]: [`TrainConfig`], every parameter of a run (defaults: the paper's Table I);
//! - [`seeds`]: one random stream per consumer and the training / evaluation scene seeds;
//! - [`schedule`]: P_exploit (Eq. 8) and the network update rule (Sec. IV-D.2);
//! - [`sampler`]: exploration actions, informed (Sec. IV-C) or uniform;
//! - [`replay`]: the replay buffer of compact states with success-ratio control (Sec. IV-D.1);
//! - [`metrics`]: the per-episode and per-evaluation log rows.
//!
//! One episode k of Algorithm 1 on top of these:
//!
//! ```text
//! p = schedule.p_exploit(k)
//! state = env.reset(train_scene_seed(seed, k))
//! until the episode ends:
//!     a = if exploit_coin.random_bool(p) { argmax Q(render(state)) } else { sampler.sample(&state, explore_rng) }
//!     step = env.step(a);  episode.push(Experience::new(&state, a, r, &next, terminal)?)
//! buffer.store_episode(&episode, geometry, success, &storing_rule, store_rng)?
//! for _ in 0..update_rule.rounds(buffer.len(), buffer.success_ratio(), update_rng) * round_steps:
//!     minibatch = buffer.sample_indices(batch, sample_rng) → re-render → Adam step → soft update
//! ```

/// The [`crate::nn::METHOD_TAG`] of the checkpoints this learner writes (`train --method dqn`).
pub const METHOD: &str = "dqn";

pub mod augment;
pub mod config;
pub mod explore;
pub mod her;
pub mod loss;
pub mod metrics;
pub mod priority;
pub mod probe;
pub mod replay;
pub mod run;
pub mod sampler;
pub mod schedule;
pub use crate::task::seeds;
pub mod step;
pub mod train;

pub use config::{ConfigError, ConfigFile, RL_RECIPE_EPISODES, TrainConfig};
pub use loss::{
    TdLoss, advantage_learning_targets, margin_loss, td_loss, td_loss_weighted, td_targets,
    td_targets_general,
};
pub use replay::{Experience, ReplayBuffer, StoringRule};
pub use sampler::{ExplorationSampler, InformedSampler};
pub use schedule::{ExploitSchedule, UpdateRegime, UpdateRule};
pub use step::{
    Batch, StepBuffers, StepConfig, StepExtras, StepStats, train_step, train_step_with,
};
pub use train::{TrainError, Trainer};
