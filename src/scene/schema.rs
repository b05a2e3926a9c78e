//! The TOML scene schema: what a user writes. All quantities SI.
//!
//! Deserialization refuses unknown keys; physical checks live in [`super::validate`].

use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

fn one() -> f64 {
    1.0
}
fn default_periods() -> f64 {
    3.0
}
fn default_skip() -> u32 {
    1
}
fn default_ramp() -> f64 {
    0.5
}
fn default_direction() -> [f64; 2] {
    [1.0, 0.0]
}
fn default_cells_z() -> u32 {
    2
}
fn default_safety() -> f64 {
    0.5
}
fn default_tol() -> f64 {
    1e-6
}
fn default_max_iter() -> u32 {
    200
}
fn default_dt_floor() -> f64 {
    1e-12
}
fn default_history() -> u32 {
    256
}
fn default_housing_density() -> f64 {
    7800.0
}
fn default_shaft_material() -> String {
    "shaft".to_string()
}
fn default_true() -> bool {
    true
}
fn default_sweeps() -> u32 {
    1
}

fn default_guesses() -> u32 {
    4
}

fn default_reconcile() -> u32 {
    0
}

/// A whole scene: geometry, materials, drive and numerical settings.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Scene {
    /// Short name (presets use their preset name).
    #[serde(default)]
    pub name: String,
    /// Free text.
    #[serde(default)]
    pub description: String,
    /// 2 = plane-strain cross-section, 3 = 3D (a 2D cross-section extruded as a z-periodic slab).
    pub dimension: u32,
    /// Axial length of the bush (m). Forces of 2D scenes (per metre) and of slabs
    /// (per metre of slab thickness) are multiplied by it.
    #[serde(default = "one")]
    pub axial_length: f64,
    /// The fixed Eulerian mesh.
    pub grid: GridSpec,
    /// Domain boundary conditions.
    #[serde(default)]
    pub boundary: BoundarySpec,
    /// Materials by name. Presets use `shaft`, `rubber`, `fluid`.
    pub materials: BTreeMap<String, MaterialSpec>,
    /// The deformable material that fills every point no region paints.
    pub background: String,
    /// Regions painted over the background, in order (a later one wins).
    #[serde(default)]
    pub regions: Vec<Region>,
    /// The rigid driven shaft (a circle in the cross-section).
    #[serde(default)]
    pub shaft: Option<ShaftSpec>,
    /// The rigid fixed housing: everything outside a circle.
    #[serde(default)]
    pub housing: Option<HousingSpec>,
    /// Prescribed shaft motion.
    #[serde(default)]
    pub drive: Option<DriveSpec>,
    /// Run length and time-step control.
    #[serde(default)]
    pub time: TimeSpec,
    /// Numerical scheme settings.
    #[serde(default)]
    pub solver: SolverSpec,
    /// Output settings.
    #[serde(default)]
    pub output: OutputSpec,
}

/// Number of cells: one count for the longest side, or one per axis.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(untagged)]
pub enum Cells {
    /// Cells along the longest side; the other axes get the same spacing.
    Longest(u32),
    /// Cells per axis.
    PerAxis(Vec<u32>),
}

/// The fixed mesh: a box split into uniform cells.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct GridSpec {
    /// Cells along the longest side, or an array per axis.
    pub cells: Cells,
    /// Cells across the slab thickness when a 2D cross-section runs with `dimension = 3`.
    #[serde(default = "default_cells_z")]
    pub cells_z: u32,
    /// Lower corner of the domain (m), x y (z).
    pub min: Vec<f64>,
    /// Upper corner of the domain (m), x y (z).
    pub max: Vec<f64>,
}

/// One side's boundary condition, as written in the file.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(untagged)]
pub enum SideSpec {
    /// `"wall"` (no slip, at rest) or `"periodic"`.
    Named(String),
    /// A wall moving tangentially: `{ type = "moving_wall", velocity = [vx, vy], frequency = f }`.
    Moving(MovingWall),
}

/// A wall whose velocity is `velocity * sin(2 pi frequency t)` (or constant if frequency = 0).
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct MovingWall {
    /// Must be `"moving_wall"`.
    #[serde(rename = "type")]
    pub kind: String,
    /// Velocity amplitude (m/s), one entry per in-plane axis.
    pub velocity: Vec<f64>,
    /// Frequency (Hz); 0 means a steady wall velocity.
    #[serde(default)]
    pub frequency: f64,
}

/// Boundary conditions: `x`, `y`, `z` set both sides, `x_min`... one side.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq, Default)]
#[serde(deny_unknown_fields)]
pub struct BoundarySpec {
    /// Both x sides.
    #[serde(default)]
    pub x: Option<SideSpec>,
    /// Both y sides.
    #[serde(default)]
    pub y: Option<SideSpec>,
    /// Both z sides (3D; default periodic).
    #[serde(default)]
    pub z: Option<SideSpec>,
    /// Side x = min.
    #[serde(default)]
    pub x_min: Option<SideSpec>,
    /// Side x = max.
    #[serde(default)]
    pub x_max: Option<SideSpec>,
    /// Side y = min.
    #[serde(default)]
    pub y_min: Option<SideSpec>,
    /// Side y = max.
    #[serde(default)]
    pub y_max: Option<SideSpec>,
}

/// Constitutive model names.
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "kebab-case")]
pub enum Model {
    /// Rigid body (the shaft).
    Rigid,
    /// Incompressible neo-Hookean solid, sigma' = G dev(B) (+ 2 mu D, Kelvin-Voigt).
    NeoHookean,
    /// Newtonian fluid, sigma' = 2 mu D.
    Newtonian,
}

/// One material's parameters.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct MaterialSpec {
    /// Constitutive model.
    pub model: Model,
    /// Density (kg/m^3).
    pub density: f64,
    /// Shear modulus G (Pa), neo-Hookean only.
    #[serde(default)]
    pub shear_modulus: Option<f64>,
    /// Dynamic viscosity (Pa s): the fluid's, or the rubber's Kelvin-Voigt viscosity.
    #[serde(default)]
    pub viscosity: Option<f64>,
}

/// A painted region: a material inside a shape.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Region {
    /// Material name (a deformable one).
    pub material: String,
    /// Where it is.
    pub shape: Shape,
}

/// Shapes in the cross-section plane (x, y), in metres; angles in degrees.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(tag = "type", rename_all = "snake_case", deny_unknown_fields)]
pub enum Shape {
    /// Disc.
    Circle {
        /// Centre.
        centre: [f64; 2],
        /// Radius.
        radius: f64,
    },
    /// Ring inner < r < outer.
    Annulus {
        /// Centre.
        centre: [f64; 2],
        /// Inner radius.
        inner: f64,
        /// Outer radius.
        outer: f64,
    },
    /// Axis-aligned rectangle.
    Box {
        /// Lower corner.
        min: [f64; 2],
        /// Upper corner.
        max: [f64; 2],
    },
    /// Annular sector inner < r < outer, theta_min < theta < theta_max (degrees, from +x).
    Sector {
        /// Centre.
        centre: [f64; 2],
        /// Inner radius.
        inner: f64,
        /// Outer radius.
        outer: f64,
        /// Start angle (deg).
        theta_min: f64,
        /// End angle (deg).
        theta_max: f64,
    },
    /// Simple polygon (even-odd rule), vertices in order.
    Polygon {
        /// Vertices.
        points: Vec<[f64; 2]>,
    },
}

/// The rigid shaft.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct ShaftSpec {
    /// Name of its (rigid) material.
    #[serde(default = "default_shaft_material")]
    pub material: String,
    /// Rest position of the centre (m).
    #[serde(default)]
    pub centre: [f64; 2],
    /// Radius (m).
    pub radius: f64,
}

/// The rigid, fixed housing: the region outside `radius` around `centre`.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct HousingSpec {
    /// Centre (m).
    #[serde(default)]
    pub centre: [f64; 2],
    /// Inner radius of the housing bore (m).
    pub radius: f64,
    /// Density used for the mixture mass of cells the housing cuts (kg/m^3).
    #[serde(default = "default_housing_density")]
    pub density: f64,
}

/// Sinusoidal shaft drive x(t) = amplitude * ramp(t) * sin(2 pi f t) * direction.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct DriveSpec {
    /// Amplitude (m).
    pub amplitude: f64,
    /// Frequency (Hz).
    pub frequency: f64,
    /// Number of periods to run (default 3; K and C are fitted over whole periods after the first).
    #[serde(default = "default_periods")]
    pub periods: f64,
    /// Direction in the cross-section (normalised on use).
    #[serde(default = "default_direction")]
    pub direction: [f64; 2],
    /// Periods over which the amplitude rises smoothly from 0 (C1 raised-cosine); 0 = impulsive start.
    #[serde(default = "default_ramp")]
    pub ramp_periods: f64,
    /// Whole periods left out of the K/C fit at the start (default 1: the fit is over the
    /// whole periods after the first). A hydro bush's fluid takes longer to settle.
    #[serde(default = "default_skip")]
    pub skip_periods: u32,
}

/// Run length and time-step control.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct TimeSpec {
    /// End time (s). Default: drive.periods / drive.frequency.
    #[serde(default)]
    pub end: Option<f64>,
    /// Safety factor on the stable time step (0 < safety <= 1).
    #[serde(default = "default_safety")]
    pub safety: f64,
    /// Optional upper bound on the time step (s).
    #[serde(default)]
    pub dt_max: Option<f64>,
    /// Floor below which a time step is a solver failure (s).
    #[serde(default = "default_dt_floor")]
    pub dt_floor: f64,
    /// At least this many steps per period of a sinusoidal drive (the stable step of a
    /// thin, light fluid can exceed the period itself).
    #[serde(default = "default_steps_per_period")]
    pub steps_per_period: u32,
}

fn default_steps_per_period() -> u32 {
    100
}

impl Default for TimeSpec {
    fn default() -> Self {
        TimeSpec {
            end: None,
            safety: default_safety(),
            dt_max: None,
            dt_floor: default_dt_floor(),
            steps_per_period: default_steps_per_period(),
        }
    }
}

/// Advection scheme names.
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq, Eq, Default)]
#[serde(rename_all = "kebab-case")]
pub enum Scheme {
    /// First-order upwind (the paper's scheme).
    Upwind,
    /// B carried with second-order, time-centred face values limited by van Leer's
    /// limiter (velocity stays upwind). At the paper's 5 mm it takes the elastic annulus's
    /// numerical loss factor from 0.069 (upwind) to 0.025 at 64 cells.
    Tvd,
    /// The default. Third order in space and time: Leonard's QUICKEST face value,
    /// `(B_d + B_a)/2 - nu/2 (B_a - B_d) - (1 - nu^2)/6 (B_a - 2 B_d + B_u)`, unlimited (a
    /// cell it would leave not positive definite takes the first-order update, as with
    /// tvd); a face whose three stencil cells do not all hold the carrying material alone
    /// among the deformable ones (an interface with the fluid) takes the bounded tvd value,
    /// since the unlimited one piles large B into the interface's round-off traces of
    /// rubber (bush-model1, 48 cells: a largest trace of B over 1e3). The elastic annulus
    /// at 5 mm and 64 cells, with the compact projection: loss factor 0.0165 against tvd's
    /// 0.025, K +0.5 % against -0.4 % of the Lagrangian reference (with the consistent
    /// projection, the 2D default, 0.0175 and +0.8 %).
    #[default]
    Quickest,
}

/// Transport schemes of the nodal velocity.
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq, Eq, Default)]
#[serde(rename_all = "kebab-case")]
pub enum VelocityScheme {
    /// First-order upwind (the paper's scheme). The default: with quickest the bush at 90 %
    /// stroke and 32 cells (the stress suite's case) lets fluid reach the cells the shaft
    /// cuts, and the fill rule loses 4.7e-3 of its volume (2.7e-4 with upwind velocity).
    #[default]
    Upwind,
    /// The third-order upwind-biased time-centred update along each axis, with the cross
    /// terms of the time-centring (see `step::advection`).
    Quickest,
}

/// What carries the rubber's strain from step to step.
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq, Eq, Default)]
#[serde(rename_all = "kebab-case")]
pub enum Strain {
    /// The paper's: B at the Gauss points, deformed by the velocity gradient (the B
    /// source) and carried by the rubber's volume flux (`solver.scheme`).
    #[default]
    B,
    /// A reference map: the nodal field xi(x, t) of where each point's material started
    /// (stored as its displacement x - xi), advected with the projected velocity
    /// (`solver.scheme`'s order: upwind, or the third-order nodal update for tvd and
    /// quickest), the body's own map deep in the rigid bodies and the rubber's extended
    /// across their surfaces near them (`step::reference_map`), and B = F F^T with F =
    /// (grad xi)^-1 at each Gauss point, det 1, in the cells holding at least
    /// `map_min_fraction` of rubber; B is also carried as with `B`, and the other cells keep
    /// it. Scenes with exactly one neo-hookean material, bonded, beside any fluids (B is
    /// then also kept in a band along the interfaces), with no moving walls and the
    /// concentrated rule.
    ReferenceMap,
}

/// How the deviatoric stress of a cell cut by a rigid body is weighted.
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq, Eq, Default)]
#[serde(rename_all = "kebab-case")]
pub enum CutCell {
    /// The rigid part takes no strain: the deformable part carries the cell's whole
    /// deformation, so its stress is concentrated by 1 / phi_deformable (series rule),
    /// with phi_deformable floored at `cut_cell_min_fraction`.
    #[default]
    Concentrated,
    /// Plain volume-fraction (Voigt) weighting of Eq. 11.
    Voigt,
    /// No-slip where the rigid surface crosses each cell edge: an edge from a rigid node
    /// to a free one has its velocity difference divided by the fraction of it outside
    /// the body (floored at `cut_cell_min_fraction`), and the stress is weighted by the
    /// deformable fractions (see `step::walls`). With `cut_cell_mass = "deformable"` it
    /// resolves the paper fluid's thin Stokes layer (C at 300 Hz: -38, -2.5, +0.4 % at
    /// 128, 256, 512 cells, against -22, +15, +8 % concentrated with the same mass; with
    /// the mixture mass it is worse than the defaults, -47 % at 256 cells), at a step
    /// up to 16 times stiffer in the cut cells (2.6 times the steps at 512 cells). It is
    /// less accurate where the incompressibility next to the wall dominates (the thick
    /// fluid's C, the elastic annulus's K), because the divergence is still the plain Q1
    /// one, and below the floor the wall's coupling fades (docs/verification.md).
    Edge,
}

/// Which mass a free node of a cell cut by a rigid body carries.
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq, Eq, Default)]
#[serde(rename_all = "kebab-case")]
pub enum CutCellMass {
    /// The paper's mixture mass: the body's share of a cut cell is lumped onto its free
    /// nodes too, and its inertia is taken out of the reaction force as if it moved with
    /// the shaft. The default: bonded rubber moves with the body at the surface, so this
    /// costs it little (K and C of bush-model1 at 48 cells within 0.5 and 1.7 % of
    /// `deformable`), while `deformable` lets the rubber's thin cut-cell slivers set a
    /// step 2.2 times shorter. For a fluid that slips against the body in a resolved
    /// Stokes layer it is the largest error (docs/verification.md).
    #[default]
    Mixture,
    /// The deformable materials' mass alone: the body's share of a cut cell moves with
    /// the body, not with the free nodes.
    Deformable,
}

fn default_cut_min() -> f64 {
    0.25
}

fn default_fail_residual() -> f64 {
    1e-2
}

fn default_snap() -> f64 {
    0.01
}

fn default_map_min_fraction() -> f64 {
    0.5
}

/// How the viscous stress is integrated in time.
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq, Eq, Default)]
#[serde(rename_all = "kebab-case")]
pub enum ViscousIntegration {
    /// Implicit where the explicit viscous limit would take the step below half of what
    /// every other limit allows (drive, `time.dt_max`, the shaft's speed) and no elastic
    /// material is present; explicit otherwise.
    #[default]
    Auto,
    /// With the other forces (central difference); the step obeys the viscous limit.
    Explicit,
    /// Crank-Nicolson, solved by conjugate gradients on the nodes; no viscous limit.
    Implicit,
}

/// Which pressure equation the projection solves.
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq, Eq, Default)]
#[serde(rename_all = "kebab-case")]
pub enum Projection {
    /// `consistent` in 2D, `compact` in 3D, where the Q1-P0 operator has whole lines of
    /// spurious modes that the preconditioner does not see (docs/verification.md).
    #[default]
    Auto,
    /// Cell-centred compact finite differences (approximate projection).
    Compact,
    /// D M^-1 D^T of the Q1-P0 pair (exact discrete projection), CG preconditioned with the
    /// compact multigrid and its checkerboard-modulated copies.
    Consistent,
}

impl Projection {
    /// The equation solved in `dimension` dimensions (`Auto` resolved).
    pub fn resolve(self, dimension: usize) -> Projection {
        match self {
            Projection::Auto if dimension == 2 => Projection::Consistent,
            Projection::Auto => Projection::Compact,
            p => p,
        }
    }
}

/// Numerical settings.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct SolverSpec {
    /// Stress weighting in cells cut by the shaft or housing.
    #[serde(default)]
    pub cut_cell: CutCell,
    /// The lumped mass of free nodes in cells cut by a rigid body.
    #[serde(default)]
    pub cut_cell_mass: CutCellMass,
    /// Floor of the deformable fraction in the concentrated rule, and of the edge fraction
    /// in the edge rule (0 < f <= 1).
    #[serde(default = "default_cut_min")]
    pub cut_cell_min_fraction: f64,
    /// A node within this many cells outside a rigid surface counts as on it and moves with
    /// the rigid body (so that nodes on the surface belong to it, for shaft and housing alike;
    /// 0 to 0.5: beyond half a cell the surface's position within its cells is lost).
    #[serde(default = "default_snap")]
    pub node_snap: f64,
    /// Transport scheme for B.
    #[serde(default)]
    pub scheme: Scheme,
    /// Transport scheme for velocity.
    #[serde(default)]
    pub velocity_scheme: VelocityScheme,
    /// What carries the rubber's strain: B itself (the paper's) or a reference map.
    #[serde(default)]
    pub strain: Strain,
    /// With the reference map: the least rubber fraction of a cell that takes B from the
    /// map; cells a rigid body cuts down to less keep the B that B's transport carries
    /// (0 to 1).
    #[serde(default = "default_map_min_fraction")]
    pub map_min_fraction: f64,
    /// Time integration of the viscous stress.
    #[serde(default)]
    pub viscous: ViscousIntegration,
    /// Most Uzawa passes (implicit viscous solve, then projection) of a step with
    /// implicit viscosity (1: a single pass, not iterated).
    #[serde(default = "default_viscous_passes")]
    pub viscous_passes: u32,
    /// The Uzawa passes stop when one moves the pressure by less than this part of the
    /// step's whole change of pressure (2-norms), or, where the pressure is at an extremum
    /// in time and the step barely changes it, by less than its square times the
    /// pressure's variation over the viscous cells; 0 < tolerance < 1.
    #[serde(default = "default_viscous_pass_tolerance")]
    pub viscous_pass_tolerance: f64,
    /// Relative residual tolerance of the pressure Poisson solve.
    #[serde(default = "default_tol")]
    pub poisson_tolerance: f64,
    /// Iteration cap of the multigrid-preconditioned CG.
    #[serde(default = "default_max_iter")]
    pub poisson_max_iterations: u32,
    /// A pressure solve that ends above this relative residual (iteration cap or CG
    /// breakdown) stops the run: the projection has left the velocity far from
    /// divergence-free. Between `poisson_tolerance` and this the solve is counted and
    /// warned about. Default 1e-2: the residual at which K still agrees to 4 digits
    /// (docs/verification.md); one CG iteration ends near 0.16 and moves K by 9 %.
    #[serde(default = "default_fail_residual")]
    pub poisson_fail_residual: f64,
    /// SMAC projections per step (each one solves the Poisson equation again on the residual divergence).
    #[serde(default = "default_sweeps")]
    pub projection_sweeps: u32,
    /// Start each step's pressure correction from the last steps' (the correction changes
    /// little from step to step; the tolerance stays relative to the right-hand side);
    /// with implicit viscosity, the first Uzawa pass from the last steps' and the later
    /// ones from this step's earlier passes'.
    #[serde(default = "default_true")]
    pub poisson_warm_start: bool,
    /// With the warm start, how many of those corrections the start combines (their
    /// Galerkin combination, 1 to 8; see `step::projection::Poisson::solve_with`).
    #[serde(default = "default_guesses")]
    pub poisson_guesses: u32,
    /// Pressure equation: the compact finite-difference Laplacian (the paper's SMAC) or the
    /// consistent Q1-P0 operator preconditioned by it.
    #[serde(default)]
    pub projection: Projection,
    /// Most diffusion passes of the fill rule that makes the deformable fractions fill
    /// what the rigid bodies leave (see `step::interface::reconcile`).
    #[serde(default = "default_reconcile")]
    pub reconcile_passes: u32,
}

fn default_viscous_passes() -> u32 {
    100
}

fn default_viscous_pass_tolerance() -> f64 {
    3e-3
}

impl Default for SolverSpec {
    fn default() -> Self {
        SolverSpec {
            cut_cell: CutCell::Concentrated,
            cut_cell_mass: CutCellMass::Mixture,
            cut_cell_min_fraction: default_cut_min(),
            node_snap: default_snap(),
            scheme: Scheme::Quickest,
            velocity_scheme: VelocityScheme::Upwind,
            strain: Strain::B,
            map_min_fraction: default_map_min_fraction(),
            viscous: ViscousIntegration::Auto,
            viscous_passes: default_viscous_passes(),
            viscous_pass_tolerance: default_viscous_pass_tolerance(),
            poisson_tolerance: default_tol(),
            poisson_max_iterations: default_max_iter(),
            poisson_fail_residual: default_fail_residual(),
            projection_sweeps: default_sweeps(),
            poisson_warm_start: true,
            poisson_guesses: default_guesses(),
            projection: Projection::Auto,
            reconcile_passes: default_reconcile(),
        }
    }
}

/// Output settings.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct OutputSpec {
    /// Rows of history.csv per drive period (every step is used for the fit regardless).
    #[serde(default = "default_history")]
    pub history_per_period: u32,
    /// Measure the energy budget every step (shaft work, kinetic and elastic energy,
    /// viscous dissipation, the numerical loss by phase; summary.json `energy_budget`).
    /// It costs a few passes over the state a step; the FMU leaves it out.
    #[serde(default = "default_true")]
    pub energy_budget: bool,
}

impl Default for OutputSpec {
    fn default() -> Self {
        OutputSpec {
            history_per_period: default_history(),
            energy_budget: true,
        }
    }
}
