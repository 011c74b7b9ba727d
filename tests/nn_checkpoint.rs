//! Contract: a checkpoint round-trips exactly (save, load, identical Q-values), carries its
//! architecture, and a missing, corrupt, truncated or mismatched file is rejected with a typed
//! error naming the problem, never a panic. `load_bytes` (a checkpoint in memory) is `load`
//! without the file read: the same result, errors naming the source it is given. Averaging
//! checkpoints gives the element-wise mean, in a fixed order, of files of one architecture only.

use std::collections::HashMap;
use std::path::PathBuf;

use rearrange::nn::checkpoint::{FORMAT, load_expecting};
use rearrange::nn::{
    Arch, CheckpointError, QNet, Tags, average_params, load, load_all, load_average, load_bytes,
    load_tags, save, save_tagged,
};
use safetensors::tensor::{Dtype, TensorView};

use crate::arch_common;

fn dir() -> PathBuf {
    let d = std::env::temp_dir().join(format!("rearrange-nn-ckpt-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn small_arch() -> Arch {
    arch_common::small_arch([3, 8, 8])
}

#[test]
fn round_trip_gives_identical_outputs() {
    let arch = Arch::default();
    let mut net = QNet::new(&arch, 42).unwrap();
    let path = dir().join("default.safetensors");
    save(&path, &arch, net.params()).unwrap();
    let (arch2, params) = load(&path).unwrap();
    assert_eq!(arch2, arch);
    assert_eq!(params, net.params());
    let x: Vec<f32> = (0..net.input_len())
        .map(|i| (i % 255) as f32 / 255.0)
        .collect();
    let q = net.forward(&x, 1).to_vec();
    let mut net2 = QNet::with_params(&arch2, params).unwrap();
    assert_eq!(net2.forward(&x, 1), &q[..]);
    assert_eq!(load_expecting(&path, &arch).unwrap(), net.params());
    // Overwriting an existing checkpoint works (atomic replace).
    save(&path, &arch, net2.params()).unwrap();
}

fn raw(
    tensors: Vec<(&str, Dtype, Vec<usize>, Vec<u8>)>,
    meta: Option<HashMap<String, String>>,
) -> Vec<u8> {
    let views: Vec<(String, TensorView)> = tensors
        .iter()
        .map(|(n, d, s, b)| (n.to_string(), TensorView::new(*d, s.clone(), b).unwrap()))
        .collect();
    safetensors::serialize(views, meta).unwrap()
}

fn meta(arch: &Arch) -> Option<HashMap<String, String>> {
    Some(HashMap::from([
        ("format".to_string(), FORMAT.to_string()),
        ("arch".to_string(), serde_json::to_string(arch).unwrap()),
    ]))
}

/// The tensors of a valid checkpoint of `small_arch`, for tampering.
fn good_tensors() -> Vec<(&'static str, Dtype, Vec<usize>, Vec<u8>)> {
    let f = |n: usize| vec![0u8; 4 * n];
    vec![
        ("conv1.weight", Dtype::F32, vec![4, 3, 3, 3], f(108)),
        ("conv1.bias", Dtype::F32, vec![4], f(4)),
        ("fc1.weight", Dtype::F32, vec![5, 64], f(320)),
        ("fc1.bias", Dtype::F32, vec![5], f(5)),
    ]
}

fn write(name: &str, bytes: &[u8]) -> PathBuf {
    let p = dir().join(name);
    std::fs::write(&p, bytes).unwrap();
    p
}

#[test]
fn rejects_bad_files() {
    let arch = small_arch();
    let valid = raw(good_tensors(), meta(&arch));
    assert!(
        load(&write("valid.safetensors", &valid)).is_ok(),
        "the untampered file loads"
    );

    let missing = dir().join("does-not-exist.safetensors");
    assert!(matches!(load(&missing), Err(CheckpointError::Io { .. })));

    for (name, bytes) in [
        ("empty", Vec::new()),
        ("garbage", b"this is not a safetensors file at all".to_vec()),
        ("truncated-header", valid[..20].to_vec()),
        ("truncated-data", valid[..valid.len() - 7].to_vec()),
        (
            "huge-header-len",
            [u64::MAX.to_le_bytes().to_vec(), valid[8..].to_vec()].concat(),
        ),
    ] {
        let r = load(&write(name, &bytes));
        assert!(
            matches!(r, Err(CheckpointError::Format { .. })),
            "{name}: {r:?}"
        );
    }

    let no_meta = raw(good_tensors(), None);
    assert!(matches!(
        load(&write("no-meta", &no_meta)),
        Err(CheckpointError::Metadata { .. })
    ));
    let mut bad_arch = meta(&arch).unwrap();
    bad_arch.insert("arch".into(), "{\"input\": [3, 8]}".into());
    let r = load(&write("bad-arch", &raw(good_tensors(), Some(bad_arch))));
    assert!(matches!(r, Err(CheckpointError::Metadata { .. })), "{r:?}");
    let mut wrong_format = meta(&arch).unwrap();
    wrong_format.insert("format".into(), "something-else".into());
    let r = load(&write(
        "wrong-format",
        &raw(good_tensors(), Some(wrong_format)),
    ));
    assert!(matches!(r, Err(CheckpointError::Metadata { .. })), "{r:?}");

    let mut t = good_tensors();
    t[2].2 = vec![5, 32, 2]; // same byte count, wrong shape
    let r = load(&write("wrong-shape", &raw(t, meta(&arch))));
    assert!(
        matches!(&r, Err(CheckpointError::Tensor { name, .. }) if name == "fc1.weight"),
        "{r:?}"
    );

    let mut t = good_tensors();
    t[1] = ("conv1.bias", Dtype::F64, vec![2], vec![0u8; 16]);
    let r = load(&write("wrong-dtype", &raw(t, meta(&arch))));
    assert!(
        matches!(&r, Err(CheckpointError::Tensor { name, .. }) if name == "conv1.bias"),
        "{r:?}"
    );

    let mut t = good_tensors();
    t.remove(3);
    let r = load(&write("missing-tensor", &raw(t, meta(&arch))));
    assert!(
        matches!(&r, Err(CheckpointError::Tensor { name, .. }) if name == "fc1.bias"),
        "{r:?}"
    );

    let mut t = good_tensors();
    t.push(("fc2.weight", Dtype::F32, vec![1], vec![0u8; 4]));
    let r = load(&write("extra-tensor", &raw(t, meta(&arch))));
    assert!(matches!(r, Err(CheckpointError::Invalid { .. })), "{r:?}");

    // A valid file of another architecture.
    let r = load_expecting(&write("other-arch", &valid), &Arch::default());
    assert!(
        matches!(r, Err(CheckpointError::ArchMismatch { .. })),
        "{r:?}"
    );
    let msg = r.unwrap_err().to_string();
    assert!(
        msg.contains("other-arch"),
        "the message names the file: {msg}"
    );

    // Saving parameters of the wrong length is refused.
    let r = save(&dir().join("wrong-len"), &arch, &[0.0; 3]);
    assert!(matches!(r, Err(CheckpointError::Invalid { .. })), "{r:?}");
}

#[test]
fn load_bytes_is_load_without_the_file() {
    let arch = small_arch();
    let valid = raw(good_tensors(), meta(&arch));
    let path = write("bytes-valid.safetensors", &valid);
    let from_file = load(&path).unwrap();
    let from_bytes = load_bytes(std::path::Path::new("<in memory>"), &valid).unwrap();
    assert_eq!(from_bytes, from_file);

    let mut t = good_tensors();
    t.remove(3);
    let r = load_bytes(std::path::Path::new("<in memory>"), &raw(t, meta(&arch)));
    assert!(
        matches!(&r, Err(CheckpointError::Tensor { name, .. }) if name == "fc1.bias"),
        "{r:?}"
    );
    let msg = r.unwrap_err().to_string();
    assert!(msg.starts_with("<in memory>: "), "names the source: {msg}");
}

/// Writes a checkpoint of the default network plus an input and its Q-values for
/// `fixtures/torch/check_checkpoint.py` (which loads the checkpoint into PyTorch's `QNet`).
/// Run: `REARRANGE_EXPORT_DIR=/tmp/x cargo test --test all nn_checkpoint:: -- --ignored`.
#[test]
#[ignore = "manual: produces files for the PyTorch-side check"]
fn export_for_pytorch_check() {
    let out = PathBuf::from(std::env::var("REARRANGE_EXPORT_DIR").expect("REARRANGE_EXPORT_DIR"));
    std::fs::create_dir_all(&out).unwrap();
    let arch = Arch::default();
    let mut net = QNet::new(&arch, 7).unwrap();
    let n = 3;
    let x: Vec<f32> = (0..n * net.input_len())
        .map(|i| ((i * 7919) % 1000) as f32 / 1000.0)
        .collect();
    let q = net.forward(&x, n).to_vec();
    save(&out.join("qnet.safetensors"), &arch, net.params()).unwrap();
    let bytes = |v: &[f32]| v.iter().flat_map(|f| f.to_le_bytes()).collect::<Vec<u8>>();
    let io = raw(
        vec![
            ("input", Dtype::F32, vec![n, 3, 128, 128], bytes(&x)),
            ("q", Dtype::F32, vec![n, 5], bytes(&q)),
        ],
        None,
    );
    std::fs::write(out.join("io.safetensors"), io).unwrap();
}

#[test]
fn averaging_is_the_elementwise_mean_in_a_fixed_order() {
    let a = [1.0f32, -2.0, 0.1, f32::MAX];
    let b = [3.0f32, 2.0, 0.2, f32::MAX];
    // f32::MAX twice would overflow in f32; the f64 sum does not.
    assert_eq!(average_params(&[&a, &b]), vec![2.0, 0.0, 0.15, f32::MAX]);
    // One vector, or the same one repeated, is itself bit for bit.
    let odd = [0.1f32, 1e-30, -7.25, 3.0e38];
    for k in 1..=5 {
        let sets = vec![&odd[..]; k];
        let mean = average_params(&sets);
        assert!(
            mean.iter()
                .zip(&odd)
                .all(|(m, o)| m.to_bits() == o.to_bits())
        );
    }
    // Three values whose f32 sum would round differently from the f64 mean.
    let (x, y, z) = ([1.0f32], [1e-8f32], [-1.0f32]);
    assert_eq!(average_params(&[&x, &y, &z]), vec![(1e-8f64 / 3.0) as f32]);
}

#[test]
fn load_average_reads_files_of_one_architecture() {
    let d = dir();
    let arch = small_arch();
    let nets: Vec<QNet> = (0..3).map(|s| QNet::new(&arch, s).unwrap()).collect();
    let paths: Vec<PathBuf> = (0..3)
        .map(|i| d.join(format!("avg-{i}.safetensors")))
        .collect();
    for (net, p) in nets.iter().zip(&paths) {
        save(p, &arch, net.params()).unwrap();
    }
    let (got_arch, mean, _) = load_average(&paths).unwrap();
    assert_eq!(got_arch, arch);
    let sets: Vec<&[f32]> = nets.iter().map(|n| n.params()).collect();
    assert_eq!(mean, average_params(&sets));
    assert_ne!(mean, nets[0].params());
    // A file of another architecture is refused by name.
    let other = Arch::default();
    let odd = d.join("avg-other.safetensors");
    save(&odd, &other, QNet::new(&other, 1).unwrap().params()).unwrap();
    let err = load_average(&[paths[0].clone(), odd.clone()]).unwrap_err();
    assert!(
        matches!(&err, CheckpointError::ArchMismatch { path, .. } if path == &odd),
        "{err}"
    );
    assert!(matches!(
        load_average(&[]),
        Err(CheckpointError::NothingToAverage)
    ));
}

#[test]
fn tags_are_kept_checked_and_absent_by_default() {
    let d = dir();
    let arch = small_arch();
    let net = QNet::new(&arch, 3).unwrap();
    let (plain, none, tagged) = (
        d.join("tags-plain.safetensors"),
        d.join("tags-none.safetensors"),
        d.join("tags-camera.safetensors"),
    );
    save(&plain, &arch, net.params()).unwrap();
    // No tags: the very bytes of `save`.
    save_tagged(&none, &arch, net.params(), &Tags::new()).unwrap();
    assert_eq!(
        std::fs::read(&plain).unwrap(),
        std::fs::read(&none).unwrap()
    );
    assert_eq!(load_tags(&plain).unwrap(), Tags::new());
    let tags = Tags::from([("camera".to_string(), "top_down".to_string())]);
    save_tagged(&tagged, &arch, net.params(), &tags).unwrap();
    assert_eq!(load_tags(&tagged).unwrap(), tags);
    assert_eq!(
        load(&tagged).unwrap().1,
        net.params(),
        "tags leave the tensors alone"
    );
    // `format` and `arch` are the format's own keys.
    for key in ["format", "arch"] {
        let bad = Tags::from([(key.to_string(), "x".to_string())]);
        let err =
            save_tagged(&d.join("tags-bad.safetensors"), &arch, net.params(), &bad).unwrap_err();
        assert!(err.to_string().contains(key), "{err}");
    }
    // Averages and ensembles never mix files of different tags, and name the odd one.
    let err = load_all(&[plain.clone(), tagged.clone()]).unwrap_err();
    assert!(
        matches!(&err, CheckpointError::Invalid { path, .. } if path == &tagged),
        "{err}"
    );
    assert!(load_average(&[tagged.clone(), tagged.clone()]).is_ok());
    assert!(load_tags(&d.join("tags-missing.safetensors")).is_err());
}
