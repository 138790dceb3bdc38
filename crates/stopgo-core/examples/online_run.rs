//! A scenario run with the online metrics only (what `stopgo run` does without `--out`),
//! printing the time, the time spent in the metrics' observer calls alone, and how many
//! values the metrics hold.
//! `cargo run --release -p stopgo-core --example online_run -- ring-large 60 [VEHICLES [WAVE_THRESHOLD]]`
//!
//! VEHICLES scales the ring at the scenario's density; WAVE_THRESHOLD (m/s, default the
//! paper's 2.5; `inf` detects no onset) is the analysis' wave threshold.
use std::time::{Duration, Instant};
use stopgo_core::analysis::metrics::AnalyzeOptions;
use stopgo_core::analysis::online::OnlineMetrics;
use stopgo_core::observe::{Frame, Observer, RunInfo};
use stopgo_core::{RunOutcome, Scenario, Sim};

/// The online metrics, with the time spent in their calls and the most values held.
struct Timed {
    online: OnlineMetrics,
    spent: Duration,
    most_held: usize,
    most_keys: usize,
}

impl Observer for Timed {
    fn start(&mut self, info: &RunInfo) -> stopgo_core::Result<()> {
        self.online.start(info)
    }
    fn observe(&mut self, f: &Frame) -> stopgo_core::Result<()> {
        let t = Instant::now();
        let r = self.online.observe(f);
        self.spent += t.elapsed();
        if f.index.is_multiple_of(50) {
            self.most_held = self.most_held.max(self.online.held_values());
            self.most_keys = self.most_keys.max(self.online.kept_keys());
        }
        r
    }
    fn finish(&mut self, o: &RunOutcome) -> stopgo_core::Result<()> {
        let t = Instant::now();
        let r = self.online.finish(o);
        self.spent += t.elapsed();
        r
    }
}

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
    let mut opts = AnalyzeOptions::default();
    if let Some(th) = args.get(3).and_then(|d| d.parse::<f64>().ok()) {
        opts.wave_threshold_mps = th;
    }
    let t = Instant::now();
    let mut sim = Sim::new(&sc).unwrap();
    let mut timed = Timed {
        online: OnlineMetrics::new(&sc, &opts),
        spent: Duration::ZERO,
        most_held: 0,
        most_keys: 0,
    };
    sim.run(&mut [&mut timed], &mut |_| {}).unwrap();
    let s = t.elapsed().as_secs_f64();
    let online = &timed.online;
    let a = online.analysis().unwrap();
    let spent = timed.spent.as_secs_f64();
    let vehicle_frames = sc.vehicles.count as f64 * online.frames() as f64;
    println!(
        "{name}: {} vehicles, {} s in {s:.2} s, of which {spent:.2} s in the metrics \
         ({:.1} ns per vehicle-frame); held values {} at the end, {} at most, {} braking keys \
         at most (every 50 frames); tau {:.3} from {:?}",
        sc.vehicles.count,
        sc.duration_s,
        spent / vehicle_frames * 1e9,
        online.held_values(),
        timed.most_held,
        timed.most_keys,
        a.tau_mps2,
        a.tau_interval
    );
    for l in online.summary().lines() {
        println!("{l}");
    }
}
