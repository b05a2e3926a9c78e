//! Results do not depend on the number of threads: work is chunked independently of the
//! pool (chunks of `par::CHUNK` cells) and reductions add the chunk sums along a tree fixed
//! by their count. The grids here are large enough for several chunks. The state and the
//! energy budget (its viscous power and elastic energy are reductions too) are compared.

use eulerbush::simulation::substep;
use eulerbush::{Scene, Sim};

type Out = (
    Vec<f64>,
    Vec<f64>,
    Vec<f64>,
    [f64; 2],
    Vec<Vec<f64>>,
    eulerbush::step::energy::EnergyBudget,
);

fn run_with(scene: &str, sets: &[String], threads: usize) -> Out {
    let sc = Scene::load(scene, sets).unwrap();
    match sc.dimension {
        3 => steps::<3>(&sc, threads, 10),
        _ => steps::<2>(&sc, threads, 30),
    }
}

/// `n` steps of the scene on a pool of `threads` threads; the state that comes out.
fn steps<const D: usize>(sc: &Scene, threads: usize, n: usize) -> Out {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap();
    pool.install(|| {
        let mut s = Sim::<D>::new(sc).unwrap();
        for _ in 0..n {
            let dt = substep(s.stable_dt(), 1.0);
            s.step_dt(dt).unwrap();
        }
        let b = s.fields.b.first().cloned().unwrap_or_default();
        (
            s.fields.v[0].clone(),
            s.fields.p.clone(),
            b,
            s.force(),
            s.fields.phi.clone(),
            s.energy,
        )
    })
}

// 160^2 cells: above the size below which kernels stay on the calling thread, several chunks
const CELLS: usize = 160;
const _: () = assert!(CELLS * CELLS > eulerbush::par::PAR_MIN + 2 * eulerbush::par::CHUNK);

/// Three Uzawa passes a step where the viscosity is implicit (the fluid annulus): the
/// iterated path, without the dozens of passes the default tolerance takes at 160 cells,
/// which bit-identity does not need.
const PASSES: &str = "solver.viscous_passes=3";

#[test]
fn one_and_three_threads_give_the_same_bits() {
    for scene in ["annulus-elastic", "annulus-fluid", "bush-model1"] {
        let sets = [format!("grid.cells={CELLS}"), PASSES.to_string()];
        let a = run_with(scene, &sets, 1);
        let b = run_with(scene, &sets, 3);
        assert!(
            a.0 == b.0 && a.1 == b.1 && a.2 == b.2 && a.3 == b.3 && a.4 == b.4 && a.5 == b.5,
            "{scene}"
        );
        assert!(a.3[0] != 0.0);
    }
}

/// The 2D force assembly by row blocks on a grid periodic in x (a row's last cell wraps
/// to its first node), and the fill rule's transfers (`solver.reconcile_passes` above its
/// default 0), give the same bits on one and three threads.
#[test]
fn periodic_rows_and_fill_transfers_give_the_same_bits() {
    let cases: [(&str, Vec<String>); 2] = [
        ("couette-sandwich", vec![format!("grid.cells={CELLS}")]),
        (
            "bush-model1",
            vec![
                format!("grid.cells={CELLS}"),
                "solver.reconcile_passes=2".to_string(),
            ],
        ),
    ];
    for (scene, sets) in cases {
        let a = run_with(scene, &sets, 1);
        let b = run_with(scene, &sets, 3);
        assert!(
            a.0 == b.0 && a.1 == b.1 && a.2 == b.2 && a.3 == b.3 && a.4 == b.4 && a.5 == b.5,
            "{scene}"
        );
        assert!(a.0.iter().any(|&v| v != 0.0), "{scene}: the fluid moves");
    }
}

/// 3D slabs one and three cells thick (periodic in z): with one cell a cell holds a node
/// at two corners, and the parallel gather must still add its terms in the scatter's
/// order (it did not: stress and pressure terms interleaved).
#[test]
fn slabs_give_the_same_bits_on_one_and_two_threads() {
    for (cells, cz) in [(140, 1), (80, 3)] {
        assert!(cells * cells * cz > eulerbush::par::PAR_MIN);
        let sets = [
            "dimension=3".to_string(),
            format!("grid.cells={cells}"),
            format!("grid.cells_z={cz}"),
        ];
        let a = run_with("annulus-elastic", &sets, 1);
        let b = run_with("annulus-elastic", &sets, 2);
        assert!(
            a.0 == b.0 && a.1 == b.1 && a.2 == b.2 && a.3 == b.3 && a.5 == b.5,
            "cells_z = {cz}"
        );
        assert!(a.3[0] != 0.0);
    }
}

/// The 3D consistent projection (its reduced hierarchies, the paired and single
/// modulated solves) on a slab above the parallel threshold: the same bits on one and
/// two threads.
#[test]
fn consistent_slab_gives_the_same_bits_on_one_and_two_threads() {
    const { assert!(96 * 96 * 2 > eulerbush::par::PAR_MIN) };
    let sets = [
        "dimension=3".to_string(),
        "grid.cells=96".to_string(),
        "grid.cells_z=2".to_string(),
        "solver.projection=\"consistent\"".to_string(),
    ];
    let a = run_with("annulus-elastic", &sets, 1);
    let b = run_with("annulus-elastic", &sets, 2);
    assert!(a.0 == b.0 && a.1 == b.1 && a.2 == b.2 && a.3 == b.3 && a.5 == b.5);
    assert!(a.3[0] != 0.0);
}

/// The edge cut-cell rule with the deformable mass (the scales, the nodal masses without
/// the shaft's share and the compact faces built from them) gives the same bits on one
/// and three threads, for the fluid annulus and for rubber with fluid.
#[test]
fn edge_rule_and_deformable_mass_give_the_same_bits() {
    for scene in ["annulus-fluid", "bush-model1"] {
        let mut sets = vec![format!("grid.cells={CELLS}"), PASSES.to_string()];
        sets.extend(eulerbush::verify::wall_sets());
        let a = run_with(scene, &sets, 1);
        let b = run_with(scene, &sets, 3);
        assert!(
            a.0 == b.0 && a.1 == b.1 && a.2 == b.2 && a.3 == b.3 && a.4 == b.4 && a.5 == b.5,
            "{scene}"
        );
        assert!(a.3[0] != 0.0);
    }
}

/// The reference map (its nodal transport, the extension across the shaft and housing,
/// B from its gradient, and the budget's elastic power) gives the same bits on one and
/// three threads.
#[test]
fn reference_map_gives_the_same_bits() {
    let mut sets = vec![format!("grid.cells={CELLS}"), "drive.amplitude=5e-3".into()];
    sets.extend(eulerbush::verify::map_sets());
    let a = run_with("annulus-elastic", &sets, 1);
    let b = run_with("annulus-elastic", &sets, 3);
    assert!(a.0 == b.0 && a.1 == b.1 && a.2 == b.2 && a.3 == b.3);
    assert!(a.3[0] != 0.0);
    // beside a fluid (B carried in the interface band, the map continued into the fluid)
    let mut sets = vec![format!("grid.cells={CELLS}")];
    sets.extend(eulerbush::verify::map_sets());
    let a = run_with("rubber-pocket", &sets, 1);
    let b = run_with("rubber-pocket", &sets, 3);
    assert!(a.0 == b.0 && a.1 == b.1 && a.2 == b.2 && a.3 == b.3 && a.4 == b.4 && a.5 == b.5);
    assert!(a.3[0] != 0.0);
}
