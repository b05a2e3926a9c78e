//! Verification against the exact solutions of REFERENCE.md at CI-sized resolutions. Each
//! test asserts an error bound and an observed order between two resolutions; the bounds
//! are the measured errors (see docs/verification.md) with a margin, and the orders are
//! what the scheme must at least deliver (first order at rigid boundaries, second order
//! for the sandwich with the interface on a face). The annulus errors are not monotone in
//! N: they depend on how the circles cut the grid (docs/verification.md), so the pairs here
//! are ones whose alignment is comparable, and their order bounds sit below the orders
//! those pairs were measured to give (0.95 for 24/48 elastic, 6 for 16/24 fluid).

use eulerbush::verify::{self, Row};

fn order(coarse: &Row, fine: &Row) -> f64 {
    (coarse.error / fine.error).ln() / (fine.cells as f64 / coarse.cells as f64).ln()
}

fn pick<'a>(rows: &'a [Row], name: &str) -> &'a Row {
    rows.iter().find(|r| r.error_name == name).unwrap()
}

/// K of the bonded elastic annulus against the exact plane-strain solution (4.2070e9 N/m
/// per m at 200 Hz), and the numerical loss factor w C / K (exactly 0).
#[test]
fn annulus_elastic_stiffness_converges() {
    let r24 = verify::annulus_elastic(24, &[]).unwrap();
    let r48 = verify::annulus_elastic(48, &[]).unwrap();
    let (k24, k48) = (pick(&r24, "K_rel"), pick(&r48, "K_rel"));
    eprintln!("{} | {}", k24.detail, k48.detail);
    assert!(k24.error < 0.04, "24 cells: {}", k24.detail);
    assert!(k48.error < 0.02, "48 cells: {}", k48.detail);
    assert!(order(k24, k48) > 0.6, "order {}", order(k24, k48));
    for r in [&r24, &r48] {
        let l = pick(r, "loss_factor");
        assert!(l.error < 3e-3, "{}", l.detail);
    }
}

/// C of the viscous annulus against the exact oscillatory Stokes damping (4.2083e3 N s/m
/// per m at 10 Hz).
#[test]
fn annulus_fluid_damping_converges() {
    let r16 = verify::annulus_fluid(16, &[]).unwrap();
    let r24 = verify::annulus_fluid(24, &[]).unwrap();
    eprintln!("{} | {}", r16[0].detail, r24[0].detail);
    assert!(r16[0].error < 0.09, "{}", r16[0].detail);
    assert!(r24[0].error < 0.02, "{}", r24[0].detail);
    assert!(order(&r16[0], &r24[0]) > 1.0);
}

/// The soft Kelvin-Voigt annulus (|k| b ~ 0.94): complex dynamic stiffness K + i w C.
#[test]
fn kelvin_voigt_annulus_with_inertia() {
    let r16 = verify::kv_annulus(16, &[]).unwrap();
    let r24 = verify::kv_annulus(24, &[]).unwrap();
    eprintln!("{} | {}", r16[0].detail, r24[0].detail);
    assert!(r16[0].error < 0.12, "{}", r16[0].detail);
    assert!(r24[0].error < 0.035, "{}", r24[0].detail);
    assert!(order(&r16[0], &r24[0]) > 1.0);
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
