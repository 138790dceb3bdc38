//! The fused, vectorised, threaded step against the staged one (docs/engine.md): the
//! same bits for every scenario kind, for 1, 2 and 3 threads and at every SIMD level.

use stopgo_core::behaviour::car_following::{HumanModelSpec, IdmParams, OvmParams};
use stopgo_core::behaviour::noise::NoiseSpec;
use stopgo_core::scenario::{CollisionPolicy, HumanGroupSpec};
use stopgo_core::{Scenario, Sim};

/// Everything a run's state holds, as bits.
fn fingerprint(sim: &Sim) -> Vec<u64> {
    let st = sim.state();
    let mut out: Vec<u64> = [&st.x_m, &st.v_mps, &st.a_mps2, &st.gap_m, &st.v_lead_mps]
        .iter()
        .flat_map(|xs| xs.iter().map(|x| x.to_bits()))
        .collect();
    for c in sim.collisions() {
        out.extend([
            c.t_s.to_bits(),
            c.follower_id as u64,
            c.leader_id as u64,
            c.gap_m.to_bits(),
        ]);
    }
    out
}

/// Runs `sc` to the end (or `steps` steps) with `threads` threads, staged or not.
fn run(sc: &Scenario, threads: usize, staged: bool, steps: usize) -> (Vec<u64>, bool) {
    let mut sim = Sim::new(sc).expect("valid scenario");
    sim.set_threads(threads).unwrap();
    sim.force_staged(staged);
    let fused = sim.is_fused();
    for _ in 0..steps {
        if sim.finished() {
            break;
        }
        sim.step(&mut []).expect("runs");
    }
    (fingerprint(&sim), fused)
}

/// `ring-large` resized to `n` vehicles (one FollowerStopper AV per 22).
fn large(n: usize) -> Scenario {
    let mut sc = Scenario::built_in("ring-large").unwrap();
    sc.vehicles.count = n;
    sc.road = stopgo_core::network::Road::ring(n as f64 * 11.8181818);
    sc.duration_s = 60.0;
    sc
}

/// A ring of plain optimal-velocity drivers (no follow-the-leader term): they collide.
fn crashing() -> Scenario {
    let mut sc = Scenario::built_in("ring-human-22").unwrap();
    sc.human.model = HumanModelSpec::Ovm(OvmParams::default());
    sc.duration_s = 100.0;
    sc
}

/// The scenario kinds the fused pass covers: noise kinds, models, groups that are not
/// consecutive, heterogeneity, collisions resolved, AV laws.
fn cases() -> Vec<(&'static str, Scenario)> {
    let mut out = Vec::new();
    for name in [
        "experiment-a",
        "experiment-b",
        "experiment-c",
        "ring-human-22",
    ] {
        let mut sc = Scenario::built_in(name).unwrap();
        sc.duration_s = sc.duration_s.min(150.0);
        out.push((name, sc));
    }
    let mut idm = Scenario::built_in("ring-human-22").unwrap();
    idm.human.model = HumanModelSpec::Idm(IdmParams::default());
    idm.noise = NoiseSpec::WhiteAccel { sigma: 0.2 };
    idm.duration_s = 100.0;
    out.push(("idm white noise", idm));
    let mut mixed = Scenario::built_in("ring-human-22").unwrap();
    mixed.human.groups.push(HumanGroupSpec {
        ids: None,
        every: Some(3),
        first: None,
        heterogeneity: Some(0.05),
        model: HumanModelSpec::Ovm(OvmParams::default()),
        lane_change: None,
    });
    mixed.duration_s = 100.0;
    mixed.on_collision = CollisionPolicy::Continue;
    out.push(("mixed groups", mixed));
    let mut crash = crashing();
    crash.on_collision = CollisionPolicy::Continue;
    out.push(("collisions resolved", crash));
    out.push(("ring-large 3000", large(3000)));
    // Humans only (the one-pass step), many blocks, collisions resolved.
    let mut humans = colliding_ring(3000);
    humans.duration_s = 30.0;
    out.push(("ring-large 3000 humans with collisions", humans.clone()));
    // The same with vehicles of several lengths (the one-pass step reads them).
    let mut lengths = humans;
    lengths.vehicles.length_m = None;
    lengths.vehicles.lengths_m = Some((0..3000).map(|i| 4.0 + (i % 7) as f64 * 0.25).collect());
    out.push(("ring-large 3000 humans of several lengths", lengths));
    out
}

/// Plain optimal-velocity drivers (they collide) on rings of `n` vehicles at the paper's
/// density, collisions resolved.
fn colliding_ring(n: usize) -> Scenario {
    let mut sc = large(n);
    sc.groups.clear();
    sc.events.clear();
    sc.human.model = HumanModelSpec::Ovm(OvmParams::default());
    sc.on_collision = CollisionPolicy::Continue;
    sc.duration_s = 40.0;
    sc
}

/// The one-pass step against the staged one at sizes around the block (512) and with
/// chunk boundaries: 2, 3, 511, 512, 513, 1024 and 1100 vehicles, 1-3 threads.
#[test]
fn the_one_pass_step_is_the_staged_step_at_every_size() {
    for n in [2, 3, 511, 512, 513, 1024, 1100] {
        let sc = colliding_ring(n);
        let (staged, _) = run(&sc, 1, true, usize::MAX);
        let mut sim = Sim::new(&sc).unwrap();
        sim.run(&mut [], &mut |_| {}).unwrap();
        assert!(
            n < 10 || !sim.collisions().is_empty(),
            "{n} vehicles should collide"
        );
        for threads in [1, 2, 3] {
            let (fused, is_fused) = run(&sc, threads, false, usize::MAX);
            assert!(is_fused);
            assert_eq!(staged, fused, "{n} vehicles, {threads} threads");
        }
    }
}

#[test]
fn fused_and_staged_steps_give_the_same_bits() {
    let mut crashed = false;
    for (name, sc) in cases() {
        let (staged, was_fused) = run(&sc, 1, true, usize::MAX);
        assert!(!was_fused, "{name}");
        let (fused, is_fused) = run(&sc, 1, false, usize::MAX);
        assert!(is_fused, "{name}: the fused pass should apply");
        assert_eq!(staged, fused, "{name}: fused and staged steps differ");
        if name == "collisions resolved" {
            let sim = {
                let mut s = Sim::new(&sc).unwrap();
                s.run(&mut [], &mut |_| {}).unwrap();
                s
            };
            crashed = !sim.collisions().is_empty();
        }
    }
    assert!(crashed, "the collision case should collide");
}

#[test]
fn a_run_is_bit_identical_on_1_2_and_3_threads() {
    // 3000 vehicles: six blocks, split unevenly over 2 and 3 threads.
    let mut cases = cases();
    let mut crash = large(3000);
    crash.human.model = HumanModelSpec::Ovm(OvmParams::default());
    crash.on_collision = CollisionPolicy::Continue;
    cases.push(("ring-large 3000 with collisions", crash.clone()));
    // Humans only: the one-pass step, split over threads, with collisions resolved.
    let mut humans = crash.clone();
    humans.groups.clear();
    humans.events.clear();
    cases.push(("ring-large 3000 humans with collisions", humans.clone()));
    let mut sim = Sim::new(&humans).unwrap();
    for _ in 0..600 {
        sim.step(&mut []).unwrap();
    }
    assert!(
        !sim.collisions().is_empty(),
        "the humans-only crash case should collide"
    );
    let mut sim = Sim::new(&crash).unwrap();
    for _ in 0..600 {
        sim.step(&mut []).unwrap();
    }
    assert!(
        !sim.collisions().is_empty(),
        "the large crash case should collide"
    );
    for (name, sc) in cases {
        let one = run(&sc, 1, false, 600).0;
        for threads in [2, 3] {
            assert_eq!(
                one,
                run(&sc, threads, false, 600).0,
                "{name}: {threads} threads"
            );
        }
    }
}

/// `Sim::advance` (whose steps before the last write no views) ends where as many
/// `Sim::step` calls end, views included, in pieces of any length, on 1 and 2 threads;
/// `Sim::run` ends where stepping to the end does.
#[test]
fn advance_and_run_end_where_as_many_steps_do() {
    for (name, sc) in cases() {
        for threads in [1, 2] {
            let mut stepped = Sim::new(&sc).unwrap();
            let mut advanced = Sim::new(&sc).unwrap();
            stepped.set_threads(threads).unwrap();
            advanced.set_threads(threads).unwrap();
            for k in [1u64, 2, 7, 64, 130] {
                let before = stepped.steps();
                for _ in 0..k {
                    if !stepped.finished() {
                        stepped.step(&mut []).unwrap();
                    }
                }
                let taken = advanced.advance(k, &mut []).unwrap();
                assert_eq!(taken, stepped.steps() - before, "{name}: steps taken");
                assert_eq!(
                    fingerprint(&stepped),
                    fingerprint(&advanced),
                    "{name}: {threads} threads, after advance({k})"
                );
            }
            // The rest in one call, past the end: it stops there.
            let left = sc.total_steps() - advanced.steps();
            let before = stepped.steps();
            while !stepped.finished() {
                stepped.step(&mut []).unwrap();
            }
            assert_eq!(advanced.advance(u64::MAX, &mut []).unwrap(), left, "{name}");
            assert_eq!(stepped.steps() - before, left, "{name}");
            assert!(advanced.finished() && advanced.advance(3, &mut []).unwrap() == 0);
            assert_eq!(
                fingerprint(&stepped),
                fingerprint(&advanced),
                "{name}: {threads} threads, to the end"
            );
            let (to_end, _) = run(&sc, threads, false, usize::MAX);
            let mut ran = Sim::new(&sc).unwrap();
            ran.set_threads(threads).unwrap();
            ran.run(&mut [], &mut |_| {}).unwrap();
            assert_eq!(to_end, fingerprint(&ran), "{name}: run, {threads} threads");
        }
    }
}

/// With observers (frames at 10 Hz, steps at 20 Hz: the one-pass and two-pass steps
/// alternate), the recorded trajectory is the staged step's.
#[test]
fn observed_runs_give_the_staged_steps_frames() {
    use stopgo_core::observe::TrajectoryRecorder;
    for (name, sc) in cases() {
        let record = |staged: bool, threads: usize| {
            let mut sim = Sim::new(&sc).unwrap();
            sim.force_staged(staged);
            sim.set_threads(threads).unwrap();
            let mut rec = TrajectoryRecorder::new();
            sim.run(&mut [&mut rec], &mut |_| {}).unwrap();
            rec.into_trajectory()
        };
        let staged = record(true, 1);
        assert_eq!(staged, record(false, 1), "{name}");
        assert_eq!(staged, record(false, 2), "{name}: 2 threads");
    }
}

#[test]
fn a_model_with_memory_falls_back_to_the_staged_step() {
    let mut sc = Scenario::built_in("ring-human-22").unwrap();
    sc.human.model = HumanModelSpec::from_name("ov-ftl-delayed").unwrap();
    let mut sim = Sim::new(&sc).unwrap();
    assert!(!sim.is_fused());
    sim.set_threads(2).unwrap();
    sim.run(&mut [], &mut |_| {}).unwrap();
    let mut kick = Scenario::built_in("ring-human-22").unwrap();
    kick.noise = NoiseSpec::VelocityKick { sigma: 0.1 };
    assert!(!Sim::new(&kick).unwrap().is_fused());
}

/// A stop-policy collision in the fused passes is the staged step's error, and leaves the
/// same state (nothing moved), on one ring and on 1,100 vehicles over 2 threads.
#[test]
fn a_collision_stops_the_fused_run_as_the_staged_one() {
    let mut large = colliding_ring(1100);
    large.on_collision = CollisionPolicy::Stop;
    for (sc, threads) in [(crashing(), 1), (large, 2)] {
        let err = |staged: bool| {
            let mut sim = Sim::new(&sc).unwrap();
            sim.force_staged(staged);
            sim.set_threads(threads).unwrap();
            let e = sim.run(&mut [], &mut |_| {}).unwrap_err().to_string();
            (e, fingerprint(&sim))
        };
        let (e, state) = err(false);
        assert!(e.contains("collision"), "{e}");
        assert_eq!((e, state), err(true), "{} vehicles", sc.vehicles.count);
    }
}

/// Prints the fingerprint's hash when run as the probe of
/// `runs_are_bit_identical_at_every_simd_level` (which sets STOPGO_SIMD_PROBE).
#[test]
fn simd_probe() {
    if std::env::var("STOPGO_SIMD_PROBE").is_err() {
        return;
    }
    let mut h = 0xcbf2_9ce4_8422_2325u64;
    for (_, sc) in cases() {
        for x in run(&sc, 1, false, 400).0 {
            h = (h ^ x).wrapping_mul(0x100_0000_01b3);
        }
    }
    for (_, sc) in open_cases() {
        let mut sim = Sim::new(&sc).unwrap();
        for _ in 0..400 {
            if sim.finished() {
                break;
            }
            sim.step(&mut []).unwrap();
        }
        for x in open_fingerprint(&sim) {
            h = (h ^ x).wrapping_mul(0x100_0000_01b3);
        }
    }
    println!(
        "PROBE {h:016x} {}",
        stopgo_core::numeric::simd::level().name()
    );
}

#[test]
fn runs_are_bit_identical_at_every_simd_level() {
    let exe = std::env::current_exe().unwrap();
    let mut seen = Vec::new();
    for level in ["baseline", "avx2", "avx512"] {
        let out = std::process::Command::new(&exe)
            .args([
                "--exact",
                "simd_probe",
                "--nocapture",
                "--test-threads",
                "1",
            ])
            .env("STOPGO_SIMD_PROBE", "1")
            .env("STOPGO_SIMD", level)
            .output()
            .unwrap();
        let text = String::from_utf8_lossy(&out.stdout);
        let line = text
            .lines()
            .find_map(|l| l.split_once("PROBE ").map(|(_, p)| p))
            .unwrap_or_else(|| panic!("no probe output: {text}"))
            .to_string();
        seen.push(line);
    }
    // Each level ran as asked where the CPU has it.
    let cpu = stopgo_core::numeric::simd::detected();
    for (line, want) in seen.iter().zip([
        stopgo_core::numeric::simd::Level::Baseline,
        stopgo_core::numeric::simd::Level::Avx2,
        stopgo_core::numeric::simd::Level::Avx512,
    ]) {
        assert!(line.ends_with(want.min(cpu).name()), "{line} for {want:?}");
    }
    let hashes: Vec<&str> = seen.iter().map(|l| &l[..16]).collect();
    assert!(
        hashes.iter().all(|h| *h == hashes[0]),
        "levels differ: {seen:?}"
    );
    assert!(seen[0].ends_with("baseline"), "{seen:?}");
}

/// Open roads without acceleration noise (the fused passes draw it by index): an empty
/// road filling from the inflow, a filled road whose vehicles leave and enter, arriving
/// AVs, vehicles of several lengths, collisions resolved and a recorded leader.
fn open_cases() -> Vec<(&'static str, Scenario)> {
    let road = |extra: &str, count: usize, length_m: f64, duration_s: f64| {
        let text = format!(
            r#"
name = "open-fused"
duration_s = {duration_s}
step_s = 0.1
output_hz = 2.0
[road]
kind = "open"
length_m = {length_m}
[vehicles]
count = {count}
length_m = 4.5
start = "uniform-equilibrium"
[human.model]
kind = "idm"
[noise]
kind = "none"
[fuel]
kind = "none"
[inflow]
demand_veh_per_h = 2400.0
length_m = 4.5
{extra}
"#
        );
        Scenario::from_toml_str(&text, "open-fused").unwrap()
    };
    let mut out = vec![
        ("open road filling", road("", 0, 5000.0, 400.0)),
        ("open road of 1,100 leaving", road("", 1100, 22000.0, 60.0)),
        (
            "open road with arriving AVs",
            road(
                "av_share = 0.3\nav_controller = { kind = \"follower-stopper\" }\nav_u_mps = 20.0",
                600,
                12000.0,
                60.0,
            ),
        ),
    ];
    let mut lengths = road("", 700, 14000.0, 40.0);
    lengths.vehicles.length_m = None;
    lengths.vehicles.lengths_m = Some((0..700).map(|i| 4.0 + (i % 7) as f64 * 0.25).collect());
    out.push(("open road of several lengths", lengths));
    let mut crash = road(
        "insertion_decel_mps2 = 40.0\nmin_gap_m = 0.5",
        600,
        6000.0,
        60.0,
    );
    // Sluggish optimal-velocity drivers: the arrivals run into the road's last vehicles.
    crash.human.model = HumanModelSpec::Ovm(OvmParams {
        alpha_per_s: 0.2,
        ..OvmParams::default()
    });
    crash.vehicles.perturbation_m = 3.0;
    crash.on_collision = CollisionPolicy::Continue;
    out.push(("open road with collisions resolved", crash));
    let mut platoon = Scenario::built_in("platoon-replay").unwrap();
    platoon.noise = NoiseSpec::None;
    platoon.duration_s = 200.0;
    out.push(("platoon-replay without noise", platoon));
    out
}

/// Everything an open road's state holds, as bits: the ids and the counts besides
/// [`fingerprint`].
fn open_fingerprint(sim: &Sim) -> Vec<u64> {
    let mut out = fingerprint(sim);
    out.extend(sim.state().ids.iter().map(|&id| id as u64));
    out.push(sim.state().ids.len() as u64);
    out.push(sim.outcome().road.entered);
    out.push(sim.outcome().road.left);
    out
}

/// The fused passes on open roads give the staged step's bits after every step, on 1
/// and 2 threads, and the same frames with observers.
#[test]
fn open_roads_fused_and_staged_give_the_same_bits() {
    use stopgo_core::observe::TrajectoryRecorder;
    let mut collided = false;
    for (name, sc) in open_cases() {
        let mut staged = Sim::new(&sc).unwrap();
        staged.force_staged(true);
        let mut fused: Vec<Sim> = [1, 2]
            .iter()
            .map(|&threads| {
                let mut sim = Sim::new(&sc).unwrap();
                sim.set_threads(threads).unwrap();
                assert!(sim.is_fused(), "{name}: the fused passes should apply");
                sim
            })
            .collect();
        while !staged.finished() {
            staged.step(&mut []).unwrap();
            let want = open_fingerprint(&staged);
            for (k, sim) in fused.iter_mut().enumerate() {
                sim.step(&mut []).unwrap();
                assert_eq!(
                    want,
                    open_fingerprint(sim),
                    "{name}: {} threads, step {}",
                    k + 1,
                    staged.steps()
                );
            }
        }
        assert!(
            sc.inflow.is_none() || staged.outcome().road.entered > 0,
            "{name}: vehicles enter"
        );
        collided |= !staged.collisions().is_empty();
        let record = |force: bool| {
            let mut sim = Sim::new(&sc).unwrap();
            sim.force_staged(force);
            let mut rec = TrajectoryRecorder::new();
            sim.run(&mut [&mut rec], &mut |_| {}).unwrap();
            (rec.into_trajectory(), open_fingerprint(&sim))
        };
        assert_eq!(record(true), record(false), "{name}: observed");
    }
    assert!(collided, "the collision case should collide");
}

#[test]
fn an_open_road_with_acceleration_noise_or_zones_runs_the_staged_step() {
    for name in ["open-road", "work-zone", "platoon-replay"] {
        let sc = Scenario::built_in(name).unwrap();
        let fused = Sim::new(&sc).unwrap().is_fused();
        assert_eq!(fused, name == "open-road", "{name}");
    }
}
