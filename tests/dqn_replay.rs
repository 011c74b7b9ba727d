//! Contract of the replay buffer (paper Sec. IV-D.1, `rearrange::dqn::replay`): compact states
//! convert back to bit-identical `SimState`s; the ring displaces the oldest experience first;
//! the success count is exact after any sequence of stores; the storing rule matches its
//! definition and is applied per experience; minibatches come only from written slots and are
//! uniform; a full 200,000-experience buffer fits in 64 MB; the binary form round-trips exactly
//! and rejects corrupt input.

use glam::Vec2;
use proptest::prelude::*;
use proptest::test_runner::FileFailurePersistence;
use rearrange::dqn::TrainConfig;
use rearrange::dqn::replay::{CompactState, Experience, ReplayBuffer, ReplayError, StoringRule};
use rearrange::dqn::seeds::{Stream, stream};
use rearrange::sim::{Action, Geometry, Pose, SimState};
use std::collections::VecDeque;

use crate::state_common;
use state_common::{any_f32, state_bits, states};

fn state(tool: f32, n_obstacles: usize) -> SimState {
    SimState {
        geometry: Geometry::default(),
        tool: Vec2::new(tool, 1.0),
        object: Pose {
            pos: Vec2::new(20.0, 10.0),
            yaw: 0.25,
        },
        target: Vec2::new(30.0, 25.0),
        obstacles: (0..n_obstacles)
            .map(|i| Pose::at(10.0 + 5.0 * i as f32, 18.0))
            .collect(),
        distractor: None,
    }
}

/// An experience tagged by its reward, so tests can tell experiences apart.
fn tagged(tag: f32) -> Experience {
    Experience::new(
        &state(tag, 2),
        Action::FORWARD,
        tag,
        &state(tag + 1.0, 2),
        false,
    )
    .unwrap()
}

const STORE_ALL: StoringRule = StoringRule {
    buffer_control: false,
    low_ratio: 0.3,
    high_ratio: 0.7,
    minority_keep: 0.25,
};

fn any_state() -> impl Strategy<Value = SimState> {
    states(any_f32)
}

fn persistence(name: &'static str) -> Option<Box<dyn proptest::test_runner::FailurePersistence>> {
    Some(Box::new(FileFailurePersistence::Direct(name)))
}

proptest! {
    #![proptest_config(ProptestConfig {
        cases: 256,
        failure_persistence: persistence("tests/proptest-regressions/dqn_replay.txt"),
        ..ProptestConfig::default()
    })]

    #[test]
    fn compact_states_convert_back_bit_identically(s in any_state(), t in any_state()) {
        let c = CompactState::from_state(&s).unwrap();
        prop_assert_eq!(state_bits(&c.to_state(s.geometry)), state_bits(&s));
        // Through a buffer and its binary form as well.
        let e = Experience::new(&s, Action::LEFT, f32::from_bits(0x7fc0_1234), &t, true).unwrap();
        let mut buffer = ReplayBuffer::new(4).unwrap();
        buffer.store_episode(&[e], s.geometry, true, &STORE_ALL, &mut stream(0, Stream::ReplayStore)).unwrap();
        let mut bytes = Vec::new();
        buffer.write_to(&mut bytes).unwrap();
        let back = ReplayBuffer::read_from(&mut bytes.as_slice()).unwrap();
        let (x, x_next) = back.states(0);
        prop_assert_eq!(state_bits(&x), state_bits(&s));
        prop_assert_eq!(state_bits(&x_next), state_bits(&t));
        prop_assert_eq!(back.get(0).reward.to_bits(), 0x7fc0_1234);
        prop_assert_eq!(back.get(0).action, Action::LEFT);
        prop_assert!(back.get(0).terminal && back.get(0).success);
    }

    /// Against a reference model (a deque of at most `capacity` items, storing everything):
    /// contents in age order, length and success count after every episode.
    #[test]
    fn ring_and_success_count_match_a_reference_model(
        capacity in 1usize..40,
        episodes in prop::collection::vec((0usize..15, any::<bool>()), 0..40),
    ) {
        let mut buffer = ReplayBuffer::new(capacity).unwrap();
        let mut model: VecDeque<(f32, bool)> = VecDeque::new();
        let mut rng = stream(1, Stream::ReplayStore);
        let mut tag = 0.0;
        for (len, success) in episodes {
            let episode: Vec<Experience> = (0..len).map(|i| tagged(tag + i as f32)).collect();
            let stored = buffer.store_episode(&episode, Geometry::default(), success, &STORE_ALL, &mut rng).unwrap();
            prop_assert_eq!(stored, len);
            for i in 0..len {
                if model.len() == capacity {
                    model.pop_front();
                }
                model.push_back((tag + i as f32, success));
            }
            tag += len as f32;
            prop_assert_eq!(buffer.len(), model.len());
            let successes = model.iter().filter(|(_, s)| *s).count();
            prop_assert_eq!(buffer.successes(), successes);
            let mut held: Vec<(f32, bool)> = (0..buffer.len()).map(|i| (buffer.get(i).reward, buffer.get(i).success)).collect();
            held.sort_by(|a, b| a.0.total_cmp(&b.0));
            prop_assert_eq!(held, model.iter().copied().collect::<Vec<_>>());
            let ratio = if model.is_empty() { 0.0 } else { successes as f64 / model.len() as f64 };
            prop_assert_eq!(buffer.success_ratio(), ratio);
        }
    }
}

#[test]
fn oldest_experience_is_displaced_first() {
    let mut buffer = ReplayBuffer::new(5).unwrap();
    let mut rng = stream(2, Stream::ReplayStore);
    let episode: Vec<Experience> = (0..12).map(|i| tagged(i as f32)).collect();
    buffer
        .store_episode(
            &episode[..3],
            Geometry::default(),
            false,
            &STORE_ALL,
            &mut rng,
        )
        .unwrap();
    let tags = |b: &ReplayBuffer| (0..b.len()).map(|i| b.get(i).reward).collect::<Vec<_>>();
    assert_eq!(tags(&buffer), [0.0, 1.0, 2.0]);
    buffer
        .store_episode(
            &episode[3..7],
            Geometry::default(),
            true,
            &STORE_ALL,
            &mut rng,
        )
        .unwrap();
    // Slots 0 and 1 (tags 0, 1, the oldest) were overwritten by tags 5 and 6.
    assert_eq!(tags(&buffer), [5.0, 6.0, 2.0, 3.0, 4.0]);
    assert_eq!(buffer.successes(), 4);
    buffer
        .store_episode(
            &episode[7..8],
            Geometry::default(),
            false,
            &STORE_ALL,
            &mut rng,
        )
        .unwrap();
    assert_eq!(tags(&buffer), [5.0, 6.0, 7.0, 3.0, 4.0]);
    assert_eq!(buffer.successes(), 4);
    assert_eq!(buffer.stored_total(), 8);
}

#[test]
fn storing_rule_matches_its_definition() {
    let rule = StoringRule::from_config(&TrainConfig::default());
    assert_eq!(
        rule,
        StoringRule {
            buffer_control: true,
            low_ratio: 0.3,
            high_ratio: 0.7,
            minority_keep: 0.25
        }
    );
    // (success?, ratio) → probability, boundaries included: the band [0.3, 0.7] keeps all.
    let cases = [
        (true, 0.0, 1.0),
        (false, 0.0, 0.25),
        (true, 0.299, 1.0),
        (false, 0.299, 0.25),
        (true, 0.3, 1.0),
        (false, 0.3, 1.0),
        (true, 0.5, 1.0),
        (false, 0.5, 1.0),
        (true, 0.7, 1.0),
        (false, 0.7, 1.0),
        (true, 0.701, 0.25),
        (false, 0.701, 1.0),
        (true, 1.0, 0.25),
        (false, 1.0, 1.0),
    ];
    for (success, ratio, p) in cases {
        assert_eq!(
            rule.probability(success, ratio),
            p,
            "success {success}, ratio {ratio}"
        );
    }
    let ablation = TrainConfig {
        buffer_control: false,
        ..TrainConfig::default()
    };
    let all = StoringRule::from_config(&ablation);
    for (success, ratio, _) in cases {
        assert_eq!(all.probability(success, ratio), 1.0);
    }
}

/// With the ratio below 30 % (only failures so far), each failure experience is kept with
/// probability 0.25, independently; success experiences are all kept, and the ratio used is
/// the one before the episode.
#[test]
fn storing_rule_is_applied_per_experience() {
    let rule = StoringRule::from_config(&TrainConfig::default());
    let mut buffer = ReplayBuffer::new(100_000).unwrap();
    let mut rng = stream(3, Stream::ReplayStore);
    let episode: Vec<Experience> = (0..100).map(|i| tagged(i as f32)).collect();
    let mut stored = 0;
    for _ in 0..400 {
        stored += buffer
            .store_episode(&episode, Geometry::default(), false, &rule, &mut rng)
            .unwrap();
    }
    let n: f64 = 40_000.0;
    let tol = 5.0 * (0.25 * 0.75 / n).sqrt();
    assert!(
        (stored as f64 / n - 0.25).abs() < tol,
        "{stored} of 40000 stored"
    );
    let before = buffer.len();
    let kept = buffer
        .store_episode(&episode, Geometry::default(), true, &rule, &mut rng)
        .unwrap();
    assert_eq!(kept, 100);
    assert_eq!(buffer.len(), before + 100);
    assert_eq!(buffer.successes(), 100);
}

#[test]
fn partially_stored_episodes_exist() {
    let rule = StoringRule::from_config(&TrainConfig::default());
    let mut buffer = ReplayBuffer::new(10_000).unwrap();
    let mut rng = stream(4, Stream::ReplayStore);
    let episode: Vec<Experience> = (0..20).map(|i| tagged(i as f32)).collect();
    let counts: Vec<usize> = (0..20)
        .map(|_| {
            buffer
                .store_episode(&episode, Geometry::default(), false, &rule, &mut rng)
                .unwrap()
        })
        .collect();
    assert!(counts.iter().any(|&c| c > 0 && c < 20), "{counts:?}");
}

/// Ours, `replay.failure_share`: the buffer's terminal failures (terminal and not success) are
/// counted exactly through wrap-around; a minibatch's last `failures` draws come from them
/// only, uniformly; with none asked for it is `sample_indices` draw for draw; a buffer read
/// back from its binary form draws the same minibatches.
#[test]
fn minibatches_draw_their_failure_share_from_the_terminal_failures() {
    use rand_core::Rng;
    let mut buffer = ReplayBuffer::new(50).unwrap();
    let mut rng = stream(3, Stream::ReplayStore);
    let mut tag = 0.0;
    for round in 0..40u32 {
        let len = 1 + (rng.next_u32() % 9) as usize;
        let success = rng.next_u32().is_multiple_of(3);
        let mut episode: Vec<Experience> = (0..len).map(|i| tagged(tag + i as f32)).collect();
        // The episode's end is terminal (a collision or a success); every fifth also ends an
        // earlier experience (as n-step returns mark the last n).
        episode[len - 1].terminal = true;
        if round.is_multiple_of(5) {
            episode[0].terminal = true;
        }
        tag += len as f32;
        buffer
            .store_episode(&episode, Geometry::default(), success, &STORE_ALL, &mut rng)
            .unwrap();
        let want: Vec<usize> = (0..buffer.len())
            .filter(|&i| buffer.get(i).terminal && !buffer.get(i).success)
            .collect();
        assert_eq!(buffer.terminal_failures(), want.len(), "round {round}");
    }
    let failures: Vec<usize> = (0..buffer.len())
        .filter(|&i| buffer.get(i).is_terminal_failure())
        .collect();
    assert!(failures.len() >= 3, "{failures:?}");
    let mut counts = vec![0u32; buffer.len()];
    let (mut idx, mut plain) = (Vec::new(), Vec::new());
    for k in 0..3000u64 {
        buffer
            .sample_indices_with_failures(8, 3, &mut stream(k, Stream::ReplaySample), &mut idx)
            .unwrap();
        assert_eq!(idx.len(), 8);
        for &i in &idx[5..] {
            assert!(failures.contains(&i), "slot {i} is not a terminal failure");
            counts[i] += 1;
        }
        // Nothing asked for: the uniform draws, bit for bit.
        buffer
            .sample_indices_with_failures(8, 0, &mut stream(k, Stream::ReplaySample), &mut idx)
            .unwrap();
        buffer
            .sample_indices(8, &mut stream(k, Stream::ReplaySample), &mut plain)
            .unwrap();
        assert_eq!(idx, plain);
    }
    let (n, p) = (9000.0, 1.0 / failures.len() as f64);
    for &i in &failures {
        let c = f64::from(counts[i]);
        assert!(
            (c / n - p).abs() < 5.0 * (p * (1.0 - p) / n).sqrt(),
            "{counts:?}"
        );
    }
    let mut bytes = Vec::new();
    buffer.write_to(&mut bytes).unwrap();
    let back = ReplayBuffer::read_from(&mut bytes.as_slice()).unwrap();
    assert_eq!(back.terminal_failures(), failures.len());
    let (mut a, mut b) = (Vec::new(), Vec::new());
    for k in 0..50u64 {
        buffer
            .sample_indices_with_failures(32, 8, &mut stream(k, Stream::ReplaySample), &mut a)
            .unwrap();
        back.sample_indices_with_failures(32, 8, &mut stream(k, Stream::ReplaySample), &mut b)
            .unwrap();
        assert_eq!(a, b);
    }
    // A buffer without terminal failures draws them uniformly instead.
    let mut none = ReplayBuffer::new(10).unwrap();
    let episode: Vec<Experience> = (0..4).map(|i| tagged(i as f32)).collect();
    none.store_episode(&episode, Geometry::default(), false, &STORE_ALL, &mut rng)
        .unwrap();
    none.sample_indices_with_failures(6, 6, &mut stream(1, Stream::ReplaySample), &mut a)
        .unwrap();
    assert!(a.len() == 6 && a.iter().all(|&i| i < 4), "{a:?}");
}

#[test]
fn minibatches_come_only_from_written_slots_and_are_uniform() {
    let mut buffer = ReplayBuffer::new(1000).unwrap();
    let mut rng = stream(5, Stream::ReplaySample);
    assert!(matches!(
        buffer.sample_indices(32, &mut rng, &mut Vec::new()),
        Err(ReplayError::Empty)
    ));
    assert!(matches!(
        buffer.sample(32, &mut rng),
        Err(ReplayError::Empty)
    ));
    let episode: Vec<Experience> = (0..7).map(|i| tagged(i as f32)).collect();
    buffer
        .store_episode(&episode, Geometry::default(), false, &STORE_ALL, &mut rng)
        .unwrap();
    let mut counts = [0u32; 7];
    let mut idx = Vec::new();
    for _ in 0..2000 {
        buffer.sample_indices(32, &mut rng, &mut idx).unwrap();
        assert_eq!(idx.len(), 32);
        for &i in &idx {
            assert!(i < 7, "unwritten slot {i}");
            counts[i] += 1;
        }
    }
    let n = 64_000.0;
    let p = 1.0 / 7.0;
    for c in counts {
        assert!(
            (f64::from(c) / n - p).abs() < 5.0 * (p * (1.0 - p) / n).sqrt(),
            "{counts:?}"
        );
    }
    for e in buffer.sample(5, &mut rng).unwrap() {
        assert!(e.reward < 7.0);
    }
    // The same seed gives the same minibatch.
    let (mut a, mut b) = (Vec::new(), Vec::new());
    buffer
        .sample_indices(32, &mut stream(9, Stream::ReplaySample), &mut a)
        .unwrap();
    buffer
        .sample_indices(32, &mut stream(9, Stream::ReplaySample), &mut b)
        .unwrap();
    assert_eq!(a, b);
}

#[test]
fn full_buffer_of_200k_fits_in_64_mb() {
    // 196 since experiences record their n-step horizon (issue 43).
    assert_eq!(std::mem::size_of::<Experience>(), 196);
    let config = TrainConfig::default();
    let capacity = config.replay.capacity as usize;
    assert_eq!(capacity, 200_000);
    let mut buffer = ReplayBuffer::new(capacity).unwrap();
    let mut rng = stream(6, Stream::ReplayStore);
    let episode: Vec<Experience> = (0..1000).map(|i| tagged(i as f32)).collect();
    for k in 0..201 {
        buffer
            .store_episode(
                &episode,
                Geometry::default(),
                k % 2 == 0,
                &STORE_ALL,
                &mut rng,
            )
            .unwrap();
    }
    assert_eq!(buffer.len(), capacity);
    let bytes = buffer.heap_bytes();
    eprintln!("full buffer: {bytes} bytes in memory");
    assert!(bytes <= 64_000_000, "{bytes} bytes");
    let mut file = Vec::new();
    buffer.write_to(&mut file).unwrap();
    eprintln!("full buffer: {} bytes serialised", file.len());
    assert_eq!(file.len(), 73 + 187 * capacity);
    assert!(file.len() <= 64_000_000);
}

#[test]
fn binary_form_round_trips_after_wrapping() {
    let mut buffer = ReplayBuffer::new(10).unwrap();
    let mut rng = stream(7, Stream::ReplayStore);
    // Every third experience is a demonstration: the flag survives the round trip.
    let episode: Vec<Experience> = (0..13)
        .map(|i| Experience {
            demo: i % 3 == 0,
            ..tagged(i as f32)
        })
        .collect();
    buffer
        .store_episode(&episode, Geometry::default(), true, &STORE_ALL, &mut rng)
        .unwrap();
    let mut bytes = Vec::new();
    buffer.write_to(&mut bytes).unwrap();
    let mut back = ReplayBuffer::read_from(&mut bytes.as_slice()).unwrap();
    assert_eq!(back, buffer);
    let demos = (0..back.len()).filter(|&i| back.get(i).demo).count();
    assert!(demos > 0 && demos < back.len(), "{demos} demonstrations");
    // Continuing after the restore displaces the same slots as continuing without it.
    let more: Vec<Experience> = (13..17).map(|i| tagged(i as f32)).collect();
    buffer
        .store_episode(&more, Geometry::default(), false, &STORE_ALL, &mut rng)
        .unwrap();
    back.store_episode(&more, Geometry::default(), false, &STORE_ALL, &mut rng)
        .unwrap();
    assert_eq!(back, buffer);
    // Through a file, written atomically.
    let path = std::env::temp_dir().join(format!("rearrange-replay-{}.bin", std::process::id()));
    buffer.save(&path).unwrap();
    assert_eq!(ReplayBuffer::load(&path).unwrap(), buffer);
    std::fs::remove_file(&path).unwrap();
    assert!(matches!(ReplayBuffer::load(&path), Err(ReplayError::Io(_))));
    // An empty buffer round-trips too.
    let empty = ReplayBuffer::new(3).unwrap();
    let mut bytes = Vec::new();
    empty.write_to(&mut bytes).unwrap();
    assert_eq!(
        ReplayBuffer::read_from(&mut bytes.as_slice()).unwrap(),
        empty
    );
}

#[test]
fn corrupt_binary_forms_are_rejected() {
    let mut buffer = ReplayBuffer::new(4).unwrap();
    let episode: Vec<Experience> = (0..3).map(|i| tagged(i as f32)).collect();
    buffer
        .store_episode(
            &episode,
            Geometry::default(),
            true,
            &STORE_ALL,
            &mut stream(8, Stream::ReplayStore),
        )
        .unwrap();
    let mut good = Vec::new();
    buffer.write_to(&mut good).unwrap();
    let rec = |i: usize| 73 + 187 * i;
    let mut cases: Vec<(&str, Vec<u8>)> = Vec::new();
    let mut bad = good.clone();
    bad[0] = b'X';
    cases.push(("magic", bad));
    cases.push(("truncated", good[..good.len() - 1].to_vec()));
    cases.push(("header only", good[..40].to_vec()));
    let mut bad = good.clone();
    bad.push(0);
    cases.push(("trailing byte", bad));
    let mut bad = good.clone();
    bad[rec(1) + 88] = 5; // obstacle count of record 1's state
    cases.push(("obstacle count", bad));
    let mut bad = good.clone();
    bad[rec(2) + 184] = 9; // action of record 2
    cases.push(("action", bad));
    let mut bad = good.clone();
    bad[rec(0) + 186] = 0; // success flag of record 0: the header's count no longer matches
    cases.push(("success count", bad));
    let mut bad = good.clone();
    bad[rec(0) + 185] = 2; // terminal flag
    cases.push(("flag byte", bad));
    let mut bad = good.clone();
    bad[rec(0) + 186] = 5; // success/demonstration flags: only bits 0 and 1 are defined
    cases.push(("flags byte", bad));
    let mut bad = good.clone();
    bad[20..28].copy_from_slice(&9u64.to_le_bytes()); // len > capacity
    cases.push(("length", bad));
    for (what, bytes) in cases {
        match ReplayBuffer::read_from(&mut bytes.as_slice()) {
            Err(ReplayError::Corrupt(msg)) => eprintln!("{what}: {msg}"),
            other => panic!("{what}: expected a corrupt-data error, got {other:?}"),
        }
    }
}

#[test]
fn too_many_obstacles_and_geometry_mismatch_are_errors() {
    assert!(matches!(
        Experience::new(&state(1.0, 5), Action::RIGHT, 0.0, &state(2.0, 2), false),
        Err(ReplayError::TooManyObstacles(5))
    ));
    assert!(ReplayBuffer::new(0).is_err());
    let mut buffer = ReplayBuffer::new(4).unwrap();
    let mut rng = stream(9, Stream::ReplayStore);
    buffer
        .store_episode(
            &[tagged(0.0)],
            Geometry::default(),
            false,
            &STORE_ALL,
            &mut rng,
        )
        .unwrap();
    let other = Geometry {
        tool_radius: 1.5,
        ..Geometry::default()
    };
    assert!(matches!(
        buffer.store_episode(&[tagged(1.0)], other, false, &STORE_ALL, &mut rng),
        Err(ReplayError::GeometryMismatch { .. })
    ));
    assert_eq!(buffer.len(), 1);
    assert_eq!(buffer.geometry(), Some(Geometry::default()));
}

/// The storing rule's effect: if 10 % of the episodes succeed, storing everything gives a
/// buffer with about 10 % success experiences; with the rule (failures kept with 0.25 while
/// the ratio is under 30 %) the ratio is held at the band's lower edge instead.
#[test]
fn storing_rule_holds_the_ratio_at_the_band_edge() {
    let run = |rule: &StoringRule| {
        let mut buffer = ReplayBuffer::new(20_000).unwrap();
        let mut coin = stream(10, Stream::ExploitCoin);
        let mut rng = stream(10, Stream::ReplayStore);
        let episode: Vec<Experience> = (0..50).map(|i| tagged(i as f32)).collect();
        let mut ratios = Vec::new();
        for k in 0..6000 {
            let success = rand::RngExt::random_bool(&mut coin, 0.1);
            buffer
                .store_episode(&episode, Geometry::default(), success, rule, &mut rng)
                .unwrap();
            if k >= 4000 {
                ratios.push(buffer.success_ratio());
            }
        }
        ratios.iter().sum::<f64>() / ratios.len() as f64
    };
    let controlled = run(&StoringRule::from_config(&TrainConfig::default()));
    let uncontrolled = run(&STORE_ALL);
    eprintln!("mean success ratio: controlled {controlled:.3}, store-all {uncontrolled:.3}");
    assert!((uncontrolled - 0.1).abs() < 0.03, "{uncontrolled}");
    assert!((controlled - 0.3).abs() < 0.02, "{controlled}");
}
