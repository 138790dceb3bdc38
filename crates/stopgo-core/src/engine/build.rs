//! Building a run from its scenario: vehicles, drivers, noise, AV stack, timeline, output.

use super::*;

impl Sim {
    /// Builds the simulation of a validated scenario.
    pub fn new(sc: &Scenario) -> Result<Sim> {
        sc.validate(&sc.name)?;
        let n = sc.vehicles.count;
        let ring = sc.road.length_m();
        let lengths = sc.lengths_m();
        let uniform_length_m = lengths
            .first()
            .copied()
            .filter(|&l| lengths.iter().all(|&x| x.to_bits() == l.to_bits()));
        let ids = sc.vehicle_ids();
        let dt = sc.step_s;
        let seed = sc.seed;

        let groups = sc.human.build_groups(n, seed, dt)?;
        let leader = match &sc.leader {
            Some(l) => {
                let series = l.validate(sc.duration_s).map_err(|(field, message)| {
                    StopgoError::ScenarioInvalid {
                        source_name: sc.name.clone(),
                        field,
                        message,
                    }
                })?;
                Some(Leader {
                    id: ids.last().copied().unwrap_or(0),
                    series,
                    start_s: l.start_s,
                })
            }
            None => None,
        };
        let equilibrium =
            |i: usize, g: f64| crate::scenario::platoon::equilibrium_speed_mps(&groups, i, g);

        // Initial positions and speeds.
        let (mut x, v): (Vec<f64>, Vec<f64>) = match sc.vehicles.start {
            // Several lanes: placed lane by lane below.
            _ if sc.road.is_multilane() => (Vec::new(), Vec::new()),
            StartKind::UniformRest => (
                (0..n).map(|i| i as f64 * ring / n as f64).collect(),
                vec![0.0; n],
            ),
            StartKind::UniformEquilibrium => {
                let total: f64 = lengths.iter().sum();
                let g = (ring - total) / n as f64;
                let mut x = vec![0.0; n];
                for i in 1..n {
                    x[i] = x[i - 1] + g + lengths[i];
                }
                // Neighbours of one group with the same parameters have the same speed:
                // one bisection for each run of them.
                let same = |a: usize, b: usize| groups.iter().any(|gr| gr.same_params(a, b));
                let mut last: Option<(usize, f64)> = None;
                let v = (0..n)
                    .map(|i| {
                        let speed = match last {
                            Some((j, s)) if same(j, i) => s,
                            _ => equilibrium(i, g),
                        };
                        last = Some((i, speed));
                        speed
                    })
                    .collect();
                (x, v)
            }
            StartKind::Explicit => (
                sc.vehicles.positions_m.clone().unwrap_or_default(),
                sc.vehicles.speeds_mps.clone().unwrap_or_default(),
            ),
            StartKind::Platoon => {
                let v0 = leader
                    .as_ref()
                    .map_or(0.0, |l| l.series.speed_at(l.start_s));
                (
                    crate::scenario::platoon::positions_m(&groups, &lengths, v0),
                    vec![v0; n],
                )
            }
        };
        if let Some(x0) = x.first_mut() {
            *x0 += sc.vehicles.perturbation_m;
        }
        // Several lanes: each lane's vehicles spread over it (or as given), at rest or at
        // the equilibrium speed of their lane's spacing.
        let mut lane_of = None;
        let mut v = v;
        if sc.road.is_multilane() {
            let (lanes, xs) =
                crate::scenario::multilane::start_lanes(sc).map_err(|(field, message)| {
                    StopgoError::ScenarioInvalid {
                        source_name: sc.name.clone(),
                        field,
                        message,
                    }
                })?;
            v = match sc.vehicles.start {
                StartKind::UniformEquilibrium => {
                    let mut per_lane = vec![0usize; sc.road.lanes() as usize];
                    for &l in &lanes {
                        per_lane[l as usize] += 1;
                    }
                    (0..n)
                        .map(|i| {
                            let g = ring / per_lane[lanes[i] as usize] as f64 - lengths[i];
                            equilibrium(i, g)
                        })
                        .collect()
                }
                StartKind::Explicit => sc.vehicles.speeds_mps.clone().unwrap_or_default(),
                _ => vec![0.0; n],
            };
            x = xs;
            lane_of = Some(lanes);
        }

        // AV slots for every vehicle some event automates.
        let mut slot_of = vec![usize::MAX; n];
        let mut slots = Vec::new();
        let control_dt = 1.0 / sc.av.lowlevel.rate_hz;
        // Own-speed history for laws that average over it (PI with saturation's window).
        let cap = (sc.speed_history_s() / control_dt).ceil() as usize;
        for id in sc.av_ids() {
            let i = (id - 1) as usize;
            slot_of[i] = slots.len();
            slots.push(AvSlot::new(&sc.av, i, id, seed, cap));
        }
        let roles = (0..n)
            .map(|i| {
                if slot_of[i] != usize::MAX {
                    Role::Av
                } else {
                    Role::Human
                }
            })
            .collect();
        let fuel = sc.fuel.build_groups(
            &ids,
            sc.vehicles.fleet == Some(Fleet::Paper) && sc.vehicles.lengths_m.is_none(),
        );
        let events = sc
            .events
            .iter()
            .map(|e| TimedEvent {
                spec: e.clone(),
                targets: sc
                    .event_vehicles(e)
                    .into_iter()
                    .map(|id| (id - 1) as usize)
                    .collect(),
            })
            .collect();
        let total_steps = sc.total_steps();
        let mut groups = groups;
        let inflow = sc
            .inflow
            .as_ref()
            .map(|f| Inflow::new(sc, f, &mut groups))
            .transpose()?;
        let x_start = x.clone();
        let mut sim = Sim {
            name: sc.name.clone(),
            seed,
            road: sc.road,
            clock: Clock {
                dt_s: dt,
                steps: 0,
                total_steps,
            },
            state: VehicleState {
                ids,
                length_m: lengths,
                roles,
                x0_m: x.clone(),
                x_m: x,
                v_mps: v,
                a_mps2: vec![0.0; n],
                gap_m: vec![0.0; n],
                v_lead_mps: vec![0.0; n],
                entered_s: vec![0.0; n],
            },
            humans: HumanDrivers {
                groups,
                accel_min: sc.human.min_accel_mps2.unwrap_or(f64::NEG_INFINITY),
                accel_max: sc.human.max_accel_mps2.unwrap_or(f64::INFINITY),
            },
            noise: DriverNoise {
                stepper: NoiseStepper::new(sc.noise, dt),
                state: vec![0.0; n],
                key: counter_rng::key_of(seed),
            },
            avs: AvStack {
                slots,
                slot_of,
                ideal_actuation: sc.av.ideal_actuation,
                aeb_ttc_s: sc.av.aeb_ttc_s,
                safe_reaction_s: sc.av.safe_reaction_s,
                safe_gap_m: sc.av.safe_gap_m,
                safe_horizon_s: sc.av.safe_reaction_s + sc.av.plant.brake_lag_s,
                plant_limits: (sc.av.plant.full_brake_mps2, sc.av.plant.full_throttle_mps2),
                spec: sc.av,
                seed,
                history_cap: cap,
            },
            timeline: Timeline { events, next: 0 },
            collisions: CollisionLog {
                policy: sc.on_collision,
                records: Vec::new(),
            },
            output: Output {
                hz: sc.output_hz,
                frames: sc.total_frames(),
                next_tick: 0,
                fuel,
                controller_names: vec!["human"],
                controller: vec![0; n],
                x: vec![0.0; n],
                v: vec![0.0; n],
                a: vec![0.0; n],
                gap: vec![0.0; n],
                fuel_rate: vec![f64::NAN; n],
                v_cmd: vec![f64::NAN; n],
                u: vec![f64::NAN; n],
            },
            timings: StageTimings::default(),
            timings_enabled: false,
            fusable: false,
            force_staged: false,
            state_finite: false,
            gaps_positive: false,
            uniform_length_m,
            threads: 1,
            chunks: Self::chunks_of(n, 1),
            pool: None,
            block_copies: Vec::new(),
            inflow,
            leader,
            zones: sc.zones.clone(),
            zone_cap_mps: Vec::new(),
            lanes: crate::network::lanes::LaneChain::of(&sc.lanes),
            multilane: lane_of.map(|l| Box::new(multilane::MultiLane::new(sc, l, &x_start))),
            slowdowns: sc
                .slowdowns
                .iter()
                .map(|sd| stages::Slowdown::new(sd.clone(), sc.slowdown_vehicles(sd)))
                .collect(),
            counts: RoadCounts {
                initial: n as u64,
                on_road: n as u64,
                ..RoadCounts::default()
            },
        };
        sim.fusable = sim.fusable();
        if let Some(l) = &sim.leader {
            if let Some(i) = sim.index_of(l.id) {
                let k = sim.output.intern(RECORDED_LEADER);
                sim.output.controller[i] = k;
            }
        }
        if sim.inflow.is_some() {
            // Arrivals due at the start enter before the first step (the first frame).
            sim.boundaries(0.0);
        }
        sim.sense_state();
        Ok(sim)
    }
}

impl AvSlot {
    /// The AV stack of vehicle `id` (index `i`), human-driven until an event or its
    /// arrival gives it a law; its sensor draws from its own stream.
    pub(in crate::engine) fn new(
        av: &crate::scenario::AvSpec,
        i: usize,
        id: u32,
        seed: u64,
        cap: usize,
    ) -> AvSlot {
        let control_dt = 1.0 / av.lowlevel.rate_hz;
        AvSlot {
            vehicle: i,
            sensor: GapSensor::new(
                av.sensing,
                crate::random::stream(seed, crate::random::AV_SENSOR + (id - 1) as u64),
            ),
            set_point: SetPoint {
                u_mps: None,
                source: USource::Fixed,
                lap_start_t_s: 0.0,
                lap_start_distance_m: 0.0,
                lap_speed_integral: 0.0,
                last_lap_mean_mps: None,
            },
            law: Law {
                controller: None,
                name: "human",
                control_dt_s: control_dt,
                next_control_tick: 0,
                v_cmd_mps: 0.0,
                u_mps: None,
                emergency: false,
                beyond_safe_speed: false,
                last_v_lead_mps: None,
                history: VecDeque::with_capacity(cap + 1),
                history_cap: cap,
            },
            low: LowLevel {
                pid: TwoModePid::new(av.lowlevel),
                plant: Plant::new(av.plant),
                pedal: 0.0,
            },
        }
    }
}
