//! A metric's mean ± 1 sample sd over seeds against what varies between
//! runs: a swept parameter (`stopgo plot --kind sweep`, a numeric axis, one
//! line with markers and a semi-transparent band per combination of the
//! other parameters) or a seed study's intervals (`stopgo study --plots`, a
//! categorical axis, a line with markers and error bars). The numbers are
//! [`SeedStats`], computed in [`crate::seed_stats`]; this module only draws them.

use super::{
    draw_legend, framed_chart, segments, text, write_drawing, Chart, DrawResult, Drawing, Frame,
    RgbImage, SERIES_COLORS,
};
use crate::seed_stats::{study_stats, SeedSeries, SeedStats, XAxis, STUDY_METRICS};
use crate::Result;
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};
use std::path::{Path, PathBuf};
use stopgo_core::study::StudyResult;

/// A sweep or study figure: what it shows and the file stem it is written under.
#[derive(Debug, Clone, PartialEq)]
pub struct SweepFigure {
    /// Title prefix, e.g. the sweep file's or the scenario's name.
    pub title: String,
    /// File stem ([`sweep_stem`], [`study_stem`]).
    pub stem: String,
    /// The means and sds drawn.
    pub stats: SeedStats,
    /// The paper's value at each category (a study's intervals; NaN where
    /// the paper has none; empty for none at all), drawn beside the means.
    pub paper: Vec<f64>,
    /// The legend label of the paper's values, e.g. "paper (Table 2)".
    pub paper_label: String,
    /// The x axis's title instead of the one made from its column name.
    pub x_label: Option<String>,
    /// The y axis's title instead of the one made from its column name.
    pub y_label: Option<String>,
}

/// Size of a figure over a numeric axis, px (width, height).
pub const SWEEP_SIZE_PX: (u32, u32) = (1000, 650);
/// Size of a figure over categories (a study's intervals), px.
pub const STUDY_SIZE_PX: (u32, u32) = (1200, 650);

impl SweepFigure {
    /// The figure of a sweep's [`SeedStats`] (from [`crate::seed_stats::sweep_stats`]);
    /// the file stem names the interval where `interval_in_name` (the interval was asked for).
    pub fn of_sweep(title: &str, stats: SeedStats, interval_in_name: bool) -> SweepFigure {
        let x = match &stats.x {
            XAxis::Column(c) => c.as_str(),
            XAxis::Categories(_) => "interval",
        };
        let interval = stats.interval.as_deref().filter(|_| interval_in_name);
        SweepFigure {
            title: title.to_string(),
            stem: sweep_stem(&stats.y, x, interval),
            stats,
            paper: vec![],
            paper_label: String::new(),
            x_label: None,
            y_label: None,
        }
    }

    /// The figure of one metric of a study (from [`crate::seed_stats::study_stats`]).
    pub fn of_study(title: &str, stats: SeedStats) -> SweepFigure {
        SweepFigure {
            title: title.to_string(),
            stem: study_stem(&stats.y),
            stats,
            paper: vec![],
            paper_label: String::new(),
            x_label: None,
            y_label: None,
        }
    }

    /// The figure with the paper's value at each category beside the means.
    pub fn with_paper(mut self, values: Vec<f64>, label: &str) -> SweepFigure {
        self.paper = values;
        self.paper_label = label.to_string();
        self
    }

    /// The figure with named axes (None: the title made from the column name).
    pub fn with_labels(mut self, x: Option<&str>, y: Option<&str>) -> SweepFigure {
        self.x_label = x.map(str::to_string);
        self.y_label = y.map(str::to_string);
        self
    }

    /// Size in pixels (width, height).
    pub fn size_px(&self) -> (u32, u32) {
        match self.stats.x {
            XAxis::Column(_) => SWEEP_SIZE_PX,
            XAxis::Categories(_) => STUDY_SIZE_PX,
        }
    }

    /// Draws the figure into a bitmap.
    pub fn render_bitmap(&self) -> Result<RgbImage> {
        super::bitmap_of(self, 1)
    }

    /// Draws the figure as an SVG document, its text real text in the embedded shipped font.
    pub fn render_svg(&self) -> Result<String> {
        super::svg_of(self)
    }

    /// Writes `DIR/STEM.png` and `DIR/STEM.svg`; returns both paths.
    pub fn write(&self, dir: &Path) -> Result<[PathBuf; 2]> {
        write_drawing(self, dir, 1)
    }

    /// Writes `DIR/STEM.png` (`scale` times its size) and `DIR/STEM.svg`; returns both paths.
    pub fn write_scaled(&self, dir: &Path, scale: u32) -> Result<[PathBuf; 2]> {
        write_drawing(self, dir, scale)
    }
}

/// The paper's value of `metric` (one of [`STUDY_METRICS`]) at each of a
/// study's intervals, matched by label as the tables match them (NaN where
/// the paper has no such interval or metric); empty without a paper experiment.
pub fn study_paper_values(
    r: &StudyResult,
    metric: &str,
    paper_experiment: Option<&str>,
) -> Vec<f64> {
    let Some(exp) = paper_experiment else {
        return vec![];
    };
    let rows = stopgo_core::analysis::paper::table(exp);
    let k = match metric {
        "velocity_std_mps" => 0,
        "fuel_l_per_100km" => 1,
        "braking_events_per_veh_km" => 2,
        "throughput_veh_per_h" => 3,
        _ => return vec![f64::NAN; r.intervals.len()],
    };
    let a = crate::tables::study_analysis(&r.intervals);
    crate::tables::paper_matches(&a, &rows)
        .into_iter()
        .map(|m| m.map_or(f64::NAN, |row| crate::tables::paper_values(row)[k]))
        .collect()
}

/// Writes the figure of each of [`STUDY_METRICS`] of a study into `dir`
/// (created if missing), as `study-METRIC.png` and `.svg`, with the paper's
/// values beside the means for a paper experiment; returns the paths.
pub fn write_study_figures(
    title: &str,
    r: &StudyResult,
    paper_experiment: Option<&str>,
    dir: &Path,
) -> Result<Vec<PathBuf>> {
    crate::folder::create_folder(dir)?;
    let mut written = Vec::new();
    for metric in STUDY_METRICS {
        if let Some(stats) = study_stats(r, metric) {
            let mut fig = SweepFigure::of_study(title, stats);
            let paper = study_paper_values(r, metric, paper_experiment);
            if paper.iter().any(|x| x.is_finite()) {
                let table = paper_experiment
                    .map(crate::folder::paper_table_number)
                    .unwrap_or_default();
                fig = fig.with_paper(paper, &format!("paper (Table {table})"));
            }
            written.extend(fig.write(dir)?);
        }
    }
    Ok(written)
}

/// `sweep-METRIC-vs-PARAM[-INTERVAL SLUG]` ([`slug`]); characters other than
/// letters, digits, `.`, `_` and `-` in the column names become `-`.
pub fn sweep_stem(metric: &str, param: &str, interval: Option<&str>) -> String {
    let safe = |s: &str| -> String {
        s.chars()
            .map(|c| {
                if c.is_ascii_alphanumeric() || matches!(c, '.' | '_' | '-') {
                    c
                } else {
                    '-'
                }
            })
            .collect()
    };
    let mut s = format!("sweep-{}-vs-{}", safe(metric), safe(param));
    if let Some(i) = interval {
        s.push('-');
        s.push_str(&slug(i));
    }
    s
}

/// `study-METRIC`.
pub fn study_stem(metric: &str) -> String {
    format!("study-{metric}")
}

/// A label for a file name: lower-case letters and digits, runs of anything
/// else as one `-` ("Autonomy 7.50m/s#2" gives "autonomy-7-50m-s-2").
pub fn slug(label: &str) -> String {
    let mut s = String::new();
    for c in label.chars() {
        if c.is_ascii_alphanumeric() {
            s.push(c.to_ascii_lowercase());
        } else if !s.is_empty() && !s.ends_with('-') {
            s.push('-');
        }
    }
    while s.ends_with('-') {
        s.pop();
    }
    if s.is_empty() {
        "interval".into()
    } else {
        s
    }
}

/// Column-name suffixes and their units, longest first where one ends another.
const UNITS: [(&str, &str); 9] = [
    ("_l_per_100km", "l/100 km"),
    ("_per_veh_km", "1/(veh·km)"),
    ("_veh_per_h", "veh/h"),
    ("_mps2", "m/s²"),
    ("_mps", "m/s"),
    ("_mph", "mph"),
    ("_hz", "Hz"),
    ("_m", "m"),
    ("_s", "s"),
];

/// An axis title from a column name: the name without its unit suffix, then
/// the unit ("velocity_std_mps" gives "velocity_std (m/s)", "noise.sigma_mps2"
/// gives "noise.sigma (m/s²)"); a name without a known suffix as it is.
pub fn axis_title(column: &str) -> String {
    for (suffix, unit) in UNITS {
        if let Some(stem) = column.strip_suffix(suffix).filter(|s| !s.is_empty()) {
            return format!("{stem} ({unit})");
        }
    }
    column.to_string()
}

/// Decimals for the tick labels of an axis over `span`: those of the tick
/// step, the smallest of 1, 0.5, 0.2 times a power of ten that gives at most
/// 11 ticks, as plotters chooses them.
fn decimals(span: f64) -> usize {
    if !(span.is_finite() && span > 0.0) {
        return 2;
    }
    let mut e = span.log10().floor() as i32 + 1;
    let mut step = 10f64.powi(e);
    'smaller: for _ in 0..30 {
        for m in [0.5, 0.2, 0.1] {
            let next = 10f64.powi(e) * m;
            if (span / next).floor() + 1.0 > 11.0 {
                break 'smaller;
            }
            step = next;
        }
        e -= 1;
    }
    (-step.log10() - 1e-9).ceil().clamp(0.0, 6.0) as usize
}

/// The range a series set needs: the means and their ± sd, padded; from 0
/// where the data sit well above it, with room for `legend_rows` at the top.
fn y_range(series: &[SeedSeries], plot_px: f64, legend_rows: usize) -> (f64, f64) {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for p in series.iter().flat_map(|s| &s.points) {
        let (m, sd) = (p.stat.mean, p.stat.sd);
        if !m.is_finite() {
            continue;
        }
        let sd = if sd.is_finite() { sd } else { 0.0 };
        lo = lo.min(m - sd);
        hi = hi.max(m + sd);
    }
    if !(lo.is_finite() && hi.is_finite()) {
        return (0.0, 1.0);
    }
    let span = if hi > lo {
        hi - lo
    } else {
        (hi.abs() * 0.1).max(1.0)
    };
    let y0 = if lo >= 0.0 && lo <= 0.35 * hi {
        0.0
    } else {
        lo - 0.08 * span
    };
    let top = hi + 0.08 * span;
    // The legend's box (rows of ~22 px and its frame) stays above the data.
    let legend = if legend_rows > 0 {
        (legend_rows as f64 * 22.0 + 24.0) / plot_px
    } else {
        0.0
    };
    (y0, y0 + (top - y0) / (1.0 - legend.min(0.6)))
}

/// The x range: the values padded by 6 % each side (a single value ± 0.5 or 10 %).
fn x_range(series: &[SeedSeries]) -> (f64, f64) {
    let xs = series.iter().flat_map(|s| &s.points).map(|p| p.x);
    let (lo, hi) = xs.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), x| {
        (a.min(x), b.max(x))
    });
    if !(lo.is_finite() && hi.is_finite()) {
        return (0.0, 1.0);
    }
    let pad = if hi > lo {
        0.06 * (hi - lo)
    } else {
        (lo.abs() * 0.1).max(0.5)
    };
    (lo - pad, hi + pad)
}

/// Words of `label` in lines no wider than `width` px at `style` (a longer word stands alone).
fn wrap<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    label: &str,
    width: u32,
    style: &TextStyle,
) -> Vec<String> {
    let fits = |s: &str| {
        area.estimate_text_size(s, style)
            .map_or(true, |(w, _)| w <= width)
    };
    let mut lines: Vec<String> = Vec::new();
    for word in label.split_whitespace() {
        match lines.last_mut() {
            Some(l) if fits(&format!("{l} {word}")) => {
                l.push(' ');
                l.push_str(word);
            }
            _ => lines.push(word.to_string()),
        }
    }
    lines
}

/// Radius of the markers of the means, px (the legend's are one less).
pub const MARKER_PX: u32 = 5;

/// The centres `(cx, cy)` of the markers of the means drawn in `rgb` in an
/// SVG of this module, in drawing order (left to right): to check a figure
/// against the numbers it was drawn from.
pub fn svg_markers(svg: &str, rgb: [u8; 3]) -> Vec<(f64, f64)> {
    let fill = format!("fill=\"#{:02X}{:02X}{:02X}\"", rgb[0], rgb[1], rgb[2]);
    let attr = |el: &str, name: &str| -> Option<f64> {
        let i = el.find(&format!(" {name}=\""))? + name.len() + 3;
        el[i..i + el[i..].find('"')?].parse().ok()
    };
    svg.split("<circle")
        .skip(1)
        .filter_map(|el| el.find("/>").map(|end| &el[..end]))
        .filter(|el| el.contains(&fill) && attr(el, "r") == Some(MARKER_PX as f64))
        .filter_map(|el| Some((attr(el, "cx")?, attr(el, "cy")?)))
        .collect()
}

/// The text style of `label` at `size` px, or smaller (down to 12 px) until it fits in `width` px.
fn fitting<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    label: &str,
    size: f64,
    width: u32,
) -> TextStyle<'static> {
    let mut size = size;
    while size > 12.0
        && area
            .estimate_text_size(label, &text(size))
            .is_ok_and(|(w, _)| w > width)
    {
        size -= 1.0;
    }
    text(size)
}

/// Size of the category labels, px.
const CATEGORY_FONT: f64 = 14.0;
/// Line height of the category labels, px.
const CATEGORY_LINE_PX: i32 = 17;

impl Drawing for SweepFigure {
    fn stem(&self) -> String {
        self.stem.clone()
    }

    fn size_px(&self) -> (u32, u32) {
        SweepFigure::size_px(self)
    }

    fn draw_on<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult {
        let s = &self.stats;
        let (w, h) = self.size_px();
        let categories = match &s.x {
            XAxis::Categories(c) => Some(c.as_slice()),
            XAxis::Column(_) => None,
        };
        // A named axis goes by its name in the title too; else by its column.
        let y_name = self.y_label.clone().unwrap_or_else(|| s.y.clone());
        let (title, x_desc) = match &s.x {
            XAxis::Column(c) => (
                format!(
                    "{}: {y_name} against {}",
                    self.title,
                    self.x_label.as_deref().unwrap_or(c)
                ),
                self.x_label.clone().unwrap_or_else(|| axis_title(c)),
            ),
            XAxis::Categories(_) => (
                format!("{}: {y_name} per interval", self.title),
                self.x_label
                    .clone()
                    .unwrap_or_else(|| "Interval (mean start)".to_string()),
            ),
        };
        let seeds = match s.seed_range() {
            (_, hi) if hi < 2 => "markers: one seed each (no sd with one seed)".to_string(),
            (lo, hi) if lo == hi => format!("markers: mean over {hi} seeds"),
            (lo, hi) => format!("markers: mean over {lo} to {hi} seeds"),
        };
        let subtitle = match (&s.interval, categories.is_some()) {
            (_, true) => format!("{seeds}; error bars: ± 1 sample sd"),
            (Some(i), false) => format!("interval {i}; {seeds}; shaded band: ± 1 sample sd"),
            (None, false) => format!("{seeds}; shaded band: ± 1 sample sd"),
        };
        let area = root.titled(&title, fitting(root, &title, 24.0, w - 30))?;
        let area = area.titled(&subtitle, fitting(root, &subtitle, 16.0, w - 30))?;
        // Category labels wrapped to their width: how many lines they need sets the label area.
        let style = text(CATEGORY_FONT).pos(Pos::new(HPos::Center, VPos::Top));
        let labels = categories.unwrap_or_default();
        let width = (w - 110) / labels.len().max(1) as u32 - 10;
        let wrapped: Vec<Vec<String>> = labels
            .iter()
            .map(|c| wrap(&area, c, width, &style))
            .collect();
        let lines = wrapped.iter().map(Vec::len).max().unwrap_or(0) as u32;
        let x_label_area_px = if categories.is_some() {
            12 + lines * CATEGORY_LINE_PX as u32 + 34
        } else {
            50
        };
        let labelled: Vec<&SeedSeries> = s.series.iter().filter(|x| x.label.is_some()).collect();
        let has_paper = self.paper.iter().any(|x| x.is_finite());
        // The paper's values count for the range like means without an sd.
        let mut ranged = s.series.clone();
        if has_paper {
            ranged.push(SeedSeries {
                label: None,
                points: self
                    .paper
                    .iter()
                    .enumerate()
                    .map(|(k, v)| crate::seed_stats::SeedPoint {
                        x: k as f64,
                        seeds: 1,
                        stat: stopgo_core::study::MeanSd {
                            mean: *v,
                            sd: f64::NAN,
                        },
                    })
                    .collect(),
            });
        }
        let legend_rows =
            labelled.len() + usize::from(has_paper) + usize::from(has_paper && labelled.is_empty());
        let plot_px = h as f64 - 110.0 - x_label_area_px as f64;
        let (x0, x1) = match categories {
            Some(c) => (-0.5, c.len().max(1) as f64 - 0.5),
            None => x_range(&s.series),
        };
        let (y0, y1) = y_range(&ranged, plot_px, legend_rows);
        let (dx, dy) = (decimals(x1 - x0), decimals(y1 - y0));
        let x_fmt = move |x: &f64| format!("{x:.dx$}");
        let y_fmt = move |y: &f64| format!("{y:.dy$}");
        let y_desc = self.y_label.clone().unwrap_or_else(|| axis_title(&s.y));
        let mut chart = framed_chart(
            &area,
            None,
            (x0, x1),
            (y0, y1),
            &Frame {
                x_desc: &x_desc,
                y_desc: &y_desc,
                x_fmt: Some(&x_fmt),
                y_fmt: Some(&y_fmt),
                x_ticks: categories.is_none(),
                x_label_area_px,
            },
        )?;
        let cap = if categories.is_some() {
            0.1
        } else {
            0.012 * (x1 - x0)
        };
        let color = |k: usize| SERIES_COLORS[k % SERIES_COLORS.len()];
        // Every spread first, so that no band covers another series' line.
        for (k, series) in s.series.iter().enumerate() {
            draw_spread(&mut chart, series, color(k), categories.is_some(), cap)?;
        }
        for (k, series) in s.series.iter().enumerate() {
            draw_means(&mut chart, series, color(k))?;
        }
        if has_paper {
            // The paper's values: black-edged grey diamonds beside each mean.
            let d = PAPER_OFFSET;
            if labelled.is_empty() {
                // Name the simulated markers too, so the legend reads both.
                chart
                    .draw_series(std::iter::empty::<Circle<(f64, f64), u32>>())?
                    .label("simulated: mean ± 1 sd over seeds")
                    .legend(move |(x, y)| {
                        EmptyElement::at((x, y))
                            + PathElement::new(vec![(12, -7), (12, 7)], color(0).stroke_width(2))
                            + Circle::new((12, 0), MARKER_PX - 1, color(0).filled())
                    });
            }
            chart
                .draw_series(
                    self.paper
                        .iter()
                        .enumerate()
                        .filter(|(_, v)| v.is_finite())
                        .map(|(k, v)| {
                            EmptyElement::at((k as f64 + d, *v))
                                + Polygon::new(diamond(), PAPER_GREY.filled())
                                + PathElement::new(diamond(), BLACK.stroke_width(1))
                        }),
                )?
                .label(self.paper_label.clone())
                .legend(|(x, y)| {
                    EmptyElement::at((x + 12, y))
                        + Polygon::new(diamond(), PAPER_GREY.filled())
                        + PathElement::new(diamond(), BLACK.stroke_width(1))
                });
        }
        if !labelled.is_empty() || has_paper {
            draw_legend(&mut chart, 15.0)?;
        }
        let base = area.get_base_pixel();
        for (k, lines) in wrapped.iter().enumerate() {
            let (px, py) = chart.backend_coord(&(k as f64, y0));
            for (j, line) in lines.iter().enumerate() {
                area.draw(&Text::new(
                    line.clone(),
                    (px - base.0, py - base.1 + 10 + j as i32 * CATEGORY_LINE_PX),
                    style.clone(),
                ))?;
            }
        }
        Ok(())
    }
}

/// How far right of its category the paper's marker sits (category widths).
const PAPER_OFFSET: f64 = 0.18;
/// Grey of the paper's markers (the intervals figure's paper bars).
const PAPER_GREY: RGBColor = super::HUMAN_GREY;

/// The corners of the paper's diamond marker, px from its centre (closed).
fn diamond() -> Vec<(i32, i32)> {
    let r = MARKER_PX as i32 + 2;
    vec![(0, -r), (r, 0), (0, r), (-r, 0), (0, -r)]
}

/// One series' spread: a band over neighbours with an sd, else (and always
/// with `bars`) error bars with caps `cap` wide each side.
fn draw_spread<'a, DB: DrawingBackend + 'a>(
    chart: &mut Chart<'a, DB>,
    series: &SeedSeries,
    color: RGBColor,
    bars: bool,
    cap: f64,
) -> DrawResult {
    let p = &series.points;
    let has_sd = |i: usize| p[i].stat.mean.is_finite() && p[i].stat.sd.is_finite();
    let mut i = 0;
    while i < p.len() {
        let run = (i..p.len()).take_while(|&j| has_sd(j)).count();
        if run == 0 {
            i += 1;
            continue;
        }
        let pts = &p[i..i + run];
        i += run;
        if run >= 2 && !bars {
            let mut band: Vec<(f64, f64)> =
                pts.iter().map(|q| (q.x, q.stat.mean + q.stat.sd)).collect();
            band.extend(pts.iter().rev().map(|q| (q.x, q.stat.mean - q.stat.sd)));
            chart.draw_series(std::iter::once(Polygon::new(band, color.mix(0.2).filled())))?;
            continue;
        }
        // Error bars: on a categorical axis, or where a point's neighbours have no sd.
        let style = color.stroke_width(2);
        for q in pts {
            let (lo, hi) = (q.stat.mean - q.stat.sd, q.stat.mean + q.stat.sd);
            chart.draw_series([
                PathElement::new(vec![(q.x, lo), (q.x, hi)], style),
                PathElement::new(vec![(q.x - cap, lo), (q.x + cap, lo)], style),
                PathElement::new(vec![(q.x - cap, hi), (q.x + cap, hi)], style),
            ])?;
        }
    }
    Ok(())
}

/// One series' means: a line through them (broken where there is none) and a marker on each.
fn draw_means<'a, DB: DrawingBackend + 'a>(
    chart: &mut Chart<'a, DB>,
    series: &SeedSeries,
    color: RGBColor,
) -> DrawResult {
    let p = &series.points;
    let xs: Vec<f64> = p.iter().map(|q| q.x).collect();
    let means: Vec<f64> = p.iter().map(|q| q.stat.mean).collect();
    for seg in segments(&xs, &means, 1, |_, _| false) {
        chart.draw_series(LineSeries::new(seg, color.stroke_width(2)))?;
    }
    let markers = chart.draw_series(
        p.iter()
            .filter(|q| q.stat.mean.is_finite())
            .map(|q| Circle::new((q.x, q.stat.mean), MARKER_PX, color.filled())),
    )?;
    if let Some(label) = &series.label {
        markers.label(label.clone()).legend(move |(x, y)| {
            EmptyElement::at((x, y))
                + Rectangle::new([(0, -7), (24, 7)], color.mix(0.2).filled())
                + PathElement::new(vec![(0, 0), (24, 0)], color.stroke_width(2))
                + Circle::new((12, 0), MARKER_PX - 1, color.filled())
        });
    }
    Ok(())
}

/// `DIR/platoon-growth.png` and `.svg`: each model's speed std (mean ± 1 sample sd over
/// seeds) against the position in the platoon, one line per model (`stopgo study
/// platoon-growth`); returns both paths.
pub fn write_platoon_growth_figure(
    title: &str,
    curves: &[stopgo_core::study::platoon_growth::PlatoonGrowthCurve],
    dir: &Path,
) -> Result<[PathBuf; 2]> {
    use crate::seed_stats::SeedPoint;
    crate::folder::create_folder(dir)?;
    let series = curves
        .iter()
        .map(|c| SeedSeries {
            label: Some(c.model.clone()),
            points: c
                .stats
                .iter()
                .enumerate()
                .map(|(i, st)| SeedPoint {
                    x: (i + 1) as f64,
                    seeds: c.seeds.len(),
                    stat: *st,
                })
                .collect(),
        })
        .collect();
    let stats = SeedStats {
        x: XAxis::Column("position in the platoon".into()),
        y: "speed_std_mps".into(),
        interval: None,
        series,
    };
    let mut fig = SweepFigure::of_sweep(title, stats, false);
    fig.stem = "platoon-growth".into();
    fig.write(dir)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::seed_stats::SeedPoint;
    use stopgo_core::study::MeanSd;

    #[test]
    fn units_follow_the_column_suffix() {
        for (column, title) in [
            ("velocity_std_mps", "velocity_std (m/s)"),
            ("noise.sigma_mps2", "noise.sigma (m/s²)"),
            ("fuel_l_per_100km", "fuel (l/100 km)"),
            ("braking_events_per_veh_km", "braking_events (1/(veh·km))"),
            ("throughput_veh_per_h", "throughput (veh/h)"),
            ("onset_s", "onset (s)"),
            ("road.length_m", "road.length (m)"),
            ("vehicles.count", "vehicles.count"),
            ("collisions", "collisions"),
        ] {
            assert_eq!(axis_title(column), title);
        }
    }

    #[test]
    fn tick_decimals_follow_the_step() {
        for (span, d) in [
            (0.7, 1),
            (1.7, 1),
            (0.25, 2),
            (3.0, 1),
            (10.0, 0),
            (120.0, 0),
            (0.012, 3),
        ] {
            assert_eq!(decimals(span), d, "{span}");
        }
    }

    #[test]
    fn file_stems_name_metric_parameter_and_interval() {
        assert_eq!(
            sweep_stem("velocity_std_mps", "human.model.vm_mps", None),
            "sweep-velocity_std_mps-vs-human.model.vm_mps"
        );
        assert_eq!(
            sweep_stem("onset_s", "a/b", Some("Autonomy 7.50m/s#2")),
            "sweep-onset_s-vs-a-b-autonomy-7-50m-s-2"
        );
        assert_eq!(slug("Exp. start"), "exp-start");
        assert_eq!(slug("  "), "interval");
        assert_eq!(study_stem("fuel_l_per_100km"), "study-fuel_l_per_100km");
    }

    fn point(x: f64, mean: f64, sd: f64, seeds: usize) -> SeedPoint {
        SeedPoint {
            x,
            seeds,
            stat: MeanSd { mean, sd },
        }
    }

    fn two_groups() -> SeedStats {
        SeedStats {
            x: XAxis::Column("human.model.vm_mps".into()),
            y: "velocity_std_mps".into(),
            interval: Some("Exp. start".into()),
            series: vec![
                SeedSeries {
                    label: Some("noise.sigma_mps2 = 0.1".into()),
                    points: vec![
                        point(9.0, 1.0, 0.2, 3),
                        point(9.5, 1.5, 0.3, 3),
                        point(10.0, 2.0, 0.2, 3),
                    ],
                },
                SeedSeries {
                    label: Some("noise.sigma_mps2 = 0.3".into()),
                    points: vec![
                        point(9.0, 3.0, 0.4, 3),
                        point(9.5, 2.5, f64::NAN, 1),
                        point(10.0, 2.0, 0.4, 3),
                    ],
                },
            ],
        }
    }

    fn markers(svg: &str, k: usize) -> Vec<(f64, f64)> {
        let c = SERIES_COLORS[k];
        svg_markers(svg, [c.0, c.1, c.2])
    }

    #[test]
    fn the_svg_shows_axis_titles_legend_and_one_marker_per_mean() {
        let fig = SweepFigure::of_sweep("s", two_groups(), true);
        assert_eq!(
            fig.stem,
            "sweep-velocity_std_mps-vs-human.model.vm_mps-exp-start"
        );
        let svg = fig.render_svg().unwrap();
        for t in [
            ">human.model.vm (m/s)</text>",
            ">velocity_std (m/s)</text>",
            ">noise.sigma_mps2 = 0.1</text>",
            ">noise.sigma_mps2 = 0.3</text>",
            ">s: velocity_std_mps against human.model.vm_mps</text>",
            ">interval Exp. start; markers: mean over 1 to 3 seeds; shaded band: ± 1 sample sd</text>",
        ] {
            assert!(svg.contains(t), "{t} not in the SVG");
        }
        // Markers: three per series, each where its (x, mean) maps on linear axes
        // shared by both series (x to the right, y up).
        let data = two_groups();
        let mut placed: Vec<((f64, f64), (f64, f64))> = Vec::new();
        for (k, series) in data.series.iter().enumerate() {
            let marks = markers(&svg, k);
            assert_eq!(marks.len(), 3, "{marks:?}");
            for (p, m) in series.points.iter().zip(marks) {
                placed.push(((p.x, p.stat.mean), m));
            }
        }
        let ((x0, y0), (cx0, cy0)) = placed[0];
        let ((x1, _), (cx1, _)) = placed[2];
        let ((_, y1), (_, cy1)) = placed[3];
        let (sx, sy) = ((cx1 - cx0) / (x1 - x0), (cy1 - cy0) / (y1 - y0));
        assert!(sx > 0.0 && sy < 0.0, "x to the right, y up: {sx} {sy}");
        for ((x, y), (cx, cy)) in &placed {
            assert!((cx0 + sx * (x - x0) - cx).abs() <= 1.0, "{placed:?}");
            assert!((cy0 + sy * (y - y0) - cy).abs() <= 1.0, "{placed:?}");
        }
        // The bands: one filled polygon per series with an sd at two neighbours or more.
        assert_eq!(
            svg.matches("<polygon").count(),
            1,
            "one band: the second series is cut"
        );
    }

    #[test]
    fn named_axes_replace_the_column_titles() {
        let fig = SweepFigure::of_sweep("s", two_groups(), true)
            .with_labels(Some("AV share (%)"), Some("Velocity std (m/s)"));
        // The file keeps its column-named stem.
        assert_eq!(
            fig.stem,
            "sweep-velocity_std_mps-vs-human.model.vm_mps-exp-start"
        );
        let svg = fig.render_svg().unwrap();
        for t in [
            ">AV share (%)</text>",
            ">Velocity std (m/s)</text>",
            ">s: Velocity std (m/s) against AV share (%)</text>",
        ] {
            assert!(svg.contains(t), "{t} not in the SVG");
        }
        for t in [">human.model.vm (m/s)</text>", ">velocity_std (m/s)</text>"] {
            assert!(!svg.contains(t), "{t} still in the SVG");
        }
        // Only one named: the other keeps its column's title.
        let svg = SweepFigure::of_sweep("s", two_groups(), true)
            .with_labels(None, Some("Std"))
            .render_svg()
            .unwrap();
        assert!(svg.contains(">human.model.vm (m/s)</text>") && svg.contains(">Std</text>"));
    }

    #[test]
    fn bitmaps_have_the_size_and_the_series_colours() {
        let fig = SweepFigure::of_sweep("s", two_groups(), false);
        let img = fig.render_bitmap().unwrap();
        assert_eq!((img.width, img.height), SWEEP_SIZE_PX);
        let count = |c: RGBColor| {
            img.pixels
                .chunks(3)
                .filter(|p| p[0] == c.0 && p[1] == c.1 && p[2] == c.2)
                .count()
        };
        assert!(count(SERIES_COLORS[0]) > 300 && count(SERIES_COLORS[1]) > 300);
        // The band: the blue mixed 20 % into white.
        let band = |v: u8| (255.0 - 0.2 * (255.0 - v as f64)).round() as i32;
        let c = SERIES_COLORS[0];
        let tinted = img
            .pixels
            .chunks(3)
            .filter(|p| {
                (p[0] as i32 - band(c.0)).abs() <= 2
                    && (p[1] as i32 - band(c.1)).abs() <= 2
                    && (p[2] as i32 - band(c.2)).abs() <= 2
            })
            .count();
        assert!(tinted > 2000, "the band is missing: {tinted} pixels");
    }

    #[test]
    fn study_figures_label_every_interval_under_the_axis() {
        let stats = SeedStats {
            x: XAxis::Categories(vec![
                "Exp. start (0 s)".into(),
                "Waves start (43 s)".into(),
                "Autonomy 7.50m/s (292 s)".into(),
            ]),
            y: "fuel_l_per_100km".into(),
            interval: None,
            series: vec![SeedSeries {
                label: None,
                points: vec![
                    point(0.0, 18.0, 0.5, 3),
                    point(1.0, 23.0, 0.2, 3),
                    point(2.0, 12.0, 0.4, 3),
                ],
            }],
        };
        let fig = SweepFigure::of_study("experiment-a", stats);
        assert_eq!(fig.stem, "study-fuel_l_per_100km");
        let svg = fig.render_svg().unwrap();
        for t in [
            ">fuel (l/100 km)</text>",
            ">Interval (mean start)</text>",
            ">experiment-a: fuel_l_per_100km per interval</text>",
            "Waves start",
            "Autonomy 7.50m/s",
            "(292 s)",
        ] {
            assert!(svg.contains(t), "{t} not in the SVG");
        }
        assert_eq!(svg.matches("<polygon").count(), 0, "error bars, no band");
        assert_eq!(markers(&svg, 0).len(), 3);
        let img = fig.render_bitmap().unwrap();
        assert_eq!((img.width, img.height), STUDY_SIZE_PX);
    }
}
