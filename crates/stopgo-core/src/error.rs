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
    /// A position, speed or acceleration in the state is NaN or infinite (the
    /// numeric guard: the run stops rather than write a wrong number).
    #[error("not a number at t = {t_s:.3} s: vehicle {vehicle_id} ({model}) has {quantity} = {value}; the run is stopped")]
    NonFinite {
        /// Simulation time of the step that found it.
        t_s: f64,
        /// The vehicle's id.
        vehicle_id: u32,
        /// The model or controller driving it.
        model: String,
        /// The state variable (`position_m`, `speed_mps`, `accel_mps2`).
        quantity: &'static str,
        /// Its value.
        value: f64,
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

/// A number as an error message shows it: as Rust prints it, except that very large
/// and very small magnitudes are in exponent form (`1e300`, not 301 digits).
pub fn show_number(x: f64) -> String {
    let a = x.abs();
    if x.is_finite() && a != 0.0 && !(1e-4..1e9).contains(&a) {
        format!("{x:e}")
    } else {
        format!("{x}")
    }
}

#[cfg(test)]
mod tests {
    #[test]
    fn numbers_in_messages_are_short() {
        use super::show_number;
        assert_eq!(show_number(1e300), "1e300");
        assert_eq!(show_number(-1e-300), "-1e-300");
        assert_eq!(show_number(260.0), "260");
        assert_eq!(show_number(0.05), "0.05");
        assert_eq!(show_number(f64::NAN), "NaN");
        assert_eq!(show_number(f64::NEG_INFINITY), "-inf");
    }
}
