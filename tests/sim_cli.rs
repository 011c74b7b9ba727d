//! Contract: `rearrange scene` writes the generator's scene as valid JSON (stdout or an atomic
//! `--out` file), `--check FILE` exits 0 with a one-line summary for a good file and non-zero
//! with a clear message (file, field, allowed range) for a bad one, and bad arguments are
//! refused with a usage error, never a panic.

use rearrange::sim::Scene;
use rearrange::sim::generate::{GenConfig, test_scene, train_scene};
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn rearrange(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_rearrange"))
        .args(args)
        .output()
        .expect("run rearrange")
}

fn stdout(o: &Output) -> String {
    String::from_utf8(o.stdout.clone()).unwrap()
}

fn stderr(o: &Output) -> String {
    String::from_utf8(o.stderr.clone()).unwrap()
}

fn fixture(name: &str) -> String {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("fixtures/scenes")
        .join(name)
        .to_string_lossy()
        .into_owned()
}

fn temp_dir(tag: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("rearrange-sim-cli-{tag}-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn assert_no_panic(o: &Output) {
    let e = stderr(o);
    assert!(!e.contains("panicked"), "panic: {e}");
}

#[test]
fn generates_the_training_scene_of_the_seed_on_stdout() {
    let o = rearrange(&["scene", "--seed", "7"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let scene = Scene::from_json(&stdout(&o)).unwrap();
    assert_eq!(scene, train_scene(7, &GenConfig::default()));
}

#[test]
fn generates_test_scenes_with_n_obstacles_into_a_file() {
    let dir = temp_dir("out");
    for n in [2usize, 3, 4] {
        let path = dir.join(format!("scene{n}.json"));
        let o = rearrange(&[
            "scene",
            "--seed",
            "5",
            "--distribution",
            "test",
            "--obstacles",
            &n.to_string(),
            "--out",
            path.to_str().unwrap(),
        ]);
        assert!(o.status.success(), "{}", stderr(&o));
        assert_eq!(stdout(&o), "", "nothing on stdout with --out");
        let scene = Scene::load(&path).unwrap();
        assert_eq!(scene, test_scene(5, n, &GenConfig::default()));
        assert_eq!(scene.obstacles.len(), n);
    }
    // Training scenes with another obstacle count.
    let o = rearrange(&["scene", "--seed", "5", "--obstacles", "3"]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(Scene::from_json(&stdout(&o)).unwrap().obstacles.len(), 3);
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn check_accepts_a_good_file_with_a_one_line_summary() {
    let o = rearrange(&["scene", "--check", &fixture("example.json")]);
    assert!(o.status.success(), "{}", stderr(&o));
    let out = stdout(&o);
    assert_eq!(out.lines().count(), 1, "{out}");
    assert!(
        out.contains("example.json: ok: 50×30 cm surface, 2 obstacle(s), a distractor"),
        "{out}"
    );
}

#[test]
fn check_round_trips_a_generated_file() {
    let dir = temp_dir("rt");
    let path = dir.join("s.json");
    assert!(
        rearrange(&["scene", "--seed", "3", "--out", path.to_str().unwrap()])
            .status
            .success()
    );
    let o = rearrange(&["scene", "--check", path.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn check_rejects_bad_files_with_a_clear_message() {
    let cases = [
        ("bad_overlap.json", "obstacles[1]: overlaps obstacles[0]"),
        (
            "bad_outside.json",
            "obstacles[0].pos.x: 49 cm is not in the allowed range [2, 48] cm",
        ),
        (
            "bad_negative_size.json",
            "cube_size: -4 cm is not in the allowed range",
        ),
        ("bad_unknown_field.json", "unknown field `gravity`"),
        ("bad_truncated.json", "EOF while parsing"),
        ("does_not_exist.json", "cannot read scene file"),
    ];
    for (file, expected) in cases {
        let o = rearrange(&["scene", "--check", &fixture(file)]);
        assert_eq!(o.status.code(), Some(1), "{file}");
        assert_no_panic(&o);
        let e = stderr(&o);
        assert!(
            e.starts_with("error: ") && e.contains(file) && e.contains(expected),
            "{file}: {e}"
        );
        assert_eq!(e.lines().count(), 1, "one line: {e}");
        assert_eq!(stdout(&o), "");
    }
}

#[test]
fn bad_arguments_are_usage_errors() {
    let cases: [&[&str]; 8] = [
        &["scene"],                                           // neither --seed nor --check
        &["scene", "--seed", "-3"],                           // negative seed
        &["scene", "--seed", "x"],                            // not a number
        &["scene", "--seed", "1", "--obstacles", "9"],        // too many
        &["scene", "--seed", "1", "--distribution", "valid"], // unknown distribution
        &["scene", "--seed", "1", "--check", "a.json"],       // both
        &["scene", "--check"],                                // missing value
        &["scene", "--seed", "1", "--colour", "red"],         // unknown flag
    ];
    for args in cases {
        let o = rearrange(args);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {}", stderr(&o));
        assert_no_panic(&o);
        assert!(
            stderr(&o).starts_with("error: "),
            "{args:?}: {}",
            stderr(&o)
        );
    }
    // Zero obstacles are fine for test scenes but not for training scenes.
    let o = rearrange(&["scene", "--seed", "1", "--obstacles", "0"]);
    assert_eq!(o.status.code(), Some(1));
    assert!(stderr(&o).contains("at least 1 obstacle"), "{}", stderr(&o));
    let o = rearrange(&[
        "scene",
        "--seed",
        "1",
        "--obstacles",
        "0",
        "--distribution",
        "test",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
}

#[test]
fn out_into_a_missing_directory_fails_cleanly() {
    let o = rearrange(&["scene", "--seed", "1", "--out", "/nonexistent-dir/x/s.json"]);
    assert_eq!(o.status.code(), Some(1));
    assert_no_panic(&o);
    assert!(
        stderr(&o).contains("cannot write scene file /nonexistent-dir/x/s.json"),
        "{}",
        stderr(&o)
    );
}
