//! Random streams and scene seeds of a training run, all derived from the run seed.
//!
//! Every consumer of randomness gets its own PCG-64 stream ([`Stream`]), so adding a draw in one
//! place (say, the sampler) never shifts the numbers another place sees (say, replay sampling).
//! A stream is `Pcg64::new(state, increment)` with
//! `state = mix(seed, 2·id)` and `increment = mix(seed, 2·id + 1)` (128-bit values made of two
//! SplitMix64 outputs), so streams of different consumers and different seeds differ in both
//! the LCG state and the increment, not in the increment alone (PCG streams that share the
//! state and differ only in the increment are correlated).
//!
//! Scene seeds: training episode k (1-based) of run seed S resets the simulator with
//! [`train_scene_seed`]`(S, k)`, whose top bit is clear; evaluation scene i (0-based) of eval seed
//! E uses [`eval_scene_seed`]`(E, i)`, whose top bit is set. The two sets are therefore disjoint
//! for every pair of seeds (paper Sec. V-E.2 evaluates on scenes not trained on).

use rand_pcg::Pcg64;
use serde::{Deserialize, Serialize};

/// The consumers of randomness in a training run; each has its own stream.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Stream {
    /// Network weight initialisation.
    Init,
    /// The exploit-or-explore coin of each step (P_exploit).
    ExploitCoin,
    /// Exploration actions (informed or uniform sampler).
    Explore,
    /// The storing coin of each experience (P_store).
    ReplayStore,
    /// Minibatch indices.
    ReplaySample,
    /// The "update with small probability" coin of the update rule.
    UpdateCoin,
    /// The demonstration-episode coin (drawn only when demonstrations are on).
    DemoCoin,
    /// The actions of `rearrange explore`'s measurement episodes (one stream per episode,
    /// [`episode_stream`]); no training run draws from it.
    ExploreMeasure,
    /// Hindsight relabelling of sampled minibatch experiences (`her`, ours): the relabel coin
    /// and the future step of each; drawn only when `her.ratio > 0`.
    HerRelabel,
    /// The coins and random actions of ε-greedy evaluation (`eval --epsilon`, one stream per
    /// episode, [`episode_stream`]); no training run draws from it.
    EvalEpsilon,
    /// Augmentation of sampled minibatch experiences (`augment`, ours): mirror coins and
    /// shifts; drawn only when augmentation is on.
    Augment,
}

impl Stream {
    /// Stable numeric id of the stream (part of the reproducibility contract: never renumber).
    pub fn id(self) -> u64 {
        match self {
            Stream::Init => 1,
            Stream::ExploitCoin => 2,
            Stream::Explore => 3,
            Stream::ReplayStore => 4,
            Stream::ReplaySample => 5,
            Stream::UpdateCoin => 6,
            Stream::DemoCoin => 7,
            Stream::ExploreMeasure => 8,
            Stream::HerRelabel => 9,
            Stream::EvalEpsilon => 10,
            Stream::Augment => 11,
        }
    }
}

/// SplitMix64's output function (Steele, Lea & Flood 2014): a bijective 64-bit mixer.
pub fn splitmix64(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// A 128-bit value from `(seed, salt)`: two chained SplitMix64 outputs.
fn mix(seed: u64, salt: u64) -> u128 {
    let hi = splitmix64(seed ^ splitmix64(salt));
    let lo = splitmix64(hi ^ salt.rotate_left(32));
    (u128::from(hi) << 64) | u128::from(lo)
}

/// The random stream of `consumer` for run seed `seed`.
pub fn stream(seed: u64, consumer: Stream) -> Pcg64 {
    let id = consumer.id();
    Pcg64::new(mix(seed, 2 * id), mix(seed, 2 * id + 1))
}

/// The stream of `consumer` for episode `episode` of seed `seed`, for work split into
/// independent episodes (e.g. run in parallel): [`stream`] of a seed mixed with the episode.
pub fn episode_stream(seed: u64, consumer: Stream, episode: u64) -> Pcg64 {
    stream(
        splitmix64(seed ^ splitmix64(episode ^ 0x4550_4953_4f44_4521)),
        consumer,
    )
}

/// Seed of the scene of training episode `episode` (1-based) of run seed `seed`; top bit clear.
pub fn train_scene_seed(seed: u64, episode: u64) -> u64 {
    splitmix64(seed ^ splitmix64(episode)) & !(1 << 63)
}

/// Seed of evaluation scene `index` (0-based) of eval seed `eval_seed`; top bit set, so it
/// never equals a training scene seed.
pub fn eval_scene_seed(eval_seed: u64, index: u64) -> u64 {
    splitmix64(eval_seed.wrapping_add(0xE7A1) ^ splitmix64(index)) | (1 << 63)
}

/// The scene-distribution coin of training episode `episode` (1-based) of run seed `seed`: a
/// uniform number in `[0, 1)` (53 bits) that decides whether the episode's scene comes from the
/// near distribution (`scenes.near_share`, ours). A pure function of `(seed, episode)`, like
/// [`train_scene_seed`], so it holds no state to checkpoint; it is independent of the scene
/// seed (another salt) and of every [`Stream`].
pub fn scene_mix_coin(seed: u64, episode: u64) -> f64 {
    salted_coin(seed, episode, 0x5343_454e_455f_4d49) // "SCENE_MI"
}

/// The base-generator coin of training episode `episode` of run seed `seed`: a uniform number
/// in `[0, 1)` that decides, for an episode that does not play a near scene, whether it plays
/// the training generator's scene instead of `scenes.base`'s (`scenes.train_share`, ours). A
/// pure function of `(seed, episode)` like [`scene_mix_coin`], with its own salt.
pub fn scene_base_coin(seed: u64, episode: u64) -> f64 {
    salted_coin(seed, episode, 0x5343_454e_455f_4241) // "SCENE_BA"
}

/// A uniform number in `[0, 1)` (53 bits) from `(seed, episode)`, one sequence per `salt`: the
/// scene coins above.
fn salted_coin(seed: u64, episode: u64, salt: u64) -> f64 {
    let bits = splitmix64(seed ^ salt ^ splitmix64(episode.wrapping_add(salt)));
    (bits >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
}

/// The full state of a PCG-64 stream, for checkpoints: restoring it continues the stream exactly.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct RngState {
    /// LCG state, as hexadecimal (32 digits) so that every file format can hold it.
    pub state: String128,
    /// Stream parameter (increment >> 1), hexadecimal.
    pub stream: String128,
}

/// A `u128` serialised as a 32-digit hexadecimal string (TOML and JSON numbers cannot hold it).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct String128(pub u128);

impl Serialize for String128 {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_str(&format!("{:032x}", self.0))
    }
}

impl<'de> Deserialize<'de> for String128 {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let text = String::deserialize(d)?;
        if text.len() != 32 {
            return Err(serde::de::Error::custom(format!(
                "expected 32 hexadecimal digits, got {:?}",
                text
            )));
        }
        u128::from_str_radix(&text, 16)
            .map(String128)
            .map_err(|e| serde::de::Error::custom(format!("bad hexadecimal {text:?}: {e}")))
    }
}

impl RngState {
    /// Captures the stream's state.
    pub fn save(rng: &Pcg64) -> Self {
        RngState {
            state: String128(rng.state()),
            stream: String128(rng.stream()),
        }
    }

    /// Rebuilds the stream exactly where [`RngState::save`] left it.
    pub fn restore(&self) -> Pcg64 {
        Pcg64::from_state(self.state.0, self.stream.0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::Rng;

    #[test]
    fn streams_differ_and_are_reproducible() {
        let all = [
            Stream::Init,
            Stream::ExploitCoin,
            Stream::Explore,
            Stream::ReplayStore,
            Stream::ReplaySample,
            Stream::UpdateCoin,
            Stream::DemoCoin,
            Stream::ExploreMeasure,
            Stream::HerRelabel,
            Stream::EvalEpsilon,
        ];
        let mut firsts = Vec::new();
        for s in all {
            let a = stream(7, s).next_u64();
            assert_eq!(a, stream(7, s).next_u64());
            assert_ne!(a, stream(8, s).next_u64());
            firsts.push(a);
        }
        firsts.sort();
        firsts.dedup();
        assert_eq!(firsts.len(), all.len());
    }

    #[test]
    fn rng_state_roundtrip_continues_the_stream() {
        let mut rng = stream(3, Stream::Explore);
        for _ in 0..5 {
            rng.next_u64();
        }
        let saved = RngState::save(&rng);
        let json = serde_json::to_string(&saved).unwrap();
        let mut restored: Pcg64 = serde_json::from_str::<RngState>(&json).unwrap().restore();
        for _ in 0..10 {
            assert_eq!(rng.next_u64(), restored.next_u64());
        }
    }

    #[test]
    fn scene_mix_coin_is_uniform_and_reproducible() {
        let n = 20_000;
        let coins: Vec<f64> = (1..=n).map(|k| scene_mix_coin(7, k)).collect();
        assert!(coins.iter().all(|c| (0.0..1.0).contains(c)));
        let below = coins.iter().filter(|&&c| c < 0.25).count() as f64 / n as f64;
        assert!((below - 0.25).abs() < 0.015, "{below}");
        assert_eq!(scene_mix_coin(7, 3), coins[2]);
        assert_ne!(scene_mix_coin(8, 3), coins[2]);
        // The base coin is another uniform number, not the mix coin again.
        let base: Vec<f64> = (1..=n).map(|k| scene_base_coin(7, k)).collect();
        let below = base.iter().filter(|&&c| c < 0.25).count() as f64 / n as f64;
        assert!((below - 0.25).abs() < 0.015, "{below}");
        let both = (0..n as usize)
            .filter(|&i| coins[i] < 0.5 && base[i] < 0.5)
            .count() as f64
            / n as f64;
        assert!((both - 0.25).abs() < 0.015, "{both}");
    }

    #[test]
    fn scene_seed_sets_are_disjoint() {
        for seed in [0, 7, u64::MAX] {
            for k in 1..1000 {
                assert_eq!(train_scene_seed(seed, k) >> 63, 0);
                assert_eq!(eval_scene_seed(seed, k) >> 63, 1);
            }
        }
        assert_ne!(train_scene_seed(7, 1), train_scene_seed(7, 2));
        assert_ne!(train_scene_seed(7, 1), train_scene_seed(8, 1));
    }
}
