//! The observation boundary: what the agent sees. A scene, a camera and the rasterizer make the
//! `[3, 128, 128]` image a network takes; nothing above this module builds a renderer for the
//! agent's view or chooses a camera itself.
//!
//! - [`CameraView`]: the named cameras a config, a command line or a checkpoint can choose, and
//!   the checkpoint tag that records the one a policy was trained with;
//! - [`Observer`]: one view rendering states into the network's CHW floats or RGB bytes;
//! - [`BatchObserver`]: the same for a batch of states, in parallel, bit-identical on any
//!   thread count;
//! - [`PixelEnv`]: the task environment ([`crate::sim::Env`]) seen through an [`Observer`].
//!
//! ```
//! use rearrange::pixels::{CameraView, OBS_SIDE, PixelEnv};
//! use rearrange::sim::{Action, EnvConfig};
//! let mut env = PixelEnv::new(EnvConfig::default(), CameraView::Oblique);
//! env.reset(7);
//! let r = env.step(Action::FORWARD);
//! let mut obs = vec![0.0; 3 * OBS_SIDE * OBS_SIDE];
//! env.observe_chw(&mut obs);
//! assert!(obs.iter().all(|v| (0.0..=1.0).contains(v)));
//! # let _ = r;
//! ```

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

use crate::render::{BatchRenderer, Camera, Image, RenderError, Renderer};
use crate::sim::{Action, Env, EnvConfig, Geometry, Scene, SceneError, SimState, StepResult};

/// The side of the agent's square camera image, in pixels (the paper's 128).
pub const OBS_SIDE: usize = 128;

/// Which camera observes the scene: the named views a config or a command line can choose.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum CameraView {
    /// [`Camera::oblique_default`]: perspective, beside and above the robot (the default).
    #[default]
    Oblique,
    /// [`Camera::top_down`]: orthographic, straight above the work surface. A config may also
    /// spell it `top-down`, as the command line's `--camera` does.
    #[serde(alias = "top-down")]
    TopDown,
}

impl CameraView {
    /// The checkpoint tag (`nn::save_tagged`) that records the view a policy was trained with.
    pub const TAG: &'static str = "camera";

    /// The camera of this view for a surface of `geometry`.
    pub fn camera(self, geometry: &Geometry) -> Camera {
        match self {
            CameraView::Oblique => Camera::oblique_default(),
            CameraView::TopDown => Camera::top_down(geometry),
        }
    }

    /// The view's name in configs and tags: `oblique` or `top_down`.
    pub fn name(self) -> &'static str {
        match self {
            CameraView::Oblique => "oblique",
            CameraView::TopDown => "top_down",
        }
    }

    /// The checkpoint tags of a policy trained through this view: none for the oblique default
    /// (so its checkpoints are byte for byte those written before the tag existed), else
    /// [`CameraView::TAG`] = [`CameraView::name`].
    pub fn tags(self) -> BTreeMap<String, String> {
        match self {
            CameraView::Oblique => BTreeMap::new(),
            v => BTreeMap::from([(Self::TAG.to_string(), v.name().to_string())]),
        }
    }

    /// The view recorded in a checkpoint's tags: oblique when there is no [`CameraView::TAG`].
    /// An unknown name is an error that names it.
    pub fn from_tags(tags: &BTreeMap<String, String>) -> Result<CameraView, String> {
        match tags.get(Self::TAG).map(String::as_str) {
            None | Some("oblique") => Ok(CameraView::Oblique),
            Some("top_down") => Ok(CameraView::TopDown),
            Some(other) => Err(format!(
                "tag `{}` is \"{other}\", expected \"oblique\" or \"top_down\"",
                Self::TAG
            )),
        }
    }
}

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

    /// `view` over a surface of `geometry` at `width × height` pixels (a network's input size).
    pub fn with_size(
        view: CameraView,
        geometry: &Geometry,
        width: usize,
        height: usize,
    ) -> Result<Observer, RenderError> {
        Ok(Observer {
            view,
            renderer: Renderer::try_new(view.camera(geometry), width, height, 1)?,
        })
    }

    /// The named view.
    pub fn view(&self) -> CameraView {
        self.view
    }

    /// The camera.
    pub fn camera(&self) -> &Camera {
        self.renderer.camera()
    }

    /// Image size, `(width, height)`.
    pub fn size(&self) -> (usize, usize) {
        self.renderer.size()
    }

    /// Floats (or bytes) per observation: `3·width·height`.
    pub fn frame_len(&self) -> usize {
        let (w, h) = self.size();
        3 * w * h
    }

    /// The observation of `state` in the network's layout: CHW floats in `[0, 1]`
    /// ([`Renderer::render_chw`]).
    ///
    /// # Panics
    /// If `out.len() != self.frame_len()`.
    pub fn chw(&mut self, state: &SimState, out: &mut [f32]) {
        self.renderer.render_chw(state, out);
    }

    /// The observation of `state` as RGB bytes, row-major HWC ([`Renderer::render`]).
    ///
    /// # Panics
    /// If `out` is not of the observer's size.
    pub fn hwc(&mut self, state: &SimState, out: &mut Image) {
        self.renderer.render(state, out);
    }
}

/// An [`Observer`] for batches: frame `n` of the batch lands in
/// `out[n·frame_len .. (n+1)·frame_len]`, CHW, drawn in parallel on the caller's rayon pool
/// with the same bits on any number of threads ([`BatchRenderer`]).
#[derive(Clone, Debug)]
pub struct BatchObserver {
    view: CameraView,
    renderer: BatchRenderer,
}

impl BatchObserver {
    /// `view` over a surface of `geometry` at `width × height` pixels, with `workers` renderers
    /// (use `rayon::current_num_threads()`).
    pub fn new(
        view: CameraView,
        geometry: &Geometry,
        width: usize,
        height: usize,
        workers: usize,
    ) -> Result<BatchObserver, RenderError> {
        Ok(BatchObserver {
            view,
            renderer: BatchRenderer::new(view.camera(geometry), width, height, 1, workers)?,
        })
    }

    /// The named view.
    pub fn view(&self) -> CameraView {
        self.view
    }

    /// Floats per frame: `3·width·height`.
    pub fn frame_len(&self) -> usize {
        self.renderer.frame_len()
    }

    /// Renders `states[n]` into frame `n` of `out`.
    ///
    /// # Panics
    /// If `out.len() != states.len() · frame_len()`.
    pub fn chw(&mut self, states: &[&SimState], out: &mut [f32]) {
        self.renderer.render_chw(states, out);
    }
}

/// The task seen through the camera: a [`crate::sim::Env`] and an [`Observer`] of its
/// [`OBS_SIDE`]² image. The state stays available ([`PixelEnv::state`]) for rewards, episode
/// ends and diagnostics, as in the paper; the agent's input is the image.
#[derive(Clone)]
pub struct PixelEnv {
    env: Env,
    observer: Observer,
}

impl PixelEnv {
    /// The task of `cfg` seen through `view`. It holds the training scene of seed 0 until
    /// [`PixelEnv::reset`] or [`PixelEnv::reset_to`].
    pub fn new(cfg: EnvConfig, view: CameraView) -> PixelEnv {
        let observer = Observer::new(view, &cfg.scenes.geometry);
        PixelEnv {
            env: Env::new(cfg),
            observer,
        }
    }

    /// Starts an episode in the training scene of `seed` (the scene `rearrange scene --seed S`
    /// writes).
    pub fn reset(&mut self, seed: u64) {
        self.env.reset(seed);
    }

    /// Starts an episode in `scene`.
    pub fn reset_to(&mut self, scene: &Scene) -> Result<(), SceneError> {
        self.env.reset_to(scene)
    }

    /// One push ([`Env::step`]; a no-op after the episode's end).
    pub fn step(&mut self, action: Action) -> StepResult {
        self.env.step(action)
    }

    /// The current observation, CHW floats in `[0, 1]`, `3·OBS_SIDE²` of them.
    pub fn observe_chw(&mut self, out: &mut [f32]) {
        self.observer.chw(self.env.state(), out);
    }

    /// The current observation as an `OBS_SIDE × OBS_SIDE` RGB image.
    pub fn observe_hwc(&mut self, out: &mut Image) {
        self.observer.hwc(self.env.state(), out);
    }

    /// The underlying environment.
    pub fn env(&self) -> &Env {
        &self.env
    }

    /// The underlying environment, mutable (perturbations, tests).
    pub fn env_mut(&mut self) -> &mut Env {
        &mut self.env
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn views_round_trip_through_checkpoint_tags() {
        assert!(
            CameraView::Oblique.tags().is_empty(),
            "the default adds no tag"
        );
        for v in [CameraView::Oblique, CameraView::TopDown] {
            assert_eq!(CameraView::from_tags(&v.tags()), Ok(v));
            // The tag's name is the config's.
            let toml = toml::to_string(&std::collections::BTreeMap::from([("v", v)])).unwrap();
            assert_eq!(toml.trim(), format!("v = \"{}\"", v.name()));
        }
        // The command line's spelling reads too, and is written back as the config's.
        let dashed: BTreeMap<String, CameraView> = toml::from_str("v = \"top-down\"").unwrap();
        assert_eq!(dashed["v"], CameraView::TopDown);
        let odd = BTreeMap::from([(CameraView::TAG.to_string(), "fisheye".to_string())]);
        let err = CameraView::from_tags(&odd).unwrap_err();
        assert!(err.contains("fisheye") && err.contains("top_down"), "{err}");
    }

    #[test]
    fn pixel_env_observation_is_the_observers_image_of_its_state() {
        let cfg = EnvConfig::default();
        let mut env = PixelEnv::new(cfg.clone(), CameraView::TopDown);
        env.reset(3);
        env.step(Action::FORWARD);
        let mut a = vec![0.0; 3 * OBS_SIDE * OBS_SIDE];
        env.observe_chw(&mut a);
        let mut obs = Observer::new(CameraView::TopDown, &cfg.scenes.geometry);
        let mut b = vec![0.0; obs.frame_len()];
        obs.chw(env.state(), &mut b);
        assert_eq!(a, b);
        let mut img = Image::new(OBS_SIDE, OBS_SIDE);
        env.observe_hwc(&mut img);
        let mut c = vec![0.0; a.len()];
        img.write_chw_f32(&mut c);
        assert_eq!(a, c, "bytes and floats are the same picture");
    }
}
