//! What the learners share below them: the task as a learner sees it ([`TaskConfig`]: episode
//! limit, action length, reward weights, camera), the config-file contract ([`ConfigFile`],
//! [`ConfigError`] and its range checks) and the seeded random streams of a run ([`seeds`]).

use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::sim::{EnvConfig, RewardWeights};

pub mod seeds;

/// The task as the learner sees it (Sec. III-B, Table I). Passed on to the simulator.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TaskConfig {
    /// Episode limit n_steps: an episode that has not ended after this many actions is a timeout
    /// failure. Table I: 150.
    pub max_steps: u32,
    /// Action scale d_a, cm: the length of one tool move. Table I: 1 cm.
    pub step_cm: f32,
    /// Reward weights α1 (tool → object), α2 (object → target), α3 (terminal). Table I:
    /// 0.1, 0.2, 1.
    pub reward_weights: [f32; 3],
    /// A cost subtracted from every step's reward (ours, beyond the paper: 0, its reward).
    /// Greedy policies of the reinforcement-learning recipes time out moving the tool back and
    /// forth between two opposite actions (docs/experiments/rl.md); with a cost c per step, such
    /// a cycle is worth about −c / (1 − γ) instead of about 0. Allowed: 0 to 1.
    #[serde(skip_serializing_if = "crate::sim::reward::is_zero")]
    pub step_penalty: f32,
    /// The observing camera. Ours: `oblique` (beside the robot, as the paper's figures), the
    /// default everywhere; `top_down` (orthographic, from straight above) is the alternative.
    /// Checkpoints of a `top_down` policy record it (the tag `camera`), and `eval`, `rollout`
    /// and `robustness` then see through it.
    pub camera: crate::pixels::CameraView,
}

impl TaskConfig {
    /// The simulator's settings for this task: its episode limit, step length and reward
    /// weights; the rest (ε_suc = 2 cm, ε_fail = 0.5 cm, physics) are the simulator's defaults.
    pub fn env_config(&self) -> EnvConfig {
        EnvConfig {
            n_steps: self.max_steps,
            d_a: self.step_cm,
            weights: RewardWeights {
                tool: self.reward_weights[0],
                target: self.reward_weights[1],
                term: self.reward_weights[2],
                step: self.step_penalty,
            },
            ..EnvConfig::default()
        }
    }
}

impl Default for TaskConfig {
    fn default() -> Self {
        TaskConfig {
            max_steps: 150,
            step_cm: 1.0,
            reward_weights: [0.1, 0.2, 1.0],
            step_penalty: 0.0,
            camera: crate::pixels::CameraView::Oblique,
        }
    }
}

/// Why a config was rejected.
#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    /// A value outside its allowed range.
    #[error("config field `{field}` = {value} is out of range: allowed {allowed}")]
    OutOfRange {
        /// Dotted path of the field, e.g. `replay.capacity`.
        field: &'static str,
        /// The rejected value, as written.
        value: String,
        /// The allowed range, in words.
        allowed: &'static str,
    },
    /// The TOML did not parse or had unknown keys or wrong types.
    #[error("invalid config TOML: {0}")]
    Toml(#[from] toml::de::Error),
    /// The file could not be read.
    #[error("cannot read config file {path}: {source}")]
    Io {
        /// The file.
        path: String,
        /// The cause.
        source: std::io::Error,
    },
}

/// A TOML config file (each learner's config, e.g. `dqn::TrainConfig`): parsed with missing keys taking their defaults and unknown keys
/// refused, then validated; written with every field, so a written file is the resolved config.
pub trait ConfigFile: Serialize + serde::de::DeserializeOwned {
    /// Checks every field against its allowed range; the error names the first bad field.
    fn validate(&self) -> Result<(), ConfigError>;

    /// Parses a TOML config and validates it.
    fn from_toml_str(text: &str) -> Result<Self, ConfigError> {
        let config: Self = toml::from_str(text)?;
        config.validate()?;
        Ok(config)
    }

    /// Reads and validates a TOML config file.
    fn load(path: &Path) -> Result<Self, ConfigError> {
        Self::from_toml_str(&read_config_file(path)?)
    }

    /// The config as TOML (every field written).
    fn to_toml_string(&self) -> String {
        toml::to_string(self).expect("configs are plain data and always serialise")
    }
}

/// The text of a config file, or [`ConfigError::Io`] naming it.
pub fn read_config_file(path: &Path) -> Result<String, ConfigError> {
    std::fs::read_to_string(path).map_err(|source| ConfigError::Io {
        path: path.display().to_string(),
        source,
    })
}

/// `lo < x <= hi` and finite (NaN fails every comparison, so it is rejected too).
pub fn finite_in<T: Into<f64>>(x: T, lo: f64, hi: f64) -> bool {
    let x = x.into();
    x.is_finite() && x > lo && x <= hi
}

/// `Ok` if `ok`, else [`ConfigError::OutOfRange`] naming `field`, `value` and `allowed`.
pub fn check(
    field: &'static str,
    value: impl std::fmt::Display,
    ok: bool,
    allowed: &'static str,
) -> Result<(), ConfigError> {
    if ok {
        Ok(())
    } else {
        Err(ConfigError::OutOfRange {
            field,
            value: value.to_string(),
            allowed,
        })
    }
}

/// An f32 config value as the f64 it was written as (`1e-4f32` → `0.0001`, not
/// `0.00009999999747…`), so Adam sees the learning rate a PyTorch user would type.
pub fn decimal_f64(v: f32) -> f64 {
    v.to_string()
        .parse()
        .expect("a formatted f32 parses as f64")
}
