//! Bond failure: the tension criterion (paper Eq. 30, with docs/SCENES.md's sign
//! convention) and heterogeneous strength.

/// A bond breaks when its normal deformation exceeds its limit stretch:
/// `u_n > gamma` (stretch positive). Equality does not break it.
pub fn breaks(u_n: f64, gamma: f64) -> bool {
    u_n > gamma
}

/// How far a bond is past its limit: `u_n / gamma` (> 1 means broken).
pub fn overload(u_n: f64, gamma: f64) -> f64 {
    u_n / gamma
}

/// The energy that breaking a bond must cost for a straight crack to cost
/// the fracture energy `g_f` (MPa m) per unit length through a plate of
/// `thickness`: `pi g_f t A_b / (2 l_b)`, A_b the bond's area share, l_b its
/// length. A straight line crosses a bond of length l at angle phi to the
/// line's normal when the bond's midpoint lies within l |cos phi| / 2 of
/// it, so a unit of line crosses sum_b l_b |cos phi_b| / A bonds; with
/// e_b = c A_b / l_b they cost c sum_b A_b |cos phi_b| / A, which is
/// c 2 / pi for bonds spread evenly over directions (the mean of |cos| over
/// a half turn), so c = pi g_f t / 2 (docs/FRACTURE.md).
pub fn bond_fracture_energy(g_f: f64, thickness: f64, share: f64, length: f64) -> f64 {
    std::f64::consts::FRAC_PI_2 * g_f * thickness * share / length
}

/// The limit normal deformation at which a linear bond of normal spring
/// `k_n` holds [`bond_fracture_energy`]: 1/2 k_n delta^2 = e_b.
pub fn energy_limit(g_f: f64, thickness: f64, share: f64, length: f64, k_n: f64) -> f64 {
    (2.0 * bond_fracture_energy(g_f, thickness, share, length) / k_n).sqrt()
}

/// The mode-I crack-tip displacement (Williams' leading term) at `(dx, dy)`
/// from the tip of a crack along -x, for stress intensity `k`, shear modulus
/// `mu` and Kolosov constant `kappa` ((3 - nu) / (1 + nu) in plane stress,
/// 3 - 4 nu in plane strain): u = k / (2 mu) sqrt(r / (2 pi))
/// (cos(theta/2), sin(theta/2)) (kappa - cos theta), theta in (-pi, pi].
pub fn mode_i_displacement(k: f64, mu: f64, kappa: f64, dx: f64, dy: f64) -> [f64; 2] {
    let r = (dx * dx + dy * dy).sqrt();
    let theta = dy.atan2(dx);
    let a = k / (2.0 * mu) * (r / (2.0 * std::f64::consts::PI)).sqrt() * (kappa - theta.cos());
    [a * (0.5 * theta).cos(), a * (0.5 * theta).sin()]
}

/// Gamma function for x > 0 (Lanczos, g = 7, 9 terms; relative error
/// below 1e-13 on [0.5, 20]).
pub fn gamma_fn(x: f64) -> f64 {
    const G: f64 = 7.0;
    const C: [f64; 9] = [
        0.999_999_999_999_809_9,
        676.520_368_121_885_1,
        -1_259.139_216_722_402_8,
        771.323_428_777_653_1,
        -176.615_029_162_140_6,
        12.507_343_278_686_905,
        -0.138_571_095_265_720_12,
        9.984_369_578_019_572e-6,
        1.505_632_735_149_311_6e-7,
    ];
    if x < 0.5 {
        return std::f64::consts::PI / ((std::f64::consts::PI * x).sin() * gamma_fn(1.0 - x));
    }
    let x = x - 1.0;
    let mut a = C[0];
    let t = x + G + 0.5;
    for (i, c) in C.iter().enumerate().skip(1) {
        a += c / (x + i as f64);
    }
    (2.0 * std::f64::consts::PI).sqrt() * t.powf(x + 0.5) * (-t).exp() * a
}

/// A Weibull-distributed strength with modulus `m` and mean `mean`, from a
/// uniform draw `u` in [0, 1): scale `mean / Gamma(1 + 1/m)`, inverse CDF
/// `scale (-ln(1 - u))^(1/m)`.
pub fn weibull_strength(mean: f64, m: f64, u: f64) -> f64 {
    let scale = mean / gamma_fn(1.0 + 1.0 / m);
    scale * (-(1.0 - u).ln()).powf(1.0 / m)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::lattice::rng::Rng;

    #[test]
    fn breaks_exactly_past_the_threshold() {
        let g = 3e-4;
        assert!(!breaks(g, g), "at the threshold the bond holds");
        assert!(!breaks(g * (1.0 - f64::EPSILON), g));
        assert!(breaks(g * (1.0 + 2.0 * f64::EPSILON), g));
        assert!(!breaks(-1.0, g), "compression never breaks a bond");
    }

    /// The crack opening of the K field behind the tip is the textbook
    /// 8 K sqrt(r / (2 pi)) / E' in both planes, and ahead of the tip u_y
    /// vanishes.
    #[test]
    fn mode_i_field_opening() {
        let (e, nu, k, r) = (1e3, 0.2, 2.0, 0.01);
        let mu = e / (2.0 * (1.0 + nu));
        for (kappa, e_prime) in [
            ((3.0 - nu) / (1.0 + nu), e),
            (3.0 - 4.0 * nu, e / (1.0 - nu * nu)),
        ] {
            let up = mode_i_displacement(k, mu, kappa, -r, 1e-300);
            let dn = mode_i_displacement(k, mu, kappa, -r, -1e-300);
            let opening = up[1] - dn[1];
            let want = 8.0 * k * (r / (2.0 * std::f64::consts::PI)).sqrt() / e_prime;
            assert!((opening / want - 1.0).abs() < 1e-12, "{opening} vs {want}");
            assert!(mode_i_displacement(k, mu, kappa, r, 0.0)[1].abs() < 1e-18);
        }
    }

    #[test]
    fn gamma_function_values() {
        assert!((gamma_fn(1.0) - 1.0).abs() < 1e-13);
        assert!((gamma_fn(5.0) - 24.0).abs() < 1e-11);
        assert!((gamma_fn(0.5) - std::f64::consts::PI.sqrt()).abs() < 1e-13);
        assert!((gamma_fn(1.5) - 0.5 * std::f64::consts::PI.sqrt()).abs() < 1e-13);
    }

    /// Sample mean and the median of the draw match the distribution's.
    #[test]
    fn weibull_mean_and_median() {
        let (mean, m) = (3e-4, 4.0);
        let mut r = Rng::new(9);
        let n = 200_000;
        let mut v: Vec<f64> = (0..n).map(|_| weibull_strength(mean, m, r.uniform())).collect();
        let avg = v.iter().sum::<f64>() / n as f64;
        // CV of Weibull(m = 4) is 0.28: standard error 0.28 / sqrt(n) = 6e-4.
        assert!((avg / mean - 1.0).abs() < 4e-3, "mean {avg}");
        v.sort_by(f64::total_cmp);
        let median = v[n / 2];
        let exact = mean / gamma_fn(1.25) * std::f64::consts::LN_2.powf(0.25);
        assert!((median / exact - 1.0).abs() < 5e-3);
    }
}
