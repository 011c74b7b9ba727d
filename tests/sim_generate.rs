//! Contract: the scene generators are pure functions of the seed (snapshots of fixed seeds pin
//! them across machines and versions) and every scene they make meets the guarantees documented
//! in `rearrange::sim::generate`: valid, tool at the middle of the near edge, object in front
//! of the tool, target ahead of the object, clearances; in training scenes exactly 2 obstacles,
//! one of them directly between object and target, with lanes to pass; in test scenes N random
//! obstacles. A rejection predicate picks the next scene of the same seed's stream.

use glam::Vec2;
use rearrange::sim::Scene;
use rearrange::sim::generate::{self, GenConfig, test_scene, train_scene, train_scene_where};
use rearrange::sim::geom::{disc_square_separation, squares_separation};

const SEEDS: u64 = 300;

#[test]
fn snapshot_training_scenes() {
    let cfg = GenConfig::default();
    for seed in [1u64, 2, 3] {
        insta::assert_snapshot!(
            format!("sim_train_seed_{seed}"),
            train_scene(seed, &cfg).to_json()
        );
    }
}

#[test]
fn snapshot_test_scenes() {
    let cfg = GenConfig::default();
    for n in [2usize, 3, 4] {
        insta::assert_snapshot!(
            format!("sim_test_seed_1_obstacles_{n}"),
            test_scene(1, n, &cfg).to_json()
        );
    }
}

/// The guarantees common to both distributions, checked independently of the generator's code.
fn check_common(s: &Scene, cfg: &GenConfig, what: &str) {
    s.validate()
        .unwrap_or_else(|e| panic!("{what}: invalid: {e}"));
    let g = cfg.geometry;
    assert_eq!(s.surface, g.surface, "{what}");
    assert_eq!(
        s.tool,
        Vec2::new(0.5 * g.surface.x, g.tool_radius),
        "{what}: tool start"
    );
    assert!(
        (s.object.pos.x - s.tool.x).abs() <= cfg.object_lateral,
        "{what}: object not in front of the tool"
    );
    assert!(
        (cfg.object_y[0]..=cfg.object_y[1]).contains(&s.object.pos.y),
        "{what}: object y"
    );
    assert!(
        s.target.y - s.object.pos.y >= cfg.target_ahead,
        "{what}: target not ahead of the object"
    );
    let half = 0.5 * g.cube_size + cfg.edge_clearance;
    for c in std::iter::once(&s.object).chain(&s.obstacles) {
        assert_eq!(c.yaw, 0.0, "{what}");
        let p = c.pos;
        assert!(
            p.x >= half && p.x <= g.surface.x - half && p.y >= half && p.y <= g.surface.y - half,
            "{what}: {p} too close to an edge"
        );
    }
    let t = 0.5 * g.target_size + cfg.edge_clearance;
    assert!(
        s.target.x >= t && s.target.x <= g.surface.x - t && s.target.y <= g.surface.y - t,
        "{what}: target near an edge"
    );
    let cubes: Vec<Vec2> = std::iter::once(s.object.pos)
        .chain(s.obstacles.iter().map(|o| o.pos))
        .collect();
    for (i, a) in cubes.iter().enumerate() {
        assert!(
            disc_square_separation(s.tool, g.tool_radius, *a, 0.0, g.cube_size)
                >= cfg.body_clearance - 1e-4,
            "{what}: cube {i} near the tool"
        );
        for b in &cubes[i + 1..] {
            let gap = squares_separation(*a, 0.0, g.cube_size, *b, 0.0, g.cube_size);
            assert!(
                gap >= cfg.body_clearance - 1e-4,
                "{what}: cubes {a} and {b} only {gap} cm apart"
            );
        }
    }
    for o in &s.obstacles {
        let gap = squares_separation(o.pos, 0.0, g.cube_size, s.target, 0.0, g.target_size);
        assert!(
            gap >= cfg.body_clearance - 1e-4,
            "{what}: obstacle {} on the target marker",
            o.pos
        );
    }
    // Positions are on the 0.01 cm grid.
    for p in cubes.iter().chain([&s.target]) {
        for v in [p.x, p.y] {
            assert_eq!((v * 100.0).round() / 100.0, v, "{what}: {v} not rounded");
        }
    }
}

/// Fraction along the object→target segment and sideways offset of point `p`.
fn along_and_across(s: &Scene, p: Vec2) -> (f32, f32) {
    let a = s.object.pos;
    let d = s.target - a;
    let len = d.length();
    let u = d / len;
    (
        (p - a).dot(u) / len,
        (p - a).dot(Vec2::new(-u.y, u.x)).abs(),
    )
}

#[test]
fn training_scenes_meet_their_guarantees() {
    let cfg = GenConfig::default();
    let lane = cfg.geometry.cube_size + 2.0 * cfg.geometry.tool_radius + 1.0;
    let mut blocker_index = [0usize; 2];
    for seed in 0..SEEDS {
        let s = train_scene(seed, &cfg);
        let what = format!("train seed {seed}");
        check_common(&s, &cfg, &what);
        assert_eq!(s.obstacles.len(), 2, "{what}");
        // Some obstacle is directly between: it blocks the object's straight path (offset less
        // than a cube) around the middle of the way.
        let blocking: Vec<usize> = (0..2)
            .filter(|&i| {
                let (t, off) = along_and_across(&s, s.obstacles[i].pos);
                (0.3 - 1e-3..=0.7 + 1e-3).contains(&t) && off <= 0.5 * cfg.geometry.cube_size + 1e-3
            })
            .collect();
        assert!(
            !blocking.is_empty(),
            "{what}: no obstacle between object and target"
        );
        blocker_index[blocking[0]] += 1;
        // Lanes: obstacles far enough apart to pass between, and room beside the blocker.
        let gap = squares_separation(s.obstacles[0].pos, 0.0, 4.0, s.obstacles[1].pos, 0.0, 4.0);
        assert!(gap >= lane - 1e-4, "{what}: obstacles only {gap} cm apart");
        let b = s.obstacles[blocking[0]].pos;
        let side_room = (b.x - 2.0).max(s.surface.x - b.x - 2.0);
        assert!(
            side_room >= lane - 1e-4,
            "{what}: no room beside the blocker"
        );
    }
    // The blocker's place in the list is random.
    assert!(
        blocker_index[0] > SEEDS as usize / 4 && blocker_index[1] > SEEDS as usize / 4,
        "{blocker_index:?}"
    );
}

#[test]
fn test_scenes_meet_their_guarantees() {
    let cfg = GenConfig::default();
    for n in [2usize, 3, 4] {
        for seed in 0..SEEDS {
            let s = test_scene(seed, n, &cfg);
            let what = format!("test seed {seed}, {n} obstacles");
            check_common(&s, &cfg, &what);
            assert_eq!(s.obstacles.len(), n, "{what}");
        }
    }
}

#[test]
fn test_scenes_do_not_follow_the_between_rule() {
    // Without the rule, many test scenes have no obstacle between object and target.
    let cfg = GenConfig::default();
    let free = (0..SEEDS)
        .filter(|&seed| {
            let s = test_scene(seed, 2, &cfg);
            s.obstacles.iter().all(|o| {
                let (t, off) = along_and_across(&s, o.pos);
                !((0.0..=1.0).contains(&t) && off < cfg.geometry.cube_size)
            })
        })
        .count();
    assert!(
        free > SEEDS as usize / 4,
        "only {free} of {SEEDS} test scenes are unobstructed"
    );
}

#[test]
fn same_seed_same_scene_different_seed_different_scene() {
    let cfg = GenConfig::default();
    for seed in 0..20 {
        assert_eq!(train_scene(seed, &cfg), train_scene(seed, &cfg));
        assert_eq!(test_scene(seed, 3, &cfg), test_scene(seed, 3, &cfg));
        assert_ne!(train_scene(seed, &cfg), train_scene(seed + 1, &cfg));
    }
    // Train and test streams are separate.
    assert_ne!(train_scene(5, &cfg).object, test_scene(5, 2, &cfg).object);
}

#[test]
fn a_rejection_predicate_picks_the_next_scene_of_the_same_stream() {
    let cfg = GenConfig::default();
    let first = train_scene(9, &cfg);
    // Reject exactly the first acceptable scene: the result is the second, and reproducible.
    let mut calls = 0;
    let second = train_scene_where(9, &cfg, |s| {
        calls += 1;
        s != &first
    })
    .unwrap();
    assert_eq!(calls, 2);
    assert_ne!(second, first);
    assert_eq!(train_scene_where(9, &cfg, |s| s != &first).unwrap(), second);
    // A predicate that accepts nothing exhausts the attempts with an error, not a panic.
    let small = GenConfig {
        max_attempts: 50,
        ..GenConfig::default()
    };
    let err = train_scene_where(9, &small, |_| false).unwrap_err();
    assert!(
        err.to_string()
            .contains("no acceptable training scene for seed 9 in 50 attempts"),
        "{err}"
    );
    let err = generate::test_scene_where(9, 3, &small, |_| false).unwrap_err();
    assert_eq!(err.distribution, "test");
}

#[test]
fn an_impossible_configuration_is_an_error() {
    // The target cannot be 40 cm ahead on a 30 cm deep surface.
    let cfg = GenConfig {
        target_ahead: 40.0,
        max_attempts: 100,
        ..GenConfig::default()
    };
    assert!(generate::try_train_scene(0, &cfg).is_err());
    assert!(generate::try_test_scene(0, 2, &cfg).is_err());
}
