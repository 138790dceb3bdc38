//! Space-time diagram: each vehicle's position on the ring (mod L) over time,
//! the AV in its colour and the others in light grey, interval starts marked
//! (paper figures 4a, 5a, 6a).

use super::{
    draw_interval_marks, draw_order, legend_row, segments, stride, time_chart, time_range,
    titled_with_legend, DrawResult, FigureInput, FigureKind, Swatch, AV_COLOR, HUMAN_GREY,
    PLOT_LEFT_PX,
};
use plotters::coord::Shift;
use plotters::prelude::*;
use stopgo_core::vehicle::Role;

/// The humans' lines: thin and half transparent, so 20 of them side by side stay grey.
pub(crate) fn human_style() -> ShapeStyle {
    HUMAN_GREY.mix(0.55).stroke_width(1)
}

pub(super) fn draw<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    input: &FigureInput,
) -> DrawResult {
    let (p, a) = input.panel_and_analysis(FigureKind::Trajectories)?;
    let ring = p
        .ring_length_m
        .unwrap_or_else(|| super::finite_max(p.position_m.iter().flatten(), 260.0));
    let (t0, t1) = time_range(p);
    let has_av = p.roles.contains(&Role::Av);
    let (strip, area) = titled_with_legend(
        root,
        &format!("{}: vehicle trajectories", input.title),
        has_av || a.intervals.len() > 1,
    )?;
    let mut chart = time_chart(&area, (t0, t1), ring, super::position_label(p), 0)?;
    let step = stride(p.times_s.len(), 3000);
    for i in draw_order(p) {
        let av = p.roles[i] == Role::Av;
        let style = if av {
            AV_COLOR.stroke_width(2)
        } else {
            human_style()
        };
        for seg in segments(&p.times_s, &p.position_m[i], step, |a, b| {
            (b - a).abs() > 0.5 * ring
        }) {
            chart.draw_series(LineSeries::new(seg, style))?;
        }
    }
    draw_interval_marks(&mut chart, a, (t0, t1), (0.0, ring))?;
    let mut legend = Vec::new();
    if has_av {
        legend.push(("AV".to_string(), Swatch::Line(AV_COLOR, 3)));
        legend.push(("human-driven".to_string(), Swatch::Line(HUMAN_GREY, 2)));
    }
    legend.extend(super::interval_legend(a));
    legend_row(&strip, &legend, PLOT_LEFT_PX)?;
    Ok(())
}
