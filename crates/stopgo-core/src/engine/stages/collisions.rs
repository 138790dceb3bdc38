//! Stage `collisions`: a gap at or below zero ends the run or is resolved.

use super::*;

/// Stage `collisions`: a gap at or below zero ends the run or is resolved.
pub(in crate::engine) fn stage_collisions(
    log: &mut CollisionLog,
    st: &mut VehicleState,
    road: &Road,
    lanes: Option<&super::super::multilane::MultiLane>,
    t: f64,
) -> Result<()> {
    let n = st.len();
    for i in 0..n {
        if st.gap_m[i] > 0.0 {
            continue;
        }
        // Its leader along its lane (on several lanes: the lane's end has none, so itself).
        let l = match lanes {
            Some(ml) => ml.orders.leader(i).unwrap_or(i),
            None => road.leader_of(i, n).unwrap_or(i),
        };
        let rec = CollisionRecord {
            t_s: t,
            follower_id: st.ids[i],
            leader_id: st.ids[l],
            gap_m: st.gap_m[i],
        };
        match log.policy {
            CollisionPolicy::Stop => return Err(rec.into()),
            CollisionPolicy::Continue => {
                log.records.push(rec);
                if lanes.is_some() {
                    // 1 cm behind what it ran into, as sensed (a leader or a lane's end).
                    st.x_m[i] += st.gap_m[i] - 0.01;
                    st.v_mps[i] = st.v_mps[i].min(st.v_lead_mps[i]);
                } else {
                    let wrap = if l < i { road.length_m() } else { 0.0 };
                    st.x_m[i] = st.x_m[l] + wrap - st.length_m[l] - 0.01;
                    st.v_mps[i] = st.v_mps[i].min(st.v_mps[l]);
                }
                st.gap_m[i] = 0.01;
            }
        }
    }
    Ok(())
}
