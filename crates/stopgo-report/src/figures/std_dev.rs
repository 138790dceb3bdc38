//! The instantaneous velocity standard deviation over time, the wave
//! threshold (2.5 m/s) as a red dashed line and the detected onset (figure 7).

use super::{
    draw_legend, finite_max, segments, time_chart, time_range, DrawResult, FigureInput, FigureKind,
    AV_RED, ONSET_GREEN,
};
use plotters::coord::Shift;
use plotters::prelude::*;

pub(super) fn draw<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    input: &FigureInput,
) -> DrawResult {
    let (p, a) = input.panel_and_analysis(FigureKind::Std)?;
    let (t0, t1) = time_range(p);
    let thr = input.wave_threshold_mps;
    let y_max = (finite_max(a.inst_std_mps.iter(), thr).max(thr) * 1.15).max(0.5);
    let mut chart = time_chart(
        root,
        format!("{}: instantaneous velocity standard deviation", input.title),
        (t0, t1),
        y_max,
        "Velocity st. dev. (m/s)",
        1,
    )?;
    let mut first = true;
    for seg in segments(&p.times_s, &a.inst_std_mps, 1, |_, _| false) {
        let s = chart.draw_series(LineSeries::new(seg, BLACK.stroke_width(2)))?;
        if first {
            s.label("instantaneous std").legend(|(x, y)| {
                PathElement::new(vec![(x, y), (x + 20, y)], BLACK.stroke_width(2))
            });
            first = false;
        }
    }
    chart
        .draw_series(DashedLineSeries::new(
            vec![(t0, thr), (t1, thr)],
            12,
            7,
            AV_RED.stroke_width(2),
        ))?
        .label(format!("wave threshold {thr} m/s"))
        .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], AV_RED.stroke_width(2)));
    let onset_color = ONSET_GREEN;
    let onset_label = match a.onset_s {
        Some(o) => {
            chart.draw_series(std::iter::once(PathElement::new(
                vec![(o, 0.0), (o, y_max)],
                onset_color.stroke_width(2),
            )))?;
            chart.draw_series(std::iter::once(Circle::new(
                (o, thr),
                6,
                onset_color.filled(),
            )))?;
            format!("wave onset {o:.1} s")
        }
        None => "no wave (std never above the threshold)".to_string(),
    };
    chart
        .draw_series(std::iter::once(PathElement::new(
            vec![(t0, 0.0)],
            onset_color,
        )))?
        .label(onset_label)
        .legend(move |(x, y)| {
            PathElement::new(
                vec![(x + 10, y - 8), (x + 10, y + 8)],
                onset_color.stroke_width(2),
            )
        });
    draw_legend(&mut chart, 15.0)?;
    Ok(())
}
