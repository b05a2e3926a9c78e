//! Constitutive laws: rigid, incompressible neo-Hookean (optionally Kelvin-Voigt), Newtonian.
//!
//! Symmetric tensors are stored by their independent components: in 2D `[xx, yy, xy]`,
//! in 3D `[xx, yy, zz, xy, yz, xz]`. In plane strain B_zz = 1 (F_zz = 1) and the in-plane
//! block has det = 1, so the full det B = 1.

use crate::scene::schema::{MaterialSpec, Model};

/// A constitutive law with its parameters.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Law {
    /// Rigid body: no stress law, motion imposed.
    Rigid,
    /// sigma' = G dev(B) + 2 mu D.
    NeoHookean {
        /// Shear modulus G (Pa).
        g: f64,
        /// Kelvin-Voigt viscosity (Pa s), 0 for a purely elastic solid.
        mu: f64,
    },
    /// sigma' = 2 mu D.
    Newtonian {
        /// Dynamic viscosity (Pa s).
        mu: f64,
    },
}

/// A named material.
#[derive(Debug, Clone, PartialEq)]
pub struct Material {
    /// Name in the scene.
    pub name: String,
    /// Density (kg/m^3).
    pub density: f64,
    /// Law.
    pub law: Law,
}

impl Material {
    /// From a scene entry.
    pub fn from_spec(name: &str, m: &MaterialSpec) -> Self {
        let law = match m.model {
            Model::Rigid => Law::Rigid,
            Model::NeoHookean => Law::NeoHookean {
                g: m.shear_modulus.unwrap_or(0.0),
                mu: m.viscosity.unwrap_or(0.0),
            },
            Model::Newtonian => Law::Newtonian {
                mu: m.viscosity.unwrap_or(0.0),
            },
        };
        Material {
            name: name.to_string(),
            density: m.density,
            law,
        }
    }

    /// Shear modulus (0 unless elastic).
    pub fn shear_modulus(&self) -> f64 {
        match self.law {
            Law::NeoHookean { g, .. } => g,
            _ => 0.0,
        }
    }

    /// Viscosity (fluid or Kelvin-Voigt; 0 if none).
    pub fn viscosity(&self) -> f64 {
        match self.law {
            Law::NeoHookean { mu, .. } | Law::Newtonian { mu } => mu,
            Law::Rigid => 0.0,
        }
    }

    /// Whether the material carries a left Cauchy-Green tensor B.
    pub fn is_elastic(&self) -> bool {
        matches!(self.law, Law::NeoHookean { .. })
    }
}

/// Index of component (i, j) of a symmetric tensor in `D` dimensions.
#[inline]
pub const fn sym_index<const D: usize>(i: usize, j: usize) -> usize {
    if i == j {
        i
    } else if D == 2 {
        2
    } else {
        // xy -> 3, yz -> 4, xz -> 5
        match i + j {
            1 => 3,
            3 => 4,
            _ => 5,
        }
    }
}

/// Unpacks a symmetric tensor.
#[inline]
pub fn sym_to_full<const D: usize>(s: &[f64]) -> [[f64; D]; D] {
    std::array::from_fn(|i| std::array::from_fn(|j| s[sym_index::<D>(i, j)]))
}

/// Determinant of a D x D matrix (D = 2, 3).
#[inline]
pub fn det<const D: usize>(m: &[[f64; D]; D]) -> f64 {
    if D == 2 {
        m[0][0] * m[1][1] - m[0][1] * m[1][0]
    } else {
        m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1])
            - m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0])
            + m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0])
    }
}

/// Deviatoric Cauchy stress of the incompressible neo-Hookean solid, G dev(B), in-plane
/// (plane strain: the trace includes B_zz = 1), into `out` (symmetric components).
#[inline]
pub fn neo_hookean_dev<const D: usize>(g: f64, b: &[f64], out: &mut [f64]) {
    let mut tr = 0.0;
    for i in 0..D {
        tr += b[i];
    }
    if D == 2 {
        tr += 1.0;
    }
    let m = tr / 3.0;
    for i in 0..D {
        out[i] = g * (b[i] - m);
    }
    for c in D..(D * (D + 1) / 2) {
        out[c] = g * b[c];
    }
}

/// Sets a symmetric tensor in Voigt-like storage (diagonal first) to the identity.
pub fn set_identity<const D: usize>(b: &mut [f64]) {
    for (j, x) in b.iter_mut().take(D * (D + 1) / 2).enumerate() {
        *x = if j < D { 1.0 } else { 0.0 };
    }
}

/// Whether det B is positive and finite: the B that [`normalise_det`] can scale.
#[inline]
pub fn has_positive_det<const D: usize>(b: &[f64]) -> bool {
    positive(det::<D>(&sym_to_full::<D>(b)))
}

/// The determinants [`normalise_det`] takes.
#[inline]
fn positive(d: f64) -> bool {
    d > 0.0 && d.is_finite()
}

/// Scales B so that det B = 1 (incompressibility of the rubber). Returns false, leaving B
/// as it is, when det B <= 0 (or is not finite): no deformation has that B, and the
/// caller counts it.
#[inline]
#[must_use]
pub fn normalise_det<const D: usize>(b: &mut [f64]) -> bool {
    normalise_det_by::<D>(b, det::<D>(&sym_to_full::<D>(b)))
}

/// [`normalise_det`] of a B whose determinant `d` is known (as [`det`] of it takes it):
/// the same result without taking the determinant again.
#[inline]
#[must_use]
pub fn normalise_det_by<const D: usize>(b: &mut [f64], d: f64) -> bool {
    if positive(d) {
        let inv = if D == 2 { 1.0 / d.sqrt() } else { inv_cbrt(d) };
        for x in b.iter_mut().take(D * (D + 1) / 2) {
            *x *= inv;
        }
        true
    } else {
        false
    }
}

/// d^(-1/3) for d > 0. Near 1, where a step leaves det B, Newton's iteration for y^-3 = d
/// from the series 1 - e/3 + 2 e^2/9 (e = d - 1, whose error is about e^3 / 6): one step
/// for |e| < 1e-4, two for |e| < 1e-2 (each squares the relative error, times 2), so the
/// result is within a few units of the last place. Elsewhere 1 / cbrt(d). The library's
/// cube root took 18 % of a 3D step (two per Gauss point and step: the B source and the
/// transport).
#[inline]
fn inv_cbrt(d: f64) -> f64 {
    let e = d - 1.0;
    let steps = if e.abs() < 1e-4 {
        1
    } else if e.abs() < 1e-2 {
        2
    } else {
        return 1.0 / d.cbrt();
    };
    let mut y = 1.0 - e / 3.0 + 2.0 * e * e / 9.0;
    for _ in 0..steps {
        y = y * (4.0 - d * y * y * y) / 3.0;
    }
    y
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The inverse cube root agrees with 1 / cbrt to a few units of the last place on
    /// both sides of each branch's bound (det B = 1 after `normalise_det` is checked in
    /// `dev_is_traceless_and_det_normalised`).
    #[test]
    fn inverse_cube_root_within_a_few_ulp() {
        let mut worst: f64 = 0.0;
        for i in 0..200_001 {
            // d from 1 - 0.03 to 1 + 0.03, denser near 1
            let t = (i as f64 - 100_000.0) / 100_000.0;
            let d = 1.0 + 0.03 * t * t * t;
            let want = 1.0 / d.cbrt();
            worst = worst.max(((inv_cbrt(d) - want) / want).abs());
        }
        assert!(worst < 4.0 * f64::EPSILON, "{worst:e}");
        for d in [
            1.0f64,
            1.0 + 0.99e-4,
            1.0 - 0.99e-4,
            1.0 + 1.01e-4,
            1.0 + 0.0099,
            1.0 - 0.0099,
            0.5,
            7.3,
        ] {
            let want = 1.0 / d.cbrt();
            assert!(
                ((inv_cbrt(d) - want) / want).abs() < 4.0 * f64::EPSILON,
                "{d}"
            );
        }
    }

    #[test]
    fn dev_is_traceless_and_det_normalised() {
        let mut b = [1.3, 0.9, 1.1, 0.2, -0.1, 0.05];
        assert!(normalise_det::<3>(&mut b));
        assert!((det::<3>(&sym_to_full::<3>(&b)) - 1.0).abs() < 1e-14);
        let mut s = [0.0; 6];
        neo_hookean_dev::<3>(2.0, &b, &mut s);
        assert!((s[0] + s[1] + s[2]).abs() < 1e-14);
        assert!((s[3] - 2.0 * b[3]).abs() < 1e-15);
        // plane strain: in-plane trace of the deviator equals -(zz part) = -(1 - tr/3) G
        let b2 = [1.2, 1.0 / 1.2, 0.0];
        let mut s2 = [0.0; 3];
        neo_hookean_dev::<2>(1.0, &b2, &mut s2);
        let tr = 1.2 + 1.0 / 1.2 + 1.0;
        assert!((s2[0] + s2[1] + (1.0 - tr / 3.0)).abs() < 1e-14);
    }
}
