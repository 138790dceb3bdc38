//! The ring viewer: one self-contained HTML file (no network, no server) that
//! animates the ring seen from above, like the paper's camera view (figure 2).
//!
//! Cars are rectangles sized by their length and coloured by speed, the AV is
//! outlined in the figures' AV colour; the page has play and pause, a speed
//! control, a time slider and a live trace of the instantaneous velocity std,
//! both marked with the intervals, the events and the wave onset
//! ([`ViewerMarks`]), and a readout of each AV's controller and set point. The data ride along in the
//! page as base64 float32 arrays (time-major), so a 10-minute, 22-car run at
//! 30 Hz is about 4 MB and draws at display rate.

use crate::{ReportError, Result};
use base64::Engine;
use stopgo_core::analysis::metrics::Analysis;
use stopgo_core::analysis::panel::Panel;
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
        ViewerMarks {
            intervals,
            events,
            onset_s: a.onset_s,
            av_controllers,
            av_commands,
        }
    }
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

/// The viewer page for a panel. `lengths_m` are the vehicles' lengths in the
/// panel's order, `inst_std_mps` the instantaneous velocity std per sample,
/// `marks` what the trace, the slider and the readout show besides.
pub fn viewer_html(
    p: &Panel,
    lengths_m: &[f64],
    inst_std_mps: &[f64],
    title: &str,
    wave_threshold_mps: f64,
    marks: &ViewerMarks,
) -> Result<String> {
    let ring = p
        .ring_length_m
        .filter(|l| l.is_finite() && *l > 0.0)
        .ok_or_else(|| {
            ReportError::Invalid("the viewer needs the ring length (give --ring-length-m)".into())
        })?;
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
    let data = serde_json::json!({
        "title": title,
        "ring_length_m": ring,
        "ids": p.ids,
        "is_av": p.roles.iter().map(|r| *r == Role::Av).collect::<Vec<_>>(),
        "lengths_m": lengths_m,
        "wave_threshold_mps": wave_threshold_mps,
        "speed_max_mps": speed_max,
        "times_s": b64_f32(p.times_s.iter().copied()),
        "position_m": by_time(&p.position_m),
        "velocity_mps": by_time(&p.velocity_mps),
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
    // "</" inside a script element would end it.
    let json = data.to_string().replace("</", "<\\/");
    Ok(TEMPLATE
        .replacen("__STOPGO_TITLE__", &crate::tables::html_escape(title), 1)
        .replacen("__STOPGO_DATA__", &json, 1))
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
