//! PLIC (piecewise-linear interface) geometry in a unit box, 2D and 3D, in closed form.
//!
//! The material in a cell is the half-space `{x in [0,1]^D : m . x <= alpha}` (coordinates
//! scaled by the cell size, so for a cell of size h the normal is `m_k = n_k h_k`; `m`
//! points out of the material).

/// Fraction of the unit box `[0,1]^D` lying in `{x : m . x <= alpha}`.
pub fn volume_fraction<const D: usize>(m: [f64; D], alpha: f64) -> f64 {
    let _ = (m, alpha);
    unimplemented!()
}

/// The plane constant `alpha` with `volume_fraction(m, alpha) == f` (f clamped to [0, 1]).
pub fn plane_constant<const D: usize>(m: [f64; D], f: f64) -> f64 {
    let _ = (m, f);
    unimplemented!()
}
