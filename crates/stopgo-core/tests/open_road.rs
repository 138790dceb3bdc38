//! Open roads: vehicle accounting, insertion, the queue, identity by id, determinism.

use proptest::prelude::*;
use stopgo_core::observe::{Frame, Observer, TrajectoryRecorder};
use stopgo_core::{Scenario, Sim};

fn open_road(demand_veh_per_h: f64, length_m: f64, extra: &str) -> Scenario {
    open_road_with(
        &format!("demand_veh_per_h = {demand_veh_per_h}"),
        length_m,
        extra,
    )
}

fn open_road_with(demand: &str, length_m: f64, extra: &str) -> Scenario {
    let text = format!(
        r#"
name = "open-test"
duration_s = 300.0
step_s = 0.1
output_hz = 10.0
[road]
kind = "open"
length_m = {length_m}
[vehicles]
count = 0
length_m = 5.0
[human.model]
kind = "idm"
[noise]
kind = "ou-accel"
sigma_mps2 = 0.3
tau_s = 5.0
[fuel]
kind = "none"
[inflow]
{demand}
length_m = 5.0
{extra}
"#
    );
    Scenario::from_toml_str(&text, "open-test").unwrap()
}

/// Checks the accounting after every step; returns the final counts.
fn run_checked(sc: &Scenario) -> stopgo_core::observe::outcome::RoadCounts {
    let mut sim = Sim::new(sc).unwrap();
    while !sim.finished() {
        sim.step(&mut []).unwrap();
        let c = sim.outcome().road;
        assert_eq!(c.initial + c.entered, c.left + c.on_road, "{c:?}");
        assert_eq!(c.arrived, c.entered + c.queued, "{c:?}");
        assert_eq!(c.on_road as usize, sim.len(), "{c:?}");
        // Driving order, positive gaps, every vehicle on the road (on one lane: several
        // keep their order per lane, tests/multilane.rs).
        let x = sim.positions_m();
        if !sim.road().is_multilane() {
            for i in 1..x.len() {
                assert!(x[i] - x[i - 1] - sim.lengths_m()[i] > 0.0, "gap at {i}");
            }
        }
        assert!(x.iter().all(|&p| p < 1e9));
        // Arrivals' ids decrease along the driving order (the newest is upstream).
        let arrived: Vec<u32> = sim
            .vehicle_ids()
            .iter()
            .copied()
            .filter(|&id| id as u64 > c.initial)
            .collect();
        // (On several lanes entering at ramps too: ids decrease by index, not position.)
        assert!(arrived.windows(2).all(|w| w[0] > w[1]));
    }
    sim.outcome().road
}

#[test]
fn every_vehicle_that_arrives_is_counted_and_none_is_lost() {
    let c = run_checked(&open_road(1800.0, 3000.0, ""));
    // Regular arrivals, the first at 0 s: 1800 veh/h over 300 s.
    assert_eq!(c.arrived, 151);
    assert_eq!(c.queued, 0);
    assert!(c.left > 50 && c.trips == c.left, "{c:?}");
    // 3 km at about the IDM's 30 m/s desired speed: a little over 100 s.
    let tt = c.mean_travel_time_s();
    assert!((100.0..130.0).contains(&tt), "mean travel time {tt}");
}

#[test]
fn demand_above_what_can_enter_waits_in_the_queue() {
    // One vehicle a step at most, and min_gap 2.5 m at 0.5 s steps: the demand of
    // 10,000 veh/h cannot all enter; the rest waits, counted.
    let mut sc = open_road(10_000.0, 2000.0, "");
    sc.step_s = 0.5;
    let c = run_checked(&sc);
    assert!(c.queued > 100, "{c:?}");
    assert_eq!(c.max_queued, c.queued);
    assert!(c.queue_wait_sum_s > 0.0);
}

#[test]
fn a_vehicle_enters_at_the_largest_safe_speed() {
    let sc = open_road(1200.0, 3000.0, "");
    let mut sim = Sim::new(&sc).unwrap();
    let mut seen = std::collections::BTreeSet::new();
    while !sim.finished() {
        sim.step(&mut []).unwrap();
        let (ids, v) = (sim.vehicle_ids(), sim.speeds_mps());
        if let (Some(&id), Some(&v0)) = (ids.first(), v.first()) {
            if seen.insert(id) {
                // Free road ahead at 1200 veh/h (a 3 s headway): the desired speed.
                assert!((v0 - 30.0).abs() < 1e-9 || id == 1, "id {id}: {v0}");
            }
        }
    }
    assert!(seen.len() > 90);
}

#[test]
fn poisson_arrivals_come_at_the_demands_rate() {
    let mut total = 0;
    let seeds = 20;
    for seed in 1..=seeds {
        let mut sc = open_road(1800.0, 1000.0, "arrivals = \"poisson\"");
        sc.seed = seed;
        let c = run_checked(&sc);
        total += c.arrived;
    }
    // 150 expected per run: over 20 runs 3000 +- 55 (one sd); 4 sd allowed.
    let mean = total as f64 / seeds as f64;
    assert!(
        (mean - 150.0).abs() < 4.0 * (150.0f64 / seeds as f64).sqrt(),
        "{mean}"
    );
}

#[test]
fn a_piecewise_demand_is_followed() {
    let sc = open_road_with(
        "",
        1000.0,
        "[[inflow.profile]]\nt_s = 0\nveh_per_h = 3600\n[[inflow.profile]]\nt_s = 100\nveh_per_h = 0\n[[inflow.profile]]\nt_s = 200\nveh_per_h = 720",
    );
    let c = run_checked(&sc);
    // 100 in the first 100 s (at 0, 1, ..., 99 s), none in the next 100, then one each
    // 5 s of demand from 200 s: at 200, 205, ..., 300 s.
    assert_eq!(c.arrived, 100 + 21);
}

#[test]
fn an_arriving_vehicles_draws_are_its_own() {
    // The AV share is drawn per vehicle id: a different queue (a larger gap needed to
    // enter) changes when vehicles enter, never which are AVs.
    let av = "av_share = 0.3\nav_controller = { kind = \"follower-stopper\" }\nav_u_mps = 25.0";
    let avs_of = |min_gap: f64| {
        let sc = open_road(2400.0, 1500.0, &format!("{av}\nmin_gap_m = {min_gap}"));
        let mut rec = TrajectoryRecorder::new();
        Sim::new(&sc)
            .unwrap()
            .run(&mut [&mut rec], &mut |_| {})
            .unwrap();
        let t = rec.into_trajectory();
        let mut ids: Vec<u32> = t
            .veh_id
            .iter()
            .zip(&t.role)
            .filter(|(_, r)| **r == stopgo_core::vehicle::Role::Av)
            .map(|(id, _)| *id)
            .collect();
        ids.sort_unstable();
        ids.dedup();
        ids
    };
    let (a, b) = (avs_of(2.5), avs_of(40.0));
    assert!(a.len() > 10, "{a:?}");
    // The later-entering run sees fewer vehicles; those it sees are AVs alike.
    let last_b = *b.last().unwrap();
    let a_in_b: Vec<u32> = a.iter().copied().filter(|&id| id <= last_b).collect();
    assert_eq!(a_in_b, b);
}

#[test]
fn arriving_avs_drive_under_their_controller() {
    let sc = open_road(
        1800.0,
        2000.0,
        "av_share = 1.0\nav_controller = { kind = \"follower-stopper\" }\nav_u_mps = 12.0",
    );
    let mut sim = Sim::new(&sc).unwrap();
    sim.run(&mut [], &mut |_| {}).unwrap();
    let ids = sim.vehicle_ids().to_vec();
    assert!(ids.len() > 10);
    for id in ids {
        assert_eq!(sim.controller_of(id), "follower-stopper");
        assert_eq!(sim.set_point(id), Some(12.0));
    }
    // Under U = 12 m/s, the platoon drives near 12 m/s, not the IDM's 30.
    let v = sim.speeds_mps();
    let mean = v.iter().sum::<f64>() / v.len() as f64;
    assert!((mean - 12.0).abs() < 1.5, "{mean}");
}

/// Every frame's vehicles are those on the road, with the front's leader absent.
struct FrameChecks {
    frames: usize,
}

impl Observer for FrameChecks {
    fn observe(&mut self, f: &Frame) -> stopgo_core::Result<()> {
        self.frames += 1;
        let n = f.len();
        for i in 0..n {
            let r = f.row(i);
            assert!(r.distance_m >= 0.0 && r.distance_m <= 2000.0 + 40.0);
            if i + 1 == n {
                assert!(r.leader_id.is_none() && r.leader_gap_m.is_nan());
            } else {
                assert_eq!(r.leader_id, Some(f.ids[i + 1]));
                assert!(r.leader_gap_m > 0.0);
            }
            assert_eq!(r.follower_id.is_none(), i == 0);
        }
        Ok(())
    }
}

#[test]
fn frames_hold_the_vehicles_on_the_road() {
    let sc = open_road(1800.0, 2000.0, "");
    let mut fc = FrameChecks { frames: 0 };
    Sim::new(&sc)
        .unwrap()
        .run(&mut [&mut fc], &mut |_| {})
        .unwrap();
    assert_eq!(fc.frames, 3001);
}

#[test]
fn an_open_road_can_start_filled() {
    let mut sc = open_road(1000.0, 5000.0, "");
    sc.vehicles.count = 100;
    sc.vehicles.start = stopgo_core::scenario::StartKind::UniformEquilibrium;
    let c = run_checked(&sc);
    assert_eq!(c.initial, 100);
    // Those on the road at the start leave but make no trip.
    assert!(c.left > 0 && c.trips < c.left, "{c:?}");
}

fn fingerprint(sc: &Scenario) -> Vec<u64> {
    let mut rec = TrajectoryRecorder::new();
    Sim::new(sc)
        .unwrap()
        .run(&mut [&mut rec], &mut |_| {})
        .unwrap();
    let t = rec.into_trajectory();
    t.distance_m
        .iter()
        .chain(&t.velocity_mps)
        .map(|x| x.to_bits())
        .chain(t.veh_id.iter().map(|&i| i as u64))
        .collect()
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(12))]
    /// Any demand, any seed: the accounting holds, no gap closes, and the same seed gives
    /// the same bits.
    #[test]
    fn accounting_holds_and_runs_repeat(
        q in 0.0f64..6000.0,
        seed in 1u64..1000,
        poisson in any::<bool>(),
    ) {
        let arrivals = if poisson { "arrivals = \"poisson\"" } else { "" };
        let mut sc = open_road(q, 800.0, arrivals);
        sc.seed = seed;
        sc.duration_s = 120.0;
        run_checked(&sc);
        prop_assert_eq!(fingerprint(&sc), fingerprint(&sc));
    }
}

// ------------------------------------------------------------------ recorded leader

/// `platoon-replay` with its AV or without (every vehicle human but the leader).
fn platoon(with_av: bool) -> Scenario {
    let mut sc = Scenario::built_in("platoon-replay").unwrap();
    if !with_av {
        sc.events.clear();
    }
    sc
}

#[test]
fn the_recorded_leader_replays_its_series_exactly() {
    let sc = platoon(true);
    let spec = sc.leader.clone().unwrap();
    let series = spec.load().unwrap();
    let mut sim = Sim::new(&sc).unwrap();
    let leader = *sim.vehicle_ids().last().unwrap();
    assert_eq!(leader, 7);
    let mut steps = 0;
    while !sim.finished() {
        sim.step(&mut []).unwrap();
        steps += 1;
        let t = sim.time_s();
        let i = sim
            .vehicle_ids()
            .iter()
            .position(|&id| id == leader)
            .unwrap();
        let (v, want) = (sim.speeds_mps()[i], series.speed_at(t + spec.start_s));
        assert!(
            (v - want).abs() <= 1e-12 * want.max(1.0),
            "t {t}: {v} against {want}"
        );
    }
    assert_eq!(steps, 12_000);
    assert_eq!(sim.controller_of(leader), "human");
}

#[test]
fn a_follower_stopper_av_damps_the_platoon_behind_a_recorded_leader() {
    // The speed std of the last human over time, past the first minute (waves start at
    // about 60 s in the record): lower behind the AV than behind a human in its place.
    let std_of_last = |with_av: bool| {
        let mut rec = TrajectoryRecorder::new();
        Sim::new(&platoon(with_av))
            .unwrap()
            .run(&mut [&mut rec], &mut |_| {})
            .unwrap();
        let t = rec.into_trajectory();
        let v: Vec<f64> = t
            .veh_id
            .iter()
            .zip(&t.timestamp_s)
            .zip(&t.velocity_mps)
            .filter(|((id, ts), _)| **id == 1 && **ts >= 60.0)
            .map(|(_, v)| *v)
            .collect();
        let m = v.iter().sum::<f64>() / v.len() as f64;
        (v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / v.len() as f64).sqrt()
    };
    let (with_av, without) = (std_of_last(true), std_of_last(false));
    assert!(with_av < 0.8 * without, "{with_av} against {without}");
}

#[test]
fn a_leader_series_is_read_from_a_file_beside_the_scenario() {
    let d = tempfile::tempdir().unwrap();
    std::fs::write(
        d.path().join("lead.csv"),
        "veh_id,timestamp,cam_velocity\n3,0,8\n9,0,1\n3,50,10\n9,50,1\n3,100,6\n",
    )
    .unwrap();
    let mut text = Scenario::built_in("platoon-replay").unwrap().to_toml();
    text = text.replace(
        "series = \"ring-wave\"\nstart_s = 0.0",
        "series_path = \"lead.csv\"\nvehicle_id = 3\nstart_s = 10.0",
    );
    text = text.replace("duration_s = 600.0", "duration_s = 90.0");
    let path = d.path().join("sc.toml");
    std::fs::write(&path, &text).unwrap();
    let sc = Scenario::load(path.to_str().unwrap()).unwrap();
    let mut sim = Sim::new(&sc).unwrap();
    sim.run(&mut [], &mut |_| {}).unwrap();
    // At 90 s the record is at 100 s: 6 m/s.
    let v = *sim.speeds_mps().last().unwrap();
    assert!((v - 6.0).abs() < 1e-9, "{v}");
    // A run longer than the record is refused, naming the field.
    let long = text.replace("duration_s = 90.0", "duration_s = 95.0");
    std::fs::write(&path, long).unwrap();
    let e = Scenario::load(path.to_str().unwrap())
        .unwrap_err()
        .to_string();
    assert!(e.contains("leader.start_s"), "{e}");
}

#[test]
fn every_open_road_built_in_accounts_for_its_vehicles() {
    let mut seen = 0;
    for b in stopgo_core::scenario::BUILT_INS {
        let mut sc = Scenario::built_in(b.name).unwrap();
        if sc.road.is_ring() {
            continue;
        }
        seen += 1;
        // The moving bottleneck long enough for its queue at the road's start.
        let slowed = !sc.slowdowns.is_empty();
        sc.duration_s = sc.duration_s.min(if slowed { 1200.0 } else { 120.0 });
        let c = run_checked(&sc);
        assert!(c.on_road > 0, "{}: {c:?}", b.name);
        if slowed {
            assert!(c.max_queued > 0, "{}: {c:?}", b.name);
        }
    }
    assert_eq!(seen, 10);
}

// ------------------------------------------------------------------ speed-limit zones

#[test]
fn drivers_keep_to_a_work_zones_limit_and_a_queue_grows_upstream() {
    let sc = Scenario::built_in("work-zone").unwrap();
    let z = sc.zones[0];
    let mut rec = TrajectoryRecorder::new();
    Sim::new(&sc)
        .unwrap()
        .run(&mut [&mut rec], &mut |_| {})
        .unwrap();
    let t = rec.into_trajectory();
    let (mut over, mut slow_upstream) = (0.0f64, 0usize);
    for k in 0..t.len() {
        let (x, v) = (t.distance_m[k], t.velocity_mps[k]);
        if x >= z.start_m && x < z.end_m {
            over = over.max(v - z.speed_limit_mps);
        }
        if x < z.start_m - 1000.0 && t.timestamp_s[k] > 1200.0 && v < 2.0 {
            slow_upstream += 1;
        }
    }
    // Drivers slow to the limit ahead of the zone: inside it, at most a little over.
    assert!(over < 1.0, "{over} m/s over the limit");
    // The zone's capacity is below the demand: stopped traffic a km and more upstream.
    assert!(slow_upstream > 100, "{slow_upstream}");
    // Without the zone the same road flows freely.
    let mut free = sc.clone();
    free.zones.clear();
    let mut rec = TrajectoryRecorder::new();
    Sim::new(&free)
        .unwrap()
        .run(&mut [&mut rec], &mut |_| {})
        .unwrap();
    let slowest = rec
        .into_trajectory()
        .velocity_mps
        .iter()
        .zip(0..)
        .filter(|(_, k)| *k > 0)
        .map(|(v, _)| *v)
        .fold(f64::INFINITY, f64::min);
    assert!(slowest > 10.0, "{slowest}");
}

#[test]
fn the_reviews_edge_cases_are_refused_or_handled() {
    let err = |sc: Result<Scenario, stopgo_core::StopgoError>| sc.unwrap_err().to_string();
    let base = open_road(1800.0, 1000.0, "").to_toml();
    // A share of no vehicles.
    let e = err(Scenario::from_toml_str(
        &format!("{base}\n[[groups]]\nname = \"g\"\nshare = 0.5\n"),
        "t",
    ));
    assert!(e.contains("groups[0].share"), "{e}");
    // Velocity kicks would move a recorded leader off its record.
    let p = Scenario::built_in("platoon-replay").unwrap().to_toml();
    let p = p.replace(
        "[noise]\nkind = \"ou-accel\"\nsigma_mps2 = 0.3\ntau_s = 5.0",
        "[noise]\nkind = \"velocity-kick\"\nsigma = 0.3",
    );
    assert!(err(Scenario::from_toml_str(&p, "t")).contains("noise.kind"));
    // No room to enter.
    let e = err(Scenario::from_toml_str(
        &base.replace("min_gap_m = 2.5", "min_gap_m = 0.0"),
        "t",
    ));
    assert!(e.contains("inflow.min_gap_m"), "{e}");
    // Explicit positions on an open road: on it, the first without a leader.
    let explicit = |pos: &str| {
        let t = base.replace("count = 0", "count = 2").replace(
            "start = \"uniform-rest\"",
            &format!("start = \"explicit\"\npositions_m = {pos}\nspeeds_mps = [0.0, 0.0]"),
        );
        Scenario::from_toml_str(&t, "t")
    };
    assert!(explicit("[2.0, 999.0]").is_ok());
    assert!(err(explicit("[500.0, 1400.0]")).contains("vehicles.positions_m[1]"));
    // No demand, no vehicle; a demand that starts later, its first vehicle then.
    let c = run_checked(&open_road(0.0, 1000.0, ""));
    assert_eq!(c.arrived, 0);
    let later = open_road_with(
        "",
        1000.0,
        "[[inflow.profile]]\nt_s = 0\nveh_per_h = 0\n[[inflow.profile]]\nt_s = 50\nveh_per_h = 36",
    );
    let mut sim = Sim::new(&later).unwrap();
    while sim.time_s() < 49.9 {
        sim.step(&mut []).unwrap();
    }
    assert_eq!(sim.outcome().road.arrived, 0);
    sim.run(&mut [], &mut |_| {}).unwrap();
    // 36 veh/h from 50 s: at 50, 150 and 250 s.
    assert_eq!(sim.outcome().road.arrived, 3);
}
