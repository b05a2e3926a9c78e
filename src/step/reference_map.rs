//! The reference map (`solver.strain = "reference-map"`): besides B, the step carries the
//! nodal field xi(x, t), the position each point's material had at the start, and derives
//! B from it wherever a cell holds enough rubber.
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
//! The map and B's transport share the work. B is carried as without a map, by the
//! rubber's own volume flux, and after the shaft's move the map sets B in the cells that
//! hold at least `solver.map_min_fraction` of rubber ([`set_b`]). The cells a rigid body
//! cuts down to less keep the carried B: most of their nodes are the body's, whose map is
//! the extension across the surface described below, and its secant slope is too soft
//! there (with the map in every cell the elastic annulus's K at 0.1 mm and 32 cells was
//! 4.5 % low; with those cells on B, 0.4 %).
//!
//! Beside a fluid the nodes of the mixed cells carry one velocity for rubber and fluid,
//! whose tangential slip past each other a cell cannot hold, so a map advected there takes
//! up the fluid's motion as strain (the fluid pocket's mixed cells folded within 1.4 ms
//! so). There a cell takes B from the map only where its free nodes are also all the
//! rubber's own (every cell around them is rubber, [`node_roles`]). The map is
//! continued into the fluid next to the rubber ([`fill_fluid`]) for the upwind stencils of
//! the rubber's nodes. So B's transport, with its numerical loss, is left to a band about
//! two cells wide along each rubber-fluid interface, where it is fed with the map's B.
//!
//! At a bonded rigid surface the map has a kink: inside the body it is the body's own
//! (x - shift), outside it the rubber's, whose gradient differs. Upwind stencils that
//! reach across the kink make an O(1) error in the gradient, which piles up as noise in
//! the first cells around the shaft until the map folds there (the elastic annulus at 5
//! mm and 64 cells folded within a period). So the nodes of the rigid bodies near their
//! surfaces carry the rubber's map extended across the surface ([`fill_rigid`]), and a
//! cut cell's Q1 gradient is then the rubber's own, not one diluted by the rigid part:
//! its B needs no cut-cell scaling. The stress weights stay the cut-cell rule's.

use crate::fields::{Fields, FIXED, FREE};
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
/// delta. Beside a fluid (`roles` from [`node_roles`], after [`fill_fluid`]) the
/// interpolation cell's nodes must also be the material's own or fitted from its own: a q
/// on a node that kept the fluid's advected map would carry the fluid's motion into the
/// cut cells' stress. Where no such
/// q exists (another rigid body, a fluid or the grid's edge within 4 cells) the node takes
/// the body's own map, and is counted in the return value. Fixed nodes of
/// walls take u = 0; free nodes and those of moving walls keep theirs. `ghosts` is
/// scratch (its old contents are dropped; its capacity is kept from call to call).
#[allow(clippy::too_many_arguments)]
pub fn fill_rigid<const D: usize>(
    grid: &Grid<D>,
    kind: &[u8],
    u: &mut [Vec<f64>; D],
    bonds: &[Bond],
    band: f64,
    snap: f64,
    roles: Option<&[Role]>,
    ghosts: &mut Vec<(usize, [f64; D])>,
) -> u64 {
    let hmax = grid.h[0].max(grid.h[1]);
    let rigid_at = |x: [f64; 2]| bonds.iter().any(|b| b.depth(x) > -snap);
    ghosts.clear();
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
                        && roles.is_none_or(|r| matches!(r[c], Role::Own | Role::Fitted))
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
    for &(a, g) in ghosts.iter() {
        for k in 0..D {
            u[k][a] = g[k];
        }
    }
    fallbacks
}

/// A node counts as the elastic material's own (a source of [`fill_fluid`]'s fits, and a
/// node a cell's B from the map may read beside a fluid) where every cell around it holds
/// the material in at least this share of its deformable volume. Not 1 - 1e-6: the
/// direction-split fluxes leave fluid wisps of 1e-5 and more in rubber cells next to the
/// interface, and with that bound the fluid pocket's inner wall had nodes with no node of
/// their own within two (9255 fallbacks in 10063 steps, against 1084 with 0.99).
pub const PURE: f64 = 0.99;

/// What a node is to the reference map beside a fluid ([`node_roles`], [`fill_fluid`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Role {
    /// A node of a rigid body or a wall (its map is set by [`fill_rigid`] or fixed).
    Rigid,
    /// A free node of no cell holding more than a trace of the elastic material.
    Fluid,
    /// A free node of a cell holding more than a trace of it, but not its own.
    Trace,
    /// A node that [`fill_fluid`] took from the fit of the material's own nodes.
    Fitted,
    /// A free node all of whose cells with deformable volume hold the elastic material in
    /// at least the share [`PURE`]: its map is advected with the material's own velocity.
    Own,
}

/// The nodes' roles beside a fluid, into `out` (see [`Role`]; `m` the elastic material):
/// [`Role::Own`], [`Role::Trace`], [`Role::Fluid`] or [`Role::Rigid`].
pub fn node_roles<const D: usize>(
    grid: &Grid<D>,
    kind: &[u8],
    fields: &Fields<D>,
    ndef: usize,
    m: usize,
    out: &mut Vec<Role>,
) {
    use crate::step::interface::EMPTY;
    out.resize(grid.nnodes, Role::Rigid);
    let mut ijk = [0usize; D];
    for (a, o) in out.iter_mut().enumerate() {
        if a > 0 {
            grid.next_node(&mut ijk);
        }
        *o = Role::Rigid;
        if kind[a] != FREE {
            continue;
        }
        let (cells, nc) = grid.node_cells(ijk);
        let (mut pure, mut touches, mut any) = (true, false, false);
        for &c in &cells[..nc] {
            let f = momentum::fractions(fields, ndef, c);
            let all = f.def[0] + f.def[1];
            if all <= EMPTY {
                continue;
            }
            any = true;
            touches |= f.def[m] > EMPTY;
            pure &= f.def[m] >= PURE * all;
        }
        *o = if any && pure {
            Role::Own
        } else if touches {
            Role::Trace
        } else {
            Role::Fluid
        };
    }
}

/// Extends the elastic material's map into the fluid next to it. The fluid carries no
/// strain, and its own advected map holds the fluid's motion (its shear layer, its eddies),
/// which the upwind stencils of the rubber's nodes would carry into the rubber as strain
/// it never had. So every free node that is not the material's own (`roles`, from
/// [`node_roles`]) but has such nodes (sources) within `reach` nodes along every axis
/// takes a weighted least-squares linear fit of their map, evaluated at the node: u(x) = a
/// + G (x - x_node), weights 1 / |x - x_node|^2.
/// - The fit reads the sources within 2 spacings of the nearest one only, so that beside
///   a thin fluid layer (the hydro bush's track is 3 cells wide at 64 cells) it reads one
///   side of it, not both, whose motions differ: fitted across the track, the values were
///   wild enough to fold the map where the track later closed.
/// - Its moment matrix gets a ridge of 1e-3 (in units of the largest spacing squared), so
///   that where the sources lie on one line the gradient across it is taken as zero, not
///   guessed.
/// - Each fit reads sources only, never another fitted node.
///
/// No cell's B from the map reads a node while it is fitted (beside a fluid, [`set_b`]
/// sets B only in cells whose free nodes are all the material's own): a stress that read a
/// free node whose map is not the integral of its own velocity would not restore it (an
/// earlier version that did went unstable within a hundred steps at a fluid pocket's
/// corner). The rigid surfaces' extension may take its secant point on fitted nodes
/// ([`fill_rigid`]): their values are fresh fits of the material's own every step, and the
/// ghost nodes it sets move with their body. A fitted node that the material later covers
/// starts from its fit. The fitted nodes are marked [`Role::Fitted`] in `roles`. Nodes of cells
/// with more than a trace of the material and no source within reach keep their advected
/// map and are counted in the return value; no stencil of a source reaches them (the
/// stencils reach 2 nodes along each axis, `reach` is 2) and no stress reads them while
/// they are not the material's own. `ghosts` is scratch.
pub fn fill_fluid<const D: usize>(
    grid: &Grid<D>,
    roles: &mut [Role],
    u: &mut [Vec<f64>; D],
    reach: usize,
    ghosts: &mut Vec<(usize, [f64; D])>,
) -> u64 {
    const RIDGE: f64 = 1e-3;
    const CLUSTER: f64 = 2.0;
    let hmax = grid.h.iter().fold(0.0f64, |a, &b| a.max(b));
    let hmin = grid.h.iter().fold(f64::INFINITY, |a, &b| a.min(b));
    // the cluster's radius in nodes along the finest axis
    let cluster_nodes = (CLUSTER * hmax / hmin - 1e-9).ceil() as usize;
    ghosts.clear();
    let mut fallbacks = 0;
    let mut ijk = [0usize; D];
    for a in 0..grid.nnodes {
        if a > 0 {
            grid.next_node(&mut ijk);
        }
        let role = roles[a];
        if !matches!(role, Role::Fluid | Role::Trace) {
            continue;
        }
        // the sources in the box of radius `rad` nodes around the node, with their offsets
        // in units of the largest spacing
        let visit = |rad: usize, f: &mut dyn FnMut(usize, [f64; D])| {
            let span = 2 * rad + 1;
            'box_: for o in 0..span.pow(D as u32) {
                let mut b = [0usize; D];
                let mut d = [0.0; D];
                let mut rem = o;
                for k in 0..D {
                    let off = (rem % span) as isize - rad as isize;
                    rem /= span;
                    let i = ijk[k] as isize + off;
                    let nk = grid.nn[k] as isize;
                    b[k] = if (0..nk).contains(&i) {
                        i as usize
                    } else if grid.periodic[k] {
                        i.rem_euclid(nk) as usize
                    } else {
                        continue 'box_;
                    };
                    d[k] = off as f64 * grid.h[k] / hmax;
                }
                let bi = grid.node_index(b);
                if roles[bi] == Role::Own {
                    f(bi, d);
                }
            }
        };
        // the nearest source within reach (the first of equals in the box's order) ...
        let mut near: Option<(f64, [f64; D])> = None;
        visit(reach, &mut |_, d| {
            let d2: f64 = d.iter().map(|x| x * x).sum();
            if near.is_none_or(|(n2, _)| d2 < n2) {
                near = Some((d2, d));
            }
        });
        // ... and the sources within CLUSTER of it, so that a fit beside a thin fluid
        // layer reads one side of it, not both (whose motions differ)
        let (mut sw, mut sd, mut sdd) = (0.0, [0.0; D], [[0.0; D]; D]);
        let (mut su, mut sud) = ([0.0; D], [[0.0; D]; D]);
        if let Some((_, d0)) = near {
            visit(reach + cluster_nodes, &mut |bi, d| {
                let e2: f64 = (0..D).map(|k| (d[k] - d0[k]).powi(2)).sum();
                if e2 > CLUSTER * CLUSTER {
                    return;
                }
                let d2: f64 = d.iter().map(|x| x * x).sum();
                let w = 1.0 / d2;
                sw += w;
                for i in 0..D {
                    sd[i] += w * d[i];
                    su[i] += w * u[i][bi];
                    for j in 0..D {
                        sdd[i][j] += w * d[i] * d[j];
                        sud[i][j] += w * u[i][bi] * d[j];
                    }
                }
            });
        }
        if sw == 0.0 {
            if role == Role::Trace {
                fallbacks += 1;
            }
            continue;
        }
        // centred moments: cov G_i = cross_i, a_i = mean u_i - G_i . mean d
        let md: [f64; D] = std::array::from_fn(|i| sd[i] / sw);
        let mu: [f64; D] = std::array::from_fn(|i| su[i] / sw);
        let mut cov = [[0.0; D]; D];
        for i in 0..D {
            for j in 0..D {
                cov[i][j] = sdd[i][j] / sw - md[i] * md[j] + if i == j { RIDGE } else { 0.0 };
            }
        }
        let mut adj = [0.0; 6];
        adjugate_sym::<D>(&cov, &mut adj);
        let adj = crate::material::sym_to_full::<D>(&adj[..Grid::<D>::SYM]);
        let det = crate::material::det::<D>(&cov);
        let mut g = [0.0; D];
        for i in 0..D {
            let cross: [f64; D] = std::array::from_fn(|j| sud[i][j] / sw - mu[i] * md[j]);
            let grad: f64 = (0..D)
                .map(|j| (0..D).map(|l| adj[j][l] * cross[l]).sum::<f64>() * md[j])
                .sum::<f64>()
                / det;
            g[i] = mu[i] - grad;
        }
        ghosts.push((a, g));
    }
    for &(a, g) in ghosts.iter() {
        for k in 0..D {
            u[k][a] = g[k];
        }
        roles[a] = Role::Fitted;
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

/// B of the elastic material (the scene's only elastic one) at every Gauss point of the
/// cells that hold at least `min_fraction` of it, from the reference map; the others (the
/// cells a rigid body cuts down to less rubber than that, and those without the rubber)
/// keep the B their transport gave them. Beside a fluid (`roles` from [`node_roles`]) a
/// cell also needs to be the material's (at [`PURE`]) with its free nodes all the
/// material's own. Returns the number of Gauss points where grad xi has no positive
/// determinant (a fold of the map, which no deformation makes): their B is left as it
/// was, and the caller counts them.
pub fn set_b<const D: usize>(
    grid: &Grid<D>,
    mats: &[Material],
    fields: &mut Fields<D>,
    roles: Option<&[Role]>,
    min_fraction: f64,
) -> u64 {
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
            // transport of B), or with less of it than min_fraction where a rigid body
            // cuts it, keeps the transport's B: there the extension across the surface
            // sets most of the cell's gradient, and its secant slope is too soft
            let nodes = grid.cell_nodes(grid.cell_ijk(c));
            let f = momentum::fractions(fr, ndef, c);
            if f.def[m] <= crate::step::interface::EMPTY || f.def[m] < min_fraction {
                continue;
            }
            if let Some(r) = roles {
                // beside a fluid: only a cell that is itself the material's (at PURE) and
                // whose free nodes are all its own (rigid nodes carry the extension
                // across the surface); the others keep the B their transport gave them
                let pure = f.def[m] >= PURE * (f.def[0] + f.def[1]);
                let own = nodes[..Grid::<D>::NODES]
                    .iter()
                    .all(|&a| matches!(r[a], Role::Own | Role::Rigid));
                if !(pure && own) {
                    continue;
                }
            }
            let uv = grid.cell_velocities(u, &nodes);
            let grads = grid.gp_gradients(&uv);
            for (g, grad) in grads.iter().enumerate().take(ng) {
                // H = grad xi = I - grad u
                let mut h = *grad;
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
        let fill = |u: &mut [Vec<f64>; 2]| {
            fill_rigid(&grid, &kind, u, &[bond], band, 1e-12, None, &mut vec![])
        };
        // 1. a rigid translation everywhere
        let mut u = identity(&grid);
        for a_ in 0..grid.nnodes {
            let inside = kind[a_] == SHAFT;
            for k in 0..2 {
                u[k][a_] = if inside { 7.0 } else { s[k] };
            }
        }
        assert_eq!(fill(&mut u), 0);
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
        assert_eq!(fill(&mut u), 0);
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
        assert_eq!(
            fill_rigid(
                &grid,
                &kind,
                &mut u,
                &[bond],
                band,
                1e-12,
                None,
                &mut vec![]
            ),
            0
        );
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

    /// The continuation into a fluid: sources (their own nodes) left of a vertical interface carry a
    /// linear map; the free nodes within 2 nodes right of it take it back within the
    /// ridge's bias (measured 0.5 % of what a constant continuation would be off by), a
    /// translation exactly, and nodes farther out keep theirs; the fitted nodes are marked
    /// [`Role::Fitted`]. Beside a fluid layer 3 nodes wide between two rubber bodies translated
    /// apart, each node next to a side takes that side's translation: the fit reads one
    /// side.
    #[test]
    fn continuation_into_a_fluid() {
        let n = 32;
        let h = 1e-3;
        let grid = Grid::<2>::new([n, n], [h, h], [0.0, 0.0], [false, false]);
        let i_of = |a: usize| grid.node_ijk(a)[0];
        let mut roles: Vec<Role> = (0..grid.nnodes)
            .map(|a| match i_of(a) {
                0..=15 => Role::Own,
                16 => Role::Trace,
                _ => Role::Fluid,
            })
            .collect();
        let mut ghosts = vec![];
        // a linear map
        let g = [[2e-2, -1e-2], [3e-2, 1.5e-2]];
        let lin = |x: [f64; 2]| {
            let f = |k: usize| 1e-4 + g[k][0] * x[0] + g[k][1] * x[1];
            [f(0), f(1)]
        };
        let mut u = identity(&grid);
        for a in 0..grid.nnodes {
            let e = if i_of(a) <= 15 {
                lin(grid.node_pos(grid.node_ijk(a)))
            } else {
                [7.0, 7.0]
            };
            u[0][a] = e[0];
            u[1][a] = e[1];
        }
        let before = roles.clone();
        assert_eq!(fill_fluid(&grid, &mut roles, &mut u, 2, &mut ghosts), 0);
        // the fitted nodes are marked so
        for a in 0..grid.nnodes {
            let want = if (16..=17).contains(&i_of(a)) {
                Role::Fitted
            } else {
                before[a]
            };
            assert_eq!(roles[a], want);
        }
        roles.copy_from_slice(&before);
        let mut worst = 0.0f64;
        for a in 0..grid.nnodes {
            let ijk = grid.node_ijk(a);
            if ijk[0] <= 15 {
                continue;
            }
            if ijk[0] > 17 {
                assert_eq!([u[0][a], u[1][a]], [7.0, 7.0]);
                continue;
            }
            let x = grid.node_pos(ijk);
            let e = lin(x);
            let err = (u[0][a] - e[0]).hypot(u[1][a] - e[1]);
            // a constant continuation from the interface is off by |G| d
            let d = x[0] - 15.0 * h;
            let constant = (g[0][0].hypot(g[1][0])) * d;
            worst = worst.max(err / constant);
        }
        eprintln!("worst error {worst} of a constant continuation's");
        assert!(
            worst < 0.01,
            "worst error {worst} of a constant continuation's"
        );
        // a translation
        for a in 0..grid.nnodes {
            let t = if i_of(a) <= 15 {
                [1e-3, -2e-3]
            } else {
                [7.0, 7.0]
            };
            u[0][a] = t[0];
            u[1][a] = t[1];
        }
        fill_fluid(&grid, &mut roles, &mut u, 2, &mut ghosts);
        for a in 0..grid.nnodes {
            if i_of(a) <= 17 {
                assert!((u[0][a] - 1e-3).abs() < 1e-17 && (u[1][a] + 2e-3).abs() < 1e-17);
            }
        }
        // a fluid layer of nodes 14..=16 between two bodies translated apart
        let mut roles: Vec<Role> = (0..grid.nnodes)
            .map(|a| {
                if (14..=16).contains(&i_of(a)) {
                    Role::Fluid
                } else {
                    Role::Own
                }
            })
            .collect();
        for a in 0..grid.nnodes {
            let t = match i_of(a) {
                0..=13 => 1e-3,
                14..=16 => 7.0,
                _ => -1e-3,
            };
            u[0][a] = t;
            u[1][a] = 0.0;
        }
        fill_fluid(&grid, &mut roles, &mut u, 2, &mut ghosts);
        for a in 0..grid.nnodes {
            match i_of(a) {
                14 => assert!((u[0][a] - 1e-3).abs() < 1e-17, "{}", u[0][a]),
                16 => assert!((u[0][a] + 1e-3).abs() < 1e-17, "{}", u[0][a]),
                _ => {}
            }
        }
    }

    /// The continuation in a 3D slab periodic in z, 2 cells thick (the box wraps across the
    /// seam and meets each source more than once): a map linear in x and y with no z
    /// dependence is continued within 1 % of a constant continuation's error, with the same
    /// value on both z layers, and u_z stays 0.
    #[test]
    fn continuation_in_a_periodic_slab() {
        let (n, h) = (16, 1e-3);
        let grid = Grid::<3>::new([n, n, 2], [h, h, h], [0.0; 3], [false, false, true]);
        let i_of = |a: usize| grid.node_ijk(a)[0];
        let mut roles: Vec<Role> = (0..grid.nnodes)
            .map(|a| match i_of(a) {
                0..=7 => Role::Own,
                8 => Role::Trace,
                _ => Role::Fluid,
            })
            .collect();
        let g = [[2e-2, -1e-2], [3e-2, 1.5e-2]];
        let lin = |x: [f64; 3]| {
            let f = |k: usize| 1e-4 + g[k][0] * x[0] + g[k][1] * x[1];
            [f(0), f(1), 0.0]
        };
        let mut u: [Vec<f64>; 3] = std::array::from_fn(|_| vec![0.0; grid.nnodes]);
        for a in 0..grid.nnodes {
            let e = if i_of(a) <= 7 {
                lin(grid.node_pos(grid.node_ijk(a)))
            } else {
                [7.0; 3]
            };
            for k in 0..3 {
                u[k][a] = e[k];
            }
        }
        let mut ghosts = vec![];
        assert_eq!(fill_fluid(&grid, &mut roles, &mut u, 2, &mut ghosts), 0);
        let mut worst = 0.0f64;
        for a in 0..grid.nnodes {
            let ijk = grid.node_ijk(a);
            if !(8..=9).contains(&ijk[0]) {
                continue;
            }
            let x = grid.node_pos(ijk);
            let e = lin(x);
            assert!(u[2][a].abs() < 1e-18, "u_z {}", u[2][a]);
            let err = (u[0][a] - e[0]).hypot(u[1][a] - e[1]);
            let constant = g[0][0].hypot(g[1][0]) * (x[0] - 7.0 * h);
            worst = worst.max(err / constant);
            let mut other = ijk;
            other[2] = 1 - ijk[2];
            let b = grid.node_index(other);
            assert!((u[0][a] - u[0][b]).abs() < 1e-18 && (u[1][a] - u[1][b]).abs() < 1e-18);
        }
        eprintln!("3D: worst error {worst} of a constant continuation's");
        assert!(
            worst < 0.01,
            "worst error {worst} of a constant continuation's"
        );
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
