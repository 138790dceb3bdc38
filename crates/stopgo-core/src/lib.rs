//! stopgo core: a ring-road traffic engine with human driver models, AV
//! controllers, metrics and fuel models, after Stern et al. 2018.
#![warn(missing_docs)]

pub mod controllers;
pub mod counter_rng;
pub mod engine;
pub mod error;
pub mod fastmath;
pub mod fleet;
pub mod fuel;
pub mod lowlevel;
pub mod metrics;
pub mod models;
pub mod noise;
pub mod observer;
pub mod online;
pub mod panel;
pub mod paper;
pub mod pass;
mod registry;
pub mod road;
pub mod scenario;
pub mod sensing;
pub mod simd;
pub mod soak;
pub mod stability;
pub mod study;
pub mod sweep;
pub mod threads;
pub mod trajectory;
pub mod waves;

pub use engine::{RunOutcome, Sim};
pub use error::{Result, StopgoError};
pub use observer::{Frame, Observer};
pub use scenario::Scenario;
pub use trajectory::Trajectory;
