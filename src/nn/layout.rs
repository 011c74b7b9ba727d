//! The architecture config (a layer list) and the named layout of the flat parameter buffer.
//!
//! Every parameter of a network lives in one `Vec<f32>`. [`ParamLayout`] names its pieces in
//! PyTorch's order and layouts (`conv1.weight` `[out, in, kh, kw]`, `conv1.bias` `[out]`, …,
//! `fc1.weight` `[out, in]`, …), so Adam, the soft update, checkpoints and gradient checks all
//! iterate one slice, and a checkpoint maps one-to-one onto a PyTorch `state_dict`.

use serde::{Deserialize, Serialize};
use thiserror::Error;

/// One layer of the network. Convolutions and poolings work per image on `C×H×W` tensors;
/// [`Layer::Flatten`] turns `C×H×W` into a vector in `C, H, W` order; linear layers follow.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(tag = "type", rename_all = "snake_case")]
pub enum Layer {
    /// 2-D convolution with a square kernel, as PyTorch's `nn.Conv2d(in, out, kernel, stride,
    /// padding)` (zero padding, cross-correlation, with bias). `in` is the previous layer's
    /// channel count.
    Conv2d {
        out_channels: usize,
        kernel: usize,
        stride: usize,
        padding: usize,
    },
    /// `max(x, 0)`, elementwise.
    Relu,
    /// 2×2 max pooling with stride 2 (PyTorch `F.max_pool2d(x, 2)`: odd trailing rows and
    /// columns are dropped, ties go to the first element in row-major window order).
    MaxPool2d,
    /// `C×H×W` → `C·H·W`, in `C, H, W` order (PyTorch `torch.flatten(x, 1)`).
    Flatten,
    /// Fully connected layer `y = W x + b`, `W` of shape `[out, in]` (PyTorch `nn.Linear`).
    Linear { out_features: usize },
    /// The dueling aggregation of Wang et al. (ICML 2016, eq. 9), ours beyond the paper: its
    /// input `[v, a_1, …, a_n]` (a linear layer's `n + 1` outputs: the state value and the
    /// action advantages) becomes `q_i = (v + a_i) − mean(a)`, `mean(a) = (a_1 + … + a_n) / n`
    /// summed in that order. No parameters; only as the last layer, after a linear one of at
    /// least 2 outputs ([`dueling_forward`](super::activation::dueling_forward)).
    Dueling,
}

/// A network architecture: the input shape and the layer list.
///
/// Rules (checked by [`Arch::validate`]): spatial layers (convolution, ReLU, pooling) come
/// first, then exactly one [`Layer::Flatten`], then linear layers and ReLUs, and the last layer
/// is linear (its width is the number of Q-values) or [`Layer::Dueling`] after a linear one.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Arch {
    /// Input shape `[channels, height, width]` of one observation.
    pub input: [usize; 3],
    /// The layers, applied in order.
    pub layers: Vec<Layer>,
}

/// An architecture that cannot be built.
#[derive(Debug, Error, PartialEq, Eq)]
pub enum ArchError {
    #[error("layer {index} ({layer}): {reason}")]
    Layer {
        index: usize,
        layer: String,
        reason: String,
    },
    #[error("architecture: {0}")]
    Structure(String),
}

impl Default for Arch {
    /// The paper's network (Sec. IV-A, Fig. 3) as defined in the benchmark script: six
    /// convolutions with ReLU, four 2×2 max poolings, fc1 1024→256 with ReLU, fc2 256→5.
    /// 371,141 parameters, 71.7 MFLOP per 3×128×128 image.
    fn default() -> Self {
        Arch::paper_shape(PAPER_CHANNELS, PAPER_HIDDEN, 5)
    }
}

/// The output channels of the paper's six convolutions (Fig. 3).
pub const PAPER_CHANNELS: [usize; 6] = [16, 32, 32, 64, 64, 64];
/// The width of the paper's hidden fully connected layer.
pub const PAPER_HIDDEN: usize = 256;

/// Shape of the activation after a layer: `[c, h, w]`, with `h = w = 1` after `Flatten`.
pub type Shape = [usize; 3];

/// One named parameter tensor inside the flat buffer.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct ParamEntry {
    /// PyTorch `state_dict` name, e.g. `conv1.weight`.
    pub name: String,
    /// PyTorch shape, e.g. `[16, 3, 5, 5]` for a conv weight or `[256, 1024]` for a linear one.
    pub shape: Vec<usize>,
    /// Start index in the flat buffer.
    pub offset: usize,
    /// Number of elements (product of `shape`).
    pub len: usize,
    /// Fan-in of the layer (`in·kh·kw` or `in`): PyTorch's default init draws uniformly from
    /// `±1/√fan_in`, for weights and biases alike.
    pub fan_in: usize,
}

/// The named layout of a flat parameter buffer, in `state_dict` order.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct ParamLayout {
    pub entries: Vec<ParamEntry>,
    /// Total number of parameters.
    pub len: usize,
}

impl ParamLayout {
    /// The entry called `name`, if any.
    pub fn get(&self, name: &str) -> Option<&ParamEntry> {
        self.entries.iter().find(|e| e.name == name)
    }
}

impl Arch {
    /// The paper's layer pattern on a 3×128×128 image with other widths: a 5×5 stride-2
    /// convolution with `channels[0]` outputs, then 3×3 convolutions with `channels[1..6]`
    /// outputs, each with ReLU, 2×2 max poolings after the 1st, 3rd, 5th and 6th, the
    /// flattened `channels[5]·4·4` features into a hidden layer of `hidden` units with ReLU and
    /// a linear layer of `outputs` Q-values. [`PAPER_CHANNELS`] and [`PAPER_HIDDEN`] give
    /// [`Arch::default`].
    pub fn paper_shape(channels: [usize; 6], hidden: usize, outputs: usize) -> Arch {
        Self::paper_shape_with(channels, hidden, outputs, false)
    }

    /// [`Arch::paper_shape`], and with `dueling` its last linear layer has `outputs + 1` units
    /// (the state value and one advantage per action) followed by [`Layer::Dueling`] (ours).
    pub fn paper_shape_with(
        channels: [usize; 6],
        hidden: usize,
        outputs: usize,
        dueling: bool,
    ) -> Arch {
        use Layer::*;
        let conv = |out_channels, kernel, stride, padding| Conv2d {
            out_channels,
            kernel,
            stride,
            padding,
        };
        let [c1, c2, c3, c4, c5, c6] = channels;
        let mut arch = Arch {
            input: [3, 128, 128],
            layers: vec![
                conv(c1, 5, 2, 2),
                Relu,
                MaxPool2d,
                conv(c2, 3, 1, 1),
                Relu,
                conv(c3, 3, 1, 1),
                Relu,
                MaxPool2d,
                conv(c4, 3, 1, 1),
                Relu,
                conv(c5, 3, 1, 1),
                Relu,
                MaxPool2d,
                conv(c6, 3, 1, 1),
                Relu,
                MaxPool2d,
                Flatten,
                Linear {
                    out_features: hidden,
                },
                Relu,
                Linear {
                    out_features: outputs + usize::from(dueling),
                },
            ],
        };
        if dueling {
            arch.layers.push(Dueling);
        }
        arch
    }

    /// Checks the layer grammar and every shape; returns the activation shape after each layer.
    pub fn validate(&self) -> Result<Vec<Shape>, ArchError> {
        let [c, h, w] = self.input;
        if c == 0 || h == 0 || w == 0 {
            return Err(ArchError::Structure(format!(
                "input shape {:?} must be positive",
                self.input
            )));
        }
        let mut shape = self.input;
        let mut flat = false;
        let mut shapes = Vec::with_capacity(self.layers.len());
        for (index, layer) in self.layers.iter().enumerate() {
            let err = |reason: String| ArchError::Layer {
                index,
                layer: format!("{layer:?}"),
                reason,
            };
            let [c, h, w] = shape;
            shape = match *layer {
                Layer::Conv2d {
                    out_channels,
                    kernel,
                    stride,
                    padding,
                } => {
                    if flat {
                        return Err(err("convolution after flatten".into()));
                    }
                    if out_channels == 0 || kernel == 0 || stride == 0 {
                        return Err(err("out_channels, kernel and stride must be ≥ 1".into()));
                    }
                    if h + 2 * padding < kernel || w + 2 * padding < kernel {
                        return Err(err(format!(
                            "kernel {kernel} larger than padded input {h}×{w} (padding {padding})"
                        )));
                    }
                    if padding >= kernel {
                        return Err(err("padding must be smaller than the kernel".into()));
                    }
                    let ho = (h + 2 * padding - kernel) / stride + 1;
                    let wo = (w + 2 * padding - kernel) / stride + 1;
                    [out_channels, ho, wo]
                }
                Layer::Relu => shape,
                Layer::MaxPool2d => {
                    if flat {
                        return Err(err("pooling after flatten".into()));
                    }
                    if h < 2 || w < 2 {
                        return Err(err(format!("input {h}×{w} too small for 2×2 pooling")));
                    }
                    [c, h / 2, w / 2]
                }
                Layer::Flatten => {
                    if flat {
                        return Err(err("second flatten".into()));
                    }
                    flat = true;
                    [c * h * w, 1, 1]
                }
                Layer::Linear { out_features } => {
                    if !flat {
                        return Err(err("linear layer before flatten".into()));
                    }
                    if out_features == 0 {
                        return Err(err("out_features must be ≥ 1".into()));
                    }
                    [out_features, 1, 1]
                }
                Layer::Dueling => {
                    let after_linear =
                        index > 0 && matches!(self.layers[index - 1], Layer::Linear { .. });
                    if !after_linear || index + 1 != self.layers.len() {
                        return Err(err(
                            "the dueling aggregation must be the last layer, after a linear one"
                                .into(),
                        ));
                    }
                    if c < 2 {
                        return Err(err(format!(
                            "the dueling aggregation needs a value and at least one advantage, \
                             got {c} input(s)"
                        )));
                    }
                    [c - 1, 1, 1]
                }
            };
            shapes.push(shape);
        }
        match self.layers.last() {
            Some(Layer::Linear { .. } | Layer::Dueling) => Ok(shapes),
            _ => Err(ArchError::Structure(
                "the last layer must be linear (one output per action) or the dueling aggregation"
                    .into(),
            )),
        }
    }

    /// Number of outputs (Q-values) per input.
    pub fn num_outputs(&self) -> Result<usize, ArchError> {
        Ok(self.validate()?.last().map(|s| s[0]).unwrap_or(0))
    }

    /// Number of input values per observation (`c·h·w`).
    pub fn input_len(&self) -> usize {
        self.input.iter().product()
    }

    /// The named parameter layout: for the `i`-th convolution `conv{i}.weight`
    /// `[out, in, k, k]` then `conv{i}.bias` `[out]`; for the `j`-th linear layer
    /// `fc{j}.weight` `[out, in]` then `fc{j}.bias` `[out]` (1-based, PyTorch order).
    pub fn layout(&self) -> Result<ParamLayout, ArchError> {
        let shapes = self.validate()?;
        let mut entries = Vec::new();
        let mut offset = 0;
        let (mut nconv, mut nfc) = (0, 0);
        let mut push = |name: String, shape: Vec<usize>, fan_in: usize| {
            let len = shape.iter().product();
            entries.push(ParamEntry {
                name,
                shape,
                offset,
                len,
                fan_in,
            });
            offset += len;
        };
        for (i, layer) in self.layers.iter().enumerate() {
            let in_shape = if i == 0 { self.input } else { shapes[i - 1] };
            match *layer {
                Layer::Conv2d {
                    out_channels,
                    kernel,
                    ..
                } => {
                    nconv += 1;
                    let fan_in = in_shape[0] * kernel * kernel;
                    push(
                        format!("conv{nconv}.weight"),
                        vec![out_channels, in_shape[0], kernel, kernel],
                        fan_in,
                    );
                    push(format!("conv{nconv}.bias"), vec![out_channels], fan_in);
                }
                Layer::Linear { out_features } => {
                    nfc += 1;
                    let fan_in = in_shape[0];
                    push(
                        format!("fc{nfc}.weight"),
                        vec![out_features, fan_in],
                        fan_in,
                    );
                    push(format!("fc{nfc}.bias"), vec![out_features], fan_in);
                }
                _ => {}
            }
        }
        Ok(ParamLayout {
            entries,
            len: offset,
        })
    }

    /// Multiply-adds × 2 of one forward pass of one input (convolutions and linear layers).
    pub fn forward_flops(&self) -> Result<u64, ArchError> {
        let shapes = self.validate()?;
        let mut flops = 0u64;
        for (i, layer) in self.layers.iter().enumerate() {
            let in_shape = if i == 0 { self.input } else { shapes[i - 1] };
            let out = shapes[i];
            match *layer {
                Layer::Conv2d { kernel, .. } => {
                    flops += 2 * (out[0] * out[1] * out[2] * in_shape[0] * kernel * kernel) as u64
                }
                Layer::Linear { out_features } => flops += 2 * (out_features * in_shape[0]) as u64,
                _ => {}
            }
        }
        Ok(flops)
    }
}
