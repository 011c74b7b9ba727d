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

#[test]
fn average_writes_the_mean_and_never_replaces_a_file_unasked() {
    use rearrange::nn::{Arch, Layer, QNet, load, save};
    let d = std::env::temp_dir().join(format!("rearrange-cli-average-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    let arch = Arch {
        input: [3, 8, 8],
        layers: vec![Layer::Flatten, Layer::Linear { out_features: 5 }],
    };
    let (a, b, out) = (
        d.join("a.safetensors"),
        d.join("b.safetensors"),
        d.join("m.safetensors"),
    );
    save(&a, &arch, QNet::new(&arch, 1).unwrap().params()).unwrap();
    save(&b, &arch, QNet::new(&arch, 2).unwrap().params()).unwrap();
    let run = |extra: &[&str]| {
        let mut args = vec!["average".to_string()];
        args.extend([&a, &b].map(|p| p.display().to_string()));
        args.extend(["--out".to_string(), out.display().to_string()]);
        args.extend(extra.iter().map(|s| s.to_string()));
        Command::new(env!("CARGO_BIN_EXE_rearrange"))
            .args(args)
            .stdin(Stdio::null())
            .output()
            .unwrap()
    };
    let _ = std::fs::remove_file(&out);
    let o = run(&[]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let (_, pa) = load(&a).unwrap();
    let (_, pb) = load(&b).unwrap();
    let (got_arch, pm) = load(&out).unwrap();
    assert_eq!(got_arch, arch);
    assert_eq!(pm, rearrange::nn::average_params(&[&pa, &pb]));
    // Again without --force: refused, the file untouched.
    let before = std::fs::read(&out).unwrap();
    let o = run(&[]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success());
    assert!(err.contains("exists") && err.contains("--force"), "{err}");
    assert!(!err.contains("panicked"), "{err}");
    assert_eq!(std::fs::read(&out).unwrap(), before);
    assert!(run(&["--force"]).status.success());
}
