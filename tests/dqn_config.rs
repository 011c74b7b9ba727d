//! Contract of `TrainConfig` (`rearrange::dqn::config`): its defaults are the paper's Table I
//! (and Sec. V-C, V-E.2); an empty TOML file is the default; the resolved TOML round-trips;
//! unknown keys, wrong types and out-of-range values are rejected with the field named.

use rearrange::dqn::config::{ConfigError, ConfigFile, ExploitNetwork, TrainConfig};

#[test]
fn defaults_are_table_i() {
    let c = TrainConfig::default();
    assert_eq!(c.learning.learning_rate, 1e-4); // η
    assert_eq!(c.replay.capacity, 200_000); // |D|
    assert_eq!(c.learning.gamma, 0.99); // γ
    assert_eq!(c.task.max_steps, 150); // n_steps
    assert_eq!(c.task.reward_weights, [0.1, 0.2, 1.0]); // α1, α2, α3
    assert_eq!(c.task.step_penalty, 0.0); // no step cost (ours, off)
    assert_eq!((c.update.epsilon1, c.update.epsilon2), (0.4, 0.1)); // ε1, ε2
    assert_eq!((c.schedule.k1, c.schedule.k2), (200, 5000)); // K1, K2
    assert_eq!(c.task.step_cm, 1.0); // d_a
    // Sec. V-C / IV-D.2 / V-E.2 / Alg. 1.
    assert_eq!(c.learning.batch_size, 32);
    assert_eq!(c.learning.target_tau, 0.001);
    assert_eq!(c.episodes, 10_000);
    assert_eq!((c.eval.every, c.eval.scenes), (1000, 300));
    assert_eq!(c.learning.exploit_network, ExploitNetwork::Target);
    assert!(c.buffer_control && c.informed_exploration);
    // Fig. 3: the paper's network.
    assert_eq!(c.network.arch(), rearrange::nn::Arch::default());
    c.validate().unwrap();
}

#[test]
fn default_config_file() {
    insta::assert_snapshot!(TrainConfig::default().to_toml_string());
}

#[test]
fn empty_file_is_the_default_and_partial_files_override() {
    assert_eq!(
        TrainConfig::from_toml_str("").unwrap(),
        TrainConfig::default()
    );
    let c = TrainConfig::from_toml_str(
        "buffer_control = false\n[learning]\nexploit_network = \"primary\"\n[replay]\ncapacity = 1000\n",
    )
    .unwrap();
    assert!(!c.buffer_control);
    assert_eq!(c.learning.exploit_network, ExploitNetwork::Primary);
    assert_eq!(c.replay.capacity, 1000);
    assert_eq!(c.learning.gamma, 0.99);
}

#[test]
fn resolved_toml_round_trips() {
    let mut c = TrainConfig {
        seed: u64::MAX >> 1,
        informed_exploration: false,
        ..TrainConfig::default()
    };
    c.sampler.beta = 123.5;
    c.task.step_penalty = 0.01;
    assert!(c.to_toml_string().contains("step_penalty = 0.01"));
    assert_eq!(TrainConfig::from_toml_str(&c.to_toml_string()).unwrap(), c);
}

fn error_of(text: &str) -> String {
    match TrainConfig::from_toml_str(text) {
        Ok(c) => panic!("accepted {text:?} as {c:?}"),
        Err(e) => e.to_string(),
    }
}

#[test]
fn unknown_keys_and_wrong_types_are_rejected() {
    for (text, needle) in [
        ("sed = 3", "sed"),
        ("[learning]\nlearning_rat = 0.1", "learning_rat"),
        ("[replay]\ncapacity = \"big\"", "capacity"),
        ("[nosuch]\nx = 1", "nosuch"),
        ("[learning]\nexploit_network = \"both\"", "both"),
    ] {
        let msg = error_of(text);
        assert!(msg.contains(needle), "{text:?}: {msg}");
    }
}

#[test]
fn out_of_range_values_name_the_field_and_range() {
    let cases = [
        ("episodes = 0", "episodes"),
        ("[learning]\ngamma = 1.5", "learning.gamma"),
        ("[learning]\nlearning_rate = -1.0", "learning.learning_rate"),
        ("[learning]\nbatch_size = 0", "learning.batch_size"),
        ("[learning]\ntarget_tau = 0.0", "learning.target_tau"),
        ("[schedule]\nk1 = 300\nk2 = 300", "schedule.k2"),
        ("[update]\nepsilon2 = 0.45", "update.epsilon2"),
        (
            "[update]\nrare_probability = 1.5",
            "update.rare_probability",
        ),
        ("[update]\nmin_buffer = 300000", "update.min_buffer"),
        ("[replay]\ncapacity = 0", "replay.capacity"),
        ("[replay]\nlow_ratio = 0.6", "replay.low_ratio"),
        ("[replay]\nminority_keep = 0.0", "replay.minority_keep"),
        ("[sampler]\nsigma = nan", "sampler.sigma"),
        ("[sampler]\nbeta = -1.0", "sampler.beta"),
        ("[sampler]\nskew = inf", "sampler.skew"),
        (
            "[task]\nreward_weights = [0.1, -0.2, 1.0]",
            "task.reward_weights[1]",
        ),
        ("[task]\nstep_cm = 0.0", "task.step_cm"),
        ("[task]\nstep_penalty = 1.5", "task.step_penalty"),
        ("[task]\nstep_penalty = -0.01", "task.step_penalty"),
        ("[eval]\nscenes = 0", "eval.scenes"),
        (
            "[demonstrations]\nprobability = 1.5",
            "demonstrations.probability",
        ),
        (
            "[demonstrations]\nagent_share = -0.1",
            "demonstrations.agent_share",
        ),
        (
            "[demonstrations]\nagent_share = nan",
            "demonstrations.agent_share",
        ),
        (
            "episodes = 10\n[demonstrations]\npretrain_episodes = 11",
            "demonstrations.pretrain_episodes",
        ),
        (
            "[demonstrations]\npretrain_steps = 10000001",
            "demonstrations.pretrain_steps",
        ),
        ("[her]\nratio = 1.5", "her.ratio"),
        (
            "[network]\nchannels = [16, 32, 0, 64, 64, 64]",
            "network.channels[2]",
        ),
        (
            "[network]\nchannels = [16, 32, 32, 64, 64, 257]",
            "network.channels[5]",
        ),
        ("[network]\nhidden = 0", "network.hidden"),
    ];
    for (text, field) in cases {
        match TrainConfig::from_toml_str(text) {
            Err(ConfigError::OutOfRange {
                field: f, allowed, ..
            }) => {
                assert_eq!(f, field, "{text:?}");
                assert!(!allowed.is_empty());
            }
            other => panic!("{text:?}: expected out-of-range {field}, got {other:?}"),
        }
        assert!(error_of(text).contains(field));
    }
}

#[test]
fn load_names_a_missing_file() {
    let path = std::path::Path::new("/nonexistent/dir/train.toml");
    let msg = TrainConfig::load(path).unwrap_err().to_string();
    assert!(msg.contains("/nonexistent/dir/train.toml"), "{msg}");
}

/// Every committed reinforcement-learning recipe (`experiments/rl/*/config.toml`, the run
/// commands of docs/experiments/rl.md) still loads: a renamed or removed key would break them.
/// The one that acts with the target network says so.
#[test]
fn every_committed_rl_recipe_loads() {
    let root = std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("experiments/rl");
    let mut loaded = 0;
    for entry in std::fs::read_dir(&root).expect("experiments/rl exists") {
        let path = entry.expect("a directory entry").path().join("config.toml");
        if path.exists() {
            let cfg =
                TrainConfig::load(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
            if path.to_string_lossy().contains("recipe-a-her-target") {
                assert_eq!(cfg.learning.exploit_network, ExploitNetwork::Target);
                assert!(cfg.her.ratio > 0.0);
            }
            loaded += 1;
        }
    }
    assert!(
        loaded >= 7,
        "only {loaded} recipes under {}",
        root.display()
    );
}
