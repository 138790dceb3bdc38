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
use stopgo_core::analysis::metrics::Analysis;
use stopgo_core::analysis::panel::Panel;
use stopgo_core::analysis::paper::PaperRow;
use stopgo_core::control::laws::{ControllerSpec, FollowerStopperParams, PiSaturationParams};
use stopgo_core::vehicle::Role;

mod av_control;
mod fuel_braking;
pub mod fundamental;
mod intervals;
pub use av_control::{av_series, AvSeries};
mod pi;
mod regions;
pub use regions::av_regions_path;
pub(crate) use regions::go_color as speed_color;
mod spacetime;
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
    /// PI with saturation's target velocity against the gap, with g_l and g_u (section 3.2).
    Pi,
    /// Space-time diagram coloured by speed, the control intervals marked.
    Spacetime,
    /// Fuel rate and braking events over time.
    FuelBraking,
    /// The AV's commanded velocity, set point and velocity over time, and its gap.
    AvControl,
}

impl FigureKind {
    /// All figures, in the paper's order (each controller's own figure first).
    pub const ALL: [FigureKind; 9] = [
        FigureKind::Regions,
        FigureKind::Pi,
        FigureKind::AvControl,
        FigureKind::Trajectories,
        FigureKind::Spacetime,
        FigureKind::Velocity,
        FigureKind::Std,
        FigureKind::FuelBraking,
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
            FigureKind::Pi => "pi",
            FigureKind::Spacetime => "spacetime",
            FigureKind::FuelBraking => "fuel-braking",
            FigureKind::AvControl => "av-control",
        }
    }

    /// Parses a file stem.
    pub fn parse(s: &str) -> Option<FigureKind> {
        Self::ALL.into_iter().find(|k| k.name() == s)
    }

    /// A one-line caption.
    pub fn caption(&self) -> &'static str {
        match self {
            FigureKind::Trajectories => "Position on the ring over time; the AV in blue, interval starts purple dashed (paper figures 4a, 5a, 6a).",
            FigureKind::Velocity => "Velocities, the AV in blue; per interval the mean (black dashed) and mean +- one std (orange dashed); interval starts purple dashed (figures 4b, 5b, 6b).",
            FigureKind::Std => "Instantaneous velocity standard deviation, the 2.5 m/s wave threshold and the onset (figure 7).",
            FigureKind::Regions => "FollowerStopper's regions, computed by the controller itself (figure 3).",
            FigureKind::Intervals => "Metrics per interval, simulated beside the paper's where it has them, each labelled with both spans (Tables 2-4).",
            FigureKind::Pi => "PI with saturation's target velocity against the gap, between g_l and g_u (section 3.2, equation 3).",
            FigureKind::Spacetime => "Space-time diagram coloured by speed; the control intervals marked.",
            FigureKind::AvControl => "The AV's velocity, its controller's commanded velocity v_cmd and set point U (the trajectory's columns), and its gap.",
            FigureKind::FuelBraking => "Mean fuel rate over vehicles and the AV's; every braking event (deceleration peak above tau) in its vehicle's row.",
        }
    }

    /// Size in pixels (width, height).
    pub fn size_px(&self) -> (u32, u32) {
        match self {
            FigureKind::Regions => (1000, 750),
            FigureKind::Intervals => (1200, 1300),
            FigureKind::FuelBraking => (1200, 800),
            FigureKind::AvControl => (1200, 750),
            _ => (1200, 600),
        }
    }

    /// Whether the figure needs a trajectory (all but the controllers' own).
    pub fn needs_trajectory(&self) -> bool {
        !matches!(self, FigureKind::Regions | FigureKind::Pi)
    }

    /// Whether the figure belongs to the figures of `input` (`plot --kind all`,
    /// a report): a controller's own figure only where the run's AV runs that
    /// controller (FollowerStopper's regions also for a recording with an AV
    /// and no scenario, whose controller is unknown); the others where there
    /// is a trajectory.
    pub fn applies(&self, input: &FigureInput) -> bool {
        match self {
            FigureKind::Regions => match input.av_controller {
                AvController::FollowerStopper => true,
                AvController::Unknown => input.panel.is_none_or(|p| p.roles.contains(&Role::Av)),
                _ => false,
            },
            FigureKind::Pi => matches!(input.av_controller, AvController::PiSaturation(_)),
            FigureKind::AvControl => input.panel.is_some() && input.av_series.is_some(),
            _ => input.panel.is_some(),
        }
    }
}

/// The controller a run's AV runs, as far as the figures know it.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub enum AvController {
    /// No AV controller (an all-human run).
    None,
    /// FollowerStopper (or a trained human executing it, Experiment B).
    FollowerStopper,
    /// PI with saturation, with its parameters.
    PiSaturation(PiSaturationParams),
    /// Not known (a recording without a scenario).
    #[default]
    Unknown,
}

impl AvController {
    /// The controller of a scenario's first controller event (none without one).
    pub fn of_scenario(sc: &stopgo_core::Scenario) -> AvController {
        sc.events
            .iter()
            .find_map(|e| match e.controller {
                Some(ControllerSpec::FollowerStopper(_))
                | Some(ControllerSpec::TrainedHuman(_)) => Some(AvController::FollowerStopper),
                Some(ControllerSpec::PiSaturation(p)) => Some(AvController::PiSaturation(p)),
                _ => None,
            })
            .unwrap_or(AvController::None)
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
    /// Flow against density from a detector file ([`fundamental::FundamentalFigure`]).
    Fundamental,
}

impl FigureSelection {
    /// The names [`FigureSelection::from_str`](std::str::FromStr) accepts:
    /// each figure's name, in the order of [`FigureKind`]'s variants, then
    /// `all`, then `sweep`, then `fundamental`.
    pub const NAMES: [&'static str; 12] = [
        "trajectories",
        "velocity",
        "std",
        "regions",
        "intervals",
        "pi",
        "spacetime",
        "fuel-braking",
        "av-control",
        "all",
        "sweep",
        "fundamental",
    ];

    /// The figures of a trajectory selected (none for [`FigureSelection::Sweep`]).
    pub fn kinds(&self) -> Vec<FigureKind> {
        match self {
            FigureSelection::One(k) => vec![*k],
            FigureSelection::All => FigureKind::ALL.to_vec(),
            FigureSelection::Sweep | FigureSelection::Fundamental => vec![],
        }
    }

    /// The name: the figure's, `all` or `sweep`.
    pub fn name(&self) -> &'static str {
        match self {
            FigureSelection::One(k) => k.name(),
            FigureSelection::All => "all",
            FigureSelection::Sweep => "sweep",
            FigureSelection::Fundamental => "fundamental",
        }
    }
}

impl std::str::FromStr for FigureSelection {
    type Err = ReportError;

    fn from_str(s: &str) -> Result<Self> {
        match s {
            "all" => return Ok(FigureSelection::All),
            "sweep" => return Ok(FigureSelection::Sweep),
            "fundamental" => return Ok(FigureSelection::Fundamental),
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
    /// The controller the AV runs, which picks the controller's own figure.
    pub av_controller: AvController,
    /// The AV's actual (Δv, Δx) under FollowerStopper, drawn over the regions ([`av_regions_path`]).
    pub av_path: Vec<Vec<(f64, f64)>>,
    /// The AV's velocity, command, set point and gap over time ([`av_series`]).
    pub av_series: Option<AvSeries>,
    /// The space-time diagram's position axis, from and to in m (`stopgo plot --positions-m`,
    /// a stretch of a long road); None: from 0 to the ring's length or the furthest position.
    pub position_window_m: Option<(f64, f64)>,
    /// Each vehicle's lane at each sample ([`Panel::lanes_of`]): the space-time diagram
    /// draws one panel per lane where there are several side by side, lane changes marked.
    pub lanes: Option<stopgo_core::analysis::panel::PanelLanes>,
    /// The one lane the space-time diagram draws (`stopgo plot --lane`); None: every lane.
    pub lane: Option<u16>,
}

impl<'a> FigureInput<'a> {
    /// Input for the regions figure alone.
    pub fn regions_only(params: FollowerStopperParams, u_mps: f64) -> Self {
        FigureInput {
            title: "FollowerStopper".into(),
            panel: None,
            analysis: None,
            wave_threshold_mps: stopgo_core::analysis::metrics::WAVE_THRESHOLD_MPS,
            paper: vec![],
            paper_experiment: None,
            follower_stopper: params,
            regions_u_mps: u_mps,
            av_controller: AvController::FollowerStopper,
            av_path: vec![],
            av_series: None,
            position_window_m: None,
            lanes: None,
            lane: None,
        }
    }

    /// PI with saturation's parameters for its figure: the run's, else the paper's.
    pub fn pi_params(&self) -> PiSaturationParams {
        match self.av_controller {
            AvController::PiSaturation(p) => p,
            _ => PiSaturationParams::default(),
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

/// Factor PNGs are drawn larger by unless told (`--scale`): 1, the sizes of [`FigureKind::size_px`].
pub const DEFAULT_SCALE: u32 = 1;
/// The largest `--scale`.
pub const MAX_SCALE: u32 = 6;

/// `scale` where it is 1 to [`MAX_SCALE`], else an error naming `--scale`.
pub fn check_scale(scale: u32) -> Result<u32> {
    if (1..=MAX_SCALE).contains(&scale) {
        Ok(scale)
    } else {
        Err(ReportError::Invalid(format!(
            "--scale must be 1 to {MAX_SCALE}, got {scale}"
        )))
    }
}

impl Drawing for RunFigure<'_, '_> {
    fn stem(&self) -> String {
        self.kind.name().into()
    }
    fn size_px(&self) -> (u32, u32) {
        match self.kind {
            FigureKind::Spacetime => spacetime::size_px(self.input),
            _ => self.kind.size_px(),
        }
    }
    fn draw_on<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult {
        let input = self.input;
        match self.kind {
            FigureKind::Trajectories => trajectories::draw(root, input),
            FigureKind::Velocity => velocity::draw(root, input),
            FigureKind::Std => std_dev::draw(root, input),
            FigureKind::Regions => regions::draw(root, input),
            FigureKind::Intervals => intervals::draw(root, input),
            FigureKind::Pi => pi::draw(root, input),
            FigureKind::Spacetime => spacetime::draw(root, input),
            FigureKind::FuelBraking => fuel_braking::draw(root, input),
            FigureKind::AvControl => av_control::draw(root, input),
        }
    }
}

/// Draws a figure into a bitmap, `scale` times its size ([`FigureKind::size_px`]).
pub fn render_bitmap(kind: FigureKind, input: &FigureInput, scale: u32) -> Result<RgbImage> {
    bitmap_of(&RunFigure { kind, input }, scale)
}

/// Draws a figure as an SVG document; its text is real text in the shipped
/// font, embedded as an `@font-face`, so it renders without system fonts.
pub fn render_svg(kind: FigureKind, input: &FigureInput) -> Result<String> {
    svg_of(&RunFigure { kind, input })
}

/// Writes `DIR/NAME.png` (`scale` times its size) and `DIR/NAME.svg`; returns both paths.
pub fn write_figure(
    kind: FigureKind,
    input: &FigureInput,
    dir: &Path,
    scale: u32,
) -> Result<[PathBuf; 2]> {
    write_drawing(&RunFigure { kind, input }, dir, scale)
}

/// Draws `d` into a bitmap `scale` times its size (at least 1).
pub(crate) fn bitmap_of(d: &impl Drawing, scale: u32) -> Result<RgbImage> {
    font::ensure_registered();
    let k = scale.clamp(1, MAX_SCALE);
    let (w, h) = d.size_px();
    let (w, h) = (w * k, h * k);
    let mut pixels = vec![255u8; (w * h * 3) as usize];
    {
        let root = font::TextFix {
            inner: BitMapBackend::with_buffer(&mut pixels, (w, h)),
            mode: font::TextMode::Raster,
            scale: k,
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

/// Draws `d` as an SVG document with real text in the shipped font, embedded.
pub(crate) fn svg_of(d: &impl Drawing) -> Result<String> {
    font::ensure_registered();
    let mut svg = String::new();
    let text = std::cell::RefCell::new(Vec::new());
    {
        let root = font::TextFix {
            inner: SVGBackend::with_string(&mut svg, d.size_px()),
            mode: font::TextMode::Svg(&text),
            scale: 1,
        }
        .into_drawing_area();
        draw(d, &root)?;
        root.present().map_err(|e| fig_err(d, e))?;
    }
    // Text goes last, on top of the drawing; the font right after the opening tag.
    let end = svg
        .rfind("</svg>")
        .ok_or_else(|| fig_err(d, "SVG without an end tag"))?;
    let mut texts = text.into_inner().join("\n");
    texts.push('\n');
    svg.insert_str(end, &texts);
    let open = svg
        .find("<svg")
        .and_then(|i| svg[i..].find('>').map(|j| i + j + 1))
        .ok_or_else(|| fig_err(d, "SVG without a start tag"))?;
    svg.insert_str(open, &format!("\n{}", font::svg_font_face()));
    Ok(svg)
}

/// Writes `DIR/STEM.png` (`scale` times its size) and `DIR/STEM.svg` of `d`; returns both paths.
pub(crate) fn write_drawing(d: &impl Drawing, dir: &Path, scale: u32) -> Result<[PathBuf; 2]> {
    let png = bitmap_of(d, scale)?.to_png()?;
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
/// The AV's colour in every figure and in the viewer (where red means stopped).
pub const AV_COLOR: RGBColor = RGBColor(0, 64, 255);
/// The AV's colour as CSS, for the viewer.
pub fn av_color_css() -> String {
    format!("#{:02x}{:02x}{:02x}", AV_COLOR.0, AV_COLOR.1, AV_COLOR.2)
}
/// Red of the wave threshold.
pub(crate) const AV_RED: RGBColor = RGBColor(220, 0, 0);
/// Blue of the simulated bars.
pub(crate) const BAND_BLUE: RGBColor = RGBColor(30, 80, 220);
/// Orange of the velocity figure's mean +- std lines.
pub(crate) const STD_ORANGE: RGBColor = RGBColor(230, 130, 0);
/// Green of the wave onset.
pub(crate) const ONSET_GREEN: RGBColor = RGBColor(0, 130, 60);
/// Purple of the interval starts (dashed), apart from the grid's grey.
pub const INTERVAL_PURPLE: RGBColor = RGBColor(130, 50, 170);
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
/// axis labels with units, tick labels with `y_digits` decimals (the title
/// and legend go above it, [`titled_with_legend`]).
pub(crate) fn time_chart<'a, DB: DrawingBackend>(
    root: &'a DrawingArea<DB, Shift>,
    t: (f64, f64),
    y_max: f64,
    y_desc: &str,
    y_digits: usize,
) -> std::result::Result<Chart<'a, DB>, Failure> {
    let y_fmt = |y: &f64| format!("{y:.y_digits$}");
    framed_chart(
        root,
        None,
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

/// Height of the legend strip under a figure's title, px.
pub(crate) const LEGEND_STRIP_PX: u32 = 30;

/// What a legend entry shows beside its label.
#[derive(Debug, Clone, Copy)]
pub(crate) enum Swatch {
    /// A line of this colour and width.
    Line(RGBColor, u32),
    /// A dashed line.
    Dashed(RGBColor),
    /// A filled box (bars).
    Bar(RGBColor),
    /// A short vertical mark.
    Tick(RGBColor),
    /// A circle, filled or hollow (a mark at a point).
    Dot(RGBColor, bool),
}

/// Two areas a drawing area is split into.
pub(crate) type Split<DB> = (DrawingArea<DB, Shift>, DrawingArea<DB, Shift>);

/// The title, and under it a strip for the legend, above the plot: returns
/// (legend strip, plot area). A legend there never covers data.
pub(crate) fn titled_with_legend<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    title: &str,
    legend: bool,
) -> std::result::Result<Split<DB>, Failure> {
    let area = root.titled(title, text(24.0))?;
    Ok(area.split_vertically(if legend { LEGEND_STRIP_PX } else { 0 }))
}

/// The legend as one row of entries in `strip`, from `x0` px.
pub(crate) fn legend_row<DB: DrawingBackend>(
    strip: &DrawingArea<DB, Shift>,
    entries: &[(String, Swatch)],
    x0: i32,
) -> DrawResult {
    use plotters::style::text_anchor::{HPos, VPos};
    let (_, h) = strip.dim_in_pixel();
    let y = h as i32 / 2;
    let mut x = x0;
    for (label, sw) in entries {
        match *sw {
            Swatch::Line(c, w) => strip.draw(&PathElement::new(
                vec![(x, y), (x + 24, y)],
                c.stroke_width(w),
            ))?,
            Swatch::Dashed(c) => {
                strip.draw(&PathElement::new(
                    vec![(x, y), (x + 9, y)],
                    c.stroke_width(2),
                ))?;
                strip.draw(&PathElement::new(
                    vec![(x + 15, y), (x + 24, y)],
                    c.stroke_width(2),
                ))?;
            }
            Swatch::Bar(c) => strip.draw(&Rectangle::new(
                [(x + 5, y - 7), (x + 19, y + 7)],
                c.filled(),
            ))?,
            Swatch::Tick(c) => strip.draw(&PathElement::new(
                vec![(x + 12, y - 9), (x + 12, y + 9)],
                c.stroke_width(2),
            ))?,
            Swatch::Dot(c, filled) => strip.draw(&Circle::new(
                (x + 12, y),
                5,
                if filled {
                    c.filled()
                } else {
                    c.stroke_width(2)
                },
            ))?,
        }
        let style = anchored(15.0, HPos::Left, VPos::Center);
        strip.draw(&Text::new(label.clone(), (x + 30, y), style.clone()))?;
        let (w, _) = strip.estimate_text_size(label, &style)?;
        x += 30 + w as i32 + 28;
    }
    Ok(())
}

/// Left edge of the plot in a framed chart, px (margin and the y label area).
pub(crate) const PLOT_LEFT_PX: i32 = 85;

/// The legend entry of [`draw_interval_marks`]' lines, where it draws any.
pub(crate) fn interval_legend(a: &Analysis) -> Option<(String, Swatch)> {
    (a.intervals.len() > 1).then(|| {
        (
            "interval start".to_string(),
            Swatch::Dashed(INTERVAL_PURPLE),
        )
    })
}

/// Each interval's start after the first, as a purple dashed vertical line
/// from `y0` to `y1` (apart from the grid's grey lines).
pub(crate) fn draw_interval_marks<'a, DB: DrawingBackend + 'a>(
    chart: &mut Chart<'a, DB>,
    a: &Analysis,
    (t0, t1): (f64, f64),
    (y0, y1): (f64, f64),
) -> DrawResult {
    for m in &a.intervals {
        if m.start_s <= t0 + 1e-9 || m.start_s >= t1 {
            continue;
        }
        chart.draw_series(DashedLineSeries::new(
            vec![(m.start_s, y0), (m.start_s, y1)],
            8,
            5,
            INTERVAL_PURPLE.stroke_width(2),
        ))?;
    }
    Ok(())
}

/// The top of a y axis from 0 that holds `v` and on which plotters puts a
/// tick label (so the axis's top is labelled): the smallest of 1, 1.2, 1.5,
/// 2, 2.5, 3, 4, 5, 6, 8 times a power of ten that is at least `v` and is
/// one of plotters' own key points of 0..top.
pub(crate) fn nice_top(v: f64) -> f64 {
    use plotters::coord::ranged1d::Ranged;
    if !(v.is_finite() && v > 0.0) {
        return 1.0;
    }
    let mag = 10f64.powf(v.log10().floor());
    let mut tops = Vec::new();
    for p in [mag, 10.0 * mag] {
        for m in [1.0, 1.2, 1.5, 2.0, 2.5, 3.0, 4.0, 5.0, 6.0, 8.0] {
            tops.push(m * p);
        }
    }
    for top in tops {
        if top < v * (1.0 - 1e-12) {
            continue;
        }
        let r: RangedCoordf64 = (0.0..top * (1.0 + 1e-9)).into();
        if r.key_points(10usize)
            .last()
            .is_some_and(|k| (k - top).abs() <= 1e-9 * top)
        {
            return top * (1.0 + 1e-9);
        }
    }
    10.0 * mag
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
    use stopgo_core::control::laws::ControllerSpec;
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
                .map(stopgo_core::analysis::paper::table)
                .unwrap_or_default(),
            paper_experiment: exp,
            follower_stopper: fs,
            regions_u_mps: u.unwrap_or(DEFAULT_REGIONS_U_MPS),
            av_controller: scenario
                .map(AvController::of_scenario)
                .unwrap_or(AvController::Unknown),
            av_path: vec![],
            av_series: None,
            position_window_m: None,
            lanes: None,
            lane: None,
        }
    }
}

/// The position axis' label: on the ring, or along an open road (a file without a ring
/// length).
pub(crate) fn position_label(p: &stopgo_core::analysis::panel::Panel) -> &'static str {
    if p.ring_length_m.is_some() {
        "Position on the ring (m)"
    } else {
        "Position along the road (m)"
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
            let r = render_bitmap(k, &input, 1);
            assert_eq!(r.is_ok(), !k.needs_trajectory(), "{}", k.name());
        }
        let svg = render_svg(FigureKind::Regions, &input).unwrap();
        assert!(svg.contains("FollowerStopper regions"));
    }

    #[test]
    fn each_controller_gets_its_own_figure_and_no_other() {
        let mut input = FigureInput::regions_only(FollowerStopperParams::default(), 7.0);
        let own = |i: &FigureInput| {
            FigureKind::ALL
                .into_iter()
                .filter(|k| k.applies(i) && !k.needs_trajectory())
                .collect::<Vec<_>>()
        };
        for (name, want) in [
            ("experiment-a", vec![FigureKind::Regions]),
            ("experiment-b", vec![FigureKind::Regions]),
            ("experiment-c", vec![FigureKind::Pi]),
            ("ring-human-22", vec![]),
        ] {
            let sc = stopgo_core::Scenario::built_in(name).unwrap();
            input.av_controller = AvController::of_scenario(&sc);
            assert_eq!(own(&input), want, "{name}");
        }
        input.av_controller = AvController::Unknown;
        assert_eq!(
            own(&input),
            vec![FigureKind::Regions],
            "a recording, controller unknown"
        );
    }

    #[test]
    fn scaled_bitmaps_are_the_same_drawing_larger() {
        let input = FigureInput::regions_only(FollowerStopperParams::default(), 7.0);
        let one = render_bitmap(FigureKind::Regions, &input, 1).unwrap();
        let two = render_bitmap(FigureKind::Regions, &input, 2).unwrap();
        assert_eq!((two.width, two.height), (2 * one.width, 2 * one.height));
        // The colour of the same spot matches (the middle of the shaded plane).
        let at = |im: &RgbImage, x: u32, y: u32| {
            let i = ((y * im.width + x) * 3) as usize;
            [im.pixels[i], im.pixels[i + 1], im.pixels[i + 2]]
        };
        assert_eq!(at(&one, 300, 500), at(&two, 601, 1001));
    }

    #[test]
    fn the_top_of_an_axis_is_a_labelled_tick() {
        use plotters::coord::ranged1d::Ranged;
        for v in [0.37, 1.0, 2.9, 3.41, 3.6, 4.2, 7.3, 11.9, 260.0, 1234.0] {
            let top = nice_top(v);
            assert!(top >= v && top <= 2.1 * v, "{v}: {top}");
            let r: RangedCoordf64 = (0.0..top).into();
            let last = *r.key_points(10usize).last().unwrap();
            assert!(
                (last - top).abs() < 1e-6 * top,
                "{v}: top {top}, last tick {last}"
            );
        }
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
        // Every figure is listed once, besides `all`, `sweep` and `fundamental`.
        assert_eq!(FigureSelection::NAMES.len(), FigureKind::ALL.len() + 3);
        let e = "bogus".parse::<FigureSelection>().unwrap_err().to_string();
        assert!(e.contains("bogus") && e.contains("regions"), "{e}");
    }
}
