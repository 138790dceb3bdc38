//! Typed errors of the core library.

use thiserror::Error;

/// Every error the core library returns.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum StopgoError {
    /// A scenario (file or built-in) could not be parsed.
    #[error("{source_name}: {message}")]
    ScenarioParse {
        /// The file name or built-in scenario name.
        source_name: String,
        /// What is wrong, with the field path and position where known.
        message: String,
    },
    /// A scenario parsed but holds an invalid value.
    #[error("{source_name}: field `{field}`: {message}")]
    ScenarioInvalid {
        /// The file name or built-in scenario name.
        source_name: String,
        /// The dotted path of the offending field.
        field: String,
        /// What is wrong with it.
        message: String,
    },
    /// Two vehicles touched or overlapped (gap <= 0).
    #[error("collision at t = {t_s:.3} s: vehicle {follower_id} ran into vehicle {leader_id} (gap {gap_m:.3} m)")]
    Collision {
        /// Simulation time of the first step with gap <= 0.
        t_s: f64,
        /// Identifier of the following (colliding) vehicle.
        follower_id: u32,
        /// Identifier of the vehicle that was hit.
        leader_id: u32,
        /// The gap at detection (<= 0).
        gap_m: f64,
    },
    /// An unknown built-in name (scenario, model, controller).
    #[error("unknown {what} `{name}` (known: {known})")]
    Unknown {
        /// The kind of thing looked up.
        what: &'static str,
        /// The name asked for.
        name: String,
        /// The names that exist.
        known: String,
    },
    /// Invalid input to a function (data, metrics, controllers).
    #[error("{0}")]
    Invalid(String),
}

/// Result alias of the core library.
pub type Result<T> = std::result::Result<T, StopgoError>;
