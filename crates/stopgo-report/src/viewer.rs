//! The ring viewer: one self-contained HTML file (no network, no server) that
//! animates the ring seen from above, like the paper's camera view (figure 2).
//!
//! Cars are rectangles sized by their length and coloured by speed, the AV is
//! outlined; the page has play and pause, a speed control, a time slider and
//! a live trace of the instantaneous velocity std. The data ride along in the
//! page as base64 float32 arrays (time-major), so a 10-minute, 22-car run at
//! 30 Hz is about 4 MB and draws at display rate.

use crate::{ReportError, Result};
use base64::Engine;
use stopgo_core::panel::Panel;
use stopgo_core::trajectory::{Role, Trajectory};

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
/// panel's order, `inst_std_mps` the instantaneous velocity std per sample.
pub fn viewer_html(
    p: &Panel,
    lengths_m: &[f64],
    inst_std_mps: &[f64],
    title: &str,
    wave_threshold_mps: f64,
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
        let html = viewer_html(&p, &[4.5, 4.8], &[0.7, f64::NAN, 0.7], "t</script>", 2.5).unwrap();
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
        assert!(viewer_html(&p, &[4.5], &[0.0; 3], "x", 2.5).is_err());
        p.ring_length_m = None;
        assert!(viewer_html(&p, &[4.5, 4.5], &[0.0; 3], "x", 2.5).is_err());
    }
}
