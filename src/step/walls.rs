//! The `edge` cut-cell rule: no-slip at a rigid surface that cuts the cells, placed where
//! the surface crosses each cell edge rather than at the rigid nodes.
//!
//! A Q1 velocity gradient is a weighted sum of differences along the cell's edges (along
//! axis j, of the edges parallel to j). Where an edge joins a rigid node (inside the shaft,
//! or in the housing) to a free one, the rigid node's velocity is the body's, but the body
//! ends where its surface crosses the edge, a fraction `e` of the edge away from the free
//! node: the velocity goes from the body's to the free node's over `e h`, not over `h`.
//! The rule divides that edge's difference by `e` (floored at
//! `solver.cut_cell_min_fraction`), which is the rigid node's velocity replaced by the
//! linear extrapolation through the body's velocity at the crossing (a ghost value). The
//! forces are the transpose (the same scaled shape-function gradients), so the
//! dissipation is the stress power. The stress is then weighted by the deformable
//! fractions (Voigt), since the scaled gradient is already the material's own.
//!
//! In one dimension, with the lumped mass of the deformable materials alone, this is
//! Shortley and Weller's second-order difference at a wall between nodes, for edge
//! fractions above the floor. Below it the scale stops at `1 / floor` while the Voigt
//! weight goes on shrinking, so the wall's coupling to a free node very close to it
//! fades (as `e / floor^2`): C at 128 cells in the paper fluid moves from -38 % to -22 %
//! with a floor of 0.1 (docs/verification.md). The scaled edges also set the cut-cell
//! step (up to `1 / floor^2` times the stiffness).

use crate::fields::{FIXED, FREE, SHAFT};
use crate::grid::{Grid, MAX_NODES};
use std::borrow::Cow;

/// A circle in the (x, y) plane (a cylinder along z in 3D).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Circle {
    /// Centre (m).
    pub centre: [f64; 2],
    /// Radius (m).
    pub radius: f64,
}

/// Per-edge scales of the cells whose edges a rigid surface crosses between a rigid and a
/// free node: `scales(c)[a][j]` multiplies dN_a/dx_j in cell c (1 elsewhere).
#[derive(Debug, Clone, Default)]
pub struct WallEdges<const D: usize> {
    /// Per cell: index into `scales`, or `u32::MAX` (empty without the rule).
    index: Vec<u32>,
    /// Scales of the listed cells.
    scales: Vec<[[f64; D]; MAX_NODES]>,
    /// The listed cells (to reset `index`).
    listed: Vec<usize>,
    /// Cells the housing's bore cuts (static; found on the first rebuild).
    housing_cells: Option<Vec<usize>>,
}

/// Fraction of the edge from `free` to `rigid` (node positions, along axis `j < 2`) that
/// lies before the circle's boundary: the smallest positive crossing, or `None` when the
/// edge's line misses the circle or crosses it only past the rigid node by more than half
/// an edge (a node snapped onto the surface from outside).
fn crossing(free: [f64; 2], rigid: [f64; 2], j: usize, circle: &Circle) -> Option<f64> {
    let o = 1 - j;
    let dy = free[o] - circle.centre[o];
    let disc = circle.radius * circle.radius - dy * dy;
    if disc < 0.0 {
        return None;
    }
    let len = rigid[j] - free[j];
    let root = disc.sqrt();
    let mut best: Option<f64> = None;
    for x in [circle.centre[j] - root, circle.centre[j] + root] {
        let t = (x - free[j]) / len;
        if t > 0.0 && t <= 1.5 && best.is_none_or(|b| t < b) {
            best = Some(t);
        }
    }
    best
}

impl<const D: usize> WallEdges<D> {
    /// The scales of cell `c`, if any of its edges is scaled.
    #[inline]
    pub fn scales(&self, c: usize) -> Option<&[[f64; D]; MAX_NODES]> {
        match self.index.get(c) {
            Some(&i) if i != u32::MAX => Some(&self.scales[i as usize]),
            _ => None,
        }
    }

    /// The shape-function gradients of cell `c` at every Gauss point: the grid's own,
    /// borrowed, where the cell has no scaled edge (no copy on the default path), else
    /// those scaled by the cell's edge scales.
    #[inline]
    pub fn gradients<'a>(&self, grid: &'a Grid<D>, c: usize) -> Cow<'a, CellGradients<D>> {
        match self.scales(c) {
            None => Cow::Borrowed(&grid.dn_gp),
            Some(sc) => Cow::Owned(scaled_gradients(grid, sc)),
        }
    }

    /// The velocity gradient at every Gauss point of cell `c`, whose nodes have the
    /// velocities `vel`, with the shape-function gradients of [`WallEdges::gradients`]:
    /// the grid's own by sum factorisation ([`Grid::gp_gradients`]) where the cell has no
    /// scaled edge, else Gauss point by Gauss point.
    #[inline]
    pub fn cell_gradients(
        &self,
        grid: &Grid<D>,
        c: usize,
        vel: &[[f64; D]; MAX_NODES],
    ) -> [[[f64; D]; D]; MAX_NODES] {
        match self.scales(c) {
            None => grid.gp_gradients(vel),
            Some(sc) => {
                let dn = scaled_gradients(grid, sc);
                let mut out = [[[0.0; D]; D]; MAX_NODES];
                for (o, d) in out.iter_mut().zip(dn.iter()).take(Grid::<D>::GPS) {
                    *o = gradient(d, vel);
                }
                out
            }
        }
    }

    /// Number of cells with scaled edges.
    pub fn len(&self) -> usize {
        self.listed.len()
    }

    /// Whether no edge is scaled.
    pub fn is_empty(&self) -> bool {
        self.listed.is_empty()
    }

    /// The largest scale of cell `c` (1 where none).
    #[inline]
    pub fn max_scale(&self, c: usize) -> f64 {
        self.scales(c).map_or(1.0, |s| {
            s.iter()
                .take(Grid::<D>::NODES)
                .flat_map(|r| r.iter())
                .fold(1.0, |m: f64, &x| m.max(x))
        })
    }

    /// Recomputes the scales for the node kinds `kind`, the shaft's circle (its nodes are
    /// [`SHAFT`]) within `reach` of its centre, and the housing's bore (its nodes are
    /// [`FIXED`] outside the bore); `floor` bounds the edge fraction from below.
    pub fn rebuild(
        &mut self,
        grid: &Grid<D>,
        kind: &[u8],
        shaft: Option<(Circle, f64)>,
        housing: Option<Circle>,
        floor: f64,
    ) {
        if self.index.len() != grid.ncells {
            self.index = vec![u32::MAX; grid.ncells];
        }
        for &c in &self.listed {
            self.index[c] = u32::MAX;
        }
        self.listed.clear();
        self.scales.clear();
        if let (Some(ho), None) = (housing, &self.housing_cells) {
            // cells with a node at or outside the bore and one inside it
            let mut cells = Vec::new();
            let r2 = ho.radius * ho.radius;
            for c in 0..grid.ncells {
                let nodes = grid.cell_nodes(grid.cell_ijk(c));
                let (mut inside, mut out) = (false, false);
                for &a in nodes.iter().take(Grid::<D>::NODES) {
                    let p = grid.node_pos(grid.node_ijk(a));
                    let d2 = (p[0] - ho.centre[0]).powi(2) + (p[1] - ho.centre[1]).powi(2);
                    if d2 < r2 {
                        inside = true;
                    } else {
                        out = true;
                    }
                }
                if inside && out {
                    cells.push(c);
                }
            }
            self.housing_cells = Some(cells);
        }
        let hcells = self.housing_cells.take().unwrap_or_default();
        for &c in &hcells {
            self.add_cell(grid, kind, c, None, housing, floor);
        }
        self.housing_cells = Some(hcells);
        if let Some((sh, reach)) = shaft {
            let range = |k: usize| {
                let lo = ((sh.centre[k] - reach - grid.min[k]) / grid.h[k])
                    .floor()
                    .max(0.0) as usize;
                let hi = (((sh.centre[k] + reach - grid.min[k]) / grid.h[k])
                    .ceil()
                    .max(0.0) as usize)
                    .min(grid.n[k]);
                (lo.min(grid.n[k]), hi)
            };
            let (i0, i1) = range(0);
            let (j0, j1) = range(1);
            let nz = if D == 3 { grid.n[2] } else { 1 };
            for kz in 0..nz {
                for j in j0..j1 {
                    for i in i0..i1 {
                        let ijk: [usize; D] = std::array::from_fn(|k| [i, j, kz][k]);
                        let c = grid.cell_index(ijk);
                        self.add_cell(grid, kind, c, Some(sh), None, floor);
                    }
                }
            }
        }
    }

    /// Scales the edges of cell `c` that join a free node to a node of `shaft` (kind
    /// [`SHAFT`]) or of `housing` (kind [`FIXED`]), merging with the cell's earlier entry.
    fn add_cell(
        &mut self,
        grid: &Grid<D>,
        kind: &[u8],
        c: usize,
        shaft: Option<Circle>,
        housing: Option<Circle>,
        floor: f64,
    ) {
        let nodes = grid.cell_nodes(grid.cell_ijk(c));
        let mut sc = match self.scales(c) {
            Some(s) => *s,
            None => [[1.0; D]; MAX_NODES],
        };
        let mut any = false;
        for j in 0..D.min(2) {
            for a in 0..Grid::<D>::NODES {
                if a >> j & 1 != 0 {
                    continue;
                }
                let b = a | 1 << j;
                let (free, rigid) = match (kind[nodes[a]] == FREE, kind[nodes[b]] == FREE) {
                    (true, false) => (a, b),
                    (false, true) => (b, a),
                    _ => continue,
                };
                let circle = match kind[nodes[rigid]] {
                    SHAFT => shaft,
                    FIXED => housing,
                    _ => None,
                };
                let Some(circle) = circle else { continue };
                let pf = grid.node_pos(grid.node_ijk(nodes[free]));
                let pr = grid.node_pos(grid.node_ijk(nodes[rigid]));
                let Some(e) = crossing([pf[0], pf[1]], [pr[0], pr[1]], j, &circle) else {
                    continue;
                };
                let s = 1.0 / e.max(floor);
                sc[a][j] = s;
                sc[b][j] = s;
                any = true;
            }
        }
        if !any {
            return;
        }
        match self.index[c] {
            u32::MAX => {
                self.index[c] = self.scales.len() as u32;
                self.scales.push(sc);
                self.listed.push(c);
            }
            i => self.scales[i as usize] = sc,
        }
    }
}

/// Shape-function gradients at every Gauss point of a cell, `[g][a][j]`.
pub type CellGradients<const D: usize> = [[[f64; D]; MAX_NODES]; MAX_NODES];

/// The shape-function gradients at every Gauss point of a cell whose edges have the
/// scales `sc` (see [`WallEdges::scales`]); [`WallEdges::gradients`] takes the grid's own
/// `dn_gp` where a cell has none, so that the Gauss-point loops copy nothing there.
#[inline]
fn scaled_gradients<const D: usize>(
    grid: &Grid<D>,
    sc: &[[f64; D]; MAX_NODES],
) -> CellGradients<D> {
    let mut out = grid.dn_gp;
    for g in out.iter_mut().take(Grid::<D>::GPS) {
        for a in 0..Grid::<D>::NODES {
            for j in 0..D {
                g[a][j] *= sc[a][j];
            }
        }
    }
    out
}

/// The velocity gradient L_ij = sum_a v_ai dn_a_j of a cell with node velocities `vel`
/// and shape-function gradients `dn` at one Gauss point.
#[inline]
pub fn gradient<const D: usize>(
    dn: &[[f64; D]; MAX_NODES],
    vel: &[[f64; D]; MAX_NODES],
) -> [[f64; D]; D] {
    let mut l = [[0.0; D]; D];
    for a in 0..Grid::<D>::NODES {
        for i in 0..D {
            for j in 0..D {
                l[i][j] += vel[a][i] * dn[a][j];
            }
        }
    }
    l
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn crossing_of_an_edge_with_a_circle() {
        let c = Circle {
            centre: [0.0, 0.0],
            radius: 1.0,
        };
        // free at x = 1.25 outside, rigid at x = 0.75 inside: the surface is half-way
        let e = crossing([1.25, 0.0], [0.75, 0.0], 0, &c).unwrap();
        assert!((e - 0.5).abs() < 1e-14, "{e}");
        // off the axis: x = sqrt(1 - 0.36) = 0.8
        let e = crossing([1.0, 0.6], [0.5, 0.6], 0, &c).unwrap();
        assert!((e - 0.4).abs() < 1e-14, "{e}");
        // along y, for the housing's bore (free inside, rigid outside)
        let e = crossing([0.0, 0.9], [0.0, 1.1], 1, &c).unwrap();
        assert!((e - 0.5).abs() < 1e-14, "{e}");
        // a line that misses the circle
        assert!(crossing([2.0, 1.5], [1.5, 1.5], 0, &c).is_none());
        // a rigid node snapped on from outside: the surface lies past it (e > 1), but not
        // by more than half an edge
        let e = crossing([1.5, 0.0], [1.1, 0.0], 0, &c).unwrap();
        assert!((e - 1.25).abs() < 1e-14, "{e}");
        assert!(crossing([2.5, 0.0], [2.1, 0.0], 0, &c).is_none());
    }

    /// The scales sit on the cells whose edges join a shaft node to a free one, with
    /// 1 / e on both ends of such an edge; moving the shaft away clears them.
    #[test]
    fn rebuild_scales_the_cut_edges_and_clears_them() {
        let n = 16;
        let h = 1.0 / n as f64;
        let grid = Grid::<2>::new([n, n], [h, h], [0.0, 0.0], [false, false]);
        let circle = |x: f64| Circle {
            centre: [x, 0.5],
            radius: 0.23,
        };
        let kinds = |c: &Circle| -> Vec<u8> {
            (0..grid.nnodes)
                .map(|a| {
                    let p = grid.node_pos(grid.node_ijk(a));
                    let d2 = (p[0] - c.centre[0]).powi(2) + (p[1] - c.centre[1]).powi(2);
                    if d2 < c.radius * c.radius {
                        SHAFT
                    } else {
                        FREE
                    }
                })
                .collect()
        };
        let c0 = circle(0.5);
        let k0 = kinds(&c0);
        let mut w = WallEdges::<2>::default();
        w.rebuild(&grid, &k0, Some((c0, 0.3)), None, 0.25);
        assert!(!w.is_empty());
        let mut scaled = 0;
        for c in 0..grid.ncells {
            let nodes = grid.cell_nodes(grid.cell_ijk(c));
            for j in 0..2 {
                for a in 0..4 {
                    let b = a ^ (1 << j);
                    let mixed = (k0[nodes[a]] == SHAFT) != (k0[nodes[b]] == SHAFT);
                    let s = w.scales(c).map_or(1.0, |s| s[a][j]);
                    if mixed {
                        // the free end lies within an edge of the surface: 1 < s <= 4
                        assert!(s > 1.0 && s <= 4.0, "cell {c} node {a} axis {j}: {s}");
                        assert_eq!(s, w.scales(c).unwrap()[b][j]);
                        scaled += 1;
                    } else {
                        assert_eq!(s, 1.0, "cell {c} node {a} axis {j}");
                    }
                }
            }
        }
        assert!(scaled > 0);
        // the shaft moved away (and its nodes with it): nothing is left of the old cells
        let c1 = circle(5.0);
        w.rebuild(&grid, &kinds(&c1), Some((c1, 0.3)), None, 0.25);
        assert!(w.is_empty());
        assert!((0..grid.ncells).all(|c| w.scales(c).is_none()));
    }
}
