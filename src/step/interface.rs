//! Interface transport between the two deformable materials.
//!
//! Today: the share of the deformable volume held by material 0 is transported by the
//! same upwind operator as B (adequate for the flat, tangentially sheared interfaces of
//! the sandwich and for checks like a disc carried by a uniform flow). This is the seam
//! where PLIC (Youngs) reconstruction with geometric, per-material fluxes (and fluxes of
//! B that follow the material) replaces it.

use super::advection::advect_cells;
use crate::grid::Grid;
use crate::scene::schema::Scheme;

/// Transports the material share with the face velocities of `v`.
pub fn transport_share<const D: usize>(
    scheme: Scheme,
    grid: &Grid<D>,
    v: &[Vec<f64>; D],
    share: &mut [f64],
    tmp: &mut Vec<f64>,
    dt: f64,
) {
    advect_cells(scheme, grid, v, share, 1, tmp, dt);
}
