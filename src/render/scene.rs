//! From the plain-data [`SimState`] to coloured 3D triangles (world frame, cm, `+Z` up), in two
//! layers.
//!
//! **Ground layer**, all in the table plane `z = 0` (and the table's edge faces below it), drawn
//! in painter's order without a depth test, back to front:
//! - [`ground_faces`] (depends on the geometry only, so the renderer caches its image): the
//!   table's edge faces, the table top, a dark strip framing the work surface, the work surface;
//! - [`target_faces`]: the target, a flat green square painted over the surface.
//!
//! **Bodies** ([`body_faces`]), everything at `z ≥ 0`, drawn with the depth test:
//! - the object, obstacles and distractor: boxes `cube_size` wide and [`CUBE_HEIGHT`] high,
//!   rotated by their yaw (blue, red, yellow);
//! - the tool: an upright octagonal prism of the tool's radius, [`TOOL_HEIGHT`] high;
//! - the robot arm: a square link [`ARM_THICKNESS`] thick from a fixed base [`ARM_BASE`] above the
//!   robot's side of the table to the top of the tool.
//!
//! Why no depth test for the ground: seen from an eye above the table plane, every point at
//! `z ≥ 0` on a line of sight comes before the point where that line meets the plane, so a body
//! always hides the ground behind it; and the ground's own pieces do not overlap except where the
//! later one must win (the table top over its edge faces, the target over the surface).
//!
//! Only faces are emitted (two triangles per quad), each with its outward normal, so that the
//! renderer can drop faces turned away from the camera and shade each face flatly. Bottom faces
//! are never visible and are not emitted.

use glam::{Vec2, Vec3};

use crate::sim::{Geometry, Pose, SimState};

/// Height of the object, obstacle and distractor boxes, cm.
pub const CUBE_HEIGHT: f32 = 4.0;
/// Height of the tool prism above the surface, cm.
pub const TOOL_HEIGHT: f32 = 6.0;
/// Edge of the square cross-section of the arm link, cm.
pub const ARM_THICKNESS: f32 = 3.0;
/// Fixed end of the arm link (the robot's shoulder), off the table on the robot's side, cm.
pub const ARM_BASE: Vec3 = Vec3::new(30.0, -24.0, 30.0);
/// How far the table top reaches beyond the work surface on each side, cm.
pub const TABLE_MARGIN: f32 = 8.0;
/// Thickness of the table top (its visible edge faces), cm.
pub const TABLE_THICKNESS: f32 = 3.0;
/// Width of the dark strip framing the work surface, cm (half inside, half outside its edge).
pub const BOUNDARY_WIDTH: f32 = 0.6;

/// Albedo colours (before shading), sRGB bytes.
pub mod palette {
    /// The manipulation object: blue.
    pub const OBJECT: [u8; 3] = [40, 90, 235];
    /// Obstacles: red.
    pub const OBSTACLE: [u8; 3] = [225, 45, 40];
    /// The target marker: green.
    pub const TARGET: [u8; 3] = [45, 195, 70];
    /// The distractor: yellow.
    pub const DISTRACTOR: [u8; 3] = [240, 210, 40];
    /// The work surface: light grey.
    pub const SURFACE: [u8; 3] = [205, 203, 196];
    /// The strip framing the work surface: dark grey.
    pub const BOUNDARY: [u8; 3] = [70, 70, 72];
    /// The table top around the work surface: mid grey.
    pub const TABLE: [u8; 3] = [128, 124, 120];
    /// The tool: light steel.
    pub const TOOL: [u8; 3] = [165, 168, 178];
    /// The robot arm: dark grey.
    pub const ARM: [u8; 3] = [62, 62, 68];
    /// Everything behind the table (not shaded).
    pub const BACKGROUND: [u8; 3] = [28, 30, 34];
}

/// One triangle to draw: world-space vertices (cm), the outward normal of its face (unit) and
/// the face's albedo.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Face {
    /// Vertices, world frame, cm.
    pub v: [Vec3; 3],
    /// Outward unit normal of the face the triangle belongs to.
    pub normal: Vec3,
    /// Colour before shading.
    pub albedo: [u8; 3],
}

/// Appends the static ground (table edges, table top, boundary strip, work surface) in
/// painter's order. The pieces of the table top are nested frames that do not overlap.
pub fn ground_faces(g: &Geometry, out: &mut Vec<Face>) {
    let (sx, sy) = (g.surface.x, g.surface.y);
    let b = BOUNDARY_WIDTH / 2.0;
    let m = TABLE_MARGIN;
    table_edges(out, Vec2::new(-m, -m), Vec2::new(sx + m, sy + m));
    frame(
        out,
        (Vec2::new(-m, -m), Vec2::new(sx + m, sy + m)),
        m - b,
        palette::TABLE,
    );
    frame(
        out,
        (Vec2::new(-b, -b), Vec2::new(sx + b, sy + b)),
        b * 2.0,
        palette::BOUNDARY,
    );
    rect(
        out,
        Vec2::new(b, b),
        Vec2::new(sx - b, sy - b),
        0.0,
        palette::SURFACE,
    );
}

/// Appends the target: an axis-aligned square of `target_size` in the table plane, drawn over
/// the ground.
pub fn target_faces(state: &SimState, out: &mut Vec<Face>) {
    let h = state.geometry.target_size / 2.0;
    let t = state.target;
    rect(
        out,
        t - Vec2::splat(h),
        t + Vec2::splat(h),
        0.0,
        palette::TARGET,
    );
}

/// Appends the bodies: cubes, tool and arm.
pub fn body_faces(state: &SimState, out: &mut Vec<Face>) {
    let g = &state.geometry;
    cube(out, &state.object, g.cube_size, palette::OBJECT);
    for o in &state.obstacles {
        cube(out, o, g.cube_size, palette::OBSTACLE);
    }
    if let Some(d) = &state.distractor {
        cube(out, d, g.cube_size, palette::DISTRACTOR);
    }
    prism(out, state.tool, g.tool_radius, TOOL_HEIGHT, palette::TOOL);
    let top = state.tool.extend(TOOL_HEIGHT);
    link(out, top, ARM_BASE, ARM_THICKNESS, palette::ARM);
}

/// All faces of `state` in drawing order (ground, target, bodies) into `out` (cleared first).
/// Reuses `out`'s capacity.
pub fn build_faces(state: &SimState, out: &mut Vec<Face>) {
    out.clear();
    ground_faces(&state.geometry, out);
    target_faces(state, out);
    body_faces(state, out);
}

/// A planar quad `a b c d` (in order around its boundary) as two triangles sharing `a c`.
fn quad(out: &mut Vec<Face>, [a, b, c, d]: [Vec3; 4], normal: Vec3, albedo: [u8; 3]) {
    out.push(Face {
        v: [a, b, c],
        normal,
        albedo,
    });
    out.push(Face {
        v: [a, c, d],
        normal,
        albedo,
    });
}

/// An axis-aligned horizontal rectangle `[lo, hi]` at height `z`, facing up.
fn rect(out: &mut Vec<Face>, lo: Vec2, hi: Vec2, z: f32, albedo: [u8; 3]) {
    let c = |x: f32, y: f32| Vec3::new(x, y, z);
    quad(
        out,
        [c(lo.x, lo.y), c(hi.x, lo.y), c(hi.x, hi.y), c(lo.x, hi.y)],
        Vec3::Z,
        albedo,
    );
}

/// A rectangular frame of the given width just inside the rectangle `outer`, as four
/// non-overlapping rectangles (near and far strips full width, left and right between them).
fn frame(out: &mut Vec<Face>, (lo, hi): (Vec2, Vec2), width: f32, albedo: [u8; 3]) {
    let w = width;
    rect(out, lo, Vec2::new(hi.x, lo.y + w), 0.0, albedo);
    rect(out, Vec2::new(lo.x, hi.y - w), hi, 0.0, albedo);
    rect(
        out,
        Vec2::new(lo.x, lo.y + w),
        Vec2::new(lo.x + w, hi.y - w),
        0.0,
        albedo,
    );
    rect(
        out,
        Vec2::new(hi.x - w, lo.y + w),
        Vec2::new(hi.x, hi.y - w),
        0.0,
        albedo,
    );
}

/// The four vertical edge faces of the table top `[lo, hi]`, `TABLE_THICKNESS` deep.
fn table_edges(out: &mut Vec<Face>, lo: Vec2, hi: Vec2) {
    let corners = [
        Vec2::new(lo.x, lo.y),
        Vec2::new(hi.x, lo.y),
        Vec2::new(hi.x, hi.y),
        Vec2::new(lo.x, hi.y),
    ];
    walls(out, &corners, -TABLE_THICKNESS, 0.0, palette::TABLE);
}

/// Vertical walls between heights `z0` and `z1` along a counter-clockwise (seen from above)
/// closed polygon, each facing outwards.
fn walls(out: &mut Vec<Face>, corners: &[Vec2], z0: f32, z1: f32, albedo: [u8; 3]) {
    for k in 0..corners.len() {
        let (p, q) = (corners[k], corners[(k + 1) % corners.len()]);
        let e = (q - p).normalize();
        let normal = Vec3::new(e.y, -e.x, 0.0);
        quad(
            out,
            [p.extend(z0), q.extend(z0), q.extend(z1), p.extend(z1)],
            normal,
            albedo,
        );
    }
}

/// A box with a square footprint of edge `size` centred at the pose, rotated by its yaw,
/// `CUBE_HEIGHT` high: four walls and the top.
fn cube(out: &mut Vec<Face>, pose: &Pose, size: f32, albedo: [u8; 3]) {
    let (s, c) = pose.yaw.sin_cos();
    let h = size / 2.0;
    let corner = |u: f32, v: f32| pose.pos + Vec2::new(c * u - s * v, s * u + c * v);
    let corners = [corner(-h, -h), corner(h, -h), corner(h, h), corner(-h, h)];
    walls(out, &corners, 0.0, CUBE_HEIGHT, albedo);
    let top = corners.map(|p| p.extend(CUBE_HEIGHT));
    quad(out, top, Vec3::Z, albedo);
}

/// An upright octagonal prism (the tool) of circumradius `radius` around `centre`, from the
/// surface up to `height`: eight walls and the top (as a fan of six triangles).
fn prism(out: &mut Vec<Face>, centre: Vec2, radius: f32, height: f32, albedo: [u8; 3]) {
    const N: usize = 8;
    let mut corners = [Vec2::ZERO; N];
    for (k, p) in corners.iter_mut().enumerate() {
        let a = (k as f32 + 0.5) * std::f32::consts::TAU / N as f32;
        *p = centre + radius * Vec2::new(a.cos(), a.sin());
    }
    walls(out, &corners, 0.0, height, albedo);
    let top = corners.map(|p| p.extend(height));
    for k in 1..N - 1 {
        out.push(Face {
            v: [top[0], top[k], top[k + 1]],
            normal: Vec3::Z,
            albedo,
        });
    }
}

/// A straight link of square cross-section `thickness` from `p` to `q`: four long faces and two
/// end caps. One pair of long faces is horizontal-edged (perpendicular to the vertical plane
/// through the link), so the link looks like a beam from any side.
fn link(out: &mut Vec<Face>, p: Vec3, q: Vec3, thickness: f32, albedo: [u8; 3]) {
    let axis = (q - p).normalize_or(Vec3::Z);
    // A horizontal side direction, unless the link is vertical.
    let side = axis.cross(Vec3::Z).try_normalize().unwrap_or(Vec3::X);
    let lift = side.cross(axis);
    let h = thickness / 2.0;
    // The four long edges, counter-clockwise around `axis`.
    let offsets = [
        (side + lift) * h,
        (-side + lift) * h,
        (-side - lift) * h,
        (side - lift) * h,
    ];
    let normals = [lift, -side, -lift, side];
    for k in 0..4 {
        // The face between edge k and edge k+1 has normal halfway between their offsets.
        let (a, b) = (offsets[k], offsets[(k + 1) % 4]);
        quad(out, [p + a, q + a, q + b, p + b], normals[k], albedo);
    }
    quad(out, offsets.map(|o| q + o), axis, albedo);
    quad(
        out,
        [offsets[3], offsets[2], offsets[1], offsets[0]].map(|o| p + o),
        -axis,
        albedo,
    );
}

#[cfg(test)]
mod tests {
    use super::*;

    fn state() -> SimState {
        SimState {
            geometry: Default::default(),
            tool: Vec2::new(25.0, 1.0),
            object: Pose::at(25.0, 8.0),
            target: Vec2::new(25.0, 24.0),
            obstacles: vec![Pose {
                pos: Vec2::new(18.0, 16.0),
                yaw: 0.3,
            }],
            distractor: None,
        }
    }

    #[test]
    fn normals_point_outwards() {
        // For each closed body, every face's normal points away from the body's centre.
        let mut faces = Vec::new();
        let s = state();
        build_faces(&s, &mut faces);
        let centres = [
            (s.object.pos.extend(CUBE_HEIGHT / 2.0), palette::OBJECT),
            (
                s.obstacles[0].pos.extend(CUBE_HEIGHT / 2.0),
                palette::OBSTACLE,
            ),
            (s.tool.extend(TOOL_HEIGHT / 2.0), palette::TOOL),
            ((s.tool.extend(TOOL_HEIGHT) + ARM_BASE) / 2.0, palette::ARM),
        ];
        for (centre, colour) in centres {
            let mine: Vec<_> = faces.iter().filter(|f| f.albedo == colour).collect();
            assert!(!mine.is_empty());
            for f in mine {
                let mid = (f.v[0] + f.v[1] + f.v[2]) / 3.0;
                assert!(f.normal.dot(mid - centre) > 0.0, "{colour:?} {f:?}");
                // The normal is perpendicular to the triangle.
                let n = (f.v[1] - f.v[0]).cross(f.v[2] - f.v[0]).normalize();
                assert!(n.dot(f.normal).abs() > 0.999, "{colour:?} {f:?}");
            }
        }
    }

    #[test]
    fn rebuilding_reuses_capacity() {
        let mut faces = Vec::new();
        build_faces(&state(), &mut faces);
        let (n, cap, ptr) = (faces.len(), faces.capacity(), faces.as_ptr());
        build_faces(&state(), &mut faces);
        assert_eq!(
            (faces.len(), faces.capacity(), faces.as_ptr()),
            (n, cap, ptr)
        );
    }
}
