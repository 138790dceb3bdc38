//! The AV's gap sensor: sampled at its own rate (30 Hz in the paper), optionally
//! noisy, smoothed and differentiated for the velocity difference dv.

use rand::Rng;
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;
use serde::{Deserialize, Serialize};

/// Sensor settings.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SensingSpec {
    /// Ideal sensing: exact gap and dv at every tick (for tests).
    pub ideal: bool,
    /// Sample rate in Hz (paper: 30 Hz).
    pub rate_hz: f64,
    /// Standard deviation of white measurement noise on the gap, in m.
    pub gap_noise_m: f64,
    /// Length of the smoothing window in s: a least-squares line through the
    /// samples in the window gives the smoothed gap and its slope dv.
    pub window_s: f64,
}

impl Default for SensingSpec {
    fn default() -> Self {
        Self {
            ideal: false,
            rate_hz: 30.0,
            gap_noise_m: 0.0,
            window_s: 0.3,
        }
    }
}

impl SensingSpec {
    /// Validates the settings; the error names the field.
    pub fn validate(&self) -> Result<(), (&'static str, String)> {
        if !(self.rate_hz.is_finite() && self.rate_hz > 0.0) {
            return Err(("rate_hz", format!("must be positive, got {}", self.rate_hz)));
        }
        if !(self.gap_noise_m.is_finite() && self.gap_noise_m >= 0.0) {
            return Err((
                "gap_noise_m",
                format!("must be >= 0, got {}", self.gap_noise_m),
            ));
        }
        if !(self.window_s.is_finite() && self.window_s > 0.0) {
            return Err((
                "window_s",
                format!("must be positive, got {}", self.window_s),
            ));
        }
        Ok(())
    }
}

/// A gap sensor with a fixed-size sample buffer (no allocation after construction).
#[derive(Debug, Clone)]
pub struct GapSensor {
    spec: SensingSpec,
    t: Vec<f64>,
    g: Vec<f64>,
    head: usize,
    len: usize,
    next_sample_s: f64,
    rng: ChaCha8Rng,
}

impl GapSensor {
    /// A sensor with its own random stream for measurement noise.
    pub fn new(spec: SensingSpec, rng: ChaCha8Rng) -> Self {
        let cap = ((spec.window_s * spec.rate_hz).round() as usize).max(2);
        Self {
            spec,
            t: vec![0.0; cap],
            g: vec![0.0; cap],
            head: 0,
            len: 0,
            next_sample_s: f64::NEG_INFINITY,
            rng,
        }
    }

    /// Offers the true gap at time `t_s`; a sample is taken when one is due.
    pub fn observe(&mut self, t_s: f64, true_gap_m: f64) {
        if self.spec.ideal || t_s + 1e-9 < self.next_sample_s {
            return;
        }
        let period = 1.0 / self.spec.rate_hz;
        self.next_sample_s = if self.next_sample_s.is_finite() {
            let mut n = self.next_sample_s + period;
            while n <= t_s + 1e-9 {
                n += period;
            }
            n
        } else {
            t_s + period
        };
        let noise = if self.spec.gap_noise_m > 0.0 {
            let z: f64 = self.rng.sample(StandardNormal);
            self.spec.gap_noise_m * z
        } else {
            0.0
        };
        let cap = self.t.len();
        self.t[self.head] = t_s;
        self.g[self.head] = true_gap_m + noise;
        self.head = (self.head + 1) % cap;
        self.len = (self.len + 1).min(cap);
    }

    /// The sensed gap and dv; ideal sensing returns the truth.
    pub fn estimate(&self, true_gap_m: f64, true_dv_mps: f64) -> (f64, f64) {
        if self.spec.ideal || self.len == 0 {
            return (true_gap_m, if self.spec.ideal { true_dv_mps } else { 0.0 });
        }
        let cap = self.t.len();
        let idx = |k: usize| (self.head + cap - self.len + k) % cap;
        let n = self.len as f64;
        let (mut st, mut sg) = (0.0, 0.0);
        for k in 0..self.len {
            st += self.t[idx(k)];
            sg += self.g[idx(k)];
        }
        let (tm, gm) = (st / n, sg / n);
        let (mut sxy, mut sxx) = (0.0, 0.0);
        for k in 0..self.len {
            let dt = self.t[idx(k)] - tm;
            sxy += dt * (self.g[idx(k)] - gm);
            sxx += dt * dt;
        }
        let slope = if sxx > 0.0 { sxy / sxx } else { 0.0 };
        let t_last = self.t[idx(self.len - 1)];
        (gm + slope * (t_last - tm), slope)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn recovers_a_linear_gap_and_its_slope() {
        let mut s = GapSensor::new(SensingSpec::default(), ChaCha8Rng::seed_from_u64(1));
        let mut t = 0.0;
        while t < 2.0 {
            s.observe(t, 20.0 - 1.5 * t);
            t += 0.01;
        }
        let (g, dv) = s.estimate(0.0, 0.0);
        assert!((dv + 1.5).abs() < 1e-9, "dv {dv}");
        assert!((g - (20.0 - 1.5 * 1.99)).abs() < 0.05, "gap {g}");
    }

    #[test]
    fn samples_at_its_own_rate() {
        let mut s = GapSensor::new(
            SensingSpec {
                window_s: 10.0,
                ..Default::default()
            },
            ChaCha8Rng::seed_from_u64(1),
        );
        let mut t = 0.0;
        for _ in 0..1000 {
            s.observe(t, 1.0);
            t += 0.001;
        }
        // 1 s at 30 Hz: 30 samples.
        assert_eq!(s.len, 30);
    }
}
