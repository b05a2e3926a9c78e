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
    assert!(light.stats.dt_max <= 0.9 * cut * (1.0 + 1e-12));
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
