//! Contract: rendering is a pure function of (state, camera, size, supersampling).
//! - The same state renders to identical bytes twice, with a fresh renderer or one that drew
//!   other scenes (other geometry) before.
//! - `Renderer::render_chw` gives bit for bit `render` followed by `Image::write_chw_f32`.
//! - `BatchRenderer` gives the same bits as rendering frame by frame, with 1 worker on a 1-thread
//!   rayon pool and with 2 workers on a 2-thread pool.

use crate::render_common;

use glam::Vec2;
use rearrange::render::{BatchRenderer, Camera, Image, Renderer};
use rearrange::sim::{Geometry, Pose, SimState};
use render_common::{canonical, cluttered};

/// A spread of states: the canonical ones plus variations of every field, one with a different
/// geometry.
fn states() -> Vec<SimState> {
    let mut out = vec![canonical(), cluttered()];
    for k in 0..14 {
        let mut s = if k % 2 == 0 { canonical() } else { cluttered() };
        let t = k as f32;
        s.tool += Vec2::new(t * 1.3 - 8.0, t * 0.9);
        s.object.pos += Vec2::new(-t * 0.7, t * 0.5);
        s.object.yaw += t * 0.21;
        s.target += Vec2::new(t * 0.4 - 3.0, -t * 0.3);
        s.obstacles.push(Pose {
            pos: Vec2::new(5.0 + 3.0 * t, 27.0 - t),
            yaw: t,
        });
        if k == 5 {
            s.geometry = Geometry {
                surface: Vec2::new(40.0, 32.0),
                cube_size: 3.0,
                ..Default::default()
            };
        }
        out.push(s);
    }
    out
}

fn cameras(g: &Geometry) -> [Camera; 2] {
    [Camera::oblique_default(), Camera::top_down(g)]
}

#[test]
fn same_state_same_bytes() {
    let states = states();
    for camera in cameras(&Geometry::default()) {
        for ss in [1, 2] {
            let mut reused = Renderer::try_new(camera, 96, 80, ss).unwrap();
            let mut first = Vec::new();
            for s in &states {
                let mut img = Image::new(96, 80);
                reused.render(s, &mut img);
                first.push(img);
            }
            // Again in reverse order with the same renderer, and with a fresh renderer each.
            for (s, expected) in states.iter().zip(&first).rev() {
                let mut img = Image::new(96, 80);
                reused.render(s, &mut img);
                assert!(img == *expected, "reused renderer, ss {ss}");
                let mut fresh = Renderer::try_new(camera, 96, 80, ss).unwrap();
                let mut img = Image::new(96, 80);
                fresh.render(s, &mut img);
                assert!(img == *expected, "fresh renderer, ss {ss}");
            }
            // Different states do give different pictures (the check above is not vacuous).
            assert!(first.windows(2).all(|w| w[0] != w[1]));
        }
    }
}

#[test]
fn chw_equals_image_then_conversion() {
    for camera in cameras(&Geometry::default()) {
        for ss in [1, 2] {
            let mut a = Renderer::try_new(camera, 64, 48, ss).unwrap();
            let mut b = Renderer::try_new(camera, 64, 48, ss).unwrap();
            let mut img = Image::new(64, 48);
            let (mut direct, mut via) = (vec![0.0f32; 3 * 64 * 48], vec![0.0f32; 3 * 64 * 48]);
            for s in &states() {
                a.render_chw(s, &mut direct);
                b.render(s, &mut img);
                img.write_chw_f32(&mut via);
                let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
                assert_eq!(bits(&direct), bits(&via), "ss {ss}");
                assert!(direct.iter().all(|v| (0.0..=1.0).contains(v)));
            }
        }
    }
}

#[test]
fn batch_is_thread_count_independent() {
    let states = states();
    let refs: Vec<&SimState> = states.iter().collect();
    let camera = Camera::oblique_default();
    let frame = 3 * 128 * 128;

    // Frame by frame, no rayon.
    let mut r = Renderer::new(camera, 128, 128);
    let mut sequential = vec![0.0f32; refs.len() * frame];
    for (s, out) in refs.iter().zip(sequential.chunks_exact_mut(frame)) {
        r.render_chw(s, out);
    }

    for threads in [1, 2] {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        let mut batch = BatchRenderer::new(camera, 128, 128, 1, threads).unwrap();
        let mut out = vec![f32::NAN; refs.len() * frame];
        pool.install(|| batch.render_chw(&refs, &mut out));
        assert!(
            out.iter()
                .zip(&sequential)
                .all(|(a, b)| a.to_bits() == b.to_bits()),
            "{threads} threads"
        );
        // An odd-sized batch, so the two workers get unequal chunks.
        let mut out = vec![f32::NAN; 7 * frame];
        pool.install(|| batch.render_chw(&refs[..7], &mut out));
        assert!(
            out.iter()
                .zip(&sequential[..7 * frame])
                .all(|(a, b)| a.to_bits() == b.to_bits())
        );
    }
}
