//! PROVISIONAL (branch `python`): a stand-in with the signatures of the lead's planned
//! `rearrange::pixels` module, so that `pixels::vec` and the Python binding build before it lands
//! on main. At the merge of main, main's file replaces this one whole, keeping only the
//! `pub mod vec;` line.

use crate::render::{Image, Renderer};
use crate::sim::{Action, Env, EnvConfig, Geometry, Scene, SceneError, SimState, StepResult};

pub use crate::render::CameraView;

pub mod vec;

/// The side of the agent's square camera image, in pixels (the paper's 128).
pub const OBS_SIDE: usize = 128;

/// One camera view drawing states into images of one size: the agent's eye.
#[derive(Clone, Debug)]
pub struct Observer {
    view: CameraView,
    renderer: Renderer,
}

impl Observer {
    /// The agent's view: `view` over a surface of `geometry`, [`OBS_SIDE`]² pixels.
    pub fn new(view: CameraView, geometry: &Geometry) -> Observer {
        Observer {
            view,
            renderer: Renderer::new(view.camera(geometry), OBS_SIDE, OBS_SIDE),
        }
    }

    /// The named view.
    pub fn view(&self) -> CameraView {
        self.view
    }

    /// The observation of `state` as CHW floats in `[0, 1]`.
    pub fn chw(&mut self, state: &SimState, out: &mut [f32]) {
        self.renderer.render_chw(state, out);
    }

    /// The observation of `state` as RGB bytes.
    pub fn hwc(&mut self, state: &SimState, out: &mut Image) {
        self.renderer.render(state, out);
    }
}

/// The task seen through the camera.
#[derive(Clone)]
pub struct PixelEnv {
    env: Env,
    observer: Observer,
}

impl PixelEnv {
    /// The task of `cfg` seen through `view`.
    pub fn new(cfg: EnvConfig, view: CameraView) -> PixelEnv {
        let observer = Observer::new(view, &cfg.scenes.geometry);
        PixelEnv {
            env: Env::new(cfg),
            observer,
        }
    }

    /// Starts an episode in the training scene of `seed`.
    pub fn reset(&mut self, seed: u64) {
        self.env.reset(seed);
    }

    /// Starts an episode in `scene`.
    pub fn reset_to(&mut self, scene: &Scene) -> Result<(), SceneError> {
        self.env.reset_to(scene)
    }

    /// One push.
    pub fn step(&mut self, action: Action) -> StepResult {
        self.env.step(action)
    }

    /// The current observation, CHW floats.
    pub fn observe_chw(&mut self, out: &mut [f32]) {
        self.observer.chw(self.env.state(), out);
    }

    /// The current observation as an RGB image.
    pub fn observe_hwc(&mut self, out: &mut Image) {
        self.observer.hwc(self.env.state(), out);
    }

    /// The underlying environment.
    pub fn env(&self) -> &Env {
        &self.env
    }

    /// The simulator state.
    pub fn state(&self) -> &SimState {
        self.env.state()
    }

    /// The observer.
    pub fn observer(&self) -> &Observer {
        &self.observer
    }
}
