//! Contract: each robustness scenario (`rearrange::eval::robustness`) changes the episode as
//! documented, at the documented moment, and only then: checked with scripted policies on a
//! scene where pushing straight forward succeeds unperturbed.

use glam::Vec2;
use rearrange::eval::robustness::{
    LOW_FRICTION, Scenario, Trace, report, representative, run_traced_with,
};
use rearrange::sim::{Action, Env, EnvConfig, Outcome, Scene};

/// Forward pushes reach the target; one obstacle far away in a corner.
fn straight_scene() -> Scene {
    Scene::with_bodies(
        Vec2::new(25.0, 1.0),
        Vec2::new(25.0, 8.0),
        Vec2::new(25.0, 20.0),
        &[Vec2::new(45.0, 26.0)],
    )
}

fn run(scene: &Scene, scenario: Scenario, action: Action) -> Trace {
    let mut env = Env::new(EnvConfig::default());
    run_traced_with(&mut |_| action, &mut env, scene, scenario).unwrap()
}

#[test]
fn unperturbed_forward_push_succeeds() {
    let t = run(&straight_scene(), Scenario::Unperturbed, Action::FORWARD);
    assert_eq!(t.outcome, Outcome::Success);
    assert_eq!(t.perturbed_at, None);
    assert_eq!(t.states.len(), t.actions.len() + 1);
    assert!(!t.distractor_pushed);
}

#[test]
fn object_jumps_sideways_when_the_tool_approaches() {
    let t = run(&straight_scene(), Scenario::MoveObject, Action::FORWARD);
    // Tool at y = 2 after one step: its edge is 3 cm from the cube's back face.
    assert_eq!(t.perturbed_at, Some(1));
    assert_eq!(t.states[0].object.pos, Vec2::new(25.0, 8.0));
    assert_eq!(t.states[1].object.pos, Vec2::new(30.0, 8.0));
    assert_ne!(
        t.outcome,
        Outcome::Success,
        "the straight push now misses the object"
    );
}

#[test]
fn obstacle_is_put_on_the_direct_path_once_the_push_begins() {
    let t = run(&straight_scene(), Scenario::MoveObstacle, Action::FORWARD);
    let k = t.perturbed_at.expect("the push began") as usize;
    let before = &t.states[k - 1];
    assert!((before.object.pos.y - 8.0) < 1.0, "not triggered early");
    let s = &t.states[k];
    assert!(s.object.pos.y - 8.0 >= 1.0);
    let mid = (s.object.pos + s.target) * 0.5;
    assert!(
        (s.obstacles[0].pos - mid).length() < 1e-4,
        "{:?}",
        s.obstacles[0]
    );
    assert_eq!(t.outcome, Outcome::Collision);
}

#[test]
fn target_jumps_shortly_before_success() {
    let t = run(&straight_scene(), Scenario::MoveTarget, Action::FORWARD);
    let k = t.perturbed_at.expect("came close") as usize;
    let s = &t.states[k];
    assert!((s.object.pos - Vec2::new(25.0, 20.0)).length() <= 4.0);
    assert!((t.states[k - 1].object.pos - Vec2::new(25.0, 20.0)).length() > 4.0);
    assert_eq!(s.target, Vec2::new(33.0, 20.0));
    assert_ne!(t.outcome, Outcome::Success);
}

/// Push forward 7 times, then move aside: how far does the object go after the last push?
fn push_then_leave(scenario: Scenario) -> Trace {
    let mut env = Env::new(EnvConfig::default());
    let mut n = 0;
    let mut policy = |_: &rearrange::sim::SimState| {
        n += 1;
        if n <= 7 {
            Action::FORWARD
        } else {
            Action::RIGHT
        }
    };
    run_traced_with(&mut policy, &mut env, &straight_scene(), scenario).unwrap()
}

#[test]
fn low_friction_lets_the_object_slide() {
    let normal = push_then_leave(Scenario::Unperturbed);
    let low = push_then_leave(Scenario::LowFriction);
    assert_eq!(low.perturbed_at, Some(0));
    assert_eq!(normal.perturbed_at, None);
    const { assert!(LOW_FRICTION < 0.1) };
    // How far the object ends up ahead of the tool's front (tool at y = 8, radius 1; cube
    // half-edge 2): quasi-static pushes leave it touching, low friction lets it slide on.
    let ahead = |t: &Trace| t.states[12].object.pos.y - 2.0 - 9.0;
    let (a, b) = (ahead(&normal), ahead(&low));
    assert!(a < 0.1, "normal friction: {a} cm ahead");
    assert!(b > a + 0.4, "low friction: only {b} cm ahead (normal {a})");
    // And it has stopped sliding by then.
    assert_eq!(low.states[12].object.pos, low.states[15].object.pos);
}

#[test]
fn distractor_stands_off_the_path_and_pushes_are_counted() {
    let t = run(&straight_scene(), Scenario::Distractor, Action::FORWARD);
    assert_eq!(t.perturbed_at, Some(0));
    let d = t.states[0].distractor.expect("placed");
    assert_eq!(d.pos, Vec2::new(4.0, 4.0), "first free cell of the grid");
    assert_eq!(
        t.outcome,
        Outcome::Success,
        "it does not block the forward push"
    );
    assert!(!t.distractor_pushed);
    // Sweeping left along y = 3 runs into it.
    let mut scene = straight_scene();
    scene.tool = Vec2::new(25.0, 3.0);
    let t = run(&scene, Scenario::Distractor, Action::LEFT);
    assert!(t.distractor_pushed);
}

#[test]
fn reports_count_successes_and_pick_a_perturbed_episode() {
    let scene = straight_scene();
    let reference = vec![run(&scene, Scenario::Unperturbed, Action::FORWARD); 2];
    let traces = vec![
        run(&scene, Scenario::Unperturbed, Action::FORWARD),
        run(&scene, Scenario::MoveObject, Action::FORWARD),
    ];
    let r = report(Scenario::MoveObject, &traces, &reference);
    assert_eq!((r.scenes, r.perturbed, r.successes), (2, 1, 1));
    assert_eq!(r.unperturbed_successes, 2);
    assert_eq!(r.successes_when_perturbed, 0);
    assert_eq!(r.representative, 1);
    assert_eq!(representative(&traces[..1], Scenario::MoveObject), 0);
}
