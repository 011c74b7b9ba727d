//! The neural-network engine: layers with manual backprop, Adam, checkpoints. It knows no
//! learning algorithm: the losses and learning steps live with their learners
//! (`dqn::step`, `imitate::loss`).
//!
//! - [`layout`]: the architecture config ([`Arch`], default = the paper's network) and the
//!   named layout of the one flat parameter buffer (PyTorch names and layouts);
//! - [`conv`], [`pool`], [`activation`], [`linear`]: the layer kernels (forward/backward over
//!   explicit buffers), [`gemm`]: the matrix product (AVX2 and AVX-512 paths), [`conv_dx`]: the
//!   input gradient of conv2–6 as a direct correlation (the product's bits), [`conv_dw`]:
//!   conv1's weight gradient over its input channels-last (AVX-512; the product's bits),
//!   [`reference`](mod@reference): naive f64 kernels they are tested against;
//! - [`adam`]: Adam and the soft update; [`rows`]: argmax and max of output rows;
//!   [`transpose`]: the transposes the products read (exact copies, AVX2 8 × 8 blocks);
//! - [`qnet`]: the compiled network ([`QNet`]): forward, backward into its gradient buffer;
//! - [`checkpoint`]: safetensors files a PyTorch user can load into the same network.
//!
//! Shapes: an observation is `3×128×128` f32 in `[0, 1]`, row-major (channel, row, column); a
//! batch of `n` is `n` of them back to back; Q-values are `[n, 5]` row-major.
//!
//! ```no_run
//! use rearrange::nn::{Adam, AdamConfig, Arch, QNet, argmax};
//! # fn main() -> Result<(), Box<dyn std::error::Error>> {
//! let arch = Arch::default();
//! let mut net = QNet::new(&arch, 7)?; // PyTorch-default init from seed 7
//! let mut adam = Adam::new(AdamConfig::default(), net.params().len());
//!
//! let obs = vec![0.5f32; 3 * 128 * 128];
//! let q = net.forward(&obs, 1).to_vec(); // one observation → 5 outputs
//! let greedy = argmax(&q);
//! let mut dq = vec![0.0f32; q.len()];
//! dq[greedy] = 1.0; // dL/dQ of some loss on the outputs
//! net.zero_grad();
//! net.backward(&obs, 1, &dq);
//! let (params, grad) = net.params_and_grad();
//! adam.step(params, grad);
//! rearrange::nn::save(std::path::Path::new("qnet.safetensors"), &arch, net.params())?;
//! # Ok(())
//! # }
//! ```

pub mod activation;
pub mod adam;
pub mod checkpoint;
pub mod conv;
pub mod conv_dw;
pub mod conv_dx;
pub mod ftz;
pub mod gemm;
pub mod layout;
pub mod linear;
pub mod pool;
pub mod qnet;
pub mod reference;
pub mod rows;
pub mod transpose;

pub use adam::{Adam, AdamConfig, soft_update};
pub use checkpoint::{
    CheckpointError, METHOD_TAG, Tags, average_params, load, load_all, load_average, load_bytes,
    load_expecting, load_tagged, load_tagged_bytes, load_tags, save, save_tagged, with_method,
};
pub use layout::{Arch, ArchError, Layer, PAPER_CHANNELS, PAPER_HIDDEN, ParamEntry, ParamLayout};
pub use qnet::{Engine, QNet, init_params};
pub use rows::{argmax, row_max};
