//! The random shift of interior particles (structures c, d), with a
//! minimum separation kept.

use super::*;

/// Closest approach of two particles after perturbation, in units of h.
pub const MIN_SEPARATION: f64 = 0.2;

/// The seed of the perturbation's one random stream.
pub(super) fn perturbation_rng(seed: u64) -> Rng {
    Rng::new(seed ^ 0x5EED_0002)
}

/// Moves every interior particle by a uniform offset in a disc of radius
/// `amplitude * h`. An offset is redrawn (16 tries, then the particle stays)
/// if it would leave the material, come within 0.1 h of the boundary, or
/// within `MIN_SEPARATION * h` of another particle (boundary particles,
/// moved ones at their new place, the rest at their old one): large
/// amplitudes (up to 0.45 h) then make irregular lattices, not coincident
/// particles or needle triangles.
pub(super) fn perturb(
    domain: &Domain,
    loops: &[Vec<Edge>],
    boundary: &[[f64; 2]],
    pts: &mut [[f64; 2]],
    h: f64,
    amplitude: f64,
    seed: u64,
) {
    let mut j = Jitter::new(domain, loops, h, amplitude, None);
    let nb = boundary.len();
    for &p in boundary.iter().chain(pts.iter()) {
        j.add(p);
    }
    let mut rng = perturbation_rng(seed);
    for i in 0..pts.len() {
        pts[i] = j.shift((nb + i) as u32, &mut rng);
    }
}

/// Cell lists (cells of side h) of the particles the perturbation checks
/// against, over the plate or a window of its cells (a member's particles
/// and their surroundings; a particle outside it is listed in the nearest
/// cell of the window, which only far particles can be).
pub(super) struct Jitter<'a> {
    domain: &'a Domain,
    loops: &'a [Vec<Edge>],
    h: f64,
    amplitude: f64,
    x0: f64,
    y0: f64,
    window: [usize; 4],
    cells: Vec<Vec<u32>>,
    /// Every listed particle's position, by its index here.
    pub(super) pos: Vec<[f64; 2]>,
}

impl<'a> Jitter<'a> {
    /// The plate's cells, or the window `[x0, x1) x [y0, y1)` (in cells of
    /// h from the plate's lower left corner).
    pub(super) fn new(
        domain: &'a Domain,
        loops: &'a [Vec<Edge>],
        h: f64,
        amplitude: f64,
        window: Option<[usize; 4]>,
    ) -> Jitter<'a> {
        let o = domain.outer;
        let gw = (o.width() / h).ceil() as usize + 1;
        let gh = (o.height() / h).ceil() as usize + 1;
        let window = window.unwrap_or([0, gw, 0, gh]);
        let [wx0, wx1, wy0, wy1] = window;
        Jitter {
            domain,
            loops,
            h,
            amplitude,
            x0: o.x0,
            y0: o.y0,
            window,
            cells: vec![Vec::new(); (wx1 - wx0) * (wy1 - wy0)],
            pos: Vec::new(),
        }
    }

    /// The cell of `p`, `(cx, cy)` in the plate's cells (clamped to the
    /// window).
    fn cell_xy(&self, p: [f64; 2]) -> (usize, usize) {
        let [wx0, wx1, wy0, wy1] = self.window;
        let cx = (((p[0] - self.x0) / self.h).max(0.0) as usize).clamp(wx0, wx1 - 1);
        let cy = (((p[1] - self.y0) / self.h).max(0.0) as usize).clamp(wy0, wy1 - 1);
        (cx, cy)
    }

    fn slot(&self, (cx, cy): (usize, usize)) -> usize {
        let [wx0, wx1, wy0, _] = self.window;
        (cy - wy0) * (wx1 - wx0) + (cx - wx0)
    }

    /// Lists a particle at `p`; returns its index here.
    pub(super) fn add(&mut self, p: [f64; 2]) -> u32 {
        let k = self.pos.len() as u32;
        let s = self.slot(self.cell_xy(p));
        self.cells[s].push(k);
        self.pos.push(p);
        k
    }

    /// Moves particle `k` to `q`.
    pub(super) fn set(&mut self, k: u32, q: [f64; 2]) {
        let old = self.pos[k as usize];
        let (from, to) = (self.slot(self.cell_xy(old)), self.slot(self.cell_xy(q)));
        if from != to {
            self.cells[from].retain(|&j| j != k);
            self.cells[to].push(k);
        }
        self.pos[k as usize] = q;
    }

    /// Draws particle `k`'s offset from `rng` (up to 16 tries), moves it if
    /// one is clear, and returns where it is.
    pub(super) fn shift(&mut self, k: u32, rng: &mut Rng) -> [f64; 2] {
        let h = self.h;
        let min2 = (MIN_SEPARATION * h).powi(2);
        let old = self.pos[k as usize];
        let [wx0, wx1, wy0, wy1] = self.window;
        for _ in 0..16 {
            let d = rng.in_disc(self.amplitude * h);
            let q = [old[0] + d[0], old[1] + d[1]];
            if !self.domain.contains(q) || !self.domain.clear_of_boundary(q, self.loops, 0.1 * h) {
                continue;
            }
            let (cx, cy) = self.cell_xy(q);
            let mut clear = true;
            'n: for yy in cy.saturating_sub(1).max(wy0)..(cy + 2).min(wy1) {
                for xx in cx.saturating_sub(1).max(wx0)..(cx + 2).min(wx1) {
                    for &j in &self.cells[self.slot((xx, yy))] {
                        if j != k {
                            let p = self.pos[j as usize];
                            if (p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2) < min2 {
                                clear = false;
                                break 'n;
                            }
                        }
                    }
                }
            }
            if clear {
                self.set(k, q);
                return q;
            }
        }
        old
    }
}
