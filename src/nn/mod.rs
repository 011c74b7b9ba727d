//! The neural-network engine: layers with manual backprop, Adam, checkpoints (issue 4).
