//! `[[zones]]`: speed-limit zones along the road (a work zone, a lower limit on a stretch).
//!
//! Inside a zone (the vehicle's front in `[start_m, end_m)`) a driver's free-road speed is
//! at most the zone's limit ([`crate::behaviour::car_following::CarFollowing::limited`]:
//! the IDM's desired speed, the optimal-velocity models' `Vm` scaled); ahead of one it
//! slows to arrive at the limit: its cap at distance `d` before the zone is
//! `sqrt(v_limit^2 + 2 b d)` with `b = approach_decel_mps2`, as a driver who sees the sign
//! brakes comfortably to it (SUMO's vehicles likewise adapt to the next lane's limit ahead
//! of it); a driver faster than its cap brakes at least at `b` plus the excess over 1 s,
//! back onto the curve. An
//! AV's commanded speed is capped alike.

use crate::error::show_number;
use serde::{Deserialize, Serialize};

/// One speed-limit zone.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ZoneSpec {
    /// Where the zone starts, m from the road's start.
    pub start_m: f64,
    /// Where it ends, m.
    pub end_m: f64,
    /// The speed limit in the zone, m/s.
    pub speed_limit_mps: f64,
    /// The deceleration drivers slow down at ahead of the zone, m/s^2.
    #[serde(default = "default_decel")]
    pub approach_decel_mps2: f64,
}

fn default_decel() -> f64 {
    1.5
}

/// Checks the zones against a road of `road_m` (a ring when `ring`): inside it, each with
/// a positive length and limit, in order and not overlapping. `Err((field, message))`.
pub fn validate(zones: &[ZoneSpec], road_m: f64, ring: bool) -> Result<(), (String, String)> {
    for (k, z) in zones.iter().enumerate() {
        let f = |name: &str| format!("zones[{k}].{name}");
        let on_road = |x: f64| x.is_finite() && x >= 0.0 && x <= road_m;
        if !on_road(z.start_m) || (ring && z.start_m >= road_m) {
            return Err((
                f("start_m"),
                format!(
                    "{} m leaves the road (0 to {} m)",
                    show_number(z.start_m),
                    show_number(road_m)
                ),
            ));
        }
        if !on_road(z.end_m) {
            return Err((
                f("end_m"),
                format!(
                    "{} m leaves the road (0 to {} m)",
                    show_number(z.end_m),
                    show_number(road_m)
                ),
            ));
        }
        if z.end_m <= z.start_m {
            return Err((
                f("end_m"),
                format!(
                    "must be after start_m ({} m), got {} m",
                    show_number(z.start_m),
                    show_number(z.end_m)
                ),
            ));
        }
        if let Some(prev) = k.checked_sub(1).map(|j| zones[j]) {
            if z.start_m < prev.end_m {
                return Err((
                    f("start_m"),
                    format!(
                        "overlaps zones[{}] (which ends at {} m): zones are in order and apart",
                        k - 1,
                        show_number(prev.end_m)
                    ),
                ));
            }
        }
        if !(z.speed_limit_mps.is_finite() && z.speed_limit_mps > 0.0 && z.speed_limit_mps <= 100.0)
        {
            return Err((
                f("speed_limit_mps"),
                format!(
                    "must be in (0, 100] m/s, got {}",
                    show_number(z.speed_limit_mps)
                ),
            ));
        }
        if !(z.approach_decel_mps2.is_finite() && z.approach_decel_mps2 > 0.0) {
            return Err((
                f("approach_decel_mps2"),
                format!(
                    "must be positive, got {}",
                    show_number(z.approach_decel_mps2)
                ),
            ));
        }
    }
    Ok(())
}

/// The speed cap of a vehicle whose front is at `x_m` (on a ring, folded onto it) among
/// `zones` on a road of `road_m` (a ring when `ring`), with the deceleration of the zone
/// that sets it; `(infinity, 0)` where none applies.
pub fn cap_mps(zones: &[ZoneSpec], x_m: f64, road_m: f64, ring: bool) -> (f64, f64) {
    let mut cap = (f64::INFINITY, 0.0);
    for z in zones {
        let v = if x_m >= z.start_m && x_m < z.end_m {
            z.speed_limit_mps
        } else {
            let mut d = z.start_m - x_m;
            if ring && d < 0.0 {
                d += road_m;
            }
            if d <= 0.0 {
                continue;
            }
            (z.speed_limit_mps * z.speed_limit_mps + 2.0 * z.approach_decel_mps2 * d).sqrt()
        };
        if v < cap.0 {
            cap = (v, z.approach_decel_mps2);
        }
    }
    cap
}

#[cfg(test)]
mod tests {
    use super::*;

    fn zone(a: f64, b: f64, v: f64) -> ZoneSpec {
        ZoneSpec {
            start_m: a,
            end_m: b,
            speed_limit_mps: v,
            approach_decel_mps2: 1.5,
        }
    }

    #[test]
    fn the_cap_is_the_limit_inside_and_a_braking_curve_ahead() {
        let z = [zone(1000.0, 1500.0, 15.0)];
        assert_eq!(cap_mps(&z, 1200.0, 5000.0, false), (15.0, 1.5));
        assert_eq!(cap_mps(&z, 1500.0, 5000.0, false).0, f64::INFINITY);
        let ahead = cap_mps(&z, 900.0, 5000.0, false).0;
        assert!((ahead - (225.0f64 + 300.0).sqrt()).abs() < 1e-12);
        // On a ring the zone is ahead again after the seam.
        assert!(cap_mps(&z, 4900.0, 5000.0, true).0.is_finite());
        assert_eq!(cap_mps(&z, 4900.0, 5000.0, false).0, f64::INFINITY);
    }

    #[test]
    fn bad_zones_name_their_field() {
        let e = |z: &[ZoneSpec]| validate(z, 2000.0, false).unwrap_err().0;
        assert_eq!(e(&[zone(-1.0, 10.0, 5.0)]), "zones[0].start_m");
        assert_eq!(e(&[zone(10.0, 2500.0, 5.0)]), "zones[0].end_m");
        assert_eq!(e(&[zone(10.0, 5.0, 5.0)]), "zones[0].end_m");
        assert_eq!(
            e(&[zone(10.0, 50.0, 5.0), zone(40.0, 60.0, 5.0)]),
            "zones[1].start_m"
        );
        assert_eq!(e(&[zone(10.0, 50.0, 0.0)]), "zones[0].speed_limit_mps");
        assert!(validate(
            &[zone(10.0, 50.0, 5.0), zone(50.0, 60.0, 9.0)],
            2000.0,
            false
        )
        .is_ok());
    }
}
