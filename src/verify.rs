//! Verification against exact solutions (REFERENCE.md), with error against run time.
//!
//! Each case runs at one resolution and returns a [`Row`]; `eulerbush verify` runs every
//! case at four or more resolutions and writes verification.csv, report.md and
//! error_vs_runtime.png. The integration tests call the same functions at small sizes.

use crate::error::{Error, Result};
use crate::exact::{self, Sandwich};
use crate::output::plot::{self, Series};
use crate::simulation::Sim;
use crate::{Scene, Simulation};
use std::f64::consts::PI;
use std::path::Path;
use std::time::Instant;

/// One line of verification.csv.
#[derive(Debug, Clone)]
pub struct Row {
    /// Case name.
    pub case: String,
    /// Advection scheme (and variant).
    pub scheme: String,
    /// Cells along the longest side.
    pub cells: usize,
    /// Steps taken.
    pub steps: u64,
    /// Mean time step (s).
    pub dt_s: f64,
    /// Wall time (s).
    pub wall_s: f64,
    /// What `error` measures.
    pub error_name: String,
    /// The error.
    pub error: f64,
    /// Observed order against the previous resolution of the same case (filled later).
    pub observed_order: Option<f64>,
    /// Free-text detail (computed and exact values).
    pub detail: String,
}

/// The cases `verify` knows, in order.
pub const CASES: &[&str] = &[
    "annulus-elastic",
    "annulus-elastic-compact",
    "annulus-elastic-5mm",
    "annulus-elastic-5mm-upwind",
    "annulus-elastic-5mm-tvd",
    "annulus-elastic-map",
    "annulus-elastic-5mm-map",
    "annulus-fluid",
    "annulus-paper-fluid-200",
    "annulus-paper-fluid-300",
    "annulus-paper-fluid-400",
    "annulus-paper-fluid-200-edge",
    "annulus-paper-fluid-300-edge",
    "annulus-paper-fluid-400-edge",
    "kv-annulus",
    "couette-sandwich",
    "couette-sandwich-midcell",
    "slab-3d",
    "galilean",
    "translation",
    "vortex-T2",
    "vortex-T8",
    "zalesak",
    "cavity-disc",
];

/// A row for a case run through [`Simulation`]: the run's size, steps and time from its
/// outputs, the setting from its scene.
fn run_row(
    case: String,
    sc: &Scene,
    o: &crate::Outputs,
    error_name: &str,
    error: f64,
    detail: String,
) -> Row {
    Row {
        case,
        scheme: scheme_of(sc),
        cells: o.cells,
        steps: o.steps,
        dt_s: o.dt_mean,
        wall_s: o.wall_s,
        error_name: error_name.into(),
        error,
        observed_order: None,
        detail,
    }
}

fn run_scene(scene: &Scene) -> Result<crate::Outputs> {
    Simulation::new(scene)?.run(&mut |_, _| {})
}

/// The row's numerical setting: the B transport scheme and the projection that ran, and
/// the cut-cell rule and mass where they are not the defaults.
fn scheme_of(scene: &Scene) -> String {
    use crate::scene::schema::{CutCell, CutCellMass, Strain};
    let mut s = format!(
        "{:?}/{:?}",
        scene.solver.scheme,
        scene.solver.projection.resolve(scene.dimension as usize)
    );
    if scene.solver.cut_cell != CutCell::default() {
        s += &format!("/{:?}", scene.solver.cut_cell);
    }
    if scene.solver.cut_cell_mass != CutCellMass::default() {
        s += &format!("/{:?}-mass", scene.solver.cut_cell_mass);
    }
    if scene.solver.strain == Strain::ReferenceMap {
        s += "/reference-map";
    }
    s.to_lowercase()
}

/// The settings of the `-edge` paper-fluid cases: the edge cut-cell rule and the
/// deformable mass, which together resolve the Stokes layer at a rigid wall between
/// nodes (see [`crate::step::walls`]).
pub fn wall_sets() -> Vec<String> {
    vec![
        "solver.cut_cell=\"edge\"".into(),
        "solver.cut_cell_mass=\"deformable\"".into(),
    ]
}

/// The settings of the `-map` elastic annulus cases: the rubber's strain carried by a
/// reference map (see [`crate::step::reference_map`]).
pub fn map_sets() -> Vec<String> {
    vec!["solver.strain=\"reference-map\"".into()]
}

/// The reference map's defects of a run for a row's detail (empty without any): the
/// Gauss points where it folded and the nodes where it could not be extended.
fn map_defects(o: &crate::Outputs) -> String {
    let st = &o.stats;
    let (f, x, w) = (
        st.map_folds,
        st.map_extension_fallbacks,
        st.map_fluid_fallbacks,
    );
    if f + x + w == 0 {
        String::new()
    } else {
        format!("; reference map: {f} folds, {x} extension fallbacks, {w} fluid-side fallbacks")
    }
}

/// The Lagrangian finite-element K of the elastic annulus at 5 mm, 200 Hz (REFERENCE.md
/// section 6: mixed P2/P1, exactly incompressible, energy-conserving; N/m per m).
pub const K_LAGRANGIAN_5MM: f64 = 4.2207e9;

/// annulus-elastic-5mm: the paper's amplitude on the bonded elastic annulus. K against the
/// independent large-deformation Lagrangian reference, and the loss factor w C / K, which
/// is exactly 0 for a hyperelastic solid: all of it is numerical dissipation.
pub fn annulus_elastic_5mm(cells: usize, sets: &[String]) -> Result<Vec<Row>> {
    let mut s = vec![
        format!("grid.cells={cells}"),
        "drive.amplitude=5e-3".into(),
        "drive.periods=3".into(),
    ];
    s.extend_from_slice(sets);
    let sc = Scene::load("annulus-elastic", &s)?;
    let o = run_scene(&sc)?;
    let fit = o
        .fit
        .ok_or_else(|| Error::Invalid("annulus-elastic-5mm: no fit".into()))?;
    let w = 2.0 * PI * sc.drive.as_ref().unwrap().frequency;
    let kref = K_LAGRANGIAN_5MM * sc.axial_length;
    let eta = w * fit.c / fit.k;
    let base = run_row(
        "annulus-elastic-5mm".to_string(),
        &sc,
        &o,
        "K_rel",
        (fit.k / kref - 1.0).abs(),
        format!(
            "K = {:.5e}, Lagrangian {:.5e} ({:+.2} %), w C / K = {eta:.3e}, r2 = {:.6}{}",
            fit.k,
            kref,
            100.0 * (fit.k / kref - 1.0),
            fit.r2,
            map_defects(&o)
        ),
    );
    let loss = Row {
        error_name: "loss_factor".into(),
        error: eta.abs(),
        detail: format!("w C / K = {eta:.3e} (exact 0)"),
        ..base.clone()
    };
    let share = o.numerical_share_of_c();
    let budget = Row {
        error_name: "numerical_share_of_C".into(),
        error: (share - 1.0).abs(),
        detail: format!(
            "energy budget: {:.4} of C numerical (exact 1: the solid is elastic){}",
            share,
            budget_detail(&o)
        ),
        ..base.clone()
    };
    Ok(vec![base, loss, budget])
}

/// The energy budget's numerical loss over the fit window, by phase, as shares of the
/// total (for a row's detail).
fn budget_detail(o: &crate::Outputs) -> String {
    let Some(e) = o.energy else {
        return String::new();
    };
    let n = e.window.numerical;
    let t = n.total();
    format!(
        "; numerical loss by phase: momentum {:.3}, projection {:.3}, transport {:.3}, \
         advection {:.3}, rigid {:.3}",
        n.momentum / t,
        n.projection / t,
        n.transport / t,
        n.advection / t,
        n.rigid / t
    )
}

/// annulus-elastic: K against the exact oscillatory plane-strain solution, and the
/// numerical loss factor w C / K (exactly ~0 for an elastic annulus).
pub fn annulus_elastic(cells: usize, sets: &[String]) -> Result<Vec<Row>> {
    let mut s = vec![format!("grid.cells={cells}"), "drive.periods=2".into()];
    s.extend_from_slice(sets);
    let sc = Scene::load("annulus-elastic", &s)?;
    let o = run_scene(&sc)?;
    let fit = o
        .fit
        .ok_or_else(|| Error::Invalid("annulus-elastic: no fit".into()))?;
    let d = sc.drive.as_ref().unwrap();
    let g = sc.materials["rubber"].shear_modulus.unwrap();
    let rho = sc.materials["rubber"].density;
    let a = sc.shaft.as_ref().unwrap().radius;
    let b = sc.housing.as_ref().unwrap().radius;
    let (ke, _) = exact::annulus_dynamic(g, 0.0, rho, d.frequency, a, b);
    let ke = ke * sc.axial_length;
    let w = 2.0 * PI * d.frequency;
    let base = run_row(
        "annulus-elastic".to_string(),
        &sc,
        &o,
        "K_rel",
        (fit.k / ke - 1.0).abs(),
        format!(
            "K = {:.5e}, exact {:.5e}, C = {:.4e}, r2 = {:.6}{}",
            fit.k,
            ke,
            fit.c,
            fit.r2,
            map_defects(&o)
        ),
    );
    let loss = Row {
        error_name: "loss_factor".into(),
        error: (w * fit.c / fit.k).abs(),
        detail: format!("w C / K = {:.3e} (exact 0)", w * fit.c / fit.k),
        ..base.clone()
    };
    Ok(vec![base, loss])
}

/// annulus-fluid: C against the exact oscillatory Stokes solution.
pub fn annulus_fluid(cells: usize, sets: &[String]) -> Result<Vec<Row>> {
    let mut s = vec![format!("grid.cells={cells}"), "drive.periods=2".into()];
    s.extend_from_slice(sets);
    let sc = Scene::load("annulus-fluid", &s)?;
    let o = run_scene(&sc)?;
    let fit = o
        .fit
        .ok_or_else(|| Error::Invalid("annulus-fluid: no fit".into()))?;
    let d = sc.drive.as_ref().unwrap();
    let m = &sc.materials["fluid"];
    let a = sc.shaft.as_ref().unwrap().radius;
    let b = sc.housing.as_ref().unwrap().radius;
    let (ke, ce) = exact::annulus_dynamic(0.0, m.viscosity.unwrap(), m.density, d.frequency, a, b);
    let (ke, ce) = (ke * sc.axial_length, ce * sc.axial_length);
    // the share of the fitted C that is numerical, against the exact C, and what the
    // energy budget says it is
    let truth = (fit.c - ce) / fit.c;
    let share = o.numerical_share_of_c();
    let visc = o.energy.map_or(f64::NAN, |e| e.window.viscous_damping());
    let main = run_row(
        "annulus-fluid".to_string(),
        &sc,
        &o,
        "C_rel",
        (fit.c / ce - 1.0).abs(),
        format!(
            "C = {:.5e}, exact {:.5e}; K = {:.4e}, exact {:.4e}; r2 = {:.6}",
            fit.c, ce, fit.k, ke, fit.r2
        ),
    );
    let budget = Row {
        error_name: "numerical_share_of_C".into(),
        error: (share - truth).abs(),
        detail: format!(
            "energy budget: {share:.4} of C numerical, exact C says {truth:.4}; viscous \
             dissipation as C {visc:.5e} against exact {ce:.5e}"
        ),
        ..main.clone()
    };
    // K, the inertial part of a force that is 99 % damping: it measures the phase of the
    // pressure, and so how far the implicit step's Uzawa passes converge
    let k = Row {
        error_name: "K_rel".into(),
        error: (fit.k / ke - 1.0).abs(),
        ..main.clone()
    };
    Ok(vec![main, k, budget])
}

/// The paper's fluid (REFERENCE.md section 1): density (kg/m^3) and viscosity (Pa s).
pub const PAPER_FLUID: (f64, f64) = (500.0, 7.7e-3);

/// annulus-paper-fluid-F: the paper's fluid between the rigid shaft and housing, 0.01 mm at
/// F Hz, 3 periods (fit over the last two). Its Stokes layer, sqrt(2 mu / (rho w)), is
/// 0.11 to 0.16 mm: C against the exact oscillatory solution (8.2275, 10.051, 11.587
/// N s/m per m at 200, 300, 400 Hz) measures how well the grid resolves it, and K (the
/// added mass's -m w^2, nearly inviscid) the pressure's share.
pub fn annulus_paper_fluid(cells: usize, frequency: f64, sets: &[String]) -> Result<Vec<Row>> {
    let (rho, mu) = PAPER_FLUID;
    let mut s = vec![
        format!("grid.cells={cells}"),
        format!("materials.fluid.density={rho}"),
        format!("materials.fluid.viscosity={mu}"),
        format!("drive.frequency={frequency}"),
        "drive.amplitude=1e-5".into(),
        "drive.periods=3".into(),
    ];
    s.extend_from_slice(sets);
    let sc = Scene::load("annulus-fluid", &s)?;
    let o = run_scene(&sc)?;
    let edge = sc.solver.cut_cell == crate::scene::schema::CutCell::Edge;
    let name = format!(
        "annulus-paper-fluid-{frequency}{}",
        if edge { "-edge" } else { "" }
    );
    let fit = o
        .fit
        .ok_or_else(|| Error::Invalid(format!("{name}: no fit")))?;
    let a = sc.shaft.as_ref().unwrap().radius;
    let b = sc.housing.as_ref().unwrap().radius;
    let (ke, ce) = exact::annulus_dynamic(0.0, mu, rho, frequency, a, b);
    let (ke, ce) = (ke * sc.axial_length, ce * sc.axial_length);
    let w = 2.0 * PI * frequency;
    let delta = (2.0 * mu / (rho * w)).sqrt();
    let h = (sc.grid.max[0] - sc.grid.min[0]) / cells as f64;
    let main = run_row(name, &sc, &o, "C_rel", (fit.c / ce - 1.0).abs(), format!(
            "C = {:.5e}, exact {:.5e} ({:+.2} %); K = {:.5e}, exact {:.5e}; Stokes layer / h = {:.2}; \
             numerical share of C (budget) {:.3}; r2 = {:.6}",
            fit.c,
            ce,
            100.0 * (fit.c / ce - 1.0),
            fit.k,
            ke,
            delta / h,
            o.numerical_share_of_c(),
            fit.r2
        ));
    let k = Row {
        error_name: "K_rel".into(),
        error: (fit.k / ke - 1.0).abs(),
        ..main.clone()
    };
    Ok(vec![main, k])
}

/// Parameters of the soft Kelvin-Voigt annulus: G = 100 kPa, mu = 30 Pa s, rho = 1000,
/// 50 Hz, so that |k| b is about 1 and inertia and damping both matter.
pub const KV: (f64, f64, f64, f64) = (1.0e5, 30.0, 1000.0, 50.0);

/// kv-annulus: the complex dynamic stiffness Z = K + i w C against the exact solution.
pub fn kv_annulus(cells: usize, sets: &[String]) -> Result<Vec<Row>> {
    let (g, mu, rho, f) = KV;
    let mut s = vec![
        format!("grid.cells={cells}"),
        "drive.periods=2".into(),
        format!("drive.frequency={f}"),
        format!("materials.rubber.shear_modulus={g}"),
        format!("materials.rubber.viscosity={mu}"),
        format!("materials.rubber.density={rho}"),
        "name=\"kv-annulus\"".into(),
    ];
    s.extend_from_slice(sets);
    let sc = Scene::load("annulus-elastic", &s)?;
    let o = run_scene(&sc)?;
    let fit = o
        .fit
        .ok_or_else(|| Error::Invalid("kv-annulus: no fit".into()))?;
    let a = sc.shaft.as_ref().unwrap().radius;
    let b = sc.housing.as_ref().unwrap().radius;
    let (ke, ce) = exact::annulus_dynamic(g, mu, rho, f, a, b);
    let w = 2.0 * PI * f;
    let err = ((fit.k - ke).powi(2) + (w * (fit.c - ce)).powi(2)).sqrt()
        / (ke * ke + (w * ce).powi(2)).sqrt();
    Ok(vec![run_row(
        "kv-annulus".to_string(),
        &sc,
        &o,
        "Z_rel",
        err,
        format!(
            "K = {:.5e} (exact {:.5e}), C = {:.5e} (exact {:.5e}), |k| b = {:.2}",
            fit.k,
            ke,
            fit.c,
            ce,
            w * (rho / (g * g + (w * mu).powi(2)).sqrt()).sqrt() * b
        ),
    )])
}

/// couette-sandwich: relative L2 error of u(y, t) over one period, started from the exact
/// periodic state. `cells` across y; an even count puts the interface (y = 0.5) on a face,
/// an odd one in mid-cell.
pub fn sandwich(cells: usize, sets: &[String]) -> Result<Vec<Row>> {
    let mut s = vec![format!("grid.cells=[4, {cells}]")];
    s.push(format!("grid.max=[{}, 1.0]", 4.0 / cells as f64));
    s.extend_from_slice(sets);
    let sc = Scene::load("couette-sandwich", &s)?;
    let ex = Sandwich::reference();
    let mut sim = Sim::<2>::new(&sc)?;
    sim.set_velocity(|x| [ex.velocity(x[1], 0.0), 0.0]);
    sim.set_b(0, |x| {
        let g = ex.shear_strain(x[1].min(ex.ls), 0.0);
        vec![1.0 + g * g, 1.0, g]
    });
    let period = 2.0 * PI / ex.w;
    let nsamp = 40;
    let wall0 = Instant::now();
    let (mut num, mut den) = (0.0, 0.0);
    let mut next = 0;
    while sim.time < period - 1e-12 {
        if sim.time >= next as f64 * period / nsamp as f64 - 1e-12 {
            // velocities live at half steps: the stored one is half the last step back
            let t = sim.time - 0.5 * sim.last.dt;
            for a in 0..sim.grid.nnodes {
                let ijk = sim.grid.node_ijk(a);
                if ijk[0] != 0 {
                    continue;
                }
                let y = sim.grid.node_pos(ijk)[1];
                let ue = ex.velocity(y, t);
                num += (sim.fields.v[0][a] - ue).powi(2);
                den += ue * ue;
            }
            next += 1;
        }
        let target = next as f64 * period / nsamp as f64;
        let dt = crate::simulation::substep(sim.stable_dt(), target - sim.time);
        sim.step_dt(dt)?;
    }
    let wall = wall0.elapsed().as_secs_f64();
    let mid = cells % 2 == 1;
    Ok(vec![Row {
        case: if mid {
            "couette-sandwich-midcell".into()
        } else {
            "couette-sandwich".into()
        },
        scheme: scheme_of(&sc),
        cells,
        steps: sim.stats.steps,
        dt_s: period / sim.stats.steps as f64,
        wall_s: wall,
        error_name: "u_L2".into(),
        error: (num / den).sqrt(),
        observed_order: None,
        detail: format!(
            "interface {}; relative space-time L2 error of u over one period from the exact state",
            if mid { "mid-cell" } else { "on a face" }
        ),
    }])
}

/// slab-3d: annulus-elastic as a z-periodic 3D slab (2 cells thick) against the 2D run.
pub fn slab_3d(cells: usize, sets: &[String]) -> Result<Vec<Row>> {
    let mut s = vec![format!("grid.cells={cells}"), "drive.periods=2".into()];
    s.extend_from_slice(sets);
    let sc2 = Scene::load("annulus-elastic", &s)?;
    let o2 = run_scene(&sc2)?;
    s.push("dimension=3".into());
    let sc3 = Scene::load("annulus-elastic", &s)?;
    let o3 = run_scene(&sc3)?;
    let no_fit = || Error::Invalid("slab-3d: no K/C fit".into());
    let (k2, k3) = (o2.fit.ok_or_else(no_fit)?.k, o3.fit.ok_or_else(no_fit)?.k);
    Ok(vec![Row {
        case: "slab-3d".into(),
        scheme: scheme_of(&sc3),
        cells,
        steps: o3.steps,
        dt_s: o3.dt_mean,
        wall_s: o3.wall_s,
        error_name: "K_3d_vs_2d".into(),
        error: (k3 / k2 - 1.0).abs(),
        observed_order: None,
        detail: format!(
            "K 3D = {k3:.6e}, K 2D = {k2:.6e}; bytes/cell 3D {:.0} vs 2D {:.0}; 2D wall {:.2} s",
            o3.bytes_per_cell, o2.bytes_per_cell, o2.wall_s
        ),
    }])
}

/// The Galilean-invariance scene: a neo-Hookean disc in a fluid, periodic box, carried
/// by a uniform velocity.
pub fn galilean_scene(cells: usize) -> Result<Scene> {
    let text = format!(
        r#"
name = "galilean"
dimension = 2
background = "fluid"
[grid]
cells = {cells}
min = [0.0, 0.0]
max = [1.0, 1.0]
[boundary]
x = "periodic"
y = "periodic"
[time]
end = 0.5
[materials.rubber]
model = "neo-hookean"
density = 1.0
shear_modulus = 1.0
[materials.fluid]
model = "newtonian"
density = 1.0
viscosity = 0.01
[[regions]]
material = "rubber"
shape = {{ type = "circle", centre = [0.5, 0.5], radius = 0.2 }}
"#
    );
    Scene::from_toml("galilean", &text, &[])
}

/// galilean: a disc carried by a uniform flow keeps B = I, the velocity stays uniform and
/// no pressure arises. Error: max |B - I| + max |v - U| / |U| + max |p|.
pub fn galilean(cells: usize) -> Result<Vec<Row>> {
    let sc = galilean_scene(cells)?;
    let mut sim = Sim::<2>::new(&sc)?;
    let u = [1.0, 0.5];
    sim.set_velocity(|_| u);
    let t0 = Instant::now();
    while sim.time < sc.end_time() - 1e-12 {
        let dt = crate::simulation::substep(sim.stable_dt(), sc.end_time() - sim.time);
        sim.step_dt(dt)?;
    }
    let wall = t0.elapsed().as_secs_f64();
    let mut eb: f64 = 0.0;
    for blk in sim.fields.b[0].chunks(3) {
        eb = eb
            .max((blk[0] - 1.0).abs())
            .max((blk[1] - 1.0).abs())
            .max(blk[2].abs());
    }
    let mut ev: f64 = 0.0;
    for a in 0..sim.grid.nnodes {
        ev = ev
            .max((sim.fields.v[0][a] - u[0]).abs())
            .max((sim.fields.v[1][a] - u[1]).abs());
    }
    let ep = sim.fields.p.iter().fold(0.0f64, |m, p| m.max(p.abs()));
    let un = (u[0] * u[0] + u[1] * u[1]).sqrt();
    Ok(vec![Row {
        case: "galilean".into(),
        scheme: scheme_of(&sc),
        cells,
        steps: sim.stats.steps,
        dt_s: sc.end_time() / sim.stats.steps as f64,
        wall_s: wall,
        error_name: "invariance".into(),
        error: eb + ev / un + ep,
        observed_order: None,
        detail: format!(
            "max|B-I| = {eb:.2e}, max|v-U|/|U| = {:.2e}, max|p| = {ep:.2e}",
            ev / un
        ),
    }])
}

/// The soft disc in the lid-driven cavity (REFERENCE.md section 4).
pub fn cavity_disc_scene(cells: usize, t_end: f64) -> Result<Scene> {
    let text = format!(
        r#"
name = "cavity-disc"
dimension = 2
background = "fluid"
[grid]
cells = {cells}
min = [0.0, 0.0]
max = [1.0, 1.0]
[boundary]
y_max = {{ type = "moving_wall", velocity = [1.0, 0.0] }}
[time]
end = {t_end}
[materials.disc]
model = "neo-hookean"
density = 1.0
shear_modulus = 0.1
viscosity = 0.01
[materials.fluid]
model = "newtonian"
density = 1.0
viscosity = 0.01
[[regions]]
material = "disc"
shape = {{ type = "circle", centre = [0.6, 0.5], radius = 0.2 }}
"#
    );
    Scene::from_toml("cavity-disc", &text, &[])
}

/// The centroid of the cavity disc, its largest x and the disc's area, sampled every step.
#[derive(Debug, Clone)]
pub struct CavityRun {
    /// (t, x, y) of the disc's centroid.
    pub track: Vec<[f64; 3]>,
    /// Disc area at the start and at the end.
    pub area: [f64; 2],
    /// Steps and wall time.
    pub steps: u64,
    /// Wall time (s).
    pub wall_s: f64,
}

impl CavityRun {
    /// The centroid's largest x after t = 2 (after its first excursion to the left).
    pub fn x_extent(&self) -> f64 {
        self.track
            .iter()
            .filter(|p| p[0] > 2.0)
            .map(|p| p[1])
            .fold(f64::NEG_INFINITY, f64::max)
    }
}

/// Runs the cavity disc to `t_end`.
pub fn cavity_disc_run(cells: usize, t_end: f64) -> Result<CavityRun> {
    let sc = cavity_disc_scene(cells, t_end)?;
    let mut sim = Sim::<2>::new(&sc)?;
    let m = sim
        .mats
        .iter()
        .position(|m| m.name == "disc")
        .expect("the disc is a material");
    let centroid = |sim: &Sim<2>| {
        let (mut a, mut x, mut y) = (0.0, 0.0, 0.0);
        for c in 0..sim.grid.ncells {
            let f = sim.fields.phi[m][c];
            let p = sim.grid.cell_centre(sim.grid.cell_ijk(c));
            a += f;
            x += f * p[0];
            y += f * p[1];
        }
        (a * sim.grid.vol, x / a, y / a)
    };
    let (a0, x0, y0) = centroid(&sim);
    let mut track = vec![[0.0, x0, y0]];
    let t0 = Instant::now();
    while sim.time < t_end - 1e-12 {
        let dt = crate::simulation::substep(sim.stable_dt(), t_end - sim.time);
        sim.step_dt(dt)?;
        let (_, x, y) = centroid(&sim);
        track.push([sim.time, x, y]);
    }
    let (a1, _, _) = centroid(&sim);
    Ok(CavityRun {
        track,
        area: [a0, a1],
        steps: sim.stats.steps,
        wall_s: t0.elapsed().as_secs_f64(),
    })
}

/// The centroid's largest x in the reference (REFERENCE.md section 4; the digitised
/// trajectory of Sugiyama et al. 2011 at 1024^2 reaches 0.7021).
pub const CAVITY_X_EXTENT: f64 = 0.702;

/// cavity-disc: rows `centroid_x_extent` (|max x of the centroid - 0.702| over t <= 12,
/// after the first excursion to the left) and `area_rel` (relative change of the disc's
/// area: the exact area is kept by incompressibility).
pub fn cavity_disc(cells: usize) -> Result<Vec<Row>> {
    let t_end = 12.0;
    let r = cavity_disc_run(cells, t_end)?;
    let xmax = r.x_extent();
    let area_exact = PI * 0.04;
    let base = Row {
        case: "cavity-disc".into(),
        scheme: "plic".into(),
        cells,
        steps: r.steps,
        dt_s: t_end / r.steps as f64,
        wall_s: r.wall_s,
        error_name: "centroid_x_extent".into(),
        error: (xmax - CAVITY_X_EXTENT).abs(),
        observed_order: None,
        detail: format!(
            "max x of the centroid {xmax:.4} (reference {CAVITY_X_EXTENT}), area {:.5} -> {:.5} (exact {area_exact:.5})",
            r.area[0], r.area[1]
        ),
    };
    let area = Row {
        error_name: "area_rel".into(),
        error: (r.area[1] / area_exact - 1.0).abs(),
        ..base.clone()
    };
    Ok(vec![base, area])
}

/// Runs one case at one resolution.
pub fn run_case(case: &str, cells: usize) -> Result<Vec<Row>> {
    match case {
        "annulus-elastic" => annulus_elastic(cells, &[]),
        "annulus-elastic-compact" => {
            annulus_elastic(cells, &["solver.projection=\"compact\"".into()])
        }
        "annulus-elastic-5mm" => annulus_elastic_5mm(cells, &[]),
        "annulus-elastic-5mm-upwind" => {
            annulus_elastic_5mm(cells, &["solver.scheme=\"upwind\"".into()])
        }
        "annulus-elastic-5mm-tvd" => annulus_elastic_5mm(cells, &["solver.scheme=\"tvd\"".into()]),
        "annulus-elastic-map" => annulus_elastic(cells, &map_sets()),
        "annulus-elastic-5mm-map" => annulus_elastic_5mm(cells, &map_sets()),
        "annulus-fluid" => annulus_fluid(cells, &[]),
        "annulus-paper-fluid-200" => annulus_paper_fluid(cells, 200.0, &[]),
        "annulus-paper-fluid-300" => annulus_paper_fluid(cells, 300.0, &[]),
        "annulus-paper-fluid-400" => annulus_paper_fluid(cells, 400.0, &[]),
        "annulus-paper-fluid-200-edge" => annulus_paper_fluid(cells, 200.0, &wall_sets()),
        "annulus-paper-fluid-300-edge" => annulus_paper_fluid(cells, 300.0, &wall_sets()),
        "annulus-paper-fluid-400-edge" => annulus_paper_fluid(cells, 400.0, &wall_sets()),
        "kv-annulus" => kv_annulus(cells, &[]),
        "couette-sandwich" | "couette-sandwich-midcell" => sandwich(cells, &[]),
        "slab-3d" => slab_3d(cells, &[]),
        "galilean" => galilean(cells),
        "cavity-disc" => cavity_disc(cells),
        c if vof::setup(c).is_some() => Ok(vof::case(c, cells).expect("a VOF case")),
        _ => Err(Error::Invalid(format!(
            "unknown verification case `{case}`; known: {}",
            CASES.join(", ")
        ))),
    }
}

/// Resolutions of each case (cells along the longest side).
pub fn resolutions(case: &str, quick: bool) -> Vec<usize> {
    match (case, quick) {
        ("annulus-elastic" | "annulus-elastic-compact" | "annulus-elastic-map", false) => {
            vec![24, 32, 48, 64, 72, 96, 128]
        }
        ("annulus-elastic" | "annulus-elastic-compact" | "annulus-elastic-map", true) => {
            vec![24, 32, 48, 64]
        }
        (
            "annulus-elastic-5mm"
            | "annulus-elastic-5mm-upwind"
            | "annulus-elastic-5mm-tvd"
            | "annulus-elastic-5mm-map",
            false,
        ) => vec![32, 48, 64, 96],
        (
            "annulus-elastic-5mm"
            | "annulus-elastic-5mm-upwind"
            | "annulus-elastic-5mm-tvd"
            | "annulus-elastic-5mm-map",
            true,
        ) => vec![32, 48],
        ("annulus-fluid", false) => vec![16, 24, 32, 48, 64, 80],
        ("annulus-fluid", true) => vec![16, 20, 24, 32],
        (c, false) if c.starts_with("annulus-paper-fluid-") => vec![64, 128, 256, 512],
        (c, true) if c.starts_with("annulus-paper-fluid-") => vec![32, 64, 128],
        ("kv-annulus", false) => vec![16, 24, 32, 48, 64, 80],
        ("kv-annulus", true) => vec![16, 24, 32, 48],
        ("couette-sandwich", false) => vec![16, 32, 64, 128],
        ("couette-sandwich", true) => vec![8, 16, 32, 64],
        ("couette-sandwich-midcell", false) => vec![15, 31, 63, 127],
        ("couette-sandwich-midcell", true) => vec![9, 17, 33, 65],
        ("slab-3d", false) => vec![32, 48],
        ("slab-3d", true) => vec![24],
        ("galilean", false) => vec![64],
        ("galilean", true) => vec![32],
        ("cavity-disc", false) => vec![32, 64, 128],
        ("cavity-disc", true) => vec![32, 64],
        ("translation" | "vortex-T2" | "vortex-T8" | "zalesak", false) => vec![32, 64, 128, 256],
        ("translation" | "vortex-T2" | "vortex-T8" | "zalesak", true) => vec![32, 64, 128],
        _ => vec![],
    }
}

/// Observed order of convergence over a whole sequence of resolutions: the
/// least-squares slope of ln E against ln N, negated, over every `(N, E)` point.
pub fn fitted_order(points: &[(usize, f64)]) -> f64 {
    let pts: Vec<(f64, f64)> = points
        .iter()
        .map(|&(n, e)| ((n as f64).ln(), e.ln()))
        .collect();
    let k = pts.len() as f64;
    let (sx, sy) = pts.iter().fold((0.0, 0.0), |(a, b), p| (a + p.0, b + p.1));
    let (mx, my) = (sx / k, sy / k);
    let num: f64 = pts.iter().map(|p| (p.0 - mx) * (p.1 - my)).sum();
    let den: f64 = pts.iter().map(|p| (p.0 - mx).powi(2)).sum();
    -num / den
}

/// [`fitted_order`] of the errors `e` at the resolutions `ns` (same length).
pub fn fitted_order_over(ns: &[usize], e: &[f64]) -> f64 {
    let pts: Vec<(usize, f64)> = ns.iter().copied().zip(e.iter().copied()).collect();
    fitted_order(&pts)
}

/// Fills `observed_order` between consecutive resolutions of the same case and error.
pub fn fill_orders(rows: &mut [Row]) {
    for i in 0..rows.len() {
        let prev = (0..i).rev().find(|&j| {
            rows[j].case == rows[i].case
                && rows[j].scheme == rows[i].scheme
                && rows[j].error_name == rows[i].error_name
        });
        if let Some(j) = prev {
            let (e0, e1) = (rows[j].error, rows[i].error);
            let (n0, n1) = (rows[j].cells as f64, rows[i].cells as f64);
            if e0 > 0.0 && e1 > 0.0 && n1 != n0 {
                rows[i].observed_order = Some((e0 / e1).ln() / (n1 / n0).ln());
            }
        }
    }
}

/// verification.csv text.
pub fn csv(rows: &[Row]) -> String {
    let mut s =
        String::from("case,scheme,cells,steps,dt_s,wall_s,error_name,error,observed_order\n");
    for r in rows {
        s.push_str(&format!(
            "{},{},{},{},{:.6e},{:.4},{},{:.6e},{}\n",
            r.case,
            r.scheme,
            r.cells,
            r.steps,
            r.dt_s,
            r.wall_s,
            r.error_name,
            r.error,
            r.observed_order
                .map_or(String::new(), |p| format!("{p:.3}"))
        ));
    }
    s
}

/// report.md text.
pub fn report(rows: &[Row], quick: bool) -> String {
    let mut s = format!(
        "# EulerBush verification{}\n\nGenerated by `eulerbush verify{}`. Errors against the exact solutions of REFERENCE.md; \
observed order p = ln(e_coarse / e_fine) / ln(N_fine / N_coarse) between consecutive resolutions.\n\n\
| case | scheme | cells | steps | dt (s) | wall (s) | error | value | order | detail |\n|---|---|---|---|---|---|---|---|---|---|\n",
        if quick { " (quick)" } else { "" },
        if quick { " --quick" } else { "" }
    );
    for r in rows {
        s.push_str(&format!(
            "| {} | {} | {} | {} | {:.3e} | {:.2} | {} | {:.3e} | {} | {} |\n",
            r.case,
            r.scheme,
            r.cells,
            r.steps,
            r.dt_s,
            r.wall_s,
            r.error_name,
            r.error,
            r.observed_order.map_or("-".into(), |p| format!("{p:.2}")),
            r.detail
        ));
    }
    s.push_str(&fitted_orders_table(rows));
    s.push_str(&cost_table(rows));
    s.push_str("\n![error against run time](error_vs_runtime.png)\n");
    s
}

/// The grid-alignment class of a resolution. The annulus cases (a = 10 mm, b = 30 mm,
/// centred in a 64 mm box of N cells) are cut by the grid according to where a / h = 5 N /
/// 32 falls between two nodes (b / h = 3 a / h then follows), measured from the centre,
/// which is a node for even N and mid-cell for odd N: "on nodes" (rows of nodes on both
/// surfaces, N a multiple of 32), "half a cell off" (N = 16, 48, 80, ...), or the offset of
/// a / h in 64ths of a cell. Their errors are comparable only within a class. The other
/// cases have one class.
pub fn alignment_class(case: &str, cells: usize) -> String {
    let annulus = case.starts_with("annulus") || case == "kv-annulus" || case == "slab-3d";
    if !annulus {
        return "all".into();
    }
    // a / h past the last node, in 64ths of a cell
    let odd = if cells % 2 == 1 { 32 } else { 0 };
    match (10 * cells + odd) % 64 {
        0 => "on nodes".into(),
        32 => "half a cell off".into(),
        r => format!("a/h off by {r}/64"),
    }
}

/// The rows of one convergence sequence: one case, scheme, error and alignment class.
struct Sequence {
    case: String,
    scheme: String,
    error: String,
    class: String,
    /// (cells, error) in the rows' order.
    points: Vec<(usize, f64)>,
}

fn sequences(rows: &[Row]) -> Vec<Sequence> {
    let mut out: Vec<Sequence> = vec![];
    for r in rows {
        let class = alignment_class(&r.case, r.cells);
        match out.iter_mut().find(|g| {
            g.case == r.case && g.scheme == r.scheme && g.error == r.error_name && g.class == class
        }) {
            Some(g) => g.points.push((r.cells, r.error)),
            None => out.push(Sequence {
                case: r.case.clone(),
                scheme: r.scheme.clone(),
                error: r.error_name.clone(),
                class,
                points: vec![(r.cells, r.error)],
            }),
        }
    }
    out
}

/// Markdown: the observed order fitted over each whole sequence of one alignment class
/// (least squares of ln E on ln N), where it has three or more resolutions.
pub fn fitted_orders_table(rows: &[Row]) -> String {
    let mut s = String::from(
        "\n## Fitted orders\n\nLeast-squares slope of ln E against ln N over every resolution of one \
         alignment class (three or more; errors at round-off and conservation checks left out).\n\n\
         | case | scheme | error | class | resolutions | fitted order |\n|---|---|---|---|---|---|\n",
    );
    for q in sequences(rows) {
        let p = &q.points;
        if p.len() < 3
            || q.error == "mass"
            || q.error == "invariance"
            || p.iter().any(|p| p.1.is_nan() || p.1 <= 1e-14)
        {
            continue;
        }
        let ns: Vec<String> = p.iter().map(|p| p.0.to_string()).collect();
        s.push_str(&format!(
            "| {} | {} | {} | {} | {} | {:.2} |\n",
            q.case,
            q.scheme,
            q.error,
            q.class,
            ns.join(", "),
            fitted_order(p)
        ));
    }
    s
}

/// The relative errors for which "1 %" has a meaning (the loss factor is w C / K, whose
/// exact value is 0: a share of K).
const RELATIVE_ERRORS: &[&str] = &[
    "K_rel",
    "C_rel",
    "Z_rel",
    "u_L2",
    "K_3d_vs_2d",
    "loss_factor",
    "area_rel",
];

/// Markdown: for each case and relative error, the cheapest run (least wall time, any
/// scheme and resolution) that reaches 1 %, 5 % and 10 %.
pub fn cost_table(rows: &[Row]) -> String {
    let mut s = String::from(
        "\n## Cheapest setting for 1, 5 and 10 %\n\nThe run with the least wall time whose error is \
         at most the target (cells, scheme, wall time); `-`: no run reached it.\n\n\
         | case | error | 10 % | 5 % | 1 % |\n|---|---|---|---|---|\n",
    );
    let mut keys: Vec<(String, String)> = vec![];
    for r in rows {
        let k = (r.case.clone(), r.error_name.clone());
        if RELATIVE_ERRORS.contains(&r.error_name.as_str()) && !keys.contains(&k) {
            keys.push(k);
        }
    }
    for (case, err) in keys {
        let cell = |target: f64| {
            rows.iter()
                .filter(|r| r.case == case && r.error_name == err && r.error <= target)
                .min_by(|a, b| a.wall_s.total_cmp(&b.wall_s))
                .map_or("-".to_string(), |r| {
                    format!("{} cells, {}, {:.1} s", r.cells, r.scheme, r.wall_s)
                })
        };
        s.push_str(&format!(
            "| {case} | {err} | {} | {} | {} |\n",
            cell(0.1),
            cell(0.05),
            cell(0.01)
        ));
    }
    s
}

/// `eulerbush verify`: runs the cases, writes verification.csv, report.md, error_vs_runtime.png.
pub fn run_cli(quick: bool, out: &Path, cases: &[String]) -> Result<()> {
    let list: Vec<String> = if cases.is_empty() {
        CASES.iter().map(|s| s.to_string()).collect()
    } else {
        cases.to_vec()
    };
    for c in &list {
        if !CASES.contains(&c.as_str()) {
            return Err(Error::Invalid(format!(
                "--cases: unknown case `{c}`; known: {}",
                CASES.join(", ")
            )));
        }
    }
    crate::output::ensure_dir(out)?;
    let mut rows = vec![];
    for case in &list {
        for n in resolutions(case, quick) {
            let r = run_case(case, n)?;
            for row in &r {
                eprintln!(
                    "{:<26} {:>4} cells  {:<12} {:.3e}  ({:.1} s)  {}",
                    row.case, row.cells, row.error_name, row.error, row.wall_s, row.detail
                );
            }
            rows.extend(r);
            fill_orders(&mut rows);
            std::fs::write(out.join("verification.csv"), csv(&rows))
                .map_err(|e| Error::io(out.join("verification.csv"), e))?;
        }
    }
    std::fs::write(out.join("report.md"), report(&rows, quick))
        .map_err(|e| Error::io(out.join("report.md"), e))?;
    let mut series: Vec<Series> = vec![];
    // volume changes are conservation checks at round-off, not errors bought with run time
    for r in rows.iter().filter(|r| r.error_name != "mass") {
        let label = format!("{} {} ({})", r.case, r.error_name, r.scheme);
        match series.iter_mut().find(|s| s.label == label) {
            Some(s) => s.points.push((r.wall_s, r.error)),
            None => series.push(Series {
                label,
                points: vec![(r.wall_s, r.error)],
            }),
        }
    }
    series.retain(|s| s.points.len() > 1);
    if !series.is_empty() {
        plot::error_vs_runtime(
            &out.join("error_vs_runtime.png"),
            "EulerBush: error against run time",
            &series,
        )?;
    }
    println!("wrote {}", out.join("verification.csv").display());
    Ok(())
}

/// Volume-fraction transport cases of REFERENCE.md section 3 (and a plain translation),
/// on the unit square with prescribed, discretely divergence-free face velocities.
pub mod vof {
    use super::Row;
    use crate::grid::Grid;
    use crate::scene::schema::Scheme;
    use crate::scene::shapes::disc_rect_area;
    use crate::step::interface::{InterfaceWork, RigidShapes, Transport};
    use std::f64::consts::PI;
    use std::time::Instant;

    /// A prescribed flow: stream function psi(x, y, t), u = dpsi/dy, v = -dpsi/dx.
    #[derive(Debug, Clone, Copy)]
    pub enum Flow {
        /// Uniform (u, v) in a periodic box.
        Translation([f64; 2]),
        /// Rider and Kothe's single vortex with period T.
        Vortex(f64),
        /// Rigid rotation about (0.5, 0.5), one revolution per unit time, inside the circle
        /// inscribed in the box (at rest outside it).
        Rotation,
        /// Periodic shear u = sin(2 pi y) cos(pi t / T), v = 0, reversing at T/2.
        Shear(f64),
    }

    impl Flow {
        fn psi(&self, x: f64, y: f64, t: f64) -> f64 {
            match *self {
                Flow::Translation(u) => u[0] * y - u[1] * x,
                Flow::Vortex(tp) => {
                    (PI * x).sin().powi(2) * (PI * y).sin().powi(2) * (PI * t / tp).cos() / PI
                }
                // rigid inside the inscribed circle, at rest outside it: psi is constant on
                // the box's walls, so no face there carries a flux
                Flow::Rotation => -PI * ((x - 0.5).powi(2) + (y - 0.5).powi(2)).min(0.25),
                Flow::Shear(tp) => {
                    let _ = x;
                    -(2.0 * PI * y).cos() / (2.0 * PI) * (PI * t / tp).cos()
                }
            }
        }
    }

    /// Initial shape.
    #[derive(Debug, Clone, Copy)]
    pub enum Body {
        /// Disc (centre, radius).
        Disc([f64; 2], f64),
        /// Zalesak's slotted disc: R = 0.15 at (0.5, 0.75), slot 0.05 wide up to y = 0.85.
        Zalesak,
    }

    /// Exact fraction of the body in each cell of an n x n grid on the unit square.
    pub fn paint(body: Body, n: usize) -> Vec<f64> {
        let h = 1.0 / n as f64;
        let mut f = vec![0.0; n * n];
        for j in 0..n {
            for i in 0..n {
                let (x0, y0) = (i as f64 * h, j as f64 * h);
                let (x1, y1) = (x0 + h, y0 + h);
                let a = match body {
                    Body::Disc(c, r) => {
                        disc_rect_area(r, x0 - c[0], x1 - c[0], y0 - c[1], y1 - c[1])
                    }
                    Body::Zalesak => {
                        let (c, r) = ([0.5, 0.75], 0.15);
                        let disc = disc_rect_area(r, x0 - c[0], x1 - c[0], y0 - c[1], y1 - c[1]);
                        let (sx0, sx1, sy0, sy1) =
                            (x0.max(0.475), x1.min(0.525), y0.max(0.0), y1.min(0.85));
                        let slot = if sx1 > sx0 && sy1 > sy0 {
                            disc_rect_area(r, sx0 - c[0], sx1 - c[0], sy0 - c[1], sy1 - c[1])
                        } else {
                            0.0
                        };
                        disc - slot
                    }
                };
                f[i + n * j] = (a / (h * h)).clamp(0.0, 1.0);
            }
        }
        f
    }

    /// Face Courant numbers of the flow at time t over dt (fluxes from psi differences:
    /// the discrete divergence is zero to round-off).
    fn courant(flow: Flow, n: usize, t: f64, dt: f64, cour: &mut Vec<Vec<f64>>) {
        let h = 1.0 / n as f64;
        cour.resize(2, vec![0.0; n * n]);
        for j in 0..n {
            for i in 0..n {
                let (xp, yp) = ((i + 1) as f64 * h, (j + 1) as f64 * h);
                let (x0, y0) = (i as f64 * h, j as f64 * h);
                // + x face: x = xp, y in [y0, yp]; + y face: y = yp, x in [x0, xp]
                let ux = (flow.psi(xp, yp, t) - flow.psi(xp, y0, t)) / h;
                let vy = -(flow.psi(xp, yp, t) - flow.psi(x0, yp, t)) / h;
                let wall_x = i + 1 == n && !matches!(flow, Flow::Translation(_) | Flow::Shear(_));
                let wall_y = j + 1 == n && !matches!(flow, Flow::Translation(_) | Flow::Shear(_));
                cour[0][i + n * j] = if wall_x { 0.0 } else { ux * dt / h };
                cour[1][i + n * j] = if wall_y { 0.0 } else { vy * dt / h };
            }
        }
    }

    /// Result of one transport run.
    #[derive(Debug, Clone)]
    pub struct VofRun {
        /// Fractions at the start.
        pub f0: Vec<f64>,
        /// Fractions at the end.
        pub f1: Vec<f64>,
        /// Steps.
        pub steps: u64,
        /// Wall time of the stepping (s).
        pub wall_s: f64,
    }

    /// Transports `body` by `flow` from 0 to `t_end` on n x n cells at Courant number
    /// `cfl` (largest face Courant number), velocity taken at mid-step.
    pub fn run(body: Body, flow: Flow, n: usize, t_end: f64, cfl: f64) -> VofRun {
        let periodic = matches!(flow, Flow::Translation(_) | Flow::Shear(_));
        let h = 1.0 / n as f64;
        let grid = Grid::<2>::new([n, n], [h, h], [0.0, 0.0], [periodic, periodic]);
        let f0 = paint(body, n);
        let mut a0 = f0.clone();
        let mut a1: Vec<f64> = f0.iter().map(|f| 1.0 - f).collect();
        let mut work = InterfaceWork::default();
        // the largest face Courant number per unit dt (at t = 0, the flows' maximum)
        courant(flow, n, 0.0, 1.0, &mut work.cour);
        let umax = work
            .cour
            .iter()
            .flatten()
            .fold(0.0f64, |m, c| m.max(c.abs()));
        let steps = (t_end * umax / cfl).ceil().max(1.0) as u64;
        let dt = t_end / steps as f64;
        let t0 = Instant::now();
        for s in 0..steps {
            let t = s as f64 * dt;
            courant(flow, n, t + 0.5 * dt, dt, &mut work.cour);
            let tr = Transport {
                grid: &grid,
                scheme: Scheme::Upwind,
                rigid_frac: None,
                rigid: RigidShapes::default(),
                reverse: s % 2 == 1,
                normalise: false,
            };
            let mut al: Vec<&mut [f64]> = vec![&mut a0[..], &mut a1[..]];
            tr.run(&mut al, &mut [], &mut work);
        }
        VofRun {
            f0,
            f1: a0,
            steps,
            wall_s: t0.elapsed().as_secs_f64(),
        }
    }

    /// The case's body, flow and end time.
    pub fn setup(case: &str) -> Option<(Body, Flow, f64)> {
        let disc = Body::Disc([0.5, 0.75], 0.15);
        Some(match case {
            "translation" => (
                Body::Disc([0.35, 0.35], 0.15),
                Flow::Translation([1.0, 0.5]),
                2.0,
            ),
            "vortex-T2" => (disc, Flow::Vortex(2.0), 2.0),
            "vortex-T8" => (disc, Flow::Vortex(8.0), 8.0),
            "zalesak" => (Body::Zalesak, Flow::Rotation, 1.0),
            _ => return None,
        })
    }

    /// Rows `E1` (sum |f(T) - f(0)| h^2) and `mass` (signed relative volume change).
    pub fn case(case: &str, n: usize) -> Option<Vec<Row>> {
        let (body, flow, t_end) = setup(case)?;
        let r = run(body, flow, n, t_end, 0.5);
        let h2 = 1.0 / (n * n) as f64;
        let e1: f64 =
            r.f0.iter()
                .zip(&r.f1)
                .map(|(a, b)| (a - b).abs())
                .sum::<f64>()
                * h2;
        let (v0, v1): (f64, f64) = (r.f0.iter().sum(), r.f1.iter().sum());
        let mass = (v1 - v0) / v0;
        let (lo, hi) =
            r.f1.iter()
                .fold((f64::INFINITY, f64::NEG_INFINITY), |(l, u), &f| {
                    (l.min(f), u.max(f))
                });
        let row = |name: &str, err: f64| {
            Row {
            case: case.into(),
            scheme: "plic".into(),
            cells: n,
            steps: r.steps,
            dt_s: t_end / r.steps as f64,
            wall_s: r.wall_s,
            error_name: name.into(),
            error: err,
            observed_order: None,
            detail: format!(
                "E1 = {e1:.3e}, mass change {mass:.2e}, min f {lo:.1e}, max f - 1 {:.1e}, {:.0} ns/cell/step",
                hi - 1.0,
                r.wall_s * 1e9 / (r.steps as f64 * (n * n) as f64)
            ),
        }
        };
        Some(vec![row("E1", e1), row("mass", mass)])
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The annulus's classes follow a / h = 5 N / 32 from the centre: the half-off grids of
    /// the tests (16, 48, 80) share a class, and 24, 48 and 72, which the circles cut at
    /// three different offsets, do not.
    #[test]
    fn alignment_classes_follow_where_the_circles_cut_the_grid() {
        let class = |n| alignment_class("annulus-fluid", n);
        for n in [32, 64, 96, 128] {
            assert_eq!(class(n), "on nodes");
        }
        for n in [16, 48, 80, 112] {
            assert_eq!(class(n), "half a cell off");
        }
        assert_ne!(class(24), class(72));
        assert_ne!(class(24), class(48));
        // odd N: the centre is mid-cell, so the circles sit a / h + 1/2 past a node
        // (33 cells: 5.156 + 0.5, 42/64 of a cell)
        assert_eq!(class(33), "a/h off by 42/64");
        assert_eq!(class(24), alignment_class("kv-annulus", 24));
        assert_eq!(alignment_class("zalesak", 24), "all");
    }
}
