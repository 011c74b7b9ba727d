//! Helpers shared by the `render_*` test files: canonical scenes and pixel classification.
#![allow(dead_code)]

use glam::Vec2;
use rearrange::render::Image;
use rearrange::sim::{Pose, SimState};

/// The canonical scene: default geometry, tool at (25, 1), object at (25, 8), target at
/// (25, 24), obstacles at (18, 16) and (32, 15) with some yaw.
pub fn canonical() -> SimState {
    SimState {
        geometry: Default::default(),
        tool: Vec2::new(25.0, 1.0),
        object: Pose::at(25.0, 8.0),
        target: Vec2::new(25.0, 24.0),
        obstacles: vec![
            Pose {
                pos: Vec2::new(18.0, 16.0),
                yaw: 0.4,
            },
            Pose {
                pos: Vec2::new(32.0, 15.0),
                yaw: -0.25,
            },
        ],
        distractor: None,
    }
}

/// A busier scene: four obstacles, a distractor, the tool pushing the object near the target.
pub fn cluttered() -> SimState {
    SimState {
        geometry: Default::default(),
        tool: Vec2::new(36.0, 14.0),
        object: Pose {
            pos: Vec2::new(33.0, 18.5),
            yaw: 0.6,
        },
        target: Vec2::new(30.0, 24.0),
        obstacles: vec![
            Pose {
                pos: Vec2::new(10.0, 8.0),
                yaw: 0.0,
            },
            Pose {
                pos: Vec2::new(20.0, 20.0),
                yaw: 0.8,
            },
            Pose {
                pos: Vec2::new(42.0, 25.0),
                yaw: -0.3,
            },
            Pose {
                pos: Vec2::new(45.0, 6.0),
                yaw: 1.2,
            },
        ],
        distractor: Some(Pose {
            pos: Vec2::new(12.0, 25.0),
            yaw: 0.2,
        }),
    }
}

/// What a pixel looks like, by colour alone.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub enum Class {
    /// Blue-dominant: the object.
    Blue,
    /// Red-dominant: obstacles.
    Red,
    /// Green-dominant: the target.
    Green,
    /// Red and green high, blue low: the distractor.
    Yellow,
    /// Neutral, dark (arm, boundary strip, background).
    Dark,
    /// Neutral, mid grey (table, tool).
    Mid,
    /// Neutral, light (work surface).
    Light,
}

/// Classifies a pixel by which channels dominate; neutral greys by brightness.
pub fn classify([r, g, b]: [u8; 3]) -> Class {
    let (r, g, b) = (r as f32, g as f32, b as f32);
    let dominant = |v: f32, o1: f32, o2: f32| v >= 1.5 * o1.max(o2) + 20.0;
    if dominant(b, r, g) {
        Class::Blue
    } else if dominant(r, g, b) {
        Class::Red
    } else if dominant(g, r, b) {
        Class::Green
    } else if r.min(g) >= 2.0 * b + 30.0 && (r - g).abs() <= 0.3 * r.max(g) {
        Class::Yellow
    } else {
        let max = r.max(g).max(b);
        if max < 90.0 {
            Class::Dark
        } else if max <= 170.0 {
            Class::Mid
        } else {
            Class::Light
        }
    }
}

/// Letter for a class in the ASCII thumbnails.
pub fn letter(c: Class) -> char {
    match c {
        Class::Blue => 'B',
        Class::Red => 'R',
        Class::Green => 'G',
        Class::Yellow => 'Y',
        Class::Dark => '#',
        Class::Mid => ':',
        Class::Light => '.',
    }
}

/// Row-major indices of the pixels where `a` and `b` differ.
pub fn diff(a: &Image, b: &Image) -> Vec<(usize, usize)> {
    assert_eq!((a.width, a.height), (b.width, b.height));
    let mut out = Vec::new();
    for y in 0..a.height {
        for x in 0..a.width {
            if a.pixel(x, y) != b.pixel(x, y) {
                out.push((x, y));
            }
        }
    }
    out
}

/// Mean position of a set of pixels (centres), in pixels.
pub fn centroid(px: &[(usize, usize)]) -> Vec2 {
    assert!(!px.is_empty(), "centroid of no pixels");
    let s = px.iter().fold(Vec2::ZERO, |s, &(x, y)| {
        s + Vec2::new(x as f32 + 0.5, y as f32 + 0.5)
    });
    s / px.len() as f32
}

/// FNV-1a, 64 bits: a digest that is stable across Rust versions and platforms.
pub fn fnv1a(bytes: &[u8]) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for &b in bytes {
        h ^= b as u64;
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    h
}
