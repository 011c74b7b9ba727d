//! Contract: every experiment command (`plan`, `rollout`, `robustness`, `plot`, `sampler
//! --plot`, `play`, `ablation`, `summary`) runs end to end on a tiny budget and writes the
//! files it announces (decoded here), and refuses bad input with a message instead of a panic;
//! `play` refuses when stdin is not a terminal; `ablation` resumes without redoing finished
//! runs; `summary` of the committed resumed ablation is the table its README shows.

use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};

use crate::eval_common::{committed_sets, percent_interval, pooled_per_count, test_and_fresh_sets};
use rearrange::nn::{Arch, QNet};
use rearrange::render::Image;

fn rearrange(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_rearrange"))
        .args(args)
        .stdin(Stdio::null())
        .output()
        .expect("run rearrange")
}

fn ok(o: &Output) -> String {
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "failed: {err}");
    assert!(!err.contains("panicked"), "{err}");
    String::from_utf8(o.stdout.clone()).unwrap()
}

fn refused(o: &Output) -> String {
    let err = String::from_utf8_lossy(&o.stderr).into_owned();
    assert!(!o.status.success());
    assert!(!err.contains("panicked"), "{err}");
    err
}

fn temp_dir(tag: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("rearrange-exp-cli-{tag}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// The text of a run's log `file`, from `file.gz` where the run is an archived one of
/// `experiments/` (whose per-episode logs are kept compressed).
fn log_text(dir: &Path, file: &str) -> String {
    use std::io::Read;
    if dir.join(file).exists() {
        return std::fs::read_to_string(dir.join(file)).unwrap();
    }
    let gz = std::fs::File::open(dir.join(format!("{file}.gz"))).unwrap();
    let mut text = String::new();
    flate2::read::GzDecoder::new(gz)
        .read_to_string(&mut text)
        .unwrap();
    text
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// A freshly initialised network (no trained model is needed to exercise the commands).
fn model(dir: &Path) -> PathBuf {
    let path = dir.join("model.safetensors");
    let net = QNet::new(&Arch::default(), 1).unwrap();
    rearrange::nn::save(&path, &Arch::default(), net.params()).unwrap();
    path
}

fn straight_scene(dir: &Path) -> PathBuf {
    let scene = rearrange::sim::Scene::with_bodies(
        glam::Vec2::new(25.0, 1.0),
        glam::Vec2::new(25.0, 8.0),
        glam::Vec2::new(25.0, 20.0),
        &[glam::Vec2::new(45.0, 26.0)],
    );
    let path = dir.join("scene.json");
    std::fs::write(&path, scene.to_json()).unwrap();
    path
}

fn decode_gif_frames(path: &Path) -> (u16, u16, usize) {
    let bytes = std::fs::read(path).unwrap();
    let mut dec = gif::DecodeOptions::new().read_info(&bytes[..]).unwrap();
    let (w, h) = (dec.width(), dec.height());
    let mut n = 0;
    while dec.read_next_frame().unwrap().is_some() {
        n += 1;
    }
    (w, h, n)
}

#[test]
fn plan_prints_the_plan_and_labels_sets() {
    let d = temp_dir("plan");
    let scene = straight_scene(&d);
    let json = d.join("plan.json");
    let out = ok(&rearrange(&[
        "plan",
        "--scene",
        s(&scene),
        "--json",
        s(&json),
    ]));
    assert!(out.contains("solved: yes"), "{out}");
    assert!(out.contains("plan:   3 3 3"), "{out}");
    let plan: rearrange::plan::PlanResult =
        serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    assert!(out.contains(&format!("length: {} actions", plan.actions.len())));
    let out = ok(&rearrange(&[
        "plan",
        "--scenes",
        "2",
        "--obstacles",
        "2",
        "--budget",
        "50",
    ]));
    assert!(
        out.lines().nth(1).unwrap().trim_start().starts_with("2 "),
        "{out}"
    );
    let err = refused(&rearrange(&["plan", "--scene", s(&scene), "--budget", "0"]));
    assert!(err.contains("--budget"), "{err}");
    let err = refused(&rearrange(&["plan", "--scene", s(&d.join("missing.json"))]));
    assert!(err.contains("missing.json"), "{err}");
}

#[test]
fn rollout_writes_gif_and_filmstrip() {
    let d = temp_dir("rollout");
    let m = model(&d);
    let scene = straight_scene(&d);
    let (gif, png) = (d.join("ep.gif"), d.join("ep.png"));
    let out = ok(&rearrange(&[
        "rollout",
        "--model",
        s(&m),
        "--scene",
        s(&scene),
        "--gif",
        s(&gif),
        "--filmstrip",
        s(&png),
        "--size",
        "128",
    ]));
    let steps: usize = out
        .lines()
        .find_map(|l| l.strip_prefix("steps:"))
        .unwrap()
        .trim()
        .parse()
        .unwrap();
    let (w, h, n) = decode_gif_frames(&gif);
    assert_eq!((w, h), (128 + 6 + 128, 128 + 22));
    assert_eq!(n, steps + 1, "one frame per state");
    let strip = Image::decode_png(&std::fs::read(&png).unwrap()).unwrap();
    assert_eq!(strip.width, 5 * 256 + 6 * 4);
    let err = refused(&rearrange(&[
        "rollout",
        "--model",
        s(&m),
        "--seed",
        "1",
        "--size",
        "9",
    ]));
    assert!(err.contains("--size"), "{err}");
    let err = refused(&rearrange(&[
        "rollout",
        "--model",
        s(&d.join("nope")),
        "--seed",
        "1",
    ]));
    assert!(err.contains("nope"), "{err}");
}

/// Runs `args` (with `--camera C` when given), which must succeed, and whether it warned.
fn warns_with_camera<'a>(mut args: Vec<&'a str>, camera: Option<&'a str>) -> bool {
    if let Some(c) = camera {
        args.extend(["--camera", c]);
    }
    let o = rearrange(&args);
    ok(&o);
    String::from_utf8_lossy(&o.stderr).contains("warning")
}

/// A checkpoint that records the top-down camera (`task.camera = "top_down"`) is seen through
/// it by `eval` and `rollout` without `--camera`; an explicit `--camera` wins, with a warning
/// when it contradicts the checkpoint.
#[test]
fn eval_and_rollout_see_through_the_camera_the_checkpoint_records() {
    let d = temp_dir("camera");
    let (top, plain) = (d.join("top.safetensors"), model(&d));
    let net = QNet::new(&Arch::default(), 1).unwrap();
    let tags = rearrange::pixels::CameraView::TopDown.tags();
    rearrange::nn::save_tagged(&top, &Arch::default(), net.params(), &tags).unwrap();
    let scene = straight_scene(&d);
    let strip = |model: &Path, camera: Option<&str>, name: &str| {
        let png = d.join(name);
        let mut args = vec!["rollout", "--model", s(model), "--scene", s(&scene)];
        args.extend(["--filmstrip", s(&png)]);
        let warned = warns_with_camera(args, camera);
        (
            Image::decode_png(&std::fs::read(&png).unwrap()).unwrap(),
            warned,
        )
    };
    let (recorded, warned) = strip(&top, None, "recorded.png");
    assert!(!warned);
    assert_eq!(
        strip(&top, Some("top-down"), "asked.png"),
        (recorded.clone(), false)
    );
    let (oblique, warned) = strip(&top, Some("oblique"), "overridden.png");
    assert!(warned, "--camera contradicting the checkpoint warns");
    assert_ne!(oblique, recorded);
    assert_eq!(
        strip(&plain, None, "plain.png"),
        (oblique, false),
        "no tag: oblique"
    );

    let eval = |camera: Option<&str>, name: &str| {
        let jsonl = d.join(name);
        let mut args = vec![
            "eval",
            "--model",
            s(&top),
            "--obstacles",
            "2",
            "--scenes",
            "2",
        ];
        args.extend(["--episodes-jsonl", s(&jsonl)]);
        let warned = warns_with_camera(args, camera);
        (std::fs::read_to_string(&jsonl).unwrap(), warned)
    };
    let (recorded, warned) = eval(None, "recorded.jsonl");
    assert!(!warned);
    assert_eq!(eval(Some("top-down"), "asked.jsonl"), (recorded, false));
    assert!(eval(Some("oblique"), "overridden.jsonl").1);
    // An ensemble or average of checkpoints of two cameras is refused, naming the odd file.
    let err = refused(&rearrange(&[
        "eval",
        "--model",
        s(&plain),
        "--model",
        s(&top),
        "--scenes",
        "1",
    ]));
    assert!(err.contains("top.safetensors"), "{err}");
}

#[test]
fn robustness_reports_every_scenario_with_pictures() {
    let d = temp_dir("robustness");
    let m = model(&d);
    let out_dir = d.join("rob");
    let out = ok(&rearrange(&[
        "robustness",
        "--model",
        s(&m),
        "--scenes",
        "1",
        "--out",
        s(&out_dir),
        "--size",
        "64",
    ]));
    let names = [
        "move-object",
        "move-obstacle",
        "move-target",
        "low-friction",
        "distractor",
        "obstacles-3",
        "obstacles-4",
    ];
    for n in names {
        assert!(out.contains(n), "{out}");
        Image::decode_png(&std::fs::read(out_dir.join(format!("{n}.png"))).unwrap()).unwrap();
        let (w, _, frames) = decode_gif_frames(&out_dir.join(format!("{n}.gif")));
        assert_eq!(w, 128 + 6 + 64);
        assert!(frames >= 2);
    }
    let report: Vec<rearrange::eval::robustness::ScenarioReport> =
        serde_json::from_str(&std::fs::read_to_string(out_dir.join("report.json")).unwrap())
            .unwrap();
    assert_eq!(report.len(), 7);
    assert_eq!(
        report[3].perturbed, 1,
        "low friction is applied from the start"
    );
}

#[test]
fn sampler_plot_draws_fig4() {
    let d = temp_dir("sampler");
    let scene = d.join("scene.json");
    ok(&rearrange(&["scene", "--seed", "3", "--out", s(&scene)]));
    let png = d.join("fig4.png");
    let out = ok(&rearrange(&[
        "sampler",
        "--scene",
        s(&scene),
        "--plot",
        s(&png),
        "--walks",
        "3",
        "--size",
        "256",
    ]));
    assert!(out.contains("/3 collide"), "{out}");
    let img = Image::decode_png(&std::fs::read(&png).unwrap()).unwrap();
    assert_eq!(img.width, 256);
    assert!(img.height > 256);
}

#[test]
fn play_refuses_without_a_terminal() {
    let err = refused(&rearrange(&["play", "--episodes", "1"]));
    assert!(err.contains("terminal"), "{err}");
}

#[test]
fn ablation_trains_resumes_evaluates_and_plots() {
    let d = temp_dir("ablation");
    let cfg = d.join("tiny.toml");
    std::fs::write(&cfg, "[eval]\nevery = 2\nscenes = 1\n").unwrap();
    let out_dir = d.join("abl");
    let args = [
        "ablation",
        "--seeds",
        "5",
        "--episodes",
        "2",
        "--config",
        s(&cfg),
        "--eval-scenes",
        "1",
        "--out",
        s(&out_dir),
        "--threads",
        "1",
    ];
    let out = ok(&rearrange(&args));
    for name in ["bc-informed", "bc-only", "neither"] {
        let run = out_dir.join(format!("{name}-seed-5"));
        let text = std::fs::read_to_string(run.join("config.toml")).unwrap();
        let cfg: toml::Table = toml::from_str(&text).unwrap();
        let flag = |k: &str| cfg[k].as_bool().unwrap();
        assert_eq!(
            (flag("buffer_control"), flag("informed_exploration")),
            match name {
                "bc-informed" => (true, true),
                "bc-only" => (true, false),
                _ => (false, false),
            }
        );
        let summaries: Vec<rearrange::eval::Summary> =
            serde_json::from_str(&std::fs::read_to_string(run.join("final-eval.json")).unwrap())
                .unwrap();
        assert_eq!(
            summaries.iter().map(|s| s.obstacles).collect::<Vec<_>>(),
            [2, 3, 4]
        );
    }
    // The tables of `summary`: a row per run, then a row per configuration.
    assert!(out.contains("share ≥ ½ at"), "{out}");
    for label in [
        "buffer control + informed",
        "buffer control only",
        "neither",
    ] {
        assert_eq!(out.matches(&format!("| {label} ")).count(), 2, "{out}");
    }
    assert!(out.contains("| 1 (5)"), "{out}");
    let table = std::fs::read_to_string(out_dir.join("ablation.csv")).unwrap();
    let lines: Vec<&str> = table.lines().collect();
    assert_eq!(lines.len(), 4, "{table}");
    assert!(
        lines[0].starts_with("configuration,seed,episodes,training_successes,first_half_share,")
    );
    assert!(lines[3].starts_with("neither,5,2,"), "{table}");
    let metrics = out_dir.join("neither-seed-5/metrics.csv");
    let before = std::fs::read(&metrics).unwrap();
    let final_eval = out_dir.join("bc-only-seed-5/final-eval.json");
    let evaluated = std::fs::metadata(&final_eval).unwrap().modified().unwrap();
    for f in ["fig5a", "fig5b", "fig5c", "fig5d"] {
        let img =
            Image::decode_png(&std::fs::read(out_dir.join(format!("figures/{f}.png"))).unwrap())
                .unwrap();
        assert_eq!((img.width, img.height), (720, 440));
    }
    // Again: nothing is retrained, and the evaluations are kept.
    ok(&rearrange(&args));
    assert_eq!(std::fs::read(&metrics).unwrap(), before);
    let kept = std::fs::metadata(&final_eval).unwrap().modified().unwrap();
    assert_eq!(kept, evaluated);
    // On other scenes the runs are evaluated again.
    let mut two = args;
    two[8] = "2";
    ok(&rearrange(&two));
    // Fewer episodes than the runs have is refused, and the runs are kept as they are.
    let mut fewer = args;
    fewer[4] = "1";
    let err = refused(&rearrange(&fewer));
    assert!(err.contains("already has 2 episodes"), "{err}");
    assert_eq!(std::fs::read(&metrics).unwrap(), before);
    let summaries: Vec<rearrange::eval::Summary> =
        serde_json::from_str(&std::fs::read_to_string(&final_eval).unwrap()).unwrap();
    assert!(summaries.iter().all(|s| s.scenes == 2), "{summaries:?}");

    // `plot` on the same runs, with a planner line.
    let plan = d.join("plan.json");
    ok(&rearrange(&[
        "plan",
        "--scenes",
        "1",
        "--obstacles",
        "2",
        "--budget",
        "200",
        "--json",
        s(&plan),
    ]));
    let runs: Vec<String> = ["bc-informed", "neither"]
        .iter()
        .map(|n| {
            out_dir
                .join(format!("{n}-seed-5"))
                .to_string_lossy()
                .into_owned()
        })
        .collect();
    let figs = d.join("figs");
    let out = ok(&rearrange(&[
        "plot",
        "--runs",
        &runs[0],
        &runs[1],
        "--out",
        s(&figs),
        "--planner",
        s(&plan),
    ]));
    assert!(out.contains("NEITHER: 1 run"), "{out}");
    assert!(figs.join("fig5c.png").exists());
    let err = refused(&rearrange(&["plot", "--runs", s(&d), "--out", s(&figs)]));
    assert!(err.contains("no metrics.csv"), "{err}");
}

/// The RL recipes' learning curves (docs/experiments/figures.md): `plot --evals --final` on the
/// committed runs of the eightfold-rate recipe (4,000 episodes) and of the best recipe, with a
/// discount of 0.95 (8,000 episodes), reads each run's test-scene reports of its target
/// networks, every 500 episodes, and draws the committed figures byte for byte; bad patterns
/// and a missing report are refused, naming them.
#[test]
fn plot_of_the_rl_recipes_draws_their_committed_figures_from_their_reports() {
    let runs = plot_draws_committed_figures("recipe-a-her-aug-testbase-lrrise8", 4000);
    plot_draws_committed_figures("recipe-a-her-aug-testbase-lrrise8-gamma95", 8000);
    let figs = temp_dir("plot-rl");
    let refused_with = |extra: [&str; 2]| {
        let mut a = vec!["plot", "--runs", runs[0].as_str(), "--out", s(&figs)];
        a.extend(extra);
        refused(&rearrange(&a))
    };
    let err = refused_with(["--evals", "eval-test-target.json"]);
    assert!(err.contains("holding {episode} once"), "{err}");
    let err = refused_with(["--evals", "eval-none-ep{episode}.json"]);
    assert!(
        err.contains("no file matches") && err.contains(&runs[0]),
        "{err}"
    );
    let err = refused_with(["--final", "eval-none.json"]);
    assert!(err.contains("eval-none.json: cannot read"), "{err}");
    std::fs::remove_dir_all(&figs).unwrap();
}

/// The paper's three configurations on the RL recipe's mixture (docs/experiments/figures.md):
/// `plot` on seed 7 of each, archived at 4,000 episodes, and on the recipe's seed 7 (informed
/// sampling only, 8,000 episodes) draws the committed figures byte for byte, one legend entry a
/// configuration.
#[test]
fn plot_of_the_paper_configurations_on_the_rl_mixture_draws_their_committed_figures() {
    let rl = Path::new(env!("CARGO_MANIFEST_DIR")).join("experiments/rl");
    let runs: Vec<String> = [
        "recipe-gamma95-bc-informed",
        "recipe-gamma95-bc-only",
        "recipe-gamma95-neither",
        "recipe-a-her-aug-testbase-lrrise8-gamma95",
    ]
    .iter()
    .map(|r| s(&rl.join(r).join("seed-7")).to_owned())
    .collect();
    let out = plot_draws_the_figures_in(
        "plot-paper-configs",
        &runs,
        "eval-all-target-ep004000.json",
        &rl.join("recipe-gamma95-paper-configs-figures"),
    );
    for label in [
        "BUFFER CONTROL + INFORMED TOP-DOWN: 1 run",
        "BUFFER CONTROL ONLY TOP-DOWN: 1 run",
        "NEITHER TOP-DOWN: 1 run",
        "INFORMED ONLY TOP-DOWN: 1 run",
    ] {
        assert!(out.contains(label), "{out}");
    }
}

/// `plot --evals 'eval-test-target-ep{episode}.json' --final eval-all-target-epLAST.json` on
/// seeds 7, 8 and 9 of `experiments/rl/RECIPE/`, whose reports run from 500 to `last`
/// episodes, draws the PNGs committed in its `figures/`; returns the runs' directories.
fn plot_draws_committed_figures(recipe: &str, last: u32) -> Vec<String> {
    let archive = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("experiments/rl")
        .join(recipe);
    let runs: Vec<String> = [7, 8, 9]
        .iter()
        .map(|seed| s(&archive.join(format!("seed-{seed}"))).to_owned())
        .collect();
    let out = plot_draws_the_figures_in(
        "plot-rl",
        &runs,
        &format!("eval-all-target-ep{last:06}.json"),
        &archive.join("figures"),
    );
    let episodes: Vec<String> = (1..=last / 500).map(|k| (500 * k).to_string()).collect();
    for run in &runs {
        let line = format!(
            "{run}: {} evaluations ({RL_EVALS}), episodes {}",
            episodes.len(),
            episodes.join(", ")
        );
        assert!(out.contains(&line), "{out}");
    }
    runs
}

/// The pattern of the RL archives' test-scene reports of their target networks.
const RL_EVALS: &str = "eval-test-target-ep{episode}.json";

/// `plot --evals RL_EVALS --final FINAL` on `runs`, into a temporary directory named by `tag`
/// (tests run side by side), draws exactly the four PNGs in `committed`; returns what it
/// printed.
fn plot_draws_the_figures_in(
    tag: &str,
    runs: &[String],
    final_file: &str,
    committed: &Path,
) -> String {
    let figs = temp_dir(tag);
    let mut args = vec!["plot", "--runs"];
    args.extend(runs.iter().map(String::as_str));
    args.extend([
        "--out",
        s(&figs),
        "--evals",
        RL_EVALS,
        "--final",
        final_file,
    ]);
    let out = ok(&rearrange(&args));
    for name in ["fig5a", "fig5b", "fig5c", "fig5d"] {
        let file = format!("{name}.png");
        assert!(
            std::fs::read(figs.join(&file)).unwrap()
                == std::fs::read(committed.join(&file)).unwrap(),
            "{}: {file} differs from the committed one",
            committed.display()
        );
    }
    std::fs::remove_dir_all(&figs).unwrap();
    out
}

/// The committed runs of `experiments/ablation-resumed/`, in the shell's `*-seed-?` order.
fn resumed_ablation_runs() -> Vec<String> {
    committed_runs("ablation-resumed")
}

/// The committed runs in `experiments/DIR/`, in the shell's `*-seed-?` order.
fn committed_runs(dir: &str) -> Vec<String> {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("experiments")
        .join(dir);
    let mut runs: Vec<String> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.is_dir() && p.file_name().unwrap().to_str().unwrap().contains("-seed-"))
        .map(|p| p.to_string_lossy().into_owned())
        .collect();
    runs.sort();
    runs
}

/// The ten committed 10,000-episode ablation runs of seeds 7 and 8 that the later fixtures'
/// READMEs give to `summary`, in their order: `ablation-informed-only/informed-only-seed-?
/// ablation-stepmatched/bc-informed-every-episode-seed-? ablation-resumed/*-seed-?`.
fn ten_thousand_episode_runs() -> Vec<String> {
    let mut runs = committed_runs("ablation-informed-only");
    runs.extend(committed_runs("ablation-stepmatched"));
    runs.extend(resumed_ablation_runs());
    runs
}

/// The lines of `summary`'s two tables whose first cell is `configuration`, or begins with it
/// and a space (a label with settings appended by `tell_apart` in `src/cli/plot.rs`).
fn rows_of<'a>(out: &'a str, configuration: &str) -> Vec<&'a str> {
    let start = format!("| {configuration} ");
    out.lines().filter(|l| l.starts_with(&start)).collect()
}

/// The `N` lines of [`rows_of`], after checking there are just these `N`: a configuration's
/// run rows (first table, in the order of `--runs`) and its row of the second table.
fn rows_exactly<'a, const N: usize>(out: &'a str, configuration: &str) -> [&'a str; N] {
    let rows = rows_of(out, configuration);
    rows.try_into().unwrap_or_else(|rows: Vec<&str>| {
        panic!("{configuration}: {} rows, not {N}: {out}", rows.len())
    })
}

/// A configuration of two runs in `summary`'s output: its two run rows and its row of the
/// second table, after checking there are just these three.
fn two_runs_and_mean<'a>(out: &'a str, configuration: &str) -> [&'a str; 3] {
    rows_exactly(out, configuration)
}

/// Checks that the committed run `run`'s config.toml holds `setting` and is
/// `experiments/OTHER/config.toml` with `other_setting` in its place, nothing else changed.
fn config_differs_only_in(run: &str, setting: &str, other: &str, other_setting: &str) {
    let config = |dir: &Path| std::fs::read_to_string(dir.join("config.toml")).unwrap();
    let ours = config(Path::new(run));
    let theirs = config(
        &Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("experiments")
            .join(other),
    );
    assert!(ours.contains(setting), "{run}: {ours}");
    assert_eq!(
        ours.replace(setting, other_setting),
        theirs,
        "{run} against {other}"
    );
}

/// A Markdown table row's cells, trimmed.
fn cells(row: &str) -> Vec<&str> {
    let c: Vec<&str> = row.split('|').map(str::trim).collect();
    c[1..c.len() - 1].to_vec()
}

/// `summary --at 5000,7000,10000 --runs RUNS`, the command each ablation fixture's README
/// writes, after checking that `experiments/DIR/README.md` holds its output (both tables).
fn summary_in_readme(runs: &[String], dir: &str) -> String {
    let mut args = vec!["summary", "--at", "5000,7000,10000", "--runs"];
    args.extend(runs.iter().map(String::as_str));
    let out = ok(&rearrange(&args));
    let readme = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("experiments")
        .join(dir)
        .join("README.md");
    let readme = std::fs::read_to_string(readme).unwrap();
    assert!(readme.contains(&out), "{dir}/README.md lacks:\n{out}");
    out
}

#[test]
fn summary_of_the_resumed_ablation_is_its_readme_table() {
    let runs = resumed_ablation_runs();
    assert_eq!(runs.len(), 6, "{runs:?}");
    let out = summary_in_readme(&runs, "ablation-resumed");
    // Neither's two seeds went on to 10,000 episodes (made again from episode 0): every run
    // has a share at 10,000, and the configuration's mean is of both runs.
    let neither = two_runs_and_mean(&out, "neither");
    assert!(neither[0].contains("| 10,000 "), "{}", neither[0]);
    assert!(
        neither[0].contains("0.107 % / 0.399 % / 2.196 %"),
        "{}",
        neither[0]
    );
    assert!(neither[1].contains("| 10,000 "), "{}", neither[1]);
    assert!(
        neither[1].contains("0.000 % / 0.068 % / 0.335 %"),
        "{}",
        neither[1]
    );
    assert!(!out.contains(" of 2 runs)"), "{out}");
    assert!(neither[2].contains("| 1.266 % "), "{}", neither[2]);
    assert!(out.contains("168 of 1,800 (9.3 % [8.1, 10.8])"), "{out}");
}

/// A run that stopped before the last `--at` episode: its share there is `–`, and the
/// configuration's mean says of how many runs it is. Neither's seed 8, cut to its first 7,000
/// episodes and 7 evaluations, without a final evaluation, beside seed 7 at 10,000.
#[test]
fn summary_marks_a_run_that_stopped_early() {
    let runs = resumed_ablation_runs();
    let seed_7 = runs.iter().find(|r| r.ends_with("neither-seed-7")).unwrap();
    let seed_8 = Path::new(runs.iter().find(|r| r.ends_with("neither-seed-8")).unwrap());
    let d = temp_dir("summary-early");
    let cut = d.join("neither-seed-8");
    std::fs::create_dir_all(&cut).unwrap();
    std::fs::copy(seed_8.join("config.toml"), cut.join("config.toml")).unwrap();
    for (file, rows) in [("metrics.csv", 7000), ("eval.csv", 7)] {
        let text = log_text(seed_8, file);
        let kept: Vec<&str> = text.lines().take(rows + 1).collect();
        assert_eq!(kept.len(), rows + 1, "{file}");
        std::fs::write(cut.join(file), kept.join("\n") + "\n").unwrap();
    }
    let out = ok(&rearrange(&[
        "summary",
        "--at",
        "5000,7000,10000",
        "--runs",
        seed_7,
        s(&cut),
    ]));
    let rows = two_runs_and_mean(&out, "neither");
    assert!(rows[0].contains("| 10,000 "), "{}", rows[0]);
    assert!(!rows[0].contains("/ –"), "{}", rows[0]);
    assert!(rows[1].contains("| 7,000 "), "{}", rows[1]);
    assert!(rows[1].contains("0.000 % / 0.068 % / –"), "{}", rows[1]);
    // Its evaluations, and no final evaluation.
    assert_eq!(
        cells(rows[1])[7..9],
        ["1 of 7 (1 success)", "–"],
        "{}",
        rows[1]
    );
    // The mean at 5,000 and 7,000 is of both runs, at 10,000 of seed 7 alone; the pooled final
    // success is seed 7's 900 test episodes only.
    assert_eq!(
        cells(rows[2])[1..],
        [
            "2 (7, 8)",
            "0.054 %",
            "0.233 %",
            "2.196 % (1 of 2 runs)",
            "97 of 900 (10.8 % [8.9, 13.0])"
        ],
        "{}",
        rows[2]
    );
    std::fs::remove_dir_all(&d).unwrap();
}

/// Two configurations that the switches label alike (both methods) but that differ in another
/// setting: `summary` and `plot` append the setting, so that their rows and legend entries are
/// told apart, and a configuration without a twin keeps its plain label. The committed run of
/// both methods, seed 7, beside a copy whose config.toml has a learning round every episode.
#[test]
fn summary_and_plot_tell_apart_configurations_labelled_alike() {
    let runs = resumed_ablation_runs();
    let both = Path::new(
        runs.iter()
            .find(|r| r.ends_with("bc-informed-seed-7"))
            .unwrap(),
    );
    let neither = runs.iter().find(|r| r.ends_with("neither-seed-7")).unwrap();
    let d = temp_dir("summary-alike");
    let every = d.join("bc-informed-every-episode-seed-7");
    std::fs::create_dir_all(&every).unwrap();
    for file in ["metrics.csv.gz", "eval.csv", "final-eval.json"] {
        std::fs::copy(both.join(file), every.join(file)).unwrap();
    }
    let config = std::fs::read_to_string(both.join("config.toml")).unwrap();
    assert!(config.contains("rare_probability = 0.1\n"), "{config}");
    let config = config.replace("rare_probability = 0.1\n", "rare_probability = 1.0\n");
    std::fs::write(every.join("config.toml"), config).unwrap();
    let both = s(both);
    let out = ok(&rearrange(&["summary", "--runs", both, s(&every), neither]));
    // Every row of both methods carries the setting (rows_of matches the start of a label).
    let labels: Vec<&str> = rows_of(&out, "buffer control + informed")
        .iter()
        .map(|r| cells(r)[0])
        .collect();
    assert_eq!(labels.len(), 4, "{out}");
    assert!(
        labels
            .iter()
            .all(|l| l.contains(" update.rare_probability = ")),
        "{out}"
    );
    // One row in each table: the run, and its configuration of one run (seed 7).
    for value in ["0.1", "1.0"] {
        let label = format!("buffer control + informed update.rare_probability = {value}");
        let rows: [&str; 2] = rows_exactly(&out, &label);
        assert_eq!(cells(rows[0])[..2], [label.as_str(), "7"], "{}", rows[0]);
        assert_eq!(
            cells(rows[1])[..2],
            [label.as_str(), "1 (7)"],
            "{}",
            rows[1]
        );
    }
    let _: [&str; 2] = rows_exactly(&out, "neither");
    // The legend of `plot`, in capitals.
    let figs = d.join("figs");
    let out = ok(&rearrange(&[
        "plot",
        "--runs",
        both,
        s(&every),
        neither,
        "--out",
        s(&figs),
    ]));
    assert!(
        out.contains("BUFFER CONTROL + INFORMED UPDATE.RARE_PROBABILITY = 0.1: 1 run(s)"),
        "{out}"
    );
    assert!(
        out.contains("BUFFER CONTROL + INFORMED UPDATE.RARE_PROBABILITY = 1.0: 1 run(s)"),
        "{out}"
    );
    assert!(out.contains("\nNEITHER: 1 run(s)"), "{out}");
    std::fs::remove_dir_all(&d).unwrap();
}

/// The step-matched control (`experiments/ablation-stepmatched/`): its README's tables are
/// `summary` of its two runs beside the committed runs of both methods and neither, seeds 7 and
/// 8, and they show what its README says: as many minibatch steps as neither, and pooled over
/// the seeds the final successes of the paper's schedule, fewer than neither's.
#[test]
fn summary_of_the_step_matched_control_is_its_readme_table() {
    // The README's `ablation-stepmatched/bc-informed-every-episode-seed-?
    // ablation-resumed/bc-informed-seed-? ablation-resumed/neither-seed-?`.
    let mut runs = committed_runs("ablation-stepmatched");
    runs.extend(
        resumed_ablation_runs()
            .into_iter()
            .filter(|r| !r.contains("bc-only")),
    );
    assert_eq!(runs.len(), 6, "{runs:?}");
    let out = summary_in_readme(&runs, "ablation-stepmatched");
    let [seed7, seed8, pooled] = two_runs_and_mean(
        &out,
        "buffer control + informed update.rare_probability = 1.0",
    )
    .map(cells);
    let neither = two_runs_and_mean(&out, "neither");
    assert_eq!((seed7[3], seed8[3]), ("21 (14)", "10 (4)"), "{out}");
    for run in [&seed7, &seed8] {
        assert_eq!(run[6], "never", "{out}");
    }
    assert_eq!(
        (
            seed7[9],
            seed8[9],
            cells(neither[0])[9],
            cells(neither[1])[9]
        ),
        ("79,504", "79,464", "79,824", "79,824"),
        "{out}"
    );
    let paper = cells(
        rows_of(
            &out,
            "buffer control + informed update.rare_probability = 0.1",
        )[2],
    );
    assert_eq!(pooled[5], "62 of 1,800 (3.4 % [2.7, 4.4])", "{out}");
    assert_eq!(paper[5], "63 of 1,800 (3.5 % [2.7, 4.5])", "{out}");
    assert_eq!(
        cells(neither[2])[5],
        "168 of 1,800 (9.3 % [8.1, 10.8])",
        "{out}"
    );
}

/// Informed sampling without buffer control (`experiments/ablation-informed-only/`, seeds 7 and
/// 8): each seed's config is neither's but for the sampler, its README's tables are `summary`
/// of the two beside the committed runs of the step-matched control and of the paper's three
/// configurations, and they show what its README says: with a round after every episode as in
/// the step-matched control, but every experience stored, it solved far more test episodes
/// than that control, and more than neither.
#[test]
fn summary_of_informed_sampling_alone_is_its_readme_table() {
    let informed_runs = committed_runs("ablation-informed-only");
    assert_eq!(informed_runs.len(), 2, "{informed_runs:?}");
    for (run, seed) in informed_runs.iter().zip([7, 8]) {
        assert!(run.ends_with(&format!("-seed-{seed}")), "{run}");
        config_differs_only_in(
            run,
            "informed_exploration = true",
            &format!("ablation-resumed/neither-seed-{seed}"),
            "informed_exploration = false",
        );
    }
    let runs = ten_thousand_episode_runs();
    assert_eq!(runs[..2], informed_runs);
    assert_eq!(runs.len(), 10, "{runs:?}");
    let out = summary_in_readme(&runs, "ablation-informed-only");
    let [seed7, seed8, informed] = two_runs_and_mean(&out, "informed only").map(cells);
    assert_eq!((seed7[3], seed7[9]), ("173 (159)", "79,872"), "{out}");
    assert_eq!((seed8[3], seed8[9]), ("74 (68)", "79,856"), "{out}");
    assert_eq!(seed8[8], "8.0 / 7.0 / 5.7 %", "{out}");
    let [every7, every8, every_pooled] = two_runs_and_mean(
        &out,
        "buffer control + informed update.rare_probability = 1.0",
    )
    .map(cells);
    assert_eq!((every7[3], every7[9]), ("21 (14)", "79,504"), "{out}");
    assert_eq!((every8[3], every8[9]), ("10 (4)", "79,464"), "{out}");
    assert_eq!(informed[5], "211 of 1,800 (11.7 % [10.3, 13.3])", "{out}");
    assert_eq!(every_pooled[5], "62 of 1,800 (3.4 % [2.7, 4.4])", "{out}");
    assert_eq!(
        cells(two_runs_and_mean(&out, "neither")[2])[5],
        "168 of 1,800 (9.3 % [8.1, 10.8])",
        "{out}"
    );
}

/// Buffer control only with a round after every episode (`experiments/ablation-factorial/`, seeds
/// 7 and 8): each seed's config is buffer control only's with `update.rare_probability = 1.0`,
/// and so the step-matched control's but for the uniform sampler; its README's tables are
/// `summary` of the two beside the ten committed runs of the other 10,000-episode ablations,
/// and they show what its README says: with the storing rule and as many minibatch steps as
/// neither, uniform sampling solved few test episodes, as the informed sampler did.
#[test]
fn summary_of_the_storing_rule_without_the_sampler_is_its_readme_table() {
    let factorial_runs = committed_runs("ablation-factorial");
    assert_eq!(factorial_runs.len(), 2, "{factorial_runs:?}");
    for (run, seed) in factorial_runs.iter().zip(["7", "8"]) {
        assert!(run.ends_with(&format!("bc-only-every-episode-seed-{seed}")));
        config_differs_only_in(
            run,
            "rare_probability = 1.0\n",
            &format!("ablation-resumed/bc-only-seed-{seed}"),
            "rare_probability = 0.1\n",
        );
        config_differs_only_in(
            run,
            "informed_exploration = false",
            &format!("ablation-stepmatched/bc-informed-every-episode-seed-{seed}"),
            "informed_exploration = true",
        );
    }
    // The README's `ablation-factorial/bc-only-every-episode-seed-?` and then the ten.
    let mut runs = factorial_runs;
    runs.extend(ten_thousand_episode_runs());
    assert_eq!(runs.len(), 12, "{runs:?}");
    let out = summary_in_readme(&runs, "ablation-factorial");
    let [seed7, seed8, pooled] =
        two_runs_and_mean(&out, "buffer control only update.rare_probability = 1.0").map(cells);
    assert_eq!(
        (seed7[1], seed7[3], seed7[8], seed7[9]),
        ("7", "10 (6)", "2.0 / 2.7 / 1.0 %", "79,320"),
        "{out}"
    );
    assert_eq!(
        (seed8[1], seed8[3], seed8[7], seed8[8], seed8[9]),
        ("8", "2 (1)", "0 of 10", "1.0 / 1.7 / 0.3 %", "79,320"),
        "{out}"
    );
    assert_eq!(pooled[5], "26 of 1,800 (1.4 % [1.0, 2.1])", "{out}");
    // The other cells of each seed's 2 × 2 at matched rounds, and buffer control only with
    // the paper's schedule.
    for (configuration, seed, successes, steps, final_success) in [
        (
            "informed only",
            7,
            "173 (159)",
            "79,872",
            "21.3 / 18.7 / 9.7 %",
        ),
        ("informed only", 8, "74 (68)", "79,856", "8.0 / 7.0 / 5.7 %"),
        (
            "buffer control + informed update.rare_probability = 1.0",
            7,
            "21 (14)",
            "79,504",
            "0.0 / 1.0 / 1.3 %",
        ),
        (
            "buffer control + informed update.rare_probability = 1.0",
            8,
            "10 (4)",
            "79,464",
            "7.7 / 4.0 / 6.7 %",
        ),
        ("neither", 7, "187 (183)", "79,824", "11.7 / 13.0 / 7.7 %"),
        ("neither", 8, "25 (25)", "79,824", "9.3 / 7.0 / 7.3 %"),
        (
            "buffer control only update.rare_probability = 0.1",
            7,
            "3 (2)",
            "7,440",
            "2.3 / 2.7 / 2.0 %",
        ),
        (
            "buffer control only update.rare_probability = 0.1",
            8,
            "10 (10)",
            "7,848",
            "6.0 / 4.0 / 4.3 %",
        ),
    ] {
        let row = cells(rows_of(&out, configuration)[seed - 7]);
        assert_eq!(
            (row[1], row[3], row[9], row[8]),
            (seed.to_string().as_str(), successes, steps, final_success),
            "{configuration}: {out}"
        );
    }
}

#[test]
fn summary_refuses_bad_runs_and_episodes() {
    let runs = resumed_ablation_runs();
    let err = refused(&rearrange(&[
        "summary",
        "--at",
        "7000,5000",
        "--runs",
        &runs[0],
    ]));
    assert!(
        err.contains("--at 7000,5000: the episodes must increase"),
        "{err}"
    );
    let d = temp_dir("summary");
    let missing = d.join("nothing-here");
    let err = refused(&rearrange(&["summary", "--runs", s(&missing)]));
    assert!(err.contains("nothing-here: not a directory"), "{err}");
    // A directory that is not a run: the file it lacks is named.
    let err = refused(&rearrange(&["summary", "--runs", s(&d)]));
    assert!(err.contains("no metrics.csv"), "{err}");
    // An `imitate` run is told apart.
    let imitate = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("experiments/imitate/from-top-down-seed-39-clearance");
    let err = refused(&rearrange(&["summary", "--runs", s(&imitate)]));
    assert!(err.contains("`imitate` run"), "{err}");
    // A run without config.toml: the file is named.
    let bare = d.join("bare");
    std::fs::create_dir_all(&bare).unwrap();
    std::fs::copy(
        Path::new(&runs[0]).join("metrics.csv.gz"),
        bare.join("metrics.csv.gz"),
    )
    .unwrap();
    let err = refused(&rearrange(&["summary", "--runs", s(&bare)]));
    assert!(err.contains("config.toml"), "{err}");
    std::fs::remove_dir_all(&d).unwrap();
}

/// `pool` of two `eval --json` files: the sets of each obstacle count added up, a row of all
/// of them, and a `--json` that pools again to the same table; files that cannot be pooled
/// are refused with the file named.
#[test]
fn pool_adds_up_evaluation_sets_and_refuses_bad_files() {
    let fixtures = Path::new(env!("CARGO_MANIFEST_DIR")).join("experiments/ablation-resumed");
    let seed7 = fixtures.join("neither-seed-7/final-eval.json");
    let seed8 = fixtures.join("neither-seed-8/final-eval.json");
    let d = temp_dir("pool");
    let pooled = d.join("pooled.json");
    let out = ok(&rearrange(&[
        "pool",
        s(&seed7),
        s(&seed8),
        "--json",
        s(&pooled),
    ]));
    // Neither's two seeds: 11.7 / 13.0 / 7.7 % and 9.3 / 7.0 / 7.3 % of 300 scenes each.
    let lines: Vec<&str> = out.lines().collect();
    assert_eq!(lines[0], "6 sets in 2 files", "{out}");
    assert_eq!(lines.len(), 6, "{out}");
    for (line, start) in lines[2..].iter().zip([
        "        2     600    63 ( 10.5 %)",
        "        3     600    60 ( 10.0 %)",
        "        4     600    45 (  7.5 %)",
        "      all    1800   168 (  9.3 %)  [  8.1,  10.8] %",
    ]) {
        assert!(line.starts_with(start), "{out}");
    }
    let again = ok(&rearrange(&["pool", s(&pooled)]));
    assert_eq!(again.lines().next(), Some("3 sets in 1 file"));
    assert_eq!(again.lines().skip(1).collect::<Vec<_>>(), lines[1..]);

    // One file twice, under two names.
    let twice = fixtures.join("neither-seed-7/../neither-seed-7/final-eval.json");
    let err = refused(&rearrange(&["pool", s(&seed7), s(&twice)]));
    assert!(err.contains("given twice"), "{err}");
    let err = refused(&rearrange(&["pool", s(&d.join("nothing.json"))]));
    assert!(
        err.contains("cannot read") && err.contains("nothing.json"),
        "{err}"
    );
    let not_eval = d.join("not-eval.json");
    std::fs::write(&not_eval, "{\"episodes\": 3}").unwrap();
    let err = refused(&rearrange(&["pool", s(&not_eval)]));
    assert!(
        err.contains("not-eval.json: not an `eval --json` file"),
        "{err}"
    );
    let text = std::fs::read_to_string(&seed7).unwrap();
    // A set whose outcomes do not add up to its scenes.
    let altered = d.join("altered.json");
    std::fs::write(
        &altered,
        text.replacen("\"timeouts\": ", "\"timeouts\": 1", 1),
    )
    .unwrap();
    let err = refused(&rearrange(&["pool", s(&altered)]));
    assert!(
        err.contains("altered.json: the set with 2 obstacles: successes and failures add up"),
        "{err}"
    );
    // Two sets of one obstacle count in one file.
    let doubled = d.join("doubled.json");
    std::fs::write(
        &doubled,
        text.replace("\"obstacles\": 3", "\"obstacles\": 2"),
    )
    .unwrap();
    let err = refused(&rearrange(&["pool", s(&doubled)]));
    assert!(
        err.contains("doubled.json: two sets with 2 obstacles"),
        "{err}"
    );
    std::fs::remove_dir_all(&d).unwrap();
}

/// `k (r % [l, h])`, with k's thousands separated: the successes of every set in the committed
/// `eval --json` files `files` (under `fixtures/`), pooled over sets and obstacle counts.
fn pooled_successes(files: &[String]) -> String {
    let p = rearrange::eval::pool(&committed_sets(files));
    assert_eq!(p.scenes, 900 * files.len());
    let k = p.successes;
    let k = if k >= 1000 {
        format!("{},{:03}", k / 1000, k % 1000)
    } else {
        k.to_string()
    };
    format!("{k} ({})", percent_interval(&p))
}

/// The 2 × 2 at matched rounds on the test set and four fresh sets (`eval --seed 1` … `4`,
/// declared before they ran and committed in `experiments/ablation-factorial/fresh/`): the
/// README's three tables, per seed (4,500 episodes a cell) and over both (9,000), are the
/// committed evaluations pooled.
#[test]
fn the_matched_rounds_two_by_two_on_fresh_sets_is_its_readme_table() {
    let readme = std::fs::read_to_string(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("experiments/ablation-factorial/README.md"),
    )
    .unwrap();
    // Each cell's run directory under fixtures/, by sampler and storing rule.
    let cell = |informed: bool, rule: bool| match (informed, rule) {
        (true, false) => "ablation-informed-only/informed-only",
        (false, false) => "ablation-resumed/neither",
        (true, true) => "ablation-stepmatched/bc-informed-every-episode",
        (false, true) => "ablation-factorial/bc-only-every-episode",
    };
    let files = |informed: bool, rule: bool, seeds: &[u32]| -> Vec<String> {
        let mut files = Vec::new();
        for seed in seeds {
            let run = format!("{}-seed-{seed}", cell(informed, rule));
            files.extend(test_and_fresh_sets(&run, "ablation-factorial/fresh"));
        }
        files
    };
    for (title, seeds) in [
        ("seed 7, of 4,500", &[7][..]),
        ("seed 8, of 4,500", &[8][..]),
        ("seeds 7 and 8, of 9,000", &[7, 8][..]),
    ] {
        let table = format!(
            "| {title} | every experience stored | the storing rule |\n\
             |---|---|---|\n\
             | informed sampler | {} | {} |\n\
             | uniform sampler | {} | {} |",
            pooled_successes(&files(true, false, seeds)),
            pooled_successes(&files(true, true, seeds)),
            pooled_successes(&files(false, false, seeds)),
            pooled_successes(&files(false, true, seeds)),
        );
        assert!(readme.contains(&table), "README lacks:\n{table}");
    }
}

/// A third seed of the paper's three configurations
/// (`experiments/ablation-seed-9/`): each config is seed 8's of `experiments/ablation-resumed/` with
/// `seed = 9`, and the README's tables are `summary` of them beside the resumed ablation's six
/// runs, with seed 9's figures and the three-seed means it states.
#[test]
fn summary_of_the_third_seed_is_its_readme_table() {
    let seed_9 = committed_runs("ablation-seed-9");
    assert_eq!(seed_9.len(), 3, "{seed_9:?}");
    for (run, name) in seed_9.iter().zip(["bc-informed", "bc-only", "neither"]) {
        assert!(run.ends_with(&format!("/{name}-seed-9")), "{run}");
        config_differs_only_in(
            run,
            "seed = 9\n",
            &format!("ablation-resumed/{name}-seed-8"),
            "seed = 8\n",
        );
    }
    // The README's `ablation-seed-9/*-seed-? ablation-resumed/*-seed-?`.
    let mut runs = seed_9;
    runs.extend(resumed_ablation_runs());
    let out = summary_in_readme(&runs, "ablation-seed-9");
    for (configuration, seed_9, pooled) in [
        (
            "buffer control + informed",
            ["1 (0)", "2.0 / 1.3 / 3.0 %", "7,904"],
            "82 of 2,700 (3.0 % [2.5, 3.8])",
        ),
        (
            "buffer control only",
            ["0 (0)", "0.3 / 2.7 / 3.0 %", "7,856"],
            "82 of 2,700 (3.0 % [2.5, 3.8])",
        ),
        (
            "neither",
            ["63 (56)", "18.7 / 13.7 / 9.3 %", "79,824"],
            "293 of 2,700 (10.9 % [9.7, 12.1])",
        ),
    ] {
        let rows: [&str; 4] = rows_exactly(&out, configuration);
        let (run, mean) = (cells(rows[0]), cells(rows[3]));
        assert_eq!(
            (run[1], [run[3], run[8], run[9]]),
            ("9", seed_9),
            "{configuration}: {out}"
        );
        assert_eq!(mean[1], "3 (9, 7, 8)", "{configuration}: {out}");
        assert_eq!(mean[5], pooled, "{configuration}: {out}");
    }
}

/// Neither on the test set and the four fresh sets for three seeds (seed 9's fresh sets
/// declared before they ran, `experiments/ablation-seed-9/fresh/`; seeds 7 and 8's those of the
/// 2 × 2): the README's table is the committed evaluations pooled, per obstacle count and in
/// all.
#[test]
fn neither_over_three_seeds_on_fresh_sets_is_its_readme_table() {
    let readme = std::fs::read_to_string(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("experiments/ablation-seed-9/README.md"),
    )
    .unwrap();
    let files = |seed: u32| match seed {
        9 => test_and_fresh_sets("ablation-seed-9/neither-seed-9", "ablation-seed-9/fresh"),
        _ => test_and_fresh_sets(
            &format!("ablation-resumed/neither-seed-{seed}"),
            "ablation-factorial/fresh",
        ),
    };
    let row = |label: &str, files: &[String]| {
        let per_count = pooled_per_count(&committed_sets(files))
            .map(|p| format!("{} ({:.1} %)", p.successes, 100.0 * p.success_rate));
        format!(
            "| {label} | {} | {} | {} | {} |",
            per_count[0],
            per_count[1],
            per_count[2],
            pooled_successes(files)
        )
    };
    let mut table = vec![
        "| neither, test set and four fresh sets | 2 obstacles | 3 obstacles | 4 obstacles | all, of 4,500 |".to_string(),
        "|---|---|---|---|---|".to_string(),
    ];
    for seed in [7, 8, 9] {
        table.push(row(&format!("seed {seed}"), &files(seed)));
    }
    let all: Vec<String> = [7, 8, 9].into_iter().flat_map(files).collect();
    table.push(row("seeds 7, 8 and 9, of 13,500", &all));
    let table = table.join("\n");
    assert!(readme.contains(&table), "README lacks:\n{table}");
}

/// An archived run (`experiments/`, its per-episode log kept as `metrics.csv.gz`) reads as the
/// same run with the log uncompressed: `summary` prints the same table for both.
#[test]
fn archived_runs_read_their_gzipped_logs_as_plain_ones() {
    let archived = Path::new(env!("CARGO_MANIFEST_DIR")).join("experiments/runs/paper-seed-7");
    let plain = temp_dir("plain-log").join("paper-seed-7");
    std::fs::create_dir_all(&plain).unwrap();
    for f in ["config.toml", "eval.csv", "final-eval.json", "timing.json"] {
        std::fs::copy(archived.join(f), plain.join(f)).unwrap();
    }
    let csv = log_text(&archived, "metrics.csv");
    assert_eq!(
        csv.lines().count(),
        10_001,
        "a header and one row per episode"
    );
    std::fs::write(plain.join("metrics.csv"), &csv).unwrap();
    let table = |dir: &Path| {
        let o = rearrange(&["summary", "--runs", s(dir)]);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        String::from_utf8(o.stdout).unwrap().replace(s(dir), "RUN")
    };
    let (a, b) = (table(&archived), table(&plain));
    assert!(a.contains("| 10,000 "), "the whole log was read: {a}");
    assert_eq!(a, b);
    // A damaged archive is refused with the file named.
    std::fs::remove_file(plain.join("metrics.csv")).unwrap();
    std::fs::write(plain.join("metrics.csv.gz"), b"not gzip").unwrap();
    let err = refused(&rearrange(&["summary", "--runs", s(&plain)]));
    assert!(err.contains("metrics.csv.gz"), "{err}");
}
