//! Line and bar charts drawn with [`figures`](super::figures) primitives and the built-in
//! font (no system fonts), and the paper's Fig. 5 from run directories.
//!
//! A [`Chart`] maps data to pixels linearly: `x ∈ [x_min, x_max]` to the plot area's columns,
//! `y ∈ [y_min, y_max]` to its rows (up). Series are polylines; a series' band (e.g. the
//! range over seeds) is filled in a light tint of its colour under the line.

use glam::Vec2;

use super::figures::{
    INK, PAPER, blank, draw_line, draw_polyline, draw_text, fill_rect, text_width,
};
use crate::dqn::metrics::{EpisodeRow, EvalRow};
use crate::render::Image;

/// Line colours, in order of configurations.
pub const COLORS: [[u8; 3]; 6] = [
    [31, 119, 180],
    [214, 39, 40],
    [44, 160, 44],
    [148, 103, 189],
    [255, 127, 14],
    [23, 190, 207],
];

/// One line, with an optional band `[low, high]` at the same x.
#[derive(Clone, Debug, PartialEq)]
pub struct Series {
    /// Legend text.
    pub label: String,
    /// Line colour.
    pub color: [u8; 3],
    /// x values (increasing).
    pub x: Vec<f64>,
    /// y values.
    pub y: Vec<f64>,
    /// Lower and upper band edges (same length as `x`), if any.
    pub band: Option<(Vec<f64>, Vec<f64>)>,
}

/// A horizontal reference line.
#[derive(Clone, Debug, PartialEq)]
pub struct HLine {
    /// Legend text.
    pub label: String,
    /// Its y value.
    pub y: f64,
    /// Its colour.
    pub color: [u8; 3],
}

/// A line chart.
#[derive(Clone, Debug, PartialEq)]
pub struct Chart {
    /// Title above the plot.
    pub title: String,
    /// Label of the x axis.
    pub x_label: String,
    /// Label of the y axis (drawn above the axis).
    pub y_label: String,
    /// The lines.
    pub series: Vec<Series>,
    /// Horizontal reference lines.
    pub hlines: Vec<HLine>,
    /// Fixed y range; `None` fits the data.
    pub y_range: Option<(f64, f64)>,
}

/// Margins of the plot area: left, right, top, bottom, pixels.
const MARGIN: (usize, usize, usize, usize) = (70, 20, 50, 50);

/// "Nice" tick spacing: 1, 2 or 5 × 10^k with about `n` ticks over `span`.
fn tick_step(span: f64, n: usize) -> f64 {
    let raw = span / n.max(1) as f64;
    let mag = 10f64.powf(raw.log10().floor());
    [1.0, 2.0, 5.0, 10.0]
        .into_iter()
        .map(|m| m * mag)
        .find(|&s| s >= raw)
        .unwrap_or(10.0 * mag)
}

fn format_tick(v: f64, step: f64) -> String {
    if step >= 1.0 {
        format!("{v:.0}")
    } else if step >= 0.1 {
        format!("{v:.1}")
    } else {
        format!("{v:.2}")
    }
}

fn tint(c: [u8; 3]) -> [u8; 3] {
    c.map(|v| (v as u16 + 3 * 255).div_ceil(4) as u8)
}

impl Chart {
    /// The data ranges `(x_min, x_max, y_min, y_max)`, padded so they are never empty.
    pub fn ranges(&self) -> (f64, f64, f64, f64) {
        let xs = self.series.iter().flat_map(|s| s.x.iter().copied());
        let (mut x0, mut x1) = xs.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
            (a.min(v), b.max(v))
        });
        if !x0.is_finite() {
            (x0, x1) = (0.0, 1.0);
        }
        if x1 <= x0 {
            x1 = x0 + 1.0;
        }
        let (y0, y1) = self.y_range.unwrap_or_else(|| {
            let ys = self
                .series
                .iter()
                .flat_map(|s| {
                    let band = s
                        .band
                        .iter()
                        .flat_map(|(l, h)| l.iter().chain(h.iter()).copied());
                    s.y.iter().copied().chain(band)
                })
                .chain(self.hlines.iter().map(|h| h.y))
                .filter(|v| v.is_finite());
            let (a, b) = ys.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
                (a.min(v), b.max(v))
            });
            if !a.is_finite() {
                (0.0, 1.0)
            } else if b - a < 1e-9 {
                (a.min(0.0), b + 1.0)
            } else {
                (a.min(0.0), b + 0.05 * (b - a))
            }
        });
        (x0, x1, y0, y1)
    }

    /// Draws the chart at `width × height` pixels.
    pub fn draw(&self, width: usize, height: usize) -> Image {
        let mut img = blank(width, height, PAPER);
        let (l, r, t, b) = MARGIN;
        let (pw, ph) = (
            width.saturating_sub(l + r) as f64,
            height.saturating_sub(t + b) as f64,
        );
        let (x0, x1, y0, y1) = self.ranges();
        let px = |x: f64| l as f64 + (x - x0) / (x1 - x0) * pw;
        let py = |y: f64| t as f64 + ph - (y - y0) / (y1 - y0) * ph;
        let pt = |x: f64, y: f64| Vec2::new(px(x) as f32, py(y.clamp(y0, y1)) as f32);

        // Step 1: bands under everything.
        for s in &self.series {
            if let Some((lo, hi)) = &s.band {
                for i in 0..s.x.len().saturating_sub(1) {
                    let (xa, xb) = (px(s.x[i]).round() as i64, px(s.x[i + 1]).round() as i64);
                    for col in xa..=xb.max(xa) {
                        let f = if xb > xa {
                            (col - xa) as f64 / (xb - xa) as f64
                        } else {
                            0.0
                        };
                        let ylo = lo[i] + f * (lo[i + 1] - lo[i]);
                        let yhi = hi[i] + f * (hi[i + 1] - hi[i]);
                        let (ra, rb) = (
                            py(yhi.clamp(y0, y1)).round() as i64,
                            py(ylo.clamp(y0, y1)).round() as i64,
                        );
                        fill_rect(&mut img, col, ra, col + 1, rb + 1, tint(s.color));
                    }
                }
            }
        }
        // Step 2: axes, ticks and labels.
        let axis = [90, 90, 90];
        draw_line(&mut img, pt(x0, y0), pt(x1, y0), 1.0, axis);
        draw_line(&mut img, pt(x0, y0), pt(x0, y1), 1.0, axis);
        let xs = tick_step(x1 - x0, 6);
        let mut v = (x0 / xs).ceil() * xs;
        while v <= x1 + 1e-9 {
            let p = pt(v, y0);
            draw_line(&mut img, p, p + Vec2::new(0.0, 4.0), 1.0, axis);
            let s = format_tick(v, xs);
            draw_text(
                &mut img,
                p.x as i64 - text_width(&s, 1) as i64 / 2,
                p.y as i64 + 7,
                &s,
                1,
                INK,
            );
            v += xs;
        }
        let ys = tick_step(y1 - y0, 5);
        let mut v = (y0 / ys).ceil() * ys;
        while v <= y1 + 1e-9 {
            let p = pt(x0, v);
            draw_line(&mut img, p, p - Vec2::new(4.0, 0.0), 1.0, axis);
            for gx in (l..l + pw as usize).step_by(4) {
                super::figures::put(&mut img, gx as i64, p.y as i64, [225, 225, 225]);
            }
            let s = format_tick(v, ys);
            draw_text(
                &mut img,
                p.x as i64 - 8 - text_width(&s, 1) as i64,
                p.y as i64 - 3,
                &s,
                1,
                INK,
            );
            v += ys;
        }
        draw_text(&mut img, 8, 8, &self.title, 2, INK);
        draw_text(&mut img, 8, t as i64 - 14, &self.y_label, 1, INK);
        let xl = &self.x_label;
        draw_text(
            &mut img,
            (l as f64 + pw / 2.0) as i64 - text_width(xl, 1) as i64 / 2,
            height as i64 - 18,
            xl,
            1,
            INK,
        );
        // Step 3: reference lines, then the series on top.
        for h in &self.hlines {
            let (a, b) = (pt(x0, h.y), pt(x1, h.y));
            let n = ((b.x - a.x) / 8.0) as usize;
            for k in 0..n {
                let s = a + Vec2::new(8.0 * k as f32, 0.0);
                draw_line(&mut img, s, s + Vec2::new(4.0, 0.0), 2.0, h.color);
            }
        }
        for s in &self.series {
            let pts: Vec<Vec2> =
                s.x.iter()
                    .zip(&s.y)
                    .filter(|(_, y)| y.is_finite())
                    .map(|(&x, &y)| pt(x, y))
                    .collect();
            draw_polyline(&mut img, &pts, 2.0, s.color);
        }
        // Step 4: legend, top right inside the plot.
        let entries: Vec<(&str, [u8; 3])> = self
            .series
            .iter()
            .map(|s| (s.label.as_str(), s.color))
            .chain(self.hlines.iter().map(|h| (h.label.as_str(), h.color)))
            .collect();
        let lw = entries
            .iter()
            .map(|(s, _)| text_width(s, 1))
            .max()
            .unwrap_or(0)
            + 30;
        let lx = (l as f64 + pw) as i64 - lw as i64 - 6;
        for (i, (label, color)) in entries.iter().enumerate() {
            let y = t as i64 + 8 + 12 * i as i64;
            fill_rect(&mut img, lx, y + 2, lx + 18, y + 5, *color);
            draw_text(&mut img, lx + 24, y, label, 1, INK);
        }
        img
    }
}

/// A grouped bar chart: `groups[g] = (label, values per bar)`, bars coloured by `bar_labels`'
/// order, values in `[0, y_max]`.
pub fn bar_chart(
    title: &str,
    y_label: &str,
    bar_labels: &[String],
    groups: &[(String, Vec<f64>)],
    y_max: f64,
    width: usize,
    height: usize,
) -> Image {
    let mut img = blank(width, height, PAPER);
    let (l, r, t, b) = MARGIN;
    let (pw, ph) = (
        width.saturating_sub(l + r) as f64,
        height.saturating_sub(t + b) as f64,
    );
    let py = |y: f64| t as f64 + ph - (y.clamp(0.0, y_max) / y_max) * ph;
    let axis = [90, 90, 90];
    draw_line(
        &mut img,
        Vec2::new(l as f32, py(0.0) as f32),
        Vec2::new((l as f64 + pw) as f32, py(0.0) as f32),
        1.0,
        axis,
    );
    draw_line(
        &mut img,
        Vec2::new(l as f32, py(0.0) as f32),
        Vec2::new(l as f32, py(y_max) as f32),
        1.0,
        axis,
    );
    let ys = tick_step(y_max, 5);
    let mut v = 0.0;
    while v <= y_max + 1e-9 {
        let s = format_tick(v, ys);
        draw_text(
            &mut img,
            l as i64 - 8 - text_width(&s, 1) as i64,
            py(v) as i64 - 3,
            &s,
            1,
            INK,
        );
        v += ys;
    }
    let gw = pw / groups.len().max(1) as f64;
    let nb = bar_labels.len().max(1) as f64;
    let bw = (gw * 0.8 / nb).max(1.0);
    for (g, (label, values)) in groups.iter().enumerate() {
        let gx = l as f64 + g as f64 * gw + 0.1 * gw;
        for (k, &val) in values.iter().enumerate() {
            let x = gx + k as f64 * bw;
            fill_rect(
                &mut img,
                x as i64,
                py(val) as i64,
                (x + bw) as i64 - 1,
                py(0.0) as i64,
                COLORS[k % COLORS.len()],
            );
        }
        let cx = (l as f64 + (g as f64 + 0.5) * gw) as i64;
        draw_text(
            &mut img,
            cx - text_width(label, 1) as i64 / 2,
            py(0.0) as i64 + 8,
            label,
            1,
            INK,
        );
    }
    draw_text(&mut img, 8, 8, title, 2, INK);
    draw_text(&mut img, 8, t as i64 - 14, y_label, 1, INK);
    let lw = bar_labels
        .iter()
        .map(|s| text_width(s, 1))
        .max()
        .unwrap_or(0)
        + 30;
    let lx = (l as f64 + pw) as i64 - lw as i64 - 6;
    for (i, label) in bar_labels.iter().enumerate() {
        let y = t as i64 + 8 + 12 * i as i64;
        fill_rect(&mut img, lx, y, lx + 18, y + 7, COLORS[i % COLORS.len()]);
        draw_text(&mut img, lx + 24, y, label, 1, INK);
    }
    img
}

/// Mean and range (min, max) over runs of values at the same index, over the indices all runs
/// have. `runs[r][i]` may be NaN (missing); such entries are skipped (NaN if all are).
pub fn mean_and_range(runs: &[Vec<f64>]) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
    let n = runs.iter().map(Vec::len).min().unwrap_or(0);
    let mut mean = Vec::with_capacity(n);
    let (mut lo, mut hi) = (Vec::with_capacity(n), Vec::with_capacity(n));
    for i in 0..n {
        let vals: Vec<f64> = runs
            .iter()
            .map(|r| r[i])
            .filter(|v| v.is_finite())
            .collect();
        if vals.is_empty() {
            mean.push(f64::NAN);
            lo.push(f64::NAN);
            hi.push(f64::NAN);
        } else {
            mean.push(vals.iter().sum::<f64>() / vals.len() as f64);
            lo.push(vals.iter().copied().fold(f64::INFINITY, f64::min));
            hi.push(vals.iter().copied().fold(f64::NEG_INFINITY, f64::max));
        }
    }
    (mean, lo, hi)
}

/// One configuration's runs (seeds) for Fig. 5.
#[derive(Clone, Debug, PartialEq)]
pub struct Group {
    /// Legend text, e.g. "BUFFER CONTROL + INFORMED".
    pub label: String,
    /// Per seed: `metrics.csv` rows.
    pub metrics: Vec<Vec<EpisodeRow>>,
    /// Per seed: `eval.csv` rows.
    pub eval: Vec<Vec<EvalRow>>,
    /// Per seed: a final evaluation on several obstacle counts (`final-eval.json`, as written
    /// by `rearrange ablation` or `eval --json`); when present, (d) uses it instead of the last
    /// `eval.csv` rows.
    pub final_eval: Vec<Vec<crate::eval::Summary>>,
}

/// At most this many points per line (rows are thinned evenly, keeping the last).
const MAX_POINTS: usize = 400;

fn thin(n: usize) -> Vec<usize> {
    super::figures::sample_indices(n, MAX_POINTS)
}

/// A series of a group from per-seed `(x, y)` rows aligned by index: the mean over seeds, and
/// the min–max band when there are several seeds.
fn group_series(label: &str, color: [u8; 3], per_seed: Vec<Vec<(f64, f64)>>) -> Series {
    let ys: Vec<Vec<f64>> = per_seed
        .iter()
        .map(|r| r.iter().map(|p| p.1).collect())
        .collect();
    let (mean, lo, hi) = mean_and_range(&ys);
    let x0: Vec<f64> = per_seed
        .iter()
        .min_by_key(|r| r.len())
        .map(|r| r.iter().map(|p| p.0).collect())
        .unwrap_or_default();
    let idx = thin(mean.len());
    let pick = |v: &[f64]| idx.iter().map(|&i| v[i]).collect::<Vec<f64>>();
    Series {
        label: if per_seed.len() > 1 {
            format!("{label} ({} SEEDS)", per_seed.len())
        } else {
            label.to_string()
        },
        color,
        x: pick(&x0),
        y: pick(&mean),
        band: (per_seed.len() > 1).then(|| (pick(&lo), pick(&hi))),
    }
}

/// The eval rows of the smallest obstacle count present (the training count).
fn eval_at_first_count(rows: &[EvalRow]) -> Vec<&EvalRow> {
    let first = rows.iter().map(|r| r.obstacles).min();
    rows.iter().filter(|r| Some(r.obstacles) == first).collect()
}

/// Per seed of a group, the `(x, y)` points of one panel.
type PointsOf = dyn Fn(&Group) -> Vec<Vec<(f64, f64)>>;

/// The bars of Fig. 5 (d): for each obstacle count (ascending), one success rate per group, the
/// mean over the group's seeds of the final evaluation (`final_eval`) where the group has one
/// for that count, else of each seed's last `eval.csv` row of that count (0 if neither).
pub fn final_success_bars(groups: &[Group]) -> Vec<(String, Vec<f64>)> {
    let during = groups.iter().flat_map(|g| g.eval.iter().flatten());
    let finals = groups.iter().flat_map(|g| g.final_eval.iter().flatten());
    let mut counts: Vec<u32> = during
        .map(|r| r.obstacles)
        .chain(finals.map(|s| s.obstacles as u32))
        .collect();
    counts.sort_unstable();
    counts.dedup();
    counts
        .iter()
        .map(|&n| {
            let vals = groups
                .iter()
                .map(|g| {
                    let from_final: Vec<f64> = g
                        .final_eval
                        .iter()
                        .filter_map(|set| {
                            set.iter()
                                .find(|s| s.obstacles as u32 == n)
                                .map(|s| s.success_rate)
                        })
                        .collect();
                    let finals: Vec<f64> = if from_final.is_empty() {
                        g.eval
                            .iter()
                            .filter_map(|rows| {
                                rows.iter()
                                    .rev()
                                    .find(|r| r.obstacles == n)
                                    .map(|r| r.success_rate)
                            })
                            .collect()
                    } else {
                        from_final
                    };
                    if finals.is_empty() {
                        0.0
                    } else {
                        finals.iter().sum::<f64>() / finals.len() as f64
                    }
                })
                .collect();
            (format!("{n} OBSTACLES"), vals)
        })
        .collect()
}

/// The paper's Fig. 5: (a) success share in the replay buffer, (b) evaluation success rate,
/// (c) mean actions per successful evaluation episode, with optional human and planner lines,
/// (d) final success rate for each evaluated obstacle count. Each `width × height`.
pub fn fig5(
    groups: &[Group],
    human: Option<f64>,
    planner: Option<f64>,
    width: usize,
    height: usize,
) -> [Image; 4] {
    let color = |i: usize| COLORS[i % COLORS.len()];
    let series = |f: &PointsOf| -> Vec<Series> {
        groups
            .iter()
            .enumerate()
            .map(|(i, g)| group_series(&g.label, color(i), f(g)))
            .collect()
    };
    let a = Chart {
        title: "(A) SUCCESS SHARE IN THE REPLAY BUFFER".into(),
        x_label: "TRAINING EPISODES".into(),
        y_label: "SUCCESSFUL EXPERIENCES / BUFFER".into(),
        series: series(&|g| {
            g.metrics
                .iter()
                .map(|rows| {
                    rows.iter()
                        .map(|r| (f64::from(r.episode), r.buffer_success_ratio))
                        .collect()
                })
                .collect()
        }),
        hlines: vec![],
        y_range: Some((0.0, 1.0)),
    };
    let b = Chart {
        title: "(B) EVALUATION SUCCESS RATE".into(),
        x_label: "TRAINING EPISODES".into(),
        y_label: "SUCCESS RATE".into(),
        series: series(&|g| {
            g.eval
                .iter()
                .map(|rows| {
                    eval_at_first_count(rows)
                        .iter()
                        .map(|r| (f64::from(r.episode), r.success_rate))
                        .collect()
                })
                .collect()
        }),
        hlines: vec![],
        y_range: Some((0.0, 1.0)),
    };
    let mut hlines = Vec::new();
    if let Some(h) = human {
        hlines.push(HLine {
            label: "HUMAN".into(),
            y: h,
            color: [60, 60, 60],
        });
    }
    if let Some(p) = planner {
        hlines.push(HLine {
            label: "PLANNER".into(),
            y: p,
            color: [230, 150, 0],
        });
    }
    let c = Chart {
        title: "(C) ACTIONS PER SUCCESSFUL EPISODE".into(),
        x_label: "TRAINING EPISODES".into(),
        y_label: "MEAN ACTIONS".into(),
        series: series(&|g| {
            g.eval
                .iter()
                .map(|rows| {
                    eval_at_first_count(rows)
                        .iter()
                        .map(|r| {
                            (
                                f64::from(r.episode),
                                r.mean_steps_success.unwrap_or(f64::NAN),
                            )
                        })
                        .collect()
                })
                .collect()
        }),
        hlines,
        y_range: None,
    };
    let bars = final_success_bars(groups);
    let labels: Vec<String> = groups.iter().map(|g| g.label.clone()).collect();
    let d = bar_chart(
        "(D) SUCCESS RATE BY OBSTACLES (LAST EVAL)",
        "SUCCESS RATE",
        &labels,
        &bars,
        1.0,
        width,
        height,
    );
    [
        a.draw(width, height),
        b.draw(width, height),
        c.draw(width, height),
        d,
    ]
}

/// Result of [`sampler_figure`].
#[derive(Clone, Debug, PartialEq)]
pub struct SamplerFigure {
    /// The picture.
    pub image: Image,
    /// Uniform random walks that ended in a collision.
    pub uniform_collisions: usize,
    /// Informed random walks that ended in a collision.
    pub informed_collisions: usize,
    /// Walks of each kind.
    pub walks: usize,
}

/// The paper's Fig. 4 for `scene`: the potential field U (darker = higher) over the top-down
/// view, the informed action probabilities as five arrows (length ∝ P(a|p)) at points of a
/// 5 cm grid, and `walks` uniform (red) and `walks` informed (blue) random walks of the tool
/// from the scene's start (pure exploration episodes in the simulator, until they end), with
/// their collision counts. Walk `i` of either kind draws its actions from the Pcg64 stream
/// `(seed, i)`, so the picture is a pure function of its arguments.
pub fn sampler_figure(
    scene: &crate::sim::Scene,
    sampler: &crate::dqn::sampler::InformedSampler,
    walks: usize,
    seed: u64,
    size: usize,
) -> Result<SamplerFigure, super::figures::FigureError> {
    use crate::dqn::sampler::ExplorationSampler;
    use crate::render::{Camera, Renderer};
    use crate::sim::{Env, EnvConfig, Outcome};
    use glam::Vec3;
    use rand_core::SeedableRng;

    let state = scene.initial_state();
    let g = state.geometry;
    let camera = Camera::top_down(&g);
    let mut renderer = Renderer::try_new(camera, size, size, 2)
        .map_err(|e| super::figures::FigureError::Invalid(e.to_string()))?;
    let mut img = Image::new(size, size);
    renderer.render(&state, &mut img);
    let project = |p: Vec2| {
        camera
            .project(Vec3::new(p.x, p.y, 0.0), size, size)
            .map_or(Vec2::ZERO, |(q, _)| q)
    };
    // Step 1: the potential as a darkening of the surface pixels (pixel → surface point by
    // inverting the linear top-down projection).
    let (p0, p1) = (project(Vec2::ZERO), project(g.surface));
    let to_world = |px: f32, py: f32| {
        Vec2::new(
            (px - p0.x) / (p1.x - p0.x) * g.surface.x,
            (py - p0.y) / (p1.y - p0.y) * g.surface.y,
        )
    };
    let peak = state
        .obstacles
        .iter()
        .map(|o| sampler.potential(&state.obstacles, o.pos))
        .fold(1e-12f64, f64::max);
    for y in 0..size {
        for x in 0..size {
            let w = to_world(x as f32 + 0.5, y as f32 + 0.5);
            if w.x < 0.0 || w.y < 0.0 || w.x > g.surface.x || w.y > g.surface.y {
                continue;
            }
            let u = (sampler.potential(&state.obstacles, w) / peak).clamp(0.0, 1.0);
            let k = 3 * (y * size + x);
            for c in 0..3 {
                let shade = [120.0, 40.0, 160.0][c];
                let v = img.data[k + c] as f64;
                img.data[k + c] = (v + (shade - v) * 0.8 * u.sqrt()) as u8;
            }
        }
    }
    // Step 2: the walks.
    let env_cfg = EnvConfig::default();
    let mut env = Env::new(env_cfg);
    let informed = ExplorationSampler::Informed(*sampler);
    let mut collisions = [0usize; 2];
    let colors = [[220, 40, 30], [30, 70, 220]];
    let scale = size as f32 / 256.0;
    for (kind, explorer) in [ExplorationSampler::Uniform, informed].iter().enumerate() {
        for i in 0..walks {
            env.reset_to(scene)
                .map_err(|e| super::figures::FigureError::Invalid(e.to_string()))?;
            let mut rng = rand_pcg::Pcg64::seed_from_u64(seed.wrapping_mul(1_000_003) ^ i as u64);
            let mut path = vec![project(env.state().tool)];
            loop {
                let a = explorer.sample(env.state(), &mut rng);
                let end = env.step(a).outcome;
                path.push(project(env.state().tool));
                if let Some(o) = end {
                    collisions[kind] += (o == Outcome::Collision) as usize;
                    break;
                }
            }
            draw_polyline(&mut img, &path, scale.max(1.0), colors[kind]);
        }
    }
    // Step 3: the arrows of P(a|p) on a 5 cm grid.
    let mut y = 2.5f32;
    while y < g.surface.y {
        let mut x = 2.5f32;
        while x < g.surface.x {
            let p = Vec2::new(x, y);
            let probs = sampler.probabilities(&state.obstacles, p);
            let from = project(p);
            for (a, pr) in crate::sim::Action::ALL.iter().zip(probs) {
                let to = project(p + a.direction() * (4.0 * pr as f32));
                draw_line(&mut img, from, to, scale.max(1.0), [20, 20, 20]);
            }
            x += 5.0;
        }
        y += 5.0;
    }
    // Step 4: legend with the counts.
    let header = 2 * 7 + 2 * 12 + 16;
    let mut out = blank(size, size + header, PAPER);
    super::figures::blit(&mut out, &img, 0, header as i64);
    draw_text(&mut out, 6, 4, "INFORMED ACTION SAMPLING", 2, INK);
    let lines = [
        (
            format!("UNIFORM WALKS: {}/{walks} COLLIDE", collisions[0]),
            colors[0],
        ),
        (
            format!("INFORMED WALKS: {}/{walks} COLLIDE", collisions[1]),
            colors[1],
        ),
    ];
    for (i, (text, color)) in lines.iter().enumerate() {
        let y = 24 + 12 * i as i64;
        fill_rect(&mut out, 6, y + 2, 24, y + 5, *color);
        draw_text(&mut out, 30, y, text, 1, INK);
    }
    Ok(SamplerFigure {
        image: out,
        uniform_collisions: collisions[0],
        informed_collisions: collisions[1],
        walks,
    })
}
