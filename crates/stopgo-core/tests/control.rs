//! The AV stack in the engine: the paper's experiments and AV safety.

use proptest::prelude::*;
use proptest::test_runner::RngSeed;
use stopgo_core::analysis::metrics::{is_waves_label, AnalyzeOptions, IntervalMetrics};
use stopgo_core::analysis::paper;
use stopgo_core::behaviour::noise::NoiseSpec;
use stopgo_core::control::laws::{ControllerSpec, PiSaturationParams, SafetyDistance};
use stopgo_core::scenario::EventSpec;
use stopgo_core::study::{mean_intervals, run_seed, simulate};
use stopgo_core::{Scenario, Sim};

/// Interval metrics of `name` averaged over seeds 1..=n (by label and occurrence), and the onsets.
fn mean_tables(name: &str, n: u64) -> (Vec<IntervalMetrics>, Vec<Option<f64>>) {
    let base = Scenario::built_in(name).unwrap();
    let runs: Vec<_> = (1..=n)
        .map(|seed| run_seed(&base, seed, &AnalyzeOptions::default()).unwrap())
        .collect();
    let analyses: Vec<_> = runs.iter().map(|r| &r.analysis).collect();
    let means = mean_intervals(&analyses)
        .iter()
        .map(|s| s.means())
        .collect();
    (means, runs.iter().map(|r| r.analysis.onset_s).collect())
}

/// Seeds of the calibration's checks: 200. The checks are about the model's means, and
/// over 10 seeds their sampling error is as large as the margins: the waves std's standard
/// error is about 0.1 m/s (4 % of the paper's B, whose mean is 24 % above it), C's controlled
/// braking's about 8 % of the waves interval's (its mean is 23 %, the check 26 %). Over 200
/// seeds they are 0.9 % and 1.6 % (docs/calibration.md, "What holds").
const SEEDS: u64 = 200;

fn check_experiment(name: &str, exp: &str, control_start_s: f64) -> Vec<IntervalMetrics> {
    let (t, onsets) = mean_tables(name, SEEDS);
    let before = onsets
        .iter()
        .filter(|o| o.is_some_and(|t| t < control_start_s))
        .count();
    assert!(
        before as u64 * 10 >= 9 * SEEDS,
        "{name}: waves before control in {before}/{SEEDS} seeds ({onsets:?})"
    );
    let ws = t.iter().find(|m| is_waves_label(&m.label)).unwrap();
    let best = t
        .iter()
        .filter(|m| m.label.starts_with("Autonomy") || m.label.starts_with("Control"))
        .min_by(|a, b| a.velocity_std_mps.total_cmp(&b.velocity_std_mps))
        .unwrap();
    assert!(
        best.velocity_std_mps < 0.5 * ws.velocity_std_mps,
        "{name}: std {} vs waves {}",
        best.velocity_std_mps,
        ws.velocity_std_mps
    );
    assert!(
        best.braking_events_per_veh_km < 0.26 * ws.braking_events_per_veh_km,
        "{name}: braking {} vs {}",
        best.braking_events_per_veh_km,
        ws.braking_events_per_veh_km
    );
    assert!(
        best.fuel_l_per_100km < 0.78 * ws.fuel_l_per_100km,
        "{name}: fuel {} vs {}",
        best.fuel_l_per_100km,
        ws.fuel_l_per_100km
    );
    let (pws, _) = paper::waves_and_best(exp).unwrap();
    let p_std = pws.velocity_std_mps.unwrap();
    assert!(
        (ws.velocity_std_mps - p_std).abs() / p_std <= 0.25,
        "{name}: waves std {} vs paper {p_std}",
        ws.velocity_std_mps
    );
    let p_brake = pws.braking_events_per_veh_km.unwrap();
    let ratio = ws.braking_events_per_veh_km / p_brake;
    assert!(
        (0.5..=2.0).contains(&ratio),
        "{name}: waves braking {} vs paper {p_brake}",
        ws.braking_events_per_veh_km
    );
    t
}

#[test]
fn experiment_a_reproduces_the_papers_pattern() {
    let t = check_experiment("experiment-a", "A", 126.0);
    let std_of = |label: &str| {
        t.iter()
            .find(|m| m.label == label)
            .unwrap()
            .velocity_std_mps
    };
    // A set point above the traffic's mean speed brings waves back (8.00 m/s).
    assert!(std_of("Autonomy 8.00m/s") > 3.0 * std_of("Autonomy 7.00m/s"));
}

#[test]
fn experiment_b_reproduces_the_papers_pattern() {
    check_experiment("experiment-b", "B", 112.0);
}

#[test]
fn experiment_c_reproduces_the_papers_pattern() {
    check_experiment("experiment-c", "C", 218.0);
}

#[test]
fn no_av_collision_in_200_seeds_of_each_experiment() {
    for name in ["experiment-a", "experiment-b", "experiment-c"] {
        for seed in 1..=200 {
            let mut sc = Scenario::built_in(name).unwrap();
            sc.seed = seed;
            let mut sim = Sim::new(&sc).unwrap();
            let r = sim.run(&mut [], &mut |_| {});
            assert!(r.is_ok(), "{name} seed {seed}: {:?}", r.err());
        }
    }
}

#[test]
fn literal_pi_safety_distance_is_offered_and_differs() {
    let mut sc = Scenario::built_in("experiment-c").unwrap();
    sc.events[0].controller = Some(ControllerSpec::PiSaturation(PiSaturationParams {
        safety_distance: SafetyDistance::Literal,
        ..Default::default()
    }));
    sc.on_collision = stopgo_core::scenario::CollisionPolicy::Continue;
    let lit = simulate(&sc, &mut |_| {}).unwrap().trajectory;
    let def = simulate(&Scenario::built_in("experiment-c").unwrap(), &mut |_| {})
        .unwrap()
        .trajectory;
    assert_ne!(lit.velocity_mps, def.velocity_mps);
}

fn av_scenario(
    controller: ControllerSpec,
    seed: u64,
    sigma: f64,
    u: f64,
    start: f64,
    perturb: f64,
) -> Scenario {
    let mut sc = Scenario::built_in("ring-human-22").unwrap();
    sc.seed = seed;
    sc.duration_s = 240.0;
    sc.noise = NoiseSpec::OuAccel {
        sigma_mps2: sigma,
        tau_s: 5.0,
    };
    sc.vehicles.perturbation_m = perturb;
    sc.events = vec![EventSpec {
        t_s: start,
        vehicle: Some(21),
        group: None,
        controller: Some(controller),
        human: false,
        u_mps: Some(u),
        u_mph: None,
        u_source: None,
        label: None,
    }];
    // Humans may touch under strong noise; the property is about the AV's own gap.
    sc.on_collision = stopgo_core::scenario::CollisionPolicy::Continue;
    sc
}

/// The AV's (vehicle 21, index 20) bumper-to-bumper gap from the positions after
/// the last step, before the engine's collision stage could resolve an overlap
/// (`sim.gaps_m()` is as of the step's start and reset to 0.01 m by
/// `on_collision = "continue"`, so it cannot show a collision).
fn av_true_gap_m(sim: &Sim) -> f64 {
    let (x, len) = (sim.positions_m(), sim.lengths_m());
    let n = x.len();
    let (i, l) = (20, 21 % n);
    let ring = sim.road().length_m();
    let wrap = if l < i { ring } else { 0.0 };
    x[l] + wrap - len[l] - x[i]
}

/// Runs `sc` to the end: the AV keeps a positive gap after every step and no
/// collision names it as the follower.
fn av_gap_stays_positive(sc: &Scenario) -> Result<(), TestCaseError> {
    let mut sim = Sim::new(sc).unwrap();
    while !sim.finished() {
        prop_assert!(sim.step(&mut []).is_ok());
        let g = av_true_gap_m(&sim);
        prop_assert!(g > 0.0, "AV gap {} m at {} s", g, sim.time_s());
    }
    prop_assert!(
        sim.collisions().iter().all(|c| c.follower_id != 21),
        "{:?}",
        sim.collisions()
    );
    Ok(())
}

/// `av_scenario` with drivers that brake at `brake_mps2` at most, the human model's
/// braking limit, which wave-stricken leaders reach.
fn braking_scenario(
    controller: ControllerSpec,
    seed: u64,
    sigma: f64,
    u: f64,
    start: f64,
    brake_mps2: f64,
) -> Scenario {
    let mut sc = av_scenario(controller, seed, sigma, u, start, 1.0);
    sc.human.min_accel_mps2 = Some(-brake_mps2);
    sc
}

proptest! {
    // A fixed seed: the cases are the same on every run and machine (CI is reproducible).
    #![proptest_config(ProptestConfig { rng_seed: RngSeed::Fixed(2018), ..ProptestConfig::with_cases(40) })]

    #[test]
    fn follower_stopper_av_gap_stays_positive(seed in 0u64..10_000, sigma in 0.0f64..0.6, u in 4.0f64..9.0, start in 0.0f64..150.0, perturb in 0.0f64..3.0) {
        let sc = av_scenario(ControllerSpec::FollowerStopper(Default::default()), seed, sigma, u, start, perturb);
        av_gap_stays_positive(&sc)?;
    }

    #[test]
    fn pi_saturation_av_gap_stays_positive(seed in 0u64..10_000, sigma in 0.0f64..0.6, start in 0.0f64..150.0, perturb in 0.0f64..3.0) {
        let sc = av_scenario(ControllerSpec::PiSaturation(Default::default()), seed, sigma, 0.0, start, perturb);
        av_gap_stays_positive(&sc)?;
    }
}

proptest! {
    // Each automated law, set points over the whole range users give (3-15 m/s),
    // leaders braking as hard as the human model allows (up to the AV's own 8 m/s^2
    // brake and beyond): the safe-speed layer (`av.safe_reaction_s`) keeps the AV
    // clear. (`trained-human`, a person driving, has its own test below.)
    #![proptest_config(ProptestConfig { rng_seed: RngSeed::Fixed(14), ..ProptestConfig::with_cases(24) })]

    #[test]
    fn every_automated_law_keeps_clear_of_hard_braking_leaders(law in 0usize..2, seed in 0u64..10_000, sigma in 0.0f64..0.6, u in 3.0f64..15.0, start in 0.0f64..100.0, brake in 3.0f64..10.0) {
        let controller = match law {
            0 => ControllerSpec::FollowerStopper(Default::default()),
            _ => ControllerSpec::PiSaturation(Default::default()),
        };
        let sc = braking_scenario(controller, seed, sigma, u, start, brake);
        av_gap_stays_positive(&sc)?;
    }
}

proptest! {
    // Experiment B's trained driver, set points 3-15 m/s, behind drivers braking up to
    // its own 7 m/s^2: beyond the safe speed it brakes fully (soak findings, issue 14).
    #![proptest_config(ProptestConfig { rng_seed: RngSeed::Fixed(15), ..ProptestConfig::with_cases(24) })]

    #[test]
    fn the_trained_driver_keeps_clear_of_hard_braking_leaders(seed in 0u64..10_000, sigma in 0.0f64..0.6, u in 3.0f64..15.0, start in 0.0f64..100.0, brake in 3.0f64..7.0) {
        let controller = ControllerSpec::TrainedHuman(Default::default());
        let sc = braking_scenario(controller, seed, sigma, u, start, brake);
        av_gap_stays_positive(&sc)?;
    }
}

/// The property test can fail: with the safe-speed layer and emergency braking
/// off, FollowerStopper at U = 13 m/s runs into its leader (the collision of issue 14).
#[test]
fn without_the_safe_speed_layer_follower_stopper_collides_at_high_set_points() {
    let mut sc = Scenario::built_in("experiment-a").unwrap();
    for e in &mut sc.events {
        if e.u_mps.is_some() {
            e.u_mps = Some(13.0);
        }
    }
    sc.seed = 2;
    sc.on_collision = stopgo_core::scenario::CollisionPolicy::Continue;
    let av_hits = |sc: &Scenario| {
        let run = simulate(sc, &mut |_| {}).unwrap();
        run.outcome
            .collisions
            .iter()
            .filter(|c| c.follower_id == 21)
            .count()
    };
    assert_eq!(av_hits(&sc), 0);
    sc.av.safe_reaction_s = 0.0;
    assert!(av_hits(&sc) > 0);
}

#[test]
fn external_controller_is_driven_step_by_step() {
    let mut sc = Scenario::built_in("ring-human-21").unwrap();
    sc.duration_s = 60.0;
    sc.events = vec![EventSpec {
        t_s: 10.0,
        vehicle: Some(21),
        group: None,
        controller: Some(ControllerSpec::External(Default::default())),
        human: false,
        u_mps: None,
        u_mph: None,
        u_source: None,
        label: None,
    }];
    let mut sim = Sim::new(&sc).unwrap();
    while sim.time_s() < 10.0 {
        sim.step(&mut []).unwrap();
    }
    sim.step(&mut []).unwrap();
    assert_eq!(sim.controller_of(21), "external");
    while !sim.finished() {
        sim.set_external_command(21, 3.0).unwrap();
        sim.step(&mut []).unwrap();
    }
    assert!(
        (sim.speeds_mps()[20] - 3.0).abs() < 0.3,
        "{}",
        sim.speeds_mps()[20]
    );
    assert!(sim.set_external_command(5, 1.0).is_err());
}

/// An AV under the external law commanded far too fast for its gap: emergency
/// braking (`av.aeb_ttc_s`) acts with ideal actuation as with the plant.
#[test]
fn emergency_braking_acts_under_ideal_actuation() {
    let collisions = |aeb_ttc_s: f64| {
        let mut sc = Scenario::built_in("ring-human-22").unwrap();
        sc.duration_s = 120.0;
        sc.on_collision = stopgo_core::scenario::CollisionPolicy::Continue;
        sc.av.ideal_actuation = true;
        sc.av.aeb_ttc_s = aeb_ttc_s;
        sc.events = vec![EventSpec {
            t_s: 30.0,
            vehicle: Some(1),
            group: None,
            controller: Some(ControllerSpec::from_name("external").unwrap()),
            human: false,
            u_mps: None,
            u_mph: None,
            u_source: None,
            label: None,
        }];
        sc.validate("t").unwrap();
        let mut sim = Sim::new(&sc).unwrap();
        while !sim.finished() {
            if sim.controller_of(1) == "external" {
                sim.set_external_command(1, 20.0).unwrap();
            }
            sim.step(&mut []).unwrap();
        }
        sim.collisions()
            .iter()
            .filter(|c| c.follower_id == 1)
            .count()
    };
    // Humans in the waves brake harder than the plant's 8 m/s² (see the research
    // issue on human decelerations), so emergency braking cannot avert every one.
    let (without, with) = (collisions(0.0), collisions(1.5));
    assert!(
        with * 3 <= without,
        "emergency braking: {with} collisions, without: {without}"
    );
}

/// `av_gap_stays_positive` fails where the AV does run into its leader: with the
/// safe-speed layer off, FollowerStopper at U = 13 m/s behind drivers braking at
/// 9 m/s^2 (under `on_collision = "continue"`, which hides overlaps from `gaps_m`).
#[test]
fn the_gap_property_sees_an_av_collision() {
    let failures = (0..6)
        .filter(|&seed| {
            let mut sc = braking_scenario(
                ControllerSpec::FollowerStopper(Default::default()),
                seed,
                0.3,
                13.0,
                60.0,
                9.0,
            );
            sc.av.safe_reaction_s = 0.0;
            av_gap_stays_positive(&sc).is_err()
        })
        .count();
    assert!(failures > 0);
}

/// The trained driver's property can fail: with the safe-speed layer off, the driver at
/// U = 13 m/s behind drivers braking at 7 m/s^2 runs into its leader in some seeds.
#[test]
fn the_trained_driver_collides_without_the_safe_speed_layer() {
    let failures = (0..6)
        .filter(|&seed| {
            let mut sc = braking_scenario(
                ControllerSpec::TrainedHuman(Default::default()),
                seed,
                0.3,
                13.0,
                60.0,
                7.0,
            );
            sc.av.safe_reaction_s = 0.0;
            av_gap_stays_positive(&sc).is_err()
        })
        .count();
    assert!(failures > 0);
}
