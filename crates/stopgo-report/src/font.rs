//! The font every bitmap figure uses, shipped in the repository (DejaVu Sans,
//! see assets/DejaVuSans-LICENSE.txt), so no system font is needed.
//!
//! plotters 0.3.7's ab_glyph text drops each glyph's left side bearing, which
//! squeezes narrow glyphs ("." and "i" land on their left neighbour), and its
//! SVG backend leaves text to whatever font the viewer has. [`TextFix`] wraps a
//! backend and draws text itself with the shipped font, keeping plotters'
//! layout (advances, kerning, anchors, rotation): rasterised glyphs at their
//! true bounds on bitmaps ([`TextMode::Raster`]), real SVG `<text>` in the
//! shipped font, embedded as an `@font-face` ([`TextMode::Svg`], [`svg_font_face`]),
//! so an SVG renders the same without system fonts and its text can be searched.
//! On bitmaps it also scales the whole drawing by a whole factor (`--scale`).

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

/// A text style that rasterises glyphs at their true bounds, `scale` times its size.
struct Fixed<'s, S>(&'s S, u32);

impl<S: BackendTextStyle> BackendTextStyle for Fixed<'_, S> {
    type FontError = FontFailure;

    fn color(&self) -> BackendColor {
        self.0.color()
    }
    fn size(&self) -> f64 {
        self.0.size() * self.1 as f64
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
        let k = self.1 as i32;
        self.0
            .layout_box(text)
            .map(|((a, b), (c, d))| ((a * k, b * k), (c * k, d * k)))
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
        // plotters' baseline convention: half the font size below the top,
        // rounded once for the whole line (rounding it per glyph put "." a
        // pixel below the digits at odd sizes, where it read as ",").
        let baseline = (size / 2.0).round() as i32;
        for c in text.chars() {
            let id = scaled.glyph_id(c);
            if let Some(p) = prev {
                pen += scaled.kern(p, id);
            }
            prev = Some(id);
            let glyph = id.with_scale_and_position(size, ab_glyph::point(pen, 0.0));
            if let Some(q) = f.outline_glyph(glyph) {
                // Whole pixels: the bounds are conservative pixel bounds.
                let b = q.px_bounds();
                let (x0, y0) = (b.min.x as i32, baseline + b.min.y as i32);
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
    /// SVG `<text>` elements in the shipped font, collected here; the caller
    /// puts them into the document (they are drawn last, on top) with
    /// [`svg_font_face`].
    Svg(&'p RefCell<Vec<String>>),
}

/// A drawing backend whose text is drawn with the shipped font; everything else goes to `B`.
pub(crate) struct TextFix<'p, B> {
    /// The backend that draws everything else.
    pub inner: B,
    /// How text is drawn.
    pub mode: TextMode<'p>,
    /// Whole factor every coordinate, width and font size is multiplied by on
    /// the way to `inner` (1 for SVG); `inner` is that many times larger.
    pub scale: u32,
}

/// The font-family SVG text asks for: the embedded font first.
pub(crate) const SVG_FAMILY: &str = "stopgo-dejavu-sans";

/// The `<defs>` that embed the shipped font in an SVG as an `@font-face`
/// (base64 TrueType) and set it on every `<text>`.
pub(crate) fn svg_font_face() -> String {
    use base64::Engine;
    let b64 = base64::engine::general_purpose::STANDARD.encode(DEJAVU_SANS);
    format!(
        "<defs><style>@font-face{{font-family:\"{SVG_FAMILY}\";src:url(data:font/ttf;base64,{b64}) format(\"truetype\");}}\
text{{font-family:\"{SVG_FAMILY}\",\"DejaVu Sans\",sans-serif;white-space:pre}}</style></defs>"
    )
}

/// A style whose stroke is `scale` times wider.
struct ScaledStyle<'s, S>(&'s S, u32);

impl<S: BackendStyle> BackendStyle for ScaledStyle<'_, S> {
    fn color(&self) -> BackendColor {
        self.0.color()
    }
    fn stroke_width(&self) -> u32 {
        self.0.stroke_width() * self.1
    }
}

/// An SVG `<text>` of `text` in the shipped font at plotters' anchor, with
/// the same layout as on bitmaps (left edge and baseline computed here).
fn svg_text<S: BackendTextStyle>(
    text: &str,
    style: &S,
    pos: BackendCoord,
) -> Result<String, FontFailure> {
    let size = style.size();
    let ((x0, y0), (x1, y1)) = style
        .layout_box(text)
        .map_err(|e| FontFailure(e.to_string()))?;
    let (w, h) = ((x1 - x0) as f64, (y1 - y0) as f64);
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
    let rotate = match style.transform() {
        FontTransform::Rotate90 => 90,
        FontTransform::Rotate180 => 180,
        FontTransform::Rotate270 => -90,
        FontTransform::None => 0,
    };
    let c = style.color();
    let mut out = String::new();
    let _ = write!(
        out,
        "<text transform=\"translate({} {}) rotate({rotate})\" x=\"{dx:.2}\" y=\"{base:.2}\" font-size=\"{size}\" fill=\"#{:02X}{:02X}{:02X}\" fill-opacity=\"{}\">{}</text>",
        pos.0,
        pos.1,
        c.rgb.0,
        c.rgb.1,
        c.rgb.2,
        c.alpha,
        crate::tables::html_escape(text)
    );
    Ok(out)
}

impl<B: DrawingBackend> DrawingBackend for TextFix<'_, B> {
    type ErrorType = B::ErrorType;

    fn get_size(&self) -> (u32, u32) {
        let (w, h) = self.inner.get_size();
        (w / self.scale, h / self.scale)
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
        if self.scale == 1 {
            return self.inner.draw_pixel(point, color);
        }
        let k = self.scale as i32;
        let (x, y) = (point.0 * k, point.1 * k);
        self.inner
            .draw_rect((x, y), (x + k - 1, y + k - 1), &color, true)
    }
    fn draw_line<S: BackendStyle>(
        &mut self,
        from: BackendCoord,
        to: BackendCoord,
        style: &S,
    ) -> Result<(), DrawingErrorKind<Self::ErrorType>> {
        let k = self.scale;
        self.inner
            .draw_line(self.up(from), self.up(to), &ScaledStyle(style, k))
    }
    fn draw_rect<S: BackendStyle>(
        &mut self,
        upper_left: BackendCoord,
        bottom_right: BackendCoord,
        style: &S,
        fill: bool,
    ) -> Result<(), DrawingErrorKind<Self::ErrorType>> {
        let k = self.scale as i32;
        // A filled rectangle covers its last pixel's whole block.
        let br = if fill {
            (bottom_right.0 * k + k - 1, bottom_right.1 * k + k - 1)
        } else {
            self.up(bottom_right)
        };
        self.inner.draw_rect(
            self.up(upper_left),
            br,
            &ScaledStyle(style, self.scale),
            fill,
        )
    }
    fn draw_path<S: BackendStyle, I: IntoIterator<Item = BackendCoord>>(
        &mut self,
        path: I,
        style: &S,
    ) -> Result<(), DrawingErrorKind<Self::ErrorType>> {
        let k = self.scale as i32;
        let pts: Vec<BackendCoord> = path.into_iter().map(|(x, y)| (x * k, y * k)).collect();
        self.inner.draw_path(pts, &ScaledStyle(style, self.scale))
    }
    fn draw_circle<S: BackendStyle>(
        &mut self,
        center: BackendCoord,
        radius: u32,
        style: &S,
        fill: bool,
    ) -> Result<(), DrawingErrorKind<Self::ErrorType>> {
        let c = self.up(center);
        self.inner.draw_circle(
            c,
            radius * self.scale,
            &ScaledStyle(style, self.scale),
            fill,
        )
    }
    fn fill_polygon<S: BackendStyle, I: IntoIterator<Item = BackendCoord>>(
        &mut self,
        vert: I,
        style: &S,
    ) -> Result<(), DrawingErrorKind<Self::ErrorType>> {
        let k = self.scale as i32;
        let pts: Vec<BackendCoord> = vert.into_iter().map(|(x, y)| (x * k, y * k)).collect();
        self.inner
            .fill_polygon(pts, &ScaledStyle(style, self.scale))
    }
    fn draw_text<S: BackendTextStyle>(
        &mut self,
        text: &str,
        style: &S,
        pos: BackendCoord,
    ) -> Result<(), DrawingErrorKind<Self::ErrorType>> {
        match &self.mode {
            TextMode::Raster => {
                let p = self.up(pos);
                self.inner.draw_text(text, &Fixed(style, self.scale), p)
            }
            TextMode::Svg(out) => {
                if style.color().alpha == 0.0 {
                    return Ok(());
                }
                let t = svg_text(text, style, pos)
                    .map_err(|e| DrawingErrorKind::FontError(Box::new(e)))?;
                out.borrow_mut().push(t);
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
        let p = self.up(pos);
        self.inner.blit_bitmap(p, size, src)
    }
}

impl<B> TextFix<'_, B> {
    /// A logical coordinate on the scaled backend.
    fn up(&self, (x, y): BackendCoord) -> BackendCoord {
        let k = self.scale as i32;
        (x * k, y * k)
    }
}

#[cfg(test)]
mod tests {
    use plotters::style::text_anchor::{HPos, Pos, VPos};
    use plotters::style::{IntoFont, TextStyle};

    #[test]
    fn svg_text_is_real_text_at_the_anchor() {
        super::ensure_registered();
        let base: TextStyle = (super::FAMILY, 20.0).into_font().into();
        let left = super::svg_text("Time (s)", &base, (100, 50)).unwrap();
        assert!(left.starts_with("<text "), "{left}");
        assert!(left.ends_with(">Time (s)</text>"), "{left}");
        assert!(left.contains("translate(100 50) rotate(0)") && left.contains(" x=\"0.00\""));
        let centered = base.pos(Pos::new(HPos::Center, VPos::Center));
        let c = super::svg_text("Time (s)", &centered, (100, 50)).unwrap();
        let x: f64 = c
            .split(" x=\"")
            .nth(1)
            .unwrap()
            .split('"')
            .next()
            .unwrap()
            .parse()
            .unwrap();
        assert!(x < -20.0, "centred text starts left of its anchor: {c}");
        let rotated = base.transform(plotters::style::FontTransform::Rotate270);
        assert!(super::svg_text("x", &rotated, (0, 0))
            .unwrap()
            .contains("rotate(-90)"));
        assert!(super::svg_text("a<b", &base, (0, 0))
            .unwrap()
            .contains(">a&lt;b<"));
    }

    #[test]
    fn svg_font_face_embeds_the_shipped_font() {
        use base64::Engine;
        let defs = super::svg_font_face();
        let b64 = defs
            .split("base64,")
            .nth(1)
            .unwrap()
            .split(')')
            .next()
            .unwrap();
        let bytes = base64::engine::general_purpose::STANDARD
            .decode(b64)
            .unwrap();
        assert_eq!(bytes, super::DEJAVU_SANS);
        assert!(defs.contains("@font-face{font-family:\"stopgo-dejavu-sans\""));
    }

    /// Rows of the ink of `text` rasterised at `size` px.
    fn ink_rows(text: &str, size: f64) -> (i32, i32) {
        use plotters_backend::BackendTextStyle;
        super::ensure_registered();
        let style: TextStyle = (super::FAMILY, size).into_font().into();
        let (mut lo, mut hi) = (i32::MAX, i32::MIN);
        let _ = super::Fixed(&style, 1).draw(text, (0, 0), |_, y, c| {
            if c.alpha > 0.2 {
                lo = lo.min(y);
                hi = hi.max(y);
            }
            Ok::<(), ()>(())
        });
        (lo, hi)
    }

    #[test]
    fn the_decimal_point_sits_on_the_baseline_at_every_size() {
        // "6.26" read as "6,26" at 13 and 15 px: the dot landed a pixel low.
        for size in 10..=24 {
            let size = size as f64;
            let (_, digits) = ink_rows("626", size);
            let (_, with_dot) = ink_rows("6.26", size);
            assert_eq!(
                with_dot, digits,
                "at {size} px the '.' hangs below the digits"
            );
        }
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
