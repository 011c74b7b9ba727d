//! Small helpers shared by every part of the crate.

pub mod atomic;

pub use atomic::write_atomic;
