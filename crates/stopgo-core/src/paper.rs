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

const TABLES: &str = include_str!("../data/paper_tables.csv");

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
}
