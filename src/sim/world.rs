//! The physics wrapper: the only module that imports `rapier2d`.
//!
//! The world is the work surface seen from above, in centimetres and seconds, without gravity
//! (the table is not a body). It holds one kinematic disc (the tool) and dynamic, rotating
//! cuboids (object, obstacles, distractor). Rapier's math types come from glam 0.33 (via
//! `glamx`) while the crate uses glam 0.34, so vectors are converted field by field here.
//!
//! # One action
//! [`World::push`] moves the tool by `delta` in `push_substeps` (5) equal sub-steps of
//! `dt = d_a / (tool_speed · push_substeps)` (1/60 s by default: 0.2 cm at 12 cm/s): each sets
//! the tool's next kinematic translation and steps the pipeline. It then runs up to
//! `settle_substeps` (4) more sub-steps with the tool still, stopping early as soon as every
//! cube is at rest. Velocities persist between actions, so a cube that has not stopped keeps
//! sliding during the next action. Cubes start asleep (at rest); contact wakes them.
//!
//! # Actions that touch nothing
//! If every cube is asleep (rapier's own judgement that it is at rest) and the tool's whole
//! path stays clear of every cube's bounding circle by more than the prediction distance, an
//! engine step could only move the tool; [`World::push`] then moves the tool directly
//! (`PhysicsConfig::skip_idle`, on by default). A test checks that this gives the same states,
//! bit for bit, as running the engine.
//!
//! # Table friction
//! Each cube feels Coulomb friction from the table, applied after every sub-step as a velocity
//! change (explicit, decoupled linear and angular parts):
//! - linear: `|v| ← max(0, |v| − μ·g·dt)` along `v`, i.e. deceleration `μ·g`;
//! - angular: `|ω| ← max(0, |ω| − κ·μ·g·dt / s)`, with `κ = 6·c ≈ 2.2956` and
//!   `c = (√2 + ln(1 + √2)) / 6 ≈ 0.3826`: the deceleration of a uniformly pressed square of
//!   edge `s` spinning about its centre (friction torque `μ m g s c`, inertia `m s² / 6`).
//!
//! Velocities reach exactly zero, so with the default `μ = 0.5` a cube pushed at the tool's
//! 12 cm/s stops within two sub-steps (≈ 0.15 cm) once the tool stops: pushes are quasi-static.
//! With `μ = 0.02` the same cube slides on for ≈ 0.6 s (≈ 3.7 cm).

use crate::sim::geom;
use crate::sim::scene::{Cube, Scene};
use crate::sim::state::Pose;
use glam::Vec2;
use rapier2d::dynamics::{
    CCDSolver, ImpulseJointSet, IntegrationParameters, IslandManager, MultibodyJointSet,
    RigidBodyBuilder, RigidBodyHandle, RigidBodySet, SoftBodySet,
};
use rapier2d::geometry::{BroadPhaseBvh, ColliderBuilder, ColliderSet, NarrowPhase};
use rapier2d::math::{Rotation, Vector};
use rapier2d::pipeline::PhysicsPipeline;
use serde::{Deserialize, Serialize};

/// `κ` of the angular table friction (see the module docs).
const SPIN_FRICTION_FACTOR: f32 = 2.295_587;

/// How the physics engine is stepped. Not visible to the agent.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PhysicsConfig {
    /// Speed of the tool during an action, cm/s (default 12). With `d_a` it fixes the duration
    /// of an action, `d_a / tool_speed`, and the sub-step length
    /// `dt = d_a / (tool_speed · push_substeps)`.
    pub tool_speed: f32,
    /// Sub-steps during which the tool moves (default 5: 0.2 cm per sub-step).
    pub push_substeps: u32,
    /// At most this many sub-steps with the tool still after the push (default 4); they end
    /// early once every cube is at rest.
    pub settle_substeps: u32,
    /// Gravity used only for the table's friction, cm/s² (default 981).
    pub gravity: f32,
    /// Rapier's solver iterations (its internal sub-steps) per sub-step (default 2; rapier's
    /// own default is 4, which moves the cubes in our scenario tests the same to within
    /// 0.01 cm at about 15% more cost).
    pub solver_iterations: u32,
    /// Contact prediction distance, cm (default 0.5; more than the tool's travel per sub-step,
    /// so contacts are found before bodies penetrate).
    pub prediction_distance: f32,
    /// Skip the engine for actions that cannot touch anything (default `true`): when every cube
    /// is asleep and the tool's path stays clear of every cube by more than the prediction
    /// distance, the engine would only move the tool, so the tool is just moved.
    pub skip_idle: bool,
}

impl Default for PhysicsConfig {
    fn default() -> Self {
        PhysicsConfig {
            tool_speed: 12.0,
            push_substeps: 5,
            settle_substeps: 4,
            gravity: 981.0,
            solver_iterations: 2,
            prediction_distance: 0.5,
            skip_idle: true,
        }
    }
}

fn vector(v: Vec2) -> Vector {
    Vector::new(v.x, v.y)
}

fn vec2(v: Vector) -> Vec2 {
    Vec2::new(v.x, v.y)
}

/// Which cube.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum CubeId {
    Object,
    Obstacle(usize),
    Distractor,
}

/// The rapier state of one scene. Cloning copies the whole physics state (bodies, contacts with
/// their warm-start impulses, islands, broad phase); only the pipeline's scratch space is made
/// anew.
pub(crate) struct World {
    params: IntegrationParameters,
    pipeline: PhysicsPipeline,
    islands: IslandManager,
    broad_phase: BroadPhaseBvh,
    narrow_phase: NarrowPhase,
    bodies: RigidBodySet,
    colliders: ColliderSet,
    impulse_joints: ImpulseJointSet,
    multibody_joints: MultibodyJointSet,
    soft_bodies: SoftBodySet,
    ccd_solver: CCDSolver,
    tool: RigidBodyHandle,
    /// Object first, then the obstacles in scene order, then the distractor if any.
    cubes: Vec<RigidBodyHandle>,
    n_obstacles: usize,
    has_distractor: bool,
    cfg: PhysicsConfig,
    tool_radius: f32,
    cube_size: f32,
    contact_friction: f32,
    obstacle_mass: f32,
    table_friction: f32,
}

impl Clone for World {
    fn clone(&self) -> World {
        World {
            params: self.params,
            pipeline: PhysicsPipeline::new(),
            islands: self.islands.clone(),
            broad_phase: self.broad_phase.clone(),
            narrow_phase: self.narrow_phase.clone(),
            bodies: self.bodies.clone(),
            colliders: self.colliders.clone(),
            impulse_joints: self.impulse_joints.clone(),
            multibody_joints: self.multibody_joints.clone(),
            soft_bodies: self.soft_bodies.clone(),
            ccd_solver: self.ccd_solver.clone(),
            tool: self.tool,
            cubes: self.cubes.clone(),
            n_obstacles: self.n_obstacles,
            has_distractor: self.has_distractor,
            cfg: self.cfg,
            tool_radius: self.tool_radius,
            cube_size: self.cube_size,
            contact_friction: self.contact_friction,
            obstacle_mass: self.obstacle_mass,
            table_friction: self.table_friction,
        }
    }
}

impl World {
    /// Builds the bodies of a (validated) scene, at rest; `d_a` is the action length, cm.
    pub fn new(scene: &Scene, cfg: PhysicsConfig, d_a: f32) -> World {
        let dt = d_a / (cfg.tool_speed * cfg.push_substeps.max(1) as f32);
        let mut params = IntegrationParameters {
            dt,
            ..IntegrationParameters::default()
        };
        params.num_solver_iterations = cfg.solver_iterations as usize;
        // Lengths are in cm; rapier's tolerances (slop 0.005, …) are then in cm too.
        params.length_unit = 1.0;
        params.normalized_prediction_distance = cfg.prediction_distance;

        let mut world = World {
            params,
            pipeline: PhysicsPipeline::new(),
            islands: IslandManager::new(),
            broad_phase: BroadPhaseBvh::default(),
            narrow_phase: NarrowPhase::new(),
            bodies: RigidBodySet::new(),
            colliders: ColliderSet::new(),
            impulse_joints: ImpulseJointSet::new(),
            multibody_joints: MultibodyJointSet::new(),
            soft_bodies: SoftBodySet::new(),
            ccd_solver: CCDSolver::new(),
            tool: RigidBodyHandle::invalid(),
            cubes: Vec::with_capacity(scene.obstacles.len() + 2),
            n_obstacles: scene.obstacles.len(),
            has_distractor: false,
            cfg,
            tool_radius: scene.tool_radius,
            cube_size: scene.cube_size,
            contact_friction: scene.physics.contact_friction,
            obstacle_mass: scene.physics.obstacle_mass,
            table_friction: scene.physics.table_friction,
        };

        // The tool: a kinematic disc, driven by position.
        let tool = world
            .bodies
            .insert(RigidBodyBuilder::kinematic_position_based().translation(vector(scene.tool)));
        let tool_collider = ColliderBuilder::ball(scene.tool_radius)
            .friction(scene.physics.contact_friction)
            .restitution(0.0);
        world
            .colliders
            .insert_with_parent(tool_collider, tool, &mut world.bodies);
        world.tool = tool;

        world.insert_cube(scene.object, scene.physics.object_mass);
        for &obstacle in &scene.obstacles {
            world.insert_cube(obstacle, scene.physics.obstacle_mass);
        }
        if let Some(d) = scene.distractor {
            world.insert_cube(d, scene.physics.obstacle_mass);
            world.has_distractor = true;
        }
        world
    }

    fn insert_cube(&mut self, cube: Cube, mass: f32) -> RigidBodyHandle {
        let body = RigidBodyBuilder::dynamic()
            .translation(vector(cube.pos))
            .rotation(cube.yaw)
            .gravity_scale(0.0)
            .sleeping(true);
        let handle = self.bodies.insert(body);
        let half = 0.5 * self.cube_size;
        let collider = ColliderBuilder::cuboid(half, half)
            .mass(mass)
            .friction(self.contact_friction)
            .restitution(0.0);
        self.colliders
            .insert_with_parent(collider, handle, &mut self.bodies);
        self.cubes.push(handle);
        handle
    }

    fn handle(&self, id: CubeId) -> RigidBodyHandle {
        match id {
            CubeId::Object => self.cubes[0],
            CubeId::Obstacle(i) => {
                assert!(i < self.n_obstacles, "obstacle {i} of {}", self.n_obstacles);
                self.cubes[1 + i]
            }
            CubeId::Distractor => {
                assert!(self.has_distractor, "the scene has no distractor");
                self.cubes[1 + self.n_obstacles]
            }
        }
    }

    /// One action: the tool goes from `from` to `from + delta` (cm), then the cubes settle.
    pub fn push(&mut self, from: Vec2, delta: Vec2) {
        if self.cfg.skip_idle && self.is_idle(from, delta) {
            self.bodies[self.tool].set_translation(vector(from + delta), false);
            return;
        }
        let n = self.cfg.push_substeps.max(1);
        for i in 1..=n {
            // The last sub-step lands exactly on `from + delta`.
            let at = if i == n {
                from + delta
            } else {
                from + delta * (i as f32 / n as f32)
            };
            self.bodies[self.tool].set_next_kinematic_translation(vector(at));
            self.substep();
        }
        let end = from + delta;
        for _ in 0..self.cfg.settle_substeps {
            if self.all_cubes_at_rest() {
                break;
            }
            self.bodies[self.tool].set_next_kinematic_translation(vector(end));
            self.substep();
        }
    }

    /// One pipeline step followed by the table's friction.
    fn substep(&mut self) {
        self.pipeline.step(
            Vector::ZERO,
            &self.params,
            &mut self.islands,
            &mut self.broad_phase,
            &mut self.narrow_phase,
            &mut self.bodies,
            &mut self.colliders,
            &mut self.impulse_joints,
            &mut self.multibody_joints,
            &mut self.soft_bodies,
            &mut self.ccd_solver,
            &(),
            &(),
        );
        self.apply_table_friction();
    }

    /// Coulomb friction from the table (see the module docs).
    fn apply_table_friction(&mut self) {
        let dv = self.table_friction * self.cfg.gravity * self.params.dt;
        let dw = SPIN_FRICTION_FACTOR * dv / self.cube_size;
        for &h in &self.cubes {
            let body = &mut self.bodies[h];
            if body.is_sleeping() {
                continue;
            }
            let v = body.linvel();
            let w = body.angvel();
            if v == Vector::ZERO && w == 0.0 {
                continue;
            }
            let speed = v.length();
            let v_new = if speed > dv {
                v * ((speed - dv) / speed)
            } else {
                Vector::ZERO
            };
            let w_new = if w.abs() > dw {
                w - dw.copysign(w)
            } else {
                0.0
            };
            body.set_linvel(v_new, false);
            body.set_angvel(w_new, false);
        }
    }

    /// `true` if moving the tool from `from` by `delta` cannot touch anything: every cube is
    /// asleep and farther from the tool's path than tool radius + cube half-diagonal +
    /// prediction distance + 0.1 cm.
    fn is_idle(&self, from: Vec2, delta: Vec2) -> bool {
        let reach = self.tool_radius
            + std::f32::consts::FRAC_1_SQRT_2 * self.cube_size
            + self.cfg.prediction_distance
            + 0.1;
        self.cubes.iter().all(|&h| {
            let b = &self.bodies[h];
            b.is_sleeping()
                && geom::point_segment_distance(vec2(b.translation()), from, from + delta) > reach
        })
    }

    fn all_cubes_at_rest(&self) -> bool {
        self.cubes.iter().all(|&h| {
            let b = &self.bodies[h];
            b.is_sleeping() || (b.linvel() == Vector::ZERO && b.angvel() == 0.0)
        })
    }

    /// The tool's centre, cm.
    pub fn tool(&self) -> Vec2 {
        vec2(self.bodies[self.tool].translation())
    }

    /// A cube's pose.
    pub fn pose(&self, id: CubeId) -> Pose {
        let b = &self.bodies[self.handle(id)];
        Pose {
            pos: vec2(b.translation()),
            yaw: b.rotation().angle(),
        }
    }

    /// Writes the object's, obstacles' and distractor's poses into the given slots (no
    /// allocation).
    pub fn read_cubes(
        &self,
        object: &mut Pose,
        obstacles: &mut [Pose],
        distractor: &mut Option<Pose>,
    ) {
        *object = self.pose(CubeId::Object);
        for (i, slot) in obstacles.iter_mut().enumerate() {
            *slot = self.pose(CubeId::Obstacle(i));
        }
        *distractor = self.has_distractor.then(|| self.pose(CubeId::Distractor));
    }

    /// Puts a cube at `pose`, at rest.
    pub fn teleport(&mut self, id: CubeId, pose: Pose) {
        let h = self.handle(id);
        let b = &mut self.bodies[h];
        b.set_translation(vector(pose.pos), true);
        b.set_rotation(Rotation::new(pose.yaw), true);
        b.set_linvel(Vector::ZERO, true);
        b.set_angvel(0.0, true);
    }

    /// Sets the table's friction coefficient for every cube.
    pub fn set_table_friction(&mut self, mu: f32) {
        self.table_friction = mu;
    }

    /// Adds the distractor cube, at rest (the caller checks there is none yet).
    pub fn add_distractor(&mut self, pose: Pose) {
        assert!(!self.has_distractor, "the scene already has a distractor");
        self.insert_cube(Cube::from(pose), self.obstacle_mass);
        self.has_distractor = true;
    }
}
