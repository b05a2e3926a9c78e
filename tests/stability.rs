//! Stiff and extreme cases: the stable step covers what the pure materials' limit does
//! not, and what cannot be trusted stops with a message instead of passing silently.

use eulerbush::{Scene, Sim};

fn load(name: &str, sets: &[&str]) -> Scene {
    let sets: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
    Scene::load(name, &sets).unwrap()
}

/// A cut cell's stress is concentrated into its rubber (up to 1 / 0.25 = 4 times) while
/// its mass mixes in the shaft's density. The pure rubber's limit covers that only for a
/// shaft at least 5 times as dense as the rubber (the default 5000 against 1000 is just
/// that); a light shaft (1 kg/m^3, a ratio of 1e-3) at a safety factor of 0.9 blew up
/// within a tenth of a period before the step included the cut cells. Now its step is
/// shorter than the rubber's own, the run is stable, and K is the heavy shaft's (the
/// reaction force leaves the shaft's inertia out).
#[test]
fn a_light_shaft_is_stable_at_the_stable_step() {
    let run = |rho: &str| {
        let sc = load(
            "annulus-elastic",
            &[
                "grid.cells=24",
                "time.safety=0.9",
                "drive.periods=2",
                &format!("materials.shaft.density={rho}"),
            ],
        );
        let mut sim = Sim::<2>::new(&sc).unwrap();
        let (cut, bulk) = (sim.cut_cell_dt(), sim.material_dt());
        let o = sim.run(&mut |_, _| {}).unwrap();
        (cut, bulk, o)
    };
    let (cut, bulk, heavy) = run("5000");
    assert!(
        cut >= bulk * (1.0 - 1e-12),
        "heavy shaft: cut-cell step {cut:e} < rubber's {bulk:e}"
    );
    let (cut, bulk, light) = run("1");
    assert!(
        cut < 0.8 * bulk,
        "light shaft: cut-cell step {cut:e} vs {bulk:e}"
    );
    // the run took the shorter step throughout
    assert!(
        light.stats.dt_max < 0.8 * heavy.stats.dt_min,
        "light {:e} heavy {:e}",
        light.stats.dt_max,
        heavy.stats.dt_min
    );
    let (kh, kl) = (heavy.fit.unwrap().k, light.fit.unwrap().k);
    assert!((kl / kh - 1.0).abs() < 0.02, "K light {kl:e} heavy {kh:e}");
}

/// An explicit step above the materials' stability limit is refused with a message that
/// names the call, and the state is left as it was; the stable step itself is taken.
#[test]
fn a_step_above_the_stable_limit_is_refused() {
    let sc = load("annulus-elastic", &["grid.cells=16"]);
    let mut sim = Sim::<2>::new(&sc).unwrap();
    let limit = sim.material_dt().min(sim.cut_cell_dt());
    let e = sim.step_dt(1.5 * limit).unwrap_err().to_string();
    assert!(
        e.contains("Sim::step_dt") && e.contains("stable limit"),
        "{e}"
    );
    assert_eq!((sim.time, sim.stats.steps), (0.0, 0));
    sim.step_dt(sim.stable_dt()).unwrap();
    assert_eq!(sim.stats.steps, 1);
}

/// A step below `time.dt_floor` names the limit that put it there: a velocity blown up to
/// 1e9 m/s (what an unstable run reaches) takes the advective limit below the floor, a
/// floor above the materials' limit (or, with thin slivers allowed, above the cut cells'
/// one, then the smaller) names that limit, and a step the caller cuts short with every
/// limit above the floor says so instead of blaming an instability.
#[test]
fn a_step_below_the_floor_says_which_limit_put_it_there() {
    for (sets, limit) in [
        (&["grid.cells=16"][..], "the materials' limit"),
        (
            &["grid.cells=16", "solver.cut_cell_min_fraction=0.02"][..],
            "the cut cells' limit",
        ),
    ] {
        let sc = load("annulus-elastic", sets);
        let sim = Sim::<2>::new(&sc).unwrap();
        let (m, c) = (sim.material_dt(), sim.cut_cell_dt());
        assert_eq!(limit == "the cut cells' limit", c < m, "{sets:?}: {m} {c}");
        // a floor just above the smaller limit times the safety
        let floor = 1.01 * sc.time.safety * m.min(c);
        let mut sets: Vec<&str> = sets.to_vec();
        let f = format!("time.dt_floor={floor:e}");
        sets.push(&f);
        let mut sim = Sim::<2>::new(&load("annulus-elastic", &sets)).unwrap();
        let e = sim.step_dt(sim.stable_dt()).unwrap_err().to_string();
        assert!(e.contains(&format!("{limit} is below the floor")), "{e}");
    }
    let sc = load("annulus-elastic", &["grid.cells=16", "time.dt_floor=1e-9"]);
    let mut sim = Sim::<2>::new(&sc).unwrap();
    let e = sim.step_dt(5e-10).unwrap_err().to_string();
    assert!(
        e.contains("time.dt_floor") && e.contains("every stable limit is above the floor"),
        "{e}"
    );
    sim.set_velocity(|x| [1e9 * (x[0] * 1e3).sin(), 0.0]);
    let dt = sim.stable_dt();
    assert!(dt < 1e-9, "{dt}");
    let e = sim.step_dt(dt).unwrap_err().to_string();
    assert!(
        e.contains("the advective limit is below the floor") && e.contains("went unstable"),
        "{e}"
    );
    assert_eq!((sim.time, sim.stats.steps), (0.0, 0));
}

/// The quick stress suite: every case ends `ok` or with a clean error (never a panic);
/// every case with an exact dynamic stiffness (the annuli at the extremes of stiffness,
/// density ratio, viscosity and frequency) is `ok`, which the suite grants only within
/// its tolerance of the exact |Z| (5 or 10 %), as are the 90 % stroke of the bush and the
/// light shaft; the 90 % stroke of the annulus at the quick 64 cells is refused by name
/// (its 2 mm gap needs more than 4 cells).
#[test]
fn the_quick_stress_suite_ends_ok_or_cleanly() {
    use eulerbush::stress::{self, Check};
    let cases = stress::cases(true);
    let rows = stress::run(&cases, 2).unwrap();
    assert_eq!(rows.len(), cases.len());
    for (c, r) in cases.iter().zip(&rows) {
        eprintln!("{} {} {:.1} s {}", r.case, r.outcome, r.wall_s, r.detail);
        assert!(!r.panicked, "{}: {}", r.case, r.detail);
        assert!(r.outcome == "ok" || r.outcome == "error", "{}", r.outcome);
        assert!(
            !r.detail.is_empty() && !r.detail.contains("NaN"),
            "{}",
            r.detail
        );
        if matches!(c.check, Check::Exact(_)) || r.case == "amplitude-90pct-bush" {
            assert_eq!(r.outcome, "ok", "{}: {}", r.case, r.detail);
        }
    }
    let amp = rows
        .iter()
        .find(|r| r.case == "amplitude-90pct-annulus")
        .unwrap();
    assert!(
        amp.outcome == "error" && amp.detail.contains("grid.cells"),
        "{}",
        amp.detail
    );
}

/// The command writes stress.csv with the contract's columns, and refuses an unknown case
/// by name.
#[test]
fn stress_command_writes_the_csv() {
    let dir = std::env::temp_dir().join(format!("eulerbush-stress-{}", std::process::id()));
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_eulerbush"))
        .args([
            "stress",
            "--quick",
            "--cases",
            "frequency-5khz,amplitude-90pct-annulus",
        ])
        .arg("--out")
        .arg(&dir)
        .output()
        .unwrap();
    assert_eq!(
        out.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let csv = std::fs::read_to_string(dir.join("stress.csv")).unwrap();
    let lines: Vec<&str> = csv.lines().collect();
    assert_eq!(lines[0], "case,outcome,wall_s,detail");
    assert!(lines[1].starts_with("frequency-5khz,ok,"), "{csv}");
    assert!(
        lines[2].starts_with("amplitude-90pct-annulus,error,"),
        "{csv}"
    );
    let bad = std::process::Command::new(env!("CARGO_BIN_EXE_eulerbush"))
        .args(["stress", "--quick", "--cases", "nonesuch"])
        .output()
        .unwrap();
    assert_eq!(bad.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&bad.stderr).contains("unknown case `nonesuch`"));
    std::fs::remove_dir_all(&dir).ok();
}
