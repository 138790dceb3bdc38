//! Velocity profiles: every vehicle's velocity over time in grey, the AV in
//! red; per interval the mean (black dashed) and mean +- one standard
//! deviation (blue dashed) (paper figures 4b, 5b, 6b).

use super::{
    draw_order, finite_max, segments, stride, text, time_chart, time_range, DrawResult,
    FigureInput, FigureKind, AV_RED, BAND_BLUE, HUMAN_GREY,
};
use plotters::coord::Shift;
use plotters::prelude::*;
use stopgo_core::trajectory::Role;

pub(super) fn draw<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    input: &FigureInput,
) -> DrawResult {
    let (p, a) = input.panel_and_analysis(FigureKind::Velocity)?;
    let (t0, t1) = time_range(p);
    let v_top = finite_max(p.velocity_mps.iter().flatten(), 10.0).max(1.0);
    // Head room for the interval labels, in two staggered rows.
    let v_max = v_top * 1.22;
    let mut chart = time_chart(
        root,
        format!("{}: velocities", input.title),
        (t0, t1),
        v_max,
        "Velocity (m/s)",
        0,
    )?;
    let step = stride(p.times_s.len(), 3000);
    for i in draw_order(p) {
        let style = if p.roles[i] == Role::Av {
            AV_RED.stroke_width(2)
        } else {
            HUMAN_GREY.stroke_width(1)
        };
        for seg in segments(&p.times_s, &p.velocity_mps[i], step, |_, _| false) {
            chart.draw_series(LineSeries::new(seg, style))?;
        }
    }
    let label_style = text(13.0);
    for (k, m) in a.intervals.iter().enumerate() {
        let (s, e) = (m.start_s.max(t0), m.end_s.min(t1));
        chart.draw_series(std::iter::once(PathElement::new(
            vec![(m.start_s, 0.0), (m.start_s, v_max)],
            BLACK.mix(0.25),
        )))?;
        chart.draw_series(std::iter::once(Text::new(
            m.label.clone(),
            (m.start_s, v_max * if k % 2 == 0 { 0.995 } else { 0.955 }),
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
                    BAND_BLUE.stroke_width(2),
                ))?;
            }
        }
    }
    Ok(())
}
