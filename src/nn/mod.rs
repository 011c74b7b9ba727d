//! The neural-network engine: layers with manual backprop, Adam, checkpoints (issue 4).
//!
//! - [`layout`]: the architecture config ([`Arch`], default = the paper's network) and the
//!   named layout of the one flat parameter buffer (PyTorch names and layouts);
//! - [`conv`], [`pool`], [`activation`], [`linear`]: the layer kernels (forward/backward over
//!   explicit buffers), [`gemm`]: the convolutions' AVX2 matrix product,
//!   [`reference`](mod@reference): naive f64 kernels they are tested against;
//! - [`loss`]: the TD loss of Eq. 2 (squared or Huber); [`adam`]: Adam and the soft update;
//! - [`qnet`]: the compiled network ([`QNet`]) and the learning step ([`train_step`]);
//! - [`checkpoint`]: safetensors files a PyTorch user can load into the same network.
//!
//! Shapes: an observation is `3×128×128` f32 in `[0, 1]`, row-major (channel, row, column); a
//! batch of `n` is `n` of them back to back; Q-values are `[n, 5]` row-major.
//!
//! ```no_run
//! use rearrange::nn::{Adam, AdamConfig, Arch, Batch, QNet, StepBuffers, StepConfig, argmax};
//! # fn main() -> Result<(), Box<dyn std::error::Error>> {
//! let arch = Arch::default();
//! let mut primary = QNet::new(&arch, 7)?; // PyTorch-default init from seed 7
//! let mut target = QNet::with_params(&arch, primary.params().to_vec())?;
//! let mut adam = Adam::new(AdamConfig::default(), primary.params().len());
//! let mut bufs = StepBuffers::default();
//!
//! let obs = vec![0.5f32; 3 * 128 * 128];
//! let greedy = argmax(primary.forward(&obs, 1)); // one observation → action index
//!
//! let (obs32, next32) = (vec![0.5f32; 32 * 3 * 128 * 128], vec![0.5f32; 32 * 3 * 128 * 128]);
//! let (actions, rewards, dones) = (vec![greedy; 32], vec![-0.01f32; 32], vec![false; 32]);
//! let batch = Batch { obs: &obs32, actions: &actions, rewards: &rewards, next_obs: &next32, dones: &dones, expert: &[] };
//! let stats = rearrange::nn::train_step(
//!     &mut primary, &mut target, &mut adam, &batch, &StepConfig::default(), &mut bufs,
//! );
//! println!("loss {} mean max Q {}", stats.loss, stats.mean_max_q);
//! rearrange::nn::save(std::path::Path::new("qnet.safetensors"), &arch, primary.params())?;
//! # Ok(())
//! # }
//! ```

pub mod activation;
pub mod adam;
pub mod checkpoint;
pub mod conv;
pub mod ftz;
pub mod gemm;
pub mod layout;
pub mod linear;
pub mod loss;
pub mod pool;
pub mod qnet;
pub mod reference;

pub use adam::{Adam, AdamConfig, soft_update};
pub use checkpoint::{
    CheckpointError, Tags, average_params, load, load_all, load_average, load_bytes,
    load_expecting, load_tagged, load_tagged_bytes, load_tags, save, save_tagged,
};
pub use layout::{Arch, ArchError, Layer, ParamEntry, ParamLayout};
pub use loss::{
    TdLoss, argmax, cross_entropy_loss, fatal_action_loss, margin_loss, set_cross_entropy_loss,
    td_loss, td_targets,
};
pub use qnet::{Batch, Engine, QNet, StepBuffers, StepConfig, StepStats, init_params, train_step};
