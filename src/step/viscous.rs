//! Implicit (Crank-Nicolson) integration of the viscous stress, for scenes whose explicit
//! viscous limit is far below every other limit (a thick fluid: the explicit step of
//! `annulus-fluid`, mu = 100 Pa s, is 4 us at 48 cells against a drive period of 0.1 s).
//!
//! The momentum kick with the viscous force taken at the mean of the old and new
//! velocities, `M (v1 - v0) = dt (f_rest - K (v0 + v1) / 2)`, is the linear system
//! `(M + dt/2 K) v1 = M v0 - dt/2 K v0 + dt f_rest` on the free nodes, with v1 given on
//! the constrained ones. K is the Q1 matrix of `sigma = mu (L + L^T)` with the cells'
//! mixture viscosities (the same weights the explicit assembly uses), symmetric positive
//! semi-definite, so the system is symmetric positive definite and is solved by
//! Jacobi-preconditioned conjugate gradients, matrix-free.

use crate::fields::{FREE, SHAFT};
use crate::grid::{Grid, MAX_NODES};
use crate::step::walls::WallEdges;

/// Weight of the viscous term of the pressure update (see [`Implicit::correct_pressure`]).
pub const UZAWA_WEIGHT: f64 = 1.5;

/// Scratch and settings of the implicit viscous solve.
#[derive(Debug, Clone, Default)]
pub struct Implicit<const D: usize> {
    /// Cell viscosity (Pa s) with the cut-cell weights.
    pub mu: Vec<f64>,
    /// Integrated divergence of the velocity before the projection (m^2/s per cell in
    /// 2D), for the pressure's rotational correction.
    pub div: Vec<f64>,
    /// The pressure at the start of the current Uzawa pass.
    p_pass: Vec<f64>,
    /// The pressure at the start of the step.
    p_start: Vec<f64>,
    v0: Vec<Vec<f64>>,
    diag: Vec<Vec<f64>>,
    r: Vec<Vec<f64>>,
    z: Vec<Vec<f64>>,
    p: Vec<Vec<f64>>,
    q: Vec<Vec<f64>>,
}

/// What one solve did.
#[derive(Debug, Clone, Copy, Default)]
pub struct SolveReport {
    /// CG iterations.
    pub iterations: u32,
    /// Final residual relative to the right-hand side.
    pub relative_residual: f64,
}

/// out = K v: the nodal viscous forces with their sign reversed (`K` is positive
/// semi-definite), over the cells with a viscosity, with the edge rule's scales `edges`.
pub fn apply<const D: usize>(
    grid: &Grid<D>,
    mu: &[f64],
    v: &[Vec<f64>],
    out: &mut [Vec<f64>],
    edges: &WallEdges<D>,
) {
    let nn = Grid::<D>::NODES;
    let ng = Grid::<D>::GPS;
    let w = grid.vol / ng as f64;
    for o in out.iter_mut() {
        o.fill(0.0);
    }
    let ke = unit_stiffness(grid);
    for c in 0..grid.ncells {
        let m = mu[c];
        if m <= 0.0 {
            continue;
        }
        let nodes = grid.cell_nodes(grid.cell_ijk(c));
        let mut vel = [[0.0; D]; 8];
        for a in 0..nn {
            for k in 0..D {
                vel[a][k] = v[k][nodes[a]];
            }
        }
        let fa = match edges.scales(c) {
            // the grid's own gradients: the unit element matrix times the viscosity
            None => element_forces::<D>(&ke, &vel, m),
            Some(_) => gauss_point_forces::<D>(&edges.gradients(grid, c)[..], &vel, w * m),
        };
        for a in 0..nn {
            for i in 0..D {
                out[i][nodes[a]] += fa[a][i];
            }
        }
    }
}

/// A cell's nodal forces of [`apply`] from its element matrix at unit viscosity `ke`
/// ([`unit_stiffness`]), its nodes' velocities and its viscosity `m`.
fn element_forces<const D: usize>(
    ke: &[[f64; ELEMENT]; ELEMENT],
    vel: &[[f64; D]; 8],
    m: f64,
) -> [[f64; D]; 8] {
    let nn = Grid::<D>::NODES;
    let mut fa = [[0.0; D]; 8];
    for a in 0..nn {
        for i in 0..D {
            let row = &ke[a * D + i];
            let mut t = 0.0;
            for b in 0..nn {
                for k in 0..D {
                    t += row[b * D + k] * vel[b][k];
                }
            }
            fa[a][i] = m * t;
        }
    }
    fa
}

/// A cell's nodal forces of [`apply`] summed over its Gauss points, with the
/// shape-function gradients `dns` (the edge rule's scaled ones in a cut cell) and the
/// Gauss weight times the viscosity `wm`.
fn gauss_point_forces<const D: usize>(
    dns: &[[[f64; D]; MAX_NODES]],
    vel: &[[f64; D]; 8],
    wm: f64,
) -> [[f64; D]; 8] {
    let nn = Grid::<D>::NODES;
    let ng = Grid::<D>::GPS;
    let mut fa = [[0.0; D]; 8];
    for dn in dns.iter().take(ng) {
        let mut l = [[0.0; D]; D];
        for a in 0..nn {
            for i in 0..D {
                for j in 0..D {
                    l[i][j] += vel[a][i] * dn[a][j];
                }
            }
        }
        let mut s = [[0.0; D]; D];
        for i in 0..D {
            for j in 0..D {
                s[i][j] = wm * (l[i][j] + l[j][i]);
            }
        }
        for a in 0..nn {
            for i in 0..D {
                let mut t = 0.0;
                for j in 0..D {
                    t += s[i][j] * dn[a][j];
                }
                fa[a][i] += t;
            }
        }
    }
    fa
}

/// Most entries of an element's velocity vector (8 nodes of 3 components).
const ELEMENT: usize = 24;

/// The element matrix of [`apply`] at unit viscosity for a cell with the grid's own
/// gradients: row (a, i), column (b, k) holds w sum_g (delta_ik dN_a . dN_b + dN_b,i
/// dN_a,k), so that the force at (a, i) is mu times the row against the nodes' velocities
/// (the Gauss-point sum of 2 mu sym(grad v) : grad N_a written out once per call).
fn unit_stiffness<const D: usize>(grid: &Grid<D>) -> [[f64; ELEMENT]; ELEMENT] {
    let nn = Grid::<D>::NODES;
    let ng = Grid::<D>::GPS;
    let w = grid.vol / ng as f64;
    let mut ke = [[0.0; ELEMENT]; ELEMENT];
    for dn in grid.dn_gp.iter().take(ng) {
        for a in 0..nn {
            for b in 0..nn {
                let ab: f64 = (0..D).map(|j| dn[a][j] * dn[b][j]).sum();
                for i in 0..D {
                    for k in 0..D {
                        let d = if i == k { ab } else { 0.0 };
                        ke[a * D + i][b * D + k] += w * (d + dn[b][i] * dn[a][k]);
                    }
                }
            }
        }
    }
    ke
}

fn dot<const D: usize>(a: &[Vec<f64>], b: &[Vec<f64>], kind: &[u8]) -> f64 {
    let mut s = 0.0;
    for k in 0..D {
        for n in 0..kind.len() {
            if kind[n] == FREE {
                s += a[k][n] * b[k][n];
            }
        }
    }
    s
}

impl<const D: usize> Implicit<D> {
    fn ensure(&mut self, nnodes: usize) {
        for v in [
            &mut self.v0,
            &mut self.diag,
            &mut self.r,
            &mut self.z,
            &mut self.p,
            &mut self.q,
        ] {
            if v.len() != D || v[0].len() != nnodes {
                *v = vec![vec![0.0; nnodes]; D];
            }
        }
    }

    /// Keeps the velocity and the pressure of the step's start (call before the
    /// constrained nodes take their new velocity).
    pub fn begin_step(&mut self, v: &[Vec<f64>; D], p: &[f64]) {
        self.ensure(v[0].len());
        for k in 0..D {
            self.v0[k].copy_from_slice(&v[k]);
        }
        self.p_pass.clear();
        self.p_pass.extend_from_slice(p);
        self.p_start.clear();
        self.p_start.extend_from_slice(p);
    }

    /// Starts another Uzawa pass from pressure `p`: `dp` gets what the last pass added to
    /// the pressure (for the other forces), and `p` becomes the pass's start.
    pub fn next_pass(&mut self, p: &[f64], dp: &mut [f64]) {
        for (q, (p, p0)) in dp.iter_mut().zip(p.iter().zip(&self.p_pass)) {
            *q = p - p0;
        }
        self.p_pass.copy_from_slice(p);
    }

    /// Whether the pass that ended with pressure `p` moved it by at most `tol` of the
    /// whole step's change (2-norms; measured against the step's change, not against the
    /// pressure itself, which small steps barely change). Where the pressure is at an
    /// extremum in time the step's change vanishes: the reference is then `tol` times the
    /// pressure's variation over the viscous cells (its deviation from its mean there, so
    /// that the arbitrary constant of a pressure fixed only up to one, and the stale values
    /// of cells the shaft covers, count for nothing), and a pass must move the pressure by
    /// less than `tol^2` of that. With the step's change alone, those steps ran to the cap.
    pub fn converged(&self, p: &[f64], tol: f64) -> bool {
        let (mut dp2, mut step2) = (0.0, 0.0);
        let (mut sum, mut count) = (0.0, 0usize);
        for (((p, p0), ps), mu) in p.iter().zip(&self.p_pass).zip(&self.p_start).zip(&self.mu) {
            dp2 += (p - p0) * (p - p0);
            step2 += (p - ps) * (p - ps);
            if *mu > 0.0 {
                sum += p;
                count += 1;
            }
        }
        let mean = if count > 0 { sum / count as f64 } else { 0.0 };
        let var2: f64 = p
            .iter()
            .zip(&self.mu)
            .filter(|(_, mu)| **mu > 0.0)
            .map(|(p, _)| (p - mean) * (p - mean))
            .sum();
        dp2 <= tol * tol * step2.max(tol * tol * var2)
    }

    /// Solves for the new velocity `v` (on entry: the constrained nodes' new values; the
    /// free nodes' entries are the start guess: the step's start velocity in the first
    /// Uzawa pass, the last pass's projected velocity after it), given the lumped mass,
    /// the node kinds, the other forces `f` (elastic and pressure, without viscosity) and
    /// the kick `dt`.
    #[allow(clippy::too_many_arguments)] // the momentum step's arrays, read-only
    pub fn solve(
        &mut self,
        grid: &Grid<D>,
        mass: &[f64],
        kind: &[u8],
        f: &[Vec<f64>; D],
        v: &mut [Vec<f64>; D],
        dt: f64,
        tolerance: f64,
        max_iterations: u32,
        edges: &WallEdges<D>,
    ) -> SolveReport {
        let n = grid.nnodes;
        self.ensure(n);
        let th = 0.5 * dt;
        // diagonal of M + dt/2 K
        for k in 0..D {
            self.diag[k].copy_from_slice(mass);
        }
        let nn = Grid::<D>::NODES;
        let ng = Grid::<D>::GPS;
        let w = grid.vol / ng as f64;
        for c in 0..grid.ncells {
            let m = self.mu[c];
            if m <= 0.0 {
                continue;
            }
            let nodes = grid.cell_nodes(grid.cell_ijk(c));
            let sc = edges.scales(c);
            for a in 0..nn {
                let mut sq = 0.0;
                let mut comp = [0.0; D];
                for g in 0..ng {
                    for j in 0..D {
                        let d = grid.dn_gp[g][a][j] * sc.map_or(1.0, |s| s[a][j]);
                        sq += d * d;
                        comp[j] += d * d;
                    }
                }
                for i in 0..D {
                    self.diag[i][nodes[a]] += th * w * m * (sq + comp[i]);
                }
            }
        }
        // b = M v0 + dt f - dt/2 K v0, and r = b - A x with x = v (the start guess)
        apply(grid, &self.mu, &self.v0, &mut self.q, edges);
        // z = K x
        apply(grid, &self.mu, &v[..], &mut self.z, edges);
        let mut bnorm = 0.0;
        for k in 0..D {
            for a in 0..n {
                if kind[a] == FREE {
                    let b = mass[a] * self.v0[k][a] + dt * f[k][a] - th * self.q[k][a];
                    bnorm += b * b;
                    self.r[k][a] = b - (mass[a] * v[k][a] + th * self.z[k][a]);
                } else {
                    self.r[k][a] = 0.0;
                }
            }
        }
        // relative to the larger of the right-hand side and the first residual (which
        // holds the constrained nodes' new velocities: the whole load of a step from rest)
        let r0 = dot::<D>(&self.r, &self.r, kind).sqrt();
        let bnorm = bnorm.sqrt().max(r0).max(1e-300);
        let mut rep = SolveReport::default();
        let precondition = |r: &[Vec<f64>], diag: &[Vec<f64>], z: &mut [Vec<f64>]| {
            for k in 0..D {
                for a in 0..n {
                    z[k][a] = if kind[a] == FREE {
                        r[k][a] / diag[k][a]
                    } else {
                        0.0
                    };
                }
            }
        };
        precondition(&self.r, &self.diag, &mut self.z);
        for k in 0..D {
            self.p[k].copy_from_slice(&self.z[k]);
        }
        let mut rz = dot::<D>(&self.r, &self.z, kind);
        let mut res = dot::<D>(&self.r, &self.r, kind).sqrt() / bnorm;
        while res > tolerance && rep.iterations < max_iterations {
            apply(grid, &self.mu, &self.p, &mut self.q, edges);
            // q = (M + dt/2 K) p on the free nodes (0 elsewhere) and p . q, in one pass
            // (the sums in the order of `dot`, so the same bits as a pass for each)
            let mut pq = 0.0;
            for k in 0..D {
                let (pk, qk) = (&self.p[k], &mut self.q[k]);
                for a in 0..n {
                    if kind[a] == FREE {
                        let qa = mass[a] * pk[a] + th * qk[a];
                        qk[a] = qa;
                        pq += pk[a] * qa;
                    } else {
                        qk[a] = 0.0;
                    }
                }
            }
            if pq <= 0.0 || !pq.is_finite() {
                break;
            }
            let alpha = rz / pq;
            // the update of v and r, r . r, the preconditioned z and r . z, in one pass
            let (mut rr, mut rz1) = (0.0, 0.0);
            for k in 0..D {
                let (pk, qk, dk) = (&self.p[k], &self.q[k], &self.diag[k]);
                let (vk, rk, zk) = (&mut v[k], &mut self.r[k], &mut self.z[k]);
                for a in 0..n {
                    vk[a] += alpha * pk[a];
                    rk[a] -= alpha * qk[a];
                    if kind[a] == FREE {
                        rr += rk[a] * rk[a];
                        zk[a] = rk[a] / dk[a];
                        rz1 += rk[a] * zk[a];
                    } else {
                        zk[a] = 0.0;
                    }
                }
            }
            rep.iterations += 1;
            res = rr.sqrt() / bnorm;
            let beta = rz1 / rz;
            rz = rz1;
            for k in 0..D {
                let (pk, zk) = (&mut self.p[k], &self.z[k]);
                for a in 0..n {
                    pk[a] = zk[a] + beta * pk[a];
                }
            }
        }
        rep.relative_residual = res;
        rep
    }
}

impl<const D: usize> Implicit<D> {
    /// The viscous part of the pressure update after the projection, `-w mu div v*`:
    /// the projection alone (a Poisson solve scaled by density over the step) answers
    /// for the inertia, and this term for the viscosity (the two halves of Cahouet and
    /// Chabard's preconditioner of the Stokes pressure). With w = 1/2 and one pass it is
    /// the rotational incremental form of the Crank-Nicolson step; repeated passes
    /// (Uzawa iterations, see `Sim::step_dt`) converge to the coupled step whatever w
    /// is, and converge fastest near w = 1.5 (measured on the viscous annulus at 1e4
    /// Pa s: w = 2 diverges).
    pub fn correct_pressure(&self, grid: &Grid<D>, p: &mut [f64]) {
        // (the viscous force that pairs with this pressure is the projected velocity's,
        // see `shaft_force`)
        let inv = 1.0 / grid.vol;
        for c in 0..p.len().min(self.div.len()) {
            p[c] -= UZAWA_WEIGHT * self.mu[c] * self.div[c] * inv;
        }
    }
}

impl<const D: usize> Implicit<D> {
    /// The viscous force on the shaft's nodes, -(K v_mean) summed over them (N per metre
    /// in 2D), at the mean of the step's start velocity and the projected new velocity
    /// `v`: the viscous stress that pairs with the rotationally corrected pressure (the
    /// predicted velocity's would pair with the uncorrected one; mixing the two leaves a
    /// force error of the order of the step over the viscous time h^2 / nu).
    pub fn shaft_force(
        &mut self,
        grid: &Grid<D>,
        kind: &[u8],
        v: &[Vec<f64>; D],
        edges: &WallEdges<D>,
    ) -> [f64; D] {
        let n = grid.nnodes;
        self.ensure(n);
        for k in 0..D {
            for a in 0..n {
                self.p[k][a] = 0.5 * (v[k][a] + self.v0[k][a]);
            }
        }
        apply(grid, &self.mu, &self.p, &mut self.q, edges);
        let mut out = [0.0; D];
        for a in 0..n {
            if kind[a] == SHAFT {
                for k in 0..D {
                    out[k] -= self.q[k][a];
                }
            }
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The unit element matrix times the viscosity gives the forces of the Gauss-point
    /// sum with the grid's own gradients, in 2D and 3D, on stretched cells and for
    /// velocities with every mode of the element (rigid, shear, hourglass): the element
    /// path of `apply` is the same operator.
    #[test]
    fn element_matrix_matches_the_gauss_points() {
        fn check<const D: usize>(grid: &Grid<D>) {
            let nn = Grid::<D>::NODES;
            let ke = unit_stiffness(grid);
            let mut vel = [[0.0; D]; 8];
            for trial in 0..20 {
                let values = crate::bench::lcg_values(nn * D, 12345 + trial as u64);
                for a in 0..nn {
                    for k in 0..D {
                        vel[a][k] = values[a * D + k];
                    }
                }
                let m = 0.3 + trial as f64;
                let w = grid.vol / Grid::<D>::GPS as f64;
                let want = gauss_point_forces::<D>(&grid.dn_gp[..], &vel, w * m);
                let got = element_forces::<D>(&ke, &vel, m);
                let scale = want.iter().flatten().fold(0.0f64, |x, y| x.max(y.abs()));
                for a in 0..nn {
                    for k in 0..D {
                        assert!(
                            (got[a][k] - want[a][k]).abs() <= 1e-13 * scale,
                            "D = {D}, node {a}, axis {k}: {} against {}",
                            got[a][k],
                            want[a][k]
                        );
                    }
                }
            }
        }
        check(&Grid::<2>::new(
            [3, 2],
            [0.7, 1.9],
            [0.0, 0.0],
            [false, false],
        ));
        check(&Grid::<3>::new(
            [2, 2, 2],
            [0.5, 1.3, 2.1],
            [0.0; 3],
            [false; 3],
        ));
    }

    /// The passes' stopping test: against the step's change of pressure, and where the
    /// pressure barely changes over the step (an extremum in time), against `tol` times
    /// the pressure's variation over the viscous cells, so that such a step can converge
    /// at all; a constant added to the pressure, or a stale value in a cell without
    /// viscosity (inside the shaft), does not loosen it.
    #[test]
    fn the_passes_stop_against_the_step_or_the_pressure_at_an_extremum() {
        let mut imp = Implicit::<2> {
            mu: vec![1.0, 1.0, 1.0, 0.0],
            ..Default::default()
        };
        let v = [vec![0.0; 4], vec![0.0; 4]];
        let tol = 1e-2;
        let shift = |p: [f64; 4], d: f64| [p[0] + d, p[1] + d, p[2] + d, p[3]];
        // a step that changes the pressure by 1: a pass moving it by 0.5 % has converged,
        // one moving it by 2 % has not
        let mut dp = vec![0.0; 4];
        imp.begin_step(&v, &[0.0; 4]);
        imp.next_pass(&[1.0; 4], &mut dp);
        assert!(imp.converged(&[1.005; 4], tol));
        assert!(!imp.converged(&[1.02; 4], tol));
        // an extremum: the pressure varies by +-100 over the viscous cells and the step
        // changes it by 1e-6; a pass moving it by 1e-3 (about 1e-5 of it) has converged,
        // which the step's change alone would never allow; one moving it by 2e-2 (above
        // tol^2 of it) has not
        for offset in [0.0, 1e6] {
            let p0 = [offset - 100.0, offset + 100.0, offset, 1e9];
            imp.begin_step(&v, &p0);
            let p1 = shift(p0, 1e-6);
            imp.next_pass(&p1, &mut dp);
            assert!(imp.converged(&shift(p1, 1e-3), tol), "offset {offset}");
            assert!(!imp.converged(&shift(p1, 2e-2), tol), "offset {offset}");
        }
    }

    /// K is symmetric and positive semi-definite, and a rigid motion (translation,
    /// rotation) costs no viscous force: v^T K u = u^T K v, v^T K v >= 0, K v_rigid = 0.
    #[test]
    fn the_viscous_matrix_is_symmetric_and_spares_rigid_motions() {
        let g = Grid::<2>::new([6, 5], [0.1, 0.12], [0.0, 0.0], [false, false]);
        let mu: Vec<f64> = (0..g.ncells).map(|c| 1.0 + (c % 3) as f64).collect();
        let field = |s: f64| -> Vec<Vec<f64>> {
            (0..2)
                .map(|k| {
                    (0..g.nnodes)
                        .map(|a| ((a * (k + 2)) as f64 * s).sin())
                        .collect()
                })
                .collect()
        };
        let (u, v) = (field(0.7), field(1.3));
        let mut ku = vec![vec![0.0; g.nnodes]; 2];
        let mut kv = ku.clone();
        apply(&g, &mu, &u, &mut ku, &WallEdges::default());
        apply(&g, &mu, &v, &mut kv, &WallEdges::default());
        let d = |a: &[Vec<f64>], b: &[Vec<f64>]| -> f64 {
            (0..2)
                .map(|k| a[k].iter().zip(&b[k]).map(|(x, y)| x * y).sum::<f64>())
                .sum()
        };
        let (vku, ukv) = (d(&v, &ku), d(&u, &kv));
        assert!(
            (vku - ukv).abs() <= 1e-12 * vku.abs().max(1.0),
            "{vku} {ukv}"
        );
        assert!(d(&v, &kv) > 0.0);
        // rotation about (0.3, 0.3) plus a translation
        let rigid: Vec<Vec<f64>> = (0..2)
            .map(|k| {
                (0..g.nnodes)
                    .map(|a| {
                        let p = g.node_pos(g.node_ijk(a));
                        if k == 0 {
                            0.5 - (p[1] - 0.3)
                        } else {
                            -0.2 + (p[0] - 0.3)
                        }
                    })
                    .collect()
            })
            .collect();
        let mut kr = ku.clone();
        apply(&g, &mu, &rigid, &mut kr, &WallEdges::default());
        let worst = kr.iter().flatten().fold(0.0f64, |m, x| m.max(x.abs()));
        let scale = kv.iter().flatten().fold(0.0f64, |m, x| m.max(x.abs()));
        assert!(worst < 1e-12 * scale, "{worst:e} against {scale:e}");
    }
}
