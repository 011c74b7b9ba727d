//! The greedy policy π(x) = argmax_a Q(x, a; θ) (paper Eq. 3) of a trained network, seeing the
//! scene only through the camera image, as the agent does.

use crate::nn::{Arch, QNet, argmax};
use crate::render::{Camera, Renderer};
use crate::sim::{Action, SimState};

use super::EvalError;

/// A Q-network with its renderer and an input buffer: one call renders the state, runs the
/// network on the image and picks the action. Allocates nothing per call.
pub struct GreedyPolicy {
    net: QNet,
    renderer: Renderer,
    /// One observation, `3 × H × W` CHW in [0, 1].
    obs: Vec<f32>,
}

impl GreedyPolicy {
    /// A policy with parameters `params` (flat, `arch`'s layout) seeing through `camera`. The
    /// image size is the architecture's input size.
    pub fn new(arch: &Arch, params: Vec<f32>, camera: Camera) -> Result<Self, EvalError> {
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
        let renderer =
            Renderer::try_new(camera, w, h, 1).map_err(|e| EvalError::Arch(e.to_string()))?;
        Ok(GreedyPolicy {
            net,
            renderer,
            obs: vec![0.0; c * h * w],
        })
    }

    /// The network.
    pub fn net(&self) -> &QNet {
        &self.net
    }

    /// Q-values of the image of `state` (one per action).
    pub fn q_values(&mut self, state: &SimState) -> &[f32] {
        self.renderer.render_chw(state, &mut self.obs);
        self.net.forward(&self.obs, 1)
    }

    /// Q-values of an observation already in the network's layout (`3 × H × W`, [0, 1]).
    pub fn q_values_of_image(&mut self, obs: &[f32]) -> &[f32] {
        self.net.forward(obs, 1)
    }

    /// The greedy action in `state` (ties go to the lowest action index).
    pub fn act(&mut self, state: &SimState) -> Action {
        let q = self.q_values(state);
        Action::from_index(argmax(q)).expect("the network has NUM_ACTIONS outputs")
    }
}
