//! `rearrange`: learning nonprehensile rearrangement from pixels.
//!
//! A simulated tool pushes a blue cube to a green target region on a tabletop, around red
//! obstacle cubes, seeing only a 128×128 RGB camera image, and chooses among five 1 cm push
//! directions with a deep Q-network. This reproduces Yuan et al., *Rearrangement with
//! Nonprehensile Manipulation Using Deep Reinforcement Learning* (ICRA 2018).
//!
//! The crate is organised by the parts of the system:
//! - [`sim`]: the tabletop task (physics, scenes, actions, rewards, episode ends);
//! - [`render`]: the camera and the software rasterizer that make the observations;
//! - [`nn`]: the from-scratch CNN engine (layers with manual backprop, Adam, checkpoints);
//! - [`pixels`]: the observation boundary (camera choice, the agent's image, the pixel environment);
//! - [`task`]: what the learners share: the task config, config files, seeded streams;
//! - [`dqn`]: the learning system of the paper's Algorithm 1;
//! - [`eval`]: evaluation statistics (success rates with Wilson intervals);
//! - [`plan`]: the full-knowledge planner baseline and solvability labels;
//! - [`gym`]: the environment as Gymnasium users see it: scene streams, test-set episodes, the
//!   parallel vector env (the Rust side of the Python package);
//! - [`imitate`]: ours, beyond the paper: DAgger with the planner as the expert;
//! - [`play`]: the game logic of human play in the terminal;
//! - [`util`]: small shared helpers (atomic file writes).

pub mod dqn;
pub mod eval;
pub mod gym;
pub mod imitate;
pub mod nn;
pub mod pixels;
pub mod plan;
pub mod play;
pub mod render;
pub mod report;
pub mod sim;
pub mod task;
pub mod util;
