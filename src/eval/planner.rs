//! The agent beside the full-knowledge planner ([`crate::plan`]): success and action counts
//! on the same scenes, agreement with the planner's actions on its own trajectories, and the
//! planner's verdicts on the states the agent itself visits (what DAgger trains on).

use serde::{Deserialize, Serialize};

use crate::plan::{
    PlanConfig, PlanResult, dead_end_mask, fatal_actions, first_action_lengths, plan_from,
    shortest_mask,
};
use crate::sim::{Action, Env, EnvConfig, Outcome, Scene, SceneError, SimState};

use super::{EpisodeRecord, GreedyPolicy};

/// The agent's results against the planner's on the same scenes (the `eval` report).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PlannerComparison {
    /// Scenes compared.
    pub scenes: usize,
    /// Scenes the planner solved.
    pub planner_solved: usize,
    /// Agent successes on all scenes.
    pub agent_successes: usize,
    /// Agent successes on the planner-solved scenes.
    pub agent_successes_on_solvable: usize,
    /// `agent_successes_on_solvable / planner_solved` (`None` if the planner solved none).
    pub success_rate_on_solvable: Option<f64>,
    /// Scenes both solved.
    pub both_solved: usize,
    /// Mean over scenes both solved of agent actions / planner actions (`None` if none).
    pub mean_action_ratio: Option<f64>,
}

/// Compares agent episodes with planner results, scene by scene (`records[i]` and `plans[i]`
/// must be of the same scene).
///
/// # Panics
/// If the two slices differ in length.
pub fn compare(records: &[EpisodeRecord], plans: &[PlanResult]) -> PlannerComparison {
    assert_eq!(records.len(), plans.len(), "one plan per episode");
    let mut out = PlannerComparison {
        scenes: records.len(),
        planner_solved: 0,
        agent_successes: 0,
        agent_successes_on_solvable: 0,
        success_rate_on_solvable: None,
        both_solved: 0,
        mean_action_ratio: None,
    };
    let mut ratio_sum = 0.0f64;
    for (r, p) in records.iter().zip(plans) {
        let agent = r.outcome == Outcome::Success;
        out.agent_successes += agent as usize;
        if p.solved {
            out.planner_solved += 1;
            if agent {
                out.agent_successes_on_solvable += 1;
                out.both_solved += 1;
                ratio_sum += f64::from(r.steps) / p.actions.len() as f64;
            }
        }
    }
    if out.planner_solved > 0 {
        out.success_rate_on_solvable =
            Some(out.agent_successes_on_solvable as f64 / out.planner_solved as f64);
    }
    if out.both_solved > 0 {
        out.mean_action_ratio = Some(ratio_sum / out.both_solved as f64);
    }
    out
}

/// How often a policy picks the planner's action on the planner's own trajectories: an
/// imitation score that needs no episode to succeed, so it shows progress long before the
/// success rate does (`eval --planner-budget`).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Agreement {
    /// States visited by the solved plans (one per planned action).
    pub states: usize,
    /// Of those, states where the policy's greedy action is the planner's.
    pub agree: usize,
    /// `confusion[p][g]`: states where the planner took action `p` and the policy's greedy
    /// action is `g` (0-based action indices).
    pub confusion: [[usize; crate::sim::NUM_ACTIONS]; crate::sim::NUM_ACTIONS],
}

impl Agreement {
    /// `agree / states` (`None` without states).
    pub fn rate(&self) -> Option<f64> {
        (self.states > 0).then(|| self.agree as f64 / self.states as f64)
    }
}

/// Plays every solved plan of `plans` on its scene (`scenes[i]` with `plans[i]`) and asks
/// `policy` for its greedy action in each state before the planner's action is taken.
/// Sequential and deterministic.
///
/// # Panics
/// If the two slices differ in length.
pub fn agreement(
    policy: &mut GreedyPolicy,
    scenes: &[Scene],
    plans: &[PlanResult],
    env_cfg: &EnvConfig,
) -> Result<Agreement, SceneError> {
    assert_eq!(scenes.len(), plans.len(), "one plan per scene");
    let mut out = Agreement::default();
    let mut env = Env::new(env_cfg.clone());
    for (scene, plan) in scenes.iter().zip(plans).filter(|(_, p)| p.solved) {
        env.reset_to(scene)?;
        for &a in &plan.actions {
            let g = policy.act(env.state());
            out.states += 1;
            out.agree += usize::from(g == a);
            out.confusion[a.index()][g.index()] += 1;
            if env.step(a).outcome.is_some() {
                break;
            }
        }
    }
    Ok(out)
}

/// How the planner judges the states the *agent* visits (see [`on_policy`]).
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct OnPolicy {
    /// Agent episodes played.
    pub episodes: usize,
    /// Of those, successes.
    pub successes: usize,
    /// Visited states the planner was asked about.
    pub states: usize,
    /// Of those, states from which the planner finds a plan within its budget.
    pub solvable: usize,
    /// Of the solvable states, those where the agent's greedy action is the plan's first.
    pub agree: usize,
    /// Per episode, the step of the first asked state the planner could not solve (`None`:
    /// every asked state was solvable).
    pub first_unsolvable: Vec<Option<u32>>,
}

impl OnPolicy {
    /// `solvable / states` (`None` without states).
    pub fn solvable_rate(&self) -> Option<f64> {
        (self.states > 0).then(|| self.solvable as f64 / self.states as f64)
    }
    /// `agree / solvable` (`None` without solvable states).
    pub fn agreement_rate(&self) -> Option<f64> {
        (self.solvable > 0).then(|| self.agree as f64 / self.solvable as f64)
    }
}

/// One state the planner was asked about in [`ask_along_episode`].
#[derive(Clone, Debug, PartialEq)]
pub struct Asked {
    /// The state.
    pub state: SimState,
    /// Its step in the episode (0-based).
    pub step: u32,
    /// The agent's greedy action there (the one the episode took).
    pub greedy: Action,
    /// The first action of the planner's plan from there, if it solved the state.
    pub expert: Option<Action>,
    /// The actions that count as the planner's there, as a bit mask (bit `a` for action `a`):
    /// with `successors` in [`ask_along_episode`], every first action of a shortest plan
    /// ([`crate::plan::shortest_first_actions`]); without, the bit of `expert`; 0 if the state is unsolved.
    pub shortest: u8,
    /// The actions that would end the episode in failure at once there ([`fatal_actions`]).
    pub fatal: u8,
    /// The actions known to lead nowhere there, as a bit mask: with `successors`, on a solved
    /// state, the dead ends of [`first_action_lengths`] (which include `fatal`); otherwise
    /// `fatal`.
    pub dead_ends: u8,
}

/// An agent episode with the planner's verdicts on the states it asked about.
#[derive(Clone, Debug, PartialEq)]
pub struct AskedEpisode {
    /// How the episode ended.
    pub outcome: Outcome,
    /// Actions taken.
    pub steps: u32,
    /// The asked states, in step order.
    pub asked: Vec<Asked>,
}

/// Plays `policy` greedily in `env` from `scene` until the episode ends and, at every
/// `every`-th state (steps 0, every, 2·every, …), plans onwards from a copy of the episode
/// ([`plan_from`], so the plan is exact for that episode and its remaining step limit). With
/// `stop_at_unsolvable`, no state is asked after the first one the planner does not solve.
/// With `successors`, each solved state is also planned from through every other first action
/// ([`first_action_lengths`], up to 4 more plans), for its ties and its dead ends.
/// Deterministic: a pure function of the scene, the policy and the configuration.
///
/// # Panics
/// If `every` is 0.
pub fn ask_along_episode(
    policy: &mut GreedyPolicy,
    env: &mut Env,
    scene: &Scene,
    plan_cfg: &PlanConfig,
    every: u32,
    stop_at_unsolvable: bool,
    successors: bool,
) -> Result<AskedEpisode, SceneError> {
    assert!(every > 0, "every must be at least 1");
    env.reset_to(scene)?;
    let mut asked: Vec<Asked> = Vec::new();
    let mut asking = true;
    let outcome = loop {
        let t = env.steps();
        let greedy = policy.act(env.state());
        if asking && t.is_multiple_of(every) {
            let plan = plan_from(env.clone(), plan_cfg);
            let expert = plan.actions.first().copied().filter(|_| plan.solved);
            asking = expert.is_some() || !stop_at_unsolvable;
            let fatal = fatal_actions(env);
            let (shortest, dead_ends) = match expert {
                Some(_) if successors => {
                    let lengths = first_action_lengths(env, &plan, plan_cfg);
                    (shortest_mask(&lengths), dead_end_mask(&lengths))
                }
                Some(e) => (1 << e.index(), fatal),
                None => (0, fatal),
            };
            asked.push(Asked {
                state: env.state().clone(),
                step: t,
                greedy,
                expert,
                shortest,
                fatal,
                dead_ends,
            });
        }
        if let Some(o) = env.step(greedy).outcome {
            break o;
        }
    };
    Ok(AskedEpisode {
        outcome,
        steps: env.steps(),
        asked,
    })
}

/// Plays `policy` greedily on every scene (in `plan_cfg.env`) and, at every `every`-th state of
/// each episode, asks the planner ([`ask_along_episode`]). This measures the agent on its own
/// state distribution, where imitation errors compound (the quantity DAgger trains on), while
/// [`agreement`] measures it on the planner's. Sequential and deterministic; one plan per asked
/// state, so it costs about `every`⁻¹ plans per action.
///
/// # Panics
/// If `every` is 0.
pub fn on_policy(
    policy: &mut GreedyPolicy,
    scenes: &[Scene],
    plan_cfg: &PlanConfig,
    every: u32,
) -> Result<OnPolicy, SceneError> {
    assert!(every > 0, "every must be at least 1");
    let mut out = OnPolicy::default();
    let mut env = Env::new(plan_cfg.env.clone());
    for scene in scenes {
        let episode = ask_along_episode(policy, &mut env, scene, plan_cfg, every, false, false)?;
        out.episodes += 1;
        out.successes += usize::from(episode.outcome.is_success());
        out.states += episode.asked.len();
        for a in &episode.asked {
            if let Some(expert) = a.expert {
                out.solvable += 1;
                out.agree += usize::from(expert == a.greedy);
            }
        }
        let lost = episode.asked.iter().find(|a| a.expert.is_none());
        out.first_unsolvable.push(lost.map(|a| a.step));
    }
    Ok(out)
}
