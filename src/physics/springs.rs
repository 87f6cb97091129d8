//! Spring constants from Young's modulus and Poisson's ratio (paper Eqs. 27-29).

use serde::{Deserialize, Serialize};

/// Plane stress or plane strain.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Plane {
    /// Thin plate, sigma_zz = 0 (Eq. 27).
    Stress,
    /// Long body, eps_zz = 0 (Eq. 28).
    Strain,
}

impl Plane {
    /// The name used in scene files and on the command line.
    pub fn name(self) -> &'static str {
        match self {
            Plane::Stress => "stress",
            Plane::Strain => "strain",
        }
    }

    /// The Poisson's ratio above which the shear spring is negative
    /// (1/3 in plane stress, 1/4 in plane strain).
    pub fn critical_nu(self) -> f64 {
        match self {
            Plane::Stress => 1.0 / 3.0,
            Plane::Strain => 0.25,
        }
    }
}

/// Normal and shear spring stiffness of a bond.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Springs {
    /// Normal stiffness k_n.
    pub k_n: f64,
    /// Shear stiffness k_s (negative when nu exceeds [`Plane::critical_nu`]).
    pub k_s: f64,
}

/// alpha^2D = sum(l_i^2) / (A * Delta) (Eq. 29).
pub fn alpha(sum_l2: f64, area: f64, thickness: f64) -> f64 {
    sum_l2 / (area * thickness)
}

/// k_n and k_s from E, nu and alpha (Eq. 27 plane stress, Eq. 28 plane strain).
pub fn spring_constants(e: f64, nu: f64, plane: Plane, alpha: f64) -> Springs {
    match plane {
        Plane::Stress => Springs {
            k_n: 2.0 * e / (alpha * (1.0 - nu)),
            k_s: 2.0 * (1.0 - 3.0 * nu) * e / (alpha * (1.0 - nu * nu)),
        },
        Plane::Strain => {
            let c = alpha * (1.0 + nu) * (1.0 - 2.0 * nu);
            Springs {
                k_n: 2.0 * e / c,
                k_s: 2.0 * (1.0 - 4.0 * nu) * e / c,
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Paper Table 1: E = 1e4 MPa, alpha = 3.6447 (rounded in the paper),
    /// plane stress. Solving each printed k_n for alpha gives 3.64471872 to
    /// 3.64471876: the rows are consistent with one alpha = 3.64471874 to
    /// within one unit of their last printed digit (1e-4 MN/m), which is the
    /// tolerance here.
    #[test]
    fn table1_spring_constants() {
        let rows = [
            (0.1, 6097.1021, 3879.9741),
            (0.2, 6859.2398, 2286.4133),
            (0.3, 7839.1313, 603.0101),
            (0.3333, 8231.0878, 0.0),
        ];
        for (nu, kn, ks) in rows {
            // The paper's nu = 0.3333 row is nu = 1/3 with k_s = 0.
            let nu_exact = if nu == 0.3333 { 1.0 / 3.0 } else { nu };
            let s = spring_constants(1e4, nu_exact, Plane::Stress, 3.64471874);
            assert!((s.k_n - kn).abs() < 1e-4, "nu={nu}: k_n {} vs {kn}", s.k_n);
            assert!((s.k_s - ks).abs() < 1e-4, "nu={nu}: k_s {} vs {ks}", s.k_s);
            // With the rounded alpha = 3.6447 the paper's k_n holds to ~5e-6.
            let r = spring_constants(1e4, nu_exact, Plane::Stress, 3.6447);
            assert!(((r.k_n - kn) / kn).abs() < 1e-5);
        }
    }

    /// Eq. 28 against Eq. 26 inverted by hand: with Omega = a/8 [[3kn+ks, kn-ks],..],
    /// plane strain lambda = E nu/((1+nu)(1-2nu)), mu = E/(2(1+nu)) must come back.
    #[test]
    fn plane_strain_recovers_lame_constants() {
        let (e, nu, a) = (1e3, 0.2, 3.5);
        let s = spring_constants(e, nu, Plane::Strain, a);
        let c11 = a / 8.0 * (3.0 * s.k_n + s.k_s);
        let c12 = a / 8.0 * (s.k_n - s.k_s);
        let lambda = e * nu / ((1.0 + nu) * (1.0 - 2.0 * nu));
        let mu = e / (2.0 * (1.0 + nu));
        assert!((c11 - (lambda + 2.0 * mu)).abs() < 1e-9 * e);
        assert!((c12 - lambda).abs() < 1e-9 * e);
    }

    #[test]
    fn shear_spring_changes_sign_at_critical_nu() {
        for plane in [Plane::Stress, Plane::Strain] {
            let nc = plane.critical_nu();
            assert!(spring_constants(1.0, nc - 0.01, plane, 3.0).k_s > 0.0);
            assert!(spring_constants(1.0, nc + 0.01, plane, 3.0).k_s < 0.0);
            assert!(spring_constants(1.0, nc, plane, 3.0).k_s.abs() < 1e-15);
        }
    }
}

/// How bond springs follow the lattice.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum SpringRule {
    /// One alpha for all bonds (Eq. 29).
    Paper,
    /// alpha_b = l_b^2 / A_b per bond.
    Local,
}

impl SpringRule {
    /// Parses `paper|local`.
    pub fn parse(s: &str) -> Option<SpringRule> {
        match s {
            "paper" => Some(SpringRule::Paper),
            "local" => Some(SpringRule::Local),
            _ => None,
        }
    }
    /// The name.
    pub fn name(self) -> &'static str {
        match self {
            SpringRule::Paper => "paper",
            SpringRule::Local => "local",
        }
    }
}
