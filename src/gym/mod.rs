//! Episodes drawn from a scene stream ([`EpisodeEnv`]), and many of them stepped in parallel
//! with Gymnasium's next-step autoreset ([`PixelVecEnv`]): the Rust side of the Python package
//! (`python/`), usable from Rust as well.
//!
//! # The scene stream
//! [`EpisodeEnv::reset`] with `Some(S)` starts episode 0 of seed `S`: for the training
//! distribution the scene of `rearrange scene --seed S` ([`crate::sim::generate::train_scene`]).
//! Every reset with `None` moves to the next episode `k = 1, 2, …` of the same stream, whose
//! scene seed is [`train_scene_seed`]`(S, k)`, the seed of training episode `k` of a
//! `train --method dqn --seed S` run. An explicit scene or a test-set scene ([`Pick`]) takes the
//! place of the stream's scene for that episode; the stream still advances.
//!
//! # Determinism
//! Every copy of [`PixelVecEnv`] owns its simulator and renderer and only ever touches its own
//! slice of the output, so the batches are the same bits on any number of threads (checked in
//! `tests/pixels_vec.rs`), and equal to [`EpisodeEnv`]s stepped one by one.
//!
//! ```
//! use rearrange::gym::{OBS_BYTES, PixelVecEnv, SceneSource, VecStep};
//! use rearrange::pixels::CameraView;
//! use rearrange::sim::{Action, EnvConfig};
//! let mut envs = PixelVecEnv::new(4, EnvConfig::default(), CameraView::TopDown,
//!                                 SceneSource::default(), None, 2).unwrap();
//! let mut obs = vec![0u8; 4 * OBS_BYTES];
//! envs.reset(Some(7), &mut obs).unwrap(); // copy i starts the training scene of seed 7 + i
//! let mut out = vec![VecStep::default(); 4];
//! envs.step(&[Action::FORWARD; 4], &mut obs, &mut out).unwrap();
//! assert!(out.iter().all(|s| !s.reset));
//! ```

use rayon::prelude::*;

use crate::eval::eval_scenes;
use crate::pixels::{CameraView, OBS_SIDE, PixelEnv};
use crate::render::Image;
use crate::sim::generate::{Distribution, GenError, try_scene};
use crate::sim::scene::FRICTION_RANGE;
use crate::sim::{Action, EnvConfig, Outcome, Scene, SceneError, StepResult};
use crate::task::seeds::train_scene_seed;

/// Bytes of one observation: `OBS_SIDE × OBS_SIDE` RGB, row-major HWC.
pub const OBS_BYTES: usize = 3 * OBS_SIDE * OBS_SIDE;

/// The largest obstacle count a generated scene may ask for (the counts `rearrange eval`
/// accepts).
pub const MAX_STREAM_OBSTACLES: usize = 4;

/// The largest test-set episode index [`Pick::TestIndex`] accepts (`eval --scenes` allows
/// 100,000 scenes).
pub const MAX_TEST_INDEX: usize = 99_999;

/// Where generated scenes come from.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct SceneSource {
    /// The scene generator: training (an obstacle between object and target) or test.
    pub distribution: Distribution,
    /// Obstacles per scene, `0..=MAX_STREAM_OBSTACLES` (the training default is 2).
    pub obstacles: usize,
}

impl Default for SceneSource {
    fn default() -> Self {
        SceneSource {
            distribution: Distribution::Train,
            obstacles: 2,
        }
    }
}

impl SceneSource {
    fn check(self) -> Result<(), VecEnvError> {
        if self.obstacles > MAX_STREAM_OBSTACLES {
            return Err(VecEnvError::Invalid(format!(
                "obstacles = {}: must lie in 0..={MAX_STREAM_OBSTACLES}",
                self.obstacles
            )));
        }
        Ok(())
    }
}

/// Which scene an episode starts in.
#[derive(Clone, Debug, PartialEq)]
pub enum Pick {
    /// The stream's scene for this episode, from `source`.
    Stream(SceneSource),
    /// Scene `index` (0-based) of the test set of `rearrange eval` (eval seed 0, the test
    /// distribution) with `obstacles` obstacles: the scenes `eval --scenes N` plays.
    TestIndex {
        /// 0-based index in the set, at most [`MAX_TEST_INDEX`].
        index: usize,
        /// Obstacles, `0..=MAX_STREAM_OBSTACLES`.
        obstacles: usize,
    },
    /// This scene (validated; its own physics are kept, whatever the friction override).
    Scene(Box<Scene>),
}

/// Why an environment could not start or step.
#[derive(Debug, thiserror::Error)]
pub enum VecEnvError {
    /// The scene generator admits no scene for these settings.
    #[error(transparent)]
    Gen(#[from] GenError),
    /// A given scene failed validation.
    #[error("invalid scene: {0}")]
    Scene(#[from] SceneError),
    /// A bad argument, named in the message.
    #[error("{0}")]
    Invalid(String),
}

/// A [`PixelEnv`] with a scene stream and an optional table-friction override: what one
/// Gymnasium environment is.
#[derive(Clone)]
pub struct EpisodeEnv {
    env: PixelEnv,
    source: SceneSource,
    friction: Option<f32>,
    base: u64,
    episode: u64,
    scene_seed: Option<u64>,
    image: Image,
}

impl EpisodeEnv {
    /// The task of `cfg` seen through `view`, drawing scenes from `source`; `friction` replaces
    /// the table friction of every generated scene. It holds the training scene of seed 0
    /// until the first [`EpisodeEnv::reset`].
    pub fn new(
        cfg: EnvConfig,
        view: CameraView,
        source: SceneSource,
        friction: Option<f32>,
    ) -> Result<EpisodeEnv, VecEnvError> {
        source.check()?;
        if cfg.n_steps == 0 {
            return Err(VecEnvError::Invalid(
                "the episode limit must be at least 1 step".into(),
            ));
        }
        if let Some(f) = friction
            && !(FRICTION_RANGE.0..=FRICTION_RANGE.1).contains(&f)
        {
            return Err(VecEnvError::Invalid(format!(
                "friction = {f}: must lie in {}..={}",
                FRICTION_RANGE.0, FRICTION_RANGE.1
            )));
        }
        Ok(EpisodeEnv {
            env: PixelEnv::new(cfg, view),
            source,
            friction,
            base: 0,
            episode: 0,
            scene_seed: None,
            image: Image::new(OBS_SIDE, OBS_SIDE),
        })
    }

    /// The default scene source (used by `Pick::Stream` resets that name none, e.g. autoreset).
    pub fn source(&self) -> SceneSource {
        self.source
    }

    /// Starts an episode: `seed` restarts the stream at episode 0 of that seed, `None` moves to
    /// its next episode; `pick` says which scene (see the module docs).
    pub fn reset(&mut self, seed: Option<u64>, pick: &Pick) -> Result<(), VecEnvError> {
        let (base, episode) = match seed {
            Some(s) => (s, 0),
            None => (self.base, self.episode + 1),
        };
        let gen_cfg = &self.env.env().config().scenes;
        let (mut scene, scene_seed) = match pick {
            Pick::Stream(source) => {
                source.check()?;
                let s = if episode == 0 {
                    base
                } else {
                    train_scene_seed(base, episode)
                };
                let scene = try_scene(source.distribution, s, source.obstacles, gen_cfg)?;
                (scene, Some(s))
            }
            &Pick::TestIndex { index, obstacles } => {
                SceneSource {
                    distribution: Distribution::Test,
                    obstacles,
                }
                .check()?;
                if index > MAX_TEST_INDEX {
                    return Err(VecEnvError::Invalid(format!(
                        "test_index = {index}: must lie in 0..={MAX_TEST_INDEX}"
                    )));
                }
                let mut set = eval_scenes(0, index + 1, obstacles, Distribution::Test, gen_cfg);
                (set.pop().expect("index + 1 scenes"), None)
            }
            Pick::Scene(scene) => ((**scene).clone(), None),
        };
        if let (Some(f), false) = (self.friction, matches!(pick, Pick::Scene(_))) {
            scene.physics.table_friction = f;
        }
        self.env.reset_to(&scene)?;
        self.base = base;
        self.episode = episode;
        self.scene_seed = scene_seed;
        Ok(())
    }

    /// [`EpisodeEnv::reset`] from the default source.
    pub fn reset_stream(&mut self, seed: Option<u64>) -> Result<(), VecEnvError> {
        self.reset(seed, &Pick::Stream(self.source))
    }

    /// One push ([`crate::sim::Env::step`]; a no-op after the episode's end).
    pub fn step(&mut self, action: Action) -> StepResult {
        self.env.step(action)
    }

    /// Writes the current observation into `out` ([`OBS_BYTES`] bytes, HWC RGB).
    ///
    /// # Panics
    /// If `out.len() != OBS_BYTES`.
    pub fn observe(&mut self, out: &mut [u8]) {
        self.env.observe_hwc(&mut self.image);
        out.copy_from_slice(&self.image.data);
    }

    /// The environment seen through the camera.
    pub fn pixel_env(&self) -> &PixelEnv {
        &self.env
    }

    /// The stream's seed and the episode's index in it.
    pub fn stream_position(&self) -> (u64, u64) {
        (self.base, self.episode)
    }

    /// The generator seed of the current episode's scene (`None` for a given or test-set
    /// scene).
    pub fn scene_seed(&self) -> Option<u64> {
        self.scene_seed
    }
}

/// What one copy did in one [`PixelVecEnv::step`].
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct VecStep {
    /// The reward (0 on an autoreset step).
    pub reward: f32,
    /// `Some` if the episode ended at this step.
    pub outcome: Option<Outcome>,
    /// The copy's episode had ended at the previous step, so this step started the stream's
    /// next episode instead of pushing (the action was ignored).
    pub reset: bool,
}

/// `N` [`EpisodeEnv`]s stepped in parallel on a pool of their own, with Gymnasium 1.x's
/// next-step autoreset: a copy whose episode ended at one step starts its stream's next episode
/// at the following step, ignoring that step's action.
pub struct PixelVecEnv {
    envs: Vec<EpisodeEnv>,
    pending: Vec<bool>,
    pool: rayon::ThreadPool,
}

impl PixelVecEnv {
    /// `n` copies of [`EpisodeEnv::new`]`(cfg, view, source, friction)` stepped on `threads`
    /// worker threads (0: one per core).
    pub fn new(
        n: usize,
        cfg: EnvConfig,
        view: CameraView,
        source: SceneSource,
        friction: Option<f32>,
        threads: usize,
    ) -> Result<PixelVecEnv, VecEnvError> {
        if n == 0 {
            return Err(VecEnvError::Invalid("num_envs must be at least 1".into()));
        }
        let env = EpisodeEnv::new(cfg, view, source, friction)?;
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .thread_name(|i| format!("rearrange-vec-{i}"))
            .build()
            .map_err(|e| VecEnvError::Invalid(format!("cannot start {threads} threads: {e}")))?;
        Ok(PixelVecEnv {
            envs: vec![env; n],
            pending: vec![false; n],
            pool,
        })
    }

    /// Number of copies.
    pub fn len(&self) -> usize {
        self.envs.len()
    }

    /// Never true (a vector env has at least one copy).
    pub fn is_empty(&self) -> bool {
        self.envs.is_empty()
    }

    /// Worker threads.
    pub fn threads(&self) -> usize {
        self.pool.current_num_threads()
    }

    /// The copies.
    pub fn envs(&self) -> &[EpisodeEnv] {
        &self.envs
    }

    /// Resets every copy: with `Some(S)`, copy `i` restarts its stream at seed `S + i` (as
    /// Gymnasium's vector envs seed their copies); with `None`, each moves to its next episode.
    /// Writes the `len() × OBS_BYTES` observations into `obs`.
    pub fn reset(&mut self, seed: Option<u64>, obs: &mut [u8]) -> Result<(), VecEnvError> {
        let seeds: Vec<Option<u64>> = (0..self.len())
            .map(|i| seed.map(|s| s.wrapping_add(i as u64)))
            .collect();
        let picks: Vec<Pick> = self.envs.iter().map(|e| Pick::Stream(e.source())).collect();
        self.reset_with(&seeds, &picks, obs)
    }

    /// Like [`PixelVecEnv::reset`], copy `i` resetting with `seeds[i]` into `picks[i]`
    /// ([`EpisodeEnv::reset`]). On an error (the first copy's in index order) the copies
    /// before it may have reset.
    pub fn reset_with(
        &mut self,
        seeds: &[Option<u64>],
        picks: &[Pick],
        obs: &mut [u8],
    ) -> Result<(), VecEnvError> {
        self.check_len("seeds", seeds.len())?;
        self.check_len("picks", picks.len())?;
        self.check_obs(obs)?;
        let results: Vec<Result<(), VecEnvError>> = self.pool.install(|| {
            self.envs
                .par_iter_mut()
                .zip(obs.par_chunks_mut(OBS_BYTES))
                .zip(picks.par_iter())
                .zip(seeds.par_iter())
                .map(|(((env, o), pick), &seed)| {
                    env.reset(seed, pick)?;
                    env.observe(o);
                    Ok(())
                })
                .collect()
        });
        self.pending.fill(false);
        results.into_iter().collect()
    }

    /// One step of every copy: copy `i` pushes `actions[i]`, or starts its next episode if its
    /// last one ended at the previous step. Writes the observations into `obs` and what each
    /// copy did into `out`.
    pub fn step(
        &mut self,
        actions: &[Action],
        obs: &mut [u8],
        out: &mut [VecStep],
    ) -> Result<(), VecEnvError> {
        self.check_len("actions", actions.len())?;
        self.check_len("step results", out.len())?;
        self.check_obs(obs)?;
        let results: Vec<Result<(), VecEnvError>> = self.pool.install(|| {
            self.envs
                .par_iter_mut()
                .zip(self.pending.par_iter_mut())
                .zip(obs.par_chunks_mut(OBS_BYTES))
                .zip(out.par_iter_mut())
                .zip(actions.par_iter())
                .map(|((((env, pending), o), r), &a)| {
                    if *pending {
                        env.reset_stream(None)?;
                        *pending = false;
                        *r = VecStep {
                            reward: 0.0,
                            outcome: None,
                            reset: true,
                        };
                    } else {
                        let s = env.step(a);
                        *pending = s.outcome.is_some();
                        *r = VecStep {
                            reward: s.reward.total,
                            outcome: s.outcome,
                            reset: false,
                        };
                    }
                    env.observe(o);
                    Ok(())
                })
                .collect()
        });
        results.into_iter().collect()
    }

    fn check_len(&self, what: &str, len: usize) -> Result<(), VecEnvError> {
        if len != self.envs.len() {
            return Err(VecEnvError::Invalid(format!(
                "{len} {what} for {} environments",
                self.envs.len()
            )));
        }
        Ok(())
    }

    fn check_obs(&self, obs: &[u8]) -> Result<(), VecEnvError> {
        if obs.len() != self.envs.len() * OBS_BYTES {
            return Err(VecEnvError::Invalid(format!(
                "observation buffer of {} bytes for {} environments of {OBS_BYTES}",
                obs.len(),
                self.envs.len()
            )));
        }
        Ok(())
    }
}
