//! How AVs drive: control laws (one file each behind [`laws::Controller`]), the gap
//! sensor, and the low-level controller with its vehicle plant.

pub mod laws;
pub mod low_level;
pub mod sensing;
