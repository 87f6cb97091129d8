//! Line plots: curves with markers, linear or log axes with round ticks,
//! axis labels, a title, a legend where it covers no data, and optional
//! text at points.

use super::ticks::{linear_ticks, log_ticks, Ticks};
use super::{
    err, render, text, text_size, tick_labels, titles, Anchor, Drawing, Format, PixelBox, COLOURS, INK,
};
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, VPos};
use std::io::Write;

/// One curve.
pub struct Series<'a> {
    /// Legend text (an empty label leaves the curve out of the legend).
    pub label: &'a str,
    /// Points.
    pub xy: &'a [(f64, f64)],
}

/// Axis scaling of [`plot`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Scale {
    /// Linear; from zero when the data start near it.
    Linear,
    /// Base-10 logarithmic with decade ticks (non-positive values are left
    /// out).
    Log,
}

/// What [`plot`] draws.
pub struct Plot<'a> {
    /// Title above the plot.
    pub title: &'a str,
    /// The x axis' label, with its unit: `top displacement (m)`.
    pub xlabel: &'a str,
    /// The y axis' label, with its unit.
    pub ylabel: &'a str,
    /// The curves.
    pub series: &'a [Series<'a>],
    /// x and y axis scaling.
    pub scales: (Scale, Scale),
    /// Text at points: `(series index, point index, text)`.
    pub notes: &'a [(usize, usize, String)],
}

/// Writes a line plot of `series` (linear axes) as `format`.
pub fn line_plot(
    w: &mut dyn Write,
    format: Format,
    title: &str,
    xlabel: &str,
    ylabel: &str,
    series: &[Series],
) -> std::io::Result<()> {
    plot(
        w,
        format,
        &Plot {
            title,
            xlabel,
            ylabel,
            series,
            scales: (Scale::Linear, Scale::Linear),
            notes: &[],
        },
    )
}

/// Writes the plot `p` as `format`.
pub fn plot(w: &mut dyn Write, format: Format, p: &Plot) -> std::io::Result<()> {
    render(w, format, &layout(p))
}

/// Picture size.
const SIZE: (u32, u32) = (900, 600);
const TITLE_FONT: f64 = 24.0;
const LABEL_FONT: f64 = 20.0;
const TICK_FONT: f64 = 17.0;
const LEGEND_FONT: f64 = 17.0;
const NOTE_FONT: f64 = 14.0;
/// Marker radius (pixels).
const MARKER: f64 = 4.5;
/// Tick mark length (pixels).
const TICK: i32 = 7;
/// At most this many markers per curve (every k-th point beyond it).
const MAX_MARKERS: usize = 30;
/// Legend: line sample length, row height, inner padding.
const SAMPLE: f64 = 34.0;
const ROW: f64 = 24.0;
const PAD: f64 = 10.0;

/// One axis: its scale and range (log10 units on a log axis) and ticks.
#[derive(Debug, Clone)]
struct Axis {
    lo: f64,
    hi: f64,
    ticks: Ticks,
}

impl Axis {
    /// The axis over `values` (already transformed to axis units), with
    /// about `target` tick intervals on a linear axis.
    fn new(values: &[f64], scale: Scale, target: usize) -> Axis {
        let (mut lo, mut hi) = values
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &v| {
                (a.min(v), b.max(v))
            });
        if !lo.is_finite() {
            (lo, hi) = (0.0, 1.0);
        }
        match scale {
            Scale::Linear => {
                // From zero when the data start within a fifth of their
                // range of it; a bound within 0.1 % of the range of zero
                // (round-off) is zero.
                if lo > 0.0 && lo <= 0.2 * hi || lo < 0.0 && -lo < 1e-3 * (hi - lo) {
                    lo = 0.0;
                } else if hi < 0.0 && hi >= 0.2 * lo || hi > 0.0 && hi < 1e-3 * (hi - lo) {
                    hi = 0.0;
                }
                if hi - lo <= 1e-12 * (lo.abs() + hi.abs()) {
                    let d = if lo == 0.0 { 1.0 } else { 0.1 * lo.abs() };
                    (lo, hi) = (lo - d, hi + d);
                }
                let pad = 0.04 * (hi - lo);
                // A range that starts (or ends) at zero keeps it at the frame.
                let (lo, hi) = (
                    if lo == 0.0 { 0.0 } else { lo - pad },
                    if hi == 0.0 { 0.0 } else { hi + pad },
                );
                Axis {
                    lo,
                    hi,
                    ticks: linear_ticks(lo, hi, target),
                }
            }
            Scale::Log => {
                // Whole decades when fewer than two decade ticks fall inside.
                if hi.floor() - lo.ceil() < 1.0 {
                    lo = lo.floor();
                    hi = hi.ceil().max(lo + 1.0);
                }
                let pad = 0.03 * (hi - lo);
                let (lo, hi) = (lo - pad, hi + pad);
                Axis {
                    lo,
                    hi,
                    ticks: log_ticks(lo, hi),
                }
            }
        }
    }
    /// A data value in axis units, if the axis can show it.
    fn unit(scale: Scale, v: f64) -> Option<f64> {
        match scale {
            _ if !v.is_finite() => None,
            Scale::Linear => Some(v),
            Scale::Log if v > 0.0 => Some(v.log10()),
            Scale::Log => None,
        }
    }
    /// Fraction along the axis of `v` (axis units).
    fn frac(&self, v: f64) -> f64 {
        (v - self.lo) / (self.hi - self.lo)
    }
}

/// Where everything goes, in pixels.
struct Layout<'a> {
    p: &'a Plot<'a>,
    x: Axis,
    y: Axis,
    /// The plot frame.
    frame: PixelBox,
    /// The curves in pixels (points the axes cannot show are left out).
    curves: Vec<Vec<(f64, f64)>>,
    /// Indices of the points of each curve that get a marker.
    marked: Vec<Vec<usize>>,
    /// The notes' pixel boxes and anchors.
    notes: Vec<(PixelBox, (f64, f64), usize, &'a str)>,
    /// The legend box, if any curve has a label.
    legend: Option<PixelBox>,
}

/// The frame of the plot given the axes and the room the legend takes on
/// the right (0: inside).
fn frame_for(p: &Plot, x: &Axis, y: &Axis, right_extra: f64) -> PixelBox {
    let (wd, ht) = (SIZE.0 as f64, SIZE.1 as f64);
    let th = if p.title.is_empty() {
        0.0
    } else {
        text_size(p.title, TITLE_FONT).1 as f64 + 16.0
    };
    let lh = text_size("Xg", LABEL_FONT).1 as f64;
    let tick_h = text_size("0", TICK_FONT).1 as f64;
    let ytick_w = y
        .ticks
        .labels
        .iter()
        .map(|s| text_size(s, TICK_FONT).0)
        .max()
        .unwrap_or(0) as f64;
    let last_x = x
        .ticks
        .labels
        .last()
        .map(|s| text_size(s, TICK_FONT).0)
        .unwrap_or(0) as f64;
    PixelBox {
        x0: 16.0 + if p.ylabel.is_empty() { 0.0 } else { lh + 12.0 } + ytick_w + 2.0 * TICK as f64,
        y0: 16.0 + th,
        x1: wd - (last_x / 2.0 + 12.0).max(24.0) - right_extra,
        y1: ht - 14.0 - if p.xlabel.is_empty() { 0.0 } else { lh + 10.0 } - tick_h - 2.0 * TICK as f64,
    }
}

/// Lays out `p`: axes, frame, curves in pixels, notes, and the legend in
/// the first inner corner (top right, top left, bottom right, bottom left)
/// that no marker, line or note touches, else outside on the right.
fn layout<'a>(p: &'a Plot<'a>) -> Layout<'a> {
    let pts: Vec<Vec<(f64, f64)>> = p
        .series
        .iter()
        .map(|s| {
            s.xy.iter()
                .filter_map(|&(x, y)| Some((Axis::unit(p.scales.0, x)?, Axis::unit(p.scales.1, y)?)))
                .collect()
        })
        .collect();
    let xs: Vec<f64> = pts.iter().flatten().map(|q| q.0).collect();
    let ys: Vec<f64> = pts.iter().flatten().map(|q| q.1).collect();
    let x = Axis::new(&xs, p.scales.0, 8);
    let y = Axis::new(&ys, p.scales.1, 6);
    let entries: Vec<&str> = p
        .series
        .iter()
        .map(|s| s.label)
        .filter(|l| !l.is_empty())
        .collect();
    let legend_size = (!entries.is_empty()).then(|| {
        let tw = entries
            .iter()
            .map(|l| text_size(l, LEGEND_FONT).0)
            .max()
            .unwrap_or(0) as f64;
        (
            2.0 * PAD + SAMPLE + 8.0 + tw,
            2.0 * PAD + ROW * entries.len() as f64 - 4.0,
        )
    });
    let mut lay = Layout {
        p,
        frame: frame_for(p, &x, &y, 0.0),
        x,
        y,
        curves: Vec::new(),
        marked: Vec::new(),
        notes: Vec::new(),
        legend: None,
    };
    lay.place(&pts);
    let Some(size) = legend_size else {
        return lay;
    };
    let (boxes, segments) = lay.obstacles();
    if let Some(b) = place_legend(lay.frame, size, &boxes, &segments) {
        lay.legend = Some(b);
        return lay;
    }
    // No free corner: the legend goes to the right of the frame.
    lay.frame = frame_for(p, &lay.x, &lay.y, size.0 + 16.0);
    lay.place(&pts);
    let f = lay.frame;
    lay.legend = Some(PixelBox {
        x0: f.x1 + 16.0,
        y0: f.y0,
        x1: f.x1 + 16.0 + size.0,
        y1: f.y0 + size.1,
    });
    lay
}

impl Layout<'_> {
    /// Pixel of a point in axis units.
    fn px(&self, q: (f64, f64)) -> (f64, f64) {
        let f = &self.frame;
        (
            f.x0 + self.x.frac(q.0) * (f.x1 - f.x0),
            f.y1 - self.y.frac(q.1) * (f.y1 - f.y0),
        )
    }

    /// Maps the curves and notes into the current frame.
    fn place(&mut self, pts: &[Vec<(f64, f64)>]) {
        self.curves = pts
            .iter()
            .map(|c| c.iter().map(|&q| self.px(q)).collect())
            .collect();
        self.marked = self
            .curves
            .iter()
            .map(|c| {
                let every = c.len().div_ceil(MAX_MARKERS).max(1);
                (0..c.len())
                    .filter(|i| i % every == 0 || i + 1 == c.len())
                    .collect()
            })
            .collect();
        // Notes refer to the points as given. Each goes to the first spot
        // around its point (above right, below right, above left, below
        // left, above, below, right, left, then farther out) inside the
        // frame that covers no marker, earlier note or line; failing that,
        // no marker or note; failing that, the spot inside the frame that
        // covers the least of them.
        let markers = self.marker_boxes();
        let segments: Vec<((f64, f64), (f64, f64))> = self
            .curves
            .iter()
            .flat_map(|c| c.windows(2).map(|w| (w[0], w[1])))
            .collect();
        let mut notes: Vec<(PixelBox, (f64, f64), usize, &str)> = Vec::new();
        for (si, pi, t) in self.p.notes {
            let Some(&(x, y)) = self.p.series.get(*si).and_then(|s| s.xy.get(*pi)) else {
                continue;
            };
            let (Some(ux), Some(uy)) = (Axis::unit(self.p.scales.0, x), Axis::unit(self.p.scales.1, y))
            else {
                continue;
            };
            let (px, py) = self.px((ux, uy));
            let (w, h) = text_size(t, NOTE_FONT);
            let (w, h) = (w as f64, h as f64);
            let gap = MARKER + 2.0;
            let mut at = Vec::new();
            for far in [0.0, h + 2.0] {
                at.extend([
                    (px + gap, py - gap - h - far),
                    (px + gap, py + gap + far),
                    (px - gap - w, py - gap - h - far),
                    (px - gap - w, py + gap + far),
                    (px - w / 2.0, py - gap - h - far),
                    (px - w / 2.0, py + gap + far),
                    (px + gap + far, py - h / 2.0),
                    (px - gap - w - far, py - h / 2.0),
                ]);
            }
            let spots: Vec<PixelBox> = at
                .into_iter()
                .map(|(x0, y0)| PixelBox {
                    x0,
                    y0,
                    x1: x0 + w,
                    y1: y0 + h,
                })
                .collect();
            let f = self.frame;
            let inside = |b: &PixelBox| b.x0 >= f.x0 && b.x1 <= f.x1 && b.y0 >= f.y0 && b.y1 <= f.y1;
            let free = |b: &PixelBox, lines: bool| {
                inside(b)
                    && !markers.iter().any(|o| o.intersects(b))
                    && !notes.iter().any(|n| n.0.intersects(&b.grown(3.0)))
                    && (!lines || !segments.iter().any(|s| b.touches_segment(s.0, s.1)))
            };
            let b = spots
                .iter()
                .find(|b| free(b, true))
                .or_else(|| spots.iter().find(|b| free(b, false)))
                .or_else(|| {
                    let covered = |b: &PixelBox| -> f64 {
                        markers
                            .iter()
                            .chain(notes.iter().map(|n| &n.0))
                            .map(|o| {
                                (b.x1.min(o.x1) - b.x0.max(o.x0)).max(0.0)
                                    * (b.y1.min(o.y1) - b.y0.max(o.y0)).max(0.0)
                            })
                            .sum()
                    };
                    spots
                        .iter()
                        .filter(|b| inside(b))
                        .min_by(|a, b| covered(a).total_cmp(&covered(b)))
                })
                .copied()
                .unwrap_or(spots[0]);
            notes.push((b, (b.x0, (b.y0 + b.y1) / 2.0), *si, t.as_str()));
        }
        self.notes = notes;
    }

    /// Each curve point's marker box.
    fn marker_boxes(&self) -> Vec<PixelBox> {
        let r = MARKER + 1.0;
        self.curves
            .iter()
            .flatten()
            .map(|&(x, y)| PixelBox {
                x0: x - r,
                y0: y - r,
                x1: x + r,
                y1: y + r,
            })
            .collect()
    }

    /// The pixel boxes of markers and notes, and the line segments.
    #[allow(clippy::type_complexity)]
    fn obstacles(&self) -> (Vec<PixelBox>, Vec<((f64, f64), (f64, f64))>) {
        let mut boxes = self.marker_boxes();
        boxes.extend(self.notes.iter().map(|n| n.0));
        let segments = self
            .curves
            .iter()
            .flat_map(|c| c.windows(2).map(|w| (w[0], w[1])))
            .collect();
        (boxes, segments)
    }
}

/// The legend box of `size` in the first inner corner of `frame` (top
/// right, top left, bottom right, bottom left; 10 px in) that touches none
/// of `boxes` and `segments`.
#[allow(clippy::type_complexity)]
fn place_legend(
    frame: PixelBox,
    size: (f64, f64),
    boxes: &[PixelBox],
    segments: &[((f64, f64), (f64, f64))],
) -> Option<PixelBox> {
    let inset = 10.0;
    let (w, h) = size;
    if w + 2.0 * inset > frame.x1 - frame.x0 || h + 2.0 * inset > frame.y1 - frame.y0 {
        return None;
    }
    let left = frame.x0 + inset;
    let right = frame.x1 - inset - w;
    let top = frame.y0 + inset;
    let bottom = frame.y1 - inset - h;
    [(right, top), (left, top), (right, bottom), (left, bottom)]
        .into_iter()
        .map(|(x0, y0)| PixelBox {
            x0,
            y0,
            x1: x0 + w,
            y1: y0 + h,
        })
        .find(|b| {
            // A few pixels of clearance around the box.
            let c = b.grown(3.0);
            !boxes.iter().any(|o| o.intersects(&c)) && !segments.iter().any(|s| c.touches_segment(s.0, s.1))
        })
}

/// Draws marker `kind` at `(x, y)`.
fn marker<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    kind: usize,
    (x, y): (f64, f64),
    colour: &RGBColor,
) -> Result<(), String> {
    let r = MARKER;
    let fill = colour.filled();
    let (xi, yi) = (x.round() as i32, y.round() as i32);
    let poly = |pts: Vec<(f64, f64)>| {
        Polygon::new(
            pts.into_iter()
                .map(|(dx, dy)| ((x + dx).round() as i32, (y + dy).round() as i32))
                .collect::<Vec<_>>(),
            fill,
        )
    };
    match kind % 6 {
        0 => area.draw(&Circle::new((xi, yi), r.round() as i32, fill)),
        1 => area.draw(&poly(vec![(-r, -r), (r, -r), (r, r), (-r, r)])),
        2 => area.draw(&poly(vec![
            (0.0, -1.25 * r),
            (1.15 * r, 0.85 * r),
            (-1.15 * r, 0.85 * r),
        ])),
        3 => area.draw(&poly(vec![
            (0.0, -1.3 * r),
            (1.3 * r, 0.0),
            (0.0, 1.3 * r),
            (-1.3 * r, 0.0),
        ])),
        4 => area.draw(&poly(vec![
            (0.0, 1.25 * r),
            (1.15 * r, -0.85 * r),
            (-1.15 * r, -0.85 * r),
        ])),
        _ => {
            let s = ShapeStyle::from(colour).stroke_width(2);
            area.draw(&PathElement::new(vec![(xi - 4, yi - 4), (xi + 4, yi + 4)], s))
                .map_err(err)?;
            area.draw(&PathElement::new(vec![(xi - 4, yi + 4), (xi + 4, yi - 4)], s))
        }
    }
    .map_err(err)
}

impl Drawing for Layout<'_> {
    fn size(&self) -> (u32, u32) {
        SIZE
    }

    fn draw<DB: DrawingBackend>(&self, area: &DrawingArea<DB, Shift>) -> Result<(), String> {
        let f = self.frame;
        let (fx0, fy0, fx1, fy1) = f.rounded();
        let grid = RGBColor(225, 225, 225);
        let minor_grid = RGBColor(242, 242, 242);
        let axis_style = ShapeStyle::from(&INK).stroke_width(1);
        // Grid lines and ticks; minor ones first.
        for (axis, horizontal) in [(&self.x, false), (&self.y, true)] {
            for (values, colour, len) in [
                (&axis.ticks.minor, minor_grid, TICK / 2),
                (&axis.ticks.major, grid, TICK),
            ] {
                for &v in values.iter() {
                    let t = axis.frac(v);
                    if !(-1e-9..=1.0 + 1e-9).contains(&t) {
                        continue;
                    }
                    if horizontal {
                        let py = (f.y1 - t * (f.y1 - f.y0)).round() as i32;
                        area.draw(&PathElement::new(vec![(fx0, py), (fx1, py)], colour))
                            .map_err(err)?;
                        area.draw(&PathElement::new(vec![(fx0 - len, py), (fx0, py)], axis_style))
                            .map_err(err)?;
                    } else {
                        let px = (f.x0 + t * (f.x1 - f.x0)).round() as i32;
                        area.draw(&PathElement::new(vec![(px, fy0), (px, fy1)], colour))
                            .map_err(err)?;
                        area.draw(&PathElement::new(vec![(px, fy1), (px, fy1 + len)], axis_style))
                            .map_err(err)?;
                    }
                }
            }
        }
        area.draw(&Rectangle::new([(fx0, fy0), (fx1, fy1)], axis_style))
            .map_err(err)?;
        // Tick labels, axis titles and the title.
        let xs = self
            .x
            .ticks
            .major
            .iter()
            .map(|&v| (f.x0 + self.x.frac(v) * (f.x1 - f.x0)).round() as i32);
        let ys = self
            .y
            .ticks
            .major
            .iter()
            .map(|&v| (f.y1 - self.y.frac(v) * (f.y1 - f.y0)).round() as i32);
        let fr = (fx0, fy0, fx1, fy1);
        tick_labels(
            area,
            fr,
            TICK,
            TICK_FONT,
            xs.zip(&self.x.ticks.labels),
            ys.zip(&self.y.ticks.labels),
        )?;
        let (wd, ht) = (SIZE.0 as i32, SIZE.1 as i32);
        titles(
            area,
            fr,
            ht,
            [self.p.xlabel, self.p.ylabel],
            LABEL_FONT,
            (self.p.title, wd / 2, TITLE_FONT),
        )?;
        // Curves: lines, then markers.
        for (k, c) in self.curves.iter().enumerate() {
            let colour = COLOURS[k % COLOURS.len()];
            let line: Vec<(i32, i32)> = c
                .iter()
                .map(|&(x, y)| (x.round() as i32, y.round() as i32))
                .collect();
            area.draw(&PathElement::new(line, ShapeStyle::from(&colour).stroke_width(2)))
                .map_err(err)?;
            for &i in &self.marked[k] {
                marker(area, k, c[i], &colour)?;
            }
        }
        for (_, at, si, t) in &self.notes {
            let colour = COLOURS[si % COLOURS.len()];
            text(
                area,
                t,
                (at.0.round() as i32, at.1.round() as i32),
                NOTE_FONT,
                Anchor(HPos::Left, VPos::Center),
                false,
                &colour,
            )?;
        }
        // Legend.
        if let Some(b) = self.legend {
            area.draw(&Rectangle::new(
                [(b.x0 as i32, b.y0 as i32), (b.x1 as i32, b.y1 as i32)],
                WHITE.filled(),
            ))
            .map_err(err)?;
            area.draw(&Rectangle::new(
                [(b.x0 as i32, b.y0 as i32), (b.x1 as i32, b.y1 as i32)],
                RGBColor(160, 160, 160),
            ))
            .map_err(err)?;
            let labelled = self
                .p
                .series
                .iter()
                .enumerate()
                .filter(|(_, s)| !s.label.is_empty());
            for (row, (k, s)) in labelled.enumerate() {
                let colour = COLOURS[k % COLOURS.len()];
                let cy = b.y0 + PAD + ROW * row as f64 + (ROW - 4.0) / 2.0;
                let (sx0, sx1) = (b.x0 + PAD, b.x0 + PAD + SAMPLE);
                area.draw(&PathElement::new(
                    vec![(sx0 as i32, cy as i32), (sx1 as i32, cy as i32)],
                    ShapeStyle::from(&colour).stroke_width(2),
                ))
                .map_err(err)?;
                marker(area, k, ((sx0 + sx1) / 2.0, cy), &colour)?;
                text(
                    area,
                    s.label,
                    ((sx1 + 8.0) as i32, cy as i32),
                    LEGEND_FONT,
                    Anchor(HPos::Left, VPos::Center),
                    false,
                    &INK,
                )?;
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn decode(png: &[u8]) -> (u32, u32, Vec<u8>) {
        let dec = png::Decoder::new(std::io::Cursor::new(png));
        let mut r = dec.read_info().expect("a PNG");
        let mut buf = vec![0; r.output_buffer_size()];
        let info = r.next_frame(&mut buf).expect("a frame");
        buf.truncate(info.buffer_size());
        (info.width, info.height, buf)
    }

    fn marker_boxes(l: &Layout) -> Vec<PixelBox> {
        l.curves
            .iter()
            .flatten()
            .map(|&(x, y)| PixelBox {
                x0: x - MARKER,
                y0: y - MARKER,
                x1: x + MARKER,
                y1: y + MARKER,
            })
            .collect()
    }

    #[test]
    fn png_decodes_with_its_size_and_has_ink() {
        let xy: Vec<(f64, f64)> = (0..50)
            .map(|i| (i as f64 * 2e-4, (i as f64 * 0.2).sin()))
            .collect();
        let mut out = Vec::new();
        line_plot(
            &mut out,
            Format::Png,
            "Load – displacement",
            "top displacement (m)",
            "reaction (MN)",
            &[Series {
                label: "crack stencils",
                xy: &xy,
            }],
        )
        .unwrap();
        let (w, h, px) = decode(&out);
        assert_eq!((w, h), SIZE);
        assert_eq!(px.len(), (w * h * 3) as usize);
        let dark = px.chunks(3).filter(|c| c.iter().all(|&v| v < 100)).count();
        let blue = px.chunks(3).filter(|c| c[2] > 150 && c[0] < 60).count();
        assert!(dark > 2000, "text and frame drawn: {dark} dark pixels");
        assert!(blue > 500, "the curve drawn in the first colour: {blue} pixels");
    }

    #[test]
    fn svg_keeps_text_case_brackets_and_unicode() {
        let xy = [(1e-3, 2.0), (2e-3, 4.0)];
        let mut out = Vec::new();
        plot(
            &mut out,
            Format::Svg,
            &Plot {
                title: "Δ against ν",
                xlabel: "crack opening Δ (µm)",
                ylabel: "reaction (MN)",
                series: &[Series {
                    label: "ν = 0.2 [paper]",
                    xy: &xy,
                }],
                scales: (Scale::Log, Scale::Linear),
                notes: &[(0, 1, "h=0.5".into())],
            },
        )
        .unwrap();
        let s = String::from_utf8(out).unwrap();
        assert!(s.starts_with("<svg"), "{}", &s[..40.min(s.len())]);
        for t in [
            "Δ against ν",
            "crack opening Δ (µm)",
            "reaction (MN)",
            "ν = 0.2 [paper]",
            "h=0.5",
            "10⁻³",
        ] {
            assert!(s.contains(t), "SVG lacks '{t}'");
        }
    }

    #[test]
    fn the_frame_keeps_zero_at_its_corner_and_all_points_inside() {
        let xy: Vec<(f64, f64)> = (0..=100)
            .map(|i| (i as f64 * 1e-4, 4.518 * (i as f64 / 100.0)))
            .collect();
        let series = [Series { label: "a", xy: &xy }];
        let p = Plot {
            title: "t",
            xlabel: "x (m)",
            ylabel: "y (MN)",
            series: &series,
            scales: (Scale::Linear, Scale::Linear),
            notes: &[],
        };
        let l = layout(&p);
        assert_eq!((l.x.lo, l.y.lo), (0.0, 0.0));
        assert_eq!(l.y.ticks.labels, ["0", "1", "2", "3", "4"]);
        assert_eq!(l.x.ticks.labels.last().unwrap(), "0.010");
        let f = l.frame;
        for &(x, y) in l.curves.iter().flatten() {
            assert!(x >= f.x0 - 1e-9 && x <= f.x1 + 1e-9 && y >= f.y0 - 1e-9 && y <= f.y1 + 1e-9);
        }
        // Markers thinned to at most MAX_MARKERS + 1, the last point marked.
        assert!(l.marked[0].len() <= MAX_MARKERS + 1);
        assert_eq!(*l.marked[0].last().unwrap(), 100);
    }

    #[test]
    fn legend_sits_where_no_point_is() {
        // A rising curve fills the bottom left and top right corners.
        let a: Vec<(f64, f64)> = (0..=20).map(|i| (i as f64, i as f64)).collect();
        let b: Vec<(f64, f64)> = (0..=20).map(|i| (i as f64, 0.9 * i as f64)).collect();
        let series = [
            Series {
                label: "most overloaded first",
                xy: &a,
            },
            Series {
                label: "all overloaded at once",
                xy: &b,
            },
        ];
        let p = Plot {
            title: "t",
            xlabel: "x",
            ylabel: "y",
            series: &series,
            scales: (Scale::Linear, Scale::Linear),
            notes: &[],
        };
        let l = layout(&p);
        let g = l.legend.expect("a legend");
        let f = l.frame;
        assert!(
            g.x0 >= f.x0 && g.x1 <= f.x1 && g.y0 >= f.y0 && g.y1 <= f.y1,
            "inside: {g:?} in {f:?}"
        );
        assert!(
            g.x0 < (f.x0 + f.x1) / 2.0 && g.y0 < (f.y0 + f.y1) / 2.0,
            "top left: {g:?}"
        );
        for m in marker_boxes(&l) {
            assert!(!m.intersects(&g), "legend {g:?} covers the marker {m:?}");
        }
        for c in &l.curves {
            for w in c.windows(2) {
                assert!(
                    !g.touches_segment(w[0], w[1]),
                    "legend {g:?} crosses the line {w:?}"
                );
            }
        }
    }

    #[test]
    fn legend_goes_outside_when_every_corner_has_data() {
        // Points in all four corners and the middle.
        let mut a = Vec::new();
        for i in 0..=10 {
            for j in 0..=10 {
                a.push((i as f64, j as f64));
            }
        }
        let series = [Series {
            label: "grid",
            xy: &a,
        }];
        let p = Plot {
            title: "t",
            xlabel: "x",
            ylabel: "y",
            series: &series,
            scales: (Scale::Log, Scale::Log),
            notes: &[],
        };
        let l = layout(&p);
        let g = l.legend.expect("a legend");
        assert!(
            g.x0 > l.frame.x1,
            "outside on the right: {g:?}, frame {:?}",
            l.frame
        );
        assert!(g.x1 <= SIZE.0 as f64);
        for m in marker_boxes(&l) {
            assert!(!m.intersects(&g));
        }
    }

    #[test]
    fn log_axes_span_decades_and_drop_non_positive_values() {
        let xy = [(0.0, 1.0), (0.02, 0.018), (0.5, 3e-4), (4.0, -1.0)];
        let series = [Series { label: "", xy: &xy }];
        let p = Plot {
            title: "",
            xlabel: "h",
            ylabel: "Err",
            series: &series,
            scales: (Scale::Log, Scale::Log),
            notes: &[],
        };
        let l = layout(&p);
        assert_eq!(l.curves[0].len(), 2, "points with x or y <= 0 left out");
        assert_eq!(l.x.ticks.major, [-2.0, -1.0, 0.0]);
        // Fewer than two decades inside: widened to whole decades.
        let xy = [(1.2, 2.0), (3.5, 8.0)];
        let series = [Series { label: "", xy: &xy }];
        let p = Plot { series: &series, ..p };
        let l = layout(&p);
        assert_eq!(l.x.ticks.major, [0.0, 1.0]);
        assert_eq!(l.x.ticks.labels, ["10⁰", "10¹"]);
        assert!(l.legend.is_none());
    }
}
