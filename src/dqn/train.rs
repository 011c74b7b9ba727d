//! The training loop: the paper's Algorithm 1, top to bottom.
//!
//! ```text
//! 1  initialise primary and target networks θᵖ = θᵗ          Trainer::new
//! 2  initialise the experience buffer D                      Trainer::new
//! 3  for episode k = 1, 2, …, K                               Trainer::run_episode
//! 4    for t = 1, 2, … until termination
//! 5-9    exploit (argmax Q) with probability P_exploit, else sample an exploration action
//! 10-11  execute a_t, get e_t = (x_t, a_t, r_t, x_{t+1})
//! 13   update D according to the storing policy               (Sec. IV-D.1)
//! 14   sample experiences uniformly from D
//! 15   update θᵖ and θᵗ according to the update policy        (Sec. IV-D.2)
//! ```
//!
//! Everything random comes from one stream per consumer ([`seeds`]), the scene of episode k
//! from [`seeds::train_scene_seed`], and all parallel work (batch rendering, the network's
//! kernels, evaluation over scenes) is split over independent outputs, so a run is a pure
//! function of its config and seed, whatever the number of threads. The whole state after an
//! episode is saved by [`Trainer::save_state`]: restoring it continues the run bit for bit.

use std::io::{Read, Write};
use std::path::Path;
use std::time::{Duration, Instant};

use rand::{Rng, RngExt};
use rand_pcg::Pcg64;
use serde::{Deserialize, Serialize};

use crate::dqn::augment::Augmentation;
use crate::dqn::config::{ConfigFile, ExploitNetwork, TrainConfig};
use crate::dqn::her::{self, EpisodeTrack, RelabelRule, Relabelled, TargetStats};
use crate::dqn::metrics::EpisodeRow;
use crate::dqn::priority::{Priorities, importance_weights, priority_of};
use crate::dqn::replay::{Experience, ReplayBuffer, ReplayError, StoringRule, n_step_returns};
use crate::dqn::sampler::ExplorationSampler;
use crate::dqn::schedule::{ExploitSchedule, UpdateRule};
use crate::dqn::step::{Batch, StepBuffers, StepConfig, StepExtras, train_step_with};
use crate::eval::{RepeatMemory, outcome_name};
use crate::nn::{Adam, AdamConfig, Arch, QNet, argmax, soft_update};
use crate::pixels::{BatchObserver, Observer};
use crate::sim::generate::{self, GenConfig};
use crate::sim::{Action, Env, EnvConfig, NUM_ACTIONS, SceneError, SimState};
use crate::task::decimal_f64;
use crate::task::seeds::{self, RngState, Stream};

/// Why training could not go on.
#[derive(Debug, thiserror::Error)]
pub enum TrainError {
    #[error("network: {0}")]
    Arch(String),
    #[error("scene: {0}")]
    Scene(#[from] SceneError),
    #[error("replay buffer: {0}")]
    Replay(#[from] ReplayError),
    #[error("training state {path}: {reason}")]
    State { path: String, reason: String },
    #[error("training state {path}: {source}")]
    Io {
        path: String,
        source: std::io::Error,
    },
    /// `Trainer::fork_into` refused the new config.
    #[error("fork: {0}")]
    Fork(String),
}

/// The simulator's settings for a training config: Table I's episode limit, step length and
/// reward weights; the rest (ε_suc = 2 cm, ε_fail = 0.5 cm, physics) are the simulator's defaults.
pub fn env_config(config: &TrainConfig) -> EnvConfig {
    config.task.env_config()
}

/// The scene generator's settings of a run: the task's, with the near distribution's range
/// from `scenes.near_distance`.
fn scene_generator(config: &TrainConfig) -> GenConfig {
    GenConfig {
        near_distance: config.scenes.near_distance,
        ..env_config(config).scenes
    }
}

/// The scene of training episode `k` (1-based) of a run with `config`: the training
/// distribution's scene of its seed, or (ours, `scenes.near_share`) the near distribution's,
/// or (ours, `scenes.base = "test"`) the test generator's instead of the training one, of
/// which (ours, `scenes.train_share`, after episode `train_after`) a share plays the training
/// one again. Each coin is looked at only when its share is positive, so with the defaults
/// the scene is the paper's. A pure function of the config and `k`.
pub fn episode_scene(config: &TrainConfig, scene_gen: &GenConfig, k: u32) -> crate::sim::Scene {
    let seed = seeds::train_scene_seed(config.seed, u64::from(k));
    let scenes = &config.scenes;
    let p = scenes.near_probability(k);
    let distribution = if p > 0.0 && seeds::scene_mix_coin(config.seed, u64::from(k)) < p {
        generate::Distribution::Near
    } else if scenes.train_share > 0.0
        && k > scenes.train_after
        && seeds::scene_base_coin(config.seed, u64::from(k)) < scenes.train_share
    {
        generate::Distribution::Train
    } else {
        scenes.base
    };
    generate::try_scene(distribution, seed, scene_gen.train_obstacles, scene_gen)
        .unwrap_or_else(|e| panic!("{e}"))
}

/// The random streams of a run, one per consumer (see [`seeds`]).
struct Streams {
    exploit: Pcg64,
    explore: Pcg64,
    store: Pcg64,
    sample: Pcg64,
    update: Pcg64,
    demo: Pcg64,
    /// Ours, hindsight relabelling (`her`); drawn only when it is on.
    her: Pcg64,
    /// Ours, minibatch augmentation (`augment`); drawn only when it is on.
    augment: Pcg64,
}

/// Where the wall time of training went, seconds.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct TimeSplit {
    /// Physics steps and scene generation.
    pub simulation: f64,
    /// Rendering observations (acting and replayed minibatches).
    pub rendering: f64,
    /// Network forward passes to choose actions.
    pub acting: f64,
    /// Minibatch learning steps (forward, backward, Adam, soft update).
    pub learning: f64,
    /// Evaluations during training.
    pub evaluation: f64,
    /// Planning demonstrations (0 unless demonstrations are on).
    #[serde(default)]
    pub planning: f64,
}

/// Counters of a run (part of the training state, and as reproducible as the rest of it).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct Counters {
    /// Episodes finished.
    pub episodes: u32,
    /// Actions executed.
    pub actions: u64,
    /// Minibatch learning steps.
    pub learning_steps: u64,
    /// Evaluations run (rows of `eval.csv`).
    pub evaluations: u32,
}

/// Wall-clock accounting of a run: kept apart from the training state, which must be the same
/// bytes on every machine, and saved next to it (`timing.json`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Timing {
    /// Wall time of the run so far, seconds (over all sessions of a resumed run).
    pub wall_time_s: f64,
    /// Where it went.
    pub split: TimeSplit,
}

/// Wall time of one episode's parts, added to [`TimeSplit`] at its end.
#[derive(Default)]
struct EpisodeClock {
    sim: Duration,
    render: Duration,
    act: Duration,
}

/// Ours: a planner demonstration in progress (see `DemoConfig`).
struct Demonstration {
    /// The planner's remaining actions.
    plan: std::vec::IntoIter<Action>,
    /// DAgger's labels of the agent's off-plan steps, stored with the episode.
    labels: Vec<Experience>,
    /// The agent took the last step.
    agent_turn: bool,
}

/// Who chose a step of a demonstration.
enum DemoStep {
    /// The agent's greedy action (`agent_share`).
    Agent(Action),
    /// The planner's.
    Planned(Action),
    /// Neither: no demonstration, or its plan is used up; Algorithm 1 chooses.
    None,
}

/// Everything the loop holds between episodes.
pub struct Trainer {
    config: TrainConfig,
    arch: Arch,
    scene_gen: GenConfig,
    env: Env,
    /// The agent's eye: the camera over the table, one observation at a time (acting) and in
    /// batches (minibatches).
    observer: Observer,
    batch_observer: BatchObserver,
    primary: QNet,
    target: QNet,
    /// Ours, `learning.average_tau`: the running mean of the primary's weights, when on.
    average: Option<Vec<f32>>,
    adam: Adam,
    replay: ReplayBuffer,
    sampler: ExplorationSampler,
    schedule: ExploitSchedule,
    update_rule: UpdateRule,
    storing_rule: StoringRule,
    step_cfg: StepConfig,
    rng: Streams,
    counters: Counters,
    time: TimeSplit,
    /// Ours, `learning.exploit_avoid_repeats`: the images the greedy steps acted from in this
    /// episode, and their actions; `None` in an episode that does not avoid repeats.
    repeats: Option<RepeatMemory>,
    /// Ours, `replay.failure_share`: the experiences of each minibatch of this episode drawn
    /// from the terminal failures.
    batch_failures: usize,
    /// Ours, `replay.priority_exponent`: this episode's (α, β) when prioritized replay acts.
    batch_priority: Option<(f64, f64)>,
    /// Ours, prioritized replay: the slots' priorities, from its first minibatch on.
    priorities: Option<Priorities>,
    /// Ours, prioritized replay: each drawn slot's probability and importance-sampling weight.
    batch_prob: Vec<f64>,
    batch_weights: Vec<f32>,
    // Reused buffers.
    obs: Vec<f32>,
    batch_obs: Vec<f32>,
    batch_next: Vec<f32>,
    batch_idx: Vec<usize>,
    batch_actions: Vec<usize>,
    batch_rewards: Vec<f32>,
    batch_dones: Vec<bool>,
    batch_expert: Vec<bool>,
    batch_discounts: Vec<f32>,
    step_bufs: StepBuffers,
    episode: Vec<Experience>,
    /// Ours, `her`: the positions of the episode in progress, for its hindsight track.
    track: EpisodeTrack,
    /// Ours, `her`: the simulator's rules for relabelled rewards.
    relabel_rule: RelabelRule,
    /// Ours, `her`: candidate steps of a relabel, and each sampled experience's relabel.
    her_scratch: Vec<usize>,
    batch_relabel: Vec<Option<(glam::Vec2, Relabelled)>>,
    /// Ours, `augment`: each sampled experience's augmentation (empty when it is off).
    batch_aug: Vec<Augmentation>,
    shift_scratch: Vec<f32>,
    /// Ours: how minibatch targets were made (this session; not part of the training state).
    target_stats: TargetStats,
    session_start: Instant,
    wall_at_start: f64,
}

/// A per-episode setting `train --fork` may change only after the episodes already played
/// ([`Trainer::fork_into`]): what it decides, the config field that changes it and the one
/// that sets where it starts, and its value in episode `k` under a config.
struct ForkSchedule {
    what: &'static str,
    field: &'static str,
    after: &'static str,
    at: fn(&TrainConfig, u32) -> String,
}

/// The settings of [`ForkSchedule`], checked in this order.
const FORK_SCHEDULES: [ForkSchedule; 5] = [
    ForkSchedule {
        what: "learned at the rate",
        field: "learning-rate changes (learning.lr_decay, lr_fall)",
        after: "learning.lr_decay_after (and lr_fall_after)",
        at: |c, k| c.learning.learning_rate_at(k).to_string(),
    },
    ForkSchedule {
        what: "avoided repeats in its greedy steps:",
        field: "learning.exploit_avoid_repeats",
        after: "learning.exploit_avoid_repeats_after",
        at: |c, k| c.learning.avoids_repeats_at(k).to_string(),
    },
    ForkSchedule {
        what: "drawn terminal failures a minibatch:",
        field: "replay.failure_share",
        after: "replay.failure_share_after",
        at: |c, k| {
            c.replay
                .failures_per_batch(k, c.learning.batch_size)
                .to_string()
        },
    },
    ForkSchedule {
        what: "drawn its minibatches by priority (α, β):",
        field: "prioritized replay (replay.priority_exponent, priority_correction, \
                priority_anneal, priority_epsilon)",
        after: "replay.priority_after",
        at: |c, k| match c.replay.priority_at(k) {
            Some((a, b)) => format!("({a}, {b}, ε {})", c.replay.priority_epsilon),
            None => "uniformly".to_string(),
        },
    },
    ForkSchedule {
        what: "run minibatch steps an action:",
        field: "update.late_steps_per_action",
        after: "update.late_steps_after",
        at: |c, k| c.update.steps_per_action_at(k).to_string(),
    },
];

impl Trainer {
    /// Algorithm 1, lines 1–2: networks θᵖ = θᵗ from the run seed, an empty buffer.
    pub fn new(config: TrainConfig) -> Result<Trainer, TrainError> {
        let arch = config.network.arch();
        let init_seed = {
            let mut r = seeds::stream(config.seed, Stream::Init);
            r.next_u64()
        };
        let arch_err = |e: crate::nn::ArchError| TrainError::Arch(e.to_string());
        let primary = QNet::new(&arch, init_seed).map_err(arch_err)?;
        let target = QNet::with_params(&arch, primary.params().to_vec()).map_err(arch_err)?;
        let l = &config.learning;
        let adam = Adam::new(
            AdamConfig {
                lr: decimal_f64(l.learning_rate),
                beta1: decimal_f64(l.adam_beta1),
                beta2: decimal_f64(l.adam_beta2),
                eps: decimal_f64(l.adam_epsilon),
            },
            primary.params().len(),
        );
        let replay = if config.her.enabled() {
            ReplayBuffer::with_her(config.replay.capacity as usize)?
        } else {
            ReplayBuffer::new(config.replay.capacity as usize)?
        };
        let [_, h, w] = arch.input;
        let view = config.task.camera;
        let geometry = env_config(&config).scenes.geometry;
        let render_err = |e: crate::render::RenderError| TrainError::Arch(e.to_string());
        let batch = l.batch_size as usize;
        let frame = 3 * h * w;
        let env_cfg = env_config(&config);
        let scene_gen = scene_generator(&config);
        Ok(Trainer {
            sampler: ExplorationSampler::from_config(&config),
            schedule: ExploitSchedule::from_config(&config),
            update_rule: UpdateRule::from_config(&config),
            storing_rule: StoringRule::from_config(&config),
            step_cfg: StepConfig {
                gamma: l.gamma,
                tau: l.target_tau,
                loss: l.loss,
                margin: config.demonstrations.margin,
                margin_weight: config.demonstrations.margin_weight,
                double_dqn: l.double_dqn,
                hard_target: l.target_update_every > 0,
                advantage_learning: l.advantage_learning,
            },
            rng: Streams {
                exploit: seeds::stream(config.seed, Stream::ExploitCoin),
                explore: seeds::stream(config.seed, Stream::Explore),
                store: seeds::stream(config.seed, Stream::ReplayStore),
                sample: seeds::stream(config.seed, Stream::ReplaySample),
                update: seeds::stream(config.seed, Stream::UpdateCoin),
                demo: seeds::stream(config.seed, Stream::DemoCoin),
                her: seeds::stream(config.seed, Stream::HerRelabel),
                augment: seeds::stream(config.seed, Stream::Augment),
            },
            relabel_rule: RelabelRule::new(&env_cfg, l.gamma, l.timeout_bootstrap),
            env: Env::new(env_cfg),
            scene_gen,
            observer: Observer::with_size(view, &geometry, w, h).map_err(render_err)?,
            batch_observer: BatchObserver::new(view, &geometry, w, h, rayon::current_num_threads())
                .map_err(render_err)?,
            average: (config.learning.average_tau > 0.0).then(|| primary.params().to_vec()),
            primary,
            target,
            adam,
            replay,
            counters: Counters::default(),
            time: TimeSplit::default(),
            repeats: None,
            batch_failures: 0,
            batch_priority: None,
            priorities: None,
            batch_prob: Vec::with_capacity(batch),
            batch_weights: Vec::with_capacity(batch),
            obs: vec![0.0; frame],
            batch_obs: vec![0.0; batch * frame],
            batch_next: vec![0.0; batch * frame],
            batch_idx: Vec::with_capacity(batch),
            batch_actions: Vec::with_capacity(batch),
            batch_rewards: Vec::with_capacity(batch),
            batch_dones: Vec::with_capacity(batch),
            batch_expert: Vec::with_capacity(batch),
            batch_discounts: Vec::with_capacity(batch),
            step_bufs: StepBuffers::default(),
            episode: Vec::with_capacity(config.task.max_steps as usize),
            track: EpisodeTrack::new(),
            her_scratch: Vec::new(),
            batch_relabel: Vec::with_capacity(batch),
            batch_aug: Vec::with_capacity(batch),
            shift_scratch: Vec::new(),
            target_stats: TargetStats::default(),
            session_start: Instant::now(),
            wall_at_start: 0.0,
            arch,
            config,
        })
    }

    /// The run's config.
    pub fn config(&self) -> &TrainConfig {
        &self.config
    }

    /// The network architecture.
    pub fn arch(&self) -> &Arch {
        &self.arch
    }

    /// The primary network's parameters θᵖ.
    pub fn primary_params(&self) -> &[f32] {
        self.primary.params()
    }

    /// The target network's parameters θᵗ.
    pub fn target_params(&self) -> &[f32] {
        self.target.params()
    }

    /// The running mean of the primary's weights (`learning.average_tau`), when on.
    pub fn average_params(&self) -> Option<&[f32]> {
        self.average.as_deref()
    }

    /// The replay buffer.
    pub fn replay(&self) -> &ReplayBuffer {
        &self.replay
    }

    /// Counters so far.
    pub fn counters(&self) -> Counters {
        self.counters
    }

    /// Wall time so far and where it went.
    pub fn timing(&self) -> Timing {
        Timing {
            wall_time_s: self.wall_time(),
            split: self.time,
        }
    }

    /// Continues the wall-clock accounting of an earlier session (see [`Timing`]).
    pub fn set_timing(&mut self, timing: Timing) {
        self.time = timing.split;
        self.wall_at_start = timing.wall_time_s;
        self.session_start = Instant::now();
    }

    /// Allows the caller to change the episode budget (e.g. extending a resumed run).
    pub fn set_episodes(&mut self, episodes: u32) {
        self.config.episodes = episodes;
    }

    fn wall_time(&self) -> f64 {
        self.wall_at_start + self.session_start.elapsed().as_secs_f64()
    }

    /// `true` when the episode budget is used up.
    pub fn finished(&self) -> bool {
        self.counters.episodes >= self.config.episodes
    }

    /// One episode of Algorithm 1 (lines 3–15) and its metrics row.
    ///
    /// This reads as Algorithm 1; each extension beyond the paper is one switchable piece in a
    /// method of its own, a no-op with its config at the default:
    /// - planner demonstrations and their agent steps (`demonstrations`): `demonstration`,
    ///   `demo_step`, `after_demo_step`;
    /// - DQfD's pre-training phase (`demonstrations.pretrain_*`): `pretraining`, and in
    ///   `storing_rule_of` and `learning_steps`;
    /// - the training-scene mixture (`scenes`): [`Self::episode_scene`];
    /// - the learning-rate changes (`learning.lr_decay`, `lr_fall`): the rate set at the
    ///   episode's start;
    /// - the deep-Q options: `exploit_probability` (ε floor), [`Self::is_terminal`]
    ///   (timeouts as truncation), n-step returns after the episode, `learning_steps`
    ///   (`update.steps_per_action`), `learn` (hard target updates), `learn_step` (Double DQN
    ///   and the n-step discounts);
    /// - the repeat-avoiding greedy steps (`learning.exploit_avoid_repeats`): `exploit_action`;
    /// - the minibatches' share of terminal failures (`replay.failure_share`): `learn_step`;
    /// - prioritized replay (`replay.priority_exponent`): the new slots' priorities after the
    ///   store, the draws, weights and new priorities in `learn_step`.
    pub fn run_episode(&mut self) -> Result<EpisodeRow, TrainError> {
        let k = self.counters.episodes + 1;
        let p_exploit = self.exploit_probability(k);
        // Ours: the learning rate of this episode's minibatch steps (`learning.lr_decay`,
        // `lr_fall`).
        self.adam.config.lr = self.config.learning.learning_rate_at(k);
        // Ours: the minibatches' share of terminal failures (`replay.failure_share`).
        self.batch_failures = self
            .config
            .replay
            .failures_per_batch(k, self.config.learning.batch_size);
        // Ours: prioritized replay (`replay.priority_exponent`).
        self.batch_priority = self.config.replay.priority_at(k);
        let mut clock = EpisodeClock::default();

        // Line 3: a fresh training scene, reproducible from (seed, k).
        let t0 = Instant::now();
        let scene = self.episode_scene(k);
        self.env.reset_to(&scene)?;
        let geometry = self.env.state().geometry;
        clock.sim = t0.elapsed();

        // Ours: the planner may drive this episode (off by default).
        let pretraining = self.pretraining(k);
        let mut demo = self.demonstration(p_exploit, pretraining);
        let is_demo = demo.is_some();

        // Lines 4–12: act until the episode ends, recording e_t = (x_t, a_t, r_t, x_{t+1}).
        self.episode.clear();
        let her_on = self.config.her.enabled();
        self.track.clear();
        // Ours, `learning.exploit_avoid_repeats`: a fresh memory for each episode that uses it.
        self.repeats = self
            .config
            .learning
            .avoids_repeats_at(k)
            .then(RepeatMemory::default);
        let mut exploit_actions = 0;
        let mut episode_return = 0.0f32;
        let outcome = loop {
            let state = self.env.state().clone();
            if her_on {
                self.track.push(state.tool, state.object.pos);
            }
            // Lines 5–9. The coin is drawn every step (also when P_exploit is 0 or 1), so the
            // streams do not depend on the schedule's value.
            let exploit = self.rng.exploit.random::<f64>() < p_exploit;
            let (action, planned) = match self.demo_step(&mut demo, &state, &mut clock)? {
                DemoStep::Agent(a) => {
                    exploit_actions += 1;
                    (a, false)
                }
                DemoStep::Planned(a) => (a, true),
                DemoStep::None if exploit => {
                    exploit_actions += 1;
                    (
                        self.exploit_action(&state, &mut clock.render, &mut clock.act),
                        false,
                    )
                }
                DemoStep::None => (self.sampler.sample(&state, &mut self.rng.explore), false),
            };
            // Lines 10–11.
            let t = Instant::now();
            let step = self.env.step(action);
            clock.sim += t.elapsed();
            episode_return += step.reward.total;
            let mut experience = Experience::new(
                &state,
                action,
                step.reward.total,
                self.env.state(),
                self.is_terminal(step.outcome),
            )?;
            experience.demo = planned;
            self.episode.push(experience);
            if let Some(outcome) = step.outcome {
                break outcome;
            }
            self.after_demo_step(&mut demo);
        };
        let steps = self.episode.len() as u32;
        if her_on {
            let last = self.env.state();
            self.track.push(last.tool, last.object.pos);
            self.track.outcome = outcome;
        }
        // Ours, n-step returns (`learning.n_step`; 1, the paper, changes nothing).
        let n = self.config.learning.n_step as usize;
        if n > 1 {
            n_step_returns(&mut self.episode, n, self.config.learning.gamma);
        }
        // Ours: the planner's labels of the agent's off-plan steps are stored with the episode.
        if let Some(d) = &mut demo {
            self.episode.append(&mut d.labels);
        }

        // Line 13: store the episode's experiences by the storing policy (Sec. IV-D.1).
        let rule = self.storing_rule_of(pretraining);
        let first_slot = self.replay.next_slot();
        let stored = if her_on {
            // Ours: with the episode's hindsight track (its own steps, not the labels).
            self.replay.store_episode_tracked(
                &self.episode,
                steps as usize,
                &self.track,
                geometry,
                outcome.is_success(),
                &rule,
                &mut self.rng.store,
            )?
        } else {
            self.replay.store_episode(
                &self.episode,
                geometry,
                outcome.is_success(),
                &rule,
                &mut self.rng.store,
            )?
        } as u32;
        // Ours, prioritized replay: the new experiences at the largest priority so far.
        if let Some(p) = &mut self.priorities {
            let capacity = self.replay.capacity();
            for j in 0..stored as usize {
                p.set_new((first_slot + j) % capacity);
            }
        }

        // Lines 14–15: learning rounds by the update policy (Sec. IV-D.2).
        let (rounds, learning_steps) = self.learning_steps(k, steps, pretraining);
        let (loss_sum, q_sum) = self.learn(learning_steps, &mut clock);

        let c = &mut self.counters;
        c.episodes = k;
        c.actions += u64::from(steps);
        c.learning_steps += u64::from(learning_steps);
        self.time.simulation += clock.sim.as_secs_f64();
        self.time.rendering += clock.render.as_secs_f64();
        self.time.acting += clock.act.as_secs_f64();
        let mean = |s: f64| (learning_steps > 0).then(|| (s / f64::from(learning_steps)) as f32);
        Ok(EpisodeRow {
            episode: k,
            steps,
            outcome: outcome_name(outcome).to_string(),
            episode_return,
            p_exploit,
            demo: is_demo,
            exploit_actions,
            stored,
            buffer_len: self.replay.len() as u32,
            buffer_success_ratio: self.replay.success_ratio(),
            rounds,
            learning_steps,
            mean_loss: mean(loss_sum),
            mean_max_q: mean(q_sum),
            wall_time_s: self.wall_time(),
        })
    }

    /// Alg. 1 lines 5–9's P_exploit of episode `k`: Eq. 8, at most `1 − epsilon_floor` (ours;
    /// with the floor at 0, `min(p, 1)` is `p`, bit for bit).
    fn exploit_probability(&self, k: u32) -> f64 {
        self.schedule
            .p_exploit(k)
            .min(1.0 - self.config.schedule.epsilon_floor)
    }

    /// Whether an experience that ended with `outcome` is terminal (no bootstrap): every
    /// episode end, but a timeout with `learning.timeout_bootstrap` (ours: a truncation).
    pub fn is_terminal(&self, outcome: Option<crate::sim::Outcome>) -> bool {
        match outcome {
            None => false,
            Some(crate::sim::Outcome::Timeout) => !self.config.learning.timeout_bootstrap,
            Some(_) => true,
        }
    }

    /// Lines 14–15: `learning_steps` minibatch steps; the sums of their losses and mean max-Q.
    fn learn(&mut self, learning_steps: u32, clock: &mut EpisodeClock) -> (f64, f64) {
        let (mut loss_sum, mut q_sum) = (0.0f64, 0.0f64);
        let every = u64::from(self.config.learning.target_update_every);
        for i in 0..learning_steps {
            // Ours, hard target updates: θᵗ ← θᵖ after every `every`-th step of the run.
            let index = self.counters.learning_steps + u64::from(i) + 1;
            let sync = every > 0 && index.is_multiple_of(every);
            let (loss, max_q, r, l) = self.learn_step(sync);
            loss_sum += f64::from(loss);
            q_sum += f64::from(max_q);
            clock.render += r;
            self.time.learning += l.as_secs_f64();
        }
        (loss_sum, q_sum)
    }

    /// Rounds and minibatch steps after episode `k` (Sec. IV-D.2's update policy, or DQfD's
    /// pre-training, ours: no learning until its last episode, which runs all its steps).
    /// With `update.steps_per_action` (ours; `late_steps_per_action` from its episode on), the
    /// run's actions decide instead: see `UpdateConfig::steps_per_action`.
    fn learning_steps(&mut self, k: u32, steps: u32, pretraining: bool) -> (u32, u32) {
        let per_action = self.config.update.steps_per_action_at(k);
        if pretraining {
            let d = &self.config.demonstrations;
            let steps = if k == d.pretrain_episodes && !self.replay.is_empty() {
                d.pretrain_steps
            } else {
                0
            };
            return (0, steps);
        }
        if per_action > 0.0 {
            if self.replay.len() < self.update_rule.min_buffer {
                return (0, 0);
            }
            let before = self.counters.actions as f64 * per_action;
            let after = (self.counters.actions + u64::from(steps)) as f64 * per_action;
            return (0, (after.floor() - before.floor()) as u32);
        }
        let rounds = self.update_rule.rounds(
            self.replay.len(),
            self.replay.success_ratio(),
            &mut self.rng.update,
        );
        (rounds, rounds * self.config.update.round_steps)
    }

    /// Line 13's storing rule; the pre-training demonstrations (ours) are DQfD's demonstration
    /// set: all are kept.
    fn storing_rule_of(&self, pretraining: bool) -> StoringRule {
        if pretraining {
            StoringRule {
                buffer_control: false,
                ..self.storing_rule
            }
        } else {
            self.storing_rule
        }
    }

    /// Ours, DQfD's pre-training phase: episode `k` is one of the first `pretrain_episodes`.
    fn pretraining(&self, k: u32) -> bool {
        k <= self.config.demonstrations.pretrain_episodes
    }

    /// Ours (`DemoConfig`): with probability p·(1 − P_exploit), or always while pre-training,
    /// the planner drives the episode: its plan from the episode's start, or `None` (an
    /// ordinary episode) when it is not a demonstration or the planner finds no plan. The coin
    /// is drawn only when demonstrations are on, so with them off the run is the paper's
    /// method, stream for stream.
    fn demonstration(&mut self, p_exploit: f64, pretraining: bool) -> Option<Demonstration> {
        let p_demo = self.config.demonstrations.probability;
        let guided = pretraining
            || p_demo > 0.0 && self.rng.demo.random::<f64>() < p_demo * (1.0 - p_exploit);
        if !guided {
            return None;
        }
        let plan = self.plan_from(self.env.clone());
        (!plan.is_empty()).then(|| Demonstration {
            plan: plan.into_iter(),
            labels: Vec::new(),
            agent_turn: false,
        })
    }

    /// Ours: the demonstration's choice of this step, if any. With `agent_share`, the agent
    /// takes the step with that probability (a coin drawn only in demonstrations with a share
    /// and a plan left); when its greedy action leaves the plan, DAgger's label (what the
    /// planner would have done here, played on a copy of the episode) is kept as a flagged
    /// experience, and the plan is dropped, to be made again from wherever the agent's step
    /// leads ([`Self::after_demo_step`]). Otherwise the plan's next action, while it lasts.
    fn demo_step(
        &mut self,
        demo: &mut Option<Demonstration>,
        state: &SimState,
        clock: &mut EpisodeClock,
    ) -> Result<DemoStep, TrainError> {
        let Some(d) = demo else {
            return Ok(DemoStep::None);
        };
        let agent_share = self.config.demonstrations.agent_share;
        d.agent_turn =
            d.plan.len() > 0 && agent_share > 0.0 && self.rng.demo.random::<f64>() < agent_share;
        if !d.agent_turn {
            return Ok(d.plan.next().map_or(DemoStep::None, DemoStep::Planned));
        }
        let a = self.greedy(state, &mut clock.render, &mut clock.act);
        if let Some(planned) = d.plan.next()
            && planned != a
        {
            let t = Instant::now();
            let mut fork = self.env.clone();
            let step = fork.step(planned);
            clock.sim += t.elapsed();
            let mut label = Experience::new(
                state,
                planned,
                step.reward.total,
                fork.state(),
                self.is_terminal(step.outcome),
            )?;
            label.demo = true;
            d.labels.push(label);
            d.plan = Vec::new().into_iter();
        }
        Ok(DemoStep::Agent(a))
    }

    /// Ours: after an agent step that left the plan, the planner plans again from here.
    fn after_demo_step(&mut self, demo: &mut Option<Demonstration>) {
        if let Some(d) = demo
            && d.agent_turn
            && d.plan.len() == 0
        {
            d.plan = self.plan_from(self.env.clone()).into_iter();
        }
    }

    /// The scene of training episode `k` (see [`episode_scene`]).
    pub fn episode_scene(&self, k: u32) -> crate::sim::Scene {
        episode_scene(&self.config, &self.scene_gen, k)
    }

    /// Ours: makes the run go on with `config`, for `train --fork`, which may differ from the
    /// run's config only in the fields [`TrainConfig::with_fork_fields_of`] names (the caller
    /// checks that). Allowed only when every episode played so far has the same scene, learning
    /// rate, greedy rule (`learning.exploit_avoid_repeats`), minibatch draws
    /// (`replay.failure_share`) and steps an action under both, so that the run is then, bit
    /// for bit, the one `config` would have made from the start
    /// (nothing else in a run reads those fields). On an error nothing changes; the error names
    /// the first episode that differs.
    pub fn fork_into(&mut self, config: TrainConfig) -> Result<(), TrainError> {
        config
            .validate()
            .map_err(|e| TrainError::Fork(e.to_string()))?;
        let scene_gen = scene_generator(&config);
        for k in 1..=self.counters.episodes {
            if episode_scene(&config, &scene_gen, k) != self.episode_scene(k) {
                return Err(TrainError::Fork(format!(
                    "episode {k}, already played, would have another scene under the new \
                     [scenes] section, so the run could not be that section's run: \
                     fork at an earlier state, or start it again"
                )));
            }
            for check in &FORK_SCHEDULES {
                let (old, new) = ((check.at)(&self.config, k), (check.at)(&config, k));
                if old != new {
                    return Err(TrainError::Fork(format!(
                        "episode {k}, already played, would have {} {new} instead of {old} under \
                         the new {}, so the run could not be that config's run: set {} to {} or \
                         more, or start the run again",
                        check.what, check.field, check.after, self.counters.episodes
                    )));
                }
            }
        }
        self.config = config;
        self.scene_gen = scene_gen;
        Ok(())
    }

    /// The planner's actions onwards from `env` (empty when it finds no plan within the
    /// budget).
    fn plan_from(&mut self, env: Env) -> Vec<Action> {
        let t = Instant::now();
        let result = crate::plan::plan_from(
            env,
            &crate::plan::PlanConfig {
                budget: self.config.demonstrations.planner_budget as usize,
                ..crate::plan::PlanConfig::default()
            },
        );
        self.time.planning += t.elapsed().as_secs_f64();
        if result.solved {
            result.actions
        } else {
            Vec::new()
        }
    }

    /// Alg. 1 line 6: the greedy action argmax_a Q(x, a) of the target network θᵗ
    /// (`exploit_network` can pick θᵖ), adding the time spent to the two counters.
    fn greedy(&mut self, state: &SimState, render: &mut Duration, act: &mut Duration) -> Action {
        let q = self.exploit_q(state, render, act);
        Action::from_index(argmax(&q)).expect("5 Q-values")
    }

    /// The Q-values of the `exploit_network` on the image of `state` (left in `self.obs`).
    fn exploit_q(
        &mut self,
        state: &SimState,
        render: &mut Duration,
        act: &mut Duration,
    ) -> [f32; NUM_ACTIONS] {
        let t = Instant::now();
        self.observer.chw(state, &mut self.obs);
        *render += t.elapsed();
        let t = Instant::now();
        let q = match self.config.learning.exploit_network {
            ExploitNetwork::Target => self.target.forward(&self.obs, 1),
            ExploitNetwork::Primary => self.primary.forward(&self.obs, 1),
        };
        let q = q.try_into().expect("5 Q-values");
        *act += t.elapsed();
        q
    }

    /// The action of an exploitation step (Alg. 1 line 6): the greedy one, or with
    /// `learning.exploit_avoid_repeats` (ours) the best one not yet taken from this image in
    /// the episode ([`RepeatMemory`]).
    fn exploit_action(
        &mut self,
        state: &SimState,
        render: &mut Duration,
        act: &mut Duration,
    ) -> Action {
        let q = self.exploit_q(state, render, act);
        let a = match self.repeats.as_mut() {
            Some(repeats) => repeats.act(&self.obs, &q),
            None => argmax(&q),
        };
        Action::from_index(a).expect("5 Q-values")
    }

    /// One minibatch step: sample uniformly from D, re-render x and x', Eq. 2 loss, Adam, soft
    /// update. Returns loss, mean max-Q, rendering time and learning time.
    fn learn_step(&mut self, sync_target: bool) -> (f32, f32, Duration, Duration) {
        let n = self.config.learning.batch_size as usize;
        self.batch_weights.clear();
        if let Some((_, beta)) = self.batch_priority {
            // Ours, prioritized replay: its priorities start with its first minibatch, every
            // experience held at 1.
            let (capacity, held) = (self.replay.capacity(), self.replay.len());
            let p = self
                .priorities
                .get_or_insert_with(|| Priorities::new(capacity, held));
            p.sample(
                n,
                &mut self.rng.sample,
                &mut self.batch_idx,
                &mut self.batch_prob,
            );
            importance_weights(&self.batch_prob, held, beta, &mut self.batch_weights);
        } else {
            self.replay
                .sample_indices_with_failures(
                    n,
                    self.batch_failures,
                    &mut self.rng.sample,
                    &mut self.batch_idx,
                )
                .expect("learning starts only with a non-empty buffer");
        }
        // Store states, not pixels: x_t and x_{t+1} are rendered again from their states.
        self.relabel_batch();
        self.augment_batch();
        let t = Instant::now();
        let (states, nexts): (Vec<_>, Vec<_>) = self
            .batch_idx
            .iter()
            .enumerate()
            .map(|(k, &i)| {
                let (mut s, mut next) = self.replay.states(i);
                // Ours, `her`: both images show the new target.
                if let Some(Some((goal, _))) = self.batch_relabel.get(k) {
                    s.target = *goal;
                    next.target = *goal;
                }
                // Ours, `augment.mirror`: the mirrored scene (and target).
                match self.batch_aug.get(k) {
                    Some(a) => a.states(s, next),
                    None => (s, next),
                }
            })
            .unzip();
        let refs: Vec<_> = states.iter().collect();
        self.batch_observer.chw(&refs, &mut self.batch_obs);
        let refs: Vec<_> = nexts.iter().collect();
        self.batch_observer.chw(&refs, &mut self.batch_next);
        // Ours, `augment.shift`.
        if self.config.augment.shift > 0 {
            let size = self.observer.size();
            for (k, a) in self.batch_aug.iter().enumerate() {
                a.shift_frames(
                    k,
                    size,
                    &mut self.batch_obs,
                    &mut self.batch_next,
                    &mut self.shift_scratch,
                );
            }
        }
        let render = t.elapsed();
        self.batch_actions.clear();
        self.batch_rewards.clear();
        self.batch_dones.clear();
        self.batch_expert.clear();
        self.batch_discounts.clear();
        let n_step = self.config.learning.n_step > 1;
        let gamma = self.config.learning.gamma;
        for (k, &i) in self.batch_idx.iter().enumerate() {
            let e = self.replay.get(i);
            let (reward, terminal, demo, horizon) = match self.batch_relabel.get(k) {
                // Ours, `her`: the recomputed return; a demonstrator's action is not an
                // expert's for a target it did not aim at.
                Some(Some((_, r))) => (r.reward, r.terminal, false, r.horizon),
                _ => (e.reward, e.terminal, e.demo, e.horizon),
            };
            let action = self
                .batch_aug
                .get(k)
                .map_or(e.action, |a| a.action(e.action));
            self.batch_actions.push(action.index());
            self.batch_rewards.push(reward);
            self.batch_dones.push(terminal);
            self.batch_expert.push(demo);
            if n_step {
                self.batch_discounts.push(gamma.powi(i32::from(horizon)));
            }
        }
        self.count_targets();
        let t = Instant::now();
        let stats = train_step_with(
            &mut self.primary,
            &mut self.target,
            &mut self.adam,
            &Batch {
                obs: &self.batch_obs,
                actions: &self.batch_actions,
                rewards: &self.batch_rewards,
                next_obs: &self.batch_next,
                dones: &self.batch_dones,
                expert: &self.batch_expert,
            },
            &StepExtras {
                discounts: &self.batch_discounts,
                sync_target,
                weights: &self.batch_weights,
            },
            &self.step_cfg,
            &mut self.step_bufs,
        );
        // Ours, prioritized replay: each drawn slot's priority from its TD error (a slot drawn
        // twice takes its later draw's).
        if let (Some((alpha, _)), Some(p)) = (self.batch_priority, &mut self.priorities) {
            let eps = self.config.replay.priority_epsilon;
            for (&i, &d) in self.batch_idx.iter().zip(self.step_bufs.td_errors()) {
                p.set(i, priority_of(d, eps, alpha));
            }
        }
        if let Some(avg) = &mut self.average {
            soft_update(avg, self.primary.params(), self.config.learning.average_tau);
        }
        (stats.loss, stats.mean_max_q, render, t.elapsed())
    }

    /// Ours, `her`: decides for each sampled experience whether it is relabelled (a coin from
    /// the relabel stream, drawn for every sampled experience) and with which target (a second
    /// draw, among the experience's candidates, when it is), into `batch_relabel`. Untracked
    /// experiences and those without a candidate keep their own target. Nothing is drawn and
    /// `batch_relabel` stays empty with HER off.
    fn relabel_batch(&mut self) {
        self.batch_relabel.clear();
        let h = &self.config.her;
        if !h.enabled() {
            return;
        }
        for &i in &self.batch_idx {
            let coin = self.rng.her.random::<f64>() < h.ratio;
            let relabel = coin
                .then(|| self.replay.track_of(i))
                .flatten()
                .and_then(|(track, t)| {
                    let goal = her::draw_target(
                        track,
                        t,
                        h.strategy,
                        &self.relabel_rule,
                        &mut self.her_scratch,
                        &mut self.rng.her,
                    )?;
                    let horizon = usize::from(self.replay.get(i).horizon);
                    Some((
                        goal,
                        her::relabel(track, t, horizon, goal, &self.relabel_rule),
                    ))
                });
            self.batch_relabel.push(relabel);
        }
    }

    /// Ours, `augment`: draws each sampled experience's augmentation into `batch_aug`, in
    /// minibatch order ([`Augmentation::draw`]). Nothing is drawn and `batch_aug` stays empty
    /// with augmentation off.
    fn augment_batch(&mut self) {
        self.batch_aug.clear();
        if !self.config.augment.enabled() {
            return;
        }
        for _ in 0..self.batch_idx.len() {
            let a = Augmentation::draw(&self.config.augment, &mut self.rng.augment);
            self.batch_aug.push(a);
        }
    }

    /// Counts the minibatch's targets into `target_stats`.
    fn count_targets(&mut self) {
        let eps_suc = self.relabel_rule.eps_suc;
        for (k, &i) in self.batch_idx.iter().enumerate() {
            let s = &mut self.target_stats;
            s.sampled += 1;
            match self.batch_relabel.get(k) {
                Some(Some((goal, r))) => {
                    let success = r.outcome == Some(crate::sim::Outcome::Success);
                    s.relabelled += 1;
                    s.relabelled_successes += u64::from(success);
                    s.successes += u64::from(success);
                    let (track, t) = self.replay.track_of(i).expect("relabelled: tracked");
                    let there = crate::sim::reward::reached(track.object[t], *goal, eps_suc);
                    s.relabelled_trivial += u64::from(success && there);
                }
                _ => {
                    let e = self.replay.get(i);
                    s.successes += u64::from(e.terminal && e.success);
                }
            }
        }
    }

    /// How the minibatch targets of this session were made (ours; see [`TargetStats`]).
    pub fn target_stats(&self) -> TargetStats {
        self.target_stats
    }

    /// Records an evaluation that took `seconds` (evaluation runs outside the trainer).
    pub fn record_evaluation(&mut self, seconds: f64) {
        self.time.evaluation += seconds;
        self.counters.evaluations += 1;
    }

    // ---------------------------------------------------------------------------------------
    // Training state: everything needed to continue the run bit for bit.

    /// Writes the whole training state (networks, Adam moments, streams, counters, replay
    /// buffer) to `path`, atomically.
    pub fn save_state(&self, path: &Path) -> Result<(), TrainError> {
        let header = StateHeader {
            format: STATE_FORMAT.to_string(),
            config: self.config.clone(),
            arch: self.arch.clone(),
            counters: self.counters(),
            adam_step: self.adam.steps(),
            streams: [
                RngState::save(&self.rng.exploit),
                RngState::save(&self.rng.explore),
                RngState::save(&self.rng.store),
                RngState::save(&self.rng.sample),
                RngState::save(&self.rng.update),
                RngState::save(&self.rng.demo),
            ],
            her_stream: self
                .config
                .her
                .enabled()
                .then(|| RngState::save(&self.rng.her)),
            augment_stream: self
                .config
                .augment
                .enabled()
                .then(|| RngState::save(&self.rng.augment)),
        };
        let head = serde_json::to_vec(&header).expect("plain data");
        crate::util::atomic::write_atomic_with(path, |w| {
            w.write_all(STATE_MAGIC)?;
            w.write_all(&(head.len() as u64).to_le_bytes())?;
            w.write_all(&head)?;
            let average = self.average.as_deref().unwrap_or(&[]);
            for slice in [
                self.primary.params(),
                self.target.params(),
                self.adam.first_moments(),
                self.adam.second_moments(),
                // Ours, `learning.average_tau`: only when on (then the config says so).
                average,
            ] {
                for v in slice {
                    w.write_all(&v.to_le_bytes())?;
                }
            }
            // Ours, prioritized replay: a flag, then the priorities once they exist (nothing
            // at all without the option, so states written before it existed load).
            if self.config.replay.priority_exponent > 0.0 {
                w.write_all(&[u8::from(self.priorities.is_some())])?;
                if let Some(p) = &self.priorities {
                    p.write_to(w)?;
                }
            }
            self.replay.write_to(w)
        })
        .map_err(|source| TrainError::Io {
            path: path.display().to_string(),
            source,
        })
    }

    /// Restores a trainer from a state written by [`Trainer::save_state`]. The config in the
    /// file must equal `config` except for the episode budget.
    pub fn load_state(path: &Path, config: &TrainConfig) -> Result<Trainer, TrainError> {
        let bad = |reason: String| TrainError::State {
            path: path.display().to_string(),
            reason,
        };
        let io = |source| TrainError::Io {
            path: path.display().to_string(),
            source,
        };
        let mut r = std::io::BufReader::new(std::fs::File::open(path).map_err(io)?);
        let mut magic = [0u8; 8];
        r.read_exact(&mut magic)
            .map_err(|_| bad("truncated header".into()))?;
        if &magic != STATE_MAGIC {
            return Err(bad("not a rearrange training state (bad magic)".into()));
        }
        let mut len = [0u8; 8];
        r.read_exact(&mut len)
            .map_err(|_| bad("truncated header".into()))?;
        let len = u64::from_le_bytes(len);
        if len > 1 << 24 {
            return Err(bad(format!("header length {len} is implausible")));
        }
        let mut head = vec![0u8; len as usize];
        r.read_exact(&mut head)
            .map_err(|_| bad("truncated header".into()))?;
        let header: StateHeader =
            serde_json::from_slice(&head).map_err(|e| bad(format!("header: {e}")))?;
        if header.format != STATE_FORMAT {
            return Err(bad(format!(
                "format {:?}, expected {STATE_FORMAT:?}",
                header.format
            )));
        }
        let mut want = config.clone();
        want.episodes = header.config.episodes;
        if want != header.config {
            return Err(bad(
                "the run was made with another config; resume with the run's own config.toml"
                    .into(),
            ));
        }
        let mut trainer = Trainer::new(config.clone())?;
        if header.arch != trainer.arch {
            return Err(bad("network architecture differs".into()));
        }
        let n = trainer.primary.params().len();
        let read_vec = |r: &mut dyn Read| -> Result<Vec<f32>, TrainError> {
            let mut bytes = vec![0u8; 4 * n];
            r.read_exact(&mut bytes)
                .map_err(|_| bad("truncated tensors".into()))?;
            Ok(bytes
                .chunks_exact(4)
                .map(|b| f32::from_le_bytes(b.try_into().unwrap()))
                .collect())
        };
        let primary = read_vec(&mut r)?;
        let target = read_vec(&mut r)?;
        let m = read_vec(&mut r)?;
        let v = read_vec(&mut r)?;
        if trainer.average.is_some() {
            trainer.average = Some(read_vec(&mut r)?);
        }
        trainer.primary.params_mut().copy_from_slice(&primary);
        trainer.target.params_mut().copy_from_slice(&target);
        trainer.adam = Adam::from_state(trainer.adam.config, m, v, header.adam_step);
        if config.replay.priority_exponent > 0.0 {
            let mut flag = [0u8; 1];
            r.read_exact(&mut flag)
                .map_err(|_| bad("truncated: no prioritized-replay flag".into()))?;
            trainer.priorities = match flag[0] {
                0 => None,
                1 => Some(
                    Priorities::read_from(&mut r, config.replay.capacity as usize).map_err(bad)?,
                ),
                f => return Err(bad(format!("prioritized-replay flag {f}"))),
            };
        }
        trainer.replay = ReplayBuffer::read_from(&mut r)?;
        if let Some(p) = &trainer.priorities
            && p.len() != trainer.replay.len()
        {
            return Err(bad(format!(
                "{} priorities for a replay buffer holding {} experiences",
                p.len(),
                trainer.replay.len()
            )));
        }
        if trainer.replay.has_her() != config.her.enabled() {
            return Err(bad(format!(
                "the replay buffer {} hindsight tracks but the config has her.ratio = {}",
                if trainer.replay.has_her() {
                    "holds"
                } else {
                    "lacks"
                },
                config.her.ratio
            )));
        }
        let mut rest = [0u8; 1];
        if r.read(&mut rest).map_err(io)? != 0 {
            return Err(bad("trailing bytes after the replay buffer".into()));
        }
        let [a, b, c, d, e, f] = header.streams;
        trainer.rng = Streams {
            exploit: a.restore(),
            explore: b.restore(),
            store: c.restore(),
            sample: d.restore(),
            update: e.restore(),
            demo: f.restore(),
            her: header.her_stream.map_or_else(
                || seeds::stream(config.seed, Stream::HerRelabel),
                |s| s.restore(),
            ),
            augment: header.augment_stream.map_or_else(
                || seeds::stream(config.seed, Stream::Augment),
                |s| s.restore(),
            ),
        };
        trainer.counters = header.counters;
        Ok(trainer)
    }
}

const STATE_MAGIC: &[u8; 8] = b"RRTRAIN1";
const STATE_FORMAT: &str = "rearrange-train-state-v2";

#[derive(Serialize, Deserialize)]
struct StateHeader {
    format: String,
    config: TrainConfig,
    arch: Arch,
    counters: Counters,
    adam_step: u64,
    streams: [RngState; 6],
    /// Ours, `her`: the relabel stream, written only when HER is on (a run without it never
    /// draws from it, and states written before the option existed load).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    her_stream: Option<RngState>,
    /// Ours, `augment`: the augmentation stream, written only when augmentation is on.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    augment_stream: Option<RngState>,
}
