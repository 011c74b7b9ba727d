//! Contract: the planner (`rearrange::plan`) finds the straight push when nothing is in the way,
//! goes around an obstacle that blocks the straight push (its plan, replayed in a fresh
//! simulator, succeeds without collision), reports a boxed-in object as unsolved, is a pure
//! function of the scene (same plan twice, and with 1 or 2 threads), and `compare` counts the
//! agent against the planner scene by scene, and `agreement` the agent's greedy actions against
//! the planner's on its trajectories.

use glam::Vec2;
use rearrange::eval::EpisodeRecord;
use rearrange::eval::GreedyPolicy;
use rearrange::eval::planner::{agreement, compare};
use rearrange::nn::{Arch, QNet};
use rearrange::plan::{PlanConfig, plan, plan_all, plan_with, replay};
use rearrange::sim::{Action, EnvConfig, Outcome, Scene};

fn straight_scene() -> Scene {
    Scene::with_bodies(
        Vec2::new(25.0, 1.0),
        Vec2::new(25.0, 8.0),
        Vec2::new(25.0, 20.0),
        &[],
    )
}

/// An obstacle straight between object and target: the straight push collides.
fn blocked_scene() -> Scene {
    Scene::with_bodies(
        Vec2::new(25.0, 1.0),
        Vec2::new(25.0, 8.0),
        Vec2::new(25.0, 24.0),
        &[Vec2::new(25.0, 16.0)],
    )
}

#[test]
fn straight_push_without_obstacles() {
    let scene = straight_scene();
    let result = plan(&scene, 500).unwrap();
    assert!(result.solved, "{result:?}");
    assert!(
        result.actions.iter().all(|&a| a == Action::FORWARD),
        "expected only action 3 (forward): {:?}",
        result.paper_actions()
    );
    // Contact after 4 cm (tool top 1 + 1 = 2 → cube face at 6), then about 10 cm of pushing.
    let n = result.actions.len();
    assert!((12..=16).contains(&n), "length {n}");
    let (outcome, steps) = replay(&scene, &result.actions, &EnvConfig::default()).unwrap();
    assert_eq!(outcome, Some(Outcome::Success));
    assert_eq!(steps as usize, n);
}

/// An obstacle straight between object and target: the straight push collides, the plan goes
/// around it.
#[test]
fn respects_collisions() {
    let scene = blocked_scene();
    let straight = vec![Action::FORWARD; 40];
    let (outcome, _) = replay(&scene, &straight, &EnvConfig::default()).unwrap();
    assert_eq!(
        outcome,
        Some(Outcome::Collision),
        "the test scene must block the straight push"
    );

    let result = plan(&scene, 3000).unwrap();
    assert!(result.solved, "{result:?}");
    assert!(result.actions.iter().any(|&a| a != Action::FORWARD));
    let (outcome, steps) = replay(&scene, &result.actions, &EnvConfig::default()).unwrap();
    assert_eq!(outcome, Some(Outcome::Success));
    assert_eq!(steps as usize, result.actions.len());
}

/// The object boxed in on three sides with 1 cm gaps (too narrow for the 2 cm tool), the target
/// beyond the front obstacle: every way to the target moves an obstacle.
#[test]
fn boxed_in_object_is_unsolved() {
    let scene = Scene::with_bodies(
        Vec2::new(25.0, 1.0),
        Vec2::new(25.0, 10.0),
        Vec2::new(25.0, 25.0),
        &[
            Vec2::new(20.0, 10.0),
            Vec2::new(30.0, 10.0),
            Vec2::new(25.0, 15.0),
        ],
    );
    let result = plan(&scene, 400).unwrap();
    assert!(!result.solved);
    assert!(result.actions.is_empty());
    assert_eq!(result.expansions, 400, "the whole budget was searched");
    assert!(result.best_distance > 2.0);
}

#[test]
fn plans_are_deterministic_across_threads() {
    let cfg = PlanConfig {
        budget: 300,
        ..PlanConfig::default()
    };
    let gen_cfg = rearrange::sim::GenConfig::default();
    let scenes: Vec<Scene> = (0..4)
        .map(|s| rearrange::sim::generate::train_scene(s, &gen_cfg))
        .collect();
    let run = |threads| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap()
            .install(|| plan_all(&scenes, &cfg).unwrap())
    };
    let one = run(1);
    assert_eq!(one, run(2));
    assert_eq!(one, run(1));
}

fn record(outcome: Outcome, steps: u32) -> EpisodeRecord {
    EpisodeRecord {
        scene: 0,
        obstacles: 2,
        outcome,
        steps,
        episode_return: 0.0,
        actions: None,
    }
}

#[test]
fn compare_counts_scene_by_scene() {
    let solved = plan(&straight_scene(), 500).unwrap();
    let n = solved.actions.len() as f64;
    let mut unsolved = solved.clone();
    unsolved.solved = false;
    unsolved.actions.clear();
    let records = [
        record(Outcome::Success, 2 * solved.actions.len() as u32),
        record(Outcome::Collision, 9),
        record(Outcome::Success, 50),
    ];
    let plans = [solved.clone(), solved, unsolved];
    let c = compare(&records, &plans);
    assert_eq!(c.scenes, 3);
    assert_eq!(c.planner_solved, 2);
    assert_eq!(c.agent_successes, 2);
    assert_eq!(c.agent_successes_on_solvable, 1);
    assert_eq!(c.success_rate_on_solvable, Some(0.5));
    assert_eq!(c.both_solved, 1);
    assert_eq!(c.mean_action_ratio, Some(2.0 * n / n));
}

/// A greedy policy that always pushes forward (action 3): fc2 zero but one bias.
fn forward_policy() -> GreedyPolicy {
    let arch = Arch::default();
    let net = QNet::new(&arch, 1).unwrap();
    let mut params = net.params().to_vec();
    for (name, value) in [("fc2.weight", None), ("fc2.bias", Some(2usize))] {
        let e = net.layout().get(name).unwrap();
        for i in 0..e.len {
            params[e.offset + i] = match value {
                Some(a) if i == a => 1.0,
                _ => 0.0,
            };
        }
    }
    GreedyPolicy::new(
        &arch,
        params,
        rearrange::pixels::CameraView::Oblique,
        &rearrange::sim::Geometry::default(),
    )
    .unwrap()
}

/// A network whose output ignores the image (fc2 weights 0) and whose bias favours FORWARD
/// agrees with a plan exactly where the plan moves forward: everywhere on the straight push,
/// only on the forward moves of the plan around an obstacle.
#[test]
fn agreement_counts_the_planner_states_where_the_greedy_action_matches() {
    let mut policy = forward_policy();
    let around = blocked_scene();
    let scenes = vec![straight_scene(), around];
    let plans: Vec<_> = scenes.iter().map(|s| plan(s, 3000).unwrap()).collect();
    let env = EnvConfig::default();
    let a = agreement(&mut policy, &scenes, &plans, &env).unwrap();
    let forward = |p: &rearrange::plan::PlanResult| {
        p.actions.iter().filter(|&&x| x == Action::FORWARD).count()
    };
    let total = plans[0].actions.len() + plans[1].actions.len();
    assert_eq!(a.states, total);
    assert_eq!(a.agree, forward(&plans[0]) + forward(&plans[1]));
    assert_eq!(forward(&plans[0]), plans[0].actions.len(), "straight push");
    assert!(a.agree < a.states, "the plan around the obstacle turns");
    for (p, row) in a.confusion.iter().enumerate() {
        let planned = plans
            .iter()
            .flat_map(|x| &x.actions)
            .filter(|x| x.index() == p)
            .count();
        assert_eq!(row.iter().sum::<usize>(), planned, "row {p}");
        for (g, &n) in row.iter().enumerate() {
            assert!(
                g == Action::FORWARD.index() || n == 0,
                "greedy is always FORWARD"
            );
        }
    }
    assert_eq!(a.rate(), Some(a.agree as f64 / a.states as f64));
}

/// `plan_from` continues an episode in progress: from a fresh episode it is `plan_with`; after
/// a detour (two steps sideways, mid-push contact included) it still reaches the target, and
/// the plan played on in that very episode succeeds, within the episode's remaining steps.
#[test]
fn planning_from_an_episode_in_progress() {
    use rearrange::plan::{plan_from, plan_with};
    use rearrange::sim::Env;
    let scene = blocked_scene();
    let cfg = PlanConfig {
        budget: 3000,
        ..PlanConfig::default()
    };
    let mut env = Env::new(cfg.env.clone());
    env.reset_to(&scene).unwrap();
    assert_eq!(
        plan_from(env.clone(), &cfg),
        plan_with(&scene, &cfg).unwrap()
    );
    // Push the object 3 cm, then step aside twice: a state no scene file could start from
    // while the tool touches the cube.
    for a in [
        [Action::FORWARD; 7].as_slice(),
        &[Action::LEFT, Action::LEFT],
    ]
    .concat()
    {
        assert_eq!(env.step(a).outcome, None);
    }
    let plan = plan_from(env.clone(), &cfg);
    assert!(plan.solved, "{plan:?}");
    let mut last = None;
    for &a in &plan.actions {
        last = env.step(a).outcome;
    }
    assert_eq!(last, Some(Outcome::Success));
}

/// `on_policy` judges the agent's own states: pushing straight on with nothing in the way,
/// every asked state is solvable and forward is the planner's next action; pushing straight
/// into an obstacle, the agent reaches an unsolvable state before it collides.
#[test]
fn on_policy_asks_the_planner_about_the_agents_own_states() {
    use rearrange::eval::planner::on_policy;
    let mut policy = forward_policy();
    let cfg = PlanConfig {
        budget: 3000,
        ..PlanConfig::default()
    };
    let blocked = blocked_scene();
    let straight = on_policy(&mut policy, &[straight_scene()], &cfg, 2).unwrap();
    let (_, steps) = replay(
        &straight_scene(),
        &[Action::FORWARD; 40],
        &EnvConfig::default(),
    )
    .unwrap();
    assert_eq!((straight.episodes, straight.successes), (1, 1));
    assert_eq!(
        straight.states,
        steps.div_ceil(2) as usize,
        "steps 0, 2, 4, …"
    );
    assert_eq!(straight.solvable, straight.states);
    assert_eq!(straight.agree, straight.states);
    assert_eq!(straight.first_unsolvable, vec![None]);
    assert_eq!(straight.agreement_rate(), Some(1.0));

    let both = on_policy(&mut policy, &[straight_scene(), blocked], &cfg, 1).unwrap();
    assert_eq!((both.episodes, both.successes), (2, 1));
    let lost = both.first_unsolvable[1].expect("the straight push into the obstacle is doomed");
    assert!(lost > 0, "the start is solvable (the planner goes around)");
    assert!(
        both.agree < both.solvable,
        "around the obstacle the planner turns"
    );
    assert!(both.solvable < both.states);
}

/// `shortest_first_actions` is the set of first actions of the shortest plans, checked against
/// a direct re-planning from every successor (with the successors' budget): on the straight push, forward is among them; in
/// the blocked scene, the set is not empty, every action in it is as short as the best, and
/// every action left out is longer, ends the episode or cannot be solved from. The lengths
/// behind it (`first_action_lengths`) are the direct ones, and the dead ends are the actions
/// without one.
#[test]
fn shortest_first_actions_are_the_ties_of_the_planner() {
    use rearrange::plan::{
        dead_end_mask, first_action_lengths, plan_from, shortest_first_actions, shortest_mask,
        successor_budget,
    };
    use rearrange::sim::Env;
    let cfg = PlanConfig {
        budget: 3000,
        ..PlanConfig::default()
    };
    for (name, scene) in [("straight", straight_scene()), ("blocked", blocked_scene())] {
        let mut env = Env::new(cfg.env.clone());
        env.reset_to(&scene).unwrap();
        let plan = plan_from(env.clone(), &cfg);
        assert!(plan.solved, "{name}");
        let found = first_action_lengths(&env, &plan, &cfg);
        let mask = shortest_mask(&found);
        let successor_cfg = PlanConfig {
            budget: successor_budget(&plan, &cfg),
            ..cfg.clone()
        };
        assert!((100..=3000).contains(&successor_cfg.budget));
        assert!(
            mask != 0 && mask >> Action::ALL.len() == 0,
            "{name}: {mask:#b}"
        );
        if name == "straight" {
            assert!(mask >> Action::FORWARD.index() & 1 == 1, "{mask:#b}");
            assert_eq!(shortest_first_actions(&env, &plan, &cfg), mask);
        }
        let length = |a: Action| -> Option<usize> {
            if a == plan.actions[0] {
                return Some(plan.actions.len());
            }
            let mut child = env.clone();
            match child.step(a).outcome {
                Some(Outcome::Success) => Some(1),
                Some(_) => None,
                None => plan_from(child, &successor_cfg).length().map(|n| n + 1),
            }
        };
        let lengths: Vec<Option<usize>> = Action::ALL.iter().map(|&a| length(a)).collect();
        assert_eq!(found.to_vec(), lengths, "{name}");
        let dead = dead_end_mask(&lengths);
        assert_eq!(dead & mask, 0, "{name}: a shortest action is no dead end");
        for (i, l) in lengths.iter().enumerate() {
            assert_eq!(dead >> i & 1 == 1, l.is_none(), "{name}: action {i}");
        }
        let best = lengths.iter().flatten().min().copied().unwrap();
        assert!(best <= plan.actions.len());
        for (i, l) in lengths.iter().enumerate() {
            assert_eq!(
                mask >> i & 1 == 1,
                *l == Some(best),
                "{name}: action {i}, length {l:?}, best {best}, mask {mask:#b}"
            );
        }
    }
}

/// `fatal_actions` names exactly the actions whose one step ends the episode in a collision or
/// out of bounds: checked action by action on every state of a straight push into an
/// obstacle; forward is not fatal at the start, and is at the state the collision is one step
/// from.
#[test]
fn fatal_actions_are_the_ones_that_fail_at_once() {
    use rearrange::plan::fatal_actions;
    use rearrange::sim::Env;
    let mut env = Env::new(EnvConfig::default());
    env.reset_to(&blocked_scene()).unwrap();
    let forward = 1u8 << Action::FORWARD.index();
    assert_eq!(fatal_actions(&env) & forward, 0);
    let mut seen_fatal = 0;
    loop {
        let mask = fatal_actions(&env);
        for a in Action::ALL {
            let mut child = env.clone();
            let fails = matches!(
                child.step(a).outcome,
                Some(Outcome::Collision | Outcome::ToolOutOfBounds | Outcome::ObjectOutOfBounds)
            );
            assert_eq!(
                mask >> a.index() & 1 == 1,
                fails,
                "step {}, action {a:?}",
                env.steps()
            );
        }
        seen_fatal += usize::from(mask != 0);
        let before = mask;
        if let Some(outcome) = env.step(Action::FORWARD).outcome {
            assert_eq!(outcome, Outcome::Collision);
            assert!(before & forward != 0, "the colliding step was fatal");
            break;
        }
    }
    assert!(seen_fatal >= 1);
}

/// `plan::clearance` on a hand-placed state: the tool (radius 1) 3 cm right of an obstacle's
/// centre is 3 − 2 − 1 = 0 cm from it, the object 6 cm left of it 6 − 4 = 2 cm; with a 1 cm
/// margin only the tool intrudes, by 1 cm.
#[test]
fn clearance_measures_the_separations_to_the_obstacles() {
    use rearrange::plan::clearance;
    use rearrange::sim::Env;
    let scene = Scene::with_bodies(
        Vec2::new(28.0, 10.0),
        Vec2::new(19.0, 10.0),
        Vec2::new(25.0, 24.0),
        &[Vec2::new(25.0, 10.0)],
    );
    let mut env = Env::new(EnvConfig::default());
    env.reset_to(&scene).unwrap();
    let (smallest, intrusion) = clearance(env.state(), 1.0);
    assert!(smallest.abs() < 1e-4, "{smallest}");
    assert!((intrusion - 1.0).abs() < 1e-4, "{intrusion}");
    let (_, wide) = clearance(env.state(), 3.0);
    assert!((wide - (3.0 + 1.0)).abs() < 1e-4, "{wide}");
    env.reset_to(&straight_scene()).unwrap();
    assert_eq!(clearance(env.state(), 1.0), (f32::INFINITY, 0.0));
}

/// With a clearance margin the plan around the blocking obstacle keeps farther from it than
/// the plain plan, still succeeds when replayed, and is at most a few actions longer; with
/// margin 0 the plan is the plain one whatever the penalty.
#[test]
fn a_clearance_margin_keeps_plans_away_from_obstacles() {
    let scene = blocked_scene();
    let plain_cfg = PlanConfig::default();
    let plain = plan_with(&scene, &plain_cfg).unwrap();
    let wide_cfg = PlanConfig {
        clearance: 1.5,
        clearance_penalty: 2.0,
        ..PlanConfig::default()
    };
    let wide = plan_with(&scene, &wide_cfg).unwrap();
    assert!(plain.solved && wide.solved, "{plain:?} {wide:?}");
    let (p, w) = (plain.min_separation.unwrap(), wide.min_separation.unwrap());
    assert!(p < 1.0, "the plain plan passes close: {p} cm");
    assert!(w > p + 0.3, "plain {p} cm, with the margin {w} cm");
    assert!(wide.actions.len() <= plain.actions.len() + 8);
    let (outcome, _) = replay(&scene, &wide.actions, &EnvConfig::default()).unwrap();
    assert_eq!(outcome, Some(Outcome::Success));
    let off = PlanConfig {
        clearance_penalty: 5.0,
        ..PlanConfig::default()
    };
    assert_eq!(plan_with(&scene, &off).unwrap(), plain);
}
