//! Stage `timeline`: the scenario's events due now.

use super::*;

/// Stage `timeline`: applies the events due at `t`.
pub(in crate::engine) fn stage_timeline(
    tl: &mut Timeline,
    avs: &mut AvStack,
    out: &mut Output,
    st: &VehicleState,
    t: f64,
) {
    while tl.next < tl.events.len() && tl.events[tl.next].spec.t_s <= t + 1e-9 {
        let ev = &tl.events[tl.next];
        tl.next += 1;
        for &i in &ev.targets {
            let k = avs.slot_of[i];
            if k == usize::MAX {
                continue;
            }
            let slot = &mut avs.slots[k];
            apply_event(slot, &ev.spec, st, t);
            out.controller[i] = out.intern(slot.law.name);
        }
    }
}

/// One event on one AV.
pub(in crate::engine) fn apply_event(slot: &mut AvSlot, e: &EventSpec, st: &VehicleState, t: f64) {
    let i = slot.vehicle;
    if let Some(u) = e.set_point_mps() {
        slot.set_point.u_mps = Some(u);
        slot.set_point.source = USource::Fixed;
    }
    if let Some(src) = e.u_source {
        slot.set_point.source = src;
    }
    if e.human {
        slot.law.controller = None;
        slot.law.name = "human";
    }
    if let Some(spec) = &e.controller {
        let law = &mut slot.law;
        let mut c = spec.build(law.control_dt_s);
        // No leader (an open road's first vehicle): what the sensor sees at its range.
        let (gap, v_lead) = if st.gap_m[i].is_finite() {
            (st.gap_m[i], st.v_lead_mps[i])
        } else {
            (NO_LEADER_SENSED_GAP_M, st.v_mps[i])
        };
        let (g, dv) = slot.sensor.estimate(gap, v_lead - st.v_mps[i]);
        let input = AvInput {
            t_s: t,
            dt_s: law.control_dt_s,
            v_av_mps: st.v_mps[i],
            gap_m: g,
            dv_mps: dv,
            v_lead_mps: st.v_mps[i] + dv,
            u_mps: slot.set_point.u_mps,
        };
        law.history.make_contiguous();
        c.activate(&input, law.history.as_slices().0);
        let low = &mut slot.low;
        low.plant.accel_mps2 = st.a_mps2[i];
        low.pid
            .preset(low.plant.spec.steady_pedal(st.v_mps[i]), st.v_mps[i]);
        low.pedal = low.pid.pedal;
        law.v_cmd_mps = st.v_mps[i];
        law.name = c.name();
        law.last_v_lead_mps = None;
        law.controller = Some(c);
    }
}
