//! Changes to a running episode, applied between steps, for the paper's robustness tests
//! (Sec. V-D, Fig. 5 c–j): move the object, an obstacle or the target; change the table's
//! friction; add a distractor cube.
//!
//! A moved cube is put down at rest. Moving an obstacle re-bases its collision reference: the
//! ε_fail test then measures from the new position. The episode end is only decided by the next
//! step (a perturbation that puts the object on the target is a success only once a step
//! confirms it). A perturbation that would put a body off the surface or into another body is
//! refused with an error naming the field, and changes nothing.

use crate::sim::env::Env;
use crate::sim::geom::{self, TOUCH_TOLERANCE};
use crate::sim::scene::{FRICTION_RANGE, SceneError, YAW_RANGE, check_range};
use crate::sim::state::Pose;
use crate::sim::world::CubeId;
use glam::Vec2;
use serde::{Deserialize, Serialize};

/// One change to the running episode.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, rename_all = "snake_case")]
pub enum Perturbation {
    /// Put the object at this pose.
    MoveObject(Pose),
    /// Put obstacle `index` at `pose`; its collision reference moves with it.
    MoveObstacle {
        /// Index into the scene's obstacles.
        index: usize,
        /// The new pose.
        pose: Pose,
    },
    /// Move the target marker's centre here, cm.
    MoveTarget(Vec2),
    /// Set the table's Coulomb friction coefficient for every cube.
    SetTableFriction(f32),
    /// Add a distractor cube at this pose (there must be none yet).
    AddDistractor(Pose),
}

impl Env {
    /// Applies `p` to the running episode (see the module docs).
    pub fn perturb(&mut self, p: Perturbation) -> Result<(), SceneError> {
        match p {
            Perturbation::MoveObject(pose) => {
                self.check_cube_placement("object", pose, Some(CubeId::Object))?;
                self.world.teleport(CubeId::Object, pose);
                self.state.object = pose;
            }
            Perturbation::MoveObstacle { index, pose } => {
                let n = self.state.obstacles.len();
                if index >= n {
                    return Err(SceneError::invalid(
                        "obstacle index",
                        format!(
                            "{index} is not in the allowed range [0, {}] (the scene has {n} obstacles)",
                            n.saturating_sub(1)
                        ),
                    ));
                }
                let field = format!("obstacles[{index}]");
                self.check_cube_placement(&field, pose, Some(CubeId::Obstacle(index)))?;
                self.world.teleport(CubeId::Obstacle(index), pose);
                self.state.obstacles[index] = pose;
                self.obstacle_ref[index] = pose.pos;
            }
            Perturbation::MoveTarget(pos) => {
                let g = self.state.geometry;
                let e = 0.5 * g.target_size;
                check_inside("target", pos, e, g.surface)?;
                self.state.target = pos;
            }
            Perturbation::SetTableFriction(mu) => {
                check_range("physics.table_friction", mu, FRICTION_RANGE, "")?;
                self.world.set_table_friction(mu);
                self.physics.table_friction = mu;
            }
            Perturbation::AddDistractor(pose) => {
                if self.state.distractor.is_some() {
                    return Err(SceneError::invalid(
                        "distractor",
                        "the scene already has a distractor",
                    ));
                }
                self.check_cube_placement("distractor", pose, None)?;
                self.world.add_distractor(pose);
                self.state.distractor = Some(pose);
            }
        }
        Ok(())
    }

    /// A cube at `pose` must lie on the surface and overlap neither the tool nor any cube other
    /// than `moving` (itself).
    fn check_cube_placement(
        &self,
        field: &str,
        pose: Pose,
        moving: Option<CubeId>,
    ) -> Result<(), SceneError> {
        let s = &self.state;
        let g = s.geometry;
        check_range(&format!("{field}.yaw"), pose.yaw, YAW_RANGE, "rad")?;
        check_inside(
            &format!("{field}.pos"),
            pose.pos,
            geom::square_half_extent(g.cube_size, pose.yaw),
            g.surface,
        )?;
        let gap =
            geom::disc_square_separation(s.tool, g.tool_radius, pose.pos, pose.yaw, g.cube_size);
        if gap < -TOUCH_TOLERANCE {
            return Err(SceneError::invalid(
                field,
                format!("would overlap the tool by {:.3} cm", -gap),
            ));
        }
        let others = std::iter::once((CubeId::Object, s.object))
            .chain(
                s.obstacles
                    .iter()
                    .enumerate()
                    .map(|(i, &o)| (CubeId::Obstacle(i), o)),
            )
            .chain(s.distractor.map(|d| (CubeId::Distractor, d)));
        for (id, other) in others {
            if Some(id) == moving {
                continue;
            }
            let gap = geom::square_square_separation(
                pose.pos,
                pose.yaw,
                other.pos,
                other.yaw,
                g.cube_size,
            );
            if gap < -TOUCH_TOLERANCE {
                return Err(SceneError::invalid(
                    field,
                    format!("would overlap {} by {:.3} cm", name(id), -gap),
                ));
            }
        }
        Ok(())
    }
}

fn name(id: CubeId) -> String {
    match id {
        CubeId::Object => "the object".into(),
        CubeId::Obstacle(i) => format!("obstacles[{i}]"),
        CubeId::Distractor => "the distractor".into(),
    }
}

fn check_inside(field: &str, c: Vec2, margin: f32, surface: Vec2) -> Result<(), SceneError> {
    for (axis, v, side) in [("x", c.x, surface.x), ("y", c.y, surface.y)] {
        check_range(&format!("{field}.{axis}"), v, (margin, side - margin), "cm")?;
    }
    Ok(())
}
