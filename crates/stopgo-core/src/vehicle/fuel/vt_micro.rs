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
    /// As [`FuelModel::rate_l_per_h`] for each member: the exponents of a chunk of
    /// vehicles in one vectorised loop ([`exponents`], the same operations in the same
    /// order, so the same bits), then `exp` of each.
    fn rates_l_per_h(&self, members: &[usize], v_mps: &[f64], a_mps2: &[f64], out: &mut [f64]) {
        let (lo, hi) = (self.min_accel_kmh_per_s, self.max_accel_kmh_per_s);
        if lo.is_nan() || hi.is_nan() || lo > hi {
            // `f64::clamp`'s own check of the bounds, vehicle by vehicle.
            for &i in members {
                out[i] = self.rate_l_per_h(v_mps[i], a_mps2[i]);
            }
            return;
        }
        const CHUNK: usize = 64;
        let (mut s, mut a, mut e) = ([0.0f64; CHUNK], [0.0f64; CHUNK], [0.0f64; CHUNK]);
        for idx in members.chunks(CHUNK) {
            let m = idx.len();
            for (k, &i) in idx.iter().enumerate() {
                s[k] = v_mps[i].max(0.0) * 3.6;
                a[k] = (a_mps2[i] * 3.6).clamp(lo, hi);
            }
            exponents(&s[..m], &a[..m], &mut e[..m]);
            for (k, &i) in idx.iter().enumerate() {
                out[i] = 3600.0 * e[k].exp();
            }
        }
    }
}

crate::numeric::simd::dispatched! {
    /// The exponent `sum K[i][j] s^i a^j` of each vehicle (s in km/h, a in km/h/s,
    /// clipped), as [`VtMicro::rate_l_per_s`] sums it, both tables evaluated and the one
    /// of the acceleration's sign kept, so that the loop vectorises.
    fn exponents(s: &[f64], a: &[f64], e: &mut [f64]) {
        let m = e.len().min(s.len()).min(a.len());
        let (s, a, e) = (&s[..m], &a[..m], &mut e[..m]);
        for k in 0..m {
            let (sk, ak) = (s[k], a[k]);
            let pos = ak >= 0.0;
            let mut sum = 0.0;
            let mut si = 1.0;
            for r in 0..4 {
                let mut aj = 1.0;
                for c in 0..4 {
                    let coef = if pos { LP[r][c] } else { MN[r][c] };
                    sum += coef * si * aj;
                    aj *= ak;
                }
                si *= sk;
            }
            e[k] = sum;
        }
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

    /// The chunked, vectorised rates are the vehicle-by-vehicle rates, bit for bit
    /// (speeds and accelerations on a grid past both clips, negative, zero and NaN).
    #[test]
    fn group_rates_are_the_single_rates() {
        let m = VtMicro::default();
        let mut v = Vec::new();
        let mut a = Vec::new();
        for i in 0..41 {
            for j in 0..37 {
                v.push(i as f64 * 0.9 - 2.0);
                a.push(j as f64 * 0.25 - 4.5);
            }
        }
        v.extend([f64::NAN, 3.0, -0.0, 0.0]);
        a.extend([0.5, f64::NAN, -0.0, 0.0]);
        let n = v.len();
        // Every vehicle, and every third in a second group (chunk remainders).
        for members in [(0..n).collect::<Vec<_>>(), (0..n).step_by(3).collect()] {
            let mut out = vec![f64::NAN; n];
            m.rates_l_per_h(&members, &v, &a, &mut out);
            for &i in &members {
                assert_eq!(
                    out[i].to_bits(),
                    m.rate_l_per_h(v[i], a[i]).to_bits(),
                    "v {} a {}",
                    v[i],
                    a[i]
                );
            }
        }
    }

    #[test]
    fn hard_braking_is_clipped() {
        let m = VtMicro::default();
        assert_eq!(m.rate_l_per_s(7.0, -6.0), m.rate_l_per_s(7.0, -5.0 / 3.6));
        assert!(m.rate_l_per_s(7.0, 1.0) > m.rate_l_per_s(7.0, 0.0));
    }
}
