//! Engine throughput: an IDM ring like `shared/bench/sumo/make_ring.py` (no noise,
//! no output), timed without recording, and its mean speed at the end.
//! `cargo run --release -p stopgo-core --example throughput -- 2200 26000 600 0.1`, or
//! `... --example throughput -- FILE.toml` for a scenario file (bench/sumo_vs_stopgo.sh gives it
//! SUMO's own starting positions).
use std::time::Instant;
use stopgo_core::behaviour::car_following::{HumanModelSpec, IdmParams};
use stopgo_core::behaviour::noise::NoiseSpec;
use stopgo_core::{Scenario, Sim};

/// The uniform IDM ring of N vehicles of 5 m on RING metres, DURATION s at step DT s.
fn ring(n: usize, ring: f64, dur: f64, dt: f64) -> Scenario {
    let mut sc = Scenario::built_in("ring-human-22").unwrap();
    sc.vehicles.count = n;
    sc.vehicles.fleet = None;
    sc.vehicles.length_m = Some(5.0);
    sc.road = stopgo_core::network::Road::ring(ring);
    sc.human.model = HumanModelSpec::Idm(IdmParams::default());
    sc.human.max_accel_mps2 = None;
    sc.noise = NoiseSpec::None;
    sc.duration_s = dur;
    sc.step_s = dt;
    sc
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let sc = match args.first() {
        Some(f) if f.ends_with(".toml") => match Scenario::load(f) {
            Ok(sc) => sc,
            Err(e) => {
                eprintln!("throughput: {e}");
                std::process::exit(2);
            }
        },
        _ => {
            let a: Vec<f64> = args.iter().filter_map(|s| s.parse().ok()).collect();
            ring(
                a.first().copied().unwrap_or(2200.0) as usize,
                a.get(1).copied().unwrap_or(26000.0),
                a.get(2).copied().unwrap_or(600.0),
                a.get(3).copied().unwrap_or(0.1),
            )
        }
    };
    let mut sim = match Sim::new(&sc) {
        Ok(sim) => sim,
        Err(e) => {
            eprintln!("throughput: {e}");
            std::process::exit(2);
        }
    };
    let (n, dur, dt) = (sim.len(), sim.duration_s(), sim.step_s());
    let t = Instant::now();
    if let Err(e) = sim.run(&mut [], &mut |_| {}) {
        eprintln!("throughput: {e}");
        std::process::exit(1);
    }
    let s = t.elapsed().as_secs_f64();
    let updates = n as f64 * (dur / dt).round();
    let v = sim.speeds_mps();
    let mean_v = v.iter().sum::<f64>() / v.len().max(1) as f64;
    println!(
        "{n} vehicles, {:.2} m, {dur} s at dt {dt}: {updates:.3e} vehicle updates in {s:.6} s = {:.2} M/s, {:.1} ns per vehicle-step",
        sim.road().length_m(),
        updates / s / 1e6,
        s / updates * 1e9
    );
    println!("mean speed at the end: {mean_v:.6} m/s");
}
