//! Small helpers shared by every part of the crate.

pub mod atomic;

pub use atomic::write_atomic;

/// `true` if `dir` exists and holds at least one entry: a run directory is never written into
/// then (a run is never overwritten).
pub fn is_nonempty_dir(dir: &std::path::Path) -> std::io::Result<bool> {
    Ok(dir.exists() && std::fs::read_dir(dir)?.next().is_some())
}
