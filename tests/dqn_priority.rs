//! Prioritized experience replay's pieces (ours, `replay.priority_exponent`, issue 43;
//! `rearrange::dqn::priority`): the sum tree finds the slot whose cumulative range holds `u`
//! (against a linear scan, on random priorities); it is a pure function of its leaves, whatever
//! the order they were set in; minibatches draw slots in proportion to their priorities and
//! report each one's probability; the importance-sampling weights and the new priorities
//! match hand-computed values; the priorities survive writing and reading, and a file for
//! another buffer is refused; the weighted TD loss is the unweighted one, bit for bit, with
//! weights of 1, and scales each transition's gradient by its weight.

use proptest::prelude::*;
use rand::SeedableRng;
use rand_pcg::Pcg64;
use rearrange::dqn::priority::{Priorities, importance_weights, priority_of};
use rearrange::dqn::{TdLoss, td_loss, td_loss_weighted};

use crate::bits;

/// The slot a linear scan finds for `u`: the first whose running sum exceeds it.
fn scan(p: &[f64], u: f64) -> usize {
    let mut acc = 0.0;
    for (i, &v) in p.iter().enumerate() {
        acc += v;
        if u < acc {
            return i;
        }
    }
    p.len() - 1
}

fn tree_of(capacity: usize, p: &[f64]) -> Priorities {
    let mut t = Priorities::new(capacity, 0);
    for (i, &v) in p.iter().enumerate() {
        t.set(i, v);
    }
    t
}

proptest! {
    #[test]
    fn the_tree_finds_the_slot_a_linear_scan_finds(
        p in prop::collection::vec(0.01f64..10.0, 1..200),
        extra in 0usize..100,
        fracs in prop::collection::vec(0.0f64..1.0, 20),
    ) {
        let t = tree_of(p.len() + extra, &p);
        let total: f64 = p.iter().sum();
        prop_assert!((t.total() - total).abs() <= 1e-9 * total);
        for f in fracs {
            // Away from the boundaries, where the tree's and the scan's sums may round apart.
            let u = f * t.total();
            let i = t.find(u);
            let lo: f64 = p[..i].iter().sum();
            let near_edge = (u - lo).abs() < 1e-9 * total || (u - lo - p[i]).abs() < 1e-9 * total;
            if !near_edge {
                prop_assert_eq!(i, scan(&p, u));
            }
        }
        // Past the total (rounding), the last slot held, never an empty one.
        prop_assert_eq!(t.find(t.total() * 1.5), p.len() - 1);
    }

    #[test]
    fn the_tree_is_a_function_of_its_leaves(
        p in prop::collection::vec(0.01f64..10.0, 1..100),
        order_seed in any::<u64>(),
    ) {
        // Set in order, then again in a shuffled order over a tree that held other values.
        let a = tree_of(128, &p);
        let mut b = tree_of(128, &vec![3.0; p.len()]);
        let mut idx: Vec<usize> = (0..p.len()).collect();
        let mut s = order_seed;
        for i in (1..idx.len()).rev() {
            s = s.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            idx.swap(i, (s >> 33) as usize % (i + 1));
        }
        for &i in &idx {
            b.set(i, p[i]);
        }
        prop_assert_eq!(a.total().to_bits(), b.total().to_bits());
        for i in 0..p.len() {
            prop_assert_eq!(a.get(i).to_bits(), b.get(i).to_bits());
        }
    }
}

#[test]
fn minibatches_draw_slots_in_proportion_to_their_priorities() {
    let p = [1.0, 2.0, 3.0, 4.0, 0.5, 0.5];
    let total: f64 = p.iter().sum();
    let t = tree_of(8, &p);
    let mut rng = Pcg64::seed_from_u64(3);
    let (mut idx, mut prob) = (Vec::new(), Vec::new());
    let mut counts = [0usize; 6];
    let draws = 20_000;
    for _ in 0..draws / 32 {
        t.sample(32, &mut rng, &mut idx, &mut prob);
        assert_eq!(idx.len(), 32);
        for (&i, &q) in idx.iter().zip(&prob) {
            assert_eq!(q, p[i] / total);
            counts[i] += 1;
        }
        // Stratified: draw j comes from the j-th 32nd of the total, so the slots are in order.
        assert!(idx.windows(2).all(|w| w[0] <= w[1]), "{idx:?}");
    }
    let n = (draws / 32 * 32) as f64;
    for (i, &c) in counts.iter().enumerate() {
        let want = n * p[i] / total;
        // Stratified draws are closer to their expectation than independent ones (sd ~ 35).
        assert!(
            (c as f64 - want).abs() < 0.03 * n,
            "slot {i}: {c} against {want}"
        );
    }
}

#[test]
fn new_experiences_take_the_largest_priority_so_far() {
    let mut t = Priorities::new(10, 3);
    assert_eq!((t.len(), t.total(), t.max()), (3, 3.0, 1.0));
    t.set(1, 2.5);
    t.set(2, 0.25);
    t.set_new(3);
    assert_eq!((t.len(), t.get(3), t.max()), (4, 2.5, 2.5));
    assert_eq!(t.total(), 1.0 + 2.5 + 0.25 + 2.5);
}

#[test]
fn importance_weights_and_priorities_are_the_formulas() {
    // Two slots of four drawn with P = 0.1 and 0.4: (4·P)^-0.5 = 1.581…, 0.790…; over the max.
    let mut w = Vec::new();
    importance_weights(&[0.1, 0.4, 0.1], 4, 0.5, &mut w);
    let raw = [0.4f64.powf(-0.5), 1.6f64.powf(-0.5), 0.4f64.powf(-0.5)];
    let want: Vec<f32> = raw.iter().map(|r| (r / raw[0]) as f32).collect();
    for (a, b) in w.iter().zip(&want) {
        assert!((a - b).abs() < 1e-6, "{w:?} against {want:?}");
    }
    assert_eq!(w[0], 1.0);
    // β = 0: no correction.
    importance_weights(&[0.1, 0.4], 4, 0.0, &mut w);
    assert_eq!(w, [1.0, 1.0]);
    assert!((priority_of(-0.5, 0.01, 0.6) - 0.51f64.powf(0.6)).abs() < 1e-12);
    assert_eq!(priority_of(0.0, 0.01, 1.0), 0.01);
}

#[test]
fn priorities_survive_writing_and_reading_and_refuse_another_buffer() {
    let mut t = Priorities::new(50, 7);
    t.set(2, 4.0);
    t.set(5, 0.125);
    t.set_new(7);
    let mut bytes = Vec::new();
    t.write_to(&mut bytes).unwrap();
    let back = Priorities::read_from(&mut bytes.as_slice(), 50).unwrap();
    assert_eq!(back, t);
    let e = Priorities::read_from(&mut bytes.as_slice(), 6).unwrap_err();
    assert!(
        e.contains("8 priorities") && e.contains("of 6 slots"),
        "{e}"
    );
    let e = Priorities::read_from(&mut &bytes[..bytes.len() - 3], 50).unwrap_err();
    assert!(e.contains("truncated"), "{e}");
}

#[test]
fn the_weighted_td_loss_is_the_plain_one_with_unit_weights_and_scales_each_gradient() {
    let q = [0.5f32, 1.25, -0.75, 2.0, 0.1, 0.3, 3.0, -1.5];
    let (na, actions, y) = (2, [1usize, 0, 1, 0], [0.25f32, 0.5, 2.5, 0.0]);
    for kind in [TdLoss::Squared, TdLoss::Huber] {
        let mut plain = vec![0.0; 8];
        let l0 = td_loss(&q, na, &actions, &y, kind, &mut plain);
        let (mut ones, mut errors) = (vec![0.0; 8], Vec::new());
        let l1 = td_loss_weighted(
            &q,
            na,
            &actions,
            &y,
            kind,
            &[1.0; 4],
            &mut ones,
            Some(&mut errors),
        );
        assert_eq!(l0.to_bits(), l1.to_bits());
        assert_eq!(bits(&plain), bits(&ones));
        let d: Vec<f32> = (0..4).map(|i| q[i * na + actions[i]] - y[i]).collect();
        assert_eq!(errors, d);
        let w = [0.5f32, 1.0, 0.25, 2.0];
        let mut weighted = vec![0.0; 8];
        td_loss_weighted(&q, na, &actions, &y, kind, &w, &mut weighted, None);
        for i in 0..4 {
            let j = i * na + actions[i];
            assert!((weighted[j] - w[i] * plain[j]).abs() <= 1e-7 * plain[j].abs().max(1.0));
            assert_eq!(weighted[i * na + 1 - actions[i]], 0.0);
        }
    }
}
