//! Prints the deceleration trace of one vehicle in a scenario's waves interval.
use stopgo_core::metrics::{braking_threshold, count_peaks};
use stopgo_core::panel::Panel;
use stopgo_core::study::simulate;
use stopgo_core::Scenario;
fn main() {
    let a: Vec<String> = std::env::args().collect();
    let sc = Scenario::built_in(&a[1]).unwrap();
    let (t0, t1): (f64, f64) = (a[2].parse().unwrap(), a[3].parse().unwrap());
    let run = simulate(&sc, &mut |_| {}).unwrap();
    let p = Panel::from_trajectory(&run.trajectory, "x", Some(260.0)).unwrap();
    let tau = braking_threshold(&p, t0, t1);
    let r = p.range(t0, t1);
    let stopped = p
        .velocity_mps
        .iter()
        .flat_map(|v| v[r.clone()].iter())
        .filter(|v| **v < 0.1)
        .count() as f64
        / (r.len() * p.n_vehicles()) as f64;
    println!("tau {tau:.3}  stopped fraction {stopped:.3}");
    for vi in [0usize, 5] {
        let dec: Vec<f64> = p.accel_mps2[vi][r.clone()].iter().map(|x| -x).collect();
        println!("veh {} peaks {}", p.ids[vi], count_peaks(&dec, tau, tau));
    }
    let vi = 5;
    for j in r.step_by(6) {
        println!(
            "{:7.2} v {:5.2} a {:6.2}",
            p.times_s[j], p.velocity_mps[vi][j], p.accel_mps2[vi][j]
        );
    }
}
