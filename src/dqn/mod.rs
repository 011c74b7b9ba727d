//! The learning system of the paper's Algorithm 1 (issue 5).
