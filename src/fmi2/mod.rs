//! The FMI 2.0 Co-Simulation adapter: the 34 common and co-simulation entry points, as
//! unprefixed C symbols of the cdylib. No numerics here: [`instance::Instance`] holds the
//! calling-sequence state machine and drives the core; this module converts arguments,
//! catches panics (none crosses the C ABI: they become fmi2Fatal with a logged message)
//! and forwards queued messages to the master's logger with a "%s" format.

#![allow(non_snake_case, clippy::missing_safety_doc)]

pub mod instance;
pub mod model_description;
pub mod package;
pub mod state;
pub mod variables;

use fmi_sys::fmi2::*;
use instance::{Instance, Status};
use state::StateCopy;
use std::ffi::{c_char, CStr, CString};
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::path::PathBuf;

/// The GUID in modelDescription.xml of the general FMU (the presets); change it whenever
/// the variable table changes. A standalone FMU (`eulerbush fmu --scene FILE`) gets its
/// own, [`guid_for`] its scene.
pub const GUID: &str = "{7f3b2c9e-4a1d-4e58-9b6f-eb2f0a1c5d02}";

/// The GUID of an FMU whose resources hold `scene_text` as its default scene: the general
/// GUID with its last group replaced by 48 bits of the text's FNV-1a hash, so that packs of
/// different scenes never share a GUID (a master caching by GUID would mix them up), and
/// the binary can check it against the resources it is given. None: the general GUID.
pub fn guid_for(scene_text: Option<&str>) -> String {
    match scene_text {
        None => GUID.to_string(),
        Some(t) => {
            let mut h: u64 = 0xcbf2_9ce4_8422_2325;
            for b in t.as_bytes() {
                h ^= u64::from(*b);
                h = h.wrapping_mul(0x0000_0100_0000_01b3);
            }
            format!("{}{:012x}}}", &GUID[..25], h & 0xffff_ffff_ffff)
        }
    }
}
/// modelIdentifier (and the binary's name).
pub const MODEL_IDENTIFIER: &str = "EulerBush";

fn to_fmi(s: Status) -> fmi2Status {
    match s {
        Status::Ok => fmi2Status_fmi2OK,
        Status::Warning => fmi2Status_fmi2Warning,
        Status::Discard => fmi2Status_fmi2Discard,
        Status::Error => fmi2Status_fmi2Error,
        Status::Fatal => fmi2Status_fmi2Fatal,
    }
}

/// What `fmi2Component` points to.
struct Component {
    inst: Instance,
    logger: fmi2CallbackLogger,
    env: fmi2ComponentEnvironment,
    name: CString,
    /// Strings returned by fmi2GetString (valid until the next call).
    strings: Vec<CString>,
    /// Set after a panic: only fmi2FreeInstance and fmi2FreeFMUstate are accepted.
    fatal: bool,
}

fn cstring(s: &str) -> CString {
    CString::new(s.replace('\0', " ")).unwrap_or_default()
}

unsafe fn log_raw(
    logger: fmi2CallbackLogger,
    env: fmi2ComponentEnvironment,
    name: &CStr,
    status: Status,
    category: &str,
    text: &str,
) {
    if let Some(f) = logger {
        let cat = cstring(category);
        let msg = cstring(text);
        f(
            env,
            name.as_ptr(),
            to_fmi(status),
            cat.as_ptr(),
            c"%s".as_ptr(),
            msg.as_ptr(),
        );
    }
}

impl Component {
    fn flush(&mut self) {
        let msgs = std::mem::take(&mut self.inst.log);
        for m in msgs {
            unsafe {
                log_raw(
                    self.logger,
                    self.env,
                    &self.name,
                    m.status,
                    m.category,
                    &m.text,
                )
            };
        }
    }
}

fn panic_text(p: &Box<dyn std::any::Any + Send>) -> String {
    if let Some(s) = p.downcast_ref::<&str>() {
        s.to_string()
    } else if let Some(s) = p.downcast_ref::<String>() {
        s.clone()
    } else {
        "unknown panic".into()
    }
}

/// Runs `f` on the instance behind `c`, catching panics and flushing the log.
unsafe fn with(
    c: fmi2Component,
    call: &str,
    f: impl FnOnce(&mut Component) -> Status,
) -> fmi2Status {
    if c.is_null() {
        return fmi2Status_fmi2Error;
    }
    let comp = &mut *(c as *mut Component);
    // after a fatal error only freeing is allowed: the instance and its states, which
    // would otherwise leak
    if comp.fatal && call != "fmi2FreeFMUstate" {
        log_raw(
            comp.logger,
            comp.env,
            &comp.name,
            Status::Error,
            "logStatusError",
            &format!("{call}: the instance is unusable after a fatal error; only fmi2FreeInstance is allowed"),
        );
        return fmi2Status_fmi2Error;
    }
    let r = catch_unwind(AssertUnwindSafe(|| f(comp)));
    let st = match r {
        Ok(s) => s,
        Err(p) => {
            comp.fatal = true;
            comp.inst.log.push(instance::Message {
                status: Status::Fatal,
                category: "logStatusFatal",
                text: format!("{call}: internal error: {}", panic_text(&p)),
            });
            Status::Fatal
        }
    };
    comp.flush();
    to_fmi(st)
}

unsafe fn opt_str(p: fmi2String) -> Option<String> {
    if p.is_null() {
        None
    } else {
        Some(CStr::from_ptr(p).to_string_lossy().into_owned())
    }
}

unsafe fn slice<'a, T>(p: *const T, n: usize) -> Option<&'a [T]> {
    if n == 0 {
        Some(&[])
    } else if p.is_null() {
        None
    } else {
        Some(std::slice::from_raw_parts(p, n))
    }
}

unsafe fn slice_mut<'a, T>(p: *mut T, n: usize) -> Option<&'a mut [T]> {
    if n == 0 {
        Some(&mut [])
    } else if p.is_null() {
        None
    } else {
        Some(std::slice::from_raw_parts_mut(p, n))
    }
}

/// Turns a resource location URI (file:///..., file:/..., file://localhost/...) into a path.
pub fn uri_to_path(uri: &str) -> Option<PathBuf> {
    let rest = uri.strip_prefix("file:")?;
    let rest = if let Some(r) = rest.strip_prefix("//") {
        // authority: empty or localhost
        let (host, path) = r.split_at(r.find('/')?);
        if !(host.is_empty() || host == "localhost") {
            return None;
        }
        path
    } else {
        rest
    };
    let bytes = rest.as_bytes();
    let mut out = Vec::with_capacity(bytes.len());
    let mut i = 0;
    while i < bytes.len() {
        if bytes[i] == b'%' && i + 2 < bytes.len() {
            let h = std::str::from_utf8(&bytes[i + 1..i + 3]).ok()?;
            out.push(u8::from_str_radix(h, 16).ok()?);
            i += 3;
        } else {
            out.push(bytes[i]);
            i += 1;
        }
    }
    let s = String::from_utf8(out).ok()?;
    let s = s.trim_end_matches('/');
    Some(PathBuf::from(if s.is_empty() { "/" } else { s }))
}

// ---------------------------------------------------------------- common functions

#[no_mangle]
pub extern "C" fn fmi2GetTypesPlatform() -> *const c_char {
    c"default".as_ptr()
}

#[no_mangle]
pub extern "C" fn fmi2GetVersion() -> *const c_char {
    c"2.0".as_ptr()
}

#[no_mangle]
pub unsafe extern "C" fn fmi2SetDebugLogging(
    c: fmi2Component,
    loggingOn: fmi2Boolean,
    nCategories: usize,
    categories: *const fmi2String,
) -> fmi2Status {
    with(c, "fmi2SetDebugLogging", |comp| {
        let Some(cats) = slice(categories, nCategories) else {
            return comp.inst.error("fmi2SetDebugLogging: categories is NULL");
        };
        let mut names = vec![];
        for &p in cats {
            match opt_str(p) {
                Some(s) => names.push(s),
                None => return comp.inst.error("fmi2SetDebugLogging: a category is NULL"),
            }
        }
        comp.inst.set_debug_logging(loggingOn != 0, &names)
    })
}

#[no_mangle]
pub unsafe extern "C" fn fmi2Instantiate(
    instanceName: fmi2String,
    fmuType: fmi2Type,
    fmuGUID: fmi2String,
    fmuResourceLocation: fmi2String,
    functions: *const fmi2CallbackFunctions,
    _visible: fmi2Boolean,
    loggingOn: fmi2Boolean,
) -> fmi2Component {
    let r = catch_unwind(AssertUnwindSafe(|| {
        if functions.is_null() {
            return std::ptr::null_mut();
        }
        let cb: fmi2CallbackFunctions = *functions;
        if cb.logger.is_none() {
            return std::ptr::null_mut();
        }
        let name_s = opt_str(instanceName).unwrap_or_default();
        let name = cstring(&name_s);
        let fail = |msg: &str| {
            log_raw(
                cb.logger,
                cb.componentEnvironment,
                &name,
                Status::Error,
                "logStatusError",
                msg,
            );
            std::ptr::null_mut()
        };
        if instanceName.is_null() || name_s.is_empty() {
            return fail("fmi2Instantiate: instanceName must be a non-empty string");
        }
        if fmuType != fmi2Type_fmi2CoSimulation {
            return fail("fmi2Instantiate: this FMU implements Co-Simulation only; Model Exchange was requested");
        }
        let resources = match opt_str(fmuResourceLocation) {
            None => None,
            Some(u) => match uri_to_path(&u) {
                Some(p) => Some(p),
                None => {
                    return fail(&format!(
                        "fmi2Instantiate: fmuResourceLocation `{u}` is not a file URI"
                    ))
                }
            },
        };
        // a standalone FMU's GUID belongs to the scene in its resources
        let own_scene = resources
            .as_ref()
            .and_then(|r| std::fs::read_to_string(r.join(instance::DEFAULT_SCENE_FILE)).ok());
        let expected = guid_for(own_scene.as_deref());
        match opt_str(fmuGUID) {
            Some(g) if g == expected => {}
            Some(g) => {
                return fail(&format!(
                    "fmi2Instantiate: GUID `{g}` does not match this FMU's `{expected}` (modelDescription.xml and binary or resources differ)"
                ))
            }
            None => return fail("fmi2Instantiate: fmuGUID is NULL"),
        }
        match Instance::new(&name_s, resources, loggingOn != 0) {
            Ok(inst) => Box::into_raw(Box::new(Component {
                inst,
                logger: cb.logger,
                env: cb.componentEnvironment,
                name,
                strings: vec![],
                fatal: false,
            })) as fmi2Component,
            Err(e) => fail(&format!("fmi2Instantiate: {e}")),
        }
    }));
    r.unwrap_or(std::ptr::null_mut())
}

#[no_mangle]
pub unsafe extern "C" fn fmi2FreeInstance(c: fmi2Component) {
    if c.is_null() {
        return;
    }
    let _ = catch_unwind(AssertUnwindSafe(|| {
        drop(Box::from_raw(c as *mut Component));
    }));
}

#[no_mangle]
pub unsafe extern "C" fn fmi2SetupExperiment(
    c: fmi2Component,
    _toleranceDefined: fmi2Boolean,
    _tolerance: fmi2Real,
    startTime: fmi2Real,
    stopTimeDefined: fmi2Boolean,
    stopTime: fmi2Real,
) -> fmi2Status {
    with(c, "fmi2SetupExperiment", |comp| {
        comp.inst
            .setup_experiment(startTime, (stopTimeDefined != 0).then_some(stopTime))
    })
}

#[no_mangle]
pub unsafe extern "C" fn fmi2EnterInitializationMode(c: fmi2Component) -> fmi2Status {
    with(c, "fmi2EnterInitializationMode", |comp| {
        comp.inst.enter_initialization()
    })
}

#[no_mangle]
pub unsafe extern "C" fn fmi2ExitInitializationMode(c: fmi2Component) -> fmi2Status {
    with(c, "fmi2ExitInitializationMode", |comp| {
        comp.inst.exit_initialization()
    })
}

#[no_mangle]
pub unsafe extern "C" fn fmi2Terminate(c: fmi2Component) -> fmi2Status {
    with(c, "fmi2Terminate", |comp| comp.inst.terminate())
}

#[no_mangle]
pub unsafe extern "C" fn fmi2Reset(c: fmi2Component) -> fmi2Status {
    with(c, "fmi2Reset", |comp| comp.inst.reset())
}

macro_rules! null_arg {
    ($comp:expr, $call:expr) => {
        return $comp
            .inst
            .error(format!("{}: NULL array with a non-zero count", $call))
    };
}

#[no_mangle]
pub unsafe extern "C" fn fmi2GetReal(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    value: *mut fmi2Real,
) -> fmi2Status {
    with(c, "fmi2GetReal", |comp| {
        let (Some(v), Some(out)) = (slice(vr, nvr), slice_mut(value, nvr)) else {
            null_arg!(comp, "fmi2GetReal")
        };
        comp.inst.get_real(v, out)
    })
}

#[no_mangle]
pub unsafe extern "C" fn fmi2GetInteger(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    value: *mut fmi2Integer,
) -> fmi2Status {
    with(c, "fmi2GetInteger", |comp| {
        let (Some(v), Some(out)) = (slice(vr, nvr), slice_mut(value, nvr)) else {
            null_arg!(comp, "fmi2GetInteger")
        };
        comp.inst.get_integer(v, out)
    })
}

#[no_mangle]
pub unsafe extern "C" fn fmi2GetBoolean(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    _value: *mut fmi2Boolean,
) -> fmi2Status {
    with(c, "fmi2GetBoolean", |comp| {
        if nvr == 0 {
            return Status::Ok;
        }
        let first = slice(vr, nvr).map(|v| v[0]);
        comp.inst.error(format!(
            "fmi2GetBoolean: this FMU has no Boolean variables (value reference {first:?})"
        ))
    })
}

#[no_mangle]
pub unsafe extern "C" fn fmi2GetString(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    value: *mut fmi2String,
) -> fmi2Status {
    with(c, "fmi2GetString", |comp| {
        let (Some(v), Some(out)) = (slice(vr, nvr), slice_mut(value, nvr)) else {
            null_arg!(comp, "fmi2GetString")
        };
        match comp.inst.get_string(v) {
            Ok(strings) => {
                comp.strings = strings.iter().map(|s| cstring(s)).collect();
                for (o, s) in out.iter_mut().zip(&comp.strings) {
                    *o = s.as_ptr();
                }
                Status::Ok
            }
            Err(s) => s,
        }
    })
}

#[no_mangle]
pub unsafe extern "C" fn fmi2SetReal(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    value: *const fmi2Real,
) -> fmi2Status {
    with(c, "fmi2SetReal", |comp| {
        let (Some(v), Some(x)) = (slice(vr, nvr), slice(value, nvr)) else {
            null_arg!(comp, "fmi2SetReal")
        };
        comp.inst.set_real(v, x)
    })
}

#[no_mangle]
pub unsafe extern "C" fn fmi2SetInteger(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    value: *const fmi2Integer,
) -> fmi2Status {
    with(c, "fmi2SetInteger", |comp| {
        let (Some(v), Some(x)) = (slice(vr, nvr), slice(value, nvr)) else {
            null_arg!(comp, "fmi2SetInteger")
        };
        comp.inst.set_integer(v, x)
    })
}

#[no_mangle]
pub unsafe extern "C" fn fmi2SetBoolean(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    _value: *const fmi2Boolean,
) -> fmi2Status {
    with(c, "fmi2SetBoolean", |comp| {
        if nvr == 0 {
            return Status::Ok;
        }
        let first = slice(vr, nvr).map(|v| v[0]);
        comp.inst.error(format!(
            "fmi2SetBoolean: this FMU has no Boolean variables (value reference {first:?})"
        ))
    })
}

#[no_mangle]
pub unsafe extern "C" fn fmi2SetString(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    value: *const fmi2String,
) -> fmi2Status {
    with(c, "fmi2SetString", |comp| {
        let (Some(v), Some(x)) = (slice(vr, nvr), slice(value, nvr)) else {
            null_arg!(comp, "fmi2SetString")
        };
        let mut vals = vec![];
        for &p in x {
            match opt_str(p) {
                Some(s) => vals.push(s),
                None => return comp.inst.error("fmi2SetString: a value is NULL"),
            }
        }
        comp.inst.set_string(v, &vals)
    })
}

#[no_mangle]
pub unsafe extern "C" fn fmi2GetFMUstate(
    c: fmi2Component,
    FMUstate: *mut fmi2FMUstate,
) -> fmi2Status {
    with(c, "fmi2GetFMUstate", |comp| {
        if FMUstate.is_null() {
            return comp.inst.error("fmi2GetFMUstate: FMUstate is NULL");
        }
        if !comp.inst.state_ops_allowed() {
            return comp
                .inst
                .error("fmi2GetFMUstate: not allowed after an error");
        }
        let copy = StateCopy::capture(&comp.inst);
        if (*FMUstate).is_null() {
            *FMUstate = Box::into_raw(Box::new(copy)) as fmi2FMUstate;
        } else {
            *(*FMUstate as *mut StateCopy) = copy;
        }
        Status::Ok
    })
}

#[no_mangle]
pub unsafe extern "C" fn fmi2SetFMUstate(c: fmi2Component, FMUstate: fmi2FMUstate) -> fmi2Status {
    with(c, "fmi2SetFMUstate", |comp| {
        if FMUstate.is_null() {
            return comp.inst.error("fmi2SetFMUstate: FMUstate is NULL");
        }
        if !comp.inst.state_ops_allowed() {
            return comp
                .inst
                .error("fmi2SetFMUstate: not allowed after an error");
        }
        let s = &*(FMUstate as *const StateCopy);
        s.apply(&mut comp.inst);
        Status::Ok
    })
}

#[no_mangle]
pub unsafe extern "C" fn fmi2FreeFMUstate(
    c: fmi2Component,
    FMUstate: *mut fmi2FMUstate,
) -> fmi2Status {
    with(c, "fmi2FreeFMUstate", |comp| {
        if FMUstate.is_null() {
            return comp.inst.error("fmi2FreeFMUstate: FMUstate is NULL");
        }
        if !(*FMUstate).is_null() {
            drop(Box::from_raw(*FMUstate as *mut StateCopy));
            *FMUstate = std::ptr::null_mut();
        }
        Status::Ok
    })
}

#[no_mangle]
pub unsafe extern "C" fn fmi2SerializedFMUstateSize(
    c: fmi2Component,
    FMUstate: fmi2FMUstate,
    size: *mut usize,
) -> fmi2Status {
    with(c, "fmi2SerializedFMUstateSize", |comp| {
        if FMUstate.is_null() || size.is_null() {
            return comp.inst.error("fmi2SerializedFMUstateSize: NULL argument");
        }
        match (*(FMUstate as *const StateCopy)).serialize() {
            Ok(b) => {
                *size = b.len();
                Status::Ok
            }
            Err(e) => comp.inst.error(format!("fmi2SerializedFMUstateSize: {e}")),
        }
    })
}

#[no_mangle]
pub unsafe extern "C" fn fmi2SerializeFMUstate(
    c: fmi2Component,
    FMUstate: fmi2FMUstate,
    serializedState: *mut fmi2Byte,
    size: usize,
) -> fmi2Status {
    with(c, "fmi2SerializeFMUstate", |comp| {
        if FMUstate.is_null() || serializedState.is_null() {
            return comp.inst.error("fmi2SerializeFMUstate: NULL argument");
        }
        match (*(FMUstate as *const StateCopy)).serialize() {
            Ok(b) if b.len() <= size => {
                std::ptr::copy_nonoverlapping(b.as_ptr(), serializedState as *mut u8, b.len());
                Status::Ok
            }
            Ok(b) => comp.inst.error(format!(
                "fmi2SerializeFMUstate: buffer of {size} bytes is smaller than the state's {} bytes",
                b.len()
            )),
            Err(e) => comp.inst.error(format!("fmi2SerializeFMUstate: {e}")),
        }
    })
}

#[no_mangle]
pub unsafe extern "C" fn fmi2DeSerializeFMUstate(
    c: fmi2Component,
    serializedState: *const fmi2Byte,
    size: usize,
    FMUstate: *mut fmi2FMUstate,
) -> fmi2Status {
    with(c, "fmi2DeSerializeFMUstate", |comp| {
        if FMUstate.is_null() {
            return comp.inst.error("fmi2DeSerializeFMUstate: FMUstate is NULL");
        }
        let Some(bytes) = slice(serializedState as *const u8, size) else {
            null_arg!(comp, "fmi2DeSerializeFMUstate")
        };
        match StateCopy::deserialize(bytes) {
            Ok(s) => {
                if (*FMUstate).is_null() {
                    *FMUstate = Box::into_raw(Box::new(s)) as fmi2FMUstate;
                } else {
                    *(*FMUstate as *mut StateCopy) = s;
                }
                Status::Ok
            }
            Err(e) => comp.inst.error(format!("fmi2DeSerializeFMUstate: {e}")),
        }
    })
}

#[no_mangle]
pub unsafe extern "C" fn fmi2GetDirectionalDerivative(
    c: fmi2Component,
    vUnknown_ref: *const fmi2ValueReference,
    nUnknown: usize,
    vKnown_ref: *const fmi2ValueReference,
    nKnown: usize,
    dvKnown: *const fmi2Real,
    dvUnknown: *mut fmi2Real,
) -> fmi2Status {
    with(c, "fmi2GetDirectionalDerivative", |comp| {
        let (Some(u), Some(k), Some(dv), Some(out)) = (
            slice(vUnknown_ref, nUnknown),
            slice(vKnown_ref, nKnown),
            slice(dvKnown, nKnown),
            slice_mut(dvUnknown, nUnknown),
        ) else {
            null_arg!(comp, "fmi2GetDirectionalDerivative")
        };
        comp.inst.directional_derivative(u, k, dv, out)
    })
}

// ---------------------------------------------------------------- co-simulation

#[no_mangle]
pub unsafe extern "C" fn fmi2SetRealInputDerivatives(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    order: *const fmi2Integer,
    value: *const fmi2Real,
) -> fmi2Status {
    with(c, "fmi2SetRealInputDerivatives", |comp| {
        let (Some(v), Some(o), Some(x)) = (slice(vr, nvr), slice(order, nvr), slice(value, nvr))
        else {
            null_arg!(comp, "fmi2SetRealInputDerivatives")
        };
        comp.inst.set_input_derivatives(v, o, x)
    })
}

#[no_mangle]
pub unsafe extern "C" fn fmi2GetRealOutputDerivatives(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    order: *const fmi2Integer,
    value: *mut fmi2Real,
) -> fmi2Status {
    with(c, "fmi2GetRealOutputDerivatives", |comp| {
        let (Some(v), Some(o), Some(x)) =
            (slice(vr, nvr), slice(order, nvr), slice_mut(value, nvr))
        else {
            null_arg!(comp, "fmi2GetRealOutputDerivatives")
        };
        comp.inst.output_derivatives(v, o, x)
    })
}

#[no_mangle]
pub unsafe extern "C" fn fmi2DoStep(
    c: fmi2Component,
    currentCommunicationPoint: fmi2Real,
    communicationStepSize: fmi2Real,
    _noSetFMUStatePriorToCurrentPoint: fmi2Boolean,
) -> fmi2Status {
    with(c, "fmi2DoStep", |comp| {
        comp.inst
            .do_step(currentCommunicationPoint, communicationStepSize)
    })
}

#[no_mangle]
pub unsafe extern "C" fn fmi2CancelStep(c: fmi2Component) -> fmi2Status {
    with(c, "fmi2CancelStep", |comp| {
        comp.inst.error("fmi2CancelStep: fmi2DoStep never runs asynchronously here (canRunAsynchronuously=\"false\")")
    })
}

#[no_mangle]
pub unsafe extern "C" fn fmi2GetStatus(
    c: fmi2Component,
    _s: fmi2StatusKind,
    _value: *mut fmi2Status,
) -> fmi2Status {
    with(c, "fmi2GetStatus", |comp| {
        comp.inst.discard(
            "fmi2GetStatus: no asynchronous step is pending (canRunAsynchronuously=\"false\")",
        )
    })
}

#[no_mangle]
pub unsafe extern "C" fn fmi2GetRealStatus(
    c: fmi2Component,
    s: fmi2StatusKind,
    value: *mut fmi2Real,
) -> fmi2Status {
    with(c, "fmi2GetRealStatus", |comp| {
        if value.is_null() {
            return comp.inst.error("fmi2GetRealStatus: value is NULL");
        }
        if s == fmi2StatusKind_fmi2LastSuccessfulTime {
            *value = comp.inst.dy.last_successful_time;
            Status::Ok
        } else {
            comp.inst.discard(format!(
                "fmi2GetRealStatus: status kind {s} is not a Real status this FMU provides"
            ))
        }
    })
}

#[no_mangle]
pub unsafe extern "C" fn fmi2GetIntegerStatus(
    c: fmi2Component,
    s: fmi2StatusKind,
    _value: *mut fmi2Integer,
) -> fmi2Status {
    with(c, "fmi2GetIntegerStatus", |comp| {
        comp.inst.discard(format!(
            "fmi2GetIntegerStatus: status kind {s}: there are no Integer statuses"
        ))
    })
}

#[no_mangle]
pub unsafe extern "C" fn fmi2GetBooleanStatus(
    c: fmi2Component,
    s: fmi2StatusKind,
    value: *mut fmi2Boolean,
) -> fmi2Status {
    with(c, "fmi2GetBooleanStatus", |comp| {
        if value.is_null() {
            return comp.inst.error("fmi2GetBooleanStatus: value is NULL");
        }
        if s == fmi2StatusKind_fmi2Terminated {
            *value = comp.inst.dy.terminated as fmi2Boolean;
            Status::Ok
        } else {
            comp.inst.discard(format!(
                "fmi2GetBooleanStatus: status kind {s} is not a Boolean status this FMU provides"
            ))
        }
    })
}

#[no_mangle]
pub unsafe extern "C" fn fmi2GetStringStatus(
    c: fmi2Component,
    s: fmi2StatusKind,
    _value: *mut fmi2String,
) -> fmi2Status {
    with(c, "fmi2GetStringStatus", |comp| {
        comp.inst.discard(format!(
            "fmi2GetStringStatus: status kind {s}: there are no String statuses"
        ))
    })
}

// The exported functions have exactly the header's signatures.
const _: [fmi2GetTypesPlatformTYPE; 1] = [Some(fmi2GetTypesPlatform)];
const _: [fmi2GetVersionTYPE; 1] = [Some(fmi2GetVersion)];
const _: fmi2SetDebugLoggingTYPE = Some(fmi2SetDebugLogging);
const _: fmi2InstantiateTYPE = Some(fmi2Instantiate);
const _: fmi2FreeInstanceTYPE = Some(fmi2FreeInstance);
const _: fmi2SetupExperimentTYPE = Some(fmi2SetupExperiment);
const _: fmi2EnterInitializationModeTYPE = Some(fmi2EnterInitializationMode);
const _: fmi2ExitInitializationModeTYPE = Some(fmi2ExitInitializationMode);
const _: fmi2TerminateTYPE = Some(fmi2Terminate);
const _: fmi2ResetTYPE = Some(fmi2Reset);
const _: fmi2GetRealTYPE = Some(fmi2GetReal);
const _: fmi2GetIntegerTYPE = Some(fmi2GetInteger);
const _: fmi2GetBooleanTYPE = Some(fmi2GetBoolean);
const _: fmi2GetStringTYPE = Some(fmi2GetString);
const _: fmi2SetRealTYPE = Some(fmi2SetReal);
const _: fmi2SetIntegerTYPE = Some(fmi2SetInteger);
const _: fmi2SetBooleanTYPE = Some(fmi2SetBoolean);
const _: fmi2SetStringTYPE = Some(fmi2SetString);
const _: fmi2GetFMUstateTYPE = Some(fmi2GetFMUstate);
const _: fmi2SetFMUstateTYPE = Some(fmi2SetFMUstate);
const _: fmi2FreeFMUstateTYPE = Some(fmi2FreeFMUstate);
const _: fmi2SerializedFMUstateSizeTYPE = Some(fmi2SerializedFMUstateSize);
const _: fmi2SerializeFMUstateTYPE = Some(fmi2SerializeFMUstate);
const _: fmi2DeSerializeFMUstateTYPE = Some(fmi2DeSerializeFMUstate);
const _: fmi2GetDirectionalDerivativeTYPE = Some(fmi2GetDirectionalDerivative);
const _: fmi2SetRealInputDerivativesTYPE = Some(fmi2SetRealInputDerivatives);
const _: fmi2GetRealOutputDerivativesTYPE = Some(fmi2GetRealOutputDerivatives);
const _: fmi2DoStepTYPE = Some(fmi2DoStep);
const _: fmi2CancelStepTYPE = Some(fmi2CancelStep);
const _: fmi2GetStatusTYPE = Some(fmi2GetStatus);
const _: fmi2GetRealStatusTYPE = Some(fmi2GetRealStatus);
const _: fmi2GetIntegerStatusTYPE = Some(fmi2GetIntegerStatus);
const _: fmi2GetBooleanStatusTYPE = Some(fmi2GetBooleanStatus);
const _: fmi2GetStringStatusTYPE = Some(fmi2GetStringStatus);

// An instance may be created on one thread and stepped on another.
const _: () = {
    const fn is_send<T: Send>() {}
    is_send::<Instance>();
};

#[cfg(test)]
mod tests {
    use super::*;

    /// After a fatal error the instance refuses everything but freeing: its FMU states
    /// can still be freed (they would leak otherwise); status kinds the FMU does not
    /// provide answer fmi2Discard, as the standard says.
    #[test]
    fn states_can_be_freed_after_a_fatal_error_and_absent_statuses_discard() {
        let inst = Instance::new("t", None, false).unwrap();
        let c = Box::into_raw(Box::new(Component {
            inst,
            logger: None,
            env: std::ptr::null_mut(),
            name: cstring("t"),
            strings: vec![],
            fatal: false,
        })) as fmi2Component;
        unsafe {
            let mut st: fmi2FMUstate = std::ptr::null_mut();
            assert_eq!(fmi2GetFMUstate(c, &mut st), fmi2Status_fmi2OK);
            assert!(!st.is_null());
            let mut v: fmi2Integer = 0;
            assert_eq!(
                fmi2GetIntegerStatus(c, fmi2StatusKind_fmi2LastSuccessfulTime, &mut v),
                fmi2Status_fmi2Discard
            );
            let mut r: fmi2Real = 0.0;
            assert_eq!(
                fmi2GetRealStatus(c, fmi2StatusKind_fmi2Terminated, &mut r),
                fmi2Status_fmi2Discard
            );
            (*(c as *mut Component)).fatal = true;
            let mut st2: fmi2FMUstate = std::ptr::null_mut();
            assert_eq!(fmi2GetFMUstate(c, &mut st2), fmi2Status_fmi2Error);
            assert_eq!(fmi2FreeFMUstate(c, &mut st), fmi2Status_fmi2OK);
            assert!(st.is_null());
            fmi2FreeInstance(c);
        }
    }

    #[test]
    fn standalone_guids_belong_to_their_scene() {
        let a = guid_for(Some("name = \"a\""));
        let b = guid_for(Some("name = \"b\""));
        assert_eq!(guid_for(None), GUID);
        assert_ne!(a, b);
        assert_ne!(a, GUID);
        assert_eq!(a, guid_for(Some("name = \"a\"")));
        assert_eq!(
            (a.len(), &a[..25], a.ends_with('}')),
            (GUID.len(), &GUID[..25], true)
        );
    }

    #[test]
    fn resource_uris() {
        assert_eq!(
            uri_to_path("file:///tmp/a%20b/resources/"),
            Some(PathBuf::from("/tmp/a b/resources"))
        );
        assert_eq!(uri_to_path("file:/tmp/x"), Some(PathBuf::from("/tmp/x")));
        assert_eq!(
            uri_to_path("file://localhost/tmp/x"),
            Some(PathBuf::from("/tmp/x"))
        );
        assert_eq!(uri_to_path("http://example/x"), None);
        assert_eq!(uri_to_path("file://otherhost/x"), None);
    }
}
