//! An open road's ends: the free outflow (a vehicle whose front passes the end leaves)
//! and the inflow (arrivals from the scenario's demand, a queue outside the road, and
//! insertion at the largest safe speed), after each step's integrate stage.
//!
//! A vehicle's identity is its id, apart from its index in the arrays: a vehicle that
//! enters takes index 0 and every index-keyed part of the state (the arrays, the driver
//! groups' members, the AV slots, the events' targets, the fuel groups, the output's
//! buffers) moves up by one; one that leaves is removed from each. Its random numbers
//! (driver noise, heterogeneity, AV sensor, AV or not) are keyed by its id, so a vehicle
//! that leaves or waits changes nobody else's.

use super::*;
use crate::scenario::inflow::{Arrivals, Demand, InflowSpec};
use rand::Rng;
use rand_chacha::ChaCha8Rng;

/// A vehicle that arrived and waits to enter.
#[derive(Debug, Clone, Copy)]
struct Pending {
    id: u32,
    t_arrive_s: f64,
    av: bool,
}

/// The inflow: demand, arrivals so far, the queue, and what an arriving vehicle is.
pub(in crate::engine) struct Inflow {
    spec: InflowSpec,
    demand: Demand,
    /// The cumulative demand at which the next vehicle arrives.
    next_level: f64,
    /// The Poisson arrivals' stream.
    rng: ChaCha8Rng,
    /// The next arriving vehicle's id.
    next_id: u32,
    queue: VecDeque<Pending>,
    /// Index in the driver groups of the group arriving humans join (the scenario's
    /// `human.model`).
    group: usize,
    heterogeneity: f64,
    /// The arriving drivers' desired speed on a free road (the nominal model's
    /// equilibrium speed at an infinite gap), m/s.
    free_speed_mps: f64,
    /// The fuel model of an arriving vehicle (None without fuel).
    fuel: Option<crate::vehicle::fuel::FuelSpec>,
    /// The on-ramps' arrivals (`[[on_ramps]]`), their ids from the same count.
    ramps: Vec<RampSource>,
}

/// One on-ramp's arrivals: its demand, its queue, and where its vehicles enter.
struct RampSource {
    demand: Demand,
    next_level: f64,
    rng: ChaCha8Rng,
    queue: VecDeque<Pending>,
    /// The ramp's lane and the front position of a vehicle entering it (its rear at the
    /// ramp's start).
    lane: usize,
    x_m: f64,
    /// Its share of AVs and its vehicles' most speed at entry, m/s (inf: the safe speed).
    av_share: f64,
    depart_speed_mps: f64,
}

impl Inflow {
    /// The inflow of `sc`; adds an empty driver group of `human.model` for the arriving
    /// humans where the road starts without one.
    pub(in crate::engine) fn new(
        sc: &Scenario,
        spec: &InflowSpec,
        groups: &mut Vec<Box<dyn DriverGroup>>,
    ) -> Result<Inflow> {
        let n = sc.vehicles.count;
        let memberships = sc.human.memberships(n);
        let group = if memberships.first().is_some_and(|m| m.number == 0) {
            0
        } else {
            let rng = crate::random::stream(sc.seed, crate::random::MODEL_CHANCE);
            groups.insert(
                0,
                sc.human
                    .model
                    .build_group(Vec::new(), &mut || 1.0, sc.step_s, rng),
            );
            0
        };
        let mut rng = crate::random::stream(sc.seed, crate::random::INFLOW);
        let next_level = match spec.arrivals {
            Arrivals::Regular => 0.0,
            Arrivals::Poisson => rng.sample(rand_distr::Exp1),
        };
        let ramps = sc
            .on_ramps
            .iter()
            .enumerate()
            .map(|(k, r)| {
                let mut rng = crate::random::stream(sc.seed, crate::random::INFLOW + 1 + k as u64);
                let next_level = match spec.arrivals {
                    Arrivals::Regular => 0.0,
                    Arrivals::Poisson => rng.sample(rand_distr::Exp1),
                };
                RampSource {
                    demand: Demand::new(vec![crate::scenario::inflow::DemandStep {
                        t_s: 0.0,
                        veh_per_h: r.demand_veh_per_h,
                    }]),
                    next_level,
                    rng,
                    queue: VecDeque::new(),
                    lane: r.lane as usize,
                    x_m: r.at_m + spec.length_m,
                    av_share: r.av_share.unwrap_or(spec.av_share),
                    depart_speed_mps: r
                        .depart_speed_mps
                        .or(spec.depart_speed_mps)
                        .unwrap_or(f64::INFINITY),
                }
            })
            .collect();
        Ok(Inflow {
            ramps,
            demand: Demand::new(spec.steps()),
            spec: spec.clone(),
            next_level,
            rng,
            next_id: sc.vehicle_ids().last().copied().unwrap_or(0) + 1,
            queue: VecDeque::new(),
            group,
            heterogeneity: sc.human.heterogeneity,
            free_speed_mps: sc.human.model.equilibrium_speed(1e12),
            fuel: (sc.fuel != crate::vehicle::fuel::FuelSpec::None).then_some(sc.fuel),
        })
    }

    /// The vehicles that arrive by `t_s`, in order, with the seed's draws: at the road's
    /// start, then at each on-ramp.
    fn arrive(&mut self, t_s: f64, seed: u64, counts: &mut RoadCounts) {
        let (arrivals, av_share) = (self.spec.arrivals, self.spec.av_share);
        let mut next_id = self.next_id;
        arrive_from(
            &self.demand,
            &mut self.next_level,
            &mut self.rng,
            &mut self.queue,
            (arrivals, av_share),
            &mut next_id,
            t_s,
            seed,
            counts,
        );
        for r in &mut self.ramps {
            arrive_from(
                &r.demand,
                &mut r.next_level,
                &mut r.rng,
                &mut r.queue,
                (arrivals, r.av_share),
                &mut next_id,
                t_s,
                seed,
                counts,
            );
        }
        self.next_id = next_id;
    }

    /// Vehicles waiting to enter, at the start and at the ramps.
    fn queued(&self) -> usize {
        self.queue.len() + self.ramps.iter().map(|r| r.queue.len()).sum::<usize>()
    }
}

/// The vehicles of one source (`demand`) that arrive by `t_s` into `queue`, ids from
/// `next_id`.
#[allow(clippy::too_many_arguments)]
fn arrive_from(
    demand: &Demand,
    next_level: &mut f64,
    rng: &mut ChaCha8Rng,
    queue: &mut VecDeque<Pending>,
    (arrivals, av_share): (Arrivals, f64),
    next_id: &mut u32,
    t_s: f64,
    seed: u64,
    counts: &mut RoadCounts,
) {
    let level = demand.cumulative(t_s);
    // Regular arrivals: the first when the demand first turns positive (at level 0).
    let started = demand.first_positive_s().is_some_and(|t0| t0 <= t_s + 1e-9);
    while started && *next_level <= level + 1e-12 {
        let t_arrive_s = demand.time_of(*next_level).unwrap_or(t_s);
        let id = *next_id;
        *next_id += 1;
        let mut r = crate::random::stream(seed, crate::random::ARRIVAL + (id - 1) as u64);
        let av = av_share > 0.0 && r.random::<f64>() < av_share;
        queue.push_back(Pending { id, t_arrive_s, av });
        counts.arrived += 1;
        *next_level += match arrivals {
            Arrivals::Regular => 1.0,
            Arrivals::Poisson => rng.sample::<f64, _>(rand_distr::Exp1),
        };
    }
}

impl Sim {
    /// After a step on an open road: vehicles past the end leave, arrivals join the
    /// queue, and its first vehicle enters if there is room.
    pub(in crate::engine) fn boundaries(&mut self, t: f64) {
        let end = self.road.length_m();
        if self.multilane.is_some() {
            // Several lanes: whoever passed the end leaves, wherever its index.
            for i in (0..self.state.len()).rev() {
                let x = self.state.x_m[i];
                let exits = match &mut self.multilane {
                    Some(ml) if x < end => ml.leaves_by_exit(i, x, &mut self.counts),
                    _ => false,
                };
                if x >= end || exits {
                    self.remove_at(i, t);
                }
            }
        } else {
            while self.state.len() > 0 && self.state.x_m[self.state.len() - 1] >= end {
                self.remove_at(self.state.len() - 1, t);
            }
        }
        let Some(mut inflow) = self.inflow.take() else {
            return;
        };
        inflow.arrive(t, self.seed, &mut self.counts);
        if let Some(&p) = inflow.queue.front() {
            let length = inflow.spec.length_m;
            let x_new = length;
            let mut entry_lane = 0;
            let room = match (&self.multilane, self.state.len()) {
                (Some(ml), _) => {
                    // The lane by `depart_lane`, and its room.
                    let (lane, gap, last) =
                        ml.entry_lane(&self.state, x_new, inflow.spec.depart_lane, p.id, self.seed);
                    entry_lane = lane;
                    let v_lead = last.map_or(0.0, |j| self.state.v_mps[j]);
                    (gap >= inflow.spec.min_gap_m).then_some((gap, v_lead))
                }
                (None, 0) => Some((f64::INFINITY, 0.0)),
                (None, _) => {
                    let gap = self.state.x_m[0] - self.state.length_m[0] - x_new;
                    (gap >= inflow.spec.min_gap_m).then_some((gap, self.state.v_mps[0]))
                }
            };
            if let Some((gap, v_lead)) = room {
                let v_safe = safe_speed_mps(
                    gap,
                    v_lead,
                    self.clock.dt_s,
                    inflow.spec.insertion_decel_mps2,
                    inflow.spec.min_gap_m,
                );
                let v_most = inflow.spec.depart_speed_mps.unwrap_or(f64::INFINITY);
                let v = inflow.free_speed_mps.min(v_safe).min(v_most).max(0.0);
                inflow.queue.pop_front();
                self.admit_rear(&mut inflow, p, x_new, v, gap, v_lead, t);
                if let Some(ml) = &mut self.multilane {
                    ml.insert_vehicle(entry_lane, &self.state.x_m);
                    ml.assign_exit(p.id, self.seed);
                }
            }
        }
        // The on-ramps: the first of each queue enters its lane where there is room.
        for k in 0..inflow.ramps.len() {
            let Some(&p) = inflow.ramps[k].queue.front() else {
                continue;
            };
            let Some(ml) = &self.multilane else {
                break;
            };
            let (lane, x_new) = (inflow.ramps[k].lane, inflow.ramps[k].x_m);
            let (gap, last) = ml.room_on(&self.state, lane, x_new);
            if gap < inflow.spec.min_gap_m {
                continue;
            }
            let v_lead = last.map_or(0.0, |j| self.state.v_mps[j]);
            let v_safe = safe_speed_mps(
                gap,
                v_lead,
                self.clock.dt_s,
                inflow.spec.insertion_decel_mps2,
                inflow.spec.min_gap_m,
            );
            let v_most = inflow.ramps[k].depart_speed_mps;
            let v = inflow.free_speed_mps.min(v_safe).min(v_most).max(0.0);
            inflow.ramps[k].queue.pop_front();
            self.admit_rear(&mut inflow, p, x_new, v, gap, v_lead, t);
            if let Some(ml) = &mut self.multilane {
                ml.insert_vehicle(lane, &self.state.x_m);
                ml.assign_exit(p.id, self.seed);
            }
        }
        self.counts.queued = inflow.queued() as u64;
        self.counts.max_queued = self.counts.max_queued.max(self.counts.queued);
        self.inflow = Some(inflow);
    }

    /// Vehicle `i` leaves the road at `t` (on one lane the front one, index n - 1).
    fn remove_at(&mut self, i: usize, t: f64) {
        let st = &mut self.state;
        let id = st.ids[i];
        if id as u64 > self.counts.initial {
            self.counts.trips += 1;
            self.counts.travel_time_sum_s += t - st.entered_s[i];
        }
        // On one lane the front vehicle is the last index: nobody's index moves.
        let last = i + 1 == st.len();
        for col in [
            &mut st.length_m,
            &mut st.x0_m,
            &mut st.x_m,
            &mut st.v_mps,
            &mut st.a_mps2,
            &mut st.gap_m,
            &mut st.v_lead_mps,
            &mut st.entered_s,
            &mut self.noise.state,
        ] {
            col.remove(i);
        }
        st.ids.remove(i);
        st.roles.remove(i);
        for g in &mut self.humans.groups {
            g.remove_vehicle(i);
        }
        let k = self.avs.slot_of.remove(i);
        if k != usize::MAX {
            self.avs.slots.remove(k);
            for s in &mut self.avs.slot_of {
                if *s != usize::MAX && *s > k {
                    *s -= 1;
                }
            }
        }
        if !last {
            for s in &mut self.avs.slots {
                if s.vehicle > i {
                    s.vehicle -= 1;
                }
            }
        }
        for e in &mut self.timeline.events {
            e.targets.retain(|&v| v != i);
            if !last {
                for v in &mut e.targets {
                    if *v > i {
                        *v -= 1;
                    }
                }
            }
        }
        let out = &mut self.output;
        out.controller.remove(i);
        for col in [
            &mut out.x,
            &mut out.v,
            &mut out.a,
            &mut out.gap,
            &mut out.fuel_rate,
            &mut out.v_cmd,
            &mut out.u,
        ] {
            col.remove(i);
        }
        if let Some(groups) = &mut out.fuel {
            for g in groups.iter_mut() {
                g.members.retain(|&v| v != i);
                if !last {
                    for v in &mut g.members {
                        if *v > i {
                            *v -= 1;
                        }
                    }
                }
            }
            groups.retain(|g| !g.members.is_empty());
        }
        if let Some(ml) = &mut self.multilane {
            ml.remove_vehicle(i);
        }
        self.counts.left += 1;
        self.counts.on_road -= 1;
        self.after_change(None);
    }

    /// Vehicle `p` enters at index 0 with its front at `x_m` and speed `v_mps`, its
    /// leader `gap_m` ahead at `v_lead_mps`.
    #[allow(clippy::too_many_arguments)]
    fn admit_rear(
        &mut self,
        inflow: &mut Inflow,
        p: Pending,
        x_m: f64,
        v_mps: f64,
        gap_m: f64,
        v_lead_mps: f64,
        t: f64,
    ) {
        let st = &mut self.state;
        st.ids.insert(0, p.id);
        // A column of one value grows at the end (the same column): lengths where all
        // have the entering one's, the noise state without acceleration noise (zero).
        let same = |u: Option<f64>, x: f64| u.is_some_and(|u| u.to_bits() == x.to_bits());
        if same(self.uniform_length_m, inflow.spec.length_m) {
            st.length_m.push(inflow.spec.length_m);
        } else {
            st.length_m.insert(0, inflow.spec.length_m);
        }
        st.roles
            .insert(0, if p.av { Role::Av } else { Role::Human });
        st.x0_m.insert(0, x_m);
        st.x_m.insert(0, x_m);
        st.v_mps.insert(0, v_mps);
        st.a_mps2.insert(0, 0.0);
        st.gap_m.insert(0, gap_m);
        st.v_lead_mps
            .insert(0, if gap_m.is_finite() { v_lead_mps } else { v_mps });
        st.entered_s.insert(0, t);
        if self.noise.stepper.is_accel_noise() {
            self.noise.state.insert(0, 0.0);
        } else {
            self.noise.state.push(0.0);
        }
        // The driver: the inflow's group, its parameters drawn from the vehicle's stream.
        let spread = inflow.heterogeneity;
        let mut r = crate::random::stream(self.seed, crate::random::ARRIVAL + (p.id - 1) as u64);
        let _av_draw: f64 = r.random();
        let mut factor = move || {
            if spread == 0.0 {
                1.0
            } else {
                let z: f64 = r.sample(rand_distr::StandardNormal);
                1.0 + spread * z.clamp(-2.0, 2.0)
            }
        };
        for (k, g) in self.humans.groups.iter_mut().enumerate() {
            let f: Option<&mut dyn FnMut() -> f64> = if k == inflow.group {
                Some(&mut factor)
            } else {
                None
            };
            g.insert_vehicle(0, f);
        }
        for s in &mut self.avs.slots {
            s.vehicle += 1;
        }
        for e in &mut self.timeline.events {
            for v in &mut e.targets {
                *v += 1;
            }
        }
        let out = &mut self.output;
        out.controller.insert(0, 0);
        // The frame's positions, speeds, accelerations and gaps are written whole at each
        // frame: only their length matters here.
        for col in [&mut out.x, &mut out.v, &mut out.a, &mut out.gap] {
            col.push(0.0);
        }
        // Fuel rates without a fuel model, and commands and set points without an AV,
        // are NaN throughout: a NaN anywhere is a NaN at 0.
        let all_nan = [out.fuel.is_none(), self.avs.slots.is_empty()];
        for (col, all_nan) in [
            (&mut out.fuel_rate, all_nan[0]),
            (&mut out.v_cmd, all_nan[1]),
            (&mut out.u, all_nan[1]),
        ] {
            if all_nan {
                col.push(f64::NAN);
            } else {
                col.insert(0, f64::NAN);
            }
        }
        if let (Some(groups), Some(spec)) = (&mut out.fuel, inflow.fuel) {
            for g in groups.iter_mut() {
                for v in &mut g.members {
                    *v += 1;
                }
            }
            if let Some(model) = spec.build_groups(&[p.id], false).and_then(|mut g| g.pop()) {
                let key = model.model.key();
                match groups.iter_mut().find(|g| g.model.key() == key) {
                    Some(g) => g.members.insert(0, 0),
                    None => groups.push(model),
                }
            }
        }
        let k = if p.av {
            let slot = AvSlot::new(&self.avs.spec, 0, p.id, self.avs.seed, self.avs.history_cap);
            self.avs.slots.push(slot);
            self.avs.slots.len() - 1
        } else {
            usize::MAX
        };
        self.avs.slot_of.insert(0, k);
        if p.av {
            let ev = EventSpec {
                t_s: t,
                vehicle: Some(p.id),
                group: None,
                controller: inflow.spec.av_controller,
                human: false,
                u_mps: inflow.spec.av_u_mps,
                u_mph: None,
                u_source: None,
                label: None,
            };
            let slot = &mut self.avs.slots[k];
            apply_event(slot, &ev, &self.state, t);
            let name = slot.law.name;
            self.output.controller[0] = self.output.intern(name);
        }
        self.counts.entered += 1;
        self.counts.on_road += 1;
        self.counts.queue_wait_sum_s += t - p.t_arrive_s;
        self.after_change(Some(inflow.spec.length_m));
    }

    /// What depends on the vehicle count after one entered (`entered`: its length) or
    /// left (None).
    fn after_change(&mut self, entered: Option<f64>) {
        let n = self.state.len();
        let l = &self.state.length_m;
        let same = |a: f64, b: f64| a.to_bits() == b.to_bits();
        // One length for all stays one (the first's) while those entering have it.
        self.uniform_length_m = match (self.uniform_length_m, entered) {
            (Some(u), None) if n > 0 => Some(l[0]).filter(|&f| same(f, u)),
            (Some(u), Some(e)) if same(u, e) => Some(u),
            (None, Some(e)) if n == 1 => Some(e),
            _ => l
                .first()
                .copied()
                .filter(|&x| l.iter().all(|&y| same(y, x))),
        };
        self.chunks = Self::chunks_of(n, self.threads);
        // The guard's and the collision scan's findings hold for the vehicles that stay
        // (and their gaps: the one that left was the first, whose follower now has a free
        // road); an entering vehicle adds its own values and its gap, as sense has it.
        if entered.is_some() {
            let st = &self.state;
            self.state_finite &=
                st.x_m[0].is_finite() && st.v_mps[0].is_finite() && st.a_mps2[0].is_finite();
            self.gaps_positive &= n < 2 || st.x_m[1] - st.x_m[0] - st.length_m[1] > 0.0;
        }
    }
}
