//! Contract of `render::raster` (properties, after tinyrenderer's lessons):
//! - any permutation of a triangle's vertices gives the same pixels and the same depths;
//! - two triangles sharing an edge cover every pixel of their union exactly once (top-left rule:
//!   no gaps, no double cover);
//! - the covered area matches the analytic area within a perimeter-sized bound;
//! - nothing is drawn outside the triangle's bounding box or the viewport;
//! - the fast span rasterizer emits exactly what the naive per-pixel reference emits;
//! - depth is the plane through the three vertices, evaluated at pixel centres.
//!
//! Vertices are mostly generated on the rasterizer's 1/256-pixel grid, so the tests can decide
//! "inside" exactly with their own integer arithmetic.

use glam::Vec3;
use proptest::prelude::*;
use rearrange::render::raster::{SUBPIXEL_BITS, rasterize, rasterize_reference};

const W: usize = 40;
const H: usize = 33;
const ONE: i64 = 1 << SUBPIXEL_BITS;

/// A point on the 1/256 grid, `margin` pixels around the viewport allowed. Half of them are on
/// the half-pixel grid (pixel corners and centres), so that edges often pass exactly through
/// pixel centres and the fill rule is exercised.
fn grid_point(margin: i64) -> impl Strategy<Value = (i64, i64)> {
    let (w, h) = (W as i64 * 2, H as i64 * 2);
    let half = (-margin * 2..w + margin * 2, -margin * 2..h + margin * 2)
        .prop_map(|(x, y)| (x * ONE / 2, y * ONE / 2));
    let (w, h) = (W as i64 * ONE, H as i64 * ONE);
    let fine = (
        -margin * ONE..w + margin * ONE,
        -margin * ONE..h + margin * ONE,
    );
    prop_oneof![half, fine]
}

fn to_vec((x, y): (i64, i64), z: f32) -> Vec3 {
    Vec3::new(x as f32 / ONE as f32, y as f32 / ONE as f32, z)
}

/// Twice the signed area of (a, b, c) in grid units (same sign convention as the rasterizer's
/// orientation; only the sign's consistency matters here).
fn orient(a: (i64, i64), b: (i64, i64), c: (i64, i64)) -> i64 {
    (b.0 - a.0) * (c.1 - a.1) - (b.1 - a.1) * (c.0 - a.0)
}

/// Pixel centre of (i, j) on the grid.
fn centre(i: usize, j: usize) -> (i64, i64) {
    (i as i64 * ONE + ONE / 2, j as i64 * ONE + ONE / 2)
}

/// Whether `p` lies strictly inside the triangle (on no edge).
fn strictly_inside(t: [(i64, i64); 3], p: (i64, i64)) -> bool {
    let s = orient(t[0], t[1], t[2]).signum();
    s != 0
        && orient(t[0], t[1], p).signum() == s
        && orient(t[1], t[2], p).signum() == s
        && orient(t[2], t[0], p).signum() == s
}

fn fragments(tri: [Vec3; 3]) -> Vec<(usize, usize, u32)> {
    let mut out = Vec::new();
    rasterize(tri, W, H, |i, j, z| out.push((i, j, z.to_bits())));
    out
}

fn coverage(tris: &[[Vec3; 3]]) -> Vec<u32> {
    let mut count = vec![0u32; W * H];
    for &t in tris {
        rasterize(t, W, H, |i, j, _| count[j * W + i] += 1);
    }
    count
}

proptest! {
    #[test]
    fn vertex_order_does_not_matter(
        a in grid_point(6), b in grid_point(6), c in grid_point(6),
        za in 0.0f32..1.0, zb in 0.0f32..1.0, zc in 0.0f32..1.0,
    ) {
        let (va, vb, vc) = (to_vec(a, za), to_vec(b, zb), to_vec(c, zc));
        let reference = fragments([va, vb, vc]);
        for perm in [[va, vc, vb], [vb, va, vc], [vb, vc, va], [vc, va, vb], [vc, vb, va]] {
            prop_assert_eq!(&fragments(perm), &reference);
        }
    }

    #[test]
    fn shared_edge_covers_union_exactly_once(
        a in grid_point(4), b in grid_point(4), c in grid_point(4), d in grid_point(4),
    ) {
        // c and d strictly on opposite sides of the line ab: if d is on c's side, mirror it
        // through the midpoint of ab (which flips the side and stays on the grid).
        let (sc, sd) = (orient(a, b, c).signum(), orient(a, b, d).signum());
        prop_assume!(sc != 0 && sd != 0);
        let d = if sd == sc { (a.0 + b.0 - d.0, a.1 + b.1 - d.1) } else { d };
        prop_assert!(orient(a, b, d).signum() == -sc);
        let count = coverage(&[
            [to_vec(a, 0.0), to_vec(b, 0.0), to_vec(c, 0.0)],
            [to_vec(b, 0.0), to_vec(a, 0.0), to_vec(d, 0.0)],
        ]);
        for j in 0..H {
            for i in 0..W {
                let n = count[j * W + i];
                prop_assert!(n <= 1, "pixel ({i}, {j}) covered {n} times");
                let p = centre(i, j);
                // On the open segment ab: collinear and strictly between a and b.
                let on_ab = orient(a, b, p) == 0
                    && (p.0 - a.0) * (b.0 - a.0) + (p.1 - a.1) * (b.1 - a.1) > 0
                    && (p.0 - b.0) * (a.0 - b.0) + (p.1 - b.1) * (a.1 - b.1) > 0;
                if strictly_inside([a, b, c], p) || strictly_inside([a, b, d], p) || on_ab {
                    prop_assert_eq!(n, 1, "pixel ({}, {}) inside the union but covered {} times", i, j, n);
                }
            }
        }
    }

    #[test]
    fn covered_area_matches_analytic_area(
        a in grid_point(-1), b in grid_point(-1), c in grid_point(-1),
    ) {
        // Entirely inside the viewport (margin −1: at least a pixel from the border).
        let count = coverage(&[[to_vec(a, 0.0), to_vec(b, 0.0), to_vec(c, 0.0)]]);
        let covered: u32 = count.iter().sum();
        let area = orient(a, b, c).abs() as f64 / 2.0 / (ONE * ONE) as f64;
        let len = |p: (i64, i64), q: (i64, i64)| {
            (((p.0 - q.0) as f64).powi(2) + ((p.1 - q.1) as f64).powi(2)).sqrt() / ONE as f64
        };
        let perimeter = len(a, b) + len(b, c) + len(c, a);
        // Every pixel whose square differs from the triangle lies within √2/2 of its boundary:
        // a band of area at most √2·perimeter + π/2.
        let bound = std::f64::consts::SQRT_2 * perimeter + std::f64::consts::FRAC_PI_2;
        prop_assert!(
            (covered as f64 - area).abs() <= bound,
            "covered {covered} px, area {area:.2} px², bound {bound:.2}"
        );
    }

    #[test]
    fn nothing_outside_bounding_box_or_viewport(
        a in grid_point(30), b in grid_point(30), c in grid_point(30),
    ) {
        let (xs, ys) = ([a.0, b.0, c.0], [a.1, b.1, c.1]);
        let (x0, x1) = (*xs.iter().min().unwrap(), *xs.iter().max().unwrap());
        let (y0, y1) = (*ys.iter().min().unwrap(), *ys.iter().max().unwrap());
        rasterize([to_vec(a, 0.0), to_vec(b, 0.0), to_vec(c, 0.0)], W, H, |i, j, _| {
            assert!(i < W && j < H, "pixel ({i}, {j}) outside the viewport");
            let p = centre(i, j);
            assert!(x0 <= p.0 && p.0 <= x1 && y0 <= p.1 && p.1 <= y1, "pixel ({i}, {j}) outside the box");
        });
        // And every pixel strictly inside is drawn.
        let drawn = coverage(&[[to_vec(a, 0.0), to_vec(b, 0.0), to_vec(c, 0.0)]]);
        for j in 0..H {
            for i in 0..W {
                if strictly_inside([a, b, c], centre(i, j)) {
                    prop_assert_eq!(drawn[j * W + i], 1);
                }
            }
        }
    }

    #[test]
    fn fast_path_equals_reference(
        p in proptest::array::uniform3((-80.0f32..120.0, -80.0f32..120.0, -1.0f32..2.0)),
        thin in any::<bool>(),
    ) {
        // Arbitrary (off-grid) vertices, far off-screen ones included; `thin` squeezes the
        // triangle into a sliver, where span boundaries are the most delicate.
        let mut tri = p.map(|(x, y, z)| Vec3::new(x, y, z));
        if thin {
            tri[2] = tri[0] + (tri[1] - tri[0]) * 0.37 + Vec3::new(0.02, -0.03, 0.0);
        }
        let mut fast = Vec::new();
        rasterize(tri, W, H, |i, j, z| fast.push((i, j, z.to_bits())));
        let mut reference = Vec::new();
        rasterize_reference(tri, W, H, |i, j, z| reference.push((i, j, z.to_bits())));
        prop_assert_eq!(fast, reference);
    }

    #[test]
    fn depth_is_the_plane_through_the_vertices(
        a in grid_point(0), b in grid_point(0), c in grid_point(0),
        za in 0.0f32..1.0, zb in 0.0f32..1.0, zc in 0.0f32..1.0,
    ) {
        let area = orient(a, b, c) as f64;
        prop_assume!(area.abs() >= (ONE * ONE) as f64);
        rasterize([to_vec(a, za), to_vec(b, zb), to_vec(c, zc)], W, H, |i, j, z| {
            // Barycentric weights of the pixel centre, in f64.
            let p = centre(i, j);
            let la = orient(b, c, p) as f64 / area;
            let lb = orient(c, a, p) as f64 / area;
            let lc = orient(a, b, p) as f64 / area;
            let expected = la * za as f64 + lb * zb as f64 + lc * zc as f64;
            assert!((z as f64 - expected).abs() < 1e-4, "({i}, {j}): z {z}, expected {expected}");
        });
    }
}

#[test]
fn degenerate_and_non_finite_triangles_draw_nothing() {
    let p = Vec3::new(3.0, 4.0, 0.0);
    let q = Vec3::new(9.0, 12.0, 0.0);
    let tris = [
        [p, p, p],
        [p, q, (p + q) / 2.0],
        [p, q, Vec3::new(f32::NAN, 0.0, 0.0)],
        [p, q, Vec3::new(f32::INFINITY, 0.0, 0.0)],
        [p, q, Vec3::new(1e30, 5.0, 0.0)],
    ];
    for t in tris {
        let mut n = 0;
        rasterize(t, W, H, |_, _, _| n += 1);
        assert_eq!(n, 0, "{t:?}");
    }
}

#[test]
fn full_viewport_quad_covers_every_pixel_once() {
    // A quad larger than the viewport, split along a diagonal: every pixel exactly once.
    let (a, b, c, d) = (
        Vec3::new(-5.5, -3.25, 0.0),
        Vec3::new(W as f32 + 7.0, -3.25, 0.0),
        Vec3::new(W as f32 + 7.0, H as f32 + 2.5, 0.0),
        Vec3::new(-5.5, H as f32 + 2.5, 0.0),
    );
    assert!(coverage(&[[a, b, c], [a, c, d]]).iter().all(|&n| n == 1));
}
