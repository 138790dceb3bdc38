//! Tables in the paper's layouts: Markdown, CSV, JSON.

use crate::{paper_rows, pct, values, waves_and_best};
use stopgo_core::metrics::Analysis;
use stopgo_core::study::Summary;
use stopgo_core::Scenario;

fn f(x: f64, digits: usize) -> String {
    if x.is_finite() {
        format!("{x:.digits$}")
    } else {
        "-".into()
    }
}

/// The interval table in the paper's layout (Tables 2-4).
pub fn interval_table(a: &Analysis) -> String {
    let mut s = String::from("| Interval | Time (s) | Velocity st. dev. (m/s) | Fuel consumption (l/100km) | Braking (events/vehicle/km) | Throughput (veh/hr) |\n|---|---|---|---|---|---|\n");
    for m in &a.intervals {
        s += &format!(
            "| {} | {} | {} | {} | {} | {} |\n",
            m.label,
            f(m.start_s, 1),
            f(m.velocity_std_mps, 2),
            f(m.fuel_l_per_100km, 1),
            f(m.braking_events_per_veh_km, 2),
            f(m.throughput_veh_per_h, 0)
        );
    }
    if let Some(last) = a.intervals.last() {
        s += &format!("| Exp. end | {} | - | - | - | - |\n", f(last.end_s, 1));
    }
    s
}

/// The comparison in the layout of the paper's Table 5 (WS: waves start, CA: best controlled).
pub fn comparison_table(a: &Analysis) -> Option<String> {
    let (ws, ca) = waves_and_best(a)?;
    let (w, c) = (values(ws), values(ca));
    let mut s = format!(
        "Table 5 layout: WS = `{}`, CA = `{}`\n\n",
        ws.label, ca.label
    );
    s += "| Velocity std WS | CA | % | Fuel WS | CA | % | Braking WS | CA | % | Throughput WS | CA | % |\n|---|---|---|---|---|---|---|---|---|---|---|---|\n|";
    for (k, d) in [2usize, 1, 2, 0].iter().enumerate() {
        s += &format!(
            " {} | {} | {} |",
            f(w[k], *d),
            f(c[k], *d),
            f(pct(w[k], c[k]), 1)
        );
    }
    s += "\n";
    Some(s)
}

/// The interval table as CSV.
pub fn interval_csv(a: &Analysis) -> String {
    let mut s = String::from("label,start_s,end_s,mean_velocity_mps,velocity_std_mps,fuel_l_per_100km,braking_events_per_veh_km,throughput_veh_per_h\n");
    let q = |l: &str| {
        if l.contains(',') || l.contains('"') {
            format!("\"{}\"", l.replace('"', "\"\""))
        } else {
            l.to_string()
        }
    };
    for m in &a.intervals {
        let n = |x: f64| {
            if x.is_finite() {
                format!("{x}")
            } else {
                String::new()
            }
        };
        s += &format!(
            "{},{},{},{},{},{},{},{}\n",
            q(&m.label),
            n(m.start_s),
            n(m.end_s),
            n(m.mean_velocity_mps),
            n(m.velocity_std_mps),
            n(m.fuel_l_per_100km),
            n(m.braking_events_per_veh_km),
            n(m.throughput_veh_per_h)
        );
    }
    s
}

/// The analysis as JSON.
pub fn analysis_json(a: &Analysis, summary: &Summary) -> String {
    let num = |x: f64| {
        if x.is_finite() {
            serde_json::json!(x)
        } else {
            serde_json::Value::Null
        }
    };
    let intervals: Vec<serde_json::Value> = a
        .intervals
        .iter()
        .map(|m| {
            serde_json::json!({
                "label": m.label,
                "start_s": num(m.start_s),
                "end_s": num(m.end_s),
                "mean_velocity_mps": num(m.mean_velocity_mps),
                "velocity_std_mps": num(m.velocity_std_mps),
                "fuel_l_per_100km": num(m.fuel_l_per_100km),
                "braking_events_per_veh_km": num(m.braking_events_per_veh_km),
                "throughput_veh_per_h": num(m.throughput_veh_per_h),
            })
        })
        .collect();
    serde_json::json!({
        "onset_s": a.onset_s,
        "tau_mps2": num(a.tau_mps2),
        "mean_velocity_mps": num(summary.mean_speed_mps),
        "max_inst_std_mps": num(summary.max_inst_std_mps),
        "vehicles": summary.vehicles,
        "intervals": intervals,
    })
    .to_string()
}

/// `run --report`: the interval table, with the paper's numbers beside for the built-in experiments.
pub fn run_report(sc: &Scenario, a: &Analysis) -> String {
    let paper = sc
        .paper_experiment
        .as_deref()
        .map(paper_rows)
        .unwrap_or_default();
    let mut s = String::new();
    if paper.is_empty() {
        s += &interval_table(a);
    } else {
        s += &format!(
            "Simulated (sim) beside the paper's Experiment {} (paper)\n\n",
            sc.paper_experiment.as_deref().unwrap_or("")
        );
        s += "| Interval | Time sim (s) | paper | Vel. std sim (m/s) | paper | Fuel sim (l/100km) | paper | Braking sim (/veh/km) | paper | Throughput sim (veh/h) | paper |\n|---|---|---|---|---|---|---|---|---|---|---|\n";
        let mut used = vec![false; paper.len()];
        for m in &a.intervals {
            let p = paper
                .iter()
                .enumerate()
                .find(|(k, r)| !used[*k] && r.interval == m.label)
                .map(|(k, r)| {
                    used[k] = true;
                    r
                });
            let o = |x: Option<f64>, d: usize| x.map(|v| f(v, d)).unwrap_or_else(|| "-".into());
            s += &format!(
                "| {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} |\n",
                m.label,
                f(m.start_s, 1),
                o(p.map(|r| r.start_s), 0),
                f(m.velocity_std_mps, 2),
                o(p.and_then(|r| r.velocity_std_mps), 2),
                f(m.fuel_l_per_100km, 1),
                o(p.and_then(|r| r.fuel_l_per_100km), 1),
                f(m.braking_events_per_veh_km, 2),
                o(p.and_then(|r| r.braking_events_per_veh_km), 2),
                f(m.throughput_veh_per_h, 0),
                o(p.and_then(|r| r.throughput_veh_per_h), 0),
            );
        }
    }
    if let Some(c) = comparison_table(a) {
        s += "\n";
        s += &c;
    }
    s += &format!(
        "\nwave onset: {}; braking threshold tau = {:.3} m/s^2\n",
        a.onset_s
            .map(|t| format!("{t:.2} s"))
            .unwrap_or_else(|| "no wave".into()),
        a.tau_mps2
    );
    s
}
