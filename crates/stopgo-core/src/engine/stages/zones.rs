//! Speed-limit zones (part of stage `humans`): a driver in or ahead of a zone accelerates
//! as its model does under the zone's cap ([`crate::scenario::zones`]).

use super::*;

/// How fast a driver over its cap comes back to it, s.
const CATCH_UP_S: f64 = 1.0;

/// Writes each vehicle's speed cap to `caps` (infinity where no zone applies) and, for a
/// human driver under a cap, the acceleration of its model under it (while faster than
/// the cap, at most minus the zone's approach deceleration and the excess over 1 s).
pub(in crate::engine) fn stage_zones(
    zones: &[crate::scenario::zones::ZoneSpec],
    road: &Road,
    h: &HumanDrivers,
    st: &mut VehicleState,
    caps: &mut Vec<f64>,
) {
    let n = st.len();
    caps.clear();
    caps.resize(n, f64::INFINITY);
    let (road_m, ring) = (road.length_m(), road.is_ring());
    for (i, cap_i) in caps.iter_mut().enumerate() {
        let (cap, decel) =
            crate::scenario::zones::cap_mps(zones, road.wrap(st.x_m[i]), road_m, ring);
        *cap_i = cap;
        if cap.is_finite() {
            let v = st.v_mps[i];
            for g in &h.groups {
                if let Some(a) = g.accel_limited(i, cap, st.gap_m[i], v, st.v_lead_mps[i]) {
                    // Faster than the cap: brake at least at the zone's deceleration, and
                    // harder by the excess over 1 s, back onto the braking curve.
                    st.a_mps2[i] = if v > cap {
                        a.min(-decel - (v - cap) / CATCH_UP_S)
                    } else {
                        a
                    };
                    break;
                }
            }
        }
    }
}
