//! Contract of the near distribution (`rearrange::sim::generate::near_scene`, ours, issue 43):
//! a pure function of the seed (snapshots pin it), every scene valid with the tool at the middle
//! of the near edge, the object in front of it, the target `near_distance` from the object
//! within `near_angle` of straight ahead, `train_obstacles` obstacles none of them on the
//! straight path; and adding it changed neither the training nor the test distribution (their
//! own snapshots in `sim_generate` still pass).

use glam::Vec2;
use rearrange::sim::generate::{
    self, Distribution, GenConfig, near_scene, off_near_path, try_scene,
};

#[test]
fn snapshot_near_scenes() {
    let cfg = GenConfig::default();
    for seed in [1u64, 2] {
        insta::assert_snapshot!(
            format!("sim_near_seed_{seed}"),
            near_scene(seed, &cfg).to_json()
        );
    }
}

#[test]
fn near_scenes_meet_their_guarantees() {
    for (lo, hi) in [(3.0f32, 12.0f32), (3.0, 3.0), (10.0, 20.0)] {
        let cfg = GenConfig {
            near_distance: [lo, hi],
            ..GenConfig::default()
        };
        let g = cfg.geometry;
        let mut below_ten = 0;
        for seed in 0..300u64 {
            let s = near_scene(seed, &cfg);
            let what = format!("near [{lo}, {hi}] seed {seed}");
            s.validate().unwrap_or_else(|e| panic!("{what}: {e}"));
            assert_eq!(
                s.tool,
                Vec2::new(0.5 * g.surface.x, g.tool_radius),
                "{what}"
            );
            assert!(
                (s.object.pos.x - s.tool.x).abs() <= cfg.object_lateral,
                "{what}"
            );
            assert!((7.0..=13.0).contains(&s.object.pos.y), "{what}");
            let v = s.target - s.object.pos;
            let d = v.length();
            // Positions are rounded to 0.01 cm, so the distance is within 0.015 cm of its range.
            assert!(d >= lo - 0.015 && d <= hi + 0.015, "{what}: distance {d}");
            let angle = v.x.atan2(v.y).to_degrees().abs();
            assert!(angle <= cfg.near_angle + 0.5, "{what}: angle {angle}");
            assert_eq!(s.obstacles.len(), 2, "{what}");
            for o in &s.obstacles {
                let p = o.pos;
                // Independently of the generator: distance from p to the segment.
                let t = ((p - s.object.pos).dot(v) / v.length_squared()).clamp(0.0, 1.0);
                let off = (p - (s.object.pos + v * t)).length();
                assert!(
                    off >= g.cube_size + cfg.body_clearance - 1e-3,
                    "{what}: {p} on the path"
                );
                assert!(off_near_path(&s, p, &cfg));
            }
            below_ten += usize::from(d < 10.0);
        }
        if hi <= 10.0 {
            assert_eq!(below_ten, 300);
        }
    }
}

#[test]
fn near_scenes_are_their_own_stream_and_reachable_through_try_scene() {
    let cfg = GenConfig::default();
    assert_eq!(near_scene(5, &cfg), near_scene(5, &cfg));
    assert_ne!(near_scene(5, &cfg), near_scene(6, &cfg));
    assert_eq!(
        try_scene(Distribution::Near, 5, 2, &cfg).unwrap(),
        near_scene(5, &cfg)
    );
    // The near scene of a seed is not the training or test scene of that seed.
    assert_ne!(near_scene(5, &cfg), generate::train_scene(5, &cfg));
    assert_ne!(
        near_scene(5, &cfg).target,
        generate::test_scene(5, 2, &cfg).target
    );
    // Easy scenes: the training distribution has none closer than 11 cm, the near one all.
    let closest_train = (0..300)
        .map(|s| {
            let t = generate::train_scene(s, &cfg);
            (t.target - t.object.pos).length()
        })
        .fold(f32::INFINITY, f32::min);
    assert!(closest_train > 11.0, "{closest_train}");
}

#[test]
fn an_impossible_near_config_is_an_error() {
    let cfg = GenConfig {
        near_distance: [39.0, 40.0],
        max_attempts: 50,
        ..GenConfig::default()
    };
    let e = generate::try_near_scene(1, &cfg).unwrap_err();
    assert_eq!(e.distribution, "near");
}
