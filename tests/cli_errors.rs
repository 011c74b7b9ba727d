//! Contract of the command line's error reporting (`src/main.rs`): an error is printed once,
//! with its causes but without repeating one its parent already shows; a reader that closes
//! stdout early (`rearrange … | head`) ends the command quietly, not with a panic.

use std::io::Read;
use std::process::{Command, Stdio};

#[test]
fn a_missing_file_is_reported_once() {
    let o = Command::new(env!("CARGO_BIN_EXE_rearrange"))
        .args([
            "act",
            "--model",
            "no/such/model.safetensors",
            "--image",
            "x.png",
        ])
        .stdin(Stdio::null())
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success());
    assert!(err.contains("no/such/model.safetensors"), "{err}");
    assert_eq!(
        err.matches("os error 2").count(),
        1,
        "cause repeated: {err}"
    );
    assert!(!err.contains("panicked"), "{err}");
}

#[test]
fn a_closed_stdout_ends_the_command_quietly() {
    // `scene --seed` prints a scene as JSON; the pipe is closed before it writes.
    let mut child = Command::new(env!("CARGO_BIN_EXE_rearrange"))
        .args(["scene", "--seed", "1"])
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    drop(child.stdout.take());
    let mut err = String::new();
    child
        .stderr
        .take()
        .unwrap()
        .read_to_string(&mut err)
        .unwrap();
    let status = child.wait().unwrap();
    assert!(!err.contains("panicked"), "{err}");
    assert!(status.success(), "exit {status:?}: {err}");
}
