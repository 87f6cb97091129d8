//! Pictures drawn by the project, with the `plotters` crate: line plots
//! ([`line_plot`], [`plot`]: load-displacement curves, convergence, cost of
//! accuracy) and crack pictures ([`crack_picture`]). Each is written as PNG
//! or SVG ([`Format`]); text is TrueType (DejaVu Sans, embedded in the
//! binary at build time: see build.rs), so units keep their case and
//! brackets, Greek letters and superscripts print.
//!
//! Every function here is a pure drawing function: it takes the data and a
//! writer, and knows nothing of MPI or PETSc.

mod crack;
mod line;
mod ticks;

pub use crack::{crack_picture, damage, magnitudes, ColourBy, CrackPicture, Outline, Rect};
pub use line::{line_plot, plot, Plot, Scale, Series};
pub use ticks::{decade_label, linear_ticks, log_ticks, nice_step, short_number, tick_label, Ticks};

use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};
use plotters::style::FontTransform;
use std::io::Write;
use std::path::Path;
use std::sync::Once;

/// The font family name the pictures' text is registered under.
const FAMILY: &str = "sans-serif";
/// DejaVu Sans from Debian's fonts-dejavu-core (build.rs copies it).
static FONT: &[u8] = include_bytes!(concat!(env!("OUT_DIR"), "/plot_font.ttf"));

/// Registers the embedded font with plotters once per process.
fn register_font() {
    static ONCE: Once = Once::new();
    ONCE.call_once(|| {
        // build.rs checked the file's magic; a font ab_glyph cannot parse
        // shows as a drawing error naming the font when text is drawn.
        let _ = plotters::style::register_font(FAMILY, FontStyle::Normal, FONT);
    });
}

/// The file format of a picture.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Format {
    /// 8-bit RGB PNG.
    Png,
    /// SVG (text stays text).
    Svg,
}

impl Format {
    /// SVG for a file name ending in `.svg` (any case), PNG otherwise.
    pub fn from_path(path: &Path) -> Format {
        match path.extension().and_then(|e| e.to_str()) {
            Some(e) if e.eq_ignore_ascii_case("svg") => Format::Svg,
            _ => Format::Png,
        }
    }
}

/// Series colours in order (a colour-blind-safe set; markers differ too).
pub const COLOURS: [RGBColor; 6] = [
    RGBColor(0, 114, 178),
    RGBColor(213, 94, 0),
    RGBColor(0, 158, 115),
    RGBColor(204, 121, 167),
    RGBColor(86, 180, 233),
    RGBColor(230, 159, 0),
];

/// Text colour.
const INK: RGBColor = RGBColor(20, 20, 20);

/// Something drawn on a drawing area of any backend.
trait Drawing {
    /// The picture's size in pixels.
    fn size(&self) -> (u32, u32);
    /// Draws on `area` (already white).
    fn draw<DB: DrawingBackend>(&self, area: &DrawingArea<DB, Shift>) -> Result<(), String>;
}

/// Draws `d` and writes it to `w` as `format`.
fn render(w: &mut dyn Write, format: Format, d: &impl Drawing) -> std::io::Result<()> {
    register_font();
    let (wd, ht) = d.size();
    let fail = |e: String| std::io::Error::other(format!("drawing the picture: {e}"));
    match format {
        Format::Png => {
            let mut buf = vec![255u8; wd as usize * ht as usize * 3];
            {
                let area = BitMapBackend::with_buffer(&mut buf, (wd, ht)).into_drawing_area();
                d.draw(&area).map_err(fail)?;
                area.present().map_err(|e| fail(e.to_string()))?;
            }
            let mut enc = png::Encoder::new(w, wd, ht);
            enc.set_color(png::ColorType::Rgb);
            enc.set_depth(png::BitDepth::Eight);
            enc.set_compression(png::Compression::Best);
            enc.set_adaptive_filter(png::AdaptiveFilterType::Adaptive);
            let mut wr = enc.write_header().map_err(std::io::Error::other)?;
            wr.write_image_data(&buf).map_err(std::io::Error::other)?;
            wr.finish().map_err(std::io::Error::other)
        }
        Format::Svg => {
            let mut s = String::new();
            {
                let area = SVGBackend::with_string(&mut s, (wd, ht)).into_drawing_area();
                area.fill(&WHITE).map_err(|e| fail(e.to_string()))?;
                d.draw(&area).map_err(fail)?;
                area.present().map_err(|e| fail(e.to_string()))?;
            }
            w.write_all(s.as_bytes())
        }
    }
}

/// Width and height in pixels of `text` at font size `size`.
fn text_size(text: &str, size: f64) -> (i32, i32) {
    register_font();
    if text.is_empty() {
        return (0, 0);
    }
    (FAMILY, size)
        .into_font()
        .box_size(text)
        .map(|(w, h)| (w as i32, h as i32))
        .unwrap_or((0, 0))
}

/// Horizontal and vertical anchor of [`text`].
#[derive(Clone, Copy)]
struct Anchor(HPos, VPos);

/// Draws `s` at `at` (pixels), anchored there by `anchor`, rotated a
/// quarter turn counter-clockwise if `vertical`.
#[allow(clippy::too_many_arguments)]
fn text<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    s: &str,
    at: (i32, i32),
    size: f64,
    anchor: Anchor,
    vertical: bool,
    colour: &RGBColor,
) -> Result<(), String> {
    if s.is_empty() {
        return Ok(());
    }
    let mut style = (FAMILY, size)
        .into_font()
        .color(colour)
        .pos(Pos::new(anchor.0, anchor.1));
    if vertical {
        style = style.transform(FontTransform::Rotate270);
    }
    area.draw_text(s, &style, at).map_err(|e| e.to_string())
}

/// A `plotters` drawing error as text.
/// Tick labels of a frame (pixel corners `f`, tick length `tick`): each
/// x label centred under its pixel column, each y label right-aligned left
/// of its pixel row.
#[allow(clippy::too_many_arguments)]
fn tick_labels<'l, DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    f: (i32, i32, i32, i32),
    tick: i32,
    font: f64,
    x: impl IntoIterator<Item = (i32, &'l String)>,
    y: impl IntoIterator<Item = (i32, &'l String)>,
) -> Result<(), String> {
    for (px, l) in x {
        text(
            area,
            l,
            (px, f.3 + 2 * tick),
            font,
            Anchor(HPos::Center, VPos::Top),
            false,
            &INK,
        )?;
    }
    for (py, l) in y {
        text(
            area,
            l,
            (f.0 - 2 * tick, py),
            font,
            Anchor(HPos::Right, VPos::Center),
            false,
            &INK,
        )?;
    }
    Ok(())
}

/// The axis titles of a frame (pixel corners `f`, picture height
/// `height`): x centred at the bottom, y turned upright at the left; and
/// the picture's title at the top, centred at `title_x`.
#[allow(clippy::too_many_arguments)]
fn titles<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    f: (i32, i32, i32, i32),
    height: i32,
    [xlabel, ylabel]: [&str; 2],
    label_font: f64,
    (title, title_x, title_font): (&str, i32, f64),
) -> Result<(), String> {
    let lh = text_size("Xg", label_font).1;
    text(
        area,
        xlabel,
        ((f.0 + f.2) / 2, height - 14),
        label_font,
        Anchor(HPos::Center, VPos::Bottom),
        false,
        &INK,
    )?;
    text(
        area,
        ylabel,
        (16 + lh / 2, (f.1 + f.3) / 2),
        label_font,
        Anchor(HPos::Center, VPos::Center),
        true,
        &INK,
    )?;
    text(
        area,
        title,
        (title_x, 16),
        title_font,
        Anchor(HPos::Center, VPos::Top),
        false,
        &INK,
    )
}

fn err<E: std::error::Error + Send + Sync>(e: DrawingAreaErrorKind<E>) -> String {
    e.to_string()
}

/// An axis-aligned pixel box `[x0, x1] x [y0, y1]` (y down).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PixelBox {
    /// Left.
    pub x0: f64,
    /// Top.
    pub y0: f64,
    /// Right.
    pub x1: f64,
    /// Bottom.
    pub y1: f64,
}

impl PixelBox {
    /// The corners rounded to whole pixels: `(x0, y0, x1, y1)`.
    fn rounded(&self) -> (i32, i32, i32, i32) {
        (
            self.x0.round() as i32,
            self.y0.round() as i32,
            self.x1.round() as i32,
            self.y1.round() as i32,
        )
    }
    /// The box with `d` pixels more on every side.
    pub fn grown(&self, d: f64) -> PixelBox {
        PixelBox {
            x0: self.x0 - d,
            y0: self.y0 - d,
            x1: self.x1 + d,
            y1: self.y1 + d,
        }
    }
    /// Whether the two boxes share any area or edge.
    pub fn intersects(&self, o: &PixelBox) -> bool {
        self.x0 <= o.x1 && o.x0 <= self.x1 && self.y0 <= o.y1 && o.y0 <= self.y1
    }
    /// Whether the segment from `a` to `b` touches the box (Liang-Barsky).
    pub fn touches_segment(&self, a: (f64, f64), b: (f64, f64)) -> bool {
        segment_meets_rect([a.0, a.1], [b.0, b.1], [self.x0, self.y0, self.x1, self.y1])
    }
}

/// Whether the segment from `a` to `b` has a point in the closed rectangle
/// `[x0, y0, x1, y1]` (Liang-Barsky clipping). Used for pixel boxes here
/// and for the calibration windows of a mesh (whether a boundary edge
/// crosses one).
pub fn segment_meets_rect(a: [f64; 2], b: [f64; 2], [x0, y0, x1, y1]: [f64; 4]) -> bool {
    let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
    let (mut t0, mut t1) = (0.0f64, 1.0f64);
    for (p, q) in [
        (-dx, a[0] - x0),
        (dx, x1 - a[0]),
        (-dy, a[1] - y0),
        (dy, y1 - a[1]),
    ] {
        if p == 0.0 {
            if q < 0.0 {
                return false;
            }
        } else {
            let r = q / p;
            if p < 0.0 {
                t0 = t0.max(r);
            } else {
                t1 = t1.min(r);
            }
            if t0 > t1 {
                return false;
            }
        }
    }
    true
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn format_follows_the_extension() {
        assert_eq!(Format::from_path(Path::new("a/b.svg")), Format::Svg);
        assert_eq!(Format::from_path(Path::new("b.SVG")), Format::Svg);
        assert_eq!(Format::from_path(Path::new("b.png")), Format::Png);
        assert_eq!(Format::from_path(Path::new("b")), Format::Png);
    }

    #[test]
    fn the_font_measures_text() {
        let (w1, h1) = text_size("reaction (MN)", 16.0);
        let (w2, _) = text_size("reaction (MN) Δν µm", 16.0);
        assert!(w1 > 60 && h1 > 8, "{w1} x {h1}");
        assert!(w2 > w1 + 30, "Greek and micro signs have width: {w2} vs {w1}");
    }

    #[test]
    fn segment_box_test() {
        let b = PixelBox {
            x0: 0.0,
            y0: 0.0,
            x1: 10.0,
            y1: 10.0,
        };
        assert!(b.touches_segment((-5.0, 5.0), (15.0, 5.0)));
        assert!(b.touches_segment((5.0, 5.0), (5.0, 6.0)));
        assert!(!b.touches_segment((-5.0, -1.0), (15.0, -1.0)));
        assert!(!b.touches_segment((11.0, 0.0), (20.0, 10.0)));
        assert!(b.touches_segment((-1.0, 5.0), (5.0, -1.0)));
        assert!(!b.touches_segment((-3.0, 2.0), (2.0, -3.0)));
    }
}
