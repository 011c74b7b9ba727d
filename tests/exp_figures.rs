//! Contract: the picture writers (`rearrange::report::figures`) produce valid files of the
//! expected size: GIFs decode to the frames given (through the fixed palette), filmstrips have
//! the documented layout, text is drawn from the built-in font, and trajectories are drawn where
//! the bodies went.

use glam::Vec2;
use rearrange::eval::robustness::{Scenario, run_traced_with};
use rearrange::render::{Camera, Image};
use rearrange::report::figures::{
    self, INK, OBJECT_TRACE, PAPER, TOOL_TRACE, agent_renderer, agent_view, blank, draw_text,
    encode_gif, episode_filmstrip, episode_frames, filmstrip, gif_palette, palette_index,
    sample_indices, text_width,
};
use rearrange::sim::{Action, Env, EnvConfig, Scene};

fn states() -> Vec<rearrange::sim::SimState> {
    let scene = Scene::with_bodies(
        Vec2::new(25.0, 1.0),
        Vec2::new(25.0, 8.0),
        Vec2::new(25.0, 20.0),
        &[Vec2::new(45.0, 26.0)],
    );
    let mut env = Env::new(EnvConfig::default());
    run_traced_with(
        &mut |_| Action::FORWARD,
        &mut env,
        &scene,
        Scenario::Unperturbed,
    )
    .unwrap()
    .states
}

/// Decodes a GIF into RGB frames with their delays.
fn decode_gif(bytes: &[u8]) -> (u16, u16, Vec<(Vec<u8>, u16)>) {
    let mut opts = gif::DecodeOptions::new();
    opts.set_color_output(gif::ColorOutput::RGBA);
    let mut dec = opts.read_info(bytes).unwrap();
    let (w, h) = (dec.width(), dec.height());
    let mut frames = Vec::new();
    while let Some(f) = dec.read_next_frame().unwrap() {
        let rgb: Vec<u8> = f
            .buffer
            .chunks_exact(4)
            .flat_map(|p| [p[0], p[1], p[2]])
            .collect();
        frames.push((rgb, f.delay));
    }
    (w, h, frames)
}

#[test]
fn gif_decodes_to_the_quantised_frames() {
    let mut a = blank(30, 20, [255, 0, 0]);
    figures::fill_rect(&mut a, 5, 5, 10, 10, [0, 0, 255]);
    let b = blank(30, 20, [40, 90, 235]);
    let bytes = encode_gif(&[a.clone(), b.clone()], 7).unwrap();
    let (w, h, frames) = decode_gif(&bytes);
    assert_eq!((w, h), (30, 20));
    assert_eq!(frames.len(), 2);
    assert_eq!(frames[0].1, 7);
    assert_eq!(frames[1].1, 21, "the last frame is held 3×");
    let palette = gif_palette();
    for (img, (rgb, _)) in [a, b].iter().zip(&frames) {
        for (px, got) in img.data.chunks_exact(3).zip(rgb.chunks_exact(3)) {
            let i = palette_index([px[0], px[1], px[2]]) as usize;
            assert_eq!(got, &palette[3 * i..3 * i + 3]);
            for c in 0..3 {
                assert!(
                    (got[c] as i32 - px[c] as i32).abs() <= 26,
                    "{px:?} -> {got:?}"
                );
            }
        }
    }
    // Pure colours are exact.
    assert_eq!(&frames[0].0[0..3], &[255, 0, 0]);
    assert!(encode_gif(&[], 5).is_err());
    assert!(encode_gif(&[blank(3, 3, PAPER), blank(4, 3, PAPER)], 5).is_err());
}

#[test]
fn episode_gif_has_one_frame_per_state() {
    let states = states();
    let frames = episode_frames(&states, Camera::oblique_default(), 128, "TEST").unwrap();
    assert_eq!(frames.len(), states.len());
    let bytes = encode_gif(&frames, 8).unwrap();
    let (w, h, decoded) = decode_gif(&bytes);
    // Agent view 128 + gap 6 + top-down 128; a 22-pixel caption row under them.
    assert_eq!((w as usize, h as usize), (128 + 6 + 128, 128 + 22));
    assert_eq!(decoded.len(), states.len());
    assert_ne!(
        decoded[0].0,
        decoded[decoded.len() - 1].0,
        "the scene changes"
    );
    assert!(episode_frames(&states, Camera::oblique_default(), 10, "").is_err());
}

#[test]
fn episode_frames_show_the_policys_camera() {
    // The agent panel (top left, 128 px at size 128) is the observation through the camera
    // given: a top-down policy's frames are not drawn with the oblique camera.
    let states = states();
    let geometry = EnvConfig::default().scenes.geometry;
    for camera in [Camera::oblique_default(), Camera::top_down(&geometry)] {
        let frames = episode_frames(&states, camera, 128, "").unwrap();
        for (k, state) in [
            (0, &states[0]),
            (states.len() - 1, &states[states.len() - 1]),
        ] {
            let want = agent_view(&mut agent_renderer(camera), state, 1);
            for y in 0..128 {
                for x in 0..128 {
                    assert_eq!(
                        frames[k].pixel(x, y),
                        want.pixel(x, y),
                        "frame {k} at {x},{y}"
                    );
                }
            }
        }
    }
    let oblique = episode_frames(&states, Camera::oblique_default(), 128, "").unwrap();
    let top = episode_frames(&states, Camera::top_down(&geometry), 128, "").unwrap();
    assert_ne!(oblique[0], top[0]);
}

#[test]
fn filmstrip_png_has_the_documented_layout() {
    let states = states();
    let strip = episode_filmstrip(&states, Camera::oblique_default(), 10, "FORWARD").unwrap();
    let decoded = Image::decode_png(&strip.encode_png()).unwrap();
    assert_eq!(decoded, strip);
    // 10 agent frames (256 px) + the top-down view = 11 frames in rows of 5: 3 rows.
    assert_eq!(strip.width, 5 * 256 + 6 * 4);
    assert_eq!(strip.height, 22 + 3 * (256 + 20) + 4);
    assert_eq!(sample_indices(states.len(), 10).len(), 10);
    let frames = vec![("A".to_string(), blank(8, 8, INK))];
    let one = filmstrip(&frames, 5, "").unwrap();
    assert_eq!(one.pixel(4, 22), INK);
}

#[test]
fn sample_indices_keep_the_ends() {
    assert_eq!(sample_indices(5, 10), vec![0, 1, 2, 3, 4]);
    assert_eq!(sample_indices(11, 3), vec![0, 5, 10]);
    assert!(sample_indices(0, 3).is_empty());
}

#[test]
fn text_is_drawn_from_the_font() {
    let mut img = blank(40, 10, PAPER);
    let w = draw_text(&mut img, 1, 1, "1-", 1, INK);
    assert_eq!(w, text_width("1-", 1));
    assert_eq!(w, 11);
    // "1": the top row is ..#.., the bottom row .###.
    assert_eq!(img.pixel(3, 1), INK);
    assert_eq!(img.pixel(1, 1), PAPER);
    assert_eq!(img.pixel(2, 7), INK);
    // "-": the middle row is full.
    assert_eq!(img.pixel(7, 4), INK);
    assert_eq!(img.pixel(7, 3), PAPER);
    // Lower case is drawn as upper case.
    let (mut a, mut b) = (blank(8, 9, PAPER), blank(8, 9, PAPER));
    draw_text(&mut a, 1, 1, "a", 1, INK);
    draw_text(&mut b, 1, 1, "A", 1, INK);
    assert_eq!(a, b);
}

#[test]
fn trails_follow_the_bodies() {
    let states = states();
    let img = figures::top_down_with_trails(&states, 256).unwrap();
    let count = |c: [u8; 3]| img.data.chunks_exact(3).filter(|p| *p == c).count();
    assert!(count(TOOL_TRACE) > 20, "tool path drawn");
    assert!(count(OBJECT_TRACE) > 20, "object path drawn");
    // The trails are a straight vertical line: all trail pixels share a narrow column band.
    let xs: Vec<usize> = (0..img.width * img.height)
        .filter(|i| img.pixel(i % img.width, i / img.width) == TOOL_TRACE)
        .map(|i| i % img.width)
        .collect();
    let (lo, hi) = (xs.iter().min().unwrap(), xs.iter().max().unwrap());
    assert!(hi - lo <= 6, "tool trail spans columns {lo}..{hi}");
}
