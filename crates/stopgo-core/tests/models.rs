//! Human models in the engine: every registered model, a stateful (delayed) model, and
//! several model groups on one ring (`[[human.groups]]`).

use stopgo_core::behaviour::car_following::{
    CarFollowing, HumanModelSpec, OvFtl, OvFtlDelayedParams, OvFtlParams, HUMAN_MODEL_NAMES,
};
use stopgo_core::behaviour::noise::NoiseSpec;
use stopgo_core::scenario::{HumanGroupSpec, StartKind};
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
        if sim.finished() {
            break; // the last step senses the end state again
        }
        let st = sim.state();
        seen.push(
            (0..sim.len())
                .map(|i| (st.gap_m[i], v_before[i], st.v_lead_mps[i]))
                .collect(),
        );
        let j = seen.len() - 1;
        let old = &seen[j.saturating_sub(k)];
        let c = OvFtl::coef(&p.ov_ftl);
        for (i, &a) in sim.accels_mps2().iter().enumerate() {
            let (g, v, vl) = old[i];
            assert_eq!(
                a,
                OvFtl::accel_kernel(&c, g, v, vl),
                "step {j}, vehicle {i}"
            );
            let (g, v, vl) = seen[j][i];
            differs |= a != OvFtl::accel_kernel(&c, g, v, vl);
        }
    }
    assert!(differs, "the reaction time never mattered");
}

/// A 22-car ring with vehicles 2, 4, ..., 22 on IDM and the others on OV-FTL.
const MIXED: &str = r#"
name = "mixed"
duration_s = 60.0

[road]
kind = "ring"
length_m = 260.0

[vehicles]
count = 22
start = "uniform-equilibrium"
perturbation_m = 1.0

[noise]
kind = "none"

[human.model]
kind = "ov-ftl"

[[human.groups]]
every = 2
[human.groups.model]
kind = "idm"
v0_mps = 20.0
"#;

#[test]
fn a_mixed_idm_ov_ftl_ring_runs_each_vehicle_on_its_model() {
    let sc = Scenario::from_toml_str(MIXED, "mixed.toml").unwrap();
    let idm = match sc.human.groups[0].model {
        HumanModelSpec::Idm(p) => p,
        other => panic!("{other:?}"),
    };
    assert_eq!(idm.v0_mps, 20.0);
    let groups = sc.human.memberships(22);
    assert_eq!(groups.len(), 2);
    assert_eq!(groups[0].members, (0..22).step_by(2).collect::<Vec<_>>());
    assert_eq!(groups[1].members, (1..22).step_by(2).collect::<Vec<_>>());
    let mut sim = Sim::new(&sc).unwrap();
    // Uniform equilibrium start: each vehicle at its own model's equilibrium speed.
    let gap = (260.0 - 22.0 * 4.5) / 22.0;
    for (i, v) in sim.speeds_mps().iter().enumerate() {
        let model = if i % 2 == 1 {
            sc.human.groups[0].model
        } else {
            sc.human.model
        };
        assert!(
            (v - model.equilibrium_speed(gap)).abs() < 1e-9,
            "vehicle {i}"
        );
    }
    let mut steps = 0;
    while !sim.finished() {
        let v = sim.speeds_mps().to_vec();
        sim.step(&mut []).unwrap();
        if sim.finished() {
            break; // the last step senses the end state again
        }
        let st = sim.state();
        for (i, &a) in sim.accels_mps2().iter().enumerate() {
            // The engine runs each model's fast kernel (within a few ulp of the formula,
            // `kernels_match_the_formulas`): bit for bit against the kernel, closely
            // against the formula.
            let (want, formula) = if st.ids[i].is_multiple_of(2) {
                use stopgo_core::behaviour::car_following::Idm;
                (
                    Idm::accel_kernel(&Idm::coef(&idm), st.gap_m[i], v[i], st.v_lead_mps[i]),
                    Idm::accel(&idm, st.gap_m[i], v[i], st.v_lead_mps[i]),
                )
            } else {
                let p = OvFtlParams::default();
                (
                    OvFtl::accel_kernel(&OvFtl::coef(&p), st.gap_m[i], v[i], st.v_lead_mps[i]),
                    OvFtl::accel(&p, st.gap_m[i], v[i], st.v_lead_mps[i]),
                )
            };
            assert_eq!(a, want, "vehicle {} at step {steps}", st.ids[i]);
            assert!(
                (a - formula).abs() < 1e-13,
                "vehicle {}: {a} vs {formula}",
                st.ids[i]
            );
        }
        steps += 1;
    }
    assert_eq!(steps, 1199);
}

#[test]
fn several_groups_round_trip_through_toml() {
    let mut sc = Scenario::from_toml_str(MIXED, "mixed.toml").unwrap();
    sc.human.heterogeneity = 0.05;
    sc.human.groups.push(HumanGroupSpec {
        ids: Some(vec![3, 5]),
        every: None,
        first: None,
        heterogeneity: Some(0.1),
        model: HumanModelSpec::OvFtlDelayed(OvFtlDelayedParams::default()),
        lane_change: None,
    });
    sc.human.groups[0].every = Some(4);
    sc.human.groups[0].first = Some(2);
    let text = sc.to_toml();
    assert!(text.contains("[[human.groups]]") && text.contains("[human.groups.model]"));
    assert!(text.contains("kind = \"ov-ftl-delayed\""), "{text}");
    let back = Scenario::from_toml_str(&text, "again.toml").unwrap();
    assert_eq!(back, sc);
    let groups = back.human.memberships(22);
    let mut all: Vec<usize> = groups.iter().flat_map(|g| g.members.clone()).collect();
    assert_eq!(groups[1].members, vec![1, 5, 9, 13, 17, 21]);
    assert_eq!(groups[2].members, vec![2, 4]);
    assert_eq!(groups[2].heterogeneity, 0.1);
    assert_eq!(groups[0].heterogeneity, 0.05);
    all.sort_unstable();
    assert_eq!(all, (0..22).collect::<Vec<_>>());
    Sim::new(&back).unwrap();
}

#[test]
fn a_group_leaves_the_others_draws_alone() {
    // Heterogeneity is drawn per group: taking vehicle 22 out of the default group
    // leaves vehicles 1..21 with the parameters they had.
    let mut one = Scenario::from_toml_str(MIXED, "mixed.toml").unwrap().human;
    one.groups.clear();
    one.heterogeneity = 0.1;
    let mut two = one.clone();
    two.groups.push(HumanGroupSpec {
        ids: Some(vec![22]),
        every: None,
        first: None,
        heterogeneity: None,
        model: HumanModelSpec::Idm(Default::default()),
        lane_change: None,
    });
    let (a, b) = (
        one.build_groups(22, 7, 0.05).unwrap(),
        two.build_groups(22, 7, 0.05).unwrap(),
    );
    assert_eq!((a.len(), b.len()), (1, 2));
    assert_eq!(b[1].model_name(), "idm");
    assert_eq!(b[1].members(), &[21]);
    for i in 0..21 {
        let (x, y) = (
            a[0].equilibrium_speed_of(i, 7.0),
            b[0].equilibrium_speed_of(i, 7.0),
        );
        assert_eq!(x, y, "vehicle {i}");
    }
    assert_ne!(
        a[0].equilibrium_speed_of(0, 7.0),
        a[0].equilibrium_speed_of(1, 7.0)
    );
}

#[test]
fn bad_groups_are_refused_naming_the_field() {
    let bad = |extra: &str, field: &str, words: &str| {
        let text = format!("{MIXED}{extra}");
        let e = Scenario::from_toml_str(&text, "g.toml")
            .unwrap_err()
            .to_string();
        assert!(e.contains(field) && e.contains(words), "{extra}: {e}");
    };
    let idm = "[human.groups.model]\nkind = \"idm\"\n";
    bad(
        &format!("[[human.groups]]\nids = [2, 7]\n{idm}"),
        "human.groups[1].ids",
        "vehicle 2 is also in human.groups[0]",
    );
    bad(
        &format!("[[human.groups]]\nids = [23]\n{idm}"),
        "human.groups[1].ids",
        "no vehicle 23",
    );
    bad(
        &format!("[[human.groups]]\nids = []\n{idm}"),
        "human.groups[1].ids",
        "must not be empty",
    );
    bad(
        &format!("[[human.groups]]\nids = [3]\nevery = 3\n{idm}"),
        "human.groups[1].ids",
        "exactly one of ids or every",
    );
    bad(
        &format!("[[human.groups]]\n{idm}"),
        "human.groups[1].ids",
        "exactly one of ids or every",
    );
    bad(
        &format!("[[human.groups]]\nevery = 30\n{idm}"),
        "human.groups[1].every",
        "1..=22",
    );
    bad(
        &format!("[[human.groups]]\nids = [3]\nfirst = 3\n{idm}"),
        "human.groups[1].first",
        "only goes with every",
    );
    bad(
        &format!("[[human.groups]]\nids = [3]\nheterogeneity = 0.7\n{idm}"),
        "human.groups[1].heterogeneity",
        "[0, 0.5)",
    );
    bad(
        &format!("[[human.groups]]\nids = [3]\n{idm}s0_m = -1\n"),
        "human.groups[1].model.s0_m",
        "known models: ov-ftl, idm",
    );
    bad(
        "[[human.groups]]\nids = [3]\n[human.groups.model]\nkind = \"krauss\"\n",
        "human.groups",
        "krauss",
    );
    bad("[[human.groups]]\nids = [3]\n", "human.groups", "model");
}
