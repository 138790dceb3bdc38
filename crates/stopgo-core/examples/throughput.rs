//! Engine throughput: an IDM ring like `shared/bench/sumo/make_ring.py` (no noise,
//! no output), timed without recording. `cargo run --release -p stopgo-core --example
//! throughput -- 2200 26000 600 0.1`
use std::time::Instant;
use stopgo_core::models::{HumanModelSpec, IdmParams};
use stopgo_core::noise::NoiseSpec;
use stopgo_core::{Scenario, Sim};

fn main() {
    let a: Vec<f64> = std::env::args()
        .skip(1)
        .filter_map(|s| s.parse().ok())
        .collect();
    let (n, ring, dur, dt) = (
        a.first().copied().unwrap_or(2200.0) as usize,
        a.get(1).copied().unwrap_or(26000.0),
        a.get(2).copied().unwrap_or(600.0),
        a.get(3).copied().unwrap_or(0.1),
    );
    let mut sc = Scenario::built_in("ring-human-22").unwrap();
    sc.vehicles.count = n;
    sc.vehicles.fleet = None;
    sc.vehicles.length_m = Some(5.0);
    sc.road = stopgo_core::road::Road::Ring { length_m: ring };
    sc.human.model = HumanModelSpec::Idm(IdmParams::default());
    sc.human.max_accel_mps2 = None;
    sc.noise = NoiseSpec::None;
    sc.duration_s = dur;
    sc.step_s = dt;
    let mut sim = Sim::new(&sc).unwrap();
    let t = Instant::now();
    sim.run(&mut [], &mut |_| {}).unwrap();
    let s = t.elapsed().as_secs_f64();
    let updates = n as f64 * (dur / dt).round();
    println!("{n} vehicles, {ring} m, {dur} s at dt {dt}: {updates:.3e} vehicle updates in {s:.3} s = {:.2} M/s, {:.1} ns per vehicle-step", updates / s / 1e6, s / updates * 1e9);
}
