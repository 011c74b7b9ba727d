//! Evaluating policies: the greedy policy of a network, episodes on fixed scene sets, success
//! rates and their confidence intervals (paper Sec. V-E).

pub mod breakdown;
pub mod episodes;
pub mod planner;
pub mod policy;
pub mod robustness;
pub mod sets;
pub mod stats;

pub use breakdown::{Band, band_header, band_label, band_row, breakdown, push_distance};
pub use episodes::{
    Distribution, EpisodeRecord, Summary, SummaryMismatch, demo_episode, eval_scenes, evaluate,
    evaluate_ensemble, evaluate_policy, outcome_name, pool, run_episode, summarize,
};
pub use policy::{GreedyPolicy, RepeatMemory};
pub use sets::{EvalSet, TABLE_HEADER, evaluate_set, summary_cells, table_row, table_row_labelled};
pub use stats::{Interval, Z95, wilson};

/// Why an evaluation could not run.
#[derive(Debug, thiserror::Error)]
pub enum EvalError {
    /// The network does not fit the task (input size, channels, outputs).
    #[error("network: {0}")]
    Arch(String),
    /// A scene was rejected by the simulator.
    #[error("scene: {0}")]
    Scene(crate::sim::SceneError),
    /// The ε of ε-greedy evaluation is outside `[0, 1]`.
    #[error("epsilon is {0}; it must be in [0, 1]")]
    Epsilon(f64),
}
