//! Human models in the engine: a stateful (delayed) model, built from the registry.

use stopgo_core::models::{
    CarFollowing, HumanModelSpec, OvFtl, OvFtlDelayedParams, OvFtlParams, HUMAN_MODEL_NAMES,
};
use stopgo_core::noise::NoiseSpec;
use stopgo_core::scenario::StartKind;
use stopgo_core::{Scenario, Sim};

/// The paper's 22-car ring, humans only, no acceleration bounds, `duration` s.
fn ring(model: HumanModelSpec, duration: f64) -> Scenario {
    let mut sc = Scenario::built_in("ring-human-22").unwrap();
    sc.human.model = model;
    sc.human.max_accel_mps2 = None;
    sc.duration_s = duration;
    sc
}

/// Speeds of every vehicle after every step.
fn speeds(sc: &Scenario) -> Vec<Vec<f64>> {
    let mut sim = Sim::new(sc).unwrap();
    let mut out = Vec::new();
    while !sim.finished() {
        sim.step(&mut []).unwrap();
        out.push(sim.speeds_mps().to_vec());
    }
    out
}

#[test]
fn every_registered_model_runs_in_the_engine() {
    for name in HUMAN_MODEL_NAMES {
        let mut sc = ring(HumanModelSpec::from_name(name).unwrap(), 20.0);
        sc.on_collision = stopgo_core::scenario::CollisionPolicy::Continue;
        let out = speeds(&sc);
        assert!(out.last().unwrap().iter().all(|v| v.is_finite()), "{name}");
    }
}

#[test]
fn delayed_ov_ftl_without_reaction_time_is_ov_ftl_bit_for_bit() {
    let delayed = HumanModelSpec::OvFtlDelayed(OvFtlDelayedParams {
        reaction_s: 0.0,
        ov_ftl: OvFtlParams::default(),
    });
    let mut a = ring(HumanModelSpec::OvFtl(OvFtlParams::default()), 60.0);
    a.human.heterogeneity = 0.1;
    let mut b = a.clone();
    b.human.model = delayed;
    assert_eq!(speeds(&a), speeds(&b));
}

#[test]
fn delayed_ov_ftl_acts_on_the_state_a_reaction_time_ago_in_the_engine() {
    let p = OvFtlDelayedParams {
        reaction_s: 0.2,
        ov_ftl: OvFtlParams::default(),
    };
    let mut sc = ring(HumanModelSpec::OvFtlDelayed(p), 30.0);
    sc.noise = NoiseSpec::None;
    sc.vehicles.start = StartKind::UniformEquilibrium;
    sc.vehicles.perturbation_m = 1.0;
    let k = (p.reaction_s / sc.step_s).round() as usize;
    assert_eq!(k, 4);
    let mut sim = Sim::new(&sc).unwrap();
    // What each vehicle saw at each step: (gap, v, v_lead), and the acceleration used.
    let mut seen: Vec<Vec<(f64, f64, f64)>> = Vec::new();
    let mut differs = false;
    while !sim.finished() {
        let v_before = sim.speeds_mps().to_vec();
        sim.step(&mut []).unwrap();
        let st = sim.state();
        seen.push(
            (0..sim.len())
                .map(|i| (st.gap_m[i], v_before[i], st.v_lead_mps[i]))
                .collect(),
        );
        let j = seen.len() - 1;
        let old = &seen[j.saturating_sub(k)];
        for (i, &a) in sim.accels_mps2().iter().enumerate() {
            let (g, v, vl) = old[i];
            assert_eq!(
                a,
                OvFtl::accel(&p.ov_ftl, g, v, vl),
                "step {j}, vehicle {i}"
            );
            let (g, v, vl) = seen[j][i];
            differs |= a != OvFtl::accel(&p.ov_ftl, g, v, vl);
        }
    }
    assert!(differs, "the reaction time never mattered");
}
