//! `gym`: the scene stream, the parallel vector env (equal to its copies stepped one by
//! one, on any thread count), and the trajectory fixture the Python package is checked against
//! (`python/tests/fixtures/trajectories.json`, written from here with
//! `REARRANGE_BLESS=1 cargo test --test all pixels_vec::`).

use glam::Vec2;
use rearrange::eval::{eval_scenes, outcome_name};
use rearrange::gym::{EpisodeEnv, OBS_BYTES, Pick, PixelVecEnv, SceneSource, VecEnvError, VecStep};
use rearrange::pixels::CameraView;
use rearrange::sim::generate::{Distribution, GenConfig, train_scene};
use rearrange::sim::{Action, EnvConfig, Outcome, SimState};
use serde_json::{Value, json};

/// A deterministic action stream (a 64-bit LCG's top bits, modulo 5).
fn lcg_actions(seed: u64, n: usize) -> Vec<Action> {
    let mut x = seed ^ 0x2545_F491_4F6C_DD1D;
    (0..n)
        .map(|_| {
            x = x
                .wrapping_mul(6_364_136_223_846_793_005)
                .wrapping_add(1_442_695_040_888_963_407);
            Action::from_index(((x >> 33) % 5) as usize).unwrap()
        })
        .collect()
}

/// The action whose direction best follows `want`.
fn toward(want: Vec2) -> Action {
    *Action::ALL
        .iter()
        .max_by(|a, b| a.direction().dot(want).total_cmp(&b.direction().dot(want)))
        .unwrap()
}

/// Go behind the object (as seen from the target), then push it towards the target.
fn controller(s: &SimState) -> Action {
    let push = (s.target - s.object.pos).normalize_or_zero();
    let behind = s.object.pos - push * (0.5 * s.geometry.cube_size + s.geometry.tool_radius + 0.5);
    let to_behind = behind - s.tool;
    if to_behind.length() > 1.0 {
        toward(to_behind)
    } else {
        toward(push)
    }
}

/// CRC-32 (IEEE 802.3, reflected, as zlib's `crc32`) of `data`.
fn crc32(data: &[u8]) -> u32 {
    let mut table = [0u32; 256];
    for (i, t) in table.iter_mut().enumerate() {
        let mut c = i as u32;
        for _ in 0..8 {
            c = if c & 1 != 0 {
                0xEDB8_8320 ^ (c >> 1)
            } else {
                c >> 1
            };
        }
        *t = c;
    }
    let mut c = !0u32;
    for &b in data {
        c = table[((c ^ b as u32) & 0xFF) as usize] ^ (c >> 8);
    }
    !c
}

#[test]
fn crc32_is_zlibs() {
    // zlib.crc32(b"123456789") == 0xCBF43926, the check value of CRC-32/ISO-HDLC.
    assert_eq!(crc32(b"123456789"), 0xCBF4_3926);
}

/// One recorded episode of the fixture: the reset's observation, every step's action, reward,
/// outcome and observation checksum, the final state, then the next reset's (stream) scene.
fn record_case(
    name: &str,
    view: CameraView,
    seed: u64,
    pick: Pick,
    policy: &dyn Fn(&SimState, usize) -> Action,
    limit: usize,
) -> Value {
    let mut env =
        EpisodeEnv::new(EnvConfig::default(), view, SceneSource::default(), None).unwrap();
    env.reset(Some(seed), &pick).unwrap();
    let mut obs = vec![0u8; OBS_BYTES];
    env.observe(&mut obs);
    let reset_crc = crc32(&obs);
    let mut steps = Vec::new();
    for t in 0..limit {
        let a = policy(env.pixel_env().state(), t);
        let r = env.step(a);
        env.observe(&mut obs);
        steps.push(json!({
            "action": a.index(),
            "reward": r.reward.total,
            "outcome": r.outcome.map(outcome_name),
            "obs_crc32": crc32(&obs),
        }));
        if r.outcome.is_some() {
            break;
        }
    }
    let final_state = serde_json::to_string(env.pixel_env().state()).unwrap();
    env.reset_stream(None).unwrap();
    env.observe(&mut obs);
    json!({
        "name": name,
        "camera": view.name(),
        "seed": seed,
        "pick": match &pick {
            Pick::Stream(_) => json!("stream"),
            Pick::TestIndex { index, obstacles } => json!({"test_index": index, "obstacles": obstacles}),
            Pick::Scene(_) => unreachable!("the fixture uses no given scene"),
        },
        "reset_obs_crc32": reset_crc,
        "steps": steps,
        "final_state": final_state,
        "next_scene_seed": env.scene_seed(),
        "next_reset_obs_crc32": crc32(&obs),
        "next_state": serde_json::to_string(env.pixel_env().state()).unwrap(),
    })
}

fn fixture() -> Value {
    let random = |seed: u64| {
        let acts = lcg_actions(seed, 150);
        move |_: &SimState, t: usize| acts[t]
    };
    let cases = vec![
        record_case(
            "seed 7, oblique, pseudo-random actions",
            CameraView::Oblique,
            7,
            Pick::Stream(SceneSource::default()),
            &random(7),
            150,
        ),
        record_case(
            "seed 3, top-down, go-behind-and-push controller",
            CameraView::TopDown,
            3,
            Pick::Stream(SceneSource::default()),
            &|s: &SimState, _| controller(s),
            150,
        ),
        record_case(
            "test scene 5 with 3 obstacles, oblique, controller",
            CameraView::Oblique,
            11,
            Pick::TestIndex {
                index: 5,
                obstacles: 3,
            },
            &|s: &SimState, _| controller(s),
            150,
        ),
        record_case(
            "seed 12, top-down, always left (the tool leaves the table)",
            CameraView::TopDown,
            12,
            Pick::Stream(SceneSource::default()),
            &|_: &SimState, _| Action::LEFT,
            150,
        ),
    ];
    json!({
        "about": "Written by tests/pixels_vec.rs (REARRANGE_BLESS=1 cargo test --test all pixels_vec::) from the rearrange crate; python/tests/test_rust_fixture.py checks the binding against it. Rewards are f32 written exactly; obs_crc32 is zlib.crc32 of the 128x128x3 uint8 HWC observation; final_state and next_state are the SimState as serde_json writes it.",
        "cases": cases,
    })
}

#[test]
fn trajectory_fixture_is_what_the_crate_does_now() {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/python/tests/fixtures/trajectories.json"
    );
    // Compared as text: the f32s are written exactly (widened to f64), and reading them back
    // could round differently.
    let now = fixture();
    let text = serde_json::to_string_pretty(&now).unwrap() + "\n";
    if std::env::var_os("REARRANGE_BLESS").is_some() {
        rearrange::util::write_atomic(std::path::Path::new(path), text.as_bytes()).unwrap();
    }
    let committed = std::fs::read_to_string(path).expect("python/tests/fixtures/trajectories.json");
    assert!(
        committed == text,
        "the crate's trajectories changed: if that is intended, write the fixture again with \
         REARRANGE_BLESS=1 cargo test --test all pixels_vec::"
    );
    // Each ending the fixture is meant to cover is in it.
    let outcomes: Vec<&str> = now["cases"]
        .as_array()
        .unwrap()
        .iter()
        .filter_map(|c| c["steps"].as_array().unwrap().last().unwrap()["outcome"].as_str())
        .collect();
    for want in ["success", "collision", "tool_out_of_bounds"] {
        assert!(outcomes.contains(&want), "{want} missing: {outcomes:?}");
    }
    assert!(outcomes.len() == 4, "every case ends: {outcomes:?}");
}

#[test]
fn a_seeded_reset_is_the_scene_command_and_the_stream_is_trains() {
    let mut env = EpisodeEnv::new(
        EnvConfig::default(),
        CameraView::Oblique,
        SceneSource::default(),
        None,
    )
    .unwrap();
    let gen_cfg = GenConfig::default();
    env.reset_stream(Some(42)).unwrap();
    assert_eq!(
        env.pixel_env().env().current_scene(),
        train_scene(42, &gen_cfg)
    );
    assert_eq!(env.scene_seed(), Some(42));
    for k in 1..4 {
        env.reset_stream(None).unwrap();
        let s = rearrange::task::seeds::train_scene_seed(42, k);
        assert_eq!(env.scene_seed(), Some(s));
        assert_eq!(env.stream_position(), (42, k));
        assert_eq!(
            env.pixel_env().env().current_scene(),
            train_scene(s, &gen_cfg)
        );
    }
    // A test-set scene is eval's, and the stream goes on past it.
    env.reset(
        None,
        &Pick::TestIndex {
            index: 7,
            obstacles: 3,
        },
    )
    .unwrap();
    let set = eval_scenes(0, 8, 3, Distribution::Test, &gen_cfg);
    assert_eq!(env.pixel_env().env().current_scene(), set[7]);
    assert_eq!(env.stream_position(), (42, 4));
    // Friction replaces the generated scenes' table friction.
    let mut slippery = EpisodeEnv::new(
        EnvConfig::default(),
        CameraView::Oblique,
        SceneSource::default(),
        Some(0.02),
    )
    .unwrap();
    slippery.reset_stream(Some(42)).unwrap();
    assert_eq!(slippery.pixel_env().env().physics().table_friction, 0.02);
}

#[test]
fn bad_settings_are_refused_with_their_name() {
    let cfg = EnvConfig::default();
    let err = |r: Result<EpisodeEnv, VecEnvError>| r.err().expect("refused").to_string();
    let e = err(EpisodeEnv::new(
        cfg.clone(),
        CameraView::Oblique,
        SceneSource {
            distribution: Distribution::Train,
            obstacles: 9,
        },
        None,
    ));
    assert!(e.contains("obstacles = 9"), "{e}");
    let e = err(EpisodeEnv::new(
        cfg.clone(),
        CameraView::Oblique,
        SceneSource::default(),
        Some(-1.0),
    ));
    assert!(e.contains("friction = -1"), "{e}");
    let mut env = EpisodeEnv::new(cfg, CameraView::Oblique, SceneSource::default(), None).unwrap();
    let e = env
        .reset(
            None,
            &Pick::TestIndex {
                index: 1 << 40,
                obstacles: 2,
            },
        )
        .unwrap_err()
        .to_string();
    assert!(e.contains("test_index"), "{e}");
    assert!(
        PixelVecEnv::new(
            0,
            EnvConfig::default(),
            CameraView::Oblique,
            SceneSource::default(),
            None,
            1
        )
        .is_err()
    );
    let mut v = PixelVecEnv::new(
        2,
        EnvConfig::default(),
        CameraView::Oblique,
        SceneSource::default(),
        None,
        1,
    )
    .unwrap();
    let mut obs = vec![0u8; 2 * OBS_BYTES];
    v.reset(Some(0), &mut obs).unwrap();
    let mut out = vec![VecStep::default(); 2];
    let e = v
        .step(&[Action::FORWARD], &mut obs, &mut out)
        .unwrap_err()
        .to_string();
    assert!(e.contains("1 actions for 2 environments"), "{e}");
}

/// Steps `n` copies from seed 100 for `steps` steps with a short episode limit (so that
/// autoresets happen often): every observation byte and step result, in order.
fn run_vec(n: usize, threads: usize, steps: usize) -> (Vec<u8>, Vec<VecStep>) {
    let cfg = EnvConfig {
        n_steps: 12,
        ..EnvConfig::default()
    };
    let mut v = PixelVecEnv::new(
        n,
        cfg,
        CameraView::Oblique,
        SceneSource::default(),
        None,
        threads,
    )
    .unwrap();
    assert_eq!(v.threads(), threads);
    let mut obs = vec![0u8; n * OBS_BYTES];
    let mut all_obs = Vec::new();
    let mut all_steps = Vec::new();
    v.reset(Some(100), &mut obs).unwrap();
    all_obs.extend_from_slice(&obs);
    let acts = lcg_actions(5, steps * n);
    let mut out = vec![VecStep::default(); n];
    for t in 0..steps {
        v.step(&acts[t * n..(t + 1) * n], &mut obs, &mut out)
            .unwrap();
        all_obs.extend_from_slice(&obs);
        all_steps.extend_from_slice(&out);
    }
    (all_obs, all_steps)
}

#[test]
fn the_vector_env_is_its_copies_stepped_one_by_one_on_any_thread_count() {
    let (n, steps) = (5, 40);
    let (obs1, steps1) = run_vec(n, 1, steps);
    let (obs2, steps2) = run_vec(n, 2, steps);
    let (obs3, steps3) = run_vec(n, 3, steps);
    assert!(
        obs1 == obs2 && obs1 == obs3,
        "observations depend on the thread count"
    );
    assert!(steps1 == steps2 && steps1 == steps3);
    let resets = steps1.iter().filter(|s| s.reset).count();
    assert!(
        resets >= n,
        "the limit of 12 makes every copy autoreset: {resets}"
    );
    assert!(steps1.iter().any(|s| s.outcome == Some(Outcome::Timeout)));

    // The same by hand: copy i is an EpisodeEnv of seed 100 + i, reset to its stream's next
    // episode at the step after its episode ended.
    let cfg = EnvConfig {
        n_steps: 12,
        ..EnvConfig::default()
    };
    let acts = lcg_actions(5, steps * n);
    let mut frame = vec![0u8; OBS_BYTES];
    for i in 0..n {
        let mut env = EpisodeEnv::new(
            cfg.clone(),
            CameraView::Oblique,
            SceneSource::default(),
            None,
        )
        .unwrap();
        env.reset_stream(Some(100 + i as u64)).unwrap();
        env.observe(&mut frame);
        assert!(
            frame == obs1[i * OBS_BYTES..(i + 1) * OBS_BYTES],
            "copy {i} reset"
        );
        let mut pending = false;
        for t in 0..steps {
            let want = steps1[t * n + i];
            if pending {
                env.reset_stream(None).unwrap();
                assert!(want.reset && want.reward == 0.0 && want.outcome.is_none());
                pending = false;
            } else {
                let r = env.step(acts[t * n + i]);
                assert!(!want.reset);
                assert_eq!(
                    (r.reward.total, r.outcome),
                    (want.reward, want.outcome),
                    "copy {i} step {t}"
                );
                pending = r.outcome.is_some();
            }
            env.observe(&mut frame);
            let k = (t + 1) * n + i;
            assert!(
                frame == obs1[k * OBS_BYTES..(k + 1) * OBS_BYTES],
                "copy {i} step {t}"
            );
        }
    }
}
