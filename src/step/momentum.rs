//! Momentum without advection (paper Eq. 14): explicit Q1 finite elements, lumped mass,
//! central difference. Selective reduced integration: the deviatoric stress (elastic and
//! viscous) is integrated with the full 2^D Gauss rule, so no hourglass mode is free; the
//! pressure is one value per cell (the reduced, 1-point part). B is kept at the Gauss
//! points, and its upper-convected source, B <- (I + dt L) B (I + dt L)^T, is applied
//! with the new velocity after the projection (symplectic, as central difference needs).

use crate::fields::{Fields, Work, FREE, SHAFT};
use crate::grid::{Grid, MAX_NODES};
use crate::material::{neo_hookean_dev, normalise_det, Law, Material};
use crate::par::{SharedMut, Split, CHUNK};
use crate::step::interface::EMPTY;
use crate::step::walls::WallEdges;

/// Volume fractions of one cell.
#[derive(Debug, Clone, Copy)]
pub struct CellFractions {
    /// Shaft.
    pub shaft: f64,
    /// Housing.
    pub housing: f64,
    /// Each deformable material (at most two).
    pub def: [f64; 2],
}

/// Reads the fractions of cell `c` from the fields.
#[inline]
pub fn fractions<const D: usize>(f: &Fields<D>, ndef: usize, c: usize) -> CellFractions {
    let shaft = f.phi_shaft.as_ref().map_or(0.0, |p| p[c]);
    let housing = f.phi_housing.as_ref().map_or(0.0, |p| p[c]);
    let def = if ndef >= 2 {
        [f.phi[0][c], f.phi[1][c]]
    } else {
        [(1.0 - shaft - housing).max(0.0), 0.0]
    };
    CellFractions {
        shaft,
        housing,
        def,
    }
}

/// Densities of the rigid bodies (for the mixture mass of cut cells).
#[derive(Debug, Clone, Copy)]
pub struct RigidDensities {
    /// Shaft density.
    pub shaft: f64,
    /// Housing density.
    pub housing: f64,
    /// Whether the free nodes of a cut cell carry the bodies' share of its mass too (the
    /// mixture mass, `solver.cut_cell_mass`), or only the deformable materials'.
    pub on_free: bool,
}

/// Stress weights of the deformable materials in a cell: Voigt (phi_m) or concentrated
/// (phi_m / phi_def / max(phi_def, floor)), see [`crate::scene::schema::CutCell`]. With
/// the concentrated rule a cell whose deformable fraction is at most
/// [`EMPTY`] holds no material: its weights are 0, not the
/// floor's. (A cell the shaft has swept over keeps about 1e-14 of rubber and the B it had;
/// weighted by the floor, that B stood for a quarter of the cell: about 10 J of elastic
/// energy in the shaft at the end of bush-model1 at 64 cells, against 25 J in the rubber.)
#[inline]
pub fn stress_weights(fr: &CutCellRule, f: &CellFractions) -> [f64; 2] {
    let rest = f.def[0] + f.def[1];
    match fr.concentrate {
        false => f.def,
        true if rest > EMPTY => {
            let s = 1.0 / (rest * rest.max(fr.floor));
            [f.def[0] * s, f.def[1] * s]
        }
        true => [0.0, 0.0],
    }
}

/// Elastic stress weights of the deformable materials in a cell and the factor on their
/// strain rate. With the concentrated rule the deformable part carries the cell's whole
/// deformation: its B accumulates the cell's rate of strain divided by
/// `max(phi_def, floor)` (the spin is not scaled), so B is the material's own
/// deformation and may be carried to other cells as it is; the cell's elastic stress is
/// then the deformable materials' stresses weighted by their shares of the deformable
/// part, `phi_m / phi_def`. (At small strain this is the same stress as scaling a cell
/// strain by `1 / phi_def`, which is what [`stress_weights`] does for the viscous part.)
/// With the Voigt rule the weights are `phi_m` and the rate is not scaled.
#[inline]
pub fn elastic_weights(fr: &CutCellRule, f: &CellFractions) -> ([f64; 2], f64) {
    let rest = f.def[0] + f.def[1];
    match fr.concentrate {
        false => (f.def, 1.0),
        true if rest > EMPTY => ([f.def[0] / rest, f.def[1] / rest], 1.0 / rest.max(fr.floor)),
        true => ([0.0, 0.0], 1.0),
    }
}

/// The weight of a material's elastic energy density G/2 (tr B - D) in a cell, as a share
/// of the cell's volume, from its fraction `own` and the deformable fraction `rest`: the
/// stress weight over the rate factor of [`elastic_weights`], `(phi_m / phi_def)
/// max(phi_def, floor)` with the concentrated rule and `phi_m` with Voigt's, so that the B
/// source's change of this energy is the stress power of the assembled forces (0 where
/// the concentrated rule's cell holds no material, as its stress weights are).
#[inline]
pub fn elastic_energy_weight(fr: &CutCellRule, own: f64, rest: f64) -> f64 {
    match fr.concentrate {
        false => own,
        true if rest > EMPTY => own / rest * rest.max(fr.floor),
        true => 0.0,
    }
}

/// The cut-cell rule in force.
#[derive(Debug, Clone, Copy)]
pub struct CutCellRule {
    /// Concentrate the deformable stress (true) or plain Voigt weights (false).
    pub concentrate: bool,
    /// Scale the gradients along the edges the rigid surfaces cross (the edge rule, with
    /// Voigt weights; see [`crate::step::walls`]).
    pub edges: bool,
    /// Floor of the deformable fraction.
    pub floor: f64,
}

impl CutCellRule {
    /// The rule a scene's solver settings select.
    pub fn from_spec(s: &crate::scene::schema::SolverSpec) -> Self {
        use crate::scene::schema::CutCell;
        let r = s.cut_cell;
        CutCellRule {
            concentrate: r == CutCell::Concentrated,
            edges: r == CutCell::Edge,
            floor: s.cut_cell_min_fraction,
        }
    }
}

/// The explicit stable step of a node whose stiffness per unit mass is `g` (shear
/// modulus over density, m^2/s^2) and whose kinematic viscosity is `nu` (m^2/s), on a grid
/// whose largest eigenvalue per unit diffusivity is `lam` (REFERENCE.md section 5): the
/// central-difference limit of a damped oscillator, 2/w (sqrt(1 + xi^2) - xi), written
/// as 2 / (w (sqrt(1 + xi^2) + xi)) so that it does not cancel to 0 where damping
/// dominates (xi large).
pub fn material_step(lam: f64, g: f64, nu: f64) -> f64 {
    if g > 0.0 {
        let w = (lam * g).sqrt();
        let xi = nu * lam / (2.0 * w);
        2.0 / (w * ((1.0 + xi * xi).sqrt() + xi))
    } else if nu > 0.0 {
        2.0 / (nu * lam)
    } else {
        f64::INFINITY
    }
}

/// The stable step at the free nodes next to rigid bodies, where the pure materials'
/// limit does not hold: a cut cell's stress is concentrated into its deformable part (up
/// to `1 / floor` times the material's, and by the edge rule's squared scales), while its
/// mass mixes in the rigid body's density (the mixture mass), which may be far lighter
/// than the material's, or is only the deformable part's, down to about half of a full
/// node's. At each free node of a cell that a rigid body touches, the stiffness and
/// viscosity per unit mass are the sums over the node's cells of the effective moduli
/// (the weights the assembly uses) over the sum of the densities the assembly lumps (a
/// row-sum estimate that reduces to the pure material's limit on a uniform grid).
/// `explicit_viscosity` false leaves the viscous term out (it is then integrated
/// implicitly). Infinity where no rigid body touches a free node.
#[allow(clippy::too_many_arguments)] // the assembly's inputs, read-only, and a scratch
pub fn cut_cell_step<const D: usize>(
    grid: &Grid<D>,
    mats: &[Material],
    rigid: RigidDensities,
    rule: CutCellRule,
    fields: &Fields<D>,
    kind: &[u8],
    explicit_viscosity: bool,
    scratch: &mut CutCellScratch,
    edges: &WallEdges<D>,
) -> f64 {
    let (sh, ho) = (&fields.phi_shaft, &fields.phi_housing);
    if sh.is_none() && ho.is_none() {
        return f64::INFINITY;
    }
    let ndef = mats.len();
    let lam = grid.lambda_max();
    // [g, mu, deformable density, mixture density]
    let moduli_of = |c: usize| {
        let fr = fractions(fields, ndef, c);
        let [g, mu, rho] = cell_moduli(&rule, mats, &fr, 0.0);
        // the mixture density: the rigid share plus the deformable materials'
        let mix = cell_density(
            mats,
            &fr,
            fr.shaft * rigid.shaft + fr.housing * rigid.housing,
        );
        // the edge rule's scales multiply the stiffness of the scaled edges' terms
        let s2 = edges.max_scale(c).powi(2);
        [g * s2, mu * s2, if rigid.on_free { mix } else { rho }, mix]
    };
    scratch.begin(grid.ncells, grid.nnodes);
    let gen = scratch.generation;
    let mut dt = f64::INFINITY;
    for c in 0..grid.ncells {
        let r = sh.as_ref().map_or(0.0, |p| p[c]) + ho.as_ref().map_or(0.0, |p| p[c]);
        // cells wholly inside a rigid body share their free nodes (if any) with cut ones
        if r <= 0.0 || r >= 1.0 {
            continue;
        }
        let nodes = grid.cell_nodes(grid.cell_ijk(c));
        for &a in nodes.iter().take(Grid::<D>::NODES) {
            if kind[a] != FREE || scratch.node_seen[a] == gen {
                continue;
            }
            scratch.node_seen[a] = gen;
            let (cells, count) = grid.node_cells(grid.node_ijk(a));
            let mut sum = [0.0; 4];
            for &cc in cells.iter().take(count) {
                if scratch.cell_seen[cc] != gen {
                    scratch.cell_seen[cc] = gen;
                    scratch.moduli[cc] = moduli_of(cc);
                }
                for q in 0..4 {
                    sum[q] += scratch.moduli[cc][q];
                }
            }
            // the mass the assembly lumps: the deformable materials', or the mixture's
            // where the node's cells hold none (see `mixture_mass_where_empty`)
            let [g, mu, rho_def, rho_mix] = sum;
            let rho = if rho_def > 0.0 { rho_def } else { rho_mix };
            if rho > 0.0 {
                let nu = if explicit_viscosity { mu / rho } else { 0.0 };
                dt = dt.min(material_step(lam, g / rho, nu));
            }
        }
    }
    dt
}

/// Scratch of [`cut_cell_step`]: per-cell moduli computed once per call, and marks of
/// the cells and nodes already visited (by call number, so nothing is cleared per call).
#[derive(Debug, Clone, Default)]
pub struct CutCellScratch {
    generation: u32,
    cell_seen: Vec<u32>,
    node_seen: Vec<u32>,
    moduli: Vec<[f64; 4]>,
}

impl CutCellScratch {
    fn begin(&mut self, ncells: usize, nnodes: usize) {
        if self.cell_seen.len() != ncells || self.node_seen.len() != nnodes {
            self.cell_seen = vec![0; ncells];
            self.node_seen = vec![0; nnodes];
            self.moduli = vec![[0.0; 4]; ncells];
            self.generation = 0;
        }
        self.generation = self.generation.wrapping_add(1);
        if self.generation == 0 {
            self.cell_seen.fill(0);
            self.node_seen.fill(0);
            self.generation = 1;
        }
    }
}

/// Each cell's mixture viscosity with the weights of the assembly (Pa s).
pub fn cell_viscosity<const D: usize>(
    grid: &Grid<D>,
    mats: &[Material],
    rule: CutCellRule,
    fields: &Fields<D>,
    mu: &mut Vec<f64>,
) {
    mu.resize(grid.ncells, 0.0);
    let ndef = mats.len();
    for (c, m) in mu.iter_mut().enumerate() {
        *m = cell_moduli(&rule, mats, &fractions(fields, ndef, c), 0.0)[1];
    }
}

/// A cell's effective shear modulus (elastic weights times the strain-rate factor), its
/// viscosity (viscous weights) and its density, `rho0` plus the deformable materials'
/// share: `[g, mu, rho]`, with the weights the assembly uses.
#[inline]
fn cell_moduli(rule: &CutCellRule, mats: &[Material], fr: &CellFractions, rho0: f64) -> [f64; 3] {
    let wt = stress_weights(rule, fr);
    let (wel, rate) = elastic_weights(rule, fr);
    let (mut g, mut mu) = (0.0, 0.0);
    for (m, mat) in mats.iter().enumerate() {
        g += wel[m] * rate * mat.shear_modulus();
        mu += wt[m] * mat.viscosity();
    }
    [g, mu, cell_density(mats, fr, rho0)]
}

/// A cell's density: `rho0` plus the deformable materials' fractions times their
/// densities, summed in material order.
#[inline]
fn cell_density(mats: &[Material], fr: &CellFractions, rho0: f64) -> f64 {
    let mut rho = rho0;
    for (m, mat) in mats.iter().enumerate() {
        rho += fr.def[m] * mat.density;
    }
    rho
}

/// Sums over the shaft's nodes gathered while assembling forces.
#[derive(Debug, Clone, Copy)]
pub struct ShaftSums<const D: usize> {
    /// Deviatoric internal force on shaft nodes (N per metre in 2D).
    pub force: [f64; D],
    /// Mass of rubber and fluid lumped onto shaft nodes.
    pub bush_mass: f64,
    /// Mass of shaft material lumped onto free nodes (the mixture mass only); it moves
    /// (nearly) with the shaft, and its inertia is the shaft's, not the bush's.
    pub shaft_mass_on_free: f64,
    /// Power of the explicit viscous stress, the integral of 2 mu D:D (W per metre in
    /// 2D; block sums added along [`crate::par::tree_sum`]'s tree, the same bits on any
    /// thread count).
    pub viscous_power: f64,
}

/// Assembles the lumped mass, the mixture density and the nodal forces
/// f_a = -sum_g w sigma'_g grad N_a(g) + p_c V grad N_a(centre); the viscous part of
/// sigma' only with `viscous` (otherwise it is integrated implicitly, see
/// [`crate::step::viscous`]).
/// Returns the sums over shaft nodes (deviatoric part only; the pressure part is added
/// after the projection).
///
/// On one thread or a small grid, one pass: each cell scatters its mass and forces to
/// its nodes. Otherwise, in 2D with at least 16 rows not periodic along y, blocks of
/// rows scatter in parallel, each block's first row adding to its lower node row after
/// every block is done with its own rows; else three passes, the first two in parallel:
/// each cell's density and the forces on its nodes (into `work.fcell`); each node gathers
/// its cells' mass and forces in increasing cell order. Then the shaft sums over the
/// cells that touch the shaft, in cell order. Every sum is taken in the order of the
/// one-pass cell loop, so the result is the same bits for any thread count.
#[allow(clippy::too_many_arguments)] // the state, read-only, the scratch and two settings
pub fn assemble<const D: usize>(
    grid: &Grid<D>,
    mats: &[Material],
    rigid: RigidDensities,
    rule: CutCellRule,
    fields: &Fields<D>,
    work: &mut Work<D>,
    viscous: bool,
    edges: &WallEdges<D>,
) -> ShaftSums<D> {
    use rayon::prelude::*;
    let nn = Grid::<D>::NODES;
    let ng = Grid::<D>::GPS;
    let nsym = Grid::<D>::SYM;
    let per = nn * D;
    let w = grid.vol / ng as f64;
    let lumped = grid.vol / nn as f64;
    let ndef = mats.len();
    // index of each elastic material in fields.b
    let mut bidx = [usize::MAX; 2];
    let mut nb = 0;
    for (m, mat) in mats.iter().enumerate() {
        if mat.is_elastic() {
            bidx[m] = nb;
            nb += 1;
        }
    }
    // the forces of one cell on its nodes into `fa`; its density, and flags: bit 0 it
    // holds deformable material, bit 1 it touches the shaft
    let kind = &work.kind;
    let one_cell = |c: usize,
                    nodes: &[usize; MAX_NODES],
                    fa: &mut [[f64; D]; MAX_NODES]|
     -> (f64, f64, u8, f64) {
        let fr = fractions(fields, ndef, c);
        let wt = stress_weights(&rule, &fr);
        let (wel, _) = elastic_weights(&rule, &fr);
        let mut mu = 0.0;
        // (the mixture summed from the rigid share up, as the paper's mass always was)
        let mut rho = fr.shaft * rigid.shaft + fr.housing * rigid.housing;
        let mut rho_def = 0.0;
        for (m, mat) in mats.iter().enumerate() {
            rho += fr.def[m] * mat.density;
            rho_def += fr.def[m] * mat.density;
            if viscous {
                mu += wt[m] * mat.viscosity();
            }
        }
        let touches = fr.shaft > 0.0 || nodes[..nn].iter().any(|&a| kind[a] == SHAFT);
        let has_def = fr.def[0] + fr.def[1] > 0.0;
        let flag = u8::from(has_def) | (u8::from(touches) << 1);
        *fa = [[0.0; D]; MAX_NODES];
        if !has_def {
            return (rho, rho_def, flag, 0.0);
        }
        let mut power = 0.0;
        let vel = grid.cell_velocities(&fields.v, nodes);
        let dns = edges.gradients(grid, c);
        // with the grid's own shape functions the forces of all Gauss points are taken at
        // once ([`Grid::gp_forces`])
        let fast = matches!(dns, std::borrow::Cow::Borrowed(_));
        let lg = (mu > 0.0).then(|| edges.cell_gradients(grid, c, &vel));
        let mut sg = [[[0.0; D]; D]; MAX_NODES];
        for (g, dn) in dns.iter().enumerate().take(ng) {
            let mut sig = [0.0; 6];
            if let Some(lg) = &lg {
                // sigma = mu (L + L^T)
                let l = lg[g];
                power += 2.0 * mu * crate::step::energy::strain_rate_squared(&l);
                for i in 0..D {
                    sig[i] = 2.0 * mu * l[i][i];
                }
                if D == 2 {
                    sig[2] = mu * (l[0][1] + l[1][0]);
                } else {
                    sig[3] = mu * (l[0][1] + l[1][0]);
                    sig[4] = mu * (l[1][2] + l[2][1]);
                    sig[5] = mu * (l[0][2] + l[2][0]);
                }
            }
            for (m, mat) in mats.iter().enumerate() {
                if let Law::NeoHookean { g: gm, .. } = mat.law {
                    if fr.def[m] > 0.0 {
                        let off = (c * ng + g) * nsym;
                        let b = &fields.b[bidx[m]][off..off + nsym];
                        let mut s = [0.0; 6];
                        neo_hookean_dev::<D>(gm * wel[m], b, &mut s);
                        for q in 0..nsym {
                            sig[q] += s[q];
                        }
                    }
                }
            }
            let full = crate::material::sym_to_full::<D>(&sig);
            if fast {
                sg[g] = full;
                continue;
            }
            for a in 0..nn {
                for i in 0..D {
                    let mut s = 0.0;
                    for j in 0..D {
                        s += full[i][j] * dn[a][j];
                    }
                    fa[a][i] -= w * s;
                }
            }
        }
        if fast {
            grid.gp_forces(&sg, w, fa);
        }
        (rho, rho_def, flag, w * power)
    };
    // the shaft sums of one cell, in the order of a serial cell loop
    let shaft_sums = |c: usize,
                      nodes: &[usize; MAX_NODES],
                      rho: f64,
                      flag: u8,
                      fa: &dyn Fn(usize, usize) -> f64,
                      sums: &mut ShaftSums<D>| {
        let shaft = fields.phi_shaft.as_ref().map_or(0.0, |p| p[c]);
        let nonshaft_mass = (rho - shaft * rigid.shaft) * lumped;
        for &node in nodes.iter().take(nn) {
            if kind[node] == SHAFT {
                sums.bush_mass += nonshaft_mass;
            } else if kind[node] == FREE && rigid.on_free {
                sums.shaft_mass_on_free += shaft * rigid.shaft * lumped;
            }
        }
        if flag & 1 == 0 {
            return;
        }
        for a in 0..nn {
            if kind[nodes[a]] == SHAFT {
                for i in 0..D {
                    sums.force[i] += fa(a, i);
                }
            }
        }
    };
    let mut sums = ShaftSums {
        force: [0.0; D],
        bush_mass: 0.0,
        shaft_mass_on_free: 0.0,
        viscous_power: 0.0,
    };
    if rayon::current_num_threads() == 1 || grid.ncells < crate::par::PAR_MIN {
        // one pass: each cell scatters to its nodes
        work.mass.fill(0.0);
        for f in work.f.iter_mut() {
            f.fill(0.0);
        }
        let mut block_power = 0.0;
        work.block_power.clear();
        for c in 0..grid.ncells {
            let nodes = grid.cell_nodes(grid.cell_ijk(c));
            let mut fa = [[0.0; D]; MAX_NODES];
            let (rho, rho_def, flag, pw) = one_cell(c, &nodes, &mut fa);
            block_power += pw;
            if (c + 1) % CHUNK == 0 || c + 1 == grid.ncells {
                work.block_power.push(block_power);
                block_power = 0.0;
            }
            work.rho[c] = rho;
            work.rho_def[c] = rho_def;
            let lump = if rigid.on_free { rho } else { rho_def };
            for &node in nodes.iter().take(nn) {
                work.mass[node] += lump * lumped;
            }
            if flag & 2 != 0 {
                shaft_sums(c, &nodes, rho, flag, &|a, i| fa[a][i], &mut sums);
            }
            if flag & 1 == 0 {
                continue;
            }
            for a in 0..nn {
                for i in 0..D {
                    work.f[i][nodes[a]] += fa[a][i];
                }
            }
            let pc = fields.p[c] * grid.vol;
            if pc != 0.0 {
                for a in 0..nn {
                    for i in 0..D {
                        work.f[i][nodes[a]] += pc * grid.dn_c[a][i];
                    }
                }
            }
        }
        // the blocks' sums added along the parallel path's tree: the same bits
        sums.viscous_power = crate::par::tree_add(&work.block_power);
        mixture_mass_where_empty(grid, work);
        return sums;
    }
    work.fcell.resize(grid.ncells * per, 0.0);
    work.cell_flag.resize(grid.ncells, 0);
    let rows = grid.n[D - 1];
    if D == 2 && !grid.periodic[D - 1] && rows >= 2 * ROW_BLOCK {
        // in parallel by blocks of whole cell rows, each scattering to its nodes as the
        // one-pass loop does, in cell order. A node row between two blocks takes the
        // lower block's last row first and then the upper block's first row, so the upper
        // block keeps what its first row adds to its lower node row (`deferred`) and adds
        // it once every block is done: each node sums its cells in increasing index, the
        // one-pass loop's order, so the same bits
        let n0 = grid.n[0];
        let nblocks = (rows / ROW_BLOCK).min(MAX_ROW_BLOCKS);
        let first_row = |b: usize| b * rows / nblocks;
        // per deferred cell: its mass share, flag, pressure term, and the forces on its
        // 2^(D-1) lower nodes
        let half = nn / 2;
        let rec = 3 + half * D;
        work.deferred.resize(nblocks * n0 * rec, 0.0);
        work.cell_power.resize(grid.ncells, 0.0);
        for a in std::iter::once(&mut work.mass).chain(work.f.iter_mut()) {
            crate::par::for_each_chunk(a, |_, out| out.fill(0.0));
        }
        {
            let rho_on_free = rigid.on_free;
            // the mass and the D force components
            let mut nodal = [SharedMut(std::ptr::null_mut()); 4];
            nodal[0] = SharedMut(work.mass.as_mut_ptr());
            for (q, f) in nodal[1..].iter_mut().zip(work.f.iter_mut()) {
                *q = SharedMut(f.as_mut_ptr());
            }
            let cells = Split::<f64, 4>::new(
                [
                    &mut work.rho[..],
                    &mut work.rho_def[..],
                    &mut work.cell_power[..],
                ]
                .into_iter(),
                1,
            );
            let fcells = Split::<f64, 1>::new(std::iter::once(&mut work.fcell[..]), per);
            let flags = Split::<u8, 1>::new(std::iter::once(&mut work.cell_flag[..]), 1);
            let defer = Split::<f64, 1>::new(std::iter::once(&mut work.deferred[..]), n0 * rec);
            let add = |q: usize, node: usize, x: f64| {
                // SAFETY: in phase 1 block b writes node rows r0 + 1 ..= r1 only, in
                // phase 2 node row r0 only: no node is written by two blocks at once
                unsafe { nodal[q].write(node, nodal[q].read(node) + x) }
            };
            let pressure = |c: usize| fields.p[c] * grid.vol;
            // one cell's mass, forces `fa` and pressure term `pc` on its corners `corners`,
            // in the one-pass loop's order
            let scatter = |nodes: &[usize; MAX_NODES],
                           corners: std::ops::Range<usize>,
                           lump: f64,
                           flag: u8,
                           pc: f64,
                           fa: &[[f64; D]; MAX_NODES]| {
                for &node in &nodes[corners.clone()] {
                    add(0, node, lump);
                }
                if flag & 1 == 0 {
                    return;
                }
                for a in corners.clone() {
                    for i in 0..D {
                        add(1 + i, nodes[a], fa[a][i]);
                    }
                }
                if pc != 0.0 {
                    for a in corners {
                        for i in 0..D {
                            add(1 + i, nodes[a], pc * grid.dn_c[a][i]);
                        }
                    }
                }
            };
            (0..nblocks).into_par_iter().for_each(|b| {
                let (r0, r1) = (first_row(b), first_row(b + 1));
                let (c0, len) = (r0 * n0, (r1 - r0) * n0);
                // SAFETY: block b alone takes cells c0..c0 + len of the cell arrays and its
                // own deferred records
                let ([rho_o, rd_o, pw_o, _], [fc_o], [fl_o], [df]) = unsafe {
                    (
                        cells.block(c0, len),
                        fcells.block(c0, len),
                        flags.block(c0, len),
                        defer.block(b, 1),
                    )
                };
                let mut ijk = grid.cell_ijk(c0);
                for j in 0..len {
                    let c = c0 + j;
                    let nodes = grid.cell_nodes(ijk);
                    grid.next_cell(&mut ijk);
                    let mut fa = [[0.0; D]; MAX_NODES];
                    let (rho, rho_def, flag, pw) = one_cell(c, &nodes, &mut fa);
                    (rho_o[j], rd_o[j], fl_o[j], pw_o[j]) = (rho, rho_def, flag, pw);
                    if flag & 2 != 0 {
                        for a in 0..nn {
                            fc_o[j * per + a * D..j * per + (a + 1) * D].copy_from_slice(&fa[a]);
                        }
                    }
                    let lump = (if rho_on_free { rho } else { rho_def }) * lumped;
                    let pc = pressure(c);
                    // the first row's lower nodes wait for phase 2
                    let lower = if j < n0 {
                        let r = &mut df[j * rec..(j + 1) * rec];
                        r[0] = lump;
                        r[1] = f64::from(flag);
                        r[2] = pc;
                        for a in 0..half {
                            r[3 + a * D..3 + (a + 1) * D].copy_from_slice(&fa[a]);
                        }
                        half
                    } else {
                        0
                    };
                    scatter(&nodes, lower..nn, lump, flag, pc, &fa);
                }
            });
            // 2. each block's first row adds to its lower node row, in cell order
            (0..nblocks).into_par_iter().for_each(|b| {
                let r0 = first_row(b);
                // SAFETY: block b alone reads its deferred records
                let [df] = unsafe { defer.block(b, 1) };
                let mut ijk = grid.cell_ijk(r0 * n0);
                for j in 0..n0 {
                    let nodes = grid.cell_nodes(ijk);
                    grid.next_cell(&mut ijk);
                    let r = &df[j * rec..(j + 1) * rec];
                    let mut fa = [[0.0; D]; MAX_NODES];
                    for (a, f) in fa.iter_mut().enumerate().take(half) {
                        f.copy_from_slice(&r[3 + a * D..3 + (a + 1) * D]);
                    }
                    scatter(&nodes, 0..half, r[0], r[1] as u8, r[2], &fa);
                }
            });
        }
        // the viscous power by blocks of CHUNK cells, each summed in cell order, then along
        // the tree (this path runs above the parallel threshold only): the one-pass loop's
        // bits
        let pw = &work.cell_power;
        sums.viscous_power =
            crate::par::sum_ranges(grid.ncells, |r| pw[r].iter().fold(0.0, |s, x| s + x));
        shaft_sums_in_order(grid, work, &shaft_sums, &mut sums);
        mixture_mass_where_empty(grid, work);
        return sums;
    }
    // in parallel: 1. each cell's density and forces into `fcell`
    {
        let (rho, rho_def) = (&mut work.rho, &mut work.rho_def);
        let (fcell, flag) = (&mut work.fcell, &mut work.cell_flag);
        let (rs, fs, gs) = (
            Split::<f64, 2>::new([&mut rho[..], &mut rho_def[..]].into_iter(), 1),
            Split::<f64, 1>::new(std::iter::once(&mut fcell[..]), per),
            Split::<u8, 1>::new(std::iter::once(&mut flag[..]), 1),
        );
        let ncells = grid.ncells;
        let block = |b: usize| {
            let c0 = b * CHUNK;
            let len = CHUNK.min(ncells - c0);
            // SAFETY: block b alone takes cells c0..c0 + len of the four arrays, which
            // nothing else reads or writes meanwhile
            let ([r, rd], [f], [g]) =
                unsafe { (rs.block(c0, len), fs.block(c0, len), gs.block(c0, len)) };
            let mut power = 0.0;
            for j in 0..len {
                let c = c0 + j;
                let nodes = grid.cell_nodes(grid.cell_ijk(c));
                let mut fa = [[0.0; D]; MAX_NODES];
                let pw;
                (r[j], rd[j], g[j], pw) = one_cell(c, &nodes, &mut fa);
                power += pw;
                for a in 0..nn {
                    f[j * per + a * D..j * per + (a + 1) * D].copy_from_slice(&fa[a]);
                }
            }
            power
        };
        sums.viscous_power +=
            crate::par::tree_sum(0, ncells.div_ceil(CHUNK), &block, &|a, b| a + b);
    }
    // 2. each node gathers its cells' mass and forces in increasing cell order (the
    //    order of the one-pass scatter, so the same bits)
    {
        let rho = if rigid.on_free {
            &work.rho
        } else {
            &work.rho_def
        };
        let (fcell, flag) = (&work.fcell, &work.cell_flag);
        // the mass and the D force components, shared out by blocks of nodes
        let outs = Split::<f64, 4>::new(
            std::iter::once(&mut work.mass[..]).chain(work.f.iter_mut().map(|f| &mut f[..])),
            1,
        );
        // offsets from a node's cell (the one it is corner 0 of) to the cell it is
        // corner o of
        let (_, coff) = grid.corner_offsets();
        let node_pass = |a0: usize, outs: &mut [&mut [f64]]| {
            let len = outs[0].len();
            let mut ijk = grid.node_ijk(a0);
            for j in 0..len {
                // a node with all its cells and none across a periodic wrap finds them at
                // fixed offsets, in decreasing corner number and increasing cell index, as
                // corner_cells lists them
                let inner = (0..D).all(|k| ijk[k] >= 1 && ijk[k] < grid.n[k]);
                let (pairs, np) = if inner {
                    let base = grid.cell_index(ijk);
                    let mut pairs = [(0usize, 0usize); MAX_NODES];
                    for (q, o) in (0..Grid::<D>::NODES).rev().enumerate() {
                        pairs[q] = (base - coff[o], o);
                    }
                    (pairs, Grid::<D>::NODES)
                } else {
                    grid.corner_cells(ijk)
                };
                let pairs = &pairs[..np];
                let mut m = 0.0;
                let mut f = [0.0; D];
                for &(c, _) in pairs.iter() {
                    m += rho[c] * lumped;
                }
                // one cell at a time (a cell holds the node at two corners across a
                // periodic axis of one cell): its stress terms, then its pressure terms,
                // as the scatter adds them
                let mut q = 0;
                while q < np {
                    let c = pairs[q].0;
                    let mut r = q;
                    while r < np && pairs[r].0 == c {
                        r += 1;
                    }
                    if flag[c] & 1 != 0 {
                        for &(_, o) in &pairs[q..r] {
                            for i in 0..D {
                                f[i] += fcell[c * per + o * D + i];
                            }
                        }
                        let pc = fields.p[c] * grid.vol;
                        if pc != 0.0 {
                            for &(_, o) in &pairs[q..r] {
                                for i in 0..D {
                                    f[i] += pc * grid.dn_c[o][i];
                                }
                            }
                        }
                    }
                    q = r;
                }
                outs[0][j] = m;
                for i in 0..D {
                    outs[1 + i][j] = f[i];
                }
                grid.next_node(&mut ijk);
            }
        };
        let nodes = grid.nnodes;
        (0..nodes.div_ceil(CHUNK)).into_par_iter().for_each(|b| {
            let a0 = b * CHUNK;
            // SAFETY: block b alone takes nodes a0..a0 + CHUNK of the outputs, which
            // nothing else reads or writes meanwhile
            let mut o = unsafe { outs.block(a0, CHUNK.min(nodes - a0)) };
            node_pass(a0, &mut o[..D + 1]);
        });
    }
    // 3. the shaft sums
    shaft_sums_in_order(grid, work, &shaft_sums, &mut sums);
    mixture_mass_where_empty(grid, work);
    sums
}

/// Cell rows a block of the parallel 2D assembly takes at least.
const ROW_BLOCK: usize = 8;

/// At most this many row blocks (each defers its first row).
const MAX_ROW_BLOCKS: usize = 32;

/// The shaft sums of the parallel assemblies, from the cells' forces in `work.fcell` (kept
/// for the cells that touch the shaft), in cell order as the one-pass loop adds them.
fn shaft_sums_in_order<const D: usize, S>(
    grid: &Grid<D>,
    work: &Work<D>,
    shaft_sums: &S,
    sums: &mut ShaftSums<D>,
) where
    S: Fn(usize, &[usize; MAX_NODES], f64, u8, &dyn Fn(usize, usize) -> f64, &mut ShaftSums<D>),
{
    let per = Grid::<D>::NODES * D;
    for c in 0..grid.ncells {
        let flag = work.cell_flag[c];
        if flag & 2 != 0 {
            let nodes = grid.cell_nodes(grid.cell_ijk(c));
            let fa = &work.fcell[c * per..(c + 1) * per];
            shaft_sums(c, &nodes, work.rho[c], flag, &|a, i| fa[a * D + i], sums);
        }
    }
}

/// A free node whose cells hold no deformable material (only where two rigid bodies
/// leave less than a cell between them) takes its cells' mixture mass instead of none, so
/// that it moves with its neighbours rather than dividing by zero; its step limit is then
/// the one [`cut_cell_step`] computes from the same mixture.
fn mixture_mass_where_empty<const D: usize>(grid: &Grid<D>, work: &mut Work<D>) {
    let lumped = grid.vol / Grid::<D>::NODES as f64;
    let (rho, kind) = (&work.rho, &work.kind);
    crate::par::for_each_chunk(&mut work.mass, |ci, out| {
        for (j, m) in out.iter_mut().enumerate() {
            let a = ci * CHUNK + j;
            if *m == 0.0 && kind[a] == FREE {
                let (cells, count) = grid.node_cells(grid.node_ijk(a));
                *m = cells[..count].iter().map(|&c| rho[c] * lumped).sum();
            }
        }
    });
}

/// v* = v + dt M^-1 f on free nodes.
pub fn predict<const D: usize>(work: &Work<D>, v: &mut [Vec<f64>; D], dt: f64) {
    for (k, vk) in v.iter_mut().enumerate() {
        let fk = &work.f[k];
        crate::par::for_each_chunk(vk, |ci, out| {
            let a0 = ci * CHUNK;
            for (j, x) in out.iter_mut().enumerate() {
                let a = a0 + j;
                if work.kind[a] == FREE {
                    let s = dt / work.mass[a];
                    *x += s * fk[a];
                }
            }
        });
    }
}

/// Upper-convected source of B at every Gauss point: B <- F B F^T, F = I + dt (W + s D)
/// with W and D the spin and rate of strain of v (with the edge rule's scales, `edges`)
/// and s the cut-cell rule's rate factor ([`elastic_weights`]), then det B = 1. Cells without the material keep their B (the
/// last material's; it carries nothing until material comes back). Returns the Gauss
/// points whose det B was not positive, and with `energy` the elastic energy after the
/// update, the bits of [`crate::step::energy::elastic`] (summed in the same pass).
pub fn update_b<const D: usize>(
    grid: &Grid<D>,
    mats: &[Material],
    rule: CutCellRule,
    fields: &mut Fields<D>,
    dt: f64,
    edges: &WallEdges<D>,
    energy: bool,
) -> (u64, f64) {
    let bad = std::sync::atomic::AtomicU64::new(0);
    let ng = Grid::<D>::GPS;
    let nsym = Grid::<D>::SYM;
    let ndef = mats.len();
    // a Gauss point's weight, for the energy
    let w_gp = grid.vol / ng as f64;
    let mut total = 0.0;
    for (m, gm, bi) in crate::step::energy::elastic_materials(mats) {
        let mut b_all = std::mem::take(&mut fields.b[bi]);
        let fr: &Fields<D> = fields;
        let cell_update = |c: usize, bc: &mut [f64]| {
            let cf = fractions(fr, ndef, c);
            let frac = cf.def[m];
            // a cell without the material (round-off traces of it count as none, as
            // in the transport) has no B to deform: strain from another material
            // would pile up in it without bound
            if frac <= crate::step::interface::EMPTY {
                return;
            }
            let (_, rate) = elastic_weights(&rule, &cf);
            let nodes = grid.cell_nodes(grid.cell_ijk(c));
            let vel = grid.cell_velocities(&fr.v, &nodes);
            let lg = edges.cell_gradients(grid, c, &vel);
            for (g, l) in lg.iter().enumerate().take(ng) {
                let b = &mut bc[g * nsym..(g + 1) * nsym];
                // F = I + dt (W + rate D)
                let mut f = [[0.0; D]; D];
                for i in 0..D {
                    for j in 0..D {
                        let d = 0.5 * (l[i][j] + l[j][i]);
                        let w = 0.5 * (l[i][j] - l[j][i]);
                        f[i][j] = dt * (w + rate * d);
                    }
                    f[i][i] += 1.0;
                }
                let bf = crate::material::sym_to_full::<D>(b);
                // F B F^T
                let mut fb = [[0.0; D]; D];
                for i in 0..D {
                    for j in 0..D {
                        for k in 0..D {
                            fb[i][j] += f[i][k] * bf[k][j];
                        }
                    }
                }
                for i in 0..D {
                    for j in i..D {
                        let mut s = 0.0;
                        for k in 0..D {
                            s += fb[i][k] * f[j][k];
                        }
                        b[crate::material::sym_index::<D>(i, j)] = s;
                    }
                }
                if !normalise_det::<D>(b) {
                    bad.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
                }
            }
        };
        // the cells of one block, and their part of the elastic energy (as
        // `energy::elastic` sums it)
        let block_run = |first: usize, block: &mut [f64]| -> f64 {
            let mut s = 0.0;
            for (ci, bc) in block.chunks_mut(ng * nsym).enumerate() {
                let c = first + ci;
                cell_update(c, bc);
                if energy {
                    if let Some(t) =
                        crate::step::energy::cell_elastic_term::<D>(&rule, fr, ndef, m, c, bc)
                    {
                        s += t;
                    }
                }
            }
            0.5 * gm * w_gp * s
        };
        if energy {
            total += crate::par::update_item_blocks_and_sum(&mut b_all, ng * nsym, block_run);
        } else {
            crate::par::for_each_item_block(&mut b_all, ng * nsym, |first, block| {
                block_run(first, block);
            });
        }
        fields.b[bi] = b_all;
    }
    (bad.into_inner(), total)
}
