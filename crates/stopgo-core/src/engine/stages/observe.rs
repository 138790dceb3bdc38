//! Stage `observe`: the output ticks that fall in the step, as frames to the observers.

use super::*;

impl Sim {
    /// The observe stage: hands out a frame for each output tick in [t, t + dt)
    /// (or exactly t at the end), built in the output's scratch buffers. With no
    /// observer the ticks pass unbuilt, so a later observer gets the frames from then on.
    pub(in crate::engine) fn observe(
        &mut self,
        observers: &mut [&mut dyn Observer],
        final_state: bool,
    ) -> Result<()> {
        let t = self.time_s();
        let dt = self.clock.dt_s;
        let end = self.duration_s();
        let frames = self.frames();
        let out = &mut self.output;
        let st = &self.state;
        loop {
            let tick_t = out.next_tick as f64 / out.hz;
            let in_step = if final_state {
                tick_t <= t + 1e-9
            } else {
                tick_t < t + dt - 1e-9
            };
            if !in_step || tick_t > end + 1e-9 {
                return Ok(());
            }
            if observers.is_empty() {
                out.next_tick += 1;
                continue;
            }
            let tau = if final_state {
                0.0
            } else {
                (tick_t - t).max(0.0)
            };
            pass::frame_state(
                &st.x_m, &st.v_mps, &st.a_mps2, tau, &mut out.x, &mut out.v, &mut out.a,
            );
            if let Some(ml) = &self.multilane {
                ml.frame_gaps(&out.x, &st.length_m, &mut out.gap);
            } else if !st.x_m.is_empty() {
                pass::gaps_of(&out.x, &st.length_m, self.road.seam_m(), &mut out.gap);
                if !self.road.is_ring() {
                    // The first vehicle of an open road has no leader.
                    let m = out.gap.len() - 1;
                    out.gap[m] = f64::NAN;
                }
            }
            if let Some(groups) = &out.fuel {
                for g in groups {
                    g.model
                        .rates_l_per_h(&g.members, &out.v, &out.a, &mut out.fuel_rate);
                }
            }
            // Commands and set points: only AVs have them (the rest stay NaN).
            for slot in &self.avs.slots {
                let law = Some(&slot.law).filter(|l| l.controller.is_some());
                out.v_cmd[slot.vehicle] = law.map_or(f64::NAN, |l| l.v_cmd_mps);
                out.u[slot.vehicle] = law.and_then(|l| l.u_mps).unwrap_or(f64::NAN);
            }
            let frame = Frame {
                t_s: tick_t,
                index: out.next_tick,
                last: out.next_tick + 1 >= frames,
                road: self.road,
                ids: &st.ids,
                lengths_m: &st.length_m,
                roles: &st.roles,
                distance_m: &out.x,
                speed_mps: &out.v,
                accel_mps2: &out.a,
                gap_m: &out.gap,
                fuel_l_per_h: &out.fuel_rate,
                controller: &out.controller,
                controller_names: &out.controller_names,
                v_cmd_mps: &out.v_cmd,
                u_mps: &out.u,
                lanes: self
                    .multilane
                    .as_ref()
                    .map(|ml| crate::observe::FrameLanes {
                        lane: ml.orders.lane_column(),
                        leader: ml.orders.leader_column(),
                        follower: ml.orders.follower_column(),
                    }),
            };
            for o in observers.iter_mut() {
                o.observe(&frame)?;
            }
            out.next_tick += 1;
        }
    }
}
