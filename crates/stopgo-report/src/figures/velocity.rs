//! Velocity profiles: every vehicle's velocity over time in grey, the AV in
//! its colour; per interval the mean (black dashed) and mean +- one standard
//! deviation (orange dashed); interval starts purple dashed (paper figures 4b,
//! 5b, 6b).

use super::{
    draw_interval_marks, draw_order, finite_max, legend_row, nice_top, segments, stride, text,
    time_chart, time_range, titled_with_legend, DrawResult, FigureInput, FigureKind, Swatch,
    AV_COLOR, HUMAN_GREY, INTERVAL_PURPLE, PLOT_LEFT_PX, STD_ORANGE,
};
use plotters::coord::Shift;
use plotters::prelude::*;
use stopgo_core::vehicle::Role;

pub(super) fn draw<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    input: &FigureInput,
) -> DrawResult {
    let (p, a) = input.panel_and_analysis(FigureKind::Velocity)?;
    let (t0, t1) = time_range(p);
    let v_top = finite_max(p.velocity_mps.iter().flatten(), 10.0).max(1.0);
    // Head room for the interval labels, in two staggered rows.
    let v_max = nice_top(v_top * 1.22);
    let has_av = p.roles.contains(&Role::Av);
    let (strip, area) = titled_with_legend(root, &format!("{}: velocities", input.title), true)?;
    let mut chart = time_chart(&area, (t0, t1), v_max, "Velocity (m/s)", 0)?;
    let step = stride(p.times_s.len(), 3000);
    for i in draw_order(p) {
        let style = if p.roles[i] == Role::Av {
            AV_COLOR.stroke_width(2)
        } else {
            super::trajectories::human_style()
        };
        for seg in segments(&p.times_s, &p.velocity_mps[i], step, |_, _| false) {
            chart.draw_series(LineSeries::new(seg, style))?;
        }
    }
    draw_interval_marks(&mut chart, a, (t0, t1), (0.0, v_max))?;
    let label_style = text(13.0).color(&INTERVAL_PURPLE);
    for (k, m) in a.intervals.iter().enumerate() {
        let (s, e) = (m.start_s.max(t0), m.end_s.min(t1));
        chart.draw_series(std::iter::once(Text::new(
            format!(" {}", m.label),
            (m.start_s, v_max * if k % 2 == 0 { 0.99 } else { 0.95 }),
            label_style.clone(),
        )))?;
        if !(m.mean_velocity_mps.is_finite() && e > s) {
            continue;
        }
        let mean = m.mean_velocity_mps;
        chart.draw_series(DashedLineSeries::new(
            vec![(s, mean), (e, mean)],
            10,
            6,
            BLACK.stroke_width(2),
        ))?;
        if m.velocity_std_mps.is_finite() {
            for y in [mean - m.velocity_std_mps, mean + m.velocity_std_mps] {
                chart.draw_series(DashedLineSeries::new(
                    vec![(s, y.max(0.0)), (e, y.max(0.0))],
                    10,
                    6,
                    STD_ORANGE.stroke_width(2),
                ))?;
            }
        }
    }
    let mut legend = Vec::new();
    if has_av {
        legend.push(("AV".to_string(), Swatch::Line(AV_COLOR, 3)));
    }
    legend.extend([
        ("human-driven".to_string(), Swatch::Line(HUMAN_GREY, 2)),
        ("interval mean".to_string(), Swatch::Dashed(BLACK)),
        ("mean ± std".to_string(), Swatch::Dashed(STD_ORANGE)),
        (
            "interval start".to_string(),
            Swatch::Dashed(INTERVAL_PURPLE),
        ),
    ]);
    legend_row(&strip, &legend, PLOT_LEFT_PX)?;
    Ok(())
}
