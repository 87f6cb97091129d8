//! Crack pictures: the particles coloured by damage or displacement, the
//! broken bonds as short dark ticks across their midpoints (as in the
//! paper's Fig. 10), the domain's outline with its notches and holes, axes
//! in metres and a colour bar.

use super::ticks::linear_ticks;
use super::{err, render, text, text_size, tick_labels, titles, Anchor, Drawing, Format, INK};
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, VPos};
use std::io::Write;

/// What the particles' colour shows.
#[derive(Debug, Clone, Copy)]
pub enum ColourBy<'a> {
    /// The fraction of each particle's bonds that are broken (see
    /// [`damage`]), on a fixed 0..1 scale.
    Damage(&'a [f64]),
    /// Each particle's displacement magnitude in metres (see
    /// [`magnitudes`]), from 0 to the largest.
    Displacement(&'a [f64]),
}

impl<'a> ColourBy<'a> {
    fn values(&self) -> &'a [f64] {
        match *self {
            ColourBy::Damage(v) | ColourBy::Displacement(v) => v,
        }
    }
    fn label(&self) -> &'static str {
        match self {
            ColourBy::Damage(_) => "damage (fraction of bonds broken)",
            ColourBy::Displacement(_) => "displacement |u| (m)",
        }
    }
    /// The colour scale's range.
    fn range(&self) -> (f64, f64) {
        match self {
            ColourBy::Damage(_) => (0.0, 1.0),
            ColourBy::Displacement(v) => {
                let m = v.iter().copied().filter(|x| x.is_finite()).fold(0.0, f64::max);
                (0.0, if m > 0.0 { m } else { 1.0 })
            }
        }
    }
    /// The colour of `t` in 0..1.
    fn colour(&self, t: f64) -> RGBColor {
        // Damage: light grey (intact) through orange to dark red (all
        // bonds broken). Displacement: the viridis scale.
        const DAMAGE: [(u8, u8, u8); 5] = [
            (200, 200, 200),
            (253, 174, 97),
            (244, 109, 67),
            (215, 48, 39),
            (120, 0, 20),
        ];
        const VIRIDIS: [(u8, u8, u8); 5] = [
            (68, 1, 84),
            (59, 82, 139),
            (33, 145, 140),
            (94, 201, 98),
            (253, 231, 37),
        ];
        let stops = match self {
            ColourBy::Damage(_) => &DAMAGE,
            ColourBy::Displacement(_) => &VIRIDIS,
        };
        let t = if t.is_finite() { t.clamp(0.0, 1.0) } else { 0.0 };
        let s = t * (stops.len() - 1) as f64;
        let i = (s.floor() as usize).min(stops.len() - 2);
        let f = s - i as f64;
        let mix = |a: u8, b: u8| (a as f64 + f * (b as f64 - a as f64)).round() as u8;
        let (a, b) = (stops[i], stops[i + 1]);
        RGBColor(mix(a.0, b.0), mix(a.1, b.1), mix(a.2, b.2))
    }
}

/// An axis-aligned rectangle `[x0, x1] x [y0, y1]` in metres.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Rect {
    /// Left.
    pub x0: f64,
    /// Bottom.
    pub y0: f64,
    /// Right.
    pub x1: f64,
    /// Top.
    pub y1: f64,
}

impl Rect {
    /// From `[x0, y0, x1, y1]`.
    pub fn from_array(a: [f64; 4]) -> Rect {
        Rect {
            x0: a[0],
            y0: a[1],
            x1: a[2],
            y1: a[3],
        }
    }
    fn width(&self) -> f64 {
        self.x1 - self.x0
    }
    fn height(&self) -> f64 {
        self.y1 - self.y0
    }
    fn area(&self) -> f64 {
        self.width() * self.height()
    }
}

/// The material region of a generated scene: a rectangle less its notches
/// (cut in from one side) and holes (inside).
#[derive(Debug, Clone, PartialEq)]
pub struct Outline {
    /// The plate.
    pub outer: Rect,
    /// Notches: one side of each lies on a side of the plate.
    pub notches: Vec<Rect>,
    /// Holes strictly inside the plate.
    pub holes: Vec<Rect>,
}

/// What [`crack_picture`] draws.
pub struct CrackPicture<'a> {
    /// Title: the stage (load fraction, applied displacement, broken bonds).
    pub title: &'a str,
    /// Particle positions (m).
    pub points: &'a [[f64; 2]],
    /// Particle colours: one value per point.
    pub colour: ColourBy<'a>,
    /// Broken bonds by their two end points.
    pub broken: &'a [([f64; 2], [f64; 2])],
    /// The scene's outline with its notches and holes, for a generated
    /// geometry; without it the axes frame the particles.
    pub outline: Option<&'a Outline>,
}

/// The fraction of each of `n` particles' bonds that is in `broken`
/// (`bonds[b]` joins particles `bonds[b][0]` and `bonds[b][1]`; a particle
/// without bonds has damage 0).
pub fn damage(n: usize, bonds: &[[u32; 2]], broken: &[u32]) -> Vec<f64> {
    let mut all = vec![0u32; n];
    let mut cut = vec![0u32; n];
    for b in bonds {
        for &p in b {
            if let Some(c) = all.get_mut(p as usize) {
                *c += 1;
            }
        }
    }
    for &b in broken {
        if let Some(pair) = bonds.get(b as usize) {
            for &p in pair {
                if let Some(c) = cut.get_mut(p as usize) {
                    *c += 1;
                }
            }
        }
    }
    all.iter()
        .zip(&cut)
        .map(|(&a, &c)| if a == 0 { 0.0 } else { c as f64 / a as f64 })
        .collect()
}

/// The length of each displacement.
pub fn magnitudes(u: &[[f64; 2]]) -> Vec<f64> {
    u.iter().map(|d| d[0].hypot(d[1])).collect()
}

/// Writes the crack picture `c` as `format`. An error if the colour values
/// are not one per particle.
pub fn crack_picture(w: &mut dyn Write, format: Format, c: &CrackPicture) -> std::io::Result<()> {
    if c.colour.values().len() != c.points.len() {
        return Err(std::io::Error::new(
            std::io::ErrorKind::InvalidInput,
            format!(
                "crack picture '{}': {} colour values for {} particles",
                c.title,
                c.colour.values().len(),
                c.points.len()
            ),
        ));
    }
    render(w, format, &CrackLayout::new(c))
}

const TITLE_FONT: f64 = 22.0;
const LABEL_FONT: f64 = 19.0;
const TICK_FONT: f64 = 16.0;
const SMALL_FONT: f64 = 15.0;
const TICK: i32 = 7;
/// The longer side of the domain on the picture (pixels).
const PLOT_PX: f64 = 700.0;
/// Colour bar width (pixels).
const BAR: f64 = 22.0;

/// Pixel geometry of a crack picture.
struct CrackLayout<'a> {
    c: &'a CrackPicture<'a>,
    size: (u32, u32),
    /// The region shown, in metres.
    view: Rect,
    /// Its frame on the picture.
    frame: super::PixelBox,
}

impl<'a> CrackLayout<'a> {
    fn new(c: &'a CrackPicture<'a>) -> CrackLayout<'a> {
        let outer = c.outline.map(|d| d.outer).unwrap_or_else(|| {
            let mut r = Rect {
                x0: f64::INFINITY,
                y0: f64::INFINITY,
                x1: f64::NEG_INFINITY,
                y1: f64::NEG_INFINITY,
            };
            for p in c.points {
                r = Rect {
                    x0: r.x0.min(p[0]),
                    y0: r.y0.min(p[1]),
                    x1: r.x1.max(p[0]),
                    y1: r.y1.max(p[1]),
                };
            }
            if !r.x0.is_finite() {
                r = Rect::from_array([0.0, 0.0, 1.0, 1.0]);
            }
            r
        });
        // A margin of 3 % of the longer side around the domain.
        let m = 0.03 * outer.width().max(outer.height()).max(f64::MIN_POSITIVE);
        let view = Rect {
            x0: outer.x0 - m,
            y0: outer.y0 - m,
            x1: outer.x1 + m,
            y1: outer.y1 + m,
        };
        let scale = PLOT_PX / view.width().max(view.height());
        let (pw, ph) = (
            (view.width() * scale).max(150.0),
            (view.height() * scale).max(150.0),
        );
        let yw = linear_ticks(view.y0, view.y1, 5)
            .labels
            .iter()
            .map(|s| text_size(s, TICK_FONT).0)
            .max()
            .unwrap_or(0) as f64;
        let lh = text_size("Xg", LABEL_FONT).1 as f64;
        let left = 16.0 + lh + 12.0 + yw + 2.0 * TICK as f64;
        let top =
            16.0 + text_size("Xg", TITLE_FONT).1 as f64 * if c.title.is_empty() { 0.0 } else { 1.0 } + 16.0;
        let bottom = 14.0 + lh + 10.0 + text_size("0", TICK_FONT).1 as f64 + 2.0 * TICK as f64;
        let (bmin, bmax) = c.colour.range();
        let bar_labels = linear_ticks(bmin, bmax, 5).labels;
        let bw = bar_labels
            .iter()
            .map(|s| text_size(s, TICK_FONT).0)
            .max()
            .unwrap_or(0) as f64;
        let legend_w = text_size("broken bond", SMALL_FONT).0 as f64 + 30.0;
        let right = (30.0 + BAR + TICK as f64 + 6.0 + bw + 12.0 + lh + 16.0).max(30.0 + legend_w + 16.0);
        let frame = super::PixelBox {
            x0: left,
            y0: top,
            x1: left + pw,
            y1: top + ph,
        };
        CrackLayout {
            c,
            size: (
                (left + pw + right).ceil() as u32,
                (top + ph + bottom).ceil() as u32,
            ),
            view,
            frame,
        }
    }

    /// Pixel of a point in metres.
    fn px(&self, p: [f64; 2]) -> (f64, f64) {
        let (v, f) = (&self.view, &self.frame);
        (
            f.x0 + (p[0] - v.x0) / v.width() * (f.x1 - f.x0),
            f.y1 - (p[1] - v.y0) / v.height() * (f.y1 - f.y0),
        )
    }

    fn ipx(&self, p: [f64; 2]) -> (i32, i32) {
        let (x, y) = self.px(p);
        (x.round() as i32, y.round() as i32)
    }

    /// Pixels per metre.
    fn scale(&self) -> f64 {
        (self.frame.x1 - self.frame.x0) / self.view.width()
    }
}

/// Fills the pixel rectangle with corners `a` and `b` white, hatched by
/// grey diagonals 6 px apart.
fn hatch<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    a: (i32, i32),
    b: (i32, i32),
) -> Result<(), String> {
    let (x0, x1) = (a.0.min(b.0), a.0.max(b.0));
    let (y0, y1) = (a.1.min(b.1), a.1.max(b.1));
    area.draw(&Rectangle::new([(x0, y0), (x1, y1)], WHITE.filled()))
        .map_err(err)?;
    let grey = ShapeStyle::from(&HATCH).stroke_width(1);
    // Lines x - (y1 - y) = k: from the bottom edge up and to the right.
    let mut k = x0 - (y1 - y0);
    while k <= x1 {
        let (sx, sy) = (k.max(x0), y1 - (k.max(x0) - k));
        let (ex, ey) = ((k + (y1 - y0)).min(x1), y1 - ((k + (y1 - y0)).min(x1) - k));
        if ex > sx {
            area.draw(&PathElement::new(vec![(sx, sy), (ex, ey)], grey))
                .map_err(err)?;
        }
        k += 6;
    }
    Ok(())
}

/// The hatching of cut-outs.
const HATCH: RGBColor = RGBColor(120, 120, 120);

impl Drawing for CrackLayout<'_> {
    fn size(&self) -> (u32, u32) {
        self.size
    }

    fn draw<DB: DrawingBackend>(&self, area: &DrawingArea<DB, Shift>) -> Result<(), String> {
        let c = self.c;
        let (fx0, fy0, fx1, fy1) = self.frame.rounded();
        let axis = ShapeStyle::from(&INK).stroke_width(1);
        // Frame, ticks and their labels (metres).
        area.draw(&Rectangle::new([(fx0, fy0), (fx1, fy1)], axis))
            .map_err(err)?;
        let xt = linear_ticks(self.view.x0, self.view.x1, 5);
        let yt = linear_ticks(self.view.y0, self.view.y1, 5);
        let xs: Vec<i32> = xt.major.iter().map(|&v| self.ipx([v, self.view.y0]).0).collect();
        let ys: Vec<i32> = yt.major.iter().map(|&v| self.ipx([self.view.x0, v]).1).collect();
        for &x in &xs {
            area.draw(&PathElement::new(vec![(x, fy1), (x, fy1 + TICK)], axis))
                .map_err(err)?;
        }
        for &y in &ys {
            area.draw(&PathElement::new(vec![(fx0 - TICK, y), (fx0, y)], axis))
                .map_err(err)?;
        }
        let f = (fx0, fy0, fx1, fy1);
        tick_labels(
            area,
            f,
            TICK,
            TICK_FONT,
            xs.into_iter().zip(&xt.labels),
            ys.into_iter().zip(&yt.labels),
        )?;
        let (wd, ht) = (self.size.0 as i32, self.size.1 as i32);
        let lh = text_size("Xg", LABEL_FONT).1;
        titles(
            area,
            f,
            ht,
            ["x (m)", "y (m)"],
            LABEL_FONT,
            (c.title, (fx0 + fx1) / 2, TITLE_FONT),
        )?;
        // The cut-outs hatched under the particles; the outline and the
        // cut-outs' faces over them.
        let edge = ShapeStyle::from(&RGBColor(40, 40, 40)).stroke_width(2);
        if let Some(d) = c.outline {
            for cut in d.notches.iter().chain(&d.holes) {
                let r = *cut;
                hatch(area, self.ipx([r.x0, r.y1]), self.ipx([r.x1, r.y0]))?;
            }
        }
        // Particles.
        let n = c.points.len().max(1) as f64;
        let area_m2 = c
            .outline
            .map(|d| d.outer.area() - d.notches.iter().chain(&d.holes).map(|h| h.area()).sum::<f64>())
            .unwrap_or(self.view.width() * self.view.height());
        let spacing_px = (area_m2 / n).sqrt() * self.scale();
        let r = (0.32 * spacing_px).clamp(1.0, 6.0).round() as i32;
        let (lo, hi) = c.colour.range();
        for (p, &v) in c.points.iter().zip(c.colour.values()) {
            let col = c.colour.colour((v - lo) / (hi - lo));
            area.draw(&Circle::new(self.ipx(*p), r, col.filled()))
                .map_err(err)?;
        }
        // Broken bonds: a dark tick across the midpoint, perpendicular to
        // the bond, 70 % of its length (they line up along the crack).
        let bond_style = ShapeStyle::from(&INK).stroke_width(2);
        for (a, b) in c.broken {
            let m = [0.5 * (a[0] + b[0]), 0.5 * (a[1] + b[1])];
            let t = [-(b[1] - a[1]) * 0.35, (b[0] - a[0]) * 0.35];
            area.draw(&PathElement::new(
                vec![
                    self.ipx([m[0] - t[0], m[1] - t[1]]),
                    self.ipx([m[0] + t[0], m[1] + t[1]]),
                ],
                bond_style,
            ))
            .map_err(err)?;
        }
        if let Some(d) = c.outline {
            let o = d.outer;
            area.draw(&Rectangle::new(
                [self.ipx([o.x0, o.y1]), self.ipx([o.x1, o.y0])],
                edge,
            ))
            .map_err(err)?;
            for cut in d.notches.iter().chain(&d.holes) {
                let r = *cut;
                // The cut's faces inside the plate (a notch's open side, on
                // the plate's edge, is white: the plate's edge has a gap).
                let corners = [[r.x0, r.y0], [r.x1, r.y0], [r.x1, r.y1], [r.x0, r.y1]];
                for k in 0..4 {
                    let (p, q) = (corners[k], corners[(k + 1) % 4]);
                    let on_edge = (p[0] == q[0] && (p[0] == o.x0 || p[0] == o.x1))
                        || (p[1] == q[1] && (p[1] == o.y0 || p[1] == o.y1));
                    let style = if on_edge {
                        ShapeStyle::from(&WHITE).stroke_width(2)
                    } else {
                        edge
                    };
                    area.draw(&PathElement::new(vec![self.ipx(p), self.ipx(q)], style))
                        .map_err(err)?;
                }
            }
        }
        // Colour bar: a gradient with ticks, its label rotated beside it.
        let bx0 = fx1 + 30;
        let bx1 = bx0 + BAR as i32;
        let (by0, by1) = (fy0, fy0 + ((fy1 - fy0) as f64 * 0.75) as i32);
        for y in by0..by1 {
            let t = (by1 - y) as f64 / (by1 - by0) as f64;
            area.draw(&PathElement::new(vec![(bx0, y), (bx1, y)], c.colour.colour(t)))
                .map_err(err)?;
        }
        area.draw(&Rectangle::new([(bx0, by0), (bx1, by1)], axis))
            .map_err(err)?;
        let bt = linear_ticks(lo, hi, 5);
        let mut label_right = bx1;
        for (v, l) in bt.major.iter().zip(&bt.labels) {
            let y = by1 - ((v - lo) / (hi - lo) * (by1 - by0) as f64).round() as i32;
            area.draw(&PathElement::new(vec![(bx1, y), (bx1 + TICK, y)], axis))
                .map_err(err)?;
            text(
                area,
                l,
                (bx1 + TICK + 6, y),
                TICK_FONT,
                Anchor(HPos::Left, VPos::Center),
                false,
                &INK,
            )?;
            label_right = label_right.max(bx1 + TICK + 6 + text_size(l, TICK_FONT).0);
        }
        text(
            area,
            c.colour.label(),
            (label_right + 12 + lh / 2, (by0 + by1) / 2),
            LABEL_FONT,
            Anchor(HPos::Center, VPos::Center),
            true,
            &INK,
        )?;
        // Key for the broken-bond ticks and the cut-outs, under the bar.
        let ky = by1 + 34;
        area.draw(&PathElement::new(
            vec![(bx0 + 11, ky - 8), (bx0 + 11, ky + 8)],
            bond_style,
        ))
        .map_err(err)?;
        text(
            area,
            "broken bond",
            (bx0 + 30, ky),
            SMALL_FONT,
            Anchor(HPos::Left, VPos::Center),
            false,
            &INK,
        )?;
        if c.outline
            .is_some_and(|d| !d.notches.is_empty() || !d.holes.is_empty())
        {
            let ky = ky + 28;
            hatch(area, (bx0 + 2, ky - 7), (bx0 + 20, ky + 7))?;
            area.draw(&Rectangle::new([(bx0 + 2, ky - 7), (bx0 + 20, ky + 7)], edge))
                .map_err(err)?;
            let what = match c.outline {
                Some(d) if d.holes.is_empty() => "notch",
                Some(d) if d.notches.is_empty() => "hole",
                _ => "notch / hole",
            };
            text(
                area,
                what,
                (bx0 + 30, ky),
                SMALL_FONT,
                Anchor(HPos::Left, VPos::Center),
                false,
                &INK,
            )?;
        }
        debug_assert!(wd > bx1);
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn plate() -> Outline {
        Outline {
            outer: Rect::from_array([0.0, 0.0, 1.0, 1.0]),
            holes: vec![],
            notches: vec![Rect::from_array([0.0, 0.49, 0.2, 0.51])],
        }
    }

    /// A 21 x 21 grid of particles on the plate, without the notch.
    fn grid() -> Vec<[f64; 2]> {
        let mut p = Vec::new();
        for i in 0..=20 {
            for j in 0..=20 {
                let q = [i as f64 * 0.05, j as f64 * 0.05];
                if !(q[0] < 0.2 && (0.49..=0.51).contains(&q[1])) {
                    p.push(q);
                }
            }
        }
        p
    }

    #[test]
    fn damage_is_the_broken_fraction_of_each_particles_bonds() {
        let bonds = [[0, 1], [1, 2], [2, 0], [2, 3]];
        let d = damage(5, &bonds, &[1, 3]);
        assert_eq!(d, [0.0, 0.5, 2.0 / 3.0, 1.0, 0.0]);
        assert_eq!(magnitudes(&[[3.0, 4.0], [0.0, 0.0]]), [5.0, 0.0]);
    }

    #[test]
    fn colour_scales_run_from_their_first_to_last_stop() {
        let d = ColourBy::Damage(&[]);
        assert_eq!(d.colour(0.0), RGBColor(200, 200, 200));
        assert_eq!(d.colour(1.0), RGBColor(120, 0, 20));
        assert_eq!(d.colour(7.0), d.colour(1.0));
        let v = ColourBy::Displacement(&[0.0, 0.004]);
        assert_eq!(v.range(), (0.0, 0.004));
        assert_eq!(v.colour(0.0), RGBColor(68, 1, 84));
        assert_eq!(v.colour(1.0), RGBColor(253, 231, 37));
    }

    #[test]
    fn crack_png_has_the_domain_the_notch_and_the_damage_colours() {
        let d = plate();
        let pts = grid();
        // Every particle half damaged: no particle is grey.
        let dmg = vec![0.5; pts.len()];
        let broken = [([0.3, 0.5], [0.3, 0.55])];
        let mut out = Vec::new();
        let pic = CrackPicture {
            title: "50 % of the final displacement (u_y = 0.005 m): 1 broken bond",
            points: &pts,
            colour: ColourBy::Damage(&dmg),
            broken: &broken,
            outline: Some(&d),
        };
        crack_picture(&mut out, Format::Png, &pic).unwrap();
        let lay = CrackLayout::new(&pic);
        let dec = png::Decoder::new(std::io::Cursor::new(&out));
        let mut r = dec.read_info().unwrap();
        let mut buf = vec![0; r.output_buffer_size()];
        let info = r.next_frame(&mut buf).unwrap();
        assert_eq!((info.width, info.height), lay.size);
        let at = |p: [f64; 2]| {
            let (x, y) = lay.ipx(p);
            let k = (y as usize * info.width as usize + x as usize) * 3;
            [buf[k], buf[k + 1], buf[k + 2]]
        };
        // Inside the notch: white, hatched in grey, no particle.
        let (a, b) = (lay.ipx([0.0, 0.51]), lay.ipx([0.2, 0.49]));
        let (mut white, mut grey) = (0, 0);
        for y in a.1 + 3..b.1 - 2 {
            // (Short of the tip, where the particle at (0.2, 0.5) reaches in.)
            for x in a.0 + 3..b.0 - 8 {
                let k = (y as usize * info.width as usize + x as usize) * 3;
                match [buf[k], buf[k + 1], buf[k + 2]] {
                    [255, 255, 255] => white += 1,
                    [r, g, b] if r == g && g == b && r < 255 => grey += 1,
                    other => panic!("pixel {x},{y} in the notch is {other:?}"),
                }
            }
        }
        assert!(
            grey * 10 > white && white > grey,
            "hatching: {grey} grey, {white} white"
        );
        // The notch's tip face and the plate's outline are drawn over the
        // particles on them.
        assert_eq!(at([0.2, 0.5]), [40, 40, 40]);
        assert_eq!(at([1.0, 0.3]), [40, 40, 40]);
        // A particle has its damage's colour; outside the domain is white.
        let RGBColor(r, g, b) = ColourBy::Damage(&[]).colour(0.5);
        assert_eq!(at([0.5, 0.2]), [r, g, b]);
        assert_eq!(at([-0.02, 0.3]), [255, 255, 255]);
        // The domain is square on the picture.
        let (a, b) = (lay.px([0.0, 0.0]), lay.px([1.0, 1.0]));
        assert!(((b.0 - a.0) - (a.1 - b.1)).abs() < 1e-9);
    }

    #[test]
    fn crack_svg_names_axes_and_colour_bar() {
        let pts = grid();
        let u: Vec<[f64; 2]> = pts.iter().map(|p| [0.0, 0.01 * p[1]]).collect();
        let m = magnitudes(&u);
        let mut out = Vec::new();
        crack_picture(
            &mut out,
            Format::Svg,
            &CrackPicture {
                title: "100 %: Δ = 0.01 m",
                points: &pts,
                colour: ColourBy::Displacement(&m),
                broken: &[],
                outline: None,
            },
        )
        .unwrap();
        let s = String::from_utf8(out).unwrap();
        for t in [
            "x (m)",
            "y (m)",
            "displacement |u| (m)",
            "100 %: Δ = 0.01 m",
            "0.010",
        ] {
            assert!(s.contains(t), "SVG lacks '{t}'");
        }
        let e = crack_picture(
            &mut Vec::new(),
            Format::Png,
            &CrackPicture {
                title: "t",
                points: &pts,
                colour: ColourBy::Damage(&[0.0]),
                broken: &[],
                outline: None,
            },
        )
        .unwrap_err();
        assert!(e.to_string().contains("1 colour values for"), "{e}");
    }
}
