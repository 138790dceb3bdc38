//! The CIRCLES simplified polynomial fuel models (v1.0; models.md).
//!
//! `f [g/s] = c0 + c1 v + c2 v^2 + c3 v^3 + p0 a + p1 a v + p2 a v^2 + q0 a+^2 + q1 a+^2 v`,
//! `a+ = max(a, -(p0 + p1 v + p2 v^2) / (2 (q0 + q1 v)))`; `f = max(f, beta0)` for v <= vc;
//! `f = 0` when v > vc and `a <= a0 + a1 v + a3 v^2` (fuel cut). Gasoline 745 g/l.

use super::FuelModel;
use serde::{Deserialize, Serialize};

/// Density of gasoline in g/l.
pub const GASOLINE_G_PER_L: f64 = 745.0;

/// The vehicle classes with published coefficients.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum CirclesClass {
    /// Midsize sedan.
    MidsizeSedan,
    /// Midsize SUV.
    MidsizeSuv,
    /// Pickup truck.
    Pickup,
}

/// A CIRCLES polynomial model.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Circles {
    /// Class.
    pub class: CirclesClass,
    beta0: f64,
    c: [f64; 4],
    p: [f64; 3],
    q: [f64; 2],
    vc: f64,
    cut: [f64; 3],
}

impl Circles {
    /// The model of `class`.
    pub fn new(class: CirclesClass) -> Self {
        match class {
            CirclesClass::MidsizeSedan => Self {
                class,
                beta0: 0.1271,
                c: [0.19829, 0.021122, 0.0, 2.7801e-5],
                p: [0.23956, 0.0080592, 0.0027737],
                q: [0.0, 0.050556],
                vc: 5.07,
                cut: [-0.15742, -3.7876e-4, -2.2957e-4],
            },
            CirclesClass::MidsizeSuv => Self {
                class,
                beta0: 0.1637,
                c: [0.22498, 0.021292, 0.0, 3.7654e-5],
                p: [0.17419, 0.094617, 7.1347e-4],
                q: [0.0, 0.02884],
                vc: 9.16,
                cut: [-0.26854, -0.0015267, -3.2843e-4],
            },
            CirclesClass::Pickup => Self {
                class,
                beta0: 0.1999,
                c: [0.26318, 0.023432, 0.0, 5.5207e-5],
                p: [0.23805, 0.10287, 0.0012594],
                q: [0.0, 0.030277],
                vc: 11.0,
                cut: [-0.26463, -0.0013822, -3.9814e-4],
            },
        }
    }

    /// Fuel rate in g/s.
    pub fn rate_g_per_s(&self, v_mps: f64, a_mps2: f64) -> f64 {
        let v = v_mps.max(0.0);
        let a = a_mps2;
        if v < 0.1 && a.abs() < 0.01 {
            return self.beta0;
        }
        if v > self.vc && a <= self.cut[0] + self.cut[1] * v + self.cut[2] * v * v {
            return 0.0;
        }
        let lin = self.p[0] + self.p[1] * v + self.p[2] * v * v;
        let quad = self.q[0] + self.q[1] * v;
        let a_plus = if quad > 0.0 {
            a.max(-lin / (2.0 * quad))
        } else {
            a
        };
        let f = self.c[0]
            + self.c[1] * v
            + self.c[2] * v * v
            + self.c[3] * v * v * v
            + lin * a
            + quad * a_plus * a_plus;
        if v <= self.vc {
            f.max(self.beta0)
        } else {
            f.max(0.0)
        }
    }
}

impl FuelModel for Circles {
    fn key(&self) -> String {
        format!("{} {:?}", self.name(), self)
    }
    fn name(&self) -> String {
        match self.class {
            CirclesClass::MidsizeSedan => "circles-midsize-sedan",
            CirclesClass::MidsizeSuv => "circles-midsize-suv",
            CirclesClass::Pickup => "circles-pickup",
        }
        .into()
    }
    fn rate_l_per_s(&self, v_mps: f64, a_mps2: f64) -> f64 {
        self.rate_g_per_s(v_mps, a_mps2) / GASOLINE_G_PER_L
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sedan_steady_speeds_match_reference() {
        let m = Circles::new(CirclesClass::MidsizeSedan);
        for (v, want) in [(5.0, 8.3), (7.0, 6.8), (10.0, 5.9)] {
            let got = m.steady_l_per_100km(v);
            assert!((got - want).abs() / want < 0.03, "{v} m/s: {got}");
        }
    }

    #[test]
    fn idle_and_fuel_cut() {
        let m = Circles::new(CirclesClass::Pickup);
        assert_eq!(m.rate_g_per_s(0.0, 0.0), 0.1999);
        assert_eq!(m.rate_g_per_s(12.0, -1.0), 0.0);
        assert!(m.rate_g_per_s(3.0, -2.0) >= 0.1999);
        for class in [
            CirclesClass::MidsizeSedan,
            CirclesClass::MidsizeSuv,
            CirclesClass::Pickup,
        ] {
            let m = Circles::new(class);
            assert!(m.rate_g_per_s(8.0, 1.0) > m.rate_g_per_s(8.0, 0.0));
        }
    }
}
