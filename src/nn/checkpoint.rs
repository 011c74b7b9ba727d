//! Checkpoints as safetensors files.
//!
//! One f32 tensor per [`ParamEntry`](super::ParamEntry), named and shaped as PyTorch's
//! `state_dict` (`conv1.weight` `[16, 3, 5, 5]`, …, `fc2.bias` `[5]`), so
//! `QNet().load_state_dict(safetensors.torch.load_file(path))` works in PyTorch. The metadata
//! holds `format` = [`FORMAT`] and `arch` = the architecture as JSON, and any tags the writer
//! adds ([`save_tagged`]; e.g. `camera`, the view a policy was trained with), read back with
//! the parameters by [`load_tagged`] (or alone by [`load_tags`]).

use std::collections::{BTreeMap, HashMap};
use std::path::{Path, PathBuf};

use safetensors::tensor::{Dtype, SafeTensors, TensorView};
use thiserror::Error;

use super::layout::Arch;
use crate::util::write_atomic;

/// Value of the `format` metadata key.
pub const FORMAT: &str = "rearrange-qnet-v1";

/// Why a checkpoint could not be written or read.
#[derive(Debug, Error)]
pub enum CheckpointError {
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("{path}: not a valid safetensors file: {reason}")]
    Format { path: PathBuf, reason: String },
    #[error("{path}: metadata: {reason}")]
    Metadata { path: PathBuf, reason: String },
    #[error("{path}: tensor `{name}`: {reason}")]
    Tensor {
        path: PathBuf,
        name: String,
        reason: String,
    },
    #[error(
        "{path}: the architecture in the file differs from the expected one (file: {found}; expected: {expected})"
    )]
    ArchMismatch {
        path: PathBuf,
        found: String,
        expected: String,
    },
    #[error("{path}: {reason}")]
    Invalid { path: PathBuf, reason: String },
    /// [`load_average`] was given no files.
    #[error("no checkpoints to average (give at least one)")]
    NothingToAverage,
}

/// Writes `params` (flat, [`Arch::layout`] order) of a network with architecture `arch` to
/// `path`, atomically.
pub fn save(path: &Path, arch: &Arch, params: &[f32]) -> Result<(), CheckpointError> {
    save_tagged(path, arch, params, &Tags::new())
}

/// Metadata keys of a checkpoint beyond `format` and `arch`: what the writer records about how
/// the network was trained (e.g. `camera`). Sorted, so files stay byte-identical.
pub type Tags = BTreeMap<String, String>;

/// The tag naming the learner that trained a network, as `train --method` names it: `dqn`
/// (`crate::dqn::METHOD`) or `dagger` (`crate::imitate::METHOD`). Checkpoints written before
/// the tag existed have none.
pub const METHOD_TAG: &str = "method";

/// `tags` with [`METHOD_TAG`] = `method` added.
pub fn with_method(mut tags: Tags, method: &str) -> Tags {
    tags.insert(METHOD_TAG.to_string(), method.to_string());
    tags
}

/// Like [`save`], with `tags` as extra metadata keys (not `format` or `arch`). With no tags
/// the file is exactly [`save`]'s.
pub fn save_tagged(
    path: &Path,
    arch: &Arch,
    params: &[f32],
    tags: &Tags,
) -> Result<(), CheckpointError> {
    let invalid = |reason: String| CheckpointError::Invalid {
        path: path.to_path_buf(),
        reason,
    };
    let layout = arch.layout().map_err(|e| invalid(e.to_string()))?;
    if params.len() != layout.len {
        return Err(invalid(format!(
            "{} parameters given, the architecture has {}",
            params.len(),
            layout.len
        )));
    }
    let bytes: Vec<Vec<u8>> = layout
        .entries
        .iter()
        .map(|e| {
            params[e.offset..e.offset + e.len]
                .iter()
                .flat_map(|v| v.to_le_bytes())
                .collect()
        })
        .collect();
    let mut views = Vec::with_capacity(layout.entries.len());
    for (e, b) in layout.entries.iter().zip(&bytes) {
        let view = TensorView::new(Dtype::F32, e.shape.clone(), b)
            .map_err(|err| invalid(err.to_string()))?;
        views.push((e.name.clone(), view));
    }
    let arch_json = serde_json::to_string(arch).map_err(|e| invalid(e.to_string()))?;
    if let Some(k) = tags.keys().find(|k| *k == "format" || *k == "arch") {
        return Err(invalid(format!("the tag `{k}` is reserved")));
    }
    let mut metadata = HashMap::from([
        ("format".to_string(), FORMAT.to_string()),
        ("arch".to_string(), arch_json),
    ]);
    metadata.extend(tags.iter().map(|(k, v)| (k.clone(), v.clone())));
    let data = safetensors::serialize(views, Some(metadata)).map_err(|e| invalid(e.to_string()))?;
    let data = canonical_header(data);
    write_atomic(path, &data).map_err(|source| CheckpointError::Io {
        path: path.to_path_buf(),
        source,
    })
}

/// Rewrites the JSON header of a safetensors file with its keys sorted, so that the same
/// network always gives the same bytes: `safetensors::serialize` writes the metadata from a
/// `HashMap`, whose iteration order changes from one map to the next. The data offsets are
/// relative to the end of the header, so only the header (re-padded with spaces to a multiple
/// of 8 bytes, as the format asks) changes.
fn canonical_header(data: Vec<u8>) -> Vec<u8> {
    let n = u64::from_le_bytes(data[..8].try_into().expect("8-byte length")) as usize;
    let header: serde_json::Value =
        serde_json::from_slice(&data[8..8 + n]).expect("safetensors wrote valid JSON");
    // serde_json's `Map` is a BTreeMap (no `preserve_order` feature): keys come out sorted.
    let mut text = serde_json::to_vec(&header).expect("a JSON value serialises");
    text.resize(text.len().next_multiple_of(8), b' ');
    let mut out = Vec::with_capacity(8 + text.len() + data.len() - 8 - n);
    out.extend_from_slice(&(text.len() as u64).to_le_bytes());
    out.extend_from_slice(&text);
    out.extend_from_slice(&data[8 + n..]);
    out
}

/// Reads a checkpoint: its architecture and flat parameters. Every tensor of the layout must be
/// present, f32, with the right shape, and no other tensor may be there.
pub fn load(path: &Path) -> Result<(Arch, Vec<f32>), CheckpointError> {
    let data = std::fs::read(path).map_err(|source| CheckpointError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    load_bytes(path, &data)
}

/// The tags of the checkpoint at `path` ([`save_tagged`]): its metadata keys other than
/// `format` and `arch`. Empty for a file written by [`save`]. The file must be a valid
/// checkpoint ([`load`]'s checks).
pub fn load_tags(path: &Path) -> Result<Tags, CheckpointError> {
    Ok(load_tagged(path)?.2)
}

/// [`load`] and [`load_tags`] from one read of the file: architecture, parameters and tags.
pub fn load_tagged(path: &Path) -> Result<(Arch, Vec<f32>, Tags), CheckpointError> {
    let data = std::fs::read(path).map_err(|source| CheckpointError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    load_tagged_bytes(path, &data)
}

/// Like [`load_tagged`], but from the bytes of a checkpoint already in memory ([`load_bytes`]).
pub fn load_tagged_bytes(
    path: &Path,
    data: &[u8],
) -> Result<(Arch, Vec<f32>, Tags), CheckpointError> {
    let (arch, params) = load_bytes(path, data)?;
    Ok((arch, params, tags_of(path, data)?))
}

/// The tags in the header of the checkpoint bytes `data` (already checked by [`load_bytes`]).
fn tags_of(path: &Path, data: &[u8]) -> Result<Tags, CheckpointError> {
    let (_, header) = SafeTensors::read_metadata(data).map_err(|e| CheckpointError::Format {
        path: path.to_path_buf(),
        reason: e.to_string(),
    })?;
    Ok(header
        .metadata()
        .iter()
        .flatten()
        .filter(|(k, _)| *k != "format" && *k != "arch")
        .map(|(k, v)| (k.clone(), v.clone()))
        .collect())
}

/// Like [`load`], but also requires the file's architecture to equal `expected`.
pub fn load_expecting(path: &Path, expected: &Arch) -> Result<Vec<f32>, CheckpointError> {
    let (arch, params) = load(path)?;
    check_arch(path, &arch, expected)?;
    Ok(params)
}

/// [`CheckpointError::ArchMismatch`] unless the architecture `found` in `path` is `expected`.
fn check_arch(path: &Path, found: &Arch, expected: &Arch) -> Result<(), CheckpointError> {
    if found != expected {
        let json = |a: &Arch| serde_json::to_string(a).unwrap_or_default();
        return Err(CheckpointError::ArchMismatch {
            path: path.to_path_buf(),
            found: json(found),
            expected: json(expected),
        });
    }
    Ok(())
}

/// Like [`load`], but from the bytes of a checkpoint already in memory (e.g. one embedded in
/// the binary with `include_bytes!`), with the same checks. `path` names the bytes in errors
/// (the file they came from, or a label such as `<built-in model>`).
pub fn load_bytes(path: &Path, data: &[u8]) -> Result<(Arch, Vec<f32>), CheckpointError> {
    let p = || path.to_path_buf();
    let st = SafeTensors::deserialize(data).map_err(|e| CheckpointError::Format {
        path: p(),
        reason: e.to_string(),
    })?;
    let (_, header) = SafeTensors::read_metadata(data).map_err(|e| CheckpointError::Format {
        path: p(),
        reason: e.to_string(),
    })?;
    let meta_err = |reason: String| CheckpointError::Metadata { path: p(), reason };
    let meta = header
        .metadata()
        .as_ref()
        .ok_or_else(|| meta_err("no metadata".into()))?;
    match meta.get("format") {
        Some(f) if f == FORMAT => {}
        other => {
            return Err(meta_err(format!(
                "`format` is {other:?}, expected \"{FORMAT}\""
            )));
        }
    }
    let arch_json = meta
        .get("arch")
        .ok_or_else(|| meta_err("no `arch` key".into()))?;
    let arch: Arch =
        serde_json::from_str(arch_json).map_err(|e| meta_err(format!("`arch`: {e}")))?;
    let layout = arch
        .layout()
        .map_err(|e| meta_err(format!("`arch`: {e}")))?;
    let mut params = vec![0.0f32; layout.len];
    for e in &layout.entries {
        let terr = |reason: String| CheckpointError::Tensor {
            path: p(),
            name: e.name.clone(),
            reason,
        };
        let t = st
            .tensor(&e.name)
            .map_err(|err| terr(format!("missing ({err})")))?;
        if t.dtype() != Dtype::F32 {
            return Err(terr(format!("dtype {:?}, expected F32", t.dtype())));
        }
        if t.shape() != e.shape.as_slice() {
            return Err(terr(format!(
                "shape {:?}, expected {:?}",
                t.shape(),
                e.shape
            )));
        }
        let bytes = t.data();
        if bytes.len() != 4 * e.len {
            return Err(terr(format!(
                "{} bytes, expected {}",
                bytes.len(),
                4 * e.len
            )));
        }
        for (dst, b) in params[e.offset..e.offset + e.len]
            .iter_mut()
            .zip(bytes.chunks_exact(4))
        {
            *dst = f32::from_le_bytes([b[0], b[1], b[2], b[3]]);
        }
    }
    let names = st.names();
    if names.len() != layout.entries.len() {
        let extra: Vec<_> = names
            .into_iter()
            .filter(|n| layout.get(n).is_none())
            .collect();
        return Err(CheckpointError::Invalid {
            path: p(),
            reason: format!("unexpected tensors {extra:?}"),
        });
    }
    Ok((arch, params))
}

/// The element-wise mean of several parameter vectors of one architecture: checkpoint
/// averaging (Polyak & Juditsky 1992; stochastic weight averaging, Izmailov et al. 2018). For
/// checkpoints of one run, which lie in one basin of the loss, the mean is usually at least as
/// good as the best of them and swings less from one checkpoint to the next.
///
/// Each element is summed in `f64` in the order of `sets`, divided by their number, then
/// rounded to `f32` once, so the result does not depend on threads and is symmetric only up to
/// that fixed order. Panics if `sets` is empty or the lengths differ (callers check both).
pub fn average_params(sets: &[&[f32]]) -> Vec<f32> {
    assert!(!sets.is_empty(), "average of no parameter vectors");
    let len = sets[0].len();
    assert!(
        sets.iter().all(|s| s.len() == len),
        "parameter vectors of different lengths"
    );
    let n = sets.len() as f64;
    (0..len)
        .map(|i| {
            let mut sum = 0.0f64;
            for s in sets {
                sum += f64::from(s[i]);
            }
            (sum / n) as f32
        })
        .collect()
}

/// Reads the checkpoints at `paths` (at least one, else [`CheckpointError::NothingToAverage`];
/// all of the first one's architecture, [`load_expecting`], and with its tags, so that e.g.
/// networks of two cameras are never mixed) and returns that architecture, each file's
/// parameters, in order, and their common tags.
pub fn load_all(paths: &[PathBuf]) -> Result<(Arch, Vec<Vec<f32>>, Tags), CheckpointError> {
    let Some((first, rest)) = paths.split_first() else {
        return Err(CheckpointError::NothingToAverage);
    };
    let (arch, params, tags) = load_tagged(first)?;
    let mut all = vec![params];
    for path in rest {
        let (other_arch, params, other) = load_tagged(path)?;
        check_arch(path, &other_arch, &arch)?;
        all.push(params);
        if other != tags {
            return Err(CheckpointError::Invalid {
                path: path.clone(),
                reason: format!(
                    "its tags {other:?} differ from those of {} ({tags:?})",
                    first.display()
                ),
            });
        }
    }
    Ok((arch, all, tags))
}

/// Reads the checkpoints at `paths` ([`load_all`]) and returns their architecture, the mean
/// of their parameters ([`average_params`]) and their common tags.
pub fn load_average(paths: &[PathBuf]) -> Result<(Arch, Vec<f32>, Tags), CheckpointError> {
    let (arch, all, tags) = load_all(paths)?;
    let refs: Vec<&[f32]> = all.iter().map(Vec::as_slice).collect();
    Ok((arch, average_params(&refs), tags))
}
