//! A custom observer (docs/engine.md): the lowest speed each vehicle reaches in
//! Experiment A. `cargo run --release -p stopgo-core --example custom_observer`
use stopgo_core::observe::{Frame, Observer, RunInfo};
use stopgo_core::{Scenario, Sim};

/// Keeps the lowest speed of each vehicle.
struct SlowestPerVehicle(Vec<f64>);

impl Observer for SlowestPerVehicle {
    fn start(&mut self, info: &RunInfo) -> stopgo_core::Result<()> {
        self.0 = vec![f64::INFINITY; info.ids.len()];
        Ok(())
    }
    fn observe(&mut self, f: &Frame) -> stopgo_core::Result<()> {
        for (m, v) in self.0.iter_mut().zip(f.speed_mps) {
            *m = m.min(*v);
        }
        Ok(())
    }
}

fn main() -> stopgo_core::Result<()> {
    let sc = Scenario::built_in("experiment-a")?;
    let mut slowest = SlowestPerVehicle(Vec::new());
    let outcome = Sim::new(&sc)?.run(&mut [&mut slowest], &mut |_| {})?;
    println!(
        "{} steps, {} collisions",
        outcome.steps,
        outcome.collisions.len()
    );
    for (id, v) in sc.vehicle_ids().iter().zip(&slowest.0) {
        println!("vehicle {id:>2}: lowest speed {v:.2} m/s");
    }
    Ok(())
}
