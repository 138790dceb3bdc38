//! Grid search of the low-level gains against the paper's step-response figures
//! (section 3.3). Prints the gains with the smallest worst relative error.
use stopgo_core::control::low_level::*;
fn main() {
    for bl in [0.5, 0.55, 0.6, 0.7] {
        let plant = PlantSpec {
            brake_lag_s: bl,
            ..PlantSpec::default()
        };
        println!("brake lag {bl}");
        for (mode, step, want) in [(Mode::Brake, -1.0, (0.8, 11.0, 1.94))] {
            let mut best = (
                f64::INFINITY,
                PidGains {
                    kp: 0.0,
                    ki: 0.0,
                    kd: 0.0,
                },
                None,
            );
            for kp in (120..150).map(|k| k as f64 * 0.5) {
                for kd in (18..30).map(|k| k as f64 * 0.5) {
                    for ki in (0..10).map(|k| k as f64 * 0.1) {
                        let g = PidGains { kp, ki, kd };
                        let spec = LowLevelSpec {
                            h1: g,
                            h2: g,
                            ..LowLevelSpec::default()
                        };
                        let f = step_response(spec, plant, mode, 7.0, step);
                        let c = [
                            ((f.rise_s - want.0) / want.0).abs(),
                            ((f.overshoot_pct - want.1) / want.1).abs(),
                            ((f.settling_s - want.2) / want.2).abs(),
                        ]
                        .into_iter()
                        .fold(0.0, f64::max);
                        if c < best.0 {
                            best = (c, g, Some(f));
                        }
                    }
                }
            }
            println!(
                "{mode:?}: {:?} -> {:?} worst rel err {:.3}",
                best.1,
                best.2.unwrap(),
                best.0
            );
        }
    }
}
