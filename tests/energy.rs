//! The energy budget (step::energy): checked where the answer is known independently. A
//! purely elastic annulus keeps every joule, so all of its fitted C must be numerical; in
//! the Stokes annulus the physical dissipation must be the exact C, and the budget's
//! numerical share what the exact C says.
//!
//! What these can and cannot catch: the budget closes by construction (the phases' losses
//! add up to the work less the viscous dissipation and the energy changes), and the work
//! pairs the force and the velocity at t0 as the fit does, so for the elastic annulus the
//! share near 1 says that the run is periodic and the work is the fit's, not that the
//! phases are booked right. The phase split is checked only by where the loss must be
//! (the transport and the rigid bodies, not the time integration); the energies
//! themselves by closed forms (unit tests in src/step/energy.rs); the viscous dissipation
//! by the exact Stokes C.

use eulerbush::verify;
use eulerbush::{Scene, Simulation};

fn run(name: &str, sets: &[&str]) -> eulerbush::Outputs {
    let sets: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
    let sc = Scene::load(name, &sets).unwrap();
    Simulation::new(&sc).unwrap().run(&mut |_, _| {}).unwrap()
}

/// The elastic annulus at the paper's 5 mm: the budget finds all of C numerical (issue
/// 8's bound: within 20 %), the work it books is the fit's C, and the loss sits where
/// the transport and the rigid shaft move B, not in the time integration.
#[test]
fn elastic_annulus_c_is_all_numerical() {
    let o = run(
        "annulus-elastic",
        &["grid.cells=32", "drive.amplitude=5e-3", "drive.periods=3"],
    );
    let fit = o.fit.unwrap();
    let e = o.energy.expect("a budget");
    let share = o.numerical_share_of_c();
    assert!((share - 1.0).abs() < 0.2, "numerical share {share}");
    // the work the shaft does over whole periods is what the fit calls C (periodic
    // state: the stored energy returns)
    let cw = e.window.work_damping();
    assert!(
        (cw / fit.c - 1.0).abs() < 0.05,
        "C from work {cw}, fit {}",
        fit.c
    );
    // no physical dissipation in a solid without viscosity
    assert_eq!(e.window.viscous, 0.0);
    let n = e.window.numerical;
    let moved = n.transport + n.rigid;
    assert!(
        moved > 0.8 * n.total(),
        "transport {} + rigid {} of {}",
        n.transport,
        n.rigid,
        n.total()
    );
    // the elastic energy at the end is of the order of the peak elastic energy K A^2 / 2
    let peak = 0.5 * fit.k * 25e-6;
    assert!(
        e.elastic > 0.0 && e.elastic < 2.0 * peak,
        "{} {peak}",
        e.elastic
    );
}

/// The Stokes annulus: the physical dissipation 2 mu D:D, as a damping coefficient, is the
/// exact C within 3 %, and the budget's numerical share is the one the exact C gives
/// within 0.03. The budget sees only what the discrete operators fail to conserve: the
/// dissipation of the discrete velocity field is itself off the exact one (measured at 32
/// cells: +2.2 %, from the cut cells at the shaft), and that error counts as physical. So
/// the budget says -1.0 % of C is numerical where the exact C says +1.2 %; at 64 cells
/// -0.6 % against +0.6 % (gap 0.021 -> 0.012, about first order).
#[test]
fn fluid_annulus_dissipation_is_the_exact_c() {
    let rows = verify::annulus_fluid(32, &[]).unwrap();
    let share = rows
        .iter()
        .find(|r| r.error_name == "numerical_share_of_C")
        .unwrap();
    assert!(share.error < 0.03, "{share:?}");
    let o = run("annulus-fluid", &["grid.cells=32", "drive.periods=2"]);
    let sc = Scene::load("annulus-fluid", &[]).unwrap();
    let m = &sc.materials["fluid"];
    let (a, b) = (
        sc.shaft.as_ref().unwrap().radius,
        sc.housing.as_ref().unwrap().radius,
    );
    let d = sc.drive.as_ref().unwrap();
    let (_, ce) =
        eulerbush::exact::annulus_dynamic(0.0, m.viscosity.unwrap(), m.density, d.frequency, a, b);
    let cv = o.energy.unwrap().window.viscous_damping();
    assert!(
        (cv / (ce * sc.axial_length) - 1.0).abs() < 0.03,
        "viscous C {cv}, exact {}",
        ce * sc.axial_length
    );
}

/// The FMU leaves the budget out, and a scene can switch it off.
#[test]
fn budget_is_left_out_when_not_wanted() {
    let o = run(
        "annulus-elastic",
        &[
            "grid.cells=16",
            "drive.periods=1",
            "output.energy_budget=false",
        ],
    );
    assert!(o.energy.is_none() && o.numerical_share_of_c().is_nan());
}

/// `f` on `preset` at `cells` cells after 30 steps from rest, in a pool of `threads`.
fn after_30_steps(
    preset: &str,
    cells: usize,
    threads: usize,
    f: impl FnOnce(&mut eulerbush::Sim<2>) + Send,
) {
    let sc = Scene::load(preset, &[format!("grid.cells={cells}")]).unwrap();
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap();
    pool.install(|| {
        let mut sim = eulerbush::Sim::<2>::new(&sc).unwrap();
        for _ in 0..30 {
            let dt = sim.stable_dt();
            sim.step_dt(dt).unwrap();
        }
        f(&mut sim);
    });
}

/// The budget's measure after the shaft's move sums the traces its measure after the
/// transport kept (`energy::elastic_keeping_traces`, `elastic_from_traces`): the bits of
/// `energy::elastic` of the same B, also with fractions changed in between (the hydro
/// bush above the parallel threshold on two threads, the annulus on one).
#[test]
fn the_energy_from_kept_traces_has_the_bits_of_energy_elastic() {
    use eulerbush::step::energy;
    for (preset, cells, threads) in [("bush-model1", 128, 2), ("annulus-elastic", 48, 1)] {
        after_30_steps(preset, cells, threads, |sim| {
            let mut traces = vec![];
            let kept = energy::elastic_keeping_traces(
                &sim.grid,
                &sim.mats,
                sim.rule,
                &sim.fields,
                &mut traces,
            );
            let want = energy::elastic(&sim.grid, &sim.mats, sim.rule, &sim.fields);
            assert!(want > 0.0, "{preset}: a strained bush");
            assert_eq!(
                kept.to_bits(),
                want.to_bits(),
                "{preset}: {kept} against {want}"
            );
            // the shaft's fraction moved in every cell it cuts (B the same)
            let cut: Vec<usize> = {
                let phi = sim.fields.phi_shaft.as_ref().expect("a shaft");
                (0..phi.len())
                    .filter(|&c| phi[c] > 0.0 && phi[c] < 1.0)
                    .collect()
            };
            assert!(cut.len() > 10, "{preset}: cells cut by the shaft");
            let ndef = sim.mats.len();
            for &c in &cut {
                let phi = sim.fields.phi_shaft.as_mut().unwrap();
                let old = phi[c];
                phi[c] = 0.5 * old;
                if ndef >= 2 {
                    // the freed volume to the first deformable material
                    sim.fields.phi[0][c] += 0.5 * old;
                }
            }
            let from =
                energy::elastic_from_traces(&sim.grid, &sim.mats, sim.rule, &sim.fields, &traces);
            let want2 = energy::elastic(&sim.grid, &sim.mats, sim.rule, &sim.fields);
            assert_ne!(
                want2.to_bits(),
                want.to_bits(),
                "{preset}: the fractions matter"
            );
            assert_eq!(
                from.to_bits(),
                want2.to_bits(),
                "{preset}: {from} against {want2}"
            );
        });
    }
}

/// The B source sums the elastic energy after its update (the budget's energy before the
/// transport) with the bits of `energy::elastic` over the updated B: the hydro bush (two
/// deformable materials) above the parallel threshold on two threads, the annulus (one)
/// below it on one.
#[test]
fn the_b_source_sums_the_energy_of_energy_elastic() {
    use eulerbush::step::{energy, momentum};
    for (preset, cells, threads) in [("bush-model1", 128, 2), ("annulus-elastic", 48, 1)] {
        after_30_steps(preset, cells, threads, |sim| {
            assert!(sim.grid.ncells >= eulerbush::par::PAR_MIN || threads == 1);
            let dt = sim.stable_dt();
            let (bad, e) = momentum::update_b(
                &sim.grid,
                &sim.mats,
                sim.rule,
                &mut sim.fields,
                dt,
                &sim.edges,
                true,
            );
            assert_eq!(bad, 0);
            let want = energy::elastic(&sim.grid, &sim.mats, sim.rule, &sim.fields);
            assert!(want > 0.0, "{preset}: a strained bush");
            assert_eq!(e.to_bits(), want.to_bits(), "{preset}: {e} against {want}");
        });
    }
}

/// The budget's elastic energy at the end of each step (the traces the transport kept,
/// summed with the fractions after the shaft's move) is the energy of the state: the
/// steps' elastic changes add up to `energy::elastic` of the last state less that of
/// the first (the hydro bush above the parallel threshold on two threads, and the 3D
/// annulus, whose sweeps walk the layers).
#[test]
fn the_budgets_elastic_changes_add_up_to_the_states_energy() {
    use eulerbush::step::energy;
    use eulerbush::Sim;
    fn check<const D: usize>(sc: &Scene, threads: usize, steps: usize) {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        pool.install(|| {
            let mut sim = Sim::<D>::new(sc).unwrap();
            // strain the bush first
            for _ in 0..20 {
                let dt = sim.stable_dt();
                sim.step_dt(dt).unwrap();
            }
            let e0 = energy::elastic(&sim.grid, &sim.mats, sim.rule, &sim.fields);
            let mut sum = 0.0;
            let mut most = e0.abs();
            for _ in 0..steps {
                let dt = sim.stable_dt();
                sim.step_dt(dt).unwrap();
                sum += sim.energy.elastic_change;
                let e = energy::elastic(&sim.grid, &sim.mats, sim.rule, &sim.fields);
                most = most.max(e.abs());
            }
            let e1 = energy::elastic(&sim.grid, &sim.mats, sim.rule, &sim.fields);
            assert!(
                (e1 - e0).abs() > 1e-6 * most,
                "{}: the energy changed",
                sc.name
            );
            assert!(
                (sum - (e1 - e0)).abs() <= 1e-12 * most * steps as f64,
                "{}: the budget's changes add to {sum}, the state's energy changed by {}",
                sc.name,
                e1 - e0
            );
        });
    }
    let bush = Scene::load("bush-model1", &["grid.cells=128".to_string()]).unwrap();
    check::<2>(&bush, 2, 30);
    let ann = Scene::load(
        "annulus-elastic",
        &["dimension=3", "grid.cells=16", "grid.cells_z=4"].map(String::from),
    )
    .unwrap();
    check::<3>(&ann, 1, 30);
}
