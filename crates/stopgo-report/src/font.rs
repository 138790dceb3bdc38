//! The font every bitmap figure uses, shipped in the repository (DejaVu Sans,
//! see assets/DejaVuSans-LICENSE.txt), so no system font is needed.
//!
//! plotters 0.3.7's ab_glyph text drops each glyph's left side bearing, which
//! squeezes narrow glyphs ("." and "i" land on their left neighbour), and its
//! SVG backend leaves text to whatever font the viewer has. [`TextFix`] wraps a
//! backend and draws text itself with the shipped font, keeping plotters'
//! layout (advances, kerning, anchors, rotation): rasterised glyphs at their
//! true bounds on bitmaps ([`TextMode::Raster`]), glyph outlines as SVG paths
//! ([`TextMode::Paths`]), so an SVG needs no font at all.

use ab_glyph::{Font, FontRef, ScaleFont};
use plotters::style::{register_font, FontStyle};
use plotters_backend::{
    BackendColor, BackendCoord, BackendStyle, BackendTextStyle, DrawingBackend, DrawingErrorKind,
    FontFamily, FontTransform,
};
use std::cell::RefCell;
use std::fmt::Write as _;
use std::sync::{Once, OnceLock};

/// DejaVu Sans, as Debian's fonts-dejavu-core ships it.
const DEJAVU_SANS: &[u8] = include_bytes!("../assets/DejaVuSans.ttf");

/// The family name figures ask for.
pub(crate) const FAMILY: &str = "sans-serif";

static REGISTER: Once = Once::new();

/// Registers the shipped font under [`FAMILY`] (once per process).
pub(crate) fn ensure_registered() {
    REGISTER.call_once(|| {
        // The bytes are a valid TrueType font (tested); registration cannot fail on them.
        let _ = register_font(FAMILY, FontStyle::Normal, DEJAVU_SANS);
        let _ = register_font(FAMILY, FontStyle::Bold, DEJAVU_SANS);
    });
}

fn font() -> Option<&'static FontRef<'static>> {
    static FONT: OnceLock<Option<FontRef<'static>>> = OnceLock::new();
    FONT.get_or_init(|| FontRef::try_from_slice(DEJAVU_SANS).ok())
        .as_ref()
}

/// The font could not be used.
#[derive(Debug)]
pub(crate) struct FontFailure(String);

impl std::fmt::Display for FontFailure {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "font: {}", self.0)
    }
}

impl std::error::Error for FontFailure {}

/// A text style that rasterises glyphs at their true bounds.
struct Fixed<'s, S>(&'s S);

impl<S: BackendTextStyle> BackendTextStyle for Fixed<'_, S> {
    type FontError = FontFailure;

    fn color(&self) -> BackendColor {
        self.0.color()
    }
    fn size(&self) -> f64 {
        self.0.size()
    }
    fn transform(&self) -> FontTransform {
        self.0.transform()
    }
    fn style(&self) -> plotters_backend::FontStyle {
        self.0.style()
    }
    fn anchor(&self) -> plotters_backend::text_anchor::Pos {
        self.0.anchor()
    }
    fn family(&self) -> FontFamily<'_> {
        self.0.family()
    }
    fn layout_box(&self, text: &str) -> Result<((i32, i32), (i32, i32)), FontFailure> {
        self.0
            .layout_box(text)
            .map_err(|e| FontFailure(e.to_string()))
    }
    fn draw<E, F: FnMut(i32, i32, BackendColor) -> Result<(), E>>(
        &self,
        text: &str,
        pos: BackendCoord,
        mut draw: F,
    ) -> Result<Result<(), E>, FontFailure> {
        let f = font().ok_or_else(|| FontFailure("the shipped font does not parse".into()))?;
        let size = self.size() as f32;
        let scaled = f.as_scaled(size);
        let color = self.color();
        let mut pen = 0f32;
        let mut prev = None;
        for c in text.chars() {
            let id = scaled.glyph_id(c);
            if let Some(p) = prev {
                pen += scaled.kern(p, id);
            }
            prev = Some(id);
            let glyph = id.with_scale_and_position(size, ab_glyph::point(pen, 0.0));
            if let Some(q) = f.outline_glyph(glyph) {
                let b = q.px_bounds();
                // plotters' baseline convention: half the font size below the top.
                let (x0, y0) = (
                    b.min.x.round() as i32,
                    (size / 2.0 + b.min.y).round() as i32,
                );
                let mut px = Vec::new();
                q.draw(|x, y, cov| px.push((x as i32, y as i32, cov)));
                for (x, y, cov) in px {
                    if cov <= 0.0 {
                        continue;
                    }
                    let c = BackendColor {
                        alpha: color.alpha * cov.min(1.0) as f64,
                        rgb: color.rgb,
                    };
                    if let Err(e) = draw(pos.0 + x0 + x, pos.1 + y0 + y, c) {
                        return Ok(Err(e));
                    }
                }
            }
            pen += scaled.h_advance(id);
        }
        Ok(Ok(()))
    }
}

/// How [`TextFix`] draws text.
pub(crate) enum TextMode<'p> {
    /// Rasterised glyphs, through the wrapped backend's pixels.
    Raster,
    /// Glyph outlines as SVG `<path>` elements, collected here; the caller
    /// puts them into the document (they are drawn last, on top).
    Paths(&'p RefCell<Vec<String>>),
}

/// A drawing backend whose text is drawn with the shipped font; everything else goes to `B`.
pub(crate) struct TextFix<'p, B> {
    /// The backend that draws everything else.
    pub inner: B,
    /// How text is drawn.
    pub mode: TextMode<'p>,
}

/// SVG path data of `text` in the shipped font, at plotters' anchor, and its transform.
fn svg_text_path<S: BackendTextStyle>(
    text: &str,
    style: &S,
    pos: BackendCoord,
) -> Result<String, FontFailure> {
    let f = font().ok_or_else(|| FontFailure("the shipped font does not parse".into()))?;
    let size = style.size() as f32;
    let scaled = f.as_scaled(size);
    let (sx, sy) = (scaled.h_scale_factor(), scaled.v_scale_factor());
    let ((x0, y0), (x1, y1)) = style
        .layout_box(text)
        .map_err(|e| FontFailure(e.to_string()))?;
    let (w, h) = ((x1 - x0) as f32, (y1 - y0) as f32);
    use plotters_backend::text_anchor::{HPos, VPos};
    let dx = match style.anchor().h_pos {
        HPos::Left => 0.0,
        HPos::Right => -w,
        HPos::Center => -w / 2.0,
    };
    let dy = match style.anchor().v_pos {
        VPos::Top => 0.0,
        VPos::Center => -h / 2.0,
        VPos::Bottom => -h,
    };
    // plotters' baseline convention: half the font size below the top.
    let base = size / 2.0 + dy;
    let mut d = String::new();
    let mut pen = 0f32;
    let mut prev = None;
    for c in text.chars() {
        let id = scaled.glyph_id(c);
        if let Some(p) = prev {
            pen += scaled.kern(p, id);
        }
        prev = Some(id);
        if let Some(o) = f.outline(id) {
            let at = |p: ab_glyph::Point| (dx + pen + p.x * sx, base - p.y * sy);
            let mut last: Option<(f32, f32)> = None;
            for curve in &o.curves {
                use ab_glyph::OutlineCurve::*;
                let (start, seg) = match *curve {
                    Line(a, b) => (at(a), format!("L{:.2} {:.2}", at(b).0, at(b).1)),
                    Quad(a, b, c2) => {
                        let (p1, p2) = (at(b), at(c2));
                        (
                            at(a),
                            format!("Q{:.2} {:.2} {:.2} {:.2}", p1.0, p1.1, p2.0, p2.1),
                        )
                    }
                    Cubic(a, b, c2, e) => {
                        let (p1, p2, p3) = (at(b), at(c2), at(e));
                        (
                            at(a),
                            format!(
                                "C{:.2} {:.2} {:.2} {:.2} {:.2} {:.2}",
                                p1.0, p1.1, p2.0, p2.1, p3.0, p3.1
                            ),
                        )
                    }
                };
                let joined = last
                    .is_some_and(|l| (l.0 - start.0).abs() < 1e-3 && (l.1 - start.1).abs() < 1e-3);
                if !joined {
                    if last.is_some() {
                        d.push('Z');
                    }
                    let _ = write!(d, "M{:.2} {:.2}", start.0, start.1);
                }
                d.push_str(&seg);
                last = Some(match *curve {
                    Line(_, b) => at(b),
                    Quad(_, _, c2) => at(c2),
                    Cubic(_, _, _, e) => at(e),
                });
            }
            if last.is_some() {
                d.push('Z');
            }
        }
        pen += scaled.h_advance(id);
    }
    let rotate = match style.transform() {
        FontTransform::Rotate90 => 90,
        FontTransform::Rotate180 => 180,
        FontTransform::Rotate270 => -90,
        FontTransform::None => 0,
    };
    let c = style.color();
    let text_attr = crate::tables::html_escape(text);
    Ok(format!(
        "<path aria-label=\"{text_attr}\" transform=\"translate({} {}) rotate({rotate})\" fill=\"#{:02X}{:02X}{:02X}\" fill-opacity=\"{}\" d=\"{d}\"/>",
        pos.0, pos.1, c.rgb.0, c.rgb.1, c.rgb.2, c.alpha
    ))
}

impl<B: DrawingBackend> DrawingBackend for TextFix<'_, B> {
    type ErrorType = B::ErrorType;

    fn get_size(&self) -> (u32, u32) {
        self.inner.get_size()
    }
    fn ensure_prepared(&mut self) -> Result<(), DrawingErrorKind<Self::ErrorType>> {
        self.inner.ensure_prepared()
    }
    fn present(&mut self) -> Result<(), DrawingErrorKind<Self::ErrorType>> {
        self.inner.present()
    }
    fn draw_pixel(
        &mut self,
        point: BackendCoord,
        color: BackendColor,
    ) -> Result<(), DrawingErrorKind<Self::ErrorType>> {
        self.inner.draw_pixel(point, color)
    }
    fn draw_line<S: BackendStyle>(
        &mut self,
        from: BackendCoord,
        to: BackendCoord,
        style: &S,
    ) -> Result<(), DrawingErrorKind<Self::ErrorType>> {
        self.inner.draw_line(from, to, style)
    }
    fn draw_rect<S: BackendStyle>(
        &mut self,
        upper_left: BackendCoord,
        bottom_right: BackendCoord,
        style: &S,
        fill: bool,
    ) -> Result<(), DrawingErrorKind<Self::ErrorType>> {
        self.inner.draw_rect(upper_left, bottom_right, style, fill)
    }
    fn draw_path<S: BackendStyle, I: IntoIterator<Item = BackendCoord>>(
        &mut self,
        path: I,
        style: &S,
    ) -> Result<(), DrawingErrorKind<Self::ErrorType>> {
        self.inner.draw_path(path, style)
    }
    fn draw_circle<S: BackendStyle>(
        &mut self,
        center: BackendCoord,
        radius: u32,
        style: &S,
        fill: bool,
    ) -> Result<(), DrawingErrorKind<Self::ErrorType>> {
        self.inner.draw_circle(center, radius, style, fill)
    }
    fn fill_polygon<S: BackendStyle, I: IntoIterator<Item = BackendCoord>>(
        &mut self,
        vert: I,
        style: &S,
    ) -> Result<(), DrawingErrorKind<Self::ErrorType>> {
        self.inner.fill_polygon(vert, style)
    }
    fn draw_text<S: BackendTextStyle>(
        &mut self,
        text: &str,
        style: &S,
        pos: BackendCoord,
    ) -> Result<(), DrawingErrorKind<Self::ErrorType>> {
        match &self.mode {
            TextMode::Raster => self.inner.draw_text(text, &Fixed(style), pos),
            TextMode::Paths(out) => {
                if style.color().alpha == 0.0 {
                    return Ok(());
                }
                let path = svg_text_path(text, style, pos)
                    .map_err(|e| DrawingErrorKind::FontError(Box::new(e)))?;
                out.borrow_mut().push(path);
                Ok(())
            }
        }
    }
    fn estimate_text_size<S: BackendTextStyle>(
        &self,
        text: &str,
        style: &S,
    ) -> Result<(u32, u32), DrawingErrorKind<Self::ErrorType>> {
        self.inner.estimate_text_size(text, style)
    }
    fn blit_bitmap(
        &mut self,
        pos: BackendCoord,
        size: (u32, u32),
        src: &[u8],
    ) -> Result<(), DrawingErrorKind<Self::ErrorType>> {
        self.inner.blit_bitmap(pos, size, src)
    }
}

#[cfg(test)]
mod tests {
    use plotters::style::text_anchor::{HPos, Pos, VPos};
    use plotters::style::{IntoFont, TextStyle};

    /// The x coordinates of a path's points (every other number after a command letter).
    fn xs(path: &str) -> Vec<f32> {
        let d = &path[path.find(" d=\"").unwrap() + 4..];
        let nums: Vec<f32> = d
            .split(|c: char| {
                c.is_ascii_alphabetic() || c == ' ' || c == '"' || c == '/' || c == '>'
            })
            .filter_map(|t| t.parse().ok())
            .collect();
        nums.iter().step_by(2).copied().collect()
    }

    #[test]
    fn svg_text_follows_anchor_and_rotation() {
        super::ensure_registered();
        let base: TextStyle = (super::FAMILY, 20.0).into_font().into();
        let left = super::svg_text_path("Time (s)", &base, (100, 50)).unwrap();
        assert!(left.contains("aria-label=\"Time (s)\""));
        assert!(left.contains("translate(100 50) rotate(0)"));
        let lx = xs(&left);
        assert!(
            lx.iter().all(|x| *x >= -0.5),
            "left-anchored text starts at 0"
        );
        let centered = base.pos(Pos::new(HPos::Center, VPos::Center));
        let c = super::svg_text_path("Time (s)", &centered, (100, 50)).unwrap();
        let cx = xs(&c);
        let (lo, hi) = cx
            .iter()
            .fold((f32::MAX, f32::MIN), |(a, b), x| (a.min(*x), b.max(*x)));
        assert!((lo + hi).abs() < 3.0, "centred: {lo} .. {hi}");
        let rotated = base.transform(plotters::style::FontTransform::Rotate270);
        let r = super::svg_text_path("x", &rotated, (0, 0)).unwrap();
        assert!(r.contains("rotate(-90)"));
        assert!(super::svg_text_path("a<b", &base, (0, 0))
            .unwrap()
            .contains("a&lt;b"));
    }

    #[test]
    fn shipped_font_parses_and_registers() {
        assert!(super::font().is_some());
        assert!(plotters::style::register_font(
            "stopgo-test",
            plotters::style::FontStyle::Normal,
            super::DEJAVU_SANS
        )
        .is_ok());
    }
}
