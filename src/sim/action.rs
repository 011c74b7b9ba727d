//! The five push directions (paper Sec. II-A, Fig. 2).
//!
//! Action `k` (`k = 1..=5` in the paper, index `k - 1` here) translates the tool by `d_a`
//! (default 1 cm) along the angle `θ_k = (k − 1)·π/4` measured from +X, counter-clockwise:
//! 1 = right (+X), 2 = forward-right, 3 = forward (+Y, away from the robot), 4 = forward-left,
//! 5 = left (−X). The tool never moves backwards.
//!
//! The paper writes the direction vector as `v_θ = [sin θ, cos θ]`, which would make action 3
//! point along −X instead of the "front direction Y"; we use `v_θ = [cos θ, sin θ]`, which
//! matches the text and Fig. 2.

use glam::Vec2;
use serde::{Deserialize, Serialize};
use std::f32::consts::FRAC_PI_4;
use std::fmt;

/// Number of actions.
pub const NUM_ACTIONS: usize = 5;

/// One of the five push directions, stored as its 0-based index (paper's `k − 1`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(try_from = "u8", into = "u8")]
pub struct Action(u8);

impl Action {
    /// All actions in index order.
    pub const ALL: [Action; NUM_ACTIONS] = [Action(0), Action(1), Action(2), Action(3), Action(4)];
    /// Action 1: +X.
    pub const RIGHT: Action = Action(0);
    /// Action 2: 45° between +X and +Y.
    pub const FORWARD_RIGHT: Action = Action(1);
    /// Action 3: +Y, away from the robot.
    pub const FORWARD: Action = Action(2);
    /// Action 4: 135°, between +Y and −X.
    pub const FORWARD_LEFT: Action = Action(3);
    /// Action 5: −X.
    pub const LEFT: Action = Action(4);

    /// The action with 0-based `index`, or `None` if `index >= 5`.
    pub fn from_index(index: usize) -> Option<Action> {
        (index < NUM_ACTIONS).then_some(Action(index as u8))
    }

    /// 0-based index (the network's output column).
    pub fn index(self) -> usize {
        self.0 as usize
    }

    /// Direction angle `θ = index · π/4`, radians from +X.
    pub fn angle(self) -> f32 {
        self.0 as f32 * FRAC_PI_4
    }

    /// The mirror image of the action across the surface's Y axis (`θ → π − θ`): 1 ↔ 5,
    /// 2 ↔ 4, 3 stays. In a scene mirrored left-right, the mirrored action does what this one
    /// does in the original.
    pub fn mirrored(self) -> Action {
        Action(NUM_ACTIONS as u8 - 1 - self.0)
    }

    /// Unit direction `[cos θ, sin θ]`. Exact for the axis-aligned actions.
    pub fn direction(self) -> Vec2 {
        const D: f32 = std::f32::consts::FRAC_1_SQRT_2;
        match self.0 {
            0 => Vec2::new(1.0, 0.0),
            1 => Vec2::new(D, D),
            2 => Vec2::new(0.0, 1.0),
            3 => Vec2::new(-D, D),
            _ => Vec2::new(-1.0, 0.0),
        }
    }
}

impl TryFrom<u8> for Action {
    type Error = String;
    fn try_from(v: u8) -> Result<Self, Self::Error> {
        Action::from_index(v as usize).ok_or_else(|| format!("action index {v} is not in 0..=4"))
    }
}

impl From<Action> for u8 {
    fn from(a: Action) -> u8 {
        a.0
    }
}

impl fmt::Display for Action {
    /// The paper's 1-based number.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}", self.0 + 1)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn directions_are_unit_and_match_angles() {
        for a in Action::ALL {
            let d = a.direction();
            assert!((d.length() - 1.0).abs() < 1e-6);
            assert!((d.x - a.angle().cos()).abs() < 1e-6, "{a}");
            assert!((d.y - a.angle().sin()).abs() < 1e-6, "{a}");
            assert!(d.y >= 0.0, "action {a} moves backwards");
        }
        assert_eq!(Action::FORWARD.direction(), Vec2::Y);
        assert_eq!(Action::from_index(5), None);
    }
}
