//! Evaluating policies: success rates and their confidence intervals (paper Sec. V-E).

pub mod stats;

pub use stats::{Interval, Z95, wilson};
