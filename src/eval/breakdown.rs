//! Success by how hard a scene is (ours, beyond the paper; `eval --breakdown`): whether the
//! straight object→target path is free of obstacles ([`straight_path_free`]) and how long it is.
//!
//! The test distribution mixes scenes a straight push solves with scenes that need a detour,
//! and short pushes with long ones; one success rate over all of them hides which kind a policy
//! fails on. Each band is summarised as a whole set is ([`summarize`]), so its interval is the
//! same Wilson interval.

use serde::{Deserialize, Serialize};

use crate::sim::Scene;
use crate::sim::generate::{GenConfig, straight_path_free};
use crate::sim::reward::dist;

use super::episodes::{EpisodeRecord, Summary, summarize};
use super::sets::{TABLE_HEADER, summary_cells};

/// Edges of the object–target distance bands, cm: below 15, 15–20, 20–25, and 25 or more
/// (test scenes span about 10–33 cm).
pub const DISTANCE_EDGES: [f64; 3] = [15.0, 20.0, 25.0];

/// The episodes of one band: scenes with a free or a blocked straight path and an
/// object–target distance in `[min_cm, max_cm)` (`None`: unbounded on that side; both `None`:
/// every distance of that path kind). One element of an `eval --breakdown-json` file.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Band {
    /// The label ([`band_label`]), as written in the file (what a report row names).
    pub band: String,
    /// Whether the straight path is free of obstacles.
    pub path_free: bool,
    /// Least distance of the band, cm.
    pub min_cm: Option<f64>,
    /// Distances of the band are below this, cm.
    pub max_cm: Option<f64>,
    /// The band's episodes summarised as a set.
    #[serde(flatten)]
    pub summary: Summary,
}

/// A short label: `free, 15–20 cm`, `blocked, ≥ 25 cm`, `free, < 15 cm`, `free, all`.
pub fn band_label(path_free: bool, min_cm: Option<f64>, max_cm: Option<f64>) -> String {
    let path = if path_free { "free" } else { "blocked" };
    match (min_cm, max_cm) {
        (None, None) => format!("{path}, all"),
        (None, Some(hi)) => format!("{path}, < {hi} cm"),
        (Some(lo), None) => format!("{path}, ≥ {lo} cm"),
        (Some(lo), Some(hi)) => format!("{path}, {lo}–{hi} cm"),
    }
}

impl Band {
    /// Whether an object–target distance `d` (cm) is in the band's range.
    pub fn holds_distance(&self, d: f64) -> bool {
        self.min_cm.is_none_or(|lo| d >= lo) && self.max_cm.is_none_or(|hi| d < hi)
    }

    /// Whether this is a whole path kind (every distance).
    pub fn is_whole_kind(&self) -> bool {
        self.min_cm.is_none() && self.max_cm.is_none()
    }
}

/// The object–target distance of `scene`, cm.
pub fn push_distance(scene: &Scene) -> f64 {
    dist(scene.object.pos, scene.target)
}

/// The bands of one evaluation set: `records[i]` the episode on `scenes[r.scene]`, all with
/// `obstacles` obstacles. For a free path, then a blocked one: each distance band that holds a
/// scene, then the path kind as a whole (if it holds a scene). Every episode is in exactly one
/// distance band and one path kind.
///
/// # Panics
/// If a record's scene index is outside `scenes`.
pub fn breakdown(
    obstacles: usize,
    scenes: &[Scene],
    records: &[EpisodeRecord],
    cfg: &GenConfig,
) -> Vec<Band> {
    let mut ranges: Vec<(Option<f64>, Option<f64>)> = Vec::new();
    let mut lo = None;
    for &edge in &DISTANCE_EDGES {
        ranges.push((lo, Some(edge)));
        lo = Some(edge);
    }
    ranges.push((lo, None));
    ranges.push((None, None));
    // Each episode's scene, classified once: (path free, distance).
    let classes: Vec<(bool, f64)> = records
        .iter()
        .map(|r| {
            let scene = &scenes[r.scene];
            (straight_path_free(scene, cfg), push_distance(scene))
        })
        .collect();
    let mut bands = Vec::new();
    for path_free in [true, false] {
        for &(min_cm, max_cm) in &ranges {
            let mut band = Band {
                band: band_label(path_free, min_cm, max_cm),
                path_free,
                min_cm,
                max_cm,
                summary: Summary::default(),
            };
            let inside: Vec<EpisodeRecord> = records
                .iter()
                .zip(&classes)
                .filter(|(_, (free, d))| *free == path_free && band.holds_distance(*d))
                .map(|(r, _)| r.clone())
                .collect();
            if !inside.is_empty() {
                band.summary = summarize(obstacles, &inside);
                bands.push(band);
            }
        }
    }
    bands
}

/// One printed row of a band: its label, then the cells of an evaluation table's row
/// ([`summary_cells`]).
pub fn band_row(b: &Band) -> String {
    format!("{:>18}  {}", b.band, summary_cells(&b.summary))
}

/// The header of [`band_row`]s: [`TABLE_HEADER`] with the first column renamed and widened.
pub fn band_header() -> String {
    let rest = TABLE_HEADER.trim_start_matches("obstacles");
    format!("{:>18}{rest}", "straight path")
}
