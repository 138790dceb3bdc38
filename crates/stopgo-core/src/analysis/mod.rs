//! Analysis: the paper's metrics in batch and online, waves, linear stability.

pub mod metrics;
pub mod online;
pub mod panel;
pub mod paper;
pub mod stability;
pub mod summary;
pub mod waves;
