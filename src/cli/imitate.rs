//! `rearrange imitate`: DAgger with the planner as the expert (ours, beyond the paper; see
//! `rearrange::imitate`), into a run directory.
//!
//! ```text
//! rearrange imitate --seed 7                                # 1,000 demos, BC, 4 iterations
//! rearrange imitate --seed 7 --no-aggregate --out runs/c    # the step-matched control
//! rearrange imitate --init fixtures/model/policy.safetensors --initial-steps 0
//! rearrange imitate --init runs/a/policy.safetensors --init-data runs/a/data.jsonl --seed 8
//! rearrange eval --model runs/imitate-seed-7/policy.safetensors --planner-budget 3000
//! ```

use std::io::IsTerminal;
use std::path::PathBuf;
use std::sync::Mutex;

use anyhow::Context;
use clap::{Args, ValueEnum};

use super::common::{Lines, expert_clearance, print_rows};
use rearrange::dqn::ConfigFile;
use rearrange::imitate::{self, Event, ImitateConfig, ImitationLoss};
use rearrange::sim::generate::Distribution;

/// The imitation loss, on the command line.
#[derive(Clone, Copy, Debug, ValueEnum)]
pub enum LossChoice {
    /// Softmax cross-entropy on the 5 outputs (behaviour cloning).
    CrossEntropy,
    /// DQfD's large-margin loss alone (margin `margin`).
    Margin,
}

/// Arguments of `rearrange imitate`.
#[derive(Debug, Args)]
pub struct ImitateArgs {
    /// Run seed: scenes, initial weights and minibatches derive from it.
    #[arg(long, value_name = "S")]
    pub seed: Option<u64>,
    /// TOML file with config values (missing keys take the defaults; unknown keys are errors).
    /// `rearrange imitate --print-config` shows every key.
    #[arg(long, value_name = "FILE.toml")]
    pub config: Option<PathBuf>,
    /// Run directory (default: runs/imitate-seed-S). Must not exist or be empty.
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// Start from this model (e.g. a trained DQN) instead of fresh weights.
    #[arg(long, value_name = "MODEL.safetensors")]
    pub init: Option<PathBuf>,
    /// Start the data set with this one (an earlier run's `data.jsonl`), before the new
    /// demonstrations: a continuation that keeps what earlier runs gathered.
    #[arg(long, value_name = "DATA.jsonl")]
    pub init_data: Option<PathBuf>,
    /// Scenes the planner demonstrates first (`demo_scenes`).
    #[arg(long, value_name = "N")]
    pub demo_scenes: Option<u32>,
    /// Behaviour-cloning steps on the demonstrations before the first rollouts
    /// (`initial_steps`).
    #[arg(long, value_name = "N")]
    pub initial_steps: Option<u32>,
    /// DAgger iterations (`iterations`).
    #[arg(long, value_name = "N")]
    pub iterations: Option<u32>,
    /// Episodes the network plays per iteration (`rollouts`).
    #[arg(long, value_name = "N")]
    pub rollouts: Option<u32>,
    /// The rollout scenes' distribution (`rollout_scenes`): the test sets' random obstacles
    /// (the default; from training scene seeds, which no evaluation set uses), or the training
    /// rule.
    #[arg(long, value_enum, value_name = "D")]
    pub rollout_scenes: Option<Distribution>,
    /// The share of the demonstration scenes whose obstacles are placed at random, as in the
    /// test sets (`demo_test_share`, 0..=1; the others follow the training rule).
    #[arg(long, value_name = "S")]
    pub demo_test_share: Option<f32>,
    /// Minibatch steps per iteration (`steps_per_iteration`).
    #[arg(long, value_name = "N")]
    pub steps_per_iteration: Option<u32>,
    /// The step-matched control: play and label the rollouts, but train on the
    /// demonstrations only (`aggregate = false`).
    #[arg(long)]
    pub no_aggregate: bool,
    /// Label rollout states with every first action of a shortest plan and learn with the
    /// set-valued cross-entropy (`label_ties = true`; up to 4 more plans per label).
    #[arg(long)]
    pub label_ties: bool,
    /// Weight of the fatal-action term, `−W·log(1 − p(fatal))`, added to the cross-entropy
    /// (`fatal_weight`; 0 leaves it out).
    #[arg(long, value_name = "W")]
    pub fatal_weight: Option<f32>,
    /// Count as fatal also the actions after which the planner cannot solve, on the rollout
    /// states (`fatal_lookahead = true`; up to 4 more plans per label; needs a fatal weight).
    #[arg(long)]
    pub fatal_lookahead: bool,
    /// Mirror each minibatch state left-right with probability ½, its labels with it
    /// (`mirror_augment = true`): the mirrored scenes' data for free.
    #[arg(long)]
    pub mirror_augment: bool,
    /// The expert's clearance margin, cm (`planner_clearance`; 0 = off): plan steps inside M cm
    /// of an obstacle cost more, so the labels keep away from obstacles.
    #[arg(long, value_name = "M")]
    pub planner_clearance: Option<f32>,
    /// The expert's extra step cost per cm inside the margin (`planner_clearance_penalty`).
    #[arg(long, value_name = "K")]
    pub planner_clearance_penalty: Option<f32>,
    /// The imitation loss (`loss`).
    #[arg(long, value_enum, value_name = "LOSS")]
    pub loss: Option<LossChoice>,
    /// Worker threads (default: all cores). Results do not depend on it.
    #[arg(long, value_name = "N")]
    pub threads: Option<usize>,
    /// Print the resolved config as TOML and exit.
    #[arg(long)]
    pub print_config: bool,
}

fn resolve_config(args: &ImitateArgs) -> anyhow::Result<ImitateConfig> {
    let mut config = match &args.config {
        Some(path) => {
            ImitateConfig::load(path).with_context(|| format!("config {}", path.display()))?
        }
        None => ImitateConfig::default(),
    };
    let set = |field: &mut u32, v: Option<u32>| {
        if let Some(v) = v {
            *field = v;
        }
    };
    if let Some(s) = args.seed {
        config.seed = s;
    }
    set(&mut config.demo_scenes, args.demo_scenes);
    set(&mut config.initial_steps, args.initial_steps);
    set(&mut config.iterations, args.iterations);
    set(&mut config.rollouts, args.rollouts);
    set(&mut config.steps_per_iteration, args.steps_per_iteration);
    if let Some(d) = args.rollout_scenes {
        config.rollout_scenes = d;
    }
    if let Some(s) = args.demo_test_share {
        config.demo_test_share = s;
    }
    if args.no_aggregate {
        config.aggregate = false;
    }
    if args.label_ties {
        config.label_ties = true;
    }
    if let Some(w) = args.fatal_weight {
        config.fatal_weight = w;
    }
    if args.fatal_lookahead {
        config.fatal_lookahead = true;
    }
    if args.mirror_augment {
        config.mirror_augment = true;
    }
    if let Some(m) = args.planner_clearance {
        config.planner_clearance = m;
    }
    if let Some(k) = args.planner_clearance_penalty {
        config.planner_clearance_penalty = k;
    }
    if let Some(l) = args.loss {
        config.loss = match l {
            LossChoice::CrossEntropy => ImitationLoss::CrossEntropy,
            LossChoice::Margin => ImitationLoss::Margin,
        };
    }
    config.validate()?;
    Ok(config)
}

/// Runs `rearrange imitate`.
pub fn run(args: ImitateArgs) -> anyhow::Result<()> {
    let config = resolve_config(&args)?;
    if args.print_config {
        print!("{}", config.to_toml_string());
        return Ok(());
    }
    super::common::init_threads(args.threads)?;
    let init = match &args.init {
        Some(path) => Some(
            rearrange::nn::load(path)
                .with_context(|| format!("cannot load the model {}", path.display()))?,
        ),
        None => None,
    };
    let data = match &args.init_data {
        Some(path) => {
            let data = imitate::load_data(path)?;
            imitate::check_data_fits(&config, &data)
                .with_context(|| format!("data set {}", path.display()))?;
            data
        }
        None => Vec::new(),
    };
    let dir = args
        .out
        .clone()
        .unwrap_or_else(|| PathBuf::from(format!("runs/imitate-seed-{}", config.seed)));
    let stop = super::common::stop_on_ctrl_c(
        "stopping; the run directory keeps the last finished iteration",
        "exiting",
    )?;
    let mut extras = String::new();
    if config.rollout_scenes == Distribution::Train {
        extras.push_str(", rollouts on training-rule scenes");
    }
    if config.demo_test_scenes() > 0 {
        extras.push_str(&format!(
            ", {} of the demonstrations on test-rule scenes",
            config.demo_test_scenes()
        ));
    }
    if config.label_ties {
        extras.push_str(" on every shortest action");
    }
    if let Some(expert) = expert_clearance(&config) {
        extras.push_str(&format!(", {expert}"));
    }
    if config.mirror_augment {
        extras.push_str(", mirrored minibatch states");
    }
    if config.fatal_weight > 0.0 {
        extras.push_str(&format!(", fatal-action weight {}", config.fatal_weight));
        if config.fatal_lookahead {
            extras.push_str(" with dead ends");
        }
    }
    eprintln!(
        "DAgger seed {} into {}{}{}: {} demonstrations, {} initial steps, {} iterations of {} rollouts and {} steps ({}aggregating, {} loss{}, learning rate {}, {})",
        config.seed,
        dir.display(),
        args.init
            .as_ref()
            .map_or(String::new(), |p| format!(" from {}", p.display())),
        args.init_data.as_ref().map_or(String::new(), |p| format!(
            " with the {} labelled states of {}",
            data.len(),
            p.display()
        )),
        config.demo_scenes,
        config.initial_steps,
        config.iterations,
        config.rollouts,
        config.steps_per_iteration,
        if config.aggregate { "" } else { "not " },
        // The config file's spelling (serde's), not a second table of names.
        serde_json::to_value(config.loss)?
            .as_str()
            .unwrap_or_default(),
        extras,
        config.learning_rate,
        super::common::threads_in_words()
    );
    let state = Mutex::new(Lines::default());
    let terminal = std::io::stderr().is_terminal();
    let progress = |e: Event| state.lock().expect("progress lock").on(e, terminal);
    let result = imitate::run_from(config, init, data, &dir, &stop, &progress);
    if let Some(b) = state.lock().expect("progress lock").bar.take() {
        b.finish_and_clear();
    }
    let finished = result.with_context(|| format!("DAgger run {}", dir.display()))?;
    print_rows(&finished.rows);
    if finished.stopped {
        eprintln!(
            "stopped early; {} holds the last finished iteration",
            dir.display()
        );
    }
    println!("model: {}", dir.join(imitate::MODEL_FILE).display());
    Ok(())
}
