//! Engine invariants: equilibrium, linear stability, determinism, waves, collisions.

use stopgo_core::analysis::panel::Panel;
use stopgo_core::analysis::stability::{partials, ring_growth_rate};
use stopgo_core::behaviour::car_following::{HumanModelSpec, IdmParams, OvFtlParams};
use stopgo_core::behaviour::noise::NoiseSpec;
use stopgo_core::scenario::StartKind;
use stopgo_core::study::{simulate, Summary};
use stopgo_core::{Scenario, Sim};

fn uniform_ring(model: HumanModelSpec, n: usize, ring: f64, duration: f64) -> Scenario {
    let mut sc = Scenario::built_in("ring-human-22").unwrap();
    sc.human.model = model;
    sc.human.max_accel_mps2 = None;
    sc.noise = NoiseSpec::None;
    sc.vehicles.count = n;
    sc.vehicles.fleet = None;
    sc.vehicles.length_m = Some(4.5);
    sc.vehicles.start = StartKind::UniformEquilibrium;
    sc.road = stopgo_core::network::Road::ring(ring);
    sc.duration_s = duration;
    sc
}

#[test]
fn uniform_ring_stays_at_equilibrium_for_ovftl_and_idm() {
    for model in [
        HumanModelSpec::OvFtl(OvFtlParams::default()),
        HumanModelSpec::Idm(IdmParams::default()),
    ] {
        let sc = uniform_ring(model, 22, 260.0, 600.0);
        let gap = (260.0 - 22.0 * 4.5) / 22.0;
        let v_eq = model.equilibrium_speed(gap);
        assert!(v_eq > 1.0, "{model:?}");
        let mut sim = Sim::new(&sc).unwrap();
        let mut worst: f64 = 0.0;
        while !sim.finished() {
            sim.step(&mut []).unwrap();
            for v in sim.speeds_mps() {
                worst = worst.max((v - v_eq).abs());
            }
        }
        // The default ring is linearly unstable: it amplifies round-off (about 1e-16)
        // over 600 s, but a real forcing would show as a drift of cm/s.
        assert!(
            worst < 1e-6,
            "{} drifted {worst} m/s from {v_eq}",
            model.name()
        );
    }
}

/// Growth of the speed spread from a 0.5 m perturbation, noise off.
fn perturbation_growth(model: HumanModelSpec, n: usize, ring: f64) -> (f64, f64) {
    let mut sc = uniform_ring(model, n, ring, 300.0);
    sc.vehicles.perturbation_m = 0.5;
    let mut sim = Sim::new(&sc).unwrap();
    let spread = |s: &Sim| {
        let v = s.speeds_mps();
        v.iter().cloned().fold(f64::MIN, f64::max) - v.iter().cloned().fold(f64::MAX, f64::min)
    };
    for _ in 0..200 {
        sim.step(&mut []).unwrap();
    }
    let early = spread(&sim);
    while sim.time_s() < 150.0 {
        sim.step(&mut []).unwrap();
    }
    let gap = (ring - n as f64 * 4.5) / n as f64;
    let f = |g: f64, v: f64, vl: f64| model.accel(g, v, vl);
    let rate = ring_growth_rate(partials(&f, gap, model.equilibrium_speed(gap)), n);
    (spread(&sim) / early, rate)
}

#[test]
fn perturbations_grow_where_linear_theory_says_unstable_and_decay_where_stable() {
    // Unstable: the default OV-FTL on the 22-car ring. Stable: Seibold-Pohlmann's
    // Sugiyama tuning on a 260 m ring (models.md).
    let unstable = HumanModelSpec::OvFtl(OvFtlParams::default());
    let stable = HumanModelSpec::OvFtl(OvFtlParams {
        alpha_per_s: 0.5,
        beta_m2_per_s: 20.0,
        vm_mps: 9.722,
        d0_m: 2.23,
        d_star: 2.0,
    });
    let (g_u, r_u) = perturbation_growth(unstable, 22, 260.0);
    assert!(r_u > 0.0, "theory: unstable, rate {r_u}");
    assert!(g_u > 10.0, "simulation: spread grew only {g_u}x");
    let (g_s, r_s) = perturbation_growth(stable, 22, 260.0);
    assert!(r_s < 0.0, "theory: stable, rate {r_s}");
    assert!(g_s < 0.5, "simulation: spread changed {g_s}x");
    // The same model is unstable on Sugiyama's 230 m ring, in theory and simulation.
    let (g_230, r_230) = perturbation_growth(stable, 22, 230.0);
    assert!(
        r_230 > 0.0 && g_230 > 1.0,
        "230 m: rate {r_230}, growth {g_230}"
    );
}

#[test]
fn same_seed_same_bytes_other_seed_differs() {
    let sc = Scenario::built_in("ring-human-21").unwrap();
    let a = simulate(&sc, &mut |_| {}).unwrap().trajectory;
    let b = simulate(&sc, &mut |_| {}).unwrap().trajectory;
    assert_eq!(a, b);
    let mut sc2 = sc.clone();
    sc2.seed = 2;
    let c = simulate(&sc2, &mut |_| {}).unwrap().trajectory;
    assert_ne!(a.velocity_mps, c.velocity_mps);
}

#[test]
fn default_rings_form_waves_on_their_own() {
    for name in ["ring-human-21", "ring-human-22"] {
        let mut waves = 0;
        for seed in 1..=10 {
            let mut sc = Scenario::built_in(name).unwrap();
            sc.seed = seed;
            sc.duration_s = 200.0;
            let run = simulate(&sc, &mut |_| {}).unwrap();
            let p = Panel::from_trajectory(&run.trajectory, name, Some(260.0)).unwrap();
            let s = Summary::of(&p, 2.5);
            assert!(
                (4.0..=8.0).contains(&s.mean_speed_mps),
                "{name} seed {seed}: mean {}",
                s.mean_speed_mps
            );
            if s.onset_s.is_some() {
                waves += 1;
            }
        }
        assert!(waves >= 9, "{name}: waves in {waves}/10 seeds");
    }
}

#[test]
fn no_collision_in_100_seeds_of_600_s() {
    for name in ["ring-human-21", "ring-human-22"] {
        for seed in 1..=100 {
            let mut sc = Scenario::built_in(name).unwrap();
            sc.seed = seed;
            let mut sim = Sim::new(&sc).unwrap();
            let out = sim.run(&mut [], &mut |_| {});
            assert!(out.is_ok(), "{name} seed {seed}: {:?}", out.err());
            assert!(sim.gaps_m().iter().all(|g| *g > 0.0));
        }
    }
}

#[test]
fn output_rate_is_independent_of_the_step() {
    for dt in [0.01, 0.05, 0.1] {
        let mut sc = Scenario::built_in("ring-human-21").unwrap();
        sc.step_s = dt;
        sc.duration_s = 10.0;
        let tr = simulate(&sc, &mut |_| {}).unwrap().trajectory;
        // 30 Hz over 10 s: samples at 0, 1/30, ..., 10 s.
        assert_eq!(tr.len(), 301 * 21, "dt {dt}");
        let last = tr.timestamp_s.last().unwrap();
        assert!((last - 10.0).abs() < 1e-9);
    }
}

#[test]
fn collision_is_reported_with_time_and_vehicles() {
    // Explicit start: vehicle 1 fast and close behind a stopped vehicle 2.
    let mut sc = Scenario::built_in("ring-human-21").unwrap();
    sc.vehicles.count = 3;
    sc.vehicles.fleet = None;
    sc.vehicles.length_m = Some(4.5);
    sc.vehicles.start = StartKind::Explicit;
    sc.vehicles.positions_m = Some(vec![0.0, 5.0, 100.0]);
    sc.vehicles.speeds_mps = Some(vec![15.0, 0.0, 0.0]);
    sc.human.min_accel_mps2 = Some(-1.0);
    sc.duration_s = 5.0;
    let err = simulate(&sc, &mut |_| {}).unwrap_err().to_string();
    assert!(
        err.contains("collision at t =") && err.contains("vehicle 1 ran into vehicle 2"),
        "{err}"
    );
    sc.on_collision = stopgo_core::scenario::CollisionPolicy::Continue;
    let run = simulate(&sc, &mut |_| {}).unwrap();
    assert!(!run.outcome.collisions.is_empty());
    assert_eq!(run.outcome.collisions[0].follower_id, 1);
}

#[test]
fn cam_distance_is_measured_from_the_ring_origin_as_in_the_data_set() {
    let sc = Scenario::built_in("ring-human-22").unwrap();
    let mut sc = sc;
    sc.duration_s = 120.0;
    let tr = simulate(&sc, &mut |_| {}).unwrap().trajectory;
    let ring = sc.road.length_m();
    let starts: Vec<f64> = (0..22).map(|k| tr.distance_m[k]).collect();
    let mut distinct = starts.clone();
    distinct.sort_by(f64::total_cmp);
    distinct.dedup();
    assert_eq!(distinct.len(), 22, "vehicles start at different values");
    for k in 0..tr.len() {
        let wrapped = tr.distance_m[k].rem_euclid(ring);
        let d = (wrapped - tr.position_m[k]).abs();
        assert!(
            d < 1e-6 || (ring - d) < 1e-6,
            "row {k}: {wrapped} vs {}",
            tr.position_m[k]
        );
    }
}
