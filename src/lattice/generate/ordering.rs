//! The Hilbert-curve ordering of interior particles (locality for the
//! matrix and the partition).

/// Resolution of the Hilbert ordering: 2^16 cells per side of the plate.
pub(crate) const HILBERT_BITS: u32 = 16;

/// Position of cell `(x, y)` (each below 2^HILBERT_BITS) along the Hilbert
/// curve that fills the square of side 2^HILBERT_BITS.
pub(crate) fn hilbert_index(mut x: u32, mut y: u32) -> u64 {
    let n = 1u32 << HILBERT_BITS;
    let mut d = 0u64;
    let mut s = n / 2;
    while s > 0 {
        let rx = u32::from(x & s != 0);
        let ry = u32::from(y & s != 0);
        d += s as u64 * s as u64 * ((3 * rx) ^ ry) as u64;
        // Rotate the quadrant so that the curve continues.
        if ry == 0 {
            if rx == 1 {
                x = n - 1 - x;
                y = n - 1 - y;
            }
            std::mem::swap(&mut x, &mut y);
        }
        s /= 2;
    }
    d
}

/// The square frame of the Hilbert keys: the points' bounding box, one
/// scale for both axes (its longer side), so that a long plate is cut
/// across its length. The ids of generated interior particles and the
/// Hilbert parts both use it, so that a part's interior particles have
/// contiguous ids.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct HilbertFrame {
    lo: [f64; 2],
    w: f64,
}

impl HilbertFrame {
    /// The frame of `lo`, `hi` (the bounding box's corners).
    pub(crate) fn new(lo: [f64; 2], hi: [f64; 2]) -> HilbertFrame {
        HilbertFrame {
            lo,
            w: (hi[0] - lo[0]).max(hi[1] - lo[1]),
        }
    }

    /// The bounding box's corners of `points`.
    pub(crate) fn bounds(points: &[[f64; 2]]) -> ([f64; 2], [f64; 2]) {
        let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
        for p in points {
            for c in 0..2 {
                lo[c] = lo[c].min(p[c]);
                hi[c] = hi[c].max(p[c]);
            }
        }
        (lo, hi)
    }

    /// The frame of `points`.
    pub(crate) fn of(points: &[[f64; 2]]) -> HilbertFrame {
        let (lo, hi) = HilbertFrame::bounds(points);
        HilbertFrame::new(lo, hi)
    }

    /// The Hilbert key of `p`.
    pub(crate) fn key(&self, p: [f64; 2]) -> u64 {
        let side = ((1u32 << HILBERT_BITS) - 1) as f64;
        let cell = |c: usize| {
            if self.w > 0.0 {
                (((p[c] - self.lo[c]) / self.w).clamp(0.0, 1.0) * side) as u32
            } else {
                0
            }
        };
        hilbert_index(cell(0), cell(1))
    }
}
