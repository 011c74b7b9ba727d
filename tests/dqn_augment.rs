//! Contract of minibatch augmentation (`augment`, ours, beyond the paper, issue 43; off by
//! default): a shift is the edge-repeating translation of the formula, on any shape; the draws
//! are in range, as frequent as configured, and none is made with augmentation off; a mirrored
//! experience is the motion of the mirrored scene; the section is validated; and a short run
//! with both augmentations on is the same bits on 1 and 2 threads and when interrupted and
//! resumed, while each augmentation changes what the run learns. (Runs with augmentation off
//! are the bits they were: `dqn_her::runs_with_her_off_are_unchanged` checks committed hashes.)

use proptest::prelude::*;
use rand::RngExt;
use rearrange::dqn::augment::Augmentation;
use rearrange::dqn::config::AugmentConfig;
use rearrange::dqn::seeds::{Stream, stream};
use rearrange::dqn::{ConfigFile, TrainConfig};
use rearrange::eval::{Distribution, eval_scenes};
use rearrange::render::image::shift_planes;
use rearrange::sim::{Action, Env, EnvConfig, Scene};

use crate::bits;
use crate::run_common::{
    assert_same, interrupted_and_resumed, short_options_config, temp_dir, train_in_pool,
};

/// The shift as its formula, one value at a time.
fn shift_naive(src: &[f32], w: usize, h: usize, dx: i32, dy: i32) -> Vec<f32> {
    let clamp = |v: i32, n: usize| v.clamp(0, n as i32 - 1) as usize;
    let mut out = vec![0.0; src.len()];
    for c in 0..src.len() / (w * h) {
        for y in 0..h {
            for x in 0..w {
                let (sx, sy) = (clamp(x as i32 - dx, w), clamp(y as i32 - dy, h));
                out[c * w * h + y * w + x] = src[c * w * h + sy * w + sx];
            }
        }
    }
    out
}

proptest! {
    #[test]
    fn a_shift_is_the_formula_on_any_shape(
        w in 1usize..10, h in 1usize..10, c in 1usize..4, dx in -12i32..=12, dy in -12i32..=12,
    ) {
        let src: Vec<f32> = (0..c * w * h).map(|i| i as f32 * 0.5 - 3.0).collect();
        let mut out = vec![f32::NAN; src.len()];
        shift_planes(&src, w, h, dx, dy, &mut out);
        let want = shift_naive(&src, w, h, dx, dy);
        prop_assert_eq!(bits(&out), bits(&want));
    }
}

#[test]
fn a_shift_of_the_observation_moves_its_pixels() {
    // On the observation's own size: (0, 0) is the identity, and (3, −2) moves pixel
    // (x, y) to (x + 3, y − 2).
    let (w, h) = (128, 128);
    let src: Vec<f32> = (0..3 * w * h).map(|i| (i % 251) as f32).collect();
    let mut out = vec![0.0; src.len()];
    shift_planes(&src, w, h, 0, 0, &mut out);
    assert_eq!(out, src);
    shift_planes(&src, w, h, 3, -2, &mut out);
    for (x, y) in [(0, 0), (10, 20), (127, 127), (60, 125)] {
        let to = |c: usize, x: usize, y: usize| c * w * h + y * w + x;
        if x + 3 < w && y >= 2 {
            assert_eq!(out[to(1, x + 3, y - 2)], src[to(1, x, y)]);
        }
    }
    // Uncovered edges repeat the edge pixels.
    assert_eq!(out[0], src[2 * w]);
    assert_eq!(out[(h - 1) * w + 1], src[(h - 1) * w]);
}

#[test]
fn draws_are_in_range_as_frequent_as_configured_and_absent_when_off() {
    let mut rng = stream(3, Stream::Augment);
    let off = AugmentConfig::default();
    assert!(!off.enabled());
    let before = rng.clone();
    assert_eq!(Augmentation::draw(&off, &mut rng), Augmentation::default());
    assert_eq!(
        rng.random::<u64>(),
        before.clone().random::<u64>(),
        "drew with augmentation off"
    );
    let on = AugmentConfig {
        mirror: 0.5,
        shift: 4,
    };
    let mut mirrored = 0;
    let mut seen = [false; 9];
    for _ in 0..2000 {
        let a = Augmentation::draw(&on, &mut rng);
        mirrored += usize::from(a.mirror);
        for v in a.shift {
            assert!((-4..=4).contains(&v), "{v}");
            seen[(v + 4) as usize] = true;
        }
    }
    assert!(
        (900..1100).contains(&mirrored),
        "{mirrored} of 2000 mirrored"
    );
    assert!(seen.iter().all(|&s| s), "{seen:?}");
    // Mirror only: no shift; shift only: no mirror.
    for _ in 0..100 {
        let m = Augmentation::draw(
            &AugmentConfig {
                mirror: 1.0,
                shift: 0,
            },
            &mut rng,
        );
        assert!(m.mirror && m.shift == [0; 4]);
        let s = Augmentation::draw(
            &AugmentConfig {
                mirror: 0.0,
                shift: 2,
            },
            &mut rng,
        );
        assert!(!s.mirror);
    }
}

#[test]
fn a_mirrored_experience_is_the_motion_of_the_mirrored_scene() {
    let cfg = EnvConfig::default();
    let mirror = Augmentation {
        mirror: true,
        shift: [0; 4],
    };
    let mut checked = 0;
    for (k, scene) in eval_scenes(5, 6, 2, Distribution::Test, &cfg.scenes)
        .into_iter()
        .enumerate()
    {
        let mut env = Env::new(cfg.clone());
        env.reset_to(&scene).unwrap();
        let s = env.state().clone();
        let physics = env.physics();
        // Push towards the object for a few steps, then one step of each action.
        let a = Action::ALL[k % 5];
        let r = env.step(a);
        let next = env.state().clone();
        let (ms, mnext) = mirror.states(s, next.clone());
        let ma = mirror.action(a);
        assert_eq!(ma, a.mirrored());
        let mut menv = Env::new(cfg.clone());
        menv.reset_to(&Scene::from_state(&ms, physics)).unwrap();
        let mr = menv.step(ma);
        let got = menv.state();
        assert!(
            got.tool.abs_diff_eq(mnext.tool, 1e-3),
            "{} {}",
            got.tool,
            mnext.tool
        );
        assert!(got.object.pos.abs_diff_eq(mnext.object.pos, 1e-3));
        assert_eq!(got.target, mnext.target);
        assert!((mr.reward.total - r.reward.total).abs() < 1e-4);
        assert_eq!(mr.outcome, r.outcome);
        checked += 1;
    }
    assert_eq!(checked, 6);
    // Without the mirror, states and action are as stored.
    let plain = Augmentation::default();
    assert_eq!(plain.action(Action::RIGHT), Action::RIGHT);
}

#[test]
fn the_augment_config_is_validated() {
    let c = TrainConfig::from_toml_str("[augment]\nmirror = 0.5\nshift = 4\n").unwrap();
    assert_eq!((c.augment.mirror, c.augment.shift), (0.5, 4));
    assert!(!TrainConfig::default().augment.enabled());
    crate::run_common::assert_configs_rejected(&[
        ("[augment]\nmirror = 1.5", "augment.mirror", "[0, 1]"),
        ("[augment]\nmirror = -0.1", "augment.mirror", "[0, 1]"),
        ("[augment]\nmirror = nan", "augment.mirror", "[0, 1]"),
        ("[augment]\nshift = 17", "augment.shift", "0..=16"),
        ("[augment]\nflip = true", "flip", ""),
    ]);
}

/// A short run with HER and both augmentations on.
fn augment_on() -> TrainConfig {
    let mut c = short_options_config();
    c.her.ratio = 0.5;
    c.augment.mirror = 0.5;
    c.augment.shift = 4;
    c
}

#[test]
fn a_run_with_augmentation_is_reproducible_and_resumes_exactly() {
    let a = train_in_pool(augment_on(), &temp_dir("augment", "a"), 2);
    let b = train_in_pool(augment_on(), &temp_dir("augment", "b"), 1);
    assert_same(&a, &b, "1 and 2 threads");
    // Each augmentation changes what is learned.
    for (mirror, shift) in [(0.0, 0), (0.5, 0), (0.0, 4)] {
        let mut c = augment_on();
        c.augment.mirror = mirror;
        c.augment.shift = shift;
        let other = train_in_pool(c, &temp_dir("augment", "c"), 2);
        assert!(other.policy != a.policy, "mirror {mirror} shift {shift}");
    }
    let resumed = interrupted_and_resumed(augment_on(), &temp_dir("augment", "resumed"), 5);
    assert_same(&a, &resumed, "resumed");
}
