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
