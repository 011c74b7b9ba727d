//! The renderer: camera and software rasterizer that turn a [`SimState`] into the agent's RGB
//! observation (issue 3; paper Sec. II-A/B: a 128×128 RGB image from a static camera beside the
//! robot, object blue, obstacles red, target green, the arm and tool visible and able to occlude).
//!
//! Rendering is a pure function of the state, the camera and the image size: no randomness, no
//! time, no dependence on earlier frames or on the thread that renders.
//!
//! One frame, in order:
//! 1. [`scene::build_faces`]: the state becomes coloured world-space triangles (cm, `+Z` up).
//! 2. Faces turned away from the camera are dropped; each remaining face gets one flat colour:
//!    `albedo · (AMBIENT + DIFFUSE · max(0, n·light))` with one fixed directional light.
//! 3. Vertices go to clip space ([`Camera::clip_from_world`]); triangles crossing the near plane
//!    (or the far plane, or a wide guard band around the image) are clipped.
//! 4. [`raster::rasterize`] fills each triangle with the depth test (nearest wins; ties keep the
//!    first drawn).
//! 5. With supersampling `s`, steps 3–4 run at `s×` the resolution and each output pixel is the
//!    rounded mean of its `s×s` samples.
//!
//! ```
//! use rearrange::render::{Camera, Image, Renderer};
//! use rearrange::sim::{Pose, SimState};
//! use glam::Vec2;
//!
//! let state = SimState {
//!     geometry: Default::default(),
//!     tool: Vec2::new(25.0, 1.0),
//!     object: Pose::at(25.0, 8.0),
//!     target: Vec2::new(25.0, 24.0),
//!     obstacles: vec![Pose::at(18.0, 16.0)],
//!     distractor: None,
//! };
//! let mut renderer = Renderer::new(Camera::oblique_default(), 128, 128);
//! let mut image = Image::new(128, 128);
//! renderer.render(&state, &mut image);           // allocates nothing
//! let mut input = vec![0.0f32; 3 * 128 * 128];
//! image.write_chw_f32(&mut input);                // the network's input, CHW in [0, 1]
//! ```

pub mod camera;
pub mod image;
pub mod raster;
pub mod scene;

use std::path::PathBuf;

use glam::{Vec3, Vec4};
use rayon::prelude::*;

pub use camera::{Camera, Projection};
pub use image::Image;
pub use scene::palette;

use crate::sim::SimState;
use scene::Face;

/// Errors of the renderer.
#[derive(Debug, thiserror::Error)]
pub enum RenderError {
    /// The camera does not define a projection.
    #[error("invalid camera: {0}")]
    InvalidCamera(String),
    /// Image size or supersampling factor out of range.
    #[error("invalid image size: {0}")]
    InvalidSize(String),
    /// A PNG could not be decoded.
    #[error("PNG: {0}")]
    Png(String),
    /// An image file could not be written.
    #[error("cannot write {}", path.display())]
    Write {
        /// The file.
        path: PathBuf,
        /// The cause.
        #[source]
        source: std::io::Error,
    },
}

/// Largest internal image side (output side × supersampling factor), pixels.
pub const MAX_INTERNAL_SIDE: usize = 8192;
/// Largest supersampling factor.
pub const MAX_SUPERSAMPLE: usize = 4;

/// Direction *towards* the light (not normalised): from above, slightly from the near-left, the
/// camera's side, so the faces the camera sees are lit and the top is brightest.
pub const LIGHT_DIR: Vec3 = Vec3::new(-0.3, -0.5, 1.0);
/// Share of the albedo every face gets.
pub const AMBIENT: f32 = 0.5;
/// Share added in proportion to `max(0, n·light)`.
pub const DIFFUSE: f32 = 0.5;

/// Guard band: triangles are clipped to `|x|, |y| ≤ GUARD·w` in clip space (8 times the
/// half-image), which bounds screen coordinates far below [`raster::MAX_COORD`] while almost
/// never cutting a triangle that is on screen.
const GUARD: f32 = 8.0;
/// Clip planes `p` (inside: `p·clip ≥ 0`): near, far, then the guard band.
const PLANES: [Vec4; 6] = [
    Vec4::new(0.0, 0.0, 1.0, 0.0),
    Vec4::new(0.0, 0.0, -1.0, 1.0),
    Vec4::new(1.0, 0.0, 0.0, GUARD),
    Vec4::new(-1.0, 0.0, 0.0, GUARD),
    Vec4::new(0.0, 1.0, 0.0, GUARD),
    Vec4::new(0.0, -1.0, 0.0, GUARD),
];
/// A triangle clipped by 6 planes has at most 9 vertices.
const MAX_POLY: usize = 3 + PLANES.len();

/// Draws states into images with a fixed camera and size. Owns its workspaces (triangle list,
/// depth buffer, supersampled colour buffer), allocated once: [`Renderer::render`] allocates
/// nothing after the first frame of a given scene size.
#[derive(Clone, Debug)]
pub struct Renderer {
    camera: Camera,
    width: usize,
    height: usize,
    supersample: usize,
    clip_from_world: glam::Mat4,
    light: Vec3,
    faces: Vec<Face>,
    /// Depth per internal pixel, `(width·s) × (height·s)`.
    depth: Vec<f32>,
    /// Internal colour buffer, only used when `s > 1` (otherwise we draw straight into the
    /// output image).
    colour: Vec<u8>,
}

impl Renderer {
    /// A renderer of `width × height` images without supersampling.
    ///
    /// # Panics
    /// If the camera is invalid ([`Camera::validate`]) or a side is 0 or above
    /// [`MAX_INTERNAL_SIDE`]; use [`Renderer::try_new`] to get an error instead.
    pub fn new(camera: Camera, width: usize, height: usize) -> Renderer {
        match Renderer::try_new(camera, width, height, 1) {
            Ok(r) => r,
            Err(e) => panic!("Renderer::new: {e}"),
        }
    }

    /// A renderer of `width × height` images, each pixel the mean of `supersample ×
    /// supersample` samples (1 = off; at most [`MAX_SUPERSAMPLE`]).
    pub fn try_new(
        camera: Camera,
        width: usize,
        height: usize,
        supersample: usize,
    ) -> Result<Renderer, RenderError> {
        camera.validate()?;
        if !(1..=MAX_SUPERSAMPLE).contains(&supersample) {
            return Err(RenderError::InvalidSize(format!(
                "supersampling factor {supersample} outside 1..={MAX_SUPERSAMPLE}"
            )));
        }
        let max = MAX_INTERNAL_SIDE / supersample;
        if !(1..=max).contains(&width) || !(1..=max).contains(&height) {
            return Err(RenderError::InvalidSize(format!(
                "{width}×{height} with supersampling {supersample}: each side must lie in 1..={max}"
            )));
        }
        let (w, h) = (width * supersample, height * supersample);
        Ok(Renderer {
            camera,
            width,
            height,
            supersample,
            clip_from_world: camera.clip_from_world(width as f32 / height as f32),
            light: LIGHT_DIR.normalize(),
            faces: Vec::with_capacity(256),
            depth: vec![f32::INFINITY; w * h],
            colour: if supersample > 1 {
                vec![0; 3 * w * h]
            } else {
                Vec::new()
            },
        })
    }

    /// The camera.
    pub fn camera(&self) -> &Camera {
        &self.camera
    }

    /// Output size, `(width, height)`.
    pub fn size(&self) -> (usize, usize) {
        (self.width, self.height)
    }

    /// Supersampling factor (1 = off).
    pub fn supersample(&self) -> usize {
        self.supersample
    }

    /// Renders `state` into `out`, overwriting every pixel. Allocates nothing once the renderer
    /// has seen a scene with as many triangles.
    ///
    /// # Panics
    /// If `out` is not `width × height` with `3·width·height` bytes.
    pub fn render(&mut self, state: &SimState, out: &mut Image) {
        assert!(
            out.width == self.width
                && out.height == self.height
                && out.data.len() == 3 * self.width * self.height,
            "render: output image is {}×{} ({} bytes), renderer makes {}×{}",
            out.width,
            out.height,
            out.data.len(),
            self.width,
            self.height
        );
        scene::build_faces(state, &mut self.faces);
        let (w, h) = (
            self.width * self.supersample,
            self.height * self.supersample,
        );
        let mut colour = std::mem::take(&mut self.colour);
        if self.supersample == 1 {
            self.draw(&mut out.data, w, h);
        } else {
            self.draw(&mut colour, w, h);
            resolve(&colour, self.supersample, out);
        }
        self.colour = colour;
    }

    /// Renders `state` into `scratch` and writes it as the network's input (see
    /// [`Image::write_chw_f32`]) into `out` (`3·width·height` floats).
    pub fn render_chw(&mut self, state: &SimState, scratch: &mut Image, out: &mut [f32]) {
        self.render(state, scratch);
        scratch.write_chw_f32(out);
    }

    /// Steps 2–4 of the module doc into a `w × h` RGB buffer.
    fn draw(&mut self, colour: &mut [u8], w: usize, h: usize) {
        for px in colour.chunks_exact_mut(3) {
            px.copy_from_slice(&palette::BACKGROUND);
        }
        self.depth.fill(f32::INFINITY);
        let depth = &mut self.depth;
        let (wf, hf) = (w as f32, h as f32);
        for face in &self.faces {
            // Back faces are hidden behind the front faces of the same closed body.
            if !self.camera.faces_eye(face.v[0], face.normal) {
                continue;
            }
            let rgb = shade(face, self.light);
            let clip = face.v.map(|p| self.clip_from_world * p.extend(1.0));
            let mut poly = [Vec4::ZERO; MAX_POLY];
            let n = clip_triangle(clip, &mut poly);
            // Fan-triangulate the clipped (convex) polygon.
            for k in 1..n.saturating_sub(1) {
                let tri = [poly[0], poly[k], poly[k + 1]].map(|c| {
                    let (p, z) = camera::to_screen(c, wf, hf);
                    p.extend(z)
                });
                raster::rasterize(tri, w, h, |i, j, z| {
                    let k = j * w + i;
                    if z < depth[k] {
                        depth[k] = z;
                        colour[3 * k..3 * k + 3].copy_from_slice(&rgb);
                    }
                });
            }
        }
    }
}

/// Flat shading: one colour per face from its normal and the fixed light.
fn shade(face: &Face, light: Vec3) -> [u8; 3] {
    let brightness = AMBIENT + DIFFUSE * face.normal.dot(light).max(0.0);
    face.albedo
        .map(|c| (c as f32 * brightness).round().min(255.0) as u8)
}

/// Clips a clip-space triangle against [`PLANES`] (Sutherland–Hodgman) into `out`; returns the
/// number of vertices (0 if nothing is left). A triangle entirely inside is copied unchanged.
fn clip_triangle(tri: [Vec4; 3], out: &mut [Vec4; MAX_POLY]) -> usize {
    out[..3].copy_from_slice(&tri);
    let mut n = 3;
    let inside = |p: Vec4| PLANES.iter().all(|pl| pl.dot(p) >= 0.0);
    if tri.iter().all(|&p| inside(p)) {
        return n;
    }
    let mut tmp = [Vec4::ZERO; MAX_POLY];
    for plane in &PLANES {
        let mut m = 0;
        for k in 0..n {
            let (a, b) = (out[k], out[(k + 1) % n]);
            let (da, db) = (plane.dot(a), plane.dot(b));
            if da >= 0.0 {
                tmp[m] = a;
                m += 1;
            }
            // The crossing point is always computed from the inside vertex towards the outside
            // one, so two triangles sharing a clipped edge get the very same new vertex.
            if (da >= 0.0) != (db >= 0.0) {
                let (p, q, dp, dq) = if da >= 0.0 {
                    (a, b, da, db)
                } else {
                    (b, a, db, da)
                };
                tmp[m] = p + (q - p) * (dp / (dp - dq));
                m += 1;
            }
        }
        out[..m].copy_from_slice(&tmp[..m]);
        n = m;
        if n < 3 {
            return 0;
        }
    }
    n
}

/// Box filter: each output pixel is the rounded mean of its `s × s` internal samples.
fn resolve(colour: &[u8], s: usize, out: &mut Image) {
    let w_in = out.width * s;
    let n = (s * s) as u32;
    for y in 0..out.height {
        for x in 0..out.width {
            let mut sum = [0u32; 3];
            for dy in 0..s {
                let row = (y * s + dy) * w_in + x * s;
                for px in colour[3 * row..3 * (row + s)].chunks_exact(3) {
                    for c in 0..3 {
                        sum[c] += px[c] as u32;
                    }
                }
            }
            let k = 3 * (y * out.width + x);
            for c in 0..3 {
                out.data[k + c] = ((sum[c] + n / 2) / n) as u8;
            }
        }
    }
}

/// Renders batches of states in parallel into the network's input layout: one [`Renderer`]
/// and scratch [`Image`] per worker, made once. Frame `n` of the batch lands in
/// `out[n·3·H·W .. (n+1)·3·H·W]`, CHW, in `[0, 1]`.
///
/// The batch is cut into as many contiguous chunks as there are workers and each worker draws
/// its chunk in order, on the caller's rayon pool. Since each frame is a pure function of its
/// state, the output is the same bits whatever the number of workers or threads.
#[derive(Clone, Debug)]
pub struct BatchRenderer {
    workers: Vec<(Renderer, Image)>,
}

impl BatchRenderer {
    /// `workers` renderers (at least 1) of `width × height` images with the given camera and
    /// supersampling factor. Use `rayon::current_num_threads()` workers to keep every thread of
    /// the pool busy.
    pub fn new(
        camera: Camera,
        width: usize,
        height: usize,
        supersample: usize,
        workers: usize,
    ) -> Result<BatchRenderer, RenderError> {
        let r = Renderer::try_new(camera, width, height, supersample)?;
        let workers = (0..workers.max(1))
            .map(|_| (r.clone(), Image::new(width, height)))
            .collect();
        Ok(BatchRenderer { workers })
    }

    /// Floats per frame: `3·width·height`.
    pub fn frame_len(&self) -> usize {
        let (w, h) = self.workers[0].0.size();
        3 * w * h
    }

    /// Renders `states[n]` into frame `n` of `out` (see the type doc).
    ///
    /// # Panics
    /// If `out.len() != states.len() · frame_len()`.
    pub fn render_chw(&mut self, states: &[&SimState], out: &mut [f32]) {
        let frame = self.frame_len();
        assert_eq!(
            out.len(),
            states.len() * frame,
            "render_chw: {} states",
            states.len()
        );
        if states.is_empty() {
            return;
        }
        let chunk = states.len().div_ceil(self.workers.len());
        self.workers
            .par_iter_mut()
            .zip(states.par_chunks(chunk))
            .zip(out.par_chunks_mut(chunk * frame))
            .for_each(|(((renderer, image), states), out)| {
                for (state, out) in states.iter().zip(out.chunks_exact_mut(frame)) {
                    renderer.render_chw(state, image, out);
                }
            });
    }
}
