//! What a vehicle is: its role, the paper's fleet, its fuel and energy models, and its
//! ballistic motion over a step.

pub mod fleet;
pub mod fuel;

/// Whether a vehicle is human-driven or automated.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Role {
    /// A human-driven vehicle.
    Human,
    /// A vehicle that is automated at some time in the run (the AV).
    Av,
}

impl Role {
    /// The name written to files.
    pub fn as_str(&self) -> &'static str {
        match self {
            Role::Human => "human",
            Role::Av => "av",
        }
    }
    /// Parses a role name.
    pub fn parse(s: &str) -> Option<Role> {
        match s.trim().to_ascii_lowercase().as_str() {
            "human" => Some(Role::Human),
            "av" => Some(Role::Av),
            _ => None,
        }
    }
}

/// Ballistic advance by `tau` with v >= 0: returns (x, v).
#[inline(always)]
pub(crate) fn advance(x: f64, v: f64, a: f64, tau: f64) -> (f64, f64) {
    let vn = v + a * tau;
    if vn >= 0.0 {
        (x + v * tau + 0.5 * a * tau * tau, vn)
    } else {
        (x - v * v / (2.0 * a), 0.0)
    }
}
