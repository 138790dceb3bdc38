//! Online metrics against the batch path: one simulation, recorded and
//! analysed online at once, must give the same analysis and summary.

use proptest::prelude::*;
use proptest::test_runner::RngSeed;
use stopgo_core::analysis::metrics::{count_peaks, Analysis, AnalyzeOptions, FuelAveraging};
use stopgo_core::analysis::online::{OnlineMetrics, PeakTracker};
use stopgo_core::analysis::panel::Panel;
use stopgo_core::observe::{Frame, Observer, RunInfo, TrajectoryRecorder};
use stopgo_core::scenario::IntervalSpec;
use stopgo_core::study::{analyze_run, prepare, simulate_online, Intervals, Summary};
use stopgo_core::{RunOutcome, Scenario, Sim};

fn close(a: f64, b: f64) -> bool {
    (a.is_nan() && b.is_nan()) || a == b || (a - b).abs() <= 1e-9 * a.abs().max(b.abs())
}

fn assert_close(what: &str, a: f64, b: f64) {
    assert!(close(a, b), "{what}: online {a} vs batch {b}");
}

fn assert_same_analysis(ctx: &str, on: &Analysis, batch: &Analysis) {
    assert_eq!(on.onset_s, batch.onset_s, "{ctx}: onset");
    assert_close(&format!("{ctx}: tau"), on.tau_mps2, batch.tau_mps2);
    assert_eq!(on.tau_interval, batch.tau_interval, "{ctx}: tau interval");
    assert_eq!(
        on.intervals.len(),
        batch.intervals.len(),
        "{ctx}: intervals {:?} vs {:?}",
        on.intervals.iter().map(|m| &m.label).collect::<Vec<_>>(),
        batch.intervals.iter().map(|m| &m.label).collect::<Vec<_>>()
    );
    for (o, b) in on.intervals.iter().zip(&batch.intervals) {
        let c = format!("{ctx}: `{}`", b.label);
        assert_eq!(o.label, b.label, "{c}");
        assert_eq!(o.start_s, b.start_s, "{c}: start");
        assert_eq!(o.end_s, b.end_s, "{c}: end");
        assert_close(
            &format!("{c}: mean v"),
            o.mean_velocity_mps,
            b.mean_velocity_mps,
        );
        assert_close(
            &format!("{c}: std v"),
            o.velocity_std_mps,
            b.velocity_std_mps,
        );
        assert_close(
            &format!("{c}: fuel"),
            o.fuel_l_per_100km,
            b.fuel_l_per_100km,
        );
        assert_close(
            &format!("{c}: throughput"),
            o.throughput_veh_per_h,
            b.throughput_veh_per_h,
        );
        // Same counts over the same distances, summed in the same order: bit for bit.
        assert!(
            o.braking_events_per_veh_km == b.braking_events_per_veh_km
                || (o.braking_events_per_veh_km.is_nan() && b.braking_events_per_veh_km.is_nan()),
            "{c}: braking online {} vs batch {}",
            o.braking_events_per_veh_km,
            b.braking_events_per_veh_km
        );
    }
    assert_eq!(on.inst_mean_mps.len(), batch.inst_mean_mps.len(), "{ctx}");
    assert_eq!(on.inst_std_mps.len(), batch.inst_std_mps.len(), "{ctx}");
    for (k, (o, b)) in on
        .inst_mean_mps
        .iter()
        .zip(&batch.inst_mean_mps)
        .enumerate()
    {
        assert_close(&format!("{ctx}: inst mean {k}"), *o, *b);
    }
    for (k, (o, b)) in on.inst_std_mps.iter().zip(&batch.inst_std_mps).enumerate() {
        assert_close(&format!("{ctx}: inst std {k}"), *o, *b);
    }
}

fn assert_same_summary(ctx: &str, on: &Summary, batch: &Summary) {
    assert_eq!(on.vehicles, batch.vehicles, "{ctx}: vehicles");
    assert_eq!(on.avs, batch.avs, "{ctx}: avs");
    assert_close(&format!("{ctx}: duration"), on.duration_s, batch.duration_s);
    assert_close(
        &format!("{ctx}: mean speed"),
        on.mean_speed_mps,
        batch.mean_speed_mps,
    );
    assert_close(
        &format!("{ctx}: max inst std"),
        on.max_inst_std_mps,
        batch.max_inst_std_mps,
    );
    assert_eq!(on.onset_s, batch.onset_s, "{ctx}: onset");
}

/// An online observer with its own scenario variant (intervals) and options,
/// remembering the most values it held at any frame.
struct Probe {
    name: String,
    sc: Scenario,
    opts: AnalyzeOptions,
    online: OnlineMetrics,
    most_held: usize,
}

impl Probe {
    fn new(name: &str, sc: Scenario, opts: AnalyzeOptions) -> Probe {
        let online = OnlineMetrics::new(&sc, &opts).keep_instantaneous(true);
        Probe {
            name: name.into(),
            sc,
            opts,
            online,
            most_held: 0,
        }
    }
}

impl Observer for Probe {
    fn start(&mut self, info: &RunInfo) -> stopgo_core::Result<()> {
        self.online.start(info)
    }
    fn observe(&mut self, f: &Frame) -> stopgo_core::Result<()> {
        self.online.observe(f)?;
        self.most_held = self.most_held.max(self.online.held_values());
        Ok(())
    }
    fn finish(&mut self, o: &RunOutcome) -> stopgo_core::Result<()> {
        self.online.finish(o)
    }
}

/// Runs `sc` once with a recorder and every probe; checks each probe against
/// the batch path on the recorded trajectory. Returns the probes' analyses.
fn check(sc: &Scenario, probes: &mut [Probe]) -> Vec<stopgo_core::Result<Analysis>> {
    let mut rec = TrajectoryRecorder::new();
    {
        let mut obs: Vec<&mut dyn Observer> = vec![&mut rec];
        for p in probes.iter_mut() {
            obs.push(p);
        }
        Sim::new(sc).unwrap().run(&mut obs, &mut |_| {}).unwrap();
    }
    let tr = rec.into_trajectory();
    let mut out = Vec::new();
    for p in probes.iter() {
        let ctx = format!("{} / {}", sc.name, p.name);
        let batch = analyze_run(&p.sc, &tr, &p.opts);
        let online = p.online.analysis();
        match (&online, &batch) {
            (Ok(o), Ok(b)) => {
                assert_same_analysis(&ctx, o, b);
                let prep = prepare(
                    &tr,
                    &p.sc.name,
                    Some(p.sc.road.length_m()),
                    None,
                    Intervals::Scenario(&p.sc),
                    &p.opts,
                )
                .unwrap();
                assert_eq!(&prep.analysis, b, "{ctx}: prepare and analyze_run agree");
                assert_same_summary(&ctx, &p.online.summary(), &prep.summary);
            }
            (Err(o), Err(b)) => assert_eq!(o, b, "{ctx}: errors"),
            _ => panic!("{ctx}: online {online:?} vs batch {batch:?}"),
        }
        eprintln!(
            "{ctx}: {} frames, at most {} values held beyond the fixed state",
            p.online.frames(),
            p.most_held
        );
        out.push(online);
    }
    out
}

fn per_sample() -> AnalyzeOptions {
    AnalyzeOptions {
        fuel: FuelAveraging::PerSample,
        ..AnalyzeOptions::default()
    }
}

fn experiment(name: &str) {
    let sc = Scenario::built_in(name).unwrap();
    let mut probes = [
        Probe::new("default", sc.clone(), AnalyzeOptions::default()),
        Probe::new("per-sample fuel", sc.clone(), per_sample()),
    ];
    let res = check(&sc, &mut probes);
    let a = res[0].as_ref().unwrap();
    assert!(a.intervals.len() >= 3, "{name}: {:?}", a.intervals);
    assert!(
        a.intervals
            .iter()
            .any(|m| m.braking_events_per_veh_km > 0.0),
        "{name}: some braking is counted"
    );
    assert!(a.intervals.iter().all(|m| m.fuel_l_per_100km.is_finite()));
    // The probes' memory stays far below the run's size.
    for p in &probes {
        assert!(
            p.most_held < 5_000,
            "{name} / {}: {} values held",
            p.name,
            p.most_held
        );
    }
}

#[test]
fn experiment_a_matches_the_batch_path() {
    experiment("experiment-a");
}

#[test]
fn experiment_b_matches_the_batch_path() {
    experiment("experiment-b");
}

#[test]
fn experiment_c_matches_the_batch_path() {
    experiment("experiment-c");
}

#[test]
fn a_run_without_waves_uses_the_whole_record() {
    let mut sc = Scenario::built_in("ring-human-22").unwrap();
    sc.duration_s = 30.0;
    let mut probes = [
        Probe::new("default", sc.clone(), AnalyzeOptions::default()),
        Probe::new("per-sample fuel", sc.clone(), per_sample()),
    ];
    let res = check(&sc, &mut probes);
    let a = res[0].as_ref().unwrap();
    assert_eq!(a.onset_s, None);
    assert_eq!(a.tau_interval.0, "whole record");
    assert_eq!(a.intervals.len(), 1);
}

fn with_intervals(sc: &Scenario, ivs: &[(&str, f64)]) -> Scenario {
    let mut sc = sc.clone();
    sc.intervals = ivs
        .iter()
        .map(|(l, s)| IntervalSpec {
            label: l.to_string(),
            start_s: *s,
        })
        .collect();
    sc
}

#[test]
fn given_intervals_events_cut_short_and_end_times_match_the_batch_path() {
    // Experiment B cut to 250 s: its events after 250 s are dropped.
    let mut sc = Scenario::built_in("experiment-b").unwrap();
    sc.duration_s = 250.0;
    let end = |e: f64| AnalyzeOptions {
        end_s: Some(e),
        ..AnalyzeOptions::default()
    };
    let d = AnalyzeOptions::default;
    // A start between frames, one at a frame, one 1e-10 s before a frame (the bound tolerance).
    let given = with_intervals(
        &sc,
        &[
            ("Warm-up", 0.0),
            ("Middle", 60.01),
            ("Late waves", 100.0),
            ("Control", 112.0 + 5e-10),
            ("After the end", 1000.0),
        ],
    );
    let no_waves_label = with_intervals(&sc, &[("Start", 0.0), ("Later", 150.0)]);
    let from_late = with_intervals(&sc, &[("Late", 30.0), ("Later", 200.0)]);
    let dropped_out_of_order = with_intervals(&sc, &[("A", 0.0), ("Z", 5000.0), ("B", 100.0)]);
    let out_of_order = with_intervals(&sc, &[("A", 0.0), ("B", 100.0), ("C", 50.0)]);
    let empty = with_intervals(&sc, &[("A", 0.0), ("B", 10.0), ("B again", 10.0)]);
    let all_after = with_intervals(&sc, &[("Late", 300.0), ("Later", 400.0)]);
    let at_the_end = with_intervals(&sc, &[("A", 0.0), ("At the end", 250.0)]);
    let mut probes = vec![
        Probe::new("events", sc.clone(), d()),
        Probe::new("events, per-sample", sc.clone(), per_sample()),
        Probe::new("events, end 180", sc.clone(), end(180.0)),
        Probe::new("events, end 1000", sc.clone(), end(1000.0)),
        Probe::new("given", given.clone(), d()),
        Probe::new("given, end 150", given.clone(), end(150.0)),
        Probe::new("given, end 50", given.clone(), end(50.0)),
        Probe::new("no waves label", no_waves_label.clone(), d()),
        Probe::new("no waves label, per-sample", no_waves_label, per_sample()),
        Probe::new("from 30 s", from_late, d()),
        Probe::new("out of order, dropped", dropped_out_of_order, d()),
        Probe::new("out of order", out_of_order, d()),
        Probe::new("empty interval", empty, d()),
        Probe::new("all after the end", all_after, d()),
        Probe::new("at the end", at_the_end, d()),
    ];
    let res = check(&sc, &mut probes);
    let names: Vec<&str> = probes.iter().map(|p| p.name.as_str()).collect();
    let get = |n: &str| &res[names.iter().position(|x| *x == n).unwrap()];
    let ev = get("events").as_ref().unwrap();
    assert!(
        ev.intervals.iter().all(|m| m.start_s < 250.0),
        "{:?}",
        ev.intervals
    );
    assert_eq!(get("given").as_ref().unwrap().tau_interval.0, "Late waves");
    assert_eq!(
        get("no waves label").as_ref().unwrap().tau_interval.0,
        "onset"
    );
    assert!(get("out of order").is_err());
    assert!(get("empty interval").is_err());
    assert!(get("all after the end").is_err());
    assert!(get("given, end 50").is_err());
    assert_eq!(
        get("out of order, dropped")
            .as_ref()
            .unwrap()
            .intervals
            .len(),
        2
    );
}

#[test]
fn simulate_online_gives_the_online_analysis_and_feeds_extra_observers() {
    let mut sc = Scenario::built_in("ring-human-22").unwrap();
    sc.duration_s = 120.0;
    let opts = AnalyzeOptions::default();
    let mut rec = TrajectoryRecorder::new();
    let r = simulate_online(&sc, &opts, &mut [&mut rec], false, &mut |_| {}).unwrap();
    let (a, s, outcome) = (r.analysis, r.summary, r.outcome);
    assert!(outcome.steps > 0);
    let tr = rec.into_trajectory();
    let mut b = analyze_run(&sc, &tr, &opts).unwrap();
    assert!(a.inst_std_mps.is_empty(), "series are off by default");
    b.inst_mean_mps.clear();
    b.inst_std_mps.clear();
    assert_same_analysis("simulate_online", &a, &b);
    let prep = prepare(
        &tr,
        &sc.name,
        Some(260.0),
        None,
        Intervals::Scenario(&sc),
        &opts,
    )
    .unwrap();
    assert_same_summary("simulate_online", &s, &prep.summary);
}

#[test]
fn results_before_the_end_are_those_of_the_frames_so_far() {
    let mut sc = Scenario::built_in("ring-human-22").unwrap();
    sc.duration_s = 40.0;
    let opts = AnalyzeOptions::default();
    let mut sim = Sim::new(&sc).unwrap();
    let mut online = OnlineMetrics::new(&sc, &opts);
    let mut rec = TrajectoryRecorder::new();
    online.start(&sim.run_info()).unwrap();
    rec.start(&sim.run_info()).unwrap();
    while sim.time_s() < 20.0 {
        sim.step(&mut [&mut online, &mut rec]).unwrap();
    }
    let tr = rec.trajectory.clone();
    let mut b = analyze_run(&sc, &tr, &opts).unwrap();
    b.inst_mean_mps.clear();
    b.inst_std_mps.clear();
    assert_same_analysis("partial", &online.analysis().unwrap(), &b);
}

// ---- the peak tracker against count_peaks ----

/// Keys of all peaks of `x`, the floor raised to `late_floor` from sample `from`.
fn keys(x: &[f64], from: usize, late_floor: f64) -> Vec<f64> {
    let mut out = Vec::new();
    let mut t = PeakTracker::new();
    for (i, &v) in x.iter().enumerate() {
        let floor = if i >= from { late_floor } else { 0.0 };
        t.push(v, floor, &mut |k| out.push(k));
    }
    t.finish(&mut |k| out.push(k));
    out
}

fn signal() -> impl Strategy<Value = Vec<f64>> {
    // Few levels: many plateaus and equal heights; some smooth runs.
    prop_oneof![
        prop::collection::vec((-4i32..=4).prop_map(|k| k as f64 * 0.5), 0..80),
        prop::collection::vec(-3.0f64..3.0, 0..120),
        prop::collection::vec(
            (-2i32..=6).prop_map(|k| (k as f64 * 0.7).sin() * 2.0),
            0..60
        ),
    ]
}

proptest! {
    // A fixed seed: the cases are the same on every run and machine (CI is reproducible).
    #![proptest_config(ProptestConfig { rng_seed: RngSeed::Fixed(2018), ..ProptestConfig::with_cases(2000) })]

    #[test]
    fn tracker_counts_what_count_peaks_counts(x in signal(), tau in 0.0f64..2.5) {
        let ks = keys(&x, usize::MAX, 0.0);
        for t in [tau, 0.0, 0.5, 1.0] {
            let online = ks.iter().filter(|&&k| k > t).count();
            prop_assert_eq!(online, count_peaks(&x, t, t), "tau {}", t);
        }
    }

    #[test]
    fn tracker_with_the_threshold_known_part_way(x in signal(), tau in 0.0f64..2.5, from in 0usize..120) {
        let ks = keys(&x, from, tau);
        let online = ks.iter().filter(|&&k| k > tau).count();
        prop_assert_eq!(online, count_peaks(&x, tau, tau));
    }

    #[test]
    fn tracker_thresholds_at_the_signal_levels(x in prop::collection::vec((-4i32..=4).prop_map(|k| k as f64 * 0.5), 0..60)) {
        // Thresholds equal to heights and prominences: the strict inequalities.
        let ks = keys(&x, usize::MAX, 0.0);
        for k in 0..=8 {
            let t = k as f64 * 0.5;
            let online = ks.iter().filter(|&&v| v > t).count();
            prop_assert_eq!(online, count_peaks(&x, t, t), "tau {}", t);
            let late = keys(&x, 0, t).iter().filter(|&&v| v > t).count();
            prop_assert_eq!(late, count_peaks(&x, t, t), "tau {} from the start", t);
        }
    }

    #[test]
    fn tracker_with_any_floors_at_or_below_the_threshold(
        x in signal(),
        tau in 0.0f64..2.5,
        fs in prop::collection::vec(prop_oneof![0.0f64..1.0, Just(0.0), Just(1.0)], 1..40),
    ) {
        // The floor at each sample: any fraction of tau, rising, falling or equal to it.
        let mut out = Vec::new();
        let mut t = PeakTracker::new();
        for (i, &v) in x.iter().enumerate() {
            t.push(v, fs[i % fs.len()] * tau, &mut |k| out.push(k));
        }
        t.finish(&mut |k| out.push(k));
        let online = out.iter().filter(|&&k| k > tau).count();
        prop_assert_eq!(online, count_peaks(&x, tau, tau));
    }
}

#[test]
fn tracker_examples() {
    let count = |x: &[f64], tau: f64| {
        keys(x, usize::MAX, 0.0)
            .iter()
            .filter(|&&k| k > tau)
            .count()
    };
    let mut x = vec![
        0.0, 0.1, 2.5, 0.2, -0.1, 0.9, 0.9, 0.9, 0.0, 1.5, 3.0, 2.6, 2.8, 1.0, 0.05, 2.2, 2.2, 0.3,
        0.0,
    ];
    for (k, v) in x.iter_mut().enumerate() {
        *v += 0.01 * ((k * 7919) % 13) as f64 / 13.0;
    }
    assert_eq!(count(&x, 1.0), 3);
    assert_eq!(count(&[0.0, 2.0, 1.5, 1.6, 0.0], 1.0), 1);
    assert_eq!(count(&[], 1.0), 0);
    assert_eq!(count(&[0.0, 1.0, 1.0], 0.5), 0, "a flat top at the end");
    assert_eq!(count(&[5.0, 5.0, 3.0], 0.5), 0, "the first sample");
    // A damped oscillation keeps a funnel of open peaks, then one swing clears it.
    let mut t = PeakTracker::new();
    let mut n = 0;
    for i in 0..2000 {
        let v = 2.0 + (i as f64 * 0.3).sin() * (-(i as f64) * 0.002).exp();
        t.push(v, 0.0, &mut |_| n += 1);
    }
    let held = t.held();
    t.push(10.0, 0.0, &mut |_| n += 1);
    assert!(t.held() <= 2, "{held} then {}", t.held());
}

// ---- the floor on braking keys ----

/// A probe, told the run's size or not (then its floor stays 0, so it keeps
/// every key above 0 until tau is known), that also records the most braking
/// keys it kept and the highest floor it used.
struct Floored {
    probe: Probe,
    told: bool,
    most_keys: usize,
    highest_floor: f64,
}

impl Floored {
    fn new(name: &str, sc: &Scenario, opts: &AnalyzeOptions, told: bool) -> Floored {
        Floored {
            probe: Probe::new(name, sc.clone(), opts.clone()),
            told,
            most_keys: 0,
            highest_floor: 0.0,
        }
    }
}

impl Observer for Floored {
    fn start(&mut self, info: &RunInfo) -> stopgo_core::Result<()> {
        if self.told {
            self.probe.start(info)?;
        }
        Ok(())
    }
    fn observe(&mut self, f: &Frame) -> stopgo_core::Result<()> {
        self.probe.observe(f)?;
        let online = &self.probe.online;
        self.most_keys = self.most_keys.max(online.kept_keys());
        self.highest_floor = self.highest_floor.max(online.braking_floor());
        Ok(())
    }
    fn finish(&mut self, o: &RunOutcome) -> stopgo_core::Result<()> {
        self.probe.finish(o)
    }
}

fn no_onset() -> AnalyzeOptions {
    AnalyzeOptions {
        wave_threshold_mps: f64::INFINITY,
        ..AnalyzeOptions::default()
    }
}

/// The ring-large setup (one FollowerStopper AV in 22, its own "Controlled"
/// interval) with `n` vehicles at the same density, for `duration_s`.
fn ring_large(n: usize, duration_s: f64) -> Scenario {
    let mut sc = Scenario::built_in("ring-large").unwrap();
    sc.set_vehicles_at_density(n);
    sc.duration_s = duration_s;
    sc
}

/// Runs `sc` once with a recorder, a probe told the run's size (with a floor)
/// and one not told (without), both with `opts`; checks both against the batch
/// path. Returns both probes and the batch analysis.
fn check_floor(sc: &Scenario, opts: AnalyzeOptions) -> (Floored, Floored, Analysis) {
    let mut floored = Floored::new("with the floor", sc, &opts, true);
    let mut unbounded = Floored::new("without the floor", sc, &opts, false);
    let mut rec = TrajectoryRecorder::new();
    Sim::new(sc)
        .unwrap()
        .run(&mut [&mut rec, &mut floored, &mut unbounded], &mut |_| {})
        .unwrap();
    let tr = rec.into_trajectory();
    let batch = analyze_run(sc, &tr, &opts).unwrap();
    let prep = prepare(
        &tr,
        &sc.name,
        Some(sc.road.length_m()),
        None,
        Intervals::Scenario(sc),
        &opts,
    )
    .unwrap();
    for p in [&floored, &unbounded] {
        let ctx = format!("{} / {}", sc.name, p.probe.name);
        assert_same_analysis(&ctx, &p.probe.online.analysis().unwrap(), &batch);
        assert_same_summary(&ctx, &p.probe.online.summary(), &prep.summary);
        eprintln!(
            "{ctx}: {} frames, at most {} values held, {} of them braking keys; highest floor {} (tau {})",
            p.probe.online.frames(),
            p.probe.most_held,
            p.most_keys,
            p.highest_floor,
            batch.tau_mps2
        );
    }
    (floored, unbounded, batch)
}

#[test]
fn tau_from_the_whole_record_with_a_floor_matches_the_batch_path() {
    // ring-human-22 for 120 s and the ring-large setup at 2,200 vehicles for
    // 60 s, with no onset possible: tau comes from the whole record, whose
    // bound is a floor from the start.
    let mut human = Scenario::built_in("ring-human-22").unwrap();
    human.duration_s = 120.0;
    // The share of keys left: on the 22-car ring most keys kept are peaks that
    // count in the end (tau is high there), and no floor can drop those.
    // (6-22 % on the 22-car ring over seeds 1-10, 22 % with seed 1's draws, the most
    // of the ten; 2-3 % on the large one.)
    for (sc, share) in [(human, 0.3), (ring_large(2200, 60.0), 0.05)] {
        let (with, without, batch) = check_floor(&sc, no_onset());
        let name = &sc.name;
        assert_eq!(batch.tau_interval.0, "whole record", "{name}");
        let tau = batch.tau_mps2;
        assert!(
            with.highest_floor > 0.5 * tau && with.highest_floor <= tau,
            "{name}: floor {}, tau {tau}",
            with.highest_floor
        );
        assert_eq!(without.highest_floor, 0.0);
        assert!(
            batch.intervals[0].braking_events_per_veh_km > 0.0,
            "{name}: some braking is counted"
        );
        // The keys kept shrink to a few per cent; what is left of the values
        // held is mostly the trackers' stacks, a few per vehicle (on the 22-car
        // ring 9-30 % of the values held without the floor over seeds 1-10).
        let (keys, keys_without) = (with.most_keys, without.most_keys);
        assert!(
            (keys as f64) < share * keys_without as f64,
            "{name}: {keys} keys kept with the floor, {keys_without} without"
        );
        let (held, held_without) = (with.probe.most_held, without.probe.most_held);
        assert!(
            held < keys + 8 * with.probe.online.summary().vehicles && 5 * held < 2 * held_without,
            "{name}: {held} values held with the floor, {held_without} without"
        );
    }
}

#[test]
fn the_floor_waits_while_an_onset_may_come() {
    // With the paper's threshold an onset may be detected any time, and an
    // onset's range has no lower bound before it starts: no floor until then.
    let mut sc = ring_large(2200, 30.0);
    sc.braking_tau_from = stopgo_core::analysis::metrics::TauFrom::WavesOrOnset;
    let (with, without, batch) = check_floor(&sc, AnalyzeOptions::default());
    assert_eq!(batch.onset_s, None);
    assert_eq!(batch.tau_interval.0, "whole record");
    assert_eq!(with.highest_floor, 0.0);
    assert_eq!(with.most_keys, without.most_keys);
}

#[test]
fn a_scenario_that_takes_tau_from_the_whole_record_gets_the_floor_from_the_start() {
    // ring-large states `braking_tau_from = "waves-or-whole-record"`: with the paper's
    // threshold (an onset could still be detected) the floor rises all the same, and the
    // online result equals the batch path's, which takes tau from the whole record too.
    let sc = ring_large(2200, 60.0);
    assert_eq!(
        sc.braking_tau_from,
        stopgo_core::analysis::metrics::TauFrom::WavesOrWholeRecord
    );
    let (with, without, batch) = check_floor(&sc, AnalyzeOptions::default());
    assert_eq!(batch.tau_interval.0, "whole record");
    assert!(with.highest_floor > 0.5 * batch.tau_mps2);
    assert!((with.most_keys as f64) < 0.05 * without.most_keys as f64);
    // With the paper's rule and an onset, tau would come from the onset: here it does not.
    let mut sc = Scenario::built_in("ring-human-22").unwrap();
    sc.duration_s = 120.0;
    sc.intervals = vec![stopgo_core::scenario::IntervalSpec {
        label: "All".into(),
        start_s: 0.0,
    }];
    let paper = check_floor(&sc, AnalyzeOptions::default()).2;
    assert_eq!(paper.tau_interval.0, "onset");
    sc.braking_tau_from = stopgo_core::analysis::metrics::TauFrom::WavesOrWholeRecord;
    let whole = check_floor(&sc, AnalyzeOptions::default()).2;
    assert_eq!(whole.tau_interval.0, "whole record");
    assert_ne!(paper.tau_mps2, whole.tau_mps2);
}

/// Hands the online metrics a RunInfo announcing fewer frames than the run has.
struct Understated(OnlineMetrics);

impl Observer for Understated {
    fn start(&mut self, info: &RunInfo) -> stopgo_core::Result<()> {
        let mut info = info.clone();
        info.frames /= 2;
        self.0.start(&info)
    }
    fn observe(&mut self, f: &Frame) -> stopgo_core::Result<()> {
        self.0.observe(f)
    }
    fn finish(&mut self, o: &RunOutcome) -> stopgo_core::Result<()> {
        self.0.finish(o)
    }
}

#[test]
fn more_frames_than_announced_end_the_floor() {
    // A floor was in use when the frames ran over: the result could be off, so it is an error.
    let mut sc = Scenario::built_in("ring-human-22").unwrap();
    sc.duration_s = 60.0;
    let mut floored = Understated(OnlineMetrics::new(&sc, &no_onset()));
    Sim::new(&sc)
        .unwrap()
        .run(&mut [&mut floored], &mut |_| {})
        .unwrap();
    let err = floored.0.analysis().unwrap_err().to_string();
    assert!(
        err.contains("more frames or vehicles than the run announced"),
        "{err}"
    );
    // No floor yet (an onset may still come): the floor just stays 0.
    let mut sc = ring_large(220, 30.0);
    sc.braking_tau_from = stopgo_core::analysis::metrics::TauFrom::WavesOrOnset;
    let opts = AnalyzeOptions::default();
    let mut waiting = Understated(OnlineMetrics::new(&sc, &opts));
    let mut rec = TrajectoryRecorder::new();
    Sim::new(&sc)
        .unwrap()
        .run(&mut [&mut rec, &mut waiting], &mut |_| {})
        .unwrap();
    let tr = rec.into_trajectory();
    let mut batch = analyze_run(&sc, &tr, &opts).unwrap();
    batch.inst_mean_mps.clear();
    batch.inst_std_mps.clear();
    assert_eq!(batch.tau_interval.0, "whole record");
    assert_close(
        "floor at the end",
        waiting.0.braking_floor(),
        batch.tau_mps2,
    );
    assert_same_analysis("understated", &waiting.0.analysis().unwrap(), &batch);
}

// ---- braking keys on file ----

/// The same online metrics twice, one keeping its braking keys in memory and one
/// sending them to its temporary file after `spill` records; compares their
/// analyses (to the bit, by their Debug text) every `every` frames, and records
/// the most keys the second had on file.
struct Twins {
    memory: Probe,
    file: OnlineMetrics,
    spill: usize,
    every: u64,
    most_spilled: usize,
    compared: usize,
}

impl Twins {
    fn new(sc: &Scenario, opts: &AnalyzeOptions, spill: usize, every: u64) -> Twins {
        Twins {
            memory: Probe::new("keys in memory", sc.clone(), opts.clone()),
            file: OnlineMetrics::new(sc, opts)
                .keep_instantaneous(true)
                .spill_keys_after(spill),
            spill,
            every,
            most_spilled: 0,
            compared: 0,
        }
    }

    fn compare(&mut self, ctx: &str) {
        let (a, b) = (self.memory.online.analysis(), self.file.analysis());
        assert_eq!(format!("{a:?}"), format!("{b:?}"), "{ctx}");
        assert_eq!(
            format!("{:?}", self.memory.online.summary()),
            format!("{:?}", self.file.summary()),
            "{ctx}"
        );
        // With a floor they prune at other times (the keys on file not at all).
        if self.file.braking_floor() == 0.0 {
            assert_eq!(
                self.memory.online.kept_keys(),
                self.file.kept_keys(),
                "{ctx}"
            );
        }
        self.compared += 1;
    }
}

impl Observer for Twins {
    fn start(&mut self, info: &RunInfo) -> stopgo_core::Result<()> {
        self.memory.start(info)?;
        self.file.start(info)
    }
    fn observe(&mut self, f: &Frame) -> stopgo_core::Result<()> {
        self.memory.observe(f)?;
        self.file.observe(f)?;
        self.most_spilled = self.most_spilled.max(self.file.spilled_keys());
        if f.index > 0 && f.index.is_multiple_of(self.every) {
            // A clone finishes these: it reads the file as far as it was written.
            self.compare(&format!("frame {}", f.index));
        }
        Ok(())
    }
    fn finish(&mut self, o: &RunOutcome) -> stopgo_core::Result<()> {
        self.memory.finish(o)?;
        self.file.finish(o)
    }
}

#[test]
fn braking_keys_on_file_give_the_same_results_to_the_bit() {
    let mut short = Scenario::built_in("ring-human-22").unwrap();
    short.duration_s = 30.0;
    let mut human = short.clone();
    human.duration_s = 60.0;
    let mut cut = Scenario::built_in("experiment-a").unwrap();
    cut.duration_s = 250.0;
    let own = with_intervals(&human, &[("A", 0.0), ("B", 20.0), ("C", 40.0)]);
    let cases = [
        // The paper's rule, no onset: every key waits to the end (the whole record).
        ("no onset", short, AnalyzeOptions::default(), "whole record"),
        // An onset opens a waves interval: the keys before it wait for it to end.
        ("onset", human, AnalyzeOptions::default(), "Waves start"),
        // The experiment's own waves interval.
        (
            "waves interval",
            cut,
            AnalyzeOptions::default(),
            "Waves start",
        ),
        // Own intervals, tau from the whole record: a floor, ends in the log, pruning.
        (
            "own intervals, floor",
            own.clone(),
            no_onset(),
            "whole record",
        ),
        // Own intervals, the paper's rule: tau from the onset on.
        ("own intervals", own, AnalyzeOptions::default(), "onset"),
    ];
    for (what, sc, opts, source) in cases {
        let mut twins = [
            Twins::new(&sc, &opts, 16, 97),
            Twins::new(&sc, &opts, 2, 331),
        ];
        let mut rec = TrajectoryRecorder::new();
        {
            let [a, b] = &mut twins;
            Sim::new(&sc)
                .unwrap()
                .run(&mut [&mut rec, a, b], &mut |_| {})
                .unwrap();
        }
        let tr = rec.into_trajectory();
        let batch = analyze_run(&sc, &tr, &opts).unwrap();
        for t in &mut twins {
            let ctx = format!("{what}: spill after {} records", t.spill);
            assert_eq!(batch.tau_interval.0, source, "{ctx}");
            t.compare(&ctx);
            assert_same_analysis(&ctx, &t.file.analysis().unwrap(), &batch);
            assert!(t.compared > 1, "{ctx}");
            assert!(t.most_spilled > 0, "{ctx}: some keys went to the file");
            eprintln!(
                "{ctx}: tau from {:?}, at most {} keys on file, {} kept at the end",
                batch.tau_interval.0,
                t.most_spilled,
                t.file.kept_keys()
            );
        }
    }
}

// ---- open roads: vehicles enter and leave ----

/// An open road of `length_m` fed at `demand` veh/h, with `count` vehicles on it at
/// the start (docs/metrics.md, "Open roads").
fn open_road(name: &str, length_m: f64, count: usize, demand: f64, extra: &str) -> Scenario {
    let text = format!(
        r#"name = "{name}"
duration_s = 300.0
step_s = 0.1
output_hz = 10.0
[road]
kind = "open"
length_m = {length_m}
[vehicles]
count = {count}
length_m = 5.0
[noise]
kind = "ou-accel"
sigma_mps2 = 0.3
tau_s = 5.0
[inflow]
demand_veh_per_h = {demand}
length_m = 5.0
{extra}
"#
    );
    Scenario::from_toml_str(&text, name).unwrap()
}

/// Human drivers on the IDM (faster than the default OV-FTL's ring calibration).
const IDM: &str = "[human.model]\nkind = \"idm\"";

/// Relative tolerance of the open road's floats: the batch path sums vehicles in the
/// panel's order, the online metrics bank each vehicle's distance and std when it
/// leaves (and sum each frame over the vehicles' slots), so the sums round apart.
const OPEN_REL: f64 = 1e-9;

fn open_close(a: f64, b: f64) -> bool {
    (a.is_nan() && b.is_nan()) || a == b || (a - b).abs() <= OPEN_REL * a.abs().max(b.abs())
}

/// [`assert_same_analysis`] for an open road: braking within [`OPEN_REL`] too (the
/// same peak counts over a distance summed in another order).
fn assert_same_open_analysis(ctx: &str, on: &Analysis, batch: &Analysis) {
    assert_eq!(on.onset_s, batch.onset_s, "{ctx}: onset");
    assert!(
        open_close(on.tau_mps2, batch.tau_mps2),
        "{ctx}: tau {} vs {}",
        on.tau_mps2,
        batch.tau_mps2
    );
    assert_eq!(on.tau_interval, batch.tau_interval, "{ctx}: tau interval");
    assert_eq!(
        on.intervals.len(),
        batch.intervals.len(),
        "{ctx}: intervals"
    );
    for (o, b) in on.intervals.iter().zip(&batch.intervals) {
        let c = format!("{ctx}: `{}`", b.label);
        assert_eq!(
            (&o.label, o.start_s, o.end_s),
            (&b.label, b.start_s, b.end_s),
            "{c}"
        );
        for (what, x, y) in [
            ("mean v", o.mean_velocity_mps, b.mean_velocity_mps),
            ("std v", o.velocity_std_mps, b.velocity_std_mps),
            ("fuel", o.fuel_l_per_100km, b.fuel_l_per_100km),
            (
                "braking",
                o.braking_events_per_veh_km,
                b.braking_events_per_veh_km,
            ),
            ("throughput", o.throughput_veh_per_h, b.throughput_veh_per_h),
        ] {
            assert!(open_close(x, y), "{c}: {what}: online {x} vs batch {y}");
        }
    }
    assert_eq!(on.inst_std_mps.len(), batch.inst_std_mps.len(), "{ctx}");
    for (k, (o, b)) in on.inst_std_mps.iter().zip(&batch.inst_std_mps).enumerate() {
        assert!(open_close(*o, *b), "{ctx}: inst std {k}: {o} vs {b}");
    }
    for (k, (o, b)) in on
        .inst_mean_mps
        .iter()
        .zip(&batch.inst_mean_mps)
        .enumerate()
    {
        assert!(open_close(*o, *b), "{ctx}: inst mean {k}: {o} vs {b}");
    }
}

/// Records the largest frame and the most vehicles an online probe tracks.
struct OpenProbe {
    probe: Probe,
    most_on_road: usize,
    most_tracked: usize,
    most_spilled: usize,
}

impl Observer for OpenProbe {
    fn start(&mut self, info: &RunInfo) -> stopgo_core::Result<()> {
        self.probe.start(info)
    }
    fn observe(&mut self, f: &Frame) -> stopgo_core::Result<()> {
        self.probe.observe(f)?;
        self.most_on_road = self.most_on_road.max(f.len());
        self.most_tracked = self.most_tracked.max(self.probe.online.tracked_vehicles());
        self.most_spilled = self.most_spilled.max(self.probe.online.spilled_keys());
        Ok(())
    }
    fn finish(&mut self, o: &RunOutcome) -> stopgo_core::Result<()> {
        self.probe.finish(o)
    }
}

/// Runs `sc` with a recorder and the probes; checks each against the batch path.
fn check_open(sc: &Scenario, probes: Vec<Probe>) -> (Vec<OpenProbe>, stopgo_core::Trajectory) {
    let mut probes: Vec<OpenProbe> = probes
        .into_iter()
        .map(|probe| OpenProbe {
            probe,
            most_on_road: 0,
            most_tracked: 0,
            most_spilled: 0,
        })
        .collect();
    let mut rec = TrajectoryRecorder::new();
    {
        let mut obs: Vec<&mut dyn Observer> = vec![&mut rec];
        for p in probes.iter_mut() {
            obs.push(p);
        }
        Sim::new(sc).unwrap().run(&mut obs, &mut |_| {}).unwrap();
    }
    let tr = rec.into_trajectory();
    for p in &probes {
        let (psc, opts) = (&p.probe.sc, &p.probe.opts);
        let ctx = format!("{} / {}", sc.name, p.probe.name);
        let batch = analyze_run(psc, &tr, opts).unwrap();
        assert!(
            batch.wave_speed_mps.iter().all(Option::is_none),
            "{ctx}: no wave speed on an open road"
        );
        let online = p.probe.online.analysis().unwrap();
        assert_same_open_analysis(&ctx, &online, &batch);
        let panel = Panel::from_trajectory_on(&tr, &psc.name, psc.road).unwrap();
        let summary = Summary::of(&panel, opts.wave_threshold_mps);
        let on = p.probe.online.summary();
        assert_eq!(on.vehicles, summary.vehicles, "{ctx}: vehicles");
        assert_eq!(on.avs, summary.avs, "{ctx}: avs");
        assert_eq!(on.onset_s, summary.onset_s, "{ctx}: onset");
        for (what, x, y) in [
            ("duration", on.duration_s, summary.duration_s),
            ("mean speed", on.mean_speed_mps, summary.mean_speed_mps),
            (
                "max inst std",
                on.max_inst_std_mps,
                summary.max_inst_std_mps,
            ),
        ] {
            assert!(open_close(x, y), "{ctx}: {what}: online {x} vs batch {y}");
        }
        // prepare_trajectory with the scenario takes the data as the open road's.
        let prep = stopgo_core::study::prepare_trajectory(
            &tr,
            &psc.name,
            &stopgo_core::study::TrajectoryContext {
                scenario: Some(psc),
                ..Default::default()
            },
            opts,
        )
        .unwrap();
        assert_eq!(prep.panel.open_road_m, Some(psc.road.length_m()), "{ctx}");
        assert_eq!(prep.analysis.intervals, batch.intervals, "{ctx}: prepare");
        eprintln!(
            "{ctx}: {} vehicles, at most {} on the road and {} tracked; tau from {}; {:?}",
            on.vehicles,
            p.most_on_road,
            p.most_tracked,
            batch.tau_interval.0,
            batch
                .intervals
                .iter()
                .map(|m| (
                    m.label.as_str(),
                    m.throughput_veh_per_h,
                    m.braking_events_per_veh_km
                ))
                .collect::<Vec<_>>()
        );
    }
    (probes, tr)
}

#[test]
fn open_roads_match_the_batch_path() {
    let low = |t: f64| AnalyzeOptions {
        wave_threshold_mps: t,
        ..AnalyzeOptions::default()
    };
    let end = AnalyzeOptions {
        end_s: Some(250.0),
        ..AnalyzeOptions::default()
    };
    // Empty at the start, regular arrivals; and 40 vehicles at the start (they leave
    // first, downstream end first, before those that entered), Poisson arrivals.
    let empty = open_road("open-empty", 3000.0, 0, 1800.0, IDM);
    let full = open_road("open-full", 1500.0, 40, 2400.0, r#"arrivals = "poisson""#);
    for sc in [empty, full] {
        let own = with_intervals(&sc, &[("A", 0.0), ("B", 100.0), ("C", 200.0)]);
        let waves = with_intervals(&sc, &[("A", 0.0), ("Waves", 100.0), ("C", 200.0)]);
        let probes = vec![
            Probe::new("default", sc.clone(), AnalyzeOptions::default()),
            Probe::new("per-sample fuel", sc.clone(), per_sample()),
            // A low threshold: an onset, a "Waves start" interval, tau from it.
            Probe::new("onset", sc.clone(), low(0.5)),
            Probe::new("own intervals", own.clone(), AnalyzeOptions::default()),
            Probe::new("own intervals, onset", own.clone(), low(0.5)),
            Probe::new("waves interval", waves, AnalyzeOptions::default()),
            Probe::new("end 250", own.clone(), end.clone()),
            {
                let mut p = Probe::new("keys on file", own.clone(), AnalyzeOptions::default());
                p.online = OnlineMetrics::new(&own, &AnalyzeOptions::default())
                    .keep_instantaneous(true)
                    .spill_keys_after(2);
                p
            },
        ];
        let (probes, _) = check_open(&sc, probes);
        for p in &probes {
            let ctx = format!("{} / {}", sc.name, p.probe.name);
            assert!(
                p.most_tracked <= p.most_on_road,
                "{ctx}: {} tracked, at most {} on the road",
                p.most_tracked,
                p.most_on_road
            );
        }
        let a = probes[3].probe.online.analysis().unwrap();
        // In the last 100 s the road carries the demand (within the arrivals' spread).
        let demand = if sc.name == "open-empty" {
            1800.0
        } else {
            2400.0
        };
        let q = a.intervals[2].throughput_veh_per_h;
        assert!((q - demand).abs() < 0.2 * demand, "{}: {q} veh/h", sc.name);
        assert!(a
            .intervals
            .iter()
            .all(|m| m.braking_events_per_veh_km.is_finite()));
        let onset = probes[2].probe.online.analysis().unwrap();
        assert!(onset.onset_s.is_some(), "{}: an onset at 0.5 m/s", sc.name);
    }
}

#[test]
fn an_open_roads_memory_is_bounded_by_the_vehicles_on_it() {
    // 20 minutes at 1,800 veh/h on 2 km: some 600 vehicles pass, under 80 at once.
    let mut sc = open_road("open-long", 2000.0, 0, 1800.0, IDM);
    sc.duration_s = 1200.0;
    let opts = AnalyzeOptions::default();
    let mut p = Probe::new("default", sc.clone(), opts.clone());
    p.online = OnlineMetrics::new(&sc, &opts)
        .keep_instantaneous(true)
        .spill_keys_after(1024);
    let (probes, _) = check_open(&sc, vec![p]);
    let p = &probes[0];
    let seen = p.probe.online.summary().vehicles;
    assert!(seen > 500, "{seen} vehicles");
    assert!(
        p.most_tracked <= p.most_on_road && p.most_on_road < 100,
        "{} tracked",
        p.most_tracked
    );
    // The paper's rule without an onset keeps every key to the end: on file.
    assert!(p.most_spilled > 0);
    assert!(
        p.probe.most_held < 1024 + 20 * p.most_on_road,
        "{} held",
        p.probe.most_held
    );
}

#[test]
fn a_vehicle_on_an_open_road_for_part_of_an_interval_counts_that_part() {
    // 11 frames at 1 s on a 1 km open road; intervals A [0, 5) and B [5, end].
    // Vehicle 1 (10 m/s) is there throughout and brakes once (-2 m/s^2 at 2 s);
    // vehicle 2, an AV (20 m/s), leaves after the frame at 4 s; vehicle 3 (5 m/s)
    // enters at 6 s. Every vehicle burns 3.6 l/h. An empty frame at 11 s (the road
    // has emptied of the data's vehicles) is no sample.
    let mut sc = open_road("by-hand", 1000.0, 0, 1800.0, "");
    sc = with_intervals(&sc, &[("A", 0.0), ("B", 5.0)]);
    let opts = no_onset();
    let mut online = OnlineMetrics::new(&sc, &opts).keep_instantaneous(true);
    let mut tr = stopgo_core::Trajectory::new("by-hand", Some(1000.0));
    let road = sc.road;
    for k in 0..=11u64 {
        let t = k as f64;
        let mut ids: Vec<u32> = Vec::new();
        if (6..=10).contains(&k) {
            ids.push(3);
        }
        if k <= 10 {
            ids.push(1);
        }
        if k <= 4 {
            ids.push(2);
        }
        let v: Vec<f64> = ids
            .iter()
            .map(|&i| [10.0, 20.0, 5.0][i as usize - 1])
            .collect();
        let a: Vec<f64> = ids
            .iter()
            .map(|&i| if i == 1 && k == 2 { -2.0 } else { 0.0 })
            .collect();
        let x: Vec<f64> = ids.iter().map(|&i| 100.0 * i as f64 + 10.0 * t).collect();
        let roles: Vec<stopgo_core::vehicle::Role> = ids
            .iter()
            .map(|&i| {
                if i == 2 {
                    stopgo_core::vehicle::Role::Av
                } else {
                    stopgo_core::vehicle::Role::Human
                }
            })
            .collect();
        let n = ids.len();
        let (lengths, fuel, nan) = (vec![5.0; n], vec![3.6; n], vec![f64::NAN; n]);
        let controller = vec![0u16; n];
        let f = Frame {
            t_s: t,
            index: k,
            last: k == 11,
            road,
            ids: &ids,
            lengths_m: &lengths,
            roles: &roles,
            distance_m: &x,
            speed_mps: &v,
            accel_mps2: &a,
            gap_m: &nan,
            fuel_l_per_h: &fuel,
            controller: &controller,
            controller_names: &["human"],
            v_cmd_mps: &nan,
            u_mps: &nan,
            lanes: None,
        };
        online.observe(&f).unwrap();
        for i in 0..n {
            tr.push(&f.row(i));
        }
    }
    online.finish(&RunOutcome::default()).unwrap();
    let batch = analyze_run(&sc, &tr, &opts).unwrap();
    let on = online.analysis().unwrap();
    assert_same_open_analysis("by hand", &on, &batch);
    // tau: vehicle 1's acceleration std over its 11 samples (one -2), vehicles 2 and 3 0.
    let s1 = ((4.0 - 4.0 / 11.0) / 10.0f64).sqrt();
    assert!(
        (on.tau_mps2 - s1 / 3.0).abs() < 1e-12,
        "tau {}",
        on.tau_mps2
    );
    let (a, b) = (&on.intervals[0], &on.intervals[1]);
    // A: 5 samples of vehicle 1 and 5 of vehicle 2.
    assert!((a.mean_velocity_mps - 15.0).abs() < 1e-12);
    assert!((a.velocity_std_mps - (10.0 * 25.0 / 9.0f64).sqrt()).abs() < 1e-12);
    // Fuel: 10 samples of 0.001 l over 50 + 100 m.
    assert!((a.fuel_l_per_100km - 0.01 / (150.0 / 1e5)).abs() < 1e-9);
    // Braking: all peaks (1) over all the distance (0.15 km), not the mean of each
    // vehicle's rate ((1 / 0.05 + 0 / 0.1) / 2 = 10).
    assert!(
        (a.braking_events_per_veh_km - 1.0 / 0.15).abs() < 1e-9,
        "{}",
        a.braking_events_per_veh_km
    );
    // Throughput: vehicle 2 left in A, whose frames cover 5 s.
    assert!((a.throughput_veh_per_h - 3600.0 / 5.0).abs() < 1e-9);
    // B: 6 samples of vehicle 1 and 5 of vehicle 3; nobody leaves (the data end there).
    assert!((b.mean_velocity_mps - 85.0 / 11.0).abs() < 1e-12);
    assert_eq!(b.braking_events_per_veh_km, 0.0);
    assert_eq!(b.throughput_veh_per_h, 0.0);
    // The instantaneous std over the vehicles there: one at 5 s (none), two at 6 s.
    assert!(on.inst_std_mps[5].is_nan());
    assert!((on.inst_std_mps[6] - 12.5f64.sqrt()).abs() < 1e-12);
    assert_eq!(on.inst_std_mps.len(), 11);
    let s = online.summary();
    assert_eq!((s.vehicles, s.avs, s.duration_s), (3, 1, 10.0));
    assert_eq!(
        online.tracked_vehicles(),
        2,
        "vehicle 3 took vehicle 2's slot"
    );
}
