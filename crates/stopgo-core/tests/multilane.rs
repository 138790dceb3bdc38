//! Several lanes side by side: lane changes (MOBIL), lane drops, rings and open roads.

use stopgo_core::engine::Sim;
use stopgo_core::scenario::Scenario;

/// An open road of `lanes` lanes with IDM drivers placed as given (lane, x, v).
fn open_road(lanes: u32, cars: &[(u32, f64, f64)], extra: &str) -> Scenario {
    Scenario::from_toml_str(&open_road_text(lanes, cars, extra), "t").unwrap()
}

/// [`open_road`]'s scenario text.
fn open_road_text(lanes: u32, cars: &[(u32, f64, f64)], extra: &str) -> String {
    let lane: Vec<String> = cars.iter().map(|c| c.0.to_string()).collect();
    let x: Vec<String> = cars.iter().map(|c| format!("{:.3}", c.1)).collect();
    let v: Vec<String> = cars.iter().map(|c| format!("{:.3}", c.2)).collect();
    let text = format!(
        r#"
name = "t"
duration_s = 60.0
step_s = 0.1
output_hz = 1.0
[road]
kind = "open"
length_m = 5000.0
lanes = {lanes}
[vehicles]
count = {n}
length_m = 5.0
start = "explicit"
lanes = [{lane}]
positions_m = [{x}]
speeds_mps = [{v}]
[human.model]
kind = "idm"
v0_mps = 30.0
t_headway_s = 1.0
a_max_mps2 = 1.0
b_comf_mps2 = 1.5
delta = 4.0
s0_m = 2.0
[noise]
kind = "none"
[fuel]
kind = "none"
{extra}
"#,
        n = cars.len(),
        lane = lane.join(", "),
        x = x.join(", "),
        v = v.join(", ")
    );
    text
}

#[test]
fn a_driver_behind_a_slow_leader_overtakes_on_the_free_lane() {
    // Vehicle 1 at 25 m/s behind vehicle 2 at 10 m/s on lane 0; lane 1 is empty.
    let sc = open_road(2, &[(0, 100.0, 25.0), (0, 160.0, 10.0)], "");
    let mut sim = Sim::new(&sc).unwrap();
    for _ in 0..100 {
        sim.step(&mut []).unwrap();
    }
    let ch = sim.lane_changes();
    assert!(!ch.is_empty(), "no lane change");
    assert_eq!(
        (ch[0].vehicle_id, ch[0].from_lane, ch[0].to_lane),
        (1, 0, 1)
    );
    assert_eq!(sim.lanes_of().unwrap()[0], 1);
}

/// Every lane's vehicles, front to back along the lane, do not overlap (folded on a ring).
fn assert_no_overlap(sim: &Sim, what: &str) {
    let lanes = sim.lanes_of().expect("several lanes");
    let x = sim.positions_m();
    let len = sim.lengths_m();
    let ring = sim.road().is_ring().then(|| sim.road().length_m());
    let n_lanes = sim.road().lanes() as u8;
    for l in 0..n_lanes {
        let key = |i: usize| ring.map_or(x[i], |r| x[i].rem_euclid(r));
        let mut on: Vec<usize> = (0..x.len()).filter(|&i| lanes[i] == l).collect();
        on.sort_by(|&a, &b| key(a).total_cmp(&key(b)));
        for k in 0..on.len() {
            let (i, j) = match (on.get(k + 1), ring) {
                (Some(&j), _) => (on[k], j),
                (None, Some(_)) if on.len() > 1 => (on[k], on[0]),
                _ => continue,
            };
            let d = match ring {
                Some(r) => (x[j] - x[i]).rem_euclid(r),
                None => x[j] - x[i],
            };
            assert!(
                d - len[j] > 0.0,
                "{what}: t = {} s, lane {l}: vehicle {} overlaps vehicle {} (gap {})",
                sim.time_s(),
                sim.vehicle_ids()[i],
                sim.vehicle_ids()[j],
                d - len[j]
            );
        }
    }
}

mod property {
    use super::*;
    use proptest::prelude::*;

    proptest! {
        #![proptest_config(ProptestConfig { cases: 24, ..ProptestConfig::default() })]

        /// No two vehicles of a lane overlap after any step's lane changes, on rings and
        /// open roads, with every lane-changing model and MOBIL's parameters anywhere in
        /// their ranges, changes instantaneous or with a lateral duration.
        #[test]
        fn lane_changes_never_overlap_vehicles(
            ring in any::<bool>(),
            lanes in 2u32..=4,
            per_lane in 3usize..=15,
            model in 0usize..3,
            politeness in 0.0f64..1.0,
            threshold in 0.0f64..0.5,
            bias in -0.3f64..0.3,
            b_safe in 0.5f64..9.0,
            min_gap in 0.0f64..3.0,
            cooldown in 0.0f64..5.0,
            duration in prop_oneof![Just(0.0f64), 0.1f64..4.0],
            seed in 1u64..1000,
        ) {
            let n = per_lane * lanes as usize;
            let lc = match model {
                0 => "kind = \"never\"".to_string(),
                1 => format!("kind = \"mobil\"\npoliteness = {politeness}\nthreshold_mps2 = {threshold}\nbias_right_mps2 = {bias}\nsafe_decel_mps2 = {b_safe}\nmin_gap_m = {min_gap}\ncooldown_s = {cooldown}\nduration_s = {duration}"),
                _ => format!("kind = \"mobil\"\nsafe_decel_mps2 = {b_safe}\nsafe_decel_max_mps2 = {}\nmin_gap_m = {min_gap}\ncooldown_s = 0.0\nduration_s = {duration}", b_safe + 8.0),
            };
            let text = format!(r#"
name = "p"
seed = {seed}
duration_s = 40.0
step_s = 0.1
output_hz = 1.0
on_collision = "stop"
[road]
kind = "{kind}"
length_m = {length}
lanes = {lanes}
[vehicles]
count = {n}
length_m = 4.5
start = "uniform-rest"
[human]
heterogeneity = 0.2
[human.model]
kind = "idm"
[noise]
kind = "ou-accel"
sigma_mps2 = 0.2
tau_s = 5.0
[fuel]
kind = "none"
[lane_change]
{lc}
"#, kind = if ring { "ring" } else { "open" }, length = per_lane as f64 * 20.0);
            let sc = Scenario::from_toml_str(&text, "p").unwrap();
            let mut sim = Sim::new(&sc).unwrap();
            for _ in 0..400 {
                sim.step(&mut []).unwrap();
                if sim.is_empty() { break; }
                assert_no_overlap(&sim, "property");
            }
        }
    }
}

#[test]
fn the_lane_drop_accounts_for_every_vehicle_and_none_passes_its_lane_end() {
    let mut sc = Scenario::built_in("lane-drop").unwrap();
    sc.duration_s = 600.0;
    let end = sc.lane_drops[0].at_m;
    let dropped = sc.lane_drops[0].lane as u8;
    let mut sim = Sim::new(&sc).unwrap();
    while !sim.finished() {
        sim.step(&mut []).unwrap();
        let c = sim.outcome().road;
        assert_eq!(c.initial + c.entered, c.left + c.on_road, "{c:?}");
        assert_eq!(c.arrived, c.entered + c.queued, "{c:?}");
        assert_eq!(c.on_road as usize, sim.len());
        let lanes = sim.lanes_of().unwrap();
        for (i, &x) in sim.positions_m().iter().enumerate() {
            assert!(
                lanes[i] != dropped || x < end,
                "vehicle {} at {x} m on the lane that ended at {end} m",
                sim.vehicle_ids()[i]
            );
        }
        assert_no_overlap(&sim, "lane-drop");
    }
    let c = sim.outcome().road;
    assert!(c.left > 200 && c.lane_changes > 200, "{c:?}");
    // Mandatory changes took everyone off the ending lane.
    assert!(sim
        .lane_changes()
        .iter()
        .any(|r| r.mandatory && r.from_lane == dropped));
}

/// A lane change never makes the new follower brake harder than b_safe: with IDM drivers
/// and no noise, the new follower's acceleration at the next step (on the state the change
/// left) is its MOBIL-checked one.
#[test]
fn a_lane_change_never_makes_the_new_follower_brake_beyond_b_safe() {
    for b_safe in [1.0, 2.0, 4.0] {
        let mut sc = Scenario::built_in("lane-drop").unwrap();
        sc.duration_s = 500.0;
        sc.lane_change = Some(stopgo_core::behaviour::lane_change::LaneChangeSpec::Mobil(
            stopgo_core::behaviour::lane_change::MobilParams {
                safe_decel_mps2: b_safe,
                // Mandatory changes held to the same bound (their own is 6 m/s^2 by default).
                mandatory_safe_decel_mps2: b_safe,
                ..Default::default()
            },
        ));
        let mut sim = Sim::new(&sc).unwrap();
        let mut checked = 0;
        while !sim.finished() {
            let before = sim.lane_changes().len();
            sim.step(&mut []).unwrap();
            let new: Vec<u32> = sim.lane_changes()[before..]
                .iter()
                .filter_map(|r| r.new_follower_id)
                .collect();
            if new.is_empty() || sim.finished() {
                continue;
            }
            sim.step(&mut []).unwrap();
            for id in new {
                if let Some(i) = sim.vehicle_ids().iter().position(|&v| v == id) {
                    let a = sim.accels_mps2()[i];
                    assert!(
                        a >= -b_safe - 1e-9,
                        "b_safe {b_safe}: vehicle {id} brakes at {a}"
                    );
                    checked += 1;
                }
            }
        }
        assert!(checked > 5, "b_safe {b_safe}: {checked}");
    }
}

/// The cut-ins counted (changes into the gap of an AV under a controller) are the changes
/// the trajectory shows, each seen as a vehicle on a new lane whose follower is such an AV,
/// with one frame a step.
#[test]
fn cut_ins_are_the_changes_the_trajectory_shows_in_front_of_avs() {
    use stopgo_core::observe::TrajectoryRecorder;
    let mut sc = Scenario::built_in("lane-drop").unwrap();
    sc.duration_s = 400.0;
    sc.output_hz = 1.0 / sc.step_s;
    let f = sc.inflow.as_mut().unwrap();
    f.av_share = 0.15;
    f.av_controller =
        Some(stopgo_core::control::laws::ControllerSpec::from_name("follower-stopper").unwrap());
    f.av_u_mps = Some(25.0);
    let mut sim = Sim::new(&sc).unwrap();
    let mut rec = TrajectoryRecorder::new();
    let outcome = sim.run(&mut [&mut rec], &mut |_| {}).unwrap();
    let tr = rec.into_trajectory();
    // Each vehicle's rows in time order: a lane that differs from its last row is a change.
    let mut last: std::collections::HashMap<u32, u16> = Default::default();
    let (mut changes, mut cut_ins) = (Vec::new(), Vec::new());
    let human = tr
        .controller_names
        .iter()
        .position(|n| n == "human")
        .unwrap() as u16;
    let mut row_of: std::collections::HashMap<(u32, u64), usize> = Default::default();
    for k in 0..tr.len() {
        row_of.insert((tr.veh_id[k], (tr.timestamp_s[k] * 1e3).round() as u64), k);
    }
    for k in 0..tr.len() {
        let id = tr.veh_id[k];
        let lane = tr.lane(k);
        if let Some(&l) = last.get(&id) {
            if l != lane {
                changes.push((id, (tr.timestamp_s[k] * 1e3).round() as u64, k));
            }
        }
        last.insert(id, lane);
    }
    // A change is a cut-in where the first vehicle behind it on its new lane that did not
    // change in the same step (those that did cut in ahead of the same follower) is an AV
    // under a controller.
    let changed: std::collections::HashSet<(u32, u64)> =
        changes.iter().map(|&(id, t, _)| (id, t)).collect();
    for &(id, t, k) in &changes {
        let mut f = tr.follower_id[k];
        while let Some(fid) = f.filter(|&fid| changed.contains(&(fid, t))) {
            f = row_of.get(&(fid, t)).and_then(|&j| tr.follower_id[j]);
        }
        let av_behind = f
            .and_then(|f| row_of.get(&(f, t)))
            .is_some_and(|&j| tr.controller[j] != human);
        if av_behind {
            cut_ins.push((id, t));
        }
    }
    let changes: Vec<(u32, u64)> = changes.iter().map(|&(id, t, _)| (id, t)).collect();
    let seen: std::collections::HashSet<(u32, u64)> = row_of.keys().copied().collect();
    let recorded: Vec<(u32, u64)> = sim
        .lane_changes()
        .iter()
        .map(|r| (r.vehicle_id, (r.t_s * 1e3).round() as u64))
        .filter(|k| seen.contains(k))
        .collect();
    let recorded_cut_ins: Vec<(u32, u64)> = sim
        .lane_changes()
        .iter()
        .filter(|r| r.cut_in)
        .map(|r| (r.vehicle_id, (r.t_s * 1e3).round() as u64))
        .filter(|k| seen.contains(k))
        .collect();
    assert_eq!(changes, recorded);
    assert_eq!(cut_ins, recorded_cut_ins);
    assert!(!cut_ins.is_empty(), "no cut-in in front of an AV");
    assert_eq!(
        outcome.road.cut_ins as usize,
        sim.lane_changes().iter().filter(|r| r.cut_in).count()
    );
    assert_eq!(outcome.road.lane_changes as usize, sim.lane_changes().len());
}

#[test]
fn an_on_ramp_feeds_its_lane_and_every_vehicle_is_accounted_for() {
    let mut sc = Scenario::built_in("on-ramp").unwrap();
    sc.duration_s = 400.0;
    let r = sc.on_ramps[0];
    let (start, end) = (r.at_m, r.at_m + r.length_m);
    let mut sim = Sim::new(&sc).unwrap();
    while !sim.finished() {
        sim.step(&mut []).unwrap();
        let c = sim.outcome().road;
        assert_eq!(c.initial + c.entered, c.left + c.on_road, "{c:?}");
        assert_eq!(c.arrived, c.entered + c.queued, "{c:?}");
        let lanes = sim.lanes_of().unwrap();
        for (i, &x) in sim.positions_m().iter().enumerate() {
            if lanes[i] == r.lane as u8 {
                assert!(
                    x >= start && x < end,
                    "vehicle {} at {x} m on the ramp's lane ({start} to {end} m)",
                    sim.vehicle_ids()[i]
                );
            }
        }
        assert_no_overlap(&sim, "on-ramp");
    }
    // The ramp's vehicles (300 veh/h) arrive and merge: every change is off the ramp, mandatory.
    let c = sim.outcome().road;
    assert!(c.arrived > 200, "{c:?}");
    let ch = sim.lane_changes();
    assert!(ch.len() >= 20, "{}", ch.len());
    assert!(ch
        .iter()
        .all(|r| r.from_lane == 0 && r.to_lane == 1 && r.mandatory));
}

#[test]
fn an_off_ramp_takes_its_share_and_every_vehicle_is_accounted_for() {
    let text = r#"
name = "off"
duration_s = 900.0
step_s = 0.1
output_hz = 1.0
[road]
kind = "open"
length_m = 6000.0
lanes = 3
[[off_ramps]]
lane = 0
at_m = 4000.0
share = 0.3
warning_m = 1500.0
[vehicles]
count = 0
length_m = 5.0
[human.model]
kind = "idm"
[noise]
kind = "none"
[fuel]
kind = "none"
[inflow]
demand_veh_per_h = 3000.0
length_m = 5.0
"#;
    let sc = Scenario::from_toml_str(text, "off").unwrap();
    let mut sim = Sim::new(&sc).unwrap();
    let mut passed_4km = std::collections::HashSet::new();
    while !sim.finished() {
        sim.step(&mut []).unwrap();
        let c = sim.outcome().road;
        assert_eq!(c.initial + c.entered, c.left + c.on_road, "{c:?}");
        assert!(c.exited <= c.left);
        for (i, &x) in sim.positions_m().iter().enumerate() {
            if x > 4000.0 {
                passed_4km.insert(sim.vehicle_ids()[i]);
            }
        }
        assert_no_overlap(&sim, "off-ramp");
    }
    let c = sim.outcome().road;
    // About 30 % of those that reached the exit took it; the rest drove past it.
    let reached = c.exited + passed_4km.len() as u64;
    let share = c.exited as f64 / reached as f64;
    assert!((0.22..0.38).contains(&share), "{share}: {c:?}");
    assert_eq!(c.missed_exits, 0, "{c:?}");
    // Those bound for it made for its lane: mandatory changes to the right.
    assert!(sim
        .lane_changes()
        .iter()
        .any(|r| r.mandatory && r.to_lane < r.from_lane));
}

/// A `[[human.groups]]` group changes lanes by its own model: with `never` for the group and
/// MOBIL for the rest, its members keep their lanes while the others overtake.
#[test]
fn a_human_group_changes_lanes_by_its_own_model() {
    let cars = [
        (0, 100.0, 25.0),
        (0, 160.0, 10.0),
        (0, 400.0, 25.0),
        (0, 460.0, 10.0),
    ];
    let group = "[[human.groups]]\nids = [3]\n[human.groups.model]\nkind = \"idm\"\n[human.groups.lane_change]\nkind = \"never\"\n";
    let sc = open_road(2, &cars, group);
    let mut sim = Sim::new(&sc).unwrap();
    for _ in 0..100 {
        sim.step(&mut []).unwrap();
    }
    let changed: Vec<u32> = sim.lane_changes().iter().map(|r| r.vehicle_id).collect();
    assert!(changed.contains(&1), "{changed:?}");
    assert!(!changed.contains(&3), "{changed:?}");
    // Out of range: named at the group's field.
    let bad = "[[human.groups]]\nids = [3]\n[human.groups.model]\nkind = \"idm\"\n[human.groups.lane_change]\nkind = \"mobil\"\npoliteness = -1.0\n";
    let e = Scenario::from_toml_str(&open_road_text(2, &cars, bad), "t")
        .unwrap_err()
        .to_string();
    assert!(e.contains("human.groups[0].lane_change.politeness"), "{e}");
}

/// Each vehicle's first sighting after a step: its lane, position and speed, and whether
/// it is an AV (id -> (lane, x, v, av)).
fn entries(sc: &Scenario) -> std::collections::BTreeMap<u32, (u8, f64, f64, bool)> {
    let mut sim = Sim::new(sc).unwrap();
    let mut seen = std::collections::BTreeMap::new();
    while !sim.finished() {
        sim.step(&mut []).unwrap();
        let lanes = sim.lanes_of().unwrap().to_vec();
        for (i, &id) in sim.vehicle_ids().iter().enumerate() {
            seen.entry(id).or_insert((
                lanes[i],
                sim.positions_m()[i],
                sim.speeds_mps()[i],
                sim.roles()[i] == stopgo_core::vehicle::Role::Av,
            ));
        }
    }
    seen
}

/// `inflow.depart_lane`: "best" (the default) enters only the lanes that reach the road's
/// end, "free" every lane there (the one with the most room), "random" every lane alike by
/// each vehicle's own draw, the same for the same seed.
#[test]
fn arrivals_take_the_lanes_their_depart_lane_allows() {
    use stopgo_core::scenario::inflow::DepartLane;
    let mut sc = Scenario::built_in("lane-drop").unwrap();
    sc.duration_s = 300.0;
    let dropped = sc.lane_drops[0].lane as u8;
    let per_lane = |mode: DepartLane| {
        let mut sc = sc.clone();
        sc.inflow.as_mut().unwrap().depart_lane = mode;
        let mut n = [0usize; 3];
        for (lane, x, _, _) in entries(&sc).values() {
            // Arrivals at the road's start (not the vehicles there from the start).
            if *x < 50.0 {
                n[*lane as usize] += 1;
            }
        }
        n
    };
    let best = per_lane(DepartLane::Best);
    assert_eq!(best[dropped as usize], 0, "{best:?}");
    let free = per_lane(DepartLane::Free);
    assert!(free.iter().all(|&k| k > 20), "{free:?}");
    let random = per_lane(DepartLane::Random);
    let total: usize = random.iter().sum();
    assert!(
        random.iter().all(|&k| (k as f64) > 0.2 * total as f64),
        "{random:?}"
    );
    assert_eq!(random, per_lane(DepartLane::Random));
}

/// `depart_speed_mps` caps the speed arrivals enter with, at the road's start and on a
/// ramp (its own), and a ramp's `av_share` replaces the inflow's for its vehicles.
#[test]
fn depart_speeds_and_a_ramps_av_share_hold_for_its_arrivals() {
    let mut sc = Scenario::built_in("on-ramp").unwrap();
    sc.duration_s = 600.0;
    let ramp_x = sc.on_ramps[0].at_m;
    let f = sc.inflow.as_mut().unwrap();
    f.depart_speed_mps = Some(10.0);
    f.av_share = 0.3;
    f.av_controller = Some(stopgo_core::control::laws::ControllerSpec::FollowerStopper(
        Default::default(),
    ));
    f.av_u_mps = Some(25.0);
    sc.on_ramps[0].depart_speed_mps = Some(7.5);
    sc.on_ramps[0].av_share = Some(0.0);
    let seen = entries(&sc);
    let (mut road, mut ramp, mut road_avs) = (0, 0, 0);
    for (lane, x, v, av) in seen.values() {
        if (*x - ramp_x).abs() < 20.0 && *lane == sc.on_ramps[0].lane as u8 {
            ramp += 1;
            assert!(*v <= 7.5 + 1.0 * sc.step_s + 1e-9, "ramp entry at {v}");
            assert!(!av, "an AV came by the ramp");
        } else if *x < 50.0 {
            road += 1;
            road_avs += usize::from(*av);
            assert!(*v <= 10.0 + 1.0 * sc.step_s + 1e-9, "entry at {v}");
        }
    }
    assert!(ramp > 20 && road > 200, "{ramp} {road}");
    let share = road_avs as f64 / road as f64;
    assert!((0.2..0.4).contains(&share), "{share}");
}

/// After a step with lane changes the sensed views are the changes': a vehicle that
/// changed reads the gap to its new lane's leader (or that lane's end), and its leader is
/// that vehicle.
#[test]
fn the_views_after_a_step_follow_its_lane_changes() {
    let mut sc = Scenario::built_in("lane-drop").unwrap();
    sc.duration_s = 400.0;
    let end = sc.lane_drops[0].at_m;
    let dropped = sc.lane_drops[0].lane as u8;
    let mut sim = Sim::new(&sc).unwrap();
    let mut checked = 0;
    while !sim.finished() {
        let before = sim.lane_changes().len();
        sim.step(&mut []).unwrap();
        let changed: Vec<u32> = sim.lane_changes()[before..]
            .iter()
            .map(|r| r.vehicle_id)
            .collect();
        let (x, len, lanes) = (sim.positions_m(), sim.lengths_m(), sim.lanes_of().unwrap());
        for id in changed {
            let Some(i) = sim.vehicle_ids().iter().position(|&v| v == id) else {
                continue;
            };
            // The nearest ahead on its lane, by brute force.
            let ahead = (0..x.len())
                .filter(|&j| j != i && lanes[j] == lanes[i] && x[j] > x[i])
                .min_by(|&a, &b| x[a].total_cmp(&x[b]));
            let mut want = ahead.map_or(f64::INFINITY, |j| x[j] - len[j] - x[i]);
            if lanes[i] == dropped {
                want = want.min(end - x[i]);
            }
            let got = sim.gaps_m()[i];
            assert!(
                got == want || (got - want).abs() < 1e-9,
                "vehicle {id} at {}: gap {got}, want {want}",
                x[i]
            );
            assert_eq!(sim.leader_index(i), ahead);
            checked += 1;
        }
    }
    assert!(checked > 50, "{checked}");
}
