//! The reference map (`solver.strain = "reference-map"`): instead of carrying B, the
//! step carries the nodal field xi(x, t), the position each point's material had at the
//! start, and derives B from it.
//!
//! xi obeys d xi / dt + v . grad xi = 0 and is advected on the node lattice with the
//! step's projected velocity, by the update the velocity's transport uses (see
//! [`crate::step::advection`]). B = F F^T with F = (grad xi)^-1, that is B = (H^T H)^-1
//! with H = grad xi, the Q1 gradient at each Gauss point, scaled to det B = 1.
//!
//! The state holds the map's displacement u = x - xi, not xi: u is periodic where the grid
//! is (xi = x is not: across a periodic seam it jumps by the box), it is small where x is
//! large (no cancellation), and u obeys du/dt + v . grad u = v. The update below is the
//! one of xi written for u: every scheme here carries the linear x exactly, so the x part
//! contributes dt v_k to u_k along each axis that has an upstream node.
//!
//! Why: B is a nonlinear function of the deformation, and the numerical diffusion of a
//! transport mixes neighbouring B, whose mean is not isochoric; scaling it back to det 1
//! lowers tr B, that is the elastic energy (docs/verification.md, "Energy budget"). xi
//! is nearly linear in x (exactly so where the material is undeformed or translated,
//! which every scheme here carries exactly), and mixing it is linear.
//!
//! At a bonded rigid surface the map has a kink: inside the body it is the body's own
//! (x - shift), outside it the rubber's, whose gradient differs. Upwind stencils that
//! reach across the kink make an O(1) error in the gradient, which piles up as noise in
//! the first cells around the shaft until the map folds there (the elastic annulus at 5
//! mm and 64 cells folded within a period). So the nodes of the rigid bodies near their
//! surfaces carry the rubber's map extended across the surface ([`fill_rigid`]), and a
//! cut cell's Q1 gradient is then the rubber's own, not one diluted by the rigid part:
//! its B needs no cut-cell scaling. The stress weights stay the cut-cell rule's.

use crate::fields::{Fields, FIXED};
use crate::grid::Grid;
use crate::material::Material;
use crate::step::momentum;

/// The identity map (u = 0) at every node.
pub fn identity<const D: usize>(grid: &Grid<D>) -> [Vec<f64>; D] {
    std::array::from_fn(|_| vec![0.0; grid.nnodes])
}

/// Advects the map's displacement `u` over `dt` with the nodal velocity `v` (`third`: the
/// third-order update; `tmp` scratch; see [`crate::step::advection::advect_displacement`]).
/// Returns the largest nodal Courant number, sum_k |v_k| dt / h_k.
pub fn advect<const D: usize>(
    grid: &Grid<D>,
    third: bool,
    v: &[Vec<f64>; D],
    u: &mut [Vec<f64>; D],
    tmp: &mut [Vec<f64>; D],
    dt: f64,
) -> f64 {
    crate::step::advection::advect_displacement(grid, third, v, u, tmp, dt);
    (0..grid.nnodes)
        .map(|a| (0..D).map(|k| v[k][a].abs() * dt / grid.h[k]).sum::<f64>())
        .fold(0.0, f64::max)
}

/// A bonded circular rigid surface for [`fill_rigid`]: the shaft (rigid inside) or the
/// housing (rigid outside).
#[derive(Debug, Clone, Copy)]
pub struct Bond {
    /// Centre now (m).
    pub centre: [f64; 2],
    /// Radius (m).
    pub radius: f64,
    /// Whether the rigid body is the inside of the circle (the shaft) or the outside
    /// (the housing).
    pub inside: bool,
    /// The body's displacement since the start, in the plane: its material is at x -
    /// shift.
    pub shift: [f64; 2],
}

impl Bond {
    /// Depth of the in-plane point `x` inside the rigid body (negative outside).
    pub fn depth(&self, x: [f64; 2]) -> f64 {
        let r = ((x[0] - self.centre[0]).powi(2) + (x[1] - self.centre[1]).powi(2)).sqrt();
        if self.inside {
            self.radius - r
        } else {
            r - self.radius
        }
    }
}

/// Sets the map on the nodes of the rigid bodies. Nodes deeper than `band` in a body take its
/// own map, `x - shift`; nodes within `band` of its surface (and those snapped onto it
/// from within `snap` outside) take the rubber's map extended across the surface, so
/// that the advection's stencils and the cut cells' gradients see the rubber's smooth
/// field and not the kink where the body's map meets it. The extension is linear along
/// the normal and anchored at the surface point p under the node, where a bonded rubber's
/// map is exact: its displacement there is the body's, u(p) = shift. Its normal derivative
/// is the secant (u(q) - u(p)) / delta to q = p + delta n in the rubber (n the normal into
/// the rubber; delta the first of 2, 3 or 4 cells whose interpolation cell holds no rigid
/// node; u(q) bilinear), and a node at depth d below p takes u(p) - d (u(q) - u(p)) /
/// delta. Where no such q exists (another rigid body or the grid's edge within 4 cells)
/// the node takes the body's own map, and is counted in the return value. Fixed nodes of
/// walls take u = 0; free nodes and those of moving walls keep theirs.
pub fn fill_rigid<const D: usize>(
    grid: &Grid<D>,
    kind: &[u8],
    u: &mut [Vec<f64>; D],
    bonds: &[Bond],
    band: f64,
    snap: f64,
) -> u64 {
    let hmax = grid.h[0].max(grid.h[1]);
    let rigid_at = |x: [f64; 2]| bonds.iter().any(|b| b.depth(x) > -snap);
    let mut ghosts: Vec<(usize, [f64; D])> = Vec::new();
    let mut fallbacks = 0;
    for a in 0..grid.nnodes {
        let ijk = grid.node_ijk(a);
        let x = grid.node_pos(ijk);
        let xy = [x[0], x[1]];
        let Some(b) = bonds.iter().find(|b| b.depth(xy) > -snap) else {
            if kind[a] == FIXED {
                for uk in u.iter_mut() {
                    uk[a] = 0.0;
                }
            }
            continue;
        };
        let d = b.depth(xy);
        let own = |k: usize| if k < 2 { b.shift[k] } else { 0.0 };
        if d > band {
            for k in 0..D {
                u[k][a] = own(k);
            }
            continue;
        }
        let (ex, ey) = (x[0] - b.centre[0], x[1] - b.centre[1]);
        let r = (ex * ex + ey * ey).sqrt();
        if r == 0.0 {
            for k in 0..D {
                u[k][a] = own(k);
            }
            fallbacks += 1;
            continue;
        }
        let e = [ex / r, ey / r];
        let n = if b.inside { e } else { [-e[0], -e[1]] };
        let p = [b.centre[0] + b.radius * e[0], b.centre[1] + b.radius * e[1]];
        let mut g = [0.0; D];
        // the first distance whose interpolation cell holds no rigid node
        let mut found = None;
        for m in 2..=4 {
            let delta = m as f64 * hmax;
            let q = [p[0] + delta * n[0], p[1] + delta * n[1]];
            if let Some((nodes, w)) = cell_at(grid, q, ijk) {
                let clear = nodes.iter().all(|&c| {
                    let xc = grid.node_pos(grid.node_ijk(c));
                    !rigid_at([xc[0], xc[1]])
                });
                if clear {
                    found = Some((delta, nodes, w));
                    break;
                }
            }
        }
        let Some((delta, nodes, w)) = found else {
            // no rubber 2 to 4 cells out (another rigid body or the grid's edge there):
            // the body's own map
            for k in 0..D {
                u[k][a] = own(k);
            }
            fallbacks += 1;
            continue;
        };
        for k in 0..D {
            let uq: f64 = nodes.iter().zip(&w).map(|(&c, w)| w * u[k][c]).sum();
            let up = own(k);
            let slope = (uq - up) / delta;
            // at depth d (below p; the node may sit up to `snap` outside)
            g[k] = up - d * slope;
        }
        ghosts.push((a, g));
    }
    for (a, g) in ghosts {
        for k in 0..D {
            u[k][a] = g[k];
        }
    }
    fallbacks
}

/// The four nodes of the in-plane cell holding `q` (in the layer of `at` in 3D), with
/// their bilinear weights; None outside the grid.
fn cell_at<const D: usize>(
    grid: &Grid<D>,
    q: [f64; 2],
    at: [usize; D],
) -> Option<([usize; 4], [f64; 4])> {
    let mut ij = [0usize; 2];
    let mut t = [0.0; 2];
    for k in 0..2 {
        let s = (q[k] - grid.min[k]) / grid.h[k];
        if !(0.0..grid.n[k] as f64).contains(&s) {
            return None;
        }
        let i = s.floor() as usize;
        ij[k] = i.min(grid.n[k] - 1);
        t[k] = s - ij[k] as f64;
    }
    let node = |di: usize, dj: usize| {
        let mut m = at;
        m[0] = ij[0] + di;
        m[1] = ij[1] + dj;
        grid.node_index(m)
    };
    Some((
        [node(0, 0), node(1, 0), node(0, 1), node(1, 1)],
        [
            (1.0 - t[0]) * (1.0 - t[1]),
            t[0] * (1.0 - t[1]),
            (1.0 - t[0]) * t[1],
            t[0] * t[1],
        ],
    ))
}

/// B of the elastic material (the scene's only deformable one) at every Gauss point of the
/// cells that hold it, from the reference map (B = I in the others). Returns the number of
/// Gauss points where grad xi has no positive determinant (a fold of the map, which no
/// deformation makes): their B is left as it was, and the caller counts them.
pub fn set_b<const D: usize>(grid: &Grid<D>, mats: &[Material], fields: &mut Fields<D>) -> u64 {
    let folds = std::sync::atomic::AtomicU64::new(0);
    let (ng, nsym, ndef) = (Grid::<D>::GPS, Grid::<D>::SYM, mats.len());
    let Some(m) = mats.iter().position(|m| m.is_elastic()) else {
        return 0;
    };
    let mut b_all = std::mem::take(&mut fields.b[0]);
    let fr: &Fields<D> = fields;
    let u = fr
        .map_u
        .as_ref()
        .expect("the scene carries a reference map");
    crate::par::for_each_item_block(&mut b_all, ng * nsym, |first, block| {
        let mut n = 0;
        for (ci, bc) in block.chunks_mut(ng * nsym).enumerate() {
            let c = first + ci;
            // a cell without the rubber (round-off traces of it count as none, as in the
            // transport of B) has no strain: B = I, so that the trace's full stress weight
            // under the concentrated rule carries no stress from the extension inside a body
            if momentum::fractions(fr, ndef, c).def[m] <= crate::step::interface::EMPTY {
                for blk in bc.chunks_mut(nsym) {
                    crate::material::set_identity::<D>(blk);
                }
                continue;
            }
            let uv = grid.cell_velocities(u, &grid.cell_nodes(grid.cell_ijk(c)));
            for (g, dn) in grid.dn_gp.iter().enumerate().take(ng) {
                // H = grad xi = I - grad u
                let mut h = crate::step::walls::gradient(dn, &uv);
                for (i, row) in h.iter_mut().enumerate() {
                    for (j, x) in row.iter_mut().enumerate() {
                        *x = if i == j { 1.0 } else { 0.0 } - *x;
                    }
                }
                if crate::material::det::<D>(&h) <= 0.0 {
                    n += 1;
                    continue;
                }
                // C = H^T H and B = C^-1: its adjugate, scaled to det 1
                let mut cm = [[0.0; D]; D];
                for i in 0..D {
                    for j in 0..D {
                        for k in 0..D {
                            cm[i][j] += h[k][i] * h[k][j];
                        }
                    }
                }
                let mut b = [0.0; 6];
                adjugate_sym::<D>(&cm, &mut b);
                if crate::material::normalise_det::<D>(&mut b[..nsym]) {
                    bc[g * nsym..(g + 1) * nsym].copy_from_slice(&b[..nsym]);
                } else {
                    n += 1;
                }
            }
        }
        folds.fetch_add(n, std::sync::atomic::Ordering::Relaxed);
    });
    fields.b[0] = b_all;
    folds.into_inner()
}

/// The adjugate of the symmetric matrix `c` (its inverse times its determinant), as
/// symmetric components.
fn adjugate_sym<const D: usize>(c: &[[f64; D]; D], out: &mut [f64]) {
    use crate::material::sym_index;
    if D == 2 {
        out[sym_index::<D>(0, 0)] = c[1][1];
        out[sym_index::<D>(1, 1)] = c[0][0];
        out[sym_index::<D>(0, 1)] = -c[0][1];
    } else {
        let m = |i: usize, j: usize| c[i % 3][j % 3];
        for i in 0..3 {
            for j in i..3 {
                // cofactor of (j, i) = cofactor of (i, j) for a symmetric matrix
                out[sym_index::<D>(i, j)] =
                    m(i + 1, j + 1) * m(i + 2, j + 2) - m(i + 1, j + 2) * m(i + 2, j + 1);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fields::{FREE, SHAFT};

    /// The extension across a bonded shaft, on the map's displacement u: a map that is the
    /// shaft's own translation everywhere is extended exactly, and a bonded map whose
    /// displacement falls linearly along the radius, u = s (1 - (r - a) / L), is continued
    /// into the shaft along that line within the bilinear interpolation's error (measured:
    /// 0.5 % of what the body's own map would be off by there); deep nodes take the body's
    /// map, free ones are untouched, and nothing falls back.
    #[test]
    fn extension_across_the_shaft() {
        let n = 64;
        let h = 0.064 / n as f64;
        let grid = Grid::<2>::new([n, n], [h, h], [-0.032, -0.032], [false, false]);
        let (a, l, s) = (0.01, 0.02, [1.5e-3, -0.5e-3]);
        let centre = [s[0], s[1]];
        let bond = Bond {
            centre,
            radius: a,
            inside: true,
            shift: s,
        };
        let mut kind = vec![FREE; grid.nnodes];
        for (a_, k) in kind.iter_mut().enumerate() {
            let x = grid.node_pos(grid.node_ijk(a_));
            if bond.depth(x) > 0.0 {
                *k = SHAFT;
            }
        }
        let band = 2.0 * h;
        // 1. a rigid translation everywhere
        let mut u = identity(&grid);
        for a_ in 0..grid.nnodes {
            let inside = kind[a_] == SHAFT;
            for k in 0..2 {
                u[k][a_] = if inside { 7.0 } else { s[k] };
            }
        }
        assert_eq!(fill_rigid(&grid, &kind, &mut u, &[bond], band, 1e-12), 0);
        for a_ in 0..grid.nnodes {
            for k in 0..2 {
                assert!((u[k][a_] - s[k]).abs() < 1e-15, "{a_} {k}");
            }
        }
        // 2. a bonded map whose displacement falls linearly along the radius
        let exact = |x: [f64; 2]| {
            let r = ((x[0] - centre[0]).powi(2) + (x[1] - centre[1]).powi(2)).sqrt();
            let phi = 1.0 - (r - a) / l;
            [s[0] * phi, s[1] * phi]
        };
        let mut u = identity(&grid);
        for a_ in 0..grid.nnodes {
            let x = grid.node_pos(grid.node_ijk(a_));
            let e = if kind[a_] == SHAFT {
                [9.0, 9.0]
            } else {
                exact(x)
            };
            u[0][a_] = e[0];
            u[1][a_] = e[1];
        }
        let before = u.clone();
        assert_eq!(fill_rigid(&grid, &kind, &mut u, &[bond], band, 1e-12), 0);
        let (mut worst, mut ghosts) = (0.0f64, 0);
        for a_ in 0..grid.nnodes {
            let x = grid.node_pos(grid.node_ijk(a_));
            let d = bond.depth(x);
            if kind[a_] == FREE {
                assert_eq!([u[0][a_], u[1][a_]], [before[0][a_], before[1][a_]]);
            } else if d > band {
                assert_eq!([u[0][a_], u[1][a_]], s);
            } else {
                ghosts += 1;
                let e = exact(x);
                let err = ((u[0][a_] - e[0]).powi(2) + (u[1][a_] - e[1]).powi(2)).sqrt();
                // the body's own map is off by |s| d / L here
                let own = s[0].hypot(s[1]) * d / l;
                worst = worst.max(err / own.max(1e-3 * h));
            }
        }
        assert!(ghosts > 50, "{ghosts}");
        assert!(worst < 0.02, "worst error {worst} of the body's own map's");
    }

    /// The same for the housing (rigid outside the circle, at rest): a bonded map whose
    /// displacement grows linearly inward from the bore is continued outward.
    #[test]
    fn extension_across_the_housing() {
        let n = 64;
        let h = 0.064 / n as f64;
        let grid = Grid::<2>::new([n, n], [h, h], [-0.032, -0.032], [false, false]);
        let (b_, l) = (0.028, 0.02);
        let s = [1e-3, 0.4e-3];
        let bond = Bond {
            centre: [0.0, 0.0],
            radius: b_,
            inside: false,
            shift: [0.0, 0.0],
        };
        let kind: Vec<u8> = (0..grid.nnodes)
            .map(|a_| {
                if bond.depth(grid.node_pos(grid.node_ijk(a_))) > 0.0 {
                    crate::fields::FIXED
                } else {
                    FREE
                }
            })
            .collect();
        let exact = |x: [f64; 2]| {
            let r = x[0].hypot(x[1]);
            let phi = (b_ - r) / l;
            [s[0] * phi, s[1] * phi]
        };
        let mut u = identity(&grid);
        for a_ in 0..grid.nnodes {
            let x = grid.node_pos(grid.node_ijk(a_));
            let e = if kind[a_] == FREE {
                exact(x)
            } else {
                [5.0, 5.0]
            };
            u[0][a_] = e[0];
            u[1][a_] = e[1];
        }
        let band = 2.0 * h;
        // every node within the band of the bore has rubber 2 cells inward: no fallback
        assert_eq!(fill_rigid(&grid, &kind, &mut u, &[bond], band, 1e-12), 0);
        let mut worst = 0.0f64;
        for a_ in 0..grid.nnodes {
            let x = grid.node_pos(grid.node_ijk(a_));
            let d = bond.depth(x);
            if kind[a_] == FREE || d <= 0.0 {
                continue;
            }
            if d > band {
                assert_eq!([u[0][a_], u[1][a_]], [0.0, 0.0]);
                continue;
            }
            let e = exact(x);
            let err = ((u[0][a_] - e[0]).powi(2) + (u[1][a_] - e[1]).powi(2)).sqrt();
            worst = worst.max(err / (s[0].hypot(s[1]) * d / l).max(1e-3 * h));
        }
        assert!(worst < 0.02, "worst error {worst}");
    }

    /// The adjugate of a symmetric positive definite matrix times the matrix is det I.
    #[test]
    fn adjugate_is_det_times_inverse() {
        let c2 = [[2.0, 0.3], [0.3, 1.5]];
        let mut a2 = [0.0; 3];
        adjugate_sym::<2>(&c2, &mut a2);
        let a2f = crate::material::sym_to_full::<2>(&a2);
        let d2 = crate::material::det::<2>(&c2);
        for i in 0..2 {
            for j in 0..2 {
                let s: f64 = (0..2).map(|k| a2f[i][k] * c2[k][j]).sum();
                assert!((s - if i == j { d2 } else { 0.0 }).abs() < 1e-14);
            }
        }
        let c3 = [[2.0, 0.3, -0.2], [0.3, 1.5, 0.4], [-0.2, 0.4, 1.2]];
        let mut a3 = [0.0; 6];
        adjugate_sym::<3>(&c3, &mut a3);
        let a3f = crate::material::sym_to_full::<3>(&a3);
        let d3 = crate::material::det::<3>(&c3);
        for i in 0..3 {
            for j in 0..3 {
                let s: f64 = (0..3).map(|k| a3f[i][k] * c3[k][j]).sum();
                assert!(
                    (s - if i == j { d3 } else { 0.0 }).abs() < 1e-14,
                    "{i} {j} {s}"
                );
            }
        }
    }
}
