//! Cameras: where the eye is, where it looks, and how the world is projected onto the image.
//!
//! World frame: the work surface's (see [`crate::sim::state`]), in cm, with `+Z` up out of the
//! table. The robot stands at the near edge (`y < 0`); the default camera stands beside it.
//!
//! A camera maps a world point `p` to *clip space* with one 4×4 matrix (built here by hand, so a
//! reader can check each entry):
//! - view space: `xv`, `yv`, `zv` are the components of `p − eye` along the camera's right, up and
//!   forward axes (`zv > 0` in front of the camera);
//! - perspective (pinhole, vertical field of view `fov_y`, `k = 1 / tan(fov_y / 2)`):
//!   `clip = (k·xv / aspect, k·yv, zv − near, zv)`; after the divide by `w = zv`, the depth
//!   `1 − near / zv` grows with distance and is linear in screen space;
//! - orthographic (visible half-height `h`): `clip = (xv / (h·aspect), yv / h,
//!   (zv − near) / (far − near), 1)`.
//!
//! Visible points satisfy `−w ≤ x, y ≤ w` and `0 ≤ z ≤ w`; `x = −w` is the image's left edge and
//! `y = +w` its top edge.

use glam::{Mat4, Vec2, Vec3, Vec4};
use serde::{Deserialize, Serialize};

use crate::render::RenderError;
use crate::sim::Geometry;

/// How the camera projects the scene.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub enum Projection {
    /// Pinhole camera with the given vertical field of view, radians, in `(0, π)`.
    Perspective {
        /// Vertical field of view, radians.
        fov_y: f32,
    },
    /// Parallel projection showing `2·half_height` cm vertically; the width follows from the
    /// image's aspect ratio.
    Orthographic {
        /// Half the visible height, cm.
        half_height: f32,
    },
}

/// A camera: pose (eye, look-at point, up hint) and projection. All lengths in cm.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Camera {
    /// Position of the eye (the pinhole), cm.
    pub eye: Vec3,
    /// A point the camera looks at; it lands in the centre of the image.
    pub target: Vec3,
    /// Approximate up direction; only its component perpendicular to the view direction is used.
    pub up: Vec3,
    /// Perspective or orthographic.
    pub projection: Projection,
    /// Distance to the near clipping plane, cm (> 0). Geometry closer than this is clipped.
    pub near: f32,
    /// Distance to the far clipping plane, cm (> `near`). Only the orthographic camera clips
    /// against it; the perspective depth stays below 1 at any distance.
    pub far: f32,
}

impl Camera {
    /// The default observation camera (paper Fig. 1): a pinhole camera beside and above the
    /// robot, to its left, looking over the table, so the far side of the table looks smaller
    /// than the near side and the robot arm can hide parts of the scene.
    ///
    /// Eye at (12, −30, 50) cm (left of the robot's shoulder at x = 30, behind the near edge),
    /// looking at (25, 12, 0) cm, vertical field of view 48°. At 128×128 the whole work surface
    /// is in view, its near edge about 1.3 times as long as its far edge.
    pub fn oblique_default() -> Camera {
        Camera {
            eye: Vec3::new(12.0, -30.0, 50.0),
            target: Vec3::new(25.0, 12.0, 0.0),
            up: Vec3::Z,
            projection: Projection::Perspective {
                fov_y: 48f32.to_radians(),
            },
            near: 5.0,
            far: 500.0,
        }
    }

    /// An orthographic camera straight above the centre of the work surface: `+X` of the
    /// surface points right in the image and `+Y` (away from the robot) up. It shows the whole
    /// surface with a margin of 2 cm plus 10% in a square image.
    pub fn top_down(geometry: &Geometry) -> Camera {
        let centre = Vec3::new(geometry.surface.x / 2.0, geometry.surface.y / 2.0, 0.0);
        let half = geometry.surface.x.max(geometry.surface.y) / 2.0;
        Camera {
            eye: centre + Vec3::new(0.0, 0.0, 100.0),
            target: centre,
            up: Vec3::Y,
            projection: Projection::Orthographic {
                half_height: half * 1.1 + 2.0,
            },
            near: 1.0,
            far: 200.0,
        }
    }

    /// Checks that the camera defines a projection: finite values, eye ≠ target, an up hint not
    /// parallel to the view direction, `0 < near < far`, a field of view in `(0, π)` or a
    /// positive half-height, and a view from above the table (perspective: `eye.z > 0`;
    /// orthographic: looking down).
    pub fn validate(&self) -> Result<(), RenderError> {
        let bad = |why: &str| Err(RenderError::InvalidCamera(why.to_string()));
        let finite = self.eye.is_finite() && self.target.is_finite() && self.up.is_finite();
        if !finite || !self.near.is_finite() || !self.far.is_finite() {
            return bad("eye, target, up, near and far must be finite");
        }
        let forward = self.target - self.eye;
        if forward.length() < 1e-6 {
            return bad("eye and target must differ");
        }
        if forward
            .normalize()
            .cross(self.up.normalize_or_zero())
            .length()
            < 1e-3
        {
            return bad("up must not be parallel to the view direction (nor zero)");
        }
        if !(self.near > 0.0 && self.far > self.near) {
            return bad("need 0 < near < far");
        }
        // The ground is drawn without a depth test, which is exact only when seen from above
        // the table plane (see `render::scene`).
        let from_above = match self.projection {
            Projection::Perspective { .. } => self.eye.z > 0.0,
            Projection::Orthographic { .. } => forward.z < 0.0,
        };
        if !from_above {
            return bad("the camera must look at the table from above its plane z = 0");
        }
        match self.projection {
            Projection::Perspective { fov_y } if !(fov_y > 0.0 && fov_y < std::f32::consts::PI) => {
                bad("fov_y must lie in (0, π) radians")
            }
            Projection::Orthographic { half_height }
                if !(half_height > 0.0 && half_height.is_finite()) =>
            {
                bad("half_height must be positive")
            }
            _ => Ok(()),
        }
    }

    /// The unit right, up and forward axes of the camera.
    pub fn axes(&self) -> (Vec3, Vec3, Vec3) {
        let forward = (self.target - self.eye).normalize();
        let right = forward.cross(self.up).normalize();
        let up = right.cross(forward);
        (right, up, forward)
    }

    /// The world-to-clip matrix for an image of the given aspect ratio (width / height); see the
    /// module doc for the formulas.
    pub fn clip_from_world(&self, aspect: f32) -> Mat4 {
        let (r, u, f) = self.axes();
        // Rows of the view matrix: (axis, −axis·eye).
        let view_row = |a: Vec3| Vec4::new(a.x, a.y, a.z, -a.dot(self.eye));
        let (xv, yv, zv) = (view_row(r), view_row(u), view_row(f));
        let rows = match self.projection {
            Projection::Perspective { fov_y } => {
                let k = 1.0 / (fov_y / 2.0).tan();
                [
                    xv * (k / aspect),
                    yv * k,
                    zv - Vec4::new(0.0, 0.0, 0.0, self.near),
                    zv,
                ]
            }
            Projection::Orthographic { half_height } => {
                let depth = self.far - self.near;
                [
                    xv / (half_height * aspect),
                    yv / half_height,
                    (zv - Vec4::new(0.0, 0.0, 0.0, self.near)) / depth,
                    Vec4::new(0.0, 0.0, 0.0, 1.0),
                ]
            }
        };
        Mat4::from_cols(rows[0], rows[1], rows[2], rows[3]).transpose()
    }

    /// Where the world point `p` lands in a `width × height` image, in pixels (x right, y down,
    /// pixel `(i, j)` spans `[i, i+1) × [j, j+1)`), with its depth; `None` if it is behind the
    /// near plane (or beyond the far plane).
    pub fn project(&self, p: Vec3, width: usize, height: usize) -> Option<(Vec2, f32)> {
        let clip = self.clip_from_world(width as f32 / height as f32) * p.extend(1.0);
        if clip.z < 0.0 || clip.z > clip.w {
            return None;
        }
        Some(to_screen(clip, width as f32, height as f32))
    }

    /// Whether a face with outward normal `n` through point `p` can be seen (faces the eye).
    pub fn faces_eye(&self, p: Vec3, n: Vec3) -> bool {
        match self.projection {
            Projection::Perspective { .. } => n.dot(self.eye - p) > 0.0,
            Projection::Orthographic { .. } => n.dot(self.eye - self.target) > 0.0,
        }
    }
}

/// Clip space to screen space: perspective divide, then the viewport transform. Returns the
/// pixel position (x right, y down) and the depth `z / w`.
#[inline]
pub(crate) fn to_screen(clip: Vec4, width: f32, height: f32) -> (Vec2, f32) {
    let inv_w = 1.0 / clip.w;
    let x = (clip.x * inv_w * 0.5 + 0.5) * width;
    let y = (0.5 - clip.y * inv_w * 0.5) * height;
    (Vec2::new(x, y), clip.z * inv_w)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn target_projects_to_image_centre() {
        for cam in [
            Camera::oblique_default(),
            Camera::top_down(&Geometry::default()),
        ] {
            let (px, _) = cam.project(cam.target, 128, 128).unwrap();
            assert!((px - Vec2::splat(64.0)).length() < 1e-3, "{px}");
        }
    }

    #[test]
    fn top_down_maps_x_right_and_y_up() {
        let cam = Camera::top_down(&Geometry::default());
        let (a, _) = cam.project(Vec3::new(10.0, 10.0, 0.0), 128, 128).unwrap();
        let (b, _) = cam.project(Vec3::new(20.0, 20.0, 0.0), 128, 128).unwrap();
        assert!(b.x > a.x && b.y < a.y, "{a} {b}");
    }

    #[test]
    fn perspective_depth_grows_with_distance_and_near_is_clipped() {
        let cam = Camera::oblique_default();
        let (_, d_near) = cam.project(Vec3::new(25.0, 0.0, 0.0), 128, 128).unwrap();
        let (_, d_far) = cam.project(Vec3::new(25.0, 30.0, 0.0), 128, 128).unwrap();
        assert!(0.0 < d_near && d_near < d_far && d_far < 1.0);
        assert!(cam.project(cam.eye - Vec3::Z, 128, 128).is_none());
    }

    #[test]
    fn oblique_sees_the_whole_surface_far_side_smaller() {
        let cam = Camera::oblique_default();
        let corner = |x: f32, y: f32| cam.project(Vec3::new(x, y, 0.0), 128, 128).unwrap().0;
        let (n0, n1, f1, f0) = (
            corner(0.0, 0.0),
            corner(50.0, 0.0),
            corner(50.0, 30.0),
            corner(0.0, 30.0),
        );
        for p in [n0, n1, f1, f0] {
            assert!(
                p.x >= 0.0 && p.x <= 128.0 && p.y >= 0.0 && p.y <= 128.0,
                "{p}"
            );
        }
        let ratio = (n1 - n0).length() / (f1 - f0).length();
        assert!((1.2..1.5).contains(&ratio), "near/far edge ratio {ratio}");
        // The far edge is higher up the image than the near edge.
        assert!(f0.y + f1.y < n0.y + n1.y);
    }

    #[test]
    fn validate_rejects_bad_cameras() {
        assert!(Camera::oblique_default().validate().is_ok());
        let mut c = Camera::oblique_default();
        c.up = c.target - c.eye;
        assert!(c.validate().is_err());
        let mut c = Camera::oblique_default();
        c.projection = Projection::Perspective { fov_y: 4.0 };
        assert!(c.validate().is_err());
        let mut c = Camera::oblique_default();
        c.near = 0.0;
        assert!(c.validate().is_err());
        let mut c = Camera::oblique_default();
        c.eye.z = -1.0;
        assert!(c.validate().is_err());
    }
}
