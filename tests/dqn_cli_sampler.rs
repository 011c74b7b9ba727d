//! Contract of `rearrange sampler`: for a scene file it prints the informed-sampling
//! probabilities (at the tool or at `--at X,Y`) with σ, α, β as JSON, equal to the library's;
//! bad input gives a non-zero exit and a message naming the file or argument.

use rearrange::dqn::TrainConfig;
use rearrange::dqn::probe::KinematicProbe;
use rearrange::dqn::sampler::InformedSampler;
use std::process::Command;

/// serde_json parses floats to within one ulp (exact parsing needs its `float_roundtrip`
/// feature), so the printed probabilities are compared to 1e-15.
fn assert_close(printed: &serde_json::Value, expected: [f64; 5]) {
    let printed: Vec<f64> = serde_json::from_value(printed.clone()).unwrap();
    assert_eq!(printed.len(), 5);
    for (p, e) in printed.iter().zip(expected) {
        assert!((p - e).abs() <= 1e-15, "{printed:?} vs {expected:?}");
    }
}

fn rearrange(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_rearrange"))
        .args(args)
        .output()
        .unwrap()
}

#[test]
fn prints_the_library_probabilities() {
    let dir = std::env::temp_dir().join(format!("rearrange-cli-sampler-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let scene = KinematicProbe::scene(5);
    let path = dir.join("scene.json");
    std::fs::write(&path, serde_json::to_string(&scene).unwrap()).unwrap();
    let sampler = InformedSampler::from_config(&TrainConfig::default().sampler);

    let out = rearrange(&["sampler", "--scene", path.to_str().unwrap()]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let json: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_close(
        &json["probabilities"],
        sampler.probabilities(&scene.obstacles, scene.tool),
    );
    assert_eq!(json["sigma"], sampler.sigma);
    assert_eq!(json["alpha"], sampler.skew);
    assert_eq!(json["beta"], sampler.beta);

    let at = scene.obstacles[0].pos - glam::Vec2::new(0.0, 4.0);
    let at_arg = format!("{},{}", at.x, at.y);
    let out = rearrange(&[
        "sampler",
        "--scene",
        path.to_str().unwrap(),
        "--at",
        &at_arg,
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let json: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_close(
        &json["probabilities"],
        sampler.probabilities(&scene.obstacles, at),
    );
    // Near the obstacle the distribution is far from uniform: moving forward into it is rare.
    let forward = json["probabilities"][2].as_f64().unwrap();
    assert!(forward < 0.1, "{}", json["probabilities"]);

    // Bad input: missing scene, bad point, corrupt scene, bad config value.
    let missing = dir.join("missing.json");
    let out = rearrange(&["sampler", "--scene", missing.to_str().unwrap()]);
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("missing.json"));
    let out = rearrange(&["sampler", "--scene", path.to_str().unwrap(), "--at", "3;4"]);
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("--at"));
    let corrupt = dir.join("corrupt.json");
    std::fs::write(&corrupt, "{\"tool\": 3}").unwrap();
    let out = rearrange(&["sampler", "--scene", corrupt.to_str().unwrap()]);
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("corrupt.json"));
    let config = dir.join("bad.toml");
    std::fs::write(&config, "[sampler]\nsigma = -1.0\n").unwrap();
    let out = rearrange(&[
        "sampler",
        "--scene",
        path.to_str().unwrap(),
        "--config",
        config.to_str().unwrap(),
    ]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("sampler.sigma") && err.contains("bad.toml"),
        "{err}"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}
