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
