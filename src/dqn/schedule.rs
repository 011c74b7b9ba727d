//! When to exploit (Eq. 8) and how much to learn after an episode (Sec. IV-D.2).

use crate::dqn::config::TrainConfig;
use rand::{Rng, RngExt};

/// The exploit probability P_exploit of episode k (paper Eq. 8):
///
/// ```text
/// P_exploit(k) = 0                        for 1 ≤ k ≤ K1      (explore only)
///              = (k − K1) / (K2 − K1)     for K1 < k ≤ K2     (linear ramp)
///              = 1                        for k > K2          (exploit only)
/// ```
///
/// Eq. 8 writes the middle case as `τ·k`, which cannot start at 0 after K1 and end at 1 at K2
/// for any τ; the text says P_exploit "linearly increase\[s\] from 0 to 1 in the corresponding
/// range", which is the affine form above (it reaches exactly 1 at k = K2).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ExploitSchedule {
    /// Last explore-only episode.
    pub k1: u32,
    /// First episode with P_exploit = 1; must exceed `k1`.
    pub k2: u32,
}

impl ExploitSchedule {
    /// From `schedule.k1`, `schedule.k2`.
    pub fn from_config(config: &TrainConfig) -> Self {
        ExploitSchedule {
            k1: config.schedule.k1,
            k2: config.schedule.k2,
        }
    }

    /// P_exploit of episode `k` (1-based).
    pub fn p_exploit(&self, k: u32) -> f64 {
        if k <= self.k1 {
            0.0
        } else if k >= self.k2 {
            1.0
        } else {
            f64::from(k - self.k1) / f64::from(self.k2 - self.k1)
        }
    }
}

/// The three regimes of the network update policy (Sec. IV-D.2).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum UpdateRegime {
    /// |r − 0.5| > ε1: a round only with small probability.
    Rare,
    /// ε2 ≤ |r − 0.5| ≤ ε1: one round.
    Once,
    /// |r − 0.5| < ε2: several rounds.
    Several,
}

/// How many learning rounds follow an episode (Sec. IV-D.2), given the buffer's success ratio r.
///
/// With buffer control:
/// - |r − 0.5| > ε1 → one round with probability `rare_probability`, else none;
/// - ε2 ≤ |r − 0.5| ≤ ε1 → one round;
/// - |r − 0.5| < ε2 → `several_rounds` rounds.
///
/// The paper leaves |r − 0.5| = ε1 exactly in neither case (it writes `ε1 < |·|` and `|·| < ε1`);
/// we count it as "once". Without buffer control (the ablation) every episode gets one round.
/// In both cases there is no learning while the buffer holds fewer than `min_buffer` experiences
/// (or fewer than one minibatch).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct UpdateRule {
    /// `false`: the no-buffer-control ablation (one round per episode).
    pub buffer_control: bool,
    /// ε1.
    pub epsilon1: f64,
    /// ε2.
    pub epsilon2: f64,
    /// Probability of a round in the rare regime.
    pub rare_probability: f64,
    /// Rounds in the "several" regime.
    pub several_rounds: u32,
    /// Minimum buffer length before any learning.
    pub min_buffer: usize,
}

impl UpdateRule {
    /// From `buffer_control` and the `update` section; `min_buffer` is at least the batch size.
    pub fn from_config(config: &TrainConfig) -> Self {
        let u = &config.update;
        UpdateRule {
            buffer_control: config.buffer_control,
            epsilon1: u.epsilon1,
            epsilon2: u.epsilon2,
            rare_probability: u.rare_probability,
            several_rounds: u.several_rounds,
            min_buffer: u.min_buffer.max(config.learning.batch_size) as usize,
        }
    }

    /// The regime of success ratio `ratio` (ignores `buffer_control`).
    pub fn regime(&self, ratio: f64) -> UpdateRegime {
        let deviation = (ratio - 0.5).abs();
        if deviation > self.epsilon1 {
            UpdateRegime::Rare
        } else if deviation >= self.epsilon2 {
            UpdateRegime::Once
        } else {
            UpdateRegime::Several
        }
    }

    /// Number of learning rounds after an episode, with the buffer at `buffer_len` experiences
    /// and success ratio `ratio`. Draws from `rng` only in the rare regime.
    pub fn rounds<R: Rng + ?Sized>(&self, buffer_len: usize, ratio: f64, rng: &mut R) -> u32 {
        if buffer_len < self.min_buffer {
            return 0;
        }
        if !self.buffer_control {
            return 1;
        }
        match self.regime(ratio) {
            UpdateRegime::Rare => u32::from(rng.random_bool(self.rare_probability)),
            UpdateRegime::Once => 1,
            UpdateRegime::Several => self.several_rounds,
        }
    }
}
