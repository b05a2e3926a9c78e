//! `Sim<D>`: built from a [`Scene`], owns the fields, the clock and the solver scratch,
//! and advances one step at a time in the order of the paper's computational flow.

use crate::error::{Error, Result};
use crate::fields::{Fields, Work, FIXED, FREE, MOVING, SHAFT};
use crate::grid::{Boundaries, Grid, Side};
use crate::identify::{Fit, FitSums};
use crate::material::Material;
use crate::scene::schema::{Projection, ViscousIntegration};
use crate::scene::validate::resolve_grid;
use crate::scene::Scene;
use crate::step::energy::{self, EnergyBudget};
use crate::step::momentum::{self, RigidDensities};
use crate::step::projection::{self, Poisson};
use crate::step::shaft::{self, Kinematics, Motion, Shaft};
use crate::step::{advection, interface, reference_map, viscous, walls};
use std::time::Instant;

/// One row of the force history (all at the same instant).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Sample {
    /// Time (s).
    pub t: f64,
    /// Shaft displacement (m), x and y.
    pub x: [f64; 2],
    /// Shaft velocity (m/s).
    pub v: [f64; 2],
    /// Force of the bush on the shaft (N), x and y, scaled to `axial_length`.
    pub f: [f64; 2],
}

/// Wall-clock time spent in each phase (s).
#[derive(Debug, Clone, Copy, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct PhaseTimes {
    /// Force assembly and predictor (with implicit viscosity, the viscous solves).
    pub momentum: f64,
    /// Poisson coefficients and multigrid hierarchy, solve, velocity correction, face
    /// fluxes for the transport, divergence norms.
    pub projection: f64,
    /// Upper-convected source of B.
    pub b_source: f64,
    /// Transport of velocity.
    pub advection: f64,
    /// Per-material transport: fractions (PLIC) and B.
    pub interface: f64,
    /// Shaft geometry, constraints, reaction force.
    pub shaft: f64,
}

/// What the last step did.
#[derive(Debug, Clone, Copy, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct StepReport {
    /// Time step (s).
    pub dt: f64,
    /// Poisson iterations (sum over projection sweeps).
    pub poisson_iterations: u32,
    /// Relative residual of the last Poisson solve.
    pub poisson_residual: f64,
    /// Max |div v| after the projection (1/s).
    pub div_max: f64,
    /// RMS div v after the projection (1/s).
    pub div_rms: f64,
}

/// Statistics gathered over a run.
#[derive(Debug, Clone, Copy, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct RunStats {
    /// Steps taken.
    pub steps: u64,
    /// Smallest time step.
    pub dt_min: f64,
    /// Largest time step.
    pub dt_max: f64,
    /// Total Poisson iterations.
    pub poisson_iterations: u64,
    /// Most Poisson iterations in one step.
    pub poisson_iterations_max: u32,
    /// Largest max |div v| after projection, relative to the drive's strain rate scale.
    pub div_max: f64,
    /// Time-averaged RMS divergence.
    pub div_rms_mean: f64,
    /// Phase timings.
    pub phases: PhaseTimes,
    /// Cells whose second-order B update fell back to first order (not positive definite).
    pub b_fallbacks: u64,
    /// Cell sweeps where B could not be updated positive definite and was kept.
    pub b_kept: u64,
    /// Gauss points where the reference map's gradient had no positive determinant (a
    /// fold), so they kept the carried B of the step.
    pub map_folds: u64,
    /// Rigid nodes near a surface where the reference map could not be extended across it
    /// (no rubber 2 to 4 cells out along the normal) and took the body's own map.
    pub map_extension_fallbacks: u64,
    /// Free nodes beside a fluid, of cells holding the rubber, with no node of the rubber's
    /// own within 2 nodes to continue the map from: they kept their advected map
    /// (node-steps; no stress reads them while they are not the rubber's own).
    pub map_fluid_fallbacks: u64,
    /// Pressure solves that ended above their tolerance (iteration cap or CG breakdown).
    pub poisson_unconverged: u64,
    /// CG iterations of the implicit viscous solves, in all.
    pub viscous_iterations: u64,
    /// Most CG iterations of one implicit viscous solve.
    pub viscous_iterations_max: u32,
    /// Most Uzawa passes of one step with implicit viscosity.
    pub viscous_passes_max: u32,
    /// Uzawa passes in all.
    pub viscous_passes: u64,
    /// Steps whose Uzawa passes reached the cap before converging.
    pub viscous_passes_unconverged: u64,
    /// The largest relative residual such a solve ended with (0 when none).
    pub poisson_residual_worst: f64,
    /// Largest share of a step's divergence along the consistent operator's null modes
    /// (removed by the flux correction, not by the pressure).
    pub null_share_max: f64,
    /// Gauss-point B tensors of cells holding their material found with det B <= 0 (not
    /// a deformation), by the B source and after the transport; any stops the step.
    pub b_det_nonpositive: u64,
    /// Largest face Courant number of the material transport.
    pub max_courant: f64,
    /// Volume added by clipping negative fractions after transport (m^3 per m in 2D).
    pub clip_volume: f64,
    /// Most diffusion passes the fill rule took in one step.
    pub reconcile_passes_max: u32,
    /// Largest mismatch (cell fraction) the fill rule left for its local rescale.
    pub reconcile_residual_max: f64,
    /// Volume the fill rule's local rescale added to each deformable material, summed over
    /// the run (m^3 per m in 2D): the non-conservative part of the fill rule.
    pub fill_defect: [f64; 2],
    /// Sum of the absolute volume changes of that rescale (m^3 per m in 2D): what it moves
    /// locally, even where the changes cancel in the total.
    pub fill_moved: f64,
}

/// The simulation in `D` dimensions.
#[derive(Debug, Clone)]
pub struct Sim<const D: usize> {
    /// The scene it was built from.
    pub scene: Scene,
    /// The mesh.
    pub grid: Grid<D>,
    /// Domain boundaries.
    pub bc: Boundaries,
    /// Deformable materials present, background first.
    pub mats: Vec<Material>,
    /// Densities of the rigid bodies.
    pub rigid: RigidDensities,
    /// The shaft, if any.
    pub shaft: Option<Shaft>,
    /// The state.
    pub fields: Fields<D>,
    /// Scratch.
    pub work: Work<D>,
    poisson: Poisson<D>,
    iwork: interface::InterfaceWork,
    dp: Vec<f64>,
    /// The last steps' pressure corrections, the newest first (the next step's starting
    /// guesses; `solver.poisson_guesses` of them, none without the warm start).
    dp_history: Vec<Vec<f64>>,
    /// This step's Uzawa passes' corrections, the newest first (the guesses of its later
    /// passes; implicit viscosity with the warm start only, scratch within a step).
    dp_passes: Vec<Vec<f64>>,
    /// The compact correction of the face fluxes after a consistent projection (scratch).
    flux_dp: Vec<f64>,
    rhs: Vec<f64>,
    /// Time (s).
    pub time: f64,
    /// Current shaft kinematics (at `time`).
    pub kin: Kinematics,
    /// Report of the last step.
    pub last: StepReport,
    /// Run statistics.
    pub stats: RunStats,
    /// Force of the bush on the shaft at the start of the last step (N per metre of
    /// thickness, unscaled).
    pub raw_force: [f64; D],
    /// The previous step (0 before the first): the velocity kick of a step is the mean
    /// of the previous and the current step, as central differences with a varying step need.
    pub dt_prev: f64,
    dt_material: f64,
    /// The implicit viscous solve, where the scene integrates viscosity implicitly.
    implicit: Option<viscous::Implicit<D>>,
    /// The cut-cell rule in force (from `solver.cut_cell`).
    pub rule: momentum::CutCellRule,
    /// The edge rule's scales of the cells the rigid surfaces cut (empty with the other
    /// rules), for the geometry the next step starts from.
    pub edges: walls::WallEdges<D>,
    /// The cut-cell stable step of the current geometry (before the safety factor).
    dt_cut: f64,
    cut_scratch: momentum::CutCellScratch,
    reach: f64,
    force_scale: f64,
    /// The last step's energy budget (zero when it is not measured).
    pub energy: EnergyBudget,
    /// Kinetic energy at the end of the last step, with that step's masses, and elastic
    /// energy then (None before the first measured step, or after the state was set).
    energy_end: Option<(f64, f64)>,
    /// The shaft's displacement when the simulation was built, where the reference map
    /// (if any) has u = 0 on the shaft.
    shaft_origin: [f64; 2],
}

impl<const D: usize> Sim<D> {
    /// Builds the simulation: mesh, materials painted, rigid fractions, constraints.
    pub fn new(scene: &Scene) -> Result<Self> {
        let src = scene.name.as_str();
        let rg = resolve_grid(src, D, &scene.grid)?;
        let bc = Boundaries::from_spec(&scene.boundary, D);
        let n: [usize; D] = std::array::from_fn(|k| rg.n[k]);
        let h: [f64; D] = std::array::from_fn(|k| rg.h[k]);
        let min: [f64; D] = std::array::from_fn(|k| rg.min[k]);
        let periodic: [bool; D] = std::array::from_fn(|k| bc.periodic[k]);
        let grid = Grid::new(n, h, min, periodic);

        let mut names = vec![scene.background.clone()];
        for r in &scene.regions {
            if !names.contains(&r.material) {
                names.push(r.material.clone());
            }
        }
        let mats: Vec<Material> = names
            .iter()
            .map(|nm| Material::from_spec(nm, &scene.materials[nm]))
            .collect();
        let shaft = scene.shaft.as_ref().map(|s| {
            let d = scene.drive.as_ref().expect("validated: shaft has a drive");
            let nrm = (d.direction[0].powi(2) + d.direction[1].powi(2)).sqrt();
            Shaft {
                radius: s.radius,
                rest: s.centre,
                dir: [d.direction[0] / nrm, d.direction[1] / nrm],
                motion: Motion::Sine {
                    amplitude: d.amplitude,
                    omega: 2.0 * std::f64::consts::PI * d.frequency,
                    ramp: d.ramp_periods / d.frequency,
                    dir: [d.direction[0] / nrm, d.direction[1] / nrm],
                },
                density: scene.materials[&s.material].density,
            }
        });
        let rule = momentum::CutCellRule::from_spec(&scene.solver);
        let rigid = RigidDensities {
            shaft: shaft.as_ref().map_or(0.0, |s| s.density),
            housing: scene.housing.as_ref().map_or(0.0, |h| h.density),
            on_free: scene.solver.cut_cell_mass == crate::scene::schema::CutCellMass::Mixture,
        };
        let mut fields = Fields::new(&grid, &mats, shaft.is_some(), scene.housing.is_some());
        let mut work = Work::new(&grid);

        // paint each deformable material's share of the deformable volume by 16x16
        // sub-sampling of each cell's cross-section; the fractions follow once the rigid
        // bodies are placed
        let mut shares: Vec<Vec<f64>> = vec![];
        if !fields.phi.is_empty() {
            let s = 16;
            let nz = if D == 3 { grid.n[2] } else { 1 };
            shares = vec![vec![0.0; grid.ncells]; mats.len()];
            for j in 0..grid.n[1] {
                for i in 0..grid.n[0] {
                    let mut cnt = [0usize; 2];
                    for sj in 0..s {
                        for si in 0..s {
                            let x =
                                grid.min[0] + (i as f64 + (si as f64 + 0.5) / s as f64) * grid.h[0];
                            let y =
                                grid.min[1] + (j as f64 + (sj as f64 + 0.5) / s as f64) * grid.h[1];
                            let mut m = 0;
                            for r in &scene.regions {
                                if r.shape.contains(x, y) {
                                    m = names.iter().position(|n| *n == r.material).unwrap();
                                }
                            }
                            cnt[m] += 1;
                        }
                    }
                    for kz in 0..nz {
                        let c = i + grid.n[0] * (j + grid.n[1] * kz);
                        for (m, sh) in shares.iter_mut().enumerate() {
                            sh[c] = cnt[m] as f64 / (s * s) as f64;
                        }
                    }
                }
            }
        }

        // static node kinds: walls and moving walls, then the housing
        for a in 0..grid.nnodes {
            let ijk = grid.node_ijk(a);
            for k in 0..D {
                if grid.periodic[k] {
                    continue;
                }
                for (side, at) in [(0usize, 0usize), (1, grid.nn[k] - 1)] {
                    if ijk[k] == at {
                        let kd = match bc.sides[k][side] {
                            Side::Moving { .. } => MOVING + (2 * k + side) as u8,
                            _ => FIXED,
                        };
                        // a fixed wall wins over a moving one at corners
                        if work.base_kind[a] == FREE || kd == FIXED {
                            work.base_kind[a] = kd;
                        }
                    }
                }
            }
        }
        if let (Some(ho), Some(ph)) = (&scene.housing, fields.phi_housing.as_mut()) {
            let snap = scene.solver.node_snap * grid.h[0].min(grid.h[1]);
            shaft::housing(&grid, ho.centre, ho.radius, snap, ph, &mut work.base_kind);
        }
        work.kind.copy_from_slice(&work.base_kind);

        // stable step of the material laws (REFERENCE.md section 5)
        let lam = grid.lambda_max();
        let (mut dt_explicit, mut dt_elastic) = (f64::INFINITY, f64::INFINITY);
        for m in &mats {
            let g = m.shear_modulus() / m.density;
            let nu = m.viscosity() / m.density;
            dt_explicit = dt_explicit.min(momentum::material_step(lam, g, nu));
            dt_elastic = dt_elastic.min(momentum::material_step(lam, g, 0.0));
        }
        // the viscous stress is integrated implicitly where its limit would take the step
        // far below what every other limit allows
        let implicit = match scene.solver.viscous {
            ViscousIntegration::Explicit => false,
            ViscousIntegration::Implicit => mats.iter().any(|m| m.viscosity() > 0.0),
            ViscousIntegration::Auto => {
                let mut other = dt_elastic;
                if let Some(sh) = &shaft {
                    let v = sh.motion.max_speed();
                    if v > 0.0 {
                        other = other.min(grid.h_min() / v);
                    }
                    other = other.min(sh.motion.resolving_step(scene.time.steps_per_period));
                }
                for sides in &bc.sides {
                    for sd in sides {
                        if sd.max_speed() > 0.0 {
                            other = other.min(grid.h_min() / sd.max_speed());
                        }
                    }
                }
                if let Some(m) = scene.time.dt_max {
                    other = other.min(m);
                }
                // not next to an elastic material: Crank-Nicolson leaves the grid's
                // fastest viscous modes undamped (factor -1 a step), and the explicit
                // elastic forces keep exciting them (the couette sandwich at 64 cells:
                // a velocity error of 1.2e-2 against 5e-5 explicit)
                let elastic = mats.iter().any(|m| m.is_elastic());
                !elastic && dt_explicit < 0.5 * other
            }
        };
        let dt_material = if implicit { dt_elastic } else { dt_explicit };
        // cells and nodes the shaft can touch or leave within one step (CFL <= 1)
        let reach = shaft
            .as_ref()
            .map_or(0.0, |s| s.radius + 2.0 * grid.h[0].max(grid.h[1]));
        let force_scale = scene.axial_length / grid.thickness();
        let ncells = grid.ncells;
        let guesses = if scene.solver.poisson_warm_start {
            scene.solver.poisson_guesses as usize
        } else {
            0
        };
        let mut poisson = Poisson::new(&grid);
        let consistent = scene.solver.projection.resolve(D) == Projection::Consistent;
        poisson.reserve(&grid, consistent, guesses);
        let mut sim = Sim {
            scene: scene.clone(),
            grid,
            bc,
            mats,
            rigid,
            shaft,
            fields,
            work,
            poisson,
            iwork: interface::InterfaceWork::default(),
            dp: vec![0.0; ncells],
            dp_history: vec![vec![0.0; ncells]; guesses],
            dp_passes: vec![
                vec![0.0; ncells];
                if implicit && scene.solver.viscous_passes > 1 {
                    guesses
                } else {
                    0
                }
            ],
            flux_dp: vec![0.0; ncells],
            rhs: vec![0.0; ncells],
            time: 0.0,
            kin: Kinematics::default(),
            last: StepReport::default(),
            stats: RunStats {
                dt_min: f64::INFINITY,
                ..Default::default()
            },
            raw_force: [0.0; D],
            dt_prev: 0.0,
            dt_material,
            implicit: implicit.then(viscous::Implicit::default),
            dt_cut: f64::INFINITY,
            cut_scratch: momentum::CutCellScratch::default(),
            rule,
            edges: walls::WallEdges::default(),
            reach,
            force_scale,
            energy: EnergyBudget::default(),
            energy_end: None,
            shaft_origin: [0.0; 2],
        };
        sim.kin = sim.kinematics(0.0);
        sim.shaft_origin = sim.kin.x;
        if scene.solver.strain == crate::scene::schema::Strain::ReferenceMap {
            sim.fields.map_u = Some(crate::step::reference_map::identity(&sim.grid));
        }
        sim.place_shaft(sim.kin.x, true);
        if !shares.is_empty() {
            let rigid = sim.rigid_fraction();
            for c in 0..sim.grid.ncells {
                let free = if rigid { 1.0 - sim.iwork.vol[c] } else { 1.0 };
                for (m, sh) in shares.iter().enumerate() {
                    sim.fields.phi[m][c] = free * sh[c];
                }
            }
        }
        let v = sim.kin.v;
        sim.apply_constraints(0.0, v);
        sim.refresh_cut_cell_dt();
        Ok(sim)
    }

    /// Advects the reference map over `dt` with the (projected) velocity and extends it
    /// across the rigid surfaces as they stand at `t1`; returns the largest nodal Courant
    /// number, sum_k |v_k| dt / h_k (what the transport report calls `max_courant`).
    fn advect_reference_map(
        &mut self,
        dt: f64,
        t1: f64,
        scheme: crate::scene::schema::Scheme,
    ) -> f64 {
        let (bonds, nbonds) = self.bonds(t1);
        let Some(u) = self.fields.map_u.as_mut() else {
            return 0.0;
        };
        let g = &self.grid;
        let snap = self.scene.solver.node_snap * g.h[0].min(g.h[1]);
        // the stencils of free nodes reach two nodes upstream
        let band = 2.0 * g.h[0].max(g.h[1]);
        let third = scheme != crate::scene::schema::Scheme::Upwind;
        let courant = reference_map::advect(g, third, &self.fields.v, u, &mut self.work.vtmp, dt);
        if !self.fields.phi.is_empty() {
            // a fluid beside the rubber: the rubber's map continued into it (with the
            // fractions the transport has just moved), before the rigid surfaces' extension
            // reads it
            let m = self.mats.iter().position(|m| m.is_elastic());
            let m = m.expect("a reference map has an elastic material");
            let roles = &mut self.work.map_roles;
            reference_map::node_roles(g, &self.work.kind, &self.fields, self.mats.len(), m, roles);
            let u = self.fields.map_u.as_mut().expect("checked above");
            // the third-order stencils of the sources reach two nodes upstream
            self.stats.map_fluid_fallbacks +=
                reference_map::fill_fluid(g, roles, u, 2, &mut self.work.map_ghosts);
        }
        let u = self.fields.map_u.as_mut().expect("checked above");
        let roles = (!self.fields.phi.is_empty()).then_some(&self.work.map_roles[..]);
        self.stats.map_extension_fallbacks += reference_map::fill_rigid(
            g,
            &self.work.kind,
            u,
            &bonds[..nbonds],
            band,
            snap,
            roles,
            &mut self.work.map_ghosts,
        );
        courant
    }

    /// The bonded rigid surfaces at `t` for the reference map: the shaft, with its
    /// displacement since the simulation was built, and the housing: the first of the
    /// two returned (as an array, so that a step allocates nothing).
    fn bonds(&self, t: f64) -> ([reference_map::Bond; 2], usize) {
        let none = reference_map::Bond {
            centre: [0.0; 2],
            radius: 0.0,
            inside: false,
            shift: [0.0; 2],
        };
        let mut out = [none; 2];
        let mut n = 0;
        if let Some(s) = &self.shaft {
            let x = self.kinematics(t).x;
            out[n] = reference_map::Bond {
                centre: s.centre(x),
                radius: s.radius,
                inside: true,
                shift: [x[0] - self.shaft_origin[0], x[1] - self.shaft_origin[1]],
            };
            n += 1;
        }
        if let Some(h) = &self.scene.housing {
            out[n] = reference_map::Bond {
                centre: h.centre,
                radius: h.radius,
                inside: false,
                shift: [0.0; 2],
            };
            n += 1;
        }
        (out, n)
    }

    /// Shaft kinematics at time t (zero without a shaft).
    pub fn kinematics(&self, t: f64) -> Kinematics {
        self.shaft
            .as_ref()
            .map_or(Kinematics::default(), |s| s.motion.at(t))
    }

    /// Recomputes the shaft fraction and shaft nodes for displacement x.
    fn place_shaft(&mut self, x: [f64; 2], all: bool) {
        let Some(s) = &self.shaft else { return };
        let centre = s.centre(x);
        let reach = if all { f64::INFINITY } else { self.reach };
        let reach = reach.min(1e3);
        if let Some(phi) = self.fields.phi_shaft.as_mut() {
            if all {
                phi.fill(0.0);
            }
            shaft::disc_fraction(&self.grid, centre, s.radius, reach, phi);
        }
        shaft::mark_shaft_nodes(
            &self.grid,
            centre,
            s.radius,
            self.scene.solver.node_snap * self.grid.h[0].min(self.grid.h[1]),
            reach,
            &self.work.base_kind,
            &mut self.work.kind,
        );
    }

    /// Imposes the velocity of constrained nodes: the shaft velocity `vs`, walls at time `t`.
    fn apply_constraints(&mut self, t: f64, vs: [f64; 2]) {
        let (kind, sides) = (&self.work.kind, &self.bc.sides);
        for (k, vk) in self.fields.v.iter_mut().enumerate() {
            crate::par::for_each_chunk(vk, |ci, out| {
                let a0 = ci * crate::par::CHUNK;
                for (j, x) in out.iter_mut().enumerate() {
                    match kind[a0 + j] {
                        FREE => {}
                        SHAFT => *x = if k < 2 { vs[k] } else { 0.0 },
                        FIXED => *x = 0.0,
                        m => {
                            let id = (m - MOVING) as usize;
                            *x = sides[id / 2][id % 2].velocity(k, t);
                        }
                    }
                }
            });
        }
    }

    /// The stable time step now: material limit and advective limit, times the safety factor.
    pub fn stable_dt(&self) -> f64 {
        let adv = self.advective_rate();
        let dt_adv = if adv > 0.0 { 1.0 / adv } else { f64::INFINITY };
        let mut dt = self.scene.time.safety * self.dt_material.min(dt_adv).min(self.dt_cut);
        // resolve a sinusoidal drive: the material and advective limits of a thin, light
        // fluid at a small amplitude can exceed the period
        if let Some(sh) = &self.shaft {
            dt = dt.min(sh.motion.resolving_step(self.scene.time.steps_per_period));
        }
        if let Some(m) = self.scene.time.dt_max {
            dt = dt.min(m);
        }
        dt
    }

    /// The advective limit's rate, max over nodes of sum_k |v_k| / h_k, and over the shaft's
    /// and the walls' prescribed speeds (1/s; the advective step is its inverse).
    fn advective_rate(&self) -> f64 {
        use rayon::prelude::*;
        let (v, h) = (&self.fields.v, &self.grid.h);
        let speed = |a: usize| (0..D).map(|k| v[k][a].abs() / h[k]).sum::<f64>();
        let mut adv: f64 = if self.grid.nnodes < crate::par::PAR_MIN {
            (0..self.grid.nnodes).map(speed).fold(0.0, f64::max)
        } else {
            (0..self.grid.nnodes)
                .into_par_iter()
                .with_min_len(crate::par::CHUNK)
                .map(speed)
                .reduce(|| 0.0, f64::max)
        };
        if let Some(sh) = &self.shaft {
            let vmax = sh.motion.max_speed();
            adv = adv
                .max(vmax * (sh.dir[0].abs() / self.grid.h[0] + sh.dir[1].abs() / self.grid.h[1]));
        }
        for sides in &self.bc.sides {
            for s in sides {
                adv = adv.max(s.max_speed() / self.grid.h_min());
            }
        }
        adv
    }

    /// The stable step of the free nodes next to rigid bodies before the safety factor
    /// (see [`momentum::cut_cell_step`]), for the geometry the next step starts from.
    pub fn cut_cell_dt(&self) -> f64 {
        self.dt_cut
    }

    /// Recomputes [`Sim::cut_cell_dt`] after the fractions or node kinds changed.
    fn refresh_cut_cell_dt(&mut self) {
        let rule = self.rule;
        if rule.edges {
            let shaft = self.shaft.as_ref().map(|s| {
                (
                    walls::Circle {
                        centre: s.centre(self.kin.x),
                        radius: s.radius,
                    },
                    self.reach,
                )
            });
            let housing = self.scene.housing.as_ref().map(|h| walls::Circle {
                centre: h.centre,
                radius: h.radius,
            });
            self.edges.rebuild(
                &self.grid,
                &self.work.kind,
                shaft,
                housing,
                self.scene.solver.cut_cell_min_fraction,
            );
        }
        self.dt_cut = momentum::cut_cell_step(
            &self.grid,
            &self.mats,
            self.rigid,
            self.rule,
            &self.fields,
            &self.work.kind,
            self.implicit.is_none(),
            &mut self.cut_scratch,
            &self.edges,
        );
    }

    /// Whether the viscous stress is integrated implicitly (see `solver.viscous`).
    pub fn viscous_implicit(&self) -> bool {
        self.implicit.is_some()
    }

    /// The material (elastic/viscous) stable step before the safety factor.
    pub fn material_dt(&self) -> f64 {
        self.dt_material
    }

    /// Why a step `dt` is below `time.dt_floor`: the stable limits (with `time.safety`), and
    /// which of them is below the floor; if none is, the caller cut the step short (the rest
    /// of a communication step, or of `time.end`).
    fn floor_message(&self, dt: f64) -> String {
        let floor = self.scene.time.dt_floor;
        let safety = self.scene.time.safety;
        let vmax = (0..self.grid.nnodes)
            .map(|a| {
                (0..D)
                    .map(|k| self.fields.v[k][a].powi(2))
                    .sum::<f64>()
                    .sqrt()
            })
            .fold(0.0, f64::max);
        let adv = self.advective_rate();
        let limits = [
            (
                "the advective limit",
                if adv > 0.0 {
                    safety / adv
                } else {
                    f64::INFINITY
                },
                "velocities up to {vmax} m/s: the run went unstable, or the shaft or a wall \
                 is driven too fast for the grid",
            ),
            (
                "the materials' limit",
                safety * self.dt_material,
                "the stiffest or most viscous material on this grid (an implicit viscosity, \
                 solver.viscous = \"implicit\", lifts the viscous part)",
            ),
            (
                "the cut cells' limit",
                safety * self.dt_cut,
                "a thin sliver of deformable material next to a rigid body \
                 (solver.cut_cell_min_fraction floors the fraction it is scaled by)",
            ),
            // the caps of `stable_dt` that are no stability limits
            (
                "the drive's step",
                self.shaft.as_ref().map_or(f64::INFINITY, |sh| {
                    sh.motion.resolving_step(self.scene.time.steps_per_period)
                }),
                "time.steps_per_period resolves the drive's period this finely",
            ),
            (
                "time.dt_max",
                self.scene.time.dt_max.unwrap_or(f64::INFINITY),
                "the scene caps the step below the floor",
            ),
        ];
        let (name, worst, why) =
            limits
                .iter()
                .copied()
                .fold(limits[0], |a, b| if b.1 < a.1 { b } else { a });
        let why = why.replace("{vmax}", &format!("{vmax:.3e}"));
        let cause = if dt.is_nan() {
            "the step is not a number".to_string()
        } else if worst < floor {
            format!("{name} is below the floor: {why}")
        } else {
            "every stable limit is above the floor: the step was chosen shorter than they \
             allow (the rest of a communication step or of time.end, or the equal sub-steps \
             that reach it)"
                .to_string()
        };
        format!(
            "time step {dt:.3e} s below the floor {floor:.3e} s (time.dt_floor): {cause} (limits \
             times time.safety = {safety}: advective {:.3e} s, materials {:.3e} s, cut cells \
             {:.3e} s; the drive's step {:.3e} s, time.dt_max {:.3e} s)",
            limits[0].1, limits[1].1, limits[2].1, limits[3].1, limits[4].1
        )
    }

    /// Advances by `dt` (the caller chooses it; see [`Sim::stable_dt`]).
    pub fn step_dt(&mut self, dt: f64) -> Result<()> {
        if dt.is_nan() || dt < self.scene.time.dt_floor {
            return Err(Error::Solver {
                time: self.time,
                message: self.floor_message(dt),
            });
        }
        // an explicit step above its stability limit is refused (the advective limit is
        // left to `stable_dt`: it needs a pass over every node)
        let limit = self.dt_material.min(self.dt_cut);
        if dt > limit * (1.0 + 1e-9) {
            return Err(Error::Invalid(format!(
                "Sim::step_dt: time step {dt:.3e} s above the stable limit {limit:.3e} s of the \
                 materials and cut cells (take Sim::stable_dt)"
            )));
        }
        let t0 = self.time;
        let tm = t0 + 0.5 * dt;
        let t1 = t0 + dt;
        let k0 = self.kin;
        let km = self.kinematics(tm);
        let solver = self.scene.solver.clone();

        // 1. momentum without advection
        let t_a = Instant::now();
        let mut sums = self.assemble();
        // velocities live at half steps: the kick spans the two half intervals around t0
        let kick = 0.5 * (self.dt_prev + dt);
        // the energy budget (see step::energy): kinetic energy with this step's masses,
        // the change from the last step's masses (booked to the rigid bodies), and the
        // viscous dissipation of the velocity the explicit forces were assembled from
        let on = self.scene.output.energy_budget;
        let rule = self.rule;
        let mut ek = [0.0; 4];
        let mut ee = [0.0; 4];
        let mut mass_jump = 0.0;
        let mut visc = 0.0;
        if on {
            ek[0] = self.kinetic_energy();
            ee[0] = match self.energy_end {
                Some((k, e)) => {
                    mass_jump = ek[0] - k;
                    e
                }
                None => energy::elastic(&self.grid, &self.mats, rule, &self.fields),
            };
            if self.implicit.is_none() {
                visc = kick * sums.viscous_power;
            }
        }
        // 2. SMAC projection (with implicit viscosity, a few Uzawa passes of viscous
        //    solve and projection: each one starts from the pressure the last one found,
        //    so the viscous velocity and the pressure converge to the coupled step)
        // the pressure equation's coefficients (timed with the projection)
        let t_sc = Instant::now();
        // with the mixture mass the cell densities (the paper's faces); with the
        // deformable mass the nodal masses themselves, which are then far lighter than
        // the mixture next to the shaft (with cell densities the compact correction
        // overshoots there: a 3D slab went unstable in 25 steps)
        if self.rigid.on_free {
            self.poisson
                .set_coefficients(&self.grid, &self.work.rho, &self.work.kind);
        } else {
            self.poisson
                .set_coefficients_from_mass(&self.grid, &self.work.mass, &self.work.kind);
        }
        let set_coeff = t_sc.elapsed().as_secs_f64();
        let mut its = 0;
        let mut res = 0.0;
        let mut null_share: f64 = 0.0;
        let consistent =
            solver.projection.resolve(D) == crate::scene::schema::Projection::Consistent;
        let transport = self.needs_transport();
        let outer = if self.implicit.is_some() {
            solver.viscous_passes as usize
        } else {
            1
        };
        let mut t_b = None;
        // the viscous solves of the Uzawa passes after the first, which run after the
        // projection's clock started: booked to momentum, with the first pass's
        let mut later_passes = 0.0;
        for pass in 0..outer {
            if let Some(mut imp) = self.implicit.take() {
                let t_v = Instant::now();
                let r = self.viscous_pass(&mut imp, pass, tm, km.v, kick, t0);
                if pass > 0 {
                    later_passes += t_v.elapsed().as_secs_f64();
                }
                self.implicit = Some(imp);
                r?;
            } else {
                momentum::predict(&self.work, &mut self.fields.v, kick);
                self.apply_constraints(tm, km.v);
                if on {
                    // the predicted velocity, for the projection's loss
                    for (t, v) in self.work.vtmp.iter_mut().zip(&self.fields.v) {
                        crate::par::for_each_chunk(t, |ci, out| {
                            out.copy_from_slice(&v[ci * crate::par::CHUNK..][..out.len()]);
                        });
                    }
                }
            }
            t_b.get_or_insert_with(Instant::now);
            for sweep in 0..solver.projection_sweeps {
                // the first sweep starts from the last corrections: the last steps' in an
                // explicit step and in an implicit step's first pass, this step's earlier
                // passes' in its later ones (the Uzawa passes' corrections shrink, alike)
                let (from, n_guess) = if sweep > 0 {
                    (&self.dp_history, 0)
                } else if pass == 0 {
                    (&self.dp_history, self.dp_history.len())
                } else {
                    (&self.dp_passes, pass.min(self.dp_passes.len()))
                };
                let mut guess = [&[][..]; projection::MAX_GUESSES];
                for (g, d) in guess.iter_mut().zip(&from[..n_guess]) {
                    *g = d;
                }
                if transport && !consistent {
                    // face velocities of the velocity this sweep projects; its compact
                    // correction is added below, so the last sweep's fluxes have the
                    // divergence of its Poisson residual
                    interface::face_courant(&self.grid, &self.fields.v, 1.0, &mut self.iwork.cour);
                }
                let st = projection::project(
                    &self.grid,
                    &mut self.poisson,
                    &self.work,
                    &mut self.fields.v,
                    &mut self.fields.p,
                    &mut self.dp,
                    &mut self.rhs,
                    kick,
                    solver.poisson_tolerance,
                    solver.poisson_max_iterations,
                    consistent,
                    &guess[..n_guess],
                );
                if sweep == 0 {
                    // the first pass's correction starts the later passes' list too
                    if pass == 0 {
                        push_newest(&mut self.dp_history, &self.dp);
                    }
                    if outer > 1 {
                        push_newest(&mut self.dp_passes, &self.dp);
                    }
                }
                its += st.iterations;
                res = st.relative_residual;
                null_share = null_share.max(st.null_share);
                // a solve that stopped above its tolerance (the iteration cap, or a CG
                // breakdown p.Ap <= 0 before convergence) is counted, not passed over; far
                // above it, the step cannot be trusted
                if res > solver.poisson_tolerance || res.is_nan() {
                    self.stats.poisson_unconverged += 1;
                    self.stats.poisson_residual_worst = self.stats.poisson_residual_worst.max(res);
                    if !res.is_finite() {
                        self.stats.poisson_residual_worst = f64::INFINITY;
                    }
                    if res.is_nan() || res > solver.poisson_fail_residual {
                        return Err(Error::Solver {
                            time: t0,
                            message: format!(
                                "the pressure solve ended at relative residual {res:.3e} after {} \
                                 iterations, above solver.poisson_fail_residual = {:.1e} (iteration \
                                 cap solver.poisson_max_iterations = {} or a CG breakdown): the \
                                 velocity is far from divergence-free",
                                st.iterations,
                                solver.poisson_fail_residual,
                                solver.poisson_max_iterations
                            ),
                        });
                    }
                }
                if transport && !consistent {
                    projection::add_correction_flux(
                        &self.grid,
                        &self.poisson,
                        &self.dp,
                        kick,
                        &mut self.iwork.cour,
                    );
                }
            }
            if let Some(imp) = self.implicit.as_ref() {
                imp.correct_pressure(&self.grid, &mut self.fields.p);
                self.stats.viscous_passes_max = self.stats.viscous_passes_max.max(pass as u32 + 1);
                self.stats.viscous_passes += 1;
                if pass > 0
                    && imp.converged(&self.fields.p, self.scene.solver.viscous_pass_tolerance)
                {
                    break;
                }
                if pass + 1 == outer && outer > 1 {
                    // counted and warned about: the step's velocity and pressure are not
                    // yet the coupled step's
                    self.stats.viscous_passes_unconverged += 1;
                }
            }
        }
        let t_b = t_b.unwrap_or_else(Instant::now);
        let mut proj_loss = 0.0;
        if on {
            ek[1] = self.kinetic_energy();
            if self.implicit.is_none() {
                proj_loss = energy::kinetic_of_change(
                    &self.work.mass,
                    &self.work.kind,
                    &self.fields.v,
                    &self.work.vtmp,
                );
            } else {
                visc = dt
                    * energy::viscous_power(
                        &self.grid,
                        &self.mats,
                        rule,
                        &self.fields,
                        &self.edges,
                    );
            }
        }
        if let Some(imp) = self.implicit.as_mut() {
            let f = imp.shaft_force(&self.grid, &self.work.kind, &self.fields.v, &self.edges);
            for k in 0..D {
                sums.force[k] += f[k];
            }
        }
        self.stats.null_share_max = self.stats.null_share_max.max(null_share);
        if transport && consistent {
            // the consistent projection makes the nodal Q1 velocity divergence-free, but
            // for the part of the divergence along its spurious modes (moving walls meeting
            // fixed ones inject it): where that is above the solver's tolerance, the face
            // fluxes take the compact correction of what is left, as the compact
            // projection's do
            interface::face_courant(&self.grid, &self.fields.v, 1.0, &mut self.iwork.cour);
            if null_share > solver.poisson_tolerance {
                projection::divergence(&self.grid, &self.fields.v, &mut self.rhs);
                for r in self.rhs.iter_mut() {
                    *r = -*r / kick;
                }
                let st = self.poisson.solve_with(
                    &mut self.rhs,
                    &mut self.flux_dp,
                    solver.poisson_tolerance,
                    solver.poisson_max_iterations,
                    None,
                    &[],
                );
                its += st.iterations;
                // counted like the projection's own solves
                if st.relative_residual > solver.poisson_tolerance || st.relative_residual.is_nan()
                {
                    self.stats.poisson_unconverged += 1;
                    self.stats.poisson_residual_worst =
                        self.stats.poisson_residual_worst.max(st.relative_residual);
                }
                projection::add_correction_flux(
                    &self.grid,
                    &self.poisson,
                    &self.flux_dp,
                    kick,
                    &mut self.iwork.cour,
                );
            }
        }
        projection::divergence(&self.grid, &self.fields.v, &mut self.rhs);
        let (div_max, div_rms) =
            projection::divergence_norms(&self.grid, &self.rhs, self.poisson.active());
        let t_c = Instant::now();

        // reaction force at t0: deviatoric + pressure on shaft nodes, less the inertia of
        // bush material lumped on shaft nodes, plus that of shaft material lumped on free
        // nodes (with the mixture mass)
        if let Some(sh) = &self.shaft {
            let centre = sh.centre(k0.x);
            let pf = shaft::pressure_force(
                &self.grid,
                centre,
                self.reach,
                &self.fields.p,
                &self.work.kind,
            );
            for k in 0..D {
                let acc = if k < 2 { k0.a[k] } else { 0.0 };
                self.raw_force[k] =
                    sums.force[k] + pf[k] - (sums.bush_mass - sums.shaft_mass_on_free) * acc;
            }
        }
        let t_d = Instant::now();

        // 3. B source with the new velocity (with a reference map B is carried as
        //    without one, and after the shaft's move the map sets B in the cells that
        //    hold enough rubber; beside a fluid, only in those whose nodes are all the
        //    rubber's own)
        let mapped = self.fields.map_u.is_some();
        let (mut bad_det, e_source) = momentum::update_b(
            &self.grid,
            &self.mats,
            self.rule,
            &mut self.fields,
            dt,
            &self.edges,
            on,
        );
        if on {
            ee[1] = e_source;
        }
        let t_e = Instant::now();

        // 4. per-material transport (fractions and B) with the projected velocity of the
        //    step and the rigid geometry at its start, then the velocity itself
        let scheme = solver.scheme;
        let mut trep = interface::TransportReport::default();
        // the transport's last sweep keeps the traces of B that the budget sums
        self.iwork.keep_traces = on;
        let mut traces_kept = false;
        if self.needs_transport() {
            let (rep, bad) = self.transport_materials(dt, k0.x, scheme);
            // (a B whose det was not positive was changed after the sweep)
            traces_kept = on && rep.det_failed == 0;
            trep = rep;
            bad_det += bad;
        }
        if mapped {
            let courant = self.advect_reference_map(dt, t1, scheme);
            trep.max_courant = trep.max_courant.max(courant);
        }
        self.stats.b_det_nonpositive += bad_det;
        if bad_det > 0 {
            return Err(Error::Solver {
                time: t0,
                message: format!(
                    "{bad_det} Gauss-point B tensors of cells holding an elastic material lost \
                     their positive determinant (no deformation has det B <= 0): the elastic \
                     step is unstable or the deformation beyond what the grid resolves; \
                     reduce time.safety or refine the grid"
                ),
            });
        }
        if on {
            ee[2] = if traces_kept {
                energy::elastic_from_traces(
                    &self.grid,
                    &self.mats,
                    rule,
                    &self.fields,
                    &self.iwork.traces,
                )
            } else {
                energy::elastic_keeping_traces(
                    &self.grid,
                    &self.mats,
                    rule,
                    &self.fields,
                    &mut self.iwork.traces,
                )
            };
        }
        let t_f = Instant::now();
        advection::advect_velocity(
            solver.velocity_scheme,
            &self.grid,
            &self.work.kind,
            &mut self.fields.v,
            &mut self.work.vtmp,
            dt,
        );
        if on {
            ek[2] = self.kinetic_energy();
        }
        let t_g = Instant::now();

        // 5. shaft to t1, and the deformable materials fill what it leaves
        self.time = t1;
        self.kin = self.kinematics(t1);
        let x1 = self.kin.x;
        self.place_shaft(x1, false);
        self.apply_constraints(tm, km.v);
        let mut rrep = interface::ReconcileReport::default();
        if !self.fields.phi.is_empty() {
            let rigid = self.rigid_fraction();
            rrep = interface::reconcile(
                &self.grid,
                &mut self.fields.phi,
                rigid.then_some(&self.iwork.vol[..]),
                solver.reconcile_passes,
                &mut self.work.qtmp,
                &mut self.iwork.cour,
            );
        }
        // the elastic energy after the shaft's move: B is the transport's, whose traces
        // ee[2] kept or took anew, and only the fractions moved since
        let e_moved = on.then(|| {
            energy::elastic_from_traces(
                &self.grid,
                &self.mats,
                rule,
                &self.fields,
                &self.iwork.traces,
            )
        });
        let mut t_map = 0.0;
        if mapped {
            // B of t1 from the map in the cells that hold enough rubber (beside a fluid:
            // the rubber's own cells), with the fractions of t1; the budget books what that
            // changes as transport
            let t_s = Instant::now();
            // the roles the map was advected and continued with (a node fitted then is not
            // read now, whatever the shaft's move did to its cells; each cell's own purity
            // is tested with the fractions of t1)
            let roles = (!self.fields.phi.is_empty()).then_some(&self.work.map_roles[..]);
            let folds = reference_map::set_b(
                &self.grid,
                &self.mats,
                &mut self.fields,
                roles,
                solver.map_min_fraction,
            );
            self.stats.map_folds += folds;
            if let Some(before) = e_moved {
                let after = energy::elastic(&self.grid, &self.mats, rule, &self.fields);
                ee[2] += after - before;
                ee[3] = after;
            }
            t_map = t_s.elapsed().as_secs_f64();
        }
        self.refresh_cut_cell_dt();
        if on {
            ek[3] = self.kinetic_energy();
            // (with a map, ee[3] was measured after B from the map, above)
            if !mapped {
                ee[3] = e_moved.expect("measured where the budget runs");
            }
            // the shaft's displacement over the step, by the velocity at t0 where the
            // reaction force is, as the fit pairs them (the left-point x1 - x0 would add
            // -K dt / 2 to the work's C: at 0.1 mm and 64 cells -2310 N s/m, against a
            // fitted C of 1427)
            let dx = [k0.v[0] * dt, k0.v[1] * dt];
            self.book_energy(ek, ee, mass_jump, visc, proj_loss, dx, dt);
        } else {
            self.energy = EnergyBudget::default();
            self.energy_end = None;
        }
        let t_h = Instant::now();

        self.dt_prev = dt;
        self.last = StepReport {
            dt,
            poisson_iterations: its,
            poisson_residual: res,
            div_max,
            div_rms,
        };
        let s = &mut self.stats;
        s.steps += 1;
        s.dt_min = s.dt_min.min(dt);
        s.dt_max = s.dt_max.max(dt);
        s.poisson_iterations += its as u64;
        s.poisson_iterations_max = s.poisson_iterations_max.max(its);
        s.div_max = s.div_max.max(div_max);
        s.div_rms_mean += div_rms * dt;
        let ph = &mut s.phases;
        ph.momentum += (t_b - t_a).as_secs_f64() - set_coeff + later_passes;
        ph.projection += (t_c - t_b).as_secs_f64() + set_coeff - later_passes;
        ph.shaft += (t_d - t_c).as_secs_f64() + (t_h - t_g).as_secs_f64() - t_map;
        ph.b_source += (t_e - t_d).as_secs_f64() + t_map;
        ph.interface += (t_f - t_e).as_secs_f64();
        ph.advection += (t_g - t_f).as_secs_f64();
        s.b_fallbacks += trep.b_fallbacks;
        s.b_kept += trep.b_kept;
        s.max_courant = s.max_courant.max(trep.max_courant);
        s.clip_volume += trep.clip_volume * self.grid.vol;
        s.reconcile_passes_max = s.reconcile_passes_max.max(rrep.passes);
        s.reconcile_residual_max = s.reconcile_residual_max.max(rrep.residual);
        for m in 0..2 {
            s.fill_defect[m] += rrep.defect[m] * self.grid.vol;
        }
        s.fill_moved += rrep.moved * self.grid.vol;

        if s.steps.is_multiple_of(64) && !self.fields.all_finite() {
            return Err(Error::Solver {
                time: self.time,
                message: "non-finite velocity, pressure or B".into(),
            });
        }
        Ok(())
    }

    /// The run's energy report from its sums (None when the budget was not measured or
    /// the scene has moving walls).
    fn energy_report(&self, sums: [EnergyBudget; 2]) -> Option<EnergyReport> {
        let walls = self.work.base_kind.iter().any(|&k| k >= MOVING);
        if !self.scene.output.energy_budget || walls {
            return None;
        }
        let s = self.force_scale;
        let (k, e) = self.energy_end.unwrap_or((0.0, 0.0));
        Some(EnergyReport {
            run: sums[0].scaled(s),
            window: sums[1].scaled(s),
            kinetic: k * s,
            elastic: e * s,
        })
    }

    /// Kinetic energy of the free nodes now, with the masses of the last assembly.
    fn kinetic_energy(&self) -> f64 {
        energy::kinetic(&self.work.mass, &self.work.kind, &self.fields.v)
    }

    /// Books a step's energy budget from the energies measured between its phases
    /// (`ek`: kinetic at the start, after the projection, the velocity transport and the
    /// shaft's move; `ee`: elastic at the start, after the B source, the transport and the
    /// shaft's move), the projection's loss, and the step's shaft displacement `dx`.
    #[allow(clippy::too_many_arguments)]
    fn book_energy(
        &mut self,
        ek: [f64; 4],
        ee: [f64; 4],
        mass_jump: f64,
        visc: f64,
        proj_loss: f64,
        dx: [f64; 2],
        dt: f64,
    ) {
        let work = if self.shaft.is_some() {
            -(self.raw_force[0] * dx[0] + self.raw_force[1] * dx[1])
        } else {
            0.0
        };
        let numerical = energy::NumericalLoss {
            momentum: work - visc - (ek[1] - ek[0]) - (ee[1] - ee[0]) - proj_loss,
            projection: proj_loss,
            transport: -(ee[2] - ee[1]),
            advection: -(ek[2] - ek[1]),
            rigid: -((ek[3] - ek[2]) + (ee[3] - ee[2]) + mass_jump),
        };
        self.energy = EnergyBudget {
            work,
            viscous: visc,
            kinetic_change: ek[3] - ek[0] + mass_jump,
            elastic_change: ee[3] - ee[0],
            numerical,
            vv_dt: (dx[0] * dx[0] + dx[1] * dx[1]) / dt,
        };
        self.energy_end = Some((ek[3], ee[3]));
    }

    /// One Uzawa pass's viscous solve of a step with implicit viscosity (the first pass
    /// also keeps the step's start and sets the constrained nodes at `tm` with shaft
    /// velocity `vm`), leaving the new velocity for the projection and its divergence in
    /// `imp.div`.
    fn viscous_pass(
        &mut self,
        imp: &mut viscous::Implicit<D>,
        pass: usize,
        tm: f64,
        vm: [f64; 2],
        kick: f64,
        t0: f64,
    ) -> Result<()> {
        if pass == 0 {
            imp.begin_step(&self.fields.v, &self.fields.p);
            self.apply_constraints(tm, vm);
            momentum::cell_viscosity(&self.grid, &self.mats, self.rule, &self.fields, &mut imp.mu);
        } else {
            // the other forces with the pressure of the last pass
            imp.next_pass(&self.fields.p, &mut self.dp);
            projection::add_pressure_force(&self.grid, &self.dp, &mut self.work.f);
        }
        let rep = imp.solve(
            &self.grid,
            &self.work.mass,
            &self.work.kind,
            &self.work.f,
            &mut self.fields.v,
            kick,
            VISCOUS_TOLERANCE,
            VISCOUS_MAX_ITERATIONS,
            &self.edges,
        );
        self.stats.viscous_iterations += u64::from(rep.iterations);
        self.stats.viscous_iterations_max = self.stats.viscous_iterations_max.max(rep.iterations);
        if rep.relative_residual.is_nan() || rep.relative_residual > VISCOUS_FAIL_RESIDUAL {
            return Err(Error::Solver {
                time: t0,
                message: format!(
                    "the implicit viscous solve ended at relative residual {:.3e} after \
                     {} iterations (solver.viscous = \"implicit\"); set solver.viscous \
                     = \"explicit\"",
                    rep.relative_residual, rep.iterations
                ),
            });
        }
        imp.div.resize(self.grid.ncells, 0.0);
        projection::divergence(&self.grid, &self.fields.v, &mut imp.div);
        Ok(())
    }

    /// Whether any material quantity is transported: B of an elastic material, or the
    /// fractions of two deformable materials.
    fn needs_transport(&self) -> bool {
        !self.fields.b.is_empty() || !self.fields.phi.is_empty()
    }

    /// Rigid fraction (shaft + housing) of every cell into `iwork.vol`; false without
    /// rigid bodies (then `iwork.vol` is untouched).
    fn rigid_fraction(&mut self) -> bool {
        let (sh, ho) = (&self.fields.phi_shaft, &self.fields.phi_housing);
        if sh.is_none() && ho.is_none() {
            return false;
        }
        let v = &mut self.iwork.vol;
        v.resize(self.grid.ncells, 0.0);
        for c in 0..self.grid.ncells {
            v[c] = sh.as_ref().map_or(0.0, |p| p[c]) + ho.as_ref().map_or(0.0, |p| p[c]);
        }
        true
    }

    /// Moves the deformable fractions and B by the current (projected) velocity over dt,
    /// with the rigid bodies where they are at displacement `x0`.
    fn transport_materials(
        &mut self,
        dt: f64,
        x0: [f64; 2],
        scheme: crate::scene::schema::Scheme,
    ) -> (interface::TransportReport, u64) {
        // face velocities of the projection (see step 2), as Courant numbers over dt
        for c in self.iwork.cour.iter_mut() {
            for x in c.iter_mut() {
                *x *= dt;
            }
        }
        let has_rigid = self.rigid_fraction();
        let rigid = interface::RigidShapes {
            shaft: self.shaft.as_ref().map(|s| (s.centre(x0), s.radius)),
            housing: self.scene.housing.as_ref().map(|h| (h.centre, h.radius)),
        };
        let rf = std::mem::take(&mut self.iwork.vol);
        // one deformable material: its fraction is what the rigid bodies leave
        let mut single = std::mem::take(&mut self.work.qtmp);
        // at most two deformable materials (one fraction each) and a B for each elastic
        // one, in arrays rather than lists: a step allocates nothing
        let nphi = self.fields.phi.len();
        assert!(nphi <= 2, "at most two deformable materials");
        let mut al: [&mut [f64]; 2] = [&mut [], &mut []];
        let nm = if nphi == 0 {
            single.resize(self.grid.ncells, 0.0);
            for c in 0..self.grid.ncells {
                single[c] = if has_rigid { 1.0 - rf[c] } else { 1.0 };
            }
            al[0] = &mut single[..];
            1
        } else {
            for (slot, v) in al.iter_mut().zip(self.fields.phi.iter_mut()) {
                *slot = &mut v[..];
            }
            nphi
        };
        let mut carried: [interface::Carried; 2] = std::array::from_fn(|_| interface::Carried {
            material: 0,
            b: &mut [],
        });
        let mut ncar = 0;
        let mut bs = self.fields.b.iter_mut();
        for (m, mat) in self.mats.iter().enumerate() {
            if mat.is_elastic() {
                assert!(ncar < 2, "at most two elastic materials");
                carried[ncar] = interface::Carried {
                    material: m,
                    b: &mut bs.next().expect("one B per elastic material")[..],
                };
                ncar += 1;
            }
        }
        let tr = interface::Transport {
            grid: &self.grid,
            scheme,
            rigid_frac: has_rigid.then_some(&rf[..]),
            rigid,
            reverse: self.stats.steps % 2 == 1,
            normalise: true,
        };
        let rep = tr.run(&mut al[..nm], &mut carried[..ncar], &mut self.iwork);
        // B has det 1 (the transport's last sweep scaled it) but where its det was not
        // positive: a cell without the material carries nothing, and such a B there is
        // reset to I; in a cell that holds the material it is counted. (The check reads
        // the scaled B elsewhere: a B whose det is at round-off of |B|^3 might now read
        // as not positive after scaling where the pass before the scaling found it
        // positive; only in a step where another Gauss point failed.)
        let bad = std::sync::atomic::AtomicU64::new(0);
        if rep.det_failed > 0 {
            let mut bs = std::mem::take(&mut self.fields.b);
            let elastic = self.mats.iter().enumerate().filter(|(_, x)| x.is_elastic());
            let (fields, ndef) = (&self.fields, self.mats.len());
            for ((m, _), b) in elastic.zip(bs.iter_mut()) {
                let per = Grid::<D>::GPS * Grid::<D>::SYM;
                crate::par::for_each_item_block(b, per, |c0, block| {
                    let mut n = 0;
                    for (j, cell) in block.chunks_mut(per).enumerate() {
                        let holds =
                            momentum::fractions(fields, ndef, c0 + j).def[m] > interface::EMPTY;
                        for blk in cell.chunks_mut(Grid::<D>::SYM) {
                            if !crate::material::has_positive_det::<D>(blk) {
                                if holds {
                                    n += 1;
                                } else {
                                    crate::material::set_identity::<D>(blk);
                                }
                            }
                        }
                    }
                    bad.fetch_add(n, std::sync::atomic::Ordering::Relaxed);
                });
            }
            self.fields.b = bs;
        }
        let bad = bad.into_inner();
        self.work.qtmp = single;
        self.iwork.vol = rf;
        (rep, bad)
    }

    /// The force of the bush on the shaft at the start of the last step, in N, scaled to
    /// `axial_length` (x, y).
    pub fn force(&self) -> [f64; 2] {
        [
            self.raw_force[0] * self.force_scale,
            self.raw_force[1] * self.force_scale,
        ]
    }

    /// Assembles the nodal internal forces of the current state (deviatoric and pressure)
    /// without stepping; returns them per axis (diagnostics and tests).
    pub fn internal_forces(&mut self) -> [Vec<f64>; D] {
        self.assemble();
        self.work.f.clone()
    }

    /// Lumped mass, mixture density and nodal forces of the current state, into the scratch.
    fn assemble(&mut self) -> momentum::ShaftSums<D> {
        momentum::assemble(
            &self.grid,
            &self.mats,
            self.rigid,
            self.rule,
            &self.fields,
            &mut self.work,
            self.implicit.is_none(),
            &self.edges,
        )
    }

    /// Volume (area x thickness) of each deformable material (m^3 per metre in 2D).
    pub fn material_volumes(&self) -> Vec<f64> {
        let mut out = vec![0.0; self.mats.len()];
        for c in 0..self.grid.ncells {
            let fr = momentum::fractions(&self.fields, self.mats.len(), c);
            for (m, o) in out.iter_mut().enumerate() {
                *o += fr.def[m] * self.grid.vol;
            }
        }
        out
    }

    /// Sets the nodal velocity from a function of position (free nodes only).
    pub fn set_velocity(&mut self, f: impl Fn([f64; D]) -> [f64; D]) {
        self.energy_end = None;
        for a in 0..self.grid.nnodes {
            if self.work.kind[a] == FREE {
                let v = f(self.grid.node_pos(self.grid.node_ijk(a)));
                for k in 0..D {
                    self.fields.v[k][a] = v[k];
                }
            }
        }
    }

    /// The largest trace of B of elastic material `m` (its index among the elastic
    /// materials) over every Gauss point of the cells that hold any of it, round-off
    /// traces included.
    pub fn max_b_trace(&self, m: usize) -> f64 {
        let (ng, ns) = (Grid::<D>::GPS, Grid::<D>::SYM);
        let Some(mi) = self
            .mats
            .iter()
            .enumerate()
            .filter(|(_, x)| x.is_elastic())
            .nth(m)
        else {
            return 0.0;
        };
        let mut worst: f64 = 0.0;
        for c in 0..self.grid.ncells {
            if momentum::fractions(&self.fields, self.mats.len(), c).def[mi.0] <= 0.0 {
                continue;
            }
            for g in 0..ng {
                let b = &self.fields.b[m][(c * ng + g) * ns..(c * ng + g + 1) * ns];
                worst = worst.max(b[..D].iter().sum());
            }
        }
        worst
    }

    /// Sets B of elastic material `m` (index among elastic materials) at every Gauss point
    /// from a function of position returning the symmetric components.
    pub fn set_b(&mut self, m: usize, f: impl Fn([f64; D]) -> Vec<f64>) {
        self.energy_end = None;
        let ng = Grid::<D>::GPS;
        let ns = Grid::<D>::SYM;
        for c in 0..self.grid.ncells {
            let xc = self.grid.cell_centre(self.grid.cell_ijk(c));
            for g in 0..ng {
                let x: [f64; D] = std::array::from_fn(|k| xc[k] + self.grid.gp_off[g][k]);
                let b = f(x);
                let off = (c * ng + g) * ns;
                self.fields.b[m][off..off + ns].copy_from_slice(&b[..ns]);
            }
        }
    }

    /// Sets the clock (for starting from an exact state at t0).
    pub fn set_time(&mut self, t: f64) {
        self.time = t;
        self.kin = self.kinematics(t);
    }

    /// Bytes of state per cell and of everything (state + scratch) per cell.
    pub fn bytes_per_cell(&self) -> (f64, f64) {
        let state: usize = self
            .fields
            .inventory(&self.mats)
            .iter()
            .map(|(_, b)| b)
            .sum();
        // dp, its history and the Uzawa passes', flux_dp, rhs, and the transport's scratch
        let history: usize = self
            .dp_history
            .iter()
            .chain(&self.dp_passes)
            .map(Vec::len)
            .sum();
        let solver = 8 * (self.dp.len() + history + self.flux_dp.len() + self.rhs.len())
            + self.iwork.bytes();
        let all = state + self.work.bytes() + self.poisson.bytes() + solver;
        let n = self.grid.ncells as f64;
        (state as f64 / n, all as f64 / n)
    }

    /// The bytes per cell of [`Sim::bytes_per_cell`] that every step uses whatever the
    /// thread count: less the scratch that only the parallel force assembly allocates
    /// (`eulerbush bench` takes its bandwidth floor from this, so that the floor of one
    /// scene does not depend on the threads).
    pub fn floor_bytes_per_cell(&self) -> f64 {
        self.bytes_per_cell().1 - self.work.parallel_bytes() as f64 / self.grid.ncells as f64
    }

    /// Runs to the scene's end time, calling `progress(t, t_end)` now and then.
    pub fn run(&mut self, progress: &mut dyn FnMut(f64, f64)) -> Result<Outputs> {
        self.run_observed(progress, None)
    }

    /// [`Sim::run`], handing a [`Frame`](crate::output::frame::Frame) of the state to
    /// `observer` at the start and after every step it wants.
    pub fn run_observed(
        &mut self,
        progress: &mut dyn FnMut(f64, f64),
        mut observer: Option<&mut dyn crate::output::frame::Observer>,
    ) -> Result<Outputs> {
        let t_end = self.scene.end_time();
        let start = RunStart {
            volumes: self.material_volumes(),
            regions: self.region_counts(),
            wall: Instant::now(),
        };
        let freq = self.scene.drive.as_ref().map(|d| d.frequency);
        let period = freq.map(|f| 1.0 / f);
        let skip = self.scene.drive.as_ref().map_or(1, |d| d.skip_periods);
        let fit_start = period.map_or(f64::INFINITY, |p| p * f64::from(skip));
        // one fit per whole period of the fit window, to tell a periodic state from a
        // transient
        let whole = period.map_or(0, |p| ((t_end / p) * (1.0 + 1e-9)).floor() as usize);
        let mut per_period_sums = vec![FitSums::default(); whole.saturating_sub(skip as usize)];
        let per_period = self.scene.output.history_per_period as f64;
        let sample_dt = match period {
            Some(p) => p / per_period,
            None => t_end / (4.0 * per_period),
        };
        let mut next_sample = 0.0;
        // one sample per sample_dt from t = 0 (and one at the start): sized once
        let mut history = Vec::with_capacity((t_end / sample_dt).ceil() as usize + 2);
        let mut fit = FitSums::default();
        let mut energy_run = EnergyBudget::default();
        let mut energy_window = EnergyBudget::default();
        let dir = self.shaft.as_ref().map_or([1.0, 0.0], |s| s.dir);
        let eps = 1e-12 * t_end.max(1e-30);
        let mut last_progress = Instant::now();
        if let Some(o) = observer.as_deref_mut() {
            if o.wants(self.time, self.stats.steps) {
                o.observe(self.frame())?;
            }
        }
        while self.time < t_end - eps {
            let dt = substep(self.stable_dt(), t_end - self.time);
            let k0 = self.kin;
            let t0 = self.time;
            if let Err(e) = self.step_dt(dt) {
                let partial = self.outputs(
                    &fit,
                    &per_period_sums,
                    skip,
                    history,
                    &start,
                    [energy_run, energy_window],
                );
                return Err(Error::RunFailed {
                    error: Box::new(e),
                    partial: crate::error::Partial(Box::new(partial)),
                });
            }
            let f = self.force();
            let fd = f[0] * dir[0] + f[1] * dir[1];
            if self.scene.output.energy_budget {
                energy_run.add(&self.energy);
                if t0 >= fit_start - eps {
                    energy_window.add(&self.energy);
                }
            }
            if t0 >= fit_start - eps {
                let xd = k0.x[0] * dir[0] + k0.x[1] * dir[1];
                let vd = k0.v[0] * dir[0] + k0.v[1] * dir[1];
                fit.add(xd, vd, fd, dt);
                if let Some(p) = period {
                    let k = ((t0 + eps) / p).floor() as usize;
                    if let Some(ps) = per_period_sums.get_mut(k.wrapping_sub(skip as usize)) {
                        ps.add(xd, vd, fd, dt);
                    }
                }
            }
            if t0 >= next_sample - eps {
                history.push(Sample {
                    t: t0,
                    x: k0.x,
                    v: k0.v,
                    f,
                });
                while next_sample <= t0 + eps {
                    next_sample += sample_dt;
                }
            }
            if let Some(o) = observer.as_deref_mut() {
                if o.wants(self.time, self.stats.steps) {
                    o.observe(self.frame())?;
                }
            }
            if last_progress.elapsed().as_secs_f64() > 0.2 {
                progress(self.time, t_end);
                last_progress = Instant::now();
            }
        }
        progress(self.time, t_end);
        let out = self.outputs(
            &fit,
            &per_period_sums,
            skip,
            history,
            &start,
            [energy_run, energy_window],
        );
        if !self.fields.all_finite() {
            return Err(Error::RunFailed {
                error: Box::new(Error::Solver {
                    time: self.time,
                    message: "non-finite velocity, pressure or B".into(),
                }),
                partial: crate::error::Partial(Box::new(out)),
            });
        }
        Ok(out)
    }

    /// Each material's number of face-connected regions now.
    fn region_counts(&self) -> Vec<usize> {
        let fr = self.frame();
        self.mats.iter().map(|m| fr.regions(&m.name)).collect()
    }

    /// The outputs of a run from its sums and samples so far.
    fn outputs(
        &self,
        fit: &FitSums,
        per_period_sums: &[FitSums],
        skip: u32,
        history: Vec<Sample>,
        start: &RunStart,
        energy: [EnergyBudget; 2],
    ) -> Outputs {
        let wall = start.wall.elapsed().as_secs_f64();
        let steps = self.stats.steps;
        let (state_b, all_b) = self.bytes_per_cell();
        Outputs {
            fit: fit.solve(),
            period_fits: per_period_sums
                .iter()
                .enumerate()
                .filter_map(|(i, ps)| ps.solve().map(|f| (i as u32 + skip + 1, f)))
                .collect(),
            history,
            wall_s: wall,
            steps,
            cells: crate::scene::validate::resolve_grid(&self.scene.name, D, &self.scene.grid)
                .map(|g| g.cells_longest())
                .unwrap_or(0),
            ncells: self.grid.ncells,
            dt_mean: self.time / steps.max(1) as f64,
            ns_per_cell_step: wall * 1e9 / (steps.max(1) as f64 * self.grid.ncells as f64),
            bytes_per_cell: all_b,
            state_bytes_per_cell: state_b,
            fields: self
                .fields
                .inventory(&self.mats)
                .into_iter()
                .map(|(n, _)| n)
                .collect(),
            stats: self.stats,
            material_dt: self.dt_material,
            volumes: self.material_volumes(),
            volumes_initial: start.volumes.clone(),
            regions: self.region_counts(),
            regions_initial: start.regions.clone(),
            material_names: self.mats.iter().map(|m| m.name.clone()).collect(),
            multigrid_levels: self.poisson.depth(),
            viscous_implicit: self.implicit.is_some(),
            energy: self.energy_report(energy),
            failure: None,
        }
    }
}

/// Relative residual to which the implicit viscous system is solved. Tighter than the
/// Uzawa passes need: on `annulus-fluid` at 48 cells, with the passes warm-started, 1e-8
/// gives K and C to nine digits of 1e-10's in 575 CG iterations a step against 782
/// (1e-6: K to 5e-6, 379; from the step's start velocity with 1e-10: 914).
const VISCOUS_TOLERANCE: f64 = 1e-8;

/// Puts `v` at the front of a list of corrections kept newest first: the oldest entry's
/// storage takes it (nothing for an empty list).
fn push_newest(ring: &mut [Vec<f64>], v: &[f64]) {
    if !ring.is_empty() {
        ring.rotate_right(1);
        ring[0].copy_from_slice(v);
    }
}
/// Iteration cap of the implicit viscous solve.
const VISCOUS_MAX_ITERATIONS: u32 = 2000;
/// Above this final residual the implicit viscous step fails.
const VISCOUS_FAIL_RESIDUAL: f64 = 1e-6;

/// What a run records at its start for its outputs.
struct RunStart {
    volumes: Vec<f64>,
    regions: Vec<usize>,
    wall: Instant,
}

/// The state of a [`Sim`] in plain vectors (for FMU state serialization): everything
/// that changes as it runs. Static data (mesh, housing, materials) comes from the scene.
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Snapshot {
    /// Dimension.
    pub dim: u32,
    /// Cells and nodes, to check against the target.
    pub ncells: u64,
    /// Nodes.
    pub nnodes: u64,
    /// Time.
    pub time: f64,
    /// Shaft kinematics at `time`.
    pub kin: Kinematics,
    /// Shaft motion law.
    pub motion: Option<Motion>,
    /// Last raw force.
    pub raw_force: Vec<f64>,
    /// Previous time step.
    pub dt_prev: f64,
    /// Last step report.
    pub last: StepReport,
    /// Run statistics.
    pub stats: RunStats,
    /// Nodal velocity per axis.
    pub v: Vec<Vec<f64>>,
    /// Pressure.
    pub p: Vec<f64>,
    /// The last steps' pressure corrections, the newest first (the next solve's
    /// starting guesses).
    pub dp_history: Vec<Vec<f64>>,
    /// B per elastic material.
    pub b: Vec<Vec<f64>>,
    /// Deformable fractions (two or more deformable materials).
    pub phi: Vec<Vec<f64>>,
    /// Shaft fraction.
    pub phi_shaft: Option<Vec<f64>>,
    /// The reference map's displacement per axis (`solver.strain = "reference-map"` only).
    pub map_u: Option<Vec<Vec<f64>>>,
    /// Node kinds.
    pub kind: Vec<u8>,
}

impl<const D: usize> Sim<D> {
    /// Copies the changing state out.
    pub fn snapshot(&self) -> Snapshot {
        let mut s = Snapshot::default();
        self.snapshot_into(&mut s);
        s
    }

    /// [`Sim::snapshot`] into `s`, reusing its arrays: a snapshot taken into the same one
    /// every communication step (the FMU's rollback copy) allocates nothing after the
    /// first.
    pub fn snapshot_into(&self, s: &mut Snapshot) {
        // every field named, so that a field added to Snapshot cannot be left stale here
        let Snapshot {
            dim,
            ncells,
            nnodes,
            time,
            kin,
            motion,
            raw_force,
            dt_prev,
            last,
            stats,
            v,
            p,
            dp_history,
            b,
            phi,
            phi_shaft,
            map_u,
            kind,
        } = s;
        *dim = D as u32;
        *ncells = self.grid.ncells as u64;
        *nnodes = self.grid.nnodes as u64;
        *time = self.time;
        *kin = self.kin;
        *motion = self.shaft.as_ref().map(|sh| sh.motion.clone());
        raw_force.clear();
        raw_force.extend_from_slice(&self.raw_force);
        *dt_prev = self.dt_prev;
        *last = self.last;
        *stats = self.stats;
        v.resize_with(D, Vec::new);
        for (d, src) in v.iter_mut().zip(&self.fields.v) {
            d.clone_from(src);
        }
        p.clone_from(&self.fields.p);
        dp_history.clone_from(&self.dp_history);
        b.clone_from(&self.fields.b);
        phi.clone_from(&self.fields.phi);
        phi_shaft.clone_from(&self.fields.phi_shaft);
        match (&self.fields.map_u, map_u) {
            (None, m) => *m = None,
            (Some(u), Some(d)) => {
                d.resize_with(D, Vec::new);
                for (d, src) in d.iter_mut().zip(u) {
                    d.clone_from(src);
                }
            }
            (Some(u), m) => *m = Some(u.to_vec()),
        }
        kind.clone_from(&self.work.kind);
    }

    /// Restores a snapshot taken from a simulation of the same scene; refuses one whose
    /// sizes do not match.
    pub fn restore(&mut self, s: &Snapshot) -> Result<()> {
        let same = |a: usize, b: usize| a == b;
        let ok = s.dim as usize == D
            && same(s.ncells as usize, self.grid.ncells)
            && same(s.nnodes as usize, self.grid.nnodes)
            && s.v.len() == D
            && s.v.iter().all(|v| v.len() == self.grid.nnodes)
            && s.p.len() == self.grid.ncells
            && s.dp_history.len() == self.dp_history.len()
            && s.dp_history.iter().all(|d| d.len() == self.grid.ncells)
            && s.b.len() == self.fields.b.len()
            && s.b
                .iter()
                .zip(&self.fields.b)
                .all(|(a, b)| a.len() == b.len())
            && s.phi.len() == self.fields.phi.len()
            && s.phi
                .iter()
                .zip(&self.fields.phi)
                .all(|(a, b)| a.len() == b.len())
            && s.phi_shaft.as_ref().map(|v| v.len())
                == self.fields.phi_shaft.as_ref().map(|v| v.len())
            && s.map_u.as_ref().map(|x| x.iter().map(Vec::len).collect::<Vec<_>>())
                == self.fields.map_u.as_ref().map(|x| x.iter().map(Vec::len).collect::<Vec<_>>())
            && s.kind.len() == self.grid.nnodes
            // a node is free, on the shaft, fixed, or on one of the 2 D moving walls
            && s.kind.iter().all(|&k| (k as usize) < MOVING as usize + 2 * D)
            && s.raw_force.len() == D
            && s.motion.is_some() == self.shaft.is_some();
        if !ok {
            return Err(Error::Invalid(
                "FMU state does not match this instance's scene (sizes or fields differ)".into(),
            ));
        }
        self.time = s.time;
        self.kin = s.kin;
        if let (Some(sh), Some(m)) = (self.shaft.as_mut(), &s.motion) {
            sh.motion = m.clone();
        }
        self.raw_force.copy_from_slice(&s.raw_force);
        self.energy_end = None;
        self.dt_prev = s.dt_prev;
        self.last = s.last;
        self.stats = s.stats;
        for k in 0..D {
            self.fields.v[k].copy_from_slice(&s.v[k]);
        }
        self.fields.p.copy_from_slice(&s.p);
        for (d, src) in self.dp_history.iter_mut().zip(&s.dp_history) {
            d.copy_from_slice(src);
        }
        for (dst, src) in self.fields.b.iter_mut().zip(&s.b) {
            dst.copy_from_slice(src);
        }
        for (d, src) in self.fields.phi.iter_mut().zip(&s.phi) {
            d.copy_from_slice(src);
        }
        if let (Some(d), Some(src)) = (self.fields.phi_shaft.as_mut(), &s.phi_shaft) {
            d.copy_from_slice(src);
        }
        if let (Some(d), Some(src)) = (self.fields.map_u.as_mut(), &s.map_u) {
            for (d, src) in d.iter_mut().zip(src) {
                d.copy_from_slice(src);
            }
        }
        self.work.kind.copy_from_slice(&s.kind);
        self.refresh_cut_cell_dt();
        Ok(())
    }

    /// Replaces the shaft's motion law (an FMU drives it step by step); the kinematics at
    /// the current time are re-evaluated.
    pub fn set_motion(&mut self, m: Motion) {
        if let Some(sh) = self.shaft.as_mut() {
            sh.motion = m;
        }
        self.kin = self.kinematics(self.time);
    }
}

/// The step that reaches a target `rest` ahead in equal steps no larger than `stable`.
/// Equal sub-steps matter: a periodic pattern of unequal steps (say three long and two
/// short per communication interval) pumps energy into the explicit scheme's fast modes.
pub fn substep(stable: f64, rest: f64) -> f64 {
    if rest <= stable {
        return rest;
    }
    let n = (rest / stable * (1.0 - 1e-12)).ceil().max(1.0);
    rest / n
}

/// Everything a run produces.
#[derive(Debug, Clone)]
pub struct Outputs {
    /// K, C, r2 over whole periods after the first `drive.skip_periods` (None without a
    /// drive or data).
    pub fit: Option<Fit>,
    /// The same fit over each whole period of the window alone, with the period's number
    /// (1 is the first).
    pub period_fits: Vec<(u32, Fit)>,
    /// Force history (decimated to `output.history_per_period`).
    pub history: Vec<Sample>,
    /// Wall time of the stepping loop (s).
    pub wall_s: f64,
    /// Steps taken.
    pub steps: u64,
    /// Cells along the longest side.
    pub cells: usize,
    /// Total cells.
    pub ncells: usize,
    /// Mean time step (s).
    pub dt_mean: f64,
    /// Wall time per cell per step (ns).
    pub ns_per_cell_step: f64,
    /// Bytes per cell, state and scratch.
    pub bytes_per_cell: f64,
    /// Bytes per cell of state alone.
    pub state_bytes_per_cell: f64,
    /// Names of the state arrays allocated.
    pub fields: Vec<String>,
    /// Run statistics.
    pub stats: RunStats,
    /// Material stable time step before the safety factor (s).
    pub material_dt: f64,
    /// Final volume of each deformable material (m^3 per m in 2D, per slab in 3D).
    pub volumes: Vec<f64>,
    /// Volume of each deformable material at the start of the run.
    pub volumes_initial: Vec<f64>,
    /// Face-connected regions of each deformable material at the end (cells more than
    /// half full; [`crate::output::frame::Frame::regions`]).
    pub regions: Vec<usize>,
    /// The same at the start: a change says a duct broke or a pocket split.
    pub regions_initial: Vec<usize>,
    /// Names of the deformable materials, in the order of `volumes` and `regions`.
    pub material_names: Vec<String>,
    /// Multigrid levels.
    pub multigrid_levels: usize,
    /// Whether the viscous stress was integrated implicitly (`solver.viscous`).
    pub viscous_implicit: bool,
    /// The energy budget of the run and of the fit window (None when it was not
    /// measured: `output.energy_budget = false`, or moving walls, whose work it does not
    /// book).
    pub energy: Option<EnergyReport>,
    /// Why the run stopped early, for the outputs of a failed run (None when it finished).
    pub failure: Option<String>,
}

impl Outputs {
    /// The share of the fitted C that the energy budget's numerical loss over the fit
    /// window accounts for: the numerical loss as a damping coefficient (the loss over
    /// the integral of v^2 dt) over the fitted C. NaN without a budget, a fit or motion.
    pub fn numerical_share_of_c(&self) -> f64 {
        match (self.energy, self.fit) {
            (Some(e), Some(f)) => e.window.numerical_damping() / f.c,
            _ => f64::NAN,
        }
    }
}

/// A run's energy budget (J, scaled to `axial_length` like the force).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EnergyReport {
    /// Over the whole run.
    pub run: EnergyBudget,
    /// Over the fit window (whole periods after `drive.skip_periods`).
    pub window: EnergyBudget,
    /// Kinetic and elastic energy at the end.
    pub kinetic: f64,
    /// See `kinetic`.
    pub elastic: f64,
}
