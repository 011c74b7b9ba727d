//! Plain-data state of the scene: the "grounding labels" of the paper (Sec. II-B).
//!
//! Frame: the work surface's, in centimetres. The origin is the surface's near-left corner (on
//! the robot's side); +X runs across the table to the right, +Y away from the robot. Yaw is in
//! radians, counter-clockwise from +X. This is what the renderer draws, what rewards and episode
//! ends are computed from, and what tests inspect; it carries no physics-engine types.

use glam::Vec2;
use serde::{Deserialize, Serialize};

/// Position (cm) and heading (rad) of a cube on the surface.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Pose {
    /// Centre of the cube's footprint, cm.
    pub pos: Vec2,
    /// Rotation about the vertical axis, radians, counter-clockwise from +X.
    pub yaw: f32,
}

impl Pose {
    /// A pose at `(x, y)` cm with zero yaw.
    pub fn at(x: f32, y: f32) -> Self {
        Pose {
            pos: Vec2::new(x, y),
            yaw: 0.0,
        }
    }
}

/// Sizes that stay fixed during an episode, in cm.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Geometry {
    /// Work-surface extent: `x` across (default 50 cm), `y` away from the robot (default 30 cm).
    pub surface: Vec2,
    /// Radius of the disc-shaped tool (default 1 cm: a 2 cm disc).
    pub tool_radius: f32,
    /// Edge length of the object, obstacle and distractor cubes (default 4 cm).
    pub cube_size: f32,
    /// Edge length of the square target marker (default 6 cm).
    pub target_size: f32,
}

impl Default for Geometry {
    fn default() -> Self {
        Geometry {
            surface: Vec2::new(50.0, 30.0),
            tool_radius: 1.0,
            cube_size: 4.0,
            target_size: 6.0,
        }
    }
}

/// Everything that can be seen of the scene at one time step.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SimState {
    /// Fixed sizes.
    pub geometry: Geometry,
    /// Centre of the tool, cm.
    pub tool: Vec2,
    /// The manipulation object (blue).
    pub object: Pose,
    /// Centre of the target marker (green), cm; the marker is axis-aligned.
    pub target: Vec2,
    /// The obstacles (red), in scene order.
    pub obstacles: Vec<Pose>,
    /// An optional distractor cube (yellow), neither object nor obstacle.
    pub distractor: Option<Pose>,
}

impl Pose {
    /// The pose mirrored across the vertical line `x = width / 2` of a surface `width` across:
    /// `x → width − x`, `yaw → −yaw`.
    pub fn mirrored(self, width: f32) -> Pose {
        Pose {
            pos: Vec2::new(width - self.pos.x, self.pos.y),
            yaw: -self.yaw,
        }
    }
}

impl SimState {
    /// The scene mirrored left-right across the middle of the surface (`x → surface.x − x`,
    /// yaws negated). Every rule of the task is symmetric under it, with actions mapped by
    /// [`crate::sim::Action::mirrored`].
    pub fn mirrored(&self) -> SimState {
        let w = self.geometry.surface.x;
        SimState {
            geometry: self.geometry,
            tool: Vec2::new(w - self.tool.x, self.tool.y),
            object: self.object.mirrored(w),
            target: Vec2::new(w - self.target.x, self.target.y),
            obstacles: self.obstacles.iter().map(|o| o.mirrored(w)).collect(),
            distractor: self.distractor.map(|d| d.mirrored(w)),
        }
    }
}
