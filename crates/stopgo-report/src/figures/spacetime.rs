//! The space-time diagram coloured by speed (the standard traffic picture):
//! each vehicle's position on the ring over time, every stretch coloured by
//! its speed on the regions' red (stopped) to green (fast) scale, the
//! interval starts marked and labelled.

use super::{
    draw_interval_marks, framed_chart, legend_row, regions::go_color, segments, stride, text,
    time_range, titled_with_legend, DrawResult, FigureInput, FigureKind, Frame, Swatch,
    INTERVAL_PURPLE, PLOT_LEFT_PX,
};
use plotters::coord::Shift;
use plotters::prelude::*;
use stopgo_core::analysis::panel::{PanelLaneChange, PanelLanes};

/// Colour levels of the speed scale.
const LEVELS: f64 = 16.0;

/// The position axis reads in km when its top is at least this far along the road, m.
const KM_AXIS_FROM_M: f64 = 100_000.0;

/// A position in m as a km label: to the metre, without trailing zeros ("1999", "1999.25").
fn km_label(y_m: f64) -> String {
    let s = format!("{:.3}", y_m / 1000.0);
    s.trim_end_matches('0').trim_end_matches('.').to_string()
}

/// The speed level of `v` on 0..`v_max`, 0 to [`LEVELS`].
pub(crate) fn level(v: f64, v_max: f64) -> f64 {
    (v / v_max * LEVELS).round().clamp(0.0, LEVELS)
}

use super::position_label;

/// Height of one lane's panel when the diagram has several, px.
const LANE_PANEL_PX: u32 = 330;

/// The lanes drawn, one panel each from the top (the highest lane, the leftmost, on
/// top): the one `--lane` names, else every lane where there are several side by side;
/// None: one panel of every vehicle, as on a one-lane road.
pub(crate) fn panel_lanes(input: &FigureInput) -> Option<Vec<u16>> {
    let l = input.lanes.as_ref()?;
    if let Some(k) = input.lane {
        return Some(vec![k]);
    }
    l.several().then(|| l.lanes.iter().rev().copied().collect())
}

/// The figure's size: [`FigureKind::size_px`], taller by a panel per lane past the first.
pub(super) fn size_px(input: &FigureInput) -> (u32, u32) {
    let (w, h) = FigureKind::Spacetime.size_px();
    match panel_lanes(input) {
        Some(v) if v.len() > 1 => (w, h + LANE_PANEL_PX * (v.len() as u32 - 1)),
        _ => (w, h),
    }
}

/// What every panel of the diagram shares.
struct Axes {
    ring: f64,
    v_max: f64,
    t: (f64, f64),
    y: (f64, f64),
    km: bool,
}

pub(super) fn draw<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    input: &FigureInput,
) -> DrawResult {
    let (p, a) = input.panel_and_analysis(FigureKind::Spacetime)?;
    let ring = p
        .ring_length_m
        .unwrap_or_else(|| super::finite_max(p.position_m.iter().flatten(), 260.0));
    let v_max = super::finite_max(p.velocity_mps.iter().flatten(), 1.0).max(0.1);
    // The position axis: a window of the road where given, else all of it.
    let y = input.position_window_m.unwrap_or((0.0, ring));
    let ax = Axes {
        ring,
        v_max,
        t: time_range(p),
        // Positions from 100 km on read in km: seven-digit metres run into the axis' title.
        km: y.1 >= KM_AXIS_FROM_M,
        y,
    };
    let lanes = panel_lanes(input);
    let (strip, area) = titled_with_legend(
        root,
        &format!(
            "{}: space-time diagram coloured by speed{}",
            input.title,
            match &lanes {
                Some(v) if v.len() == 1 => format!(", lane {}", v[0]),
                Some(_) => ", per lane".to_string(),
                None => String::new(),
            }
        ),
        true,
    )?;
    let (w, _) = area.dim_in_pixel();
    let (plot_area, bar_area) = area.split_horizontally(w.saturating_sub(110));
    match (&lanes, &input.lanes) {
        (Some(v), Some(pl)) => {
            let panels = plot_area.split_evenly((v.len(), 1));
            for (k, (&lane, area)) in v.iter().zip(&panels).enumerate() {
                draw_panel(area, input, &ax, Some((lane, pl)), k == 0)?;
            }
        }
        _ => {
            draw_panel(&plot_area, input, &ax, None, true)?;
        }
    }
    // Colour bar of the speed.
    super::regions::speed_colour_bar(&bar_area, 40, v_max, 0)?;
    let mut legend = vec![(
        "speed (m/s), colour bar at the right: red stopped, green fast".to_string(),
        Swatch::Bar(go_color(0.0)),
    )];
    if lanes.is_some() {
        legend.push(("lane change into the lane".into(), Swatch::Dot(BLACK, true)));
        legend.push(("out of it".into(), Swatch::Dot(BLACK, false)));
    }
    legend.extend(super::interval_legend(a));
    legend_row(&strip, &legend, PLOT_LEFT_PX)?;
    Ok(())
}

/// One panel: every vehicle (`lane` None) or the samples in one lane, with the lane
/// changes into it (filled) and out of it (hollow) marked; the interval labels on the
/// `first` panel only. Returns whether it marked a lane change.
fn draw_panel<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    input: &FigureInput,
    ax: &Axes,
    lane: Option<(u16, &PanelLanes)>,
    first: bool,
) -> std::result::Result<bool, super::Failure> {
    let (p, a) = input.panel_and_analysis(FigureKind::Spacetime)?;
    let (ring, v_max, (t0, t1), (y0, y1), km) = (ax.ring, ax.v_max, ax.t, ax.y, ax.km);
    let unit = if km { "(km)" } else { "(m)" };
    let y_desc = match lane {
        Some((k, _)) => format!("Lane {k}: position {unit}"),
        None => position_label(p).replace("(m)", unit),
    };
    let mut chart = framed_chart(
        area,
        None,
        (t0, t1),
        (y0, y1),
        &Frame {
            x_desc: "Time (s)",
            y_desc: &y_desc,
            x_fmt: Some(&|x| format!("{x:.0}")),
            y_fmt: Some(&|y| {
                if km {
                    km_label(*y)
                } else {
                    format!("{y:.0}")
                }
            }),
            x_ticks: true,
            x_label_area_px: 50,
        },
    )?;
    let step = stride(p.times_s.len(), 3000);
    let idx: Vec<f64> = (0..p.times_s.len()).map(|j| j as f64).collect();
    for i in 0..p.n_vehicles() {
        let v = &p.velocity_mps[i];
        let kept;
        let pos = match lane {
            Some((k, pl)) => {
                kept = pl.only(i, k, &p.position_m[i]);
                &kept
            }
            None => &p.position_m[i],
        };
        // Positions with their sample index, split at wraps and gaps.
        for seg in segments(&idx, pos, step, |a, b| (b - a).abs() > 0.5 * ring) {
            // Runs of the same speed level become one line.
            let mut run: Vec<(f64, f64)> = Vec::new();
            let mut run_level = f64::NAN;
            for (jf, x) in seg {
                let j = jf as usize;
                let l = if v[j].is_finite() {
                    level(v[j], v_max)
                } else {
                    run_level
                };
                if !run.is_empty() && l != run_level {
                    run.push((p.times_s[j], x));
                    chart.draw_series(LineSeries::new(
                        std::mem::take(&mut run),
                        go_color(run_level / LEVELS).stroke_width(2),
                    ))?;
                }
                run_level = l;
                run.push((p.times_s[j], x));
            }
            if run.len() > 1 {
                chart.draw_series(LineSeries::new(
                    run,
                    go_color(run_level / LEVELS).stroke_width(2),
                ))?;
            }
        }
    }
    let mut marked = false;
    if let Some((k, pl)) = lane {
        // Each change at its first sample in the new lane, where it is in the picture.
        let at = |c: &PanelLaneChange| {
            let (t, x) = (p.times_s[c.index], p.position_m[c.vehicle][c.index]);
            ((t0..=t1).contains(&t) && (y0..=y1).contains(&x)).then_some((t, x))
        };
        let changes = pl.changes();
        let into: Vec<(f64, f64)> = changes
            .iter()
            .filter(|c| c.to == k)
            .filter_map(at)
            .collect();
        let out: Vec<(f64, f64)> = changes
            .iter()
            .filter(|c| c.from == k)
            .filter_map(at)
            .collect();
        marked = !(into.is_empty() && out.is_empty());
        chart.draw_series(
            out.into_iter()
                .map(|c| Circle::new(c, 3, BLACK.stroke_width(1))),
        )?;
        chart.draw_series(into.into_iter().map(|c| Circle::new(c, 2, BLACK.filled())))?;
    }
    draw_interval_marks(&mut chart, a, (t0, t1), (y0, y1))?;
    if first {
        for (k, m) in a.intervals.iter().enumerate() {
            if m.start_s < t0 || m.start_s >= t1 {
                continue;
            }
            chart.draw_series(std::iter::once(Text::new(
                format!(" {}", m.label),
                (
                    m.start_s,
                    y0 + (y1 - y0) * if k % 2 == 0 { 0.99 } else { 0.95 },
                ),
                text(13.0).color(&INTERVAL_PURPLE),
            )))?;
        }
    }
    Ok(marked)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn km_labels_drop_trailing_zeros() {
        assert_eq!(km_label(1_999_000.0), "1999");
        assert_eq!(km_label(1_999_250.0), "1999.25");
        assert_eq!(km_label(1_999_500.0), "1999.5");
        assert_eq!(km_label(0.0), "0");
    }

    #[test]
    fn speed_levels_cover_the_scale() {
        assert_eq!(level(0.0, 10.0), 0.0);
        assert_eq!(level(10.0, 10.0), LEVELS);
        assert_eq!(level(20.0, 10.0), LEVELS);
        assert_eq!(level(5.0, 10.0), LEVELS / 2.0);
    }
}
