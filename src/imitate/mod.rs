//! Ours, beyond the paper: DAgger (Ross, Gordon & Bagnell, AISTATS 2011) with the full-knowledge
//! planner ([`crate::plan`]) as the expert and the paper's Q-network, seeing only pixels, as the
//! learner.
//!
//! Why: measured on the DQN runs (docs/experiments/dagger.md), the network takes the planner's action on
//! about 70 % of the planner's own states and almost all of its other choices there are harmless
//! (the re-planned path is at most 2 actions longer), yet only 42 % of the states it reaches by
//! itself are still solvable. Its errors compound on the states demonstrations never show. DAgger
//! trains on exactly those: the network drives, and the planner says what it would do from every
//! `label_every`-th state the network reaches. The network's outputs stay one value per action
//! and the policy is still their argmax, so `eval`, `demo` and `rollout` take the model as is
//! (the outputs are logits, not returns, when trained with the cross-entropy loss).
//!
//! One run ([`run`]), in the order of Ross et al.'s Algorithm 3.1:
//!
//! ```text
//! D ← the given data set, if any                               (run_from: an earlier run's data.jsonl)
//! D ← D ∪ planner demonstrations on demo_scenes training scenes (every state of every solved plan)
//! π₀ ← initial_steps minibatch steps on D                       (behaviour cloning)
//! for i = 1 … iterations:
//!     play π_{i−1} greedily on `rollouts` new training scenes
//!     at every label_every-th state, plan onwards from a copy of the episode;
//!         if solved, label the state with the plan's first action
//!         (label_ties: with every first action of a shortest plan, re-planning from each
//!          successor, and learn with the set-valued cross-entropy)
//!         (stop_at_unsolvable: ask no more in this episode once a plan fails)
//!         (fatal_weight > 0: also penalise the probability of the actions that would end
//!          the episode in failure at once there; fatal_lookahead: or lead to a state the
//!          planner cannot solve)
//!     D ← D ∪ labels            (aggregate = false: the labels are counted, not added — the
//!                                step-matched control, same steps on the demonstrations only)
//!     π_i ← steps_per_iteration more minibatch steps on D
//! ```
//!
//! Scenes: demonstration `k` (1-based) is training scene [`train_scene_seed`](crate::task::seeds::train_scene_seed)`(seed, k)`; rollout
//! `j` (0-based) of iteration `i` continues the numbering, `demo_scenes + (i−1)·rollouts + j + 1`,
//! so no scene is seen twice (rollout scenes follow `rollout_scenes`: the test sets' random
//! obstacles by default, or the training rule; demonstration scenes follow the training rule,
//! except the last `demo_test_share` of them). Minibatches are drawn uniformly (with
//! replacement) from `D` by the run's `ReplaySample` stream and the initial weights come from
//! its `Init` stream, as in training. Planning and rollouts run in parallel over scenes, each a pure function of its scene
//! and the current weights, and the results are gathered in scene order, so a run is the same bit
//! for bit whatever the number of threads.

/// The [`crate::nn::METHOD_TAG`] of the checkpoints this learner writes (`train --method
/// dagger`, `imitate`).
pub const METHOD: &str = "dagger";

pub mod chain;
mod config;
mod dagger;
mod data;
pub mod loss;
mod run;

use std::path::PathBuf;

use crate::task::ConfigError;

pub use config::*;
pub use dagger::*;
pub use data::*;
pub use run::*;

/// Why a run failed.
#[derive(Debug, thiserror::Error)]
pub enum ImitateError {
    /// The config was rejected.
    #[error(transparent)]
    Config(#[from] ConfigError),
    /// The initial model does not fit the task (input size, outputs).
    #[error("the network does not fit the task: {0}")]
    Arch(String),
    /// A training scene could not be generated.
    #[error("cannot generate training scene {seed}: {reason}")]
    Scene {
        /// The scene seed.
        seed: u64,
        /// Why.
        reason: String,
    },
    /// The run directory or a file in it could not be written.
    #[error("cannot write {path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
    /// The run directory exists and is not empty (a run is never overwritten).
    #[error("run directory {path}: exists and is not empty; choose another --out")]
    RunDir {
        /// The directory.
        path: PathBuf,
    },
    /// A chain's link directory holds a run that is not finished, or not of this link's
    /// config ([`chain::run_chain`] never overwrites one).
    #[error(
        "{path} holds an unfinished run, or another config's; remove it to run the link again (the links before it are kept)"
    )]
    UnfinishedLink {
        /// The link's directory.
        path: PathBuf,
    },
    /// A chain directory holds another chain's `chain.toml`, or other files without one.
    #[error("chain directory {path}: holds something else than this chain; choose another --out")]
    OtherChain {
        /// The directory.
        path: PathBuf,
    },
    /// A model file could not be read or written.
    #[error(transparent)]
    Checkpoint(#[from] crate::nn::CheckpointError),
    /// A given data set does not fit the task ([`check_data_fits`]).
    #[error("the data set does not fit the task: {0}")]
    DataTask(String),
    /// A data-set file ([`load_data`]) could not be read or holds a bad line.
    #[error("data set {path}: {reason}")]
    Data {
        /// The file.
        path: PathBuf,
        /// What is wrong, with the line number where there is one.
        reason: String,
    },
}
