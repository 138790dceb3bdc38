//! The paper's result tables (Tables 2-4), for comparison with simulated runs.

/// One row of a paper table.
#[derive(Debug, Clone, PartialEq)]
pub struct PaperRow {
    /// Experiment: "A", "B" or "C".
    pub experiment: String,
    /// Interval label as printed.
    pub interval: String,
    /// Start in s.
    pub start_s: f64,
    /// Velocity std in m/s (None on the end row).
    pub velocity_std_mps: Option<f64>,
    /// Fuel in l/100 km.
    pub fuel_l_per_100km: Option<f64>,
    /// Braking events per vehicle per km.
    pub braking_events_per_veh_km: Option<f64>,
    /// Throughput in veh/h.
    pub throughput_veh_per_h: Option<f64>,
}

const TABLES: &str = include_str!("../../data/paper_tables.csv");

/// The rows of one experiment's table, in order (the last is "Exp. end").
pub fn table(experiment: &str) -> Vec<PaperRow> {
    let num = |s: &str| s.trim().parse::<f64>().ok();
    TABLES
        .lines()
        .skip(1)
        .filter_map(|l| {
            let f: Vec<&str> = l.split(',').collect();
            (f.len() == 7 && f[0].eq_ignore_ascii_case(experiment)).then(|| PaperRow {
                experiment: f[0].to_string(),
                interval: f[1].to_string(),
                start_s: num(f[2]).unwrap_or(0.0),
                velocity_std_mps: num(f[3]),
                fuel_l_per_100km: num(f[4]),
                braking_events_per_veh_km: num(f[5]),
                throughput_veh_per_h: num(f[6]),
            })
        })
        .collect()
}

/// The paper's waves row and best controlled row (Table 5's WS and CA).
pub fn waves_and_best(experiment: &str) -> Option<(PaperRow, PaperRow)> {
    let t = table(experiment);
    let ws = t
        .iter()
        .find(|r| r.interval.to_ascii_lowercase().contains("waves"))?
        .clone();
    let best = t
        .iter()
        .filter(|r| {
            let l = r.interval.to_ascii_lowercase();
            (l.starts_with("autonomy") || l.starts_with("control")) && r.velocity_std_mps.is_some()
        })
        .min_by(|a, b| {
            a.velocity_std_mps
                .partial_cmp(&b.velocity_std_mps)
                .unwrap_or(std::cmp::Ordering::Equal)
        })?
        .clone();
    Some((ws, best))
}

/// One experiment's row of the paper's Table 5 as printed: the waves interval
/// (WS), the best controlled interval (CA) and the printed percent change, for
/// velocity std (m/s), fuel (l/100km), braking (events/veh/km) and throughput (veh/h).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Table5Row {
    /// Experiment letter.
    pub experiment: &'static str,
    /// WS values, in the order velocity std, fuel, braking, throughput.
    pub ws: [f64; 4],
    /// CA values, same order.
    pub ca: [f64; 4],
    /// The printed percent changes, same order (not recomputed from the rounded values).
    pub percent: [f64; 4],
}

/// Table 5 as printed in the paper.
pub const TABLE5: [Table5Row; 3] = [
    Table5Row {
        experiment: "A",
        ws: [3.31, 24.6, 8.58, 1827.0],
        ca: [0.64, 14.1, 0.12, 2085.0],
        percent: [-80.8, -42.5, -98.6, 14.1],
    },
    Table5Row {
        experiment: "B",
        ws: [2.36, 21.8, 9.50, 1828.0],
        ca: [1.19, 17.0, 2.27, 2008.0],
        percent: [-49.5, -22.1, -76.2, 9.8],
    },
    Table5Row {
        experiment: "C",
        ws: [3.85, 29.0, 9.66, 1755.0],
        ca: [1.74, 20.9, 2.47, 1711.0],
        percent: [-54.7, -28.1, -74.4, -2.5],
    },
];

/// The printed Table 5 row of an experiment ("A", "B" or "C").
pub fn table5(experiment: &str) -> Option<Table5Row> {
    TABLE5
        .iter()
        .find(|r| r.experiment.eq_ignore_ascii_case(experiment))
        .copied()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tables_load() {
        assert_eq!(table("A").len(), 9);
        assert_eq!(table("B").len(), 6);
        assert_eq!(table("C").len(), 4);
        let (ws, ca) = waves_and_best("A").unwrap();
        assert_eq!(ws.velocity_std_mps, Some(3.31));
        assert_eq!(ca.interval, "Autonomy 7.50m/s");
        assert_eq!(
            waves_and_best("C").unwrap().1.braking_events_per_veh_km,
            Some(2.47)
        );
    }

    #[test]
    fn table5_values_are_the_interval_tables_rows() {
        // WS and CA of the printed Table 5 are the rows of Tables 2-4 that
        // waves_and_best picks; only the percentages are Table 5's own.
        for e in ["A", "B", "C"] {
            let t5 = table5(e).unwrap();
            let (ws, ca) = waves_and_best(e).unwrap();
            let v = |r: &PaperRow| {
                [
                    r.velocity_std_mps.unwrap(),
                    r.fuel_l_per_100km.unwrap(),
                    r.braking_events_per_veh_km.unwrap(),
                    r.throughput_veh_per_h.unwrap(),
                ]
            };
            assert_eq!(t5.ws, v(&ws), "{e}");
            assert_eq!(t5.ca, v(&ca), "{e}");
            // The printed percentages are within rounding of the rounded values.
            for k in 0..4 {
                let recomputed = (t5.ca[k] - t5.ws[k]) / t5.ws[k] * 100.0;
                assert!((recomputed - t5.percent[k]).abs() < 0.5, "{e} {k}");
            }
        }
        assert_eq!(table5("a").unwrap().percent[0], -80.8);
        assert!(table5("D").is_none());
    }
}
