//! Triangle rasterization with edge functions, the top-left fill rule and interpolated depth.
//!
//! Screen space: `x` to the right and `y` down, in pixels. Pixel `(i, j)` is the unit square
//! `[i, i+1) × [j, j+1)`; it is *covered* by a triangle when its centre `(i + ½, j + ½)` is inside.
//! `z` is the depth that the depth test compares (smaller is nearer); it is interpolated linearly
//! in screen space, which is exact for the `z/w` depth our cameras produce.
//!
//! The steps, for one triangle:
//! 1. **Snap** the vertices to a fixed-point grid of 1/256 pixel ([`SUBPIXEL_BITS`]). All
//!    coverage decisions are then exact integer arithmetic, so the same edge gives the same answer
//!    in both triangles that share it.
//! 2. **Orient and canonicalise**: make the signed area positive (swap two vertices if needed) and
//!    rotate so the first vertex is the smallest in `(y, x)`. Any permutation of the input then
//!    gives exactly the same triangle, bit for bit (depth included).
//! 3. **Edge functions** `E(p) = A·x + B·y + C`, one per edge, positive inside.
//! 4. **Fill rule (top-left)**: a pixel centre exactly on an edge belongs to the triangle only if
//!    that edge is a *top* edge (horizontal, triangle below it, `y` down) or a *left* edge (the
//!    triangle to its right). Two triangles sharing an edge see it with opposite orientations, so
//!    exactly one of them owns the centres on it: no gaps, no double cover.
//! 5. **Bounding box** of the snapped vertices, clipped to the viewport; only pixels whose centres
//!    lie in it are visited.
//! 6. **Scan**: for each row, find the span of columns where all three edge functions pass (the
//!    fast path solves for it, and only for the two edges the row can cross;
//!    [`rasterize_reference`] tests every pixel of the box), and emit each covered pixel with its
//!    depth.

use glam::Vec3;

/// Fractional bits of the fixed-point screen coordinates: vertices snap to 1/256 pixel.
pub const SUBPIXEL_BITS: u32 = 8;
const ONE: i64 = 1 << SUBPIXEL_BITS;
const HALF: i64 = ONE / 2;

/// Triangles with a coordinate beyond ±2²⁰ pixels (or a non-finite one) are skipped, so that the
/// integer edge functions cannot overflow. The renderer's guard-band clip keeps every triangle it
/// sends far inside this range.
pub const MAX_COORD: f32 = (1 << 20) as f32;

/// One edge function `E(x, y) = a·x + b·y + c` over fixed-point coordinates, with the fill-rule
/// bias folded into `c`: a point is on the inner side iff `E ≥ 0`.
#[derive(Clone, Copy, Debug)]
struct Edge {
    a: i64,
    b: i64,
    c: i64,
    /// `1 / (a·ONE)` (0 if `a == 0`), for the fast path's first guess of a row's span.
    inv_step: f64,
}

impl Edge {
    /// The edge from `p` to `q` of a triangle with positive area (the inside is where the
    /// unbiased `E > 0`).
    fn new(p: (i64, i64), q: (i64, i64)) -> Edge {
        let a = p.1 - q.1;
        let b = q.0 - p.0;
        let c = p.0 * q.1 - p.1 * q.0;
        // Top-left rule. The inside lies along the gradient (a, b). A left edge has the inside to
        // its right (a > 0); a top edge is horizontal with the inside below it (a == 0, b > 0).
        // Centres exactly on any other edge are excluded: `E ≥ 0` becomes `E - 1 ≥ 0`.
        let top_left = a > 0 || (a == 0 && b > 0);
        let inv_step = if a == 0 { 0.0 } else { 1.0 / (a * ONE) as f64 };
        Edge {
            a,
            b,
            c: if top_left { c } else { c - 1 },
            inv_step,
        }
    }

    /// Value at a fixed-point point.
    fn at(&self, x: i64, y: i64) -> i64 {
        self.a * x + self.b * y + self.c
    }
}

/// Everything both scan loops need, computed once per triangle.
struct Setup {
    edges: [Edge; 3],
    /// Fixed-point y of the middle vertex, and the index of the bottom vertex (1 or 2; vertex 0
    /// is the top one). See the fast path for what they are for.
    y_mid: i64,
    bottom: usize,
    /// Inclusive pixel ranges of the bounding box, already clipped to the viewport.
    x0: usize,
    x1: usize,
    y0: usize,
    y1: usize,
    /// Depth plane in pixel units: `z(i, j) = z_row(j) + dzdx · i` with
    /// `z_row(j) = zc + dzdy · j`, where `i`, `j` are the pixel's column and row.
    zc: f32,
    dzdx: f32,
    dzdy: f32,
}

impl Setup {
    /// Depth at the centre of pixel `(i, j)`, from the row's start value. Both scan loops call
    /// exactly this, so they produce identical bits.
    #[inline(always)]
    fn z_row(&self, j: usize) -> f32 {
        self.zc + self.dzdy * j as f32
    }
}

#[inline(always)]
fn z_at(z_row: f32, dzdx: f32, i: usize) -> f32 {
    z_row + dzdx * i as f32
}

/// Snaps, orients, canonicalises and clips one triangle; `None` if nothing can be drawn
/// (degenerate, non-finite, too large, or entirely off-screen).
fn setup(tri: [Vec3; 3], width: usize, height: usize) -> Option<Setup> {
    if width == 0 || height == 0 {
        return None;
    }
    // 1. Snap to the fixed-point grid.
    let mut v = [(0i64, 0i64, 0f32); 3];
    for (k, p) in tri.iter().enumerate() {
        if !(p.x.abs() <= MAX_COORD && p.y.abs() <= MAX_COORD && p.z.is_finite()) {
            return None;
        }
        v[k] = (snap(p.x), snap(p.y), p.z);
    }

    // 2. Positive signed area (in y-down coordinates), then the smallest (y, x) vertex first.
    let area = orient((v[0].0, v[0].1), (v[1].0, v[1].1), (v[2].0, v[2].1));
    if area == 0 {
        return None;
    }
    if area < 0 {
        v.swap(1, 2);
    }
    let first = (0..3).min_by_key(|&k| (v[k].1, v[k].0)).unwrap_or(0);
    v.rotate_left(first);
    let p = [(v[0].0, v[0].1), (v[1].0, v[1].1), (v[2].0, v[2].1)];

    // 3–4. Edge functions with the fill rule; edge k is opposite vertex k.
    let edges = [
        Edge::new(p[1], p[2]),
        Edge::new(p[2], p[0]),
        Edge::new(p[0], p[1]),
    ];

    // 5. Bounding box: pixel i's centre is i·ONE + HALF, so the box holds the i with
    //    min ≤ i·ONE + HALF ≤ max.
    let (min_x, max_x) = (
        p[0].0.min(p[1].0).min(p[2].0),
        p[0].0.max(p[1].0).max(p[2].0),
    );
    let (min_y, max_y) = (
        p[0].1.min(p[1].1).min(p[2].1),
        p[0].1.max(p[1].1).max(p[2].1),
    );
    let lo = |m: i64| (m - HALF + ONE - 1).div_euclid(ONE).max(0);
    let hi = |m: i64, n: usize| (m - HALF).div_euclid(ONE).min(n as i64 - 1);
    let (x0, x1) = (lo(min_x), hi(max_x, width));
    let (y0, y1) = (lo(min_y), hi(max_y, height));
    if x0 > x1 || y0 > y1 {
        return None;
    }

    // Depth plane from the snapped positions (in pixels) and the three depths.
    let f = |c: i64| c as f64 / ONE as f64;
    let (px, py) = (
        [f(p[0].0), f(p[1].0), f(p[2].0)],
        [f(p[0].1), f(p[1].1), f(p[2].1)],
    );
    let z = [v[0].2 as f64, v[1].2 as f64, v[2].2 as f64];
    let det = area.unsigned_abs() as f64 / (ONE * ONE) as f64;
    let (x10, y10, z10) = (px[1] - px[0], py[1] - py[0], z[1] - z[0]);
    let (x20, y20, z20) = (px[2] - px[0], py[2] - py[0], z[2] - z[0]);
    let dzdx = (z10 * y20 - z20 * y10) / det;
    let dzdy = (x10 * z20 - x20 * z10) / det;
    // z at the centre (0.5, 0.5) of pixel (0, 0).
    let zc = z[0] + dzdx * (0.5 - px[0]) + dzdy * (0.5 - py[0]);

    let bottom = if p[2].1 >= p[1].1 { 2 } else { 1 };
    Some(Setup {
        edges,
        y_mid: p[3 - bottom].1,
        bottom,
        x0: x0 as usize,
        x1: x1 as usize,
        y0: y0 as usize,
        y1: y1 as usize,
        zc: zc as f32,
        dzdx: dzdx as f32,
        dzdy: dzdy as f32,
    })
}

/// Rounds to the nearest 1/256 pixel. Written as a truncation of a positive number (`round` is
/// a library call on baseline x86-64); exact for |c| ≤ MAX_COORD.
fn snap(c: f32) -> i64 {
    const OFFSET: f64 = (1u64 << 40) as f64;
    (c as f64 * ONE as f64 + 0.5 + OFFSET) as i64 - (1i64 << 40)
}

/// Twice the signed area of `(a, b, c)`; positive when `c` is on the inner side of `a → b`.
fn orient(a: (i64, i64), b: (i64, i64), c: (i64, i64)) -> i64 {
    (b.0 - a.0) * (c.1 - a.1) - (b.1 - a.1) * (c.0 - a.0)
}

/// Rasterizes one triangle into a `width × height` viewport, calling `frag(i, j, z)` for every
/// covered pixel (column `i`, row `j`, interpolated depth `z`), row by row, left to right.
///
/// Vertices are in screen space (x right, y down, pixels; see the module doc). Vertex order and
/// winding do not matter. This is the fast path: per row it solves for the covered span instead
/// of testing each pixel; it emits exactly what [`rasterize_reference`] emits.
#[inline]
pub fn rasterize(
    tri: [Vec3; 3],
    width: usize,
    height: usize,
    mut frag: impl FnMut(usize, usize, f32),
) {
    let Some(s) = setup(tri, width, height) else {
        return;
    };
    for j in s.y0..=s.y1 {
        let cy = j as i64 * ONE + HALF;
        // Column range [lo, hi] where every edge passes, starting from the bounding box.
        let (mut lo, mut hi) = (s.x0 as i64, s.x1 as i64);
        // Above the middle vertex the row crosses only the two edges from the top vertex: the
        // edge opposite it passes strictly (E ≥ 1) wherever those two pass, so it needs no test.
        // Below the middle vertex, likewise for the edge opposite the bottom vertex.
        let skip = match cy.cmp(&s.y_mid) {
            std::cmp::Ordering::Less => 0,
            std::cmp::Ordering::Greater => s.bottom,
            std::cmp::Ordering::Equal => 3,
        };
        for (k, e) in s.edges.iter().enumerate() {
            if k == skip {
                continue;
            }
            // E(i) = e0 + step·i, with e0 the value at column 0's centre.
            let e0 = e.a * HALF + e.b * cy + e.c;
            let step = e.a * ONE;
            if step == 0 {
                if e0 < 0 {
                    hi = lo - 1;
                }
                continue;
            }
            // First guess of the boundary column in floating point (truncated: `ceil` is a
            // library call on baseline x86-64), then exact integer corrections, so the result
            // is the same as testing every pixel.
            let pass = |i: i64| e0 + step * i >= 0;
            let guess = ((-(e0 as f64) * e.inv_step) as i64).clamp(lo - 1, hi + 1);
            if step > 0 {
                // Passing columns are i ≥ boundary: find the smallest passing one.
                let mut b = guess;
                while b > lo && pass(b - 1) {
                    b -= 1;
                }
                while b <= hi && !pass(b) {
                    b += 1;
                }
                lo = lo.max(b);
            } else {
                // Passing columns are i ≤ boundary: find the largest passing one.
                let mut b = guess;
                while b < hi && pass(b + 1) {
                    b += 1;
                }
                while b >= lo && !pass(b) {
                    b -= 1;
                }
                hi = hi.min(b);
            }
        }
        if lo > hi {
            continue;
        }
        let z_row = s.z_row(j);
        for i in lo as usize..=hi as usize {
            frag(i, j, z_at(z_row, s.dzdx, i));
        }
    }
}

/// The naive reference for [`rasterize`]: tests the three edge functions at every pixel centre of
/// the bounding box. Same output, in the same order; kept for the tests that compare the two.
pub fn rasterize_reference(
    tri: [Vec3; 3],
    width: usize,
    height: usize,
    mut frag: impl FnMut(usize, usize, f32),
) {
    let Some(s) = setup(tri, width, height) else {
        return;
    };
    for j in s.y0..=s.y1 {
        let cy = j as i64 * ONE + HALF;
        let z_row = s.z_row(j);
        for i in s.x0..=s.x1 {
            let cx = i as i64 * ONE + HALF;
            if s.edges.iter().all(|e| e.at(cx, cy) >= 0) {
                frag(i, j, z_at(z_row, s.dzdx, i));
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn pixels(tri: [Vec3; 3], w: usize, h: usize) -> Vec<(usize, usize)> {
        let mut out = Vec::new();
        rasterize(tri, w, h, |i, j, _| out.push((i, j)));
        out
    }

    #[test]
    fn unit_square_split_covers_each_pixel_once() {
        // A 4×4 pixel square split along its diagonal: 16 pixels, none twice.
        let (a, b, c, d) = (
            Vec3::new(0.0, 0.0, 0.0),
            Vec3::new(4.0, 0.0, 0.0),
            Vec3::new(4.0, 4.0, 0.0),
            Vec3::new(0.0, 4.0, 0.0),
        );
        let mut all = pixels([a, b, c], 8, 8);
        all.extend(pixels([a, c, d], 8, 8));
        all.sort();
        let n = all.len();
        all.dedup();
        assert_eq!(n, 16);
        assert_eq!(all.len(), 16);
    }

    #[test]
    fn centre_on_edge_follows_top_left_rule() {
        // Square [1, 3]²: centres 1.5 and 2.5 inside; nothing lies on an edge. Now shift it so its
        // edges pass through centres: [0.5, 2.5]² covers centres 0.5, 1.5 on the top/left edges
        // but not 2.5 on the bottom/right ones.
        let sq = |x0: f32, x1: f32| {
            let (a, b, c, d) = (
                Vec3::new(x0, x0, 0.0),
                Vec3::new(x1, x0, 0.0),
                Vec3::new(x1, x1, 0.0),
                Vec3::new(x0, x1, 0.0),
            );
            let mut p = pixels([a, b, c], 8, 8);
            p.extend(pixels([a, c, d], 8, 8));
            p.sort();
            p
        };
        assert_eq!(sq(0.5, 2.5), vec![(0, 0), (0, 1), (1, 0), (1, 1)]);
    }

    #[test]
    fn depth_is_interpolated_at_pixel_centres() {
        // z = x along the triangle: the pixel (i, j) gets z = i + 0.5.
        let tri = [
            Vec3::new(0.0, 0.0, 0.0),
            Vec3::new(8.0, 0.0, 8.0),
            Vec3::new(0.0, 8.0, 0.0),
        ];
        rasterize(tri, 8, 8, |i, _, z| {
            assert!((z - (i as f32 + 0.5)).abs() < 1e-5, "{i} {z}")
        });
    }
}
