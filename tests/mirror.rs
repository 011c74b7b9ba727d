//! The left-right mirror (`Action::mirrored`, `SimState::mirrored`, `render::image::mirror_rows`,
//! `GreedyPolicy::mirrored`, `eval --mirror`, `imitate`'s `mirror_augment`): the maps are
//! involutions that mirror the motion, the top-down image of the mirrored scene is the mirrored
//! image but for the robot arm, a mirrored policy is symmetric bit for bit, and mirrored
//! minibatches teach the mirrored scene too, the same on 1 and 2 threads.

use std::sync::atomic::AtomicBool;

use rearrange::eval::{Distribution, GreedyPolicy, eval_scenes};
use rearrange::imitate::{ImitateConfig, Imitation, Labelled, mirror_mask};
use rearrange::nn::{Arch, init_params};
use rearrange::pixels::CameraView;
use rearrange::render::image::mirror_rows;
use rearrange::render::{Camera, Renderer};
use rearrange::sim::{Action, Env, EnvConfig, Geometry, NUM_ACTIONS, SimState};

use crate::arch_common;
use crate::bits;

/// The start state of 4-obstacle test scene `k` (seed 3).
fn a_state(k: usize) -> SimState {
    let env_cfg = EnvConfig::default();
    let scene = eval_scenes(3, k + 1, 4, Distribution::Test, &env_cfg.scenes).remove(k);
    let mut env = Env::new(env_cfg);
    env.reset_to(&scene).unwrap();
    env.state().clone()
}

fn top_down() -> Camera {
    Camera::top_down(&EnvConfig::default().scenes.geometry)
}

#[test]
fn the_mirror_maps_are_involutions_that_mirror_the_motion() {
    for a in Action::ALL {
        let m = a.mirrored();
        assert_eq!(m.mirrored(), a);
        let (d, dm) = (a.direction(), m.direction());
        assert!(
            (dm.x + d.x).abs() < 1e-6 && (dm.y - d.y).abs() < 1e-6,
            "{a}: {d} {dm}"
        );
    }
    assert_eq!(Action::FORWARD.mirrored(), Action::FORWARD);
    assert_eq!(Action::RIGHT.mirrored(), Action::LEFT);
    assert_eq!(mirror_mask(0b00011), 0b11000);
    assert_eq!(mirror_mask(0b00100), 0b00100);
    for mask in 0u8..32 {
        assert_eq!(mirror_mask(mirror_mask(mask)), mask);
        assert_eq!(mirror_mask(mask).count_ones(), mask.count_ones());
    }
    let s = a_state(0);
    let m = s.mirrored();
    let back = m.mirrored();
    assert!(back.tool.abs_diff_eq(s.tool, 1e-5) && back.object.pos.abs_diff_eq(s.object.pos, 1e-5));
    for (b, o) in back.obstacles.iter().zip(&s.obstacles) {
        assert!(b.pos.abs_diff_eq(o.pos, 1e-5) && b.yaw == o.yaw);
    }
    let w = s.geometry.surface.x;
    assert_eq!(m.tool.x, w - s.tool.x);
    assert_eq!(m.object.pos.y, s.object.pos.y);
    assert_eq!(m.obstacles[3].yaw, -s.obstacles[3].yaw);
    let mut v: Vec<f32> = (0..12).map(|i| i as f32).collect();
    mirror_rows(&mut v, 4);
    assert_eq!(v, [3., 2., 1., 0., 7., 6., 5., 4., 11., 10., 9., 8.]);
}

/// Through the top-down camera the only part of the picture that is not symmetric is the robot
/// arm, whose base stands off the surface's centre line: the mirrored image of a scene and the
/// image of the mirrored scene differ in about 2 % of the pixels (measured: 344 to 352), nearly
/// all on the robot's side of the tool.
#[test]
fn the_top_down_image_of_the_mirrored_scene_is_the_mirrored_image_but_for_the_arm() {
    let mut renderer = Renderer::new(top_down(), 128, 128);
    let n = 3 * 128 * 128;
    for k in 0..4 {
        let s = a_state(k);
        let (mut a, mut b) = (vec![0.0; n], vec![0.0; n]);
        renderer.render_chw(&s, &mut a);
        renderer.render_chw(&s.mirrored(), &mut b);
        mirror_rows(&mut a, 128);
        let differ: Vec<usize> = (0..128 * 128)
            .filter(|&p| (0..3).any(|c| a[c * 128 * 128 + p] != b[c * 128 * 128 + p]))
            .collect();
        let share = differ.len() as f64 / (128.0 * 128.0);
        assert!(
            share > 0.0 && share < 0.04,
            "scene {k}: {} pixels differ",
            differ.len()
        );
        // They are the arm's: below the tool's row in the image (the near side) or beside it.
        let tool_row = {
            let cam = top_down();
            let (p, _) = cam.project(s.tool.extend(0.0), 128, 128).unwrap();
            p.y
        };
        let far = differ
            .iter()
            .filter(|&&p| ((p / 128) as f32) < tool_row - 6.0)
            .count();
        // Elsewhere only a few edge pixels (measured: 0, 8, 0 and 0 of the 16,384): the
        // rasterizer snaps vertices to its sub-pixel grid and fills by the top-left rule,
        // neither of which is mirror-symmetric.
        assert!(far <= 16, "scene {k}: {far} pixels beyond the tool differ");
    }
}

#[test]
fn a_mirrored_policy_treats_the_mirrored_image_alike_bit_for_bit() {
    let arch: Arch = arch_common::small_arch([3, 16, 16]);
    let params = init_params(&arch.layout().unwrap(), 4);
    let mut plain = GreedyPolicy::new(
        &arch,
        params.clone(),
        CameraView::TopDown,
        &Geometry::default(),
    )
    .unwrap();
    let mut sym = GreedyPolicy::new(
        &arch,
        params.clone(),
        CameraView::TopDown,
        &Geometry::default(),
    )
    .unwrap()
    .mirrored(true);
    assert!(sym.is_mirrored() && !plain.is_mirrored());
    let mut off = GreedyPolicy::new(&arch, params, CameraView::TopDown, &Geometry::default())
        .unwrap()
        .mirrored(true)
        .mirrored(false);
    let mut renderer = Renderer::new(top_down(), 16, 16);
    for k in 0..3 {
        let s = a_state(k);
        let mut x = vec![0.0; 3 * 16 * 16];
        renderer.render_chw(&s, &mut x);
        let mut xm = x.clone();
        mirror_rows(&mut xm, 16);
        let q = plain.q_values_of_image(&x).to_vec();
        let qm = plain.q_values_of_image(&xm).to_vec();
        assert_eq!(
            bits(off.q_values(&s)),
            bits(&q),
            "mirroring off is the plain policy"
        );
        let qs = sym.q_values_of_image(&x).to_vec();
        assert_eq!(
            bits(sym.q_values(&s)),
            bits(&qs),
            "rendered or given, the same"
        );
        let qsm = sym.q_values_of_image(&xm).to_vec();
        for a in Action::ALL {
            let m = a.mirrored().index();
            assert_eq!(qs[a.index()], 0.5 * (q[a.index()] + qm[m]));
            assert_eq!(qsm[a.index()].to_bits(), qs[m].to_bits(), "scene {k}, {a}");
        }
        assert_ne!(bits(&q), bits(&qs), "the mirror's outputs count");
    }
}

/// A data set of one state, `a_state(1)` labelled "forward-right": trained with mirrored
/// minibatches, the network learns forward-left for the image of the mirrored scene as well;
/// the run is the same on 1 and 2 threads and differs from one without the option.
#[test]
fn mirrored_minibatches_teach_the_mirrored_scene() {
    let arch: Arch = arch_common::small_arch([3, 16, 16]);
    let init = init_params(&arch.layout().unwrap(), 9);
    let state = a_state(1);
    let label = Action::FORWARD_RIGHT;
    let data = vec![Labelled {
        state: state.clone(),
        action: label.index() as u8,
        shortest: 1 << label.index(),
        fatal: 0,
        on_policy: false,
    }];
    let trained = |mirror: bool, threads: usize| {
        let mut config = ImitateConfig {
            demo_scenes: 0,
            initial_steps: 0,
            batch_size: 8,
            learning_rate: 3e-3,
            mirror_augment: mirror,
            ..ImitateConfig::default()
        };
        config.task.camera = CameraView::TopDown;
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        pool.install(|| {
            let mut me = Imitation::new(config, Some((arch.clone(), init.clone()))).unwrap();
            me.aggregate(data.clone());
            me.train(150, &AtomicBool::new(false), &|_| {});
            me.params().to_vec()
        })
    };
    let (with1, with2, without) = (trained(true, 1), trained(true, 2), trained(false, 2));
    assert_eq!(bits(&with1), bits(&with2), "1 and 2 threads differ");
    assert_ne!(bits(&with1), bits(&without));
    let probs = |params: &[f32], s: &SimState| {
        let mut p = GreedyPolicy::new(
            &arch,
            params.to_vec(),
            CameraView::TopDown,
            &Geometry::default(),
        )
        .unwrap();
        let q = p.q_values(s).to_vec();
        let max = q.iter().cloned().fold(f32::MIN, f32::max);
        let e: Vec<f32> = q.iter().map(|v| (v - max).exp()).collect();
        let z: f32 = e.iter().sum();
        e.iter().map(|v| v / z).collect::<Vec<f32>>()
    };
    let mirrored = state.mirrored();
    let (p, pm) = (probs(&with1, &state), probs(&with1, &mirrored));
    assert!(p[label.index()] > 0.5, "{p:?}");
    assert!(pm[label.mirrored().index()] > 0.5, "{pm:?}");
    let pm0 = probs(&without, &mirrored);
    assert!(
        pm0[label.mirrored().index()] < pm[label.mirrored().index()],
        "without the option the mirrored scene is not taught: {pm0:?} against {pm:?}"
    );
    assert_eq!(p.len(), NUM_ACTIONS);
}

/// `eval --mirror` runs on the shipped top-down model and writes its summary; with the oblique
/// camera it is refused, with the reason, before anything is written.
#[test]
fn eval_mirror_runs_top_down_and_refuses_the_oblique_camera() {
    let dir = std::env::temp_dir().join(format!("rearrange-mirror-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let shipped = std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("fixtures/model/policy.safetensors");
    let json = dir.join("summary.json");
    let eval = |extra: &[&str]| {
        std::process::Command::new(env!("CARGO_BIN_EXE_rearrange"))
            .args([
                "eval",
                "--mirror",
                "--obstacles",
                "2",
                "--scenes",
                "2",
                "--model",
            ])
            .arg(&shipped)
            .arg("--json")
            .arg(&json)
            .args(extra)
            .output()
            .unwrap()
    };
    let out = eval(&["--camera", "oblique"]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{stderr}");
    assert!(
        stderr.contains("--mirror") && stderr.contains("top-down") && !stderr.contains("panicked"),
        "{stderr}"
    );
    assert!(!json.exists(), "nothing written");
    let out = eval(&[]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    assert_eq!(summary[0]["scenes"], 2);
    std::fs::remove_dir_all(&dir).unwrap();
}
