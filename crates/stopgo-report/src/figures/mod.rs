//! The paper's figures as PNG and SVG, drawn with plotters from a [`Panel`]
//! and its [`Analysis`]: every figure is one module with one `draw` function
//! generic over the drawing backend, so the PNG and the SVG are the same drawing.
//! [`sweep`] draws a metric's mean ± sd over seeds from a sweep file or a
//! seed study instead ([`crate::seed_stats`]), through the same frame and files.

use crate::{font, ReportError, Result};
use plotters::coord::types::RangedCoordf64;
use plotters::coord::Shift;
use plotters::prelude::*;
use std::io::Write;
use std::path::{Path, PathBuf};
use stopgo_core::controllers::FollowerStopperParams;
use stopgo_core::metrics::Analysis;
use stopgo_core::panel::Panel;
use stopgo_core::paper::PaperRow;
use stopgo_core::trajectory::Role;

mod intervals;
mod regions;
mod std_dev;
pub mod sweep;
mod trajectories;
mod velocity;

/// Which figure.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum FigureKind {
    /// Space-time diagram, position on the ring over time (figures 4a, 5a, 6a).
    Trajectories,
    /// Every vehicle's velocity, with interval mean and mean +- std (figures 4b, 5b, 6b).
    Velocity,
    /// The instantaneous velocity std with the wave threshold and the onset (figure 7).
    Std,
    /// FollowerStopper's regions in the gap / velocity-difference plane (figure 3).
    Regions,
    /// Velocity std, fuel, braking and throughput per interval, beside the paper's.
    Intervals,
}

impl FigureKind {
    /// All figures, in the paper's order.
    pub const ALL: [FigureKind; 5] = [
        FigureKind::Regions,
        FigureKind::Trajectories,
        FigureKind::Velocity,
        FigureKind::Std,
        FigureKind::Intervals,
    ];

    /// The figure's file stem.
    pub fn name(&self) -> &'static str {
        match self {
            FigureKind::Trajectories => "trajectories",
            FigureKind::Velocity => "velocity",
            FigureKind::Std => "std",
            FigureKind::Regions => "regions",
            FigureKind::Intervals => "intervals",
        }
    }

    /// Parses a file stem.
    pub fn parse(s: &str) -> Option<FigureKind> {
        Self::ALL.into_iter().find(|k| k.name() == s)
    }

    /// A one-line caption.
    pub fn caption(&self) -> &'static str {
        match self {
            FigureKind::Trajectories => "Position on the ring over time; the AV in red (paper figures 4a, 5a, 6a).",
            FigureKind::Velocity => "Velocities, the AV in red; per interval the mean (black dashed) and mean +- one std (blue dashed) (figures 4b, 5b, 6b).",
            FigureKind::Std => "Instantaneous velocity standard deviation, the 2.5 m/s wave threshold and the onset (figure 7).",
            FigureKind::Regions => "FollowerStopper's regions, computed by the controller itself (figure 3).",
            FigureKind::Intervals => "Metrics per interval, simulated beside the paper's where it has them (Tables 2-4).",
        }
    }

    /// Size in pixels (width, height).
    pub fn size_px(&self) -> (u32, u32) {
        match self {
            FigureKind::Regions => (1000, 750),
            FigureKind::Intervals => (1200, 1200),
            _ => (1200, 600),
        }
    }

    /// Whether the figure needs a trajectory (all but the regions).
    pub fn needs_trajectory(&self) -> bool {
        !matches!(self, FigureKind::Regions)
    }
}

/// One figure or all of them, as `stopgo plot --kind` names them; or the
/// sweep figure, drawn from a sweep file rather than a trajectory, and not
/// part of `all` ([`sweep`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub enum FigureSelection {
    /// One figure.
    One(FigureKind),
    /// Every figure, in the paper's order ([`FigureKind::ALL`]).
    #[default]
    All,
    /// A metric against a swept parameter, from a sweep file ([`sweep::SweepFigure`]).
    Sweep,
}

impl FigureSelection {
    /// The names [`FigureSelection::from_str`](std::str::FromStr) accepts:
    /// each figure's name, in the order of [`FigureKind`]'s variants, then
    /// `all`, then `sweep`.
    pub const NAMES: [&'static str; 7] = [
        "trajectories",
        "velocity",
        "std",
        "regions",
        "intervals",
        "all",
        "sweep",
    ];

    /// The figures of a trajectory selected (none for [`FigureSelection::Sweep`]).
    pub fn kinds(&self) -> Vec<FigureKind> {
        match self {
            FigureSelection::One(k) => vec![*k],
            FigureSelection::All => FigureKind::ALL.to_vec(),
            FigureSelection::Sweep => vec![],
        }
    }

    /// The name: the figure's, `all` or `sweep`.
    pub fn name(&self) -> &'static str {
        match self {
            FigureSelection::One(k) => k.name(),
            FigureSelection::All => "all",
            FigureSelection::Sweep => "sweep",
        }
    }
}

impl std::str::FromStr for FigureSelection {
    type Err = ReportError;

    fn from_str(s: &str) -> Result<Self> {
        match s {
            "all" => return Ok(FigureSelection::All),
            "sweep" => return Ok(FigureSelection::Sweep),
            _ => {}
        }
        FigureKind::parse(s)
            .map(FigureSelection::One)
            .ok_or_else(|| {
                ReportError::Invalid(format!(
                    "unknown figure `{s}` (known: {})",
                    Self::NAMES.join(", ")
                ))
            })
    }
}

impl std::fmt::Display for FigureSelection {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// What the figures are drawn from.
#[derive(Debug, Clone)]
pub struct FigureInput<'a> {
    /// Title prefix, e.g. the scenario or file name.
    pub title: String,
    /// The aligned trajectory (None: only the regions figure can be drawn).
    pub panel: Option<&'a Panel>,
    /// Its analysis over the intervals.
    pub analysis: Option<&'a Analysis>,
    /// Wave threshold on the instantaneous std, m/s.
    pub wave_threshold_mps: f64,
    /// The paper's rows for this experiment (empty for other runs).
    pub paper: Vec<PaperRow>,
    /// The paper experiment's letter, for labels.
    pub paper_experiment: Option<String>,
    /// FollowerStopper's parameters for the regions figure.
    pub follower_stopper: FollowerStopperParams,
    /// The desired velocity U the regions figure shades the command for, m/s.
    pub regions_u_mps: f64,
}

impl<'a> FigureInput<'a> {
    /// Input for the regions figure alone.
    pub fn regions_only(params: FollowerStopperParams, u_mps: f64) -> Self {
        FigureInput {
            title: "FollowerStopper".into(),
            panel: None,
            analysis: None,
            wave_threshold_mps: stopgo_core::metrics::WAVE_THRESHOLD_MPS,
            paper: vec![],
            paper_experiment: None,
            follower_stopper: params,
            regions_u_mps: u_mps,
        }
    }

    pub(crate) fn panel_and_analysis(&self, kind: FigureKind) -> Result<(&'a Panel, &'a Analysis)> {
        match (self.panel, self.analysis) {
            (Some(p), Some(a)) => Ok((p, a)),
            _ => Err(ReportError::Invalid(format!(
                "figure `{}` needs a trajectory",
                kind.name()
            ))),
        }
    }
}

/// An RGB image in memory: `width * height * 3` bytes, row by row.
#[derive(Debug, Clone, PartialEq)]
pub struct RgbImage {
    /// Width in pixels.
    pub width: u32,
    /// Height in pixels.
    pub height: u32,
    /// Pixels, RGB.
    pub pixels: Vec<u8>,
}

impl RgbImage {
    /// Encodes as PNG.
    pub fn to_png(&self) -> Result<Vec<u8>> {
        let mut out = Vec::new();
        image::codecs::png::PngEncoder::new(&mut out)
            .write_image(
                &self.pixels,
                self.width,
                self.height,
                image::ColorType::Rgb8,
            )
            .map_err(|e| ReportError::Invalid(format!("PNG encoding: {e}")))?;
        Ok(out)
    }
}

use image::ImageEncoder;

/// Something drawn as a figure: its file stem, its size and its drawing,
/// generic over the backend, so that the PNG and the SVG are the same drawing.
pub(crate) trait Drawing {
    /// The file stem, also the figure's name in errors.
    fn stem(&self) -> String;
    /// Size in pixels (width, height).
    fn size_px(&self) -> (u32, u32);
    /// Draws onto a white root.
    fn draw_on<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult;
}

/// A figure of a run or recording.
struct RunFigure<'i, 'a> {
    kind: FigureKind,
    input: &'i FigureInput<'a>,
}

impl Drawing for RunFigure<'_, '_> {
    fn stem(&self) -> String {
        self.kind.name().into()
    }
    fn size_px(&self) -> (u32, u32) {
        self.kind.size_px()
    }
    fn draw_on<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult {
        let input = self.input;
        match self.kind {
            FigureKind::Trajectories => trajectories::draw(root, input),
            FigureKind::Velocity => velocity::draw(root, input),
            FigureKind::Std => std_dev::draw(root, input),
            FigureKind::Regions => regions::draw(root, input),
            FigureKind::Intervals => intervals::draw(root, input),
        }
    }
}

/// Draws a figure into a bitmap.
pub fn render_bitmap(kind: FigureKind, input: &FigureInput) -> Result<RgbImage> {
    bitmap_of(&RunFigure { kind, input })
}

/// Draws a figure as an SVG document; its text is the shipped font's outlines, so it needs no font.
pub fn render_svg(kind: FigureKind, input: &FigureInput) -> Result<String> {
    svg_of(&RunFigure { kind, input })
}

/// Writes `DIR/NAME.png` and `DIR/NAME.svg`; returns both paths.
pub fn write_figure(kind: FigureKind, input: &FigureInput, dir: &Path) -> Result<[PathBuf; 2]> {
    write_drawing(&RunFigure { kind, input }, dir)
}

/// Draws `d` into a bitmap.
pub(crate) fn bitmap_of(d: &impl Drawing) -> Result<RgbImage> {
    font::ensure_registered();
    let (w, h) = d.size_px();
    let mut pixels = vec![255u8; (w * h * 3) as usize];
    {
        let root = font::TextFix {
            inner: BitMapBackend::with_buffer(&mut pixels, (w, h)),
            mode: font::TextMode::Raster,
        }
        .into_drawing_area();
        draw(d, &root)?;
        root.present().map_err(|e| fig_err(d, e))?;
    }
    Ok(RgbImage {
        width: w,
        height: h,
        pixels,
    })
}

/// Draws `d` as an SVG document with its text as the shipped font's outlines.
pub(crate) fn svg_of(d: &impl Drawing) -> Result<String> {
    font::ensure_registered();
    let mut svg = String::new();
    let text = std::cell::RefCell::new(Vec::new());
    {
        let root = font::TextFix {
            inner: SVGBackend::with_string(&mut svg, d.size_px()),
            mode: font::TextMode::Paths(&text),
        }
        .into_drawing_area();
        draw(d, &root)?;
        root.present().map_err(|e| fig_err(d, e))?;
    }
    // Text outlines go last, on top of the drawing.
    let end = svg
        .rfind("</svg>")
        .ok_or_else(|| fig_err(d, "SVG without an end tag"))?;
    let mut paths = text.into_inner().join("\n");
    paths.push('\n');
    svg.insert_str(end, &paths);
    Ok(svg)
}

/// Writes `DIR/STEM.png` and `DIR/STEM.svg` of `d`; returns both paths.
pub(crate) fn write_drawing(d: &impl Drawing, dir: &Path) -> Result<[PathBuf; 2]> {
    let png = bitmap_of(d)?.to_png()?;
    let svg = svg_of(d)?;
    let p_png = dir.join(format!("{}.png", d.stem()));
    let p_svg = dir.join(format!("{}.svg", d.stem()));
    stopgo_io::write_atomically(&p_png, |w| w.write_all(&png))?;
    stopgo_io::write_atomically(&p_svg, |w| w.write_all(svg.as_bytes()))?;
    Ok([p_png, p_svg])
}

fn draw<DB: DrawingBackend>(d: &impl Drawing, root: &DrawingArea<DB, Shift>) -> Result<()> {
    root.fill(&WHITE).map_err(|e| fig_err(d, e))?;
    d.draw_on(root).map_err(|e| match e {
        Failure::Report(r) => r,
        Failure::Draw(m) => ReportError::Figure {
            figure: d.stem(),
            message: m,
        },
    })
}

/// What a figure's `draw` can fail with.
pub(crate) enum Failure {
    Report(ReportError),
    Draw(String),
}

impl From<ReportError> for Failure {
    fn from(e: ReportError) -> Self {
        Failure::Report(e)
    }
}

impl<E: std::error::Error + Send + Sync> From<DrawingAreaErrorKind<E>> for Failure {
    fn from(e: DrawingAreaErrorKind<E>) -> Self {
        Failure::Draw(e.to_string())
    }
}

pub(crate) type DrawResult = std::result::Result<(), Failure>;

fn fig_err<E: std::fmt::Display>(d: &impl Drawing, e: E) -> ReportError {
    ReportError::Figure {
        figure: d.stem(),
        message: e.to_string(),
    }
}

/// Grey of the human-driven vehicles.
pub(crate) const HUMAN_GREY: RGBColor = RGBColor(165, 165, 165);
/// Red of the AV.
pub(crate) const AV_RED: RGBColor = RGBColor(220, 0, 0);
/// Blue of the std bands and simulated bars.
pub(crate) const BAND_BLUE: RGBColor = RGBColor(30, 80, 220);
/// Green of the wave onset.
pub(crate) const ONSET_GREEN: RGBColor = RGBColor(0, 130, 60);
/// Colours of series told apart by colour alone, in order (then again from
/// the first): the figures' blue, red and green, then orange, purple, brown,
/// teal and black.
pub(crate) const SERIES_COLORS: [RGBColor; 8] = [
    BAND_BLUE,
    AV_RED,
    ONSET_GREEN,
    RGBColor(230, 130, 0),
    RGBColor(130, 50, 170),
    RGBColor(140, 85, 40),
    RGBColor(0, 150, 160),
    BLACK,
];

/// Text style in the shipped font.
pub(crate) fn text(size: f64) -> TextStyle<'static> {
    (font::FAMILY, size).into_font().color(&BLACK)
}

/// A chart with the data's coordinates in f64 on both axes.
pub(crate) type Chart<'a, DB> = ChartContext<'a, DB, Cartesian2d<RangedCoordf64, RangedCoordf64>>;

/// The frame of a chart: axis titles with units, tick labels, room for them.
pub(crate) struct Frame<'f> {
    /// The x axis title.
    pub x_desc: &'f str,
    /// The y axis title.
    pub y_desc: &'f str,
    /// Tick labels of x (None: plotters' own).
    pub x_fmt: Option<&'f dyn Fn(&f64) -> String>,
    /// Tick labels of y (None: plotters' own).
    pub y_fmt: Option<&'f dyn Fn(&f64) -> String>,
    /// Whether x has ticks and labels of its own (false: the caller labels it, a categorical axis).
    pub x_ticks: bool,
    /// Height of the area under the plot for the x tick labels and title, px.
    pub x_label_area_px: u32,
}

/// A chart over `x` and `y` with the figures' common frame: title (where
/// given), axis titles, tick labels, no minor grid.
pub(crate) fn framed_chart<'a, DB: DrawingBackend>(
    root: &'a DrawingArea<DB, Shift>,
    title: Option<String>,
    (x0, x1): (f64, f64),
    (y0, y1): (f64, f64),
    frame: &Frame,
) -> std::result::Result<Chart<'a, DB>, Failure> {
    let mut builder = ChartBuilder::on(root);
    if let Some(title) = title {
        builder.caption(title, text(24.0));
    }
    let mut chart = builder
        .margin(15)
        .x_label_area_size(frame.x_label_area_px)
        .y_label_area_size(70)
        .build_cartesian_2d(x0..x1, y0..y1)?;
    let mut mesh = chart.configure_mesh();
    mesh.x_desc(frame.x_desc)
        .y_desc(frame.y_desc)
        .axis_desc_style(text(18.0))
        .label_style(text(15.0))
        .light_line_style(WHITE.mix(0.0));
    if let Some(f) = frame.x_fmt {
        mesh.x_label_formatter(f);
    }
    if let Some(f) = frame.y_fmt {
        mesh.y_label_formatter(f);
    }
    if !frame.x_ticks {
        mesh.disable_x_mesh().x_labels(0);
    }
    mesh.draw()?;
    Ok(chart)
}

/// A chart over time (x, s) from 0 to `y_max` with the figures' common frame:
/// title, axis labels with units, tick labels with `y_digits` decimals.
pub(crate) fn time_chart<'a, DB: DrawingBackend>(
    root: &'a DrawingArea<DB, Shift>,
    title: String,
    t: (f64, f64),
    y_max: f64,
    y_desc: &str,
    y_digits: usize,
) -> std::result::Result<Chart<'a, DB>, Failure> {
    let y_fmt = |y: &f64| format!("{y:.y_digits$}");
    framed_chart(
        root,
        Some(title),
        t,
        (0.0, y_max),
        &Frame {
            x_desc: "Time (s)",
            y_desc,
            x_fmt: Some(&|x| format!("{x:.0}")),
            y_fmt: Some(&y_fmt),
            x_ticks: true,
            x_label_area_px: 50,
        },
    )
}

/// The series labels in a framed box at the upper right.
pub(crate) fn draw_legend<'a, DB: DrawingBackend + 'a>(
    chart: &mut Chart<'a, DB>,
    size: f64,
) -> DrawResult {
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .label_font(text(size))
        .position(SeriesLabelPosition::UpperRight)
        .draw()?;
    Ok(())
}

/// Text style in the shipped font, placed on its anchor by `h` and `v`.
pub(crate) fn anchored(
    size: f64,
    h: plotters::style::text_anchor::HPos,
    v: plotters::style::text_anchor::VPos,
) -> TextStyle<'static> {
    text(size).pos(plotters::style::text_anchor::Pos::new(h, v))
}

/// Sample stride that keeps about `target` points per series.
pub(crate) fn stride(n: usize, target: usize) -> usize {
    n.div_ceil(target.max(1)).max(1)
}

/// Vehicle indices with the AVs last, so they are drawn on top.
pub(crate) fn draw_order(p: &Panel) -> Vec<usize> {
    let mut idx: Vec<usize> = (0..p.n_vehicles()).collect();
    idx.sort_by_key(|&i| p.roles[i] == Role::Av);
    idx
}

/// Time range of a panel.
pub(crate) fn time_range(p: &Panel) -> (f64, f64) {
    let t0 = p.times_s.first().copied().unwrap_or(0.0);
    let t1 = p.times_s.last().copied().unwrap_or(1.0);
    (t0, if t1 > t0 { t1 } else { t0 + 1.0 })
}

/// Largest finite value, or `default`.
pub(crate) fn finite_max<'x>(xs: impl Iterator<Item = &'x f64>, default: f64) -> f64 {
    let m = xs
        .copied()
        .filter(|x| x.is_finite())
        .fold(f64::NEG_INFINITY, f64::max);
    if m.is_finite() {
        m
    } else {
        default
    }
}

/// Splits one vehicle's (time, value) series into runs of finite points,
/// also breaking where `wrap` says two neighbours must not be joined.
pub(crate) fn segments(
    t: &[f64],
    y: &[f64],
    step: usize,
    wrap: impl Fn(f64, f64) -> bool,
) -> Vec<Vec<(f64, f64)>> {
    let mut out: Vec<Vec<(f64, f64)>> = Vec::new();
    let mut cur: Vec<(f64, f64)> = Vec::new();
    let mut prev = f64::NAN;
    let mut j = 0;
    while j < y.len() {
        let v = y[j];
        if !v.is_finite() || (prev.is_finite() && wrap(prev, v)) {
            if cur.len() > 1 {
                out.push(std::mem::take(&mut cur));
            } else {
                cur.clear();
            }
        }
        if v.is_finite() {
            cur.push((t[j], v));
        }
        prev = v;
        j += step;
    }
    if cur.len() > 1 {
        out.push(cur);
    }
    out
}

/// FollowerStopper's parameters and first set point in a scenario: those of
/// its first FollowerStopper event (or trained human, who runs the same law),
/// else the paper's defaults.
pub fn follower_stopper_of(sc: &stopgo_core::Scenario) -> (FollowerStopperParams, Option<f64>) {
    use stopgo_core::controllers::ControllerSpec;
    let params = sc.events.iter().find_map(|e| match e.controller {
        Some(ControllerSpec::FollowerStopper(p)) => Some(p),
        Some(ControllerSpec::TrainedHuman(p)) => Some(p.regions),
        _ => None,
    });
    let u = sc.events.iter().find_map(|e| e.set_point_mps());
    (params.unwrap_or_default(), u)
}

/// Set point the regions figure uses when none is given, m/s.
pub const DEFAULT_REGIONS_U_MPS: f64 = 7.0;

impl<'a> FigureInput<'a> {
    /// Input for every figure of a run or recording; `scenario` (where known)
    /// gives the paper experiment and FollowerStopper's parameters.
    pub fn for_run(
        title: &str,
        panel: &'a Panel,
        analysis: &'a Analysis,
        scenario: Option<&stopgo_core::Scenario>,
        wave_threshold_mps: f64,
    ) -> Self {
        let exp = scenario.and_then(|s| s.paper_experiment.clone());
        let (fs, u) = scenario.map(follower_stopper_of).unwrap_or_default();
        FigureInput {
            title: title.to_string(),
            panel: Some(panel),
            analysis: Some(analysis),
            wave_threshold_mps,
            paper: exp
                .as_deref()
                .map(stopgo_core::paper::table)
                .unwrap_or_default(),
            paper_experiment: exp,
            follower_stopper: fs,
            regions_u_mps: u.unwrap_or(DEFAULT_REGIONS_U_MPS),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn segments_break_at_nan_and_wraps() {
        let t = [0.0, 1.0, 2.0, 3.0, 4.0, 5.0, 6.0];
        let y = [250.0, 255.0, 2.0, 5.0, f64::NAN, 9.0, 10.0];
        let s = segments(&t, &y, 1, |a, b| b < a - 130.0);
        assert_eq!(s.len(), 3);
        assert_eq!(s[0], vec![(0.0, 250.0), (1.0, 255.0)]);
        assert_eq!(s[1], vec![(2.0, 2.0), (3.0, 5.0)]);
        assert_eq!(s[2], vec![(5.0, 9.0), (6.0, 10.0)]);
    }

    #[test]
    fn stride_keeps_at_most_the_target() {
        assert_eq!(stride(10, 100), 1);
        assert_eq!(stride(17010, 4000), 5);
        assert!(17010 / stride(17010, 4000) <= 4000);
    }

    #[test]
    fn figures_that_need_a_trajectory_refuse_without_one() {
        let input = FigureInput::regions_only(FollowerStopperParams::default(), 7.0);
        for k in FigureKind::ALL {
            let r = render_bitmap(k, &input);
            assert_eq!(r.is_ok(), !k.needs_trajectory(), "{}", k.name());
        }
        let svg = render_svg(FigureKind::Regions, &input).unwrap();
        assert!(svg.contains("FollowerStopper regions"));
    }

    #[test]
    fn kinds_round_trip_their_names() {
        for k in FigureKind::ALL {
            assert_eq!(FigureKind::parse(k.name()), Some(k));
        }
    }

    #[test]
    fn selections_parse_every_listed_name() {
        for n in FigureSelection::NAMES {
            let sel: FigureSelection = n.parse().unwrap();
            assert_eq!(sel.name(), n);
            assert_eq!(sel.to_string(), n);
        }
        assert_eq!(
            "all".parse::<FigureSelection>().unwrap().kinds(),
            FigureKind::ALL.to_vec()
        );
        assert_eq!(
            "std".parse::<FigureSelection>().unwrap().kinds(),
            vec![FigureKind::Std]
        );
        assert!("sweep"
            .parse::<FigureSelection>()
            .unwrap()
            .kinds()
            .is_empty());
        // Every figure is listed once, besides `all` and `sweep`.
        assert_eq!(FigureSelection::NAMES.len(), FigureKind::ALL.len() + 2);
        let e = "bogus".parse::<FigureSelection>().unwrap_err().to_string();
        assert!(e.contains("bogus") && e.contains("regions"), "{e}");
    }
}
