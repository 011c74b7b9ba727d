//! The renderer: camera and software rasterizer that turn a [`SimState`] into the agent's RGB
//! observation (paper Sec. II-A/B: a 128×128 RGB image from a static camera beside the
//! robot, object blue, obstacles red, target green, the arm and tool visible and able to occlude).
//!
//! Rendering is a pure function of the state, the camera and the image size: no randomness, no
//! time, no dependence on earlier frames or on the thread that renders.
//!
//! One frame, in order:
//! 1. [`scene`]: the state becomes coloured world-space triangles (cm, `+Z` up) in two layers,
//!    the flat ground (table, work surface, target) and the bodies (cubes, tool, arm).
//! 2. Faces turned away from the camera are dropped; each remaining face gets one flat colour:
//!    `albedo · (AMBIENT + DIFFUSE · max(0, n·light))` with one fixed directional light.
//! 3. Vertices go to clip space ([`Camera::clip_from_world`]); triangles crossing the near plane
//!    (or the far plane, or a wide guard band around the image) are clipped.
//! 4. [`raster::rasterize`] fills each triangle. The ground is painted back to front without a
//!    depth test (see [`scene`] for why that is exact); its static part depends only on the
//!    geometry, so it is drawn once into a cached image that each frame starts from. The bodies
//!    then go through the depth test (nearest wins; ties keep the first drawn).
//! 5. With supersampling `s`, steps 3–4 run at `s×` the resolution and each output pixel is the
//!    rounded mean of its `s×s` samples.
//!
//! ```
//! use rearrange::render::{BatchRenderer, Camera, Image, Renderer};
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
//! // One renderer per camera and size; it owns its workspaces.
//! let mut renderer = Renderer::new(Camera::oblique_default(), 128, 128);
//!
//! // An RGB image (HWC bytes), e.g. to look at or save.
//! let mut image = Image::new(128, 128);
//! renderer.render(&state, &mut image);            // allocates nothing
//!
//! // The network's input, CHW f32 in [0, 1]: straight from the state (the fast path), or from
//! // the image; both give the same bits.
//! let mut input = vec![0.0f32; 3 * 128 * 128];
//! renderer.render_chw(&state, &mut input);
//! let mut again = vec![0.0f32; 3 * 128 * 128];
//! image.write_chw_f32(&mut again);
//! assert_eq!(input, again);
//!
//! // A minibatch of states, rendered in parallel on the current rayon pool.
//! let mut batch = BatchRenderer::new(Camera::oblique_default(), 128, 128, 1, 2).unwrap();
//! let states = [&state, &state];
//! let mut inputs = vec![0.0f32; states.len() * batch.frame_len()];
//! batch.render_chw(&states, &mut inputs);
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

use crate::sim::{Geometry, SimState};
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
/// depth buffer, cached ground images, supersampling buffers), allocated once:
/// [`Renderer::render`] and [`Renderer::render_chw`] allocate nothing after the first frame of a
/// given scene size.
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
    /// The static ground (background, table, work surface) at the internal resolution, RGB, and
    /// the geometry it was drawn for.
    ground: Vec<u8>,
    ground_for: Option<Geometry>,
    /// The same ground as CHW floats (only without supersampling; made on the first
    /// [`Renderer::render_chw`]).
    ground_chw: Vec<f32>,
    ground_chw_for: Option<Geometry>,
    /// Internal colour buffer, resolved image and the resolve's row of sums, only used when
    /// `s > 1`.
    colour: Vec<u8>,
    resolved: Image,
    acc: Vec<u16>,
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
        let ss = supersample > 1;
        Ok(Renderer {
            camera,
            width,
            height,
            supersample,
            clip_from_world: camera.clip_from_world(width as f32 / height as f32),
            light: LIGHT_DIR.normalize(),
            faces: Vec::with_capacity(256),
            depth: vec![f32::INFINITY; w * h],
            ground: vec![0; 3 * w * h],
            ground_for: None,
            ground_chw: Vec::new(),
            ground_chw_for: None,
            colour: if ss { vec![0; 3 * w * h] } else { Vec::new() },
            resolved: if ss {
                Image::new(width, height)
            } else {
                Image::new(0, 0)
            },
            acc: if ss { vec![0; 3 * width] } else { Vec::new() },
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
        self.prepare_ground(&state.geometry);
        if self.supersample == 1 {
            out.data.copy_from_slice(&self.ground);
            self.draw_layers(state, &mut Hwc(&mut out.data));
        } else {
            let mut colour = std::mem::take(&mut self.colour);
            colour.copy_from_slice(&self.ground);
            self.draw_layers(state, &mut Hwc(&mut colour));
            resolve(&colour, self.supersample, &mut self.acc, out);
            self.colour = colour;
        }
    }

    /// Renders `state` straight into the network's input layout: `out` holds
    /// `3·width·height` floats, CHW (the red plane, then green, then blue, each row-major), each
    /// byte `v` of the image as `v / 255`. Bit for bit what [`Renderer::render`] followed by
    /// [`Image::write_chw_f32`] gives, but faster, since the pixels are never interleaved.
    ///
    /// # Panics
    /// If `out.len() != 3·width·height`.
    pub fn render_chw(&mut self, state: &SimState, out: &mut [f32]) {
        let n = self.width * self.height;
        assert_eq!(
            out.len(),
            3 * n,
            "render_chw: buffer for {}×{}",
            self.width,
            self.height
        );
        if self.supersample > 1 {
            let mut img = std::mem::replace(&mut self.resolved, Image::new(0, 0));
            self.render(state, &mut img);
            img.write_chw_f32(out);
            self.resolved = img;
            return;
        }
        self.prepare_ground(&state.geometry);
        if self.ground_chw_for != Some(state.geometry) {
            let ground = Image {
                width: self.width,
                height: self.height,
                data: std::mem::take(&mut self.ground),
            };
            self.ground_chw.resize(3 * n, 0.0);
            ground.write_chw_f32(&mut self.ground_chw);
            self.ground = ground.data;
            self.ground_chw_for = Some(state.geometry);
        }
        out.copy_from_slice(&self.ground_chw);
        let (r, rest) = out.split_at_mut(n);
        let (g, b) = rest.split_at_mut(n);
        self.draw_layers(state, &mut Chw { r, g, b });
    }

    fn view(&self) -> View {
        let (w, h) = (
            self.width * self.supersample,
            self.height * self.supersample,
        );
        View {
            camera: self.camera,
            clip_from_world: self.clip_from_world,
            light: self.light,
            w,
            h,
        }
    }

    /// Draws the static ground of `geometry` into the cache, unless it is there already.
    fn prepare_ground(&mut self, geometry: &Geometry) {
        if self.ground_for == Some(*geometry) {
            return;
        }
        for px in self.ground.chunks_exact_mut(3) {
            px.copy_from_slice(&palette::BACKGROUND);
        }
        let mut faces = std::mem::take(&mut self.faces);
        faces.clear();
        scene::ground_faces(geometry, &mut faces);
        let mut ground = std::mem::take(&mut self.ground);
        paint(&self.view(), &faces, &mut Hwc(&mut ground));
        self.ground = ground;
        self.faces = faces;
        self.ground_for = Some(*geometry);
    }

    /// Draws the target and the bodies over a canvas that holds the ground.
    fn draw_layers(&mut self, state: &SimState, canvas: &mut impl Canvas) {
        let mut faces = std::mem::take(&mut self.faces);
        let view = self.view();

        // The target, painted over the surface.
        faces.clear();
        scene::target_faces(state, &mut faces);
        paint(&view, &faces, canvas);

        // Bodies, with the depth test among themselves; they always hide the ground.
        faces.clear();
        scene::body_faces(state, &mut faces);
        self.depth.fill(f32::INFINITY);
        let depth = &mut self.depth;
        let w = view.w;
        view.for_each_triangle(&faces, |tri, rgb| {
            raster::rasterize(tri, w, view.h, |i, j, z| {
                let k = j * w + i;
                if z < depth[k] {
                    depth[k] = z;
                    canvas.put(k, rgb);
                }
            });
        });
        self.faces = faces;
    }
}

/// Where fragments land: an RGB byte image or the three float planes of the network's input.
trait Canvas {
    /// Sets pixel `k` (row-major index) to `rgb`.
    fn put(&mut self, k: usize, rgb: [u8; 3]);
}

/// Row-major interleaved RGB bytes.
struct Hwc<'a>(&'a mut [u8]);

impl Canvas for Hwc<'_> {
    #[inline(always)]
    fn put(&mut self, k: usize, rgb: [u8; 3]) {
        self.0[3 * k..3 * k + 3].copy_from_slice(&rgb);
    }
}

/// Three row-major float planes, each byte `v` stored as `v / 255`.
struct Chw<'a> {
    r: &'a mut [f32],
    g: &'a mut [f32],
    b: &'a mut [f32],
}

impl Canvas for Chw<'_> {
    #[inline(always)]
    fn put(&mut self, k: usize, rgb: [u8; 3]) {
        self.r[k] = image::UNIT[rgb[0] as usize];
        self.g[k] = image::UNIT[rgb[1] as usize];
        self.b[k] = image::UNIT[rgb[2] as usize];
    }
}

/// What turns world-space faces into shaded screen-space triangles for one image size.
struct View {
    camera: Camera,
    clip_from_world: glam::Mat4,
    light: Vec3,
    /// Internal image size, pixels.
    w: usize,
    h: usize,
}

impl View {
    /// Steps 2–3 of the module doc: calls `f(screen_triangle, colour)` for every visible piece
    /// of every face turned towards the camera, in order.
    fn for_each_triangle(&self, faces: &[Face], mut f: impl FnMut([Vec3; 3], [u8; 3])) {
        let (wf, hf) = (self.w as f32, self.h as f32);
        for face in faces {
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
                f(tri, rgb);
            }
        }
    }
}

/// Painter's algorithm: later faces overwrite earlier ones, no depth test.
fn paint(view: &View, faces: &[Face], canvas: &mut impl Canvas) {
    let (w, h) = (view.w, view.h);
    view.for_each_triangle(faces, |tri, rgb| {
        raster::rasterize(tri, w, h, |i, j, _| canvas.put(j * w + i, rgb));
    });
}

/// Flat shading: one colour per face from its normal and the fixed light.
fn shade(face: &Face, light: Vec3) -> [u8; 3] {
    let brightness = AMBIENT + DIFFUSE * face.normal.dot(light).max(0.0);
    // Round to nearest (values are non-negative; `round` would be a library call).
    face.albedo
        .map(|c| (c as f32 * brightness + 0.5).min(255.0) as u8)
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

/// Box filter: each output pixel is the rounded mean of its `s × s` internal samples. `acc` is
/// a workspace of `3·width` sums.
fn resolve(colour: &[u8], s: usize, acc: &mut [u16], out: &mut Image) {
    match s {
        2 => resolve_n::<2>(colour, acc, out),
        3 => resolve_n::<3>(colour, acc, out),
        4 => resolve_n::<4>(colour, acc, out),
        _ => unreachable!("supersampling factor {s} was validated to lie in 2..={MAX_SUPERSAMPLE}"),
    }
}

/// [`resolve`] for a factor known at compile time (so the inner loops unroll). Sums fit in
/// `u16`: at most 4·4·255.
fn resolve_n<const S: usize>(colour: &[u8], acc: &mut [u16], out: &mut Image) {
    let n = (S * S) as u16;
    let row_in = 3 * S * out.width;
    let rows_out = out.data.chunks_exact_mut(3 * out.width);
    for (out_row, block) in rows_out.zip(colour.chunks_exact(S * row_in)) {
        // Sum the block's S rows, S samples at a time, into one sum per output value.
        acc.fill(0);
        for row in block.chunks_exact(row_in) {
            for (a, samples) in acc.chunks_exact_mut(3).zip(row.chunks_exact(3 * S)) {
                for q in samples.chunks_exact(3) {
                    a[0] += q[0] as u16;
                    a[1] += q[1] as u16;
                    a[2] += q[2] as u16;
                }
            }
        }
        for (o, &a) in out_row.iter_mut().zip(acc.iter()) {
            *o = ((a + n / 2) / n) as u8;
        }
    }
}

/// Renders batches of states in parallel into the network's input layout: one [`Renderer`]
/// per worker, made once. Frame `n` of the batch lands in `out[n·3·H·W .. (n+1)·3·H·W]`, CHW, in
/// `[0, 1]` (see [`Renderer::render_chw`]).
///
/// The batch is cut into as many contiguous chunks as there are workers and each worker draws
/// its chunk in order, on the caller's rayon pool. Since each frame is a pure function of its
/// state, the output is the same bits whatever the number of workers or threads.
#[derive(Clone, Debug)]
pub struct BatchRenderer {
    workers: Vec<Renderer>,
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
        Ok(BatchRenderer {
            workers: vec![r; workers.max(1)],
        })
    }

    /// Floats per frame: `3·width·height`.
    pub fn frame_len(&self) -> usize {
        let (w, h) = self.workers[0].size();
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
            .for_each(|((renderer, states), out)| {
                for (state, out) in states.iter().zip(out.chunks_exact_mut(frame)) {
                    renderer.render_chw(state, out);
                }
            });
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::Vec2;

    #[test]
    fn clipping_keeps_inside_and_cuts_at_the_near_plane() {
        let inside = [
            Vec4::new(0.0, 0.0, 0.5, 1.0),
            Vec4::new(0.5, 0.0, 0.5, 1.0),
            Vec4::new(0.0, 0.5, 0.5, 1.0),
        ];
        let mut poly = [Vec4::ZERO; MAX_POLY];
        assert_eq!(clip_triangle(inside, &mut poly), 3);
        assert_eq!(&poly[..3], &inside);

        // One vertex behind the near plane (z < 0): a quad, every vertex on or in front of it.
        let crossing = [Vec4::new(0.0, 0.0, -1.0, 1.0), inside[1], inside[2]];
        let n = clip_triangle(crossing, &mut poly);
        assert_eq!(n, 4);
        assert!(poly[..n].iter().all(|p| p.z >= 0.0 && p.z <= p.w));

        // Entirely behind: nothing.
        let behind = crossing.map(|p| Vec4::new(p.x, p.y, -1.0, 1.0));
        assert_eq!(clip_triangle(behind, &mut poly), 0);
    }

    #[test]
    fn camera_inside_the_scene_sees_the_ground_below_it() {
        // A low camera above the surface looking across it: the surface and the arm reach behind
        // the eye and must be clipped, not projected through it.
        let camera = Camera {
            eye: Vec3::new(25.0, 4.0, 3.0),
            target: Vec3::new(25.0, 30.0, 1.0),
            up: Vec3::Z,
            projection: Projection::Perspective {
                fov_y: 100f32.to_radians(),
            },
            near: 0.5,
            far: 500.0,
        };
        let state = SimState {
            geometry: Default::default(),
            tool: Vec2::new(25.0, 1.0),
            object: crate::sim::Pose::at(25.0, 12.0),
            target: Vec2::new(10.0, 20.0),
            obstacles: vec![],
            distractor: None,
        };
        let mut r = Renderer::new(camera, 64, 64);
        let mut img = Image::new(64, 64);
        r.render(&state, &mut img);
        // Bottom row centre: the work surface just in front of the eye, lit from above.
        let expected = shade(
            &Face {
                v: [Vec3::ZERO; 3],
                normal: Vec3::Z,
                albedo: palette::SURFACE,
            },
            r.light,
        );
        assert_eq!(img.pixel(32, 63), expected);
        // Top row: above the horizon, the background.
        assert_eq!(img.pixel(32, 0), palette::BACKGROUND);
        // The object straight ahead, between the two.
        let (p, _) = camera.project(Vec3::new(25.0, 12.0, 2.0), 64, 64).unwrap();
        let px = img.pixel(p.x as usize, p.y as usize);
        assert!(px[2] > px[0] + 60 && px[2] > px[1] + 60, "{px:?}");
    }
}
