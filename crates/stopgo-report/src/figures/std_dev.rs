//! The instantaneous velocity standard deviation over time, the wave
//! threshold (2.5 m/s) as a red dashed line and the detected onset (figure 7).

use super::{
    draw_interval_marks, finite_max, legend_row, nice_top, segments, time_chart, time_range,
    titled_with_legend, DrawResult, FigureInput, FigureKind, Swatch, AV_RED, ONSET_GREEN,
    PLOT_LEFT_PX,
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
    let y_max = nice_top((finite_max(a.inst_std_mps.iter(), thr).max(thr) * 1.05).max(0.5));
    let (strip, area) = titled_with_legend(
        root,
        &format!("{}: instantaneous velocity standard deviation", input.title),
        true,
    )?;
    let mut chart = time_chart(&area, (t0, t1), y_max, "Velocity st. dev. (m/s)", 1)?;
    draw_interval_marks(&mut chart, a, (t0, t1), (0.0, y_max))?;
    for seg in segments(&p.times_s, &a.inst_std_mps, 1, |_, _| false) {
        chart.draw_series(LineSeries::new(seg, BLACK.stroke_width(2)))?;
    }
    chart.draw_series(DashedLineSeries::new(
        vec![(t0, thr), (t1, thr)],
        12,
        7,
        AV_RED.stroke_width(2),
    ))?;
    let onset_label = match a.onset_s {
        Some(o) => {
            chart.draw_series(std::iter::once(PathElement::new(
                vec![(o, 0.0), (o, y_max)],
                ONSET_GREEN.stroke_width(2),
            )))?;
            chart.draw_series(std::iter::once(Circle::new(
                (o, thr),
                6,
                ONSET_GREEN.filled(),
            )))?;
            format!("wave onset {o:.1} s")
        }
        None => "no wave (std never above the threshold)".to_string(),
    };
    let mut legend = vec![
        ("instantaneous std".to_string(), Swatch::Line(BLACK, 2)),
        (format!("wave threshold {thr} m/s"), Swatch::Dashed(AV_RED)),
        (onset_label, Swatch::Tick(ONSET_GREEN)),
    ];
    legend.extend(super::interval_legend(a));
    legend_row(&strip, &legend, PLOT_LEFT_PX)?;
    Ok(())
}
