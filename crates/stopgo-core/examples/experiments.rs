//! Calibration scans: runs a built-in experiment over seeds 1..=N with model and
//! noise parameters overridden from the environment, and prints the mean
//! interval table in one compact block (docs/calibration.md). For studies of
//! scenario files, `stopgo study` does the same in parallel.
//! `ALPHA=1.0 BETA=35 cargo run --release -p stopgo-core --example experiments -- experiment-c 10`
use stopgo_core::analysis::metrics::AnalyzeOptions;
use stopgo_core::study::{mean_intervals, run_seed};
use stopgo_core::Scenario;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let name = args.get(1).map(String::as_str).unwrap_or("experiment-a");
    let seeds: u64 = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(5);
    let mut base = Scenario::built_in(name).unwrap();
    // Calibration overrides for studies: ALPHA, VM, BETA, D0, DSTAR, SIGMA, TAU, AMAX, HET.
    let env = |k: &str| std::env::var(k).ok().and_then(|v| v.parse::<f64>().ok());
    if let stopgo_core::behaviour::car_following::HumanModelSpec::OvFtl(p) = &mut base.human.model {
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
    if let stopgo_core::behaviour::noise::NoiseSpec::OuAccel { sigma_mps2, tau_s } = &mut base.noise
    {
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
    let mut runs = Vec::new();
    for seed in 1..=seeds {
        match run_seed(&base, seed, &AnalyzeOptions::default()) {
            Ok(r) => runs.push(r),
            Err(e) => println!("seed {seed}: {e}"),
        }
    }
    let onsets: Vec<f64> = runs
        .iter()
        .map(|r| r.analysis.onset_s.unwrap_or(f64::NAN))
        .collect();
    println!("{name}: onsets {onsets:?}");
    println!(
        "{:<20} {:>7} {:>6} {:>6} {:>6} {:>7} {:>6}  (n)",
        "interval", "start", "mean", "std", "fuel", "brake", "q"
    );
    let analyses: Vec<_> = runs.iter().map(|r| &r.analysis).collect();
    for r in mean_intervals(&analyses) {
        // Repeated labels (A's two 7.50 m/s intervals) stay apart: "label #2".
        let label = if r.occurrence == 1 {
            r.label.clone()
        } else {
            format!("{} #{}", r.label, r.occurrence)
        };
        println!(
            "{:<20} {:>7.1} {:>6.2} {:>6.2} {:>6.1} {:>7.2} {:>6.0}  ({})",
            label,
            r.start_s.mean,
            r.mean_velocity_mps.mean,
            r.velocity_std_mps.mean,
            r.fuel_l_per_100km.mean,
            r.braking_events_per_veh_km.mean,
            r.throughput_veh_per_h.mean,
            r.seeds
        );
    }
}
