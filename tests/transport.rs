//! Per-material transport: PLIC volume fractions on the benchmarks of REFERENCE.md
//! section 3 (against Basilisk's published figures there), conservation and bounds, and
//! the fluid pocket carried through the rubber by the shaft.

#![allow(clippy::needless_range_loop)]

use eulerbush::verify::vof;
use eulerbush::{Scene, Sim};

use eulerbush::verify::fitted_order;

fn e1_and_mass(case: &str, n: usize) -> (f64, f64) {
    let rows = vof::case(case, n).unwrap();
    (rows[0].error, rows[1].error)
}

/// Single vortex, T = 2: E1 no larger than Basilisk's at 64^2 and 128^2 (6.70e-4,
/// 1.44e-4; measured here 6.51e-4 and 1.42e-4), second order over 32..128, volume kept
/// to round-off.
#[test]
fn single_vortex_t2_matches_basilisk() {
    let rows: Vec<(usize, f64)> = [32, 64, 128]
        .iter()
        .map(|&n| {
            let (e1, mass) = e1_and_mass("vortex-T2", n);
            assert!(mass.abs() < 1e-12, "{n}: mass {mass:e}");
            (n, e1)
        })
        .collect();
    eprintln!("{rows:?}");
    assert!(rows[1].1 <= 6.70e-4, "64: {}", rows[1].1);
    assert!(rows[2].1 <= 1.44e-4, "128: {}", rows[2].1);
    let p = fitted_order(&rows);
    assert!(p > 1.8, "order {p}");
}

/// A disc translated diagonally through a periodic box and back: second order over
/// 32..128 (PLIC moves a straight interface exactly; the error is the normal's), mass to
/// round-off, fractions within [0, 1] to round-off.
#[test]
fn translation_is_second_order_and_bounded() {
    let mut rows = vec![];
    for n in [32, 64, 128] {
        let (body, flow, t) = vof::setup("translation").unwrap();
        let r = vof::run(body, flow, n, t, 0.5);
        let (v0, v1): (f64, f64) = (r.f0.iter().sum(), r.f1.iter().sum());
        assert!(((v1 - v0) / v0).abs() < 1e-12);
        assert!(r.f1.iter().all(|&f| (-1e-12..=1.0 + 1e-12).contains(&f)));
        let e1: f64 =
            r.f0.iter()
                .zip(&r.f1)
                .map(|(a, b)| (a - b).abs())
                .sum::<f64>()
                / (n * n) as f64;
        rows.push((n, e1));
    }
    eprintln!("{rows:?}");
    assert!(fitted_order(&rows) > 1.8, "{rows:?}");
}

/// Volume is conserved to round-off in the stretching vortex (T = 8) and in Zalesak's
/// rotation too, whatever their shape errors.
#[test]
fn mass_to_round_off_everywhere() {
    for case in ["vortex-T8", "zalesak"] {
        let (_, mass) = e1_and_mass(case, 32);
        assert!(mass.abs() < 1e-12, "{case}: {mass:e}");
    }
}

/// The rubber ring with a sealed fluid pocket, shaft at 5 mm for one period: the pocket
/// keeps its volume to round-off (the transport's face fluxes carry the compact pressure
/// correction, so they are divergence-free to the Poisson residual, 1e-10 in this preset;
/// with the nodal face means of the approximate projection instead the pocket lost 3e-4
/// in 3 periods), and the fill rule touched no fluid (its booked change of the fluid is
/// round-off). The checks of the fractions and of B afterwards hold by construction (the
/// fill rule fills each cell, det B is normalised): they guard the bookkeeping, not the
/// physics.
#[test]
fn fluid_pocket_volume_and_b() {
    let sc = Scene::load(
        "rubber-pocket",
        &["grid.cells=32".into(), "drive.periods=1".into()],
    )
    .unwrap();
    let mut sim = Sim::<2>::new(&sc).unwrap();
    let out = sim.run(&mut |_, _| {}).unwrap();
    let (v0, v1) = (out.volumes_initial[1], out.volumes[1]);
    let rel = (v1 - v0) / v0;
    eprintln!("fluid volume change {rel:e}, transport {:?}", out.stats);
    assert!(rel.abs() < 1e-12, "fluid volume change {rel:e}");
    assert!(
        out.stats.fill_defect[1].abs() < 1e-12 * v0,
        "{:?}",
        out.stats.fill_defect
    );
    let rubber = (out.volumes[0] - out.volumes_initial[0]) / out.volumes_initial[0];
    // the rubber takes the fill rule's local rescale at the shaft, whose changes cancel
    // only to rounding in the total (measured 4e-11 at 32 cells)
    assert!(rubber.abs() < 1e-9, "rubber volume change {rubber:e}");
    let free: Vec<f64> = (0..sim.grid.ncells)
        .map(|c| {
            1.0 - sim.fields.phi_shaft.as_ref().unwrap()[c]
                - sim.fields.phi_housing.as_ref().unwrap()[c]
        })
        .collect();
    for c in 0..sim.grid.ncells {
        let (a, b) = (sim.fields.phi[0][c], sim.fields.phi[1][c]);
        assert!(
            a >= 0.0 && b >= 0.0 && a <= 1.0 + 1e-12 && b <= 1.0 + 1e-12,
            "cell {c}: {a:e} {b:e} free {}",
            free[c]
        );
        assert!(
            (a + b - free[c]).abs() < 1e-9,
            "cell {c}: {a} + {b} vs {}",
            free[c]
        );
    }
    for blk in sim.fields.b[0].chunks(3) {
        let det = blk[0] * blk[1] - blk[2] * blk[2];
        assert!(blk[0] > 0.0 && (det - 1.0).abs() < 1e-12, "{blk:?}");
    }
}

/// Single vortex, T = 8 (the filament stretched to below the grid): E1 within 1.2 times
/// Basilisk's at 64^2 and 128^2 (1.42e-2, 2.15e-3; measured 1.64e-2 and 2.49e-3).
#[test]
fn single_vortex_t8_within_basilisk_margin() {
    for (n, basilisk) in [(64, 1.42e-2), (128, 2.15e-3)] {
        let (e1, mass) = e1_and_mass("vortex-T8", n);
        assert!(mass.abs() < 1e-12);
        assert!(e1 <= 1.2 * basilisk, "{n}: {e1:e} vs {basilisk:e}");
    }
}

/// Zalesak's slotted disc, one revolution: E1 within 1.1 times Basilisk's at 64^2 and
/// 128^2 (3.06e-3, 9.67e-4; measured 3.05e-3 and 1.03e-3).
#[test]
fn zalesak_within_basilisk_margin() {
    for (n, basilisk) in [(64, 3.06e-3), (128, 9.67e-4)] {
        let (e1, mass) = e1_and_mass("zalesak", n);
        assert!(mass.abs() < 1e-12);
        assert!(e1 <= 1.1 * basilisk, "{n}: {e1:e} vs {basilisk:e}");
    }
}

/// The soft disc in the lid-driven cavity (REFERENCE.md section 4): the centroid's
/// largest x within 0.01 of the reference 0.702 already at 32^2 (measured 0.6982; 0.7007
/// at 64^2, 0.7049 at 128^2), and the disc keeps its painted area (rubber and fluid each move by their
/// own PLIC flux, with no rigid body: only the Poisson residual's divergence is left).
#[test]
fn cavity_disc_orbit_and_area() {
    let r = eulerbush::verify::cavity_disc_run(32, 12.0).unwrap();
    let xmax = r.x_extent();
    let (xlo, ylo, yhi) = r
        .track
        .iter()
        .fold((1.0f64, 1.0f64, 0.0f64), |(a, b, c), p| {
            (a.min(p[1]), b.min(p[2]), c.max(p[2]))
        });
    eprintln!(
        "x in [{xlo}, {xmax}], y in [{ylo}, {yhi}], area {:?}",
        r.area
    );
    assert!((xmax - 0.702).abs() < 0.01, "x extent {xmax}");
    // the other extremes of the orbit (REFERENCE: x 0.289, y 0.494 to 0.868)
    assert!((xlo - 0.289).abs() < 0.01 && (ylo - 0.494).abs() < 0.01 && (yhi - 0.868).abs() < 0.01);
    let rel = (r.area[1] - r.area[0]) / r.area[0];
    assert!(rel.abs() < 1e-7, "area change {rel:e}");
    // painted area against the exact pi R^2
    assert!((r.area[0] / (std::f64::consts::PI * 0.04) - 1.0).abs() < 1e-3);
}

/// The bonded elastic annulus at the paper's 5 mm, 200 Hz, at the issue's 64 cells: K
/// within 3 % of the Lagrangian large-deformation reference 4.2207e9 N/m per m
/// (REFERENCE.md section 6) with every scheme, and the numerical loss factor w C / K
/// (exactly 0): the default third-order quickest below 0.022 (measured 0.0175 with the
/// consistent projection, 0.0166 with the compact one) and below tvd's (0.0251 when
/// measured with the compact one; the issue's target of 0.01 is not reached with B). The
/// code before per-material transport gave K -15 % and 0.096 here. The same grid at 0.1 mm: K within
/// 1 % of the exact 4.2070e9 (measured +0.13 %). And tvd beats the paper's upwind at 32
/// cells (0.082 against 0.175).
#[test]
fn annulus_at_5mm_keeps_its_stiffness() {
    let row = |n: usize, scheme: &str| {
        let rows =
            eulerbush::verify::annulus_elastic_5mm(n, &[format!("solver.scheme=\"{scheme}\"")])
                .unwrap();
        eprintln!("{n} {scheme}: {}", rows[0].detail);
        (rows[0].error, rows[1].error)
    };
    let (k64, l64) = row(64, "quickest");
    assert!(k64 < 0.03 && l64 < 0.022, "64: K_rel {k64}, loss {l64}");
    let (k64t, l64t) = row(64, "tvd");
    assert!(
        k64t < 0.03 && l64 < l64t,
        "64 tvd: K_rel {k64t}, loss {l64t} against {l64}"
    );
    let small = eulerbush::verify::annulus_elastic(64, &[]).unwrap();
    assert!(small[0].error < 0.01, "0.1 mm: {}", small[0].detail);
    let (_, l32) = row(32, "tvd");
    let (_, l32u) = row(32, "upwind");
    assert!(l32 < 0.6 * l32u, "tvd {l32} against upwind {l32u}");
}

/// The reference map (`solver.strain = "reference-map"`) on the same annulus at 5 mm and
/// 64 cells meets issue 6's targets that carrying B alone does not: loss factor at most
/// 0.01 (measured 0.0059, against B's 0.0175), K within 3 % of the Lagrangian reference
/// (measured -0.26 %), and at 0.1 mm K within 1 % of the exact 4.2070e9 (measured +0.33 %).
/// The cells that a rigid body cuts down to less than half rubber
/// (`solver.map_min_fraction`) keep the B that B's transport carries: with the map's B
/// there too (`map_min_fraction = 0`, the extension's secant slope setting most of their
/// gradient) K at 0.1 mm and 32 cells was 4.5 % low, and it is now within 1 % there as well
/// (measured -0.40 %). The energy budget finds the fitted C numerical (share measured
/// 0.99), the map never folds at these grids, K moves by less than 1 % from one period to
/// the next, and at 48 cells the loss is under half of B's (measured 0.0084 against 0.024).
/// Without the extension across the shaft (the body's own map there) the 64-cell run
/// folded in its second period.
#[test]
fn reference_map_keeps_the_elastic_energy() {
    let run = |n: usize, amplitude: f64, map: bool| {
        let mut sets = vec![
            format!("grid.cells={n}"),
            format!("drive.amplitude={amplitude}"),
            "drive.periods=3".to_string(),
        ];
        if map {
            sets.extend(eulerbush::verify::map_sets());
        }
        let sc = Scene::load("annulus-elastic", &sets).unwrap();
        eulerbush::Simulation::new(&sc)
            .unwrap()
            .run(&mut |_, _| {})
            .unwrap()
    };
    let loss = |o: &eulerbush::Outputs| {
        let f = o.fit.unwrap();
        2.0 * std::f64::consts::PI * 200.0 * f.c / f.k
    };
    let o = run(64, 5e-3, true);
    let k = o.fit.unwrap().k / eulerbush::verify::K_LAGRANGIAN_5MM - 1.0;
    assert!(
        loss(&o) < 0.01 && k.abs() < 0.03,
        "loss {}, K {k}",
        loss(&o)
    );
    assert_eq!(o.stats.map_folds, 0);
    assert_eq!(o.stats.map_extension_fallbacks, 0);
    let share = o.numerical_share_of_c();
    assert!((share - 1.0).abs() < 0.2, "numerical share {share}");
    let pf = &o.period_fits;
    let (k2, k3) = (pf[pf.len() - 2].1.k, pf[pf.len() - 1].1.k);
    assert!((k3 / k2 - 1.0).abs() < 0.01, "K by period {k2} {k3}");
    for n in [32, 64] {
        let small = run(n, 1e-4, true);
        let ks = small.fit.unwrap().k / 4.2070e9 - 1.0;
        assert!(ks.abs() < 0.01, "0.1 mm, {n} cells: K {ks}");
    }
    // with the map's B in the thin cut cells too (measured -4.5 %)
    let sc = Scene::load(
        "annulus-elastic",
        &[
            "grid.cells=32".to_string(),
            "drive.amplitude=1e-4".to_string(),
            "drive.periods=3".to_string(),
            "solver.strain=\"reference-map\"".to_string(),
            "solver.map_min_fraction=0".to_string(),
        ],
    )
    .unwrap();
    let all = eulerbush::Simulation::new(&sc)
        .unwrap()
        .run(&mut |_, _| {})
        .unwrap();
    let ka = all.fit.unwrap().k / 4.2070e9 - 1.0;
    assert!(
        ka < -0.03,
        "0.1 mm, 32 cells, the map in every cell: K {ka}"
    );
    let (m48, b48) = (run(48, 5e-3, true), run(48, 5e-3, false));
    assert_eq!(m48.stats.map_folds, 0);
    assert!(
        loss(&m48) < 0.5 * loss(&b48),
        "48: map {} against B {}",
        loss(&m48),
        loss(&b48)
    );
}

/// The reference map in a 3D slab, periodic in z (2 cells thick): K within 1 % of the 2D
/// run's (measured -0.33 %; the slab with B is within 0.5 %) and no fold. The map is kept
/// as its displacement u = x - xi: with xi itself the periodic seam saw a jump of the box
/// in xi_z, and every Gauss point of the seam's layer folded.
#[test]
fn reference_map_in_a_3d_slab() {
    let run = |extra: &[&str]| {
        let mut sets = vec!["grid.cells=32".to_string(), "drive.periods=2".to_string()];
        sets.extend(eulerbush::verify::map_sets());
        sets.extend(extra.iter().map(|s| s.to_string()));
        let sc = Scene::load("annulus-elastic", &sets).unwrap();
        eulerbush::Simulation::new(&sc)
            .unwrap()
            .run(&mut |_, _| {})
            .unwrap()
    };
    let slab = run(&["dimension=3", "grid.cells_z=2"]);
    let plane = run(&[]);
    assert_eq!(slab.stats.map_folds, 0);
    assert_eq!(slab.stats.map_extension_fallbacks, 0);
    let r = slab.fit.unwrap().k / plane.fit.unwrap().k - 1.0;
    assert!(r.abs() < 0.01, "K_3D / K_2D - 1 = {r}");
}

/// The reference map beside a fluid: the rubber pocket (48 cells, 5 mm, 200 Hz, 3 periods,
/// fit over the last two). B is carried as with "b" and kept in a band along the
/// rubber-fluid interface (and in the cells the shaft cuts down to under half rubber); the
/// map sets it in the cells that are all rubber around. Its fluid is nearly inviscid
/// (viscous C about 0.2 N s/m), so C is almost all numerical. The numerical part of C (the
/// shaft's work as C less the viscous dissipation over the window) is below 0.55 of B's:
/// measured 1795 against 3925 N s/m (with the map also in the thin cut cells, 1150). K is
/// within 3 % of B's (measured -1.3 %). The map never folds, the rigid surfaces' extension
/// never falls back, and the fluid keeps its volume to round-off. With the map advected and read in the mixed cells
/// instead, they folded within 1.4 ms. With the fluid-side fits reading both sides of a
/// thin fluid layer, the hydro bush folded where its track closed.
#[test]
fn reference_map_beside_a_fluid() {
    let run = |map: bool| {
        let mut sets = vec!["grid.cells=48".to_string(), "drive.periods=3".to_string()];
        if map {
            sets.extend(eulerbush::verify::map_sets());
        }
        let sc = Scene::load("rubber-pocket", &sets).unwrap();
        eulerbush::Simulation::new(&sc)
            .unwrap()
            .run(&mut |_, _| {})
            .unwrap()
    };
    let (m, b) = (run(true), run(false));
    let numerical = |o: &eulerbush::Outputs| o.energy.unwrap().window.numerical_damping();
    let (cm, cb) = (numerical(&m), numerical(&b));
    eprintln!("numerical C: map {cm}, B {cb}; stats {:?}", m.stats);
    assert!(cm > 0.0 && cm < 0.55 * cb, "numerical C: map {cm}, B {cb}");
    let k = m.fit.unwrap().k / b.fit.unwrap().k - 1.0;
    assert!(k.abs() < 0.03, "K map / K B - 1 = {k}");
    assert_eq!(m.stats.map_folds, 0);
    assert_eq!(m.stats.map_extension_fallbacks, 0);
    // nodes beside the fluid with no rubber node of their own within two: measured 1225
    // node-steps in 10063 steps, where the shaft at full stroke squeezes the rubber between
    // it and the pocket to three cells
    assert!(
        m.stats.map_fluid_fallbacks < m.stats.steps / 5,
        "{} fluid-side fallbacks in {} steps",
        m.stats.map_fluid_fallbacks,
        m.stats.steps
    );
    let rel = (m.volumes[1] - m.volumes_initial[1]) / m.volumes_initial[1];
    assert!(rel.abs() < 1e-12, "fluid volume change {rel:e}");
}

/// The same pocket as a 3D slab (PLIC in 3D: closed-form plane constant, Youngs normals):
/// the fluid keeps its volume to round-off and B (3 x 3) stays positive definite, det 1.
/// (At 24 cells the pocket reaches the cells the shaft cuts at full stroke, where the fill
/// rule rescales, and loses 3e-5 in 2D: the round-off holds while the fluid stays clear
/// of the rigid bodies' cut cells.)
#[test]
fn fluid_pocket_3d_slab() {
    let sets = ["dimension=3", "grid.cells=32", "drive.periods=1"].map(String::from);
    let sc = Scene::load("rubber-pocket", &sets).unwrap();
    let mut sim = Sim::<3>::new(&sc).unwrap();
    let out = sim.run(&mut |_, _| {}).unwrap();
    let rel = (out.volumes[1] - out.volumes_initial[1]) / out.volumes_initial[1];
    eprintln!("3D fluid volume change {rel:e}");
    assert!(rel.abs() < 1e-12, "{rel:e}");
    for blk in sim.fields.b[0].chunks(6) {
        let m = [
            [blk[0], blk[3], blk[5]],
            [blk[3], blk[1], blk[4]],
            [blk[5], blk[4], blk[2]],
        ];
        let det = m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1])
            - m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0])
            + m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0]);
        assert!(m[0][0] > 0.0 && (det - 1.0).abs() < 1e-12, "{blk:?}");
    }
}

/// The hydro-bush cross-sections of DESIGN.md (groundwork for their sweeps): both build,
/// their fluid (chambers, inertia track, connectors) has the area of those shapes, and
/// 400 steps at 5 mm keep it to the Poisson residual (measured 3e-10 per period at
/// tolerance 1e-6 on model 1 at 64 cells).
#[test]
fn bush_models_build_and_keep_their_fluid() {
    use std::f64::consts::PI;
    for (name, w, cells) in [("bush-model1", 0.004, 64), ("bush-model2", 0.0015, 96)] {
        let sc = Scene::load(name, &[format!("grid.cells={cells}")]).unwrap();
        let mut sim = Sim::<2>::new(&sc).unwrap();
        let v0 = sim.material_volumes()[1];
        // chambers, track, and the connectors' parts outside both (r 31 to 35 - w/2)
        let sector = |r0: f64, r1: f64, deg: f64| PI * (r1 * r1 - r0 * r0) * deg / 360.0;
        let area = 2.0 * sector(0.022, 0.031, 70.0)
            + sector(0.035 - w / 2.0, 0.035 + w / 2.0, 120.0)
            + 2.0 * w * (0.035 - w / 2.0 - 0.031);
        // painted by 16 x 16 sub-sampling: within 2 % at these grids
        assert!((v0 / area - 1.0).abs() < 0.02, "{name}: {v0} vs {area}");
        for _ in 0..400 {
            let dt = sim.stable_dt();
            sim.step_dt(dt).unwrap();
        }
        let v1 = sim.material_volumes()[1];
        assert!(
            ((v1 - v0) / v0).abs() < 1e-8,
            "{name}: {:e}",
            (v1 - v0) / v0
        );
    }
}

/// A rigid shaft in a periodic square of soft rubber, for the tests of B at the shaft.
const SHAFT_IN_RUBBER: &str = r#"
name = "carried-shaft"
dimension = 2
background = "rubber"
[grid]
cells = 32
min = [0.0, 0.0]
max = [0.064, 0.064]
[boundary]
x = "periodic"
y = "periodic"
[shaft]
material = "shaft"
centre = [0.032, 0.032]
radius = 0.01
[drive]
amplitude = 1e-3
frequency = 200.0
[materials.shaft]
model = "rigid"
density = 5000.0
[materials.rubber]
model = "neo-hookean"
density = 1000.0
shear_modulus = 1.0e-3
"#;

/// Rubber pre-strained uniformly (B0 != I, det 1) carried with a shaft at constant
/// velocity through a periodic box, the rubber so soft (G = 1e-3 Pa) that its stress
/// cannot disturb the uniform velocity: B must stay B0 to round-off in every cell that
/// holds rubber, as the shaft crosses cells. Before per-material transport the shaft's
/// cells held B = I and upwinded it into the bonded rubber at the shaft's leading face;
/// and a cell the shaft had emptied and then left again must not start from B = I.
#[test]
fn no_b_comes_out_of_the_shaft() {
    use eulerbush::step::shaft::Motion;
    let sc = Scene::from_toml("carried-shaft", SHAFT_IN_RUBBER, &[]).unwrap();
    let mut sim = Sim::<2>::new(&sc).unwrap();
    let u = [3.0, 1.0];
    // x(t) = u t over a long interval
    sim.set_motion(Motion::Polynomial {
        t0: 0.0,
        len: 1.0,
        c: [[0.0, u[0], 0.0, 0.0], [0.0, u[1], 0.0, 0.0]],
    });
    sim.set_velocity(|_| u);
    let (l, th) = (1.3f64, 0.4f64);
    let (s, c) = th.sin_cos();
    let b0 = [
        l * c * c + s * s / l,
        l * s * s + c * c / l,
        (l - 1.0 / l) * s * c,
    ];
    sim.set_b(0, |_| b0.to_vec());
    for _ in 0..400 {
        let dt = sim.stable_dt();
        sim.step_dt(dt).unwrap();
    }
    let free = |c: usize| 1.0 - sim.fields.phi_shaft.as_ref().unwrap()[c];
    let mut worst: f64 = 0.0;
    for c in 0..sim.grid.ncells {
        if free(c) <= 1e-12 {
            continue;
        }
        for g in 0..4 {
            let blk = &sim.fields.b[0][(c * 4 + g) * 3..(c * 4 + g + 1) * 3];
            for j in 0..3 {
                worst = worst.max((blk[j] - b0[j]).abs());
            }
        }
    }
    let dv = (0..sim.grid.nnodes)
        .map(|a| {
            (sim.fields.v[0][a] - u[0])
                .abs()
                .max((sim.fields.v[1][a] - u[1]).abs())
        })
        .fold(0.0f64, f64::max);
    eprintln!(
        "max |B - B0| = {worst:e}, max |v - U| = {dv:e}, shaft at {:?}",
        sim.kin.x
    );
    assert!(sim.kin.x[0] > 2e-3, "the shaft moved {:?}", sim.kin.x);
    // the velocity stays uniform to ~1e-8 m/s, whose gradient the B source integrates
    // (measured with the default quickest 1.8e-8 and 2.9e-7, no growth to 1600 steps;
    // with tvd 1e-9 and 3.6e-8); a cell emptied by the shaft and refilled with B = I gave
    // 6.3e-3
    assert!(dv < 1e-7, "max |v - U| = {dv:e}");
    assert!(worst < 1e-6, "max |B - B0| = {worst:e}");
}

/// A B whose det is not positive (no deformation has it) where no rubber holds it, inside
/// the shaft, is reset to I after the transport, and the run goes on; in a cell of
/// rubber it stops the run with an error that says so, counted by the B source and by the
/// transport. (The transport's last sweep scales B to det 1 and leaves such a B for the
/// check after it.)
#[test]
fn b_without_a_positive_determinant_is_reset_or_reported() {
    let sets: Vec<String> = [
        "grid.cells=24",
        "shaft.radius=0.012",
        "drive.amplitude=1e-4",
        "materials.rubber.shear_modulus=1.0e5",
    ]
    .map(String::from)
    .to_vec();
    let sc = Scene::from_toml("bad-b", SHAFT_IN_RUBBER, &sets).unwrap();
    let bad = [1.0, -1.0, 0.0];
    for in_rubber in [false, true] {
        let mut sim = Sim::<2>::new(&sc).unwrap();
        let free: Vec<f64> = (0..sim.grid.ncells)
            .map(|c| 1.0 - sim.fields.phi_shaft.as_ref().unwrap()[c])
            .collect();
        // the shaft's centre cell, or a cell of rubber at the domain's corner
        let c = if in_rubber {
            0
        } else {
            sim.grid.ncells / 2 + 12
        };
        assert_eq!(free[c] <= 1e-12, !in_rubber, "cell {c}: free {}", free[c]);
        sim.fields.b[0][c * 12..c * 12 + 3].copy_from_slice(&bad);
        let dt = sim.stable_dt();
        let r = sim.step_dt(dt);
        if in_rubber {
            let e = r.expect_err("a B with det < 0 in rubber stops the run");
            assert!(e.to_string().contains("positive determinant"), "{e}");
            // counted twice: by the B source, and by the transport (its last sweep leaves
            // the B, and the check after it finds it in rubber)
            assert_eq!(sim.stats.b_det_nonpositive, 2, "{e}");
        } else {
            r.unwrap();
            assert_eq!(&sim.fields.b[0][c * 12..c * 12 + 3], &[1.0, 1.0, 0.0]);
            // and every other B has det 1
            for blk in sim.fields.b[0].chunks(3) {
                let d = blk[0] * blk[1] - blk[2] * blk[2];
                assert!((d - 1.0).abs() < 1e-12, "det {d}");
            }
        }
    }
}
