//! Contract: what the agent sees means what the state says (paper Sec. II-A).
//! - The object's pixels are blue-dominant, the obstacles' red, the target's green, the
//!   distractor's yellow, after shading; and no other pixel passes for one of these colours.
//! - Shading distinguishes a cube's top from its sides.
//! - Moving the object in the state moves its blob in the image in the expected direction.
//! - The arm occludes: a cube placed behind the arm, as seen from the default camera, shows the
//!   arm where the arm is in front of it, and shows itself once the arm moves away.
//!
//! "A body's pixels" are found without looking at colours: they are the pixels that change when
//! that body is removed from the state (moved far off the table).

use crate::render_common;

use glam::{Vec2, Vec3};
use rearrange::render::scene::{ARM_BASE, CUBE_HEIGHT, TOOL_HEIGHT};
use rearrange::render::{Camera, Image, Renderer};
use rearrange::sim::{Pose, SimState};
use render_common::{Class, canonical, centroid, classify, cluttered, diff};

const SIZE: usize = 128;
const GONE: Vec2 = Vec2::new(1.0e4, 1.0e4);

fn render_with(camera: Camera, state: &SimState) -> Image {
    let mut r = Renderer::new(camera, SIZE, SIZE);
    let mut img = Image::new(SIZE, SIZE);
    r.render(state, &mut img);
    img
}

fn render(state: &SimState) -> Image {
    render_with(Camera::oblique_default(), state)
}

/// Visible pixels of the object in `state`.
fn object_pixels(camera: Camera, state: &SimState) -> Vec<(usize, usize)> {
    let mut without = state.clone();
    without.object.pos = GONE;
    diff(&render_with(camera, state), &render_with(camera, &without))
}

/// The pixels of each body kind: (object, obstacles, target, distractor).
fn masks(state: &SimState) -> [Vec<(usize, usize)>; 4] {
    let full = render(state);
    let mut no_obstacles = state.clone();
    no_obstacles.obstacles.clear();
    let mut no_target = state.clone();
    no_target.target = GONE;
    let mut no_distractor = state.clone();
    no_distractor.distractor = None;
    [
        object_pixels(Camera::oblique_default(), state),
        diff(&full, &render(&no_obstacles)),
        diff(&full, &render(&no_target)),
        diff(&full, &render(&no_distractor)),
    ]
}

#[test]
fn bodies_have_classifiable_colours() {
    for state in [canonical(), cluttered()] {
        let full = render(&state);
        let masks = masks(&state);
        let kinds = [Class::Blue, Class::Red, Class::Green, Class::Yellow];
        for (mask, kind) in masks.iter().zip(kinds) {
            if kind == Class::Yellow && state.distractor.is_none() {
                assert!(mask.is_empty());
                continue;
            }
            assert!(
                mask.len() >= 20,
                "{kind:?}: only {} visible pixels",
                mask.len()
            );
            for &(x, y) in mask {
                let px = full.pixel(x, y);
                assert_eq!(classify(px), kind, "pixel ({x}, {y}) = {px:?}");
            }
        }
        // Conversely, no other pixel (table, surface, tool, arm, background) looks like a body.
        for y in 0..SIZE {
            for x in 0..SIZE {
                let class = classify(full.pixel(x, y));
                if let Some(k) = kinds.iter().position(|&k| k == class) {
                    assert!(
                        masks[k].contains(&(x, y)),
                        "({x}, {y}) looks {class:?} but is not"
                    );
                }
            }
        }
    }
}

#[test]
fn cube_top_and_sides_are_shaded_differently() {
    let state = canonical();
    let full = render(&state);
    let mask = object_pixels(Camera::oblique_default(), &state);
    let mut colours: Vec<[u8; 3]> = mask.iter().map(|&(x, y)| full.pixel(x, y)).collect();
    colours.sort();
    colours.dedup();
    // The top and at least one side are visible, each one flat colour.
    assert!((2..=3).contains(&colours.len()), "{colours:?}");
    let brightness = |c: &[u8; 3]| c.iter().map(|&v| v as f32).sum::<f32>();
    let max = colours.iter().map(brightness).fold(0.0, f32::max);
    let min = colours.iter().map(brightness).fold(f32::MAX, f32::min);
    assert!(max >= 1.15 * min, "faces too alike: {colours:?}");

    // The top is the brightest face: the pixel where the top's centre projects has `max`.
    let cam = Camera::oblique_default();
    let (p, _) = cam
        .project(state.object.pos.extend(CUBE_HEIGHT), SIZE, SIZE)
        .unwrap();
    assert_eq!(brightness(&full.pixel(p.x as usize, p.y as usize)), max);
}

#[test]
fn moving_the_object_moves_its_blob() {
    let base = canonical();
    let moved = |dx: f32, dy: f32| {
        let mut s = base.clone();
        s.object.pos += Vec2::new(dx, dy);
        s
    };
    // Oblique camera: +X goes right, +Y (away from the robot) goes up the image and shrinks.
    let cam = Camera::oblique_default();
    let at = object_pixels(cam, &base);
    let right = object_pixels(cam, &moved(6.0, 0.0));
    let left = object_pixels(cam, &moved(-6.0, 0.0));
    let away = object_pixels(cam, &moved(0.0, 8.0));
    let (c, r, l, a) = (
        centroid(&at),
        centroid(&right),
        centroid(&left),
        centroid(&away),
    );
    assert!(r.x > c.x + 4.0 && l.x < c.x - 4.0, "x: {l} {c} {r}");
    assert!(a.y < c.y - 4.0, "away: {c} → {a}");
    assert!(
        away.len() < at.len(),
        "farther cube should look smaller: {} vs {}",
        away.len(),
        at.len()
    );

    // Top-down camera: +X right, +Y up, at a fixed scale. The whole surface (50 cm) and a
    // margin fit in 128 px, so the scale lies between 1.5 and 2.56 px/cm.
    let cam = Camera::top_down(&base.geometry);
    let scale = {
        let (p0, _) = cam.project(Vec3::ZERO, SIZE, SIZE).unwrap();
        let (p1, _) = cam.project(Vec3::X, SIZE, SIZE).unwrap();
        (p1 - p0).length()
    };
    assert!((1.5..2.56).contains(&scale), "{scale} px/cm");
    let c = centroid(&object_pixels(cam, &base));
    let r = centroid(&object_pixels(cam, &moved(6.0, 0.0)));
    let u = centroid(&object_pixels(cam, &moved(0.0, 8.0)));
    assert!(
        ((r - c) - Vec2::new(6.0 * scale, 0.0)).length() < 1.0,
        "{c} → {r}, {scale} px/cm"
    );
    assert!(
        ((u - c) - Vec2::new(0.0, -8.0 * scale)).length() < 1.0,
        "{c} → {u}, {scale} px/cm"
    );
}

#[test]
fn arm_occludes_a_cube_behind_it() {
    let cam = Camera::oblique_default();
    let mut state = canonical();
    state.obstacles.clear();
    state.tool = Vec2::new(20.0, 12.0);

    // A point a third of the way up the arm, and the cube position behind it on the same line
    // of sight, at the cube's mid-height.
    let tool_top = state.tool.extend(TOOL_HEIGHT);
    let on_arm = tool_top + (ARM_BASE - tool_top) * 0.3;
    let ray = on_arm - cam.eye;
    let s = (CUBE_HEIGHT / 2.0 - cam.eye.z) / ray.z;
    let behind = cam.eye + ray * s;
    state.object = Pose::at(behind.x, behind.y);
    assert!(
        (0.0..50.0).contains(&behind.x) && (0.0..30.0).contains(&behind.y),
        "set-up: cube at {behind} should be on the surface"
    );
    let (p, _) = cam.project(on_arm, SIZE, SIZE).unwrap();
    let (px, py) = (p.x as usize, p.y as usize);

    // With the arm in front, the pixel shows the arm (dark neutral grey), not the cube.
    let occluded = render(&state);
    let seen = occluded.pixel(px, py);
    assert_eq!(
        classify(seen),
        Class::Dark,
        "pixel ({px}, {py}) = {seen:?} should show the arm"
    );

    // Move the tool (and with it the arm) away: the same pixel shows the blue cube.
    let mut clear = state.clone();
    clear.tool = Vec2::new(45.0, 2.0);
    let visible = render(&clear);
    let seen = visible.pixel(px, py);
    assert_eq!(
        classify(seen),
        Class::Blue,
        "pixel ({px}, {py}) = {seen:?} should show the cube"
    );

    // And the arm hides a good part of the cube, not just that pixel.
    let hidden = object_pixels(cam, &state).len();
    let shown = object_pixels(cam, &clear).len();
    assert!(
        hidden * 10 < shown * 8,
        "arm hides too little: {hidden} vs {shown} px"
    );
}
