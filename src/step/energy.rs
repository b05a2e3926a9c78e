//! The energy budget of a step: kinetic and elastic energy measured between the phases,
//! the work the shaft does on the bush and the physical viscous dissipation; what is left
//! over is numerical, and is booked to the phase that lost it.
//!
//! Energies are for the grid's own volume (J per metre of thickness in 2D, J for the slab
//! in 3D), like the unscaled nodal masses and forces.
//!
//! The booking. In the exact equations the transport of B and of the fractions, the
//! transport of velocity, and the rigid bodies' motion through the mesh (with the fill
//! rule) change no energy, so whatever they change is numerical. The projection removes
//! the kinetic energy of the velocity change it makes (the energy of the divergent part
//! of the predicted velocity: a splitting error that vanishes with the step); that is its
//! loss. The momentum phase, the projection and the B source (which turns the velocity's
//! strain back into elastic energy) together change the kinetic plus elastic energy by
//! the shaft's work less the viscous dissipation; what they change beyond that, less the
//! projection's loss, is the momentum phase's loss (time integration of the stress, the
//! cut-cell rule). The shaft's work is not split between its deviatoric and pressure
//! parts: the pressure's work at the shaft reaches the rubber through the projected
//! velocity and shows up as elastic energy in the B source.
//!
//! The shaft's work is the reaction force at t0 times the shaft's velocity at t0 times the
//! step, the pairing the K, C fit makes, so that over whole periods of a periodic state
//! the work as a damping coefficient is the fitted C (to four digits in the runs of
//! docs/verification.md). With the mixture mass the reaction force leaves out the inertia
//! of the shaft material lumped on free nodes, whose kinetic energy the free nodes hold:
//! that exchange is periodic and cancels over whole periods. With the deformable mass
//! (`solver.cut_cell_mass`) there is none.

use crate::fields::{Fields, FREE};
use crate::grid::Grid;
use crate::material::{Law, Material};
use crate::step::momentum::{elastic_energy_weight, fractions, stress_weights, CutCellRule};
use crate::step::walls::WallEdges;

/// Energy a step (or a run) lost to the numerics, by phase (J; positive: dissipated).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct NumericalLoss {
    /// Force assembly, predictor and B source: the time integration of the stress and
    /// the cut-cell rule.
    pub momentum: f64,
    /// Pressure projection: the kinetic energy of the velocity change it makes, which a
    /// projection removes beyond the pressure's work (a splitting error, first order in
    /// the step). The pressure's work itself flows through the projection into the
    /// deformation and is booked with the momentum phase. With implicit viscosity the
    /// viscous solves and projections alternate and this stays 0: their loss is the
    /// momentum phase's.
    pub projection: f64,
    /// Transport of the fractions and of B (limiter, det B = 1 after mixing, fallbacks).
    pub transport: f64,
    /// Transport of velocity.
    pub advection: f64,
    /// Rigid bodies: nodes joining or leaving the shaft, the fill rule, and the kinetic
    /// energy change from the new lumped masses at the next assembly (the shaft's move,
    /// and with two deformable materials of different densities also their transport).
    pub rigid: f64,
}

impl NumericalLoss {
    /// Sum over the phases.
    pub fn total(&self) -> f64 {
        self.momentum + self.projection + self.transport + self.advection + self.rigid
    }

    fn add(&mut self, o: &NumericalLoss) {
        self.momentum += o.momentum;
        self.projection += o.projection;
        self.transport += o.transport;
        self.advection += o.advection;
        self.rigid += o.rigid;
    }
}

/// The energy budget of a step or a sum of steps (J for the grid's volume).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct EnergyBudget {
    /// Work the shaft did on the bush: minus the force of the bush on the shaft times the
    /// shaft's displacement over the step.
    pub work: f64,
    /// Physical viscous dissipation, the integral of 2 mu D:D.
    pub viscous: f64,
    /// Change of kinetic energy (free nodes).
    pub kinetic_change: f64,
    /// Change of elastic energy.
    pub elastic_change: f64,
    /// What the numerics lost, by phase; `work - viscous - kinetic_change -
    /// elastic_change` up to round-off.
    pub numerical: NumericalLoss,
    /// Sum over the steps of |shaft displacement|^2 / dt (m^2/s): the integral of v^2 dt
    /// that turns a dissipated energy into a damping coefficient, C = energy / this.
    pub vv_dt: f64,
}

impl EnergyBudget {
    /// Every energy times `s` (to the bush's axial length); `vv_dt` is kept.
    pub fn scaled(&self, s: f64) -> EnergyBudget {
        let n = &self.numerical;
        EnergyBudget {
            work: self.work * s,
            viscous: self.viscous * s,
            kinetic_change: self.kinetic_change * s,
            elastic_change: self.elastic_change * s,
            numerical: NumericalLoss {
                momentum: n.momentum * s,
                projection: n.projection * s,
                transport: n.transport * s,
                advection: n.advection * s,
                rigid: n.rigid * s,
            },
            vv_dt: self.vv_dt,
        }
    }

    /// Adds another budget (a later step).
    pub fn add(&mut self, o: &EnergyBudget) {
        self.work += o.work;
        self.viscous += o.viscous;
        self.kinetic_change += o.kinetic_change;
        self.elastic_change += o.elastic_change;
        self.numerical.add(&o.numerical);
        self.vv_dt += o.vv_dt;
    }

    /// The damping coefficient that the numerical loss alone would give (N s/m for the
    /// grid's volume; NaN without shaft motion).
    pub fn numerical_damping(&self) -> f64 {
        if self.vv_dt > 0.0 {
            self.numerical.total() / self.vv_dt
        } else {
            f64::NAN
        }
    }

    /// The damping coefficient of the physical viscous dissipation alone.
    pub fn viscous_damping(&self) -> f64 {
        if self.vv_dt > 0.0 {
            self.viscous / self.vv_dt
        } else {
            f64::NAN
        }
    }

    /// The damping coefficient of the shaft's work (what a fit over whole periods of a
    /// periodic state measures as C).
    pub fn work_damping(&self) -> f64 {
        if self.vv_dt > 0.0 {
            self.work / self.vv_dt
        } else {
            f64::NAN
        }
    }
}

/// Half the sum over the free nodes of the lumped mass times `sq(node)`.
fn free_half_mass_sum(mass: &[f64], kind: &[u8], sq: impl Fn(usize) -> f64 + Sync) -> f64 {
    crate::par::sum_ranges(mass.len(), |r| {
        let mut s = 0.0;
        for a in r {
            if kind[a] == FREE {
                s += mass[a] * sq(a);
            }
        }
        0.5 * s
    })
}

/// Kinetic energy of the free nodes, with the lumped masses `mass`.
pub fn kinetic<const D: usize>(mass: &[f64], kind: &[u8], v: &[Vec<f64>; D]) -> f64 {
    free_half_mass_sum(mass, kind, |a| v.iter().map(|vk| vk[a] * vk[a]).sum())
}

/// Kinetic energy of the free nodes' velocity change from `v0` to `v`: what a projection
/// that makes that change removes (the energy of the part it takes out, a splitting error
/// that vanishes with the step).
pub fn kinetic_of_change<const D: usize>(
    mass: &[f64],
    kind: &[u8],
    v: &[Vec<f64>; D],
    v0: &[Vec<f64>; D],
) -> f64 {
    free_half_mass_sum(mass, kind, |a| {
        (0..D).map(|k| (v[k][a] - v0[k][a]).powi(2)).sum()
    })
}

/// D : D of the rate of strain D = (L + L^T) / 2 of a velocity gradient L.
#[inline]
pub fn strain_rate_squared<const D: usize>(l: &[[f64; D]; D]) -> f64 {
    let mut dd = 0.0;
    for i in 0..D {
        for j in 0..D {
            let d = 0.5 * (l[i][j] + l[j][i]);
            dd += d * d;
        }
    }
    dd
}

/// The elastic (neo-Hookean) materials in order: each one's index, its shear modulus and
/// the index of its B in `fields.b`.
pub fn elastic_materials(mats: &[Material]) -> impl Iterator<Item = (usize, f64, usize)> + '_ {
    mats.iter()
        .enumerate()
        .filter_map(|(m, mat)| match mat.law {
            Law::NeoHookean { g, .. } => Some((m, g)),
            _ => None,
        })
        .enumerate()
        .map(|(bi, (m, g))| (m, g, bi))
}

/// Cell c's part of [`elastic`] for elastic material m (B of the cell `cell`), before the
/// factor G w / 2: its energy weight times tr B - D at each Gauss point, summed; None
/// where the material's fraction is not positive (and 0 where the cell's deformable part
/// is at most [`crate::step::interface::EMPTY`], which has no energy weight). Shared with the B source, which sums it as
/// it updates B ([`crate::step::momentum::update_b`]), so that the two give the same bits.
#[inline]
pub fn cell_elastic_term<const D: usize>(
    rule: &CutCellRule,
    fields: &Fields<D>,
    ndef: usize,
    m: usize,
    c: usize,
    cell: &[f64],
) -> Option<f64> {
    let wt = cell_energy_weight(rule, fields, ndef, m, c)?;
    Some(wt * cell_trace_excess::<D>(cell))
}

/// The energy weight of elastic material m in cell c ([`elastic_energy_weight`]); None
/// where its fraction is not positive.
#[inline]
fn cell_energy_weight<const D: usize>(
    rule: &CutCellRule,
    fields: &Fields<D>,
    ndef: usize,
    m: usize,
    c: usize,
) -> Option<f64> {
    // the fractions read directly (as `fractions` does), for the speed of a pass over
    // every cell
    let (own, rest) = if ndef == 1 {
        let (sh, ho) = (fields.phi_shaft.as_deref(), fields.phi_housing.as_deref());
        let def = 1.0 - sh.map_or(0.0, |p| p[c]) - ho.map_or(0.0, |p| p[c]);
        (def, def)
    } else {
        (fields.phi[m][c], fields.phi[0][c] + fields.phi[1][c])
    };
    if own <= 0.0 {
        return None;
    }
    Some(elastic_energy_weight(rule, own, rest))
}

/// tr B - D summed over the Gauss points of one cell's B (`cell`).
#[inline]
pub fn cell_trace_excess<const D: usize>(cell: &[f64]) -> f64 {
    let (ng, nsym) = (Grid::<D>::GPS, Grid::<D>::SYM);
    let mut tr = 0.0;
    for q in cell.chunks_exact(nsym) {
        for x in &q[..D] {
            tr += x;
        }
    }
    tr - (ng * D) as f64
}

/// [`elastic`], keeping every cell's tr B - D (summed over its Gauss points) of each
/// elastic material in `traces` (one per cell, material after material), so that
/// [`elastic_from_traces`] can sum the energy of the same B again with other fractions
/// without reading B. The same bits as [`elastic`].
pub fn elastic_keeping_traces<const D: usize>(
    grid: &Grid<D>,
    mats: &[Material],
    rule: CutCellRule,
    fields: &Fields<D>,
    traces: &mut Vec<f64>,
) -> f64 {
    let (ng, nsym, ndef, nc) = (Grid::<D>::GPS, Grid::<D>::SYM, mats.len(), grid.ncells);
    let w = grid.vol / ng as f64;
    let nb = fields.b.len();
    if traces.len() != nb * nc {
        traces.resize(nb * nc, 0.0);
    }
    let mut total = 0.0;
    for (m, g, bi) in elastic_materials(mats) {
        let b = &fields.b[bi];
        let tr = &mut traces[bi * nc..(bi + 1) * nc];
        total += crate::par::update_item_blocks_and_sum(tr, 1, |first, block| {
            let mut s = 0.0;
            for (j, t) in block.iter_mut().enumerate() {
                let c = first + j;
                *t = cell_trace_excess::<D>(&b[c * ng * nsym..(c + 1) * ng * nsym]);
                if let Some(wt) = cell_energy_weight(&rule, fields, ndef, m, c) {
                    s += wt * *t;
                }
            }
            0.5 * g * w * s
        });
    }
    total
}

/// [`elastic`] of the B whose traces [`elastic_keeping_traces`] kept, with the fractions
/// of `fields` now (the same bits as [`elastic`] of that B with these fractions).
pub fn elastic_from_traces<const D: usize>(
    grid: &Grid<D>,
    mats: &[Material],
    rule: CutCellRule,
    fields: &Fields<D>,
    traces: &[f64],
) -> f64 {
    let (ng, ndef, nc) = (Grid::<D>::GPS, mats.len(), grid.ncells);
    let w = grid.vol / ng as f64;
    assert_eq!(traces.len(), fields.b.len() * nc, "traces of every B kept");
    let mut total = 0.0;
    for (m, g, bi) in elastic_materials(mats) {
        let tr = &traces[bi * nc..(bi + 1) * nc];
        total += crate::par::sum_ranges(nc, |r| {
            let mut s = 0.0;
            for c in r {
                if let Some(wt) = cell_energy_weight(&rule, fields, ndef, m, c) {
                    s += wt * tr[c];
                }
            }
            0.5 * g * w * s
        });
    }
    total
}

/// Elastic energy of the neo-Hookean materials, G/2 (tr B - D) per unit volume of the
/// material, with the weights the cut-cell rule gives the stress: a material's share of a
/// cell's deformable part times the floored deformable fraction (with the Voigt rule, its
/// fraction), so that the B source's change of this energy is the stress power of the
/// forces the assembly computes.
pub fn elastic<const D: usize>(
    grid: &Grid<D>,
    mats: &[Material],
    rule: CutCellRule,
    fields: &Fields<D>,
) -> f64 {
    let ng = Grid::<D>::GPS;
    let nsym = Grid::<D>::SYM;
    let ndef = mats.len();
    let w = grid.vol / ng as f64;
    let mut total = 0.0;
    for (m, g, bi) in elastic_materials(mats) {
        let b = &fields.b[bi];
        total += crate::par::sum_ranges(grid.ncells, |r| {
            let mut s = 0.0;
            for c in r {
                let cell = &b[c * ng * nsym..(c + 1) * ng * nsym];
                if let Some(t) = cell_elastic_term::<D>(&rule, fields, ndef, m, c, cell) {
                    s += t;
                }
            }
            0.5 * g * w * s
        });
    }
    total
}

/// Physical viscous dissipation rate (W for the grid's volume), the integral of 2 mu D:D
/// with the viscosities, weights and edge scales the force assembly uses and the
/// velocity `v`.
pub fn viscous_power<const D: usize>(
    grid: &Grid<D>,
    mats: &[Material],
    rule: CutCellRule,
    fields: &Fields<D>,
    edges: &WallEdges<D>,
) -> f64 {
    if mats.iter().all(|m| m.viscosity() <= 0.0) {
        return 0.0;
    }
    let ng = Grid::<D>::GPS;
    let ndef = mats.len();
    let w = grid.vol / ng as f64;
    crate::par::sum_ranges(grid.ncells, |r| {
        let mut s = 0.0;
        for c in r {
            let fr = fractions(fields, ndef, c);
            let wt = stress_weights(&rule, &fr);
            let mu: f64 = mats
                .iter()
                .enumerate()
                .map(|(m, mat)| wt[m] * mat.viscosity())
                .sum();
            if mu <= 0.0 {
                continue;
            }
            let vel = grid.cell_velocities(&fields.v, &grid.cell_nodes(grid.cell_ijk(c)));
            // the assembly's gradients
            for l in edges.cell_gradients(grid, c, &vel).iter().take(ng) {
                s += 2.0 * mu * strain_rate_squared(l);
            }
        }
        w * s
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::grid::Grid;

    #[test]
    fn kinetic_energy_of_a_uniform_motion_is_half_m_v2() {
        let mass = vec![2.0, 3.0, 5.0];
        let kind = vec![FREE, crate::fields::SHAFT, FREE];
        let v = [vec![1.0, 9.0, 2.0], vec![0.5, 9.0, -1.0]];
        let e = kinetic::<2>(&mass, &kind, &v);
        // the shaft node does not count
        let exact = 0.5 * 2.0 * (1.0 + 0.25) + 0.5 * 5.0 * (4.0 + 1.0);
        assert!((e - exact).abs() < 1e-14, "{e} against {exact}");
    }

    #[test]
    fn energies_of_a_simple_shear_match_the_closed_forms() {
        // the sandwich (rubber below y = 0.5, fluid above, cell faces on the interface)
        // in uniform simple shear gamma: B = [[1 + g^2, g], [g, 1]] stores G/2 gamma^2 per
        // unit volume of rubber; the velocity v_x = r y dissipates mu r^2 per unit volume
        let scene = crate::Scene::load(
            "couette-sandwich",
            &[
                "grid.cells=32".into(),
                "materials.rubber.viscosity=2.0".into(),
            ],
        )
        .unwrap();
        let mut s = crate::Sim::<2>::new(&scene).unwrap();
        let (gamma, rate) = (0.3, 5.0);
        for blk in s.fields.b[0].chunks_mut(Grid::<2>::SYM) {
            blk[0] = 1.0 + gamma * gamma;
            blk[1] = 1.0;
            blk[2] = gamma;
        }
        for a in 0..s.grid.nnodes {
            let p = s.grid.node_pos(s.grid.node_ijk(a));
            s.fields.v[0][a] = rate * p[1];
            s.fields.v[1][a] = 0.0;
        }
        let rule = s.rule;
        let vols = s.material_volumes();
        let names: Vec<&str> = s.mats.iter().map(|m| m.name.as_str()).collect();
        let r = names.iter().position(|n| *n == "rubber").unwrap();
        let f = 1 - r;
        let g = s.mats[r].shear_modulus();
        let e = elastic(&s.grid, &s.mats, rule, &s.fields);
        let want = 0.5 * g * gamma * gamma * vols[r];
        assert!((e / want - 1.0).abs() < 1e-12, "elastic {e} against {want}");
        let p = viscous_power(&s.grid, &s.mats, rule, &s.fields, &s.edges);
        let want =
            rate * rate * (s.mats[r].viscosity() * vols[r] + s.mats[f].viscosity() * vols[f]);
        assert!((p / want - 1.0).abs() < 1e-12, "viscous {p} against {want}");
        // the force assembly's own sum of the explicit viscous power is the same
        let sums = crate::step::momentum::assemble(
            &s.grid,
            &s.mats,
            s.rigid,
            rule,
            &s.fields,
            &mut s.work,
            true,
            &s.edges,
        );
        let q = sums.viscous_power;
        assert!(
            (q / want - 1.0).abs() < 1e-12,
            "assembly's viscous power {q} against {want}"
        );
    }

    /// A cell the shaft has swept over keeps a trace of rubber (about 1e-14 of the cell)
    /// with the B it had. It holds no material, so it stores no elastic energy and
    /// carries no stress. With the concentrated rule's floor it used to stand for a
    /// quarter of the cell: at bush-model1's 64 cells, 10 J in the shaft against 25 J in
    /// the rubber at the end of 2 periods.
    #[test]
    fn a_trace_of_rubber_in_the_shaft_stores_nothing() {
        let scene = crate::Scene::load("bush-model1", &["grid.cells=32".into()]).unwrap();
        let mut s = crate::Sim::<2>::new(&scene).unwrap();
        let gamma = 0.3;
        for blk in s.fields.b[0].chunks_mut(Grid::<2>::SYM) {
            blk[0] = 1.0 + gamma * gamma;
            blk[1] = 1.0;
            blk[2] = gamma;
        }
        let rule = s.rule;
        assert!(rule.concentrate, "the default rule concentrates");
        let r = s.mats.iter().position(|m| m.name == "rubber").unwrap();
        let inside: Vec<usize> = (0..s.grid.ncells)
            .filter(|&c| s.fields.phi_shaft.as_ref().unwrap()[c] == 1.0)
            .collect();
        assert!(inside.len() > 20, "{} cells inside the shaft", inside.len());
        for &c in &inside {
            s.fields.phi[r][c] = 0.0;
            s.fields.phi[1 - r][c] = 0.0;
        }
        let clean = elastic(&s.grid, &s.mats, rule, &s.fields);
        for &c in &inside {
            s.fields.phi[r][c] = 1e-14;
        }
        let traced = elastic(&s.grid, &s.mats, rule, &s.fields);
        assert!(clean > 0.0);
        // the traces add nothing: the same bits
        assert_eq!(traced, clean, "with traces {traced}, without {clean}");
        let fr = crate::step::momentum::fractions(&s.fields, s.mats.len(), inside[0]);
        let w = crate::step::momentum::stress_weights(&rule, &fr);
        let (we, _) = crate::step::momentum::elastic_weights(&rule, &fr);
        assert_eq!((w, we), ([0.0; 2], [0.0; 2]));
    }
}
