//! The DAgger run's config: every field documented, defaults the recipe `train` measured.

use crate::sim::generate::Distribution;
use crate::task::{ConfigError, ConfigFile, TaskConfig, check, finite_in};
use serde::{Deserialize, Serialize};

/// The imitation loss on the network's outputs.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ImitationLoss {
    /// Softmax cross-entropy on the outputs as logits ([`cross_entropy_loss`](super::loss::cross_entropy_loss)): plain behaviour
    /// cloning.
    #[default]
    CrossEntropy,
    /// DQfD's large-margin loss alone ([`margin_loss`](crate::dqn::loss::margin_loss), weight 1, margin `margin`): zero once
    /// the expert's output leads every other by the margin.
    Margin,
}

/// A DAgger run. Defaults: the recipe measured in docs/experiments/dagger.md (1,000 demonstrations, 4,000
/// behaviour-cloning steps, then iterations of 150 rollouts labelled at every second state and
/// 1,500 steps), with Table I's task, batch size 32 and learning rate 3·10⁻⁴.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ImitateConfig {
    /// Run seed: scenes, initial weights and minibatches derive from it.
    pub seed: u64,
    /// Training scenes the planner demonstrates before the first iteration (0: none; then the
    /// first minibatches wait for the first rollouts' labels), by the training rule but for
    /// the last [`ImitateConfig::demo_test_scenes`].
    pub demo_scenes: u32,
    /// The share of the demonstration scenes drawn by the test rule (default 0): the last
    /// `round(demo_test_share · demo_scenes)` of them place their obstacles at random, as the
    /// evaluation sets do (with `task`'s training obstacle count, 2, and the same training
    /// scene seeds, which no evaluation set uses); the others follow the paper's training rule
    /// (an obstacle directly between object and target). Random placement puts an obstacle
    /// just ahead of the tool's start more often, where the shipped models collide early
    /// (docs/paper.md, "Test-rule demonstrations"). Ours, beyond the paper;
    /// docs/experiments/dagger.md says what it did. Configs written before the option lack the
    /// key and used the training rule only.
    pub demo_test_share: f32,
    /// Behaviour-cloning steps on the demonstrations before the first rollouts.
    pub initial_steps: u32,
    /// DAgger iterations.
    pub iterations: u32,
    /// Episodes the current network plays per iteration.
    pub rollouts: u32,
    /// The distribution of the rollout scenes: `test` (the default), obstacles placed at random
    /// as the evaluation sets place them (with `task`'s training obstacle count, 2, and the
    /// same training scene seeds, which no evaluation set uses), or `train`, the paper's
    /// training rule (an obstacle directly between object and target). Demonstrations follow
    /// the training rule, but for `demo_test_share`. Measured against same-seed controls
    /// (docs/experiments/dagger.md), `test` did better on both validation sets and on test at every checkpoint,
    /// from a trained model and from scratch (seed 7: 72.0 % against
    /// 59.0 % on test after 6 iterations). Configs written before the option lack the key;
    /// the committed ones say `train`, which they used.
    pub rollout_scenes: Distribution,
    /// Label every `label_every`-th state of a rollout (steps 0, k, 2k, …), one plan each.
    pub label_every: u32,
    /// Stop asking the planner in a rollout after the first asked state it cannot solve (the
    /// episode still plays to its end). Later states are almost never solvable again (the
    /// object is stuck, or an obstacle is about to be hit), and an unsolvable state costs the
    /// whole `planner_budget`, so this makes labelling several times cheaper.
    pub stop_at_unsolvable: bool,
    /// Label each rollout state with *every* first action of a shortest plan, not only the
    /// planner's own first action ([`crate::plan::shortest_first_actions`]: up to 4 more plans
    /// per label), and learn with the set-valued cross-entropy ([`set_cross_entropy_loss`](super::loss::set_cross_entropy_loss)).
    /// On the agent's own states about two in three decisions are such ties (docs/experiments/dagger.md), and the
    /// single label calls the other shortest actions wrong. Demonstration states keep their
    /// one label. Needs `loss = "cross_entropy"`. Off by default: in the one run measured
    /// (`experiments/imitate/from-soup-seed-15-ties/`) it did worse than single labels.
    pub label_ties: bool,
    /// Weight of the fatal-action term ([`fatal_action_loss`](super::loss::fatal_action_loss)), added to the cross-entropy:
    /// `−fatal_weight · log(1 − p(fatal))` on every data state where some action would end
    /// the episode in failure at once (a collision, the tool or the object out of bounds; with
    /// `fatal_lookahead`, also a dead end). The cross-entropy treats every non-label action
    /// alike. Measured once (docs/experiments/dagger.md), it did not help: such states are rare, and the agent's
    /// failures are mostly decided before the last step. 0 (the default) leaves it out, and
    /// the run is then the same bit for bit as without the option. Needs
    /// `loss = "cross_entropy"`.
    pub fatal_weight: f32,
    /// Count as fatal, on the rollout states, also the actions after which the planner cannot
    /// solve (the dead ends of [`crate::plan::first_action_lengths`], re-planning from each
    /// successor as `label_ties` does: up to 4 more plans per label, and a successor not solved
    /// within [`crate::plan::successor_budget`] counts as a dead end). Demonstration states
    /// keep the immediate ones. Needs `fatal_weight > 0`.
    pub fatal_lookahead: bool,
    /// Mirror each minibatch state left-right with probability ½ (one bit of the minibatch
    /// stream per state): the state is rendered mirrored ([`SimState::mirrored`](crate::sim::SimState::mirrored)) and its
    /// label, right-action mask and fatal mask are mapped by [`crate::sim::Action::mirrored`].
    /// Every rule of the task is symmetric under the mirror, so this is the data set of the
    /// mirrored scenes for free (up to the robot arm's off-centre base, drawn where it is).
    /// Ours, beyond the paper; Results says what it did. Off by default, and the run is then
    /// the same bit for bit as without the option; configs written before it lack the key.
    pub mirror_augment: bool,
    /// Minibatch steps after each iteration's rollouts.
    pub steps_per_iteration: u32,
    /// Add the labels to the data set (DAgger). `false` is the step-matched control: the same
    /// rollouts are played and labelled (so their statistics are still measured), but the
    /// network keeps training on the demonstrations alone.
    pub aggregate: bool,
    /// Minibatch size.
    pub batch_size: u32,
    /// Adam's learning rate (β and ε as in Table I's optimiser: 0.9, 0.999, 1e-8).
    pub learning_rate: f32,
    /// The imitation loss.
    pub loss: ImitationLoss,
    /// Margin of [`ImitationLoss::Margin`] (DQfD: 0.8).
    pub margin: f32,
    /// Planner node expansions per labelled state and per demonstration.
    pub planner_budget: u32,
    /// The planner's clearance margin `m`, cm ([`crate::plan::PlanConfig::clearance`]; default
    /// 0: off). With `m > 0` the expert prefers, among plans of about the same length, those
    /// that keep the tool and the object `m` away from the obstacles, so its labels leave room
    /// for the network's errors of perception. Ours, beyond the paper; Results says what it did.
    pub planner_clearance: f32,
    /// `k_clear`, the planner's extra step cost per cm inside the margin (default 1).
    pub planner_clearance_penalty: f32,
    /// The task: episode limit, step length, reward weights (unused here), camera.
    pub task: TaskConfig,
}

impl Default for ImitateConfig {
    fn default() -> Self {
        ImitateConfig {
            seed: 7,
            demo_scenes: 1000,
            demo_test_share: 0.0,
            initial_steps: 4000,
            iterations: 4,
            rollouts: 150,
            rollout_scenes: Distribution::Test,
            label_every: 2,
            stop_at_unsolvable: true,
            label_ties: false,
            fatal_weight: 0.0,
            fatal_lookahead: false,
            mirror_augment: false,
            steps_per_iteration: 1500,
            aggregate: true,
            batch_size: 32,
            learning_rate: 3e-4,
            loss: ImitationLoss::CrossEntropy,
            margin: 0.8,
            planner_budget: 3000,
            planner_clearance: 0.0,
            planner_clearance_penalty: 1.0,
            task: TaskConfig::default(),
        }
    }
}

impl ImitateConfig {
    /// How many demonstration scenes follow the test rule: `round(demo_test_share ·
    /// demo_scenes)`, the last ones.
    pub fn demo_test_scenes(&self) -> u32 {
        (f64::from(self.demo_test_share) * f64::from(self.demo_scenes)).round() as u32
    }

    /// The rule of demonstration scene `k` (1-based): the test rule for the last
    /// [`Self::demo_test_scenes`] scenes, the training rule for the others.
    pub(super) fn demo_rule(&self, k: u64) -> Distribution {
        if k + u64::from(self.demo_test_scenes()) > u64::from(self.demo_scenes) {
            Distribution::Test
        } else {
            Distribution::Train
        }
    }
}

impl ConfigFile for ImitateConfig {
    fn validate(&self) -> Result<(), ConfigError> {
        self.validate_data()?;
        self.validate_learning()?;
        self.validate_planner()?;
        self.validate_task()?;
        self.validate_combinations()
    }
}

impl ImitateConfig {
    /// The data set and the rollouts: scene counts, the labelling stride.
    fn validate_data(&self) -> Result<(), ConfigError> {
        let limit = 1_000_000;
        check(
            "demo_scenes",
            self.demo_scenes,
            self.demo_scenes <= limit,
            "in 0..=1000000",
        )?;
        check(
            "demo_test_share",
            self.demo_test_share,
            (0.0..=1.0).contains(&self.demo_test_share),
            "in 0..=1",
        )?;
        check(
            "iterations",
            self.iterations,
            self.iterations <= 1000,
            "in 0..=1000",
        )?;
        check(
            "rollouts",
            self.rollouts,
            self.rollouts <= limit,
            "in 0..=1000000",
        )?;
        check(
            "label_every",
            self.label_every,
            (1..=1000).contains(&self.label_every),
            "in 1..=1000",
        )?;
        Ok(())
    }

    /// The minibatch steps: batch size, learning rate, the losses' weights.
    fn validate_learning(&self) -> Result<(), ConfigError> {
        check(
            "batch_size",
            self.batch_size,
            (1..=4096).contains(&self.batch_size),
            "in 1..=4096",
        )?;
        check(
            "learning_rate",
            self.learning_rate,
            finite_in(self.learning_rate, 0.0, 1.0),
            "in (0, 1]",
        )?;
        check(
            "margin",
            self.margin,
            self.margin.is_finite() && self.margin >= 0.0,
            "finite and >= 0",
        )?;
        check(
            "fatal_weight",
            self.fatal_weight,
            (0.0..=100.0).contains(&self.fatal_weight),
            "in 0..=100",
        )?;
        Ok(())
    }

    /// The expert: its budget and clearance margin.
    fn validate_planner(&self) -> Result<(), ConfigError> {
        check(
            "planner_budget",
            self.planner_budget,
            (1..=10_000_000).contains(&self.planner_budget),
            "in 1..=10000000",
        )?;
        check(
            "planner_clearance",
            self.planner_clearance,
            (0.0..=10.0).contains(&self.planner_clearance),
            "in 0..=10 cm",
        )?;
        check(
            "planner_clearance_penalty",
            self.planner_clearance_penalty,
            (0.0..=100.0).contains(&self.planner_clearance_penalty),
            "in 0..=100",
        )?;
        Ok(())
    }

    /// The task: episode limit and action length.
    fn validate_task(&self) -> Result<(), ConfigError> {
        check(
            "task.max_steps",
            self.task.max_steps,
            (1..=100_000).contains(&self.task.max_steps),
            "in 1..=100000",
        )?;
        check(
            "task.step_cm",
            self.task.step_cm,
            finite_in(self.task.step_cm, 0.0, 10.0),
            "in (0, 10] cm",
        )?;
        Ok(())
    }

    /// Settings that only make sense together.
    fn validate_combinations(&self) -> Result<(), ConfigError> {
        if self.label_ties && self.loss != ImitationLoss::CrossEntropy {
            return Err(ConfigError::OutOfRange {
                field: "label_ties",
                value: "true".into(),
                allowed: "false unless loss = \"cross_entropy\" (label sets need the set-valued cross-entropy)",
            });
        }
        if self.fatal_weight > 0.0 && self.loss != ImitationLoss::CrossEntropy {
            return Err(ConfigError::OutOfRange {
                field: "fatal_weight",
                value: self.fatal_weight.to_string(),
                allowed: "0 unless loss = \"cross_entropy\" (the term is on softmax probabilities)",
            });
        }
        if self.fatal_lookahead && self.fatal_weight == 0.0 {
            return Err(ConfigError::OutOfRange {
                field: "fatal_lookahead",
                value: "true".into(),
                allowed: "false unless fatal_weight > 0 (the dead ends feed the fatal-action term)",
            });
        }
        if self.demo_scenes == 0 && self.initial_steps > 0 {
            return Err(ConfigError::OutOfRange {
                field: "initial_steps",
                value: self.initial_steps.to_string(),
                allowed: "0 when demo_scenes = 0 (there is nothing to learn from yet)",
            });
        }
        Ok(())
    }
}
