//! Contract: the reward and the episode ends follow the paper's Eq. (4)–(7) (Sec. IV-B):
//! `total = α1·r_tool + α2·r_target + α3·r_term`; `r_tool` and `r_target` are exactly the
//! distance-decrease formulas for arbitrary positions; `|r_tool| ≤ 1` while the object does not
//! move (the tool moves `d_a`); `r_term` is non-zero exactly on the terminal step (+1 success,
//! −1 failure); failures (collision, tool out, object out, timeout) are checked, in that order,
//! before success.

use glam::Vec2;
use proptest::prelude::*;
use rearrange::sim::generate::{self, GenConfig};
use rearrange::sim::reward::{self, EndRule, RewardPoints, RewardWeights, episode_end};
use rearrange::sim::{Action, Env, EnvConfig, Geometry, Outcome, Pose, SimState};

fn point(range: f32) -> impl Strategy<Value = Vec2> {
    (-range..range, -range..range).prop_map(|(x, y)| Vec2::new(x, y))
}

/// Half the time on the 50 × 30 cm surface, half the time anywhere near it.
fn on_or_off_surface() -> impl Strategy<Value = Vec2> {
    prop_oneof![
        (0.0f32..=50.0, 0.0f32..=30.0).prop_map(|(x, y)| Vec2::new(x, y)),
        point(60.0)
    ]
}

fn points() -> impl Strategy<Value = RewardPoints> {
    (point(60.0), point(60.0), point(60.0)).prop_map(|(tool, object, target)| RewardPoints {
        tool,
        object,
        target,
    })
}

fn outcome() -> impl Strategy<Value = Option<Outcome>> {
    prop_oneof![
        Just(None),
        Just(Some(Outcome::Success)),
        Just(Some(Outcome::Collision)),
        Just(Some(Outcome::ToolOutOfBounds)),
        Just(Some(Outcome::ObjectOutOfBounds)),
        Just(Some(Outcome::Timeout)),
    ]
}

/// The paper's formula, written out independently, in f64 like the library.
fn formula(a_prev: Vec2, b_prev: Vec2, a_next: Vec2, b_next: Vec2, d_a: f32) -> f32 {
    let d = |p: Vec2, q: Vec2| {
        ((p.x as f64 - q.x as f64).powi(2) + (p.y as f64 - q.y as f64).powi(2)).sqrt()
    };
    ((d(a_prev, b_prev) - d(a_next, b_next)) / d_a as f64) as f32
}

/// Rounding slack for `|r_tool| ≤ 1`: positions are f32 (spacing up to 2^-17 cm below 64 cm),
/// so the tool's displacement is `d_a` only to within a few of those.
const ROUNDING: f32 = 1e-4;

proptest! {
    #[test]
    fn total_is_the_weighted_sum_of_the_terms(
        prev in points(), next in points(), out in outcome(),
        d_a in 0.1f32..5.0, w in (0.0f32..2.0, 0.0f32..2.0, 0.0f32..2.0),
    ) {
        let w = RewardWeights { tool: w.0, target: w.1, term: w.2, step: 0.0 };
        let r = reward::reward(prev, next, out, d_a, w);
        prop_assert_eq!(r.total, w.tool * r.tool + w.target * r.target + w.term * r.term);
        let r0 = reward::reward(prev, next, out, d_a, RewardWeights::default());
        prop_assert_eq!(r0.total, 0.1 * r0.tool + 0.2 * r0.target + 1.0 * r0.term);
    }

    #[test]
    fn a_step_cost_is_subtracted_from_the_total_and_nothing_else(
        prev in points(), next in points(), out in outcome(),
        d_a in 0.1f32..5.0, cost in 0.0f32..1.0,
    ) {
        let paper = RewardWeights::default();
        let w = RewardWeights { step: cost, ..paper };
        let r = reward::reward(prev, next, out, d_a, w);
        let r0 = reward::reward(prev, next, out, d_a, paper);
        prop_assert_eq!((r.tool, r.target, r.term), (r0.tool, r0.target, r0.term));
        prop_assert_eq!(r.total, r0.total - cost);
    }

    #[test]
    fn tool_and_target_terms_are_exactly_the_formula(
        prev in points(), next in points(), out in outcome(), d_a in 0.1f32..5.0,
    ) {
        let r = reward::reward(prev, next, out, d_a, RewardWeights::default());
        prop_assert_eq!(r.tool, formula(prev.tool, prev.object, next.tool, next.object, d_a));
        prop_assert_eq!(r.target, formula(prev.object, prev.target, next.object, next.target, d_a));
        let term = match out { None => 0.0, Some(Outcome::Success) => 1.0, Some(_) => -1.0 };
        prop_assert_eq!(r.term, term);
    }

    #[test]
    fn tool_term_is_bounded_while_the_object_stays(
        tool in point(60.0), object in point(60.0), target in point(60.0),
        k in 0usize..5, d_a in 0.2f32..3.0,
    ) {
        let a = Action::from_index(k).unwrap();
        let prev = RewardPoints { tool, object, target };
        let next = RewardPoints { tool: tool + a.direction() * d_a, object, target };
        let r = reward::reward(prev, next, None, d_a, RewardWeights::default());
        prop_assert!(r.tool.abs() <= 1.0 + ROUNDING, "r_tool = {}", r.tool);
        prop_assert_eq!(r.target, 0.0);
    }

    /// Random states against an independent oracle of the precedence list.
    #[test]
    fn failures_are_checked_before_success_in_order(
        tool in on_or_off_surface(), object in on_or_off_surface(), target_offset in point(3.0),
        moved in proptest::collection::vec(prop_oneof![Just(Vec2::ZERO), point(0.6)], 0..4),
        steps in 140u32..160,
    ) {
        let geometry = Geometry::default();
        let reference: Vec<Vec2> = (0..moved.len()).map(|i| Vec2::new(5.0 + 10.0 * i as f32, 20.0)).collect();
        let state = SimState {
            geometry,
            tool,
            object: Pose { pos: object, yaw: 0.0 },
            target: object + target_offset,
            obstacles: reference.iter().zip(&moved).map(|(r, m)| Pose { pos: *r + *m, yaw: 0.0 }).collect(),
            distractor: None,
        };
        let rule = EndRule { eps_suc: 2.0, eps_fail: 0.5, n_steps: 150 };
        let inside = |p: Vec2| (0.0..=50.0).contains(&p.x) && (0.0..=30.0).contains(&p.y);
        let expected = if moved.iter().any(|m| m.length() > 0.5) {
            Some(Outcome::Collision)
        } else if !inside(tool) {
            Some(Outcome::ToolOutOfBounds)
        } else if !inside(object) {
            Some(Outcome::ObjectOutOfBounds)
        } else if steps >= 150 {
            Some(Outcome::Timeout)
        } else if target_offset.length() < 2.0 {
            Some(Outcome::Success)
        } else {
            None
        };
        prop_assert_eq!(episode_end(&state, &reference, steps, rule), expected);
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 24, ..ProptestConfig::default() })]

    /// Real episodes with random actions: `r_term` is non-zero exactly on the terminal step,
    /// the sum is the weighted terms, and whenever the object did not move, `|r_tool| ≤ 1`.
    #[test]
    fn episodes_with_random_actions_keep_the_reward_contract(
        seed in 0u64..1000, actions in proptest::collection::vec(0usize..5, 150),
    ) {
        let mut env = Env::new(EnvConfig::default());
        env.reset(seed);
        let w = RewardWeights::default();
        for (t, &k) in actions.iter().enumerate() {
            let before = env.state().object;
            let r = env.step(Action::from_index(k).unwrap());
            prop_assert_eq!(r.reward.total, w.tool * r.reward.tool + w.target * r.reward.target + w.term * r.reward.term);
            match r.outcome {
                None => prop_assert_eq!(r.reward.term, 0.0, "step {}", t + 1),
                Some(Outcome::Success) => prop_assert_eq!(r.reward.term, 1.0),
                Some(_) => prop_assert_eq!(r.reward.term, -1.0),
            }
            if env.state().object == before {
                prop_assert!(r.reward.tool.abs() <= 1.0 + ROUNDING, "r_tool = {}", r.reward.tool);
            }
            if r.outcome.is_some() {
                prop_assert!(env.is_done());
                break;
            }
        }
        // 150 random actions always end the episode, at the latest by timeout.
        prop_assert!(env.is_done());
    }
}

#[test]
fn generated_scenes_start_undecided() {
    // Sanity for the property above: a fresh training scene is not already an episode end.
    for seed in 0..50 {
        let scene = generate::train_scene(seed, &GenConfig::default());
        let s = scene.initial_state();
        let refs: Vec<Vec2> = s.obstacles.iter().map(|o| o.pos).collect();
        let rule = EndRule {
            eps_suc: 2.0,
            eps_fail: 0.5,
            n_steps: 150,
        };
        assert_eq!(episode_end(&s, &refs, 0, rule), None, "seed {seed}");
    }
}
