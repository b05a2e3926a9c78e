//! Verification against the exact solutions of REFERENCE.md at CI-sized resolutions. Each
//! test asserts error bounds and an observed order. Where the error depends on how the
//! rigid circles cut the grid (the annuli: rows of nodes lie on both surfaces when N is a
//! multiple of 32), the order is the least-squares fit over a whole sequence of one
//! alignment class (`verify::fitted_order`), never one chosen pair; the bounds are the
//! measured errors (docs/verification.md) with a margin, and the orders sit below the
//! measured fits. The fluid and Kelvin-Voigt annuli use the half-off class (16, 48, 80),
//! whose largest grid is affordable at their step limits; the on-node class (32, 64, 96)
//! costs minutes each and runs in `eulerbush verify`.

use eulerbush::verify::{self, Row};

fn order(coarse: &Row, fine: &Row) -> f64 {
    (coarse.error / fine.error).ln() / (fine.cells as f64 / coarse.cells as f64).ln()
}

fn pick<'a>(rows: &'a [Row], name: &str) -> &'a Row {
    rows.iter().find(|r| r.error_name == name).unwrap()
}

/// K_rel of annulus-elastic over `cells` with `sets`: the (N, error) points and the
/// rows' details.
fn stiffness_sequence(cells: &[usize], sets: &[String]) -> (Vec<(usize, f64)>, Vec<Row>) {
    let mut pts = vec![];
    let mut rows = vec![];
    for &n in cells {
        let r = verify::annulus_elastic(n, sets).unwrap();
        let k = pick(&r, "K_rel").clone();
        eprintln!("{n}: {}", k.detail);
        pts.push((n, k.error));
        rows.extend(r);
    }
    (pts, rows)
}

/// K of the bonded elastic annulus against the exact plane-strain solution (4.2070e9 N/m
/// per m at 200 Hz), on the grids whose nodes lie on both circles (32, 64, 96), with each
/// projection; and the numerical loss factor w C / K (exactly 0).
///
/// - The compact projection converges: -0.37 %, +0.14 %, +0.054 %, fitted order 1.72 of
///   the error's size (it changes sign after the first point, so this is a rate of the
///   magnitude, not a clean asymptotic order).
/// - The consistent one (the 2D default) does not, over this sequence: +0.27 %, +0.38 %,
///   +0.18 % (fitted order 0.30), always stiffer than exact. An exactly incompressible
///   cell with constrained corners locks its free node to the shaft's motion, so the
///   staircase adds up to a cell of rigid material, by an amount that depends on how the
///   circle cuts each grid; the test bounds it instead of fitting it.
#[test]
fn annulus_elastic_stiffness_on_nodes() {
    let on = [32, 64, 96];
    let (compact, rows_c) = stiffness_sequence(&on, &["solver.projection=\"compact\"".into()]);
    let p = verify::fitted_order(&compact);
    eprintln!("compact fitted order {p:.2}");
    assert!(p > 1.0, "compact: fitted order {p} over {compact:?}");
    assert!(compact[2].1 < 1.5e-3, "{compact:?}");
    let (consistent, rows) = stiffness_sequence(&on, &[]);
    eprintln!(
        "consistent fitted order {:.2}",
        verify::fitted_order(&consistent)
    );
    assert!(consistent.iter().all(|p| p.1 < 6e-3), "{consistent:?}");
    for r in rows
        .iter()
        .chain(&rows_c)
        .filter(|r| r.error_name == "loss_factor")
    {
        assert!(r.error < 3e-3, "{}", r.detail);
    }
}

/// The same off the nodes (24, 48, 72 cells, the "off" class, the consistent
/// projection): -1.9 %, -1.0 %, -0.033 %, fitted order 3.4. The class is loose: the
/// circles sit 0.75, 0.5 and 0.25 of a cell off the nodes at these sizes, and the fit is
/// carried by the small 72-cell point (24 -> 48 alone gives 0.93). The bound on the order
/// sits well below, and the error bounds are the measured ones with a margin.
#[test]
fn annulus_elastic_stiffness_off_nodes() {
    let (pts, _) = stiffness_sequence(&[24, 48, 72], &[]);
    let p = verify::fitted_order(&pts);
    eprintln!("fitted order {p:.2}");
    assert!(p > 1.2, "fitted order {p} over {pts:?}");
    assert!(pts[0].1 < 0.03 && pts[2].1 < 4e-3, "{pts:?}");
}

/// The rows of `case` (`verify::kv_annulus` or `verify::annulus_fluid`) over `cells`.
fn sequence(
    cells: &[usize],
    case: fn(usize, &[String]) -> eulerbush::Result<Vec<Row>>,
) -> Vec<Vec<Row>> {
    cells
        .iter()
        .map(|&n| {
            let r = case(n, &[]).unwrap();
            eprintln!(
                "{n}: {} ({} steps, {:.1} s)",
                r[0].detail, r[0].steps, r[0].wall_s
            );
            r
        })
        .collect()
}

/// The (N, error) points of the rows named `name`.
fn points(rows: &[Vec<Row>], name: &str) -> Vec<(usize, f64)> {
    rows.iter()
        .map(|r| {
            let row = pick(r, name);
            (row.cells, row.error)
        })
        .collect()
}

/// The grids on which both circles lie half a cell between two nodes: a / h and b / h are
/// 2.5 and 7.5 at 16 cells, 7.5 and 22.5 at 48, 12.5 and 37.5 at 80 (one alignment class).
const HALF_OFF: [usize; 3] = [16, 48, 80];

/// C and K of the thick viscous annulus against the exact oscillatory Stokes solution
/// (C = 4.2083e3 N s/m, K = -3.1526e3 N/m per m at 10 Hz), implicit viscosity, over the
/// half-off class. Measured: C -6.5 %, -0.41 %, +0.26 % (fitted order of the error's size
/// 2.07; it changes sign between 48 and 80, so the last pair alone says nothing); K -17 %,
/// -3.0 %, -0.28 % (fitted 2.4). K is the small in-phase part of a force that is 99 %
/// damping, so it measures the phase of the Uzawa passes' pressure: with the old pass
/// tolerance 0.1 it was -31 %, +7.5 %, +47 %, growing with N, and with 1e-2 +2.8 % at 80
/// (docs/stability.md). At 80 cells the passes' error is still about 1 % of K (-1.05 %
/// with tolerance 1e-3), so the -0.28 % there is partly a cancellation: the bound at 80
/// is 2.5 %, not the measured value with a margin.
#[test]
fn annulus_fluid_over_one_alignment_class() {
    let rows = sequence(&HALF_OFF, verify::annulus_fluid);
    let c = points(&rows, "C_rel");
    let k = points(&rows, "K_rel");
    let (pc, pk) = (verify::fitted_order(&c), verify::fitted_order(&k));
    eprintln!("C fitted order {pc:.2} {c:?}; K fitted order {pk:.2} {k:?}");
    assert!(pc > 1.5, "C: fitted order {pc} over {c:?}");
    assert!(c[0].1 < 0.08 && c[1].1 < 6e-3 && c[2].1 < 5e-3, "{c:?}");
    assert!(pk > 1.5, "K: fitted order {pk} over {k:?}");
    assert!(k[0].1 < 0.2 && k[1].1 < 0.04 && k[2].1 < 0.025, "{k:?}");
}

/// The soft Kelvin-Voigt annulus (|k| b ~ 0.94): complex dynamic stiffness K + i w C
/// against the exact solution, over the half-off class. Measured Z_rel 8.2e-2, 9.7e-3,
/// 8.5e-4: fitted order 2.69 (K carries it: -8.2 %, -0.98 %, -0.07 %; C -5.5 %,
/// -0.04 %, +0.47 %).
#[test]
fn kelvin_voigt_annulus_over_one_alignment_class() {
    let rows = sequence(&HALF_OFF, verify::kv_annulus);
    let z = points(&rows, "Z_rel");
    let p = verify::fitted_order(&z);
    eprintln!("fitted order {p:.2} {z:?}");
    assert!(p > 2.0, "fitted order {p} over {z:?}");
    assert!(z[0].1 < 0.1 && z[1].1 < 0.013 && z[2].1 < 2e-3, "{z:?}");
}

/// Oscillating solid/fluid sandwich from the exact periodic state: second order with the
/// interface on a face, first order with it mid-cell (a mixed cell).
#[test]
fn couette_sandwich_on_a_face_and_mid_cell() {
    let f16 = verify::sandwich(16, &[]).unwrap();
    let f32 = verify::sandwich(32, &[]).unwrap();
    assert_eq!(f32[0].case, "couette-sandwich");
    assert!(f32[0].error < 4e-4, "{}", f32[0].error);
    assert!(order(&f16[0], &f32[0]) > 1.8, "{}", order(&f16[0], &f32[0]));
    let m17 = verify::sandwich(17, &[]).unwrap();
    let m33 = verify::sandwich(33, &[]).unwrap();
    assert_eq!(m33[0].case, "couette-sandwich-midcell");
    assert!(m33[0].error < 0.03, "{}", m33[0].error);
    assert!(order(&m17[0], &m33[0]) > 0.7, "{}", order(&m17[0], &m33[0]));
}

/// The 2D preset run as a z-periodic 3D slab gives the 2D stiffness within 1 %.
#[test]
fn slab_3d_matches_2d() {
    let r = verify::slab_3d(24, &[]).unwrap();
    eprintln!("{}", r[0].detail);
    assert!(r[0].error < 0.01, "{}", r[0].detail);
}

/// A rubber disc carried by a uniform flow through a periodic box keeps B = I, the velocity
/// stays uniform and no pressure or force arises (to round-off).
#[test]
fn galilean_invariance() {
    let r = verify::galilean(24).unwrap();
    assert!(r[0].error < 1e-12, "{}", r[0].detail);
}

/// The consistent projection (D M^-1 D^T, MG-preconditioned) leaves no discrete divergence
/// beyond the solver tolerance; the compact one (the default) leaves the mismatch between the
/// compact Laplacian and the Q1-P0 operator, orders of magnitude more.
#[test]
fn consistent_projection_is_divergence_free() {
    use eulerbush::simulation::substep;
    let div = |projection: &str| {
        let sc = eulerbush::Scene::load(
            "annulus-elastic",
            &[
                "grid.cells=24".into(),
                format!("solver.projection=\"{projection}\""),
            ],
        )
        .unwrap();
        let mut s = eulerbush::Sim::<2>::new(&sc).unwrap();
        let mut worst: f64 = 0.0;
        for _ in 0..200 {
            let dt = substep(s.stable_dt(), 1.0);
            s.step_dt(dt).unwrap();
            worst = worst.max(s.last.div_max);
        }
        worst
    };
    // strain-rate scale of the drive at the end of the ramp: A w / (b - a) ~ 6 1/s
    let (compact, consistent) = (div("compact"), div("consistent"));
    assert!(consistent < 1e-4, "{consistent}");
    assert!(compact > 1e3 * consistent, "{compact} vs {consistent}");
}

/// The paper's fluid in the annulus at 300 Hz, 0.01 mm (exact C = 10.051 N s/m per m,
/// K = -7.164e5 N/m per m; Stokes layer 0.13 mm, 0.5 and 1 cell at 128 and 256 cells).
/// With the deformable mass the free nodes next to the shaft no longer carry the shaft's
/// steel: K is within 2 % at both sizes (measured +0.4 and -0.7 %; with the mixture mass
/// -4.9 and -3.8 % with the edge rule, so this fails without it). With the edge rule as
/// well, C is within 5 % at 256 cells (measured -2.5 %; with the deformable mass the
/// concentrated rule gives +15 %, and with the mixture mass the edge rule gives -47 %), and
/// much closer than at 128 cells (-38 %). This pair stands in for the verify case's fit
/// over 64 to 512 cells (docs/verification.md), too slow for the suite.
#[test]
fn paper_fluid_stokes_layer_with_the_edge_rule_and_deformable_mass() {
    let sets = verify::wall_sets();
    let r128 = verify::annulus_paper_fluid(128, 300.0, &sets).unwrap();
    let r256 = verify::annulus_paper_fluid(256, 300.0, &sets).unwrap();
    for r in [&r128, &r256] {
        eprintln!("{}: {}", r[0].cells, r[0].detail);
        assert_eq!(r[0].case, "annulus-paper-fluid-300-edge");
        assert!(pick(r, "K_rel").error < 0.02, "{}", r[0].detail);
    }
    let (c128, c256) = (pick(&r128, "C_rel").error, pick(&r256, "C_rel").error);
    assert!(c256 < 0.05, "{}", r256[0].detail);
    assert!(c256 < 0.25 * c128, "{c128} then {c256}");
}
