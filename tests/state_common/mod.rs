//! Helpers shared by the test files that store or write `SimState`s (`dqn_replay`, `imitate`):
//! random states for proptest, and a state's floats as bit patterns for exact comparisons.
#![allow(dead_code)]

use glam::Vec2;
use proptest::prelude::*;
use rearrange::dqn::replay::MAX_OBSTACLES;
use rearrange::sim::{Geometry, Pose, SimState};

/// A pose's floats as bit patterns.
pub fn pose_bits(p: &Pose) -> [u32; 3] {
    [p.pos.x.to_bits(), p.pos.y.to_bits(), p.yaw.to_bits()]
}

/// A state's floats as bit patterns, with the obstacle count and whether there is a
/// distractor, so that two states compare equal exactly when they are the same bit for bit.
pub fn state_bits(s: &SimState) -> Vec<u32> {
    let mut v = vec![s.tool.x.to_bits(), s.tool.y.to_bits()];
    v.extend(pose_bits(&s.object));
    v.extend([s.target.x.to_bits(), s.target.y.to_bits()]);
    for o in &s.obstacles {
        v.extend(pose_bits(o));
    }
    v.push(s.obstacles.len() as u32);
    match &s.distractor {
        Some(d) => v.extend(pose_bits(d)),
        None => v.push(u32::MAX),
    }
    v
}

/// Any f32 bit pattern, NaNs, infinities, subnormals and −0 included.
pub fn any_f32() -> impl Strategy<Value = f32> {
    any::<u32>().prop_map(f32::from_bits)
}

/// Any finite f32 (subnormals and −0 included): the states a run can reach.
pub fn finite_f32() -> impl Strategy<Value = f32> {
    any_f32().prop_filter("finite", |v| v.is_finite())
}

/// Poses whose floats come from `float`.
pub fn poses<S: Strategy<Value = f32>>(float: fn() -> S) -> impl Strategy<Value = Pose> {
    (float(), float(), float()).prop_map(|(x, y, yaw)| Pose {
        pos: Vec2::new(x, y),
        yaw,
    })
}

/// States of the default geometry whose floats come from `float`, with 0 to `MAX_OBSTACLES`
/// obstacles and maybe a distractor.
pub fn states<S: Strategy<Value = f32>>(float: fn() -> S) -> impl Strategy<Value = SimState> {
    (
        (float(), float()),
        poses(float),
        (float(), float()),
        prop::collection::vec(poses(float), 0..=MAX_OBSTACLES),
        prop::option::of(poses(float)),
    )
        .prop_map(|(tool, object, target, obstacles, distractor)| SimState {
            geometry: Geometry::default(),
            tool: Vec2::new(tool.0, tool.1),
            object,
            target: Vec2::new(target.0, target.1),
            obstacles,
            distractor,
        })
}
