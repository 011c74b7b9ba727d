//! Augmentation of replayed minibatches (`augment`, ours, beyond the paper; issue 43): the
//! left-right mirror of the scene and random shifts of the rendered images. See
//! [`AugmentConfig`] for why and in which order the draws are made.

use rand::RngExt;
use rand_pcg::Pcg64;

use crate::dqn::config::AugmentConfig;
use crate::render::image::shift_planes;
use crate::sim::{Action, SimState};

/// How one sampled experience is augmented.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Augmentation {
    /// Mirrored left-right, its action mapped by [`Action::mirrored`].
    pub mirror: bool,
    /// (dx, dy) of x_t, then of x_{t+1}, pixels.
    pub shift: [i32; 4],
}

impl Augmentation {
    /// Draws one experience's augmentation from `rng`: the mirror coin (only when
    /// `mirror > 0`), then the four offsets (only when `shift > 0`), each uniform in
    /// −shift..=shift.
    pub fn draw(config: &AugmentConfig, rng: &mut Pcg64) -> Augmentation {
        let mirror = config.mirror > 0.0 && rng.random::<f64>() < config.mirror;
        let s = config.shift as i32;
        let mut shift = [0i32; 4];
        if s > 0 {
            for v in &mut shift {
                *v = rng.random_range(-s..=s);
            }
        }
        Augmentation { mirror, shift }
    }

    /// The experience's states as the network sees them: the mirrored scenes (with their
    /// targets) when `mirror`, else as stored.
    pub fn states(&self, state: SimState, next: SimState) -> (SimState, SimState) {
        if self.mirror {
            (state.mirrored(), next.mirrored())
        } else {
            (state, next)
        }
    }

    /// The experience's action as the network sees it: mirrored when `mirror`.
    pub fn action(&self, action: Action) -> Action {
        if self.mirror {
            action.mirrored()
        } else {
            action
        }
    }

    /// Shifts frame `k` of the rendered batches `obs` and `next` (CHW frames of
    /// `3 · width · height` floats) by this augmentation's offsets, through `scratch`.
    pub fn shift_frames(
        &self,
        k: usize,
        (width, height): (usize, usize),
        obs: &mut [f32],
        next: &mut [f32],
        scratch: &mut Vec<f32>,
    ) {
        let frame = 3 * width * height;
        scratch.resize(frame, 0.0);
        let range = k * frame..(k + 1) * frame;
        for (images, dx, dy) in [
            (obs, self.shift[0], self.shift[1]),
            (next, self.shift[2], self.shift[3]),
        ] {
            if dx == 0 && dy == 0 {
                continue;
            }
            let image = &mut images[range.clone()];
            shift_planes(image, width, height, dx, dy, scratch);
            image.copy_from_slice(scratch);
        }
    }
}
