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

    /// The coefficients of the fast kernel's `V`.
    pub fn coef(&self) -> OvCoef {
        let t = self.d_star.tanh();
        OvCoef {
            scale_mps: self.vm_mps / (1.0 + t),
            inv_d0_per_m: 1.0 / self.d0_m,
            d_star: self.d_star,
            tanh_d_star: t,
        }
    }

    /// dV/ds at `gap_m`.
    pub fn slope(&self, gap_m: f64) -> f64 {
        let c = (gap_m / self.d0_m - self.d_star).cosh();
        self.vm_mps / (self.d0_m * (1.0 + self.d_star.tanh()) * c * c)
    }
}

/// `V(s) = scale (tanh(s / d0 - d*) + tanh(d*))` precomputed for the kernels, with
/// [`crate::numeric::fastmath::tanh`]: within 4e-15 m/s of [`OptimalVelocity::speed`] at the
/// paper's parameters (`Vm` times a few ulp).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OvCoef {
    /// `Vm / (1 + tanh(d*))` in m/s.
    pub scale_mps: f64,
    /// `1 / d0` in 1/m.
    pub inv_d0_per_m: f64,
    /// `d*`.
    pub d_star: f64,
    /// `tanh(d*)`.
    pub tanh_d_star: f64,
}

impl OvCoef {
    /// The optimal velocity at `gap_m`, branch-free.
    #[inline(always)]
    pub fn speed(&self, gap_m: f64) -> f64 {
        self.scale_mps
            * (crate::numeric::fastmath::tanh(gap_m * self.inv_d0_per_m - self.d_star)
                + self.tanh_d_star)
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
