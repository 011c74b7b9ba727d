//! The scene file: everything needed to start an episode (paper Sec. II-A, V-A).
//!
//! A scene is JSON with these fields (cm, radians, kg; surface frame: origin at the near-left
//! corner, +X to the right, +Y away from the robot):
//!
//! ```json
//! {
//!   "surface": [50.0, 30.0],      // optional, default 50 × 30 cm (X across, Y away)
//!   "tool_radius": 1.0,           // optional, default 1 cm (a 2 cm disc)
//!   "cube_size": 4.0,             // optional, default 4 cm
//!   "target_size": 6.0,           // optional, default 6 cm
//!   "tool": [25.0, 1.0],          // tool centre
//!   "object": { "pos": [25.0, 8.0], "yaw": 0.0 },      // yaw optional, default 0
//!   "target": [30.0, 24.0],       // centre of the target marker (not a body)
//!   "obstacles": [ { "pos": [27.0, 16.0] }, { "pos": [12.0, 20.0] } ],
//!   "distractor": null,           // optional cube that is neither object nor obstacle
//!   "physics": { "table_friction": 0.5, "contact_friction": 0.3,
//!                "object_mass": 0.05, "obstacle_mass": 0.05 }   // optional, these defaults
//! }
//! ```
//!
//! Unknown fields are rejected. [`Scene::validate`] checks every number against its allowed
//! range, that every body lies on the surface and that no two bodies (tool, object, obstacles,
//! distractor) overlap; the target marker is not a body and may overlap anything.

use crate::sim::geom;
use crate::sim::state::{Geometry, Pose, SimState};
use glam::Vec2;
use serde::{Deserialize, Serialize};
use std::f32::consts::TAU;
use std::fmt;
use std::path::{Path, PathBuf};

/// Allowed range of each surface side, cm.
pub const SURFACE_RANGE: (f32, f32) = (10.0, 500.0);
/// Allowed range of the tool radius, cm.
pub const TOOL_RADIUS_RANGE: (f32, f32) = (0.1, 10.0);
/// Allowed range of the cube edge, cm.
pub const CUBE_SIZE_RANGE: (f32, f32) = (0.5, 20.0);
/// Allowed range of the target marker edge, cm.
pub const TARGET_SIZE_RANGE: (f32, f32) = (0.5, 50.0);
/// Allowed range of the friction coefficients (dimensionless).
pub const FRICTION_RANGE: (f32, f32) = (0.0, 5.0);
/// Allowed range of the cube masses, kg.
pub const MASS_RANGE: (f32, f32) = (0.001, 100.0);
/// Allowed range of a cube's yaw, radians.
pub const YAW_RANGE: (f32, f32) = (-TAU, TAU);
/// Largest number of obstacles in a scene.
pub const MAX_OBSTACLES: usize = 16;

/// A cube's footprint: centre (cm) and heading (rad, counter-clockwise from +X).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Cube {
    /// Centre, cm.
    pub pos: Vec2,
    /// Heading, radians; default 0 (edges parallel to the surface's).
    #[serde(default)]
    pub yaw: f32,
}

impl Cube {
    /// An axis-aligned cube centred at `pos`.
    pub fn at(pos: Vec2) -> Cube {
        Cube { pos, yaw: 0.0 }
    }

    /// As a [`Pose`].
    pub fn pose(self) -> Pose {
        Pose {
            pos: self.pos,
            yaw: self.yaw,
        }
    }
}

impl From<Pose> for Cube {
    fn from(p: Pose) -> Cube {
        Cube {
            pos: p.pos,
            yaw: p.yaw,
        }
    }
}

/// Physical properties, never visible to the agent.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ScenePhysics {
    /// Coulomb friction coefficient between every cube and the table (default 0.5). The table
    /// is not a body in the top-down 2D world, so this friction is applied explicitly each
    /// physics sub-step (see [`crate::sim::env`]). The paper's low-friction test lowers it.
    pub table_friction: f32,
    /// Coulomb friction coefficient of the contacts between bodies: tool–cube and cube–cube
    /// (default 0.3).
    pub contact_friction: f32,
    /// Mass of the object, kg (default 0.05).
    pub object_mass: f32,
    /// Mass of each obstacle and of the distractor, kg (default 0.05).
    pub obstacle_mass: f32,
}

impl Default for ScenePhysics {
    fn default() -> Self {
        ScenePhysics {
            table_friction: 0.5,
            contact_friction: 0.3,
            object_mass: 0.05,
            obstacle_mass: 0.05,
        }
    }
}

fn default_surface() -> Vec2 {
    Geometry::default().surface
}
fn default_tool_radius() -> f32 {
    Geometry::default().tool_radius
}
fn default_cube_size() -> f32 {
    Geometry::default().cube_size
}
fn default_target_size() -> f32 {
    Geometry::default().target_size
}

/// A complete initial configuration of the task. See the module docs for the JSON format.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Scene {
    /// Work-surface extent, cm: `x` across, `y` away from the robot (default 50 × 30).
    #[serde(default = "default_surface")]
    pub surface: Vec2,
    /// Radius of the disc-shaped tool, cm (default 1).
    #[serde(default = "default_tool_radius")]
    pub tool_radius: f32,
    /// Edge of the object, obstacle and distractor cubes, cm (default 4).
    #[serde(default = "default_cube_size")]
    pub cube_size: f32,
    /// Edge of the square, axis-aligned target marker, cm (default 6).
    #[serde(default = "default_target_size")]
    pub target_size: f32,
    /// Start position of the tool's centre, cm.
    pub tool: Vec2,
    /// The manipulation object (blue).
    pub object: Cube,
    /// Centre of the target marker (green), cm.
    pub target: Vec2,
    /// The obstacles (red), at most [`MAX_OBSTACLES`].
    pub obstacles: Vec<Cube>,
    /// An optional distractor cube (yellow): pushed like any cube, but neither object nor obstacle.
    #[serde(default)]
    pub distractor: Option<Cube>,
    /// Friction and masses.
    #[serde(default)]
    pub physics: ScenePhysics,
}

/// Why a scene was rejected.
#[derive(Debug, thiserror::Error)]
pub enum SceneError {
    /// The file could not be read.
    #[error("cannot read scene file {}: {error}", path.display())]
    Read {
        /// The file.
        path: PathBuf,
        /// The I/O error.
        error: std::io::Error,
    },
    /// Not valid scene JSON (syntax, a missing or unknown field, a wrong type). serde_json's
    /// message names the field and the line and column.
    #[error("invalid scene JSON: {0}")]
    Parse(#[from] serde_json::Error),
    /// A value out of its allowed range, a body off the surface or two bodies overlapping.
    #[error("{field}: {message}")]
    Invalid {
        /// The offending field, e.g. `obstacles[1].pos.x`.
        field: String,
        /// What is wrong and what is allowed.
        message: String,
    },
    /// An error in a scene file, with the file's path.
    #[error("scene file {}: {error}", path.display())]
    InFile {
        /// The file.
        path: PathBuf,
        /// The error (its message is part of this one's, so it is not a `source`).
        error: Box<SceneError>,
    },
}

impl SceneError {
    pub(crate) fn invalid(field: impl Into<String>, message: impl fmt::Display) -> SceneError {
        SceneError::Invalid {
            field: field.into(),
            message: message.to_string(),
        }
    }
}

/// `Err` naming `field` unless `value` is finite and in `[lo, hi]`.
pub(crate) fn check_range(
    field: &str,
    value: f32,
    (lo, hi): (f32, f32),
    unit: &str,
) -> Result<(), SceneError> {
    if value.is_finite() && value >= lo && value <= hi {
        Ok(())
    } else {
        Err(SceneError::invalid(
            field,
            format!("{value} {unit} is not in the allowed range [{lo}, {hi}] {unit}"),
        ))
    }
}

impl Scene {
    /// A scene on the surface of `geometry` with `physics`, the tool, the object and the target,
    /// and no obstacles or distractor (add them with struct update syntax).
    pub fn new(
        geometry: &Geometry,
        physics: ScenePhysics,
        tool: Vec2,
        object: Cube,
        target: Vec2,
    ) -> Scene {
        Scene {
            surface: geometry.surface,
            tool_radius: geometry.tool_radius,
            cube_size: geometry.cube_size,
            target_size: geometry.target_size,
            tool,
            object,
            target,
            obstacles: Vec::new(),
            distractor: None,
            physics,
        }
    }

    /// A scene with default sizes and physics and the given body positions (axis-aligned cubes).
    pub fn with_bodies(tool: Vec2, object: Vec2, target: Vec2, obstacles: &[Vec2]) -> Scene {
        Scene {
            obstacles: obstacles.iter().map(|&p| Cube::at(p)).collect(),
            ..Scene::new(
                &Geometry::default(),
                ScenePhysics::default(),
                tool,
                Cube::at(object),
                target,
            )
        }
    }

    /// The scene whose initial state is `state`, with `physics` (cubes at rest: velocities are
    /// not part of a scene).
    pub fn from_state(state: &SimState, physics: ScenePhysics) -> Scene {
        Scene {
            obstacles: state.obstacles.iter().map(|&p| Cube::from(p)).collect(),
            distractor: state.distractor.map(Cube::from),
            ..Scene::new(
                &state.geometry,
                physics,
                state.tool,
                Cube::from(state.object),
                state.target,
            )
        }
    }

    /// Parses and validates a scene.
    pub fn from_json(json: &str) -> Result<Scene, SceneError> {
        let scene: Scene = serde_json::from_str(json)?;
        scene.validate()?;
        Ok(scene)
    }

    /// Reads, parses and validates a scene file; errors name the file.
    pub fn load(path: &Path) -> Result<Scene, SceneError> {
        let text = std::fs::read_to_string(path).map_err(|error| SceneError::Read {
            path: path.to_path_buf(),
            error,
        })?;
        Scene::from_json(&text).map_err(|e| SceneError::InFile {
            path: path.to_path_buf(),
            error: Box::new(e),
        })
    }

    /// Pretty JSON, as `rearrange scene` writes it (number pairs kept on one line).
    pub fn to_json(&self) -> String {
        // Serialising plain numbers, strings and arrays cannot fail.
        let pretty = serde_json::to_string_pretty(self).expect("a scene always serialises");
        collapse_number_arrays(&pretty)
    }

    /// The fixed sizes.
    pub fn geometry(&self) -> Geometry {
        Geometry {
            surface: self.surface,
            tool_radius: self.tool_radius,
            cube_size: self.cube_size,
            target_size: self.target_size,
        }
    }

    /// The state at time step 0.
    pub fn initial_state(&self) -> SimState {
        SimState {
            geometry: self.geometry(),
            tool: self.tool,
            object: self.object.pose(),
            target: self.target,
            obstacles: self.obstacles.iter().map(|c| c.pose()).collect(),
            distractor: self.distractor.map(Cube::pose),
        }
    }

    /// Checks sizes, ranges, that every body is on the surface and that no two bodies overlap.
    /// The first problem found is returned, naming its field.
    pub fn validate(&self) -> Result<(), SceneError> {
        // Step 1: sizes and physical constants.
        check_range("surface.x", self.surface.x, SURFACE_RANGE, "cm")?;
        check_range("surface.y", self.surface.y, SURFACE_RANGE, "cm")?;
        check_range("tool_radius", self.tool_radius, TOOL_RADIUS_RANGE, "cm")?;
        check_range("cube_size", self.cube_size, CUBE_SIZE_RANGE, "cm")?;
        check_range("target_size", self.target_size, TARGET_SIZE_RANGE, "cm")?;
        let p = &self.physics;
        check_range(
            "physics.table_friction",
            p.table_friction,
            FRICTION_RANGE,
            "",
        )?;
        check_range(
            "physics.contact_friction",
            p.contact_friction,
            FRICTION_RANGE,
            "",
        )?;
        check_range("physics.object_mass", p.object_mass, MASS_RANGE, "kg")?;
        check_range("physics.obstacle_mass", p.obstacle_mass, MASS_RANGE, "kg")?;
        if self.obstacles.len() > MAX_OBSTACLES {
            return Err(SceneError::invalid(
                "obstacles",
                format!(
                    "{} obstacles, at most {MAX_OBSTACLES} are allowed",
                    self.obstacles.len()
                ),
            ));
        }

        // Step 2: every body and the target marker on the surface.
        self.check_disc_on_surface("tool", self.tool)?;
        self.check_square_on_surface("target", self.target, 0.0, self.target_size)?;
        for (name, cube) in self.cubes() {
            check_range(&format!("{name}.yaw"), cube.yaw, YAW_RANGE, "rad")?;
            self.check_square_on_surface(
                &format!("{name}.pos"),
                cube.pos,
                cube.yaw,
                self.cube_size,
            )?;
        }

        // Step 3: no overlaps between bodies (touching is allowed).
        for (name, cube) in self.cubes() {
            let gap = geom::disc_square_separation(
                self.tool,
                self.tool_radius,
                cube.pos,
                cube.yaw,
                self.cube_size,
            );
            if gap < -geom::TOUCH_TOLERANCE {
                return Err(SceneError::invalid(
                    name,
                    format!(
                        "overlaps the tool by {:.3} cm; bodies must not overlap",
                        -gap
                    ),
                ));
            }
        }
        let cubes: Vec<(String, Cube)> = self.cubes().collect();
        for (i, (name_a, a)) in cubes.iter().enumerate() {
            for (name_b, b) in &cubes[i + 1..] {
                let gap =
                    geom::square_square_separation(a.pos, a.yaw, b.pos, b.yaw, self.cube_size);
                if gap < -geom::TOUCH_TOLERANCE {
                    return Err(SceneError::invalid(
                        name_b.as_str(),
                        format!(
                            "overlaps {name_a} by {:.3} cm; bodies must not overlap",
                            -gap
                        ),
                    ));
                }
            }
        }
        Ok(())
    }

    /// Every cube with its field name: object, obstacles[i], distractor.
    fn cubes(&self) -> impl Iterator<Item = (String, Cube)> + '_ {
        std::iter::once(("object".to_string(), self.object))
            .chain(
                self.obstacles
                    .iter()
                    .enumerate()
                    .map(|(i, c)| (format!("obstacles[{i}]"), *c)),
            )
            .chain(self.distractor.map(|c| ("distractor".to_string(), c)))
    }

    fn check_disc_on_surface(&self, field: &str, c: Vec2) -> Result<(), SceneError> {
        let r = self.tool_radius;
        let what = format!(
            "the {} cm tool disc must lie on the {}×{} cm surface",
            2.0 * r,
            self.surface.x,
            self.surface.y
        );
        self.check_inside(field, c, r, &what)
    }

    fn check_square_on_surface(
        &self,
        field: &str,
        c: Vec2,
        yaw: f32,
        size: f32,
    ) -> Result<(), SceneError> {
        let e = geom::square_half_extent(size, yaw);
        let what = format!(
            "the {size} cm square (yaw {yaw} rad) must lie on the {}×{} cm surface",
            self.surface.x, self.surface.y
        );
        self.check_inside(field, c, e, &what)
    }

    /// Centre `c` must be at least `margin` from every edge.
    fn check_inside(
        &self,
        field: &str,
        c: Vec2,
        margin: f32,
        what: &str,
    ) -> Result<(), SceneError> {
        for (axis, v, side) in [("x", c.x, self.surface.x), ("y", c.y, self.surface.y)] {
            let (lo, hi) = (margin, side - margin);
            if !(v.is_finite() && v >= lo && v <= hi) {
                return Err(SceneError::invalid(
                    format!("{field}.{axis}"),
                    format!("{v} cm is not in the allowed range [{lo}, {hi}] cm ({what})"),
                ));
            }
        }
        Ok(())
    }
}

/// Rewrites every JSON array that holds only numbers onto one line: `[\n  1.0,\n  2.0\n]` →
/// `[1.0, 2.0]`. Strings in a scene never contain brackets, so a textual pass is exact.
fn collapse_number_arrays(json: &str) -> String {
    let mut out = String::with_capacity(json.len());
    let mut rest = json;
    while let Some(open) = rest.find('[') {
        out.push_str(&rest[..open]);
        let after = &rest[open + 1..];
        let close = after.find(']');
        let inner = close.map(|c| &after[..c]);
        match inner {
            Some(inner)
                if inner
                    .chars()
                    .all(|ch| ch.is_ascii_digit() || " \n,.-+eE".contains(ch)) =>
            {
                let items: Vec<&str> = inner
                    .split(',')
                    .map(str::trim)
                    .filter(|s| !s.is_empty())
                    .collect();
                out.push('[');
                out.push_str(&items.join(", "));
                out.push(']');
                rest = &after[inner.len() + 1..];
            }
            _ => {
                out.push('[');
                rest = after;
            }
        }
    }
    out.push_str(rest);
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ok_scene() -> Scene {
        Scene::with_bodies(
            Vec2::new(25.0, 1.0),
            Vec2::new(25.0, 8.0),
            Vec2::new(30.0, 24.0),
            &[Vec2::new(27.0, 16.0), Vec2::new(10.0, 20.0)],
        )
    }

    #[test]
    fn round_trip() {
        let s = ok_scene();
        s.validate().unwrap();
        assert_eq!(Scene::from_json(&s.to_json()).unwrap(), s);
    }

    #[test]
    fn minimal_json_uses_defaults() {
        let s = Scene::from_json(
            r#"{"tool":[25,1],"object":{"pos":[25,8]},"target":[30,24],"obstacles":[]}"#,
        )
        .unwrap();
        assert_eq!(s.surface, Vec2::new(50.0, 30.0));
        assert_eq!(s.physics, ScenePhysics::default());
        assert_eq!(s.distractor, None);
    }

    #[test]
    fn touching_is_allowed_overlap_is_not() {
        let mut s = ok_scene();
        s.object.pos = Vec2::new(25.0, 4.0); // tool top at y = 2, cube bottom at 2: touching
        s.validate().unwrap();
        s.object.pos.y = 3.9;
        let e = s.validate().unwrap_err().to_string();
        assert!(e.starts_with("object: overlaps the tool"), "{e}");
    }
}
