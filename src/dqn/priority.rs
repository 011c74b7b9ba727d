//! Prioritized experience replay (ours, beyond the paper, issue 43; Schaul et al., ICLR 2016,
//! the proportional variant): `replay.priority_exponent` and the fields beside it.
//!
//! Each slot `i` of the replay buffer has a priority `p_i > 0`, and a minibatch draws slot `i`
//! with probability `P(i) = p_i / Σ_j p_j`. A new experience gets the largest priority seen so
//! far (so it is drawn at least once soon); after a minibatch step each drawn slot's priority
//! becomes `(|δ_i| + ε)^α`, `δ_i` its TD error in that step (the relabelled one when hindsight
//! relabelling changed its target, so a slot's priority is that of its last draw, whichever
//! target it had). The step weighs each experience's loss by the importance-sampling weight
//! `w_i = (N·P(i))^(−β) / max_j w_j` (`N` the experiences held, the max over the minibatch),
//! which undoes the bias of the non-uniform draws as `β` rises to 1.
//!
//! **Order.** The priorities are the leaves of a sum tree (`f64`) whose every inner node is the
//! sum of its two children, recomputed from them whenever a leaf below changes, so the tree is
//! a pure function of its leaves whatever the history of updates, and a saved run's leaves
//! restore it exactly. A minibatch of `n` is stratified: draw `j` takes `u = (j + U_j)·T/n`
//! (`T` the total, `U_j` uniform in [0, 1) from the minibatch stream) and descends the tree
//! to the leaf whose cumulative range holds `u`. The powers are `libm`'s pure-Rust `pow`, the
//! same bits on every CPU (the platform's `powf` may pick FMA code by the instruction set).

use rand::{Rng, RngExt};
use std::io::{self, Read, Write};

/// The priorities of a replay buffer's slots, as the leaves of a sum tree.
#[derive(Clone, Debug, PartialEq)]
pub struct Priorities {
    /// Leaves: a power of two at least the buffer's capacity.
    size: usize,
    /// `tree[1]` is the root, `tree[size + i]` leaf `i`; `tree[0]` is unused.
    tree: Vec<f64>,
    /// Slots that hold an experience (`0..len`); the others have priority 0 and are never drawn.
    len: usize,
    /// The largest priority given so far (that of a new experience).
    max: f64,
}

impl Priorities {
    /// Priorities for a buffer of `capacity` slots whose first `len` hold experiences, each
    /// with priority 1 (the initial largest).
    pub fn new(capacity: usize, len: usize) -> Self {
        Self::from_leaves(capacity, &vec![1.0; len], 1.0)
    }

    /// Priorities for a buffer of `capacity` slots whose first `leaves.len()` hold experiences
    /// with these priorities, `max` the largest given so far; every inner node is the sum of its
    /// children, as [`Priorities::set`] keeps it.
    fn from_leaves(capacity: usize, leaves: &[f64], max: f64) -> Self {
        assert!(leaves.len() <= capacity && capacity > 0);
        let size = capacity.next_power_of_two();
        let mut tree = vec![0.0; 2 * size];
        tree[size..size + leaves.len()].copy_from_slice(leaves);
        for node in (1..size).rev() {
            tree[node] = tree[2 * node] + tree[2 * node + 1];
        }
        Priorities {
            size,
            tree,
            len: leaves.len(),
            max,
        }
    }

    /// Slots holding an experience.
    pub fn len(&self) -> usize {
        self.len
    }

    /// No slot holds an experience.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// Slot `i`'s priority (0 for an empty slot).
    pub fn get(&self, i: usize) -> f64 {
        self.tree[self.size + i]
    }

    /// The sum of the priorities.
    pub fn total(&self) -> f64 {
        self.tree[1]
    }

    /// The largest priority given so far.
    pub fn max(&self) -> f64 {
        self.max
    }

    /// Sets slot `i`'s priority to `p` (positive, finite) and the inner nodes above it.
    pub fn set(&mut self, i: usize, p: f64) {
        assert!(p > 0.0 && p.is_finite(), "priority {p}");
        assert!(i < self.size, "slot {i} of {}", self.size);
        let mut node = self.size + i;
        self.tree[node] = p;
        while node > 1 {
            node /= 2;
            self.tree[node] = self.tree[2 * node] + self.tree[2 * node + 1];
        }
        self.len = self.len.max(i + 1);
        self.max = self.max.max(p);
    }

    /// A newly written slot: the largest priority so far.
    pub fn set_new(&mut self, i: usize) {
        self.set(i, self.max);
    }

    /// The slot whose cumulative range `[Σ_{j<i} p_j, Σ_{j≤i} p_j)` holds `u`, for
    /// `0 ≤ u < total` (a `u` at or past the total, by rounding, gives the last slot held).
    pub fn find(&self, mut u: f64) -> usize {
        let mut node = 1;
        while node < self.size {
            let left = 2 * node;
            if u < self.tree[left] {
                node = left;
            } else {
                u -= self.tree[left];
                node = left + 1;
            }
        }
        (node - self.size).min(self.len - 1)
    }

    /// Fills `out` with `n` slots drawn by priority, stratified (module docs), and `prob` with
    /// each one's `P(i)`. One `f64` from `rng` per draw.
    pub fn sample<R: Rng + ?Sized>(
        &self,
        n: usize,
        rng: &mut R,
        out: &mut Vec<usize>,
        prob: &mut Vec<f64>,
    ) {
        assert!(!self.is_empty(), "drawing from no experience");
        let total = self.total();
        out.clear();
        prob.clear();
        for j in 0..n {
            let u = (j as f64 + rng.random::<f64>()) * total / n as f64;
            let i = self.find(u);
            out.push(i);
            prob.push(self.get(i) / total);
        }
    }

    /// Writes the priorities of the slots held and the largest so far (little-endian).
    pub fn write_to<W: Write + ?Sized>(&self, w: &mut W) -> io::Result<()> {
        w.write_all(&(self.len as u64).to_le_bytes())?;
        w.write_all(&self.max.to_le_bytes())?;
        for i in 0..self.len {
            w.write_all(&self.get(i).to_le_bytes())?;
        }
        Ok(())
    }

    /// Reads what [`Priorities::write_to`] wrote, for a buffer of `capacity` slots; `Err`
    /// names what does not fit.
    pub fn read_from<R: Read + ?Sized>(r: &mut R, capacity: usize) -> Result<Self, String> {
        let mut b = [0u8; 8];
        let mut next = |r: &mut R| -> Result<[u8; 8], String> {
            r.read_exact(&mut b)
                .map_err(|_| "truncated priorities".to_string())?;
            Ok(b)
        };
        let len = u64::from_le_bytes(next(r)?);
        if len > capacity as u64 {
            return Err(format!(
                "{len} priorities for a replay buffer of {capacity} slots"
            ));
        }
        let max = f64::from_le_bytes(next(r)?);
        let mut leaves = Vec::with_capacity(len as usize);
        for i in 0..len as usize {
            let v = f64::from_le_bytes(next(r)?);
            if !(v > 0.0 && v.is_finite() && v <= max) {
                return Err(format!("priority {v} of slot {i} (largest {max})"));
            }
            leaves.push(v);
        }
        Ok(Priorities::from_leaves(capacity, &leaves, max))
    }
}

/// The importance-sampling weights of a minibatch drawn with probabilities `prob` from `held`
/// experiences: `w_i = (held·P(i))^(−β)`, divided by their largest, into `out` (so the largest
/// weight is 1).
pub fn importance_weights(prob: &[f64], held: usize, beta: f64, out: &mut Vec<f32>) {
    // Two passes over the minibatch's few powers rather than a buffer of them per step.
    let raw = |p: f64| libm::pow(held as f64 * p, -beta);
    let top = prob.iter().map(|&p| raw(p)).fold(0.0f64, f64::max);
    out.clear();
    out.extend(prob.iter().map(|&p| (raw(p) / top) as f32));
}

/// A drawn slot's new priority from its TD error `delta`: `(|δ| + ε)^α`.
pub fn priority_of(delta: f32, epsilon: f64, alpha: f64) -> f64 {
    libm::pow(f64::from(delta.abs()) + epsilon, alpha)
}
