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
    assert!((r.floor_multiple - r.ns_per_cell_step / r.floor_ns).abs() < 1e-9);
    assert_eq!(r.total_cells, 32 * 32);
}

#[test]
fn poisson_reaches_tolerance_in_few_vcycles_at_contrast_1000() {
    let tr = bench::triad(1, 1 << 20, 3).unwrap();
    for (d, n) in [(2, 128), (3, 24)] {
        let r = bench::run_poisson(d, n, 1000.0, 1, 1, &tr).unwrap();
        assert!(r.residual <= 1e-8, "{r:?}");
        assert!(r.vcycles <= 10, "{r:?}");
    }
}
