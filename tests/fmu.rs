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

/// A jump of the input becomes a finite shaft velocity spread over one step, and the core
/// takes more sub-steps while the shaft moves fast (advective limit).
#[test]
fn input_jump_is_a_finite_velocity() {
    let mut i = Instance::new("jump", None, false).unwrap();
    i.set_integer(&[0], &[20]);
    i.enter_initialization();
    i.exit_initialization();
    let h = 1e-5;
    i.do_step(0.0, h);
    let calm = i.dy.substeps;
    i.set_real(&[0], &[5e-3]);
    assert_eq!(i.do_step(h, h), Status::Ok);
    let kin = i.dy.sim.as_ref().unwrap().kinematics();
    assert!((kin.x[0] - 5e-3).abs() < 1e-15);
    assert!((kin.v[0] - 5e-3 / h).abs() < 1e-6, "{:?}", kin);
    assert!(i.dy.substeps > calm, "{} vs {calm}", i.dy.substeps);
    assert!(i.dy.force[0].is_finite());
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
