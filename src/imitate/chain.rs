//! A chain of DAgger runs: each link is one [`run_from`] that starts from the previous link's
//! last checkpoint with a data set of its own, and the chain's model is the mean of the last
//! link's last few checkpoints (checkpoint averaging, as `rearrange average` does).
//!
//! [`Chain::from_scratch`] is the from-scratch recipe (docs/experiments/dagger.md): seeds `S`, `S + 2` and `S + 4`, for 6, 14 and 8
//! iterations, the later links without behaviour-cloning steps of their own, the top-down
//! camera, the clearance expert, and the mean of the last 3 checkpoints. Run
//! link by link with `rearrange imitate --init` and `rearrange average`, it gives the same
//! files bit for bit (tested); [`run_chain`] does it in one call and one directory:
//!
//! ```text
//! DIR/chain.toml               the chain (every link's config), written first
//! DIR/link-1/ … DIR/link-L/    one imitate run directory per link
//! DIR/policy.safetensors       the mean of link L's last `average_last` checkpoints
//! ```
//!
//! A link whose directory holds all its iterations is not run again, so a chain stopped by
//! Ctrl-C between links, or in the middle of one whose partial directory has been removed,
//! goes on where it stopped when started again with the same chain.

use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;

use serde::{Deserialize, Serialize};

use super::{
    CONFIG_FILE, Event, Finished, ITERATIONS_FILE, ImitateConfig, ImitateError, MODEL_FILE,
    run_from,
};
use crate::pixels::CameraView;
use crate::task::{ConfigError, ConfigFile, check};
use crate::util::write_atomic;

/// The from-scratch chain's expert margin, cm (`planner_clearance`): plan steps inside it cost more.
pub const CLEARANCE_CM: f32 = 1.0;
/// The from-scratch chain's expert step cost per cm inside the margin
/// (`planner_clearance_penalty`).
pub const CLEARANCE_PENALTY: f32 = 2.0;

/// The chain's own file in its directory.
pub const CHAIN_FILE: &str = "chain.toml";

/// A chain of DAgger runs and how its model is made. Missing keys are errors, except inside
/// a link, where they take [`ImitateConfig`]'s defaults.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Chain {
    /// The model is the mean of the last link's last `average_last` checkpoints
    /// (`policy-itN.safetensors` for its last `average_last` iterations; 1: its last one).
    pub average_last: u32,
    /// The runs, in order. Link 1 starts from fresh weights (its seed's); link `k > 1` from
    /// link `k − 1`'s last checkpoint, with a fresh data set (its own demonstrations).
    pub links: Vec<ImitateConfig>,
}

impl Chain {
    /// The from-scratch recipe, for run seed `seed`: `imitate` defaults (1,000
    /// demonstrations, 150 test-rule rollouts and 1,500 steps per iteration) seen through the
    /// top-down camera ([`CameraView::TopDown`]; `train --method dagger --camera oblique` gives
    /// the paper's kind of view), labelled by the clearance expert (a 1 cm margin, penalty 2 per
    /// cm inside it: [`CLEARANCE_CM`], [`CLEARANCE_PENALTY`]; `train --method dagger
    /// --planner-clearance 0` gives the plain expert), seed `seed` for 6 iterations after 4,000
    /// behaviour-cloning steps, then seed `seed + 2` for 14 iterations and seed `seed + 4` for
    /// 8, without behaviour-cloning steps of their own, and the mean of the last 3 checkpoints.
    /// About an hour on 2 cores (63 minutes for seed 7).
    pub fn from_scratch(seed: u64) -> Chain {
        let link = |seed: u64, initial_steps: u32, iterations: u32| {
            let mut config = ImitateConfig {
                seed,
                initial_steps,
                iterations,
                ..ImitateConfig::default()
            };
            config.task.camera = CameraView::TopDown;
            config.planner_clearance = CLEARANCE_CM;
            config.planner_clearance_penalty = CLEARANCE_PENALTY;
            config
        };
        Chain {
            average_last: 3,
            links: vec![
                link(seed, ImitateConfig::default().initial_steps, 6),
                link(seed.wrapping_add(2), 0, 14),
                link(seed.wrapping_add(4), 0, 8),
            ],
        }
    }

    /// The directory of link `k` (0-based) in the chain directory `dir`: `dir/link-{k+1}`.
    pub fn link_dir(dir: &Path, k: usize) -> PathBuf {
        dir.join(format!("link-{}", k + 1))
    }

    /// The checkpoints the model averages, in `dir`'s last link.
    pub fn averaged(&self, dir: &Path) -> Vec<PathBuf> {
        let last_dir = Self::link_dir(dir, self.links.len() - 1);
        let n = self.links.last().expect("validated").iterations;
        (n + 1 - self.average_last..=n)
            .map(|i| last_dir.join(format!("policy-it{i}.safetensors")))
            .collect()
    }
}

impl ConfigFile for Chain {
    /// Checks the chain and every link; the error names the first bad field.
    fn validate(&self) -> Result<(), ConfigError> {
        check(
            "links",
            self.links.len(),
            (1..=100).contains(&self.links.len()),
            "1 to 100 links",
        )?;
        for link in &self.links {
            link.validate()?;
        }
        let last = self.links.last().expect("at least one link").iterations;
        check(
            "average_last",
            self.average_last,
            (1..=last + 1).contains(&self.average_last),
            "in 1..=(the last link's iterations + 1)",
        )?;
        Ok(())
    }
}

/// What [`run_chain`] reports as it goes.
#[derive(Clone, Copy, Debug)]
pub enum ChainEvent<'a> {
    /// Link `index` (0-based) of `total` starts in `dir`; `done`: it was finished already and
    /// is skipped.
    Link {
        /// Its index, 0-based.
        index: usize,
        /// The number of links.
        total: usize,
        /// Its run directory.
        dir: &'a Path,
        /// Finished before this call: not run again.
        done: bool,
    },
    /// Progress inside the current link.
    Run(Event),
}

/// How a chain ended.
#[derive(Clone, Debug, PartialEq)]
pub struct ChainFinished {
    /// Per link run by this call (skipped links are absent), its index and how it ended.
    pub links: Vec<(usize, Finished)>,
    /// The averaged model, or `None` if the stop flag ended the chain first.
    pub model: Option<PathBuf>,
}

/// `true` if `dir` holds a finished run of `config`: its config file says `config` and its
/// iterations file has the last iteration's row.
fn link_finished(dir: &Path, config: &ImitateConfig) -> bool {
    let same = std::fs::read_to_string(dir.join(CONFIG_FILE))
        .ok()
        .and_then(|text| ImitateConfig::from_toml_str(&text).ok())
        .is_some_and(|c| &c == config);
    let last = format!("{},", config.iterations);
    same && std::fs::read_to_string(dir.join(ITERATIONS_FILE))
        .is_ok_and(|csv| csv.lines().any(|l| l.starts_with(&last)))
        && dir
            .join(format!("policy-it{}.safetensors", config.iterations))
            .is_file()
}

/// Runs `chain` into `dir` (created if needed; see the module doc for its files). A `dir`
/// that already holds a chain must hold this one ([`ImitateError::OtherChain`] otherwise), and
/// its finished links are skipped; an unfinished link's directory must be removed first
/// ([`ImitateError::UnfinishedLink`]; it is never overwritten). The stop flag ends the current
/// link after its current iteration, and the chain there (no model is written).
pub fn run_chain(
    chain: &Chain,
    dir: &Path,
    stop: &AtomicBool,
    progress: &(dyn Fn(ChainEvent<'_>) + Sync),
) -> Result<ChainFinished, ImitateError> {
    chain.validate()?;
    let io = |path: &Path| {
        let path = path.to_path_buf();
        move |source| ImitateError::Io { path, source }
    };
    let chain_path = dir.join(CHAIN_FILE);
    match std::fs::read_to_string(&chain_path) {
        Ok(old) if Chain::from_toml_str(&old).is_ok_and(|c| &c == chain) => {}
        Err(_) if !crate::util::is_nonempty_dir(dir).map_err(io(dir))? => {
            std::fs::create_dir_all(dir).map_err(io(dir))?;
            write_atomic(&chain_path, chain.to_toml_string().as_bytes())
                .map_err(io(&chain_path))?;
        }
        // Another chain's file, or files without one: never this chain's directory.
        _ => {
            return Err(ImitateError::OtherChain {
                path: dir.to_path_buf(),
            });
        }
    }
    let mut links = Vec::new();
    for (k, config) in chain.links.iter().enumerate() {
        let link_dir = Chain::link_dir(dir, k);
        let done = link_finished(&link_dir, config);
        progress(ChainEvent::Link {
            index: k,
            total: chain.links.len(),
            dir: &link_dir,
            done,
        });
        if done {
            continue;
        }
        if crate::util::is_nonempty_dir(&link_dir).map_err(io(&link_dir))? {
            return Err(ImitateError::UnfinishedLink { path: link_dir });
        }
        let init = match k {
            0 => None,
            _ => Some(crate::nn::load(
                &Chain::link_dir(dir, k - 1).join(MODEL_FILE),
            )?),
        };
        let on = |e: Event| progress(ChainEvent::Run(e));
        let finished = run_from(config.clone(), init, Vec::new(), &link_dir, stop, &on)?;
        let stopped = finished.stopped;
        links.push((k, finished));
        if stopped {
            return Ok(ChainFinished { links, model: None });
        }
    }
    let averaged = chain.averaged(dir);
    // The checkpoints' tags (their camera), which `load_average` checked are one, go on.
    let (arch, params, tags) = crate::nn::load_average(&averaged)?;
    let model = dir.join(MODEL_FILE);
    crate::nn::save_tagged(&model, &arch, &params, &tags)?;
    Ok(ChainFinished {
        links,
        model: Some(model),
    })
}
