//! Interval metrics as bars: velocity std, fuel, braking and throughput per
//! interval, the simulated value beside the paper's where the paper has the
//! interval (Tables 2-4). Each interval is labelled with its simulated span
//! and the paper's, which can differ (the simulated waves start at the
//! detected onset); the legend sits above the panels.

use super::{
    anchored, legend_row, text, titled_with_legend, DrawResult, FigureInput, FigureKind, Swatch,
    BAND_BLUE, HUMAN_GREY, PLOT_LEFT_PX,
};
use crate::tables::{clean_time_s, paper_matches, paper_span, paper_values, values, METRICS};

/// "44-126 s" and, where the paper has the interval, " (paper 79-126 s)".
pub(crate) fn spans_label(
    m: &stopgo_core::analysis::metrics::IntervalMetrics,
    paper: &[stopgo_core::analysis::paper::PaperRow],
    row: Option<&stopgo_core::analysis::paper::PaperRow>,
) -> String {
    let mut s = format!("{:.0}-{:.0} s", m.start_s, clean_time_s(m.end_s));
    if let Some(k) = row.and_then(|r| paper.iter().position(|x| std::ptr::eq(x, r))) {
        let (p0, p1) = paper_span(paper, k);
        match p1 {
            Some(e) => s += &format!(" (paper {p0:.0}-{e:.0} s)"),
            None => s += &format!(" (paper from {p0:.0} s)"),
        }
    }
    s
}
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, VPos};

pub(super) fn draw<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    input: &FigureInput,
) -> DrawResult {
    let (_, a) = input.panel_and_analysis(FigureKind::Intervals)?;
    let title = match &input.paper_experiment {
        Some(e) if !input.paper.is_empty() => {
            format!(
                "{}: metrics per interval, simulated and the paper's Experiment {e}",
                input.title
            )
        }
        _ => format!("{}: metrics per interval", input.title),
    };
    let matches = paper_matches(a, &input.paper);
    let with_paper = matches.iter().any(Option::is_some);
    let (strip, root) = titled_with_legend(root, &title, true)?;
    let mut legend = vec![("simulated".to_string(), Swatch::Bar(BAND_BLUE))];
    if with_paper {
        legend.push(("paper".to_string(), Swatch::Bar(HUMAN_GREY)));
    }
    legend_row(&strip, &legend, PLOT_LEFT_PX)?;
    let n = a.intervals.len().max(1);
    let panels = root.split_evenly((METRICS.len(), 1));
    for (k, area) in panels.iter().enumerate() {
        let sim: Vec<f64> = a.intervals.iter().map(|m| values(m)[k]).collect();
        let pap: Vec<f64> = matches
            .iter()
            .map(|p| p.map(|r| paper_values(r)[k]).unwrap_or(f64::NAN))
            .collect();
        let top = sim
            .iter()
            .chain(&pap)
            .copied()
            .filter(|x| x.is_finite())
            .fold(0.0, f64::max);
        let top = if top > 0.0 { top * 1.25 } else { 1.0 };
        let (name, unit) = METRICS[k];
        let mut chart = ChartBuilder::on(area)
            .margin(10)
            .margin_right(20)
            .x_label_area_size(66)
            .y_label_area_size(70)
            .build_cartesian_2d(-0.5..(n as f64 - 0.5), 0.0..top)?;
        chart
            .configure_mesh()
            .disable_x_mesh()
            .x_labels(0)
            .y_desc(format!("{name} ({unit})"))
            .axis_desc_style(text(15.0))
            .label_style(text(14.0))
            .light_line_style(WHITE.mix(0.0))
            .y_label_formatter(&|y| {
                if top > 100.0 {
                    format!("{y:.0}")
                } else {
                    format!("{y:.1}")
                }
            })
            .draw()?;
        let half = if with_paper { 0.38 } else { 0.3 };
        for (j, m) in a.intervals.iter().enumerate() {
            let x = j as f64;
            let (sx0, sx1) = if with_paper {
                (x - half, x)
            } else {
                (x - half, x + half)
            };
            let mut bar = |x0: f64, x1: f64, v: f64, color: RGBColor| -> DrawResult {
                if v.is_finite() {
                    chart.draw_series(std::iter::once(Rectangle::new(
                        [(x0, 0.0), (x1, v)],
                        color.filled(),
                    )))?;
                    chart.draw_series(std::iter::once(Text::new(
                        fmt(v),
                        (x0, v + 0.01 * top),
                        anchored(12.0, HPos::Left, VPos::Bottom),
                    )))?;
                }
                Ok(())
            };
            bar(sx0, sx1, sim[j], BAND_BLUE)?;
            if with_paper {
                bar(x, x + half, pap[j], HUMAN_GREY)?;
            }
            let (px, py) = chart.backend_coord(&(x, 0.0));
            let (bx, by) = (px - area.get_base_pixel().0, py - area.get_base_pixel().1);
            let row = if j % 2 == 0 { 5 } else { 35 };
            let style = anchored(13.0, HPos::Center, VPos::Top);
            area.draw(&Text::new(m.label.clone(), (bx, by + row), style.clone()))?;
            area.draw(&Text::new(
                spans_label(m, &input.paper, matches[j]),
                (bx, by + row + 15),
                anchored(12.0, HPos::Center, VPos::Top),
            ))?;
        }
    }
    Ok(())
}

fn fmt(v: f64) -> String {
    if v >= 100.0 {
        format!("{v:.0}")
    } else {
        format!("{v:.2}")
    }
}
