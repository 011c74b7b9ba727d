//! [`TrainConfig`]: every parameter of a training run, in one documented struct.
//!
//! Defaults are the paper's Table I wherever the paper gives a value; every other field is a
//! choice of ours, documented as "ours: why". A run's resolved config is written as TOML next to
//! its metrics, so a run is fully described by that file and its seed.
//!
//! Reading a config rejects unknown keys (a typo must not silently fall back to a default) and
//! checks every value against its allowed range, naming the field in the error.

pub use crate::task::{ConfigError, ConfigFile, TaskConfig, check, finite_in, read_config_file};
use serde::{Deserialize, Serialize};

use crate::sim::generate::Distribution;

/// All parameters of one training run (paper Alg. 1, Sec. IV-C, IV-D, V-C, Table I).
///
/// Missing keys in a TOML file take their defaults, so an empty file is the paper's setup.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TrainConfig {
    /// Run seed; every random stream of the run is derived from it (see [`crate::task::seeds`]).
    /// Ours: 7, the seed of the reference run `train --method dqn --seed 7`.
    pub seed: u64,
    /// Number of training episodes K. Paper Sec. V-C: 10k episodes (about 600k actions).
    pub episodes: u32,
    /// Replay buffer control (Sec. IV-D: success-ratio-dependent storing and updating). `false` is
    /// the paper's ablation "without buffer control" (Sec. V-D): store every experience and run
    /// one learning round after every episode.
    pub buffer_control: bool,
    /// Informed action sampling (Sec. IV-C) for exploration; `false` samples the five actions
    /// uniformly, the paper's ablation (Sec. V-D). With `buffer_control` this gives the paper's
    /// three configurations: (true, true), (true, false), (false, false).
    pub informed_exploration: bool,
    /// The task: episode limit, step length, reward weights.
    pub task: TaskConfig,
    /// Q-learning and the optimiser.
    pub learning: LearningConfig,
    /// The exploit probability schedule (Eq. 8).
    pub schedule: ScheduleConfig,
    /// The network update policy (Sec. IV-D.2).
    pub update: UpdateConfig,
    /// The replay buffer and its storing policy (Sec. IV-D.1).
    pub replay: ReplayConfig,
    /// The informed action sampler (Sec. IV-C).
    pub sampler: SamplerConfig,
    /// Evaluation during training (Sec. V-E.2).
    pub eval: EvalConfig,
    /// Planner demonstrations (ours, beyond the paper; off by default).
    pub demonstrations: DemoConfig,
    /// Which scenes training episodes play (ours, beyond the paper; the training distribution
    /// by default).
    pub scenes: ScenesConfig,
    /// Hindsight experience replay (ours, beyond the paper; off by default).
    pub her: HerConfig,
    /// Augmentation of replayed minibatches (ours, beyond the paper; off by default, and then
    /// left out of serialised configs, so every earlier run's files are unchanged).
    #[serde(skip_serializing_if = "AugmentConfig::is_off")]
    pub augment: AugmentConfig,
    /// The Q-network's widths (the paper's network by default).
    pub network: NetworkConfig,
}

/// The widths of the Q-network: ours, beyond the paper (issue 43); the paper's network
/// (Fig. 3, [`crate::nn::Arch::default`]) by default, bit for bit.
///
/// The layer pattern stays the paper's ([`crate::nn::Arch::paper_shape`]: six convolutions
/// with ReLU, four max poolings, one hidden fully connected layer); only the widths change,
/// and with `dueling` the head.
/// Why: the learning step is nearly all of a run's time, and its cost grows with the widths
/// (about quadratically in the convolutions' channels), so a narrower network makes more
/// minibatch steps and plays more episodes in the same wall time. Whether that learns more
/// per hour is the measurement that decides (docs/experiments/rl.md).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct NetworkConfig {
    /// Output channels of the six convolutions, each in 1..=256. Paper: [16, 32, 32, 64, 64, 64].
    pub channels: [u32; 6],
    /// Units of the hidden fully connected layer, in 1..=4096. Paper: 256.
    pub hidden: u32,
    /// Ours, beyond the paper (issue 43): a dueling head (Wang et al., ICML 2016): the last
    /// linear layer gives the state's value and one advantage per action, `q_i = v + a_i −
    /// mean(a)` ([`crate::nn::Layer::Dueling`]; the hidden layer is shared, so the network
    /// gains one output unit). Why: the greedy policies of the reinforcement-learning recipes
    /// time out in a two-action cycle (+x, −x), and two options measured on them add such
    /// stalls (docs/experiments/rl.md). By the reward's definition a 1-cm step of the tool
    /// towards or away from the object is worth ±0.1 (α1), so the cycle's two actions differ
    /// in true value by a few tenths, against Q-values near 3 (the collision measurement);
    /// a head that learns the state's value once and the actions' differences beside it is the
    /// standard remedy for values that differ little between actions. Measured (the
    /// eightfold-rate recipe with it from episode 0, seed 7, 1,500 scenes with 2 obstacles):
    /// 80.0 % against 79.9 %, level at 4,000 episodes and ahead at 1,500–2,500, with as many
    /// collisions; seed 9: 71.3 % against 74.7 %, behind early; both pooled 75.6 % against
    /// 77.3 %, so no recipe uses it. false (the default, the paper):
    /// the field is left out of serialised configs.
    #[serde(skip_serializing_if = "std::ops::Not::not")]
    pub dueling: bool,
}

impl Default for NetworkConfig {
    fn default() -> Self {
        NetworkConfig {
            channels: crate::nn::PAPER_CHANNELS.map(|c| c as u32),
            hidden: crate::nn::PAPER_HIDDEN as u32,
            dueling: false,
        }
    }
}

impl NetworkConfig {
    /// The architecture: the paper's layer pattern with these widths and one Q-value per
    /// action (through the dueling aggregation if `dueling`).
    pub fn arch(&self) -> crate::nn::Arch {
        crate::nn::Arch::paper_shape_with(
            self.channels.map(|c| c as usize),
            self.hidden as usize,
            crate::sim::NUM_ACTIONS,
            self.dueling,
        )
    }

    /// The `network` section's checks.
    fn validate(&self) -> Result<(), ConfigError> {
        const NAMES: [&str; 6] = [
            "network.channels[0]",
            "network.channels[1]",
            "network.channels[2]",
            "network.channels[3]",
            "network.channels[4]",
            "network.channels[5]",
        ];
        for (name, c) in NAMES.into_iter().zip(self.channels) {
            check(name, c, (1..=256).contains(&c), "in 1..=256")?;
        }
        check(
            "network.hidden",
            self.hidden,
            (1..=4096).contains(&self.hidden),
            "in 1..=4096",
        )
    }
}

/// Hindsight experience replay (Andrychowicz et al., NeurIPS 2017): ours, beyond the paper
/// (issue 43), switched off by default (`ratio = 0` is the paper's method, bit for bit: no
/// stream draws, the same buffer bytes and the same model).
///
/// Why: pure exploration never succeeds on training scenes (0 of 1,000 episodes,
/// docs/experiments/rl.md), so no TD target ever holds the success reward. But every episode
/// does take the object somewhere: had the target been there, the episode would have been a
/// success. With `ratio = p`, each experience of a sampled minibatch is relabelled with
/// probability p (a coin from its own stream, [`crate::task::seeds::Stream::HerRelabel`]):
/// the target is moved to where the object was after a later step of the same episode
/// (`strategy`), both images are rendered with the target there, and the reward and terminal
/// flag are recomputed for it by the simulator's own functions
/// ([`crate::sim::reward::reward`] and [`crate::sim::reward::relabelled_end`]): a collision,
/// the tool or object leaving the table and a timeout stay failures with their −1, and a step
/// is a success exactly when the object's centre is within `ε_suc` of the new target.
///
/// With n-step returns (`learning.n_step`) the reward of every step of the experience's
/// horizon is recomputed for the new target, and the return ends (terminal) at the first
/// step that ends the episode under it, as the simulator would have ended it; with
/// `learning.timeout_bootstrap` a timeout stays a truncation. Relabelling happens when a
/// minibatch is sampled, so the buffer's success share (which drives the storing and update
/// rules) counts real episode outcomes only. The buffer keeps what relabelling needs (the tool
/// and object positions of every step of each stored episode, and its end) and saves it in
/// checkpoints, so resuming stays exact. Experiences of the planner's DAgger labels (their next
/// state is off the episode's path) are never relabelled, and a relabelled demonstration step
/// is not an expert's for the new target, so the large-margin loss skips it.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct HerConfig {
    /// Share of sampled minibatch experiences that are relabelled, in [0, 1]. 0: none (the
    /// paper). HER's "future" setting with k = 4 relabels 0.8; ours when on: 0.5, half the
    /// targets stay the real task's.
    pub ratio: f64,
    /// Which later position of the object becomes the new target (see [`HerStrategy`]).
    /// HER's best: `future`.
    pub strategy: HerStrategy,
}

/// Augmentation of replayed minibatches: ours, beyond the paper (issue 43), off by default
/// (both fields 0: the paper's method bit for bit, and no number is drawn).
///
/// Why: the Q-network learns from a few hundred thousand images of correlated episodes, and
/// its greedy policy changes much from one checkpoint to the next (docs/experiments/rl.md).
/// Augmenting pixel inputs is the standard remedy in deep RL from images (DrQ, Kostrikov et
/// al. 2021; RAD, Laskin et al. 2020), and the mirror is an exact symmetry of this task (the
/// imitation recipe's `mirror_augment`). Every draw comes from the run's own augmentation
/// stream ([`crate::task::seeds::Stream::Augment`]), saved in checkpoints, so resuming stays
/// exact. The order within a minibatch: hindsight relabelling first, then for each sampled
/// experience in turn the mirror coin (when `mirror > 0`) and the shifts of x_t and x_{t+1}
/// (when `shift > 0`).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct AugmentConfig {
    /// Probability, in [0, 1], that a sampled experience is mirrored left-right: x_t and
    /// x_{t+1} (with a relabelled target) are rendered mirrored across the middle of the
    /// table ([`crate::sim::SimState::mirrored`]) and the action is mapped by
    /// [`crate::sim::Action::mirrored`] (1 ↔ 5, 2 ↔ 4). Every rule of the task is symmetric
    /// under the mirror, so the reward and the episode's end stay; only the robot arm's
    /// off-centre base is drawn where it is. 0: never.
    pub mirror: f64,
    /// Random translations, pixels, in 0..=16: each rendered image of the minibatch (x_t and
    /// x_{t+1} independently, as DrQ does) is shifted by (dx, dy) drawn uniformly from
    /// [−shift, shift]², its edge pixels repeated ([`crate::render::image::shift_planes`]).
    /// DrQ's value is 4 for 84-pixel images. 0: none.
    pub shift: u32,
}

impl AugmentConfig {
    /// `true` when any augmentation is on.
    pub fn enabled(&self) -> bool {
        self.mirror > 0.0 || self.shift > 0
    }

    /// `true` when augmentation is off (the section is then not serialised).
    pub fn is_off(&self) -> bool {
        !self.enabled()
    }

    /// The `augment` section's checks.
    fn validate(&self) -> Result<(), ConfigError> {
        check(
            "augment.mirror",
            self.mirror,
            (0.0..=1.0).contains(&self.mirror),
            "in [0, 1]",
        )?;
        check(
            "augment.shift",
            self.shift,
            self.shift <= 16,
            "in 0..=16 pixels",
        )?;
        Ok(())
    }
}

/// Where a relabelled experience's new target comes from (`her.strategy`). Experience t of an
/// episode of T steps draws a step t' uniformly among its candidates and takes the object's
/// position after step t' as the target; an experience without candidates is not relabelled.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum HerStrategy {
    /// HER's "future": t' in t + 1 ..= T (but never a position off the table, i.e. not T when
    /// the episode ended with the object off it).
    Future,
    /// Ours: "future", without the positions the object already had at step t (within `ε_suc`
    /// of it): the relabelled x_t never shows the object already on its target, so the step
    /// is a success only where the object was pushed there.
    FutureMoved,
}

impl Default for HerConfig {
    fn default() -> Self {
        HerConfig {
            ratio: 0.0,
            strategy: HerStrategy::Future,
        }
    }
}

impl HerConfig {
    /// `true` when relabelling is on (`ratio > 0`).
    pub fn enabled(&self) -> bool {
        self.ratio > 0.0
    }

    /// The `her` section's checks.
    fn validate(&self) -> Result<(), ConfigError> {
        check(
            "her.ratio",
            self.ratio,
            (0.0..=1.0).contains(&self.ratio),
            "in [0, 1]",
        )?;
        Ok(())
    }
}

/// The scenes of the training episodes: ours, beyond the paper (issue 43). By default every
/// episode plays a scene of the training distribution ([`crate::sim::generate::train_scene`]),
/// the paper's method bit for bit.
///
/// Why: pure exploration never succeeds on training scenes (0 of 1,000 episodes, uniform or
/// informed; `rearrange explore`, docs/experiments/rl.md), so the buffer holds no success to
/// learn from. With `near_share = p`, episode k plays a scene of the near distribution
/// ([`crate::sim::generate::near_scene`]: the target a few cm from the object, the straight
/// path free) with probability p(k), decided by [`crate::task::seeds::scene_mix_coin`] (a pure
/// function of the run seed and k, so no stream shifts), and its usual training scene
/// otherwise. p(k) = `near_share` while k ≤ `near_hold`, then falls linearly to 0 over the
/// next `near_anneal` episodes (0: it stays at `near_share`): a curriculum from easy scenes to
/// the training distribution. Evaluation scenes stay the training distribution's.
///
/// `base = "test"` (ours) makes the episodes that do not play a near scene play a scene of the
/// test generator ([`crate::sim::generate::test_scene`]: random obstacles, which may or may not
/// block the straight path) instead of the training one, from the same training scene seeds,
/// which never equal an evaluation scene's (`task::seeds`): so the test sets stay unseen, but
/// the policy trains on scenes drawn as they are.
///
/// `train_share = q` (ours, with `base = "test"`) makes a share q of those other episodes play
/// the training generator's scene of their seed instead (an obstacle directly between object
/// and target, so the straight path is blocked), decided by a second coin
/// ([`crate::task::seeds::scene_base_coin`]), in the episodes after `train_after`: a mixture
/// with more scenes that need a detour than the test generator's one in six.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ScenesConfig {
    /// Share of near scenes among training episodes, in [0, 1]. 0: none (the paper).
    pub near_share: f64,
    /// Range of the object–target distance of near scenes, cm (`GenConfig::near_distance`).
    /// Ours: [3, 12].
    pub near_distance: [f32; 2],
    /// Episodes at the full `near_share` before the anneal starts. Ours: 0.
    pub near_hold: u32,
    /// Episodes over which the share falls linearly to 0 after `near_hold`; 0 keeps it at
    /// `near_share` for the whole run. Ours: 0.
    pub near_anneal: u32,
    /// The generator of the episodes that are not near scenes: `train` (the paper's) or
    /// `test` (ours). Left out of the written config when `train`, so earlier runs' files stay
    /// the same.
    #[serde(skip_serializing_if = "is_train")]
    pub base: Distribution,
    /// Share, in [0, 1], of the episodes that are not near scenes that play the training
    /// generator's scene instead of `base`'s; needs `base = "test"`. Ours: 0. Left out of the
    /// written config when 0, so earlier runs' files stay the same. Measured (seed 7, 0.25
    /// after episode 1,500, docs/experiments/rl.md): worse, 63 % against 71 % with 2
    /// obstacles, and no more blocked scenes solved, so no recipe uses it.
    #[serde(skip_serializing_if = "crate::sim::reward::is_zero")]
    pub train_share: f64,
    /// `train_share` acts on the episodes after this one only (0: from the first). Ours: 0.
    /// Left out of the written config when 0.
    #[serde(skip_serializing_if = "crate::sim::reward::is_zero")]
    pub train_after: u32,
}

/// `true` for the training distribution, [`ScenesConfig::base`]'s default.
fn is_train(d: &Distribution) -> bool {
    *d == Distribution::Train
}

impl Default for ScenesConfig {
    fn default() -> Self {
        ScenesConfig {
            near_share: 0.0,
            near_distance: [3.0, 12.0],
            near_hold: 0,
            near_anneal: 0,
            base: Distribution::Train,
            train_share: 0.0,
            train_after: 0,
        }
    }
}

impl ScenesConfig {
    /// p(k): the probability that training episode `k` (1-based) plays a near scene.
    pub fn near_probability(&self, k: u32) -> f64 {
        if self.near_anneal == 0 || k <= self.near_hold {
            self.near_share
        } else {
            let past = f64::from(k - self.near_hold);
            self.near_share * (1.0 - past / f64::from(self.near_anneal)).max(0.0)
        }
    }
}

/// Planner demonstrations: ours, beyond the paper, switched off by default (`probability = 0`
/// is the paper's method, bit for bit).
///
/// Why: measured on the default run (seed 7), pure exploration never succeeds (0 of 500
/// episodes; 96 % end with the tool leaving the table), so the buffer's success share stays near
/// 0, the update rule stays in its "rare" regime and the network learns from 0.27 sampled
/// experiences per action (Mnih et al.: 8). A demonstration episode is driven by the
/// full-knowledge planner ([`crate::plan`]) instead of the exploration sampler; its experiences
/// are stored like any other (they are successes, so they feed the success share the buffer
/// control needs) and carry a flag for the large-margin loss of DQfD (Hester et al., AAAI 2018),
/// which pulls the greedy action towards the demonstrator's on the states it visited.
///
/// Episode k is a demonstration with probability `probability · (1 − P_exploit(k))`, so
/// demonstrations fade out as the schedule hands control to the network. A scene the planner
/// does not solve within `planner_budget` expansions is played as an ordinary episode.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct DemoConfig {
    /// Probability scale of a demonstration episode. 0: none (the paper).
    pub probability: f64,
    /// Planner node expansions per demonstration. Ours: 3000, which solves about 88 % of the
    /// training scenes (`rearrange plan`).
    pub planner_budget: u32,
    /// Margin l(a_E, a) of the large-margin loss. DQfD: 0.8.
    pub margin: f32,
    /// Weight λ of the large-margin loss; 0 switches it off. DQfD: 1.
    pub margin_weight: f32,
    /// Ours, DAgger-style (Ross et al., AISTATS 2011): in a demonstration episode, each step is
    /// taken by the network's greedy action (the `exploit_network`) with this probability
    /// instead of the planner's. Such a step is an ordinary experience. When it leaves the
    /// plan, the planner's own step from the same state (played on a copy of the episode) is
    /// stored too, flagged, as the label of the agent's mistake, and the planner plans again
    /// from the state the agent's step led to. So the flagged experiences cover the states the
    /// agent itself visits, and how to recover from its mistakes, which plain demonstrations
    /// never show. 0 (the default): the planner plays the whole episode. Measured on seed 7
    /// with 0.3 it did not help (README, Results).
    pub agent_share: f64,
    /// Ours, DQfD's pre-training phase (Hester et al., AAAI 2018): the first
    /// `pretrain_episodes` episodes are all demonstrations (whatever `probability` and the
    /// schedule say), are all stored (the storing rule is not applied to them) and learn
    /// nothing; at the end of the last of them, `pretrain_steps`
    /// minibatch steps on the buffer they filled (TD loss plus the large-margin loss, as every
    /// step). Then Algorithm 1 goes on as configured. 0 (the default): no pre-training.
    pub pretrain_episodes: u32,
    /// Minibatch steps of the pre-training phase (see `pretrain_episodes`).
    pub pretrain_steps: u32,
}

impl Default for DemoConfig {
    fn default() -> Self {
        DemoConfig {
            probability: 0.0,
            planner_budget: 3000,
            margin: 0.8,
            margin_weight: 1.0,
            agent_share: 0.0,
            pretrain_episodes: 0,
            pretrain_steps: 0,
        }
    }
}

/// Largest `learning.n_step` (a stored experience records its horizon in 4 bits).
pub const MAX_N_STEP: u32 = 16;

/// Which network picks the greedy action while training (Alg. 1 line 6).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ExploitNetwork {
    /// The target network θᵗ, as Alg. 1 line 6 writes.
    Target,
    /// The primary network θᵖ, as in standard DQN (Mnih et al. 2015).
    Primary,
}

/// Q-learning with a target network and Adam (Sec. III-A, V-C, Table I).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct LearningConfig {
    /// Adam learning rate η of the primary network. Table I: 1e-4.
    pub learning_rate: f32,
    /// Adam β1. Ours: Kingma & Ba's default 0.9 (the paper names Adam without parameters).
    pub adam_beta1: f32,
    /// Adam β2. Ours: Kingma & Ba's default 0.999.
    pub adam_beta2: f32,
    /// Adam ε. Ours: Kingma & Ba's default 1e-8.
    pub adam_epsilon: f32,
    /// Discount factor γ of the loss (Eq. 2). Table I: 0.99.
    pub gamma: f32,
    /// Minibatch size. Sec. V-C: 32.
    pub batch_size: u32,
    /// Soft target update rate τ: θᵗ ← (1 − τ)·θᵗ + τ·θᵖ after every minibatch step.
    /// Sec. IV-D.2: 0.001.
    pub target_tau: f32,
    /// Network used for the greedy action during training. Alg. 1 line 6: the target network.
    pub exploit_network: ExploitNetwork,
    /// Ours, beyond the paper (issue 43): the greedy action of training avoids repeats as
    /// `eval --avoid-repeats` does ([`crate::eval::RepeatMemory`]): on an image its greedy
    /// steps have already acted from in the episode, the action of highest value not yet
    /// taken from it. Why: the greedy policies of the reinforcement-learning recipes stall in
    /// a two-action cycle (the tool back and forth), and avoiding repeats at evaluation ends
    /// the stall (docs/experiments/rl.md); acting so in training keeps the stall's repeated
    /// experiences out of the buffer and stores the alternatives' outcomes instead. Only the
    /// greedy steps are remembered (not the exploration samples). Measured (the eightfold-rate
    /// recipe with it from episode 1,501, 1,500 scenes with 2 obstacles): worse on seed 7 (71
    /// against 80 %; its greedy policy stalls more, as the stall no longer reaches the buffer to
    /// be learned away), level on seed 9 (75 against 75 %), so no recipe uses it. `false` (the
    /// default, the paper): plain argmax, and the field is left out of serialised configs.
    #[serde(skip_serializing_if = "crate::sim::reward::is_zero")]
    pub exploit_avoid_repeats: bool,
    /// The episode after which `exploit_avoid_repeats` acts (0: from the first), so that a
    /// run can fork (`train --fork`) from a run without it saved at that episode. In
    /// 0..=10000000; left out of serialised configs at 0.
    #[serde(skip_serializing_if = "crate::sim::reward::is_zero")]
    pub exploit_avoid_repeats_after: u32,
    /// Per-sample TD loss: `squared` (Eq. 2, the paper) or `huber` (δ = 1).
    pub loss: crate::dqn::TdLoss,
    /// Ours, standard deep Q (van Hasselt et al., AAAI 2016): Double DQN targets, the next
    /// action chosen by the primary network and valued by the target network,
    /// `y = r + γ Q_t(x', argmax_a Q_p(x', a))`. `false` (the paper): `max_a Q_t(x', a)`.
    pub double_dqn: bool,
    /// Ours, standard deep Q (Sutton & Barto, ch. 7): n-step returns. Each stored experience
    /// carries `Σ_{i<h} γ^i r_{t+i}` and the state h steps later, `h = min(n, steps left in
    /// the episode)`, and bootstraps with `γ^h`. 1 (the paper): one-step targets. In 1..=16.
    pub n_step: u32,
    /// Ours, standard deep Q (Pardo et al., ICML 2018): a timeout is a truncation, not a
    /// terminal state: its experience bootstraps from the next state, since the image does not
    /// show the step count. `false` (the paper, as we read it): every episode end is terminal.
    pub timeout_bootstrap: bool,
    /// Ours, standard deep Q (Mnih et al. 2015): copy θᵖ into θᵗ after every this many
    /// minibatch steps instead of the soft update with `target_tau`. 0 (the paper): soft.
    pub target_update_every: u32,
    /// Ours, beyond the paper (issue 43): the rate τ_avg of a running mean of the primary
    /// network's weights, θ_avg ← (1 − τ_avg) θ_avg + τ_avg θᵖ after every minibatch step
    /// (starting from the initial weights), saved as `average-epNNNNNN.safetensors` at each
    /// evaluation. Training never reads it: the run's every other bit is the same with it on
    /// or off. Why: the greedy policy of the reinforcement-learning recipes changes much from
    /// one checkpoint to the next, and the target network (a running mean with τ = 0.001)
    /// acted better than the primary at 4,000 episodes (docs/experiments/rl.md); a longer
    /// mean may act better still. In [0, 1]; 0 (the default): none, and the field is left out
    /// of serialised configs.
    #[serde(skip_serializing_if = "crate::sim::reward::is_zero")]
    pub average_tau: f32,
    /// Ours, beyond the paper (issue 43): episodes over which the learning rate falls
    /// linearly from `learning_rate` to `final_learning_rate`, after episode `lr_decay_after`
    /// (see [`LearningConfig::learning_rate_at`]). Why: the greedy policies of the
    /// reinforcement-learning recipes change much from one checkpoint to the next, and a run
    /// continued past 4,000 episodes at the full rate fell back (docs/experiments/rl.md); a
    /// falling rate is the standard remedy for that noise. Measured (seed 7, 1e-4 to 1e-5 over
    /// episodes 1,501–4,000): worse, 59 % against 71 % with 2 obstacles, so no recipe uses it.
    /// A `final_learning_rate` above `learning_rate` makes the rate rise instead, and
    /// `lr_decay = 1` makes the change a step. Measured (steps after episode 1,500, seeds 7
    /// and 9 pooled, experiments/rl/recipe-a-her-aug-testbase-lrrise*/): 71 % at the constant
    /// 1e-4, 74 % with 2e-4, 73 % with 4e-4, 77 % with 8e-4 (better than 2e-4 on both seeds;
    /// with seed 8, 75 % against the constant rate's 69 %), 74 % with 1.6e-3 (worse on seed 7,
    /// level on seed 9); per seed in docs/experiments/rl.md.
    /// In 0..=10000000; 0 (the default, the paper): the rate stays `learning_rate`, and the
    /// three fields are left out of serialised configs.
    #[serde(skip_serializing_if = "crate::sim::reward::is_zero")]
    pub lr_decay: u32,
    /// The episode after which the decay starts (the rate is `learning_rate` up to it). Ours: 0.
    #[serde(skip_serializing_if = "crate::sim::reward::is_zero")]
    pub lr_decay_after: u32,
    /// The rate reached `lr_decay` episodes after `lr_decay_after` and kept from then on, in
    /// [0, 1]. Ours: 0 (read only when `lr_decay` > 0).
    #[serde(skip_serializing_if = "crate::sim::reward::is_zero")]
    pub final_learning_rate: f32,
    /// Ours, beyond the paper (issue 43): a second linear change of the learning rate, over
    /// `lr_fall` episodes after episode `lr_fall_after`, from the rate the first change
    /// (`lr_decay`) gives at episode `lr_fall_after` to `lr_fall_to`, which is kept from then
    /// on (see [`LearningConfig::learning_rate_at`]); the first change stops there. Why: the
    /// eightfold rate from episode 1,501 on is the recipe's best, but its greedy policies
    /// change much from one checkpoint to the next once its success levels off (about 2,500
    /// episodes on), and a running mean of its weights acts far worse than the target network
    /// (docs/experiments/rl.md): a rate that falls once the success has levelled off is the
    /// standard remedy for that noise. Measured (8e-4 falling to 1e-4 over episodes
    /// 3,001–4,000, seed 7, 1,500 scenes with 2 obstacles): 75.1 % against 79.9 %, its greedy
    /// policy stalling more (126 timeouts against 26), so no recipe uses it. In 0..=10000000;
    /// 0 (the default, the paper): no second change, and the three fields are left out of
    /// serialised configs.
    #[serde(skip_serializing_if = "crate::sim::reward::is_zero")]
    pub lr_fall: u32,
    /// The episode after which the second change starts. Ours: 0.
    #[serde(skip_serializing_if = "crate::sim::reward::is_zero")]
    pub lr_fall_after: u32,
    /// The rate reached `lr_fall` episodes after `lr_fall_after`, in [0, 1]. Ours: 0 (read
    /// only when `lr_fall` > 0).
    #[serde(skip_serializing_if = "crate::sim::reward::is_zero")]
    pub lr_fall_to: f32,
    /// Ours, beyond the paper (issue 43): the weight α of the advantage-learning operator
    /// (Bellemare et al., AAAI 2016, "Increasing the action gap"): each TD target becomes
    /// `y − α (max_b Q_t(x, b) − Q_t(x, a))`, the target network's gap between the best action
    /// of the experience's own state `x` and the action taken, so that at the fixed point the
    /// gaps between the actions are `1/(1 − α)` times the Bellman operator's. Costs one more
    /// forward of the target network on the minibatch's observations a step. Why: the greedy
    /// policies of the reinforcement-learning recipes stall in a two-action cycle (the tool
    /// back and forth) and collide with a safe action beside the colliding one valued a tenth
    /// of a unit apart (docs/experiments/rl.md); by the reward's definition a step back and
    /// forth costs a few tenths against Q-values near 3, a gap that the network's errors
    /// exceed. Measured (the eightfold-rate recipe with α = 0.9 from episode 0, seed 7, 1,500
    /// scenes with 2 obstacles): 76.9 % against 79.9 %, behind from 2,000 episodes on, and the
    /// colliding actions valued further above the safe ones (+1.14 against +0.14), so no recipe
    /// uses it. In [0, 1); 0 (the default, the paper): the Bellman targets, and the field is
    /// left out of serialised configs.
    #[serde(skip_serializing_if = "crate::sim::reward::is_zero")]
    pub advantage_learning: f32,
}

impl LearningConfig {
    /// Whether the greedy steps of episode `k` (1-based) avoid repeats
    /// (`exploit_avoid_repeats`, after episode `exploit_avoid_repeats_after`).
    pub fn avoids_repeats_at(&self, k: u32) -> bool {
        self.exploit_avoid_repeats && k > self.exploit_avoid_repeats_after
    }

    /// The Adam learning rate of every minibatch step of episode `k` (1-based):
    /// `learning_rate` while `k ≤ lr_decay_after` or when `lr_decay` is 0, then
    /// `η + (η_final − η) · min((k − lr_decay_after) / lr_decay, 1)`, in f64 from the configs'
    /// decimal values (so a run without the decay has exactly the rate it always had). With
    /// `lr_fall` > 0, from episode `lr_fall_after + 1` on instead
    /// `η₀ + (lr_fall_to − η₀) · min((k − lr_fall_after) / lr_fall, 1)`, where `η₀` is this
    /// function at episode `lr_fall_after`.
    pub fn learning_rate_at(&self, k: u32) -> f64 {
        if self.lr_fall > 0 && k > self.lr_fall_after {
            let from = self.first_learning_rate_at(self.lr_fall_after);
            let to = crate::task::decimal_f64(self.lr_fall_to);
            let frac = (f64::from(k - self.lr_fall_after) / f64::from(self.lr_fall)).min(1.0);
            return from + (to - from) * frac;
        }
        self.first_learning_rate_at(k)
    }

    /// [`LearningConfig::learning_rate_at`] without the second change (`lr_fall`).
    fn first_learning_rate_at(&self, k: u32) -> f64 {
        let lr = crate::task::decimal_f64(self.learning_rate);
        if self.lr_decay == 0 || k <= self.lr_decay_after {
            return lr;
        }
        let fin = crate::task::decimal_f64(self.final_learning_rate);
        let frac = (f64::from(k - self.lr_decay_after) / f64::from(self.lr_decay)).min(1.0);
        lr + (fin - lr) * frac
    }
}

/// The exploit probability schedule, Eq. 8 (see [`crate::dqn::schedule::ExploitSchedule`]).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ScheduleConfig {
    /// K1: episodes 1..=K1 explore only. Table I: 200.
    pub k1: u32,
    /// K2: P_exploit reaches 1 at episode K2 and stays there. Table I: 5000.
    pub k2: u32,
    /// Ours, an ε floor: the exploration probability 1 − P_exploit never falls below this,
    /// so P_exploit(k) is `min(Eq. 8, 1 − epsilon_floor)`. 0 (the paper): no exploration at
    /// all from K2 on.
    pub epsilon_floor: f64,
}

/// The network update policy (Sec. IV-D.2; see [`crate::dqn::schedule::UpdateRule`]).
///
/// A *round* is `round_steps` minibatch steps, each followed by a soft target update. How many
/// rounds follow an episode depends on the buffer's success ratio r: |r − 0.5| > ε1: one round
/// with probability `rare_probability`; ε2 ≤ |r − 0.5| ≤ ε1: one round; |r − 0.5| < ε2:
/// `several_rounds` rounds.
///
/// How the defaults were chosen (ours; the paper gives only ε1, ε2): Mnih et al. (2015) learn
/// from 8 sampled experiences per environment step (batch 32 every 4 steps). The paper's
/// episodes average about 60 actions (600k actions / 10k episodes), so 8 steps of 32 per round
/// give about 4 experiences per action in the "once" regime and 12 in the "several" regime,
/// bracketing Mnih's ratio: 80k minibatch steps over 10,000 episodes if every episode were in
/// the "once" regime, 240k if every one were in the "several" regime (fewer while the buffer
/// is unbalanced), numbers picked with the 2-hour budget on 2 CPU cores in mind.
///
/// Measured since (seed 7, this 2-core machine; README, Results): in the default run the
/// buffer never leaves the rare regime (exploration almost never succeeds), so 10,000 episodes
/// gave 7,448 minibatch steps; with planner demonstrations the buffer sits at the storing
/// rule's 30 % edge, every episode gets one round, and 1,500 episodes gave 11,832 steps at
/// 0.15–0.34 s each. So a round of 8 already fills the 2-hour budget once episodes learn at all
/// (80k steps would take 3–7 hours); larger rounds would only help with a faster engine.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct UpdateConfig {
    /// ε1: beyond this deviation of the success ratio from 0.5, learning is rare. Table I: 0.4.
    pub epsilon1: f64,
    /// ε2: below this deviation, learning runs several rounds. Table I: 0.1.
    pub epsilon2: f64,
    /// Minibatch steps per round. Ours: 8 (see the type's documentation).
    pub round_steps: u32,
    /// Probability of a round when |r − 0.5| > ε1 ("update with small probability"). Ours: 0.1,
    /// so a badly unbalanced buffer still gets a round every 10 episodes on average.
    pub rare_probability: f64,
    /// Rounds when |r − 0.5| < ε2 ("update multiple times"). Ours: 3.
    pub several_rounds: u32,
    /// No learning until the buffer holds this many experiences. Ours: 1000 (about 16
    /// episodes), so the first minibatches do not repeat a handful of episodes over and over.
    pub min_buffer: u32,
    /// Ours, standard deep Q: minibatch steps per action, replacing the paper's
    /// ratio-dependent rounds. After each episode (once the buffer holds `min_buffer`), it
    /// runs `⌊A₁·s⌋ − ⌊A₀·s⌋` steps, A₀ and A₁ the run's actions before and after the
    /// episode, so over a run exactly `s` steps an action (Mnih et al.: 0.25, one per 4). 0
    /// (the paper): the update rule above.
    pub steps_per_action: f64,
    /// Ours, beyond the paper (issue 43): from episode `late_steps_after + 1` on, the
    /// episodes run `late_steps_per_action` minibatch steps an action instead (the same
    /// count, `⌊A₁·s⌋ − ⌊A₀·s⌋`, with s this rate; see [`UpdateConfig::steps_per_action_at`]).
    /// Why: a learning rate falling from episode 1,500 on made a run worse, with a target
    /// network behind at every checkpoint, as if the runs learn too little by 4,000 episodes
    /// (docs/experiments/rl.md); more steps an action from an episode on is that question's
    /// other half, and a run saved at that episode can fork into it (`train --fork`).
    /// Measured (0.5 from episode 1,501 on the eightfold-rate recipe, seed 7, 1,500 scenes
    /// with 2 obstacles): 76.6 % against 79.9 %, ahead at 2,000–3,000 episodes and behind at
    /// 4,000, with 93 collisions against 269 and 249 timeouts against 26; no recipe uses it. In
    /// [0, 64]; 0 (the default): off, and both fields are left out of serialised configs.
    #[serde(skip_serializing_if = "crate::sim::reward::is_zero")]
    pub late_steps_per_action: f64,
    /// The last episode paced by `steps_per_action` (or the update rule) when
    /// `late_steps_per_action` is on. Ours: 0.
    #[serde(skip_serializing_if = "crate::sim::reward::is_zero")]
    pub late_steps_after: u32,
}

impl UpdateConfig {
    /// The minibatch steps an action of episode `k` (1-based): `late_steps_per_action` when it
    /// is on and `k > late_steps_after`, else `steps_per_action` (0: the paper's update rule).
    pub fn steps_per_action_at(&self, k: u32) -> f64 {
        if self.late_steps_per_action > 0.0 && k > self.late_steps_after {
            self.late_steps_per_action
        } else {
            self.steps_per_action
        }
    }
}

/// The replay buffer and its storing policy (Sec. IV-D.1; see [`crate::dqn::replay`]).
///
/// With buffer control, each experience of a finished episode is stored with probability
/// P_store(episode succeeded?, r), r the buffer's success ratio before the episode:
/// r < `low_ratio`: successes with 1, failures with `minority_keep`;
/// r > `high_ratio`: failures with 1, successes with `minority_keep`; otherwise all kept.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ReplayConfig {
    /// Capacity |D| in experiences; when full, the oldest is displaced. Table I: 200,000.
    pub capacity: u32,
    /// Below this success ratio, successes are favoured. Sec. IV-D.1: "e.g. less than 30%".
    pub low_ratio: f64,
    /// Above this success ratio, failures are favoured. Sec. IV-D.1: "more than 70%".
    pub high_ratio: f64,
    /// Storing probability of the over-represented kind while the ratio is outside
    /// [`low_ratio`, `high_ratio`]. Ours: 0.25. If a fraction s of the incoming experiences
    /// comes from successful episodes, keeping failures with probability p lifts the buffer's
    /// share to s / (s + p·(1 − s)); this reaches the band's 30 % edge for s = 10 % when
    /// p ≤ 0.26, so 0.25 lifts a 10 % share into the band while discarding as few experiences as
    /// that allows. (Once inside the band everything is kept again, so the ratio is held at the
    /// edge: 29.4 % measured in `tests/dqn_replay.rs`, against 10.4 % storing everything.)
    pub minority_keep: f64,
    /// Ours, beyond the paper (issue 43): the share of each minibatch drawn from the stored
    /// terminal failures (the experiences that end an episode in a collision or with the tool
    /// or object off the table, and, with n-step returns, the n before; timeouts too where
    /// they are terminal), the rest uniformly as before; `round(share · batch_size)` of the
    /// batch, from episode `failure_share_after + 1` on (while the buffer holds none, those
    /// draws are uniform too). Why: the greedy policies of the reinforcement-learning recipes
    /// value the action that collides as they value the safe ones beside it (+2.7 against its
    /// reward of −0.9), and collisions end only 0.2 % of the stored experiences, so a
    /// minibatch of 32 holds one about every 10–15 steps (docs/experiments/rl.md). Measured
    /// (an eighth from episode 1,501 on the eightfold-rate recipe, seed 7, 1,500 scenes with 2
    /// obstacles): the collisions went (19 against 269) and two-action stalls took their place
    /// (468 timeouts against 26), 67.4 % against 79.9 %, so no recipe uses it. In [0, 1];
    /// 0 (the default, the paper: uniform minibatches): the fields are left out of serialised
    /// configs.
    #[serde(skip_serializing_if = "crate::sim::reward::is_zero")]
    pub failure_share: f64,
    /// The episode after which `failure_share` acts (0: from the first), so that a run can
    /// fork (`train --fork`) from a run without it saved at that episode. In 0..=10000000.
    #[serde(skip_serializing_if = "crate::sim::reward::is_zero")]
    pub failure_share_after: u32,
    /// Ours, beyond the paper (issue 43): prioritized experience replay (Schaul et al., ICLR
    /// 2016, proportional; [`crate::dqn::priority`]): minibatches draw slot `i` with
    /// probability `p_i / Σ p`, `p_i = (|δ_i| + priority_epsilon)^α` after its last draw (a new
    /// experience gets the largest priority so far), and weigh each loss by the
    /// importance-sampling weight `(N·P(i))^(−β)` over the minibatch's largest. This is α, in
    /// [0, 1] (Schaul: 0.6); 0 (the default, the paper): uniform minibatches, and the
    /// `priority_*` fields are left out of serialised configs. Why: collisions end about 0.2 %
    /// of the stored experiences and the greedy policies do not see them coming, while drawing
    /// them more often without a correction (`failure_share`) made the policy stall instead
    /// (docs/experiments/rl.md). Not with `failure_share`. Measured (α = 0.6, β from 0.4, from
    /// episode 1,501 on the eightfold-rate recipe, seed 7, 1,500 scenes with 2 obstacles):
    /// ahead at 2,000-2,500 episodes, then stalls took the collisions' place (416 timeouts
    /// against 26), 65.6 % against 79.9 %, so no recipe uses it.
    #[serde(skip_serializing_if = "crate::sim::reward::is_zero")]
    pub priority_exponent: f64,
    /// β at the start of prioritized replay, in [0, 1] (Schaul: 0.4); it rises linearly to 1
    /// over `priority_anneal` episodes.
    #[serde(skip_serializing_if = "crate::sim::reward::is_zero")]
    pub priority_correction: f64,
    /// Episodes over which β rises from `priority_correction` to 1 (0: it stays at
    /// `priority_correction`). A count, not the run's end, so that extending a run with
    /// `--resume --episodes` changes no episode already planned. In 0..=10000000.
    #[serde(skip_serializing_if = "crate::sim::reward::is_zero")]
    pub priority_anneal: u32,
    /// ε added to `|δ|`, so that no experience has priority 0: in (0, 1] with prioritized
    /// replay on.
    #[serde(skip_serializing_if = "crate::sim::reward::is_zero")]
    pub priority_epsilon: f64,
    /// The episode after which prioritized replay acts (0: from the first), so that a run can
    /// fork (`train --fork`) from a run without it saved at that episode: its priorities
    /// start then, every experience held at priority 1. In 0..=10000000.
    #[serde(skip_serializing_if = "crate::sim::reward::is_zero")]
    pub priority_after: u32,
}

impl ReplayConfig {
    /// Prioritized replay in episode `k` (1-based): `Some((α, β))` after episode
    /// `priority_after` when `priority_exponent > 0`, β rising linearly from
    /// `priority_correction` to 1 over `priority_anneal` episodes; else `None` (uniform).
    pub fn priority_at(&self, k: u32) -> Option<(f64, f64)> {
        if self.priority_exponent <= 0.0 || k <= self.priority_after {
            return None;
        }
        let b0 = self.priority_correction;
        let beta = if self.priority_anneal == 0 {
            b0
        } else {
            let t = f64::from(k - self.priority_after) / f64::from(self.priority_anneal);
            b0 + (1.0 - b0) * t.min(1.0)
        };
        Some((self.priority_exponent, beta))
    }

    /// The experiences of each minibatch of `batch` drawn from the terminal failures in
    /// episode `k` (1-based): `round(failure_share · batch)` after episode
    /// `failure_share_after`, else 0.
    pub fn failures_per_batch(&self, k: u32, batch: u32) -> usize {
        if self.failure_share > 0.0 && k > self.failure_share_after {
            (self.failure_share * f64::from(batch)).round() as usize
        } else {
            0
        }
    }
}

/// The informed action sampler (Sec. IV-C; see [`crate::dqn::sampler`]).
///
/// How the defaults were chosen (ours; the paper gives no values): by measurement on the
/// kinematic probe scenes ([`crate::dqn::probe`]; `cargo bench --bench sampler_sweep`), 4000
/// pure-exploration episodes per setting on the same scenes, over σ ∈ {2, 2.5, 3, 3.5, 4, 5} cm,
/// α ∈ {−4, −2, −1, 0, 1, 2, 4}, β ∈ {100, 300, 1000, 2000, 3000} cm. We took the setting with the
/// fewest collisions among those that still move straight into an obstacle with probability
/// ≥ 1 % when the tool touches it (front and side), so that exploration "does not preclude"
/// any experience (Sec. IV-C): σ = 4, α = −2, β = 2000 collide in 1.35 % of the episodes,
/// uniform sampling in 55.6 %. The probe counts only the tool running into obstacles; these
/// values are to be re-measured with [`crate::dqn::sampler::measure_collisions`] on the
/// simulator.
///
/// On the sign of α: positive α makes the skew-normal factor steep on the tool's side (y < μ_y),
/// which is how the paper words it, but with the factor centred on the obstacle a steep flank is
/// also a short one, and it lies inside the obstacle's footprint: with α = 4 the potential is
/// invisible from 3 cm in front, and every α > 0 measured worse (≥ 19.5 % collisions) than
/// the best α ≤ 0. α = −2 puts the long flank in front of the obstacle, so the tool feels it
/// earlier from the front than from behind, which is the paper's stated aim ("stronger emphasis
/// on avoiding collisions" before the obstacle).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SamplerConfig {
    /// σ of both factors of each obstacle potential, cm. Ours: 4 (measured; see above).
    pub sigma: f64,
    /// Shape α of the skew-normal factor along Y; positive makes it steep for y < μ_y (the
    /// tool's side), negative makes it reach further out on that side. Ours: −2 (measured).
    pub skew: f64,
    /// Gain β of the softmax P(a | p) ∝ exp(−β·Δ(a, p)), cm. The paper writes no gain (β = 1),
    /// but U is a density in cm⁻², so with σ = 4 cm |Δ| never exceeds 3.1·10⁻³ cm⁻¹ and exp(−Δ)
    /// is uniform to within 0.7 %. Ours: 2000 (measured).
    pub beta: f64,
}

/// Evaluation during training (Sec. V-E.2).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct EvalConfig {
    /// Evaluate the greedy policy after every this many episodes; 0 disables. Sec. V-E.2: 1000.
    pub every: u32,
    /// Number of fixed evaluation scenes. Sec. V-E.2: 300.
    pub scenes: u32,
    /// Seed of the evaluation scene set. Evaluation scene seeds have their top bit set and
    /// training scene seeds have it clear, so the two sets are disjoint for every run seed (see
    /// [`crate::task::seeds`]). Ours: 0, and independent of the run seed, so every run and every
    /// ablation is evaluated on the same 300 scenes.
    pub seed: u64,
}

impl Default for TrainConfig {
    fn default() -> Self {
        TrainConfig {
            seed: 7,
            episodes: 10_000,
            buffer_control: true,
            informed_exploration: true,
            task: TaskConfig::default(),
            learning: LearningConfig::default(),
            schedule: ScheduleConfig::default(),
            update: UpdateConfig::default(),
            replay: ReplayConfig::default(),
            sampler: SamplerConfig::default(),
            eval: EvalConfig::default(),
            demonstrations: DemoConfig::default(),
            scenes: ScenesConfig::default(),
            her: HerConfig::default(),
            augment: AugmentConfig::default(),
            network: NetworkConfig::default(),
        }
    }
}

/// Episodes of [`TrainConfig::rl_recipe`].
pub const RL_RECIPE_EPISODES: u32 = 8_000;

impl TrainConfig {
    /// Ours (issue 43): the best reinforcement-learning recipe here, `train --method rl`.
    /// Table I's defaults with these changes, each measured in docs/experiments/rl.md:
    /// no buffer control (every experience stored, one minibatch step per 4 actions), the
    /// top-down camera, acting with the primary network, the Huber loss, Double DQN, 3-step
    /// returns, timeouts bootstrapped, γ = 0.95, the learning rate raised from 1e-4 to 8e-4
    /// after episode 1,500, an exploration schedule to P_exploit 0.9 by episode 2,000, half the
    /// episodes on near scenes and half on test-generator scenes of training seeds, hindsight
    /// relabelling of half of each minibatch ("future"), and minibatches mirrored with
    /// probability 0.5 and shifted by up to 4 pixels; [`RL_RECIPE_EPISODES`] episodes and a
    /// running mean of the weights saved beside each checkpoint. The same values as the
    /// committed `experiments/rl/recipe-a-her-aug-testbase-lrrise8-gamma95/config.toml` (with
    /// its `episodes` this budget; a test checks it).
    pub fn rl_recipe(seed: u64) -> TrainConfig {
        let mut c = TrainConfig {
            seed,
            episodes: RL_RECIPE_EPISODES,
            buffer_control: false,
            ..TrainConfig::default()
        };
        c.task.camera = crate::pixels::CameraView::TopDown;
        let l = &mut c.learning;
        l.gamma = 0.95;
        l.exploit_network = ExploitNetwork::Primary;
        l.loss = crate::dqn::TdLoss::Huber;
        l.double_dqn = true;
        l.n_step = 3;
        l.timeout_bootstrap = true;
        l.average_tau = 1e-4;
        l.lr_decay = 1;
        l.lr_decay_after = 1500;
        l.final_learning_rate = 8e-4;
        c.schedule = ScheduleConfig {
            k1: 100,
            k2: 2000,
            epsilon_floor: 0.1,
        };
        c.update.steps_per_action = 0.25;
        c.eval.every = 500;
        c.eval.scenes = 100;
        c.scenes.near_share = 0.5;
        c.scenes.base = Distribution::Test;
        c.her = HerConfig {
            ratio: 0.5,
            strategy: HerStrategy::Future,
        };
        c.augment = AugmentConfig {
            mirror: 0.5,
            shift: 4,
        };
        c
    }

    /// `self` with the fields `train --fork` may change taken from `new`: `[scenes]`,
    /// `episodes`, the learning-rate decay (`learning.lr_decay`, `lr_decay_after`,
    /// `final_learning_rate`) and its second change (`lr_fall`, `lr_fall_after`, `lr_fall_to`),
    /// the repeat-avoiding greedy steps
    /// (`learning.exploit_avoid_repeats`, `exploit_avoid_repeats_after`), the minibatches'
    /// share of terminal failures (`replay.failure_share`, `failure_share_after`), prioritized
    /// replay (`replay.priority_exponent` and the `priority_*` fields beside it) and the late
    /// minibatch steps an action
    /// (`update.late_steps_per_action`, `late_steps_after`). A fork of a run with config `self`
    /// into `new` is allowed only when this equals `new` (and no episode already played changes
    /// under `new`: [`crate::dqn::train::Trainer::fork_into`]).
    pub fn with_fork_fields_of(&self, new: &TrainConfig) -> TrainConfig {
        let mut c = self.clone();
        c.scenes = new.scenes.clone();
        c.episodes = new.episodes;
        c.learning.lr_decay = new.learning.lr_decay;
        c.learning.lr_decay_after = new.learning.lr_decay_after;
        c.learning.final_learning_rate = new.learning.final_learning_rate;
        c.learning.lr_fall = new.learning.lr_fall;
        c.learning.lr_fall_after = new.learning.lr_fall_after;
        c.learning.lr_fall_to = new.learning.lr_fall_to;
        c.learning.exploit_avoid_repeats = new.learning.exploit_avoid_repeats;
        c.learning.exploit_avoid_repeats_after = new.learning.exploit_avoid_repeats_after;
        c.update.late_steps_per_action = new.update.late_steps_per_action;
        c.update.late_steps_after = new.update.late_steps_after;
        c.replay.failure_share = new.replay.failure_share;
        c.replay.failure_share_after = new.replay.failure_share_after;
        c.replay.priority_exponent = new.replay.priority_exponent;
        c.replay.priority_correction = new.replay.priority_correction;
        c.replay.priority_anneal = new.replay.priority_anneal;
        c.replay.priority_epsilon = new.replay.priority_epsilon;
        c.replay.priority_after = new.replay.priority_after;
        c
    }
}

impl Default for LearningConfig {
    fn default() -> Self {
        LearningConfig {
            learning_rate: 1e-4,
            adam_beta1: 0.9,
            adam_beta2: 0.999,
            adam_epsilon: 1e-8,
            gamma: 0.99,
            batch_size: 32,
            target_tau: 0.001,
            exploit_network: ExploitNetwork::Target,
            exploit_avoid_repeats: false,
            exploit_avoid_repeats_after: 0,
            loss: crate::dqn::TdLoss::Squared,
            double_dqn: false,
            n_step: 1,
            timeout_bootstrap: false,
            target_update_every: 0,
            average_tau: 0.0,
            lr_decay: 0,
            lr_decay_after: 0,
            final_learning_rate: 0.0,
            lr_fall: 0,
            lr_fall_after: 0,
            lr_fall_to: 0.0,
            advantage_learning: 0.0,
        }
    }
}

impl Default for ScheduleConfig {
    fn default() -> Self {
        ScheduleConfig {
            k1: 200,
            k2: 5000,
            epsilon_floor: 0.0,
        }
    }
}

impl Default for UpdateConfig {
    fn default() -> Self {
        UpdateConfig {
            epsilon1: 0.4,
            epsilon2: 0.1,
            round_steps: 8,
            rare_probability: 0.1,
            several_rounds: 3,
            min_buffer: 1000,
            steps_per_action: 0.0,
            late_steps_per_action: 0.0,
            late_steps_after: 0,
        }
    }
}

impl Default for ReplayConfig {
    fn default() -> Self {
        ReplayConfig {
            capacity: 200_000,
            low_ratio: 0.3,
            high_ratio: 0.7,
            minority_keep: 0.25,
            failure_share: 0.0,
            failure_share_after: 0,
            priority_exponent: 0.0,
            priority_correction: 0.0,
            priority_anneal: 0,
            priority_epsilon: 0.0,
            priority_after: 0,
        }
    }
}

impl Default for SamplerConfig {
    fn default() -> Self {
        SamplerConfig {
            sigma: 4.0,
            skew: -2.0,
            beta: 2000.0,
        }
    }
}

impl Default for EvalConfig {
    fn default() -> Self {
        EvalConfig {
            every: 1000,
            scenes: 300,
            seed: 0,
        }
    }
}

impl ConfigFile for TrainConfig {
    /// Checks every section in turn (each section's checks in its own method below); the
    /// error names the first bad field.
    fn validate(&self) -> Result<(), ConfigError> {
        check("episodes", self.episodes, self.episodes >= 1, ">= 1")?;
        check_task(&self.task)?;
        self.learning.validate()?;
        self.schedule.validate()?;
        self.replay.validate()?;
        self.update.validate(&self.replay)?;
        self.sampler.validate()?;
        self.demonstrations.validate(self.episodes)?;
        self.eval.validate()?;
        self.scenes.validate()?;
        self.her.validate()?;
        self.augment.validate()?;
        self.network.validate()?;
        Ok(())
    }
}

/// The `task` section's checks.
fn check_task(t: &TaskConfig) -> Result<(), ConfigError> {
    check("task.max_steps", t.max_steps, t.max_steps >= 1, ">= 1")?;
    check(
        "task.step_cm",
        t.step_cm,
        finite_in(t.step_cm, 0.0, 10.0),
        "in (0, 10] cm",
    )?;
    for (i, w) in t.reward_weights.iter().enumerate() {
        let names = [
            "task.reward_weights[0]",
            "task.reward_weights[1]",
            "task.reward_weights[2]",
        ];
        check(names[i], w, w.is_finite() && *w >= 0.0, "finite and >= 0")?;
    }
    check(
        "task.step_penalty",
        t.step_penalty,
        (0.0..=1.0).contains(&t.step_penalty),
        "in [0, 1]",
    )?;
    Ok(())
}

impl LearningConfig {
    /// The `learning` section's checks.
    fn validate(&self) -> Result<(), ConfigError> {
        let l = self;
        check(
            "learning.n_step",
            l.n_step,
            (1..=MAX_N_STEP).contains(&l.n_step),
            "in 1..=16",
        )?;
        check(
            "learning.target_update_every",
            l.target_update_every,
            l.target_update_every <= 10_000_000,
            "in 0..=10000000",
        )?;
        check(
            "learning.learning_rate",
            l.learning_rate,
            finite_in(l.learning_rate, 0.0, 1.0),
            "in (0, 1]",
        )?;
        check(
            "learning.adam_beta1",
            l.adam_beta1,
            (0.0..1.0).contains(&l.adam_beta1),
            "in [0, 1)",
        )?;
        check(
            "learning.adam_beta2",
            l.adam_beta2,
            (0.0..1.0).contains(&l.adam_beta2),
            "in [0, 1)",
        )?;
        check(
            "learning.adam_epsilon",
            l.adam_epsilon,
            finite_in(l.adam_epsilon, 0.0, 1.0),
            "in (0, 1]",
        )?;
        check(
            "learning.gamma",
            l.gamma,
            (0.0..1.0).contains(&l.gamma),
            "in [0, 1)",
        )?;
        check(
            "learning.batch_size",
            l.batch_size,
            (1..=4096).contains(&l.batch_size),
            "in 1..=4096",
        )?;
        check(
            "learning.target_tau",
            l.target_tau,
            finite_in(l.target_tau, 0.0, 1.0),
            "in (0, 1]",
        )?;
        check(
            "learning.advantage_learning",
            l.advantage_learning,
            (0.0..1.0).contains(&l.advantage_learning),
            "in [0, 1)",
        )?;
        check(
            "learning.average_tau",
            l.average_tau,
            (0.0..=1.0).contains(&l.average_tau),
            "in [0, 1]",
        )?;
        check(
            "learning.lr_decay",
            l.lr_decay,
            l.lr_decay <= 10_000_000,
            "in 0..=10000000",
        )?;
        check(
            "learning.exploit_avoid_repeats_after",
            l.exploit_avoid_repeats_after,
            l.exploit_avoid_repeats_after <= 10_000_000,
            "in 0..=10000000",
        )?;
        check(
            "learning.lr_decay_after",
            l.lr_decay_after,
            l.lr_decay_after <= 10_000_000,
            "in 0..=10000000",
        )?;
        check(
            "learning.final_learning_rate",
            l.final_learning_rate,
            (0.0..=1.0).contains(&l.final_learning_rate),
            "in [0, 1]",
        )?;
        check(
            "learning.lr_fall",
            l.lr_fall,
            l.lr_fall <= 10_000_000,
            "in 0..=10000000",
        )?;
        check(
            "learning.lr_fall_after",
            l.lr_fall_after,
            l.lr_fall_after <= 10_000_000,
            "in 0..=10000000",
        )?;
        check(
            "learning.lr_fall_to",
            l.lr_fall_to,
            (0.0..=1.0).contains(&l.lr_fall_to),
            "in [0, 1]",
        )?;
        Ok(())
    }
}

impl ScheduleConfig {
    /// The `schedule` section's checks.
    fn validate(&self) -> Result<(), ConfigError> {
        check(
            "schedule.epsilon_floor",
            self.epsilon_floor,
            (0.0..=1.0).contains(&self.epsilon_floor),
            "in [0, 1]",
        )?;
        check("schedule.k2", self.k2, self.k2 > self.k1, "> schedule.k1")?;
        Ok(())
    }
}

impl UpdateConfig {
    /// The `update` section's checks (`min_buffer` against the replay capacity).
    fn validate(&self, r: &ReplayConfig) -> Result<(), ConfigError> {
        let u = self;
        check(
            "update.steps_per_action",
            u.steps_per_action,
            (0.0..=64.0).contains(&u.steps_per_action),
            "in [0, 64]",
        )?;
        check(
            "update.late_steps_per_action",
            u.late_steps_per_action,
            (0.0..=64.0).contains(&u.late_steps_per_action),
            "in [0, 64]",
        )?;
        check(
            "update.late_steps_after",
            u.late_steps_after,
            u.late_steps_after <= 10_000_000,
            "in 0..=10000000",
        )?;
        check(
            "update.epsilon1",
            u.epsilon1,
            u.epsilon1 > 0.0 && u.epsilon1 <= 0.5,
            "in (0, 0.5]",
        )?;
        check(
            "update.epsilon2",
            u.epsilon2,
            u.epsilon2 >= 0.0 && u.epsilon2 < u.epsilon1,
            "in [0, update.epsilon1)",
        )?;
        check(
            "update.round_steps",
            u.round_steps,
            u.round_steps >= 1,
            ">= 1",
        )?;
        check(
            "update.rare_probability",
            u.rare_probability,
            (0.0..=1.0).contains(&u.rare_probability),
            "in [0, 1]",
        )?;
        check(
            "update.several_rounds",
            u.several_rounds,
            (1..=100).contains(&u.several_rounds),
            "in 1..=100",
        )?;
        check(
            "update.min_buffer",
            u.min_buffer,
            u.min_buffer <= r.capacity,
            "<= replay.capacity",
        )?;
        Ok(())
    }
}

impl ReplayConfig {
    /// The `replay` section's checks.
    fn validate(&self) -> Result<(), ConfigError> {
        let r = self;
        check(
            "replay.capacity",
            r.capacity,
            (1..=10_000_000).contains(&r.capacity),
            "in 1..=10000000",
        )?;
        check(
            "replay.low_ratio",
            r.low_ratio,
            (0.0..=0.5).contains(&r.low_ratio),
            "in [0, 0.5]",
        )?;
        check(
            "replay.high_ratio",
            r.high_ratio,
            (0.5..=1.0).contains(&r.high_ratio),
            "in [0.5, 1]",
        )?;
        check(
            "replay.minority_keep",
            r.minority_keep,
            r.minority_keep > 0.0 && r.minority_keep <= 1.0,
            "in (0, 1]",
        )?;
        check(
            "replay.failure_share",
            r.failure_share,
            (0.0..=1.0).contains(&r.failure_share),
            "in [0, 1]",
        )?;
        check(
            "replay.failure_share_after",
            r.failure_share_after,
            r.failure_share_after <= 10_000_000,
            "in 0..=10000000",
        )?;
        check(
            "replay.priority_exponent",
            r.priority_exponent,
            (0.0..=1.0).contains(&r.priority_exponent),
            "in [0, 1]",
        )?;
        check(
            "replay.priority_exponent",
            r.priority_exponent,
            r.priority_exponent == 0.0 || r.failure_share == 0.0,
            "0 while replay.failure_share is on",
        )?;
        check(
            "replay.priority_correction",
            r.priority_correction,
            (0.0..=1.0).contains(&r.priority_correction),
            "in [0, 1]",
        )?;
        check(
            "replay.priority_anneal",
            r.priority_anneal,
            r.priority_anneal <= 10_000_000,
            "in 0..=10000000",
        )?;
        let on = r.priority_exponent > 0.0;
        check(
            "replay.priority_epsilon",
            r.priority_epsilon,
            (0.0..=1.0).contains(&r.priority_epsilon) && (!on || r.priority_epsilon > 0.0),
            if on {
                "in (0, 1] with replay.priority_exponent on"
            } else {
                "in [0, 1]"
            },
        )?;
        check(
            "replay.priority_after",
            r.priority_after,
            r.priority_after <= 10_000_000,
            "in 0..=10000000",
        )?;
        Ok(())
    }
}

impl SamplerConfig {
    /// The `sampler` section's checks.
    fn validate(&self) -> Result<(), ConfigError> {
        let s = self;
        check(
            "sampler.sigma",
            s.sigma,
            finite_in(s.sigma, 0.0, 100.0),
            "in (0, 100] cm",
        )?;
        check(
            "sampler.skew",
            s.skew,
            s.skew.is_finite() && s.skew.abs() <= 100.0,
            "in [-100, 100]",
        )?;
        check(
            "sampler.beta",
            s.beta,
            s.beta.is_finite() && (0.0..=1e6).contains(&s.beta),
            "in [0, 1e6]",
        )?;
        Ok(())
    }
}

impl DemoConfig {
    /// The `demonstrations` section's checks (`pretrain_episodes` against the run's episodes).
    fn validate(&self, episodes: u32) -> Result<(), ConfigError> {
        let d = self;
        check(
            "demonstrations.probability",
            d.probability,
            (0.0..=1.0).contains(&d.probability),
            "in [0, 1]",
        )?;
        check(
            "demonstrations.planner_budget",
            d.planner_budget,
            (1..=1_000_000).contains(&d.planner_budget),
            "in 1..=1000000",
        )?;
        check(
            "demonstrations.margin",
            d.margin,
            d.margin.is_finite() && (0.0..=100.0).contains(&d.margin),
            "in [0, 100]",
        )?;
        check(
            "demonstrations.margin_weight",
            d.margin_weight,
            d.margin_weight.is_finite() && (0.0..=100.0).contains(&d.margin_weight),
            "in [0, 100]",
        )?;
        check(
            "demonstrations.agent_share",
            d.agent_share,
            (0.0..=1.0).contains(&d.agent_share),
            "in [0, 1]",
        )?;
        check(
            "demonstrations.pretrain_episodes",
            d.pretrain_episodes,
            d.pretrain_episodes <= episodes,
            "in 0..=episodes",
        )?;
        check(
            "demonstrations.pretrain_steps",
            d.pretrain_steps,
            d.pretrain_steps <= 10_000_000,
            "in 0..=10000000",
        )?;
        Ok(())
    }
}

impl EvalConfig {
    /// The `eval` section's checks.
    fn validate(&self) -> Result<(), ConfigError> {
        check("eval.scenes", self.scenes, self.scenes >= 1, ">= 1")?;
        Ok(())
    }
}

impl ScenesConfig {
    /// The `scenes` section's checks.
    fn validate(&self) -> Result<(), ConfigError> {
        check(
            "scenes.near_share",
            self.near_share,
            (0.0..=1.0).contains(&self.near_share),
            "in [0, 1]",
        )?;
        let [lo, hi] = self.near_distance;
        check(
            "scenes.near_distance",
            format!("[{lo}, {hi}]"),
            finite_in(lo, 0.0, 40.0) && finite_in(hi, 0.0, 40.0) && lo <= hi,
            "[lo, hi] with 0 < lo <= hi <= 40 cm",
        )?;
        check(
            "scenes.base",
            format!("{:?}", self.base).to_lowercase(),
            self.base != Distribution::Near,
            "\"train\" or \"test\" (near scenes come from near_share)",
        )?;
        check(
            "scenes.train_share",
            self.train_share,
            (0.0..=1.0).contains(&self.train_share)
                && (self.train_share == 0.0 || self.base == Distribution::Test),
            "in [0, 1], and above 0 only with base = \"test\"",
        )?;
        Ok(())
    }
}
