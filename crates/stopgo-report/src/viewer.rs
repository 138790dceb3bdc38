//! The viewer: one self-contained HTML file (no network, no server) that
//! animates the ring seen from above, like the paper's camera view (figure 2), or
//! an open road drawn straight under a window that scrolls ([`ViewerRoad`]).
//!
//! Cars are rectangles sized by their length and coloured by speed, the AV is
//! outlined in the figures' AV colour; the page has play and pause, a speed
//! control, a time slider and a live trace of the instantaneous velocity std,
//! both marked with the intervals, the events and the wave onset
//! ([`ViewerMarks`]), and a readout of each AV's controller and set point. The data ride along in the
//! page as base64 float32 arrays (time-major), so a 10-minute, 22-car run at
//! 30 Hz is about 4 MB and draws at display rate. On an open road each vehicle's
//! samples run from its first frame on the road to its last (vehicle-major), so a
//! vehicle takes room only while it is there: `open-road`'s hour (1,801 vehicles,
//! 1 Hz) is about 7 MB.

use crate::{ReportError, Result};
use base64::Engine;
use stopgo_core::analysis::metrics::Analysis;
use stopgo_core::analysis::panel::{Panel, PanelLanes, NO_LANE};
use stopgo_core::observe::trajectory::{Role, Trajectory};
use stopgo_core::Scenario;

/// One event of a scenario as the viewer marks it.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct ViewerEvent {
    /// When, s.
    pub t_s: f64,
    /// The interval label it starts, or what it does.
    pub label: String,
    /// The vehicle it concerns, where one.
    pub vehicle: Option<u32>,
    /// The controller it switches to ("human" for a return to human driving), where it switches.
    pub controller: Option<String>,
    /// The set point U it gives, m/s.
    pub u_mps: Option<f64>,
}

/// What the viewer marks besides the cars: the intervals (label, start, end
/// in s), the scenario's events, the wave onset, and each AV's controller
/// over time (from the trajectory's controller column: id, then (time,
/// name) at each change).
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize)]
pub struct ViewerMarks {
    /// The analysis intervals: label, start and end in s.
    pub intervals: Vec<(String, f64, f64)>,
    /// The scenario's events, in time order.
    pub events: Vec<ViewerEvent>,
    /// The detected wave onset, s.
    pub onset_s: Option<f64>,
    /// Per AV id, its controller from each change on.
    pub av_controllers: Vec<(u32, Vec<(f64, String)>)>,
    /// Per AV id, its controller's commanded velocity `v_cmd` and set point
    /// `u` at each of the panel's samples (base64 float32, NaN without one).
    pub av_commands: Vec<(u32, String, String)>,
    /// The scenario's loop detectors, m along the road (the open-road view marks them).
    pub detectors_m: Vec<f64>,
    /// The scenario's speed-limit zones (the open-road view shades them).
    pub zones: Vec<ViewerZone>,
    /// Where each lane side by side ends, m (None: it goes on; empty on one lane): the
    /// scenario's `[[lane_drops]]`, else where the trajectory's last vehicle in the lane
    /// was, where that is short of the road's end.
    pub lane_ends_m: Vec<Option<f64>>,
    /// Each vehicle's lane at each sample, on several lanes side by side (the page
    /// draws the lanes and the vehicles in theirs; [`viewer_html`] writes it out).
    #[serde(skip)]
    pub lanes: Option<PanelLanes>,
}

/// A speed-limit zone as the open-road view shades it.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct ViewerZone {
    /// Where it starts, m along the road.
    pub start_m: f64,
    /// Where it ends, m.
    pub end_m: f64,
    /// Its limit, m/s.
    pub speed_limit_mps: f64,
}

impl ViewerMarks {
    /// The marks of a run or recording: its analysis intervals and onset,
    /// the scenario's events where there is one, and the AVs' controllers.
    pub fn of_run(a: &Analysis, sc: Option<&Scenario>, tr: &Trajectory, p: &Panel) -> Self {
        let intervals = a
            .intervals
            .iter()
            .map(|m| {
                (
                    m.label.clone(),
                    m.start_s,
                    crate::tables::clean_time_s(m.end_s),
                )
            })
            .collect();
        let mut events: Vec<ViewerEvent> = sc
            .map(|sc| {
                sc.events
                    .iter()
                    .map(|e| {
                        let controller = if e.human {
                            Some("human".to_string())
                        } else {
                            e.controller.as_ref().map(|c| c.name().to_string())
                        };
                        let label = e.label.clone().unwrap_or_else(|| match &controller {
                            Some(c) => format!("switch to {c}"),
                            None => "set point".into(),
                        });
                        ViewerEvent {
                            t_s: e.t_s,
                            label,
                            vehicle: e.vehicle,
                            controller,
                            u_mps: e.set_point_mps(),
                        }
                    })
                    .collect()
            })
            .unwrap_or_default();
        events.sort_by(|x, y| x.t_s.total_cmp(&y.t_s));
        let avs: Vec<u32> = p
            .ids
            .iter()
            .zip(&p.roles)
            .filter(|(_, r)| **r == Role::Av)
            .map(|(id, _)| *id)
            .collect();
        let av_controllers = avs
            .iter()
            .map(|&id| {
                let mut rows: Vec<(f64, u16)> = (0..tr.len())
                    .filter(|&k| tr.veh_id[k] == id)
                    .map(|k| (tr.timestamp_s[k], tr.controller[k]))
                    .collect();
                rows.sort_by(|x, y| x.0.total_cmp(&y.0));
                let mut changes: Vec<(f64, String)> = Vec::new();
                let mut last = None;
                for (t, c) in rows {
                    if last != Some(c) {
                        let name = tr
                            .controller_names
                            .get(c as usize)
                            .cloned()
                            .unwrap_or_else(|| "human".into());
                        changes.push((t, name));
                        last = Some(c);
                    }
                }
                (id, changes)
            })
            .collect();
        let time_index = |t: f64| {
            let j = p.times_s.partition_point(|x| *x < t - 1e-6);
            (j < p.times_s.len() && (p.times_s[j] - t).abs() <= 1e-6).then_some(j)
        };
        let av_commands = avs
            .iter()
            .map(|&id| {
                let (mut cmd, mut u) = (
                    vec![f64::NAN; p.times_s.len()],
                    vec![f64::NAN; p.times_s.len()],
                );
                for k in (0..tr.len()).filter(|&k| tr.veh_id[k] == id) {
                    if let Some(j) = time_index(tr.timestamp_s[k]) {
                        cmd[j] = tr.v_cmd_mps.get(k).copied().unwrap_or(f64::NAN);
                        u[j] = tr.u_mps.get(k).copied().unwrap_or(f64::NAN);
                    }
                }
                (id, b64_f32(cmd.into_iter()), b64_f32(u.into_iter()))
            })
            .collect();
        let detectors_m = sc
            .and_then(|sc| sc.detectors.as_ref())
            .map(|d| {
                d.positions_m
                    .iter()
                    .copied()
                    .filter(|x| x.is_finite())
                    .collect()
            })
            .unwrap_or_default();
        let zones = sc
            .map(|sc| {
                sc.zones
                    .iter()
                    .filter(|z| {
                        z.start_m.is_finite()
                            && z.end_m.is_finite()
                            && z.speed_limit_mps.is_finite()
                    })
                    .map(|z| ViewerZone {
                        start_m: z.start_m,
                        end_m: z.end_m,
                        speed_limit_mps: z.speed_limit_mps,
                    })
                    .collect()
            })
            .unwrap_or_default();
        let lanes = Some(p.lanes_of(tr)).filter(PanelLanes::several);
        let lane_ends_m = lanes
            .as_ref()
            .map(|l| lane_ends(l, p, sc))
            .unwrap_or_default();
        ViewerMarks {
            intervals,
            events,
            onset_s: a.onset_s,
            av_controllers,
            av_commands,
            detectors_m,
            zones,
            lane_ends_m,
            lanes,
        }
    }
}

/// Where each lane of `l` ends, m (None: at the road's end or never): the scenario's
/// lane drops where it has lanes side by side, else on an open road the furthest a
/// vehicle was in the lane, where that is more than 2 % short of the road's end.
fn lane_ends(l: &PanelLanes, p: &Panel, sc: Option<&Scenario>) -> Vec<Option<f64>> {
    let n = l.lanes.iter().max().map_or(1, |&k| k as usize + 1);
    if let Some(sc) = sc.filter(|sc| sc.road.lanes() as usize == n) {
        return stopgo_core::scenario::multilane::lane_ends_m(n, &sc.lane_drops, &sc.on_ramps)
            .into_iter()
            .map(|e| e.is_finite().then_some(e))
            .collect();
    }
    let Some(road) = p.open_road_m else {
        return vec![None; n];
    };
    let mut furthest = vec![f64::NEG_INFINITY; n];
    for (row, xs) in l.lane.iter().zip(&p.position_m) {
        for (&k, &x) in row.iter().zip(xs) {
            if k != NO_LANE && x.is_finite() {
                furthest[k as usize] = furthest[k as usize].max(x);
            }
        }
    }
    furthest
        .into_iter()
        .map(|x| (x.is_finite() && x < 0.98 * road).then_some(x))
        .collect()
}

const TEMPLATE: &str = include_str!("../assets/viewer.html");

/// Length drawn for a vehicle without a recorded length, m (the scenarios' default).
pub use stopgo_core::scenario::DEFAULT_LENGTH_M;

/// Each vehicle's length in the panel's order: its first finite length in the
/// trajectory, else [`DEFAULT_LENGTH_M`].
pub fn vehicle_lengths_m(p: &Panel, tr: &Trajectory) -> Vec<f64> {
    let mut first: std::collections::HashMap<u32, f64> = std::collections::HashMap::new();
    for (id, l) in tr.veh_id.iter().zip(&tr.length_m) {
        if l.is_finite() && *l > 0.0 {
            first.entry(*id).or_insert(*l);
        }
    }
    p.ids
        .iter()
        .map(|id| first.get(id).copied().unwrap_or(DEFAULT_LENGTH_M))
        .collect()
}

fn b64_f32(xs: impl Iterator<Item = f64>) -> String {
    let mut bytes = Vec::new();
    for x in xs {
        bytes.extend_from_slice(&(x as f32).to_le_bytes());
    }
    base64::engine::general_purpose::STANDARD.encode(bytes)
}

/// How the page draws the road: a ring of this circumference, or a straight open road of
/// this length.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ViewerRoad {
    /// A ring seen from above, m.
    Ring(f64),
    /// A straight road that scrolls under a window, m.
    Open(f64),
}

impl ViewerRoad {
    /// The road of a panel: its ring where it has a ring length, else its open road where
    /// it is one (with a length), else an error.
    pub fn of_panel(p: &Panel) -> Result<ViewerRoad> {
        let ok = |l: &f64| l.is_finite() && *l > 0.0;
        if let Some(l) = p.ring_length_m.filter(ok) {
            return Ok(ViewerRoad::Ring(l));
        }
        if let Some(l) = p.open_road_m.filter(ok) {
            return Ok(ViewerRoad::Open(l));
        }
        Err(ReportError::Invalid(
            "the viewer needs the ring length (give --ring-length-m) or an open road's file \
             (a lane column and no ring length, or --scenario of an open road)"
                .into(),
        ))
    }
}

/// Each vehicle's samples on an open road, vehicle-major: for vehicle `i` the frames
/// `first[i] .. first[i] + n[i]` (from its first to its last finite position; a NaN
/// inside stays NaN), and `series[i]` at those frames, concatenated. Outside its run a
/// vehicle is absent (not yet entered, or left) and nothing of it is written.
fn sparse_runs(
    position: &[Vec<f64>],
    others: &[&[Vec<f64>]],
) -> (Vec<usize>, Vec<usize>, Vec<String>) {
    let mut first = Vec::with_capacity(position.len());
    let mut n = Vec::with_capacity(position.len());
    let mut cols: Vec<Vec<f64>> = vec![Vec::new(); 1 + others.len()];
    for (i, pos) in position.iter().enumerate() {
        let a = pos.iter().position(|x| x.is_finite());
        let b = pos.iter().rposition(|x| x.is_finite());
        let (a, b) = match (a, b) {
            (Some(a), Some(b)) => (a, b + 1),
            _ => (0, 0),
        };
        first.push(a);
        n.push(b - a);
        cols[0].extend_from_slice(&pos[a..b]);
        for (c, s) in others.iter().enumerate() {
            cols[c + 1].extend_from_slice(&s[i][a..b]);
        }
    }
    let b64 = cols.into_iter().map(|c| b64_f32(c.into_iter())).collect();
    (first, n, b64)
}

/// The viewer page for a panel. `lengths_m` are the vehicles' lengths in the
/// panel's order, `inst_std_mps` the instantaneous velocity std per sample,
/// `marks` what the trace, the slider and the readout show besides. A ring
/// ([`ViewerRoad::of_panel`]) is drawn seen from above; an open road as a straight
/// road under a window that follows the traffic, a vehicle, or stays where the user
/// scrolls it, with the vehicles on the road at each moment (those not yet entered or
/// already left are not drawn) and the scenario's detectors and zones.
pub fn viewer_html(
    p: &Panel,
    lengths_m: &[f64],
    inst_std_mps: &[f64],
    title: &str,
    wave_threshold_mps: f64,
    marks: &ViewerMarks,
) -> Result<String> {
    let road = ViewerRoad::of_panel(p)?;
    let (nv, nt) = (p.n_vehicles(), p.times_s.len());
    if nt == 0 || lengths_m.len() != nv || inst_std_mps.len() != nt {
        return Err(ReportError::Invalid(format!(
            "viewer: {nv} vehicles, {} lengths, {nt} samples, {} std values",
            lengths_m.len(),
            inst_std_mps.len()
        )));
    }
    if !p.position_m.iter().flatten().any(|x| x.is_finite()) {
        return Err(ReportError::Invalid(
            "viewer: no vehicle has a position (ring_position or cam_distance)".into(),
        ));
    }
    let by_time = |series: &Vec<Vec<f64>>| {
        b64_f32((0..nt).flat_map(move |j| series.iter().map(move |s| s[j])))
    };
    let speed_max = p
        .velocity_mps
        .iter()
        .flatten()
        .copied()
        .filter(|v| v.is_finite())
        .fold(0.0, f64::max);
    let mut data = serde_json::json!({
        "title": title,
        "ids": p.ids,
        "is_av": p.roles.iter().map(|r| *r == Role::Av).collect::<Vec<_>>(),
        "lengths_m": lengths_m,
        "wave_threshold_mps": wave_threshold_mps,
        "speed_max_mps": speed_max,
        "times_s": b64_f32(p.times_s.iter().copied()),
        "inst_std_mps": b64_f32(inst_std_mps.iter().copied()),
        "autoplay": false,
        "av_color": crate::figures::av_color_css(),
        "interval_color": format!(
            "#{:02x}{:02x}{:02x}",
            crate::figures::INTERVAL_PURPLE.0,
            crate::figures::INTERVAL_PURPLE.1,
            crate::figures::INTERVAL_PURPLE.2
        ),
        "marks": marks,
    });
    // Several lanes side by side: each sample's lane, as the positions are laid out.
    let lane_grid: Option<Vec<Vec<f64>>> = marks.lanes.as_ref().filter(|l| l.several()).map(|l| {
        l.lane
            .iter()
            .map(|row| {
                row.iter()
                    .map(|&k| if k == NO_LANE { f64::NAN } else { k as f64 })
                    .collect()
            })
            .collect()
    });
    if let Some(l) = marks.lanes.as_ref().filter(|l| l.several()) {
        data["n_lanes"] = (l.lanes.iter().max().map_or(1, |&k| k as usize + 1)).into();
    }
    match road {
        ViewerRoad::Ring(ring) => {
            if let Some(g) = &lane_grid {
                data["lane"] = by_time(g).into();
            }
            data["road_kind"] = "ring".into();
            data["ring_length_m"] = ring.into();
            data["position_m"] = by_time(&p.position_m).into();
            data["velocity_mps"] = by_time(&p.velocity_mps).into();
        }
        ViewerRoad::Open(length) => {
            let mut others: Vec<&[Vec<f64>]> = vec![&p.velocity_mps];
            if let Some(g) = &lane_grid {
                others.push(g);
            }
            let (first, n, cols) = sparse_runs(&p.position_m, &others);
            if lane_grid.is_some() {
                data["lane"] = cols[2].clone().into();
            }
            data["road_kind"] = "open".into();
            data["ring_length_m"] = serde_json::Value::Null;
            data["road_length_m"] = length.into();
            data["first_frame"] = first.into();
            data["n_frames"] = n.into();
            data["position_m"] = cols[0].clone().into();
            data["velocity_mps"] = cols[1].clone().into();
        }
    }
    // "</" inside a script element would end it.
    let json = data.to_string().replace("</", "<\\/");
    Ok(TEMPLATE
        .replacen("__STOPGO_TITLE__", &crate::tables::html_escape(title), 1)
        .replacen("__STOPGO_DATA__", &json, 1))
}

/// A page title from a run's metadata: its scenario's name (`scenario`, else the name
/// in `exp_id`, which stopgo writes as `NAME-seedN`), its seed, and the paper's experiment
/// it reproduces (`paper_experiment`: "A", "B", "C"), e.g. "experiment-a, seed 1 (the
/// paper's Experiment A)". A recorded `exp_id` that is not the scenario's is kept beside
/// its name. None where there is neither a scenario nor an `exp_id`.
pub fn page_title(
    exp_id: &str,
    scenario: Option<&str>,
    paper_experiment: Option<&str>,
) -> Option<String> {
    let exp_id = exp_id.trim();
    let (run_name, seed) = match exp_id.rsplit_once("-seed") {
        Some((name, n))
            if !name.is_empty() && !n.is_empty() && n.bytes().all(|b| b.is_ascii_digit()) =>
        {
            (name, Some(n))
        }
        _ => (exp_id, None),
    };
    let mut t = match (scenario, run_name.is_empty()) {
        (Some(sc), _) => sc.to_string(),
        (None, false) => run_name.to_string(),
        (None, true) => return None,
    };
    match seed {
        Some(n) if scenario.is_none_or(|sc| sc == run_name) => t.push_str(&format!(", seed {n}")),
        _ if scenario.is_some_and(|sc| !exp_id.is_empty() && sc != exp_id) => {
            t.push_str(&format!(": {exp_id}"))
        }
        _ => {}
    }
    if let Some(x) = paper_experiment.filter(|x| !x.trim().is_empty()) {
        t.push_str(&format!(" (the paper's Experiment {x})"));
    }
    Some(t)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn panel() -> Panel {
        Panel {
            times_s: vec![0.0, 0.5, 1.0],
            ids: vec![1, 2],
            roles: vec![Role::Human, Role::Av],
            velocity_mps: vec![vec![5.0, 5.0, 5.0], vec![4.0, f64::NAN, 4.0]],
            accel_mps2: vec![vec![0.0; 3]; 2],
            fuel_l_per_h: vec![vec![f64::NAN; 3]; 2],
            position_m: vec![vec![0.0, 2.5, 5.0], vec![100.0, 102.0, 104.0]],
            ring_length_m: Some(260.0),
            open_road_m: None,
            derived_velocity: 0,
            derived_accel: 0,
        }
    }

    fn decode(html: &str, key: &str) -> Vec<f32> {
        let start = html.find("id=\"stopgo-data\">").unwrap() + "id=\"stopgo-data\">".len();
        let end = start + html[start..].find("</script>").unwrap();
        let v: serde_json::Value = serde_json::from_str(&html[start..end]).unwrap();
        let b = base64::engine::general_purpose::STANDARD
            .decode(v[key].as_str().unwrap())
            .unwrap();
        b.chunks(4)
            .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
            .collect()
    }

    #[test]
    fn data_are_time_major_and_keep_missing_values() {
        let p = panel();
        let html = viewer_html(
            &p,
            &[4.5, 4.8],
            &[0.7, f64::NAN, 0.7],
            "t</script>",
            2.5,
            &ViewerMarks::default(),
        )
        .unwrap();
        assert!(!html.contains("__STOPGO_"));
        assert!(html.contains("t&lt;/script&gt;"));
        assert_eq!(
            decode(&html, "position_m"),
            vec![0.0, 100.0, 2.5, 102.0, 5.0, 104.0]
        );
        let v = decode(&html, "velocity_mps");
        assert_eq!(v[2], 5.0);
        assert!(v[3].is_nan());
        assert_eq!(decode(&html, "times_s"), vec![0.0, 0.5, 1.0]);
        assert!(
            !html.contains("http://") && !html.contains("https://"),
            "no network"
        );
    }

    /// The JSON data of a page.
    fn data(html: &str) -> serde_json::Value {
        let start = html.find("id=\"stopgo-data\">").unwrap() + "id=\"stopgo-data\">".len();
        let end = start + html[start..].find("</script>").unwrap();
        serde_json::from_str(&html[start..end]).unwrap()
    }

    /// An open road of 1 km: vehicle 1 on it from the start and leaving after frame 2,
    /// vehicle 2 entering at frame 1 with a missing sample at frame 3, vehicle 3
    /// entering at the last frame, vehicle 4 never on it.
    fn open_panel() -> Panel {
        let nan = f64::NAN;
        Panel {
            times_s: vec![0.0, 1.0, 2.0, 3.0, 4.0],
            ids: vec![1, 2, 3, 4],
            roles: vec![Role::Human, Role::Av, Role::Human, Role::Human],
            velocity_mps: vec![
                vec![20.0, 20.0, 21.0, nan, nan],
                vec![nan, 15.0, 16.0, nan, 17.0],
                vec![nan, nan, nan, nan, 25.0],
                vec![nan; 5],
            ],
            accel_mps2: vec![vec![0.0; 5]; 4],
            fuel_l_per_h: vec![vec![nan; 5]; 4],
            position_m: vec![
                vec![950.0, 970.0, 991.0, nan, nan],
                vec![nan, 4.5, 20.0, nan, 52.0],
                vec![nan, nan, nan, nan, 4.5],
                vec![nan; 5],
            ],
            ring_length_m: None,
            open_road_m: Some(1000.0),
            derived_velocity: 0,
            derived_accel: 0,
        }
    }

    fn decode_b64(v: &serde_json::Value) -> Vec<f32> {
        base64::engine::general_purpose::STANDARD
            .decode(v.as_str().unwrap())
            .unwrap()
            .chunks(4)
            .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
            .collect()
    }

    #[test]
    fn an_open_road_has_its_length_and_no_ring_length() {
        let p = open_panel();
        assert_eq!(ViewerRoad::of_panel(&p).unwrap(), ViewerRoad::Open(1000.0));
        let html = viewer_html(
            &p,
            &[4.5; 4],
            &[0.0; 5],
            "open",
            2.5,
            &ViewerMarks::default(),
        )
        .unwrap();
        let d = data(&html);
        assert_eq!(d["road_kind"], "open");
        assert!(d["ring_length_m"].is_null(), "{}", d["ring_length_m"]);
        assert_eq!(d["road_length_m"], 1000.0);
        assert!(!html.contains("__STOPGO_"));
        assert!(
            !html.contains("http://") && !html.contains("https://"),
            "no network"
        );
        // A ring keeps its ring length and its time-major data.
        let ring = data(
            &viewer_html(
                &panel(),
                &[4.5, 4.8],
                &[0.7; 3],
                "r",
                2.5,
                &ViewerMarks::default(),
            )
            .unwrap(),
        );
        assert_eq!(ring["road_kind"], "ring");
        assert_eq!(ring["ring_length_m"], 260.0);
        assert!(ring.get("first_frame").is_none());
        // A ring length wins over the open-road flag; neither is an error.
        let mut both = open_panel();
        both.ring_length_m = Some(260.0);
        assert_eq!(
            ViewerRoad::of_panel(&both).unwrap(),
            ViewerRoad::Ring(260.0)
        );
        let mut neither = open_panel();
        neither.open_road_m = None;
        let e = ViewerRoad::of_panel(&neither).unwrap_err().to_string();
        assert!(e.contains("ring length") && e.contains("open road"), "{e}");
        neither.open_road_m = Some(f64::NAN);
        assert!(ViewerRoad::of_panel(&neither).is_err());
    }

    #[test]
    fn absent_vehicles_stay_absent_on_an_open_road() {
        let p = open_panel();
        let html = viewer_html(
            &p,
            &[4.5; 4],
            &[0.0; 5],
            "open",
            2.5,
            &ViewerMarks::default(),
        )
        .unwrap();
        let d = data(&html);
        // Each vehicle's run, from its first to its last position on the road.
        assert_eq!(d["first_frame"], serde_json::json!([0, 1, 4, 0]));
        assert_eq!(d["n_frames"], serde_json::json!([3, 4, 1, 0]));
        let pos = decode_b64(&d["position_m"]);
        let vel = decode_b64(&d["velocity_mps"]);
        assert_eq!(pos.len(), 8);
        assert_eq!(&pos[..3], &[950.0, 970.0, 991.0]);
        assert_eq!(&pos[3..5], &[4.5, 20.0]);
        // The missing sample inside vehicle 2's run stays missing.
        assert!(pos[5].is_nan() && vel[5].is_nan());
        assert_eq!(pos[6], 52.0);
        assert_eq!(pos[7], 4.5);
        assert_eq!(&vel[..3], &[20.0, 20.0, 21.0]);
        assert_eq!(vel[7], 25.0);
        // No NaN in the JSON itself (serde writes null; JSON has no NaN).
        let start = html.find("id=\"stopgo-data\">").unwrap();
        let end = start + html[start..].find("</script>").unwrap();
        let json = &html[start..end];
        for word in ["NaN", "Infinity", "nan"] {
            assert!(
                !json
                    .split(|c: char| !c.is_alphanumeric())
                    .any(|w| w == word),
                "{word} in the page's data"
            );
        }
        assert_eq!(d["speed_max_mps"], 25.0);
    }

    #[test]
    fn marks_carry_the_scenarios_detectors_and_zones() {
        let sc = Scenario::built_in("work-zone").unwrap();
        let p = open_panel();
        let tr = Trajectory::new("x", None);
        let a = Analysis {
            onset_s: None,
            tau_mps2: 0.5,
            tau_interval: ("x".into(), 0.0, 1.0),
            intervals: vec![],
            inst_mean_mps: vec![],
            inst_std_mps: vec![],
            wave_speed_mps: vec![],
        };
        let m = ViewerMarks::of_run(&a, Some(&sc), &tr, &p);
        assert_eq!(
            m.zones,
            vec![ViewerZone {
                start_m: 6000.0,
                end_m: 6500.0,
                speed_limit_mps: 15.0
            }]
        );
        let open =
            ViewerMarks::of_run(&a, Some(&Scenario::built_in("open-road").unwrap()), &tr, &p);
        assert_eq!(open.detectors_m, vec![1000.0, 5000.0, 9000.0]);
        assert!(open.zones.is_empty());
        let none = ViewerMarks::of_run(&a, None, &tr, &p);
        assert!(none.detectors_m.is_empty() && none.zones.is_empty());
        let d = data(&viewer_html(&p, &[4.5; 4], &[0.0; 5], "w", 2.5, &open).unwrap());
        assert_eq!(
            d["marks"]["detectors_m"],
            serde_json::json!([1000.0, 5000.0, 9000.0])
        );
    }

    #[test]
    fn page_titles_name_the_scenario_seed_and_experiment() {
        let t = |e, sc, x| page_title(e, sc, x);
        assert_eq!(
            t("experiment-a-seed1", None, Some("A")).as_deref(),
            Some("experiment-a, seed 1 (the paper's Experiment A)")
        );
        assert_eq!(
            t("experiment-a-seed12", Some("experiment-a"), None).as_deref(),
            Some("experiment-a, seed 12")
        );
        assert_eq!(t("mine-seed3", None, None).as_deref(), Some("mine, seed 3"));
        // A recorded file's id is kept beside the scenario it is read with.
        assert_eq!(
            t("exp_A_2018", Some("experiment-a"), Some("A")).as_deref(),
            Some("experiment-a: exp_A_2018 (the paper's Experiment A)")
        );
        assert_eq!(t("run-seedx", None, None).as_deref(), Some("run-seedx"));
        assert_eq!(t("-seed4", None, None).as_deref(), Some("-seed4"));
        assert_eq!(t("", Some("sugiyama"), None).as_deref(), Some("sugiyama"));
        assert_eq!(t("  ", None, Some("A")), None);
    }

    #[test]
    fn bad_inputs_are_errors() {
        let mut p = panel();
        let m = ViewerMarks::default();
        assert!(viewer_html(&p, &[4.5], &[0.0; 3], "x", 2.5, &m).is_err());
        p.ring_length_m = None;
        assert!(viewer_html(&p, &[4.5, 4.5], &[0.0; 3], "x", 2.5, &m).is_err());
    }

    #[test]
    fn marks_carry_intervals_events_onset_and_the_avs_controller() {
        let sc = Scenario::built_in("experiment-a").unwrap();
        let p = panel();
        let mut tr = Trajectory::new("x", Some(260.0));
        tr.controller_names.push("follower-stopper".into());
        for (k, t) in [0.0, 0.5, 1.0].iter().enumerate() {
            for (id, role) in [(1u32, Role::Human), (2, Role::Av)] {
                tr.veh_id.push(id);
                tr.timestamp_s.push(*t);
                tr.role.push(role);
                tr.controller.push(u16::from(id == 2 && k > 0));
            }
        }
        let a = Analysis {
            onset_s: Some(0.4),
            tau_mps2: 0.5,
            tau_interval: ("x".into(), 0.0, 1.0),
            intervals: vec![stopgo_core::analysis::metrics::IntervalMetrics {
                label: "Exp. start".into(),
                start_s: 0.0,
                end_s: 1.000001,
                mean_velocity_mps: 5.0,
                velocity_std_mps: 0.1,
                fuel_l_per_100km: f64::NAN,
                braking_events_per_veh_km: 0.0,
                throughput_veh_per_h: 1.0,
            }],
            inst_mean_mps: vec![],
            inst_std_mps: vec![],
            wave_speed_mps: vec![],
        };
        let m = ViewerMarks::of_run(&a, Some(&sc), &tr, &p);
        assert_eq!(m.intervals, vec![("Exp. start".to_string(), 0.0, 1.0)]);
        assert_eq!(m.onset_s, Some(0.4));
        assert_eq!(
            m.av_controllers,
            vec![(
                2,
                vec![
                    (0.0, "human".to_string()),
                    (0.5, "follower-stopper".to_string())
                ]
            )]
        );
        let first = &m.events[0];
        assert_eq!(first.t_s, 126.0);
        assert_eq!(first.controller.as_deref(), Some("follower-stopper"));
        assert!((first.u_mps.unwrap() - 6.5).abs() < 0.01, "{first:?}");
        let html = viewer_html(&p, &[4.5, 4.8], &[0.7, 0.7, 0.7], "x", 2.5, &m).unwrap();
        assert!(html.contains("\"av_color\":\"#0040ff\""));
        assert!(html.contains("\"onset_s\":0.4"));
    }
}
