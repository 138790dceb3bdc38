//! The bare engine on a scenario: no observers, no metrics, no output. The baseline that
//! `stopgo run` is compared with in BENCHMARKS.md.
//! `cargo run --release -p stopgo-core --example bare_run -- ring-large 60 [VEHICLES]`
//! (a built-in name or a TOML file; VEHICLES scales the ring at the scenario's density, as in `online_run`)
use std::time::Instant;
use stopgo_core::{Scenario, Sim};

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let name = args.first().map(String::as_str).unwrap_or("ring-large");
    let mut sc = Scenario::load(name).unwrap_or_else(|e| {
        eprintln!("{e}");
        std::process::exit(2)
    });
    if let Some(d) = args.get(1).and_then(|d| d.parse().ok()) {
        sc.duration_s = d;
    }
    if let Some(n) = args.get(2).and_then(|d| d.parse::<usize>().ok()) {
        sc.set_vehicles_at_density(n);
    }
    let t = Instant::now();
    let mut sim = Sim::new(&sc).unwrap();
    let built = t.elapsed().as_secs_f64();
    sim.run(&mut [], &mut |_| {}).unwrap();
    let s = t.elapsed().as_secs_f64();
    let updates = sc.vehicles.count as f64 * sim.steps() as f64;
    println!(
        "{name}: {} vehicles, {} s: built in {built:.2} s, ran in {:.2} s ({:.1} ns per vehicle-step), {:.3e} vehicle updates",
        sc.vehicles.count,
        sc.duration_s,
        s - built,
        (s - built) / updates * 1e9,
        updates
    );
}
