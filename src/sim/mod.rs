//! The tabletop task: work surface, tool, object, obstacles, target (paper Sec. II, V-A).
//!
//! Only `world.rs` touches the physics engine; everything else sees the plain-data
//! [`SimState`].

pub mod action;
pub mod state;

pub use action::{Action, NUM_ACTIONS};
pub use state::{Geometry, Pose, SimState};
