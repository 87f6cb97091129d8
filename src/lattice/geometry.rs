//! Scene geometry: a rectangle with rectangular holes (inside it) and
//! notches (cut in from one side), and its boundary as named edges.

use serde::Serialize;

/// An axis-aligned rectangle `[x0, x1] x [y0, y1]`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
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
    /// Width.
    pub fn width(&self) -> f64 {
        self.x1 - self.x0
    }
    /// Height.
    pub fn height(&self) -> f64 {
        self.y1 - self.y0
    }
    /// Area.
    pub fn area(&self) -> f64 {
        self.width() * self.height()
    }
    fn contains_closed(&self, p: [f64; 2]) -> bool {
        p[0] >= self.x0 && p[0] <= self.x1 && p[1] >= self.y0 && p[1] <= self.y1
    }
    pub(crate) fn contains_open(&self, p: [f64; 2]) -> bool {
        p[0] > self.x0 && p[0] < self.x1 && p[1] > self.y0 && p[1] < self.y1
    }
    fn overlaps(&self, o: &Rect) -> bool {
        self.x0 < o.x1 && o.x0 < self.x1 && self.y0 < o.y1 && o.y0 < self.y1
    }
}

/// A hole or notch with the name its faces are known by (`NAME.top`, ...).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Cutout {
    /// Name; its faces are the boundary parts `NAME.bottom|right|top|left`.
    pub name: String,
    /// Extent.
    pub rect: Rect,
}

/// The material region: `outer` minus the holes and notches.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Domain {
    /// The plate; its sides are the parts `bottom`, `right`, `top`, `left`.
    pub outer: Rect,
    /// Holes strictly inside the plate.
    pub holes: Vec<Cutout>,
    /// Notches: each has exactly one side on one side of the plate.
    pub notches: Vec<Cutout>,
}

/// A straight piece of boundary belonging to one named part.
#[derive(Debug, Clone, PartialEq)]
pub struct Edge {
    /// Start.
    pub a: [f64; 2],
    /// End.
    pub b: [f64; 2],
    /// The boundary part it belongs to.
    pub part: String,
}

/// Which side of the plate a notch opens on.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Side {
    Bottom,
    Right,
    Top,
    Left,
}

impl Domain {
    /// The outline that crack pictures draw (plain rectangles).
    pub fn outline(&self) -> crate::io::plot::Outline {
        let r = |r: &Rect| crate::io::plot::Rect::from_array([r.x0, r.y0, r.x1, r.y1]);
        crate::io::plot::Outline {
            outer: r(&self.outer),
            notches: self.notches.iter().map(|c| r(&c.rect)).collect(),
            holes: self.holes.iter().map(|c| r(&c.rect)).collect(),
        }
    }

    /// Checks that the geometry makes sense; the message names the offending
    /// rectangle (the scene loader adds file and key).
    pub fn validate(&self) -> Result<(), String> {
        let o = &self.outer;
        if !(o.width() > 0.0 && o.height() > 0.0 && [o.x0, o.y0, o.x1, o.y1].iter().all(|v| v.is_finite())) {
            return Err(format!(
                "domain [{}, {}, {}, {}] must have x1 > x0 and y1 > y0",
                o.x0, o.y0, o.x1, o.y1
            ));
        }
        let all: Vec<&Cutout> = self.holes.iter().chain(&self.notches).collect();
        for c in &all {
            let r = &c.rect;
            if !(r.width() > 0.0 && r.height() > 0.0) {
                return Err(format!("'{}' must have x1 > x0 and y1 > y0", c.name));
            }
            if c.name.is_empty() || c.name.contains('.') {
                return Err(format!(
                    "cut-out name '{}' must be non-empty and contain no '.'",
                    c.name
                ));
            }
        }
        for h in &self.holes {
            let r = &h.rect;
            if !(r.x0 > o.x0 && r.x1 < o.x1 && r.y0 > o.y0 && r.y1 < o.y1) {
                return Err(format!(
                    "hole '{}' [{}, {}, {}, {}] is not strictly inside the domain",
                    h.name, r.x0, r.y0, r.x1, r.y1
                ));
            }
        }
        for n in &self.notches {
            let r = &n.rect;
            if !(r.x0 >= o.x0 && r.x1 <= o.x1 && r.y0 >= o.y0 && r.y1 <= o.y1) {
                return Err(format!("notch '{}' extends outside the domain", n.name));
            }
            let touching = [r.y0 == o.y0, r.x1 == o.x1, r.y1 == o.y1, r.x0 == o.x0]
                .iter()
                .filter(|t| **t)
                .count();
            if touching != 1 {
                return Err(format!(
                    "notch '{}' must open on exactly one side of the domain (it touches {touching}); a notch as long as the plate would cut it in two",
                    n.name
                ));
            }
        }
        for (i, a) in all.iter().enumerate() {
            for b in &all[i + 1..] {
                if a.name == b.name {
                    return Err(format!("two cut-outs are named '{}'", a.name));
                }
                if a.rect.overlaps(&b.rect) {
                    return Err(format!("cut-outs '{}' and '{}' overlap", a.name, b.name));
                }
            }
        }
        Ok(())
    }

    fn notch_side(&self, r: &Rect) -> Side {
        let o = &self.outer;
        if r.y0 == o.y0 {
            Side::Bottom
        } else if r.x1 == o.x1 {
            Side::Right
        } else if r.y1 == o.y1 {
            Side::Top
        } else {
            Side::Left
        }
    }

    /// The boundary as closed loops of named edges: first the outer loop
    /// (counter-clockwise, notches included), then one loop per hole.
    pub fn loops(&self) -> Vec<Vec<Edge>> {
        let o = self.outer;
        let e = |a: [f64; 2], b: [f64; 2], part: &str| Edge {
            a,
            b,
            part: part.to_string(),
        };
        let mut outer = Vec::new();
        for side in [Side::Bottom, Side::Right, Side::Top, Side::Left] {
            let (start, end, name) = match side {
                Side::Bottom => ([o.x0, o.y0], [o.x1, o.y0], "bottom"),
                Side::Right => ([o.x1, o.y0], [o.x1, o.y1], "right"),
                Side::Top => ([o.x1, o.y1], [o.x0, o.y1], "top"),
                Side::Left => ([o.x0, o.y1], [o.x0, o.y0], "left"),
            };
            let mut ns: Vec<&Cutout> = self
                .notches
                .iter()
                .filter(|n| self.notch_side(&n.rect) == side)
                .collect();
            // Order along the walk direction.
            let key = |r: &Rect| match side {
                Side::Bottom => r.x0,
                Side::Right => r.y0,
                Side::Top => -r.x1,
                Side::Left => -r.y1,
            };
            ns.sort_by(|a, b| key(&a.rect).total_cmp(&key(&b.rect)));
            let mut cur = start;
            for n in ns {
                let r = n.rect;
                let nm = |f: &str| format!("{}.{f}", n.name);
                let (enter, path): ([f64; 2], Vec<([f64; 2], String)>) = match side {
                    Side::Bottom => (
                        [r.x0, o.y0],
                        vec![
                            ([r.x0, r.y1], nm("left")),
                            ([r.x1, r.y1], nm("top")),
                            ([r.x1, o.y0], nm("right")),
                        ],
                    ),
                    Side::Right => (
                        [o.x1, r.y0],
                        vec![
                            ([r.x0, r.y0], nm("bottom")),
                            ([r.x0, r.y1], nm("left")),
                            ([o.x1, r.y1], nm("top")),
                        ],
                    ),
                    Side::Top => (
                        [r.x1, o.y1],
                        vec![
                            ([r.x1, r.y0], nm("right")),
                            ([r.x0, r.y0], nm("bottom")),
                            ([r.x0, o.y1], nm("left")),
                        ],
                    ),
                    Side::Left => (
                        [o.x0, r.y1],
                        vec![
                            ([r.x1, r.y1], nm("top")),
                            ([r.x1, r.y0], nm("right")),
                            ([o.x0, r.y0], nm("bottom")),
                        ],
                    ),
                };
                if enter != cur {
                    outer.push(e(cur, enter, name));
                }
                cur = enter;
                for (p, part) in path {
                    outer.push(Edge { a: cur, b: p, part });
                    cur = p;
                }
            }
            if cur != end {
                outer.push(e(cur, end, name));
            }
        }
        let mut loops = vec![outer];
        for h in &self.holes {
            let r = h.rect;
            let nm = |f: &str| format!("{}.{f}", h.name);
            loops.push(vec![
                e([r.x0, r.y0], [r.x1, r.y0], &nm("bottom")),
                e([r.x1, r.y0], [r.x1, r.y1], &nm("right")),
                e([r.x1, r.y1], [r.x0, r.y1], &nm("top")),
                e([r.x0, r.y1], [r.x0, r.y0], &nm("left")),
            ]);
        }
        loops
    }

    /// Every boundary part name.
    pub fn part_names(&self) -> Vec<String> {
        let mut v: Vec<String> = self.loops().into_iter().flatten().map(|e| e.part).collect();
        v.sort();
        v.dedup();
        v
    }

    /// Whether `p` lies strictly inside the material.
    pub fn contains(&self, p: [f64; 2]) -> bool {
        self.outer.contains_open(p)
            && !self
                .holes
                .iter()
                .chain(&self.notches)
                .any(|c| c.rect.contains_closed(p))
    }

    /// The material area.
    pub fn area(&self) -> f64 {
        self.outer.area()
            - self
                .holes
                .iter()
                .chain(&self.notches)
                .map(|c| c.rect.area())
                .sum::<f64>()
    }

    /// A length scale (the longer side of the plate).
    pub fn scale(&self) -> f64 {
        self.outer.width().max(self.outer.height())
    }

    /// The smallest width of material or cut-out that a lattice must resolve:
    /// the shortest boundary edge and the narrowest ligament between
    /// cut-outs and the plate's sides.
    pub fn smallest_feature(&self) -> f64 {
        let mut m = f64::INFINITY;
        for e in self.loops().iter().flatten() {
            m = m.min(seg_len(e.a, e.b));
        }
        let o = self.outer;
        for c in self.holes.iter().chain(&self.notches) {
            let r = c.rect;
            for gap in [r.x0 - o.x0, o.x1 - r.x1, r.y0 - o.y0, o.y1 - r.y1] {
                if gap > 0.0 {
                    m = m.min(gap);
                }
            }
        }
        m
    }

    /// Distance from `p` to the nearest boundary edge.
    pub fn distance_to_boundary(&self, p: [f64; 2], loops: &[Vec<Edge>]) -> f64 {
        loops
            .iter()
            .flatten()
            .map(|e| point_segment_distance(p, e.a, e.b))
            .fold(f64::INFINITY, f64::min)
    }

    /// Whether `p` lies at least `d` from every boundary edge: the same
    /// answer as `distance_to_boundary(p, loops) >= d`, without the square
    /// root for the edges that are clearly far. A hypotenuse is at least
    /// its longer side in floating point too, for a faithfully rounded
    /// `hypot` (error under one ulp, as glibc's since 2.35 and musl's; IEEE
    /// does not require it, so a unit test checks it on this platform).
    pub fn clear_of_boundary(&self, p: [f64; 2], loops: &[Vec<Edge>], d: f64) -> bool {
        loops.iter().flatten().all(|e| {
            let q = nearest_on_segment(p, e.a, e.b);
            let (ex, ey) = ((p[0] - q[0]).abs(), (p[1] - q[1]).abs());
            ex >= d || ey >= d || ex.hypot(ey) >= d
        })
    }
}

fn seg_len(a: [f64; 2], b: [f64; 2]) -> f64 {
    (b[0] - a[0]).hypot(b[1] - a[1])
}

/// Euclidean distance from `p` to the segment `a b`.
pub fn point_segment_distance(p: [f64; 2], a: [f64; 2], b: [f64; 2]) -> f64 {
    let q = nearest_on_segment(p, a, b);
    (p[0] - q[0]).hypot(p[1] - q[1])
}

/// The point of the segment `a b` nearest to `p`.
fn nearest_on_segment(p: [f64; 2], a: [f64; 2], b: [f64; 2]) -> [f64; 2] {
    let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
    let l2 = dx * dx + dy * dy;
    let t = if l2 > 0.0 {
        (((p[0] - a[0]) * dx + (p[1] - a[1]) * dy) / l2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    [a[0] + t * dx, a[1] + t * dy]
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::lattice::test_support::notched;

    #[test]
    fn clear_of_boundary_answers_as_the_distance_does() {
        // The shortcut must give the same answer as comparing the distance,
        // also for points whose distance equals d (on the grid below) and
        // for points in the notch.
        let d = notched();
        let loops = d.loops();
        let o = d.outer;
        let mut rng = crate::lattice::rng::Rng::new(7);
        let mut agree = 0;
        for k in 0..20000 {
            let p = if k % 2 == 0 {
                [
                    o.x0 + o.width() * rng.uniform(),
                    o.y0 + o.height() * rng.uniform(),
                ]
            } else {
                let g = o.width() / 64.0;
                [o.x0 + g * (k % 67) as f64, o.y0 + g * ((k / 67) % 67) as f64]
            };
            for c in [0.0, 0.01, 0.05, 0.1, 0.25] {
                let dist = d.distance_to_boundary(p, &loops);
                assert_eq!(
                    d.clear_of_boundary(p, &loops, c * o.width()),
                    dist >= c * o.width(),
                    "at {p:?}"
                );
                // Exactly at the distance: clear.
                assert!(d.clear_of_boundary(p, &loops, dist));
                agree += 1;
            }
        }
        assert_eq!(agree, 100000);
    }

    #[test]
    fn hypot_is_at_least_the_longer_side() {
        // What clear_of_boundary rests on, checked on this platform's libm
        // over magnitudes from 1e-300 to 1e300 and near-equal sides.
        let mut rng = crate::lattice::rng::Rng::new(11);
        for _ in 0..200000 {
            let x = 10f64.powf(600.0 * rng.uniform() - 300.0);
            let y = if rng.uniform() < 0.5 {
                x * (1.0 + 1e-15 * rng.uniform())
            } else {
                10f64.powf(600.0 * rng.uniform() - 300.0)
            };
            assert!(x.hypot(y) >= x.max(y), "hypot({x:e}, {y:e})");
            assert_eq!(x.hypot(0.0), x);
        }
    }

    #[test]
    fn notch_loop_is_closed_and_named() {
        let d = notched();
        d.validate().unwrap();
        let loops = d.loops();
        assert_eq!(loops.len(), 1);
        let l = &loops[0];
        for k in 0..l.len() {
            assert_eq!(l[k].b, l[(k + 1) % l.len()].a, "loop must be closed");
        }
        let names = d.part_names();
        for n in [
            "bottom",
            "right",
            "top",
            "left",
            "notch.top",
            "notch.right",
            "notch.bottom",
        ] {
            assert!(names.iter().any(|x| x == n), "{n} missing from {names:?}");
        }
        // Shoelace area of the loop equals the material area.
        let a: f64 = l.iter().map(|e| e.a[0] * e.b[1] - e.b[0] * e.a[1]).sum::<f64>() / 2.0;
        assert!((a - d.area()).abs() < 1e-12);
        assert!(!d.contains([0.1, 0.5]));
        assert!(d.contains([0.3, 0.5]));
    }

    #[test]
    fn bad_geometry_is_named() {
        let mut d = notched();
        d.notches[0].rect = Rect::from_array([0.0, 0.49, 1.0, 0.51]);
        assert!(d.validate().unwrap_err().contains("exactly one side"));
        let d = Domain {
            outer: Rect::from_array([0.0, 0.0, 100.0, 100.0]),
            holes: vec![Cutout {
                name: "hole".into(),
                rect: Rect::from_array([90.0, 30.0, 120.0, 70.0]),
            }],
            notches: vec![],
        };
        assert!(d.validate().unwrap_err().contains("hole 'hole'"));
    }
}
