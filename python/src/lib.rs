//! The Python extension module `rearrange._rearrange` (issue 46): the environment, the vector
//! environment and the policy of the `rearrange` crate, for the Gymnasium classes of the
//! `rearrange` Python package (python/rearrange/). Nothing is simulated, rendered or rewarded
//! here: every call goes to the crate.
//!
//! Errors cross into Python as `ValueError` naming what was wrong; the GIL is released while
//! Rust steps and renders.

use std::collections::HashMap;
use std::path::PathBuf;

use numpy::ndarray::{Array1, Array2, Array3, Array4};
use numpy::{
    IntoPyArray, PyArray1, PyArray2, PyArray3, PyArray4, PyReadonlyArray1, PyReadonlyArrayDyn,
};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyDict;

use rearrange::eval::{GreedyPolicy, outcome_name};
use rearrange::gym::{EpisodeEnv, OBS_BYTES, Pick, PixelVecEnv, SceneSource, VecEnvError, VecStep};
use rearrange::nn::argmax;
use rearrange::pixels::{CameraView, OBS_SIDE};
use rearrange::render::{Image, Renderer};
use rearrange::sim::generate::Distribution;
use rearrange::sim::{Action, EnvConfig, NUM_ACTIONS, Outcome, Scene, SimState};

fn value_error(e: impl std::fmt::Display) -> PyErr {
    PyValueError::new_err(e.to_string())
}

fn vec_err(e: VecEnvError) -> PyErr {
    value_error(e)
}

fn camera_of(name: &str) -> PyResult<CameraView> {
    match name {
        "oblique" => Ok(CameraView::Oblique),
        "top_down" => Ok(CameraView::TopDown),
        other => Err(value_error(format!(
            "camera = {other:?}: expected \"oblique\" or \"top_down\""
        ))),
    }
}

fn distribution_of(name: &str) -> PyResult<Distribution> {
    match name {
        "train" => Ok(Distribution::Train),
        "test" => Ok(Distribution::Test),
        "near" => Ok(Distribution::Near),
        other => Err(value_error(format!(
            "distribution = {other:?}: expected \"train\", \"test\" or \"near\""
        ))),
    }
}

fn action_of(a: i64) -> PyResult<Action> {
    usize::try_from(a)
        .ok()
        .and_then(Action::from_index)
        .ok_or_else(|| {
            value_error(format!(
                "action {a} is not one of the {NUM_ACTIONS} push directions 0..=4"
            ))
        })
}

/// The config of a task with episode limit `limit`.
fn env_config(limit: u32) -> EnvConfig {
    EnvConfig {
        n_steps: limit,
        ..EnvConfig::default()
    }
}

/// A reset's scene: `scene_json` (the scene-file format), else test-set scene `test_index`,
/// else the stream's scene from `distribution` and `obstacles`.
fn pick_of(
    default: SceneSource,
    scene_json: Option<&str>,
    test_index: Option<usize>,
    distribution: Option<&str>,
    obstacles: Option<usize>,
) -> PyResult<Pick> {
    if let Some(json) = scene_json {
        let scene =
            Scene::from_json(json).map_err(|e| value_error(format!("options[\"scene\"]: {e}")))?;
        return Ok(Pick::Scene(Box::new(scene)));
    }
    let obstacles = obstacles.unwrap_or(default.obstacles);
    if let Some(index) = test_index {
        return Ok(Pick::TestIndex { index, obstacles });
    }
    let distribution = match distribution {
        Some(d) => distribution_of(d)?,
        None => default.distribution,
    };
    Ok(Pick::Stream(SceneSource {
        distribution,
        obstacles,
    }))
}

/// The state's positions as arrays (cm, the surface frame; yaw in radians).
fn state_info<'py>(py: Python<'py>, d: &Bound<'py, PyDict>, s: &SimState) -> PyResult<()> {
    d.set_item(
        "tool",
        Array1::from(vec![s.tool.x, s.tool.y]).into_pyarray(py),
    )?;
    d.set_item(
        "object",
        Array1::from(vec![s.object.pos.x, s.object.pos.y, s.object.yaw]).into_pyarray(py),
    )?;
    d.set_item(
        "target",
        Array1::from(vec![s.target.x, s.target.y]).into_pyarray(py),
    )?;
    let mut obstacles = Array2::<f32>::zeros((s.obstacles.len(), 3));
    for (i, o) in s.obstacles.iter().enumerate() {
        obstacles[[i, 0]] = o.pos.x;
        obstacles[[i, 1]] = o.pos.y;
        obstacles[[i, 2]] = o.yaw;
    }
    d.set_item("obstacles", obstacles.into_pyarray(py))?;
    Ok(())
}

/// What `Env.step` returns: the observation, the reward and the outcome's name.
type StepOut<'py> = (Bound<'py, PyArray3<u8>>, f32, Option<&'static str>);

/// What `VecEnv.step` returns: observations, rewards, outcome names and autoreset flags.
type VecStepOut<'py> = (
    Bound<'py, PyArray4<u8>>,
    Bound<'py, PyArray1<f32>>,
    Vec<Option<&'static str>>,
    Bound<'py, PyArray1<bool>>,
);

/// One environment: a scene stream seen through the camera (`rearrange::gym::EpisodeEnv`).
#[pyclass(module = "rearrange._rearrange")]
struct Env {
    env: EpisodeEnv,
    view: CameraView,
    obs: Vec<u8>,
    /// The human view's renderer, by side.
    human: Option<(usize, Renderer, Image)>,
    last_outcome: Option<Outcome>,
    last_terms: [f32; 3],
}

#[pymethods]
impl Env {
    #[new]
    #[pyo3(signature = (camera="oblique", episode_limit=150, friction=None, distribution="train", obstacles=2))]
    fn new(
        camera: &str,
        episode_limit: u32,
        friction: Option<f32>,
        distribution: &str,
        obstacles: usize,
    ) -> PyResult<Env> {
        let view = camera_of(camera)?;
        let source = SceneSource {
            distribution: distribution_of(distribution)?,
            obstacles,
        };
        let env =
            EpisodeEnv::new(env_config(episode_limit), view, source, friction).map_err(vec_err)?;
        Ok(Env {
            env,
            view,
            obs: vec![0; OBS_BYTES],
            human: None,
            last_outcome: None,
            last_terms: [0.0; 3],
        })
    }

    /// Starts an episode and returns its first observation, `(128, 128, 3)` uint8.
    #[pyo3(signature = (seed=None, scene_json=None, test_index=None, distribution=None, obstacles=None))]
    fn reset<'py>(
        &mut self,
        py: Python<'py>,
        seed: Option<u64>,
        scene_json: Option<&str>,
        test_index: Option<usize>,
        distribution: Option<&str>,
        obstacles: Option<usize>,
    ) -> PyResult<Bound<'py, PyArray3<u8>>> {
        let pick = pick_of(
            self.env.source(),
            scene_json,
            test_index,
            distribution,
            obstacles,
        )?;
        let env = &mut self.env;
        let obs = &mut self.obs;
        py.detach(|| {
            env.reset(seed, &pick)?;
            env.observe(obs);
            Ok::<(), VecEnvError>(())
        })
        .map_err(vec_err)?;
        self.last_outcome = None;
        self.last_terms = [0.0; 3];
        Ok(self.observation(py))
    }

    /// One push: `(observation, reward, outcome name or None)`.
    fn step<'py>(&mut self, py: Python<'py>, action: i64) -> PyResult<StepOut<'py>> {
        let a = action_of(action)?;
        if let Some(o) = self.env.pixel_env().env().outcome() {
            return Err(value_error(format!(
                "the episode has already ended ({}); call reset()",
                outcome_name(o)
            )));
        }
        let env = &mut self.env;
        let obs = &mut self.obs;
        let r = py.detach(|| {
            let r = env.step(a);
            env.observe(obs);
            r
        });
        self.last_outcome = r.outcome;
        self.last_terms = [r.reward.tool, r.reward.target, r.reward.term];
        Ok((
            self.observation(py),
            r.reward.total,
            r.outcome.map(outcome_name),
        ))
    }

    /// The info dict of the current state.
    fn info<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let d = PyDict::new(py);
        let pe = self.env.pixel_env();
        d.set_item("outcome", self.last_outcome.map(outcome_name))?;
        d.set_item("is_success", self.last_outcome == Some(Outcome::Success))?;
        d.set_item("steps", pe.env().steps())?;
        d.set_item("scene_seed", self.env.scene_seed())?;
        let t = PyDict::new(py);
        t.set_item("tool", self.last_terms[0])?;
        t.set_item("target", self.last_terms[1])?;
        t.set_item("term", self.last_terms[2])?;
        d.set_item("reward_terms", t)?;
        state_info(py, &d, pe.state())?;
        Ok(d)
    }

    /// The current scene, in the scene-file format (JSON): starting from it continues with the
    /// cubes at rest.
    fn scene_json(&self) -> String {
        self.env.pixel_env().env().current_scene().to_json()
    }

    /// The current state as JSON (`SimState`, as `render --state` reads it).
    fn state_json(&self) -> PyResult<String> {
        serde_json::to_string(self.env.pixel_env().state()).map_err(value_error)
    }

    /// `(stream seed, episode index in the stream)`.
    fn stream_position(&self) -> (u64, u64) {
        self.env.stream_position()
    }

    /// The camera's name.
    #[getter]
    fn camera(&self) -> &'static str {
        self.view.name()
    }

    /// The episode limit.
    #[getter]
    fn episode_limit(&self) -> u32 {
        self.env.pixel_env().env().config().n_steps
    }

    /// The current state drawn by the observation camera at `size × size` (the picture of
    /// `rearrange render --size SIZE`).
    fn render<'py>(&mut self, py: Python<'py>, size: usize) -> PyResult<Bound<'py, PyArray3<u8>>> {
        if !(16..=2048).contains(&size) {
            return Err(value_error(format!(
                "render_size = {size}: must lie in 16..=2048"
            )));
        }
        if self.human.as_ref().is_none_or(|h| h.0 != size) {
            let geometry = &self.env.pixel_env().env().config().scenes.geometry;
            let r = Renderer::try_new(self.view.camera(geometry), size, size, 1)
                .map_err(value_error)?;
            self.human = Some((size, r, Image::new(size, size)));
        }
        let (_, r, img) = self.human.as_mut().expect("made above");
        r.render(self.env.pixel_env().state(), img);
        let a = Array3::from_shape_vec((size, size, 3), img.data.clone()).map_err(value_error)?;
        Ok(a.into_pyarray(py))
    }
}

impl Env {
    fn observation<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray3<u8>> {
        Array3::from_shape_vec((OBS_SIDE, OBS_SIDE, 3), self.obs.clone())
            .expect("OBS_BYTES")
            .into_pyarray(py)
    }
}

/// N environments stepped in parallel inside Rust (`rearrange::gym::PixelVecEnv`).
#[pyclass(module = "rearrange._rearrange")]
struct VecEnv {
    envs: PixelVecEnv,
    view: CameraView,
    obs: Vec<u8>,
    steps: Vec<VecStep>,
}

#[pymethods]
impl VecEnv {
    #[new]
    #[pyo3(signature = (num_envs, camera="oblique", episode_limit=150, friction=None, distribution="train", obstacles=2, num_threads=0))]
    fn new(
        num_envs: usize,
        camera: &str,
        episode_limit: u32,
        friction: Option<f32>,
        distribution: &str,
        obstacles: usize,
        num_threads: usize,
    ) -> PyResult<VecEnv> {
        let view = camera_of(camera)?;
        let source = SceneSource {
            distribution: distribution_of(distribution)?,
            obstacles,
        };
        let envs = PixelVecEnv::new(
            num_envs,
            env_config(episode_limit),
            view,
            source,
            friction,
            num_threads,
        )
        .map_err(vec_err)?;
        Ok(VecEnv {
            envs,
            view,
            obs: vec![0; num_envs * OBS_BYTES],
            steps: vec![VecStep::default(); num_envs],
        })
    }

    /// Resets every copy, copy i with `seeds[i]` (None: its next episode), and returns the
    /// `(N, 128, 128, 3)` observations.
    #[pyo3(signature = (seeds, scene_json=None, test_index=None, distribution=None, obstacles=None))]
    fn reset<'py>(
        &mut self,
        py: Python<'py>,
        seeds: Vec<Option<u64>>,
        scene_json: Option<&str>,
        test_index: Option<usize>,
        distribution: Option<&str>,
        obstacles: Option<usize>,
    ) -> PyResult<Bound<'py, PyArray4<u8>>> {
        let picks = self
            .envs
            .envs()
            .iter()
            .map(|e| pick_of(e.source(), scene_json, test_index, distribution, obstacles))
            .collect::<PyResult<Vec<Pick>>>()?;
        let envs = &mut self.envs;
        let obs = &mut self.obs;
        py.detach(|| envs.reset_with(&seeds, &picks, obs))
            .map_err(vec_err)?;
        Ok(self.observations(py))
    }

    /// One step of every copy: `(observations, rewards, outcome names or None, autoreset
    /// flags)`; a copy whose episode ended at the previous step starts its next one instead.
    fn step<'py>(
        &mut self,
        py: Python<'py>,
        actions: PyReadonlyArray1<'py, i64>,
    ) -> PyResult<VecStepOut<'py>> {
        let n = self.envs.len();
        let raw = actions.as_slice().map_err(value_error)?;
        if raw.len() != n {
            return Err(value_error(format!(
                "{} actions for {n} environments: expected an array of shape ({n},)",
                raw.len()
            )));
        }
        let acts = raw
            .iter()
            .map(|&a| action_of(a))
            .collect::<PyResult<Vec<Action>>>()?;
        let envs = &mut self.envs;
        let obs = &mut self.obs;
        let steps = &mut self.steps;
        py.detach(|| envs.step(&acts, obs, steps))
            .map_err(vec_err)?;
        let rewards = Array1::from_iter(self.steps.iter().map(|s| s.reward)).into_pyarray(py);
        let outcomes = self
            .steps
            .iter()
            .map(|s| s.outcome.map(outcome_name))
            .collect();
        let resets = Array1::from_iter(self.steps.iter().map(|s| s.reset)).into_pyarray(py);
        Ok((self.observations(py), rewards, outcomes, resets))
    }

    /// Per copy: the info fields of the current state (as `Env.info`, without the outcome).
    fn infos<'py>(&self, py: Python<'py>) -> PyResult<Vec<Bound<'py, PyDict>>> {
        self.envs
            .envs()
            .iter()
            .map(|e| {
                let d = PyDict::new(py);
                d.set_item("steps", e.pixel_env().env().steps())?;
                d.set_item("scene_seed", e.scene_seed())?;
                state_info(py, &d, e.pixel_env().state())?;
                Ok(d)
            })
            .collect()
    }

    /// The current scene of copy `i`, as scene JSON.
    fn scene_json(&self, i: usize) -> PyResult<String> {
        let e = self
            .envs
            .envs()
            .get(i)
            .ok_or_else(|| value_error(format!("environment {i} of {}", self.envs.len())))?;
        Ok(e.pixel_env().env().current_scene().to_json())
    }

    /// The camera's name.
    #[getter]
    fn camera(&self) -> &'static str {
        self.view.name()
    }

    /// Worker threads.
    #[getter]
    fn num_threads(&self) -> usize {
        self.envs.threads()
    }

    /// Copies.
    #[getter]
    fn num_envs(&self) -> usize {
        self.envs.len()
    }
}

impl VecEnv {
    fn observations<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray4<u8>> {
        Array4::from_shape_vec((self.envs.len(), OBS_SIDE, OBS_SIDE, 3), self.obs.clone())
            .expect("N · OBS_BYTES")
            .into_pyarray(py)
    }
}

/// A `rearrange` checkpoint's greedy policy, run by the crate's network engine.
#[pyclass(module = "rearrange._rearrange")]
struct Policy {
    policy: GreedyPolicy,
    view: CameraView,
    input: [usize; 3],
    tags: HashMap<String, String>,
    chw: Vec<f32>,
}

#[pymethods]
impl Policy {
    #[new]
    fn new(path: PathBuf) -> PyResult<Policy> {
        let (arch, params, tags) = rearrange::nn::load_tagged(&path)
            .map_err(|e| value_error(format!("cannot load {}: {e}", path.display())))?;
        let view = CameraView::from_tags(&tags)
            .map_err(|e| value_error(format!("{}: {e}", path.display())))?;
        let geometry = EnvConfig::default().scenes.geometry;
        let policy = GreedyPolicy::new(&arch, params, view, &geometry)
            .map_err(|e| value_error(format!("{}: {e}", path.display())))?;
        let input = arch.input;
        Ok(Policy {
            policy,
            view,
            input,
            tags: tags.into_iter().collect(),
            chw: vec![0.0; input.iter().product()],
        })
    }

    /// The camera the checkpoint records.
    #[getter]
    fn camera(&self) -> &'static str {
        self.view.name()
    }

    /// The checkpoint's tags.
    #[getter]
    fn tags(&self) -> HashMap<String, String> {
        self.tags.clone()
    }

    /// Q-values (or logits) of a batch of observations, `(B, H, W, 3)` uint8 → `(B, 5)` f32.
    fn q_values<'py>(
        &mut self,
        py: Python<'py>,
        obs: PyReadonlyArrayDyn<'py, u8>,
    ) -> PyResult<Bound<'py, PyArray2<f32>>> {
        let [c, h, w] = self.input;
        let view = obs.as_array();
        let shape = view.shape().to_vec();
        if shape.len() != 4 || shape[1] != h || shape[2] != w || shape[3] != c {
            return Err(value_error(format!(
                "observations of shape {shape:?}: expected (B, {h}, {w}, {c}) uint8"
            )));
        }
        let b = shape[0];
        let data: Vec<u8> = view.iter().copied().collect();
        let policy = &mut self.policy;
        let chw = &mut self.chw;
        let q = py.detach(|| {
            let mut q = Array2::<f32>::zeros((b, NUM_ACTIONS));
            let frame = c * h * w;
            for (i, img) in data.chunks_exact(frame).enumerate() {
                Image {
                    width: w,
                    height: h,
                    data: img.to_vec(),
                }
                .write_chw_f32(chw);
                let out = policy.q_values_of_image(chw);
                for (k, &v) in out.iter().enumerate() {
                    q[[i, k]] = v;
                }
            }
            q
        });
        Ok(q.into_pyarray(py))
    }
}

/// The greedy action of each row of Q-values (ties to the lowest index, as the crate's policy).
#[pyfunction]
fn greedy<'py>(
    py: Python<'py>,
    q: numpy::PyReadonlyArray2<'py, f32>,
) -> PyResult<Bound<'py, PyArray1<i64>>> {
    let a = q.as_array();
    if a.ncols() != NUM_ACTIONS {
        return Err(value_error(format!(
            "{} Q-values per row: expected {NUM_ACTIONS}",
            a.ncols()
        )));
    }
    let acts: Vec<i64> = a
        .rows()
        .into_iter()
        .map(|r| argmax(&r.to_vec()) as i64)
        .collect();
    Ok(Array1::from(acts).into_pyarray(py))
}

#[pymodule]
fn _rearrange(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<Env>()?;
    m.add_class::<VecEnv>()?;
    m.add_class::<Policy>()?;
    m.add_function(wrap_pyfunction!(greedy, m)?)?;
    m.add("OBS_SIDE", OBS_SIDE)?;
    m.add("NUM_ACTIONS", NUM_ACTIONS)?;
    Ok(())
}
