//! Ours, beyond the paper: DAgger (Ross, Gordon & Bagnell, AISTATS 2011) with the full-knowledge
//! planner ([`crate::plan`]) as the expert and the paper's Q-network, seeing only pixels, as the
//! learner.
//!
//! Why: measured on the DQN runs (README, issue 7), the network takes the planner's action on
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
//! Scenes: demonstration `k` (1-based) is training scene [`train_scene_seed`]`(seed, k)`; rollout
//! `j` (0-based) of iteration `i` continues the numbering, `demo_scenes + (i−1)·rollouts + j + 1`,
//! so no scene is seen twice (rollout scenes follow `rollout_scenes`: the test sets' random
//! obstacles by default, or the training rule; demonstration scenes follow the training rule,
//! except the last `demo_test_share` of them). Minibatches are drawn uniformly (with
//! replacement) from `D` by the run's `ReplaySample` stream and the initial weights come from
//! its `Init` stream, as in training. Planning and rollouts run in parallel over scenes, each a pure function of its scene
//! and the current weights, and the results are gathered in scene order, so a run is the same bit
//! for bit whatever the number of threads.

pub mod chain;
pub mod loss;

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

use rand::Rng;
use rand_pcg::Pcg64;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::dqn::loss::margin_loss;
use crate::eval::GreedyPolicy;
use crate::eval::planner::ask_along_episode;
use crate::nn::{Adam, AdamConfig, Arch, QNet, argmax};
use crate::plan::{PlanConfig, fatal_actions, plan_from};
use crate::render::{BatchRenderer, Camera};
use crate::sim::generate::{Distribution, try_scene};
use crate::sim::{Env, EnvConfig, Outcome, SimState};
use crate::task::decimal_f64;
use crate::task::seeds::{self, Stream, train_scene_seed};
use crate::task::{ConfigError, ConfigFile, TaskConfig, check, finite_in};
use crate::util::write_atomic;
use loss::{cross_entropy_loss, fatal_action_loss, set_cross_entropy_loss};

/// The imitation loss on the network's outputs.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ImitationLoss {
    /// Softmax cross-entropy on the outputs as logits ([`cross_entropy_loss`]): plain behaviour
    /// cloning.
    #[default]
    CrossEntropy,
    /// DQfD's large-margin loss alone ([`margin_loss`], weight 1, margin `margin`): zero once
    /// the expert's output leads every other by the margin.
    Margin,
}

/// A DAgger run. Defaults: the recipe measured in the README (1,000 demonstrations, 4,000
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
    /// (README item 20). Ours, beyond the paper; Results says what it did. Configs written
    /// before the option lack the key and used the training rule only.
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
    /// (README), `test` did better on both validation sets and on test at every checkpoint,
    /// from a trained model (the seventh round) and from scratch (seed 7: 72.0 % against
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
    /// per label), and learn with the set-valued cross-entropy ([`set_cross_entropy_loss`]).
    /// On the agent's own states about two in three decisions are such ties (README), and the
    /// single label calls the other shortest actions wrong. Demonstration states keep their
    /// one label. Needs `loss = "cross_entropy"`. Off by default: in the one run measured
    /// (README, `experiments/imitate/from-soup-seed-15-ties/`) it did worse than single labels.
    pub label_ties: bool,
    /// Weight of the fatal-action term ([`fatal_action_loss`]), added to the cross-entropy:
    /// `−fatal_weight · log(1 − p(fatal))` on every data state where some action would end
    /// the episode in failure at once (a collision, the tool or the object out of bounds; with
    /// `fatal_lookahead`, also a dead end). The cross-entropy treats every non-label action
    /// alike. Measured once (README), it did not help: such states are rare, and the agent's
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
    /// stream per state): the state is rendered mirrored ([`SimState::mirrored`]) and its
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
    fn demo_rule(&self, k: u64) -> Distribution {
        if k + u64::from(self.demo_test_scenes()) > u64::from(self.demo_scenes) {
            Distribution::Test
        } else {
            Distribution::Train
        }
    }
}

impl ConfigFile for ImitateConfig {
    fn validate(&self) -> Result<(), ConfigError> {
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

/// One labelled state of the data set; one line of a run's [`DATA_FILE`].
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Labelled {
    /// The state (rendered when sampled).
    pub state: SimState,
    /// The planner's action there (0-based).
    pub action: u8,
    /// Bit mask of the actions that count as right there (bit `a` for action `a`): every first
    /// action of a shortest plan with `label_ties`, otherwise `1 << action`.
    pub shortest: u8,
    /// Bit mask of the actions the fatal-action term pushes down there: those that would end
    /// the episode in failure at once ([`fatal_actions`]), and with `fatal_lookahead`, on a
    /// rollout state, its dead ends too ([`crate::eval::planner::Asked::dead_ends`]).
    pub fatal: u8,
    /// `true` for a state the network reached itself (a DAgger label), `false` for a
    /// demonstration state.
    pub on_policy: bool,
}

/// What one iteration's rollouts measured (the network before that iteration's steps, on new
/// training scenes).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct RolloutStats {
    /// Episodes played.
    pub episodes: u32,
    /// Of those, successes.
    pub successes: u32,
    /// States visited (actions taken).
    pub states: u64,
    /// States the planner was asked about (every `label_every`-th, up to the first unsolvable
    /// one with `stop_at_unsolvable`).
    pub asked: u64,
    /// Of those, solved by the planner (each becomes a label).
    pub solvable: u64,
    /// Of the solvable, the network's greedy action was the planner's.
    pub agree: u64,
    /// Of the asked states, the network's greedy action would end the episode in failure at
    /// once ([`fatal_actions`]).
    pub fatal_chosen: u64,
    /// Of the asked states, the network's greedy action was a known dead end
    /// ([`crate::eval::planner::Asked::dead_ends`]: with `fatal_lookahead`, an action the planner cannot
    /// solve after; without, the same as `fatal_chosen`).
    pub dead_end_chosen: u64,
}

impl RolloutStats {
    /// Adds another rollout's counts to these.
    fn add(&mut self, o: &RolloutStats) {
        self.episodes += o.episodes;
        self.successes += o.successes;
        self.states += o.states;
        self.asked += o.asked;
        self.solvable += o.solvable;
        self.agree += o.agree;
        self.fatal_chosen += o.fatal_chosen;
        self.dead_end_chosen += o.dead_end_chosen;
    }
}

/// One line of `iterations.csv`: the state after an iteration (iteration 0: after the
/// demonstrations and the initial steps).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct IterationRow {
    /// 0 for the behaviour-cloning start, then 1, 2, ….
    pub iteration: u32,
    /// Labelled states in the data set.
    pub data: u64,
    /// Of those, states the network reached itself.
    pub on_policy_data: u64,
    /// Of those, states where some action would end the episode in failure at once (where
    /// `fatal_weight` acts).
    pub fatal_data: u64,
    /// The rollouts' episodes.
    pub rollouts: u32,
    /// The rollouts' successes.
    pub rollout_successes: u32,
    /// States asked about in the rollouts.
    pub asked: u64,
    /// Of those, solvable.
    pub solvable: u64,
    /// Of the solvable, where the network agreed with the planner.
    pub agree: u64,
    /// Of the asked states, where the network's action would end the episode in failure at once.
    pub fatal_chosen: u64,
    /// Of the asked states, where the network's action was a known dead end (with
    /// `fatal_lookahead`; otherwise the same as `fatal_chosen`).
    pub dead_end_chosen: u64,
    /// Minibatch steps so far, in all.
    pub steps: u64,
    /// Mean loss over this iteration's steps (NaN without steps).
    pub loss: f64,
    /// Share of this iteration's minibatch states where the greedy action was the label.
    pub batch_accuracy: f64,
    /// Wall seconds since the start of the run.
    pub seconds: f64,
}

/// What [`run`] reports while it works. Called from worker threads too.
#[derive(Clone, Copy, Debug)]
pub enum Event {
    /// A new phase with this many units of work (scenes or steps).
    Phase {
        /// What the phase is.
        name: &'static str,
        /// Its units of work.
        total: u64,
    },
    /// One unit of the current phase done.
    Tick,
}

/// How a run ended.
#[derive(Clone, Debug, PartialEq)]
pub struct Finished {
    /// One row per iteration done (iteration 0 included).
    pub rows: Vec<IterationRow>,
    /// `true` if the stop flag ended it early (the files hold the last finished iteration).
    pub stopped: bool,
}

/// A DAgger learner: the network, its optimiser and the data set.
pub struct Imitation {
    config: ImitateConfig,
    arch: Arch,
    net: QNet,
    adam: Adam,
    sample: Pcg64,
    camera: Camera,
    env_cfg: EnvConfig,
    plan_cfg: PlanConfig,
    renderer: BatchRenderer,
    data: Vec<Labelled>,
    steps: u64,
    /// Minibatch buffers: `[batch, 3, H, W]` images, `[batch, 5]` output gradients.
    obs: Vec<f32>,
    dq: Vec<f32>,
    labels: Vec<usize>,
    masks: Vec<u8>,
    fatal: Vec<u8>,
    expert: Vec<bool>,
}

impl Imitation {
    /// A learner for `config`, starting from `init` (architecture and parameters, e.g. a trained
    /// DQN) or from fresh weights of the default architecture (the run's `Init` stream).
    pub fn new(
        config: ImitateConfig,
        init: Option<(Arch, Vec<f32>)>,
    ) -> Result<Self, ImitateError> {
        config.validate()?;
        let arch_err = |e: String| ImitateError::Arch(e);
        let (arch, net) = match init {
            Some((arch, params)) => {
                let net = QNet::with_params(&arch, params).map_err(|e| arch_err(e.to_string()))?;
                (arch, net)
            }
            None => {
                let arch = Arch::default();
                let init_seed = seeds::stream(config.seed, Stream::Init).next_u64();
                let net = QNet::new(&arch, init_seed).map_err(|e| arch_err(e.to_string()))?;
                (arch, net)
            }
        };
        let [c, h, w] = arch.input;
        if c != 3 || net.num_actions() != crate::sim::NUM_ACTIONS {
            return Err(arch_err(format!(
                "it takes {c} channels and has {} outputs; the task needs 3 and {}",
                net.num_actions(),
                crate::sim::NUM_ACTIONS
            )));
        }
        let env_cfg = config.task.env_config();
        let camera = config.task.camera.camera(&env_cfg.scenes.geometry);
        let renderer = BatchRenderer::new(camera, w, h, 1, rayon::current_num_threads())
            .map_err(|e| arch_err(e.to_string()))?;
        let b = config.batch_size as usize;
        let adam = Adam::new(
            AdamConfig {
                lr: decimal_f64(config.learning_rate),
                ..AdamConfig::default()
            },
            net.params().len(),
        );
        let plan_cfg = PlanConfig {
            budget: config.planner_budget as usize,
            clearance: config.planner_clearance,
            clearance_penalty: config.planner_clearance_penalty,
            env: env_cfg.clone(),
            ..PlanConfig::default()
        };
        Ok(Imitation {
            sample: seeds::stream(config.seed, Stream::ReplaySample),
            obs: vec![0.0; b * c * h * w],
            dq: vec![0.0; b * crate::sim::NUM_ACTIONS],
            labels: Vec::with_capacity(b),
            masks: Vec::with_capacity(b),
            fatal: Vec::with_capacity(b),
            expert: vec![true; b],
            data: Vec::new(),
            steps: 0,
            config,
            arch,
            net,
            adam,
            camera,
            env_cfg,
            plan_cfg,
            renderer,
        })
    }

    /// The network's architecture.
    pub fn arch(&self) -> &Arch {
        &self.arch
    }

    /// The network's parameters.
    pub fn params(&self) -> &[f32] {
        self.net.params()
    }

    /// The data set, in the order it was gathered.
    pub fn data(&self) -> &[Labelled] {
        &self.data
    }

    /// Minibatch steps taken so far.
    pub fn steps(&self) -> u64 {
        self.steps
    }

    /// The scene of scene number `k` (1-based, see the module docs) from `distribution`.
    fn scene(&self, k: u64, distribution: Distribution) -> Result<crate::sim::Scene, ImitateError> {
        let seed = train_scene_seed(self.config.seed, k);
        let scenes = &self.env_cfg.scenes;
        try_scene(distribution, seed, scenes.train_obstacles, scenes).map_err(|e| {
            ImitateError::Scene {
                seed,
                reason: e.to_string(),
            }
        })
    }

    /// Plans the demonstration scenes (in parallel) and adds every state of every solved plan
    /// with its action. Returns how many scenes the planner solved.
    pub fn collect_demonstrations(
        &mut self,
        progress: &(dyn Fn(Event) + Sync),
    ) -> Result<u32, ImitateError> {
        let n = self.config.demo_scenes as u64;
        progress(Event::Phase {
            name: "demonstrations",
            total: n,
        });
        let scenes = (1..=n)
            .map(|k| self.scene(k, self.config.demo_rule(k)))
            .collect::<Result<Vec<_>, _>>()?;
        let plan_cfg = &self.plan_cfg;
        let env_cfg = &self.env_cfg;
        let per_scene: Vec<Option<Vec<Labelled>>> = scenes
            .par_iter()
            .map(|scene| {
                let mut env = Env::new(env_cfg.clone());
                env.reset_to(scene).expect("generated scenes are valid");
                let plan = plan_from(env.clone(), plan_cfg);
                progress(Event::Tick);
                plan.solved.then(|| {
                    plan.actions
                        .iter()
                        .map(|&a| {
                            let l = Labelled {
                                state: env.state().clone(),
                                action: a.index() as u8,
                                shortest: 1 << a.index(),
                                fatal: fatal_actions(&env),
                                on_policy: false,
                            };
                            env.step(a);
                            l
                        })
                        .collect()
                })
            })
            .collect();
        let solved = per_scene.iter().filter(|p| p.is_some()).count() as u32;
        self.data.extend(per_scene.into_iter().flatten().flatten());
        Ok(solved)
    }

    /// Plays the network greedily on rollout scenes `first..first + count` (scene numbers, see
    /// the module docs), in parallel, and labels every `label_every`-th state the planner
    /// solves from. Returns the labels in scene and step order, and what was measured.
    pub fn rollout(
        &self,
        first: u64,
        count: u64,
        stop: &AtomicBool,
        progress: &(dyn Fn(Event) + Sync),
    ) -> Result<(Vec<Labelled>, RolloutStats), ImitateError> {
        progress(Event::Phase {
            name: "rollouts",
            total: count,
        });
        let scenes = (first..first + count)
            .map(|k| self.scene(k, self.config.rollout_scenes))
            .collect::<Result<Vec<_>, _>>()?;
        let (every, stop_at_unsolvable, ties, lookahead) = (
            self.config.label_every,
            self.config.stop_at_unsolvable,
            self.config.label_ties,
            self.config.fatal_lookahead,
        );
        let params = self.net.params();
        let per_scene: Vec<(Vec<Labelled>, RolloutStats)> = scenes
            .par_iter()
            .map_init(
                || {
                    // `new` checked that the architecture fits the task and the camera.
                    let policy = GreedyPolicy::new(&self.arch, params.to_vec(), self.camera)
                        .expect("checked in Imitation::new");
                    (policy, Env::new(self.env_cfg.clone()))
                },
                |(policy, env), scene| {
                    if stop.load(Ordering::Relaxed) {
                        return (Vec::new(), RolloutStats::default());
                    }
                    let episode = ask_along_episode(
                        policy,
                        env,
                        scene,
                        &self.plan_cfg,
                        every,
                        stop_at_unsolvable,
                        ties || lookahead,
                    )
                    .expect("generated scenes are valid");
                    progress(Event::Tick);
                    let solved = || episode.asked.iter().filter_map(|a| Some((a, a.expert?)));
                    // Asked states where the greedy action is in the mask `of` picks.
                    let chose = |of: fn(&crate::eval::planner::Asked) -> u8| {
                        let picked =
                            |a: &&crate::eval::planner::Asked| of(a) >> a.greedy.index() & 1 == 1;
                        episode.asked.iter().filter(picked).count() as u64
                    };
                    let stats = RolloutStats {
                        episodes: 1,
                        successes: u32::from(episode.outcome == Outcome::Success),
                        states: u64::from(episode.steps),
                        asked: episode.asked.len() as u64,
                        solvable: solved().count() as u64,
                        agree: solved().filter(|(a, e)| a.greedy == *e).count() as u64,
                        fatal_chosen: chose(|a| a.fatal),
                        dead_end_chosen: chose(|a| a.dead_ends),
                    };
                    let labels = solved()
                        .map(|(a, expert)| Labelled {
                            state: a.state.clone(),
                            action: expert.index() as u8,
                            shortest: if ties {
                                a.shortest
                            } else {
                                1 << expert.index()
                            },
                            fatal: if lookahead { a.dead_ends } else { a.fatal },
                            on_policy: true,
                        })
                        .collect();
                    (labels, stats)
                },
            )
            .collect();
        let mut total = RolloutStats::default();
        let mut labels = Vec::new();
        for (l, s) in per_scene {
            total.add(&s);
            labels.extend(l);
        }
        Ok((labels, total))
    }

    /// Adds labels to the data set.
    pub fn aggregate(&mut self, labels: Vec<Labelled>) {
        self.data.extend(labels);
    }

    /// Up to `steps` minibatch steps on the data set (fewer if `stop` is raised). Returns the
    /// steps taken, their summed loss and the number of minibatch states where the greedy
    /// action was the label (with `label_ties`: one of the labels). Does nothing on an empty data set.
    pub fn train(
        &mut self,
        steps: u32,
        stop: &AtomicBool,
        progress: &(dyn Fn(Event) + Sync),
    ) -> (u32, f64, u64) {
        progress(Event::Phase {
            name: "learning",
            total: steps as u64,
        });
        if self.data.is_empty() {
            return (0, 0.0, 0);
        }
        let b = self.config.batch_size as usize;
        let na = crate::sim::NUM_ACTIONS;
        let (mut done, mut loss_sum, mut hits) = (0u32, 0.0f64, 0u64);
        while done < steps && !stop.load(Ordering::Relaxed) {
            self.labels.clear();
            let n = self.data.len() as u64;
            let picks: Vec<usize> = (0..b)
                .map(|_| (self.sample.next_u64() % n) as usize)
                .collect();
            // With `mirror_augment`, the mirror images of the picks drawn to be mirrored (one
            // bit each, after the picks, so without it the stream is the same as before the
            // option); without it, none.
            let mirrored: Vec<Option<Labelled>> = if self.config.mirror_augment {
                picks
                    .iter()
                    .map(|&i| (self.sample.next_u64() & 1 == 1).then(|| self.data[i].mirrored()))
                    .collect()
            } else {
                Vec::new()
            };
            let batch: Vec<&Labelled> = picks
                .iter()
                .enumerate()
                .map(|(k, &i)| {
                    mirrored
                        .get(k)
                        .and_then(Option::as_ref)
                        .unwrap_or(&self.data[i])
                })
                .collect();
            let states: Vec<&SimState> = batch.iter().map(|l| &l.state).collect();
            self.labels.extend(batch.iter().map(|l| l.action as usize));
            self.masks.clear();
            self.masks.extend(batch.iter().map(|l| l.shortest));
            self.fatal.clear();
            self.fatal.extend(batch.iter().map(|l| l.fatal));
            self.renderer.render_chw(&states, &mut self.obs);
            let q = self.net.forward(&self.obs, b);
            for (row, &mask) in q.chunks(na).zip(&self.masks) {
                hits += u64::from(mask >> argmax(row) & 1 == 1);
            }
            let loss = match self.config.loss {
                ImitationLoss::CrossEntropy if self.config.label_ties => {
                    set_cross_entropy_loss(q, na, &self.masks, &mut self.dq)
                }
                ImitationLoss::CrossEntropy => {
                    cross_entropy_loss(q, na, &self.labels, &mut self.dq)
                }
                ImitationLoss::Margin => {
                    self.dq.fill(0.0);
                    margin_loss(
                        q,
                        na,
                        &self.labels,
                        &self.expert,
                        self.config.margin,
                        1.0,
                        &mut self.dq,
                    )
                }
            };
            let loss = if self.config.fatal_weight > 0.0 {
                loss + fatal_action_loss(q, na, &self.fatal, self.config.fatal_weight, &mut self.dq)
            } else {
                loss
            };
            loss_sum += loss as f64;
            self.net.zero_grad();
            self.net.backward(&self.obs, b, &self.dq);
            let (p, g) = self.net.params_and_grad();
            self.adam.step(p, g);
            self.steps += 1;
            done += 1;
            progress(Event::Tick);
        }
        (done, loss_sum, hits)
    }

    /// Labelled states that came from the network's own rollouts.
    fn on_policy_data(&self) -> u64 {
        self.data.iter().filter(|l| l.on_policy).count() as u64
    }
}

impl Labelled {
    /// The labelled state of the scene mirrored left-right ([`SimState::mirrored`]), its
    /// action and masks mapped by [`crate::sim::Action::mirrored`] (`mirror_augment`).
    pub fn mirrored(&self) -> Labelled {
        Labelled {
            state: self.state.mirrored(),
            action: crate::sim::Action::from_index(usize::from(self.action))
                .expect("labels are actions 0..5 (load_data checks)")
                .mirrored()
                .index() as u8,
            shortest: mirror_mask(self.shortest),
            fatal: mirror_mask(self.fatal),
            on_policy: self.on_policy,
        }
    }
}

/// An action bit mask (bit `a` for action `a`) with every action replaced by its mirror image
/// ([`crate::sim::Action::mirrored`]): bit `a` moves to bit `4 − a`.
pub fn mirror_mask(mask: u8) -> u8 {
    crate::sim::Action::ALL
        .iter()
        .filter(|a| mask >> a.index() & 1 == 1)
        .fold(0, |m, a| m | 1 << a.mirrored().index())
}

/// File names in a run directory.
pub const CONFIG_FILE: &str = "config.toml";
/// The per-iteration table.
pub const ITERATIONS_FILE: &str = "iterations.csv";
/// The latest network.
pub const MODEL_FILE: &str = "policy.safetensors";
/// The data set `D` after the last finished iteration: one JSON [`Labelled`] per line, in the
/// order it was gathered (loaded data first, then demonstrations, then each iteration's labels).
pub const DATA_FILE: &str = "data.jsonl";

/// Writes `data` to `path` as [`DATA_FILE`] does, atomically.
pub fn save_data(path: &Path, data: &[Labelled]) -> std::io::Result<()> {
    use std::io::Write;
    crate::util::atomic::write_atomic_with(path, |w| {
        for l in data {
            serde_json::to_writer(&mut *w, l)?;
            w.write_all(b"\n")?;
        }
        Ok(())
    })
}

/// Reads a data set written by [`save_data`] (a run's [`DATA_FILE`]), checking every line: the
/// action in `0..5`, the masks within the 5 actions and the label's own bit in `shortest`.
/// Errors name the file and the line. Whether the states fit the run's task is checked by
/// [`run_from`].
pub fn load_data(path: &Path) -> Result<Vec<Labelled>, ImitateError> {
    use std::io::BufRead;
    let err = |reason: String| ImitateError::Data {
        path: path.to_path_buf(),
        reason,
    };
    let file = std::fs::File::open(path).map_err(|e| err(e.to_string()))?;
    let all = (1u8 << crate::sim::NUM_ACTIONS) - 1;
    let mut data = Vec::new();
    for (i, line) in std::io::BufReader::new(file).lines().enumerate() {
        let line = line.map_err(|e| err(format!("line {}: {e}", i + 1)))?;
        let l: Labelled =
            serde_json::from_str(&line).map_err(|e| err(format!("line {}: {e}", i + 1)))?;
        let bad = |field: &str, allowed: &str| {
            err(format!("line {}: field {field} must be {allowed}", i + 1))
        };
        if usize::from(l.action) >= crate::sim::NUM_ACTIONS {
            return Err(bad("action", "in 0..=4"));
        }
        if l.shortest & !all != 0 || l.shortest >> l.action & 1 == 0 {
            return Err(bad(
                "shortest",
                "a mask of actions 0..=4 (in 1..=31) with the bit of `action` set",
            ));
        }
        if l.fatal & !all != 0 {
            return Err(bad("fatal", "a mask of actions 0..=4 (in 0..=31)"));
        }
        data.push(l);
    }
    Ok(data)
}

/// Runs DAgger as the module docs describe into `dir` (created; must be empty or absent):
/// `config.toml`, then after every iteration `iterations.csv`, `policy.safetensors` (the
/// latest network), `policy-itN.safetensors` and `data.jsonl` (the data set), all written
/// atomically. Raising `stop` ends the run after the current step or rollout scene; the files
/// then hold the last finished iteration.
pub fn run(
    config: ImitateConfig,
    init: Option<(Arch, Vec<f32>)>,
    dir: &Path,
    stop: &AtomicBool,
    progress: &(dyn Fn(Event) + Sync),
) -> Result<Finished, ImitateError> {
    run_from(config, init, Vec::new(), dir, stop, progress)
}

/// Whether every state of `data` has the geometry of `config`'s task (what [`run_from`]
/// checks first). The error names the first state (1-based, the line of its file) that does not.
pub fn check_data_fits(config: &ImitateConfig, data: &[Labelled]) -> Result<(), ImitateError> {
    let geometry = config.task.env_config().scenes.geometry;
    match data.iter().position(|l| l.state.geometry != geometry) {
        None => Ok(()),
        Some(i) => Err(ImitateError::DataTask(format!(
            "line {}: the state's geometry is {:?}; the task's is {geometry:?}",
            i + 1,
            data[i].state.geometry
        ))),
    }
}

/// [`run`] with `data` (e.g. an earlier run's [`DATA_FILE`], from [`load_data`]) at the start of
/// the data set, before the demonstrations: a continuation that keeps what earlier runs
/// gathered. Every state must have the task's geometry (an error names the first that does
/// not). The run's own [`DATA_FILE`] then holds `data` and what the run adds.
pub fn run_from(
    config: ImitateConfig,
    init: Option<(Arch, Vec<f32>)>,
    data: Vec<Labelled>,
    dir: &Path,
    stop: &AtomicBool,
    progress: &(dyn Fn(Event) + Sync),
) -> Result<Finished, ImitateError> {
    let start = Instant::now();
    let io = |path: &Path| {
        let path = path.to_path_buf();
        move |source| ImitateError::Io { path, source }
    };
    let mut me = Imitation::new(config.clone(), init)?;
    check_data_fits(&config, &data)?;
    me.data = data;
    if crate::util::is_nonempty_dir(dir).map_err(io(dir))? {
        return Err(ImitateError::RunDir {
            path: dir.to_path_buf(),
        });
    }
    std::fs::create_dir_all(dir).map_err(io(dir))?;
    let config_path = dir.join(CONFIG_FILE);
    write_atomic(&config_path, config.to_toml_string().as_bytes()).map_err(io(&config_path))?;
    let mut rows: Vec<IterationRow> = Vec::new();
    let mut save = |me: &Imitation, row: IterationRow| -> Result<(), ImitateError> {
        rows.push(row);
        let mut w = csv::Writer::from_writer(Vec::new());
        for r in &rows {
            w.serialize(r).expect("rows serialise");
        }
        let bytes = w.into_inner().expect("in-memory writer");
        let csv_path = dir.join(ITERATIONS_FILE);
        write_atomic(&csv_path, &bytes).map_err(io(&csv_path))?;
        let it = rows.last().map_or(0, |r| r.iteration);
        let tags = me.config.task.camera.tags();
        for name in [format!("policy-it{it}.safetensors"), MODEL_FILE.to_string()] {
            crate::nn::save_tagged(&dir.join(name), me.arch(), me.params(), &tags)?;
        }
        let data_path = dir.join(DATA_FILE);
        save_data(&data_path, &me.data).map_err(io(&data_path))?;
        Ok(())
    };
    let row = |me: &Imitation, iteration, r: RolloutStats, (done, loss, hits): (u32, f64, u64)| {
        let b = me.config.batch_size as f64;
        IterationRow {
            iteration,
            data: me.data.len() as u64,
            on_policy_data: me.on_policy_data(),
            fatal_data: me.data.iter().filter(|l| l.fatal != 0).count() as u64,
            rollouts: r.episodes,
            rollout_successes: r.successes,
            asked: r.asked,
            solvable: r.solvable,
            agree: r.agree,
            fatal_chosen: r.fatal_chosen,
            dead_end_chosen: r.dead_end_chosen,
            steps: me.steps,
            loss: if done > 0 {
                loss / done as f64
            } else {
                f64::NAN
            },
            batch_accuracy: if done > 0 {
                hits as f64 / (done as f64 * b)
            } else {
                f64::NAN
            },
            seconds: start.elapsed().as_secs_f64(),
        }
    };
    me.collect_demonstrations(progress)?;
    let learned = me.train(config.initial_steps, stop, progress);
    if stop.load(Ordering::Relaxed) {
        return Ok(Finished {
            rows,
            stopped: true,
        });
    }
    save(&me, row(&me, 0, RolloutStats::default(), learned))?;
    let mut next_scene = config.demo_scenes as u64 + 1;
    for iteration in 1..=config.iterations {
        let (labels, stats) = me.rollout(next_scene, config.rollouts as u64, stop, progress)?;
        next_scene += config.rollouts as u64;
        if stop.load(Ordering::Relaxed) {
            break;
        }
        if config.aggregate {
            me.aggregate(labels);
        }
        let learned = me.train(config.steps_per_iteration, stop, progress);
        if stop.load(Ordering::Relaxed) {
            break;
        }
        save(&me, row(&me, iteration, stats, learned))?;
    }
    Ok(Finished {
        stopped: stop.load(Ordering::Relaxed),
        rows,
    })
}
