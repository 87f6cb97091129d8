//! Pictures drawn by the project: line plots (load-displacement curves) and
//! crack patterns (particles, broken bonds marked at their midpoints, as in
//! the paper's Fig. 10).

use super::raster::{Canvas, Rgb};
use std::io::Write;

const WHITE: Rgb = [255, 255, 255];
const BLACK: Rgb = [0, 0, 0];
const GREY: Rgb = [150, 150, 150];
const RED: Rgb = [210, 20, 20];
/// Series colours in order.
pub const COLOURS: [Rgb; 6] = [
    [20, 60, 200],
    [210, 20, 20],
    [20, 150, 40],
    [160, 80, 0],
    [130, 40, 160],
    [0, 140, 150],
];

/// One curve.
pub struct Series<'a> {
    /// Legend text.
    pub label: &'a str,
    /// Points.
    pub xy: &'a [(f64, f64)],
}

/// Axis scaling of [`plot`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Scale {
    /// Linear, from zero.
    Linear,
    /// Base-10 logarithmic (non-positive values are left out).
    Log,
}

/// A number as axis text: 3 significant digits.
fn tick(v: f64) -> String {
    if v == 0.0 {
        return "0".into();
    }
    let a = v.abs();
    if (1e-2..1e4).contains(&a) {
        let s = format!("{v:.3}");
        s.trim_end_matches('0').trim_end_matches('.').to_string()
    } else {
        format!("{v:.2e}")
    }
}

/// Writes a PNG line plot of `series` with axis titles and a legend
/// (linear axes from zero).
pub fn line_plot(
    w: &mut dyn Write,
    title: &str,
    xlabel: &str,
    ylabel: &str,
    series: &[Series],
) -> std::io::Result<()> {
    plot(
        w,
        title,
        xlabel,
        ylabel,
        series,
        (Scale::Linear, Scale::Linear),
        &[],
    )
}

/// As [`line_plot`] with a scale per axis and optional text at points:
/// `(series index, point index, text)`.
pub fn plot(
    w: &mut dyn Write,
    title: &str,
    xlabel: &str,
    ylabel: &str,
    series: &[Series],
    scales: (Scale, Scale),
    notes: &[(usize, usize, String)],
) -> std::io::Result<()> {
    let tx = |v: f64| if scales.0 == Scale::Log { v.log10() } else { v };
    let ty = |v: f64| if scales.1 == Scale::Log { v.log10() } else { v };
    let ok = |x: f64, y: f64| {
        (scales.0 == Scale::Linear || x > 0.0)
            && (scales.1 == Scale::Linear || y > 0.0)
            && x.is_finite()
            && y.is_finite()
    };
    let owned: Vec<Vec<(f64, f64)>> = series
        .iter()
        .map(|s| {
            s.xy.iter()
                .filter(|p| ok(p.0, p.1))
                .map(|&(x, y)| (tx(x), ty(y)))
                .collect()
        })
        .collect();
    let series: Vec<Series> = series
        .iter()
        .zip(&owned)
        .map(|(s, xy)| Series { label: s.label, xy })
        .collect();
    let series = &series[..];
    let (wd, ht) = (900usize, 600usize);
    let (l, r, t, b) = (110.0, 60.0, 50.0, 80.0);
    let mut c = Canvas::new(wd, ht, WHITE);
    let all = series.iter().flat_map(|s| s.xy.iter());
    let (mut x0, mut x1, mut y0, mut y1) =
        (f64::INFINITY, f64::NEG_INFINITY, f64::INFINITY, f64::NEG_INFINITY);
    for &(x, y) in all {
        if x.is_finite() && y.is_finite() {
            x0 = x0.min(x);
            x1 = x1.max(x);
            y0 = y0.min(y);
            y1 = y1.max(y);
        }
    }
    if !x0.is_finite() {
        (x0, x1, y0, y1) = (0.0, 1.0, 0.0, 1.0);
    }
    // Linear axes from zero; values within 1e-9 of the range of zero count
    // as zero. Log axes span whole decades.
    if scales.0 == Scale::Linear {
        x0 = x0.min(0.0);
    } else {
        x0 = x0.floor();
        x1 = x1.ceil();
    }
    if scales.1 == Scale::Linear {
        y0 = y0.min(0.0);
        if y0.abs() < 1e-9 * (y1 - y0).abs() {
            y0 = 0.0;
        }
    } else {
        y0 = y0.floor();
        y1 = y1.ceil();
    }
    if x1 <= x0 {
        x1 = x0 + 1.0;
    }
    if y1 <= y0 {
        y1 = y0 + 1.0;
    }
    let y1p = if scales.1 == Scale::Log {
        y1
    } else {
        y1 + 0.05 * (y1 - y0)
    };
    let lab = |v: f64, sc: Scale| {
        if sc == Scale::Log {
            tick(10f64.powf(v))
        } else {
            tick(v)
        }
    };
    let pw = wd as f64 - l - r;
    let ph = ht as f64 - t - b;
    let px = |x: f64| l + (x - x0) / (x1 - x0) * pw;
    let py = |y: f64| t + ph - (y - y0) / (y1p - y0) * ph;
    // Frame, ticks and tick labels.
    c.line(l, t, l, t + ph, 1.0, BLACK);
    c.line(l, t + ph, l + pw, t + ph, 1.0, BLACK);
    for k in 0..=4 {
        let fx = x0 + (x1 - x0) * k as f64 / 4.0;
        let fy = y0 + (y1p - y0) * k as f64 / 4.0;
        let (sx, sy) = (px(fx), py(fy));
        c.line(sx, t + ph, sx, t + ph + 6.0, 1.0, BLACK);
        c.line(l - 6.0, sy, l, sy, 1.0, BLACK);
        let tx = lab(fx, scales.0);
        c.text(
            sx as i64 - Canvas::text_width(&tx, 2) / 2,
            (t + ph + 12.0) as i64,
            2,
            &tx,
            BLACK,
        );
        let ty = lab(fy, scales.1);
        c.text(
            l as i64 - 10 - Canvas::text_width(&ty, 2),
            sy as i64 - 7,
            2,
            &ty,
            BLACK,
        );
    }
    c.text(
        (l + pw / 2.0) as i64 - Canvas::text_width(xlabel, 2) / 2,
        ht as i64 - 30,
        2,
        xlabel,
        BLACK,
    );
    c.text(10, 12, 2, ylabel, BLACK);
    c.text(
        (l + pw / 2.0) as i64 - Canvas::text_width(title, 2) / 2 + 80,
        12,
        2,
        title,
        BLACK,
    );
    for (k, s) in series.iter().enumerate() {
        let col = COLOURS[k % COLOURS.len()];
        for w2 in s.xy.windows(2) {
            c.line(px(w2[0].0), py(w2[0].1), px(w2[1].0), py(w2[1].1), 2.0, col);
        }
        for p in s.xy {
            c.dot(px(p.0), py(p.1), 3.0, col);
        }
        let ly = t as i64 + 10 + 22 * k as i64;
        let widest = series
            .iter()
            .map(|s| Canvas::text_width(s.label, 2))
            .max()
            .unwrap_or(0);
        let lx = (l + pw) as i64 - widest - 50;
        c.line(
            lx as f64,
            ly as f64 + 7.0,
            lx as f64 + 30.0,
            ly as f64 + 7.0,
            3.0,
            col,
        );
        c.text(lx + 40, ly, 2, s.label, BLACK);
    }
    for (si, pi, text) in notes {
        if let Some(p) = series.get(*si).and_then(|s| s.xy.get(*pi)) {
            c.text(
                px(p.0) as i64 + 5,
                py(p.1) as i64 - 16,
                1,
                text,
                COLOURS[si % COLOURS.len()],
            );
        }
    }
    c.write_png(w)
}

/// Writes a PNG of the lattice: particles as grey dots, each broken bond as
/// a red tick across its midpoint (perpendicular to the bond).
pub fn crack_picture(
    w: &mut dyn Write,
    title: &str,
    points: &[[f64; 2]],
    broken: &[([f64; 2], [f64; 2])],
) -> std::io::Result<()> {
    let (mut x0, mut x1, mut y0, mut y1) =
        (f64::INFINITY, f64::NEG_INFINITY, f64::INFINITY, f64::NEG_INFINITY);
    for p in points {
        x0 = x0.min(p[0]);
        x1 = x1.max(p[0]);
        y0 = y0.min(p[1]);
        y1 = y1.max(p[1]);
    }
    let size = 800.0;
    let margin = 30.0;
    let scale = (size - 2.0 * margin) / (x1 - x0).max(y1 - y0).max(f64::MIN_POSITIVE);
    let wd = ((x1 - x0) * scale + 2.0 * margin).ceil() as usize;
    let ht = ((y1 - y0) * scale + 2.0 * margin).ceil() as usize + 30;
    let mut c = Canvas::new(wd, ht, WHITE);
    let px = |x: f64| margin + (x - x0) * scale;
    let py = |y: f64| ht as f64 - margin - (y - y0) * scale;
    let r = (0.12 * scale * (x1 - x0).max(y1 - y0) / (points.len() as f64).sqrt()).clamp(0.8, 3.0);
    for p in points {
        c.dot(px(p[0]), py(p[1]), r, GREY);
    }
    for (a, b) in broken {
        let (mx, my) = (0.5 * (a[0] + b[0]), 0.5 * (a[1] + b[1]));
        let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
        // Perpendicular tick, 60 % of the bond length.
        let (tx, ty) = (-dy * 0.3, dx * 0.3);
        c.line(px(mx - tx), py(my - ty), px(mx + tx), py(my + ty), 2.0, RED);
    }
    c.text(10, 8, 2, title, BLACK);
    c.write_png(w)
}
