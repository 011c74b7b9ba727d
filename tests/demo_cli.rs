//! Contract: `rearrange demo` runs from any directory with the built-in model on a tiny budget,
//! prints the evaluation table (a row for 2, 3 and 4 obstacles) and writes the GIF and the
//! filmstrip it announces (decoded here); bad input is refused with a message naming it and a
//! non-zero exit, never a panic.

use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};

/// Runs the binary in `cwd` (not the crate root: the model must come from the binary).
fn demo(cwd: &Path, args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_rearrange"))
        .arg("demo")
        .args(args)
        .current_dir(cwd)
        .stdin(Stdio::null())
        .output()
        .expect("run rearrange")
}

fn temp_dir(tag: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("rearrange-demo-cli-{tag}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn refused(o: &Output) -> String {
    let err = String::from_utf8_lossy(&o.stderr).into_owned();
    assert!(!o.status.success(), "should fail: {err}");
    assert!(!err.contains("panicked"), "{err}");
    err
}

#[test]
fn demo_prints_the_table_and_writes_the_figures() {
    let d = temp_dir("run");
    let o = demo(&d, &["--scenes", "2", "--out", "figs"]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "failed: {err}");
    let out = String::from_utf8(o.stdout).unwrap();
    assert!(out.contains("built-in"), "{out}");
    assert!(out.contains("95% interval"), "{out}");
    for n in [2, 3, 4] {
        let row = out
            .lines()
            .find(|l| l.split_whitespace().next() == Some(&n.to_string()))
            .unwrap_or_else(|| panic!("no table row for {n} obstacles:\n{out}"));
        assert_eq!(row.split_whitespace().nth(1), Some("2"), "2 scenes: {row}");
    }

    let gif_path = d.join("figs/episode.gif");
    let png_path = d.join("figs/episode.png");
    assert!(
        out.contains(&format!(
            "gif:     figs{}episode.gif",
            std::path::MAIN_SEPARATOR
        )),
        "{out}"
    );
    let bytes = std::fs::read(&gif_path).unwrap();
    let mut dec = gif::DecodeOptions::new().read_info(&bytes[..]).unwrap();
    let mut frames = 0;
    while dec.read_next_frame().unwrap().is_some() {
        frames += 1;
    }
    // One frame per state: the start and each action, as announced.
    assert!(frames >= 2, "{frames} frames");
    assert!(out.contains(&format!("({frames} frames)")), "{out}");
    let strip = rearrange::render::Image::decode_png(&std::fs::read(&png_path).unwrap()).unwrap();
    assert!(
        strip.width > 128 && strip.height > 128,
        "{}x{}",
        strip.width,
        strip.height
    );
    // Nothing but the two figures (no temporary files left behind).
    let mut names: Vec<_> = std::fs::read_dir(d.join("figs"))
        .unwrap()
        .map(|e| e.unwrap().file_name().into_string().unwrap())
        .collect();
    names.sort();
    assert_eq!(names, ["episode.gif", "episode.png"]);
    std::fs::remove_dir_all(&d).unwrap();
}

#[test]
fn demo_refuses_bad_input() {
    let d = temp_dir("bad");
    let err = refused(&demo(&d, &["--scenes", "0"]));
    assert!(err.contains("--scenes 0"), "{err}");
    let err = refused(&demo(
        &d,
        &["--scenes", "2", "--model", "missing.safetensors"],
    ));
    assert!(err.contains("missing.safetensors"), "{err}");
    std::fs::write(d.join("not-a-model.safetensors"), b"not a checkpoint").unwrap();
    let err = refused(&demo(
        &d,
        &["--scenes", "2", "--model", "not-a-model.safetensors"],
    ));
    assert!(err.contains("not-a-model.safetensors"), "{err}");
    std::fs::write(d.join("file"), b"x").unwrap();
    let err = refused(&demo(&d, &["--scenes", "2", "--out", "file"]));
    assert!(
        err.contains("--out file") && err.contains("not a directory"),
        "{err}"
    );
    std::fs::remove_dir_all(&d).unwrap();
}

#[test]
fn demo_help_names_every_option() {
    let o = Command::new(env!("CARGO_BIN_EXE_rearrange"))
        .args(["demo", "--help"])
        .output()
        .unwrap();
    assert!(o.status.success());
    let help = String::from_utf8(o.stdout).unwrap();
    for opt in ["--out", "--scenes", "--model", "--seed"] {
        assert!(help.contains(opt), "{opt} in:\n{help}");
    }
}

/// The episode `demo` draws: the first success of the set with the most obstacles that has
/// one, else the first episode of the first set (`rearrange::eval::demo_episode`).
#[test]
fn demo_draws_the_first_success_of_the_set_with_most_obstacles() {
    use rearrange::eval::{EpisodeRecord, demo_episode};
    use rearrange::sim::Outcome::{self, *};
    let set = |outcomes: &[Outcome]| -> Vec<EpisodeRecord> {
        outcomes
            .iter()
            .enumerate()
            .map(|(i, &outcome)| EpisodeRecord {
                scene: i,
                obstacles: 2,
                outcome,
                steps: 10,
                episode_return: 0.0,
                actions: None,
            })
            .collect()
    };
    let sets = [
        set(&[Success, Timeout]),
        set(&[Collision, Success, Success]),
        set(&[Timeout, Timeout]),
    ];
    let refs: Vec<&[EpisodeRecord]> = sets.iter().map(Vec::as_slice).collect();
    let (set_index, scene, _) = demo_episode(&refs);
    assert_eq!((set_index, scene), (1, 1));
    let none = [set(&[Timeout]), set(&[Collision, ToolOutOfBounds])];
    let refs: Vec<&[EpisodeRecord]> = none.iter().map(Vec::as_slice).collect();
    let (set_index, scene, why) = demo_episode(&refs);
    assert_eq!((set_index, scene), (0, 0));
    assert!(why.contains("no episode succeeded"), "{why}");
}

/// `demo` says which method made the model it shows, from its checkpoint's `method` tag: the
/// built-in model is DAgger's, `fixtures/model-rl/` deep Q-learning's, and a checkpoint
/// without the tag is said to have none.
#[test]
fn demo_names_the_method_that_made_the_model() {
    let d = temp_dir("method");
    let method_line = |args: &[&str]| -> String {
        let o = demo(&d, &[&["--scenes", "1", "--out", "figs"], args].concat());
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(o.status.success(), "{args:?} failed: {err}");
        let out = String::from_utf8(o.stdout).unwrap();
        out.lines()
            .find(|l| l.starts_with("method: "))
            .unwrap_or_else(|| panic!("{args:?}: no method line in\n{out}"))
            .to_string()
    };
    assert!(method_line(&[]).starts_with("method: dagger, "));
    let rl = Path::new(env!("CARGO_MANIFEST_DIR")).join("fixtures/model-rl/policy.safetensors");
    let line = method_line(&["--model", rl.to_str().unwrap()]);
    assert!(line.starts_with("method: dqn, "), "{line}");
    let (arch, params) = rearrange::nn::load(&rl).unwrap();
    rearrange::nn::save(&d.join("untagged.safetensors"), &arch, &params).unwrap();
    let line = method_line(&["--model", "untagged.safetensors"]);
    assert!(line.starts_with("method: not recorded"), "{line}");
    std::fs::remove_dir_all(&d).unwrap();
}
