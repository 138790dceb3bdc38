//! Several lanes side by side: lane changes (MOBIL), lane drops, rings and open roads.

use stopgo_core::engine::Sim;
use stopgo_core::scenario::Scenario;

/// An open road of `lanes` lanes with IDM drivers placed as given (lane, x, v).
fn open_road(lanes: u32, cars: &[(u32, f64, f64)], extra: &str) -> Scenario {
    let lane: Vec<String> = cars.iter().map(|c| c.0.to_string()).collect();
    let x: Vec<String> = cars.iter().map(|c| format!("{:.3}", c.1)).collect();
    let v: Vec<String> = cars.iter().map(|c| format!("{:.3}", c.2)).collect();
    let text = format!(
        r#"
name = "t"
duration_s = 60.0
step_s = 0.1
output_hz = 1.0
[road]
kind = "open"
length_m = 5000.0
lanes = {lanes}
[vehicles]
count = {n}
length_m = 5.0
start = "explicit"
lanes = [{lane}]
positions_m = [{x}]
speeds_mps = [{v}]
[human.model]
kind = "idm"
v0_mps = 30.0
t_headway_s = 1.0
a_max_mps2 = 1.0
b_comf_mps2 = 1.5
delta = 4.0
s0_m = 2.0
[noise]
kind = "none"
[fuel]
kind = "none"
{extra}
"#,
        n = cars.len(),
        lane = lane.join(", "),
        x = x.join(", "),
        v = v.join(", ")
    );
    Scenario::from_toml_str(&text, "t").unwrap()
}

#[test]
fn a_driver_behind_a_slow_leader_overtakes_on_the_free_lane() {
    // Vehicle 1 at 25 m/s behind vehicle 2 at 10 m/s on lane 0; lane 1 is empty.
    let sc = open_road(2, &[(0, 100.0, 25.0), (0, 160.0, 10.0)], "");
    let mut sim = Sim::new(&sc).unwrap();
    for _ in 0..100 {
        sim.step(&mut []).unwrap();
    }
    let ch = sim.lane_changes();
    assert!(!ch.is_empty(), "no lane change");
    assert_eq!(
        (ch[0].vehicle_id, ch[0].from_lane, ch[0].to_lane),
        (1, 0, 1)
    );
    assert_eq!(sim.lanes_of().unwrap()[0], 1);
}
