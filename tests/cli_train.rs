//! Contract of the `train`, `eval` and `act` commands on tiny budgets: they run end to end,
//! write what they promise, and refuse bad input with a one-line error and a non-zero exit,
//! never a panic, and without touching an existing run directory.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_rearrange"))
}

fn run(args: &[&str]) -> Output {
    bin().args(args).output().unwrap()
}

/// `rearrange train --method dqn ARGS`: the paper's method (the default method is ours).
fn dqn(args: &[&str]) -> Output {
    bin()
        .args(["train", "--method", "dqn"])
        .args(args)
        .output()
        .unwrap()
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

fn assert_clean_failure(o: &Output, needle: &str) {
    assert!(!o.status.success(), "expected failure: {}", stderr(o));
    let err = stderr(o);
    assert!(
        err.contains(needle),
        "stderr does not mention {needle:?}: {err}"
    );
    assert!(!err.contains("panicked"), "panic: {err}");
}

fn temp_dir(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("rearrange-cli-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

const TINY: &str = "episodes = 4
buffer_control = false
[task]
max_steps = 20
[learning]
batch_size = 2
[update]
min_buffer = 8
round_steps = 1
[replay]
capacity = 1000
[eval]
every = 2
scenes = 2
[schedule]
k1 = 1
k2 = 3
";

fn p(path: &Path) -> &str {
    path.to_str().unwrap()
}

#[test]
fn train_eval_act_end_to_end() {
    let dir = temp_dir("e2e");
    let cfg = dir.join("tiny.toml");
    std::fs::write(&cfg, TINY).unwrap();
    let out = dir.join("run");
    let o = dqn(&["--seed", "3", "--config", p(&cfg), "--out", p(&out)]);
    assert!(o.status.success(), "{}", stderr(&o));
    let summary = String::from_utf8_lossy(&o.stdout);
    assert!(summary.contains("episodes        4"), "{summary}");
    assert!(summary.contains("time split"), "{summary}");
    for f in [
        "config.toml",
        "metrics.csv",
        "eval.csv",
        "policy.safetensors",
        "train-state.bin",
        "timing.json",
        "policy-ep000002.safetensors",
        "target-ep000002.safetensors",
    ] {
        assert!(out.join(f).exists(), "{f} missing");
    }
    // The target network is saved beside the primary at each evaluation: a network of the
    // same architecture and camera, with other weights (the soft update lags the primary).
    for k in ["000002", "000004"] {
        let (arch, primary) =
            rearrange::nn::load(&out.join(format!("policy-ep{k}.safetensors"))).unwrap();
        let (tarch, target) =
            rearrange::nn::load(&out.join(format!("target-ep{k}.safetensors"))).unwrap();
        assert_eq!(arch, tarch, "episode {k}");
        assert_eq!(primary.len(), target.len());
        assert_ne!(
            primary, target,
            "episode {k}: the target is not the primary"
        );
        let tags =
            rearrange::nn::load_tags(&out.join(format!("policy-ep{k}.safetensors"))).unwrap();
        assert_eq!(
            rearrange::nn::load_tags(&out.join(format!("target-ep{k}.safetensors"))).unwrap(),
            tags
        );
        // The method that trained it, which `demo` reports.
        assert_eq!(
            tags.get(rearrange::nn::METHOD_TAG).map(String::as_str),
            Some("dqn"),
            "{tags:?}"
        );
    }
    let metrics = std::fs::read_to_string(out.join("metrics.csv")).unwrap();
    assert_eq!(metrics.lines().count(), 5, "{metrics}");
    // The resolved config records the seed given on the command line.
    let resolved = std::fs::read_to_string(out.join("config.toml")).unwrap();
    assert!(resolved.contains("seed = 3"), "{resolved}");

    // Training again into the same directory is refused and changes nothing.
    let o = dqn(&["--seed", "3", "--config", p(&cfg), "--out", p(&out)]);
    assert_clean_failure(&o, "not empty");
    assert_eq!(
        std::fs::read_to_string(out.join("metrics.csv")).unwrap(),
        metrics
    );

    // Extending the run with --resume.
    let o = dqn(&["--resume", p(&out), "--episodes", "6"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let metrics = std::fs::read_to_string(out.join("metrics.csv")).unwrap();
    assert_eq!(metrics.lines().count(), 7, "{metrics}");
    // A run is never shortened.
    let o = dqn(&["--resume", p(&out), "--episodes", "4"]);
    assert_clean_failure(&o, "already has 6 episodes");
    assert_eq!(
        std::fs::read_to_string(out.join("metrics.csv")).unwrap(),
        metrics
    );

    // --fork: a config that changes scenes already played is refused and writes nothing; one
    // that changes no scene played goes on in its own directory (the seed is the source's),
    // leaving the source as it was.
    let forked = dir.join("forked");
    let test_base = dir.join("test-base.toml");
    std::fs::write(
        &test_base,
        format!("{TINY}[scenes]\nbase = \"test\"\n").replace("episodes = 4", "episodes = 8"),
    )
    .unwrap();
    let o = dqn(&[
        "--fork",
        p(&out),
        "--config",
        p(&test_base),
        "--out",
        p(&forked),
    ]);
    assert_clean_failure(&o, "already played");
    assert!(!forked.exists(), "a refused fork left a directory");
    let o = dqn(&["--fork", p(&out), "--config", p(&test_base)]);
    assert_clean_failure(&o, "--out");
    let wider = dir.join("wider.toml");
    std::fs::write(
        &wider,
        format!("{TINY}[scenes]\nnear_distance = [3.0, 20.0]\n")
            .replace("episodes = 4", "episodes = 8"),
    )
    .unwrap();
    let o = dqn(&[
        "--fork",
        p(&out),
        "--config",
        p(&wider),
        "--out",
        p(&forked),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let fork_metrics = std::fs::read_to_string(forked.join("metrics.csv")).unwrap();
    assert_eq!(fork_metrics.lines().count(), 9, "{fork_metrics}");
    assert!(fork_metrics.starts_with(&metrics), "{fork_metrics}");
    let fork_config = std::fs::read_to_string(forked.join("config.toml")).unwrap();
    assert!(
        fork_config.contains("seed = 3") && fork_config.contains("20.0"),
        "{fork_config}"
    );
    assert_eq!(
        std::fs::read_to_string(out.join("metrics.csv")).unwrap(),
        metrics
    );

    // eval: a table, JSON summaries and JSONL episodes.
    let model = out.join("policy.safetensors");
    let json = dir.join("eval.json");
    let jsonl = dir.join("episodes.jsonl");
    let o = run(&[
        "eval",
        "--model",
        p(&model),
        "--obstacles",
        "2,3",
        "--scenes",
        "2",
        "--json",
        p(&json),
        "--episodes-jsonl",
        p(&jsonl),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let table = String::from_utf8_lossy(&o.stdout);
    assert_eq!(table.lines().count(), 3, "{table}");
    let summaries: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    assert_eq!(summaries.as_array().unwrap().len(), 2);
    assert_eq!(std::fs::read_to_string(&jsonl).unwrap().lines().count(), 4);

    // act: render a scene, ask the policy.
    let png = dir.join("obs.png");
    let o = run(&["render", "--seed", "5", "--out", p(&png)]);
    assert!(o.status.success(), "{}", stderr(&o));
    let o = run(&["act", "--model", p(&model), "--image", p(&png)]);
    assert!(o.status.success(), "{}", stderr(&o));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(v["q_values"].as_array().unwrap().len(), 5);
    let a = v["action"].as_u64().unwrap();
    assert!((1..=5).contains(&a));

    // act refuses an image of the wrong size.
    let big = dir.join("big.png");
    let o = run(&["render", "--seed", "5", "--size", "64", "--out", p(&big)]);
    assert!(o.status.success(), "{}", stderr(&o));
    let o = run(&["act", "--model", p(&model), "--image", p(&big)]);
    assert_clean_failure(&o, "64×64");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn bad_input_is_refused_clearly() {
    let dir = temp_dir("bad");
    let bad = dir.join("bad.toml");
    std::fs::write(&bad, "episodes = 4\n[learning]\nlearning_rate = 7.0\n").unwrap();
    assert_clean_failure(
        &dqn(&["--config", p(&bad), "--out", p(&dir.join("r"))]),
        "learning.learning_rate",
    );
    std::fs::write(&bad, "episodes = 4\nepisodez = 3\n").unwrap();
    assert_clean_failure(
        &dqn(&["--config", p(&bad), "--out", p(&dir.join("r"))]),
        "episodez",
    );
    assert!(!dir.join("r").exists(), "a refused run left a directory");
    assert_clean_failure(&dqn(&["--resume", p(&dir)]), "not a run directory");
    assert_clean_failure(
        &dqn(&["--threads", "0", "--out", p(&dir.join("r"))]),
        "--threads",
    );
    let missing = dir.join("missing.safetensors");
    assert_clean_failure(
        &run(&["eval", "--model", p(&missing)]),
        "missing.safetensors",
    );
    let garbage = dir.join("garbage.safetensors");
    std::fs::write(&garbage, b"not a checkpoint").unwrap();
    assert_clean_failure(
        &run(&["act", "--model", p(&garbage), "--image", p(&garbage)]),
        "garbage.safetensors",
    );
    assert_clean_failure(
        &run(&["eval", "--model", p(&garbage), "--obstacles", "9"]),
        "--obstacles 9",
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn print_config_shows_the_paper_defaults() {
    let o = dqn(&["--print-config"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let text = String::from_utf8_lossy(&o.stdout);
    for needle in [
        "episodes = 10000",
        "capacity = 200000",
        "gamma = 0.99",
        "k1 = 200",
        "k2 = 5000",
    ] {
        assert!(text.contains(needle), "{needle} missing from\n{text}");
    }
    assert!(text.contains("camera = \"oblique\""), "{text}");
    let o = dqn(&["--print-config", "--camera", "top-down"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(text.contains("camera = \"top_down\""), "{text}");
}

/// `train --method rl`, the default method, runs the committed best recipe
/// (`experiments/rl/recipe-a-her-aug-testbase-lrrise8-gamma95/config.toml`) on the paper's
/// trainer: the config it prints and the one its run writes are that file's, key for key, with
/// the recipe's 8,000 episodes (or `--episodes`) and the given seed (seed 7's is the shipped RL
/// model's config, byte for byte); it refuses `--config` and the flags that make the planner
/// an expert, leaving nothing behind.
#[test]
fn method_rl_runs_the_committed_recipe() {
    use rearrange::dqn::{ConfigFile, TrainConfig};
    let dir = temp_dir("rl");
    let committed = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("experiments/rl/recipe-a-her-aug-testbase-lrrise8-gamma95/config.toml");
    let mut want = TrainConfig::load(&committed).unwrap();
    want.episodes = rearrange::dqn::RL_RECIPE_EPISODES;
    assert_eq!(want.episodes, 8000);
    assert_eq!(TrainConfig::rl_recipe(want.seed), want);
    let o = run(&["train", "--method", "rl", "--print-config"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let printed = dir.join("printed.toml");
    std::fs::write(&printed, &o.stdout).unwrap();
    assert_eq!(TrainConfig::load(&printed).unwrap(), want);
    // It is the default method, and the shipped RL model's config is what it prints.
    let o = run(&["train", "--print-config"]);
    assert!(o.status.success(), "{}", stderr(&o));
    std::fs::write(&printed, &o.stdout).unwrap();
    assert_eq!(TrainConfig::load(&printed).unwrap(), want);
    let shipped = Path::new(env!("CARGO_MANIFEST_DIR")).join("fixtures/model-rl/config.toml");
    assert!(
        o.stdout == std::fs::read(&shipped).unwrap(),
        "fixtures/model-rl/config.toml is not what `train --print-config` prints"
    );

    let out = dir.join("run");
    let o = run(&[
        "train",
        "--method",
        "rl",
        "--seed",
        "9",
        "--episodes",
        "2",
        "--threads",
        "1",
        "--out",
        p(&out),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(stderr(&o).contains("the RL recipe"), "{}", stderr(&o));
    want.seed = 9;
    want.episodes = 2;
    assert_eq!(TrainConfig::load(&out.join("config.toml")).unwrap(), want);
    assert!(out.join("policy.safetensors").exists());

    let refused_dir = dir.join("refused");
    assert_clean_failure(
        &run(&[
            "train",
            "--method",
            "rl",
            "--config",
            p(&committed),
            "--out",
            p(&refused_dir),
        ]),
        "--method rl",
    );
    assert_clean_failure(
        &run(&[
            "train",
            "--method",
            "rl",
            "--demonstrations",
            "0.5",
            "--out",
            p(&refused_dir),
        ]),
        "--demonstrations",
    );
    assert!(!refused_dir.exists(), "a refused run left a directory");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn ctrl_c_saves_a_checkpoint_that_resumes() {
    let dir = temp_dir("sigint");
    let cfg = dir.join("long.toml");
    std::fs::write(&cfg, TINY.replace("episodes = 4", "episodes = 100000")).unwrap();
    let out = dir.join("run");
    let child = bin()
        .args([
            "train",
            "--method",
            "dqn",
            "--config",
            p(&cfg),
            "--out",
            p(&out),
            "--checkpoint-every",
            "100000",
        ])
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    // Wait until a few episodes are logged, then send SIGINT as a terminal's Ctrl-C does.
    let metrics = out.join("metrics.csv");
    let start = std::time::Instant::now();
    while std::fs::read_to_string(&metrics).map_or(0, |t| t.lines().count()) < 4 {
        assert!(start.elapsed().as_secs() < 120, "training did not start");
        std::thread::sleep(std::time::Duration::from_millis(50));
    }
    let killed = Command::new("kill")
        .args(["-INT", &child.id().to_string()])
        .status()
        .unwrap();
    assert!(killed.success());
    let o = child.wait_with_output().unwrap();
    assert!(!o.status.success(), "an interrupted run must exit non-zero");
    let err = stderr(&o);
    assert!(err.contains("--resume"), "{err}");
    assert!(
        out.join("train-state.bin").exists(),
        "no checkpoint after Ctrl-C"
    );
    let rows = std::fs::read_to_string(&metrics).unwrap().lines().count() - 1;
    // Resuming continues from exactly the checkpointed episode.
    let o = dqn(&["--resume", p(&out), "--episodes", &(rows + 2).to_string()]);
    assert!(o.status.success(), "{}", stderr(&o));
    let after = std::fs::read_to_string(&metrics).unwrap().lines().count() - 1;
    assert_eq!(after, rows + 2);
    std::fs::remove_dir_all(&dir).unwrap();
}
