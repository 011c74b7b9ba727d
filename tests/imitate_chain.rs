//! Chains of DAgger runs (`rearrange::imitate::chain`, `train --method dagger`): a chain makes
//! the same files bit for bit as its links run one by one with `--init` and then `average`;
//! finished links are kept when it is run again; the from-scratch recipe is the measured one
//! (the committed configs of the README's runs); bad chains and flags are refused clearly.

use std::path::{Path, PathBuf};
use std::sync::Mutex;
use std::sync::atomic::AtomicBool;

use rearrange::dqn::ConfigFile;
use rearrange::imitate::chain::{self, CHAIN_FILE, Chain, ChainEvent};
use rearrange::imitate::{self, ImitateConfig};

/// A link a few seconds long.
fn tiny(seed: u64, initial_steps: u32, iterations: u32) -> ImitateConfig {
    let mut c = ImitateConfig {
        seed,
        demo_scenes: 2,
        initial_steps,
        iterations,
        rollouts: 2,
        steps_per_iteration: 2,
        batch_size: 4,
        label_every: 5,
        planner_budget: 1000,
        ..ImitateConfig::default()
    };
    c.task.max_steps = 40;
    c
}

fn tiny_chain() -> Chain {
    Chain {
        average_last: 2,
        links: vec![tiny(5, 3, 1), tiny(6, 0, 2)],
    }
}

fn temp_dir(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("rearrange-chain-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    dir
}

fn bytes(path: &Path) -> Vec<u8> {
    std::fs::read(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

/// The links' events: (index, done) in the order reported.
fn run_logged(chain: &Chain, dir: &Path) -> (chain::ChainFinished, Vec<(usize, bool)>) {
    let seen = Mutex::new(Vec::new());
    let progress = |e: ChainEvent<'_>| {
        if let ChainEvent::Link { index, done, .. } = e {
            seen.lock().unwrap().push((index, done));
        }
    };
    let finished = chain::run_chain(chain, dir, &AtomicBool::new(false), &progress).unwrap();
    (finished, seen.into_inner().unwrap())
}

#[test]
fn a_chain_is_its_links_run_one_by_one_then_averaged() {
    let chain = tiny_chain();
    let dir = temp_dir("whole");
    let (finished, seen) = run_logged(&chain, &dir);
    assert_eq!(seen, vec![(0, false), (1, false)]);
    assert_eq!(finished.links.len(), 2);
    assert_eq!(
        finished.model.as_deref(),
        Some(&*dir.join(imitate::MODEL_FILE))
    );

    // By hand: link 1 from fresh weights, link 2 from link 1's model, the mean of link 2's
    // iterations 1 and 2 (average_last = 2).
    let by_hand = temp_dir("by-hand");
    let stop = AtomicBool::new(false);
    let (a, b) = (by_hand.join("a"), by_hand.join("b"));
    imitate::run(chain.links[0].clone(), None, &a, &stop, &|_| {}).unwrap();
    let init = rearrange::nn::load(&a.join(imitate::MODEL_FILE)).unwrap();
    imitate::run(chain.links[1].clone(), Some(init), &b, &stop, &|_| {}).unwrap();
    // With the links' tags (their method, `dagger`), as the chain writes its model.
    let (arch, mean, tags) = rearrange::nn::load_average(&[
        b.join("policy-it1.safetensors"),
        b.join("policy-it2.safetensors"),
    ])
    .unwrap();
    let mean_path = by_hand.join("mean.safetensors");
    rearrange::nn::save_tagged(&mean_path, &arch, &mean, &tags).unwrap();

    for (link, hand) in [("link-1", &a), ("link-2", &b)] {
        for f in [
            imitate::MODEL_FILE,
            imitate::DATA_FILE,
            imitate::CONFIG_FILE,
        ] {
            assert!(
                bytes(&dir.join(link).join(f)) == bytes(&hand.join(f)),
                "{link}/{f} differs from the run by hand"
            );
        }
    }
    assert!(bytes(&dir.join(imitate::MODEL_FILE)) == bytes(&mean_path));
    assert_eq!(
        Chain::load(&dir.join(CHAIN_FILE)).unwrap(),
        chain,
        "chain.toml holds the chain"
    );

    // Run again: both links are finished and kept, and the model is written again the same.
    let model = bytes(&dir.join(imitate::MODEL_FILE));
    let csv = bytes(&dir.join("link-2").join(imitate::ITERATIONS_FILE));
    let (again, seen) = run_logged(&chain, &dir);
    assert_eq!(seen, vec![(0, true), (1, true)]);
    assert!(again.links.is_empty());
    assert!(bytes(&dir.join(imitate::MODEL_FILE)) == model);
    assert!(bytes(&dir.join("link-2").join(imitate::ITERATIONS_FILE)) == csv);

    // A link whose directory lost its last checkpoint is unfinished: refused, not overwritten;
    // once removed, only it runs again, and it comes out the same.
    std::fs::remove_file(dir.join("link-2/policy-it2.safetensors")).unwrap();
    let err = chain::run_chain(&chain, &dir, &AtomicBool::new(false), &|_| {})
        .expect_err("an unfinished link");
    assert!(
        err.to_string().contains("link-2") && err.to_string().contains("unfinished"),
        "{err}"
    );
    assert!(bytes(&dir.join("link-2").join(imitate::ITERATIONS_FILE)) == csv);
    std::fs::remove_dir_all(dir.join("link-2")).unwrap();
    let (again, seen) = run_logged(&chain, &dir);
    assert_eq!(seen, vec![(0, true), (1, false)]);
    assert_eq!(again.links.len(), 1);
    assert!(bytes(&dir.join(imitate::MODEL_FILE)) == model);

    // Another chain into the same directory is refused and changes nothing.
    let other = Chain {
        average_last: 1,
        ..tiny_chain()
    };
    let err = chain::run_chain(&other, &dir, &AtomicBool::new(false), &|_| {})
        .expect_err("another chain");
    assert!(err.to_string().contains("something else"), "{err}");
    assert_eq!(Chain::load(&dir.join(CHAIN_FILE)).unwrap(), chain);

    std::fs::remove_dir_all(&dir).unwrap();
    std::fs::remove_dir_all(&by_hand).unwrap();
}

/// A raised stop flag ends the chain in its first link, and no model is written.
#[test]
fn a_stopped_chain_writes_no_model() {
    let dir = temp_dir("stop");
    let done = chain::run_chain(&tiny_chain(), &dir, &AtomicBool::new(true), &|_| {}).unwrap();
    assert_eq!(done.links.len(), 1);
    assert!(done.links[0].1.stopped);
    assert!(done.model.is_none());
    assert!(!dir.join(imitate::MODEL_FILE).exists());
    std::fs::remove_dir_all(&dir).unwrap();
}

/// `Chain::from_scratch(S)` is the chain of the committed runs that the README reports: for
/// seeds 7 and 8, the link configs and `chain.toml` of `experiments/imitate/train-seed-{7,8}-clearance`
/// (the clearance chain), and the mean of the last link's last 3 checkpoints. With the plain
/// expert it is the top-down plain chain (`train-seed-{7,8}-top-down`), and with the plain
/// expert and the oblique camera the oblique chain: the configs of
/// `experiments/imitate/dagger-seed-7-test-scenes`, `…-then-9-test-scenes` and
/// `…-then-9-then-11-test-scenes`.
#[test]
fn the_from_scratch_recipe_is_the_measured_chain() {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("experiments/imitate");
    // The `config.toml` of each of `dirs`, and of the three links of a chain directory.
    fn load(root: &Path, dirs: &[impl AsRef<str>]) -> Vec<ImitateConfig> {
        dirs.iter()
            .map(|d| ImitateConfig::load(&root.join(d.as_ref()).join("config.toml")).unwrap())
            .collect()
    }
    let links = |dir: &str| load(&root, &[1, 2, 3].map(|k| format!("{dir}/link-{k}")));
    let chain = Chain::from_scratch(7);
    for (seed, dir) in [(7, "train-seed-7-clearance"), (8, "train-seed-8-clearance")] {
        let chain = Chain::from_scratch(seed);
        assert_eq!(chain.links, links(dir), "{dir}");
        assert_eq!(
            Chain::load(&root.join(dir).join("chain.toml")).unwrap(),
            chain
        );
    }
    let mut plain = chain.clone();
    for link in &mut plain.links {
        assert_eq!(
            (link.planner_clearance, link.planner_clearance_penalty),
            (1.0, 2.0)
        );
        link.planner_clearance = 0.0;
        link.planner_clearance_penalty = ImitateConfig::default().planner_clearance_penalty;
    }
    assert_eq!(plain.links, links("train-seed-7-top-down"));
    let top = root.join("train-seed-7-top-down");
    assert_eq!(Chain::load(&top.join("chain.toml")).unwrap(), plain);
    let mut oblique = plain.clone();
    for link in &mut oblique.links {
        link.task.camera = rearrange::pixels::CameraView::Oblique;
    }
    assert_eq!(
        oblique.links,
        load(
            &root,
            &[
                "dagger-seed-7-test-scenes",
                "dagger-seed-7-then-9-test-scenes",
                "dagger-seed-7-then-9-then-11-test-scenes",
            ]
        )
    );
    assert_eq!(chain.average_last, 3);
    assert_eq!(
        chain.averaged(Path::new("d")),
        [
            "d/link-3/policy-it6.safetensors",
            "d/link-3/policy-it7.safetensors",
            "d/link-3/policy-it8.safetensors"
        ]
        .map(PathBuf::from)
    );
    // Other seeds move every link's seed alike.
    let seeds: Vec<u64> = Chain::from_scratch(20)
        .links
        .iter()
        .map(|l| l.seed)
        .collect();
    assert_eq!(seeds, [20, 22, 24]);
    // And the chain survives its TOML.
    assert_eq!(
        Chain::from_toml_str(&chain.to_toml_string()).unwrap(),
        chain
    );
}

#[test]
fn bad_chains_are_refused_with_the_field_named() {
    let no_links = Chain {
        average_last: 1,
        links: Vec::new(),
    };
    let err = no_links.validate().expect_err("no links").to_string();
    assert!(err.contains("links"), "{err}");
    let too_many = Chain {
        average_last: 4,
        ..tiny_chain()
    };
    let err = too_many
        .validate()
        .expect_err("4 of 3 checkpoints")
        .to_string();
    assert!(err.contains("average_last"), "{err}");
    let bad_link = "average_last = 1\n[[links]]\nlabel_every = 0\n";
    let err = Chain::from_toml_str(bad_link)
        .expect_err("label_every")
        .to_string();
    assert!(err.contains("label_every"), "{err}");
    let err = Chain::from_toml_str("average_last = 1\nlinks = []\nextra = 2\n")
        .expect_err("unknown key")
        .to_string();
    assert!(err.contains("extra"), "{err}");
}

fn cli(args: &[&str]) -> std::process::Output {
    std::process::Command::new(env!("CARGO_BIN_EXE_rearrange"))
        .args(args)
        .stdin(std::process::Stdio::null())
        .output()
        .unwrap()
}

fn stderr(o: &std::process::Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// `train --method dagger`: prints the from-scratch chain, runs a chain file end to end into
/// a directory whose model is the mean of the last link's checkpoints, and refuses the paper's method's options clearly.
#[test]
fn train_method_dagger_runs_a_chain() {
    // The chain `train --method dagger ARGS --print-config` prints.
    let printed = |args: &[&str]| {
        let o = cli(&[&["train", "--method", "dagger"], args, &["--print-config"]].concat());
        assert!(o.status.success(), "{}", stderr(&o));
        Chain::from_toml_str(&String::from_utf8_lossy(&o.stdout)).unwrap()
    };
    let printed_9 = printed(&["--seed", "9"]);
    assert_eq!(printed_9, Chain::from_scratch(9));
    // Its default seed is 7.
    assert_eq!(printed(&[]), Chain::from_scratch(7));
    // `--camera` sets every link's camera, and nothing else.
    let mut want = Chain::from_scratch(9);
    for link in &mut want.links {
        assert_eq!(link.task.camera, rearrange::pixels::CameraView::TopDown);
        link.task.camera = rearrange::pixels::CameraView::Oblique;
    }
    assert_eq!(printed(&["--seed", "9", "--camera", "oblique"]), want);
    // `--planner-clearance` and `--planner-clearance-penalty` set every link's expert, and
    // nothing else. The default chain has the clearance expert (the seventeenth round's,
    // experiments/imitate/train-seed-7-clearance); `--planner-clearance 0` is the thirteenth
    // round's plain expert (train-seed-7-top-down), the penalty back at its neutral default.
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("experiments/imitate");
    let seventeenth = root.join("train-seed-7-clearance");
    assert_eq!(
        printed(&[
            "--planner-clearance",
            "1",
            "--planner-clearance-penalty",
            "2"
        ]),
        Chain::load(&seventeenth.join("chain.toml")).unwrap()
    );
    let thirteenth = Chain::load(&root.join("train-seed-7-top-down/chain.toml")).unwrap();
    assert_eq!(printed(&["--planner-clearance", "0"]), thirteenth);
    let mut want = thirteenth.clone();
    for link in &mut want.links {
        (link.planner_clearance, link.planner_clearance_penalty) = (0.5, 3.0);
    }
    assert_eq!(
        printed(&[
            "--planner-clearance",
            "0.5",
            "--planner-clearance-penalty",
            "3"
        ]),
        want
    );
    for (k, link) in thirteenth.links.iter().enumerate() {
        let file = root.join(format!("train-seed-7-top-down/link-{}/config.toml", k + 1));
        assert_eq!(&ImitateConfig::load(&file).unwrap(), link, "link {}", k + 1);
    }
    let o = cli(&[
        "train",
        "--method",
        "dagger",
        "--planner-clearance",
        "11",
        "--print-config",
    ]);
    assert!(!o.status.success());
    assert!(stderr(&o).contains("planner_clearance"), "{}", stderr(&o));
    let o = cli(&[
        "train",
        "--method",
        "dqn",
        "--planner-clearance",
        "1",
        "--print-config",
    ]);
    assert!(!o.status.success());
    assert!(stderr(&o).contains("--method dagger"), "{}", stderr(&o));

    let dir = temp_dir("cli");
    std::fs::create_dir_all(&dir).unwrap();
    let file = dir.join("chain.toml");
    std::fs::write(&file, tiny_chain().to_toml_string()).unwrap();
    let out = dir.join("run");
    let (f, o) = (file.to_str().unwrap(), out.to_str().unwrap());
    let run = cli(&[
        "train",
        "--method",
        "dagger",
        "--config",
        f,
        "--out",
        o,
        "--threads",
        "2",
    ]);
    assert!(run.status.success(), "{}", stderr(&run));
    let text = String::from_utf8_lossy(&run.stdout);
    assert!(
        text.contains("link 2:") && text.contains("model: "),
        "{text}"
    );
    let (arch, mean, tags) = rearrange::nn::load_average(&tiny_chain().averaged(&out)).unwrap();
    let mean_path = dir.join("mean.safetensors");
    rearrange::nn::save_tagged(&mean_path, &arch, &mean, &tags).unwrap();
    assert!(bytes(&out.join(imitate::MODEL_FILE)) == bytes(&mean_path));

    for (args, needle) in [
        (
            vec!["--episodes", "5"],
            "--episodes is an option of --method dqn",
        ),
        (vec!["--config", f, "--seed", "3"], "set in the file"),
        (vec!["--resume", o], "--resume is an option of --method dqn"),
    ] {
        let mut all = vec!["train", "--method", "dagger"];
        all.extend(args);
        let r = cli(&all);
        assert!(!r.status.success());
        let err = stderr(&r);
        assert!(err.contains(needle) && !err.contains("panicked"), "{err}");
    }
    let bad = dir.join("bad.toml");
    std::fs::write(&bad, "average_last = 9\n[[links]]\niterations = 2\n").unwrap();
    let r = cli(&[
        "train",
        "--method",
        "dagger",
        "--config",
        bad.to_str().unwrap(),
    ]);
    let err = stderr(&r);
    assert!(
        !r.status.success() && err.contains("bad.toml") && err.contains("average_last"),
        "{err}"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}
