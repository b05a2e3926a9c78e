//! Transport of velocity on the node lattice, and the paper's upwind transport of cell
//! quantities (kept for comparison; the materials and B move by [`super::interface`]).
//!
//! Velocity is advected on the node lattice, non-conservatively, with the node's own
//! velocity (`solver.velocity_scheme`): first-order upwind (the paper's scheme, the
//! default), or with [`VelocityScheme::Quickest`] the third-order upwind-biased,
//! time-centred update along each axis, `v_i - nu (v_d - v_u)/2 + nu^2/2 (v_d - 2 v_i +
//! v_u) + nu (1 - nu^2)/6 (v_d - 3 v_i + 3 v_u - v_uu)` (d downstream, u and uu the two
//! nodes upstream, nu the node's Courant number), exact for cubics and for nu = 1; a node
//! without two upstream neighbours and one downstream (a domain boundary) takes the upwind
//! update. The axes' increments are added (unsplit) with the cross terms of the
//! time-centring, dt^2 u_k u_l d_k d_l v by central differences; the third-order mixed
//! terms are left out, so oblique motion converges at second order (without the cross
//! terms, at first; and a uniform velocity carried obliquely with a shaft drifted by 1e-6
//! m/s in 400 steps).
//!
//! Cell quantities use the face velocities (mean normal velocity of the face's nodes) in
//! the non-conservative upwind form q -= dt sum_k [u-^+ (q - q_-) + u+^- (q_+ - q)]/h_k,
//! which keeps a uniform field exactly uniform (Galilean invariance) and is monotone for
//! sum_k |u_k| dt / h_k <= 1.

use crate::fields::FREE;
use crate::grid::Grid;
use crate::par::SharedMut;
use crate::scene::schema::{Scheme, VelocityScheme};

/// Advects the nodal velocity; constrained nodes are left for the caller to reset.
pub fn advect_velocity<const D: usize>(
    scheme: VelocityScheme,
    grid: &Grid<D>,
    kind: &[u8],
    v: &mut [Vec<f64>; D],
    tmp: &mut [Vec<f64>; D],
    dt: f64,
) {
    for k in 0..D {
        tmp[k].copy_from_slice(&v[k]);
    }
    let third = scheme == VelocityScheme::Quickest;
    advect_nodes(grid, Some(kind), third, None, false, v, tmp, dt);
}

/// Advects the displacement `u = x - xi` of a nodal map xi (the reference map) with the
/// nodal velocity `vel`, at every node: the update [`advect_velocity`] makes (`third`: the
/// third-order one) applied to xi. Every scheme here carries the linear x exactly, so its
/// part is `dt vel_k` on `u_k` along each axis that has an upstream node (an axis without
/// one is left alone). `tmp` is scratch.
pub fn advect_displacement<const D: usize>(
    grid: &Grid<D>,
    third: bool,
    vel: &[Vec<f64>; D],
    u: &mut [Vec<f64>; D],
    tmp: &mut [Vec<f64>; D],
    dt: f64,
) {
    for k in 0..D {
        tmp[k].copy_from_slice(&u[k]);
    }
    advect_nodes(grid, None, third, Some(vel), true, u, tmp, dt);
}

/// The nodal update: `out = tmp + dv` at the free nodes of `kind` (every node without
/// it), with the advecting velocity `vel`, or the advected field itself (`tmp`) without;
/// with `carry_x`, plus the x part of a map's displacement (see [`advect_displacement`]).
#[allow(clippy::too_many_arguments)] // the two fields and the update's four settings
fn advect_nodes<const D: usize>(
    grid: &Grid<D>,
    kind: Option<&[u8]>,
    third: bool,
    vel: Option<&[Vec<f64>; D]>,
    carry_x: bool,
    v: &mut [Vec<f64>; D],
    tmp: &[Vec<f64>; D],
    dt: f64,
) {
    let out: [SharedMut; D] = std::array::from_fn(|k| SharedMut(v[k].as_mut_ptr()));
    let vel = vel.unwrap_or(tmp);
    crate::par::for_each_range(grid.nnodes, |range| {
        for a in range {
            if kind.is_some_and(|kind| kind[a] != FREE) {
                continue;
            }
            let ijk = grid.node_ijk(a);
            let u: [f64; D] = std::array::from_fn(|k| vel[k][a]);
            let mut dv = [0.0; D];
            let mut lin = [0.0; D];
            for k in 0..D {
                if u[k] == 0.0 {
                    continue;
                }
                let dir = if u[k] > 0.0 { -1 } else { 1 };
                let Some(nb) = grid.node_neighbour(ijk, k, dir) else {
                    continue;
                };
                lin[k] = dt * u[k];
                let c = u[k].abs() * dt / grid.h[k];
                let far = if third {
                    let down = grid.node_neighbour(ijk, k, -dir);
                    let uu = grid.node_neighbour(grid.node_ijk(nb), k, dir);
                    down.zip(uu)
                } else {
                    None
                };
                if let Some((dn, uu)) = far {
                    let (c2, c3) = (0.5 * c * c, c * (1.0 - c * c) / 6.0);
                    for m in 0..D {
                        let (vd, vi, vu, vuu) = (tmp[m][dn], tmp[m][a], tmp[m][nb], tmp[m][uu]);
                        dv[m] += -0.5 * c * (vd - vu)
                            + c2 * (vd - 2.0 * vi + vu)
                            + c3 * (vd - 3.0 * vi + 3.0 * vu - vuu);
                    }
                    continue;
                }
                for m in 0..D {
                    dv[m] += c * (tmp[m][nb] - tmp[m][a]);
                }
            }
            if third {
                // the cross terms of the time-centring, dt^2 u_k u_l d_k d_l v (central):
                // without them the unsplit update grows long oblique waves
                for k in 0..D {
                    for l in k + 1..D {
                        let ckl = u[k] * u[l] * dt * dt / (grid.h[k] * grid.h[l]);
                        if ckl == 0.0 {
                            continue;
                        }
                        let corner = |dk: isize, dl: isize| {
                            grid.node_neighbour(ijk, k, dk)
                                .and_then(|n| grid.node_neighbour(grid.node_ijk(n), l, dl))
                        };
                        if let (Some(pp), Some(pm), Some(mp), Some(mm)) =
                            (corner(1, 1), corner(1, -1), corner(-1, 1), corner(-1, -1))
                        {
                            for m in 0..D {
                                dv[m] += 0.25
                                    * ckl
                                    * (tmp[m][pp] - tmp[m][pm] - tmp[m][mp] + tmp[m][mm]);
                            }
                        }
                    }
                }
            }
            for m in 0..D {
                let x = tmp[m][a] + dv[m];
                let x = if carry_x { x + lin[m] } else { x };
                // SAFETY: each node is written by exactly one chunk
                unsafe { out[m].write(a, x) };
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

#[cfg(test)]
mod tests {
    use super::*;

    /// Mean error of a wave of v_z carried once around a periodic square by a uniform
    /// in-plane velocity `u` (3D, one cell thick, so v_z is a passive scalar and the
    /// in-plane velocity stays exact) at Courant number 0.25 along the faster axis; the
    /// wave is sin 2 pi (x + y) when both components are set (oblique: the cross terms
    /// matter), sin 2 pi x otherwise.
    fn translate_with(n: usize, scheme: VelocityScheme, u: [f64; 2]) -> f64 {
        let h = 1.0 / n as f64;
        let grid = Grid::<3>::new([n, n, 1], [h, h, h], [0.0; 3], [true, true, true]);
        let kind = vec![FREE; grid.nnodes];
        let oblique = u[1] != 0.0;
        let wave = |p: [f64; 3]| {
            let s = if oblique { p[0] + p[1] } else { p[0] };
            (2.0 * std::f64::consts::PI * s).sin()
        };
        let pos: Vec<[f64; 3]> = (0..grid.nnodes)
            .map(|a| grid.node_pos(grid.node_ijk(a)))
            .collect();
        let mut v = [
            vec![u[0]; grid.nnodes],
            vec![u[1]; grid.nnodes],
            pos.iter().map(|&p| wave(p)).collect(),
        ];
        let mut tmp: [Vec<f64>; 3] = std::array::from_fn(|_| vec![0.0; grid.nnodes]);
        let umax = u[0].abs().max(u[1].abs());
        let dt = 0.25 * h / umax;
        // one period of the wave: a unit length along the faster axis
        for _ in 0..4 * n {
            advect_velocity(scheme, &grid, &kind, &mut v, &mut tmp, dt);
        }
        assert!(v[0].iter().all(|&x| x == u[0]) && v[1].iter().all(|&x| x == u[1]));
        v[2].iter()
            .zip(&pos)
            .map(|(a, &p)| (a - wave(p)).abs())
            .sum::<f64>()
            / grid.nnodes as f64
    }

    /// The order fitted over every resolution (see [`crate::verify::fitted_order`]).
    use crate::verify::fitted_order_over as order_over;

    fn translate(n: usize, scheme: VelocityScheme) -> f64 {
        translate_with(n, scheme, [-1.0, 0.0])
    }

    /// The QUICKEST velocity update converges at third order (fitted over 32..128, all
    /// three points), upwind at first, and QUICKEST is the more accurate at every size.
    #[test]
    fn quickest_velocity_is_third_order() {
        let ns = [32usize, 64, 128];
        let order = |e: &[f64]| order_over(&ns, e);
        let q: Vec<f64> = ns
            .iter()
            .map(|&n| translate(n, VelocityScheme::Quickest))
            .collect();
        let u: Vec<f64> = ns
            .iter()
            .map(|&n| translate(n, VelocityScheme::Upwind))
            .collect();
        let (pq, pu) = (order(&q), order(&u));
        eprintln!("quickest {pq}: {q:?}; upwind {pu}: {u:?}");
        assert!(pq > 2.7, "quickest order {pq}: {q:?}");
        assert!((0.6..1.2).contains(&pu), "upwind order {pu}: {u:?}");
        for (a, b) in q.iter().zip(&u) {
            assert!(a < b);
        }
    }

    /// Oblique motion (u = (1, 1) carrying sin 2 pi (x + y), a whole period, Courant 0.25):
    /// with the cross terms of the time-centring the update converges at second order
    /// (fitted over 32..128: measured 1.99; the third-order mixed terms of the
    /// time-centring are left out) and is 30 times more accurate than upwind at 32 cells;
    /// without the cross terms it is first order (measured 1.07, error 0.22 at 32).
    #[test]
    fn quickest_velocity_is_accurate_for_oblique_motion() {
        let ns = [32usize, 64, 128];
        let e: Vec<f64> = ns
            .iter()
            .map(|&n| translate_with(n, VelocityScheme::Quickest, [1.0, 1.0]))
            .collect();
        let p = order_over(&ns, &e);
        let up = translate_with(32, VelocityScheme::Upwind, [1.0, 1.0]);
        eprintln!("oblique quickest {p}: {e:?}; upwind at 32: {up}");
        assert!(p > 1.8, "oblique order {p}: {e:?}");
        assert!(e[0] < 0.1 * up, "quickest {} against upwind {up}", e[0]);
    }
}
