//! The fixed Eulerian mesh: a box of uniform Q1 cells in `D` = 2 or 3 dimensions.
//!
//! Nodes carry velocity, cells carry pressure, volume fractions and B. Along a periodic
//! axis the node count equals the cell count (the last node wraps to the first).
//! Node `a` of a cell (0 <= a < 2^D) sits at offset bit k of `a` along axis k; Gauss
//! point `g` of the 2^D-point rule sits at -1/sqrt(3) or +1/sqrt(3) by bit k of `g`.

use crate::scene::schema::{BoundarySpec, SideSpec};

/// Largest number of nodes (and Gauss points) of a cell: 2^3.
pub const MAX_NODES: usize = 8;

/// What a domain side imposes.
#[derive(Debug, Clone, PartialEq)]
pub enum Side {
    /// No-slip wall at rest.
    Wall,
    /// Periodic (paired with the opposite side).
    Periodic,
    /// No-slip wall moving tangentially: velocity amplitude (per axis) and frequency (Hz).
    Moving {
        /// Velocity amplitude per axis.
        velocity: Vec<f64>,
        /// Frequency in Hz (0: steady).
        frequency: f64,
    },
}

impl Side {
    /// Wall velocity of a moving side at time t (zero for a wall at rest).
    pub fn velocity(&self, k: usize, t: f64) -> f64 {
        match self {
            Side::Moving {
                velocity,
                frequency,
            } => {
                let v = velocity.get(k).copied().unwrap_or(0.0);
                if *frequency > 0.0 {
                    v * (2.0 * std::f64::consts::PI * frequency * t).sin()
                } else {
                    v
                }
            }
            _ => 0.0,
        }
    }

    /// Largest wall speed this side can reach.
    pub fn max_speed(&self) -> f64 {
        match self {
            Side::Moving { velocity, .. } => velocity.iter().map(|v| v * v).sum::<f64>().sqrt(),
            _ => 0.0,
        }
    }
}

/// Boundary conditions of the box, per axis and side (0 = min, 1 = max).
#[derive(Debug, Clone, PartialEq)]
pub struct Boundaries {
    /// Sides per axis: `sides[k][0]` at min, `sides[k][1]` at max.
    pub sides: Vec<[Side; 2]>,
    /// Whether axis k is periodic (both sides periodic).
    pub periodic: Vec<bool>,
}

fn side_of(s: &SideSpec) -> Side {
    match s {
        SideSpec::Named(n) if n == "periodic" => Side::Periodic,
        SideSpec::Named(_) => Side::Wall,
        SideSpec::Moving(m) => Side::Moving {
            velocity: m.velocity.clone(),
            frequency: m.frequency,
        },
    }
}

impl Boundaries {
    /// Builds the boundary table from the scene's `[boundary]` (z defaults to periodic).
    pub fn from_spec(b: &BoundarySpec, dim: usize) -> Self {
        let pick = |both: &Option<SideSpec>, one: &Option<SideSpec>, default: Side| -> Side {
            one.as_ref()
                .or(both.as_ref())
                .map(side_of)
                .unwrap_or(default)
        };
        let mut sides = vec![
            [
                pick(&b.x, &b.x_min, Side::Wall),
                pick(&b.x, &b.x_max, Side::Wall),
            ],
            [
                pick(&b.y, &b.y_min, Side::Wall),
                pick(&b.y, &b.y_max, Side::Wall),
            ],
        ];
        if dim == 3 {
            sides.push([
                pick(&b.z, &None, Side::Periodic),
                pick(&b.z, &None, Side::Periodic),
            ]);
        }
        let periodic = sides.iter().map(|s| s[0] == Side::Periodic).collect();
        Boundaries { sides, periodic }
    }

    /// Whether side `s` of axis `k` is periodic.
    pub fn is_periodic_side(&self, k: usize, s: usize) -> bool {
        self.sides[k][s] == Side::Periodic
    }
}

/// The multi-index after `ijk` over the counts `n`, axis 0 fastest.
#[inline(always)]
fn next_index<const D: usize>(ijk: &mut [usize; D], n: &[usize; D]) {
    for k in 0..D {
        ijk[k] += 1;
        if ijk[k] < n[k] {
            return;
        }
        ijk[k] = 0;
    }
}

/// The uniform mesh in `D` dimensions.
#[derive(Debug, Clone)]
pub struct Grid<const D: usize> {
    /// Cells per axis.
    pub n: [usize; D],
    /// Nodes per axis (n, or n + 1 where not periodic).
    pub nn: [usize; D],
    /// Spacing per axis (m).
    pub h: [f64; D],
    /// Lower corner (m).
    pub min: [f64; D],
    /// Periodic axes.
    pub periodic: [bool; D],
    /// Number of cells.
    pub ncells: usize,
    /// Number of nodes.
    pub nnodes: usize,
    /// Cell volume (area in 2D, per metre of thickness).
    pub vol: f64,
    /// Shape-function gradients at the Gauss points: `dn_gp[g][a][k]`.
    pub dn_gp: [[[f64; D]; MAX_NODES]; MAX_NODES],
    /// Shape-function gradients at the cell centre: `dn_c[a][k]`.
    pub dn_c: [[f64; D]; MAX_NODES],
    /// Gauss point offsets from the cell centre (m): `gp_off[g][k]`.
    pub gp_off: [[f64; D]; MAX_NODES],
}

impl<const D: usize> Grid<D> {
    /// Nodes per cell, 2^D.
    pub const NODES: usize = 1 << D;
    /// Gauss points per cell (2^D, the full rule).
    pub const GPS: usize = 1 << D;
    /// Independent components of a symmetric D x D tensor.
    pub const SYM: usize = D * (D + 1) / 2;

    /// Builds the mesh.
    pub fn new(n: [usize; D], h: [f64; D], min: [f64; D], periodic: [bool; D]) -> Self {
        let mut nn = [0; D];
        for k in 0..D {
            nn[k] = if periodic[k] { n[k] } else { n[k] + 1 };
        }
        let ncells = n.iter().product();
        let nnodes = nn.iter().product();
        let vol = h.iter().product();
        let q = 1.0 / 3f64.sqrt();
        let mut dn_gp = [[[0.0; D]; MAX_NODES]; MAX_NODES];
        let mut dn_c = [[0.0; D]; MAX_NODES];
        let mut gp_off = [[0.0; D]; MAX_NODES];
        for g in 0..Self::GPS {
            let xi: [f64; D] = std::array::from_fn(|k| if g >> k & 1 == 1 { q } else { -q });
            for k in 0..D {
                gp_off[g][k] = 0.5 * h[k] * xi[k];
            }
            for a in 0..Self::NODES {
                let s: [f64; D] = std::array::from_fn(|k| if a >> k & 1 == 1 { 1.0 } else { -1.0 });
                for k in 0..D {
                    let mut p = s[k] / h[k];
                    let mut pc = s[k] / h[k];
                    for m in 0..D {
                        if m != k {
                            p *= 0.5 * (1.0 + s[m] * xi[m]);
                            pc *= 0.5;
                        }
                    }
                    dn_gp[g][a][k] = p;
                    dn_c[a][k] = pc;
                }
            }
        }
        Grid {
            n,
            nn,
            h,
            min,
            periodic,
            ncells,
            nnodes,
            vol,
            dn_gp,
            dn_c,
            gp_off,
        }
    }

    /// Multi-index of cell `c`.
    #[inline]
    pub fn cell_ijk(&self, c: usize) -> [usize; D] {
        let mut r = c;
        std::array::from_fn(|k| {
            let i = r % self.n[k];
            r /= self.n[k];
            i
        })
    }

    /// Moves the multi-index `ijk` of a cell to the next cell in index order (a kernel that
    /// walks the cells keeps it so, instead of dividing each linear index).
    #[inline(always)]
    pub fn next_cell(&self, ijk: &mut [usize; D]) {
        next_index(ijk, &self.n);
    }

    /// The same for a node's multi-index.
    #[inline(always)]
    pub fn next_node(&self, ijk: &mut [usize; D]) {
        next_index(ijk, &self.nn);
    }

    /// Offsets of a cell's 2^D nodes from its corner-0 node, and of the 2^D cells around a
    /// node from the cell whose corner 0 it is (corner o is the cell at the node's
    /// multi-index less o's bits), where no periodic axis wraps: `(nodes, cells)`.
    pub fn corner_offsets(&self) -> ([usize; MAX_NODES], [usize; MAX_NODES]) {
        let (mut nodes, mut cells) = ([0; MAX_NODES], [0; MAX_NODES]);
        for o in 0..Self::NODES {
            let (mut ns, mut cs) = (1, 1);
            for k in 0..D {
                if o >> k & 1 == 1 {
                    nodes[o] += ns;
                    cells[o] += cs;
                }
                ns *= self.nn[k];
                cs *= self.n[k];
            }
        }
        (nodes, cells)
    }

    /// Linear index of a cell multi-index.
    #[inline]
    pub fn cell_index(&self, ijk: [usize; D]) -> usize {
        let mut c = 0;
        for k in (0..D).rev() {
            c = c * self.n[k] + ijk[k];
        }
        c
    }

    /// Multi-index of node `a`.
    #[inline]
    pub fn node_ijk(&self, a: usize) -> [usize; D] {
        let mut r = a;
        std::array::from_fn(|k| {
            let i = r % self.nn[k];
            r /= self.nn[k];
            i
        })
    }

    /// Linear index of a node multi-index (wrapping periodic axes).
    #[inline]
    pub fn node_index(&self, ijk: [usize; D]) -> usize {
        let mut a = 0;
        for k in (0..D).rev() {
            let i = if self.periodic[k] && ijk[k] >= self.nn[k] {
                ijk[k] - self.nn[k]
            } else {
                ijk[k]
            };
            a = a * self.nn[k] + i;
        }
        a
    }

    /// The 2^D nodes of a cell (entries past 2^D unused).
    #[inline]
    pub fn cell_nodes(&self, ijk: [usize; D]) -> [usize; MAX_NODES] {
        let mut out = [0; MAX_NODES];
        for (a, o) in out.iter_mut().enumerate().take(Self::NODES) {
            let nijk: [usize; D] = std::array::from_fn(|k| ijk[k] + (a >> k & 1));
            *o = self.node_index(nijk);
        }
        out
    }

    /// The cells that share node `ijk` (up to 2^D; fewer on a non-periodic wall): the
    /// indices and how many there are.
    #[inline]
    pub fn node_cells(&self, ijk: [usize; D]) -> ([usize; MAX_NODES], usize) {
        let mut out = [0; MAX_NODES];
        let mut count = 0;
        'corner: for o in 0..Self::NODES {
            let mut c = [0; D];
            for k in 0..D {
                let i = ijk[k] as isize - (o >> k & 1) as isize;
                c[k] = if i >= 0 && (i as usize) < self.n[k] {
                    i as usize
                } else if self.periodic[k] {
                    i.rem_euclid(self.n[k] as isize) as usize
                } else {
                    continue 'corner;
                };
            }
            out[count] = self.cell_index(c);
            count += 1;
        }
        (out, count)
    }

    /// The cells around node `ijk` (multi-index) with the node's corner number in each,
    /// in increasing cell index (the order in which a loop over cells scatters to the
    /// node, so that a gather in this order adds the same terms in the same order): the
    /// pairs `(cell, corner)` and how many there are.
    #[inline]
    pub fn corner_cells(&self, ijk: [usize; D]) -> ([(usize, usize); MAX_NODES], usize) {
        let mut pairs = [(0usize, 0usize); MAX_NODES];
        let mut np = 0;
        let mut wrapped = false;
        // the node is corner o of the cell at its multi-index less o's bits; in decreasing
        // o the cells come in increasing index unless a periodic axis wraps
        'corner: for o in (0..Self::NODES).rev() {
            let mut c = 0;
            let mut stride = 1;
            for k in 0..D {
                let i = ijk[k] as isize - (o >> k & 1) as isize;
                let i = if i >= 0 && (i as usize) < self.n[k] {
                    i as usize
                } else if self.periodic[k] {
                    wrapped = true;
                    i.rem_euclid(self.n[k] as isize) as usize
                } else {
                    continue 'corner;
                };
                c += i * stride;
                stride *= self.n[k];
            }
            pairs[np] = (c, o);
            np += 1;
        }
        if wrapped {
            pairs[..np].sort_unstable();
        }
        (pairs, np)
    }

    /// Neighbour of cell `ijk` along axis k in direction `dir` (+1 or -1), or None at a wall.
    #[inline]
    pub fn cell_neighbour(&self, ijk: [usize; D], k: usize, dir: isize) -> Option<usize> {
        let mut m = ijk;
        let i = ijk[k] as isize + dir;
        if i < 0 || i >= self.n[k] as isize {
            if !self.periodic[k] {
                return None;
            }
            m[k] = i.rem_euclid(self.n[k] as isize) as usize;
        } else {
            m[k] = i as usize;
        }
        Some(self.cell_index(m))
    }

    /// Neighbour of node `ijk` along axis k in direction `dir`, or None outside.
    #[inline]
    pub fn node_neighbour(&self, ijk: [usize; D], k: usize, dir: isize) -> Option<usize> {
        let mut m = ijk;
        let i = ijk[k] as isize + dir;
        if i < 0 || i >= self.nn[k] as isize {
            if !self.periodic[k] {
                return None;
            }
            m[k] = i.rem_euclid(self.nn[k] as isize) as usize;
        } else {
            m[k] = i as usize;
        }
        Some(self.node_index(m))
    }

    /// The velocities of a cell's nodes `nodes` (`[node][axis]`, the first
    /// [`Grid::NODES`] set).
    #[inline]
    pub fn cell_velocities(
        &self,
        v: &[Vec<f64>; D],
        nodes: &[usize; MAX_NODES],
    ) -> [[f64; D]; MAX_NODES] {
        let mut vel = [[0.0; D]; MAX_NODES];
        for a in 0..Self::NODES {
            for k in 0..D {
                vel[a][k] = v[k][nodes[a]];
            }
        }
        vel
    }

    /// Velocity gradient L_ij = sum_a v_ai dN_a/dx_j at Gauss point `g` of a cell whose
    /// node velocities are `vel` (see [`Grid::cell_velocities`]).
    #[inline]
    pub fn gauss_gradient(&self, vel: &[[f64; D]; MAX_NODES], g: usize) -> [[f64; D]; D] {
        let mut l = [[0.0; D]; D];
        for a in 0..Self::NODES {
            for i in 0..D {
                for j in 0..D {
                    l[i][j] += vel[a][i] * self.dn_gp[g][a][j];
                }
            }
        }
        l
    }

    /// Position of a node (m).
    #[inline]
    pub fn node_pos(&self, ijk: [usize; D]) -> [f64; D] {
        std::array::from_fn(|k| self.min[k] + ijk[k] as f64 * self.h[k])
    }

    /// Centre of a cell (m).
    #[inline]
    pub fn cell_centre(&self, ijk: [usize; D]) -> [f64; D] {
        std::array::from_fn(|k| self.min[k] + (ijk[k] as f64 + 0.5) * self.h[k])
    }

    /// Smallest spacing.
    pub fn h_min(&self) -> f64 {
        self.h.iter().cloned().fold(f64::INFINITY, f64::min)
    }

    /// The grid's largest eigenvalue of M^-1 K for the symmetric-gradient operator, per unit
    /// diffusivity: 8/h^2 on square cells (REFERENCE.md section 5), (8/D) sum 1/h_k^2 in general.
    pub fn lambda_max(&self) -> f64 {
        8.0 / D as f64 * self.h.iter().map(|h| 1.0 / (h * h)).sum::<f64>()
    }

    /// Slab thickness for force scaling: 1 in 2D (forces per metre), the z extent in 3D.
    pub fn thickness(&self) -> f64 {
        if D == 3 {
            self.n[2] as f64 * self.h[2]
        } else {
            1.0
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gradients_partition_of_unity_and_exactness() {
        let g = Grid::<3>::new([3, 4, 2], [0.1, 0.2, 0.3], [0.0; 3], [false, false, true]);
        for gp in 0..8 {
            for k in 0..3 {
                let s: f64 = (0..8).map(|a| g.dn_gp[gp][a][k]).sum();
                assert!(s.abs() < 1e-12);
                // gradient of the linear field x_k is e_k
                for m in 0..3 {
                    let s: f64 = (0..8)
                        .map(|a| g.dn_gp[gp][a][k] * ((a >> m & 1) as f64) * g.h[m])
                        .sum();
                    let want = if m == k { 1.0 } else { 0.0 };
                    assert!((s - want).abs() < 1e-12);
                }
            }
        }
        assert_eq!(g.nn, [4, 5, 2]);
        let nodes = g.cell_nodes([2, 3, 1]);
        // the z+ node wraps to layer 0
        assert_eq!(g.node_ijk(nodes[7]), [3, 4, 0]);
    }

    /// `corner_cells` lists a node's cells in increasing index, each with the corner the
    /// node is of it, on periodic and walled axes.
    #[test]
    fn corner_cells_sorted_and_consistent() {
        let g = Grid::<3>::new([3, 4, 2], [1.0; 3], [0.0; 3], [true, false, true]);
        for a in 0..g.nnodes {
            let ijk = g.node_ijk(a);
            let (pairs, n) = g.corner_cells(ijk);
            let (cells, count) = g.node_cells(ijk);
            assert_eq!(n, count);
            let mut want: Vec<usize> = cells[..count].to_vec();
            want.sort_unstable();
            let got: Vec<usize> = pairs[..n].iter().map(|p| p.0).collect();
            assert_eq!(got, want);
            for &(c, o) in &pairs[..n] {
                assert_eq!(g.cell_nodes(g.cell_ijk(c))[o], a);
            }
        }
    }
}
