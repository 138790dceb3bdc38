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
    /// The humans' model, the AVs', then each `[[human.groups]]`'s (`models[2 + k]`).
    models: Vec<LaneChangeSpec>,
    /// Per vehicle, the index in `models` of its human driver's model (an AV's is `models[1]`).
    model_idx: Vec<u8>,
    /// Per vehicle, when it last changed lane, s (-inf: never).
    last_change_s: Vec<f64>,
    /// Per vehicle, its desired speed on a free road, m/s (NaN until first needed).
    v0_mps: Vec<f64>,
    /// Per lane, where it ends, m (inf: it goes on), and how far before its end its
    /// drivers must leave it.
    ends_m: Vec<f64>,
    merge_zone_m: Vec<f64>,
    /// Per lane, where it starts, m (0, or an on-ramp's start).
    starts_m: Vec<f64>,
    /// The off-ramps, and per vehicle the one it is bound for (`u8::MAX`: none).
    exits: Vec<crate::scenario::multilane::OffRampSpec>,
    exit_of: Vec<u8>,
    /// The changes under way (a lateral duration): each vehicle is a leader on the lane it
    /// left as well until its change ends.
    shadows: Vec<Shadow>,
    /// The changes so far.
    pub(in crate::engine) records: Vec<LaneChangeRecord>,
    /// The step's decisions (scratch): vehicle, target lane, incentive.
    decisions: Vec<(u32, u8, f64)>,
    /// Each vehicle's best change this step (scratch): target lane (`u8::MAX`: none), incentive.
    best: Vec<(u8, f64)>,
}

/// A lane change under way: vehicle `i` is still a leader on lane `lane` until `until_s`.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Shadow {
    i: u32,
    lane: u8,
    until_s: f64,
}

impl MultiLane {
    /// The lanes of `sc` with vehicle `i` on lane `lane_of[i]` at `x_m[i]`.
    pub(in crate::engine) fn new(sc: &Scenario, lane_of: Vec<u8>, x_m: &[f64]) -> MultiLane {
        let lanes = sc.road.lanes() as usize;
        let ends_m = crate::scenario::multilane::lane_ends_m(lanes, &sc.lane_drops, &sc.on_ramps);
        let starts_m = crate::scenario::multilane::lane_starts_m(lanes, &sc.on_ramps);
        let mut merge_zone_m = vec![0.0; lanes];
        for d in &sc.lane_drops {
            if let Some(z) = merge_zone_m.get_mut(d.lane as usize) {
                *z = d.merge_zone_m;
            }
        }
        // An on-ramp's drivers must merge along all of it.
        for r in &sc.on_ramps {
            if let Some(z) = merge_zone_m.get_mut(r.lane as usize) {
                *z = r.length_m;
            }
        }
        let n = lane_of.len();
        let ring = sc.road.is_ring().then(|| sc.road.length_m());
        let human = sc.lane_change.unwrap_or_default();
        let mut models = vec![
            human,
            sc.av
                .lane_change
                .unwrap_or(LaneChangeSpec::Never(Default::default())),
        ];
        let mut model_idx = vec![0u8; n];
        for (k, g) in sc.human.groups.iter().enumerate() {
            models.push(g.lane_change.unwrap_or(human));
            for id in g.member_ids(n as u32) {
                if let Some(m) = model_idx.get_mut(id as usize - 1) {
                    *m = (2 + k).min(u8::MAX as usize) as u8;
                }
            }
        }
        MultiLane {
            orders: LaneOrders::new(lanes, ring, lane_of, x_m),
            models,
            model_idx,
            last_change_s: vec![f64::NEG_INFINITY; n],
            v0_mps: vec![f64::NAN; n],
            ends_m,
            starts_m,
            exits: sc.off_ramps.clone(),
            exit_of: vec![u8::MAX; n],
            merge_zone_m,
            shadows: Vec::new(),
            records: Vec::new(),
            decisions: Vec::new(),
            best: Vec::new(),
        }
    }

    /// The lane vehicle `id` entering at the road's start takes, with the room behind that
    /// lane's last vehicle and its index: by `mode`, of the lanes there that go on to the
    /// road's end ("best") or of all lanes there ("free"), the one with the most room (the
    /// lowest on a tie); or one of all lanes there drawn from the vehicle's own stream
    /// ("random").
    pub(in crate::engine) fn entry_lane(
        &self,
        st: &VehicleState,
        x_new_m: f64,
        mode: crate::scenario::inflow::DepartLane,
        id: u32,
        seed: u64,
    ) -> (usize, f64, Option<usize>) {
        use crate::scenario::inflow::DepartLane;
        let there = |l: usize| self.ends_m[l] > x_new_m && self.starts_m[l] <= 0.0;
        if mode == DepartLane::Random {
            use rand::Rng;
            let open = (0..self.orders.lanes()).filter(|&l| there(l));
            let count = open.clone().count();
            if count == 0 {
                return (0, f64::NEG_INFINITY, None);
            }
            let mut r = crate::random::stream(seed, crate::random::DEPART_LANE + (id - 1) as u64);
            let l = open.clone().nth(r.random_range(0..count)).unwrap_or(0);
            let (room, last) = self.room_on(st, l, x_new_m);
            return (l, room, last);
        }
        let mut best = (0, f64::NEG_INFINITY, None);
        // "best": the lanes that go on to the road's end, where there are any (SUMO's
        // departLane "best"): nobody enters a lane it must leave.
        let through = mode == DepartLane::Best && self.ends_m.iter().any(|e| e.is_infinite());
        for l in 0..self.orders.lanes() {
            if !there(l) || (through && self.ends_m[l].is_finite()) {
                continue;
            }
            let (room, last) = self.room_on(st, l, x_new_m);
            if room > best.1 {
                best = (l, room, last);
            }
        }
        best
    }

    /// Lane `l`'s furthest upstream vehicle, with the room behind it down to `x_new_m`
    /// (an on-ramp's entrance), m.
    pub(in crate::engine) fn room_on(
        &self,
        st: &VehicleState,
        l: usize,
        x_new_m: f64,
    ) -> (f64, Option<usize>) {
        match self.orders.order(l).first() {
            Some(&j) => {
                let j = j as usize;
                (st.x_m[j] - st.length_m[j] - x_new_m, Some(j))
            }
            None => (f64::INFINITY, None),
        }
    }

    /// The vehicle that entered at index 0 (id `id`) is bound for an off-ramp with the
    /// ramps' shares, drawn from its own stream.
    pub(in crate::engine) fn assign_exit(&mut self, id: u32, seed: u64) {
        if self.exits.is_empty() {
            return;
        }
        use rand::Rng;
        let mut r = crate::random::stream(seed, crate::random::OFF_RAMP + (id - 1) as u64);
        let u: f64 = r.random();
        let mut acc = 0.0;
        for (k, e) in self.exits.iter().enumerate() {
            acc += e.share;
            if u < acc {
                self.exit_of[0] = k as u8;
                return;
            }
        }
    }

    /// The lane vehicle `i` at `x_m` must make for now (its off-ramp within warning), if any.
    #[inline]
    fn exit_due(&self, i: usize, x_m: f64) -> Option<usize> {
        let e = self.exits.get(self.exit_of[i] as usize)?;
        (x_m >= e.at_m - e.warning_m && x_m < e.at_m).then_some(e.lane as usize)
    }

    /// Whether vehicle `i` at `x_m` leaves by its off-ramp now (its front past it on its
    /// lane); one past it on another lane has missed it: it drives on, bound for none.
    pub(in crate::engine) fn leaves_by_exit(
        &mut self,
        i: usize,
        x_m: f64,
        counts: &mut RoadCounts,
    ) -> bool {
        let Some(e) = self.exits.get(self.exit_of[i] as usize) else {
            return false;
        };
        if x_m < e.at_m {
            return false;
        }
        if self.orders.lane_of(i) == e.lane as usize {
            counts.exited += 1;
            return true;
        }
        counts.missed_exits += 1;
        self.exit_of[i] = u8::MAX;
        false
    }

    /// A vehicle entered at index 0 on lane `lane`.
    pub(in crate::engine) fn insert_vehicle(&mut self, lane: usize, positions_m: &[f64]) {
        self.orders.insert_vehicle(0, lane, positions_m);
        self.last_change_s.insert(0, f64::NEG_INFINITY);
        self.v0_mps.insert(0, f64::NAN);
        self.exit_of.insert(0, u8::MAX);
        // Arrivals are drivers of the scenario's `human.model`: its lane-changing model.
        self.model_idx.insert(0, 0);
        for s in &mut self.shadows {
            s.i += 1;
        }
    }

    /// The vehicle at index `at` left.
    pub(in crate::engine) fn remove_vehicle(&mut self, at: usize) {
        self.orders.remove_vehicle(at);
        self.last_change_s.remove(at);
        self.v0_mps.remove(at);
        self.exit_of.remove(at);
        self.model_idx.remove(at);
        let at = at as u32;
        self.shadows.retain(|s| s.i != at);
        for s in &mut self.shadows {
            if s.i > at {
                s.i -= 1;
            }
        }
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
                let l = self.orders.lane_of(i);
                let end = self.ends_m[l];
                if end.is_infinite() {
                    continue;
                }
                let to_end = end - st.x_m[i];
                if to_end < st.gap_m[i] {
                    st.gap_m[i] = to_end;
                    st.v_lead_mps[i] = 0.0;
                }
            }
        }
        // A change under way: its vehicle leads the follower on the lane it left, and
        // follows the nearer of its leaders on both lanes (not the end of the lane it left:
        // the change ends there).
        for s in &self.shadows {
            let (j, l) = (s.i as usize, s.lane as usize);
            let nb = self.orders.neighbours(l, st.x_m[j]);
            if nb.follower != NONE {
                let f = nb.follower as usize;
                let g = self.orders.gap_between(f, j, st.length_m[j]);
                if g < st.gap_m[f] {
                    st.gap_m[f] = g;
                    st.v_lead_mps[f] = st.v_mps[j];
                }
            }
            if nb.leader != NONE {
                let k = nb.leader as usize;
                let g = self.orders.gap_between(j, k, st.length_m[k]);
                if g < st.gap_m[j] {
                    st.gap_m[j] = g;
                    st.v_lead_mps[j] = st.v_mps[k];
                }
            }
        }
    }

    /// The nearest change under way on lane `l` ahead of vehicle `me` (gap, speed), and
    /// behind it (its index, gap from its front to `me`'s rear), at the last resort's positions.
    fn shadows_near(&self, st: &VehicleState, l: usize, me: usize) -> ((f64, f64), (usize, f64)) {
        let mut ahead = (f64::INFINITY, f64::NAN);
        let mut behind = (usize::MAX, f64::INFINITY);
        for s in &self.shadows {
            let j = s.i as usize;
            if s.lane as usize != l || j == me {
                continue;
            }
            // Ahead where its front is beyond ours (on a ring: within half the ring).
            let d = self.orders.gap_between(me, j, 0.0);
            let is_ahead = match self.orders.ring_m() {
                Some(r) => d > 0.0 && d < 0.5 * r,
                None => d > 0.0,
            };
            if is_ahead {
                let g = d - st.length_m[j];
                if g < ahead.0 {
                    ahead = (g, st.v_mps[j]);
                }
            } else {
                let g = self.orders.gap_between(j, me, st.length_m[me]);
                if g < behind.1 {
                    behind = (j, g);
                }
            }
        }
        (ahead, behind)
    }

    /// The gap ahead of a vehicle at `x_m` on lane `l` to `leader` (NONE: free), with the
    /// lane's end as an obstacle; and the leader's speed.
    fn ahead(&self, st: &VehicleState, l: usize, x_m: f64, leader: u32, me: usize) -> (f64, f64) {
        let (mut gap, mut v_lead) = if leader == NONE {
            (f64::INFINITY, f64::NAN)
        } else {
            let j = leader as usize;
            (self.orders.gap_between(me, j, st.length_m[j]), st.v_mps[j])
        };
        let to_end = self.ends_m[l] - x_m;
        if to_end < gap {
            (gap, v_lead) = (to_end, 0.0);
        }
        if !self.shadows.is_empty() {
            let ((g, v), _) = self.shadows_near(st, l, me);
            if g < gap {
                (gap, v_lead) = (g, v);
            }
        }
        (gap, v_lead)
    }

    fn model_of(&self, st: &VehicleState, i: usize) -> &LaneChangeSpec {
        match st.roles[i] {
            Role::Av => &self.models[1],
            Role::Human => &self.models[self.model_idx[i] as usize],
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
        let nb = self.orders.neighbours(to, st.x_m[i]);
        self.situation_with(st, humans, i, to, nb, f64::NEG_INFINITY)
    }

    /// [`MultiLane::situation`] with the target lane's neighbours `nb` known; None as well
    /// where a gap after the change would be below `min_gap_m` (the model's least gap: its
    /// safety fails whatever the accelerations, so none is computed).
    fn situation_with(
        &self,
        st: &VehicleState,
        humans: &HumanDrivers,
        i: usize,
        to: usize,
        nb: crate::network::multilane::Neighbours,
        min_gap_m: f64,
    ) -> Option<(Situation, u32)> {
        let x = st.x_m[i];
        let from = self.orders.lane_of(i);
        // Bound for an off-ramp within its warning: only towards its lane, and none on it.
        let exit = self.exit_due(i, x);
        if let Some(el) = exit {
            if from == el || (to > from) != (el > from) {
                return None;
            }
        }
        // The target lane must be there (an on-ramp's starts at the ramp) and go on beyond
        // the vehicle (not into its end zone).
        let zone = self.merge_zone_m[to];
        if self.ends_m[to] - zone <= x || self.starts_m[to] > x {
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
        // A change under way behind on the target lane, nearer than its follower, is the
        // new follower (it still leads that follower there).
        let mut nb = nb;
        if !self.shadows.is_empty() {
            let (_, (j, g)) = self.shadows_near(st, to, i);
            let nearer = nb.follower == NONE
                || g < self
                    .orders
                    .gap_between(nb.follower as usize, i, st.length_m[i]);
            if j != usize::MAX && nearer {
                nb.follower = j as u32;
            }
        }
        // The gaps after the change first: too short a gap fails safety at once.
        let (gap_ahead, vl_ahead) = self.ahead(st, to, x, nb.leader, i);
        let gap_behind = if nb.follower == NONE {
            f64::INFINITY
        } else {
            self.orders
                .gap_between(nb.follower as usize, i, st.length_m[i])
        };
        if gap_ahead < min_gap_m || gap_behind < min_gap_m {
            return None;
        }
        // Own acceleration now (its lane's leader and end) and on the target lane.
        let (gap_now, vl_now) = self.ahead(
            st,
            from,
            x,
            self.orders.leader(i).map_or(NONE, |j| j as u32),
            i,
        );
        let a_c = accel(i, gap_now, v, vl_now);
        let a_c_after = accel(i, gap_ahead, v, vl_ahead);
        // The new follower: now behind its leader (or the lane's end), after behind `i`.
        let new_follower = (nb.follower != NONE).then(|| {
            let n = nb.follower as usize;
            let xn = st.x_m[n];
            let (g0, vl0) = self.ahead(st, to, xn, nb.leader, n);
            let vn = st.v_mps[n];
            FollowerChange {
                before_mps2: accel(n, g0, vn, vl0),
                after_mps2: accel(n, gap_behind, vn, v),
            }
        });
        // The old follower: now behind `i`, after behind `i`'s leader.
        let old_follower = self.orders.follower(i).filter(|&o| o != i).map(|o| {
            let xo = st.x_m[o];
            let vo = st.v_mps[o];
            let g_now = self.orders.gap_between(o, i, st.length_m[i]);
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
        let mandatory = exit.is_some()
            || self.ends_m[from].is_finite() && self.ends_m[from] - x <= self.merge_zone_m[from];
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
        if self.models.iter().all(|m| m.never()) {
            return;
        }
        let changes_before = counts.lane_changes;
        // Changes under way that end now, or where the lane they left ends.
        let ends = &self.ends_m;
        self.shadows
            .retain(|s| s.until_s > t_s + 1e-9 && st.x_m[s.i as usize] < ends[s.lane as usize]);
        self.sense(st);
        // The desired speeds not known yet (vehicles new since the last step), where a
        // model uses them.
        if self.models.iter().any(|m| m.uses_desired_speed()) {
            for (i, v0) in self.v0_mps.iter_mut().enumerate() {
                if v0.is_nan() {
                    *v0 = humans
                        .groups
                        .iter()
                        .find(|g| g.members().binary_search(&i).is_ok())
                        .map_or(f64::INFINITY, |g| g.equilibrium_speed_of(i, 1e12));
                }
            }
        }
        let lanes = self.orders.lanes();
        let mut decisions = std::mem::take(&mut self.decisions);
        decisions.clear();
        // Lane by lane, front to back along it, the neighbours on each lane beside found by
        // walking that lane along (a merge of the two orders): each vehicle's best change.
        let mut best = std::mem::take(&mut self.best);
        best.clear();
        best.resize(st.len(), (u8::MAX, f64::NEG_INFINITY));
        for from in 0..lanes {
            for to in [from.wrapping_sub(1), from + 1] {
                if to >= lanes {
                    continue;
                }
                let (ord, keys) = (self.orders.order(from), self.orders.keys(from));
                let target = self.orders.keys(to);
                let mut k = 0;
                for (&i, &p) in ord.iter().zip(keys) {
                    while k < target.len() && target[k] <= p {
                        k += 1;
                    }
                    let i = i as usize;
                    let model = self.model_of(st, i);
                    // Not within its cooldown, nor while a change of its own is under way.
                    let wait = model.cooldown_s().max(model.duration_s());
                    if model.never() || t_s - self.last_change_s[i] < wait {
                        continue;
                    }
                    let nb = self.orders.neighbours_at(to, k);
                    let min_gap = model.min_gap_m();
                    if let Some((s, _)) = self.situation_with(st, humans, i, to, nb, min_gap) {
                        if let Some(inc) = model.decide(&s) {
                            // The larger incentive; on a tie the lane to the right (visited first).
                            if inc > best[i].1 {
                                best[i] = (to as u8, inc);
                            }
                        }
                    }
                }
            }
        }
        for (i, &(to, inc)) in best.iter().enumerate() {
            if to != u8::MAX {
                decisions.push((i as u32, to, inc));
            }
        }
        self.best = best;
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
                let nb = self.orders.neighbours(to, st.x_m[i]);
                let (g0, _) = self.ahead(st, to, st.x_m[n], nb.leader, n);
                let automated = avs.slot_of[n] != usize::MAX
                    && avs.slots[avs.slot_of[n]].law.controller.is_some();
                (g0, s.gap_behind_m, Some(st.ids[n]), automated)
            };
            self.orders.change_lane(i, to, &st.x_m);
            self.last_change_s[i] = t_s;
            if model.duration_s() > 0.0 {
                self.shadows.push(Shadow {
                    i: i as u32,
                    lane: from as u8,
                    until_s: t_s + model.duration_s(),
                });
            }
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
        // The sensed views (gaps, leaders' speeds, each lane's leaders and followers) as the
        // changes left them, for whoever reads them between steps (the next step senses
        // again from the same state: the same values).
        if counts.lane_changes > changes_before {
            self.sense(st);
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

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};

    /// A road of `lanes` lanes (ring or open) with IDM drivers placed as given.
    fn scenario(ring: bool, lanes: u32, cars: &[(u32, f64, f64)]) -> Scenario {
        let col = |f: &dyn Fn(&(u32, f64, f64)) -> String| {
            cars.iter().map(f).collect::<Vec<_>>().join(", ")
        };
        let text = format!(
            r#"
name = "t"
duration_s = 10.0
step_s = 0.1
[road]
kind = "{kind}"
length_m = 1000.0
lanes = {lanes}
[vehicles]
count = {n}
length_m = 5.0
start = "explicit"
lanes = [{l}]
positions_m = [{x}]
speeds_mps = [{v}]
[human.model]
kind = "idm"
[noise]
kind = "none"
[fuel]
kind = "none"
"#,
            kind = if ring { "ring" } else { "open" },
            n = cars.len(),
            l = col(&|c| c.0.to_string()),
            x = col(&|c| format!("{:.6}", c.1)),
            v = col(&|c| format!("{:.6}", c.2)),
        );
        Scenario::from_toml_str(&text, "t").unwrap()
    }

    /// Brute force: the nearest vehicle ahead (`ahead`) or at or behind of position `x` on
    /// lane `l`, other than `me`, with its distance (front to front, around a ring).
    fn nearest(
        cars: &[(u32, f64, f64)],
        ring: Option<f64>,
        l: u32,
        x: f64,
        skip: &[usize],
        ahead: bool,
    ) -> Option<(usize, f64)> {
        let mut best: Option<(usize, f64)> = None;
        for (j, c) in cars.iter().enumerate() {
            if skip.contains(&j) || c.0 != l {
                continue;
            }
            let d = match (ring, ahead) {
                (Some(r), true) => {
                    let d = (c.1 - x).rem_euclid(r);
                    if d == 0.0 {
                        r
                    } else {
                        d
                    }
                }
                (Some(r), false) => (x - c.1).rem_euclid(r),
                (None, true) if c.1 > x => c.1 - x,
                (None, false) if c.1 <= x => x - c.1,
                _ => continue,
            };
            if best.is_none_or(|(_, b)| d < b) {
                best = Some((j, d));
            }
        }
        best
    }

    /// MOBIL's inputs as the stage builds them equal the IDM's accelerations worked out by
    /// hand from the positions (own, new and old follower, before and after), at random
    /// situations on rings and open roads; and the decision is the paper's inequality.
    #[test]
    fn situations_are_the_car_following_accelerations_before_and_after() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        let idm = crate::behaviour::car_following::HumanModelSpec::from_name("idm").unwrap();
        let mobil = crate::behaviour::lane_change::MobilParams::default();
        let mut checked = 0;
        for case in 0..300 {
            let ring = case % 2 == 0;
            let lanes = rng.random_range(2..=3u32);
            // Cars on a 1 km road, 6 m apart at least on each lane.
            let mut cars: Vec<(u32, f64, f64)> = Vec::new();
            for l in 0..lanes {
                let mut x = rng.random_range(0.0..20.0);
                while x < 990.0 {
                    if rng.random::<f64>() < 0.3 {
                        // As the scenario's text gives them (six decimals).
                        let v: f64 = rng.random_range(0.0..30.0);
                        cars.push((l, (x * 1e6_f64).round() / 1e6, (v * 1e6).round() / 1e6));
                    }
                    x += rng.random_range(6.0..40.0);
                }
            }
            if cars.len() < 2 {
                continue;
            }
            let sc = scenario(ring, lanes, &cars);
            let mut sim = Sim::new(&sc).unwrap();
            sim.sense_state();
            let ml = sim.multilane.as_ref().unwrap();
            let r = ring.then_some(1000.0);
            let i = rng.random_range(0..cars.len());
            let (from, x, v) = cars[i];
            for to in [from.wrapping_sub(1), from + 1] {
                if to >= lanes {
                    continue;
                }
                let (s, _) = ml
                    .situation(&sim.state, &sim.humans, i, to as usize)
                    .unwrap();
                let gap_to = |lead: Option<(usize, f64)>, me_v: f64| {
                    lead.map_or((f64::INFINITY, me_v), |(j, d)| (d - 5.0, cars[j].2))
                };
                // Own: now behind its lane's leader, after behind the target's.
                let (g, vl) = gap_to(nearest(&cars, r, from, x, &[i], true), v);
                let a_c = idm.accel(g, v, vl);
                let (g, vl) = gap_to(nearest(&cars, r, to, x, &[i], true), v);
                let a_c2 = idm.accel(g, v, vl);
                let close = |a: f64, b: f64| (a - b).abs() <= 1e-9 * (1.0 + a.abs());
                assert!(
                    close(s.accel_mps2, a_c),
                    "case {case}: {} vs {a_c}",
                    s.accel_mps2
                );
                assert!(close(s.accel_after_mps2, a_c2), "case {case}");
                // New follower.
                match nearest(&cars, r, to, x, &[i], false) {
                    Some((n, d)) => {
                        let (xn, vn) = (cars[n].1, cars[n].2);
                        let (g0, vl0) = gap_to(nearest(&cars, r, to, xn, &[n], true), vn);
                        let f = s.new_follower.unwrap();
                        assert!(close(f.before_mps2, idm.accel(g0, vn, vl0)), "case {case}");
                        assert!(
                            close(f.after_mps2, idm.accel(d - 5.0, vn, v)),
                            "case {case}"
                        );
                        assert!(close(s.gap_behind_m, d - 5.0));
                    }
                    None => assert!(s.new_follower.is_none()),
                }
                // Old follower: now behind `i`, after behind `i`'s leader.
                match nearest(&cars, r, from, x, &[i], false) {
                    Some((o, d)) => {
                        let (xo, vo) = (cars[o].1, cars[o].2);
                        let f = s.old_follower.unwrap();
                        assert!(
                            close(f.before_mps2, idm.accel(d - 5.0, vo, v)),
                            "case {case}"
                        );
                        // Its leader after: the nearest ahead of it once `i` has gone.
                        let (g1, vl1) = gap_to(nearest(&cars, r, from, xo, &[o, i], true), vo);
                        let want = idm.accel(g1, vo, vl1);
                        assert!(
                            close(f.after_mps2, want),
                            "case {case}: {} vs {want}",
                            f.after_mps2
                        );
                    }
                    None => assert!(s.old_follower.is_none()),
                }
                // The decision is the inequality (safety, then incentive).
                let b = if s.mandatory {
                    mobil.mandatory_safe_decel_mps2
                } else {
                    mobil.safe_decel_mps2
                };
                let safe = s.gap_ahead_m >= mobil.min_gap_m
                    && s.gap_behind_m >= mobil.min_gap_m
                    && a_c2 >= -b
                    && s.new_follower.is_none_or(|f| f.after_mps2 >= -b);
                let gain =
                    |f: Option<FollowerChange>| f.map_or(0.0, |f| f.after_mps2 - f.before_mps2);
                let bias = if to < from { 0.05 } else { -0.05 };
                let adv = a_c2 - a_c + 0.1 * (gain(s.new_follower) + gain(s.old_follower))
                    - mobil.threshold_mps2
                    + bias;
                let want = safe && adv > 0.0;
                assert_eq!(
                    crate::behaviour::lane_change::LaneChangeSpec::Mobil(mobil)
                        .decide(&s)
                        .is_some(),
                    want,
                    "case {case}"
                );
                checked += 1;
            }
        }
        assert!(checked > 250, "{checked}");
    }

    /// A change with a lateral duration: the vehicle that left a lane leads its old
    /// follower there, as it does on the lane it took, until the change ends, then only on
    /// the new lane; an instantaneous change leaves the old follower behind the next one.
    #[test]
    fn a_change_under_way_leads_on_both_lanes_until_it_ends() {
        // Lane 0: C far behind, A closing on slow B; lane 1 empty. A changes at once.
        let cars = [(0, 0.0, 10.0), (0, 100.0, 20.0), (0, 160.0, 5.0)];
        for duration in [0.0, 3.0] {
            let mut sc = scenario(false, 2, &cars);
            sc.lane_change = Some(LaneChangeSpec::Mobil(
                crate::behaviour::lane_change::MobilParams {
                    duration_s: duration,
                    ..Default::default()
                },
            ));
            let mut sim = Sim::new(&sc).unwrap();
            let idx = |sim: &Sim, id: u32| sim.state.ids.iter().position(|&k| k == id).unwrap();
            let mut changed_at = None;
            for _ in 0..60 {
                sim.step(&mut []).unwrap();
                sim.sense_state();
                let recs = &sim.multilane.as_ref().unwrap().records;
                if changed_at.is_none() {
                    if let Some(r) = recs.first() {
                        assert_eq!((r.vehicle_id, r.from_lane, r.to_lane), (2, 0, 1));
                        changed_at = Some(r.t_s);
                    }
                }
                let Some(t0) = changed_at else { continue };
                let st = &sim.state;
                let (a, b, c) = (idx(&sim, 2), idx(&sim, 3), idx(&sim, 1));
                let to_a = st.x_m[a] - st.length_m[a] - st.x_m[c];
                let to_b = st.x_m[b] - st.length_m[b] - st.x_m[c];
                let under_way = sim.time_s() < t0 + duration - 1e-9;
                let want = if under_way { to_a } else { to_b };
                assert!(
                    (st.gap_m[c] - want).abs() < 1e-9,
                    "duration {duration}, t {}: C's gap {} (to A {to_a}, to B {to_b})",
                    sim.time_s(),
                    st.gap_m[c]
                );
                if under_way {
                    // A follows the nearer of B (the lane it left) and the free lane.
                    let a_to_b = st.x_m[b] - st.length_m[b] - st.x_m[a];
                    assert!((st.gap_m[a] - a_to_b).abs() < 1e-9);
                }
            }
            assert_eq!(sim.multilane.as_ref().unwrap().records.len(), 1);
            assert!(changed_at.is_some());
        }
    }
}
