//! `rearrange average`: one checkpoint whose parameters are the mean of several of one
//! architecture (checkpoint averaging; e.g. the last iterations of an `imitate` run).

use std::path::PathBuf;

use anyhow::{Context, bail};
use clap::Args;

/// Arguments of `rearrange average`.
#[derive(Debug, Args)]
pub struct AverageArgs {
    /// The checkpoints to average (two or more, one architecture), e.g. the last few
    /// `policy-itN.safetensors` of one run, or of runs continued from one network (`imitate
    /// --init`). Networks trained from different starts lie in different basins of the loss,
    /// and their mean is rarely useful.
    #[arg(value_name = "MODEL.safetensors", num_args = 2.., required = true)]
    pub models: Vec<PathBuf>,
    /// Where to write the averaged checkpoint (written atomically; an existing file is kept
    /// unless --force).
    #[arg(long, value_name = "FILE.safetensors")]
    pub out: PathBuf,
    /// Replace --out if it exists.
    #[arg(long)]
    pub force: bool,
}

/// Runs `rearrange average`.
pub fn run(args: AverageArgs) -> anyhow::Result<()> {
    if args.out.exists() && !args.force {
        bail!(
            "{} exists; choose another --out or pass --force",
            args.out.display()
        );
    }
    if let Some(dup) = args.models.iter().position(|m| m == &args.out) {
        bail!(
            "--out {} is also input {}; write the mean elsewhere",
            args.out.display(),
            dup + 1
        );
    }
    // The inputs' tags (e.g. their camera), which `load_average` checked are one, go on.
    let (arch, params, tags) =
        rearrange::nn::load_average(&args.models).context("cannot average")?;
    rearrange::nn::save_tagged(&args.out, &arch, &params, &tags)
        .with_context(|| format!("cannot write {}", args.out.display()))?;
    println!(
        "{}: mean of {} checkpoints ({} parameters each)",
        args.out.display(),
        args.models.len(),
        params.len()
    );
    Ok(())
}
