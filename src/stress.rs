//! `eulerbush stress`: scenes that push each axis to its extreme (stiffness, density
//! ratio, viscosity, frequency, amplitude, run length), each ending `ok` (finished, with
//! finite results that pass the case's check) or `error` (a clean error that names the
//! cause). A result that finishes but fails its check (a dynamic stiffness off the exact
//! one, a material volume that drifted) is an `error` too, with the figures: nothing
//! passes silently. A panic is caught, reported as an error and fails the suite.

use crate::error::{Error, Result};
use crate::exact;
use crate::{Outputs, Scene, Simulation};
use std::f64::consts::PI;
use std::path::Path;
use std::time::Instant;

/// What a case's result must satisfy besides finishing with finite values.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Check {
    /// An annulus with an exact dynamic stiffness Z = K + i w C: |Z - Z_exact| / |Z_exact|
    /// at most the tolerance.
    Exact(f64),
    /// No closed form: each material's volume kept within the tolerance (relative).
    Volume(f64),
    /// A purely elastic scene at large strain (no closed form): the volume kept to 1e-3
    /// and a loss factor w C / K at most the tolerance (the exact one is 0: an elastic
    /// body returns the work it receives).
    Lossless(f64),
    /// A long run: K and C of the last period against the first fitted one (relative
    /// change of |Z| at most the tolerance), volume kept to 1e-3, B bounded.
    Steady(f64),
}

/// One stress case.
#[derive(Debug, Clone)]
pub struct Case {
    /// Name in stress.csv.
    pub name: String,
    /// Preset or scene file.
    pub scene: String,
    /// `--set` overrides.
    pub sets: Vec<String>,
    /// What the result must satisfy.
    pub check: Check,
}

/// One line of stress.csv.
#[derive(Debug, Clone)]
pub struct StressRow {
    /// Case name.
    pub case: String,
    /// `ok` or `error`.
    pub outcome: String,
    /// Wall time (s).
    pub wall_s: f64,
    /// Key figures, or the error's message.
    pub detail: String,
    /// The case panicked (a bug: fails the suite).
    pub panicked: bool,
}

fn case(name: &str, scene: &str, sets: &[String], check: Check) -> Case {
    Case {
        name: name.into(),
        scene: scene.into(),
        sets: sets.to_vec(),
        check,
    }
}

/// The suite: `quick` at small grids and few periods (about a minute on one core), the
/// full one at the resolutions that resolve each extreme.
pub fn cases(quick: bool) -> Vec<Case> {
    let s = |v: &[&str]| -> Vec<String> { v.iter().map(|x| x.to_string()).collect() };
    let (c, cf) = if quick { (24, 24) } else { (48, 48) };
    let grid = format!("grid.cells={c}");
    let gridf = format!("grid.cells={cf}");
    let long = if quick { 10 } else { 100 };
    let mut v = vec![
        case(
            "shear-1e5",
            "annulus-elastic",
            &s(&[&grid, "materials.rubber.shear_modulus=1e5"]),
            Check::Exact(0.10),
        ),
        case(
            "shear-1e10",
            "annulus-elastic",
            &s(&[&grid, "materials.rubber.shear_modulus=1e10"]),
            Check::Exact(0.05),
        ),
        case(
            "light-shaft-1e-4",
            "annulus-elastic",
            &s(&[&grid, "materials.shaft.density=0.1"]),
            Check::Exact(0.05),
        ),
        case(
            "light-fluid-1e-4",
            "annulus-fluid",
            &s(&[&gridf, "materials.fluid.density=0.5"]),
            Check::Exact(0.10),
        ),
        case(
            "bush-light-fluid-1e-4",
            "bush-model1",
            &s(&[
                "grid.cells=32",
                "drive.periods=2",
                "materials.fluid.density=0.1",
            ]),
            Check::Volume(1e-3),
        ),
        case(
            "viscosity-1e-5",
            "annulus-fluid",
            &s(&[&gridf, "materials.fluid.viscosity=1e-5"]),
            Check::Exact(0.10),
        ),
        case(
            "viscosity-1e4",
            "annulus-fluid",
            &s(&[&gridf, "materials.fluid.viscosity=1e4"]),
            Check::Exact(0.05),
        ),
        case(
            "viscosity-100-implicit",
            "annulus-fluid",
            &s(&[&gridf, "solver.viscous=\"implicit\""]),
            Check::Exact(0.05),
        ),
        case(
            "viscosity-100-explicit",
            "annulus-fluid",
            &s(&[&gridf, "solver.viscous=\"explicit\""]),
            Check::Exact(0.05),
        ),
        case(
            "frequency-1hz-fluid",
            "annulus-fluid",
            &s(&[&gridf, "drive.frequency=1"]),
            Check::Exact(0.05),
        ),
        case(
            "frequency-1hz-soft-rubber",
            "annulus-elastic",
            &s(&[
                &grid,
                "drive.frequency=1",
                "materials.rubber.shear_modulus=1e5",
            ]),
            Check::Exact(0.05),
        ),
        case(
            "frequency-5khz",
            "annulus-elastic",
            &s(&[&grid, "drive.frequency=5000"]),
            Check::Exact(0.10),
        ),
        // 90 % of the 20 mm rubber wall: the 2 mm left at full stroke needs more than 4
        // cells (refused by name at the quick 64 cells; 144 in the full suite)
        case(
            "amplitude-90pct-annulus",
            "annulus-elastic",
            &s(&[
                if quick {
                    "grid.cells=64"
                } else {
                    "grid.cells=144"
                },
                "drive.amplitude=0.018",
                "drive.periods=2",
            ]),
            Check::Lossless(0.05),
        ),
        // 90 % of the bush's thinnest rubber wall (12 to 22 mm, shaft to chamber)
        case(
            "amplitude-90pct-bush",
            "bush-model1",
            &s(&["grid.cells=32", "drive.amplitude=0.009", "drive.periods=2"]),
            Check::Volume(1e-3),
        ),
        case(
            &format!("long-{long}-periods"),
            "rubber-pocket",
            &s(&[
                "grid.cells=24",
                &format!("drive.periods={long}"),
                "drive.skip_periods=1",
            ]),
            Check::Steady(0.01),
        ),
    ];
    if quick {
        // the explicit thick fluid is the slow reference of the implicit one: full only
        v.retain(|c| c.name != "viscosity-100-explicit");
    }
    v
}

/// The exact (K, C) of an annulus scene (N/m, N s/m, times the axial length), from its one
/// deformable material; None for other scenes.
pub fn annulus_exact(sc: &Scene) -> Option<(f64, f64)> {
    if !sc.name.starts_with("annulus-") {
        return None;
    }
    let d = sc.drive.as_ref()?;
    let a = sc.shaft.as_ref()?.radius;
    let b = sc.housing.as_ref()?.radius;
    let m = sc
        .materials
        .iter()
        .find(|(name, _)| name.as_str() != "shaft")
        .map(|(_, m)| m)?;
    let g = m.shear_modulus.unwrap_or(0.0);
    let (mut ke, mut ce) =
        exact::annulus_dynamic(g, m.viscosity.unwrap_or(0.0), m.density, d.frequency, a, b);
    if !(ke.is_finite() && ce.is_finite()) && g == 0.0 {
        // a Stokes layer far thinner than the gap: the potential-flow limit
        (ke, ce) = exact::annulus_potential(m.density, d.frequency, a, b);
    }
    (ke.is_finite() && ce.is_finite()).then_some((ke * sc.axial_length, ce * sc.axial_length))
}

fn judge(c: &Case, sc: &Scene, o: &Outputs) -> std::result::Result<String, String> {
    let fit = o.fit.ok_or("finished without a K/C fit")?;
    if !(fit.k.is_finite() && fit.c.is_finite() && fit.r2.is_finite()) {
        return Err(format!("non-finite fit: K = {}, C = {}", fit.k, fit.c));
    }
    let w = 2.0 * PI * sc.drive.as_ref().map_or(0.0, |d| d.frequency);
    let vol = o
        .volumes
        .iter()
        .zip(&o.volumes_initial)
        .map(|(v, v0)| if *v0 > 0.0 { (v / v0 - 1.0).abs() } else { 0.0 })
        .fold(0.0, f64::max);
    let mut d = format!(
        "K = {:.4e} N/m, C = {:.4e} N s/m, r2 = {:.4}, {} steps, dt {:.2e} s, volume drift {:.1e}, pressure solves above tolerance {}, implicit steps with unconverged passes {}",
        fit.k, fit.c, fit.r2, o.steps, o.dt_mean, vol, o.stats.poisson_unconverged, o.stats.viscous_passes_unconverged
    );
    if o.viscous_implicit {
        d += &format!(
            ", implicit viscosity ({} passes and {} CG iterations a solve at most)",
            o.stats.viscous_passes_max, o.stats.viscous_iterations_max
        );
    }
    match c.check {
        Check::Exact(tol) => {
            let (ke, ce) = annulus_exact(sc).ok_or("no exact solution for this scene")?;
            let ze = ke.hypot(w * ce);
            let err = (fit.k - ke).hypot(w * (fit.c - ce)) / ze;
            d += &format!(
                ", exact K = {ke:.4e}, C = {ce:.4e}, |Z - Z_exact| / |Z_exact| = {err:.2e}"
            );
            if err.is_nan() || err > tol {
                return Err(format!("{d}: above the tolerance {tol}"));
            }
        }
        Check::Lossless(tol) => {
            let loss = (w * fit.c / fit.k).abs();
            d += &format!(", loss factor w C / K = {loss:.3e} (exact 0)");
            if vol.is_nan() || vol > 1e-3 {
                return Err(format!("{d}: volume drift above 1e-3"));
            }
            if loss.is_nan() || loss > tol {
                return Err(format!(
                    "{d}: numerical loss factor above {tol} for a purely elastic scene"
                ));
            }
        }
        Check::Volume(tol) => {
            if vol.is_nan() || vol > tol {
                return Err(format!("{d}: volume drift above {tol}"));
            }
        }
        Check::Steady(tol) => {
            let (first, last) = match (o.period_fits.first(), o.period_fits.last()) {
                (Some(a), Some(b)) if o.period_fits.len() >= 2 => (a.1, b.1),
                _ => return Err(format!("{d}: fewer than two fitted periods")),
            };
            let z0 = first.k.hypot(w * first.c);
            let dz = (last.k - first.k).hypot(w * (last.c - first.c)) / z0;
            d += &format!(
                ", |Z| change first to last period {dz:.2e} (K {:.4e} -> {:.4e}, C {:.4e} -> {:.4e})",
                first.k, last.k, first.c, last.c
            );
            if dz.is_nan() || dz > tol {
                return Err(format!("{d}: drift above {tol}"));
            }
            if vol.is_nan() || vol > 1e-3 {
                return Err(format!("{d}: volume drift above 1e-3"));
            }
        }
    }
    Ok(d)
}

/// Runs one case; never panics (a panic becomes a row with `panicked`).
pub fn run_case(c: &Case) -> StressRow {
    let t0 = Instant::now();
    let body = || -> std::result::Result<String, String> {
        let sc = Scene::load(&c.scene, &c.sets).map_err(|e| e.to_string())?;
        let o = Simulation::new(&sc)
            .and_then(|mut s| s.run(&mut |_, _| {}))
            .map_err(|e| e.to_string())?;
        judge(c, &sc, &o)
    };
    let r = std::panic::catch_unwind(std::panic::AssertUnwindSafe(body));
    let wall_s = t0.elapsed().as_secs_f64();
    let (outcome, detail, panicked) = match r {
        Ok(Ok(d)) => ("ok", d, false),
        Ok(Err(e)) => ("error", e, false),
        Err(p) => {
            let msg = p
                .downcast_ref::<String>()
                .cloned()
                .or_else(|| p.downcast_ref::<&str>().map(|s| s.to_string()))
                .unwrap_or_default();
            ("error", format!("panic: {msg}"), true)
        }
    };
    StressRow {
        case: c.name.clone(),
        outcome: outcome.into(),
        wall_s,
        detail,
        panicked,
    }
}

/// Runs `cases` (`workers` side by side, one thread each), in the given order.
pub fn run(cases: &[Case], workers: usize) -> Result<Vec<StressRow>> {
    crate::par::run_jobs(cases.len(), workers, 1, |i| run_case(&cases[i])).map_err(Error::Invalid)
}

/// Writes DIR/stress.csv (`case,outcome,wall_s,detail`).
pub fn write_csv(dir: &Path, rows: &[StressRow]) -> Result<()> {
    crate::output::ensure_dir(dir)?;
    let mut s = String::from("case,outcome,wall_s,detail\n");
    for r in rows {
        s += &format!(
            "{},{},{:.3},\"{}\"\n",
            r.case,
            r.outcome,
            r.wall_s,
            r.detail.replace('"', "'")
        );
    }
    let path = dir.join("stress.csv");
    std::fs::write(&path, s).map_err(|e| Error::io(&path, e))
}
