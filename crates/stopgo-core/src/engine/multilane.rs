//! Several lanes side by side: each lane's order of vehicles, sensing along the lanes
//! (lane ends seen as a stopped obstacle), and stage `lane_change`, after `integrate`:
//! every vehicle's decision on the moved state, then the changes applied one by one, each
//! checked again against the lanes as the changes before it left them (so two drivers
//! never take the same gap), as SUMO plans, moves, then changes lanes (docs/roads.md).

use super::*;
use crate::behaviour::lane_change::{FollowerChange, LaneChangeSpec, Situation};
use crate::network::multilane::{LaneOrders, NONE};

/// One lane change, as it happened.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LaneChangeRecord {
    /// Time at the step's end, s.
    pub t_s: f64,
    /// The vehicle that changed.
    pub vehicle_id: u32,
    /// The lane it left and the lane it took (0 the rightmost).
    pub from_lane: u8,
    /// The lane it took.
    pub to_lane: u8,
    /// Its new follower (None: nobody behind on the new lane).
    pub new_follower_id: Option<u32>,
    /// The new follower is an AV under a controller: a cut-in into its gap.
    pub cut_in: bool,
    /// The new follower's gap before the change (to its leader then), m.
    pub follower_gap_before_m: f64,
    /// The new follower's gap after it (to the vehicle that changed), m.
    pub follower_gap_after_m: f64,
    /// The change was mandatory (its lane ends ahead).
    pub mandatory: bool,
}

/// The lanes of a road of several: orders, models, lane ends and the changes so far.
pub(in crate::engine) struct MultiLane {
    pub(in crate::engine) orders: LaneOrders,
    /// The humans' model and the AVs'.
    human_model: LaneChangeSpec,
    av_model: LaneChangeSpec,
    /// Per vehicle, when it last changed lane, s (-inf: never).
    last_change_s: Vec<f64>,
    /// Per vehicle, its desired speed on a free road, m/s (NaN until first needed).
    v0_mps: Vec<f64>,
    /// Per lane, where it ends, m (inf: it goes on), and how far before its end its
    /// drivers must leave it.
    ends_m: Vec<f64>,
    merge_zone_m: Vec<f64>,
    /// The changes so far.
    pub(in crate::engine) records: Vec<LaneChangeRecord>,
    /// The step's decisions (scratch): vehicle, target lane, incentive.
    decisions: Vec<(u32, u8, f64)>,
}

impl MultiLane {
    /// The lanes of `sc` with vehicle `i` on lane `lane_of[i]` at `x_m[i]`.
    pub(in crate::engine) fn new(sc: &Scenario, lane_of: Vec<u8>, x_m: &[f64]) -> MultiLane {
        let lanes = sc.road.lanes() as usize;
        let ends_m = crate::scenario::multilane::lane_ends_m(lanes, &sc.lane_drops);
        let mut merge_zone_m = vec![0.0; lanes];
        for d in &sc.lane_drops {
            if let Some(z) = merge_zone_m.get_mut(d.lane as usize) {
                *z = d.merge_zone_m;
            }
        }
        let n = lane_of.len();
        let ring = sc.road.is_ring().then(|| sc.road.length_m());
        MultiLane {
            orders: LaneOrders::new(lanes, ring, lane_of, x_m),
            human_model: sc.lane_change.unwrap_or_default(),
            av_model: sc
                .av
                .lane_change
                .unwrap_or(LaneChangeSpec::Never(Default::default())),
            last_change_s: vec![f64::NEG_INFINITY; n],
            v0_mps: vec![f64::NAN; n],
            ends_m,
            merge_zone_m,
            records: Vec::new(),
            decisions: Vec::new(),
        }
    }

    /// The lane a vehicle entering at the road's start takes: of the lanes there, the one
    /// with the most room behind its last vehicle (the lowest on a tie), with that room and
    /// the last vehicle's index.
    pub(in crate::engine) fn entry_lane(
        &self,
        st: &VehicleState,
        x_new_m: f64,
    ) -> (usize, f64, Option<usize>) {
        let mut best = (0, f64::NEG_INFINITY, None);
        for l in 0..self.orders.lanes() {
            if self.ends_m[l] <= x_new_m {
                continue;
            }
            let (room, last) = match self.orders.order(l).first() {
                Some(&j) => {
                    let j = j as usize;
                    (st.x_m[j] - st.length_m[j] - x_new_m, Some(j))
                }
                None => (f64::INFINITY, None),
            };
            if room > best.1 {
                best = (l, room, last);
            }
        }
        best
    }

    /// A vehicle entered at index 0 on lane `lane`.
    pub(in crate::engine) fn insert_vehicle(&mut self, lane: usize, positions_m: &[f64]) {
        self.orders.insert_vehicle(0, lane, positions_m);
        self.last_change_s.insert(0, f64::NEG_INFINITY);
        self.v0_mps.insert(0, f64::NAN);
    }

    /// The vehicle at index `at` left.
    pub(in crate::engine) fn remove_vehicle(&mut self, at: usize) {
        self.orders.remove_vehicle(at);
        self.last_change_s.remove(at);
        self.v0_mps.remove(at);
    }

    /// Sense along the lanes: gaps and leader speeds, a lane's end seen as a stopped
    /// vehicle of no length where it is nearer than the leader.
    pub(in crate::engine) fn sense(&mut self, st: &mut VehicleState) {
        self.orders.sense(
            &st.x_m,
            &st.v_mps,
            &st.length_m,
            &mut st.gap_m,
            &mut st.v_lead_mps,
        );
        if self.ends_m.iter().any(|e| e.is_finite()) {
            for i in 0..st.len() {
                let end = self.ends_m[self.orders.lane_of(i)];
                let to_end = end - st.x_m[i];
                if to_end < st.gap_m[i] {
                    st.gap_m[i] = to_end;
                    st.v_lead_mps[i] = 0.0;
                }
            }
        }
    }

    /// The gap ahead of a vehicle at `x_m` on lane `l` to `leader` (NONE: free), with the
    /// lane's end as an obstacle; and the leader's speed.
    fn ahead(&self, st: &VehicleState, l: usize, x_m: f64, leader: u32, me: usize) -> (f64, f64) {
        let (mut gap, mut v_lead) = if leader == NONE {
            (f64::INFINITY, f64::NAN)
        } else {
            let j = leader as usize;
            (
                self.orders.gap_m(x_m, st.x_m[j], st.length_m[j], j == me),
                st.v_mps[j],
            )
        };
        let to_end = self.ends_m[l] - x_m;
        if to_end < gap {
            (gap, v_lead) = (to_end, 0.0);
        }
        (gap, v_lead)
    }

    fn model_of(&self, st: &VehicleState, i: usize) -> &LaneChangeSpec {
        match st.roles[i] {
            Role::Av => &self.av_model,
            Role::Human => &self.human_model,
        }
    }

    /// Everything a change of vehicle `i` to lane `to` is decided on, from the lanes as
    /// they are now; None where the lane does not exist at its position or it would overlap.
    fn situation(
        &self,
        st: &VehicleState,
        humans: &HumanDrivers,
        i: usize,
        to: usize,
    ) -> Option<(Situation, u32)> {
        let x = st.x_m[i];
        let from = self.orders.lane_of(i);
        // The target lane must go on beyond the vehicle (not into its end zone).
        let zone = self.merge_zone_m[to];
        if self.ends_m[to] - zone <= x {
            return None;
        }
        let accel = |j: usize, gap: f64, v: f64, vl: f64| -> f64 {
            let vl = if vl.is_nan() { v } else { vl };
            humans
                .groups
                .iter()
                .find_map(|g| g.accel_of(j, gap, v, vl))
                .unwrap_or(0.0)
        };
        let v = st.v_mps[i];
        let nb = self.orders.neighbours(to, x, &st.x_m);
        // Own acceleration now (its lane's leader and end) and on the target lane.
        let (gap_now, vl_now) = self.ahead(
            st,
            from,
            x,
            self.orders.leader(i).map_or(NONE, |j| j as u32),
            i,
        );
        let a_c = accel(i, gap_now, v, vl_now);
        let (gap_ahead, vl_ahead) = self.ahead(st, to, x, nb.leader, i);
        let a_c_after = accel(i, gap_ahead, v, vl_ahead);
        // The new follower: now behind its leader (or the lane's end), after behind `i`.
        let (new_follower, gap_behind) = if nb.follower == NONE {
            (None, f64::INFINITY)
        } else {
            let n = nb.follower as usize;
            let xn = st.x_m[n];
            let (g0, vl0) = self.ahead(st, to, xn, nb.leader, n);
            let g1 = self.orders.gap_m(xn, x, st.length_m[i], false);
            let vn = st.v_mps[n];
            (
                Some(FollowerChange {
                    before_mps2: accel(n, g0, vn, vl0),
                    after_mps2: accel(n, g1, vn, v),
                }),
                g1,
            )
        };
        // The old follower: now behind `i`, after behind `i`'s leader.
        let old_follower = self.orders.follower(i).filter(|&o| o != i).map(|o| {
            let xo = st.x_m[o];
            let vo = st.v_mps[o];
            let g_now = self.orders.gap_m(xo, x, st.length_m[i], false);
            let lead = self
                .orders
                .leader(i)
                .filter(|&j| j != o)
                .map_or(NONE, |j| j as u32);
            let (g_after, vl_after) = self.ahead(st, from, xo, lead, o);
            FollowerChange {
                before_mps2: accel(o, g_now, vo, v),
                after_mps2: accel(o, g_after, vo, vl_after),
            }
        });
        let v0 = self.v0_mps[i];
        let mandatory =
            self.ends_m[from].is_finite() && self.ends_m[from] - x <= self.merge_zone_m[from];
        Some((
            Situation {
                v_mps: v,
                v0_mps: v0,
                accel_mps2: a_c,
                accel_after_mps2: a_c_after,
                new_follower,
                old_follower,
                gap_ahead_m: gap_ahead,
                gap_behind_m: gap_behind,
                to_right: to < from,
                mandatory,
            },
            nb.follower,
        ))
    }

    /// Stage `lane_change` at time `t_s` (the step's end): decide on the moved state, then
    /// apply, each change checked again against the lanes as they are by then.
    pub(in crate::engine) fn stage(
        &mut self,
        st: &mut VehicleState,
        humans: &HumanDrivers,
        avs: &AvStack,
        counts: &mut RoadCounts,
        t_s: f64,
    ) {
        if self.human_model.never() && self.av_model.never() {
            return;
        }
        self.sense(st);
        // The desired speeds not known yet (vehicles new since the last step).
        for (i, v0) in self.v0_mps.iter_mut().enumerate() {
            if v0.is_nan() {
                *v0 = humans
                    .groups
                    .iter()
                    .find(|g| g.members().binary_search(&i).is_ok())
                    .map_or(f64::INFINITY, |g| g.equilibrium_speed_of(i, 1e12));
            }
        }
        let lanes = self.orders.lanes();
        let mut decisions = std::mem::take(&mut self.decisions);
        decisions.clear();
        for i in 0..st.len() {
            let model = *self.model_of(st, i);
            if model.never() || t_s - self.last_change_s[i] < model.cooldown_s() {
                continue;
            }
            let from = self.orders.lane_of(i);
            let mut best: Option<(usize, f64)> = None;
            for to in [from.wrapping_sub(1), from + 1] {
                if to >= lanes {
                    continue;
                }
                if let Some((s, _)) = self.situation(st, humans, i, to) {
                    if let Some(inc) = model.decide(&s) {
                        if best.is_none_or(|(_, b)| inc > b) {
                            best = Some((to, inc));
                        }
                    }
                }
            }
            if let Some((to, inc)) = best {
                decisions.push((i as u32, to as u8, inc));
            }
        }
        for &(i, to, _) in &decisions {
            let (i, to) = (i as usize, to as usize);
            let model = *self.model_of(st, i);
            // Checked again: the changes before this one may have taken its gap.
            let Some((s, follower)) = self.situation(st, humans, i, to) else {
                continue;
            };
            if model.decide(&s).is_none() {
                continue;
            }
            let from = self.orders.lane_of(i);
            let (gap_before, gap_after, follower_id, cut_in) = if follower == NONE {
                (f64::NAN, f64::INFINITY, None, false)
            } else {
                let n = follower as usize;
                let nb = self.orders.neighbours(to, st.x_m[i], &st.x_m);
                let (g0, _) = self.ahead(st, to, st.x_m[n], nb.leader, n);
                let automated = avs.slot_of[n] != usize::MAX
                    && avs.slots[avs.slot_of[n]].law.controller.is_some();
                (g0, s.gap_behind_m, Some(st.ids[n]), automated)
            };
            self.orders.change_lane(i, to, &st.x_m);
            self.last_change_s[i] = t_s;
            counts.lane_changes += 1;
            counts.cut_ins += u64::from(cut_in);
            self.records.push(LaneChangeRecord {
                t_s,
                vehicle_id: st.ids[i],
                from_lane: from as u8,
                to_lane: to as u8,
                new_follower_id: follower_id,
                cut_in,
                follower_gap_before_m: gap_before,
                follower_gap_after_m: gap_after,
                mandatory: s.mandatory,
            });
        }
        self.decisions = decisions;
    }

    /// Frame gaps along the lanes at the frame's positions `x_m` (NaN for a free road ahead).
    pub(in crate::engine) fn frame_gaps(&self, x_m: &[f64], length_m: &[f64], gap_m: &mut [f64]) {
        for (i, g) in gap_m.iter_mut().enumerate() {
            *g = match self.orders.leader(i) {
                Some(j) => self.orders.gap_m(x_m[i], x_m[j], length_m[j], i == j),
                None => f64::NAN,
            };
        }
    }
}
