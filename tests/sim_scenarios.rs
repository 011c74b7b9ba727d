//! Contract: the simulator's physics and episode ends behave as the task requires (paper
//! Sec. II, IV-B), checked by driving the real physics through `Env::step`:
//! pushing moves the object about 1 cm per step (and turns it when off-centre); the tool, or
//! the object pushed by it, into an obstacle is a collision;
//! leaving the surface (tool or object) ends the episode as out-of-bounds; 150 harmless steps
//! are a timeout; the object on the target is a success; failures win over success on the same
//! step; low table friction lets the object slide farther; steps after the end are refused;
//! perturbations move bodies, re-base the collision reference and change friction.

use glam::Vec2;
use rearrange::sim::{Action, Env, EnvConfig, Outcome, Perturbation, Pose, Scene};

const FAR_OBSTACLES: [Vec2; 2] = [Vec2::new(4.0, 26.0), Vec2::new(46.0, 26.0)];

fn env_with(scene: &Scene) -> Env {
    let mut env = Env::new(EnvConfig::default());
    env.reset_to(scene).expect("valid test scene");
    env
}

/// Tool touching the object's back face (tool top y = 6, cube bottom y = 6).
fn behind_object() -> Scene {
    Scene::with_bodies(
        Vec2::new(25.0, 5.0),
        Vec2::new(25.0, 8.0),
        Vec2::new(25.0, 27.0),
        &FAR_OBSTACLES,
    )
}

#[test]
fn pushing_forward_from_behind_moves_the_object_about_1cm_per_step() {
    let mut env = env_with(&behind_object());
    let mut prev = env.state().object;
    for step in 1..=10 {
        let r = env.step(Action::FORWARD);
        assert_eq!(r.outcome, None, "step {step}");
        let now = env.state().object;
        let dy = now.pos.y - prev.pos.y;
        assert!(
            (0.9..=1.2).contains(&dy),
            "step {step}: object moved {dy} cm forward"
        );
        assert!(
            (now.pos.x - 25.0).abs() <= 1e-3,
            "step {step}: object drifted sideways to x = {}",
            now.pos.x
        );
        assert!(
            now.yaw.abs() < 1e-3,
            "step {step}: object turned to yaw {}",
            now.yaw
        );
        // The tool's path is exact: 1 cm per step.
        assert_eq!(env.state().tool, Vec2::new(25.0, 5.0 + step as f32));
        // Pushing the object towards the target is rewarded.
        assert!(
            r.reward.target > 0.8,
            "step {step}: r_target = {}",
            r.reward.target
        );
        prev = now;
    }
    // Ten pushes moved it 10 cm (plus the short slide after the last one).
    let total = env.state().object.pos.y - 8.0;
    assert!((10.0..=11.0).contains(&total), "total {total}");
}

#[test]
fn diagonal_push_moves_the_object_diagonally() {
    // Tool behind the object's lower-left corner region, pushing at 45°.
    let scene = Scene::with_bodies(
        Vec2::new(23.0, 5.0),
        Vec2::new(25.0, 8.0),
        Vec2::new(40.0, 25.0),
        &FAR_OBSTACLES,
    );
    let mut env = env_with(&scene);
    for _ in 0..8 {
        env.step(Action::FORWARD_RIGHT);
    }
    let o = env.state().object.pos;
    assert!(o.x > 26.0 && o.y > 10.0, "object at {o}");
}

#[test]
fn tool_into_an_obstacle_is_a_collision() {
    // An obstacle straight ahead of the tool, nothing else near.
    let scene = Scene::with_bodies(
        Vec2::new(25.0, 1.0),
        Vec2::new(10.0, 10.0),
        Vec2::new(10.0, 25.0),
        &[Vec2::new(25.0, 6.0), Vec2::new(45.0, 26.0)],
    );
    let mut env = env_with(&scene);
    let mut end = None;
    for step in 1..=10 {
        let r = env.step(Action::FORWARD);
        if let Some(o) = r.outcome {
            assert_eq!(r.reward.term, -1.0);
            end = Some((step, o));
            break;
        }
        assert_eq!(r.reward.term, 0.0);
    }
    let (step, outcome) = end.expect("the episode should end");
    assert_eq!(outcome, Outcome::Collision);
    // The tool's edge reaches the obstacle's face (y = 4) after 2 steps; the obstacle must
    // have moved more than 0.5 cm by then, so the end comes a step or two later.
    assert!((3..=5).contains(&step), "collision at step {step}");
    let moved = env.state().obstacles[0].pos.distance(Vec2::new(25.0, 6.0));
    assert!(moved > 0.5, "obstacle moved only {moved} cm");
    assert_eq!(env.outcome(), Some(Outcome::Collision));
}

#[test]
fn approaching_and_touching_an_obstacle_is_not_a_collision() {
    // Obstacle face at y = 5; the tool (radius 1) starts at y = 1.
    let scene = Scene::with_bodies(
        Vec2::new(25.0, 1.0),
        Vec2::new(10.0, 10.0),
        Vec2::new(10.0, 25.0),
        &[Vec2::new(25.0, 7.0), Vec2::new(45.0, 26.0)],
    );
    let mut env = env_with(&scene);
    // Two steps: the tool stops 1 cm short; nothing moved at all.
    for _ in 0..2 {
        assert_eq!(env.step(Action::FORWARD).outcome, None);
    }
    assert_eq!(env.state().obstacles[0].pos, Vec2::new(25.0, 7.0));
    // The third step ends exactly touching the face: the contact may nudge the obstacle, but
    // by less than ε_fail.
    assert_eq!(env.step(Action::FORWARD).outcome, None);
    let moved = env.state().obstacles[0].pos.distance(Vec2::new(25.0, 7.0));
    assert!(moved < 0.5, "moved {moved}");
}

#[test]
fn tool_leaving_the_surface_is_out_of_bounds() {
    let scene = Scene::with_bodies(
        Vec2::new(1.0, 1.0),
        Vec2::new(25.0, 10.0),
        Vec2::new(25.0, 25.0),
        &FAR_OBSTACLES,
    );
    let mut env = env_with(&scene);
    // x = 0 is still on the (closed) surface; x = −1 is not.
    assert_eq!(env.step(Action::LEFT).outcome, None);
    let r = env.step(Action::LEFT);
    assert_eq!(r.outcome, Some(Outcome::ToolOutOfBounds));
    assert_eq!(r.reward.term, -1.0);
    assert_eq!(env.steps(), 2);
}

#[test]
fn object_pushed_off_the_far_edge_is_out_of_bounds() {
    // Object 3 cm from the far edge (centre y = 27, surface depth 30).
    let scene = Scene::with_bodies(
        Vec2::new(25.0, 24.0),
        Vec2::new(25.0, 27.0),
        Vec2::new(10.0, 10.0),
        &[Vec2::new(4.0, 4.0), Vec2::new(46.0, 4.0)],
    );
    let mut env = env_with(&scene);
    let mut outcome = None;
    for _ in 0..6 {
        outcome = env.step(Action::FORWARD).outcome;
        if outcome.is_some() {
            break;
        }
    }
    assert_eq!(outcome, Some(Outcome::ObjectOutOfBounds));
    assert!(env.state().object.pos.y > 30.0);
    assert!(
        env.state().tool.y <= 30.0,
        "the tool is still on the surface"
    );
}

#[test]
fn alternating_left_and_right_for_150_steps_is_a_timeout() {
    let scene = Scene::with_bodies(
        Vec2::new(25.0, 1.0),
        Vec2::new(25.0, 12.0),
        Vec2::new(25.0, 25.0),
        &FAR_OBSTACLES,
    );
    let mut env = env_with(&scene);
    let start = env.state().clone();
    for step in 1..=150u32 {
        let a = if step % 2 == 1 {
            Action::LEFT
        } else {
            Action::RIGHT
        };
        let r = env.step(a);
        if step < 150 {
            assert_eq!(r.outcome, None, "step {step}");
            assert_eq!(r.reward.term, 0.0);
        } else {
            assert_eq!(r.outcome, Some(Outcome::Timeout));
            assert_eq!(r.reward.term, -1.0);
        }
    }
    assert_eq!(env.steps(), 150);
    // Nothing but the tool ever moved, and the tool is back where it started.
    assert_eq!(env.state(), &start);
}

#[test]
fn object_on_the_target_is_a_success() {
    // The object starts 1.5 cm from the target centre; any step that does not disturb it ends
    // the episode with success.
    let scene = Scene::with_bodies(
        Vec2::new(25.0, 1.0),
        Vec2::new(25.0, 15.0),
        Vec2::new(25.0, 16.5),
        &FAR_OBSTACLES,
    );
    let mut env = env_with(&scene);
    let r = env.step(Action::RIGHT);
    assert_eq!(r.outcome, Some(Outcome::Success));
    assert_eq!(r.reward.term, 1.0);
    assert!((r.reward.total - (0.1 * r.reward.tool + 0.2 * r.reward.target + 1.0)).abs() < 1e-6);
}

#[test]
fn pushing_the_object_onto_the_target_is_a_success() {
    let mut scene = behind_object();
    scene.target = Vec2::new(25.0, 13.0); // 5 cm ahead
    let mut env = env_with(&scene);
    let mut steps = 0;
    let outcome = loop {
        steps += 1;
        if let Some(o) = env.step(Action::FORWARD).outcome {
            break o;
        }
        assert!(steps < 10, "no success after {steps} pushes");
    };
    assert_eq!(outcome, Outcome::Success);
    // 5 cm to go, success within 2 cm: three pushes of about 1 cm.
    assert_eq!(steps, 3);
    assert!(env.state().object.pos.distance(env.state().target) < 2.0);
}

#[test]
fn failure_wins_over_success_on_the_same_step() {
    // The object is 2.5 cm from the target and an obstacle touches its front face: one push
    // brings the object within 2 cm of the target and shoves the obstacle by about 1 cm.
    let scene = Scene::with_bodies(
        Vec2::new(25.0, 7.0),
        Vec2::new(25.0, 10.0),
        Vec2::new(25.0, 12.5),
        &[Vec2::new(25.0, 14.0), Vec2::new(45.0, 26.0)],
    );
    let mut env = env_with(&scene);
    let r = env.step(Action::FORWARD);
    let s = env.state();
    assert!(
        s.object.pos.distance(s.target) < 2.0,
        "success condition should hold: object at {}",
        s.object.pos
    );
    assert!(
        s.obstacles[0].pos.distance(Vec2::new(25.0, 14.0)) > 0.5,
        "collision condition should hold"
    );
    assert_eq!(r.outcome, Some(Outcome::Collision));
    assert_eq!(r.reward.term, -1.0);
}

/// How far (cm) the object travels when pushed 3 times from behind (3 cm of tool travel) and
/// then left alone while the tool moves away sideways for 5 steps.
fn travel_after_push(table_friction: f32) -> f32 {
    let mut scene = behind_object();
    scene.physics.table_friction = table_friction;
    let mut env = env_with(&scene);
    for _ in 0..3 {
        env.step(Action::FORWARD);
    }
    for _ in 0..5 {
        env.step(Action::LEFT);
    }
    env.state().object.pos.y - 8.0
}

#[test]
fn low_friction_makes_the_object_travel_farther_after_the_same_push() {
    let travel_default = travel_after_push(0.5);
    let travel_low = travel_after_push(0.02);
    // Default: quasi-static, the object goes about as far as the tool pushed it (3 cm).
    assert!(
        (2.9..=3.3).contains(&travel_default),
        "default friction: {travel_default} cm"
    );
    // Low friction: after the first push gives it the tool's 12 cm/s, it slides on for about
    // v²/(2μg) = 12²/(2·0.02·981) ≈ 3.7 cm.
    assert!(travel_low > 4.0, "low friction: {travel_low} cm");
    assert!(travel_low - travel_default > 1.0);
}

#[test]
fn default_friction_object_is_at_rest_after_each_step() {
    // Quasi-static: pushing, then stepping away, the object does not move any more.
    let mut env = env_with(&behind_object());
    for _ in 0..4 {
        env.step(Action::FORWARD);
    }
    env.step(Action::LEFT);
    let after = env.state().object;
    for _ in 0..3 {
        env.step(Action::LEFT);
    }
    assert_eq!(env.state().object, after);
}

#[test]
fn steps_after_the_end_are_refused() {
    let scene = Scene::with_bodies(
        Vec2::new(1.0, 1.0),
        Vec2::new(25.0, 10.0),
        Vec2::new(25.0, 25.0),
        &FAR_OBSTACLES,
    );
    let mut env = env_with(&scene);
    env.step(Action::LEFT);
    assert_eq!(
        env.step(Action::LEFT).outcome,
        Some(Outcome::ToolOutOfBounds)
    );
    let frozen = env.state().clone();
    let r = env.step(Action::RIGHT);
    assert_eq!(r.outcome, None);
    assert_eq!(r.reward.total, 0.0);
    assert_eq!(env.steps(), 2);
    assert_eq!(env.state(), &frozen);
    assert_eq!(env.outcome(), Some(Outcome::ToolOutOfBounds));
    assert!(env.try_step(Action::RIGHT).is_err());
    // A reset starts over.
    env.reset_to(&scene).unwrap();
    assert_eq!(env.steps(), 0);
    assert!(env.try_step(Action::RIGHT).is_ok());
}

#[test]
fn reset_by_seed_gives_a_valid_training_scene() {
    let mut env = Env::new(EnvConfig::default());
    env.reset(3);
    let s = env.state();
    assert_eq!(s.obstacles.len(), 2);
    assert_eq!(s.tool, Vec2::new(25.0, 1.0));
    assert_eq!(env.steps(), 0);
    env.current_scene().validate().unwrap();
}

#[test]
fn moving_an_obstacle_rebases_its_collision_reference() {
    let scene = Scene::with_bodies(
        Vec2::new(25.0, 1.0),
        Vec2::new(10.0, 10.0),
        Vec2::new(10.0, 25.0),
        &[Vec2::new(40.0, 20.0), Vec2::new(45.0, 26.0)],
    );
    let mut env = env_with(&scene);
    env.step(Action::FORWARD);
    // Move obstacle 0 far (15 cm) into the tool's path: not a collision by itself.
    env.perturb(Perturbation::MoveObstacle {
        index: 0,
        pose: Pose::at(25.0, 7.0),
    })
    .unwrap();
    assert_eq!(env.obstacle_reference()[0], Vec2::new(25.0, 7.0));
    assert_eq!(env.state().obstacles[0].pos, Vec2::new(25.0, 7.0));
    assert_eq!(env.step(Action::RIGHT).outcome, None);
    assert_eq!(env.step(Action::LEFT).outcome, None);
    // Pushing into it at its new place is.
    let mut outcome = None;
    for _ in 0..6 {
        outcome = env.step(Action::FORWARD).outcome;
        if outcome.is_some() {
            break;
        }
    }
    assert_eq!(outcome, Some(Outcome::Collision));
}

#[test]
fn moving_the_object_and_target_changes_the_state_and_the_reward_reference() {
    let mut env = env_with(&behind_object());
    env.perturb(Perturbation::MoveObject(Pose {
        pos: Vec2::new(10.0, 12.0),
        yaw: 0.3,
    }))
    .unwrap();
    env.perturb(Perturbation::MoveTarget(Vec2::new(10.0, 25.0)))
        .unwrap();
    let s = env.state().clone();
    assert_eq!(
        s.object,
        Pose {
            pos: Vec2::new(10.0, 12.0),
            yaw: 0.3
        }
    );
    assert_eq!(s.target, Vec2::new(10.0, 25.0));
    // The object stays put where it was moved (the tool no longer touches it)…
    let r = env.step(Action::FORWARD);
    let o = env.state().object;
    assert!(
        o.pos.distance(Vec2::new(10.0, 12.0)) < 1e-4 && (o.yaw - 0.3).abs() < 1e-4,
        "{o:?}"
    );
    // …and the reward is measured from the perturbed state: only the tool moved.
    assert!(
        r.reward.target.abs() < 1e-4,
        "r_target = {}",
        r.reward.target
    );
    let expected_tool =
        (s.tool.distance(s.object.pos) - env.state().tool.distance(s.object.pos)) / 1.0;
    assert!((r.reward.tool - expected_tool).abs() < 1e-4);
}

#[test]
fn friction_change_between_steps_takes_effect() {
    let mut env = env_with(&behind_object());
    env.perturb(Perturbation::SetTableFriction(0.02)).unwrap();
    assert_eq!(env.physics().table_friction, 0.02);
    for _ in 0..3 {
        env.step(Action::FORWARD);
    }
    for _ in 0..5 {
        env.step(Action::LEFT);
    }
    // As in the low-friction scene above.
    let travel = env.state().object.pos.y - 8.0;
    assert!(travel > 4.0, "travel {travel}");
    assert_eq!(env.current_scene().physics.table_friction, 0.02);
}

#[test]
fn a_distractor_can_be_added_and_pushed_without_a_collision() {
    let scene = Scene::with_bodies(
        Vec2::new(25.0, 1.0),
        Vec2::new(10.0, 10.0),
        Vec2::new(10.0, 25.0),
        &FAR_OBSTACLES,
    );
    let mut env = env_with(&scene);
    env.perturb(Perturbation::AddDistractor(Pose::at(25.0, 6.0)))
        .unwrap();
    assert_eq!(env.state().distractor, Some(Pose::at(25.0, 6.0)));
    for _ in 0..5 {
        assert_eq!(env.step(Action::FORWARD).outcome, None);
    }
    let d = env.state().distractor.unwrap();
    assert!(d.pos.y > 8.0, "the distractor was pushed: {d:?}");
    // Only one distractor.
    assert!(
        env.perturb(Perturbation::AddDistractor(Pose::at(40.0, 10.0)))
            .is_err()
    );
}

#[test]
fn bad_perturbations_are_refused_and_change_nothing() {
    let mut env = env_with(&behind_object());
    let before = env.state().clone();
    let cases = [
        (
            Perturbation::MoveObject(Pose::at(1.0, 10.0)),
            "object.pos.x",
        ),
        (Perturbation::MoveObject(Pose::at(25.0, 4.0)), "object"), // onto the tool
        (
            Perturbation::MoveObstacle {
                index: 0,
                pose: Pose::at(25.0, 8.0),
            },
            "obstacles[0]",
        ), // onto the object
        (
            Perturbation::MoveObstacle {
                index: 7,
                pose: Pose::at(25.0, 20.0),
            },
            "obstacle index",
        ),
        (
            Perturbation::MoveTarget(Vec2::new(25.0, f32::NAN)),
            "target.y",
        ),
        (
            Perturbation::SetTableFriction(-0.1),
            "physics.table_friction",
        ),
        (
            Perturbation::AddDistractor(Pose::at(46.0, 26.0)),
            "distractor",
        ), // onto obstacle 1
    ];
    for (p, field) in cases {
        let e = env
            .perturb(p)
            .expect_err(&format!("{p:?} should be refused"));
        assert!(e.to_string().starts_with(field), "{p:?}: {e}");
    }
    assert_eq!(env.state(), &before);
    assert_eq!(env.physics().table_friction, 0.5);
}

#[test]
fn pushing_the_object_into_an_obstacle_is_a_collision() {
    // Obstacle 2 cm beyond the object's front face; the object is pushed into it.
    let scene = Scene::with_bodies(
        Vec2::new(25.0, 5.0),
        Vec2::new(25.0, 8.0),
        Vec2::new(10.0, 25.0),
        &[Vec2::new(25.0, 14.0), Vec2::new(45.0, 26.0)],
    );
    let mut env = env_with(&scene);
    let mut end = None;
    for step in 1..=8 {
        if let Some(o) = env.step(Action::FORWARD).outcome {
            end = Some((step, o));
            break;
        }
    }
    let (step, outcome) = end.expect("the episode should end");
    assert_eq!(outcome, Outcome::Collision);
    assert!((2..=5).contains(&step), "step {step}");
    // The tool never touched the obstacle: the object pushed it.
    assert!(env.state().tool.y + 1.0 < env.state().obstacles[0].pos.y - 2.0);
}

#[test]
fn an_off_centre_push_turns_the_object() {
    // The tool hits the object 1.5 cm left of its centre line.
    let scene = Scene::with_bodies(
        Vec2::new(23.5, 5.0),
        Vec2::new(25.0, 8.0),
        Vec2::new(25.0, 27.0),
        &FAR_OBSTACLES,
    );
    let mut env = env_with(&scene);
    for _ in 0..4 {
        env.step(Action::FORWARD);
    }
    let o = env.state().object;
    // Pushed left of centre, it turns clockwise (negative yaw) and moves forward.
    assert!(o.yaw < -0.1, "yaw {}", o.yaw);
    assert!(o.pos.y > 9.0, "{o:?}");
}

#[test]
fn steps_reuse_the_state_buffers() {
    // The renderer and the replay buffer read `state()` after every step; stepping must not
    // reallocate it.
    let mut env = env_with(&behind_object());
    let ptr = env.state().obstacles.as_ptr();
    for k in 0..20 {
        env.step(Action::from_index(k % 5).unwrap());
    }
    assert_eq!(env.state().obstacles.as_ptr(), ptr);
    assert_eq!(env.state().obstacles.len(), 2);
}
