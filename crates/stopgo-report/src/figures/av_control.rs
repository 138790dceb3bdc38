//! The AV's control over time: above, its actual velocity, its controller's
//! commanded velocity `v_cmd` and set point `u` (the trajectory's own
//! columns); below, its gap to the car ahead; interval starts marked.

use super::{
    draw_interval_marks, framed_chart, legend_row, nice_top, segments, stride, time_range,
    titled_with_legend, DrawResult, FigureInput, FigureKind, Frame, Swatch, AV_COLOR, PLOT_LEFT_PX,
    STD_ORANGE,
};
use plotters::coord::Shift;
use plotters::prelude::*;
use stopgo_core::observe::trajectory::{Role, Trajectory};

/// One AV's series from a trajectory, in time order.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct AvSeries {
    /// The AV's id.
    pub id: u32,
    /// Times, s.
    pub times_s: Vec<f64>,
    /// Actual velocity, m/s.
    pub velocity_mps: Vec<f64>,
    /// The controller's commanded velocity (`v_cmd`), m/s; NaN under manual driving.
    pub v_cmd_mps: Vec<f64>,
    /// The controller's set point (`u`), m/s; NaN without one.
    pub u_mps: Vec<f64>,
    /// Bumper-to-bumper gap to the leader, m.
    pub gap_m: Vec<f64>,
}

/// The first AV's series in `tr` (None without an AV).
pub fn av_series(tr: &Trajectory) -> Option<AvSeries> {
    let id = (0..tr.len())
        .find(|&k| tr.role[k] == Role::Av)
        .map(|k| tr.veh_id[k])?;
    let mut rows: Vec<usize> = (0..tr.len()).filter(|&k| tr.veh_id[k] == id).collect();
    rows.sort_by(|a, b| tr.timestamp_s[*a].total_cmp(&tr.timestamp_s[*b]));
    let col = |v: &[f64]| {
        rows.iter()
            .map(|&k| v.get(k).copied().unwrap_or(f64::NAN))
            .collect()
    };
    Some(AvSeries {
        id,
        times_s: col(&tr.timestamp_s),
        velocity_mps: col(&tr.velocity_mps),
        v_cmd_mps: col(&tr.v_cmd_mps),
        u_mps: col(&tr.u_mps),
        gap_m: col(&tr.leader_gap_m),
    })
}

pub(super) fn draw<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    input: &FigureInput,
) -> DrawResult {
    let (p, a) = input.panel_and_analysis(FigureKind::AvControl)?;
    let Some(s) = input.av_series.as_ref() else {
        return Err(crate::ReportError::Invalid(
            "figure `av-control` needs a trajectory with an AV (role `av`, or --av ID)".into(),
        )
        .into());
    };
    let (t0, t1) = time_range(p);
    let (strip, area) = titled_with_legend(
        root,
        &format!(
            "{}: AV {}, commanded velocity, set point and velocity; its gap",
            input.title, s.id
        ),
        true,
    )?;
    let (top, bottom) = area.split_vertically(area.dim_in_pixel().1 * 3 / 5);
    let v_top = nice_top(
        super::finite_max(
            s.velocity_mps.iter().chain(&s.v_cmd_mps).chain(&s.u_mps),
            1.0,
        ) * 1.1,
    );
    let mut chart = framed_chart(
        &top,
        None,
        (t0, t1),
        (0.0, v_top),
        &Frame {
            x_desc: "",
            y_desc: "Velocity (m/s)",
            x_fmt: Some(&|x| format!("{x:.0}")),
            y_fmt: Some(&|y| format!("{y:.1}")),
            x_ticks: true,
            x_label_area_px: 30,
        },
    )?;
    draw_interval_marks(&mut chart, a, (t0, t1), (0.0, v_top))?;
    let step = stride(s.times_s.len(), 4000);
    for seg in segments(&s.times_s, &s.v_cmd_mps, step, |_, _| false) {
        chart.draw_series(LineSeries::new(seg, STD_ORANGE.stroke_width(2)))?;
    }
    for seg in segments(&s.times_s, &s.velocity_mps, step, |_, _| false) {
        chart.draw_series(LineSeries::new(seg, AV_COLOR.stroke_width(2)))?;
    }
    for seg in segments(&s.times_s, &s.u_mps, 1, |a, b| a != b) {
        // U is piecewise constant: one dashed level per stretch.
        let (x0, x1, y) = (seg[0].0, seg[seg.len() - 1].0, seg[0].1);
        chart.draw_series(DashedLineSeries::new(
            vec![(x0, y), (x1, y)],
            10,
            6,
            BLACK.stroke_width(2),
        ))?;
    }
    let g_top = nice_top(super::finite_max(s.gap_m.iter(), 10.0) * 1.05);
    let mut gap = framed_chart(
        &bottom,
        None,
        (t0, t1),
        (0.0, g_top),
        &Frame {
            x_desc: "Time (s)",
            y_desc: "Gap (m)",
            x_fmt: Some(&|x| format!("{x:.0}")),
            y_fmt: Some(&|y| format!("{y:.0}")),
            x_ticks: true,
            x_label_area_px: 50,
        },
    )?;
    draw_interval_marks(&mut gap, a, (t0, t1), (0.0, g_top))?;
    for seg in segments(&s.times_s, &s.gap_m, step, |_, _| false) {
        gap.draw_series(LineSeries::new(seg, AV_COLOR.stroke_width(2)))?;
    }
    let mut legend = vec![
        ("velocity".to_string(), Swatch::Line(AV_COLOR, 3)),
        (
            "commanded velocity v_cmd".to_string(),
            Swatch::Line(STD_ORANGE, 3),
        ),
        ("set point U".to_string(), Swatch::Dashed(BLACK)),
        ("gap (below)".to_string(), Swatch::Line(AV_COLOR, 2)),
    ];
    legend.extend(super::interval_legend(a));
    legend_row(&strip, &legend, PLOT_LEFT_PX)?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use stopgo_core::observe::trajectory::Row;

    #[test]
    fn the_series_are_the_avs_rows_in_time_order() {
        let mut tr = Trajectory::new("x", Some(260.0));
        let fs = tr.intern_controller("follower-stopper");
        for &t in &[1.0, 0.0] {
            for id in [1u32, 2] {
                tr.push(&Row {
                    veh_id: id,
                    length_m: 4.5,
                    timestamp_s: t,
                    distance_m: 0.0,
                    velocity_mps: 5.0 + t,
                    acceleration_mps2: 0.0,
                    leader_id: None,
                    leader_gap_m: 10.0 + t,
                    follower_id: None,
                    follower_gap_m: f64::NAN,
                    fuel_rate_l_per_h: f64::NAN,
                    role: if id == 2 { Role::Av } else { Role::Human },
                    controller: if id == 2 { fs } else { 0 },
                    position_m: 0.0,
                    v_cmd_mps: if id == 2 { 6.0 + t } else { f64::NAN },
                    u_mps: if id == 2 { 7.0 } else { f64::NAN },
                });
            }
        }
        let s = av_series(&tr).unwrap();
        assert_eq!(s.id, 2);
        assert_eq!(s.times_s, vec![0.0, 1.0]);
        assert_eq!(s.v_cmd_mps, vec![6.0, 7.0]);
        assert_eq!(s.gap_m, vec![10.0, 11.0]);
        assert_eq!(s.u_mps, vec![7.0, 7.0]);
        tr.role.iter_mut().for_each(|r| *r = Role::Human);
        assert!(av_series(&tr).is_none());
    }
}
