//! The greedy policy π(x) = argmax_a Q(x, a; θ) (paper Eq. 3) of a trained network, seeing the
//! scene only through the camera image, as the agent does; or of an ensemble of networks of one
//! architecture, acting on the mean of their outputs.

use rand::RngExt;
use rand_pcg::Pcg64;

use crate::nn::{Arch, QNet, argmax};
use crate::pixels::{CameraView, Observer};
use crate::render::image::mirror_rows;
use crate::sim::Geometry;
use crate::sim::{Action, NUM_ACTIONS, SimState};
use crate::task::seeds::{Stream, episode_stream};

use super::EvalError;

/// A Q-network with its observer and an input buffer: one call renders the state, runs the
/// network on the image and picks the action. Allocates nothing per call.
///
/// An ensemble ([`GreedyPolicy::ensemble`]) runs every member on the same image and acts on
/// the mean of their outputs, summed in member order (so the same on any thread count). For
/// imitation models the outputs are logits, and their mean is the normalised geometric mean of
/// the members' action probabilities; for DQN models it is the mean Q-value.
///
/// With [`GreedyPolicy::mirrored`], the policy also runs on the image mirrored left-right and
/// acts on the mean of the two outputs, the mirror's with its actions mapped back
/// ([`Action::mirrored`]): a policy that treats a scene and its mirror image alike by
/// construction, made from the image alone. It is exact for the top-down camera up to the
/// robot arm, whose fixed base is off-centre (so in the mirrored image the arm leans the
/// other way); the oblique camera is not symmetric at all.
///
/// With [`GreedyPolicy::epsilon_greedy`] (ours, beyond the paper, whose Sec. V-E evaluates the
/// greedy policy), each action is uniformly random with probability ε and greedy otherwise, the
/// evaluation protocol of Mnih et al. (Nature 2015, ε = 0.05). The coins and random actions of
/// an episode come from a stream of its own ([`GreedyPolicy::begin_episode`]), so an episode is
/// still a pure function of its scene, the parameters and the seed.
///
/// With [`GreedyPolicy::avoiding_repeats`] (ours, beyond the paper), the policy remembers, for
/// each observation it has seen in the episode, the actions it took there: on an image seen
/// before it takes the action of highest value not yet taken from that image (after all five,
/// it starts over from the greedy one). A greedy policy in a deterministic simulator repeats
/// itself forever once it revisits an image, as in the two-action cycle of issue 43's RL
/// recipes; this breaks such a cycle with the network's own ranking instead of a random action.
/// Its memory is the episode's ([`GreedyPolicy::begin_episode`] clears it).
pub struct GreedyPolicy {
    /// The network, with the first member's parameters.
    net: QNet,
    /// The other members' parameters, `net`'s layout (empty for a single network).
    others: Vec<Vec<f32>>,
    /// The members' mean output, one per action (used only by an ensemble).
    mean: Vec<f32>,
    observer: Observer,
    /// One observation, `3 × H × W` CHW in [0, 1].
    obs: Vec<f32>,
    /// With mirroring: the mirrored observation (`3 × H × W`) and the symmetrised output (one
    /// per action); empty without.
    mirror_obs: Vec<f32>,
    mirror_out: Vec<f32>,
    /// ε of ε-greedy acting (0: greedy).
    epsilon: f64,
    /// The seed of the episodes' streams of ε-greedy acting.
    epsilon_seed: u64,
    /// The current episode's stream of ε-greedy acting (`None` when greedy).
    rng: Option<Pcg64>,
    /// With [`GreedyPolicy::avoiding_repeats`]: the actions taken from each image seen in this
    /// episode; `None` without.
    taken: Option<RepeatMemory>,
}

impl GreedyPolicy {
    /// A policy with parameters `params` (flat, `arch`'s layout) seeing through the camera
    /// `view` over a surface of `geometry`. The image size is the architecture's input size.
    pub fn new(
        arch: &Arch,
        params: Vec<f32>,
        view: CameraView,
        geometry: &Geometry,
    ) -> Result<Self, EvalError> {
        Self::ensemble(arch, vec![params], view, geometry)
    }

    /// The ensemble of the networks `members` (each flat, `arch`'s layout; at least one),
    /// seeing through `view`. One member is the same policy as [`GreedyPolicy::new`], bit
    /// for bit.
    pub fn ensemble(
        arch: &Arch,
        members: Vec<Vec<f32>>,
        view: CameraView,
        geometry: &Geometry,
    ) -> Result<Self, EvalError> {
        let mut members = members.into_iter();
        let Some(params) = members.next() else {
            return Err(EvalError::Arch(
                "an ensemble needs at least one network".into(),
            ));
        };
        let [c, h, w] = arch.input;
        if c != 3 {
            return Err(EvalError::Arch(format!(
                "the network takes {c} input channels; observations are RGB (3)"
            )));
        }
        let net = QNet::with_params(arch, params).map_err(|e| EvalError::Arch(e.to_string()))?;
        if net.num_actions() != crate::sim::NUM_ACTIONS {
            return Err(EvalError::Arch(format!(
                "the network has {} outputs; the task has {} actions",
                net.num_actions(),
                crate::sim::NUM_ACTIONS
            )));
        }
        let others: Vec<Vec<f32>> = members.collect();
        if let Some(bad) = others.iter().find(|p| p.len() != net.layout().len) {
            return Err(EvalError::Arch(format!(
                "an ensemble member has {} parameters, the architecture has {}",
                bad.len(),
                net.layout().len
            )));
        }
        let observer = Observer::with_size(view, geometry, w, h)
            .map_err(|e| EvalError::Arch(e.to_string()))?;
        Ok(GreedyPolicy {
            mean: vec![0.0; net.num_actions()],
            net,
            others,
            observer,
            obs: vec![0.0; c * h * w],
            mirror_obs: Vec::new(),
            mirror_out: Vec::new(),
            epsilon: 0.0,
            epsilon_seed: 0,
            rng: None,
            taken: None,
        })
    }

    /// The same policy acting ε-greedily (see the type's docs) with the random streams of
    /// `seed`, or greedily for `epsilon = 0` (the default). `epsilon` must be in `[0, 1]`.
    pub fn epsilon_greedy(mut self, epsilon: f64, seed: u64) -> Result<Self, EvalError> {
        if !(0.0..=1.0).contains(&epsilon) {
            return Err(EvalError::Epsilon(epsilon));
        }
        self.epsilon = epsilon;
        self.epsilon_seed = seed;
        self.rng = (epsilon > 0.0).then(|| episode_stream(seed, Stream::EvalEpsilon, 0));
        Ok(self)
    }

    /// The same policy, avoiding the actions it has already taken from an image it sees again
    /// (`on = true`; see the type's docs), or not (`false`, the default).
    pub fn avoiding_repeats(mut self, on: bool) -> Self {
        self.taken = on.then(RepeatMemory::default);
        self
    }

    /// Starts episode `episode` (e.g. the scene's index in its set): ε-greedy acting draws
    /// from that episode's own stream from here on, and [`GreedyPolicy::avoiding_repeats`]
    /// forgets the images of the last episode. Nothing for the plain greedy policy.
    pub fn begin_episode(&mut self, episode: u64) {
        if let Some(taken) = self.taken.as_mut() {
            taken.clear();
        }
        if self.epsilon > 0.0 {
            self.rng = Some(episode_stream(
                self.epsilon_seed,
                Stream::EvalEpsilon,
                episode,
            ));
        }
    }

    /// The same policy, acting on the mean of its outputs on the image and on the image
    /// mirrored left-right (`on = true`; see the type's docs), or not (`false`, the default).
    pub fn mirrored(mut self, on: bool) -> Self {
        if on {
            self.mirror_obs = vec![0.0; self.obs.len()];
            self.mirror_out = vec![0.0; self.net.num_actions()];
        } else {
            self.mirror_obs = Vec::new();
            self.mirror_out = Vec::new();
        }
        self
    }

    /// Whether the policy averages over the mirrored image ([`GreedyPolicy::mirrored`]).
    pub fn is_mirrored(&self) -> bool {
        !self.mirror_out.is_empty()
    }

    /// The network (with the first member's parameters, for an ensemble).
    pub fn net(&self) -> &QNet {
        &self.net
    }

    /// Networks in the ensemble (1 for a single network).
    pub fn members(&self) -> usize {
        1 + self.others.len()
    }

    /// Q-values of the image of `state` (one per action; an ensemble's mean; with mirroring,
    /// the symmetrised mean).
    pub fn q_values(&mut self, state: &SimState) -> &[f32] {
        if self.is_mirrored() {
            // Straight into the buffer that `symmetrised` mirrors in place.
            self.observer.chw(state, &mut self.mirror_obs);
            return self.symmetrised();
        }
        self.observer.chw(state, &mut self.obs);
        Self::outputs(&mut self.net, &self.others, &mut self.mean, &self.obs)
    }

    /// Q-values of an observation already in the network's layout (`3 × H × W`, [0, 1]).
    pub fn q_values_of_image(&mut self, obs: &[f32]) -> &[f32] {
        if self.is_mirrored() {
            self.mirror_obs.copy_from_slice(obs);
            return self.symmetrised();
        }
        Self::outputs(&mut self.net, &self.others, &mut self.mean, obs)
    }

    /// With the observation in `mirror_obs`: `(q(x)[a] + q(mirror(x))[mirror(a)]) / 2` for every
    /// action `a`, into `mirror_out` (the image's outputs first, then the mirror's, in one
    /// fixed order).
    fn symmetrised(&mut self) -> &[f32] {
        let q = Self::outputs(
            &mut self.net,
            &self.others,
            &mut self.mean,
            &self.mirror_obs,
        );
        self.mirror_out.copy_from_slice(q);
        mirror_rows(&mut self.mirror_obs, self.observer.size().0);
        let q = Self::outputs(
            &mut self.net,
            &self.others,
            &mut self.mean,
            &self.mirror_obs,
        );
        for (a, m) in self.mirror_out.iter_mut().enumerate() {
            let b = Action::from_index(a)
                .expect("NUM_ACTIONS outputs")
                .mirrored();
            *m = 0.5 * (*m + q[b.index()]);
        }
        &self.mirror_out
    }

    /// The output of `net` on `obs`, or with `others`, the mean of the outputs of `net` and of
    /// `net` with each of `others`' parameters: summed in member order into `mean`, then
    /// divided by the member count.
    fn outputs<'a>(
        net: &'a mut QNet,
        others: &[Vec<f32>],
        mean: &'a mut [f32],
        obs: &[f32],
    ) -> &'a [f32] {
        if others.is_empty() {
            return net.forward(obs, 1);
        }
        mean.copy_from_slice(net.forward(obs, 1));
        for params in others {
            let q = net.forward_with(params, obs, 1);
            for (m, &v) in mean.iter_mut().zip(q) {
                *m += v;
            }
        }
        let k = (1 + others.len()) as f32;
        for m in mean.iter_mut() {
            *m /= k;
        }
        mean
    }

    /// The greedy action in `state` (ties go to the lowest action index); with ε-greedy
    /// acting, a uniformly random one with probability ε (the network then does not run).
    pub fn act(&mut self, state: &SimState) -> Action {
        if let Some(rng) = self.rng.as_mut()
            && rng.random::<f64>() < self.epsilon
        {
            let a = rng.random_range(0..NUM_ACTIONS);
            return Action::from_index(a).expect("an index below NUM_ACTIONS");
        }
        let q: [f32; NUM_ACTIONS] = self
            .q_values(state)
            .try_into()
            .expect("the network has NUM_ACTIONS outputs");
        let a = match self.taken.as_mut() {
            None => argmax(&q),
            // The image of this step: `obs`, or with mirroring `mirror_obs` as `q_values` left it.
            Some(taken) if self.mirror_out.is_empty() => taken.act(&self.obs, &q),
            Some(taken) => taken.act(&self.mirror_obs, &q),
        };
        Action::from_index(a).expect("an index below NUM_ACTIONS")
    }
}

/// The memory of a policy that avoids repeats (ours, beyond the paper; see
/// [`GreedyPolicy::avoiding_repeats`], and `learning.exploit_avoid_repeats` for training): for
/// each image seen in an episode, by its hash, the actions taken from it. Clear it at each
/// episode's start.
#[derive(Clone, Debug, Default)]
pub struct RepeatMemory {
    /// A bit per action, by the image's hash.
    taken: std::collections::HashMap<u64, u8>,
}

impl RepeatMemory {
    /// Forgets every image (a new episode).
    pub fn clear(&mut self) {
        self.taken.clear();
    }

    /// The action index to take from `image`, whose values are `q`: the one of highest value
    /// not yet taken from that image (ties to the lowest index; on a new image, the greedy
    /// one), recorded as taken. After all five, it starts over from the greedy one.
    pub fn act(&mut self, image: &[f32], q: &[f32; NUM_ACTIONS]) -> usize {
        let taken = self.taken.entry(image_hash(image)).or_insert(0);
        if *taken == (1 << NUM_ACTIONS) - 1 {
            *taken = 0;
        }
        let a = best_untaken(q, *taken);
        *taken |= 1 << a;
        a
    }
}

/// The action of highest value whose bit in `taken` is clear (ties to the lowest index, as
/// [`argmax`]); `taken` must leave one clear.
fn best_untaken(q: &[f32; NUM_ACTIONS], taken: u8) -> usize {
    let mut best: Option<usize> = None;
    for (a, &v) in q.iter().enumerate() {
        if taken & (1 << a) == 0 && best.is_none_or(|b| v > q[b]) {
            best = Some(a);
        }
    }
    best.expect("an action not yet taken")
}

/// A 64-bit hash of an image's exact bits (FNV-1a over the `f32` words): equal images, equal
/// keys; two different images of one episode share a key with probability about 2⁻⁶⁴ per pair.
fn image_hash(image: &[f32]) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for v in image {
        h ^= u64::from(v.to_bits());
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    h
}
