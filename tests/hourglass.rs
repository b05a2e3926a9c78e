//! No zero-energy (hourglass) modes: the checkerboard nodal velocity, invisible to the
//! one-point (cell-centre) gradient and so to the projection, meets the stiffness and
//! viscosity of the full Gauss rule.

use eulerbush::{Scene, Sim};

fn periodic_scene(material: &str) -> Scene {
    periodic_scene_with(material, "explicit")
}

fn periodic_scene_with(material: &str, viscous: &str) -> Scene {
    let text = format!(
        r#"
name = "hourglass"
dimension = 2
background = "{material}"
[grid]
cells = 8
min = [0.0, 0.0]
max = [1.0, 1.0]
[boundary]
x = "periodic"
y = "periodic"
[time]
end = 1.0
[solver]
viscous = "{viscous}"
[materials.rubber]
model = "neo-hookean"
density = 1.0
shear_modulus = 2.0
[materials.fluid]
model = "newtonian"
density = 1.0
viscosity = 0.01
"#
    );
    Scene::from_toml("hourglass", &text, &[]).unwrap()
}

fn checkerboard(sim: &mut Sim<2>, amp: f64) -> Vec<f64> {
    let h = sim.grid.h[0];
    sim.set_velocity(|x| {
        let i = (x[0] / h).round() as i64;
        let j = (x[1] / h).round() as i64;
        [if (i + j) % 2 == 0 { amp } else { -amp }, 0.0]
    });
    sim.fields.v[0].clone()
}

/// Elastic: after one step of the hourglass velocity, the restoring force has the
/// Rayleigh quotient of the full-rule stiffness. For u_x = c xi eta per element, with
/// B normalised to det 1 at each Gauss point, sigma' = G (2 eps - tr(eps) I) and
/// u^T K u = G int (2 eps:eps - tr(eps)^2) = (8/3) G c^2 per element (one-point
/// integration would give 0).
#[test]
fn elastic_hourglass_mode_is_stiff() {
    let sc = periodic_scene("rubber");
    let mut sim = Sim::<2>::new(&sc).unwrap();
    let amp = 1e-7;
    let v0 = checkerboard(&mut sim, amp);
    let dt = 1e-4;
    sim.step_dt(dt).unwrap();
    let f = sim.internal_forces();
    let work: f64 = f[0].iter().zip(&v0).map(|(f, v)| f * v).sum();
    // displacement dt * v0: u^T K u = -f . u
    let quotient = -work / (dt * amp * amp * sim.grid.ncells as f64);
    let g = 2.0;
    let want = 8.0 / 3.0 * g;
    assert!(
        (quotient / want - 1.0).abs() < 1e-3,
        "hourglass stiffness per element {quotient} vs {want}"
    );
    // the projection did not see the mode
    assert!(sim.last.poisson_iterations == 0 || sim.last.div_max < 1e-12);
}

/// Viscous: the checkerboard is an eigenvector of the full-rule viscous operator with
/// M^-1 K eigenvalue 4 mu / (rho h^2) (u^T K u = 4 mu c^2 per element, nodal mass rho h^2),
/// so explicit stepping shrinks it by (1 - 4 mu dt / (rho h^2)) per step (by half that on the
/// first step, whose velocity kick spans half a step): it does not persist.
#[test]
fn viscous_checkerboard_decays_at_the_discrete_rate() {
    let sc = periodic_scene("fluid");
    let mut sim = Sim::<2>::new(&sc).unwrap();
    let amp = 1e-9;
    checkerboard(&mut sim, amp);
    let h = sim.grid.h[0];
    let lam = 4.0 * 0.01 / (h * h);
    let dt = 0.5 / lam;
    let n = 40;
    for _ in 0..n {
        sim.step_dt(dt).unwrap();
    }
    let a = sim.fields.v[0][0].abs();
    let want = amp * (1.0 - 0.5 * lam * dt) * (1.0 - lam * dt).powi(n - 1);
    assert!(a < 1e-6 * amp, "checkerboard persists: {a}");
    assert!((a / want - 1.0).abs() < 1e-3, "{a} vs {want}");
    // and the y velocity stays zero (the mode does not couple)
    assert!(sim.fields.v[1].iter().all(|v| v.abs() < 1e-20));
}

/// Implicit (Crank-Nicolson) viscosity: the same eigenvector is multiplied by
/// (1 - lam k / 2) / (1 + lam k / 2) per step of kick k (k = dt/2 on the first step), at a
/// step 20 times the explicit limit 2 / lam, where the explicit update would grow by 39
/// per step. This checks the implicit solve against the exact discrete answer.
#[test]
fn implicit_viscosity_damps_the_checkerboard_by_the_crank_nicolson_factor() {
    let sc = periodic_scene_with("fluid", "implicit");
    let mut sim = Sim::<2>::new(&sc).unwrap();
    assert!(sim.viscous_implicit());
    let amp = 1e-9;
    checkerboard(&mut sim, amp);
    let h = sim.grid.h[0];
    let lam = 4.0 * 0.01 / (h * h);
    let dt = 20.0 * 2.0 / lam;
    let n = 5;
    for _ in 0..n {
        sim.step_dt(dt).unwrap();
    }
    let cn = |k: f64| (1.0 - 0.5 * lam * k) / (1.0 + 0.5 * lam * k);
    let want = amp * cn(0.5 * dt) * cn(dt).powi(n - 1);
    let a = sim.fields.v[0][0];
    assert!((a / want - 1.0).abs() < 1e-6, "{a} vs {want}");
    assert!(sim.fields.v[1].iter().all(|v| v.abs() < 1e-20));
}
