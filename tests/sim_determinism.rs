//! Contract: an episode is a pure function of its scene and action sequence, bit for bit:
//! twice in one process, in concurrent threads, from a clone of a running `Env` (the planner
//! searches by cloning), and across processes and builds (a digest of every `SimState` bit of a
//! fixed set of episodes is committed here and must be reproduced).

use rearrange::sim::generate::{self, GenConfig};
use rearrange::sim::{Action, Env, EnvConfig, Scene, SimState};

/// FNV-1a over 32-bit words.
struct Digest(u64);

impl Digest {
    fn new() -> Digest {
        Digest(0xcbf2_9ce4_8422_2325)
    }
    fn word(&mut self, w: u32) {
        for b in w.to_le_bytes() {
            self.0 ^= b as u64;
            self.0 = self.0.wrapping_mul(0x0000_0100_0000_01b3);
        }
    }
    fn state(&mut self, s: &SimState) {
        for v in state_bits(s) {
            self.word(v);
        }
    }
}

/// Every number of the state, as raw bits, in a fixed order.
fn state_bits(s: &SimState) -> Vec<u32> {
    let mut v = vec![
        s.tool.x.to_bits(),
        s.tool.y.to_bits(),
        s.target.x.to_bits(),
        s.target.y.to_bits(),
    ];
    for p in std::iter::once(&s.object)
        .chain(&s.obstacles)
        .chain(&s.distractor)
    {
        v.extend([p.pos.x.to_bits(), p.pos.y.to_bits(), p.yaw.to_bits()]);
    }
    v
}

/// A fixed pseudo-random action sequence (LCG, so the test does not depend on any RNG crate),
/// biased forward so that episodes push things.
fn actions(seed: u64, n: usize) -> Vec<Action> {
    let mut x = seed
        .wrapping_mul(6364136223846793005)
        .wrapping_add(1442695040888963407);
    (0..n)
        .map(|_| {
            x = x
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            let k = [0, 1, 1, 2, 2, 2, 3, 3, 4][(x >> 33) as usize % 9];
            Action::from_index(k).unwrap()
        })
        .collect()
}

/// Runs `acts` from `scene`, returning every state's bits (the episode may end early).
fn trajectory(scene: &Scene, acts: &[Action]) -> Vec<Vec<u32>> {
    trajectory_with(EnvConfig::default(), scene, acts)
}

fn trajectory_with(cfg: EnvConfig, scene: &Scene, acts: &[Action]) -> Vec<Vec<u32>> {
    let mut env = Env::new(cfg);
    env.reset_to(scene).unwrap();
    let mut out = vec![state_bits(env.state())];
    for &a in acts {
        let r = env.step(a);
        out.push(state_bits(env.state()));
        if r.outcome.is_some() {
            break;
        }
    }
    out
}

fn scenes() -> Vec<Scene> {
    let cfg = GenConfig::default();
    let mut v: Vec<Scene> = (0..6).map(|s| generate::train_scene(s, &cfg)).collect();
    v.extend((2..=4).map(|n| generate::test_scene(11, n, &cfg)));
    let mut slippery = generate::train_scene(100, &cfg);
    slippery.physics.table_friction = 0.02;
    v.push(slippery);
    v
}

/// The committed digest of `digest_of_fixed_episodes`. If a deliberate change to the physics
/// or the generators changes it, update it here and say so in the commit message.
const EXPECTED_DIGEST: u64 = 0x5e6f_943c_8cd8_145c;

#[test]
fn digest_of_fixed_episodes_matches_the_committed_one() {
    let mut d = Digest::new();
    let mut steps = 0;
    for (i, scene) in scenes().iter().enumerate() {
        for bits in trajectory(scene, &actions(i as u64, 150)) {
            for w in bits {
                d.word(w);
            }
            steps += 1;
        }
    }
    assert!(steps > 100, "too few steps ({steps}) to mean anything");
    assert_eq!(
        d.0, EXPECTED_DIGEST,
        "digest {:#018x} over {steps} states",
        d.0
    );
}

#[test]
fn same_scene_and_actions_twice_give_identical_bits() {
    for (i, scene) in scenes().iter().enumerate() {
        let acts = actions(i as u64, 150);
        assert_eq!(
            trajectory(scene, &acts),
            trajectory(scene, &acts),
            "scene {i}"
        );
    }
}

#[test]
fn concurrent_threads_give_the_same_bits_as_sequential_runs() {
    let all = scenes();
    let sequential: Vec<_> = all
        .iter()
        .enumerate()
        .map(|(i, s)| trajectory(s, &actions(i as u64, 150)))
        .collect();
    let halves = all.split_at(all.len() / 2);
    let (a, b) = std::thread::scope(|scope| {
        let run = |part: &[Scene], offset: usize| {
            part.iter()
                .enumerate()
                .map(|(i, s)| trajectory(s, &actions((offset + i) as u64, 150)))
                .collect::<Vec<_>>()
        };
        let ha = scope.spawn(move || run(halves.0, 0));
        let hb = scope.spawn(move || run(halves.1, halves.0.len()));
        (ha.join().unwrap(), hb.join().unwrap())
    });
    let parallel: Vec<_> = a.into_iter().chain(b).collect();
    assert_eq!(parallel, sequential);
}

#[test]
fn a_clone_continues_exactly_like_the_original() {
    for (i, scene) in scenes().iter().enumerate() {
        let acts = actions(i as u64, 150);
        let full = trajectory(scene, &acts);
        let mut env = Env::new(EnvConfig::default());
        env.reset_to(scene).unwrap();
        // Clone in the middle of the episode (contacts and velocities are live).
        let split = (full.len() - 1) / 2;
        for &a in &acts[..split] {
            env.step(a);
        }
        let mut clone = env.clone();
        let mut from_clone = Vec::new();
        let mut from_original = Vec::new();
        for &a in &acts[split..full.len() - 1] {
            clone.step(a);
            env.step(a);
            from_clone.push(state_bits(clone.state()));
            from_original.push(state_bits(env.state()));
        }
        assert_eq!(from_clone, from_original, "scene {i}");
        assert_eq!(from_clone, full[split + 1..], "scene {i}");
        assert_eq!(clone.steps(), env.steps());
    }
}

#[test]
fn skipping_idle_actions_gives_the_same_bits_as_running_the_engine() {
    // `PhysicsConfig::skip_idle` moves the tool without the engine when nothing can be touched;
    // it must be an exact shortcut. Episodes here mix idle moves, pushes and rest periods.
    let mut full = EnvConfig::default();
    full.physics.skip_idle = false;
    let mut idle_steps = 0;
    for (i, scene) in scenes().iter().enumerate() {
        let acts = actions(i as u64, 150);
        let fast = trajectory(scene, &acts);
        assert_eq!(
            fast,
            trajectory_with(full.clone(), scene, &acts),
            "scene {i}"
        );
        idle_steps += fast.windows(2).filter(|w| w[0][4..] == w[1][4..]).count();
    }
    assert!(
        idle_steps > 50,
        "only {idle_steps} steps moved nothing but the tool"
    );
}

#[test]
fn state_digest_sees_every_field() {
    // Guard for the digest test: a change in any number of the state changes the digest.
    let s = generate::train_scene(1, &GenConfig::default()).initial_state();
    let mut base = Digest::new();
    base.state(&s);
    let mut t = s.clone();
    t.obstacles[1].yaw = 1e-7;
    let mut other = Digest::new();
    other.state(&t);
    assert_ne!(base.0, other.0);
}
