//! Linear stability against simulation: rings the analysis calls unstable grow from a
//! small perturbation (noise off) and rings it calls stable decay, on both sides of the
//! threshold, for every model; the predicted wave speed is the one measured.

use stopgo_core::analysis::panel::Panel;
use stopgo_core::analysis::stability::{model_growth_rate, model_stability, RingGeometry};
use stopgo_core::behaviour::car_following::{
    HumanModelSpec, IdmParams, OvFtlDelayedParams, OvmParams,
};
use stopgo_core::behaviour::noise::NoiseSpec;
use stopgo_core::scenario::StartKind;
use stopgo_core::study::simulate;
use stopgo_core::Scenario;

const N: usize = 22;
const LEN_M: f64 = 4.5;

fn ring(length_m: f64) -> RingGeometry {
    RingGeometry {
        ring_length_m: length_m,
        vehicles: N,
        vehicle_length_m: LEN_M,
    }
}

fn scenario(model: HumanModelSpec, length_m: f64, duration_s: f64, kick_m: f64) -> Scenario {
    let mut sc = Scenario::built_in("ring-human-22").unwrap();
    sc.human.model = model;
    sc.human.max_accel_mps2 = None;
    sc.noise = NoiseSpec::None;
    sc.vehicles.count = N;
    sc.vehicles.fleet = None;
    sc.vehicles.length_m = Some(LEN_M);
    sc.vehicles.start = StartKind::UniformEquilibrium;
    sc.vehicles.perturbation_m = kick_m;
    sc.road = stopgo_core::network::Road::ring(length_m);
    sc.duration_s = duration_s;
    sc.step_s = 0.02;
    sc.output_hz = 10.0;
    sc
}

/// The ring length (m) where the largest growth rate crosses zero, between `lo` and `hi`.
fn threshold_length(model: &HumanModelSpec, mut lo: f64, mut hi: f64) -> f64 {
    let unstable = |l: f64| model_growth_rate(model, ring(l)).unwrap() > 0.0;
    let lo_unstable = unstable(lo);
    assert_ne!(lo_unstable, unstable(hi), "no threshold in [{lo}, {hi}]");
    for _ in 0..50 {
        let mid = 0.5 * (lo + hi);
        if unstable(mid) == lo_unstable {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    0.5 * (lo + hi)
}

/// Growth rate (1/s) of the speed spread in a noise-free simulation, from a fit of its log
/// between 40 % and 100 % of the run.
fn simulated_growth(model: HumanModelSpec, length_m: f64, duration_s: f64) -> f64 {
    let sc = scenario(model, length_m, duration_s, 1e-6);
    let run = simulate(&sc, &mut |_| {}).unwrap();
    let p = Panel::from_trajectory(&run.trajectory, "sim", Some(length_m)).unwrap();
    let (t, logs): (Vec<f64>, Vec<f64>) = (0..p.times_s.len())
        .filter(|&j| p.times_s[j] >= 0.4 * duration_s)
        .map(|j| {
            let v: Vec<f64> = p.velocity_mps.iter().map(|s| s[j]).collect();
            let m = v.iter().sum::<f64>() / v.len() as f64;
            let sd = (v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / v.len() as f64).sqrt();
            (p.times_s[j], sd.ln())
        })
        .unzip();
    let (tm, lm) = (
        t.iter().sum::<f64>() / t.len() as f64,
        logs.iter().sum::<f64>() / logs.len() as f64,
    );
    let sxy: f64 = t.iter().zip(&logs).map(|(a, b)| (a - tm) * (b - lm)).sum();
    let sxx: f64 = t.iter().map(|a| (a - tm).powi(2)).sum();
    sxy / sxx
}

fn models() -> Vec<(HumanModelSpec, f64, f64)> {
    // (model, a ring length on each side of its threshold to search between)
    vec![
        (HumanModelSpec::default(), 260.0, 300.0),
        (HumanModelSpec::Idm(IdmParams::default()), 300.0, 600.0),
        (
            HumanModelSpec::Ovm(OvmParams {
                alpha_per_s: 1.0,
                ..OvmParams::default()
            }),
            200.0,
            400.0,
        ),
        (
            HumanModelSpec::OvFtlDelayed(OvFtlDelayedParams::default()),
            260.0,
            300.0,
        ),
    ]
}

/// A noise-free run of `model` on a ring of `length_m` from a 1 µm kick, long enough for
/// about 10 e-foldings (100-300 s) while staying linear.
fn duration_for(rate_per_s: f64) -> f64 {
    (10.0 / rate_per_s.abs()).clamp(100.0, 300.0)
}

#[test]
fn rings_called_unstable_grow_and_rings_called_stable_decay_on_both_sides_of_the_threshold() {
    for (model, lo, hi) in models() {
        let l0 = threshold_length(&model, lo, hi);
        for dl in [-5.0, 5.0, 20.0] {
            let l = l0 + dl;
            let r = model_stability(&model, ring(l)).unwrap();
            let predicted = r.max_growth_rate_per_s();
            assert_eq!(
                r.unstable,
                dl < 0.0,
                "{} on {l} m: {predicted}",
                model.name()
            );
            let simulated = simulated_growth(model, l, duration_for(predicted));
            assert_eq!(
                simulated > 0.0,
                r.unstable,
                "{} on {l} m: predicted {predicted}, simulated {simulated}",
                model.name()
            );
            assert!(
                (simulated - predicted).abs() <= 0.001 + 0.2 * predicted.abs(),
                "{} on {l} m: predicted {predicted}, simulated {simulated}",
                model.name()
            );
        }
    }
}

#[test]
fn the_predicted_wave_speed_is_the_one_analyze_measures() {
    use stopgo_core::analysis::metrics::{analyze, AnalyzeOptions, IntervalStart};
    for (model, lo, hi) in models() {
        let l = threshold_length(&model, lo, hi) - 5.0;
        let r = model_stability(&model, ring(l)).unwrap();
        let predicted = r.wave_speed_mps.expect("an oscillating mode");
        let dur = duration_for(r.max_growth_rate_per_s());
        let run = simulate(&scenario(model, l, dur, 1e-6), &mut |_| {}).unwrap();
        let p = Panel::from_trajectory(&run.trajectory, "sim", Some(l)).unwrap();
        let starts = [
            IntervalStart {
                label: "Exp. start".into(),
                start_s: 0.0,
            },
            IntervalStart {
                label: "Waves start".into(),
                start_s: 0.5 * dur,
            },
        ];
        let a = analyze(&p, &starts, &AnalyzeOptions::default()).unwrap();
        let measured = a.wave_speed_mps[1].expect("a wave speed");
        assert!(
            (measured - predicted).abs() <= 0.1 * predicted.abs(),
            "{} on {l} m: predicted {predicted} m/s, measured {measured} m/s",
            model.name()
        );
        // The tiny waves of the first half are under the wave threshold and unlabelled.
        assert_eq!(a.wave_speed_mps[0], None);
    }
}
