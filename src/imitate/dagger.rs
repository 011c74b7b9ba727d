//! The algorithm: demonstrations, rollouts labelled by the planner, minibatch steps on D.

use super::loss::{cross_entropy_loss, fatal_action_loss, set_cross_entropy_loss};
use crate::dqn::loss::margin_loss;
use crate::eval::GreedyPolicy;
use crate::eval::planner::ask_along_episode;
use crate::nn::{Adam, AdamConfig, Arch, QNet, argmax};
use crate::pixels::{BatchObserver, CameraView};
use crate::plan::{PlanConfig, fatal_actions, plan_from};
use crate::sim::generate::{Distribution, try_scene};
use crate::sim::{Env, EnvConfig, Outcome, SimState};
use crate::task::ConfigFile;
use crate::task::decimal_f64;
use crate::task::seeds::{self, Stream, train_scene_seed};
use rand::Rng;
use rand_pcg::Pcg64;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::sync::atomic::{AtomicBool, Ordering};

use super::*;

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
    pub(super) config: ImitateConfig,
    arch: Arch,
    net: QNet,
    adam: Adam,
    sample: Pcg64,
    view: CameraView,
    env_cfg: EnvConfig,
    plan_cfg: PlanConfig,
    observer: BatchObserver,
    pub(super) data: Vec<Labelled>,
    pub(super) steps: u64,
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
        let view = config.task.camera;
        let observer = BatchObserver::new(
            view,
            &env_cfg.scenes.geometry,
            w,
            h,
            rayon::current_num_threads(),
        )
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
            view,
            env_cfg,
            plan_cfg,
            observer,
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
                    let policy = GreedyPolicy::new(
                        &self.arch,
                        params.to_vec(),
                        self.view,
                        &self.env_cfg.scenes.geometry,
                    )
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
            self.observer.chw(&states, &mut self.obs);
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
    pub(super) fn on_policy_data(&self) -> u64 {
        self.data.iter().filter(|l| l.on_policy).count() as u64
    }
}
