//! The state arrays a scene needs, and no others. An FMU state is a copy of [`Fields`]
//! plus the clock; scratch arrays live in [`Work`] and are not state.

use crate::grid::Grid;
use crate::material::Material;

/// Node is free.
pub const FREE: u8 = 0;
/// Node is covered by the shaft and moves with it.
pub const SHAFT: u8 = 1;
/// Node is fixed (housing or a wall at rest).
pub const FIXED: u8 = 2;
/// Node lies on a moving wall; the side is `MOVING + 2 * axis + side`.
pub const MOVING: u8 = 3;

/// The simulation state on the mesh.
#[derive(Debug, Clone, PartialEq)]
pub struct Fields<const D: usize> {
    /// Nodal velocity, one array per axis (m/s).
    pub v: [Vec<f64>; D],
    /// Cell pressure (Pa).
    pub p: Vec<f64>,
    /// Left Cauchy-Green tensor of each elastic material at the cell's Gauss points,
    /// laid out `[cell][gauss point][symmetric component]`.
    pub b: Vec<Vec<f64>>,
    /// Volume fraction (share of the cell) of each deformable material, only when two
    /// are present; otherwise the one material fills what the rigid bodies leave.
    pub phi: Vec<Vec<f64>>,
    /// Shaft volume fraction (from the exact geometry each step).
    pub phi_shaft: Option<Vec<f64>>,
    /// Housing volume fraction (static).
    pub phi_housing: Option<Vec<f64>>,
    /// The reference map's displacement u = x - xi (xi the nodal position each point's
    /// material started from; one array per axis), only with `solver.strain =
    /// "reference-map"`; B then follows from it in the cells holding enough rubber.
    pub map_u: Option<[Vec<f64>; D]>,
}

impl<const D: usize> Fields<D> {
    /// Allocates the fields the scene needs: B only for elastic materials, `phi` only
    /// with two deformable materials, rigid fractions only where rigid bodies exist.
    pub fn new(
        grid: &Grid<D>,
        deformables: &[Material],
        has_shaft: bool,
        has_housing: bool,
    ) -> Self {
        let nb = grid.ncells * Grid::<D>::GPS * Grid::<D>::SYM;
        let mut identity = vec![0.0; nb];
        for blk in identity.chunks_mut(Grid::<D>::SYM) {
            blk[..D].fill(1.0);
        }
        let b = deformables
            .iter()
            .filter(|m| m.is_elastic())
            .map(|_| identity.clone())
            .collect();
        Fields {
            v: std::array::from_fn(|_| vec![0.0; grid.nnodes]),
            p: vec![0.0; grid.ncells],
            b,
            phi: if deformables.len() >= 2 {
                deformables.iter().map(|_| vec![0.0; grid.ncells]).collect()
            } else {
                vec![]
            },
            phi_shaft: has_shaft.then(|| vec![0.0; grid.ncells]),
            phi_housing: has_housing.then(|| vec![0.0; grid.ncells]),
            map_u: None,
        }
    }

    /// Names and sizes (bytes) of the allocated state arrays.
    pub fn inventory(&self, deformables: &[Material]) -> Vec<(String, usize)> {
        let axes = ["x", "y", "z"];
        let mut out = vec![];
        for (k, v) in self.v.iter().enumerate() {
            out.push((format!("velocity_{}", axes[k]), v.len() * 8));
        }
        out.push(("pressure".into(), self.p.len() * 8));
        for (m, b) in deformables.iter().filter(|m| m.is_elastic()).zip(&self.b) {
            out.push((
                format!(
                    "B_{} ({} gauss points x {} components)",
                    m.name,
                    1 << D,
                    D * (D + 1) / 2
                ),
                b.len() * 8,
            ));
        }
        for (m, s) in deformables.iter().zip(&self.phi) {
            out.push((format!("fraction_{}", m.name), s.len() * 8));
        }
        if let Some(s) = &self.phi_shaft {
            out.push(("phi_shaft".into(), s.len() * 8));
        }
        if let Some(s) = &self.phi_housing {
            out.push(("phi_housing".into(), s.len() * 8));
        }
        for (k, x) in self.map_u.iter().flatten().enumerate() {
            out.push((format!("reference_map_u{}", axes[k]), x.len() * 8));
        }
        out
    }

    /// True if every value is finite.
    pub fn all_finite(&self) -> bool {
        self.v.iter().all(|v| v.iter().all(|x| x.is_finite()))
            && self.p.iter().all(|x| x.is_finite())
            && self.b.iter().all(|b| b.iter().all(|x| x.is_finite()))
            && self.phi.iter().all(|b| b.iter().all(|x| x.is_finite()))
            && self
                .map_u
                .iter()
                .flatten()
                .all(|b| b.iter().all(|x| x.is_finite()))
    }
}

/// Scratch arrays of one step (not part of the state).
#[derive(Debug, Clone)]
pub struct Work<const D: usize> {
    /// Lumped nodal mass (kg per metre in 2D).
    pub mass: Vec<f64>,
    /// Nodal force.
    pub f: [Vec<f64>; D],
    /// Node kind: [`FREE`], [`SHAFT`], [`FIXED`] or [`MOVING`] + side.
    pub kind: Vec<u8>,
    /// Node kinds from walls and housing alone (static).
    pub base_kind: Vec<u8>,
    /// Cell mixture density (rigid bodies included), for the compact projection's faces.
    pub rho: Vec<f64>,
    /// Cell density of the deformable materials alone, `sum_m phi_m rho_m`: what the free
    /// nodes' lumped mass is made of (a rigid body's part of a cut cell moves with the
    /// body, not with the cell's free nodes).
    pub rho_def: Vec<f64>,
    /// Copy of the velocity for advection.
    pub vtmp: [Vec<f64>; D],
    /// Copy of a cell field for advection.
    pub qtmp: Vec<f64>,
    /// Each cell's forces on its nodes (`[cell][node][axis]`), for the nodes to gather
    /// (the parallel assembly only; empty otherwise).
    pub fcell: Vec<f64>,
    /// Per cell: bit 0 it holds deformable material, bit 1 it touches the shaft.
    pub cell_flag: Vec<u8>,
    /// Each cell's viscous power, for the parallel assembly by rows (empty otherwise).
    pub cell_power: Vec<f64>,
    /// What the first row of each row block of the parallel 2D assembly adds to its lower
    /// node row, kept until the block below has added its own (empty otherwise).
    pub deferred: Vec<f64>,
    /// The one-pass assembly's viscous power per block of [`crate::par::CHUNK`] cells,
    /// added afterwards along the parallel path's tree.
    pub block_power: Vec<f64>,
    /// Per node, its role for a reference map beside a fluid (the rubber's own, fitted,
    /// and so on: [`crate::step::reference_map::node_roles`]); empty otherwise.
    pub map_roles: Vec<crate::step::reference_map::Role>,
    /// The reference map's fitted values before they are written (scratch of
    /// [`crate::step::reference_map::fill_fluid`]).
    pub map_ghosts: Vec<(usize, [f64; D])>,
}

impl<const D: usize> Work<D> {
    /// Allocates scratch space.
    pub fn new(grid: &Grid<D>) -> Self {
        Work {
            mass: vec![0.0; grid.nnodes],
            f: std::array::from_fn(|_| vec![0.0; grid.nnodes]),
            kind: vec![FREE; grid.nnodes],
            base_kind: vec![FREE; grid.nnodes],
            rho: vec![0.0; grid.ncells],
            rho_def: vec![0.0; grid.ncells],
            vtmp: std::array::from_fn(|_| vec![0.0; grid.nnodes]),
            qtmp: vec![0.0; grid.ncells],
            // sized by the parallel assembly when it first runs
            fcell: vec![],
            cell_flag: vec![],
            cell_power: vec![],
            deferred: vec![],
            block_power: Vec::with_capacity(grid.ncells.div_ceil(crate::par::CHUNK)),
            map_roles: vec![],
            map_ghosts: vec![],
        }
    }

    /// Bytes of the scratch that only the parallel force assembly allocates.
    pub fn parallel_bytes(&self) -> usize {
        8 * (self.fcell.len() + self.cell_power.len() + self.deferred.len()) + self.cell_flag.len()
    }

    /// Bytes allocated.
    pub fn bytes(&self) -> usize {
        8 * (self.mass.len() * (1 + 2 * D)
            + 2 * self.rho.len()
            + self.qtmp.len()
            + self.fcell.len()
            + self.cell_power.len()
            + self.deferred.len()
            + self.block_power.capacity())
            + self.kind.len() * 2
            + self.cell_flag.len()
            + self.map_roles.len()
    }
}
