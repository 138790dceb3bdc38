//! stopgo core: a traffic engine with human driver models, AV controllers, metrics and
//! fuel models, after Stern et al. 2018.
//!
//! The folders are its layers, each using only those above it in this list:
//!
//! - [`error`], [`random`], [`numeric`], [`threads`]: errors, the named random streams,
//!   vector kernels and fast functions, thread counts capped at what the work can use;
//! - [`network`]: the road the vehicles move on;
//! - [`vehicle`]: what a vehicle is (role, fleet, fuel and energy models);
//! - [`behaviour`]: how humans drive (car-following models, driver noise);
//! - [`control`]: how AVs drive (control laws, sensing, low-level control and plant);
//! - [`scenario`]: everything that defines a run, as a TOML file;
//! - [`observe`]: what a run hands out (frames, observers, trajectories, outcomes);
//! - [`engine`]: the step and its stages, over the state of the vehicles;
//! - [`analysis`]: the paper's metrics, online and in batch, waves, stability;
//! - [`study`]: many runs: seed studies, sweeps, the soak test.
#![warn(missing_docs)]

pub mod analysis;
pub mod behaviour;
pub mod control;
pub mod engine;
pub mod error;
pub mod network;
pub mod numeric;
pub mod observe;
pub mod random;
mod registry;
pub mod scenario;
pub mod study;
pub mod threads;
pub mod toml_path;
pub mod vehicle;

pub use engine::Sim;
pub use error::{Result, StopgoError};
pub use observe::outcome::{CollisionRecord, RunOutcome};
pub use observe::trajectory::Trajectory;
pub use observe::{Frame, Observer};
pub use scenario::Scenario;
