//! Contract: bad scenes are rejected, never accepted and never a panic, with an error naming
//! the field (and the file) and the allowed range: overlapping bodies, bodies off the surface,
//! negative or NaN or infinite sizes, unknown fields, missing fields, truncated JSON. Good
//! scene files (fixtures/scenes/example.json, minimal.json) load, and `Env::reset_to` refuses
//! what `Scene::validate` refuses.

use glam::Vec2;
use rearrange::sim::{Cube, Env, EnvConfig, Scene, SceneError};
use std::path::Path;

fn fixture(name: &str) -> std::path::PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("fixtures/scenes")
        .join(name)
}

fn good() -> Scene {
    Scene::load(&fixture("example.json")).expect("example.json is valid")
}

/// The error's message for `scene`, which must be invalid.
fn invalid(scene: &Scene) -> String {
    match scene.validate() {
        Err(e @ SceneError::Invalid { .. }) => e.to_string(),
        other => panic!("expected a validation error, got {other:?}"),
    }
}

#[test]
fn good_fixtures_load() {
    let s = good();
    assert_eq!(s.obstacles.len(), 2);
    assert_eq!(s.obstacles[1].yaw, 0.3);
    assert!(s.distractor.is_some());
    let m = Scene::load(&fixture("minimal.json")).unwrap();
    assert_eq!(
        m.obstacles,
        s.obstacles
            .iter()
            .map(|c| Cube::at(c.pos))
            .collect::<Vec<_>>()
    );
}

#[test]
fn bad_fixture_files_name_the_file_and_the_field() {
    let cases = [
        (
            "bad_overlap.json",
            "obstacles[1]: overlaps obstacles[0] by 1.500 cm",
        ),
        (
            "bad_outside.json",
            "obstacles[0].pos.x: 49 cm is not in the allowed range [2, 48] cm",
        ),
        (
            "bad_negative_size.json",
            "cube_size: -4 cm is not in the allowed range [0.5, 20] cm",
        ),
        (
            "bad_unknown_field.json",
            "unknown field `gravity`, expected one of",
        ),
        ("bad_truncated.json", "EOF while parsing"),
    ];
    for (file, expected) in cases {
        let err = Scene::load(&fixture(file)).expect_err(file).to_string();
        assert!(
            err.starts_with("scene file ") && err.contains(file),
            "{file}: {err}"
        );
        assert!(err.contains(expected), "{file}: {err}");
    }
    let err = Scene::load(&fixture("no_such_file.json"))
        .unwrap_err()
        .to_string();
    assert!(
        err.starts_with("cannot read scene file ") && err.contains("no_such_file.json"),
        "{err}"
    );
}

#[test]
fn overlaps_between_every_kind_of_body_are_rejected() {
    let mut s = good();
    s.object.pos = Vec2::new(25.0, 3.5); // into the tool
    assert!(invalid(&s).starts_with("object: overlaps the tool"));

    let mut s = good();
    s.distractor = Some(Cube::at(Vec2::new(26.0, 10.0))); // into the object
    assert!(invalid(&s).starts_with("distractor: overlaps object"));

    // A rotated obstacle whose corner reaches into the object, although the centres are 4.5 cm
    // apart (axis-aligned squares would only touch at 4 cm).
    let mut s = good();
    s.obstacles[0] = Cube {
        pos: Vec2::new(29.5, 9.0),
        yaw: std::f32::consts::FRAC_PI_4,
    };
    assert!(
        invalid(&s).starts_with("obstacles[0]: overlaps object"),
        "{}",
        invalid(&s)
    );

    // The target marker is not a body: it may lie under anything.
    let mut s = good();
    s.target = s.obstacles[0].pos;
    s.validate().unwrap();
}

#[test]
fn bodies_off_the_surface_are_rejected() {
    let mut s = good();
    s.tool = Vec2::new(25.0, 0.5);
    assert!(
        invalid(&s).starts_with("tool.y: 0.5 cm is not in the allowed range [1, 29] cm"),
        "{}",
        invalid(&s)
    );

    let mut s = good();
    s.target = Vec2::new(48.0, 24.0);
    assert!(
        invalid(&s).starts_with("target.x: 48 cm is not in the allowed range [3, 47] cm"),
        "{}",
        invalid(&s)
    );

    // A rotated cube needs more room: at 45° its corners reach 2√2 cm from the centre.
    let mut s = good();
    s.obstacles[1] = Cube {
        pos: Vec2::new(10.0, 27.5),
        yaw: std::f32::consts::FRAC_PI_4,
    };
    assert!(
        invalid(&s).starts_with("obstacles[1].pos.y"),
        "{}",
        invalid(&s)
    );

    // A smaller surface makes a scene invalid.
    let mut s = good();
    s.surface = Vec2::new(40.0, 30.0);
    assert!(
        invalid(&s).starts_with("distractor.pos.x"),
        "{}",
        invalid(&s)
    );
}

#[test]
fn negative_nan_and_infinite_numbers_are_rejected() {
    type Change = fn(&mut Scene);
    let cases: [(Change, &str); 10] = [
        (
            |s| s.surface.x = -50.0,
            "surface.x: -50 cm is not in the allowed range [10, 500] cm",
        ),
        (
            |s| s.surface.y = f32::NAN,
            "surface.y: NaN cm is not in the allowed range",
        ),
        (
            |s| s.tool_radius = 0.0,
            "tool_radius: 0 cm is not in the allowed range [0.1, 10] cm",
        ),
        (|s| s.target_size = f32::INFINITY, "target_size: inf cm"),
        (|s| s.object.pos.x = f32::NAN, "object.pos.x: NaN cm"),
        (
            |s| s.obstacles[0].yaw = f32::NAN,
            "obstacles[0].yaw: NaN rad",
        ),
        (
            |s| s.physics.table_friction = -0.5,
            "physics.table_friction: -0.5  is not in the allowed range [0, 5]",
        ),
        (
            |s| s.physics.object_mass = 0.0,
            "physics.object_mass: 0 kg is not in the allowed range [0.001, 100] kg",
        ),
        (
            |s| s.physics.obstacle_mass = f32::NAN,
            "physics.obstacle_mass: NaN kg",
        ),
        (
            |s| s.obstacles = vec![Cube::at(Vec2::new(40.0, 25.0)); 17],
            "obstacles: 17 obstacles, at most 16",
        ),
    ];
    for (change, expected) in cases {
        let mut s = good();
        change(&mut s);
        let msg = invalid(&s);
        assert!(
            msg.starts_with(expected),
            "expected `{expected}`, got `{msg}`"
        );
    }
}

#[test]
fn json_level_errors_name_the_field() {
    let cases = [
        // Unknown field inside a cube.
        (
            r#"{"tool":[25,1],"object":{"pos":[25,9],"yew":0},"target":[30,24],"obstacles":[]}"#,
            "unknown field `yew`, expected `pos` or `yaw`",
        ),
        // Unknown field inside physics.
        (
            r#"{"tool":[25,1],"object":{"pos":[25,9]},"target":[30,24],"obstacles":[],"physics":{"friction":1}}"#,
            "unknown field `friction`",
        ),
        // Missing field.
        (
            r#"{"tool":[25,1],"object":{"pos":[25,9]},"obstacles":[]}"#,
            "missing field `target`",
        ),
        // Wrong type.
        (
            r#"{"tool":"middle","object":{"pos":[25,9]},"target":[30,24],"obstacles":[]}"#,
            "invalid type: string \"middle\"",
        ),
        // NaN is not JSON.
        (
            r#"{"tool":[25,1],"object":{"pos":[NaN,9]},"target":[30,24],"obstacles":[]}"#,
            "expected value",
        ),
        // Truncated.
        (
            r#"{"tool":[25,1],"object":{"pos":[25,9]},"tar"#,
            "EOF while parsing",
        ),
        // Empty.
        ("", "EOF while parsing a value"),
    ];
    for (json, expected) in cases {
        let err = Scene::from_json(json).expect_err(json);
        assert!(matches!(err, SceneError::Parse(_)), "{json}: {err:?}");
        let msg = err.to_string();
        assert!(
            msg.starts_with("invalid scene JSON: ") && msg.contains(expected),
            "{json}: {msg}"
        );
    }
    // A number too large for f32 becomes infinite and is caught by validation.
    let err = Scene::from_json(r#"{"surface":[1e40,30],"tool":[25,1],"object":{"pos":[25,9]},"target":[30,24],"obstacles":[]}"#)
        .unwrap_err()
        .to_string();
    assert!(
        err.starts_with("surface.x: inf cm is not in the allowed range"),
        "{err}"
    );
}

#[test]
fn env_reset_to_refuses_invalid_scenes_and_keeps_its_episode() {
    let mut env = Env::new(EnvConfig::default());
    env.reset_to(&good()).unwrap();
    let before = env.state().clone();
    let mut bad = good();
    bad.obstacles[0].pos = bad.object.pos;
    assert!(env.reset_to(&bad).is_err());
    assert_eq!(env.state(), &before);
}
