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
    /// The 1D linear shape functions at the 1D Gauss points, over h per axis:
    /// `tp[k][0]` where the node's and the Gauss point's sides along an axis agree,
    /// `tp[k][1]` where they differ, each divided by `h[k]` (see [`Grid::gp_gradients`]).
    tp: [[f64; 2]; D],
    /// The same without the division by h.
    tw: [f64; 2],
}

/// The two axes other than k in 3D, in increasing order.
#[inline]
fn other_axes(k: usize) -> (usize, usize) {
    match k {
        0 => (1, 2),
        1 => (0, 2),
        _ => (0, 1),
    }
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
            tp: std::array::from_fn(|k| [0.5 * (1.0 + q) / h[k], 0.5 * (1.0 - q) / h[k]]),
            tw: [0.5 * (1.0 + q), 0.5 * (1.0 - q)],
        }
    }

    /// The velocity gradient `L[i][k]` = d v_i / d x_k at every Gauss point of a cell whose
    /// nodes have the velocities `vel` (the cell's nodes in [`Grid::cell_nodes`] order):
    /// the same as `sum_a vel[a][i] dn_gp[g][a][k]`, by sum factorisation. The Q1
    /// derivative along k is the difference across each edge along k, interpolated
    /// linearly along the other axes to the Gauss point (and constant along k), so a cell
    /// costs, per component and axis, 2^(D-1) differences and one round (3D: two rounds)
    /// of two-point interpolations instead of 2^D products at each of the 2^D Gauss
    /// points. A constant field has exactly no gradient.
    #[inline]
    pub fn gp_gradients(&self, vel: &[[f64; D]; MAX_NODES]) -> [[[f64; D]; D]; MAX_NODES] {
        let mut out = [[[0.0; D]; D]; MAX_NODES];
        for k in 0..D {
            let [same, diff] = self.tp[k];
            let e = 1 << k;
            if D == 2 {
                // the other axis o; the edges along k at o = 0 and o = 1
                let o = 1 - k;
                let f = 1 << o;
                for i in 0..D {
                    let d0 = vel[e][i] - vel[0][i];
                    let d1 = vel[f + e][i] - vel[f][i];
                    let lo = same * d0 + diff * d1;
                    let hi = diff * d0 + same * d1;
                    out[0][i][k] = lo;
                    out[e][i][k] = lo;
                    out[f][i][k] = hi;
                    out[f + e][i][k] = hi;
                }
            } else {
                // the other axes o1 < o2; the four edges along k at (o1, o2) = (b1, b2)
                let (o1, o2) = other_axes(k);
                let (f1, f2) = (1 << o1, 1 << o2);
                for i in 0..D {
                    let d00 = vel[e][i] - vel[0][i];
                    let d10 = vel[f1 + e][i] - vel[f1][i];
                    let d01 = vel[f2 + e][i] - vel[f2][i];
                    let d11 = vel[f1 + f2 + e][i] - vel[f1 + f2][i];
                    // along o1 to the Gauss point's side g1, then along o2
                    let t00 = same * d00 + diff * d10;
                    let t10 = diff * d00 + same * d10;
                    let t01 = same * d01 + diff * d11;
                    let t11 = diff * d01 + same * d11;
                    // (the first interpolation carries 1 / h_k, the second none)
                    let [s2, d2] = self.tw;
                    let v00 = s2 * t00 + d2 * t01;
                    let v10 = s2 * t10 + d2 * t11;
                    let v01 = d2 * t00 + s2 * t01;
                    let v11 = d2 * t10 + s2 * t11;
                    for (g1, g2, v) in [(0, 0, v00), (1, 0, v10), (0, 1, v01), (1, 1, v11)] {
                        let g = g1 * f1 + g2 * f2;
                        out[g][i][k] = v;
                        out[g + e][i][k] = v;
                    }
                }
            }
        }
        out
    }

    /// Subtracts `w sum_g sig[g] . grad N_a(g)` from `fa[a]` for every node a of a cell: the
    /// nodal forces of the stresses `sig[g][i][k]` at its Gauss points, each weighted by
    /// `w`; the transpose of [`Grid::gp_gradients`], by the same sum factorisation.
    #[inline]
    pub fn gp_forces(
        &self,
        sig: &[[[f64; D]; D]; MAX_NODES],
        w: f64,
        fa: &mut [[f64; D]; MAX_NODES],
    ) {
        for k in 0..D {
            let [same, diff] = self.tp[k];
            let e = 1 << k;
            if D == 2 {
                let o = 1 - k;
                let f = 1 << o;
                for i in 0..D {
                    // the stresses summed along k, at the Gauss point's side along o
                    let lo = sig[0][i][k] + sig[e][i][k];
                    let hi = sig[f][i][k] + sig[f + e][i][k];
                    let d0 = w * (same * lo + diff * hi);
                    let d1 = w * (diff * lo + same * hi);
                    fa[0][i] += d0;
                    fa[e][i] -= d0;
                    fa[f][i] += d1;
                    fa[f + e][i] -= d1;
                }
            } else {
                let (o1, o2) = other_axes(k);
                let (f1, f2) = (1 << o1, 1 << o2);
                let [s2, d2] = self.tw;
                for i in 0..D {
                    let sg = |g: usize| sig[g][i][k] + sig[g + e][i][k];
                    let (v00, v10, v01, v11) = (sg(0), sg(f1), sg(f2), sg(f1 + f2));
                    // back along o2 to the edges' side b2, then along o1
                    let t00 = s2 * v00 + d2 * v01;
                    let t10 = s2 * v10 + d2 * v11;
                    let t01 = d2 * v00 + s2 * v01;
                    let t11 = d2 * v10 + s2 * v11;
                    let d00 = w * (same * t00 + diff * t10);
                    let d10 = w * (diff * t00 + same * t10);
                    let d01 = w * (same * t01 + diff * t11);
                    let d11 = w * (diff * t01 + same * t11);
                    for (b, d) in [(0, d00), (f1, d10), (f2, d01), (f1 + f2, d11)] {
                        fa[b][i] += d;
                        fa[b + e][i] -= d;
                    }
                }
            }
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
        // the first node, and the step to the next node along each axis (back to the
        // axis's first node where a periodic axis wraps)
        let mut base = 0;
        let mut step = [0usize; D];
        let mut stride = 1;
        for k in 0..D {
            base += ijk[k] * stride;
            step[k] = if self.periodic[k] && ijk[k] + 1 >= self.nn[k] {
                // (wrapping_neg: the node index goes back by (nn - 1) strides)
                ((self.nn[k] - 1) * stride).wrapping_neg()
            } else {
                stride
            };
            stride *= self.nn[k];
        }
        let mut out = [0; MAX_NODES];
        for (a, o) in out.iter_mut().enumerate().take(Self::NODES) {
            let mut x = base;
            for (k, s) in step.iter().enumerate() {
                if a >> k & 1 == 1 {
                    x = x.wrapping_add(*s);
                }
            }
            *o = x;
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

    /// The factorised Gauss-point gradients and forces against the sums over `dn_gp`
    /// that they replace (random nodal values, unequal spacings), to round-off; and a
    /// constant field has exactly no gradient.
    #[test]
    fn factorised_gradients_and_forces_match_the_shape_function_sums() {
        fn check<const D: usize>(h: [f64; D]) {
            let g = Grid::<D>::new([3; D], h, [0.0; D], [false; D]);
            let (nn, ng) = (Grid::<D>::NODES, Grid::<D>::GPS);
            let mut seed = 12345u64;
            let mut rnd = || {
                seed = seed
                    .wrapping_mul(6364136223846793005)
                    .wrapping_add(1442695040888963407);
                (seed >> 11) as f64 / (1u64 << 53) as f64 - 0.5
            };
            for _ in 0..20 {
                let mut vel = [[0.0; D]; MAX_NODES];
                for v in vel.iter_mut().take(nn) {
                    for x in v.iter_mut() {
                        *x = rnd();
                    }
                }
                let fast = g.gp_gradients(&vel);
                let mut sig = [[[0.0; D]; D]; MAX_NODES];
                for gp in 0..ng {
                    let want = crate::step::walls::gradient(&g.dn_gp[gp], &vel);
                    for i in 0..D {
                        for k in 0..D {
                            let scale = 1.0 / h[k];
                            assert!(
                                (fast[gp][i][k] - want[i][k]).abs() <= 1e-14 * scale,
                                "D = {D}, gp {gp}, L[{i}][{k}]: {} against {}",
                                fast[gp][i][k],
                                want[i][k]
                            );
                            sig[gp][i][k] = rnd();
                        }
                    }
                }
                let w = 0.37;
                let mut fa = [[0.0; D]; MAX_NODES];
                g.gp_forces(&sig, w, &mut fa);
                for a in 0..nn {
                    for i in 0..D {
                        let mut want = 0.0;
                        for gp in 0..ng {
                            for k in 0..D {
                                want -= w * sig[gp][i][k] * g.dn_gp[gp][a][k];
                            }
                        }
                        let scale = w * ng as f64 / h.iter().fold(f64::MAX, |m, &x| m.min(x));
                        assert!(
                            (fa[a][i] - want).abs() <= 1e-14 * scale,
                            "D = {D}, node {a}, f[{i}]: {} against {want}",
                            fa[a][i]
                        );
                    }
                }
            }
            // a constant field
            let c = [[0.3; D]; MAX_NODES];
            assert!(g
                .gp_gradients(&c)
                .iter()
                .flatten()
                .flatten()
                .all(|&x| x == 0.0));
        }
        check::<2>([0.3, 0.7]);
        check::<3>([0.3, 0.7, 1.3]);
    }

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

    /// The cell's nodes by steps from its first node are the nodes of its corners'
    /// multi-indices (periodic axes wrapped, also one cell thick).
    #[test]
    fn cell_nodes_are_the_corners_node_indices() {
        fn check<const D: usize>(n: [usize; D], periodic: [bool; D]) {
            let g = Grid::<D>::new(n, [1.0; D], [0.0; D], periodic);
            for c in 0..g.ncells {
                let ijk = g.cell_ijk(c);
                let got = g.cell_nodes(ijk);
                for (a, &node) in got.iter().enumerate().take(Grid::<D>::NODES) {
                    let corner: [usize; D] = std::array::from_fn(|k| ijk[k] + (a >> k & 1));
                    assert_eq!(
                        node,
                        g.node_index(corner),
                        "{n:?} {periodic:?} cell {c} corner {a}"
                    );
                }
            }
        }
        check::<2>([3, 4], [false, false]);
        check::<2>([3, 4], [true, false]);
        check::<2>([3, 1], [false, true]);
        check::<3>([3, 4, 2], [true, false, true]);
        check::<3>([2, 3, 1], [false, true, true]);
        check::<3>([1, 3, 2], [true, true, false]);
    }
}
