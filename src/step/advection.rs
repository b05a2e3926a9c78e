//! Transport of velocity and of cell quantities (B, material shares) by the scheme the
//! scene selects. Only first-order upwind (the paper's scheme) exists today; the
//! [`Scheme`] switch is where higher-order schemes will plug in.
//!
//! Velocity is advected on the node lattice, non-conservatively, with the node's own
//! velocity. Cell quantities use the face velocities (mean normal velocity of the face's
//! nodes) in the non-conservative upwind form q -= dt sum_k [u-^+ (q - q_-) + u+^- (q_+ - q)]/h_k,
//! which keeps a uniform field exactly uniform (Galilean invariance) and is monotone for
//! sum_k |u_k| dt / h_k <= 1.

use crate::fields::FREE;
use crate::grid::Grid;
use crate::par::SharedMut;
use crate::scene::schema::Scheme;

/// Advects the nodal velocity; constrained nodes are left for the caller to reset.
pub fn advect_velocity<const D: usize>(
    _scheme: Scheme,
    grid: &Grid<D>,
    kind: &[u8],
    v: &mut [Vec<f64>; D],
    tmp: &mut [Vec<f64>; D],
    dt: f64,
) {
    for k in 0..D {
        tmp[k].copy_from_slice(&v[k]);
    }
    let out: [SharedMut; D] = std::array::from_fn(|k| SharedMut(v[k].as_mut_ptr()));
    let tmp = &*tmp;
    crate::par::for_each_range(grid.nnodes, |range| {
        for a in range {
            if kind[a] != FREE {
                continue;
            }
            let ijk = grid.node_ijk(a);
            let u: [f64; D] = std::array::from_fn(|k| tmp[k][a]);
            let mut dv = [0.0; D];
            for k in 0..D {
                if u[k] == 0.0 {
                    continue;
                }
                let dir = if u[k] > 0.0 { -1 } else { 1 };
                let Some(nb) = grid.node_neighbour(ijk, k, dir) else {
                    continue;
                };
                let c = u[k].abs() * dt / grid.h[k];
                for m in 0..D {
                    dv[m] += c * (tmp[m][nb] - tmp[m][a]);
                }
            }
            for m in 0..D {
                // SAFETY: each node is written by exactly one chunk
                unsafe { out[m].write(a, tmp[m][a] + dv[m]) };
            }
        }
    });
}

/// Face velocities of a cell: `(minus, plus)` normal velocity per axis.
#[inline]
pub fn face_velocities<const D: usize>(
    v: &[Vec<f64>; D],
    nodes: &[usize; crate::grid::MAX_NODES],
) -> ([f64; D], [f64; D]) {
    let mut lo = [0.0; D];
    let mut hi = [0.0; D];
    let half = (Grid::<D>::NODES / 2) as f64;
    for a in 0..Grid::<D>::NODES {
        for k in 0..D {
            let u = v[k][nodes[a]];
            if a >> k & 1 == 1 {
                hi[k] += u;
            } else {
                lo[k] += u;
            }
        }
    }
    for k in 0..D {
        lo[k] /= half;
        hi[k] /= half;
    }
    (lo, hi)
}

/// Advects a cell field with `per_cell` values per cell (all moved with the same face
/// velocities), e.g. B at the Gauss points or a material share.
pub fn advect_cells<const D: usize>(
    _scheme: Scheme,
    grid: &Grid<D>,
    v: &[Vec<f64>; D],
    q: &mut [f64],
    per_cell: usize,
    tmp: &mut Vec<f64>,
    dt: f64,
) {
    tmp.resize(q.len(), 0.0);
    tmp.copy_from_slice(q);
    let tmp = &*tmp;
    crate::par::for_each_item_block(q, per_cell, |first, block| {
        for (ci, qc) in block.chunks_mut(per_cell).enumerate() {
            let c = first + ci;
            let ijk = grid.cell_ijk(c);
            let nodes = grid.cell_nodes(ijk);
            let (lo, hi) = face_velocities(v, &nodes);
            for k in 0..D {
                let cin = lo[k].max(0.0) * dt / grid.h[k];
                if cin > 0.0 {
                    if let Some(nb) = grid.cell_neighbour(ijk, k, -1) {
                        for s in 0..per_cell {
                            qc[s] += cin * (tmp[nb * per_cell + s] - tmp[c * per_cell + s]);
                        }
                    }
                }
                let cout = (-hi[k]).max(0.0) * dt / grid.h[k];
                if cout > 0.0 {
                    if let Some(nb) = grid.cell_neighbour(ijk, k, 1) {
                        for s in 0..per_cell {
                            qc[s] += cout * (tmp[nb * per_cell + s] - tmp[c * per_cell + s]);
                        }
                    }
                }
            }
        }
    });
}
