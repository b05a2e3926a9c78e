//! The committed modelDescription.xml is the one generated from the variable table, and
//! the FMU instance behaves as the FMI 2.0 calling sequence demands (the C ABI itself is
//! exercised by tests/fmpy).

use eulerbush::fmi2::instance::{Instance, Phase, Status};
use eulerbush::fmi2::model_description;

#[test]
fn committed_model_description_is_generated_one() {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/modelDescription/modelDescription.xml"
    );
    let committed = std::fs::read_to_string(path).expect("modelDescription/modelDescription.xml");
    let generated = model_description::default_xml();
    assert!(
        committed == generated,
        "modelDescription/modelDescription.xml is stale: regenerate it with \
         `eulerbush fmu --out target/fmu --model-description modelDescription/modelDescription.xml`"
    );
    // every variable of the table appears once, with its unit
    for v in eulerbush::fmi2::variables::VARIABLES {
        assert_eq!(
            committed.matches(&format!("name=\"{}\"", v.name)).count(),
            1,
            "{}",
            v.name
        );
    }
}

#[test]
fn calling_sequence_is_enforced() {
    let mut i = Instance::new("seq", None, false).unwrap();
    assert_eq!(i.do_step(0.0, 1e-5), Status::Error);
    assert_eq!(i.exit_initialization(), Status::Error);
    assert_eq!(i.set_integer(&[0], &[20]), Status::Ok);
    assert_eq!(i.enter_initialization(), Status::Ok);
    assert_eq!(i.setup_experiment(0.0, None), Status::Error);
    assert_eq!(i.exit_initialization(), Status::Ok);
    assert_eq!(i.dy.phase, Phase::StepComplete);
    assert_eq!(i.set_integer(&[0], &[32]), Status::Error);
    assert_eq!(i.set_real(&[0], &[1e-6]), Status::Ok);
    assert_eq!(i.do_step(0.0, 1e-5), Status::Ok);
    assert_eq!(
        i.do_step(0.0, 1e-5),
        Status::Error,
        "stale communication point"
    );
    assert_eq!(i.do_step(1e-5, 0.0), Status::Error);
    assert_eq!(i.terminate(), Status::Ok);
    assert_eq!(i.do_step(1e-5, 1e-5), Status::Error);
    assert_eq!(i.reset(), Status::Ok);
    assert_eq!(i.dy.phase, Phase::Instantiated);
    assert!(i.dy.sim.is_none());
    // every refusal was logged with the call's name
    assert!(i.log.iter().any(|m| m.text.starts_with("fmi2DoStep")));
}

/// A jump of the input becomes a finite shaft velocity: without input derivatives the
/// rate is the slope of the last two inputs, J / h, so over the jump's step the shaft goes
/// to the extrapolated 2 J with that speed, and over the next (input steady, rate 0) back
/// to J at rest; the core takes more sub-steps while the shaft moves fast (advective
/// limit).
#[test]
fn input_jump_is_a_finite_velocity() {
    let mut i = Instance::new("jump", None, false).unwrap();
    i.set_integer(&[0], &[20]);
    i.enter_initialization();
    i.exit_initialization();
    let h = 1e-5;
    let j = 2e-3;
    i.do_step(0.0, h);
    let calm = i.dy.substeps;
    i.set_real(&[0], &[j]);
    assert_eq!(i.do_step(h, h), Status::Ok);
    let kin = i.dy.sim.as_ref().unwrap().kinematics();
    assert!((kin.x[0] - 2.0 * j).abs() < 1e-15, "{:?}", kin);
    assert!((kin.v[0] - j / h).abs() < 1e-6, "{:?}", kin);
    assert!(i.dy.substeps > calm, "{} vs {calm}", i.dy.substeps);
    assert!(i.dy.force[0].is_finite());
    assert_eq!(i.do_step(2.0 * h, h), Status::Ok);
    let kin = i.dy.sim.as_ref().unwrap().kinematics();
    assert!(
        (kin.x[0] - j).abs() < 1e-15 && kin.v[0].abs() < 1e-9,
        "{:?}",
        kin
    );
}

/// Without input derivatives the shaft does not lag: fed a ramp x = s t sampled at the
/// communication points, it is on the ramp at every point after the first two (the
/// reconstruction from the last two inputs is exact for a straight line), where the old
/// rule (head for the input over one step) left it one step, s h, behind.
#[test]
fn a_ramp_input_is_followed_without_lag() {
    let mut i = Instance::new("ramp", None, false).unwrap();
    i.set_integer(&[0], &[20]);
    i.enter_initialization();
    i.exit_initialization();
    let (h, s) = (1e-5, 0.3);
    for n in 0..6 {
        let t = n as f64 * h;
        i.set_real(&[0], &[s * t]);
        assert_eq!(i.do_step(t, h), Status::Ok);
        if n >= 1 {
            let kin = i.dy.sim.as_ref().unwrap().kinematics();
            let exact = s * (t + h);
            assert!(
                (kin.x[0] - exact).abs() < 1e-12 * s * h.max(exact),
                "{n}: {kin:?}"
            );
            assert!((kin.v[0] - s).abs() < 1e-9, "{n}: {kin:?}");
        }
    }
    // the force's slope over the step is the output derivative; the tangent comes from
    // the static estimate until the fit has seen half a window of motion
    let mut d = [0.0];
    assert_eq!(i.output_derivatives(&[2], &[1], &mut d), Status::Ok);
    assert!(d[0].is_finite() && d[0] < 0.0, "{d:?}");
    let t = i.tangent_stiffness();
    assert!(!t[0].1 && t[0].0 < 0.0, "{t:?}");
}

/// An input beyond the clearance between shaft and housing is refused at fmi2DoStep.
#[test]
fn input_beyond_the_clearance_is_refused() {
    let mut i = Instance::new("far", None, false).unwrap();
    i.set_integer(&[0], &[20]);
    i.enter_initialization();
    i.exit_initialization();
    i.set_real(&[1], &[0.019]);
    assert_eq!(i.do_step(0.0, 1e-5), Status::Error);
    assert!(
        i.log.iter().any(|m| m.text.contains("clearance")),
        "{:?}",
        i.log
    );
}

/// A start time other than 0 (fmi2SetupExperiment) is the simulation's clock: the first
/// step from it takes the same core steps and gives the same force as one from 0.
#[test]
fn nonzero_start_time() {
    let run = |t0: f64| {
        let mut i = Instance::new("t0", None, false).unwrap();
        assert_eq!(i.setup_experiment(t0, None), Status::Ok);
        i.set_integer(&[0], &[20]);
        i.enter_initialization();
        i.exit_initialization();
        i.set_real(&[0], &[1e-6]);
        assert_eq!(i.do_step(t0, 1e-5), Status::Ok);
        (i.dy.substeps, i.dy.force[0])
    };
    let (n0, f0) = run(0.0);
    let (n1, f1) = run(1.0);
    assert_eq!(n0, n1);
    assert!((f1 / f0 - 1.0).abs() < 1e-6, "{f0} vs {f1}");
}

/// A communication step of one core step still gives the force at its end (extrapolated
/// from the previous step's last core force) and a force slope; a master's derivative for
/// one axis leaves the other axis reconstructed (a ramp in y followed without lag).
#[test]
fn single_core_step_and_per_axis_derivatives() {
    let mut i = Instance::new("one", None, false).unwrap();
    i.set_integer(&[0], &[20]);
    i.enter_initialization();
    i.exit_initialization();
    let h = 0.5 * i.dy.sim.as_ref().unwrap().stable_dt();
    let s = 0.2;
    for n in 0..5 {
        let t = n as f64 * h;
        i.set_real(&[0, 1], &[s * t, s * t]);
        // the x rate from the master, y left to the FMU
        i.set_input_derivatives(&[0], &[1], &[s]);
        assert_eq!(i.do_step(t, h), Status::Ok);
        assert_eq!(i.dy.substeps, 1);
    }
    let kin = i.dy.sim.as_ref().unwrap().kinematics();
    let exact = s * 5.0 * h;
    for k in 0..2 {
        assert!((kin.x[k] - exact).abs() < 1e-9 * exact, "{k}: {kin:?}");
        assert!((kin.v[k] - s).abs() < 1e-9, "{k}: {kin:?}");
    }
    let mut d = [0.0; 2];
    assert_eq!(i.output_derivatives(&[2, 3], &[1, 1], &mut d), Status::Ok);
    assert!(d.iter().all(|x| x.is_finite() && *x < 0.0), "{d:?}");
    // the output is the force extrapolated to the step's end, not the core force at its start
    let core = i.dy.sim.as_ref().unwrap().force();
    assert!((i.dy.force[0] - core[0]).abs() > 0.0);
}

/// An input jump to within the clearance whose extrapolated path would leave it: the step
/// is taken heading for the input without the rate, returns fmi2Warning with the reason
/// logged, and the shaft stays inside.
#[test]
fn an_extrapolated_path_past_the_clearance_falls_back_to_the_input() {
    let mut i = Instance::new("edge", None, true).unwrap();
    i.set_integer(&[0], &[20]);
    i.enter_initialization();
    i.exit_initialization();
    let h = 1e-5;
    i.do_step(0.0, h);
    // annulus-elastic: 30 - 10 mm less two cells of 3.1 mm: limit 13.8 mm
    i.set_real(&[0], &[0.012]);
    assert_eq!(i.do_step(h, h), Status::Warning);
    let kin = i.dy.sim.as_ref().unwrap().kinematics();
    assert!((kin.x[0] - 0.012).abs() < 1e-15, "{kin:?}");
    assert!(
        i.log.iter().any(|m| m.text.contains("past the clearance")),
        "{:?}",
        i.log
    );
}

/// The directional derivative d force / d shaft: in Initialization Mode the static
/// stiffness of the bonded annulus, 4 pi G L / (ln 3 - 0.8) for annulus-elastic; after the
/// shaft has oscillated at 200 Hz for 15 ms, the running fit's K, within 5 % of the K
/// that a `run` of the same scene fits (and no longer the static estimate).
#[test]
fn directional_derivative_is_the_static_then_the_fitted_stiffness() {
    let mut i = Instance::new("tangent", None, false).unwrap();
    i.set_integer(&[0], &[24]);
    i.enter_initialization();
    let mut out = [0.0; 2];
    assert_eq!(
        i.directional_derivative(&[2, 3], &[0], &[1.0], &mut out),
        Status::Ok,
        "{:?}",
        i.log
    );
    let ks = 4.0 * std::f64::consts::PI * 1e8 * 1.0 / (3f64.ln() - 0.8);
    assert!((out[0] + ks).abs() < 1e-9 * ks && out[1] == 0.0, "{out:?}");
    i.exit_initialization();
    let (a, w, h) = (1e-4, 2.0 * std::f64::consts::PI * 200.0, 2e-5);
    for n in 0..750 {
        let t = n as f64 * h;
        i.set_real(&[0], &[a * (w * t).sin()]);
        i.set_input_derivatives(&[0], &[1], &[a * w * (w * t).cos()]);
        assert_eq!(i.do_step(t, h), Status::Ok);
    }
    let tan = i.tangent_stiffness();
    assert!(tan[0].1 && !tan[1].1, "{tan:?}");
    let sc = eulerbush::Scene::load("annulus-elastic", &["grid.cells=24".into()]).unwrap();
    let k = eulerbush::Simulation::new(&sc)
        .unwrap()
        .run(&mut |_, _| {})
        .unwrap()
        .fit
        .unwrap()
        .k;
    assert!((-tan[0].0 / k - 1.0).abs() < 0.05, "{} vs {k}", -tan[0].0);
    // solver diagnostics: 0; a parameter as unknown: refused
    let mut o = [1.0];
    assert_eq!(
        i.directional_derivative(&[4], &[0], &[1.0], &mut o),
        Status::Ok
    );
    assert_eq!(o[0], 0.0);
    assert_eq!(
        i.directional_derivative(&[6], &[0], &[1.0], &mut o),
        Status::Error
    );
}

/// A state whose node kinds are out of range (a corrupt serialized FMU state) is refused
/// by restore with an error, instead of indexing past the walls when the next step
/// applies the constraints.
#[test]
fn a_snapshot_with_corrupt_node_kinds_is_refused() {
    let sc = eulerbush::Scene::load("annulus-elastic", &["grid.cells=16".into()]).unwrap();
    let mut sim = eulerbush::Simulation::new(&sc).unwrap();
    let mut snap = sim.snapshot();
    assert!(sim.restore(&snap).is_ok());
    snap.kind[3] = 200;
    assert!(sim.restore(&snap).is_err());
    // the simulation still steps
    let dt = sim.stable_dt();
    assert!(sim.step_dt(dt).is_ok());
}

/// A master that writes every parameter at its declared start value (the default scene's)
/// before initialization, as Simulink, Dymola and OMSimulator do, after choosing another
/// scene: the chosen scene keeps its own values, and fmi2GetReal / fmi2GetInteger report
/// them, not the default scene's. A value that differs from the start value still applies.
#[test]
fn parameters_at_their_start_values_do_not_override_the_chosen_scene() {
    let mut i = Instance::new("all", None, false).unwrap();
    assert_eq!(i.set_string(&[0], &["bush-model1".to_string()]), Status::Ok);
    // every Real parameter at its start value (the default scene, annulus-elastic)
    let reals: Vec<(u32, f64)> = eulerbush::fmi2::variables::VARIABLES
        .iter()
        .filter(|v| {
            v.ty == eulerbush::fmi2::variables::Ty::Real
                && v.causality == eulerbush::fmi2::variables::Causality::Parameter
        })
        .map(|v| {
            let eulerbush::fmi2::variables::Binding::SceneKey(k) = v.binding else {
                unreachable!()
            };
            (
                v.vr,
                eulerbush::fmi2::variables::real_start(&i.default_scene, k),
            )
        })
        .collect();
    for &(vr, x) in &reals {
        assert_eq!(i.set_real(&[vr], &[x]), Status::Ok);
    }
    let cells0 = eulerbush::fmi2::variables::cells_start(&i.default_scene);
    assert_eq!(i.set_integer(&[0], &[cells0]), Status::Ok);
    // a changed one applies: the shaft density
    let rho_vr = eulerbush::fmi2::variables::VARIABLES
        .iter()
        .find(|v| v.name == "materials.shaft.density")
        .unwrap()
        .vr;
    assert_eq!(i.set_real(&[rho_vr], &[6000.0]), Status::Ok);
    assert_eq!(i.enter_initialization(), Status::Ok);
    let mut n = [0];
    assert_eq!(i.get_integer(&[0], &mut n), Status::Ok);
    assert_eq!(n[0], 96, "bush-model1's own grid");
    let mut axial = [0.0];
    assert_eq!(i.get_real(&[6], &mut axial), Status::Ok);
    assert_eq!(axial[0], 0.05, "bush-model1's own axial length");
    assert_eq!(i.exit_initialization(), Status::Ok);
    let sc = i.dy.sim.as_ref().unwrap().scene().clone();
    assert_eq!(sc.name, "bush-model1");
    assert_eq!(sc.axial_length, 0.05);
    assert_eq!(sc.materials["fluid"].viscosity, Some(7.7e-3));
    assert_eq!(sc.materials["shaft"].density, 6000.0);
}

/// fmi2Reset drops the instance's thread pool; a state applied afterwards is in Step
/// mode without initialization, and its fmi2DoStep still runs on a pool of the instance's
/// own (never on rayon's global one), with the same result as before the reset.
#[test]
fn a_state_applied_after_reset_steps_on_the_instances_own_pool() {
    let mut i = Instance::new("reset", None, false).unwrap();
    i.set_integer(&[0], &[16]);
    i.enter_initialization();
    i.exit_initialization();
    i.set_real(&[0], &[1e-5]);
    let st = eulerbush::fmi2::state::StateCopy::capture(&i);
    assert_eq!(i.do_step(0.0, 1e-5), Status::Ok);
    let f = i.dy.force;
    assert_eq!(i.reset(), Status::Ok);
    assert!(i.pool.is_none());
    st.apply(&mut i);
    assert_eq!(i.do_step(0.0, 1e-5), Status::Ok);
    assert!(i.pool.is_some());
    assert_eq!(i.dy.force, f);
}

/// An input set before initialization cannot be the start position (the bush is painted
/// undeformed around the shaft at rest): fmi2ExitInitializationMode says so with
/// fmi2Warning instead of starting at rest without a word; the first step then moves the
/// shaft there. Without such an input it answers fmi2OK.
#[test]
fn an_initial_input_is_not_silently_ignored() {
    let mut i = Instance::new("init", None, true).unwrap();
    i.set_integer(&[0], &[16]);
    i.set_real(&[0], &[1e-5]);
    i.enter_initialization();
    assert_eq!(i.exit_initialization(), Status::Warning);
    assert!(i.log.iter().any(|m| m.text.contains("starts undeformed")));
    assert_eq!(i.dy.sim.as_ref().unwrap().kinematics().x, [0.0, 0.0]);
    assert_eq!(i.do_step(0.0, 1e-5), Status::Ok);
    let x = i.dy.sim.as_ref().unwrap().kinematics().x[0];
    assert!((x - 1e-5).abs() < 1e-18, "{x}");
    let mut j = Instance::new("init0", None, false).unwrap();
    j.set_integer(&[0], &[16]);
    j.enter_initialization();
    assert_eq!(j.exit_initialization(), Status::Ok);
}

/// A snapshot without its wall-clock phase timings (which no two runs share).
fn timeless(mut s: eulerbush::simulation::Snapshot) -> eulerbush::simulation::Snapshot {
    s.stats.phases = Default::default();
    s
}

/// Restores a snapshot of `scene` taken after 40 steps into a fresh simulation and into
/// one that has run 13 steps of its own (its scratch between steps is stale), and asserts
/// that both continue bit for bit as the original for 20 steps.
fn replays_bit_identically(scene: &str, sets: &[String]) {
    let sc = eulerbush::Scene::load(scene, sets).unwrap();
    let mut a = eulerbush::Simulation::new(&sc).unwrap();
    let step = |s: &mut eulerbush::Simulation| {
        let dt = s.stable_dt();
        s.step_dt(dt).unwrap();
    };
    for _ in 0..40 {
        step(&mut a);
    }
    let snap = a.snapshot();
    let mut b = eulerbush::Simulation::new(&sc).unwrap();
    b.restore(&snap).unwrap();
    let mut c = eulerbush::Simulation::new(&sc).unwrap();
    for _ in 0..13 {
        step(&mut c);
    }
    // a snapshot taken into one that holds another state (the FMU's rollback copy is
    // reused so from step to step) is the fresh one
    let mut reused = c.snapshot();
    a.snapshot_into(&mut reused);
    assert!(reused == snap, "{scene}: snapshot_into left stale state");
    c.restore(&snap).unwrap();
    for _ in 0..20 {
        step(&mut a);
        step(&mut b);
        step(&mut c);
    }
    assert_eq!(a.force(), b.force(), "{scene}");
    assert_eq!(a.force(), c.force(), "{scene}");
    // everything but the wall-clock phase timings
    let snaps = [a.snapshot(), b.snapshot(), c.snapshot()].map(timeless);
    assert!(snaps[0] == snaps[1], "{scene}: the restored run diverged");
    assert!(
        snaps[0] == snaps[2],
        "{scene}: the run restored over stale scratch diverged"
    );
}

/// A snapshot restored into a fresh simulation of the hydro bush continues bit for bit as
/// the original does: everything the next step reads is in the state, including the
/// pressure corrections the warm-started solve begins from.
#[test]
fn restored_snapshot_replays_bit_identically() {
    replays_bit_identically("bush-model1", &["grid.cells=24".into()]);
}

/// The same with implicit viscosity (the thick fluid annulus): its first Uzawa pass starts
/// from the last steps' corrections, which are state, and its later passes from this
/// step's, which are scratch and must not leak from one step into the next.
#[test]
fn implicit_steps_replay_bit_identically() {
    replays_bit_identically("annulus-fluid", &["grid.cells=24".into()]);
}

/// The same with the rubber's strain carried by a reference map: the map is state (a
/// run restored without it would rebuild B from the identity map, and the force would
/// jump), and the snapshot of a scene without a map is refused by one with it.
#[test]
fn reference_map_is_in_the_state() {
    let sets = [
        "grid.cells=24".to_string(),
        "drive.amplitude=5e-3".to_string(),
        eulerbush::verify::map_sets()[0].clone(),
    ];
    let sc = eulerbush::Scene::load("annulus-elastic", &sets).unwrap();
    let mut a = eulerbush::Simulation::new(&sc).unwrap();
    let step = |s: &mut eulerbush::Simulation| {
        let dt = s.stable_dt();
        s.step_dt(dt).unwrap();
    };
    for _ in 0..200 {
        step(&mut a);
    }
    let snap = a.snapshot();
    assert!(snap.map_u.is_some());
    let mut b = eulerbush::Simulation::new(&sc).unwrap();
    b.restore(&snap).unwrap();
    for _ in 0..20 {
        step(&mut a);
        step(&mut b);
    }
    let (sa, sb) = (timeless(a.snapshot()), timeless(b.snapshot()));
    assert!(sa == sb, "the restored run diverged");
    // a B-only snapshot does not fit a simulation that carries a map
    let plain = eulerbush::Scene::load("annulus-elastic", &sets[..2]).unwrap();
    let plain_sim = eulerbush::Simulation::new(&plain).unwrap();
    let snap_b = plain_sim.snapshot();
    assert!(b.restore(&snap_b).is_err());
    // snapshot_into gains and loses the map as the simulation has it
    let mut reused = snap_b.clone();
    b.snapshot_into(&mut reused);
    assert!(reused == b.snapshot(), "snapshot_into without the map");
    plain_sim.snapshot_into(&mut reused);
    assert!(reused == snap_b, "snapshot_into kept the map");
}

/// A scene file: annulus-elastic with `extra` added to its `[solver]` table (or a new one).
fn scene_file(tag: &str, extra: &str) -> std::path::PathBuf {
    let text = eulerbush::scene::preset_text("annulus-elastic").unwrap();
    let text = if text.contains("[solver]") {
        text.replace("[solver]", &format!("[solver]\n{extra}"))
    } else {
        format!("{text}\n[solver]\n{extra}\n")
    };
    let dir = std::env::temp_dir().join(format!("eulerbush-rollback-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let f = dir.join(format!("{tag}.toml"));
    std::fs::write(&f, text).unwrap();
    f
}

/// An initialised instance of the scene file at 24 cells.
fn started(name: &str, scene: &std::path::Path) -> Instance {
    let mut i = Instance::new(name, None, false).unwrap();
    let path = scene.to_str().unwrap().to_string();
    assert_eq!(i.set_string(&[0], &[path]), Status::Ok);
    assert_eq!(i.set_integer(&[0], &[24]), Status::Ok);
    assert_eq!(i.enter_initialization(), Status::Ok);
    assert_eq!(i.exit_initialization(), Status::Ok);
    i
}

/// The simulation's state, without the wall-clock phase timings.
fn state_of(i: &Instance) -> eulerbush::simulation::Snapshot {
    timeless(i.dy.sim.as_ref().unwrap().snapshot())
}

/// A failed fmi2DoStep puts back the state it started from, through the rollback copy
/// that earlier calls left (reused, so it held an older state): the failing instance's
/// state is its twin's, which never took the failing step. Two failures: the time-step
/// floor, met at the first core step of a call shorter than the floor, after
/// ten calls that moved the shaft; and the pressure solve, failing inside a step after
/// its momentum predictor had changed the velocity.
#[test]
fn a_failed_step_rolls_back_to_the_state_before_it() {
    let h = 1e-4;
    let drive = |i: &mut Instance, t: &mut f64, x: f64, h: f64| {
        assert_eq!(i.set_real(&[0], &[x]), Status::Ok);
        let st = i.do_step(*t, h);
        if st == Status::Ok {
            *t += h;
        }
        st
    };
    // 1. the floor: just below the step the ten gentle calls take; a call shorter than
    //    the floor (with a jump of the input) asks for a step below it
    let probe = started("probe", &scene_file("probe", ""));
    let dt_rest = probe.dy.sim.as_ref().unwrap().stable_dt();
    let floor = scene_file("floor", "");
    let text = std::fs::read_to_string(&floor).unwrap().replace(
        "[drive]",
        &format!("[time]\ndt_floor = {:e}\n\n[drive]", 0.8 * dt_rest),
    );
    std::fs::write(&floor, text).unwrap();
    let (mut a, mut b) = (started("a", &floor), started("b", &floor));
    let (mut ta, mut tb) = (0.0, 0.0);
    for k in 0..10 {
        let x = 2e-4 * (2.0 * std::f64::consts::PI * 200.0 * k as f64 * h).sin();
        assert_eq!(drive(&mut a, &mut ta, x, h), Status::Ok);
        assert_eq!(drive(&mut b, &mut tb, x, h), Status::Ok);
    }
    assert!(a.dy.force[0] != 0.0);
    let before = state_of(&a);
    assert_eq!(drive(&mut a, &mut ta, 1e-3, 1e-6), Status::Discard);
    let said = |i: &Instance| i.log.last().map(|m| m.text.clone()).unwrap_or_default();
    assert!(said(&a).contains("time.dt_floor"), "{}", said(&a));
    // a call shorter than the floor, not an unstable run
    assert!(
        said(&a).contains("every stable limit is above the floor"),
        "{}",
        said(&a)
    );
    assert!(
        state_of(&a) == before,
        "the floor's failure left a changed state"
    );
    assert!(state_of(&a) == state_of(&b));
    assert_eq!(a.dy.last_successful_time, tb);

    // 2. the pressure solve: one iteration to 1e-12 fails at the first step that moves
    //    anything (at rest the right-hand side is zero and the solve is done at once)
    let poisson = scene_file(
        "poisson",
        "poisson_max_iterations = 1\npoisson_tolerance = 1e-12",
    );
    let (mut a, b) = (started("a2", &poisson), started("b2", &poisson));
    let mut t = 0.0;
    assert_eq!(drive(&mut a, &mut t, 0.0, h), Status::Ok);
    let before = state_of(&a);
    assert_eq!(drive(&mut a, &mut t, 1e-4, h), Status::Discard);
    assert!(said(&a).contains("poisson_fail_residual"), "{}", said(&a));
    let after = state_of(&a);
    assert!(after == before, "the solver's failure left a changed state");
    // the twin that only initialised differs in its time alone (and what a call counts)
    let mut twin = state_of(&b);
    assert_eq!(twin.time, 0.0);
    assert_eq!(after.time, h);
    twin.time = after.time;
    assert!(twin.v == after.v && twin.p == after.p && twin.b == after.b);
}

/// A step that fails after some core steps of its call have completed rolls all of them
/// back: the state (time, fields, B, statistics) is the one the call started from, and the
/// twin's, which never took the call. With thin cut-cell slivers allowed
/// (`cut_cell_min_fraction` 0.05) the cut cells' stable step shrinks as the shaft moves,
/// and the equal sub-steps that reach the call's end fall below a floor just under the
/// step at rest part of the way through a call.
#[test]
fn a_step_failing_after_completed_core_steps_rolls_them_back() {
    let h = 1e-4;
    let thin = scene_file("thin", "cut_cell_min_fraction = 0.05");
    let dt_rest = started("probe-thin", &thin)
        .dy
        .sim
        .as_ref()
        .unwrap()
        .stable_dt();
    let text = std::fs::read_to_string(&thin).unwrap().replace(
        "[drive]",
        &format!("[time]\ndt_floor = {:e}\n\n[drive]", 0.95 * dt_rest),
    );
    std::fs::write(&thin, text).unwrap();
    let (mut a, mut b) = (started("a3", &thin), started("b3", &thin));
    let mut t = 0.0;
    for k in 0..60 {
        let x = 3e-3 * (1.0 - (2.0 * std::f64::consts::PI * 200.0 * k as f64 * h).cos());
        assert_eq!(a.set_real(&[0], &[x]), Status::Ok);
        let before = state_of(&a);
        let st = a.do_step(t, h);
        if st == Status::Ok {
            assert_eq!(b.set_real(&[0], &[x]), Status::Ok);
            assert_eq!(b.do_step(t, h), Status::Ok);
            t += h;
            continue;
        }
        assert_eq!(st, Status::Discard);
        let said = a.log.last().map(|m| m.text.clone()).unwrap_or_default();
        assert!(said.contains("time.dt_floor"), "{said}");
        assert!(said.contains("the equal sub-steps"), "{said}");
        // the number the message gives after `key`
        let after = |key: &str| {
            said.split(key)
                .nth(1)
                .and_then(|r| r.split(' ').next())
                .and_then(|v| v.parse::<f64>().ok())
                .unwrap_or_else(|| panic!("no `{key}` in: {said}"))
        };
        // the failing core step's start
        let at = after("solver failure at t = ");
        assert!(
            at > t + 0.5 * dt_rest,
            "the failure should come after completed core steps of the call from {t}: {said}"
        );
        // the cut cells' limit (times the safety) at the failing step, below the step at
        // rest: what shrank
        let cut = after("cut cells ");
        assert!(cut < dt_rest, "{cut} against {dt_rest}: {said}");
        assert!(
            state_of(&a) == before,
            "the failed call left a changed state"
        );
        assert!(
            state_of(&a) == state_of(&b),
            "the failed call differs from its twin"
        );
        assert_eq!(a.dy.last_successful_time, t);
        return;
    }
    panic!("no call met the floor");
}

/// A snapshot restored over the scratch of a step that failed (a NaN velocity, or a B
/// mirrored in one cell, put in after the snapshot; the step's kernels ran on them before
/// the failure was found) continues bit for bit as the same snapshot restored into a fresh
/// simulation: nothing a failed step leaves behind outside the state is read again. This
/// is what fmi2DoStep's rollback relies on when the importer goes on from an earlier state
/// through fmi2DeSerializeFMUstate.
#[test]
fn restore_over_the_scratch_of_a_failed_step() {
    type Poison = fn(&mut eulerbush::Sim<2>);
    let sc = eulerbush::Scene::load("bush-model1", &["grid.cells=24".into()]).unwrap();
    let poisons: [(&str, Poison); 2] = [
        ("a NaN velocity", |s| s.set_velocity(|_| [f64::NAN, 0.0])),
        ("a mirrored B", |s| {
            s.set_b(0, |x| {
                if (x[0] - 0.018).abs() < 2e-3 && x[1].abs() < 2e-3 {
                    vec![-1.0, 1.0, 0.0]
                } else {
                    vec![1.0, 1.0, 0.0]
                }
            })
        }),
    ];
    for (what, poison) in poisons {
        let mut a = eulerbush::Sim::<2>::new(&sc).unwrap();
        let step = |s: &mut eulerbush::Sim<2>| {
            let dt = s.stable_dt();
            s.step_dt(dt).unwrap();
        };
        for _ in 0..30 {
            step(&mut a);
        }
        let snap = a.snapshot();
        let dt = a.stable_dt();
        poison(&mut a);
        assert!(a.step_dt(dt).is_err(), "{what}: the step should fail");
        a.restore(&snap).unwrap();
        let mut b = eulerbush::Sim::<2>::new(&sc).unwrap();
        b.restore(&snap).unwrap();
        for _ in 0..20 {
            step(&mut a);
            step(&mut b);
        }
        let (sa, sb) = (timeless(a.snapshot()), timeless(b.snapshot()));
        assert!(a.force()[0] != 0.0);
        assert!(
            sa == sb,
            "{what}: the run restored over a failed step's scratch diverged"
        );
    }
}
