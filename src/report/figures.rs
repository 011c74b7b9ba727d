//! Pictures of episodes: drawing on [`Image`]s (lines, discs, rectangles, text in a built-in
//! 5×7 bitmap font), filmstrips, top-down views with trajectories, and animated GIFs.
//!
//! Text uses a font compiled into the crate (ASCII capitals, digits and punctuation, lower case
//! drawn as capitals), so figures look the same on every machine and need no system fonts.
//! GIF frames are mapped to a fixed 252-colour palette (6 red × 7 green × 6 blue levels, each
//! channel rounded to the nearest level): deterministic, fast, and close enough for the flat
//! colours of the scene.

use std::io::Cursor;

use glam::{Vec2, Vec3};

use crate::render::{Camera, Image, Renderer};
use crate::sim::SimState;

/// Why a figure could not be made.
#[derive(Debug, thiserror::Error)]
pub enum FigureError {
    /// The GIF encoder failed.
    #[error("GIF encoding: {0}")]
    Gif(#[from] gif::EncodingError),
    /// Nothing to draw, or a size out of range.
    #[error("{0}")]
    Invalid(String),
}

/// Glyph rows of the built-in font: 7 rows of 5 bits, the most significant bit on the left.
const FONT: &[(char, [u8; 7])] = &[
    (
        ' ',
        [
            0b00000, 0b00000, 0b00000, 0b00000, 0b00000, 0b00000, 0b00000,
        ],
    ),
    (
        '!',
        [
            0b00100, 0b00100, 0b00100, 0b00100, 0b00100, 0b00000, 0b00100,
        ],
    ),
    (
        '#',
        [
            0b01010, 0b01010, 0b11111, 0b01010, 0b11111, 0b01010, 0b01010,
        ],
    ),
    (
        '%',
        [
            0b11000, 0b11001, 0b00010, 0b00100, 0b01000, 0b10011, 0b00011,
        ],
    ),
    (
        '\'',
        [
            0b00100, 0b00100, 0b01000, 0b00000, 0b00000, 0b00000, 0b00000,
        ],
    ),
    (
        '(',
        [
            0b00010, 0b00100, 0b01000, 0b01000, 0b01000, 0b00100, 0b00010,
        ],
    ),
    (
        ')',
        [
            0b01000, 0b00100, 0b00010, 0b00010, 0b00010, 0b00100, 0b01000,
        ],
    ),
    (
        '*',
        [
            0b00000, 0b00100, 0b10101, 0b01110, 0b10101, 0b00100, 0b00000,
        ],
    ),
    (
        '+',
        [
            0b00000, 0b00100, 0b00100, 0b11111, 0b00100, 0b00100, 0b00000,
        ],
    ),
    (
        ',',
        [
            0b00000, 0b00000, 0b00000, 0b00000, 0b01100, 0b00100, 0b01000,
        ],
    ),
    (
        '-',
        [
            0b00000, 0b00000, 0b00000, 0b11111, 0b00000, 0b00000, 0b00000,
        ],
    ),
    (
        '.',
        [
            0b00000, 0b00000, 0b00000, 0b00000, 0b00000, 0b01100, 0b01100,
        ],
    ),
    (
        '/',
        [
            0b00000, 0b00001, 0b00010, 0b00100, 0b01000, 0b10000, 0b00000,
        ],
    ),
    (
        '0',
        [
            0b01110, 0b10001, 0b10011, 0b10101, 0b11001, 0b10001, 0b01110,
        ],
    ),
    (
        '1',
        [
            0b00100, 0b01100, 0b00100, 0b00100, 0b00100, 0b00100, 0b01110,
        ],
    ),
    (
        '2',
        [
            0b01110, 0b10001, 0b00001, 0b00010, 0b00100, 0b01000, 0b11111,
        ],
    ),
    (
        '3',
        [
            0b11111, 0b00010, 0b00100, 0b00010, 0b00001, 0b10001, 0b01110,
        ],
    ),
    (
        '4',
        [
            0b00010, 0b00110, 0b01010, 0b10010, 0b11111, 0b00010, 0b00010,
        ],
    ),
    (
        '5',
        [
            0b11111, 0b10000, 0b11110, 0b00001, 0b00001, 0b10001, 0b01110,
        ],
    ),
    (
        '6',
        [
            0b00110, 0b01000, 0b10000, 0b11110, 0b10001, 0b10001, 0b01110,
        ],
    ),
    (
        '7',
        [
            0b11111, 0b00001, 0b00010, 0b00100, 0b01000, 0b01000, 0b01000,
        ],
    ),
    (
        '8',
        [
            0b01110, 0b10001, 0b10001, 0b01110, 0b10001, 0b10001, 0b01110,
        ],
    ),
    (
        '9',
        [
            0b01110, 0b10001, 0b10001, 0b01111, 0b00001, 0b00010, 0b01100,
        ],
    ),
    (
        ':',
        [
            0b00000, 0b01100, 0b01100, 0b00000, 0b01100, 0b01100, 0b00000,
        ],
    ),
    (
        '<',
        [
            0b00010, 0b00100, 0b01000, 0b10000, 0b01000, 0b00100, 0b00010,
        ],
    ),
    (
        '=',
        [
            0b00000, 0b00000, 0b11111, 0b00000, 0b11111, 0b00000, 0b00000,
        ],
    ),
    (
        '>',
        [
            0b01000, 0b00100, 0b00010, 0b00001, 0b00010, 0b00100, 0b01000,
        ],
    ),
    (
        '?',
        [
            0b01110, 0b10001, 0b00001, 0b00010, 0b00100, 0b00000, 0b00100,
        ],
    ),
    (
        'A',
        [
            0b01110, 0b10001, 0b10001, 0b11111, 0b10001, 0b10001, 0b10001,
        ],
    ),
    (
        'B',
        [
            0b11110, 0b10001, 0b10001, 0b11110, 0b10001, 0b10001, 0b11110,
        ],
    ),
    (
        'C',
        [
            0b01110, 0b10001, 0b10000, 0b10000, 0b10000, 0b10001, 0b01110,
        ],
    ),
    (
        'D',
        [
            0b11100, 0b10010, 0b10001, 0b10001, 0b10001, 0b10010, 0b11100,
        ],
    ),
    (
        'E',
        [
            0b11111, 0b10000, 0b10000, 0b11110, 0b10000, 0b10000, 0b11111,
        ],
    ),
    (
        'F',
        [
            0b11111, 0b10000, 0b10000, 0b11110, 0b10000, 0b10000, 0b10000,
        ],
    ),
    (
        'G',
        [
            0b01110, 0b10001, 0b10000, 0b10111, 0b10001, 0b10001, 0b01111,
        ],
    ),
    (
        'H',
        [
            0b10001, 0b10001, 0b10001, 0b11111, 0b10001, 0b10001, 0b10001,
        ],
    ),
    (
        'I',
        [
            0b01110, 0b00100, 0b00100, 0b00100, 0b00100, 0b00100, 0b01110,
        ],
    ),
    (
        'J',
        [
            0b00111, 0b00010, 0b00010, 0b00010, 0b00010, 0b10010, 0b01100,
        ],
    ),
    (
        'K',
        [
            0b10001, 0b10010, 0b10100, 0b11000, 0b10100, 0b10010, 0b10001,
        ],
    ),
    (
        'L',
        [
            0b10000, 0b10000, 0b10000, 0b10000, 0b10000, 0b10000, 0b11111,
        ],
    ),
    (
        'M',
        [
            0b10001, 0b11011, 0b10101, 0b10101, 0b10001, 0b10001, 0b10001,
        ],
    ),
    (
        'N',
        [
            0b10001, 0b10001, 0b11001, 0b10101, 0b10011, 0b10001, 0b10001,
        ],
    ),
    (
        'O',
        [
            0b01110, 0b10001, 0b10001, 0b10001, 0b10001, 0b10001, 0b01110,
        ],
    ),
    (
        'P',
        [
            0b11110, 0b10001, 0b10001, 0b11110, 0b10000, 0b10000, 0b10000,
        ],
    ),
    (
        'Q',
        [
            0b01110, 0b10001, 0b10001, 0b10001, 0b10101, 0b10010, 0b01101,
        ],
    ),
    (
        'R',
        [
            0b11110, 0b10001, 0b10001, 0b11110, 0b10100, 0b10010, 0b10001,
        ],
    ),
    (
        'S',
        [
            0b01111, 0b10000, 0b10000, 0b01110, 0b00001, 0b00001, 0b11110,
        ],
    ),
    (
        'T',
        [
            0b11111, 0b00100, 0b00100, 0b00100, 0b00100, 0b00100, 0b00100,
        ],
    ),
    (
        'U',
        [
            0b10001, 0b10001, 0b10001, 0b10001, 0b10001, 0b10001, 0b01110,
        ],
    ),
    (
        'V',
        [
            0b10001, 0b10001, 0b10001, 0b10001, 0b10001, 0b01010, 0b00100,
        ],
    ),
    (
        'W',
        [
            0b10001, 0b10001, 0b10001, 0b10101, 0b10101, 0b10101, 0b01010,
        ],
    ),
    (
        'X',
        [
            0b10001, 0b10001, 0b01010, 0b00100, 0b01010, 0b10001, 0b10001,
        ],
    ),
    (
        'Y',
        [
            0b10001, 0b10001, 0b01010, 0b00100, 0b00100, 0b00100, 0b00100,
        ],
    ),
    (
        'Z',
        [
            0b11111, 0b00001, 0b00010, 0b00100, 0b01000, 0b10000, 0b11111,
        ],
    ),
    (
        '[',
        [
            0b01110, 0b01000, 0b01000, 0b01000, 0b01000, 0b01000, 0b01110,
        ],
    ),
    (
        ']',
        [
            0b01110, 0b00010, 0b00010, 0b00010, 0b00010, 0b00010, 0b01110,
        ],
    ),
    (
        '_',
        [
            0b00000, 0b00000, 0b00000, 0b00000, 0b00000, 0b00000, 0b11111,
        ],
    ),
];

/// Glyph advance in font pixels (5 wide + 1 space).
pub const GLYPH_ADVANCE: usize = 6;
/// Glyph height in font pixels.
pub const GLYPH_HEIGHT: usize = 7;

fn glyph(c: char) -> [u8; 7] {
    let c = c.to_ascii_uppercase();
    FONT.iter().find(|(g, _)| *g == c).map_or(
        [
            0b11111, 0b10001, 0b10001, 0b10001, 0b10001, 0b10001, 0b11111,
        ],
        |g| g.1,
    )
}

/// Width in pixels of `text` drawn at `scale`.
pub fn text_width(text: &str, scale: usize) -> usize {
    (text.chars().count() * GLYPH_ADVANCE).saturating_sub(1) * scale
}

/// Sets pixel `(x, y)` if it lies inside the image.
pub fn put(img: &mut Image, x: i64, y: i64, color: [u8; 3]) {
    if x >= 0 && y >= 0 && (x as usize) < img.width && (y as usize) < img.height {
        let k = 3 * (y as usize * img.width + x as usize);
        img.data[k..k + 3].copy_from_slice(&color);
    }
}

/// A `width × height` image filled with `color`.
pub fn blank(width: usize, height: usize, color: [u8; 3]) -> Image {
    Image {
        width,
        height,
        data: color.repeat(width * height),
    }
}

/// Fills the rectangle `[x0, x1) × [y0, y1)` (clipped to the image).
pub fn fill_rect(img: &mut Image, x0: i64, y0: i64, x1: i64, y1: i64, color: [u8; 3]) {
    for y in y0.max(0)..y1.min(img.height as i64) {
        for x in x0.max(0)..x1.min(img.width as i64) {
            put(img, x, y, color);
        }
    }
}

/// Fills the disc of radius `r` pixels around `c` (pixel centres inside).
pub fn fill_disc(img: &mut Image, c: Vec2, r: f32, color: [u8; 3]) {
    let (x0, x1) = ((c.x - r).floor() as i64, (c.x + r).ceil() as i64);
    let (y0, y1) = ((c.y - r).floor() as i64, (c.y + r).ceil() as i64);
    for y in y0..=y1 {
        for x in x0..=x1 {
            let d = Vec2::new(x as f32 + 0.5, y as f32 + 0.5) - c;
            if d.length_squared() <= r * r {
                put(img, x, y, color);
            }
        }
    }
}

/// Draws a segment `width` pixels wide (discs stamped every half pixel).
pub fn draw_line(img: &mut Image, a: Vec2, b: Vec2, width: f32, color: [u8; 3]) {
    let n = ((b - a).length() * 2.0).ceil().max(1.0) as usize;
    for i in 0..=n {
        let p = a + (b - a) * (i as f32 / n as f32);
        fill_disc(img, p, 0.5 * width, color);
    }
}

/// Draws a polyline.
pub fn draw_polyline(img: &mut Image, points: &[Vec2], width: f32, color: [u8; 3]) {
    for w in points.windows(2) {
        draw_line(img, w[0], w[1], width, color);
    }
    if let [p] = points {
        fill_disc(img, *p, 0.5 * width, color);
    }
}

/// Draws `text` with its top-left corner at `(x, y)`, each font pixel a `scale × scale` block.
/// Returns the width drawn.
pub fn draw_text(
    img: &mut Image,
    x: i64,
    y: i64,
    text: &str,
    scale: usize,
    color: [u8; 3],
) -> usize {
    let s = scale as i64;
    for (i, c) in text.chars().enumerate() {
        let rows = glyph(c);
        let gx = x + (i * GLYPH_ADVANCE) as i64 * s;
        for (r, bits) in rows.iter().enumerate() {
            for col in 0..5 {
                if bits & (0b10000 >> col) != 0 {
                    let px = gx + col as i64 * s;
                    let py = y + r as i64 * s;
                    fill_rect(img, px, py, px + s, py + s, color);
                }
            }
        }
    }
    text_width(text, scale)
}

/// Copies `src` into `dst` with its top-left corner at `(x, y)` (clipped).
pub fn blit(dst: &mut Image, src: &Image, x: i64, y: i64) {
    for sy in 0..src.height {
        for sx in 0..src.width {
            put(dst, x + sx as i64, y + sy as i64, src.pixel(sx, sy));
        }
    }
}

/// `img` enlarged `factor` times by pixel repetition.
pub fn upscale(img: &Image, factor: usize) -> Image {
    let mut out = Image::new(img.width * factor, img.height * factor);
    for y in 0..out.height {
        for x in 0..out.width {
            let p = img.pixel(x / factor, y / factor);
            let k = 3 * (y * out.width + x);
            out.data[k..k + 3].copy_from_slice(&p);
        }
    }
    out
}

/// Images side by side, `gap` pixels apart, on `background`, top-aligned.
pub fn hstack(images: &[&Image], gap: usize, background: [u8; 3]) -> Image {
    let width =
        images.iter().map(|i| i.width).sum::<usize>() + gap * images.len().saturating_sub(1);
    let height = images.iter().map(|i| i.height).max().unwrap_or(0);
    let mut out = blank(width, height, background);
    let mut x = 0;
    for img in images {
        blit(&mut out, img, x as i64, 0);
        x += img.width + gap;
    }
    out
}

/// Background of filmstrips and panels.
pub const PAPER: [u8; 3] = [255, 255, 255];
/// Text colour.
pub const INK: [u8; 3] = [20, 20, 24];
/// Trajectory of the tool on the top-down view.
pub const TOOL_TRACE: [u8; 3] = [250, 140, 0];
/// Trajectory of the object on the top-down view.
pub const OBJECT_TRACE: [u8; 3] = [20, 40, 160];

/// A filmstrip: the frames in rows of `columns`, each with its label (e.g. "T=12") under it, and
/// a `title` line on top. Every frame must have the size of the first.
pub fn filmstrip(
    frames: &[(String, Image)],
    columns: usize,
    title: &str,
) -> Result<Image, FigureError> {
    let Some((_, first)) = frames.first() else {
        return Err(FigureError::Invalid(
            "a filmstrip needs at least one frame".into(),
        ));
    };
    let (fw, fh) = (first.width, first.height);
    if frames.iter().any(|(_, f)| f.width != fw || f.height != fh) {
        return Err(FigureError::Invalid(
            "filmstrip frames differ in size".into(),
        ));
    }
    let columns = columns.clamp(1, frames.len());
    let rows = frames.len().div_ceil(columns);
    let (gap, label_h, title_h) = (4, 2 * GLYPH_HEIGHT + 6, 2 * GLYPH_HEIGHT + 8);
    let width = columns * fw + (columns + 1) * gap;
    let height = title_h + rows * (fh + label_h) + gap;
    let mut out = blank(width.max(text_width(title, 2) + 2 * gap), height, PAPER);
    draw_text(&mut out, gap as i64, 4, title, 2, INK);
    for (i, (label, frame)) in frames.iter().enumerate() {
        let (c, r) = (i % columns, i / columns);
        let x = gap + c * (fw + gap);
        let y = title_h + r * (fh + label_h);
        blit(&mut out, frame, x as i64, y as i64);
        draw_text(&mut out, x as i64, (y + fh + 3) as i64, label, 2, INK);
    }
    Ok(out)
}

/// Evenly spaced indices into `0..n` (always the first and the last), at most `k` of them.
pub fn sample_indices(n: usize, k: usize) -> Vec<usize> {
    if n == 0 || k == 0 {
        return Vec::new();
    }
    if n <= k {
        return (0..n).collect();
    }
    let mut out: Vec<usize> = (0..k).map(|i| i * (n - 1) / (k - 1).max(1)).collect();
    out.dedup();
    out
}

/// The top-down view of `states.last()` at `size × size` pixels with the tool's (orange) and
/// the object's (dark blue) paths over all `states` drawn on it.
pub fn top_down_with_trails(states: &[SimState], size: usize) -> Result<Image, FigureError> {
    let Some(last) = states.last() else {
        return Err(FigureError::Invalid("no states to draw".into()));
    };
    let camera = Camera::top_down(&last.geometry);
    let mut renderer = Renderer::try_new(camera, size, size, 2)
        .map_err(|e| FigureError::Invalid(e.to_string()))?;
    let mut img = Image::new(size, size);
    renderer.render(last, &mut img);
    let project = |p: Vec2| {
        camera
            .project(Vec3::new(p.x, p.y, 0.0), size, size)
            .map_or(Vec2::ZERO, |(q, _)| q)
    };
    let line = (size as f32 / 128.0).max(1.0);
    let tool: Vec<Vec2> = states.iter().map(|s| project(s.tool)).collect();
    let object: Vec<Vec2> = states.iter().map(|s| project(s.object.pos)).collect();
    draw_polyline(&mut img, &object, 1.5 * line, OBJECT_TRACE);
    draw_polyline(&mut img, &tool, line, TOOL_TRACE);
    if let Some(&start) = tool.first() {
        fill_disc(&mut img, start, 1.5 * line, TOOL_TRACE);
    }
    if let Some(&start) = object.first() {
        fill_disc(&mut img, start, 2.0 * line, OBJECT_TRACE);
    }
    Ok(img)
}

/// The 6 × 7 × 6 levels of the GIF palette, per channel.
const LEVELS: [usize; 3] = [6, 7, 6];

fn level_value(i: usize, levels: usize) -> u8 {
    ((i * 255 + (levels - 1) / 2) / (levels - 1)) as u8
}

fn nearest_level(v: u8, levels: usize) -> usize {
    (v as usize * (levels - 1) + 127) / 255
}

/// The fixed palette: 252 RGB triples, red slowest.
pub fn gif_palette() -> Vec<u8> {
    let mut p = Vec::with_capacity(3 * 252);
    for r in 0..LEVELS[0] {
        for g in 0..LEVELS[1] {
            for b in 0..LEVELS[2] {
                p.extend_from_slice(&[
                    level_value(r, LEVELS[0]),
                    level_value(g, LEVELS[1]),
                    level_value(b, LEVELS[2]),
                ]);
            }
        }
    }
    p
}

/// The palette index of a colour.
pub fn palette_index(c: [u8; 3]) -> u8 {
    let r = nearest_level(c[0], LEVELS[0]);
    let g = nearest_level(c[1], LEVELS[1]);
    let b = nearest_level(c[2], LEVELS[2]);
    ((r * LEVELS[1] + g) * LEVELS[2] + b) as u8
}

/// An animated GIF (looping forever) of `frames`, each shown `delay_cs` hundredths of a second
/// (the last one three times as long). All frames must have the size of the first, at most
/// 65535 pixels a side.
pub fn encode_gif(frames: &[Image], delay_cs: u16) -> Result<Vec<u8>, FigureError> {
    let Some(first) = frames.first() else {
        return Err(FigureError::Invalid(
            "a GIF needs at least one frame".into(),
        ));
    };
    let (w, h) = (first.width, first.height);
    if w == 0 || h == 0 || w > u16::MAX as usize || h > u16::MAX as usize {
        return Err(FigureError::Invalid(format!(
            "GIF size {w}×{h} out of range"
        )));
    }
    if frames.iter().any(|f| f.width != w || f.height != h) {
        return Err(FigureError::Invalid("GIF frames differ in size".into()));
    }
    let mut out = Cursor::new(Vec::new());
    {
        let mut enc = gif::Encoder::new(&mut out, w as u16, h as u16, &gif_palette())?;
        enc.set_repeat(gif::Repeat::Infinite)?;
        for (i, f) in frames.iter().enumerate() {
            let pixels: Vec<u8> = f
                .data
                .chunks_exact(3)
                .map(|c| palette_index([c[0], c[1], c[2]]))
                .collect();
            let mut frame = gif::Frame::from_indexed_pixels(w as u16, h as u16, pixels, None);
            frame.delay = if i + 1 == frames.len() {
                3 * delay_cs
            } else {
                delay_cs
            };
            enc.write_frame(&frame)?;
        }
    }
    Ok(out.into_inner())
}

/// Side of the agent's observation, pixels.
pub const OBSERVATION_SIZE: usize = 128;

/// The agent's 128×128 view of `state`, enlarged by `factor`.
pub fn agent_view(renderer: &mut Renderer, state: &SimState, factor: usize) -> Image {
    let mut img = Image::new(OBSERVATION_SIZE, OBSERVATION_SIZE);
    renderer.render(state, &mut img);
    if factor > 1 {
        upscale(&img, factor)
    } else {
        img
    }
}

/// A renderer of the agent's 128×128 observation through `camera` (the one the policy was
/// trained with, [`Camera::oblique_default`] unless its config says otherwise).
pub fn agent_renderer(camera: Camera) -> Renderer {
    Renderer::new(camera, OBSERVATION_SIZE, OBSERVATION_SIZE)
}

/// One animation frame per state: the agent's view through `camera` (enlarged to about `size`
/// pixels) beside the top-down view (`size × size`) with the paths so far, and the step number
/// and `caption` under them.
pub fn episode_frames(
    states: &[SimState],
    camera: Camera,
    size: usize,
    caption: &str,
) -> Result<Vec<Image>, FigureError> {
    if !(64..=2048).contains(&size) {
        return Err(FigureError::Invalid(format!(
            "size {size} px is not in 64..=2048"
        )));
    }
    let factor = (size / OBSERVATION_SIZE).max(1);
    let mut renderer = agent_renderer(camera);
    let mut frames = Vec::with_capacity(states.len());
    for i in 0..states.len() {
        let agent = agent_view(&mut renderer, &states[i], factor);
        let top = top_down_with_trails(&states[..=i], size)?;
        let panels = hstack(&[&agent, &top], 6, PAPER);
        let label_h = 2 * GLYPH_HEIGHT + 8;
        let mut frame = blank(panels.width, panels.height + label_h, PAPER);
        blit(&mut frame, &panels, 0, 0);
        let text = format!("T={i}  {caption}");
        draw_text(&mut frame, 4, (panels.height + 4) as i64, &text, 2, INK);
        frames.push(frame);
    }
    Ok(frames)
}

/// A filmstrip of the agent's view through `camera` (enlarged 2×) at up to `max_frames` evenly
/// spaced steps, each labelled with its step number, after the top-down view of the whole
/// episode.
pub fn episode_filmstrip(
    states: &[SimState],
    camera: Camera,
    max_frames: usize,
    title: &str,
) -> Result<Image, FigureError> {
    let mut renderer = agent_renderer(camera);
    let mut frames: Vec<(String, Image)> = sample_indices(states.len(), max_frames)
        .into_iter()
        .map(|i| (format!("T={i}"), agent_view(&mut renderer, &states[i], 2)))
        .collect();
    let top = top_down_with_trails(states, 2 * OBSERVATION_SIZE)?;
    frames.push(("PATHS".into(), top));
    filmstrip(&frames, 5, title)
}
