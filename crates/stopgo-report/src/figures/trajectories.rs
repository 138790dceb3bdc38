//! Space-time diagram: each vehicle's position on the ring (mod L) over time,
//! the AV in red and the others in grey (paper figures 4a, 5a, 6a).

use super::{
    draw_legend, draw_order, segments, stride, time_chart, time_range, DrawResult, FigureInput,
    FigureKind, AV_RED, HUMAN_GREY,
};
use plotters::coord::Shift;
use plotters::prelude::*;
use stopgo_core::trajectory::Role;

pub(super) fn draw<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    input: &FigureInput,
) -> DrawResult {
    let (p, _) = input.panel_and_analysis(FigureKind::Trajectories)?;
    let ring = p
        .ring_length_m
        .unwrap_or_else(|| super::finite_max(p.position_m.iter().flatten(), 260.0));
    let (t0, t1) = time_range(p);
    let mut chart = time_chart(
        root,
        format!("{}: vehicle trajectories", input.title),
        (t0, t1),
        ring,
        "Position on the ring (m)",
        0,
    )?;
    let step = stride(p.times_s.len(), 3000);
    for i in draw_order(p) {
        let av = p.roles[i] == Role::Av;
        let style = if av {
            AV_RED.stroke_width(2)
        } else {
            HUMAN_GREY.stroke_width(1)
        };
        for seg in segments(&p.times_s, &p.position_m[i], step, |a, b| {
            (b - a).abs() > 0.5 * ring
        }) {
            chart.draw_series(LineSeries::new(seg, style))?;
        }
    }
    if p.roles.contains(&Role::Av) {
        chart
            .draw_series(std::iter::once(PathElement::new(
                vec![(t0, 0.0)],
                AV_RED.stroke_width(3),
            )))?
            .label("AV")
            .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], AV_RED.stroke_width(3)));
        chart
            .draw_series(std::iter::once(PathElement::new(
                vec![(t0, 0.0)],
                HUMAN_GREY,
            )))?
            .label("human-driven")
            .legend(|(x, y)| {
                PathElement::new(vec![(x, y), (x + 20, y)], HUMAN_GREY.stroke_width(2))
            });
        draw_legend(&mut chart, 15.0)?;
    }
    Ok(())
}
