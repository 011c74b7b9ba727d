//! Contract of hindsight experience replay (`her`, ours, beyond the paper, issue 43; off by
//! default): a relabelled reward is the simulator's reward function evaluated with the new
//! target (per step and over an n-step horizon, ending where the new target is reached); a
//! relabel never turns a collision, the tool or object leaving the table or a timeout into a
//! success; an experience relabelled with the object's own next position is a success; the
//! buffer's tracks survive the binary form and leave with their experiences; runs with HER off
//! are the bits they were before the option existed; and a short run with HER on is the same
//! bits on 1 and 2 threads, and when interrupted and resumed.

use glam::Vec2;
use rearrange::dqn::config::HerStrategy;
use rearrange::dqn::her::{self, EpisodeTrack, RelabelRule};
use rearrange::dqn::replay::{Experience, ReplayBuffer, StoringRule, n_step_returns};
use rearrange::dqn::sampler::ExplorationSampler;
use rearrange::dqn::seeds::{Stream, stream};
use rearrange::dqn::{ConfigFile, TrainConfig};
use rearrange::sim::generate::{GenConfig, near_scene, train_scene};
use rearrange::sim::reward::{EndRule, RewardPoints, episode_end, reward};
use rearrange::sim::{Env, EnvConfig, Outcome, SimState};

use crate::run_common::{
    assert_same, interrupted_and_resumed, short_options_config, temp_dir, tiny_config,
    train_in_pool, trained,
};

/// One pure-exploration episode: its states x_0 … x_T, its one-step experiences, its track and
/// the obstacles' reference positions.
struct Played {
    states: Vec<SimState>,
    experiences: Vec<Experience>,
    track: EpisodeTrack,
    obstacle_ref: Vec<Vec2>,
}

fn env_config() -> EnvConfig {
    EnvConfig {
        n_steps: 40,
        ..EnvConfig::default()
    }
}

fn play(scene: u64, near: bool, informed: bool) -> Played {
    let cfg = TrainConfig {
        informed_exploration: informed,
        ..TrainConfig::default()
    };
    let sampler = ExplorationSampler::from_config(&cfg);
    let mut rng = stream(scene, Stream::Explore);
    let mut env = Env::new(env_config());
    let g = GenConfig::default();
    let s = if near {
        near_scene(scene, &g)
    } else {
        train_scene(scene, &g)
    };
    env.reset_to(&s).unwrap();
    let obstacle_ref = env.obstacle_reference().to_vec();
    let (mut states, mut experiences, mut track) = (Vec::new(), Vec::new(), EpisodeTrack::new());
    loop {
        let state = env.state().clone();
        track.push(state.tool, state.object.pos);
        let a = sampler.sample(&state, &mut rng);
        let step = env.step(a);
        experiences.push(
            Experience::new(
                &state,
                a,
                step.reward.total,
                env.state(),
                step.outcome.is_some(),
            )
            .unwrap(),
        );
        states.push(state);
        if let Some(o) = step.outcome {
            let last = env.state().clone();
            track.push(last.tool, last.object.pos);
            track.outcome = o;
            states.push(last);
            break;
        }
    }
    Played {
        states,
        experiences,
        track,
        obstacle_ref,
    }
}

fn end_rule() -> EndRule {
    let c = env_config();
    EndRule {
        eps_suc: c.eps_suc,
        eps_fail: c.eps_fail,
        n_steps: c.n_steps,
    }
}

/// The simulator's own reward and episode end of step i (x_i → x_{i+1}) with the target at g:
/// the full states with their target moved, through `episode_end` and `reward`.
fn simulator_step(p: &Played, i: usize, g: Vec2) -> (f32, Option<Outcome>) {
    let c = env_config();
    let mut prev = p.states[i].clone();
    let mut next = p.states[i + 1].clone();
    prev.target = g;
    next.target = g;
    let end = episode_end(&next, &p.obstacle_ref, (i + 1) as u32, end_rule());
    let r = reward(
        RewardPoints::of(&prev),
        RewardPoints::of(&next),
        end,
        c.d_a,
        c.weights,
    );
    (r.total, end)
}

fn episodes() -> Vec<Played> {
    // Near scenes, where the object moves and sometimes reaches its target; both samplers, so
    // collisions, the tool leaving the table, timeouts and successes all appear.
    (0..40)
        .map(|k| play(1000 + k, k % 4 != 3, k % 2 == 0))
        .collect()
}

#[test]
fn relabelled_reward_is_the_reward_function_at_the_new_target() {
    let (gamma, n) = (0.9f32, 4usize);
    let mut successes = [0usize; 2];
    for bootstrap in [false, true] {
        let rule = RelabelRule::new(&env_config(), gamma, bootstrap);
        for p in episodes() {
            let t_end = p.track.steps();
            // As the trainer stores them: a timeout is no terminal with the option.
            let mut one_step = p.experiences.clone();
            if p.track.outcome == Outcome::Timeout && bootstrap {
                one_step.last_mut().unwrap().terminal = false;
            }
            let mut n_step = one_step.clone();
            n_step_returns(&mut n_step, n, gamma);
            for t in 0..t_end {
                // With its own target, the relabel is the stored experience, bit for bit.
                let own = p.states[0].target;
                for (h, e) in [(1, &one_step[t]), (n_step[t].horizon, &n_step[t])] {
                    let r = her::relabel(&p.track, t, usize::from(h), own, &rule);
                    assert_eq!(r.reward.to_bits(), e.reward.to_bits(), "t {t} h {h}");
                    assert_eq!((r.horizon, r.terminal), (e.horizon, e.terminal), "t {t}");
                }
                // Future positions of the object, and a point of the table it never visited.
                let mut goals: Vec<Vec2> = (t + 1..=t_end).map(|j| p.track.object[j]).collect();
                goals.push(Vec2::new(25.0, 15.0));
                for g in goals {
                    if !rearrange::sim::reward::on_surface(g, p.states[0].geometry.surface) {
                        continue;
                    }
                    // One step.
                    let (want, end) = simulator_step(&p, t, g);
                    let r = her::relabel(&p.track, t, 1, g, &rule);
                    assert_eq!(r.reward.to_bits(), want.to_bits(), "t {t} g {g}");
                    assert_eq!(r.outcome, end);
                    let timeout_truncated = end == Some(Outcome::Timeout) && bootstrap;
                    assert_eq!(r.terminal, end.is_some() && !timeout_truncated);
                    successes[usize::from(end == Some(Outcome::Success))] += 1;
                    // The n-step horizon: every step's reward recomputed, ending at the first
                    // step the simulator would have ended the episode at.
                    let h = usize::from(n_step[t].horizon);
                    let (mut sum, mut discount, mut got_end, mut steps) = (0.0f32, 1.0f32, None, 0);
                    for i in t..t + h {
                        let (ri, ei) = simulator_step(&p, i, g);
                        sum += discount * ri;
                        discount *= gamma;
                        steps += 1;
                        if ei.is_some() {
                            got_end = ei;
                            break;
                        }
                    }
                    let r = her::relabel(&p.track, t, h, g, &rule);
                    assert_eq!(r.reward.to_bits(), sum.to_bits(), "n-step t {t} g {g}");
                    assert_eq!((usize::from(r.horizon), r.outcome), (steps, got_end));
                }
            }
        }
    }
    assert!(
        successes[1] > 0 && successes[0] > 0,
        "relabels: {successes:?} (failures, successes)"
    );
}

/// A synthetic track: the object pushed straight along +X 1 cm a step for `steps` steps,
/// the tool behind it, ending with `outcome`.
fn straight_track(steps: usize, outcome: Outcome, last_object: Option<Vec2>) -> EpisodeTrack {
    let mut t = EpisodeTrack::new();
    for j in 0..=steps {
        let x = 10.0 + j as f32;
        t.push(Vec2::new(x - 3.0, 15.0), Vec2::new(x, 15.0));
    }
    if let Some(o) = last_object {
        *t.object.last_mut().unwrap() = o;
    }
    t.outcome = outcome;
    t
}

#[test]
fn a_relabel_never_turns_a_failure_into_a_success() {
    let rule = RelabelRule::new(&env_config(), 0.99, true);
    let w = env_config().weights;
    for outcome in [
        Outcome::Collision,
        Outcome::ToolOutOfBounds,
        Outcome::ObjectOutOfBounds,
        Outcome::Timeout,
    ] {
        let off = (outcome == Outcome::ObjectOutOfBounds).then_some(Vec2::new(-0.5, 15.0));
        let track = straight_track(6, outcome, off);
        let last = track.object[6];
        // The failing step relabelled with its own achieved position, the position before it,
        // or any other: still the failure, with its −1.
        for g in [last, track.object[5], Vec2::new(30.0, 20.0)] {
            for (t, h) in [(5, 1), (3, 3)] {
                let r = her::relabel(&track, t, h, g, &rule);
                if r.outcome != Some(outcome) {
                    // Only an earlier step reaching g may end the return before the failure.
                    assert_eq!(r.outcome, Some(Outcome::Success), "{outcome:?} {g}");
                    assert!(usize::from(r.horizon) < h);
                    continue;
                }
                assert_eq!(usize::from(r.horizon), h);
                assert_eq!(r.terminal, outcome != Outcome::Timeout, "{outcome:?}");
                let one = her::relabel(&track, 5, 1, g, &rule);
                let pts = |j: usize| RewardPoints {
                    tool: track.tool[j],
                    object: track.object[j],
                    target: g,
                };
                let want = reward(pts(5), pts(6), Some(outcome), 1.0, w);
                assert_eq!(want.term, -1.0);
                assert_eq!(one.reward.to_bits(), want.total.to_bits(), "{outcome:?}");
            }
        }
        // An object off the table never becomes a target.
        let mut c = Vec::new();
        her::future_candidates(&track, 2, HerStrategy::Future, &rule, &mut c);
        let want: Vec<usize> = if outcome == Outcome::ObjectOutOfBounds {
            (3..=5).collect()
        } else {
            (3..=6).collect()
        };
        assert_eq!(c, want, "{outcome:?}");
    }
    // The same with real episodes: every failing last step stays its failure.
    let rule = RelabelRule::new(&env_config(), 0.9, false);
    let mut failures = 0;
    for p in episodes() {
        let t_end = p.track.steps();
        if p.track.outcome == Outcome::Success {
            continue;
        }
        for j in 0..=t_end {
            let r = her::relabel(&p.track, t_end - 1, 1, p.track.object[j], &rule);
            assert_eq!(r.outcome, Some(p.track.outcome));
            assert!(r.terminal);
        }
        failures += 1;
    }
    assert!(failures > 10, "{failures}");
}

#[test]
fn an_experience_relabelled_with_its_own_next_position_is_a_success() {
    let rule = RelabelRule::new(&env_config(), 0.9, false);
    let w = env_config().weights;
    let mut checked = 0;
    for p in episodes() {
        let t_end = p.track.steps();
        for t in 0..t_end {
            let recorded_failure = t + 1 == t_end && p.track.outcome != Outcome::Success;
            if recorded_failure {
                continue;
            }
            let g = p.track.object[t + 1];
            for h in 1..=(4.min(t_end - t)) {
                let r = her::relabel(&p.track, t, h, g, &rule);
                assert_eq!(r.outcome, Some(Outcome::Success), "t {t} h {h}");
                assert!(r.terminal && r.horizon == 1, "t {t} h {h}");
                let pts = |j: usize| RewardPoints {
                    tool: p.track.tool[j],
                    object: p.track.object[j],
                    target: g,
                };
                let want = reward(pts(t), pts(t + 1), Some(Outcome::Success), 1.0, w);
                assert_eq!(r.reward.to_bits(), want.total.to_bits());
            }
            checked += 1;
        }
    }
    assert!(checked > 100, "{checked}");
    // The synthetic track too, for its non-final steps.
    let track = straight_track(6, Outcome::Collision, None);
    for t in 0..5 {
        let r = her::relabel(&track, t, 1, track.object[t + 1], &rule);
        assert_eq!(r.outcome, Some(Outcome::Success));
    }
}

#[test]
fn future_moved_skips_positions_the_object_already_had() {
    let rule = RelabelRule::new(&env_config(), 0.9, false);
    // Still for 3 steps, then pushed 1 cm a step.
    let mut track = EpisodeTrack::new();
    for j in 0..=8 {
        let x = 10.0 + (j as f32 - 3.0).max(0.0);
        track.push(Vec2::new(x - 3.0, 15.0), Vec2::new(x, 15.0));
    }
    track.outcome = Outcome::ToolOutOfBounds;
    let mut c = Vec::new();
    her::future_candidates(&track, 0, HerStrategy::Future, &rule, &mut c);
    assert_eq!(c, (1..=8).collect::<Vec<_>>());
    // Within ε_suc = 2 cm of 10: x < 12, i.e. indices 1..=4 (x = 10, 10, 10, 11).
    her::future_candidates(&track, 0, HerStrategy::FutureMoved, &rule, &mut c);
    assert_eq!(c, (5..=8).collect::<Vec<_>>());
    let mut rng = stream(1, Stream::HerRelabel);
    for _ in 0..20 {
        let g =
            her::draw_target(&track, 0, HerStrategy::FutureMoved, &rule, &mut c, &mut rng).unwrap();
        assert!(g.x >= 12.0, "{g}");
    }
    assert_eq!(
        her::draw_target(&track, 8, HerStrategy::Future, &rule, &mut c, &mut rng),
        None,
        "the last state has no future"
    );
}

#[test]
fn tracks_survive_the_binary_form_and_leave_with_their_experiences() {
    let rule = StoringRule {
        buffer_control: true,
        low_ratio: 0.3,
        high_ratio: 0.7,
        minority_keep: 0.5,
    };
    let mut rng = stream(3, Stream::ReplayStore);
    let mut buffer = ReplayBuffer::with_her(300).unwrap();
    let mut plain = ReplayBuffer::new(300).unwrap();
    for p in episodes() {
        let g = p.states[0].geometry;
        let success = p.track.outcome == Outcome::Success;
        let mut r2 = rng.clone();
        let n = p.experiences.len();
        buffer
            .store_episode_tracked(&p.experiences, n, &p.track, g, success, &rule, &mut rng)
            .unwrap();
        plain
            .store_episode(&p.experiences, g, success, &rule, &mut r2)
            .unwrap();
        assert_eq!(rng, r2, "tracks change no storing draw");
        // Every slot finds its track, and its state is the track's step.
        for i in 0..buffer.len() {
            assert_eq!(buffer.get(i), plain.get(i));
            let (track, t) = buffer.track_of(i).unwrap();
            let (s, _) = buffer.states(i);
            assert_eq!((s.tool, s.object.pos), (track.tool[t], track.object[t]));
        }
    }
    assert!(buffer.stored_total() > 300, "the ring wrapped");
    assert!(buffer.tracks() < 40, "displaced episodes' tracks are gone");
    let mut bytes = Vec::new();
    buffer.write_to(&mut bytes).unwrap();
    assert_eq!(&bytes[8..12], &2u32.to_le_bytes());
    let back = ReplayBuffer::read_from(&mut &bytes[..]).unwrap();
    assert_eq!(back, buffer);
    // A buffer without tracks is version 1, the bytes it was before tracks existed, and its
    // records are the same bytes.
    let mut old = Vec::new();
    plain.write_to(&mut old).unwrap();
    assert_eq!(&old[8..12], &1u32.to_le_bytes());
    assert_eq!(&old[12..], &bytes[12..old.len()]);
    assert_eq!(ReplayBuffer::read_from(&mut &old[..]).unwrap(), plain);
    // A damaged reference is refused.
    let mut bad = bytes.clone();
    bad[old.len() + 16] ^= 0x40;
    assert!(ReplayBuffer::read_from(&mut &bad[..]).is_err());
    let mut cut = bytes.clone();
    cut.pop();
    assert!(ReplayBuffer::read_from(&mut &cut[..]).is_err());
}

#[test]
fn the_her_config_is_validated() {
    let c =
        TrainConfig::from_toml_str("[her]\nratio = 0.5\nstrategy = \"future_moved\"\n").unwrap();
    assert_eq!(
        (c.her.ratio, c.her.strategy),
        (0.5, HerStrategy::FutureMoved)
    );
    for text in [
        "[her]\nratio = 1.5",
        "[her]\nratio = -0.1",
        "[her]\nratio = nan",
    ] {
        let e = TrainConfig::from_toml_str(text).unwrap_err().to_string();
        assert!(e.contains("her.ratio") && e.contains("[0, 1]"), "{e}");
    }
    let e = TrainConfig::from_toml_str("[her]\nstrategy = \"final\"")
        .unwrap_err()
        .to_string();
    assert!(e.contains("final"), "{e}");
}

/// FNV-1a, 64 bits.
fn fnv(bytes: &[u8]) -> u64 {
    bytes.iter().fold(0xcbf2_9ce4_8422_2325, |h, &b| {
        (h ^ u64::from(b)).wrapping_mul(0x0100_0000_01b3)
    })
}

/// FNV-1a of a safetensors file's tensor data: every byte after the header, so every parameter
/// bit and none of the tags (such as the method that wrote the file).
fn fnv_tensors(file: &[u8]) -> u64 {
    let n = u64::from_le_bytes(file[..8].try_into().unwrap()) as usize;
    fnv(&file[8 + n..])
}

#[test]
fn runs_with_her_off_are_unchanged() {
    // FNV-1a of the tensor data of policy.safetensors written by `train --method dqn --config
    // tiny.toml` (these configs' fields) at 1 and 2 threads: the paper's path and the n-step /
    // truncation / Double DQN path. The binary built from main before `her` existed gave the
    // same files (whole-file FNV-1a 0xc94b_bff0_8f88_9d0f and 0xf03b_dd5a_628b_bb91) with the
    // engine of its day; the engine whose every product is its own fixed-order kernel (issue
    // 44) changed the last bits of the weight gradients and dense layers, to whole files of
    // 0x409a_ec3a_fca8_6d0e and 0x0409_d5ab_c421_5360 (at f7c0876, whose tensor data gave the
    // values asserted here). The tensor data alone is hashed since checkpoints carry the
    // `method` tag in their header.
    let plain = train_in_pool(tiny_config(), &temp_dir("her", "off1"), 1);
    assert_eq!(
        fnv_tensors(&plain.policy),
        0xc874_69a7_5375_67de,
        "HER off, 1 thread"
    );
    let mut c = tiny_config();
    c.learning.n_step = 3;
    c.learning.timeout_bootstrap = true;
    c.learning.double_dqn = true;
    let options = train_in_pool(c.clone(), &temp_dir("her", "off2"), 2);
    assert_eq!(
        fnv_tensors(&options.policy),
        0x7f33_e3fe_6e81_c470,
        "HER off with n-step returns, 2 threads"
    );
    // At ratio 0 the strategy changes nothing, and the buffer keeps no tracks.
    c.her.strategy = HerStrategy::FutureMoved;
    let t = trained(c);
    assert!(!t.replay().has_her());
    assert_eq!(t.target_stats().relabelled, 0);
    assert_eq!(fnv_tensors(&options.policy), {
        let dir = temp_dir("her", "off3");
        std::fs::create_dir_all(&dir).unwrap();
        let p = dir.join("p.safetensors");
        rearrange::nn::save_tagged(&p, t.arch(), t.primary_params(), &Default::default()).unwrap();
        let f = fnv_tensors(&std::fs::read(&p).unwrap());
        std::fs::remove_dir_all(&dir).unwrap();
        f
    });
}

/// A short run with HER on, with n-step returns, truncation and near scenes.
fn her_on() -> TrainConfig {
    let mut c = short_options_config();
    c.her.ratio = 0.5;
    c
}

#[test]
fn a_run_with_her_is_reproducible_and_resumes_exactly() {
    let a = train_in_pool(her_on(), &temp_dir("her", "a"), 2);
    let b = train_in_pool(her_on(), &temp_dir("her", "b"), 1);
    assert_same(&a, &b, "1 and 2 threads");
    // Relabelling did something: without it the same run learns other weights.
    let mut off = her_on();
    off.her.ratio = 0.0;
    assert_ne!(
        train_in_pool(off, &temp_dir("her", "c"), 2).policy,
        a.policy
    );
    let t = trained(her_on());
    let s = t.target_stats();
    assert!(s.relabelled > 0 && s.relabelled < s.sampled, "{s:?}");
    assert!(t.replay().has_her() && t.replay().tracks() > 0);
    let resumed = interrupted_and_resumed(her_on(), &temp_dir("her", "resumed"), 5);
    assert_same(&a, &resumed, "resumed");
}
