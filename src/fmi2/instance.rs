//! One FMU instance in plain Rust: the FMI 2.0 Co-Simulation state machine, parameters,
//! inputs and outputs, and `do_step`. The C ABI in `super` only converts arguments and
//! forwards the log messages queued here.

use super::variables::{self, Binding, Causality, Ty, Var};
use crate::error::Error;
use crate::step::shaft::Motion;
use crate::{Scene, Simulation};
use std::path::PathBuf;

/// Status codes, as fmi2Status.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum Status {
    /// fmi2OK.
    Ok,
    /// fmi2Warning.
    Warning,
    /// fmi2Discard.
    Discard,
    /// fmi2Error.
    Error,
    /// fmi2Fatal.
    Fatal,
}

/// States of the calling sequence (FMI 2.0 section 4.2.4).
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub enum Phase {
    /// After fmi2Instantiate or fmi2Reset.
    Instantiated,
    /// Between fmi2EnterInitializationMode and fmi2ExitInitializationMode.
    Initialization,
    /// Ready for fmi2DoStep.
    StepComplete,
    /// fmi2DoStep returned fmi2Discard.
    StepFailed,
    /// After fmi2Terminate.
    Terminated,
    /// A call returned fmi2Error.
    Error,
}

/// Log categories the FMU declares.
pub const CATEGORIES: &[(&str, &str)] = &[
    ("logEvents", "initialization, scene and step information"),
    ("logStatusWarning", "calls that returned fmi2Warning"),
    ("logStatusDiscard", "steps that returned fmi2Discard"),
    ("logStatusError", "calls that returned fmi2Error"),
    ("logStatusFatal", "calls that returned fmi2Fatal"),
];

/// A queued log message.
#[derive(Debug, Clone)]
pub struct Message {
    /// Status it accompanies.
    pub status: Status,
    /// Category.
    pub category: &'static str,
    /// Text.
    pub text: String,
}

/// Forgetting time (s) of the running fit behind the tangent stiffness
/// (fmi2GetDirectionalDerivative): samples older than this weigh e^-1 and less.
pub const TANGENT_WINDOW: f64 = 0.01;

/// What the coupling with the master keeps between steps: the last input received (to
/// reconstruct the input's derivative when the master gives none), the force's time
/// derivative (output derivatives) and the running fit of the tangent stiffness.
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Coupling {
    /// Time and value of the inputs at the start of the last successful fmi2DoStep.
    pub last_input: Option<(f64, [f64; 2])>,
    /// Axes whose first derivative the master set for the coming step (the others are
    /// reconstructed from the inputs).
    pub deriv_axes: [bool; 2],
    /// The last core step of the last fmi2DoStep: its start time and force, so that a
    /// communication step of a single core step still extrapolates to its end.
    pub last_core: Option<(f64, [f64; 2])>,
    /// d force / dt at the end of the last step (N/s), from its last two core forces.
    pub dforce: [f64; 2],
    /// Per axis, exponentially forgetting least-squares sums of F_k = -(K x_k + C v_k)
    /// over the core steps (forgetting time [`TANGENT_WINDOW`]).
    pub tangent: [crate::identify::FitSums; 2],
}

/// The part of an instance that an FMU state captures.
#[derive(Debug, Clone)]
pub struct Dynamic {
    /// Calling-sequence state.
    pub phase: Phase,
    /// Current time.
    pub time: f64,
    /// Shaft displacement inputs.
    pub inputs: [f64; 2],
    /// First and second input derivatives per axis, for the next step.
    pub derivs: [[f64; 2]; 2],
    /// Force outputs.
    pub force: [f64; 2],
    /// Last core time step.
    pub dt: f64,
    /// Last max divergence.
    pub div_max: f64,
    /// Core steps in the last DoStep.
    pub substeps: i32,
    /// Time reached by the last successful DoStep.
    pub last_successful_time: f64,
    /// Whether the slave asks to terminate.
    pub terminated: bool,
    /// Size of the last successful communication step (0 before the first).
    pub h_prev: f64,
    /// Input history, force derivative and tangent fit.
    pub coupling: Coupling,
    /// The simulation (after initialization).
    pub sim: Option<Simulation>,
}

impl Dynamic {
    fn new() -> Self {
        Dynamic {
            phase: Phase::Instantiated,
            time: 0.0,
            inputs: [0.0; 2],
            derivs: [[0.0; 2]; 2],
            force: [0.0; 2],
            dt: 0.0,
            div_max: 0.0,
            substeps: 0,
            last_successful_time: 0.0,
            terminated: false,
            h_prev: 0.0,
            coupling: Coupling::default(),
            sim: None,
        }
    }
}

/// One FMU instance.
#[derive(Debug)]
pub struct Instance {
    /// Instance name given at instantiation.
    pub name: String,
    /// The FMU's resources folder, if the master gave one.
    pub resources: Option<PathBuf>,
    /// The default scene (a preset, or the resources' default_scene.toml).
    pub default_scene: Scene,
    /// Value of the `scene` parameter.
    pub scene_name: String,
    /// Real parameters set by the master: (value reference, value).
    pub real_params: Vec<(u32, f64)>,
    /// `grid.cells` if set.
    pub cells: Option<i32>,
    /// `solver.threads`.
    pub threads: i32,
    /// This instance's thread pool (built at initialization, dropped with the instance).
    pub pool: Option<InstancePool>,
    /// Start time from fmi2SetupExperiment.
    pub start_time: f64,
    /// Debug logging on.
    pub logging_on: bool,
    /// Enabled categories (all when none were named).
    pub categories: Vec<&'static str>,
    /// Everything a state snapshot captures.
    pub dy: Dynamic,
    /// Messages for the logger.
    pub log: Vec<Message>,
    /// The simulation's state at the start of the running fmi2DoStep, restored if the
    /// step fails; kept from one call to the next so that its arrays are reused (a
    /// communication step allocates nothing after the first). Scratch, not state.
    rollback: Option<crate::simulation::Snapshot>,
}

/// A thread pool whose drop waits until its worker threads have left the pool's code, so
/// that a master may unload the library right after fmi2FreeInstance.
#[derive(Debug)]
pub struct InstancePool {
    pool: Option<rayon::ThreadPool>,
    live: std::sync::Arc<(std::sync::Mutex<usize>, std::sync::Condvar)>,
}

impl InstancePool {
    /// Starts `n` worker threads.
    pub fn new(n: usize) -> Result<Self, rayon::ThreadPoolBuildError> {
        let live = std::sync::Arc::new((std::sync::Mutex::new(n), std::sync::Condvar::new()));
        let on_exit = live.clone();
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(n)
            .thread_name(|i| format!("eulerbush-{i}"))
            .exit_handler(move |_| {
                let (count, cv) = &*on_exit;
                if let Ok(mut c) = count.lock() {
                    *c = c.saturating_sub(1);
                    cv.notify_all();
                }
            })
            .build()?;
        Ok(InstancePool {
            pool: Some(pool),
            live,
        })
    }

    /// Runs `f` on the pool.
    pub fn install<R: Send>(&self, f: impl FnOnce() -> R + Send) -> R {
        match &self.pool {
            Some(p) => p.install(f),
            None => f(),
        }
    }
}

impl Drop for InstancePool {
    fn drop(&mut self) {
        // dropping the pool asks the workers to stop; wait (bounded) until they have
        drop(self.pool.take());
        let (count, cv) = &*self.live;
        if let Ok(guard) = count.lock() {
            let _ = cv.wait_timeout_while(guard, std::time::Duration::from_secs(5), |c| *c > 0);
        }
    }
}

/// How far the shaft may be displaced: the radial clearance to the housing less two cells
/// (or to the domain's walls without a housing).
fn travel_limit(sim: &Simulation) -> f64 {
    let sc = sim.scene();
    let Some(sh) = &sc.shaft else { return 0.0 };
    // the simulation's own grid (resolving the scene's again would allocate every step)
    let (min, hs, n) = sim.plane_grid();
    let h = hs[0].max(hs[1]);
    match &sc.housing {
        Some(ho) => {
            let off = ((sh.centre[0] - ho.centre[0]).powi(2)
                + (sh.centre[1] - ho.centre[1]).powi(2))
            .sqrt();
            ho.radius - sh.radius - off - 2.0 * h
        }
        None => {
            let mut m = f64::INFINITY;
            for k in 0..2 {
                let lo = min[k];
                let hi = min[k] + n[k] as f64 * hs[k];
                m = m
                    .min(sh.centre[k] - sh.radius - lo)
                    .min(hi - sh.centre[k] - sh.radius);
            }
            m - 2.0 * h
        }
    }
}

/// File name of the default scene inside a standalone FMU's resources.
pub const DEFAULT_SCENE_FILE: &str = "default_scene.toml";

/// The default scene of an FMU with these resources: resources/default_scene.toml if
/// present, else the annulus-elastic preset.
pub fn default_scene(resources: Option<&std::path::Path>) -> Result<(String, Scene), Error> {
    if let Some(r) = resources {
        let p = r.join(DEFAULT_SCENE_FILE);
        if p.is_file() {
            let s = Scene::load(&p.display().to_string(), &[])?;
            return Ok((DEFAULT_SCENE_FILE.to_string(), s));
        }
    }
    Ok((
        crate::scene::DEFAULT_SCENE.to_string(),
        Scene::load(crate::scene::DEFAULT_SCENE, &[])?,
    ))
}

impl Instance {
    /// A new instance in the Instantiated state.
    pub fn new(name: &str, resources: Option<PathBuf>, logging_on: bool) -> Result<Self, Error> {
        let (scene_name, default_scene) = default_scene(resources.as_deref())?;
        Ok(Instance {
            name: name.to_string(),
            resources,
            default_scene,
            scene_name,
            real_params: vec![],
            cells: None,
            threads: 1,
            pool: None,
            start_time: 0.0,
            logging_on,
            categories: vec![],
            dy: Dynamic::new(),
            log: vec![],
            rollback: None,
        })
    }

    /// Queues a message; debug messages only when logging is on and the category enabled.
    pub fn say(&mut self, status: Status, category: &'static str, text: impl Into<String>) {
        let always = status >= Status::Discard;
        let enabled =
            self.logging_on && (self.categories.is_empty() || self.categories.contains(&category));
        if always || enabled {
            self.log.push(Message {
                status,
                category,
                text: text.into(),
            });
        }
    }

    /// Answers fmi2Discard (what the standard gives for a status the FMU does not
    /// provide): queues the message and returns `Status::Discard`.
    pub fn discard(&mut self, text: impl Into<String>) -> Status {
        self.say(Status::Discard, "logStatusDiscard", text);
        Status::Discard
    }

    /// Reports an error: queues the message and returns `Status::Error`.
    pub fn error(&mut self, text: impl Into<String>) -> Status {
        self.say(Status::Error, "logStatusError", text);
        Status::Error
    }

    fn bad_state(&mut self, call: &str) -> Status {
        let ph = self.dy.phase;
        self.error(format!("{call}: not allowed in state {ph:?}"))
    }

    /// fmi2SetDebugLogging.
    pub fn set_debug_logging(&mut self, on: bool, cats: &[String]) -> Status {
        let mut enabled = vec![];
        for c in cats {
            match CATEGORIES.iter().find(|(n, _)| n == c) {
                Some((n, _)) => enabled.push(*n),
                None => {
                    return self.error(format!(
                        "fmi2SetDebugLogging: unknown log category `{c}`; declared: {}",
                        CATEGORIES
                            .iter()
                            .map(|(n, _)| *n)
                            .collect::<Vec<_>>()
                            .join(", ")
                    ))
                }
            }
        }
        self.logging_on = on;
        self.categories = enabled;
        Status::Ok
    }

    /// fmi2SetupExperiment.
    pub fn setup_experiment(&mut self, start: f64, stop: Option<f64>) -> Status {
        if self.dy.phase != Phase::Instantiated {
            return self.bad_state("fmi2SetupExperiment");
        }
        if !start.is_finite() {
            return self.error(format!(
                "fmi2SetupExperiment: startTime {start} is not finite"
            ));
        }
        if let Some(s) = stop {
            if !(s.is_finite() && s >= start) {
                return self.error(format!(
                    "fmi2SetupExperiment: stopTime {s} must be finite and >= startTime {start}"
                ));
            }
        }
        self.start_time = start;
        self.dy.time = start;
        Status::Ok
    }

    /// Resolves a `scene` value: a preset, a file in the resources, or an absolute path.
    pub fn resolve_scene(&self, value: &str) -> Option<String> {
        if crate::scene::preset_text(value).is_some() {
            return Some(value.to_string());
        }
        if let Some(r) = &self.resources {
            let p = r.join(value);
            if !value.is_empty() && p.is_file() {
                return Some(p.display().to_string());
            }
        }
        let p = std::path::Path::new(value);
        if p.is_absolute() && p.is_file() {
            return Some(value.to_string());
        }
        None
    }

    /// The scene as parameterised now.
    pub fn build_scene(&self) -> Result<Scene, Error> {
        let src = self.resolve_scene(&self.scene_name).ok_or_else(|| {
            Error::UnknownScene(format!(
                "{} (parameter `scene`: not a preset, not a file in the FMU's resources, not an absolute path)",
                self.scene_name
            ))
        })?;
        let base = Scene::load(&src, &[])?;
        // a parameter written at its declared start value (the default scene's) is no
        // request when another scene is chosen: masters write every parameter at its start
        // value before initialization, and that must not turn the chosen scene's values
        // into the default scene's
        let other = base != self.default_scene;
        let mut sets = vec![];
        for &(vr, v) in &self.real_params {
            let var = variables::lookup(Ty::Real, vr).expect("set only for known parameters");
            let Binding::SceneKey(key) = var.binding else {
                continue;
            };
            if other && v == variables::real_start(&self.default_scene, key) {
                continue;
            }
            if !variables::scene_has(&base, key) {
                // the declared start value for a material the scene lacks is no request
                if v == variables::real_start(&self.default_scene, key) {
                    continue;
                }
                return Err(Error::scene(
                    &self.scene_name,
                    key,
                    format!("parameter set to {v}, but the scene has no such material property"),
                ));
            }
            sets.push(format!("{key}={v:?}"));
        }
        if let Some(c) = self.cells {
            if !(other && c == variables::cells_start(&self.default_scene)) {
                sets.push(format!("grid.cells={c}"));
            }
        }
        let mut scene = Scene::load(&src, &sets)?;
        // the FMU reports the force alone: it leaves the energy budget's passes out
        scene.output.energy_budget = false;
        if scene.shaft.is_none() {
            return Err(Error::scene(
                &self.scene_name,
                "shaft",
                "the FMU drives a shaft, and this scene has none",
            ));
        }
        Ok(scene)
    }

    fn settable(&mut self, var: &Var, call: &str) -> Result<(), Status> {
        let ph = self.dy.phase;
        let ok = match var.causality {
            Causality::Parameter => matches!(ph, Phase::Instantiated | Phase::Initialization),
            Causality::Input => matches!(
                ph,
                Phase::Instantiated | Phase::Initialization | Phase::StepComplete
            ),
            Causality::Output => false,
        };
        if ok {
            Ok(())
        } else if var.causality == Causality::Output {
            Err(self.error(format!(
                "{call}: `{}` is an output and cannot be set",
                var.name
            )))
        } else {
            Err(self.error(format!(
                "{call}: `{}` ({:?}) cannot be set in state {ph:?}",
                var.name, var.causality
            )))
        }
    }

    fn var(&mut self, ty: Ty, vr: u32, call: &str) -> Result<&'static Var, Status> {
        variables::lookup(ty, vr).ok_or_else(|| {
            self.error(format!(
                "{call}: no {ty:?} variable with value reference {vr}"
            ))
        })
    }

    fn gettable(&mut self, call: &str) -> Result<(), Status> {
        match self.dy.phase {
            Phase::Instantiated => Err(self.bad_state(call)),
            _ => Ok(()),
        }
    }

    /// fmi2SetReal.
    pub fn set_real(&mut self, vrs: &[u32], vals: &[f64]) -> Status {
        for (&vr, &v) in vrs.iter().zip(vals) {
            let var = match self.var(Ty::Real, vr, "fmi2SetReal") {
                Ok(v) => v,
                Err(s) => return s,
            };
            if let Err(s) = self.settable(var, "fmi2SetReal") {
                return s;
            }
            if !v.is_finite() {
                return self.error(format!("fmi2SetReal: `{}` = {v} is not finite", var.name));
            }
            match var.binding {
                Binding::ShaftInput(k) => self.dy.inputs[k] = v,
                Binding::SceneKey(_) => {
                    self.real_params.retain(|(r, _)| *r != vr);
                    self.real_params.push((vr, v));
                }
                _ => unreachable!("only inputs and parameters are settable"),
            }
        }
        Status::Ok
    }

    /// fmi2GetReal.
    pub fn get_real(&mut self, vrs: &[u32], out: &mut [f64]) -> Status {
        if let Err(s) = self.gettable("fmi2GetReal") {
            return s;
        }
        for (i, &vr) in vrs.iter().enumerate() {
            let var = match self.var(Ty::Real, vr, "fmi2GetReal") {
                Ok(v) => v,
                Err(s) => return s,
            };
            out[i] = match var.binding {
                Binding::ShaftInput(k) => self.dy.inputs[k],
                Binding::Force(k) => self.dy.force[k],
                Binding::TimeStep => self.dy.dt,
                Binding::DivMax => self.dy.div_max,
                // the value in effect: the simulation's scene, or before it exists the scene
                // as parameterised now (a parameter at its start value may not apply, see
                // build_scene); what was set if that scene does not load
                Binding::SceneKey(key) => {
                    let sc = match self.dy.sim.as_ref() {
                        Some(s) => Some(s.scene().clone()),
                        None => self.build_scene().ok(),
                    };
                    match (sc, self.real_params.iter().find(|(r, _)| *r == vr)) {
                        (Some(sc), _) if variables::scene_has(&sc, key) => {
                            variables::real_start(&sc, key)
                        }
                        (_, Some((_, v))) => *v,
                        (Some(sc), None) => variables::real_start(&sc, key),
                        (None, None) => variables::real_start(&self.default_scene, key),
                    }
                }
                _ => 0.0,
            };
        }
        Status::Ok
    }

    /// fmi2SetInteger.
    pub fn set_integer(&mut self, vrs: &[u32], vals: &[i32]) -> Status {
        for (&vr, &v) in vrs.iter().zip(vals) {
            let var = match self.var(Ty::Integer, vr, "fmi2SetInteger") {
                Ok(v) => v,
                Err(s) => return s,
            };
            if let Err(s) = self.settable(var, "fmi2SetInteger") {
                return s;
            }
            if v < 1 {
                return self.error(format!(
                    "fmi2SetInteger: `{}` = {v}: expected at least 1",
                    var.name
                ));
            }
            match var.binding {
                Binding::Threads if v > 256 => {
                    return self.error(format!(
                        "fmi2SetInteger: `{}` = {v}: expected at most 256",
                        var.name
                    ))
                }
                Binding::Threads => self.threads = v,
                _ => self.cells = Some(v),
            }
        }
        Status::Ok
    }

    /// fmi2GetInteger.
    pub fn get_integer(&mut self, vrs: &[u32], out: &mut [i32]) -> Status {
        if let Err(s) = self.gettable("fmi2GetInteger") {
            return s;
        }
        for (i, &vr) in vrs.iter().enumerate() {
            let var = match self.var(Ty::Integer, vr, "fmi2GetInteger") {
                Ok(v) => v,
                Err(s) => return s,
            };
            out[i] = match var.binding {
                Binding::Substeps => self.dy.substeps,
                Binding::Threads => self.threads,
                _ => match self.dy.sim.as_ref() {
                    Some(sim) => variables::cells_start(sim.scene()),
                    // before the simulation exists: the scene as parameterised now
                    None => self.build_scene().map_or_else(
                        |_| {
                            self.cells
                                .unwrap_or_else(|| variables::cells_start(&self.default_scene))
                        },
                        |sc| variables::cells_start(&sc),
                    ),
                },
            };
        }
        Status::Ok
    }

    /// fmi2SetString.
    pub fn set_string(&mut self, vrs: &[u32], vals: &[String]) -> Status {
        for (&vr, v) in vrs.iter().zip(vals) {
            let var = match self.var(Ty::String, vr, "fmi2SetString") {
                Ok(v) => v,
                Err(s) => return s,
            };
            if let Err(s) = self.settable(var, "fmi2SetString") {
                return s;
            }
            if self.resolve_scene(v).is_none() {
                return self.error(format!(
                    "fmi2SetString: scene `{v}` is not a preset ({}), not a file in the FMU's resources and not an absolute path to a file",
                    crate::scene::PRESETS.iter().map(|p| p.name).collect::<Vec<_>>().join(", ")
                ));
            }
            self.scene_name = v.clone();
        }
        Status::Ok
    }

    /// fmi2GetString.
    pub fn get_string(&mut self, vrs: &[u32]) -> Result<Vec<String>, Status> {
        self.gettable("fmi2GetString")?;
        let mut out = vec![];
        for &vr in vrs {
            self.var(Ty::String, vr, "fmi2GetString")?;
            out.push(self.scene_name.clone());
        }
        Ok(out)
    }

    /// fmi2EnterInitializationMode: checks that the scene loads.
    pub fn enter_initialization(&mut self) -> Status {
        if self.dy.phase != Phase::Instantiated {
            return self.bad_state("fmi2EnterInitializationMode");
        }
        if let Err(e) = self.build_scene() {
            self.dy.phase = Phase::Error;
            return self.error(format!("fmi2EnterInitializationMode: {e}"));
        }
        self.dy.phase = Phase::Initialization;
        Status::Ok
    }

    /// fmi2ExitInitializationMode: builds the simulation with the shaft at rest.
    pub fn exit_initialization(&mut self) -> Status {
        if self.dy.phase != Phase::Initialization {
            return self.bad_state("fmi2ExitInitializationMode");
        }
        if self.pool.is_none() {
            match InstancePool::new(self.threads as usize) {
                Ok(p) => self.pool = Some(p),
                Err(e) => {
                    self.dy.phase = Phase::Error;
                    return self.error(format!(
                        "fmi2ExitInitializationMode: cannot start {} threads: {e}",
                        self.threads
                    ));
                }
            }
        }
        let built = self.build_scene().and_then(|sc| {
            let mut sim = Simulation::new(&sc)?;
            sim.set_motion(Motion::Polynomial {
                t0: self.start_time,
                len: 0.0,
                c: [[0.0; 4]; 2],
            });
            sim.set_time(self.start_time);
            Ok((sc, sim))
        });
        match built {
            Ok((sc, sim)) => {
                self.say(
                    Status::Ok,
                    "logEvents",
                    format!(
                        "scene `{}`: dimension {}, {} cells along the longest side",
                        sc.name,
                        sc.dimension,
                        variables::cells_start(&sc)
                    ),
                );
                self.dy.sim = Some(sim);
                self.dy.force = [0.0; 2];
                self.dy.last_successful_time = self.dy.time;
                self.dy.phase = Phase::StepComplete;
                let [x, y] = self.dy.inputs;
                if x != 0.0 || y != 0.0 {
                    // the scene paints the bush undeformed around the shaft at rest; a
                    // displaced start would be another bush
                    self.say(
                        Status::Warning,
                        "logStatusWarning",
                        format!(
                            "fmi2ExitInitializationMode: the bush starts undeformed with the shaft at rest; the input set before initialization, ({x}, {y}) m, is reached over the first step"
                        ),
                    );
                    return Status::Warning;
                }
                Status::Ok
            }
            Err(e) => {
                self.dy.phase = Phase::Error;
                self.error(format!("fmi2ExitInitializationMode: {e}"))
            }
        }
    }

    /// fmi2SetRealInputDerivatives (orders 1 and 2).
    pub fn set_input_derivatives(&mut self, vrs: &[u32], orders: &[i32], vals: &[f64]) -> Status {
        if !matches!(
            self.dy.phase,
            Phase::Instantiated | Phase::Initialization | Phase::StepComplete
        ) {
            return self.bad_state("fmi2SetRealInputDerivatives");
        }
        for i in 0..vrs.len() {
            let (vr, order, v) = (vrs[i], orders[i], vals[i]);
            let Some(var) = variables::lookup(Ty::Real, vr) else {
                return self.error(format!(
                    "fmi2SetRealInputDerivatives: no Real variable with value reference {vr}"
                ));
            };
            let Binding::ShaftInput(k) = var.binding else {
                return self.error(format!(
                    "fmi2SetRealInputDerivatives: `{}` is not an input",
                    var.name
                ));
            };
            if !(1..=2).contains(&order) {
                return self.error(format!(
                    "fmi2SetRealInputDerivatives: order {order} for `{}`: orders 1 and 2 are supported",
                    var.name
                ));
            }
            if !v.is_finite() {
                return self.error(format!(
                    "fmi2SetRealInputDerivatives: `{}` derivative {v} is not finite",
                    var.name
                ));
            }
            self.dy.derivs[order as usize - 1][k] = v;
            if order == 1 {
                self.dy.coupling.deriv_axes[k] = true;
            }
        }
        Status::Ok
    }

    /// The input's reconstruction over the coming step: the master's derivatives when it
    /// gave them, else the slope of the last two inputs received,
    /// d1 = (x_n - x_n-1) / (t_n - t_n-1), and d2 = 0. The reconstruction x_n + d1 tau is
    /// then second-order accurate in h: the shaft reaches the master's displacement at
    /// t_n + h up to O(h^2) (an error in phase with the displacement, so no damping at
    /// leading order) instead of lagging one step behind it. (The parabola through three
    /// inputs would be third order, but turns a jump J into an excursion to 3 J and back
    /// through 0.) Before the second input d1 = 0.
    pub fn input_derivatives(&self) -> [[f64; 2]; 2] {
        let mut d = [[0.0; 2]; 2];
        let last = self.dy.coupling.last_input;
        for k in 0..2 {
            if self.dy.coupling.deriv_axes[k] {
                // the master's, per axis (a second derivative only with a first)
                d[0][k] = self.dy.derivs[0][k];
                d[1][k] = self.dy.derivs[1][k];
            } else if let Some((t1, x1)) = last {
                let h1 = self.dy.time - t1;
                if h1 > 0.0 {
                    d[0][k] = (self.dy.inputs[k] - x1[k]) / h1;
                }
            }
        }
        d
    }

    /// The shaft's motion over [t, t + h]: continuous in position and velocity, following
    /// the input's reconstruction (see [`Instance::input_derivatives`])
    /// x_in(tau) = x + d1 tau + d2 tau^2 / 2 plus a cubic Hermite correction that starts at
    /// the shaft's actual position and velocity and vanishes with its slope at
    /// tau = H = max(h, previous h). With equal steps H = h and the shaft is on the
    /// reconstruction at the end; a step shorter than the last (say the one before a stop
    /// time) corrects only part of the mismatch, so that it never turns into a velocity
    /// spike. A jump in the input becomes a finite velocity: without derivatives, a jump J
    /// after steady inputs is extrapolated to 2 J over the step, and the next step brings
    /// the shaft back to J, at speeds of order J / h.
    pub fn motion_for_step(&self, h: f64) -> Motion {
        self.motion_with(h, self.input_derivatives())
    }

    fn motion_with(&self, h: f64, d: [[f64; 2]; 2]) -> Motion {
        let kin = self
            .dy
            .sim
            .as_ref()
            .map(|s| s.kinematics())
            .unwrap_or_default();
        let hw = h.max(self.dy.h_prev);
        let mut c = [[0.0; 4]; 2];
        for k in 0..2 {
            let (xs, vs, x) = (kin.x[k], kin.v[k], self.dy.inputs[k]);
            let (d1, d2) = (d[0][k], d[1][k]);
            let e0 = xs - x;
            let e1 = vs - d1;
            c[k] = [
                xs,
                vs,
                0.5 * d2 - 3.0 * e0 / (hw * hw) - 2.0 * e1 / hw,
                2.0 * e0 / (hw * hw * hw) + e1 / (hw * hw),
            ];
        }
        Motion::Polynomial {
            t0: self.dy.time,
            len: h,
            c,
        }
    }

    /// fmi2DoStep.
    pub fn do_step(&mut self, t: f64, h: f64) -> Status {
        if self.dy.phase != Phase::StepComplete {
            return self.bad_state("fmi2DoStep");
        }
        let tol = 1e-9 * (1.0 + self.dy.time.abs());
        if !t.is_finite() || (t - self.dy.time).abs() > tol {
            return self.error(format!(
                "fmi2DoStep: currentCommunicationPoint {t} differs from the FMU's time {}",
                self.dy.time
            ));
        }
        if !(h.is_finite() && h > 0.0) {
            return self.error(format!(
                "fmi2DoStep: communicationStepSize {h} must be finite and > 0"
            ));
        }
        let Some(limit) = self.dy.sim.as_ref().map(travel_limit) else {
            return self.error("fmi2DoStep: no simulation (initialization did not complete)");
        };
        let [x, y] = self.dy.inputs;
        if (x * x + y * y).sqrt() >= limit {
            return self.error(format!(
                "fmi2DoStep: shaft displacement ({x}, {y}) m reaches the clearance: it must stay below {limit:.4e} m (housing bore less shaft radius less two cells)"
            ));
        }
        // the kernels run on the instance's own pool: one applied state (after fmi2Reset,
        // or into an instance never initialised) has none yet
        if self.pool.is_none() {
            match InstancePool::new(self.threads as usize) {
                Ok(p) => self.pool = Some(p),
                Err(e) => {
                    return self.error(format!(
                        "fmi2DoStep: cannot start {} threads: {e}",
                        self.threads
                    ))
                }
            }
        }
        let mut motion = self.motion_for_step(h);
        // the rate extrapolates: a jump of the input to within the clearance may carry the
        // path beyond it; then this step heads for the input at rest instead, and returns
        // fmi2Warning saying so
        let mut status = Status::Ok;
        if path_reach(&motion, h) >= limit {
            motion = self.motion_with(h, [[0.0; 2]; 2]);
            status = Status::Warning;
            self.say(
                Status::Warning,
                "logStatusWarning",
                format!(
                    "fmi2DoStep at t = {t}: the input's extrapolated rate would carry the shaft past the clearance ({limit:.4e} m); this step heads for the input ({x}, {y}) m without it"
                ),
            );
        }
        let reuse = self.rollback.take();
        let Some(sim) = self.dy.sim.as_mut() else {
            return self.error("fmi2DoStep: no simulation (initialization did not complete)");
        };
        let backup = match reuse {
            Some(mut b) => {
                sim.snapshot_into(&mut b);
                b
            }
            None => sim.snapshot(),
        };
        let defects0 = {
            let st = sim.stats();
            st.map_folds + st.map_extension_fallbacks
        };
        sim.set_motion(motion);
        let t0 = self.dy.time;
        let t_end = t0 + h;
        let mut n = 0;
        let mut prev: Option<(f64, [f64; 2])> = None;
        let mut last: Option<(f64, [f64; 2])> = self.dy.coupling.last_core;
        let eps = 1e-12 * h;
        let mut failure = None;
        let mut tangent = self.dy.coupling.tangent;
        let steps = || {
            while sim.time() < t_end - eps {
                let dt = crate::simulation::substep(sim.stable_dt(), t_end - sim.time());
                let ts = sim.time();
                let k0 = sim.kinematics();
                if let Err(e) = sim.step_dt(dt) {
                    failure = Some(e.to_string());
                    break;
                }
                n += 1;
                prev = last;
                let f = sim.force();
                last = Some((ts, f));
                // the force of a step belongs to the kinematics at its start
                let forget = (-dt / TANGENT_WINDOW).exp();
                for k in 0..2 {
                    tangent[k].decay(forget);
                    tangent[k].add(k0.x[k], k0.v[k], f[k], dt);
                }
            }
            if failure.is_none() && !sim.all_finite() {
                failure = Some(format!("non-finite state at t = {t_end}"));
            }
        };
        // the kernels run on this instance's own pool, never on a global one
        if let Some(pool) = &self.pool {
            pool.install(steps);
        }
        if let Some(msg) = failure {
            // the snapshot is this simulation's own, so its sizes fit
            let restored = sim.restore(&backup);
            self.rollback = Some(backup);
            if let Err(e) = restored {
                self.dy.phase = Phase::Error;
                return self.error(format!(
                    "fmi2DoStep from t = {t0} with h = {h}: {msg}; the step could not be rolled back: {e}"
                ));
            }
            self.dy.phase = Phase::StepFailed;
            self.dy.terminated = true;
            self.dy.last_successful_time = t0;
            self.say(
                Status::Discard,
                "logStatusDiscard",
                format!("fmi2DoStep from t = {t0} with h = {h}: {msg}; the step was rolled back"),
            );
            return Status::Discard;
        }
        self.rollback = Some(backup);
        // force at t_end, extrapolated linearly from the last two core steps; its slope is
        // the output derivative
        (self.dy.force, self.dy.coupling.dforce) = match (prev, last) {
            (Some((t1, f1)), Some((t2, f2))) if t2 > t1 => {
                let s = (t_end - t2) / (t2 - t1);
                let slope = [(f2[0] - f1[0]) / (t2 - t1), (f2[1] - f1[1]) / (t2 - t1)];
                (
                    [f2[0] + s * (f2[0] - f1[0]), f2[1] + s * (f2[1] - f1[1])],
                    slope,
                )
            }
            (_, Some((_, f))) => (f, [0.0; 2]),
            _ => (self.dy.force, [0.0; 2]),
        };
        self.dy.coupling.tangent = tangent;
        self.dy.coupling.last_input = Some((t0, self.dy.inputs));
        self.dy.coupling.last_core = last;
        self.dy.coupling.deriv_axes = [false; 2];
        let rep = sim.last();
        let st = sim.stats();
        // (the fluid side's fallbacks are in the run's statistics, not a warning: no
        // stress reads those nodes while they are not the rubber's own)
        let defects = st.map_folds + st.map_extension_fallbacks - defects0;
        self.dy.dt = rep.dt;
        self.dy.div_max = rep.div_max;
        self.dy.substeps = n;
        if defects > 0 {
            status = Status::Warning;
            self.say(
                Status::Warning,
                "logStatusWarning",
                format!(
                    "fmi2DoStep from t = {t0} with h = {h}: the reference map folded or could not be extended across a rigid surface at {defects} places (the carried B kept at a fold, the body's own map at an extension's fallback; the grid is too coarse for the strain at the rigid surfaces)"
                ),
            );
        }
        self.dy.time = t_end;
        self.dy.last_successful_time = t_end;
        self.dy.h_prev = h;
        self.dy.derivs = [[0.0; 2]; 2];
        status
    }

    /// fmi2GetRealOutputDerivatives: order 1 of `force.x`, `force.y`, the slope of the
    /// force over the last core step of the last fmi2DoStep (N/s).
    pub fn output_derivatives(&mut self, vrs: &[u32], orders: &[i32], out: &mut [f64]) -> Status {
        if let Err(s) = self.gettable("fmi2GetRealOutputDerivatives") {
            return s;
        }
        for i in 0..vrs.len() {
            let var = match self.var(Ty::Real, vrs[i], "fmi2GetRealOutputDerivatives") {
                Ok(v) => v,
                Err(s) => return s,
            };
            let Binding::Force(k) = var.binding else {
                return self.error(format!(
                    "fmi2GetRealOutputDerivatives: `{}` has no derivative; only force.x and force.y do",
                    var.name
                ));
            };
            if orders[i] != 1 {
                return self.error(format!(
                    "fmi2GetRealOutputDerivatives: order {} for `{}`: only order 1 is provided (maxOutputDerivativeOrder=\"1\")",
                    orders[i], var.name
                ));
            }
            out[i] = self.dy.coupling.dforce[k];
        }
        Status::Ok
    }

    /// The tangent stiffness d force_k / d shaft_k (N/m, negative: the bush pulls back) per
    /// axis, and whether it comes from the running fit. The fit is F_k = -(K x_k + C v_k)
    /// over the core steps with forgetting time [`TANGENT_WINDOW`]: once the samples weigh
    /// half a window (after tau ln 2 = 6.9 ms of motion) and x and v are far from collinear
    /// over it, it gives -K of the motion the bush is in (the in-phase, dynamic stiffness at
    /// the frequency it moves at, for motions faster than about 1 / TANGENT_WINDOW; the
    /// damping C stays out). It is d force / d shaft displacement of the bush; the
    /// sensitivity of the next output to an input without derivatives is larger, because
    /// the reconstruction uses that input twice (its value and the rate from it). Before that, the static stiffness of a bonded incompressible
    /// annulus with the scene's shaft and housing radii and background shear modulus,
    /// 4 pi G L / (ln(b/a) - (b^2 - a^2) / (b^2 + a^2)). Cross terms are taken as 0.
    pub fn tangent_stiffness(&self) -> [(f64, bool); 2] {
        let fallback = self
            .dy
            .sim
            .as_ref()
            .map_or(0.0, |s| -static_stiffness(s.scene()));
        std::array::from_fn(|k| {
            let t = &self.dy.coupling.tangent[k];
            match t.solve() {
                Some(f)
                    if t.weight() > 0.5 * TANGENT_WINDOW
                        && t.independence() > 0.1
                        && f.k.is_finite() =>
                {
                    (-f.k, true)
                }
                _ => (fallback, false),
            }
        })
    }

    /// fmi2GetDirectionalDerivative: d(force) = J d(shaft) with J the diagonal tangent
    /// stiffness of [`Instance::tangent_stiffness`]; unknowns must be outputs `force.*`,
    /// knowns inputs `shaft.*`.
    pub fn directional_derivative(
        &mut self,
        unknowns: &[u32],
        knowns: &[u32],
        dv: &[f64],
        out: &mut [f64],
    ) -> Status {
        if !matches!(
            self.dy.phase,
            Phase::Initialization | Phase::StepComplete | Phase::StepFailed | Phase::Terminated
        ) {
            return self.bad_state("fmi2GetDirectionalDerivative");
        }
        let mut axes_in = vec![];
        for &vr in knowns {
            match variables::lookup(Ty::Real, vr).map(|v| v.binding) {
                Some(Binding::ShaftInput(k)) => axes_in.push(k),
                _ => {
                    return self.error(format!(
                        "fmi2GetDirectionalDerivative: known {vr} is not an input (shaft.x = 0, shaft.y = 1)"
                    ))
                }
            }
        }
        // in Initialization Mode there is no simulation yet: the static estimate of the
        // scene being set up
        let j = if self.dy.sim.is_some() {
            self.tangent_stiffness()
        } else {
            match self.build_scene() {
                Ok(sc) => [(-static_stiffness(&sc), false); 2],
                Err(e) => return self.error(format!("fmi2GetDirectionalDerivative: {e}")),
            }
        };
        for (i, &vr) in unknowns.iter().enumerate() {
            let binding = variables::lookup(Ty::Real, vr).map(|v| v.binding);
            let k = match binding {
                Some(Binding::Force(k)) => k,
                // the solver's diagnostics do not depend on the input in any usable way
                Some(Binding::TimeStep | Binding::DivMax) => {
                    out[i] = 0.0;
                    continue;
                }
                _ => {
                    return self.error(format!(
                        "fmi2GetDirectionalDerivative: unknown {vr} is not an output (force.x = 2, force.y = 3, solver.time_step = 4, solver.div_max = 5)"
                    ))
                }
            };
            out[i] = axes_in
                .iter()
                .zip(dv)
                .filter(|(&a, _)| a == k)
                .map(|(_, d)| j[k].0 * d)
                .sum();
        }
        Status::Ok
    }

    /// fmi2Terminate.
    pub fn terminate(&mut self) -> Status {
        match self.dy.phase {
            Phase::StepComplete | Phase::StepFailed | Phase::Initialization => {
                self.dy.phase = Phase::Terminated;
                Status::Ok
            }
            _ => self.bad_state("fmi2Terminate"),
        }
    }

    /// fmi2Reset: back to the state right after instantiation.
    pub fn reset(&mut self) -> Status {
        let (scene_name, _) = match default_scene(self.resources.as_deref()) {
            Ok(x) => x,
            Err(e) => return self.error(format!("fmi2Reset: {e}")),
        };
        self.scene_name = scene_name;
        self.real_params.clear();
        self.cells = None;
        self.threads = 1;
        self.pool = None;
        self.start_time = 0.0;
        self.dy = Dynamic::new();
        // the old scene's rollback copy: its memory is not kept past a reset
        self.rollback = None;
        Status::Ok
    }

    /// Whether state snapshots may be taken or applied now.
    pub fn state_ops_allowed(&self) -> bool {
        !matches!(self.dy.phase, Phase::Error)
    }
}

/// The static stiffness (N/m, > 0) of a bonded incompressible plane-strain annulus with the
/// scene's shaft radius a, housing radius b, axial length L and the shear modulus G of its
/// background material: 4 pi G L / (ln(b/a) - (b^2 - a^2) / (b^2 + a^2)). 0 when the scene
/// has no shaft, housing or elastic background.
pub fn static_stiffness(sc: &Scene) -> f64 {
    let (Some(sh), Some(ho)) = (&sc.shaft, &sc.housing) else {
        return 0.0;
    };
    let g = sc
        .materials
        .get(&sc.background)
        .and_then(|m| m.shear_modulus)
        .unwrap_or(0.0);
    let (a, b) = (sh.radius, ho.radius);
    if !(a > 0.0 && b > a && g > 0.0) {
        return 0.0;
    }
    let d = (b / a).ln() - (b * b - a * a) / (b * b + a * a);
    4.0 * std::f64::consts::PI * g * sc.axial_length / d
}

/// The largest distance from rest the shaft reaches on `m` over [0, h] (sampled finely
/// enough for a cubic: 64 points and the ends).
fn path_reach(m: &Motion, h: f64) -> f64 {
    let Motion::Polynomial { c, .. } = m else {
        return 0.0;
    };
    (0..=64)
        .map(|i| {
            let tau = h * i as f64 / 64.0;
            let p = |k: usize| c[k][0] + tau * (c[k][1] + tau * (c[k][2] + tau * c[k][3]));
            p(0).hypot(p(1))
        })
        .fold(0.0, f64::max)
}
