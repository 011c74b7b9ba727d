//! Evaluation sets as the commands name them (seed, scene count, obstacles, distribution,
//! camera, mirroring, ε), the episodes on them, and the one-line table row of a summary
//! that `eval`, `pool`, `demo` and `ablation` print.

use crate::nn::Arch;
use crate::pixels::CameraView;
use crate::sim::{EnvConfig, Scene};

use super::episodes::{
    Distribution, EpisodeRecord, Summary, eval_scenes, evaluate_policy, set_seed,
};
use super::{EvalError, GreedyPolicy};

/// One evaluation set: `scenes` scenes with `obstacles` obstacles from `distribution`, of
/// eval seed `seed` (see [`eval_scenes`]).
pub struct EvalSet {
    pub seed: u64,
    pub scenes: usize,
    pub obstacles: usize,
    pub distribution: Distribution,
    /// The camera the policy sees through (the one it was trained with).
    pub camera: CameraView,
    /// Whether the policy also sees the mirrored image (`eval --mirror`).
    pub mirror: bool,
    /// ε of ε-greedy acting (`eval --epsilon`, ours; 0: the paper's greedy policy). Episode
    /// `i` draws from its own stream of the set's eval seed and obstacle count.
    pub epsilon: f64,
    /// Whether the policy avoids the actions it already took from an image it sees again
    /// (`eval --avoid-repeats`, ours; [`GreedyPolicy::avoiding_repeats`]).
    pub avoid_repeats: bool,
}

impl EvalSet {
    /// The greedy policy of the set: the network `arch` with parameters `members` (one, or an
    /// ensemble's), through the set's camera, mirrored if the set says so. Its episodes
    /// ([`evaluate_set`]) add the set's ε; comparisons with the planner use it as it is.
    pub fn policy(&self, arch: &Arch, members: &[&[f32]]) -> Result<GreedyPolicy, EvalError> {
        let geometry = EnvConfig::default().scenes.geometry;
        let members = members.iter().map(|p| p.to_vec()).collect();
        Ok(
            GreedyPolicy::ensemble(arch, members, self.camera, &geometry)?
                .mirrored(self.mirror)
                .avoiding_repeats(self.avoid_repeats),
        )
    }
}

/// The scenes of `set` and the episodes on them of the network `arch` with parameters
/// `members` (one, or an ensemble's), greedy or with the set's ε, with the default task and
/// the observation camera (in scene order; the actions only if `keep_actions`).
pub fn evaluate_set(
    arch: &Arch,
    members: &[&[f32]],
    set: &EvalSet,
    keep_actions: bool,
) -> Result<(Vec<Scene>, Vec<EpisodeRecord>), EvalError> {
    let env_cfg = EnvConfig::default();
    let scenes = eval_scenes(
        set.seed,
        set.scenes,
        set.obstacles,
        set.distribution,
        &env_cfg.scenes,
    );
    let records = evaluate_policy(
        || {
            set.policy(arch, members)?
                .epsilon_greedy(set.epsilon, set_seed(set.seed, set.obstacles))
        },
        &env_cfg,
        &scenes,
        keep_actions,
    )?;
    Ok((scenes, records))
}

/// Header of the table of [`table_row`]s.
pub const TABLE_HEADER: &str = "obstacles  scenes  success            95% interval      mean actions  collision  tool-out  object-out  timeout";

/// One line of the evaluation table: obstacles, scenes, successes (%), the 95 % Wilson
/// interval (%), mean actions of the successes, and the count of each failure.
pub fn table_row(s: &Summary) -> String {
    table_row_labelled(&s.obstacles.to_string(), s)
}

/// [`table_row`] with `label` in the obstacles column (e.g. `all` for sets pooled over
/// obstacle counts).
pub fn table_row_labelled(label: &str, s: &Summary) -> String {
    format!("{label:>9}  {}", summary_cells(s))
}

/// The cells of a [`table_row`] after its first column (under [`TABLE_HEADER`]'s columns from
/// `scenes` on).
pub fn summary_cells(s: &Summary) -> String {
    format!(
        "{:>6}  {:>4} ({:>5.1} %)  [{:>5.1}, {:>5.1}] %  {:>12}  {:>9}  {:>8}  {:>10}  {:>7}",
        s.scenes,
        s.successes,
        100.0 * s.success_rate,
        100.0 * s.wilson_low,
        100.0 * s.wilson_high,
        s.mean_steps_success
            .map_or("-".into(), |m| format!("{m:.1}")),
        s.collisions,
        s.tool_out_of_bounds,
        s.object_out_of_bounds,
        s.timeouts
    )
}
