//! Interval metrics as bars: velocity std, fuel, braking and throughput per
//! interval, the simulated value beside the paper's where the paper has the
//! interval (Tables 2-4).

use super::{
    anchored, draw_legend, text, DrawResult, FigureInput, FigureKind, BAND_BLUE, HUMAN_GREY,
};
use crate::tables::{paper_matches, paper_values, values, METRICS};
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
    let root = root.titled(&title, text(24.0))?;
    let matches = paper_matches(a, &input.paper);
    let with_paper = matches.iter().any(Option::is_some);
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
            .x_label_area_size(44)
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
            let label = format!("{} ({:.0} s)", m.label, m.start_s);
            let style = anchored(13.0, HPos::Center, VPos::Top);
            area.draw(&Text::new(
                label,
                (
                    px - area.get_base_pixel().0,
                    py - area.get_base_pixel().1 + if j % 2 == 0 { 6 } else { 23 },
                ),
                style,
            ))?;
        }
        if k == 0 {
            chart
                .draw_series(std::iter::once(Rectangle::new(
                    [(0.0, 0.0), (0.0, 0.0)],
                    BAND_BLUE.filled(),
                )))?
                .label("simulated")
                .legend(|(x, y)| Rectangle::new([(x, y - 6), (x + 14, y + 6)], BAND_BLUE.filled()));
            if with_paper {
                chart
                    .draw_series(std::iter::once(Rectangle::new(
                        [(0.0, 0.0), (0.0, 0.0)],
                        HUMAN_GREY.filled(),
                    )))?
                    .label("paper")
                    .legend(|(x, y)| {
                        Rectangle::new([(x, y - 6), (x + 14, y + 6)], HUMAN_GREY.filled())
                    });
            }
            draw_legend(&mut chart, 14.0)?;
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
