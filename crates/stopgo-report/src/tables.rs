//! Tables in the paper's layouts (Tables 2-5): Markdown, CSV, JSON and HTML.

use stopgo_core::analysis::metrics::{is_waves_label, percent_change, Analysis, IntervalMetrics};
use stopgo_core::analysis::paper::{self, PaperRow};
use stopgo_core::control::low_level::{step_response, LowLevelSpec, Mode, PlantSpec};
use stopgo_core::engine::StageTimings;
use stopgo_core::observe::detectors::DetectorTotals;
use stopgo_core::observe::outcome::RoadCounts;
use stopgo_core::study::{MeanSd, Prepared, StudyInterval, StudyResult, Summary};
use stopgo_core::RunOutcome;
use stopgo_core::Scenario;

/// The four metrics of an interval: velocity std, fuel, braking, throughput.
pub fn values(m: &IntervalMetrics) -> [f64; 4] {
    [
        m.velocity_std_mps,
        m.fuel_l_per_100km,
        m.braking_events_per_veh_km,
        m.throughput_veh_per_h,
    ]
}

/// The four metrics of a paper row (NaN where the paper gives none).
pub fn paper_values(r: &PaperRow) -> [f64; 4] {
    let o = |x: Option<f64>| x.unwrap_or(f64::NAN);
    [
        o(r.velocity_std_mps),
        o(r.fuel_l_per_100km),
        o(r.braking_events_per_veh_km),
        o(r.throughput_veh_per_h),
    ]
}

/// Names and units of the four metrics, in the order of [`values`].
pub const METRICS: [(&str, &str); 4] = [
    ("Velocity st. dev.", "m/s"),
    ("Fuel consumption", "l/100km"),
    ("Braking", "events/vehicle/km"),
    ("Throughput", "veh/hr"),
];

/// Table 5's pair for an analysis: the waves interval and the best controlled one.
pub fn waves_and_best(a: &Analysis) -> Option<(&IntervalMetrics, &IntervalMetrics)> {
    let ws = a.intervals.iter().find(|m| is_waves_label(&m.label))?;
    let ca = a
        .intervals
        .iter()
        .filter(|m| {
            let l = m.label.to_ascii_lowercase();
            l.starts_with("autonomy") || l.starts_with("control")
        })
        .min_by(|x, y| x.velocity_std_mps.total_cmp(&y.velocity_std_mps))?;
    Some((ws, ca))
}

/// For each simulated interval, the paper row of the same label (each row used once, in order).
pub fn paper_matches<'p>(a: &Analysis, paper: &'p [PaperRow]) -> Vec<Option<&'p PaperRow>> {
    let mut used = vec![false; paper.len()];
    a.intervals
        .iter()
        .map(|m| {
            let k = paper
                .iter()
                .enumerate()
                .position(|(k, r)| !used[k] && r.interval == m.label)?;
            used[k] = true;
            Some(&paper[k])
        })
        .collect()
}

/// A CSV field, quoted where it holds a comma or a quote.
fn csv_field(l: &str) -> String {
    if l.contains(',') || l.contains('"') {
        format!("\"{}\"", l.replace('"', "\"\""))
    } else {
        l.to_string()
    }
}

/// A number for CSV: empty when not finite.
fn csv_num(x: f64) -> String {
    if x.is_finite() {
        format!("{x}")
    } else {
        String::new()
    }
}

/// A number for JSON: null when not finite.
fn json_num(x: f64) -> serde_json::Value {
    if x.is_finite() {
        serde_json::json!(x)
    } else {
        serde_json::Value::Null
    }
}

/// A time for the files: within 10 µs of a whole second it is that second (the
/// analysis ends its last interval 1 µs after the last sample, to include it).
pub fn clean_time_s(x: f64) -> f64 {
    if x.is_finite() && (x - x.round()).abs() < 1e-5 {
        x.round()
    } else {
        x
    }
}

/// A percent change with its sign, one decimal ("-80.8", "+14.1"); "-" when not finite.
pub fn signed_percent(x: f64) -> String {
    if x.is_finite() {
        format!("{x:+.1}")
    } else {
        "-".into()
    }
}

/// Start and end of the `k`-th row of a paper table: the next row's start is its end.
pub fn paper_span(rows: &[PaperRow], k: usize) -> (f64, Option<f64>) {
    (rows[k].start_s, rows.get(k + 1).map(|r| r.start_s))
}

/// "44-126 s" for an interval's span.
fn span(start: f64, end: Option<f64>) -> String {
    match end {
        Some(e) if e.is_finite() => format!("{}-{} s", f(start, 0), f(clean_time_s(e), 0)),
        _ => format!("from {} s", f(start, 0)),
    }
}

/// The paper row's span, found by identity in its table.
fn paper_row_span(r: &PaperRow) -> String {
    let t = paper::table(&r.experiment);
    match t.iter().position(|x| x == r) {
        Some(k) => {
            let (s0, e) = paper_span(&t, k);
            span(s0, e)
        }
        None => span(r.start_s, None),
    }
}

/// A number with `digits` decimals for a table or page: a dash when not finite.
pub(crate) fn f(x: f64, digits: usize) -> String {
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

/// The comparison in the layout of the paper's Table 5 (WS: the waves
/// interval, CA: the best controlled one): the simulated row with each
/// interval named and its span, and for the paper's experiments the printed
/// Table 5 row (its own percentages, not recomputed from rounded values).
pub fn comparison_table(a: &Analysis, paper_experiment: Option<&str>) -> Option<String> {
    let (ws, ca) = waves_and_best(a)?;
    let (w, c) = (values(ws), values(ca));
    let mut s = String::from(
        "Table 5 layout: WS = the waves interval, CA = the best controlled interval\n\n",
    );
    s += "| | WS | CA | Velocity std WS | CA | % | Fuel WS | CA | % | Braking WS | CA | % | Throughput WS | CA | % |\n|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|\n";
    s += &format!(
        "| simulated | {} ({}) | {} ({}) |",
        ws.label,
        span(ws.start_s, Some(ws.end_s)),
        ca.label,
        span(ca.start_s, Some(ca.end_s))
    );
    for (k, d) in [2usize, 1, 2, 0].iter().enumerate() {
        s += &format!(
            " {} | {} | {} |",
            f(w[k], *d),
            f(c[k], *d),
            signed_percent(percent_change(w[k], c[k]))
        );
    }
    s += "\n";
    let printed = paper_experiment.and_then(paper::table5);
    let rows = paper_experiment.and_then(paper::waves_and_best);
    if let (Some(t5), Some((pw, pc))) = (printed, &rows) {
        s += &format!(
            "| paper (Table 5) | {} ({}) | {} ({}) |",
            pw.interval,
            paper_row_span(pw),
            pc.interval,
            paper_row_span(pc)
        );
        for (k, d) in [2usize, 1, 2, 0].iter().enumerate() {
            s += &format!(
                " {} | {} | {} |",
                f(t5.ws[k], *d),
                f(t5.ca[k], *d),
                signed_percent(t5.percent[k])
            );
        }
        s += "\n";
        if pc.interval != ca.label {
            s += &format!(
                "\nThe best controlled intervals differ: simulated `{}`, the paper's `{}`.\n",
                ca.label, pc.interval
            );
        }
    }
    Some(s)
}

/// The interval table as CSV.
///
/// A last column `wave_speed_mps` (empty where an interval has none) comes with an
/// analysis that computed wave speeds (`analyze` of a file).
pub fn interval_csv(a: &Analysis) -> String {
    let waves = !a.wave_speed_mps.is_empty();
    let mut s = String::from("label,start_s,end_s,mean_velocity_mps,velocity_std_mps,fuel_l_per_100km,braking_events_per_veh_km,throughput_veh_per_h");
    s += if waves { ",wave_speed_mps\n" } else { "\n" };
    let (q, n) = (csv_field, csv_num);
    for (k, m) in a.intervals.iter().enumerate() {
        s += &format!(
            "{},{},{},{},{},{},{},{}",
            q(&m.label),
            n(clean_time_s(m.start_s)),
            n(clean_time_s(m.end_s)),
            n(m.mean_velocity_mps),
            n(m.velocity_std_mps),
            n(m.fuel_l_per_100km),
            n(m.braking_events_per_veh_km),
            n(m.throughput_veh_per_h)
        );
        if waves {
            s += ",";
            s += &a.wave_speed_mps[k].map(n).unwrap_or_default();
        }
        s += "\n";
    }
    s
}

/// The analysis as JSON.
pub fn analysis_json(a: &Analysis, summary: &Summary) -> String {
    report_json(a, summary, None, None)
}

/// The analysis as JSON with what a report knows besides: the scenario and
/// seed, the collisions, and for the paper's experiments each interval's paper
/// row (null where the paper has none) and the printed Table 5 row.
pub fn report_json(
    a: &Analysis,
    summary: &Summary,
    scenario: Option<&Scenario>,
    collisions: Option<usize>,
) -> String {
    let num = json_num;
    let exp = scenario.and_then(|s| s.paper_experiment.clone());
    let paper = exp.as_deref().map(paper::table).unwrap_or_default();
    let matches = paper_matches(a, &paper);
    let intervals: Vec<serde_json::Value> = a
        .intervals
        .iter()
        .zip(&matches)
        .enumerate()
        .map(|(k, (m, p))| {
            let mut v = serde_json::json!({
                "label": m.label,
                "start_s": num(clean_time_s(m.start_s)),
                "end_s": num(clean_time_s(m.end_s)),
                "mean_velocity_mps": num(m.mean_velocity_mps),
                "velocity_std_mps": num(m.velocity_std_mps),
                "fuel_l_per_100km": num(m.fuel_l_per_100km),
                "braking_events_per_veh_km": num(m.braking_events_per_veh_km),
                "throughput_veh_per_h": num(m.throughput_veh_per_h),
            });
            if let Some(w) = a.wave_speed_mps.get(k) {
                v["wave_speed_mps"] = w.map(num).unwrap_or(serde_json::Value::Null);
            }
            if !paper.is_empty() {
                v["paper"] = match p {
                    Some(r) => {
                        let k = paper.iter().position(|x| std::ptr::eq(x, *r)).unwrap_or(0);
                        let (s0, e) = paper_span(&paper, k);
                        let pv = paper_values(r);
                        serde_json::json!({
                            "start_s": s0,
                            "end_s": e,
                            "velocity_std_mps": num(pv[0]),
                            "fuel_l_per_100km": num(pv[1]),
                            "braking_events_per_veh_km": num(pv[2]),
                            "throughput_veh_per_h": num(pv[3]),
                        })
                    }
                    None => serde_json::Value::Null,
                };
            }
            v
        })
        .collect();
    let mut out = serde_json::json!({
        "onset_s": a.onset_s,
        "tau_mps2": num(a.tau_mps2),
        "mean_velocity_mps": num(summary.mean_speed_mps),
        "max_inst_std_mps": num(summary.max_inst_std_mps),
        "vehicles": summary.vehicles,
        "intervals": intervals,
    });
    if let Some(sc) = scenario {
        out["scenario"] = serde_json::json!(sc.name);
        out["seed"] = serde_json::json!(sc.seed);
        out["paper_experiment"] = serde_json::json!(exp);
    }
    if let Some(c) = collisions {
        out["collisions"] = serde_json::json!(c);
    }
    if let Some(t5) = exp.as_deref().and_then(paper::table5) {
        let keys = [
            "velocity_std_mps",
            "fuel_l_per_100km",
            "braking_events_per_veh_km",
            "throughput_veh_per_h",
        ];
        let obj = |xs: [f64; 4]| {
            serde_json::Value::Object(
                keys.iter()
                    .zip(xs)
                    .map(|(k, x)| (k.to_string(), serde_json::json!(x)))
                    .collect(),
            )
        };
        let (pw, pc) = paper::waves_and_best(t5.experiment).map_or_else(
            || (String::new(), String::new()),
            |(w, c)| (w.interval, c.interval),
        );
        out["paper_table5"] = serde_json::json!({
            "ws_interval": pw,
            "ca_interval": pc,
            "ws": obj(t5.ws),
            "ca": obj(t5.ca),
            "percent": obj(t5.percent),
        });
    }
    out.to_string()
}

/// `run --report`: the interval table, with the paper's numbers beside for the built-in experiments.
pub fn run_report(sc: &Scenario, a: &Analysis) -> String {
    let paper = sc
        .paper_experiment
        .as_deref()
        .map(paper::table)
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
        for (m, p) in a.intervals.iter().zip(paper_matches(a, &paper)) {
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
    if let Some(c) = comparison_table(a, sc.paper_experiment.as_deref()) {
        s += "\n";
        s += &c;
    }
    s += &format!(
        "\nwave onset: {}; braking threshold tau = {} m/s^2\n",
        a.onset_s
            .map(|t| format!("{} s", f(t, 2)))
            .unwrap_or_else(|| "no wave".into()),
        f(a.tau_mps2, 3)
    );
    s
}

/// Escapes text for HTML.
pub fn html_escape(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

/// The interval table as an HTML table, the paper's numbers beside the
/// simulated ones when `paper_experiment` names one of its experiments.
pub fn interval_html(a: &Analysis, paper_experiment: Option<&str>) -> String {
    let paper = paper_experiment.map(paper::table).unwrap_or_default();
    let with_paper = !paper.is_empty();
    let matches = paper_matches(a, &paper);
    let mut s =
        String::from("<table class=\"metrics\">\n<thead><tr><th>Interval</th><th>Time (s)</th>");
    if with_paper {
        s += "<th class=\"paper\">paper</th>";
    }
    for (name, unit) in METRICS {
        s += &format!("<th>{name} ({unit})</th>");
        if with_paper {
            s += "<th class=\"paper\">paper</th>";
        }
    }
    s += "</tr></thead>\n<tbody>\n";
    for (m, p) in a.intervals.iter().zip(matches) {
        s += &format!(
            "<tr><td>{}</td><td>{}</td>",
            html_escape(&m.label),
            span(m.start_s, Some(m.end_s))
        );
        if with_paper {
            s += &format!(
                "<td class=\"paper\">{}</td>",
                p.map(paper_row_span).unwrap_or_else(|| "-".into())
            );
        }
        let sim = values(m);
        let pv = p.map(paper_values);
        for (k, d) in [2usize, 1, 2, 0].iter().enumerate() {
            s += &format!("<td>{}</td>", f(sim[k], *d));
            if with_paper {
                s += &format!(
                    "<td class=\"paper\">{}</td>",
                    pv.map(|v| f(v[k], *d)).unwrap_or_else(|| "-".into())
                );
            }
        }
        s += "</tr>\n";
    }
    s += "</tbody>\n</table>\n";
    s
}

/// Table 5's layout as HTML: the waves interval against the best controlled
/// one, simulated and (for the paper's experiments) the printed Table 5 row;
/// each row names its intervals and their spans.
pub fn comparison_html(a: &Analysis, paper_experiment: Option<&str>) -> Option<String> {
    let (ws, ca) = waves_and_best(a)?;
    let mut s =
        String::from("<table class=\"metrics\">\n<thead><tr><th></th><th>WS</th><th>CA</th>");
    for (name, unit) in METRICS {
        s += &format!("<th>{name} WS ({unit})</th><th>CA</th><th>%</th>");
    }
    s += "</tr></thead>\n<tbody>\n";
    let row = |who: &str, wl: String, cl: String, w: [f64; 4], c: [f64; 4], pct: [f64; 4]| {
        let mut r = format!(
            "<tr><td>{who}</td><td>{}</td><td>{}</td>",
            html_escape(&wl),
            html_escape(&cl)
        );
        for (k, d) in [2usize, 1, 2, 0].iter().enumerate() {
            r += &format!(
                "<td>{}</td><td>{}</td><td>{}</td>",
                f(w[k], *d),
                f(c[k], *d),
                signed_percent(pct[k])
            );
        }
        r + "</tr>\n"
    };
    let (w, c) = (values(ws), values(ca));
    let pct: [f64; 4] = std::array::from_fn(|k| percent_change(w[k], c[k]));
    s += &row(
        "simulated",
        format!("{} ({})", ws.label, span(ws.start_s, Some(ws.end_s))),
        format!("{} ({})", ca.label, span(ca.start_s, Some(ca.end_s))),
        w,
        c,
        pct,
    );
    let mut note = String::new();
    if let (Some(t5), Some((pw, pc))) = (
        paper_experiment.and_then(paper::table5),
        paper_experiment.and_then(paper::waves_and_best),
    ) {
        s += &row(
            "paper (Table 5 as printed)",
            format!("{} ({})", pw.interval, paper_row_span(&pw)),
            format!("{} ({})", pc.interval, paper_row_span(&pc)),
            t5.ws,
            t5.ca,
            t5.percent,
        );
        if pc.interval != ca.label {
            note = format!(
                "<p>The best controlled intervals differ: simulated {}, the paper's {}.</p>\n",
                html_escape(&ca.label),
                html_escape(&pc.interval)
            );
        }
    }
    s += "</tbody>\n</table>\n";
    s += &note;
    Some(s)
}

/// A seed study's table: mean +- sd over seeds per interval, the paper's value
/// beside each where `paper_experiment` names one of its experiments.
pub fn study_table(rows: &[StudyInterval], paper_experiment: Option<&str>) -> String {
    let paper = paper_experiment.map(paper::table).unwrap_or_default();
    let means = study_analysis(rows);
    let matches = paper_matches(&means, &paper);
    let with_paper = !paper.is_empty();
    let mut s = String::from("| Interval | seeds | Time (s) |");
    let mut rule = String::from("|---|---|---|");
    for (name, unit) in METRICS {
        s += &format!(" {name} ({unit}) |");
        rule += "---|";
        if with_paper {
            s += " paper |";
            rule += "---|";
        }
    }
    s += "\n";
    s += &rule;
    s += "\n";
    for (r, p) in rows.iter().zip(matches) {
        s += &format!("| {} | {} | {} |", r.label, r.seeds, f(r.start_s.mean, 1));
        let pv = p.map(paper_values);
        let stats = [
            r.velocity_std_mps,
            r.fuel_l_per_100km,
            r.braking_events_per_veh_km,
            r.throughput_veh_per_h,
        ];
        for (k, d) in [2usize, 1, 2, 0].iter().enumerate() {
            let m = stats[k];
            let sd = if m.sd.is_finite() {
                format!(" ± {}", f(m.sd, *d))
            } else {
                String::new()
            };
            s += &format!(" {}{sd} |", f(m.mean, *d));
            if with_paper {
                s += &format!(
                    " {} |",
                    pv.map(|v| f(v[k], *d)).unwrap_or_else(|| "-".into())
                );
            }
        }
        s += "\n";
    }
    s
}

/// The study's means as an analysis, for the Table 5 comparison.
pub fn study_analysis(rows: &[StudyInterval]) -> Analysis {
    Analysis {
        onset_s: None,
        tau_mps2: f64::NAN,
        tau_interval: (String::new(), f64::NAN, f64::NAN),
        intervals: rows.iter().map(StudyInterval::means).collect(),
        inst_mean_mps: vec![],
        inst_std_mps: vec![],
        wave_speed_mps: vec![],
    }
}

/// A seed study as CSV: one row per interval, mean and sd of each metric.
pub fn study_csv(rows: &[StudyInterval]) -> String {
    let mut s = String::from("label,occurrence,seeds,start_s");
    for m in [
        "mean_velocity_mps",
        "velocity_std_mps",
        "fuel_l_per_100km",
        "braking_events_per_veh_km",
        "throughput_veh_per_h",
    ] {
        s += &format!(",{m},{m}_sd");
    }
    s += "\n";
    let n = csv_num;
    for r in rows {
        let label = csv_field(&r.label);
        s += &format!("{label},{},{},{}", r.occurrence, r.seeds, n(r.start_s.mean));
        for m in [
            r.mean_velocity_mps,
            r.velocity_std_mps,
            r.fuel_l_per_100km,
            r.braking_events_per_veh_km,
            r.throughput_veh_per_h,
        ] {
            s += &format!(",{},{}", n(m.mean), n(m.sd));
        }
        s += "\n";
    }
    s
}

/// A seed study as JSON.
pub fn study_json(
    rows: &[StudyInterval],
    seeds: &[u64],
    onsets_s: &[Option<f64>],
    collisions: usize,
) -> String {
    let num = json_num;
    let ms = |m: MeanSd| serde_json::json!({"mean": num(m.mean), "sd": num(m.sd)});
    let intervals: Vec<serde_json::Value> = rows
        .iter()
        .map(|r| {
            serde_json::json!({
                "label": r.label,
                "occurrence": r.occurrence,
                "seeds": r.seeds,
                "start_s": ms(r.start_s),
                "mean_velocity_mps": ms(r.mean_velocity_mps),
                "velocity_std_mps": ms(r.velocity_std_mps),
                "fuel_l_per_100km": ms(r.fuel_l_per_100km),
                "braking_events_per_veh_km": ms(r.braking_events_per_veh_km),
                "throughput_veh_per_h": ms(r.throughput_veh_per_h),
            })
        })
        .collect();
    serde_json::json!({
        "seeds": seeds,
        "onsets_s": onsets_s,
        "collisions": collisions,
        "intervals": intervals,
    })
    .to_string()
}

/// What `stopgo run` prints of a run: the scenario and seed, the summary, the
/// collisions and the first five of them.
pub fn run_summary(sc: &Scenario, outcome: &RunOutcome, summary: &Summary) -> String {
    let mut s = format!("scenario:          {} (seed {})\n", sc.name, sc.seed);
    for l in summary.lines() {
        s += &l;
        s += "\n";
    }
    let collisions = &outcome.collisions;
    s += &format!("collisions:        {}\n", collisions.len());
    for c in collisions.iter().take(5) {
        s += &format!(
            "  t = {:.2} s: vehicle {} ran into vehicle {}\n",
            c.t_s, c.follower_id, c.leader_id
        );
    }
    s
}

/// An open road's vehicle accounting as `stopgo run` prints it after the summary:
/// entered, left, on the road, queued (and the longest queue), mean travel time.
pub fn open_road_summary(c: &RoadCounts) -> String {
    let mut s = format!("entered:           {}\n", c.entered);
    s += &format!("left:              {}\n", c.left);
    s += &format!("on the road:       {}\n", c.on_road);
    s += &format!(
        "queued:            {} (longest {})\n",
        c.queued, c.max_queued
    );
    let mean = c.mean_travel_time_s();
    if mean.is_finite() {
        s += &format!(
            "mean travel time:  {mean:.2} s ({} complete trips)\n",
            c.trips
        );
    } else {
        s += "mean travel time:  none (no vehicle from the inflow has left yet)\n";
    }
    s
}

/// A road of several lanes' lane changes as `stopgo run` prints them: changes and cut-ins
/// (changes into the gap of an AV under a controller).
pub fn lane_change_summary(c: &RoadCounts) -> String {
    let mut s = format!(
        "lane changes:      {} ({} cut-ins into an AV's gap)\n",
        c.lane_changes, c.cut_ins
    );
    if c.exited + c.missed_exits > 0 {
        s += &format!(
            "off-ramps:         {} left by them ({} missed theirs)\n",
            c.exited, c.missed_exits
        );
    }
    s
}

/// Each loop detector's mean flow over the run, one line each (`stopgo run`).
pub fn detectors_summary(totals: &[DetectorTotals]) -> String {
    let mut s = String::new();
    for (k, t) in totals.iter().enumerate() {
        let label = format!("detector {k}:");
        s += &format!(
            "{label:<19}{} m, mean flow {:.1} veh/h ({} vehicles)\n",
            stopgo_core::error::show_number(t.position_m),
            t.mean_flow_veh_per_h(),
            t.count
        );
    }
    s
}

/// The wall time of each engine stage as a Markdown table, with its share and
/// the time per vehicle-step (`stopgo run --timings`): over the vehicle-steps the engine
/// counted (an open road's vehicles come and go), else `vehicles` per step.
pub fn timings_markdown(t: &StageTimings, vehicles: usize) -> String {
    let total = t.total_s().max(1e-12);
    let counted = t.vehicle_steps as f64;
    let vs = if counted > 0.0 {
        counted
    } else {
        t.steps as f64 * vehicles as f64
    }
    .max(1.0);
    let mut s =
        String::from("| stage | time (s) | share | ns per vehicle-step |\n|---|---|---|---|\n");
    for (name, sec) in t.seconds() {
        s += &format!(
            "| {name} | {sec:.4} | {:.1} % | {:.2} |\n",
            100.0 * sec / total,
            sec / vs * 1e9
        );
    }
    s += &format!(
        "| all | {:.4} | 100 % | {:.2} |\n",
        t.total_s(),
        t.total_s() / vs * 1e9
    );
    s
}

/// The analysis of a trajectory in Markdown, as `stopgo analyze` prints it:
/// the summary, tau, what was filled or derived, the interval table and the
/// Table 5 comparison where there is one. `source` is the heading.
pub fn analysis_markdown(source: &str, p: &Prepared) -> String {
    let a = &p.analysis;
    let mut s = format!("# {source}\n\n");
    for l in p.summary.lines() {
        s += &format!("- {l}\n");
    }
    s += &format!(
        "- braking threshold tau: {} m/s^2 (from `{}`, {}-{} s)\n",
        f(a.tau_mps2, 3),
        a.tau_interval.0,
        f(a.tau_interval.1, 2),
        f(a.tau_interval.2, 2)
    );
    if p.filled_fuel_samples > 0 {
        s += &format!(
            "- fuel samples filled by the model: {}\n",
            p.filled_fuel_samples
        );
    }
    if p.panel.derived_velocity + p.panel.derived_accel > 0 {
        s += &format!(
            "- derived from cam_distance: {} velocity and {} acceleration samples\n",
            p.panel.derived_velocity, p.panel.derived_accel
        );
    }
    s += "\n";
    s += &interval_table(a);
    if a.wave_speed_mps.iter().any(Option::is_some) {
        s += "\nWave speed (ground frame, negative upstream; intervals with waves):\n\n";
        for (m, w) in a.intervals.iter().zip(&a.wave_speed_mps) {
            if let Some(c) = w {
                s += &format!("- {}: {:.2} m/s ({:.1} km/h)\n", m.label, c, c * 3.6);
            }
        }
    }
    if let Some(c) = comparison_table(a, None) {
        s += "\n";
        s += &c;
    }
    s
}

/// A seed study in Markdown: the heading, how many seeds had waves before the
/// scenario's first event, the wave onset over the seeds, the collisions, the
/// study table and, where the means have a waves and a controlled interval,
/// their Table 5 comparison.
pub fn study_markdown(r: &StudyResult, sc: &Scenario) -> String {
    let n = r.seeds.len();
    let first = r.seeds.first().copied().unwrap_or_default();
    let last = r.seeds.last().copied().unwrap_or_default();
    let mut s = format!("# {}: {n} seeds ({first}-{last})\n\n", sc.name);
    let first_event = sc
        .events
        .iter()
        .map(|e| e.t_s)
        .fold(f64::INFINITY, f64::min);
    let before = r
        .onsets
        .iter()
        .filter(|o| o.is_some_and(|t| t < first_event))
        .count();
    let found: Vec<f64> = r.onsets.iter().flatten().copied().collect();
    let onset = MeanSd::of(&found);
    if first_event.is_finite() {
        s += &format!("- waves before the first event ({first_event} s): {before} of {n} seeds\n");
    }
    if found.is_empty() {
        s += "- wave onset: no wave in any seed\n";
    } else {
        s += &format!(
            "- wave onset: {:.1} s mean, {:.1} s sd, in {} of {n} seeds\n",
            onset.mean,
            if onset.sd.is_finite() { onset.sd } else { 0.0 },
            found.len()
        );
    }
    s += &format!("- collisions: {}\n\n", r.collisions);
    s += &study_table(&r.intervals, sc.paper_experiment.as_deref());
    if let Some(c) = comparison_table(
        &study_analysis(&r.intervals),
        sc.paper_experiment.as_deref(),
    ) {
        s += "\nOf the means:\n\n";
        s += &c;
    }
    s
}

/// The paper's step-response figures of the low-level controller (section
/// 3.3): rise time, overshoot and settling time of each mode.
const PAPER_STEP_RESPONSE: [(&str, Mode, f64, &str); 2] = [
    ("h1 (accelerate)", Mode::Accelerate, 1.0, "1.6 / 5 / 5.52"),
    ("h2 (brake)", Mode::Brake, -1.0, "0.8 / 11 / 1.94"),
];

/// The 1 m/s step responses (from 7 m/s) of the low-level controller's two
/// modes beside the paper's figures, and the gains and plant lags used.
pub fn step_response_markdown(spec: LowLevelSpec, plant: PlantSpec) -> String {
    let mut s = String::from("| mode | step | rise time (s) | overshoot (%) | settling time (s) | paper rise / overshoot / settling |\n|---|---|---|---|---|---|\n");
    for (name, mode, step, paper) in PAPER_STEP_RESPONSE {
        let f = step_response(spec, plant, mode, 7.0, step);
        s += &format!(
            "| {name} | {step:+.0} m/s | {:.2} | {:.1} | {:.2} | {paper} |\n",
            f.rise_s, f.overshoot_pct, f.settling_s
        );
    }
    s += &format!("\ngains: h1 kp {} ki {} kd {}; h2 kp {} ki {} kd {}; plant lag {} s (throttle), {} s (brake)\n", spec.h1.kp, spec.h1.ki, spec.h1.kd, spec.h2.kp, spec.h2.ki, spec.h2.kd, plant.lag_s, plant.brake_lag_s);
    s
}

#[cfg(test)]
mod tests {
    use super::*;
    use stopgo_core::analysis::metrics::IntervalMetrics;

    fn interval(label: &str, start_s: f64, std: f64) -> IntervalMetrics {
        IntervalMetrics {
            label: label.into(),
            start_s,
            end_s: start_s + 10.0,
            mean_velocity_mps: 6.0,
            velocity_std_mps: std,
            fuel_l_per_100km: 10.0,
            braking_events_per_veh_km: 5.0,
            throughput_veh_per_h: 1500.0,
        }
    }

    fn analysis(labels: &[(&str, f64)]) -> Analysis {
        Analysis {
            onset_s: None,
            tau_mps2: 0.5,
            tau_interval: ("x".into(), 0.0, 1.0),
            intervals: labels
                .iter()
                .enumerate()
                .map(|(k, (l, s))| interval(l, k as f64 * 10.0, *s))
                .collect(),
            inst_mean_mps: vec![],
            inst_std_mps: vec![],
            wave_speed_mps: vec![],
        }
    }

    #[test]
    fn paper_rows_match_by_label_once_each_in_order() {
        let a = analysis(&[
            ("Exp. start", 1.0),
            ("Waves start", 2.0),
            ("Autonomy 7.50m/s", 0.5),
            ("Autonomy 8.00m/s", 1.0),
            ("Autonomy 7.50m/s", 0.4),
            ("Not in paper", 1.0),
        ]);
        let paper = paper::table("A");
        let m = paper_matches(&a, &paper);
        assert_eq!(m[0].unwrap().interval, "Exp. start");
        let (first, second) = (m[2].unwrap(), m[4].unwrap());
        assert_eq!(first.interval, second.interval);
        assert!(
            first.start_s < second.start_s,
            "the repeated label takes the later row"
        );
        assert!(m[5].is_none());
    }

    #[test]
    fn numbers_that_are_not_finite_never_print_as_nan() {
        // An analysis with no data at all: every metric, tau and the onset NaN.
        let mut a = analysis(&[("Exp. start", f64::NAN), ("Waves", f64::INFINITY)]);
        for m in &mut a.intervals {
            m.mean_velocity_mps = f64::NAN;
            m.fuel_l_per_100km = f64::NAN;
            m.braking_events_per_veh_km = f64::NAN;
            m.throughput_veh_per_h = f64::NEG_INFINITY;
        }
        a.tau_mps2 = f64::NAN;
        a.tau_interval = ("x".into(), f64::NAN, f64::NAN);
        a.onset_s = Some(f64::NAN);
        let summary = Summary {
            vehicles: 2,
            avs: 0,
            duration_s: f64::NAN,
            mean_speed_mps: f64::NAN,
            max_inst_std_mps: f64::NAN,
            onset_s: Some(f64::NAN),
        };
        let sc = Scenario::built_in("experiment-a").unwrap();
        let mut outputs = vec![
            interval_table(&a),
            interval_csv(&a),
            analysis_json(&a, &summary),
            run_report(&sc, &a),
            interval_html(&a, Some("A")),
            summary.lines().join("\n"),
        ];
        outputs.extend(comparison_table(&a, Some("A")));
        for out in outputs {
            let lower = out.to_lowercase();
            assert!(!lower.contains("nan") && !lower.contains("inf"), "{out}");
        }
    }

    #[test]
    fn html_tables_escape_and_carry_paper_columns() {
        let a = analysis(&[("Waves <start>", 2.0), ("Autonomy x", 0.5)]);
        let t = interval_html(&a, None);
        assert!(t.contains("Waves &lt;start&gt;"));
        assert!(!t.contains("class=\"paper\""));
        let with = interval_html(&a, Some("A"));
        assert!(with.contains("class=\"paper\""));
        let c = comparison_html(&a, Some("A")).unwrap();
        assert!(
            c.contains("<td>paper (Table 5 as printed)</td><td>Waves start (79-126 s)"),
            "{c}"
        );
        assert!(c.contains("-75.0"), "std 2.0 -> 0.5 is -75 %: {c}");
    }

    /// The cells of the row of an HTML table whose first cell starts with `who`.
    fn row_cells(html: &str, who: &str) -> Vec<String> {
        let start = html.find(&format!("<tr><td>{who}")).expect(who);
        let row = &html[start..start + html[start..].find("</tr>").unwrap()];
        row.split("<td>")
            .skip(1)
            .map(|c| c.split("</td>").next().unwrap().to_string())
            .collect()
    }

    #[test]
    fn table5_paper_row_is_the_printed_table() {
        // Table 5 of the paper, as printed (WS, CA, % for each metric).
        let printed = [
            (
                "A",
                "3.31 0.64 -80.8 24.6 14.1 -42.5 8.58 0.12 -98.6 1827 2085 +14.1",
            ),
            (
                "B",
                "2.36 1.19 -49.5 21.8 17.0 -22.1 9.50 2.27 -76.2 1828 2008 +9.8",
            ),
            (
                "C",
                "3.85 1.74 -54.7 29.0 20.9 -28.1 9.66 2.47 -74.4 1755 1711 -2.5",
            ),
        ];
        let a = analysis(&[("Waves start", 2.0), ("Autonomy x", 0.5)]);
        for (e, want) in printed {
            let html = comparison_html(&a, Some(e)).unwrap();
            let cells = row_cells(&html, "paper");
            assert_eq!(cells[3..].join(" "), want, "{e}: {html}");
            let md = comparison_table(&a, Some(e)).unwrap();
            let line = md.lines().find(|l| l.starts_with("| paper")).unwrap();
            let md_cells: Vec<&str> = line
                .split('|')
                .map(str::trim)
                .filter(|c| !c.is_empty())
                .collect();
            assert_eq!(md_cells[3..].join(" "), want, "{e}: {md}");
        }
        // The simulated percentages carry their sign too, and each row names its intervals.
        let a = analysis(&[("Waves start", 1.0), ("Autonomy x", 2.0)]);
        let html = comparison_html(&a, Some("A")).unwrap();
        let sim = row_cells(&html, "simulated");
        assert_eq!(sim[5], "+100.0", "{html}");
        assert!(sim[1].starts_with("Waves start (0-10 s)"), "{sim:?}");
        let paper = row_cells(&html, "paper");
        assert_eq!(paper[1], "Waves start (79-126 s)");
        assert_eq!(paper[2], "Autonomy 7.50m/s (292-347 s)");
        assert!(
            html.contains("The best controlled intervals differ: simulated Autonomy x, the paper's Autonomy 7.50m/s"),
            "{html}"
        );
    }

    fn summary() -> Summary {
        Summary {
            vehicles: 2,
            avs: 0,
            duration_s: 10.0,
            mean_speed_mps: 5.0,
            max_inst_std_mps: 1.0,
            onset_s: None,
        }
    }

    #[test]
    fn interval_files_end_on_the_whole_second() {
        let mut a = analysis(&[("Exp. start", 1.0)]);
        a.intervals[0].end_s = 567.000001;
        a.intervals[0].start_s = 43.933333;
        let csv = interval_csv(&a);
        assert!(csv.contains(",43.933333,567,"), "{csv}");
        let sum = summary();
        let j: serde_json::Value = serde_json::from_str(&analysis_json(&a, &sum)).unwrap();
        assert_eq!(j["intervals"][0]["end_s"], serde_json::json!(567.0));
        assert_eq!(clean_time_s(43.933333), 43.933333);
        assert_eq!(signed_percent(9.84), "+9.8");
        assert_eq!(signed_percent(-2.5), "-2.5");
    }

    #[test]
    fn report_json_has_the_scenario_seed_collisions_and_paper() {
        let sc = Scenario::built_in("experiment-b").unwrap();
        let a = analysis(&[
            ("Exp. start", 1.0),
            ("Waves start", 2.0),
            ("Control 6.26m/s", 0.5),
            ("Other", 1.0),
        ]);
        let j: serde_json::Value =
            serde_json::from_str(&report_json(&a, &summary(), Some(&sc), Some(0))).unwrap();
        assert_eq!(j["scenario"], "experiment-b");
        assert_eq!(j["seed"], serde_json::json!(sc.seed));
        assert_eq!(j["collisions"], 0);
        assert_eq!(
            j["intervals"][1]["paper"]["start_s"],
            serde_json::json!(55.0)
        );
        assert_eq!(
            j["intervals"][1]["paper"]["end_s"],
            serde_json::json!(112.0)
        );
        assert_eq!(
            j["intervals"][1]["paper"]["velocity_std_mps"],
            serde_json::json!(2.36)
        );
        assert!(j["intervals"][3]["paper"].is_null());
        assert_eq!(
            j["paper_table5"]["percent"]["braking_events_per_veh_km"],
            serde_json::json!(-76.2)
        );
    }

    #[test]
    fn study_markdown_counts_waves_before_the_first_event() {
        let sc = Scenario::built_in("experiment-a").unwrap();
        let (a, b) = (
            analysis(&[
                ("Exp. start", 1.0),
                ("Waves start", 3.0),
                ("Autonomy 7.50m/s", 0.5),
            ]),
            analysis(&[("Exp. start", 2.0), ("Autonomy 7.50m/s", 0.7)]),
        );
        let intervals = stopgo_core::study::mean_intervals(&[&a, &b]);
        let r = StudyResult {
            seeds: vec![3, 4],
            runs: vec![],
            intervals,
            onsets: vec![Some(50.0), Some(200.0)],
            collisions: 1,
        };
        let md = study_markdown(&r, &sc);
        assert!(md.starts_with("# experiment-a: 2 seeds (3-4)\n\n"), "{md}");
        assert!(
            md.contains("- waves before the first event (126 s): 1 of 2 seeds\n"),
            "{md}"
        );
        assert!(
            md.contains("- wave onset: 125.0 s mean, 106.1 s sd, in 2 of 2 seeds\n"),
            "{md}"
        );
        assert!(
            md.contains("- collisions: 1\n\n| Interval | seeds |"),
            "{md}"
        );
        assert!(md.contains("\nOf the means:\n\nTable 5 layout"), "{md}");
        let none = StudyResult {
            onsets: vec![None, None],
            ..r
        };
        let mut free = sc.clone();
        free.events.clear();
        let md = study_markdown(&none, &free);
        assert!(!md.contains("waves before"), "{md}");
        assert!(md.contains("- wave onset: no wave in any seed\n"), "{md}");
    }

    #[test]
    fn step_response_table_has_both_modes_and_the_gains() {
        let t = step_response_markdown(LowLevelSpec::default(), PlantSpec::default());
        let lines: Vec<&str> = t.lines().collect();
        assert_eq!(lines.len(), 6, "{t}");
        assert!(lines[2].starts_with("| h1 (accelerate) | +1 m/s |"), "{t}");
        assert!(lines[3].starts_with("| h2 (brake) | -1 m/s |"), "{t}");
        assert!(lines[3].ends_with("| 0.8 / 11 / 1.94 |"), "{t}");
        assert!(lines[5].starts_with("gains: h1 kp 30 "), "{t}");
    }
}
