//! Runs the paper's experiments over seeds and prints the mean interval tables.
//! `cargo run --release -p stopgo-core --example experiments -- experiment-a 10`
use stopgo_core::metrics::AnalyzeOptions;
use stopgo_core::study::{analyze_run, simulate};
use stopgo_core::Scenario;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let name = args.get(1).map(String::as_str).unwrap_or("experiment-a");
    let seeds: u64 = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(5);
    let mut base = Scenario::built_in(name).unwrap();
    // Calibration overrides for studies: ALPHA, VM, BETA, D0, DSTAR, SIGMA, TAU, AMAX, HET.
    let env = |k: &str| std::env::var(k).ok().and_then(|v| v.parse::<f64>().ok());
    if let stopgo_core::models::HumanModelSpec::OvFtl(p) = &mut base.human.model {
        if let Some(x) = env("ALPHA") {
            p.alpha_per_s = x;
        }
        if let Some(x) = env("VM") {
            p.vm_mps = x;
        }
        if let Some(x) = env("BETA") {
            p.beta_m2_per_s = x;
        }
        if let Some(x) = env("D0") {
            p.d0_m = x;
        }
        if let Some(x) = env("DSTAR") {
            p.d_star = x;
        }
    }
    if let stopgo_core::noise::NoiseSpec::OuAccel { sigma_mps2, tau_s } = &mut base.noise {
        if let Some(x) = env("SIGMA") {
            *sigma_mps2 = x;
        }
        if let Some(x) = env("TAU") {
            *tau_s = x;
        }
    }
    if let Some(x) = env("AMAX") {
        base.human.max_accel_mps2 = Some(x);
    }
    if let Some(x) = env("HET") {
        base.human.heterogeneity = x;
    }
    let mut sums: Vec<(String, [f64; 6], usize)> = Vec::new();
    let mut onsets = Vec::new();
    for seed in 1..=seeds {
        let mut sc = base.clone();
        sc.seed = seed;
        let run = match simulate(&sc, &mut |_| {}) {
            Ok(r) => r,
            Err(e) => {
                println!("seed {seed}: {e}");
                continue;
            }
        };
        let a = analyze_run(&sc, &run.trajectory, &AnalyzeOptions::default()).unwrap();
        onsets.push(a.onset_s.unwrap_or(f64::NAN));
        let mut seen: Vec<String> = Vec::new();
        for m in &a.intervals {
            // Repeated labels (A's two 7.50 m/s intervals) stay apart: "label #2".
            let n = seen.iter().filter(|l| **l == m.label).count();
            seen.push(m.label.clone());
            let key = if n == 0 {
                m.label.clone()
            } else {
                format!("{} #{}", m.label, n + 1)
            };
            let vals = [
                m.start_s,
                m.mean_velocity_mps,
                m.velocity_std_mps,
                m.fuel_l_per_100km,
                m.braking_events_per_veh_km,
                m.throughput_veh_per_h,
            ];
            match sums.iter_mut().find(|(l, _, _)| *l == key) {
                Some((_, s, k)) => {
                    for i in 0..6 {
                        s[i] += vals[i];
                    }
                    *k += 1;
                }
                None => sums.push((key, vals, 1)),
            }
        }
    }
    println!("{name}: onsets {:?}", onsets);
    println!(
        "{:<20} {:>7} {:>6} {:>6} {:>6} {:>7} {:>6}  (n)",
        "interval", "start", "mean", "std", "fuel", "brake", "q"
    );
    for (l, s, k) in sums {
        let k2 = k as f64;
        println!(
            "{:<20} {:>7.1} {:>6.2} {:>6.2} {:>6.1} {:>7.2} {:>6.0}  ({k})",
            l,
            s[0] / k2,
            s[1] / k2,
            s[2] / k2,
            s[3] / k2,
            s[4] / k2,
            s[5] / k2
        );
    }
}
