//! `rearrange act`: the Q-values and greedy action of a trained policy for one camera image.

use std::path::PathBuf;

use anyhow::{Context, bail};
use clap::Args;

use rearrange::nn::{QNet, argmax};
use rearrange::render::Image;

/// Arguments of `rearrange act`.
#[derive(Debug, Args)]
pub struct ActArgs {
    /// The policy: a safetensors checkpoint written by `train`.
    #[arg(long, value_name = "FILE")]
    pub model: PathBuf,
    /// An RGB PNG of the network's input size (128×128 for the default network).
    #[arg(long, value_name = "FILE.png")]
    pub image: PathBuf,
}

/// Runs `rearrange act`: prints `{"q_values": [..5], "action": k}` (k 1-based, as the paper).
pub fn run(args: ActArgs) -> anyhow::Result<()> {
    let (arch, params) = rearrange::nn::load(&args.model)
        .with_context(|| format!("cannot load the model {}", args.model.display()))?;
    let bytes = std::fs::read(&args.image)
        .with_context(|| format!("cannot read the image {}", args.image.display()))?;
    let image =
        Image::decode_png(&bytes).with_context(|| format!("image {}", args.image.display()))?;
    let [c, h, w] = arch.input;
    if c != 3 || image.width != w || image.height != h {
        bail!(
            "image {}: {}×{} pixels, the network takes {w}×{h} RGB",
            args.image.display(),
            image.width,
            image.height
        );
    }
    let mut obs = vec![0.0f32; c * h * w];
    image.write_chw_f32(&mut obs);
    let mut net = QNet::with_params(&arch, params).context("model")?;
    let q = net.forward(&obs, 1).to_vec();
    let out = serde_json::json!({
        "q_values": q,
        "action": argmax(&q) + 1,
        "action_index": argmax(&q),
    });
    println!("{}", serde_json::to_string_pretty(&out)?);
    Ok(())
}
