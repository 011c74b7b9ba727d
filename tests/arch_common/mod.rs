//! The small network shared by test files that need a checkpoint or a policy but not the paper's
//! architecture (`nn_checkpoint`, `eval_ensemble`).

use rearrange::nn::{Arch, Layer};

/// One 3×3 convolution with 4 channels, ReLU, 2×2 max-pool and a linear layer to the task's 5
/// outputs, on `input` (`[C, H, W]`).
pub fn small_arch(input: [usize; 3]) -> Arch {
    use Layer::*;
    Arch {
        input,
        layers: vec![
            Conv2d {
                out_channels: 4,
                kernel: 3,
                stride: 1,
                padding: 1,
            },
            Relu,
            MaxPool2d,
            Flatten,
            Linear { out_features: 5 },
        ],
    }
}
