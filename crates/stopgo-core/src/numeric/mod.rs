//! Numeric kernels: vector-instruction dispatch and fast, branch-free functions.

pub mod fastmath;
pub mod simd;
