//! The replay buffer D with success-ratio control (paper Sec. IV-D.1).
//!
//! **States, not pixels.** An experience e_t = (x_t, a_t, r_t, x_{t+1}) is stored as the compact
//! scene states behind x_t and x_{t+1} ([`CompactState`], 92 bytes each), not as two 128×128×3
//! images (98 KB): rendering is a pure function of the state, so the trainer re-renders the
//! observations of a sampled minibatch. A full 200,000-experience buffer takes 38.4 MB instead of
//! about 20 GB. The fixed [`Geometry`] is stored once for the whole buffer. Converting back with
//! [`CompactState::to_state`] gives bit-identical `f32`s, so the re-rendered image is the one the
//! agent saw.
//!
//! **Ring.** The buffer is a ring of `capacity` slots; once full, each new experience displaces
//! the oldest one. Minibatches are drawn uniformly, with replacement, from the written slots only.
//!
//! **Control.** Every experience carries whether its episode succeeded. The buffer keeps the
//! number of success experiences incrementally (adding a success, displacing one), so the
//! success ratio r = successes / len is exact and O(1). When an episode ends, each of its
//! experiences is stored with probability [`StoringRule::probability`]`(success, r)`, r taken
//! before the episode is added.
//!
//! **Hindsight tracks** (ours, `her`): a buffer made with [`ReplayBuffer::with_her`] also keeps
//! the [`EpisodeTrack`] of every episode it holds experiences of, and for each slot its
//! episode and step, so a sampled experience can be relabelled ([`crate::dqn::her`]). Tracks
//! leave with the last of their episode's experiences (the ring displaces oldest first, so
//! that is the oldest track). Such a buffer is written as version 2 of the binary form
//! (version 1 and the tracks after it); a buffer without tracks is written as version 1, byte
//! for byte as before, and both versions are read.

use crate::dqn::config::TrainConfig;
use crate::dqn::her::EpisodeTrack;
use crate::sim::{Action, Geometry, Outcome, Pose, SimState};
use glam::Vec2;
use rand::{Rng, RngExt};
use std::collections::VecDeque;
use std::io::{self, Read, Write};
use std::path::Path;

/// Most obstacles a stored state can hold (the paper trains with 2 and tests with up to 4).
pub const MAX_OBSTACLES: usize = 4;

/// Why the replay buffer refused an operation or a file.
#[derive(Debug, thiserror::Error)]
pub enum ReplayError {
    /// A state with more obstacles than a record holds.
    #[error("a replay record holds at most {MAX_OBSTACLES} obstacles, the state has {0}")]
    TooManyObstacles(usize),
    /// An episode's geometry differs from the buffer's.
    #[error("episode geometry {got:?} differs from the replay buffer's {expected:?}")]
    GeometryMismatch {
        /// The buffer's geometry.
        expected: Geometry,
        /// The episode's.
        got: Geometry,
    },
    /// Sampling from an empty buffer.
    #[error("cannot sample from an empty replay buffer")]
    Empty,
    /// A zero capacity.
    #[error("replay buffer capacity must be at least 1")]
    ZeroCapacity,
    /// A corrupt or foreign replay file.
    #[error("corrupt replay buffer data: {0}")]
    Corrupt(String),
    /// Reading or writing failed.
    #[error("replay buffer i/o: {0}")]
    Io(#[from] io::Error),
}

/// The scene state behind one observation, without the fixed geometry: what the renderer needs.
///
/// Layout: tool (x, y), object (x, y, yaw), target (x, y), `MAX_OBSTACLES` obstacle poses
/// (x, y, yaw; unused ones zero), distractor (x, y, yaw; zero if absent), counts. 92 bytes.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CompactState {
    tool: [f32; 2],
    object: [f32; 3],
    target: [f32; 2],
    obstacles: [[f32; 3]; MAX_OBSTACLES],
    distractor: [f32; 3],
    n_obstacles: u8,
    has_distractor: bool,
}

fn pose_to(p: &Pose) -> [f32; 3] {
    [p.pos.x, p.pos.y, p.yaw]
}

fn pose_from(v: [f32; 3]) -> Pose {
    Pose {
        pos: Vec2::new(v[0], v[1]),
        yaw: v[2],
    }
}

impl CompactState {
    /// Packs `state` (its geometry is stored by the buffer, not here).
    pub fn from_state(state: &SimState) -> Result<Self, ReplayError> {
        let n = state.obstacles.len();
        if n > MAX_OBSTACLES {
            return Err(ReplayError::TooManyObstacles(n));
        }
        let mut obstacles = [[0.0; 3]; MAX_OBSTACLES];
        for (slot, o) in obstacles.iter_mut().zip(&state.obstacles) {
            *slot = pose_to(o);
        }
        Ok(CompactState {
            tool: state.tool.to_array(),
            object: pose_to(&state.object),
            target: state.target.to_array(),
            obstacles,
            distractor: state.distractor.as_ref().map_or([0.0; 3], pose_to),
            n_obstacles: n as u8,
            has_distractor: state.distractor.is_some(),
        })
    }

    /// Unpacks into a full state with `geometry`; every `f32` is bit-identical to the packed one.
    pub fn to_state(&self, geometry: Geometry) -> SimState {
        SimState {
            geometry,
            tool: Vec2::from_array(self.tool),
            object: pose_from(self.object),
            target: Vec2::from_array(self.target),
            obstacles: self.obstacles[..self.n_obstacles as usize]
                .iter()
                .map(|&o| pose_from(o))
                .collect(),
            distractor: self.has_distractor.then(|| pose_from(self.distractor)),
        }
    }

    /// Number of obstacles.
    pub fn n_obstacles(&self) -> usize {
        self.n_obstacles as usize
    }

    /// Bytes of [`CompactState::write`]: 22 `f32`s and two bytes.
    const ENCODED_LEN: usize = 22 * 4 + 2;

    fn write(&self, out: &mut Vec<u8>) {
        let floats = self
            .tool
            .iter()
            .chain(&self.object)
            .chain(&self.target)
            .chain(self.obstacles.iter().flatten())
            .chain(&self.distractor);
        for f in floats {
            out.extend_from_slice(&f.to_le_bytes());
        }
        out.push(self.n_obstacles);
        out.push(u8::from(self.has_distractor));
    }

    fn read(bytes: &[u8]) -> Result<Self, ReplayError> {
        let f = |i: usize| f32::from_le_bytes(bytes[4 * i..4 * i + 4].try_into().unwrap());
        let n_obstacles = bytes[88];
        if n_obstacles as usize > MAX_OBSTACLES {
            return Err(ReplayError::Corrupt(format!(
                "record has {n_obstacles} obstacles"
            )));
        }
        let mut obstacles = [[0.0; 3]; MAX_OBSTACLES];
        for (k, slot) in obstacles.iter_mut().enumerate() {
            *slot = [f(7 + 3 * k), f(8 + 3 * k), f(9 + 3 * k)];
        }
        Ok(CompactState {
            tool: [f(0), f(1)],
            object: [f(2), f(3), f(4)],
            target: [f(5), f(6)],
            obstacles,
            distractor: [f(19), f(20), f(21)],
            n_obstacles,
            has_distractor: read_bool(bytes[89])?,
        })
    }
}

fn read_bool(b: u8) -> Result<bool, ReplayError> {
    match b {
        0 => Ok(false),
        1 => Ok(true),
        _ => Err(ReplayError::Corrupt(format!(
            "flag byte {b} is neither 0 nor 1"
        ))),
    }
}

/// One stored experience e_t = (x_t, a_t, r_t, x_{t+1}), plus the terminal flag and whether its
/// episode succeeded. 196 bytes in memory.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Experience {
    /// State behind x_t.
    pub state: CompactState,
    /// State behind x_{t+1}.
    pub next_state: CompactState,
    /// Reward r_t (Eq. 7).
    pub reward: f32,
    /// Action a_t.
    pub action: Action,
    /// x_{t+1} ended the episode (no bootstrap from it).
    pub terminal: bool,
    /// The episode this experience belongs to ended in success (set when it is stored).
    pub success: bool,
    /// The action came from a demonstrator (the planner), not from the agent.
    pub demo: bool,
    /// Steps h between `state` and `next_state` (ours, `learning.n_step`): the experience
    /// bootstraps with γ^h, and `reward` is the discounted sum of h rewards. 1 for one step.
    pub horizon: u8,
}

impl Experience {
    /// The experience ends its episode in a failure (`terminal` and not `success`: a collision,
    /// the tool or object off the table, or a timeout where timeouts are terminal; with n-step
    /// returns, each of the last n experiences of such an episode).
    pub fn is_terminal_failure(&self) -> bool {
        self.terminal && !self.success
    }

    /// Packs one step. `success` starts `false`; [`ReplayBuffer::store_episode`] sets it.
    pub fn new(
        state: &SimState,
        action: Action,
        reward: f32,
        next_state: &SimState,
        terminal: bool,
    ) -> Result<Self, ReplayError> {
        Ok(Experience {
            state: CompactState::from_state(state)?,
            next_state: CompactState::from_state(next_state)?,
            reward,
            action,
            terminal,
            success: false,
            demo: false,
            horizon: 1,
        })
    }

    /// Bytes of one record in the binary form.
    const ENCODED_LEN: usize = 2 * CompactState::ENCODED_LEN + 4 + 3;

    fn write(&self, out: &mut Vec<u8>) {
        self.state.write(out);
        self.next_state.write(out);
        out.extend_from_slice(&self.reward.to_le_bytes());
        out.push(self.action.index() as u8);
        out.push(u8::from(self.terminal));
        // Flags byte: bit 0 success, bit 1 demonstration, bits 4–7 the horizon minus 1 (files
        // without demonstrations or n-step returns read the same as before the flags existed).
        debug_assert!((1..=16).contains(&self.horizon));
        out.push(u8::from(self.success) | (u8::from(self.demo) << 1) | ((self.horizon - 1) << 4));
    }

    fn read(bytes: &[u8]) -> Result<Self, ReplayError> {
        let c = CompactState::ENCODED_LEN;
        let r = 2 * c;
        let action = Action::from_index(bytes[r + 4] as usize)
            .ok_or_else(|| ReplayError::Corrupt(format!("action index {}", bytes[r + 4])))?;
        let flags = bytes[r + 6];
        if flags & 0b1100 != 0 {
            return Err(ReplayError::Corrupt(format!("flags byte {flags}")));
        }
        Ok(Experience {
            state: CompactState::read(&bytes[..c])?,
            next_state: CompactState::read(&bytes[c..r])?,
            reward: f32::from_le_bytes(bytes[r..r + 4].try_into().unwrap()),
            action,
            terminal: read_bool(bytes[r + 5])?,
            success: flags & 1 != 0,
            demo: flags & 2 != 0,
            horizon: (flags >> 4) + 1,
        })
    }
}

/// Ours, n-step returns (`learning.n_step`): rewrites an episode's experiences, in order, so
/// that experience t holds `Σ_{i<h} γ^i r_{t+i}` (summed in `f32` from i = 0), the state and
/// terminal flag of experience t + h − 1 and horizon h, with `h = min(n, len − t)`. `n = 1`
/// leaves every experience as it is.
pub fn n_step_returns(episode: &mut [Experience], n: usize, gamma: f32) {
    let len = episode.len();
    for t in 0..len {
        let h = n.min(len - t);
        let (mut sum, mut discount) = (0.0f32, 1.0f32);
        for e in &episode[t..t + h] {
            sum += discount * e.reward;
            discount *= gamma;
        }
        let last = episode[t + h - 1];
        let e = &mut episode[t];
        e.reward = sum;
        e.next_state = last.next_state;
        e.terminal = last.terminal;
        e.horizon = h as u8;
    }
}

/// The storing policy P_store(success?, r) of Sec. IV-D.1.
///
/// With buffer control: r < `low_ratio` → success 1, failure `minority_keep`;
/// r > `high_ratio` → success `minority_keep`, failure 1; otherwise 1 for both.
/// Without buffer control (the ablation): 1 always.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StoringRule {
    /// `false`: store everything.
    pub buffer_control: bool,
    /// Lower edge of the balanced band.
    pub low_ratio: f64,
    /// Upper edge of the balanced band.
    pub high_ratio: f64,
    /// Storing probability of the over-represented kind outside the band.
    pub minority_keep: f64,
}

impl StoringRule {
    /// From `buffer_control` and the `replay` section.
    pub fn from_config(config: &TrainConfig) -> Self {
        let r = &config.replay;
        StoringRule {
            buffer_control: config.buffer_control,
            low_ratio: r.low_ratio,
            high_ratio: r.high_ratio,
            minority_keep: r.minority_keep,
        }
    }

    /// Probability of storing an experience of a successful (`success`) or failed episode when
    /// the buffer's success ratio is `ratio`.
    pub fn probability(&self, success: bool, ratio: f64) -> f64 {
        if !self.buffer_control {
            1.0
        } else if ratio < self.low_ratio {
            if success { 1.0 } else { self.minority_keep }
        } else if ratio > self.high_ratio {
            if success { self.minority_keep } else { 1.0 }
        } else {
            1.0
        }
    }
}

/// A slot's place in its episode (hindsight tracks): the episode's serial number and the
/// step index of the experience's state in its track, or [`TrackRef::UNTRACKED`] for an
/// experience off the episode's path (a DAgger label).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
struct TrackRef {
    episode: u64,
    step: u32,
}

impl TrackRef {
    const UNTRACKED: u32 = u32::MAX;
}

/// The hindsight tracks of a buffer and each slot's place in them.
#[derive(Clone, Debug, PartialEq, Default)]
struct HerStore {
    /// One per slot, indexed like the slots.
    refs: Vec<TrackRef>,
    /// Tracks of the episodes still referenced, oldest first; `tracks[i]` has serial
    /// `front + i`.
    tracks: VecDeque<EpisodeTrack>,
    /// Serial of `tracks[0]`.
    front: u64,
}

/// The replay buffer: a ring of compact experiences with an exact success count.
#[derive(Clone, Debug, PartialEq)]
pub struct ReplayBuffer {
    capacity: usize,
    /// Written slots; `slots.len() <= capacity`.
    slots: Vec<Experience>,
    /// Slot the next experience goes to: `slots.len()` while filling, then the oldest slot.
    next: usize,
    /// Success experiences among `slots`.
    successes: usize,
    /// Geometry shared by every stored state (set by the first stored episode).
    geometry: Option<Geometry>,
    /// Experiences stored since the buffer was created (displaced ones included).
    stored_total: u64,
    /// Hindsight tracks (ours, `her`); `None` for a buffer without them.
    her: Option<HerStore>,
    /// The slots holding a terminal failure ([`Experience::is_terminal_failure`]), in
    /// ascending order (ours, `replay.failure_share`): a pure function of `slots`, so a
    /// loaded buffer samples them as the saved one did.
    failures: Vec<usize>,
}

/// Magic bytes and version of the binary form.
const MAGIC: &[u8; 8] = b"RRREPLAY";
const VERSION: u32 = 1;
/// The version of a buffer with hindsight tracks: version 1, then the tracks.
const VERSION_HER: u32 = 2;

impl ReplayBuffer {
    /// An empty buffer of `capacity` experiences (memory is reserved up front).
    pub fn new(capacity: usize) -> Result<Self, ReplayError> {
        if capacity == 0 {
            return Err(ReplayError::ZeroCapacity);
        }
        Ok(ReplayBuffer {
            capacity,
            slots: Vec::with_capacity(capacity),
            next: 0,
            successes: 0,
            geometry: None,
            stored_total: 0,
            her: None,
            failures: Vec::new(),
        })
    }

    /// An empty buffer that also keeps hindsight tracks (see the module docs).
    pub fn with_her(capacity: usize) -> Result<Self, ReplayError> {
        let mut b = Self::new(capacity)?;
        b.her = Some(HerStore {
            refs: Vec::with_capacity(capacity),
            ..HerStore::default()
        });
        Ok(b)
    }

    /// `true` for a buffer made with [`ReplayBuffer::with_her`].
    pub fn has_her(&self) -> bool {
        self.her.is_some()
    }

    /// The hindsight track of slot `index` and the step of its state in it; `None` without
    /// tracks or for an untracked experience.
    pub fn track_of(&self, index: usize) -> Option<(&EpisodeTrack, usize)> {
        let h = self.her.as_ref()?;
        let r = h.refs[index];
        if r.step == TrackRef::UNTRACKED {
            return None;
        }
        Some((&h.tracks[(r.episode - h.front) as usize], r.step as usize))
    }

    /// Hindsight tracks held (0 without them).
    pub fn tracks(&self) -> usize {
        self.her.as_ref().map_or(0, |h| h.tracks.len())
    }

    /// Experiences held.
    pub fn len(&self) -> usize {
        self.slots.len()
    }

    /// No experience held.
    pub fn is_empty(&self) -> bool {
        self.slots.is_empty()
    }

    /// The slot the next stored experience goes to (then the one after it, modulo the
    /// capacity): prioritized replay gives the new slots their priority.
    pub fn next_slot(&self) -> usize {
        self.next
    }

    /// Maximum experiences held.
    pub fn capacity(&self) -> usize {
        self.capacity
    }

    /// Experiences from successful episodes among those held.
    pub fn successes(&self) -> usize {
        self.successes
    }

    /// Success ratio r = successes / len, 0 for an empty buffer.
    pub fn success_ratio(&self) -> f64 {
        if self.slots.is_empty() {
            0.0
        } else {
            self.successes as f64 / self.slots.len() as f64
        }
    }

    /// Experiences ever stored (including displaced ones).
    pub fn stored_total(&self) -> u64 {
        self.stored_total
    }

    /// Geometry of the stored states, once an episode is stored.
    pub fn geometry(&self) -> Option<Geometry> {
        self.geometry
    }

    /// The experience in slot `index` (`index < len()`).
    pub fn get(&self, index: usize) -> &Experience {
        &self.slots[index]
    }

    /// Bytes of heap memory the buffer holds (its reserved slots).
    pub fn heap_bytes(&self) -> usize {
        self.slots.capacity() * std::mem::size_of::<Experience>()
    }

    /// Adds one experience, displacing the oldest when full; `place` is its place in its
    /// episode (kept only by a buffer with tracks).
    fn push(&mut self, e: Experience, place: TrackRef) {
        let slot = self.next;
        if self.slots.len() < self.capacity {
            self.slots.push(e);
            if let Some(h) = &mut self.her {
                h.refs.push(place);
            }
        } else {
            let old = std::mem::replace(&mut self.slots[slot], e);
            self.successes -= usize::from(old.success);
            if old.is_terminal_failure()
                && let Ok(at) = self.failures.binary_search(&slot)
            {
                self.failures.remove(at);
            }
            if let Some(h) = &mut self.her {
                h.refs[slot] = place;
            }
        }
        if e.is_terminal_failure()
            && let Err(at) = self.failures.binary_search(&slot)
        {
            self.failures.insert(at, slot);
        }
        self.successes += usize::from(e.success);
        self.next = (self.next + 1) % self.capacity;
        self.stored_total += 1;
    }

    /// Stores a finished episode's experiences (in order), each with probability
    /// `rule.probability(success, r)`, r the success ratio before this call. Marks each stored
    /// experience with `success`. Draws one number from `rng` per experience only when that
    /// probability is below 1. Returns how many were stored.
    pub fn store_episode<R: Rng + ?Sized>(
        &mut self,
        episode: &[Experience],
        geometry: Geometry,
        success: bool,
        rule: &StoringRule,
        rng: &mut R,
    ) -> Result<usize, ReplayError> {
        self.store(episode, geometry, success, rule, rng, None)
    }

    /// [`ReplayBuffer::store_episode`] with the episode's hindsight track: `episode[t]` for
    /// `t < tracked` is step t of `track` (its state is the track's index t), the experiences
    /// after them are untracked (never relabelled). The storing draws are those of
    /// [`ReplayBuffer::store_episode`]. Without tracks in the buffer the track is ignored.
    ///
    /// # Panics
    /// If `tracked` exceeds the episode or the track's steps.
    #[allow(clippy::too_many_arguments)]
    pub fn store_episode_tracked<R: Rng + ?Sized>(
        &mut self,
        episode: &[Experience],
        tracked: usize,
        track: &EpisodeTrack,
        geometry: Geometry,
        success: bool,
        rule: &StoringRule,
        rng: &mut R,
    ) -> Result<usize, ReplayError> {
        assert!(tracked <= episode.len() && tracked <= track.steps());
        self.store(
            episode,
            geometry,
            success,
            rule,
            rng,
            Some((track, tracked)),
        )
    }

    fn store<R: Rng + ?Sized>(
        &mut self,
        episode: &[Experience],
        geometry: Geometry,
        success: bool,
        rule: &StoringRule,
        rng: &mut R,
        track: Option<(&EpisodeTrack, usize)>,
    ) -> Result<usize, ReplayError> {
        match self.geometry {
            None => self.geometry = Some(geometry),
            Some(g) if g == geometry => {}
            Some(expected) => {
                return Err(ReplayError::GeometryMismatch {
                    expected,
                    got: geometry,
                });
            }
        }
        let p = rule.probability(success, self.success_ratio());
        let serial = self
            .her
            .as_ref()
            .map_or(0, |h| h.front + h.tracks.len() as u64);
        let tracked = track.map_or(0, |(_, n)| n);
        let mut stored = 0;
        for (t, e) in episode.iter().enumerate() {
            if p >= 1.0 || rng.random_bool(p) {
                let step = if t < tracked {
                    t as u32
                } else {
                    TrackRef::UNTRACKED
                };
                let place = TrackRef {
                    episode: serial,
                    step,
                };
                self.push(Experience { success, ..*e }, place);
                stored += 1;
            }
        }
        if stored > 0 {
            self.keep_track(track.map(|(t, _)| t));
        }
        Ok(stored)
    }

    /// After an episode with stored experiences: adds its track (an empty one when untracked)
    /// and drops the tracks no slot refers to any more.
    fn keep_track(&mut self, track: Option<&EpisodeTrack>) {
        let oldest = if self.slots.len() < self.capacity {
            0
        } else {
            self.next
        };
        let Some(h) = &mut self.her else {
            return;
        };
        h.tracks.push_back(track.cloned().unwrap_or_default());
        let keep_from = h.refs[oldest].episode;
        while h.front < keep_from {
            h.tracks.pop_front();
            h.front += 1;
        }
    }

    /// Fills `out` with `n` slot indices drawn uniformly with replacement from the written
    /// slots `0..len()`.
    pub fn sample_indices<R: Rng + ?Sized>(
        &self,
        n: usize,
        rng: &mut R,
        out: &mut Vec<usize>,
    ) -> Result<(), ReplayError> {
        if self.slots.is_empty() {
            return Err(ReplayError::Empty);
        }
        out.clear();
        out.extend((0..n).map(|_| rng.random_range(0..self.slots.len())));
        Ok(())
    }

    /// Terminal failures stored ([`Experience::is_terminal_failure`]).
    pub fn terminal_failures(&self) -> usize {
        self.failures.len()
    }

    /// Fills `out` with `n` slot indices: the first `n − failures` drawn as
    /// [`ReplayBuffer::sample_indices`] does, then `failures` (at most `n`) drawn uniformly with
    /// replacement from the slots holding a terminal failure (from all slots while there is
    /// none). With `failures = 0` it is `sample_indices`, draw for draw.
    pub fn sample_indices_with_failures<R: Rng + ?Sized>(
        &self,
        n: usize,
        failures: usize,
        rng: &mut R,
        out: &mut Vec<usize>,
    ) -> Result<(), ReplayError> {
        let failures = failures.min(n);
        self.sample_indices(n - failures, rng, out)?;
        for _ in 0..failures {
            out.push(if self.failures.is_empty() {
                rng.random_range(0..self.slots.len())
            } else {
                self.failures[rng.random_range(0..self.failures.len())]
            });
        }
        Ok(())
    }

    /// A uniform minibatch of `n` experiences (with replacement).
    pub fn sample<R: Rng + ?Sized>(
        &self,
        n: usize,
        rng: &mut R,
    ) -> Result<Vec<&Experience>, ReplayError> {
        let mut idx = Vec::with_capacity(n);
        self.sample_indices(n, rng, &mut idx)?;
        Ok(idx.into_iter().map(|i| &self.slots[i]).collect())
    }

    /// The full states (x_t, x_{t+1}) of slot `index`, for re-rendering.
    pub fn states(&self, index: usize) -> (SimState, SimState) {
        let g = self.geometry.expect("a non-empty buffer has a geometry");
        let e = &self.slots[index];
        (e.state.to_state(g), e.next_state.to_state(g))
    }

    /// Writes the buffer in its binary form (little-endian; header then one 187-byte record per
    /// slot in slot order), for checkpoints. [`ReplayBuffer::read_from`] restores it exactly.
    pub fn write_to<W: Write>(&self, w: &mut W) -> io::Result<()> {
        let mut head = Vec::with_capacity(80);
        head.extend_from_slice(MAGIC);
        let version = if self.her.is_some() {
            VERSION_HER
        } else {
            VERSION
        };
        head.extend_from_slice(&version.to_le_bytes());
        for v in [
            self.capacity as u64,
            self.slots.len() as u64,
            self.next as u64,
            self.successes as u64,
            self.stored_total,
        ] {
            head.extend_from_slice(&v.to_le_bytes());
        }
        head.push(u8::from(self.geometry.is_some()));
        let g = self.geometry.unwrap_or(Geometry {
            surface: Vec2::ZERO,
            tool_radius: 0.0,
            cube_size: 0.0,
            target_size: 0.0,
        });
        for f in [
            g.surface.x,
            g.surface.y,
            g.tool_radius,
            g.cube_size,
            g.target_size,
        ] {
            head.extend_from_slice(&f.to_le_bytes());
        }
        w.write_all(&head)?;
        let mut rec = Vec::with_capacity(Experience::ENCODED_LEN * 1024);
        for chunk in self.slots.chunks(1024) {
            rec.clear();
            for e in chunk {
                e.write(&mut rec);
            }
            w.write_all(&rec)?;
        }
        if let Some(h) = &self.her {
            write_her(h, w)?;
        }
        Ok(())
    }

    /// Writes the binary form to `path` atomically ([`crate::util::atomic::write_atomic_with`]).
    pub fn save(&self, path: &Path) -> io::Result<()> {
        crate::util::atomic::write_atomic_with(path, |w| self.write_to(w))
    }

    /// Reads a buffer saved with [`ReplayBuffer::save`].
    pub fn load(path: &Path) -> Result<Self, ReplayError> {
        let file = std::fs::File::open(path)?;
        Self::read_from(&mut io::BufReader::new(file))
    }

    /// Reads a buffer written by [`ReplayBuffer::write_to`], checking every field.
    pub fn read_from<R: Read>(r: &mut R) -> Result<Self, ReplayError> {
        let mut head = [0u8; 8 + 4 + 5 * 8 + 1 + 5 * 4];
        r.read_exact(&mut head)
            .map_err(|e| ReplayError::Corrupt(format!("header: {e}")))?;
        if &head[..8] != MAGIC {
            return Err(ReplayError::Corrupt(
                "not a replay buffer (bad magic)".into(),
            ));
        }
        let version = u32::from_le_bytes(head[8..12].try_into().unwrap());
        if version != VERSION && version != VERSION_HER {
            return Err(ReplayError::Corrupt(format!(
                "version {version}, expected {VERSION} or {VERSION_HER}"
            )));
        }
        let u = |i: usize| u64::from_le_bytes(head[12 + 8 * i..20 + 8 * i].try_into().unwrap());
        let (capacity, len, next, successes, stored_total) = (u(0), u(1), u(2), u(3), u(4));
        let f = |i: usize| f32::from_le_bytes(head[53 + 4 * i..57 + 4 * i].try_into().unwrap());
        let geometry = read_bool(head[52])?.then(|| Geometry {
            surface: Vec2::new(f(0), f(1)),
            tool_radius: f(2),
            cube_size: f(3),
            target_size: f(4),
        });
        if capacity == 0 || capacity > 1 << 32 || len > capacity || next >= capacity {
            return Err(ReplayError::Corrupt(format!(
                "capacity {capacity}, len {len}, next {next}"
            )));
        }
        if (len < capacity && next != len) || (len > 0 && geometry.is_none()) || stored_total < len
        {
            return Err(ReplayError::Corrupt(format!(
                "inconsistent header: len {len}, next {next}, stored {stored_total}"
            )));
        }
        let mut buffer = ReplayBuffer::new(capacity as usize)?;
        let mut rec = vec![0u8; Experience::ENCODED_LEN];
        for i in 0..len {
            r.read_exact(&mut rec)
                .map_err(|e| ReplayError::Corrupt(format!("record {i}: {e}")))?;
            buffer.slots.push(Experience::read(&rec)?);
        }
        if version == VERSION_HER {
            buffer.her = Some(read_her(r, len as usize)?);
        }
        let mut extra = [0u8; 1];
        if r.read(&mut extra)? != 0 {
            return Err(ReplayError::Corrupt(
                "trailing bytes after the last record".into(),
            ));
        }
        buffer.successes = buffer.slots.iter().filter(|e| e.success).count();
        buffer.failures = (0..buffer.slots.len())
            .filter(|&i| buffer.slots[i].is_terminal_failure())
            .collect();
        if buffer.successes as u64 != successes {
            return Err(ReplayError::Corrupt(format!(
                "header counts {successes} successes, records hold {}",
                buffer.successes
            )));
        }
        buffer.next = next as usize;
        buffer.geometry = geometry;
        buffer.stored_total = stored_total;
        Ok(buffer)
    }
}

/// The tracks section of version 2: `front` and the track count (u64 each), one
/// (episode u64, step u32) per slot, then each track: its outcome (u8), its positions (u32),
/// and per position the tool's and the object's x, y (f32).
fn write_her<W: Write>(h: &HerStore, w: &mut W) -> io::Result<()> {
    let mut out = Vec::with_capacity(16 + 12 * h.refs.len());
    out.extend_from_slice(&h.front.to_le_bytes());
    out.extend_from_slice(&(h.tracks.len() as u64).to_le_bytes());
    for r in &h.refs {
        out.extend_from_slice(&r.episode.to_le_bytes());
        out.extend_from_slice(&r.step.to_le_bytes());
    }
    for t in &h.tracks {
        let code = Outcome::ALL.iter().position(|&o| o == t.outcome).unwrap() as u8;
        out.push(code);
        out.extend_from_slice(&(t.tool.len() as u32).to_le_bytes());
        for (a, b) in t.tool.iter().zip(&t.object) {
            for f in [a.x, a.y, b.x, b.y] {
                out.extend_from_slice(&f.to_le_bytes());
            }
        }
    }
    w.write_all(&out)
}

/// Reads [`write_her`]'s section for a buffer of `len` slots, checking every reference.
fn read_her<R: Read>(r: &mut R, len: usize) -> Result<HerStore, ReplayError> {
    let corrupt = |what: &str, e: io::Error| ReplayError::Corrupt(format!("tracks, {what}: {e}"));
    let u64_at = |r: &mut R, what: &str| -> Result<u64, ReplayError> {
        let mut b = [0u8; 8];
        r.read_exact(&mut b).map_err(|e| corrupt(what, e))?;
        Ok(u64::from_le_bytes(b))
    };
    let front = u64_at(r, "header")?;
    let n_tracks = u64_at(r, "header")?;
    if n_tracks > len as u64 {
        return Err(ReplayError::Corrupt(format!(
            "{n_tracks} tracks for {len} experiences"
        )));
    }
    let mut refs = Vec::with_capacity(len);
    let mut b = vec![0u8; 12 * len];
    r.read_exact(&mut b).map_err(|e| corrupt("references", e))?;
    for c in b.chunks_exact(12) {
        refs.push(TrackRef {
            episode: u64::from_le_bytes(c[..8].try_into().unwrap()),
            step: u32::from_le_bytes(c[8..].try_into().unwrap()),
        });
    }
    let mut tracks = VecDeque::with_capacity(n_tracks as usize);
    for i in 0..n_tracks {
        let mut head = [0u8; 5];
        r.read_exact(&mut head)
            .map_err(|e| corrupt(&format!("track {i}"), e))?;
        let outcome = *Outcome::ALL
            .get(head[0] as usize)
            .ok_or_else(|| ReplayError::Corrupt(format!("track {i}: outcome {}", head[0])))?;
        let n = u32::from_le_bytes(head[1..].try_into().unwrap()) as usize;
        if n > 1 << 24 {
            return Err(ReplayError::Corrupt(format!("track {i}: {n} positions")));
        }
        let mut p = vec![0u8; 16 * n];
        r.read_exact(&mut p)
            .map_err(|e| corrupt(&format!("track {i}"), e))?;
        let f = |k: usize| f32::from_le_bytes(p[4 * k..4 * k + 4].try_into().unwrap());
        let mut track = EpisodeTrack {
            outcome,
            ..EpisodeTrack::new()
        };
        for j in 0..n {
            track.push(
                Vec2::new(f(4 * j), f(4 * j + 1)),
                Vec2::new(f(4 * j + 2), f(4 * j + 3)),
            );
        }
        tracks.push_back(track);
    }
    for (i, r) in refs.iter().enumerate() {
        let k = r.episode.wrapping_sub(front);
        let bad = r.episode < front
            || k >= n_tracks
            || (r.step != TrackRef::UNTRACKED && r.step as usize >= tracks[k as usize].steps());
        if bad {
            return Err(ReplayError::Corrupt(format!(
                "slot {i} refers to episode {} step {}, tracks hold {front}..{}",
                r.episode,
                r.step,
                front + n_tracks
            )));
        }
    }
    Ok(HerStore {
        refs,
        tracks,
        front,
    })
}
