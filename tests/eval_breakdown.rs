//! `eval --breakdown` (`rearrange::eval::breakdown`, ours): the straight-path predicate agrees
//! with the generators (near scenes always free, training scenes never) and with a distance to
//! the segment computed here; the bands partition a set's episodes, each episode in the band of
//! its own scene, with each band's counts those of its episodes.

use proptest::prelude::*;
use rearrange::eval::{Distribution, EpisodeRecord, breakdown, eval_scenes, push_distance};
use rearrange::sim::generate::{GenConfig, straight_path_free};
use rearrange::sim::{Outcome, Scene};

/// The distance from `p` to the object→target segment of `s`, computed here.
fn off_segment(s: &Scene, p: glam::Vec2) -> f32 {
    let (a, v) = (s.object.pos, s.target - s.object.pos);
    let t = ((p - a).dot(v) / v.length_squared()).clamp(0.0, 1.0);
    (p - (a + v * t)).length()
}

#[test]
fn the_straight_path_is_free_on_near_scenes_and_blocked_on_training_scenes() {
    let cfg = GenConfig::default();
    for (distribution, free) in [(Distribution::Near, true), (Distribution::Train, false)] {
        for s in eval_scenes(0, 100, 2, distribution, &cfg) {
            assert_eq!(straight_path_free(&s, &cfg), free, "{distribution:?}");
        }
    }
    // Test scenes hold both kinds, each as the distance to the segment says.
    let mut kinds = [0; 2];
    for s in eval_scenes(0, 300, 2, Distribution::Test, &cfg) {
        let free = s
            .obstacles
            .iter()
            .all(|o| off_segment(&s, o.pos) >= s.cube_size + cfg.body_clearance);
        assert_eq!(straight_path_free(&s, &cfg), free);
        kinds[usize::from(free)] += 1;
    }
    assert!(kinds[0] > 10 && kinds[1] > 100, "blocked / free: {kinds:?}");
}

fn record(scene: usize, outcome: Outcome, steps: u32) -> EpisodeRecord {
    EpisodeRecord {
        scene,
        obstacles: 2,
        outcome,
        steps,
        episode_return: 0.0,
        actions: None,
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(16))]
    #[test]
    fn the_bands_partition_the_episodes(
        outcomes in proptest::collection::vec(0usize..5, 1..120),
        offset in 0usize..100,
    ) {
        let cfg = GenConfig::default();
        let scenes = eval_scenes(3, 220, 2, Distribution::Test, &cfg);
        // Episodes on scenes offset, offset + 1, ... (a subset of the set, as any caller may pass).
        let records: Vec<EpisodeRecord> = outcomes
            .iter()
            .enumerate()
            .map(|(i, &o)| record(offset + i, Outcome::ALL[o], 10 + i as u32))
            .collect();
        let bands = breakdown(2, &scenes, &records, &cfg);
        let (mut in_bands, mut in_kinds) = (0, 0);
        for b in &bands {
            let members: Vec<&EpisodeRecord> = records
                .iter()
                .filter(|r| {
                    let s = &scenes[r.scene];
                    let d = push_distance(s);
                    straight_path_free(s, &cfg) == b.path_free
                        && b.holds_distance(d)
                })
                .collect();
            prop_assert!(!members.is_empty(), "{}: an empty band", b.band);
            prop_assert_eq!(b.summary.scenes, members.len(), "{}", b.band);
            let wins = members.iter().filter(|r| r.outcome == Outcome::Success).count();
            prop_assert_eq!(b.summary.successes, wins, "{}", b.band);
            let timeouts = members.iter().filter(|r| r.outcome == Outcome::Timeout).count();
            prop_assert_eq!(b.summary.timeouts, timeouts, "{}", b.band);
            if b.is_whole_kind() { in_kinds += members.len() } else { in_bands += members.len() }
        }
        prop_assert_eq!(in_bands, records.len());
        prop_assert_eq!(in_kinds, records.len());
    }
}

#[test]
fn band_labels_name_their_ranges() {
    let cfg = GenConfig::default();
    let scenes = eval_scenes(0, 300, 2, Distribution::Test, &cfg);
    let records: Vec<EpisodeRecord> = (0..300).map(|i| record(i, Outcome::Timeout, 150)).collect();
    let labels: Vec<String> = breakdown(2, &scenes, &records, &cfg)
        .iter()
        .map(|b| b.band.clone())
        .collect();
    assert_eq!(
        labels,
        [
            "free, < 15 cm",
            "free, 15–20 cm",
            "free, 20–25 cm",
            "free, ≥ 25 cm",
            "free, all",
            "blocked, < 15 cm",
            "blocked, 15–20 cm",
            "blocked, 20–25 cm",
            "blocked, ≥ 25 cm",
            "blocked, all",
        ]
    );
}

#[test]
fn a_report_row_reads_one_band_of_breakdown_files() {
    use rearrange::report::tables::{TableSpec, figure_text, results_table};
    let cfg = GenConfig::default();
    let scenes = eval_scenes(0, 300, 2, Distribution::Test, &cfg);
    let d = std::env::temp_dir().join(format!("rearrange-breakdown-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    // Two files: every third episode a success, then every second one.
    let mut expected = (0, 0);
    for (name, every) in [("a.json", 3), ("b.json", 2)] {
        let records: Vec<EpisodeRecord> = (0..300)
            .map(|i| {
                let o = if i % every == 0 {
                    Outcome::Success
                } else {
                    Outcome::Timeout
                };
                record(i, o, 20)
            })
            .collect();
        let bands = breakdown(2, &scenes, &records, &cfg);
        let band = bands.iter().find(|b| b.band == "free, 15–20 cm").unwrap();
        expected.0 += band.summary.successes;
        expected.1 += band.summary.scenes;
        std::fs::write(d.join(name), serde_json::to_string(&bands).unwrap()).unwrap();
    }
    let spec = |band: &str| {
        format!(
            "obstacles = [2]\n[[rows]]\nlabel = \"r\"\nfiles = [\"a.json\", \"b.json\"]\nband = \"{band}\"\n\
             [[figures]]\nname = \"f\"\nfiles = [\"a.json\", \"b.json\"]\nobstacles = 2\nband = \"{band}\"\nform = \"count\"\n"
        )
    };
    std::fs::write(d.join("s.toml"), spec("free, 15–20 cm")).unwrap();
    let loaded = TableSpec::load(&d.join("s.toml")).unwrap();
    let table = results_table(&loaded, &d).unwrap();
    let interval =
        rearrange::eval::wilson(expected.0 as u64, expected.1 as u64, rearrange::eval::Z95);
    let rate = format!(
        "{:.1} % [{:.1}, {:.1}]",
        100.0 * expected.0 as f64 / expected.1 as f64,
        100.0 * interval.low,
        100.0 * interval.high
    );
    assert!(table.contains(&format!("| r | {rate} |")), "{table}");
    assert_eq!(
        figure_text(&loaded.figures[0], &d).unwrap(),
        format!("{} of {} ({rate})", expected.0, expected.1)
    );
    // A band no file has is refused, naming the file and the band.
    std::fs::write(d.join("s.toml"), spec("free, 3–4 cm")).unwrap();
    let loaded = TableSpec::load(&d.join("s.toml")).unwrap();
    let err = results_table(&loaded, &d).unwrap_err().to_string();
    assert!(
        err.contains("a.json") && err.contains("band `free, 3–4 cm`"),
        "{err}"
    );
    let _ = std::fs::remove_dir_all(&d);
}
