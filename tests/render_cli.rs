//! Contract of `rearrange render --state FILE.json --out FILE.png [--size PX] [--camera ...]
//! [--supersample N]`: writes the PNG the library renders; bad input gives a clear message
//! (naming the flag or file and the allowed range) and a non-zero exit, never a panic.

use crate::render_common;

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use rearrange::render::{Camera, Image, Renderer};

fn tmp_dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!(
        "rearrange-render-cli-{name}-{}",
        std::process::id()
    ));
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn run(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_rearrange"))
        .arg("render")
        .args(args)
        .output()
        .unwrap()
}

fn write_state(dir: &Path, json: &str) -> String {
    let p = dir.join("state.json");
    std::fs::write(&p, json).unwrap();
    p.to_string_lossy().into_owned()
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

#[test]
fn writes_the_rendered_png() {
    let dir = tmp_dir("ok");
    let state = render_common::cluttered();
    let json = write_state(&dir, &serde_json::to_string(&state).unwrap());
    for (camera, flag) in [
        (Camera::oblique_default(), "oblique"),
        (Camera::top_down(&state.geometry), "top-down"),
    ] {
        let out = dir.join(format!("{flag}.png"));
        let o = run(&[
            "--state",
            &json,
            "--out",
            out.to_str().unwrap(),
            "--size",
            "64",
            "--camera",
            flag,
        ]);
        assert!(o.status.success(), "{}", stderr(&o));
        let written = Image::decode_png(&std::fs::read(&out).unwrap()).unwrap();
        let mut expected = Image::new(64, 64);
        Renderer::new(camera, 64, 64).render(&state, &mut expected);
        assert!(written == expected, "{flag}");
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn bad_input_gives_clear_errors() {
    let dir = tmp_dir("bad");
    let good = serde_json::to_string(&render_common::canonical()).unwrap();
    let json = write_state(&dir, &good);
    let out = dir.join("x.png");
    let out = out.to_str().unwrap();

    let cases: Vec<(Vec<String>, &str)> = vec![
        (
            vec!["--size".into(), "8".into()],
            "--size 8: must lie in 16..=2048",
        ),
        (
            vec!["--size".into(), "4096".into()],
            "--size 4096: must lie in 16..=2048",
        ),
        (
            vec!["--supersample".into(), "9".into()],
            "--supersample 9: must lie in 1..=4",
        ),
    ];
    for (extra, message) in cases {
        let mut args = vec!["--state", &json, "--out", out];
        args.extend(extra.iter().map(|s| s.as_str()));
        let o = run(&args);
        assert!(!o.status.success());
        assert!(stderr(&o).contains(message), "{}", stderr(&o));
    }

    // Missing file: names it.
    let missing = dir.join("nope.json");
    let o = run(&["--state", missing.to_str().unwrap(), "--out", out]);
    assert!(
        !o.status.success() && stderr(&o).contains("nope.json"),
        "{}",
        stderr(&o)
    );

    // A field out of range: names the field.
    let bad = good.replace("\"cube_size\":4.0", "\"cube_size\":-1.0");
    assert_ne!(bad, good);
    let json_bad = write_state(&dir, &bad);
    let o = run(&["--state", &json_bad, "--out", out]);
    assert!(
        !o.status.success() && stderr(&o).contains("geometry.cube_size"),
        "{}",
        stderr(&o)
    );

    // Not a SimState.
    let json_bad = write_state(&dir, "{\"tool\": 3}");
    let o = run(&["--state", &json_bad, "--out", out]);
    assert!(
        !o.status.success() && stderr(&o).contains("as a SimState"),
        "{}",
        stderr(&o)
    );

    // No scene source.
    let o = run(&["--out", out]);
    assert!(
        !o.status.success() && stderr(&o).contains("--state"),
        "{}",
        stderr(&o)
    );

    // Nothing was written, and no message came from a panic.
    assert!(!Path::new(out).exists());
    std::fs::remove_dir_all(&dir).unwrap();
}
