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
    "annulus-fluid",
    "kv-annulus",
    "couette-sandwich",
    "couette-sandwich-midcell",
    "slab-3d",
    "galilean",
];

fn run_scene(scene: &Scene) -> Result<crate::Outputs> {
    Simulation::new(scene)?.run(&mut |_, _| {})
}

fn scheme_of(scene: &Scene) -> String {
    format!("{:?}", scene.solver.scheme).to_lowercase()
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
    let base = Row {
        case: "annulus-elastic".into(),
        scheme: scheme_of(&sc),
        cells: o.cells,
        steps: o.steps,
        dt_s: o.dt_mean,
        wall_s: o.wall_s,
        error_name: "K_rel".into(),
        error: (fit.k / ke - 1.0).abs(),
        observed_order: None,
        detail: format!(
            "K = {:.5e}, exact {:.5e}, C = {:.4e}, r2 = {:.6}",
            fit.k, ke, fit.c, fit.r2
        ),
    };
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
    Ok(vec![Row {
        case: "annulus-fluid".into(),
        scheme: scheme_of(&sc),
        cells: o.cells,
        steps: o.steps,
        dt_s: o.dt_mean,
        wall_s: o.wall_s,
        error_name: "C_rel".into(),
        error: (fit.c / ce - 1.0).abs(),
        observed_order: None,
        detail: format!(
            "C = {:.5e}, exact {:.5e}; K = {:.4e}, exact {:.4e}; r2 = {:.6}",
            fit.c, ce, fit.k, ke, fit.r2
        ),
    }])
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
    Ok(vec![Row {
        case: "kv-annulus".into(),
        scheme: scheme_of(&sc),
        cells: o.cells,
        steps: o.steps,
        dt_s: o.dt_mean,
        wall_s: o.wall_s,
        error_name: "Z_rel".into(),
        error: err,
        observed_order: None,
        detail: format!(
            "K = {:.5e} (exact {:.5e}), C = {:.5e} (exact {:.5e}), |k| b = {:.2}",
            fit.k,
            ke,
            fit.c,
            ce,
            w * (rho / (g * g + (w * mu).powi(2)).sqrt()).sqrt() * b
        ),
    }])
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
            let t = sim.time;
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

/// Runs one case at one resolution.
pub fn run_case(case: &str, cells: usize) -> Result<Vec<Row>> {
    match case {
        "annulus-elastic" => annulus_elastic(cells, &[]),
        "annulus-fluid" => annulus_fluid(cells, &[]),
        "kv-annulus" => kv_annulus(cells, &[]),
        "couette-sandwich" | "couette-sandwich-midcell" => sandwich(cells, &[]),
        "slab-3d" => slab_3d(cells, &[]),
        "galilean" => galilean(cells),
        _ => Err(Error::Invalid(format!(
            "unknown verification case `{case}`; known: {}",
            CASES.join(", ")
        ))),
    }
}

/// Resolutions of each case (cells along the longest side).
pub fn resolutions(case: &str, quick: bool) -> Vec<usize> {
    match (case, quick) {
        ("annulus-elastic", false) => vec![24, 32, 48, 64, 96],
        ("annulus-elastic", true) => vec![16, 24, 32, 48],
        ("annulus-fluid", false) => vec![24, 32, 48, 64],
        ("annulus-fluid", true) => vec![16, 20, 24, 32],
        ("kv-annulus", false) => vec![24, 32, 48, 64],
        ("kv-annulus", true) => vec![16, 24, 32, 48],
        ("couette-sandwich", false) => vec![16, 32, 64, 128],
        ("couette-sandwich", true) => vec![8, 16, 32, 64],
        ("couette-sandwich-midcell", false) => vec![15, 31, 63, 127],
        ("couette-sandwich-midcell", true) => vec![9, 17, 33, 65],
        ("slab-3d", false) => vec![32, 48],
        ("slab-3d", true) => vec![24],
        ("galilean", false) => vec![64],
        ("galilean", true) => vec![32],
        _ => vec![],
    }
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
    s.push_str("\n![error against run time](error_vs_runtime.png)\n");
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
    for r in &rows {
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
