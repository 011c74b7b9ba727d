//! `rearrange train`: a training run into a run directory, by the paper's method (Algorithm 1,
//! `--method dqn`), by our reinforcement-learning recipe on the same trainer (`--method rl`,
//! `TrainConfig::rl_recipe`) or by imitation (`--method dagger`: a chain of DAgger runs,
//! `rearrange::imitate::chain`).

use std::io::IsTerminal;
use std::path::PathBuf;
use std::sync::Mutex;

use std::time::Instant;

use anyhow::{Context, bail};
use clap::{Args, ValueEnum};
use indicatif::{ProgressBar, ProgressStyle};

use super::common::{init_threads, stop_on_ctrl_c, threads_in_words};
use rearrange::dqn::run::{self, Event, RunError, RunOptions};
use rearrange::dqn::{ConfigFile, TrainConfig};
use rearrange::imitate::ImitateConfig;
use rearrange::imitate::chain::{self, Chain, ChainEvent};

use super::common::{Lines, expert_clearance, print_rows};

/// The learner `train` runs.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum Method {
    /// The paper's method: Q-learning with informed exploration, buffer control and the
    /// ratio-dependent update schedule (Algorithm 1; Table I's defaults), 10,000 episodes.
    Dqn,
    /// Ours, beyond the paper: imitation of the full-state planner, the from-scratch DAgger
    /// recipe, three `imitate` runs chained, with the planner as the expert keeping 1 cm clear of
    /// obstacles, seen through the top-down camera, and the last link's last 3 checkpoints
    /// averaged (`rearrange::imitate::chain::Chain::from_scratch`). Seed 7: 94.3 % of the
    /// 2-obstacle test scenes after 63 minutes on 2 cores (with `--planner-clearance 0`:
    /// 92.0 % after 74).
    Dagger,
    /// Ours, and the default: deep Q-learning from the camera image without an expert, the
    /// best recipe here (the paper's network and trainer with Double DQN, 3-step returns,
    /// hindsight relabelling, easy and test-generator scenes, augmented minibatches, a learning
    /// rate raised eightfold from episode 1,501 and γ = 0.95; `rearrange train --print-config`
    /// shows it), 8,000 episodes. Seeds 7, 8 and 9: 89.6, 88.7 and 81.4 % of 1,500 scenes with
    /// 2 obstacles, 86.6 % pooled (docs/experiments/rl.md).
    Rl,
}

impl Method {
    /// The default of `--method`.
    pub const DEFAULT: Method = Method::Rl;
}

/// Arguments of `rearrange train`.
#[derive(Debug, Args)]
pub struct TrainArgs {
    /// The learner.
    #[arg(long, value_enum, default_value_t = Method::DEFAULT, value_name = "M")]
    pub method: Method,
    /// Run seed: scenes, initial weights and every random stream derive from it (with
    /// `--method dagger`, the links' seeds are S, S + 2 and S + 4).
    #[arg(long, value_name = "S")]
    pub seed: Option<u64>,
    /// TOML file with config values (missing keys take the paper's Table I defaults; unknown
    /// keys are errors). With `--method dagger`, a chain of imitate configs (`[[links]]`); not
    /// with `--method rl`, whose config is built in. `rearrange train --print-config` shows
    /// every key.
    #[arg(long, value_name = "FILE.toml")]
    pub config: Option<PathBuf>,
    /// Run directory (default: runs/rl-seed-S; runs/seed-S with `--method dqn`,
    /// runs/dagger-seed-S with `--method dagger`). Must not exist or be empty; with `--method
    /// dagger` it may also hold the same chain, whose finished links are then kept.
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// (dqn, rl) Number of training episodes K (paper: 10,000; the RL recipe: 8,000).
    #[arg(long, value_name = "N")]
    pub episodes: Option<u32>,
    /// (dqn, rl) Ablation: store every experience and learn after every episode (paper Sec. V-D).
    #[arg(long)]
    pub no_buffer_control: bool,
    /// (dqn, rl) Ablation: sample exploration actions uniformly instead of by the potential field.
    #[arg(long)]
    pub uniform_exploration: bool,
    /// (dqn) Ours, beyond the paper: make episode k a planner demonstration with probability
    /// P·(1 − P_exploit(k)), with the large-margin loss on its actions (config section
    /// `[demonstrations]`; 0 is the paper's method).
    #[arg(long, value_name = "P")]
    pub demonstrations: Option<f64>,
    /// (dqn) Ours, DAgger-style: in a demonstration the network takes each step with probability Q
    /// and the planner plans again from where it leads (`demonstrations.agent_share`; 0: the
    /// planner plays the whole demonstration).
    #[arg(long, value_name = "Q")]
    pub agent_share: Option<f64>,
    /// (dqn) Ours, DQfD's pre-training phase: the first M episodes are planner demonstrations that
    /// learn nothing until the last, which runs the --pretrain-steps steps
    /// (`demonstrations.pretrain_episodes`; 0: none).
    #[arg(long, value_name = "M")]
    pub pretrain_episodes: Option<u32>,
    /// (dqn) Minibatch steps at the end of the pre-training phase (`demonstrations.pretrain_steps`).
    #[arg(long, value_name = "S")]
    pub pretrain_steps: Option<u32>,
    /// (dqn, rl) Continue the run in DIR from its last checkpoint (its own config.toml is used;
    /// only --episodes may change, to extend it).
    #[arg(long, value_name = "DIR", conflicts_with_all = ["out", "config", "seed", "no_buffer_control", "uniform_exploration", "demonstrations", "agent_share", "pretrain_episodes", "pretrain_steps"])]
    pub resume: Option<PathBuf>,
    /// (dqn) Ours: start the run in --out from the last training state of the run in SRC,
    /// going on with --config, which may differ from SRC's config in its [scenes] section, its
    /// episode budget, its learning-rate changes (learning.lr_decay, lr_decay_after,
    /// final_learning_rate; lr_fall, lr_fall_after, lr_fall_to), its repeat-avoiding greedy
    /// steps (learning.exploit_avoid_repeats, exploit_avoid_repeats_after), its minibatches'
    /// share of terminal failures (replay.failure_share, failure_share_after) and its late steps
    /// an action (update.late_steps_per_action, late_steps_after) only (the seed is SRC's unless
    /// --seed says it). Refused unless every episode SRC has played has the same scene, learning
    /// rate, greedy rule, minibatch draws and steps an action under the
    /// new config, so the result is, bit for bit, the new config's run from nothing; SRC is
    /// only read.
    #[arg(long, value_name = "SRC", requires_all = ["out", "config"], conflicts_with = "resume")]
    pub fork: Option<PathBuf>,
    /// (dqn, rl) Save the full training state after every episode whose number is a multiple of N
    /// (also at the end and on Ctrl-C; default 500).
    #[arg(long, value_name = "N")]
    pub checkpoint_every: Option<u32>,
    /// Worker threads (default: all cores). Results do not depend on it.
    #[arg(long, value_name = "N")]
    pub threads: Option<usize>,
    /// The camera the network sees through, for every link of a chain (config `task.camera`;
    /// default: the config's, top-down for the dagger chain and rl, oblique for dqn). The
    /// checkpoints record it, and `eval`, `rollout` and `robustness` see through it.
    #[arg(long, value_enum, conflicts_with = "resume")]
    pub camera: Option<super::common::CameraChoice>,
    /// (dagger) The expert's clearance margin in cm, for every link of the chain
    /// (`planner_clearance`; default: the config's, 1 for the from-scratch chain): plan steps
    /// inside M cm of an obstacle cost more, so the labels keep away from obstacles. 0 turns it
    /// off: the plain expert, which plans the shortest path however close it passes.
    #[arg(long, value_name = "M")]
    pub planner_clearance: Option<f32>,
    /// (dagger) The expert's extra step cost per cm inside the margin, for every link
    /// (`planner_clearance_penalty`; default: the config's, 2 for the from-scratch chain).
    #[arg(long, value_name = "K")]
    pub planner_clearance_penalty: Option<f32>,
    /// Print the resolved config as TOML and exit.
    #[arg(long)]
    pub print_config: bool,
}

impl TrainArgs {
    /// The first of the options that make the planner an expert of the Q-learner that is
    /// given, as its flag (`--method dqn` takes them, `--method rl` does not).
    fn expert_option(&self) -> Option<&'static str> {
        first_given(&[
            (self.demonstrations.is_some(), "--demonstrations"),
            (self.agent_share.is_some(), "--agent-share"),
            (self.pretrain_episodes.is_some(), "--pretrain-episodes"),
            (self.pretrain_steps.is_some(), "--pretrain-steps"),
        ])
    }

    /// The first option given that only the other method than `method` takes, as its flag
    /// (`--episodes` … are the Q-learner's, `--planner-clearance` … the chain's).
    fn option_of_the_other_method(&self, method: Method) -> Option<&'static str> {
        match method {
            Method::Dqn | Method::Rl => first_given(&[
                (self.planner_clearance.is_some(), "--planner-clearance"),
                (
                    self.planner_clearance_penalty.is_some(),
                    "--planner-clearance-penalty",
                ),
            ]),
            Method::Dagger => first_given(&[
                (self.episodes.is_some(), "--episodes"),
                (self.no_buffer_control, "--no-buffer-control"),
                (self.uniform_exploration, "--uniform-exploration"),
            ])
            .or_else(|| self.expert_option())
            .or_else(|| {
                first_given(&[
                    (self.resume.is_some(), "--resume"),
                    (self.fork.is_some(), "--fork"),
                    (self.checkpoint_every.is_some(), "--checkpoint-every"),
                ])
            }),
        }
    }
}

/// The flag of the first `(given, flag)` pair that is given.
fn first_given(flags: &[(bool, &'static str)]) -> Option<&'static str> {
    flags
        .iter()
        .find(|(given, _)| *given)
        .map(|&(_, flag)| flag)
}

fn resolve_config(args: &TrainArgs) -> anyhow::Result<TrainConfig> {
    let mut config = match (args.method, &args.config) {
        (Method::Rl, Some(path)) => bail!(
            "--config {} with --method rl: the recipe is built in; to change it, write it out \
             with `train --method rl --print-config`, edit it and run `train --method dqn \
             --config FILE`",
            path.display()
        ),
        (Method::Rl, None) => TrainConfig::rl_recipe(TrainConfig::default().seed),
        (_, Some(path)) => {
            TrainConfig::load(path).with_context(|| format!("config {}", path.display()))?
        }
        (_, None) => TrainConfig::default(),
    };
    if let Some(s) = args.seed {
        config.seed = s;
    }
    if let Some(e) = args.episodes {
        config.episodes = e;
    }
    if args.no_buffer_control {
        config.buffer_control = false;
    }
    if args.uniform_exploration {
        config.informed_exploration = false;
    }
    if let Some(p) = args.demonstrations {
        config.demonstrations.probability = p;
    }
    if let Some(q) = args.agent_share {
        config.demonstrations.agent_share = q;
    }
    if let Some(m) = args.pretrain_episodes {
        config.demonstrations.pretrain_episodes = m;
    }
    if let Some(s) = args.pretrain_steps {
        config.demonstrations.pretrain_steps = s;
    }
    if let Some(c) = args.camera {
        config.task.camera = c.view();
    }
    if args.method == Method::Rl
        && let Some(flag) = args.expert_option()
    {
        bail!(
            "{flag} makes the planner an expert, and --method rl learns without one \
             (--method dqn takes it)"
        );
    }
    if let Some(flag) = args.option_of_the_other_method(args.method) {
        let method = args
            .method
            .to_possible_value()
            .expect("no method is skipped");
        bail!(
            "{flag} is an option of --method dagger (the planner as the expert), not of \
             --method {}",
            method.get_name()
        );
    }
    config.validate()?;
    Ok(config)
}

/// Runs `rearrange train`.
pub fn run(args: TrainArgs) -> anyhow::Result<()> {
    match args.method {
        Method::Dqn | Method::Rl => run_dqn(args),
        Method::Dagger => run_dagger(args),
    }
}

/// The chain `--method dagger` runs: the file's, or the from-scratch recipe for the seed.
fn resolve_chain(args: &TrainArgs) -> anyhow::Result<Chain> {
    if let Some(flag) = args.option_of_the_other_method(Method::Dagger) {
        bail!(
            "{flag} is an option of --method dqn (the paper's method), not of --method dagger \
             (a stopped DAgger chain goes on when the same command is run again)"
        );
    }
    let mut chain = match (&args.config, args.seed) {
        (Some(_), Some(seed)) => bail!(
            "--seed {seed} with --method dagger --config: the links' seeds are set in the file"
        ),
        (Some(path), None) => {
            Chain::load(path).with_context(|| format!("config {}", path.display()))?
        }
        (None, seed) => Chain::from_scratch(seed.unwrap_or(ImitateConfig::default().seed)),
    };
    for link in &mut chain.links {
        if let Some(c) = args.camera {
            link.task.camera = c.view();
        }
        if let Some(m) = args.planner_clearance {
            link.planner_clearance = m;
            if m == 0.0 {
                // No margin: the penalty does nothing, and takes its neutral default, so
                // `--planner-clearance 0` prints the plain expert's configs as committed.
                link.planner_clearance_penalty = ImitateConfig::default().planner_clearance_penalty;
            }
        }
        if let Some(k) = args.planner_clearance_penalty {
            link.planner_clearance_penalty = k;
        }
    }
    chain.validate()?;
    Ok(chain)
}

/// Runs `rearrange train --method dagger`: a chain of DAgger runs, then their average.
fn run_dagger(args: TrainArgs) -> anyhow::Result<()> {
    let chain = resolve_chain(&args)?;
    if args.print_config {
        print!("{}", chain.to_toml_string());
        return Ok(());
    }
    init_threads(args.threads)?;
    let dir = args
        .out
        .clone()
        .unwrap_or_else(|| PathBuf::from(format!("runs/dagger-seed-{}", chain.links[0].seed)));
    let stop = stop_on_ctrl_c(
        "stopping after the current iteration; the finished links are kept",
        "exiting",
    )?;
    eprintln!(
        "DAgger with the planner as the expert (ours; --method dqn is the paper's method): {} runs chained into {}, then the mean of the last {} checkpoints ({})",
        chain.links.len(),
        dir.display(),
        chain.average_last,
        threads_in_words()
    );
    let start = Instant::now();
    let lines = Mutex::new(Lines::default());
    let terminal = std::io::stderr().is_terminal();
    let progress = |e: ChainEvent<'_>| {
        let mut lines = lines.lock().expect("progress lock");
        match e {
            ChainEvent::Link {
                index,
                total,
                dir,
                done,
            } => {
                if let Some(b) = lines.bar.take() {
                    b.finish_and_clear();
                }
                let c = &chain.links[index];
                if done {
                    eprintln!(
                        "link {}/{total}: {} is finished; kept",
                        index + 1,
                        dir.display()
                    );
                } else {
                    eprintln!(
                        "link {}/{total}: seed {}, {}, {} demonstrations, {} initial steps, {} iterations of {} rollouts and {} steps into {}{}",
                        index + 1,
                        c.seed,
                        expert_clearance(c).unwrap_or_else(|| "plain expert".to_string()),
                        c.demo_scenes,
                        c.initial_steps,
                        c.iterations,
                        c.rollouts,
                        c.steps_per_iteration,
                        dir.display(),
                        if index == 0 {
                            ""
                        } else {
                            ", from the last link's model"
                        }
                    );
                }
            }
            ChainEvent::Run(e) => lines.on(e, terminal),
        }
    };
    let result = chain::run_chain(&chain, &dir, &stop, &progress);
    if let Some(b) = lines.lock().expect("progress lock").bar.take() {
        b.finish_and_clear();
    }
    let finished = result.with_context(|| format!("DAgger chain {}", dir.display()))?;
    for (k, f) in &finished.links {
        println!("link {}:", k + 1);
        print_rows(&f.rows);
    }
    match &finished.model {
        Some(model) => {
            let names: Vec<String> = chain
                .averaged(&dir)
                .iter()
                .map(|p| p.display().to_string())
                .collect();
            println!(
                "model: {} (the mean of {})",
                model.display(),
                names.join(", ")
            );
        }
        None => eprintln!(
            "stopped early; run the same command again to go on (remove the unfinished link's directory first)"
        ),
    }
    println!("wall time       {:.1} s", start.elapsed().as_secs_f64());
    Ok(())
}

/// Runs `rearrange train --method dqn`, the paper's Algorithm 1, and `--method rl`, the same
/// trainer with the RL recipe's config.
fn run_dqn(args: TrainArgs) -> anyhow::Result<()> {
    let checkpoint_every = args.checkpoint_every.unwrap_or(500);
    if checkpoint_every == 0 {
        bail!("--checkpoint-every 0: must be at least 1");
    }
    if args.print_config {
        print!("{}", resolve_config(&args)?.to_toml_string());
        return Ok(());
    }
    init_threads(args.threads)?;

    let stop = stop_on_ctrl_c(
        "finishing the episode and saving a checkpoint",
        "exiting without saving",
    )?;

    let mut progress = Progress::new();
    let result = if let Some(dir) = &args.resume {
        let opts = RunOptions {
            dir: dir.clone(),
            checkpoint_every,
        };
        eprintln!("resuming {}", dir.display());
        run::resume(args.episodes, &opts, &stop, &mut |e| progress.on(e))
    } else if let Some(src) = &args.fork {
        let mut config = resolve_config(&args)?;
        if args.seed.is_none() {
            config.seed = run::run_config(src)?.seed;
        }
        let dir = args.out.clone().expect("clap requires --out with --fork");
        eprintln!(
            "forking {} into {} with the config {}, to {} episodes ({})",
            src.display(),
            dir.display(),
            args.config
                .as_deref()
                .expect("clap requires --config")
                .display(),
            config.episodes,
            threads_in_words()
        );
        let opts = RunOptions {
            dir,
            checkpoint_every,
        };
        run::fork(src, config, &opts, &stop, &mut |e| progress.on(e))
    } else {
        let config = resolve_config(&args)?;
        let (default_dir, what) = match args.method {
            Method::Rl => (
                format!("runs/rl-seed-{}", config.seed),
                "the RL recipe (ours; --method dqn is the paper's method): ",
            ),
            _ => (format!("runs/seed-{}", config.seed), ""),
        };
        let dir = args
            .out
            .clone()
            .unwrap_or_else(|| PathBuf::from(default_dir));
        eprintln!(
            "{what}training seed {} for {} episodes into {} (buffer control: {}, informed exploration: {}, {})",
            config.seed,
            config.episodes,
            dir.display(),
            config.buffer_control,
            config.informed_exploration,
            threads_in_words()
        );
        let opts = RunOptions {
            dir,
            checkpoint_every,
        };
        run::start(config, &opts, &stop, &mut |e| progress.on(e))
    };
    progress.finish();
    match result {
        Ok(report) => {
            let c = report.counters;
            let t = report.timing.split;
            let wall = report.timing.wall_time_s.max(1e-9);
            println!("episodes        {}", c.episodes);
            println!(
                "actions         {} ({:.0}/s)",
                c.actions,
                c.actions as f64 / wall
            );
            println!(
                "learning steps  {} ({:.1}/s)",
                c.learning_steps,
                c.learning_steps as f64 / wall
            );
            println!("wall time       {:.1} s", wall);
            println!(
                "time split      simulation {:.1} s, rendering {:.1} s, acting {:.1} s, learning {:.1} s, evaluation {:.1} s",
                t.simulation, t.rendering, t.acting, t.learning, t.evaluation
            );
            if let Some(r) = report.last_eval {
                println!("last evaluation {:.1} % success", 100.0 * r);
            }
            let g = report.targets;
            if g.sampled > 0 {
                let pct = |a: u64, b: u64| 100.0 * a as f64 / b.max(1) as f64;
                println!(
                    "minibatch targets {} sampled, {:.2} % successes; {} relabelled, {:.2} % of them successes ({:.2} % with the object already on the new target at x_t)",
                    g.sampled,
                    pct(g.successes, g.sampled),
                    g.relabelled,
                    pct(g.relabelled_successes, g.relabelled),
                    pct(g.relabelled_trivial, g.relabelled)
                );
            }
            Ok(())
        }
        Err(e @ RunError::Interrupted { .. }) => Err(e.into()),
        Err(e) => Err(e.into()),
    }
}

/// A progress bar on a terminal, plain lines otherwise.
struct Progress {
    bar: Option<ProgressBar>,
    last_line: Instant,
    last_eval: String,
}

impl Progress {
    fn new() -> Self {
        Progress {
            bar: None,
            last_line: Instant::now(),
            last_eval: "-".into(),
        }
    }

    fn on(&mut self, event: Event<'_>) {
        match event {
            Event::Start { done, total } => {
                if std::io::stderr().is_terminal() {
                    let bar = ProgressBar::new(u64::from(total));
                    bar.set_style(
                        ProgressStyle::with_template(
                            "{bar:30} {pos}/{len} episodes  {msg}  [{elapsed_precise}, ETA {eta}]",
                        )
                        .expect("valid template"),
                    );
                    bar.set_position(u64::from(done));
                    bar.reset_eta();
                    self.bar = Some(bar);
                }
            }
            Event::Episode(row, _) => {
                let msg = format!(
                    "buffer {} ({:.0} % success)  P_exploit {:.2}  eval {}",
                    row.buffer_len,
                    100.0 * row.buffer_success_ratio,
                    row.p_exploit,
                    self.last_eval
                );
                match &self.bar {
                    Some(bar) => {
                        bar.set_position(u64::from(row.episode));
                        bar.set_message(msg);
                    }
                    None => {
                        if self.last_line.elapsed().as_secs() >= 30 || row.episode % 500 == 0 {
                            eprintln!(
                                "episode {}  {}  ({:.0} s)",
                                row.episode, msg, row.wall_time_s
                            );
                            self.last_line = Instant::now();
                        }
                    }
                }
            }
            Event::Eval(row) => {
                self.last_eval = format!(
                    "{:.1} % [{:.1}, {:.1}]",
                    100.0 * row.success_rate,
                    100.0 * row.wilson_low,
                    100.0 * row.wilson_high
                );
                let line = format!(
                    "evaluation after episode {}: {} success on {} scenes, mean actions {}",
                    row.episode,
                    self.last_eval,
                    row.scenes,
                    row.mean_steps_success
                        .map_or("-".to_string(), |m| format!("{m:.1}"))
                );
                match &self.bar {
                    Some(bar) => bar.println(line),
                    None => eprintln!("{line}"),
                }
            }
            Event::Checkpoint(_) => {}
        }
    }

    fn finish(&mut self) {
        if let Some(bar) = self.bar.take() {
            bar.finish_and_clear();
        }
    }
}
