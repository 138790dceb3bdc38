//! MOBIL, "minimizing overall braking induced by lane changes" (Kesting, Treiber and
//! Helbing 2007, Transp. Res. Rec. 1999, 86-94), with the speed-dependent safe braking of
//! traffic-simulation.de (movsim/traffic-simulation-de, js/models.js).
//!
//! Safety: both gaps after the change are at least `min_gap_m`, and the new follower's
//! acceleration after it, a'_n, and the driver's own, a'_c, are at least -b_safe (the paper
//! bounds a'_n; a'_c too keeps a driver from cutting in close behind a much slower leader;
//! a mandatory change uses `mandatory_safe_decel_mps2` where that is larger), where
//! b_safe = (v / v0) `safe_decel_mps2` + (1 - v / v0) `safe_decel_max_mps2`
//! (the two equal by default: a constant b_safe). Incentive (eq. 6 of the paper, with
//! the keep-right bias Δb on the side it favours):
//!
//! a'_c - a_c + p ((a'_n - a_n) + (a'_o - a_o)) > a_thr - Δb (to the right)
//! a'_c - a_c + p ((a'_n - a_n) + (a'_o - a_o)) > a_thr + Δb (to the left)
//!
//! A mandatory change (the own lane ends ahead) needs safety only. The incentive returned
//! is the left side less the right, the larger the more wanted.

use super::{LaneChanging, Situation};
use serde::{Deserialize, Serialize};

/// MOBIL.
pub struct Mobil;

/// The default b_safe of a mandatory change, m/s^2.
pub const MANDATORY_B_SAFE: f64 = 6.0;

/// MOBIL's parameters.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MobilParams {
    /// Politeness p: the weight of the followers' gains and losses (0: selfish).
    pub politeness: f64,
    /// Threshold a_thr, m/s^2: the least advantage worth a change.
    pub threshold_mps2: f64,
    /// Keep-right bias Δb, m/s^2 (negative: keep left).
    pub bias_right_mps2: f64,
    /// b_safe at the desired speed, m/s^2: the hardest braking a change may impose on the
    /// new follower.
    pub safe_decel_mps2: f64,
    /// b_safe at rest, m/s^2 (traffic-simulation.de: 17; by default `safe_decel_mps2`, so
    /// b_safe is the same at every speed).
    pub safe_decel_max_mps2: Option<f64>,
    /// b_safe of a mandatory change (its lane ends ahead), m/s^2: a driver that must leave
    /// its lane accepts a harder braking of the new follower (traffic-simulation.de gives
    /// mandatory changes a b_safe of their own).
    pub mandatory_safe_decel_mps2: f64,
    /// The least bumper-to-bumper gap ahead and behind after a change, m.
    pub min_gap_m: f64,
    /// The least time between two changes of one driver, s.
    pub cooldown_s: f64,
    /// How long a change takes, s (0: instantaneous, as SUMO's default): during it the
    /// vehicle is a leader on both lanes, and it cannot change again.
    pub duration_s: f64,
}

impl Default for MobilParams {
    fn default() -> Self {
        MobilParams {
            politeness: 0.1,
            threshold_mps2: 0.4,
            bias_right_mps2: 0.05,
            safe_decel_mps2: 4.0,
            safe_decel_max_mps2: None,
            mandatory_safe_decel_mps2: MANDATORY_B_SAFE,
            min_gap_m: 2.0,
            cooldown_s: 4.0,
            duration_s: 0.0,
        }
    }
}

impl MobilParams {
    /// b_safe at speed `v_mps` for a driver whose desired speed is `v0_mps`, m/s^2.
    pub fn safe_decel_at(&self, v_mps: f64, v0_mps: f64) -> f64 {
        match self.safe_decel_max_mps2 {
            Some(max) if v0_mps > 0.0 => {
                let r = (v_mps / v0_mps).clamp(0.0, 1.0);
                r * self.safe_decel_mps2 + (1.0 - r) * max
            }
            _ => self.safe_decel_mps2,
        }
    }

    /// The b_safe that applies to `s`, m/s^2: `mandatory_safe_decel_mps2` for a mandatory
    /// change (at least the discretionary one), the speed-dependent one otherwise.
    pub fn b_safe(&self, s: &Situation) -> f64 {
        let b = self.safe_decel_at(s.v_mps, s.v0_mps);
        if s.mandatory {
            b.max(self.mandatory_safe_decel_mps2)
        } else {
            b
        }
    }

    /// MOBIL's safety criterion on `s`, with the driver's own braking behind its new
    /// leader held to b_safe as well (as movsim and SUMO check the changer's own gap).
    pub fn safe(&self, s: &Situation) -> bool {
        let b = self.b_safe(s);
        s.gap_ahead_m >= self.min_gap_m
            && s.gap_behind_m >= self.min_gap_m
            && s.accel_after_mps2 >= -b
            && s.new_follower.is_none_or(|n| n.after_mps2 >= -b)
    }

    /// MOBIL's advantage on `s` less its threshold and bias (positive: change).
    pub fn advantage_mps2(&self, s: &Situation) -> f64 {
        let gain =
            |f: Option<super::FollowerChange>| f.map_or(0.0, |f| f.after_mps2 - f.before_mps2);
        let own = s.accel_after_mps2 - s.accel_mps2;
        let others = gain(s.new_follower) + gain(s.old_follower);
        let bias = if s.to_right {
            self.bias_right_mps2
        } else {
            -self.bias_right_mps2
        };
        own + self.politeness * others - self.threshold_mps2 + bias
    }
}

impl LaneChanging for Mobil {
    type Params = MobilParams;
    const NAME: &'static str = "mobil";
    fn decide(p: &MobilParams, s: &Situation) -> Option<f64> {
        if !p.safe(s) {
            return None;
        }
        let adv = p.advantage_mps2(s);
        if s.mandatory {
            // Safety alone; the most wanted of any discretionary change.
            return Some(adv.max(0.0) + 1e3);
        }
        (adv > 0.0).then_some(adv)
    }
    fn cooldown_s(p: &MobilParams) -> f64 {
        p.cooldown_s
    }
    fn uses_desired_speed(p: &MobilParams) -> bool {
        p.safe_decel_max_mps2.is_some()
    }
    fn min_gap_m(p: &MobilParams) -> f64 {
        p.min_gap_m
    }
    fn duration_s(p: &MobilParams) -> f64 {
        p.duration_s
    }
    fn validate(p: &MobilParams) -> Result<(), (&'static str, String)> {
        let finite_nonneg = |name: &'static str, x: f64| {
            if x.is_finite() && x >= 0.0 {
                Ok(())
            } else {
                Err((name, format!("must be a finite number at least 0, got {x}")))
            }
        };
        finite_nonneg("politeness", p.politeness)?;
        finite_nonneg("threshold_mps2", p.threshold_mps2)?;
        finite_nonneg("min_gap_m", p.min_gap_m)?;
        finite_nonneg("cooldown_s", p.cooldown_s)?;
        finite_nonneg("duration_s", p.duration_s)?;
        if !p.bias_right_mps2.is_finite() {
            return Err((
                "bias_right_mps2",
                format!("must be finite, got {}", p.bias_right_mps2),
            ));
        }
        if !(p.safe_decel_mps2.is_finite() && p.safe_decel_mps2 > 0.0) {
            return Err((
                "safe_decel_mps2",
                format!(
                    "b_safe must be a finite number above 0, got {}",
                    p.safe_decel_mps2
                ),
            ));
        }
        if !(p.mandatory_safe_decel_mps2.is_finite() && p.mandatory_safe_decel_mps2 > 0.0) {
            return Err((
                "mandatory_safe_decel_mps2",
                format!(
                    "must be a finite number above 0, got {}",
                    p.mandatory_safe_decel_mps2
                ),
            ));
        }
        if let Some(m) = p.safe_decel_max_mps2 {
            if !(m.is_finite() && m >= p.safe_decel_mps2) {
                return Err((
                    "safe_decel_max_mps2",
                    format!(
                        "must be finite and at least safe_decel_mps2 ({}), got {m}",
                        p.safe_decel_mps2
                    ),
                ));
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::super::FollowerChange;
    use super::*;

    fn situation() -> Situation {
        Situation {
            v_mps: 20.0,
            v0_mps: 30.0,
            accel_mps2: -0.5,
            accel_after_mps2: 0.5,
            new_follower: Some(FollowerChange {
                before_mps2: 0.2,
                after_mps2: -1.0,
            }),
            old_follower: Some(FollowerChange {
                before_mps2: -0.3,
                after_mps2: 0.1,
            }),
            gap_ahead_m: 30.0,
            gap_behind_m: 20.0,
            to_right: false,
            mandatory: false,
        }
    }

    #[test]
    fn the_incentive_is_the_papers_inequality() {
        let p = MobilParams::default();
        let s = situation();
        // 1.0 + 0.1 * (-1.2 + 0.4) - 0.4 - 0.05 = 0.47
        let adv = p.advantage_mps2(&s);
        assert!((adv - 0.47).abs() < 1e-12, "{adv}");
        assert_eq!(Mobil::decide(&p, &s), Some(adv));
        // To the right the bias helps: + 0.1.
        let right = Situation {
            to_right: true,
            ..s
        };
        assert!((p.advantage_mps2(&right) - 0.57).abs() < 1e-12);
        // A selfish driver with no gain stays.
        let stay = Situation {
            accel_after_mps2: -0.4,
            ..s
        };
        assert_eq!(Mobil::decide(&p, &stay), None);
    }

    #[test]
    fn safety_refuses_hard_braking_and_short_gaps() {
        let p = MobilParams::default();
        let s = situation();
        let hard = Situation {
            new_follower: Some(FollowerChange {
                before_mps2: 0.0,
                after_mps2: -4.01,
            }),
            ..s
        };
        assert_eq!(Mobil::decide(&p, &hard), None);
        assert_eq!(
            Mobil::decide(
                &p,
                &Situation {
                    gap_behind_m: 1.9,
                    ..s
                }
            ),
            None
        );
        assert_eq!(
            Mobil::decide(
                &p,
                &Situation {
                    gap_ahead_m: 1.9,
                    ..s
                }
            ),
            None
        );
        // Mandatory: wanted whatever the advantage, where safe.
        let must = Situation {
            accel_after_mps2: -3.0,
            mandatory: true,
            ..s
        };
        assert!(Mobil::decide(&p, &must).is_some());
        // A mandatory change takes a harder braking of the new follower (6 m/s^2), no more.
        assert!(Mobil::decide(
            &p,
            &Situation {
                mandatory: true,
                ..hard
            }
        )
        .is_some());
        let harder = Situation {
            new_follower: Some(FollowerChange {
                before_mps2: 0.0,
                after_mps2: -6.01,
            }),
            mandatory: true,
            ..s
        };
        // Nor its own behind its new leader.
        assert_eq!(
            Mobil::decide(
                &p,
                &Situation {
                    accel_after_mps2: -6.01,
                    ..must
                }
            ),
            None
        );
        assert_eq!(
            Mobil::decide(
                &p,
                &Situation {
                    accel_after_mps2: -4.01,
                    ..s
                }
            ),
            None
        );
        assert_eq!(Mobil::decide(&p, &harder), None);
        // Speed-dependent b_safe: 17 at rest, 4 at v0.
        let q = MobilParams {
            safe_decel_max_mps2: Some(17.0),
            ..p
        };
        assert_eq!(q.safe_decel_at(0.0, 30.0), 17.0);
        assert_eq!(q.safe_decel_at(30.0, 30.0), 4.0);
        assert!((q.safe_decel_at(15.0, 30.0) - 10.5).abs() < 1e-12);
    }

    #[test]
    fn parameters_out_of_range_are_named() {
        let bad = |p: MobilParams| Mobil::validate(&p).unwrap_err().0;
        let d = MobilParams::default();
        assert_eq!(
            bad(MobilParams {
                politeness: -0.1,
                ..d
            }),
            "politeness"
        );
        assert_eq!(
            bad(MobilParams {
                safe_decel_mps2: 0.0,
                ..d
            }),
            "safe_decel_mps2"
        );
        assert_eq!(
            bad(MobilParams {
                safe_decel_max_mps2: Some(1.0),
                ..d
            }),
            "safe_decel_max_mps2"
        );
        assert_eq!(
            bad(MobilParams {
                min_gap_m: f64::NAN,
                ..d
            }),
            "min_gap_m"
        );
    }
}
