//! VT-Micro (Ahn, Rakha, Trani, Van Aerde 2002), composite light-duty car (models.md).
//!
//! `F [l/s] = exp(sum_{i,j=0..3} K[i][j] s^i a^j)`, s in km/h, a in km/h/s,
//! K = Lp for a >= 0 and Mn for a < 0.

use super::FuelModel;

/// The default clip of hard deceleration, km/h/s.
pub const DEFAULT_MIN_ACCEL_KMH_PER_S: f64 = -5.0;
/// The default clip of hard acceleration, km/h/s (about 3.3 m/s^2).
pub const DEFAULT_MAX_ACCEL_KMH_PER_S: f64 = 12.0;

/// Coefficients for a >= 0 (rows: speed power 0..3, columns: acceleration power 0..3).
pub const LP: [[f64; 4]; 4] = [
    [-7.73452, 0.22946, -0.00561, 9.773e-5],
    [0.02799, 0.0068, -7.7221e-4, 8.38e-6],
    [-2.228e-4, -4.402e-5, 7.90e-7, 8.17e-7],
    [1.09e-6, 4.80e-8, 3.27e-8, -7.79e-9],
];

/// Coefficients for a < 0.
pub const MN: [[f64; 4]; 4] = [
    [-7.73452, -0.01799, -0.00427, 1.8829e-4],
    [0.02804, 0.00772, 8.3744e-4, -3.387e-5],
    [-2.1988e-4, -5.219e-5, -7.44e-6, 2.77e-7],
    [1.08e-6, 2.47e-7, 4.87e-8, 3.79e-10],
];

/// VT-Micro with a clip of hard deceleration.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct VtMicro {
    /// Accelerations below this (km/h/s) are clipped to it.
    pub min_accel_kmh_per_s: f64,
    /// Accelerations above this (km/h/s) are clipped to it.
    pub max_accel_kmh_per_s: f64,
}

impl Default for VtMicro {
    fn default() -> Self {
        Self {
            min_accel_kmh_per_s: DEFAULT_MIN_ACCEL_KMH_PER_S,
            max_accel_kmh_per_s: DEFAULT_MAX_ACCEL_KMH_PER_S,
        }
    }
}

impl FuelModel for VtMicro {
    fn name(&self) -> String {
        "vt-micro".into()
    }
    fn key(&self) -> String {
        format!(
            "vt-micro {:?} {:?}",
            self.min_accel_kmh_per_s, self.max_accel_kmh_per_s
        )
    }
    fn rate_l_per_s(&self, v_mps: f64, a_mps2: f64) -> f64 {
        let s = v_mps.max(0.0) * 3.6;
        let a = (a_mps2 * 3.6).clamp(self.min_accel_kmh_per_s, self.max_accel_kmh_per_s);
        let k = if a >= 0.0 { &LP } else { &MN };
        let mut e = 0.0;
        let mut si = 1.0;
        for row in k {
            let mut aj = 1.0;
            for c in row {
                e += c * si * aj;
                aj *= a;
            }
            si *= s;
        }
        e.exp()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn steady_speeds_match_reference() {
        let m = VtMicro::default();
        for (v, want) in [(5.0, 13.6), (7.0, 11.2), (10.0, 9.45)] {
            let got = m.steady_l_per_100km(v);
            assert!((got - want).abs() / want < 0.02, "{v} m/s: {got}");
        }
    }

    #[test]
    fn hard_braking_is_clipped() {
        let m = VtMicro::default();
        assert_eq!(m.rate_l_per_s(7.0, -6.0), m.rate_l_per_s(7.0, -5.0 / 3.6));
        assert!(m.rate_l_per_s(7.0, 1.0) > m.rate_l_per_s(7.0, 0.0));
    }
}
