//! Adam with PyTorch's semantics (`torch.optim.Adam`, no weight decay, no amsgrad), and the
//! soft target update.
//!
//! For step `t = 1, 2, …` and every parameter:
//! `m ← m + (1 − β1)(g − m)`, `v ← β2 v + (1 − β2) g²`,
//! `θ ← θ − (lr / (1 − β1ᵗ)) · m / (√v / √(1 − β2ᵗ) + ε)`.

use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use super::ftz::FtzGuard;

/// Adam hyper-parameters (defaults: PyTorch's, with the paper's learning rate 1e-4).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
///
/// Hyper-parameters are f64, like PyTorch's Python floats: `1 − β2` computed from an f32 `β2`
/// would be off by 1e-5 relative.
pub struct AdamConfig {
    pub lr: f64,
    pub beta1: f64,
    pub beta2: f64,
    pub eps: f64,
}

impl Default for AdamConfig {
    fn default() -> Self {
        AdamConfig {
            lr: 1e-4,
            beta1: 0.9,
            beta2: 0.999,
            eps: 1e-8,
        }
    }
}

/// Adam state: the first and second moments (flat, same layout as the parameters) and the
/// number of steps taken.
#[derive(Clone, Debug, PartialEq)]
pub struct Adam {
    pub config: AdamConfig,
    m: Vec<f32>,
    v: Vec<f32>,
    step: u64,
}

impl Adam {
    /// Fresh state (zero moments, step 0) for `len` parameters.
    pub fn new(config: AdamConfig, len: usize) -> Self {
        Adam {
            config,
            m: vec![0.0; len],
            v: vec![0.0; len],
            step: 0,
        }
    }

    /// Restores a saved state (for resuming training). `m` and `v` must have the same length.
    pub fn from_state(config: AdamConfig, m: Vec<f32>, v: Vec<f32>, step: u64) -> Self {
        assert_eq!(m.len(), v.len(), "Adam moments of different lengths");
        Adam { config, m, v, step }
    }

    /// First moments `m`, flat.
    pub fn first_moments(&self) -> &[f32] {
        &self.m
    }

    /// Second moments `v`, flat.
    pub fn second_moments(&self) -> &[f32] {
        &self.v
    }

    /// Steps taken so far.
    pub fn steps(&self) -> u64 {
        self.step
    }

    /// One update of `params` with gradient `grad` (same length as the state).
    pub fn step(&mut self, params: &mut [f32], grad: &[f32]) {
        assert!(params.len() == self.m.len() && grad.len() == self.m.len());
        self.step += 1;
        let AdamConfig {
            lr,
            beta1,
            beta2,
            eps,
        } = self.config;
        // Scalars in f64, as Python floats in PyTorch, then rounded once to f32.
        let t = self.step as i32;
        let bc1 = 1.0 - beta1.powi(t);
        let bc2_sqrt = (1.0 - beta2.powi(t)).sqrt() as f32;
        let step_size = (lr / bc1) as f32;
        let (w1, w2) = ((1.0 - beta1) as f32, (1.0 - beta2) as f32);
        let (beta2, eps) = (beta2 as f32, eps as f32);
        // Elementwise, so chunks run in parallel without changing any result.
        params
            .par_chunks_mut(CHUNK)
            .zip(grad.par_chunks(CHUNK))
            .zip(self.m.par_chunks_mut(CHUNK))
            .zip(self.v.par_chunks_mut(CHUNK))
            .for_each(|(((p, g), m), v)| {
                let _ftz = FtzGuard::new();
                for (((p, &g), m), v) in p.iter_mut().zip(g).zip(m).zip(v) {
                    *m += w1 * (g - *m);
                    *v = *v * beta2 + w2 * g * g;
                    let denom = v.sqrt() / bc2_sqrt + eps;
                    *p -= step_size * (*m / denom);
                }
            });
    }
}

/// Soft target update `θ_t ← (1 − τ) θ_t + τ θ_p`, elementwise (paper: τ = 0.001).
pub fn soft_update(target: &mut [f32], primary: &[f32], tau: f32) {
    assert_eq!(target.len(), primary.len());
    let keep = 1.0 - tau;
    target
        .par_chunks_mut(CHUNK)
        .zip(primary.par_chunks(CHUNK))
        .for_each(|(t, p)| {
            let _ftz = FtzGuard::new();
            for (t, &p) in t.iter_mut().zip(p) {
                *t = *t * keep + p * tau;
            }
        });
}

/// Elements per parallel task of the elementwise updates.
const CHUNK: usize = 16 * 1024;
