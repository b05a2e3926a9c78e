//! Scene loading, overrides and refusal of bad input, through the library and through the
//! command line (exit code 2, message naming the file or key).

use eulerbush::{Scene, Sim};
use std::process::Command;

fn cli(args: &[&str]) -> (i32, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_eulerbush"))
        .args(args)
        .output()
        .expect("run eulerbush");
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

fn refused(args: &[&str], needles: &[&str]) {
    let (code, _, err) = cli(args);
    assert_eq!(code, 2, "{args:?}: expected exit 2, stderr: {err}");
    for n in needles {
        assert!(err.contains(n), "{args:?}: stderr lacks `{n}`: {err}");
    }
}

#[test]
fn presets_load_and_round_trip_through_show() {
    for p in eulerbush::scene::PRESETS {
        let sc = Scene::load(p.name, &[]).unwrap();
        assert_eq!(sc.name, p.name);
        assert_eq!(sc.drive.as_ref().map_or(3.0, |d| d.periods), 3.0);
        // what `show` prints loads back to the same scene
        let (code, text, _) = cli(&["show", p.name]);
        assert_eq!(code, 0);
        let back = Scene::from_toml("shown", &text, &[]).unwrap();
        assert_eq!(back, sc);
        // and so does the serialised scene
        let again = Scene::from_toml("ser", &sc.to_toml(), &[]).unwrap();
        assert_eq!(again, sc);
    }
    let (code, text, _) = cli(&["presets"]);
    assert_eq!(code, 0);
    for name in ["annulus-elastic", "annulus-fluid", "couette-sandwich"] {
        assert!(text.contains(name));
    }
}

#[test]
fn overrides_by_dotted_path() {
    let sc = Scene::load(
        "annulus-elastic",
        &[
            "grid.cells=40".into(),
            "drive.frequency=300".into(), // integer where a float is expected
            "materials.rubber.shear_modulus=2e7".into(),
            "dimension=3".into(),
        ],
    )
    .unwrap();
    assert_eq!(sc.grid.cells, eulerbush::scene::Cells::Longest(40));
    assert_eq!(sc.drive.as_ref().unwrap().frequency, 300.0);
    assert_eq!(sc.materials["rubber"].shear_modulus, Some(2e7));
    assert_eq!(sc.dimension, 3);
}

#[test]
fn bad_input_is_refused_with_the_key() {
    refused(
        &["run", "annulus-elastic", "--set", "grid.celss=3"],
        &["annulus-elastic", "grid", "celss"],
    );
    refused(
        &[
            "run",
            "annulus-elastic",
            "--set",
            "materials.rubber.density=\"heavy\"",
        ],
        &["materials.rubber.density"],
    );
    refused(
        &[
            "run",
            "annulus-elastic",
            "--set",
            "materials.rubber.density=nan",
        ],
        &["materials.rubber.density", "finite"],
    );
    refused(
        &["run", "annulus-elastic", "--set", "drive.amplitude=inf"],
        &["drive.amplitude", "finite"],
    );
    refused(
        &[
            "run",
            "annulus-elastic",
            "--set",
            "materials.rubber.density=-1000",
        ],
        &["materials.rubber.density", "positive"],
    );
    refused(
        &[
            "run",
            "annulus-elastic",
            "--set",
            "materials.rubber.shear_modulus=0",
        ],
        &["shear_modulus"],
    );
    refused(
        &["run", "annulus-elastic", "--set", "shaft.radius=0.031"],
        &["shaft.radius", "overlaps the housing"],
    );
    refused(
        &["run", "annulus-elastic", "--set", "grid.cells=8"],
        &["grid.cells", "too coarse"],
    );
    refused(
        &[
            "run",
            "annulus-elastic",
            "--set",
            "time.dt_max=1e-9",
            "--set",
            "time.dt_floor=1e-8",
        ],
        &["time.dt_max", "time.dt_floor"],
    );
    refused(
        &["run", "annulus-elastic", "--set", "dimension=4"],
        &["dimension"],
    );
    refused(
        &["run", "annulus-elastic", "--set", "grid.cells=96.5"],
        &["grid.cells"],
    );
    refused(
        &[
            "run",
            "annulus-fluid",
            "--set",
            "solver.viscous_pass_tolerance=1",
        ],
        &["solver.viscous_pass_tolerance", "0 < tolerance < 1"],
    );
    refused(
        &["run", "annulus-fluid", "--set", "solver.viscous_passes=0"],
        &["solver.viscous_passes", "at least 1"],
    );
    refused(
        &["run", "annulus-elastic", "--set", "solver.node_snap=-0.1"],
        &["solver.node_snap", "0 <= snap <= 0.5", "-0.1"],
    );
    for f in ["-0.1", "1.5"] {
        refused(
            &[
                "run",
                "annulus-elastic",
                "--set",
                &format!("solver.map_min_fraction={f}"),
            ],
            &[
                "solver.map_min_fraction",
                "0 <= fraction <= 1",
                &format!("got {f}"),
            ],
        );
    }
    for g in ["0", "9"] {
        refused(
            &[
                "run",
                "annulus-elastic",
                "--set",
                &format!("solver.poisson_guesses={g}"),
            ],
            &[
                "solver.poisson_guesses",
                "1 <= guesses <= 8",
                &format!("got {g}"),
            ],
        );
    }
    // the reference map: one neo-hookean material (beside any fluids), the concentrated rule
    refused(
        &[
            "run",
            "bush-model1",
            "--set",
            "solver.strain=\"reference-map\"",
            "--set",
            "materials.fluid.model=\"neo-hookean\"",
            "--set",
            "materials.fluid.shear_modulus=1e6",
        ],
        &[
            "solver.strain",
            "exactly one neo-hookean",
            "2 of them",
            "rubber, fluid",
        ],
    );
    refused(
        &[
            "run",
            "annulus-fluid",
            "--set",
            "solver.strain=\"reference-map\"",
        ],
        &["solver.strain", "neo-hookean"],
    );
    refused(
        &[
            "run",
            "annulus-elastic",
            "--set",
            "solver.strain=\"reference-map\"",
            "--set",
            "solver.cut_cell=\"voigt\"",
        ],
        &["solver.cut_cell", "concentrated"],
    );
    refused(
        &["run", "annulus-elastic", "--set", "solver.strain=\"map\""],
        &["solver.strain", "reference-map"],
    );
    refused(
        &[
            "run",
            "annulus-elastic",
            "--set",
            "solver.strain=\"reference-map\"",
            "--set",
            "boundary.y_max={type=\"moving_wall\", velocity=[1.0, 0.0], frequency=0.0}",
        ],
        &["boundary.y_max", "moving walls"],
    );
    refused(&["run", "no-such-preset"], &["no-such-preset"]);
    refused(
        &["run", "annulus-elastic", "--set", "novalue"],
        &["KEY=VALUE"],
    );
    // a scene file with an error names the file
    let dir = std::env::temp_dir().join(format!("eulerbush-scene-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let f = dir.join("bad.toml");
    let text = eulerbush::scene::preset_text("annulus-fluid")
        .unwrap()
        .replace("viscosity = 100.0", "viscosity = -1.0");
    std::fs::write(&f, text).unwrap();
    refused(
        &["run", f.to_str().unwrap()],
        &["bad.toml", "materials.fluid.viscosity"],
    );
    std::fs::write(&f, "dimension = 2\n[grid\n").unwrap();
    refused(&["run", f.to_str().unwrap()], &["bad.toml", "TOML"]);
}

/// A scene builds only what it needs: no B without rubber, no fractions with one deformable
/// material, and a 2D scene carries fewer bytes per cell than its 3D slab.
#[test]
fn fields_follow_the_scene() {
    let names = |scene: &str, sets: &[&str]| {
        let sets: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
        let sc = Scene::load(scene, &sets).unwrap();
        let sim = Sim::<2>::new(&sc).unwrap();
        (
            sim.fields
                .inventory(&sim.mats)
                .into_iter()
                .map(|(n, _)| n)
                .collect::<Vec<_>>(),
            sim.bytes_per_cell().0,
        )
    };
    let (fluid, fluid_b) = names("annulus-fluid", &[]);
    assert!(
        fluid
            .iter()
            .all(|n| !n.starts_with("B_") && !n.starts_with("fraction_")),
        "{fluid:?}"
    );
    let (rubber, rubber_b) = names("annulus-elastic", &[]);
    assert!(rubber.iter().any(|n| n.starts_with("B_rubber")));
    assert!(
        rubber.iter().all(|n| !n.starts_with("fraction_")),
        "{rubber:?}"
    );
    assert!(fluid_b < rubber_b);
    let (sandwich, _) = names("couette-sandwich", &[]);
    assert!(sandwich.iter().any(|n| n.starts_with("fraction_")));
    assert!(
        sandwich.iter().all(|n| !n.starts_with("phi_")),
        "{sandwich:?}"
    );
    let sc3 = Scene::load("annulus-elastic", &["dimension=3".into()]).unwrap();
    let s3 = Sim::<3>::new(&sc3).unwrap();
    assert!(s3.bytes_per_cell().0 > rubber_b);
    assert!(
        s3.bytes_per_cell().1
            > Sim::<2>::new(&Scene::load("annulus-elastic", &[]).unwrap())
                .unwrap()
                .bytes_per_cell()
                .1
    );
}

/// `run` writes the contract files; every column of a history row is at the same instant.
#[test]
fn run_writes_history_and_summary() {
    let dir = std::env::temp_dir().join(format!("eulerbush-run-{}", std::process::id()));
    let (code, _, err) = cli(&[
        "run",
        "annulus-elastic",
        "--set",
        "grid.cells=16",
        "--set",
        "drive.periods=2",
        "--set",
        "drive.ramp_periods=0",
        "--out",
        dir.to_str().unwrap(),
        "--quiet",
    ]);
    assert_eq!(code, 0, "{err}");
    let hist = std::fs::read_to_string(dir.join("history.csv")).unwrap();
    let mut lines = hist.lines();
    assert!(lines
        .next()
        .unwrap()
        .starts_with("time_s,shaft_x_m,shaft_y_m,shaft_vx_m_s,shaft_vy_m_s,force_x_N,force_y_N"));
    let (amp, w) = (1e-4, 2.0 * std::f64::consts::PI * 200.0);
    let mut rows: Vec<Vec<f64>> = vec![];
    for l in lines {
        let v: Vec<f64> = l.split(',').map(|x| x.parse().unwrap()).collect();
        assert!((v[1] - amp * (w * v[0]).sin()).abs() < 1e-12);
        assert!((v[3] - amp * w * (w * v[0]).cos()).abs() < 1e-9);
        rows.push(v);
    }
    let n = rows.len();
    assert!(n >= 2 * 256 - 2, "{n} rows");
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap();
    for key in [
        "K_N_per_m",
        "C_Ns_per_m",
        "r2",
        "cells",
        "steps",
        "dt_s",
        "wall_s",
        "ns_per_cell_step",
        "bytes_per_cell",
        "fields",
    ] {
        assert!(s.get(key).is_some(), "summary lacks {key}");
    }
    assert_eq!(s["cells"].as_u64(), Some(16));
    // the force column is at its row's instant: K and C fitted from the history's rows of
    // the second period match the summary's (fitted from every step at its own instant).
    // A force one step late would move K dt (four times this C at 16 cells) into C.
    let (k, c, dt) = (
        s["K_N_per_m"].as_f64().unwrap(),
        s["C_Ns_per_m"].as_f64().unwrap(),
        s["dt_s"].as_f64().unwrap(),
    );
    // K against the exact 4.207e9 N/m per m (REFERENCE.md): 9 % low at this coarse grid;
    // tests/verification.rs checks its convergence
    assert!((k / 4.207e9 - 1.0).abs() < 0.15, "K = {k}");
    let mut fit = eulerbush::identify::FitSums::default();
    for r in rows.windows(2).filter(|r| r[0][0] >= 1.0 / 200.0 - 1e-12) {
        fit.add(r[0][1], r[0][3], r[0][5], r[1][0] - r[0][0]);
    }
    let h = fit.solve().unwrap();
    assert!((h.k / k - 1.0).abs() < 0.01, "{} vs {k}", h.k);
    assert!(
        (h.c - c).abs() < 0.1 * k * dt,
        "{} vs {c}, K dt = {}",
        h.c,
        k * dt
    );
    std::fs::remove_dir_all(&dir).ok();
}

/// `sweep` runs the scene at each frequency and writes kc.csv with one row per frequency.
#[test]
fn sweep_writes_kc_csv() {
    let dir = std::env::temp_dir().join(format!("eulerbush-sweep-{}", std::process::id()));
    let (code, _, err) = cli(&[
        "sweep",
        "annulus-elastic",
        "--freq",
        "100,200",
        "--set",
        "grid.cells=16",
        "--set",
        "drive.periods=2",
        "--out",
        dir.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{err}");
    let kc = std::fs::read_to_string(dir.join("kc.csv")).unwrap();
    let mut lines = kc.lines();
    // the contract's columns first, in order; more follow
    assert!(lines
        .next()
        .unwrap()
        .starts_with("freq_hz,K_N_per_m,C_Ns_per_m,r2,wall_s,"));
    let rows: Vec<Vec<f64>> = lines
        .map(|l| l.split(',').take(5).map(|x| x.parse().unwrap()).collect())
        .collect();
    assert_eq!(rows.len(), 2);
    assert_eq!(rows[0][0], 100.0);
    assert_eq!(rows[1][0], 200.0);
    // a stiff elastic annulus far below resonance: K barely depends on frequency
    assert!(rows.iter().all(|r| r[1] > 3e9 && r[3] > 0.999), "{rows:?}");
    assert!((rows[0][1] / rows[1][1] - 1.0).abs() < 0.02, "{rows:?}");
    let (code, _, err) = cli(&["sweep", "annulus-elastic", "--freq", "-5"]);
    assert_eq!(code, 2, "{err}");
    std::fs::remove_dir_all(&dir).ok();
}

/// The time step resolves the drive: the paper's thin, light fluid (500 kg/m^3,
/// 7.7 mPa s) in the annulus at 300 Hz and 0.01 mm has material and advective limits far
/// above the period (before, 3 periods took 2 steps of 5 ms and gave r2 = 0). With
/// `time.steps_per_period` (100) it takes 100 steps a period, the fit describes the force
/// (r2 > 0.999), and K is within 5 % of the exact -7.164e5 N/m per m (REFERENCE.md; C, the
/// Stokes layer of 0.13 mm, is not resolved at 64 cells and not checked here).
#[test]
fn the_time_step_resolves_the_drive() {
    let sets = [
        "grid.cells=64",
        "drive.amplitude=1e-5",
        "materials.fluid.viscosity=7.7e-3",
        "materials.fluid.density=500",
        "drive.frequency=300",
    ]
    .map(String::from);
    let sc = Scene::load("annulus-fluid", &sets).unwrap();
    let mut sim = Sim::<2>::new(&sc).unwrap();
    let o = sim.run(&mut |_, _| {}).unwrap();
    assert!(o.steps >= 300, "{} steps", o.steps);
    assert!(o.stats.dt_max <= 1.0 / 300.0 / 100.0 * (1.0 + 1e-12));
    let f = o.fit.unwrap();
    assert!(f.r2 > 0.999, "{f:?}");
    assert!((f.k / -7.164e5 - 1.0).abs() < 0.05, "{f:?}");
    let (code, _, err) = cli(&["run", "annulus-fluid", "--set", "time.steps_per_period=2"]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("time.steps_per_period"), "{err}");
}

/// A Gauss-point B with det B <= 0 is no deformation: normalising it is impossible, so
/// the step fails with a message that says why, and it is counted
/// (`transport.b_det_nonpositive` in summary.json) instead of skipped without a word. A
/// healthy run counts none.
#[test]
fn a_b_with_nonpositive_determinant_fails_the_step() {
    let sc = Scene::load(
        "annulus-elastic",
        &["grid.cells=16".into(), "time.end=2e-5".into()],
    )
    .unwrap();
    let mut sim = Sim::<2>::new(&sc).unwrap();
    let o = sim.run(&mut |_, _| {}).unwrap();
    assert_eq!(o.stats.b_det_nonpositive, 0);
    let mut sim = Sim::<2>::new(&sc).unwrap();
    // one cell's B mirrored (det -1) in the middle of the rubber
    sim.set_b(0, |x| {
        if (x[0] - 0.02).abs() < 1.5e-3 && x[1].abs() < 1.5e-3 {
            vec![-1.0, 1.0, 0.0]
        } else {
            vec![1.0, 1.0, 0.0]
        }
    });
    let dt = sim.stable_dt();
    let e = sim.step_dt(dt).unwrap_err().to_string();
    assert!(e.contains("lost their positive determinant"), "{e}");
    assert!(sim.stats.b_det_nonpositive > 0);
}

/// The bush's fluid cells hold round-off traces of rubber (1e-22); before B was left
/// alone there, the fluid's shear piled up in their B without bound (1e8 after two
/// periods) until its determinant was lost to round-off: 1755 such Gauss points in two
/// periods at 64 cells. A cell without rubber now keeps its B, and none is lost.
#[test]
fn traces_of_rubber_in_the_fluid_keep_a_bounded_b() {
    let sc = Scene::load(
        "bush-model1",
        &["grid.cells=48".into(), "drive.periods=1.5".into()],
    )
    .unwrap();
    let mut sim = Sim::<2>::new(&sc).unwrap();
    sim.run(&mut |_, _| {}).unwrap();
    assert_eq!(sim.stats.b_det_nonpositive, 0);
    // every Gauss-point B is a bounded deformation: trace well below the 1e8 of the
    // traces' B before the fix (|B| of the rubber at 5 mm stays near 1)
    let worst = sim.max_b_trace(0);
    assert!(worst < 1e3, "largest trace of B {worst:e}");
}

/// A pressure solve that stops above its tolerance (here the iteration cap of 1 against a
/// tolerance of 1e-12) is counted with its worst residual (summary.json
/// `poisson_unconverged_solves`, `poisson_residual_worst`, and a warning from `run`), not
/// passed over; a default run has none. Above `solver.poisson_fail_residual` (default
/// 1e-2; one iteration ends near 0.16) the run stops with exit 1 and a message naming the
/// key, and what it computed up to then is still written (history.csv, summary.json with
/// the error).
#[test]
fn unconverged_pressure_solves_are_counted_or_fail() {
    let base = ["grid.cells=16".to_string(), "time.end=2e-5".to_string()];
    let sc = Scene::load("annulus-elastic", &base).unwrap();
    let o = Sim::<2>::new(&sc).unwrap().run(&mut |_, _| {}).unwrap();
    assert_eq!(
        (o.stats.poisson_unconverged, o.stats.poisson_residual_worst),
        (0, 0.0)
    );
    let mut sets = base.to_vec();
    sets.push("solver.poisson_max_iterations=1".into());
    sets.push("solver.poisson_tolerance=1e-12".into());
    let mut lenient = sets.clone();
    lenient.push("solver.poisson_fail_residual=1".into());
    let sc = Scene::load("annulus-elastic", &lenient).unwrap();
    let o = Sim::<2>::new(&sc).unwrap().run(&mut |_, _| {}).unwrap();
    assert!(o.stats.poisson_unconverged >= o.steps, "{:?}", o.stats);
    assert!(o.stats.poisson_residual_worst > 1e-2);
    let dir = std::env::temp_dir().join(format!("eulerbush-unconv-{}", std::process::id()));
    let d = dir.to_str().unwrap().to_string();
    let args_for = |sets: &[String]| {
        let mut a: Vec<String> = ["run", "annulus-elastic", "--quiet", "--out", &d]
            .map(String::from)
            .to_vec();
        for s in sets {
            a.push("--set".into());
            a.push(s.clone());
        }
        a
    };
    let a = args_for(&lenient);
    let (code, _, err) = cli(&a.iter().map(|s| s.as_str()).collect::<Vec<_>>());
    assert_eq!(code, 0, "{err}");
    assert!(
        err.contains("pressure solves ended above their tolerance"),
        "{err}"
    );
    // at the default fail residual the same run stops, and says why
    let a = args_for(&sets);
    let (code, _, err) = cli(&a.iter().map(|s| s.as_str()).collect::<Vec<_>>());
    assert_eq!(code, 1, "{err}");
    assert!(err.contains("solver.poisson_fail_residual"), "{err}");
    let summary = std::fs::read_to_string(dir.join("summary.json")).unwrap();
    assert!(summary.contains("\"error\": \"solver failure"), "{summary}");
    // the first step failed: the history has its header and no rows
    let hist = std::fs::read_to_string(dir.join("history.csv")).unwrap();
    assert!(hist.starts_with("time_s,shaft_x_m"), "{hist}");
    std::fs::remove_dir_all(&dir).ok();
}
