//! The tabletop task: work surface, tool, object, obstacles, target (paper Sec. II, V-A).
//!
//! Only `world.rs` touches the physics engine; everything else sees the plain-data
//! [`SimState`].
//!
//! - [`scene`]: the JSON scene format and its validation;
//! - [`generate`]: seeded training and test scene generators;
//! - [`env`](mod@env): episodes — [`Env::step`] runs the physics, decides the end and the reward;
//! - [`reward`]: the reward terms and episode ends as pure functions;
//! - [`perturb`]: changes between steps for the robustness tests;
//! - [`geom`]: footprint geometry (overlaps, distances).
//!
//! # Our readings of the paper
//! Where the paper is silent or inconsistent, we chose as follows.
//! 1. **Surface.** "30 by 50 cm" is read as 50 cm across (X) by 30 cm away from the robot (Y);
//!    both are configurable (`Scene::surface`).
//! 2. **Directions.** The paper writes `v_θ = [sin θ, cos θ]`, which would point action 3 along
//!    −X; we use `v_θ = [cos θ, sin θ]`, so action 3 is "the front direction Y" as the text and
//!    Fig. 2 say (see [`action`]).
//! 3. **Episode-end precedence.** Failures (collision, tool out, object out, timeout) are
//!    checked before success on the same step (see [`reward`]).
//! 4. **Object out of bounds.** Pushing the object's centre off the surface ends the episode as
//!    a failure ([`Outcome::ObjectOutOfBounds`]); the paper does not cover this case.
//! 5. **"Out of the work surface"** means the centre strictly outside `[0, W] × [0, H]`.
//! 6. **Reward at t − 1** uses the state the action was chosen in, after any perturbation.
//! 7. **Friction.** The 2D top-down world has no table contact, so table friction is an
//!    explicit Coulomb drag on every cube (deceleration `μ·g`, and the matching spin
//!    deceleration of a uniformly pressed square); default `μ = 0.5` makes pushes quasi-static,
//!    `μ = 0.02` lets the object slide about 3.7 cm after a push (the paper's low-friction test).
//!    Tool–cube and cube–cube contacts have Coulomb friction 0.3 and no restitution.
//! 8. **Tool start.** The middle of the near edge, touching it: `(W/2, r)`.
//! 9. **Collision reference.** An obstacle's displacement is measured from its position at the
//!    start of the episode, or from where a perturbation last put it.

pub mod action;
pub mod state;

pub mod env;
pub mod generate;
pub mod geom;
pub mod perturb;
pub mod reward;
pub mod scene;
mod world;

pub use action::{Action, NUM_ACTIONS};
pub use env::{Env, EnvConfig, EpisodeOver, PhysicsConfig, StepResult};
pub use generate::GenConfig;
pub use perturb::Perturbation;
pub use reward::{Outcome, Reward, RewardWeights};
pub use scene::{Cube, Scene, SceneError, ScenePhysics};
pub use state::{Geometry, Pose, SimState};
