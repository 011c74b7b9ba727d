//! Contract: the canonical scenes render to exactly the committed pictures.
//!
//! Each scene is pinned twice:
//! - an insta snapshot in a diff-friendly text form (size, a digest of the bytes, a colour
//!   histogram by class, and a coarse ASCII thumbnail where each character is a 2×4 pixel block
//!   classified by colour), under `tests/snapshots/all__render_snapshots__*.snap`;
//! - the PNG itself under `tests/snapshots/render_*.png`, for people to look at; the test decodes
//!   it and compares every pixel. `RENDER_UPDATE_PNGS=1 cargo test --test all render_snapshots::`
//!   rewrites the PNGs after a deliberate change.
//!
//! Thumbnail legend: `B` blue (object), `R` red (obstacles), `G` green (target), `Y` yellow
//! (distractor), `#` dark grey (arm, boundary strip, background), `:` mid grey (table, tool),
//! `.` light grey (work surface).

use crate::render_common;

use std::collections::BTreeMap;
use std::fmt::Write;
use std::path::PathBuf;

use rearrange::render::{Camera, Image, Renderer};
use rearrange::sim::SimState;
use render_common::{Class, canonical, classify, cluttered, fnv1a, letter};

/// Text form of an image for a snapshot.
fn describe(img: &Image) -> String {
    let mut s = String::new();
    writeln!(s, "size: {}x{}", img.width, img.height).unwrap();
    writeln!(s, "fnv1a64: {:016x}", fnv1a(&img.data)).unwrap();
    let mut hist: BTreeMap<Class, usize> = BTreeMap::new();
    for px in img.data.chunks_exact(3) {
        *hist.entry(classify([px[0], px[1], px[2]])).or_default() += 1;
    }
    let hist: Vec<String> = hist
        .iter()
        .map(|(c, n)| format!("{}={n}", letter(*c)))
        .collect();
    writeln!(s, "pixels by class: {}", hist.join(" ")).unwrap();
    let (bw, bh) = (img.width.div_ceil(64), img.height.div_ceil(32));
    for by in (0..img.height).step_by(bh) {
        let mut line = String::from("|");
        for bx in (0..img.width).step_by(bw) {
            // Majority class of the block; ties go to the rarer, more telling class (enum order).
            let mut votes: BTreeMap<Class, usize> = BTreeMap::new();
            for y in by..(by + bh).min(img.height) {
                for x in bx..(bx + bw).min(img.width) {
                    *votes.entry(classify(img.pixel(x, y))).or_default() += 1;
                }
            }
            let best = votes
                .iter()
                .max_by_key(|(c, n)| (**n, std::cmp::Reverse(**c)))
                .unwrap();
            line.push(letter(*best.0));
        }
        line.push('|');
        writeln!(s, "{line}").unwrap();
    }
    s
}

fn render(state: &SimState, camera: Camera, size: usize, supersample: usize) -> Image {
    let mut r = Renderer::try_new(camera, size, size, supersample).unwrap();
    let mut img = Image::new(size, size);
    r.render(state, &mut img);
    img
}

/// Compares `img` with the committed PNG `tests/snapshots/render_<name>.png` (or rewrites it).
fn check_png(name: &str, img: &Image) {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join(format!("tests/snapshots/render_{name}.png"));
    if std::env::var_os("RENDER_UPDATE_PNGS").is_some() {
        img.save_png(&path).unwrap();
        return;
    }
    let bytes = std::fs::read(&path).unwrap_or_else(|e| {
        panic!(
            "{}: {e} (run with RENDER_UPDATE_PNGS=1 to write it)",
            path.display()
        )
    });
    let committed = Image::decode_png(&bytes).unwrap();
    assert_eq!(
        (committed.width, committed.height),
        (img.width, img.height),
        "{}",
        path.display()
    );
    let differing = render_common::diff(&committed, img).len();
    assert_eq!(
        differing,
        0,
        "{}: {differing} pixels differ from the rendering",
        path.display()
    );
}

fn scene_case(name: &str, state: &SimState, camera: Camera, size: usize, supersample: usize) {
    let img = render(state, camera, size, supersample);
    insta::assert_snapshot!(name, describe(&img));
    check_png(name, &img);
}

#[test]
fn canonical_oblique() {
    scene_case(
        "canonical_oblique",
        &canonical(),
        Camera::oblique_default(),
        128,
        1,
    );
}

#[test]
fn canonical_top_down() {
    let s = canonical();
    scene_case(
        "canonical_top_down",
        &s,
        Camera::top_down(&s.geometry),
        128,
        1,
    );
}

#[test]
fn canonical_oblique_supersampled() {
    scene_case(
        "canonical_oblique_ss2",
        &canonical(),
        Camera::oblique_default(),
        128,
        2,
    );
}

#[test]
fn cluttered_oblique() {
    scene_case(
        "cluttered_oblique",
        &cluttered(),
        Camera::oblique_default(),
        128,
        1,
    );
}

#[test]
fn cluttered_top_down() {
    let s = cluttered();
    scene_case(
        "cluttered_top_down",
        &s,
        Camera::top_down(&s.geometry),
        128,
        1,
    );
}

/// Human-sized views (`--size 512`), pinned by PNG and digest only.
#[test]
fn large_views() {
    for (name, state) in [("canonical", canonical()), ("cluttered", cluttered())] {
        let img = render(&state, Camera::oblique_default(), 512, 1);
        check_png(&format!("{name}_oblique_512"), &img);
        insta::assert_snapshot!(
            format!("{name}_oblique_512_digest"),
            format!("size: 512x512\nfnv1a64: {:016x}", fnv1a(&img.data))
        );
    }
}
