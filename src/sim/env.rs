//! The episodic environment: a scene, its physics, the step counter, rewards and episode ends.
//!
//! ```
//! use rearrange::sim::{Action, Env, EnvConfig};
//! let mut env = Env::new(EnvConfig::default());
//! env.reset(7); // a training-distribution scene
//! let r = env.step(Action::FORWARD);
//! assert_eq!(env.steps(), 1);
//! assert_eq!(env.state().tool.y, 2.0); // the tool started at y = 1 cm, moved 1 cm along +Y
//! # let _ = r;
//! ```
//!
//! [`Env::step`] moves the tool by `d_a` in the action's direction through the physics
//! sub-steps (see [`PhysicsConfig`]), updates the [`SimState`] in place (no allocation), then
//! decides the episode end and the reward (see [`crate::sim::reward`]).
//!
//! After the episode has ended, [`Env::step`] is a documented no-op: nothing moves, the step
//! counter does not advance and it returns a zero reward with `outcome: None`;
//! [`Env::try_step`] returns [`EpisodeOver`] instead. [`Env::outcome`] keeps the ending.

use crate::sim::action::Action;
use crate::sim::generate::{self, GenConfig};
use crate::sim::reward::{self, EndRule, Outcome, Reward, RewardPoints, RewardWeights};
use crate::sim::scene::{Scene, SceneError, ScenePhysics};
use crate::sim::state::SimState;
use crate::sim::world::World;
use glam::Vec2;
use serde::{Deserialize, Serialize};

pub use crate::sim::world::PhysicsConfig;

/// Everything that defines the task apart from the scene. `Default` is the paper's Table I.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct EnvConfig {
    /// `ε_suc`: success when the object's centre is closer than this to the target's, cm (2).
    pub eps_suc: f32,
    /// `ε_fail`: collision when an obstacle moved farther than this, cm (0.5).
    pub eps_fail: f32,
    /// `n_steps`: the episode limit (150).
    pub n_steps: u32,
    /// `d_a`: the length of one action, cm (1).
    pub d_a: f32,
    /// `α1, α2, α3` (0.1, 0.2, 1).
    pub weights: RewardWeights,
    /// How the physics is stepped.
    pub physics: PhysicsConfig,
    /// The scene generator used by [`Env::reset`].
    pub scenes: GenConfig,
}

impl Default for EnvConfig {
    fn default() -> Self {
        EnvConfig {
            eps_suc: 2.0,
            eps_fail: 0.5,
            n_steps: 150,
            d_a: 1.0,
            weights: RewardWeights::default(),
            physics: PhysicsConfig::default(),
            scenes: GenConfig::default(),
        }
    }
}

impl EnvConfig {
    fn end_rule(&self) -> EndRule {
        EndRule {
            eps_suc: self.eps_suc,
            eps_fail: self.eps_fail,
            n_steps: self.n_steps,
        }
    }
}

/// What one step produced.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StepResult {
    /// The reward, term by term and in total.
    pub reward: Reward,
    /// `Some` if the episode ended at this step.
    pub outcome: Option<Outcome>,
}

/// [`Env::try_step`] was called after the episode had ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq, thiserror::Error)]
#[error("the episode has already ended ({0:?}); reset the environment")]
pub struct EpisodeOver(pub Outcome);

/// The environment. `Clone` copies the whole physics state: a clone stepped with the same
/// actions gives bit-identical states (the planner searches this way).
#[derive(Clone)]
pub struct Env {
    pub(crate) cfg: EnvConfig,
    pub(crate) world: World,
    pub(crate) state: SimState,
    /// Reference position of each obstacle for the collision test: where it was at the start
    /// of the episode or where a perturbation last put it.
    pub(crate) obstacle_ref: Vec<Vec2>,
    pub(crate) physics: ScenePhysics,
    steps: u32,
    outcome: Option<Outcome>,
}

impl Env {
    /// An environment holding the training scene of seed 0; call [`Env::reset`] or
    /// [`Env::reset_to`] to start an episode.
    ///
    /// # Panics
    /// Like [`Env::reset`].
    pub fn new(cfg: EnvConfig) -> Env {
        let scene = generate::train_scene(0, &cfg.scenes);
        let world = World::new(&scene, cfg.physics, cfg.d_a);
        let state = scene.initial_state();
        let obstacle_ref = state.obstacles.iter().map(|o| o.pos).collect();
        Env {
            cfg,
            world,
            state,
            obstacle_ref,
            physics: scene.physics,
            steps: 0,
            outcome: None,
        }
    }

    /// Starts an episode in a training-distribution scene ([`generate::train_scene`]).
    ///
    /// # Panics
    /// If `EnvConfig::scenes` admits no scene (never with the default generator config); use
    /// [`generate::try_train_scene`] and [`Env::reset_to`] to handle that case.
    pub fn reset(&mut self, seed: u64) {
        let scene = generate::train_scene(seed, &self.cfg.scenes);
        self.start(&scene);
    }

    /// Starts an episode in `scene`, after validating it.
    pub fn reset_to(&mut self, scene: &Scene) -> Result<(), SceneError> {
        scene.validate()?;
        self.start(scene);
        Ok(())
    }

    fn start(&mut self, scene: &Scene) {
        self.world = World::new(scene, self.cfg.physics, self.cfg.d_a);
        self.state = scene.initial_state();
        self.obstacle_ref.clear();
        self.obstacle_ref
            .extend(self.state.obstacles.iter().map(|o| o.pos));
        self.physics = scene.physics;
        self.steps = 0;
        self.outcome = None;
    }

    /// Executes one action (see the module docs; a no-op once the episode has ended).
    pub fn step(&mut self, action: Action) -> StepResult {
        self.try_step(action).unwrap_or(StepResult {
            reward: Reward::ZERO,
            outcome: None,
        })
    }

    /// Executes one action, or refuses if the episode has ended.
    pub fn try_step(&mut self, action: Action) -> Result<StepResult, EpisodeOver> {
        if let Some(o) = self.outcome {
            return Err(EpisodeOver(o));
        }
        let prev = RewardPoints::of(&self.state);

        // Physics: the tool's path is exact; the cubes are read back from the engine.
        let delta = action.direction() * self.cfg.d_a;
        self.world.push(self.state.tool, delta);
        self.state.tool += delta;
        debug_assert_eq!(self.state.tool, self.world.tool());
        let s = &mut self.state;
        self.world
            .read_cubes(&mut s.object, &mut s.obstacles, &mut s.distractor);
        self.steps += 1;

        // Episode end first (failures before success), then the reward that depends on it.
        let outcome = reward::episode_end(
            &self.state,
            &self.obstacle_ref,
            self.steps,
            self.cfg.end_rule(),
        );
        self.outcome = outcome;
        let next = RewardPoints::of(&self.state);
        let reward = reward::reward(prev, next, outcome, self.cfg.d_a, self.cfg.weights);
        Ok(StepResult { reward, outcome })
    }

    /// The current state (updated after every step and perturbation).
    pub fn state(&self) -> &SimState {
        &self.state
    }

    /// Steps taken in this episode.
    pub fn steps(&self) -> u32 {
        self.steps
    }

    /// How the episode ended, if it has.
    pub fn outcome(&self) -> Option<Outcome> {
        self.outcome
    }

    /// `true` once the episode has ended.
    pub fn is_done(&self) -> bool {
        self.outcome.is_some()
    }

    /// The configuration.
    pub fn config(&self) -> &EnvConfig {
        &self.cfg
    }

    /// The reference positions of the obstacles for the collision test, cm.
    pub fn obstacle_reference(&self) -> &[Vec2] {
        &self.obstacle_ref
    }

    /// The current physical properties (after any friction change).
    pub fn physics(&self) -> ScenePhysics {
        self.physics
    }

    /// The current situation as a scene: starting an episode from it continues from here with
    /// cubes at rest (velocities are not part of a scene).
    pub fn current_scene(&self) -> Scene {
        Scene::from_state(&self.state, self.physics)
    }
}
