//! A scenario run with the online metrics only (what `stopgo run` does without `--out`),
//! printing the time and how many values the metrics hold.
//! `cargo run --release -p stopgo-core --example online_run -- ring-large 60`
use std::time::Instant;
use stopgo_core::metrics::AnalyzeOptions;
use stopgo_core::online::OnlineMetrics;
use stopgo_core::{Scenario, Sim};

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let name = args.first().map(String::as_str).unwrap_or("ring-large");
    let mut sc = Scenario::built_in(name).unwrap_or_else(|e| {
        eprintln!("{e}");
        std::process::exit(2)
    });
    if let Some(d) = args.get(1).and_then(|d| d.parse().ok()) {
        sc.duration_s = d;
    }
    if let Some(n) = args.get(2).and_then(|d| d.parse::<usize>().ok()) {
        let density = sc.vehicles.count as f64 / sc.road.length_m();
        sc.vehicles.count = n;
        sc.road = stopgo_core::road::Road::Ring {
            length_m: n as f64 / density,
        };
    }
    let t = Instant::now();
    let mut sim = Sim::new(&sc).unwrap();
    let mut online = OnlineMetrics::new(&sc, &AnalyzeOptions::default());
    sim.run(&mut [&mut online], &mut |_| {}).unwrap();
    let s = t.elapsed().as_secs_f64();
    let a = online.analysis().unwrap();
    println!(
        "{name}: {} vehicles, {} s in {s:.2} s; held values {}; tau {:.3} from {:?}",
        sc.vehicles.count,
        sc.duration_s,
        online.held_values(),
        a.tau_mps2,
        a.tau_interval
    );
    for l in online.summary().lines() {
        println!("{l}");
    }
}
