//! Stage `av`: each AV's sensor, set point, law, low-level controller and plant.

use super::*;

/// Stage `av`: sensor, lap observer and set point, law, low-level controller and plant.
pub(in crate::engine) fn stage_av(
    avs: &mut AvStack,
    st: &mut VehicleState,
    noise_term: &[f64],
    zone_cap_mps: &[f64],
    road: &Road,
    t: f64,
    dt: f64,
) {
    let mean_speed = st.v_mps.iter().sum::<f64>() / st.len() as f64;
    let ring = road.length_m();
    for slot in &mut avs.slots {
        let i = slot.vehicle;
        let (v, mut gap, mut vl) = (st.v_mps[i], st.gap_m[i], st.v_lead_mps[i]);
        if !gap.is_finite() {
            // No leader (an open road's first vehicle): the sensor sees nothing within
            // its range, as if a leader drove at the AV's speed at the range's end.
            (gap, vl) = (NO_LEADER_SENSED_GAP_M, v);
        }
        slot.sensor.observe(t, gap);
        // Lap observer (Experiment B's external observer).
        let sp = &mut slot.set_point;
        sp.lap_speed_integral += mean_speed * dt;
        let travelled = st.x_m[i] - st.x0_m[i];
        if travelled - sp.lap_start_distance_m >= ring {
            let dur = t - sp.lap_start_t_s;
            if dur > 0.0 {
                sp.last_lap_mean_mps = Some(sp.lap_speed_integral / dur);
            }
            sp.lap_start_t_s = t;
            sp.lap_start_distance_m += ring;
            sp.lap_speed_integral = 0.0;
        }
        let law = &mut slot.law;
        let low = &mut slot.low;
        let tick_due = t + 1e-9 >= law.next_control_tick as f64 * law.control_dt_s;
        if tick_due {
            while law.next_control_tick as f64 * law.control_dt_s <= t + 1e-9 {
                law.next_control_tick += 1;
            }
            if law.history_cap > 0 {
                law.history.push_back(v);
                if law.history.len() > law.history_cap {
                    law.history.pop_front();
                }
            }
            let u = match sp.source {
                USource::Fixed => sp.u_mps,
                USource::Observer => sp.last_lap_mean_mps.or(sp.u_mps).or(Some(mean_speed)),
            };
            law.u_mps = u;
            let (g, dv) = slot.sensor.estimate(gap, vl - v);
            let input = AvInput {
                t_s: t,
                dt_s: law.control_dt_s,
                v_av_mps: v,
                gap_m: g,
                dv_mps: dv,
                v_lead_mps: v + dv,
                u_mps: u,
            };
            if let Some(c) = law.controller.as_mut() {
                law.v_cmd_mps = c.command(&input).max(0.0);
                // A speed-limit zone caps the command too (empty without zones).
                if let Some(&cap) = zone_cap_mps.get(i) {
                    law.v_cmd_mps = law.v_cmd_mps.min(cap);
                }
                // Safe-speed layer under the law: the command never exceeds the safe
                // speed, and a vehicle already faster than it brakes fully.
                let mut unsafe_speed = false;
                let v_lead_sensed = v + dv;
                // The leader's sensed deceleration when it brakes hard (beyond
                // HARD_BRAKING_MPS2; 0 otherwise, so ordinary wave braking and sensor
                // jitter leave the cap as Gipps's).
                let a_lead = law.last_v_lead_mps.map_or(0.0, |p| {
                    let a = (v_lead_sensed - p) / law.control_dt_s;
                    if a < -HARD_BRAKING_MPS2 {
                        a
                    } else {
                        0.0
                    }
                });
                law.last_v_lead_mps = Some(v_lead_sensed);
                if avs.safe_reaction_s > 0.0 {
                    // A leader braking now is taken at the speed it will have when the
                    // AV's own brakes act (its reaction and brake lag later).
                    let v_lead_then = (v_lead_sensed + a_lead * avs.safe_horizon_s).max(0.0);
                    let cap = safe_speed_mps(
                        g,
                        v_lead_then,
                        avs.safe_reaction_s,
                        avs.plant_limits.0,
                        avs.safe_gap_m,
                    );
                    law.v_cmd_mps = law.v_cmd_mps.min(cap);
                    unsafe_speed = v > cap;
                }
                // Emergency braking under the law: time to collision too short.
                let closing = -dv;
                law.beyond_safe_speed = unsafe_speed;
                law.emergency = unsafe_speed
                    || (avs.aeb_ttc_s > 0.0 && closing > 0.0 && g < closing * avs.aeb_ttc_s);
                if c.actuation() == Actuation::Vehicle && !avs.ideal_actuation {
                    low.pedal = low.pid.update(v, law.v_cmd_mps, law.control_dt_s);
                    if law.emergency {
                        low.pedal = -100.0;
                    }
                }
            }
        }
        if let Some(c) = law.controller.as_ref() {
            st.a_mps2[i] = match c.actuation() {
                Actuation::Vehicle if avs.ideal_actuation && law.emergency => -avs.plant_limits.0,
                Actuation::Vehicle if avs.ideal_actuation => ((law.v_cmd_mps - v) / IDEAL_LAG_S)
                    .clamp(-avs.plant_limits.0, avs.plant_limits.1),
                Actuation::Vehicle => low.plant.step(low.pedal, v, dt),
                // The safe-speed layer under a driven law (Experiment B's trained driver):
                // beyond the safe speed the driver brakes as hard as they can, since the
                // proportional response to the capped command is far too gentle (at U of
                // 10-15 m/s it rear-ended braking leaders). Emergency braking by time to
                // collision stays the plant's.
                Actuation::Human { max_decel_mps2, .. } if law.beyond_safe_speed => -max_decel_mps2,
                Actuation::Human {
                    gain_per_s,
                    max_accel_mps2,
                    max_decel_mps2,
                    speedometer_resolution_mph,
                } => {
                    let v_read = speedometer_reading_mps(v, speedometer_resolution_mph);
                    (gain_per_s * (law.v_cmd_mps - v_read)).clamp(-max_decel_mps2, max_accel_mps2)
                        + noise_term[i]
                }
            };
        } else {
            low.plant.accel_mps2 = st.a_mps2[i];
        }
    }
}
