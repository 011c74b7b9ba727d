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

use crate::dqn::config::{ExploitNetwork, TrainConfig};
use crate::dqn::metrics::EpisodeRow;
use crate::dqn::replay::{Experience, ReplayBuffer, ReplayError, StoringRule};
use crate::dqn::sampler::ExplorationSampler;
use crate::dqn::schedule::{ExploitSchedule, UpdateRule};
use crate::dqn::step::{Batch, StepBuffers, StepConfig, train_step};
use crate::eval::outcome_name;
use crate::nn::{Adam, AdamConfig, Arch, QNet, argmax};
use crate::render::{BatchRenderer, Renderer};
use crate::sim::generate::{self, GenConfig};
use crate::sim::{Action, Env, EnvConfig, SceneError, SimState};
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
}

/// The simulator's settings for a training config: Table I's episode limit, step length and
/// reward weights; the rest (ε_suc = 2 cm, ε_fail = 0.5 cm, physics) are the simulator's defaults.
pub fn env_config(config: &TrainConfig) -> EnvConfig {
    config.task.env_config()
}

/// The random streams of a run, one per consumer (see [`seeds`]).
struct Streams {
    exploit: Pcg64,
    explore: Pcg64,
    store: Pcg64,
    sample: Pcg64,
    update: Pcg64,
    demo: Pcg64,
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

/// Everything the loop holds between episodes.
pub struct Trainer {
    config: TrainConfig,
    arch: Arch,
    scene_gen: GenConfig,
    env: Env,
    renderer: Renderer,
    batch_renderer: BatchRenderer,
    primary: QNet,
    target: QNet,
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
    // Reused buffers.
    obs: Vec<f32>,
    batch_obs: Vec<f32>,
    batch_next: Vec<f32>,
    batch_idx: Vec<usize>,
    batch_actions: Vec<usize>,
    batch_rewards: Vec<f32>,
    batch_dones: Vec<bool>,
    batch_expert: Vec<bool>,
    step_bufs: StepBuffers,
    episode: Vec<Experience>,
    session_start: Instant,
    wall_at_start: f64,
}

impl Trainer {
    /// Algorithm 1, lines 1–2: networks θᵖ = θᵗ from the run seed, an empty buffer.
    pub fn new(config: TrainConfig) -> Result<Trainer, TrainError> {
        let arch = Arch::default();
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
        let replay = ReplayBuffer::new(config.replay.capacity as usize)?;
        let [_, h, w] = arch.input;
        let camera = config
            .task
            .camera
            .camera(&env_config(&config).scenes.geometry);
        let batch = l.batch_size as usize;
        let frame = 3 * h * w;
        let env_cfg = env_config(&config);
        let scene_gen = env_cfg.scenes.clone();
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
            },
            rng: Streams {
                exploit: seeds::stream(config.seed, Stream::ExploitCoin),
                explore: seeds::stream(config.seed, Stream::Explore),
                store: seeds::stream(config.seed, Stream::ReplayStore),
                sample: seeds::stream(config.seed, Stream::ReplaySample),
                update: seeds::stream(config.seed, Stream::UpdateCoin),
                demo: seeds::stream(config.seed, Stream::DemoCoin),
            },
            env: Env::new(env_cfg),
            scene_gen,
            renderer: Renderer::new(camera, w, h),
            batch_renderer: BatchRenderer::new(camera, w, h, 1, rayon::current_num_threads())
                .map_err(|e| TrainError::Arch(e.to_string()))?,
            primary,
            target,
            adam,
            replay,
            counters: Counters::default(),
            time: TimeSplit::default(),
            obs: vec![0.0; frame],
            batch_obs: vec![0.0; batch * frame],
            batch_next: vec![0.0; batch * frame],
            batch_idx: Vec::with_capacity(batch),
            batch_actions: Vec::with_capacity(batch),
            batch_rewards: Vec::with_capacity(batch),
            batch_dones: Vec::with_capacity(batch),
            batch_expert: Vec::with_capacity(batch),
            step_bufs: StepBuffers::default(),
            episode: Vec::with_capacity(config.task.max_steps as usize),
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
    pub fn run_episode(&mut self) -> Result<EpisodeRow, TrainError> {
        let k = self.counters.episodes + 1;
        let p_exploit = self.schedule.p_exploit(k);

        // Line 3: a fresh training scene, reproducible from (seed, k).
        let t0 = Instant::now();
        let scene = generate::train_scene(
            seeds::train_scene_seed(self.config.seed, u64::from(k)),
            &self.scene_gen,
        );
        self.env.reset_to(&scene)?;
        let geometry = self.env.state().geometry;
        let mut sim_time = t0.elapsed();
        let (mut render_time, mut act_time) = (Duration::ZERO, Duration::ZERO);

        // Ours, beyond the paper: with probability p·(1 − P_exploit) the planner drives this
        // episode (see `DemoConfig`). The coin is drawn only when demonstrations are on, so
        // with them off the run is the paper's method, stream for stream.
        let (p_demo, agent_share, pretrain_episodes, pretrain_steps) = {
            let d = &self.config.demonstrations;
            (
                d.probability,
                d.agent_share,
                d.pretrain_episodes,
                d.pretrain_steps,
            )
        };
        // Ours, DQfD's pre-training phase: the first `pretrain_episodes` are demonstrations.
        let pretraining = k <= pretrain_episodes;
        let guided = pretraining
            || p_demo > 0.0 && self.rng.demo.random::<f64>() < p_demo * (1.0 - p_exploit);
        let mut plan = Vec::new().into_iter();
        if guided {
            plan = self.plan_from(self.env.clone()).into_iter();
        }
        let is_demo = plan.len() > 0;

        // Lines 4–12: act until the episode ends, recording e_t = (x_t, a_t, r_t, x_{t+1}).
        self.episode.clear();
        let mut labels = Vec::new();
        let mut exploit_actions = 0;
        let mut episode_return = 0.0f32;
        let outcome = loop {
            let state = self.env.state().clone();
            // Lines 5–9. The coin is drawn every step (also when P_exploit is 0 or 1), so the
            // streams do not depend on the schedule's value.
            let exploit = self.rng.exploit.random::<f64>() < p_exploit;
            // Ours: in a demonstration, the agent takes this step (`agent_share`). The coin is
            // drawn only in demonstrations with a share, so runs without are unchanged.
            let agent_turn =
                plan.len() > 0 && agent_share > 0.0 && self.rng.demo.random::<f64>() < agent_share;
            let (action, planned) = if agent_turn {
                exploit_actions += 1;
                let a = self.greedy(&state, &mut render_time, &mut act_time);
                match plan.next() {
                    Some(planned) if planned != a => {
                        // Off the plan. DAgger's label: what the planner would have done here,
                        // played on a copy of the episode, is stored as a flagged experience
                        // beside the agent's own; the planner plans again from wherever the
                        // agent's step leads (below).
                        let t = Instant::now();
                        let mut fork = self.env.clone();
                        let step = fork.step(planned);
                        sim_time += t.elapsed();
                        let mut label = Experience::new(
                            &state,
                            planned,
                            step.reward.total,
                            fork.state(),
                            step.outcome.is_some(),
                        )?;
                        label.demo = true;
                        labels.push(label);
                        plan = Vec::new().into_iter();
                    }
                    _ => {}
                }
                (a, false)
            } else if let Some(a) = plan.next() {
                (a, true)
            } else if exploit {
                exploit_actions += 1;
                (self.greedy(&state, &mut render_time, &mut act_time), false)
            } else {
                (self.sampler.sample(&state, &mut self.rng.explore), false)
            };
            // Lines 10–11.
            let t = Instant::now();
            let step = self.env.step(action);
            sim_time += t.elapsed();
            episode_return += step.reward.total;
            let mut experience = Experience::new(
                &state,
                action,
                step.reward.total,
                self.env.state(),
                step.outcome.is_some(),
            )?;
            experience.demo = planned;
            self.episode.push(experience);
            if let Some(outcome) = step.outcome {
                break outcome;
            }
            if agent_turn && plan.len() == 0 {
                plan = self.plan_from(self.env.clone()).into_iter();
            }
        };
        let steps = self.episode.len() as u32;
        // The planner's labels of the agent's off-plan steps are stored with the episode.
        self.episode.append(&mut labels);

        // Line 13: store the episode's experiences by the storing policy (Sec. IV-D.1). The
        // pre-training demonstrations (ours) are DQfD's demonstration set: all are kept.
        let rule = if pretraining {
            StoringRule {
                buffer_control: false,
                ..self.storing_rule
            }
        } else {
            self.storing_rule
        };
        let stored = self.replay.store_episode(
            &self.episode,
            geometry,
            outcome.is_success(),
            &rule,
            &mut self.rng.store,
        )? as u32;

        // Lines 14–15: learning rounds by the update policy (Sec. IV-D.2). During pre-training
        // (ours) there is none until its last episode, which runs all its steps at once.
        let (rounds, learning_steps) = if pretraining {
            let steps = if k == pretrain_episodes && !self.replay.is_empty() {
                pretrain_steps
            } else {
                0
            };
            (0, steps)
        } else {
            let rounds = self.update_rule.rounds(
                self.replay.len(),
                self.replay.success_ratio(),
                &mut self.rng.update,
            );
            (rounds, rounds * self.config.update.round_steps)
        };
        let (mut loss_sum, mut q_sum) = (0.0f64, 0.0f64);
        for _ in 0..learning_steps {
            let (loss, max_q, r, l) = self.learn_step();
            loss_sum += f64::from(loss);
            q_sum += f64::from(max_q);
            render_time += r;
            self.time.learning += l.as_secs_f64();
        }

        let c = &mut self.counters;
        c.episodes = k;
        c.actions += u64::from(steps);
        c.learning_steps += u64::from(learning_steps);
        self.time.simulation += sim_time.as_secs_f64();
        self.time.rendering += render_time.as_secs_f64();
        self.time.acting += act_time.as_secs_f64();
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
        let t = Instant::now();
        self.renderer.render_chw(state, &mut self.obs);
        *render += t.elapsed();
        let t = Instant::now();
        let q = match self.config.learning.exploit_network {
            ExploitNetwork::Target => self.target.forward(&self.obs, 1),
            ExploitNetwork::Primary => self.primary.forward(&self.obs, 1),
        };
        let a = Action::from_index(argmax(q)).expect("5 Q-values");
        *act += t.elapsed();
        a
    }

    /// One minibatch step: sample uniformly from D, re-render x and x', Eq. 2 loss, Adam, soft
    /// update. Returns loss, mean max-Q, rendering time and learning time.
    fn learn_step(&mut self) -> (f32, f32, Duration, Duration) {
        let n = self.config.learning.batch_size as usize;
        self.replay
            .sample_indices(n, &mut self.rng.sample, &mut self.batch_idx)
            .expect("learning starts only with a non-empty buffer");
        // Store states, not pixels: x_t and x_{t+1} are rendered again from their states.
        let t = Instant::now();
        let (states, nexts): (Vec<_>, Vec<_>) = self
            .batch_idx
            .iter()
            .map(|&i| self.replay.states(i))
            .unzip();
        let refs: Vec<_> = states.iter().collect();
        self.batch_renderer.render_chw(&refs, &mut self.batch_obs);
        let refs: Vec<_> = nexts.iter().collect();
        self.batch_renderer.render_chw(&refs, &mut self.batch_next);
        let render = t.elapsed();
        self.batch_actions.clear();
        self.batch_rewards.clear();
        self.batch_dones.clear();
        self.batch_expert.clear();
        for &i in &self.batch_idx {
            let e = self.replay.get(i);
            self.batch_actions.push(e.action.index());
            self.batch_rewards.push(e.reward);
            self.batch_dones.push(e.terminal);
            self.batch_expert.push(e.demo);
        }
        let t = Instant::now();
        let stats = train_step(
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
            &self.step_cfg,
            &mut self.step_bufs,
        );
        (stats.loss, stats.mean_max_q, render, t.elapsed())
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
        };
        let head = serde_json::to_vec(&header).expect("plain data");
        crate::util::atomic::write_atomic_with(path, |w| {
            w.write_all(STATE_MAGIC)?;
            w.write_all(&(head.len() as u64).to_le_bytes())?;
            w.write_all(&head)?;
            for slice in [
                self.primary.params(),
                self.target.params(),
                self.adam.first_moments(),
                self.adam.second_moments(),
            ] {
                for v in slice {
                    w.write_all(&v.to_le_bytes())?;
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
        trainer.primary.params_mut().copy_from_slice(&primary);
        trainer.target.params_mut().copy_from_slice(&target);
        trainer.adam = Adam::from_state(trainer.adam.config, m, v, header.adam_step);
        trainer.replay = ReplayBuffer::read_from(&mut r)?;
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
}
