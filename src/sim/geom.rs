//! Small planar geometry for footprints on the surface: squares (cubes, target marker) and discs
//! (the tool). Used to validate scenes and by the generators; the physics engine has its own.
//!
//! Units: cm and radians, surface frame (see [`crate::sim::state`]).

use glam::Vec2;

/// Contacts closer than this (cm) do not count as an overlap: bodies may touch.
pub const TOUCH_TOLERANCE: f32 = 1e-4;

/// Half of the axis-aligned bounding box of a square of edge `size` rotated by `yaw`:
/// `size/2 · (|cos yaw| + |sin yaw|)`.
pub fn square_half_extent(size: f32, yaw: f32) -> f32 {
    0.5 * size * (yaw.cos().abs() + yaw.sin().abs())
}

/// The square's two edge directions (unit vectors) for heading `yaw`.
fn square_axes(yaw: f32) -> [Vec2; 2] {
    let (s, c) = yaw.sin_cos();
    [Vec2::new(c, s), Vec2::new(-s, c)]
}

/// Signed separation (cm) between two squares of edge `size` centred at `a` and `b` with
/// headings `yaw_a`, `yaw_b`: the largest gap along any of the four separating axes. Positive
/// means apart, zero touching, negative overlapping (by at most that depth along that axis).
pub fn square_square_separation(a: Vec2, yaw_a: f32, b: Vec2, yaw_b: f32, size: f32) -> f32 {
    squares_separation(a, yaw_a, size, b, yaw_b, size)
}

/// Like [`square_square_separation`] for squares of different edges `size_a`, `size_b`.
pub fn squares_separation(
    a: Vec2,
    yaw_a: f32,
    size_a: f32,
    b: Vec2,
    yaw_b: f32,
    size_b: f32,
) -> f32 {
    let axes_a = square_axes(yaw_a);
    let axes_b = square_axes(yaw_b);
    let (ha, hb) = (0.5 * size_a, 0.5 * size_b);
    let d = b - a;
    let mut best = f32::NEG_INFINITY;
    for axis in axes_a.iter().chain(axes_b.iter()) {
        // Projected radius of each square onto `axis`.
        let ra = ha * (axis.dot(axes_a[0]).abs() + axis.dot(axes_a[1]).abs());
        let rb = hb * (axis.dot(axes_b[0]).abs() + axis.dot(axes_b[1]).abs());
        best = best.max(d.dot(*axis).abs() - ra - rb);
    }
    best
}

/// Signed distance (cm) from point `p` to a square of edge `size` at `centre` with heading
/// `yaw`: positive outside, negative inside.
pub fn point_square_distance(p: Vec2, centre: Vec2, yaw: f32, size: f32) -> f32 {
    let [ax, ay] = square_axes(yaw);
    let d = p - centre;
    let local = Vec2::new(d.dot(ax).abs(), d.dot(ay).abs()) - Vec2::splat(0.5 * size);
    let outside = local.max(Vec2::ZERO).length();
    let inside = local.x.max(local.y).min(0.0);
    outside + inside
}

/// Signed separation (cm) between a disc (centre `c`, radius `r`) and a square.
pub fn disc_square_separation(c: Vec2, r: f32, centre: Vec2, yaw: f32, size: f32) -> f32 {
    point_square_distance(c, centre, yaw, size) - r
}

/// Distance from point `p` to the segment `a`–`b`.
pub fn point_segment_distance(p: Vec2, a: Vec2, b: Vec2) -> f32 {
    let ab = b - a;
    let len2 = ab.length_squared();
    let t = if len2 > 0.0 {
        ((p - a).dot(ab) / len2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    p.distance(a + ab * t)
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f32::consts::FRAC_PI_4;

    #[test]
    fn axis_aligned_squares() {
        let s = square_square_separation(Vec2::ZERO, 0.0, Vec2::new(5.0, 0.0), 0.0, 4.0);
        assert!((s - 1.0).abs() < 1e-6);
        let s = square_square_separation(Vec2::ZERO, 0.0, Vec2::new(3.0, 1.0), 0.0, 4.0);
        assert!((s + 1.0).abs() < 1e-6);
    }

    #[test]
    fn rotated_square_reaches_further() {
        // A 45° square's corner sticks out 2√2 cm: at 4.5 cm they overlap, at 4.9 they do not.
        let s = square_square_separation(Vec2::ZERO, FRAC_PI_4, Vec2::new(4.5, 0.0), 0.0, 4.0);
        assert!(s < 0.0, "{s}");
        let s = square_square_separation(Vec2::ZERO, FRAC_PI_4, Vec2::new(4.9, 0.0), 0.0, 4.0);
        assert!(s > 0.0, "{s}");
        assert!((square_half_extent(4.0, FRAC_PI_4) - 2.0 * 2f32.sqrt()).abs() < 1e-5);
    }

    #[test]
    fn disc_and_square() {
        let d = disc_square_separation(Vec2::new(0.0, -3.0), 1.0, Vec2::ZERO, 0.0, 4.0);
        assert!(d.abs() < 1e-6, "{d}");
        let d = disc_square_separation(Vec2::new(3.0, 3.0), 1.0, Vec2::ZERO, 0.0, 4.0);
        assert!((d - (2f32.sqrt() - 1.0)).abs() < 1e-6, "{d}");
        assert!(point_square_distance(Vec2::new(0.5, 0.0), Vec2::ZERO, 0.0, 4.0) < 0.0);
    }

    #[test]
    fn segment_distance() {
        let d = point_segment_distance(Vec2::new(1.0, 2.0), Vec2::ZERO, Vec2::new(4.0, 0.0));
        assert_eq!(d, 2.0);
        let d = point_segment_distance(Vec2::new(-3.0, 4.0), Vec2::ZERO, Vec2::new(4.0, 0.0));
        assert_eq!(d, 5.0);
    }
}
