//! `eulerbush bench`'s figures are what they claim: the phases are disjoint parts of the
//! step, the Poisson figure is of a solve that reached its tolerance, and the pressure
//! solver meets the bound of at most 10 V-cycles at a 1000:1 contrast.

use eulerbush::bench;

#[test]
fn phases_are_parts_of_the_step() {
    let tr = bench::triad(1, 1 << 20, 3).unwrap();
    assert!(tr.gb_per_s > 0.1 && tr.gb_per_s.is_finite(), "{tr:?}");
    let spec = bench::CaseSpec {
        name: "t".into(),
        scene: "bush-model1".into(),
        sets: vec!["grid.cells=32".into()],
        warmup: 20,
        blocks: 2,
        steps: 20,
    };
    let r = bench::run_case(&spec, 1, &tr).unwrap();
    let p = r.phases;
    let sum = p.momentum + p.projection + p.advection + p.interface + p.b_source + p.shaft;
    // the phase clocks cover the step but for the bookkeeping between them
    assert!(
        sum <= r.ns_per_cell_step * 1.0001 && sum >= 0.8 * r.ns_per_cell_step,
        "phases {sum} of {}",
        r.ns_per_cell_step
    );
    assert!(r.poisson_iterations_per_step >= 1.0);
    assert_eq!(r.total_cells, 32 * 32);
}

/// The bound at the sizes: relative residual 1e-8 from zero in at most
/// 10 V-cycles at a 1000:1 density contrast, 2D 256^2 and 512^2, 3D 64^3 and 128^3.
#[test]
fn poisson_reaches_tolerance_in_few_vcycles_at_contrast_1000() {
    let tr = bench::triad(1, 1 << 20, 3).unwrap();
    for (d, n) in [(2, 256), (2, 512), (3, 64), (3, 128)] {
        let r = bench::run_poisson(d, n, 1000.0, 2, 1, &tr).unwrap();
        assert!(r.converged && r.residual <= 1e-8, "{r:?}");
        assert!(r.vcycles <= 10, "{r:?}");
    }
}

/// The JSON of `eulerbush bench` has the fields other tools read (DESIGN.md): `cases`
/// with name, dimension, cells, threads, ns_per_cell_step, phases; `poisson` with n,
/// dimension, contrast, vcycles, ns_per_unknown, tolerance.
#[test]
fn json_has_the_contract_fields() {
    let dir = std::env::temp_dir().join(format!("eulerbush-bench-{}", std::process::id()));
    let json = dir.join("bench.json");
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_eulerbush"))
        .args(["bench", "--quick", "--no-fmu", "--thread-counts", "1"])
        .args(["--cases", "bush-model1-2d-64", "--json"])
        .arg(&json)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    let cases = v["cases"].as_array().unwrap();
    assert_eq!(cases.len(), 1);
    for key in [
        "name",
        "dimension",
        "cells",
        "threads",
        "ns_per_cell_step",
        "phases",
    ] {
        assert!(!cases[0][key].is_null(), "cases: {key}");
    }
    assert_eq!(cases[0]["cells"], 64);
    for key in ["momentum", "projection", "advection", "interface", "shaft"] {
        assert!(
            cases[0]["phases"][key].as_f64().unwrap() > 0.0,
            "phase {key}"
        );
    }
    let poisson = v["poisson"].as_array().unwrap();
    assert!(!poisson.is_empty());
    for p in poisson {
        for key in [
            "n",
            "dimension",
            "contrast",
            "vcycles",
            "ns_per_unknown",
            "tolerance",
        ] {
            assert!(!p[key].is_null(), "poisson: {key}");
        }
    }
    let bad = std::process::Command::new(env!("CARGO_BIN_EXE_eulerbush"))
        .args(["bench", "--quick", "--cases", "nope"])
        .output()
        .unwrap();
    assert!(!bad.status.success());
    assert!(String::from_utf8_lossy(&bad.stderr).contains("unknown case `nope`"));
    let _ = std::fs::remove_dir_all(&dir);
}

/// Mean CG iterations a step over `steps` steps of `scene` with the warm start combining
/// `guesses` of the last steps' corrections.
fn iterations_per_step(scene: &str, guesses: u32, steps: usize) -> f64 {
    let sets = [
        "grid.cells=24".to_string(),
        format!("solver.poisson_guesses={guesses}"),
    ];
    iterations_with(scene, &sets, steps)
}

/// Mean CG iterations a step over `steps` steps of `scene` at 24 cells with `sets`.
fn iterations_with(scene: &str, sets: &[String], steps: usize) -> f64 {
    let sc = eulerbush::Scene::load(scene, sets).unwrap();
    let mut sim = eulerbush::Sim::<2>::new(&sc).unwrap();
    for _ in 0..steps {
        let dt = sim.stable_dt();
        sim.step_dt(dt).unwrap();
    }
    sim.stats.poisson_iterations as f64 / sim.stats.steps as f64
}

/// The Galerkin start from the last four corrections saves iterations against the best
/// multiple of the last one alone, at the same tolerance (what the three extra products
/// A w a step buy; their cost is in docs/performance.md). Measured over these
/// 400 steps at 24 cells: annulus-elastic 5.145 -> 2.430 a step, bush-model1 8.393 ->
/// 6.295; the bounds keep half of each saving.
#[test]
fn four_guesses_save_iterations() {
    for (scene, bound) in [("annulus-elastic", 0.74), ("bush-model1", 0.88)] {
        let one = iterations_per_step(scene, 1, 400);
        let four = iterations_per_step(scene, 4, 400);
        eprintln!("{scene}: {one:.3} -> {four:.3}");
        assert!(
            four <= bound * one,
            "{scene}: {four} iterations a step against {one}"
        );
    }
}

/// With implicit viscosity the Uzawa passes after the first start from this step's
/// earlier passes' corrections (the first pass from the last steps'); without the warm
/// start every pass starts from zero, as all of an implicit step's passes did before.
/// Measured over these 30 steps of the thick fluid annulus at 24 cells: 160.0 -> 120.9
/// CG iterations a step; the bound keeps half of the saving.
#[test]
fn uzawa_passes_start_from_earlier_corrections() {
    let cold = iterations_with(
        "annulus-fluid",
        &[
            "grid.cells=24".into(),
            "solver.poisson_warm_start=false".into(),
        ],
        30,
    );
    let warm = iterations_with("annulus-fluid", &["grid.cells=24".into()], 30);
    eprintln!("annulus-fluid: {cold:.3} -> {warm:.3}");
    assert!(
        warm <= 0.88 * cold,
        "{warm} iterations a step against {cold}"
    );
}
