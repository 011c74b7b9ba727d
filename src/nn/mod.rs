//! The neural-network engine: layers with manual backprop, Adam, checkpoints (issue 4).
//!
//! - [`layout`]: the architecture config ([`Arch`], default = the paper's network) and the
//!   named layout of the one flat parameter buffer (PyTorch names and layouts);
//! - [`conv`], [`pool`], [`activation`], [`linear`]: the layer kernels (forward/backward over
//!   explicit buffers), [`reference`](mod@reference): naive f64 kernels they are tested against;
//! - [`loss`]: the TD loss of Eq. 2 (squared or Huber); [`adam`]: Adam and the soft update;
//! - [`qnet`]: the compiled network ([`QNet`]) and the learning step ([`train_step`]);
//! - [`checkpoint`]: safetensors files a PyTorch user can load into the same network.

pub mod activation;
pub mod adam;
pub mod checkpoint;
pub mod conv;
pub mod ftz;
pub mod layout;
pub mod linear;
pub mod loss;
pub mod pool;
pub mod qnet;
pub mod reference;

pub use adam::{Adam, AdamConfig, soft_update};
pub use checkpoint::{CheckpointError, load, save};
pub use layout::{Arch, ArchError, Layer, ParamEntry, ParamLayout};
pub use loss::{TdLoss, argmax, td_loss, td_targets};
pub use qnet::{Batch, Engine, QNet, StepBuffers, StepConfig, StepStats, init_params, train_step};
