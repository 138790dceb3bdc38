//! Bando's optimal velocity function, shared by OVM and OV-FTL.

use serde::{Deserialize, Serialize};

/// `V(s) = Vm [tanh(s/d0 - d*) + tanh(d*)] / (1 + tanh(d*))` (models.md).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct OptimalVelocity {
    /// Maximum speed Vm in m/s.
    pub vm_mps: f64,
    /// Length scale d0 in m.
    pub d0_m: f64,
    /// Dimensionless offset d*.
    pub d_star: f64,
}

impl OptimalVelocity {
    /// The optimal velocity at gap `gap_m`.
    #[inline]
    pub fn speed(&self, gap_m: f64) -> f64 {
        let t = self.d_star.tanh();
        self.vm_mps * ((gap_m / self.d0_m - self.d_star).tanh() + t) / (1.0 + t)
    }

    /// dV/ds at `gap_m`.
    pub fn slope(&self, gap_m: f64) -> f64 {
        let c = (gap_m / self.d0_m - self.d_star).cosh();
        self.vm_mps / (self.d0_m * (1.0 + self.d_star.tanh()) * c * c)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shape() {
        let ov = OptimalVelocity {
            vm_mps: 8.9368,
            d0_m: 2.2146,
            d_star: 2.815,
        };
        assert!(ov.speed(0.0).abs() < 1e-12);
        assert!((ov.speed(1e6) - ov.vm_mps).abs() < 1e-9);
        // models.md: about 6.5 m/s at the 21-car ring's mean gap of 7.33 m.
        assert!((ov.speed(7.33) - 6.5).abs() < 0.05, "{}", ov.speed(7.33));
        let h = 1e-6;
        let num = (ov.speed(7.0 + h) - ov.speed(7.0 - h)) / (2.0 * h);
        assert!((num - ov.slope(7.0)).abs() < 1e-6);
    }
}
