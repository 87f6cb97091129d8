//! The random shift of interior particles (structures c, d), with a
//! minimum separation kept.

use super::*;

/// Closest approach of two particles after perturbation, in units of h.
pub const MIN_SEPARATION: f64 = 0.2;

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
    let o = domain.outer;
    let cell = h;
    let gw = (o.width() / cell).ceil() as usize + 1;
    let gh = (o.height() / cell).ceil() as usize + 1;
    let cell_of = |p: [f64; 2]| {
        let cx = (((p[0] - o.x0) / cell).max(0.0) as usize).min(gw - 1);
        let cy = (((p[1] - o.y0) / cell).max(0.0) as usize).min(gh - 1);
        cy * gw + cx
    };
    // Cell lists of all particles: ids < nb are boundary, the rest interior.
    let nb = boundary.len();
    let pos = |k: usize, pts: &[[f64; 2]]| if k < nb { boundary[k] } else { pts[k - nb] };
    let mut cells: Vec<Vec<u32>> = vec![Vec::new(); gw * gh];
    for k in 0..nb + pts.len() {
        cells[cell_of(pos(k, pts))].push(k as u32);
    }
    let min2 = (MIN_SEPARATION * h).powi(2);
    let mut rng = Rng::new(seed ^ 0x5EED_0002);
    for i in 0..pts.len() {
        let me = (nb + i) as u32;
        let old = pts[i];
        for _ in 0..16 {
            let d = rng.in_disc(amplitude * h);
            let q = [old[0] + d[0], old[1] + d[1]];
            if !domain.contains(q) || domain.distance_to_boundary(q, loops) < 0.1 * h {
                continue;
            }
            let (cx, cy) = (cell_of(q) % gw, cell_of(q) / gw);
            let mut clear = true;
            'n: for yy in cy.saturating_sub(1)..(cy + 2).min(gh) {
                for xx in cx.saturating_sub(1)..(cx + 2).min(gw) {
                    for &k in &cells[yy * gw + xx] {
                        if k != me {
                            let p = pos(k as usize, pts);
                            if (p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2) < min2 {
                                clear = false;
                                break 'n;
                            }
                        }
                    }
                }
            }
            if clear {
                let (from, to) = (cell_of(old), cell_of(q));
                if from != to {
                    cells[from].retain(|&k| k != me);
                    cells[to].push(me);
                }
                pts[i] = q;
                break;
            }
        }
    }
}
