//! FMU states: deep copies of an instance's changing part, and their serialized form.
//!
//! Serialized layout: the 8-byte magic `EBFMUST\0`, a little-endian u32 format version, a
//! little-endian u64 payload length, then the payload (bincode). Anything else is refused.

use super::instance::{Dynamic, Instance, Phase};
use crate::simulation::Snapshot;
use crate::{Scene, Simulation};

/// Magic bytes at the start of a serialized state.
pub const MAGIC: &[u8; 8] = b"EBFMUST\0";
/// Format version of serialized states.
pub const VERSION: u32 = 9;
const HEADER: usize = 8 + 4 + 8;

/// A captured FMU state (what fmi2FMUstate points to).
#[derive(Debug, Clone)]
pub struct StateCopy {
    /// The dynamic part.
    pub dy: Dynamic,
    /// `scene` parameter.
    pub scene_name: String,
    /// Real parameters set.
    pub real_params: Vec<(u32, f64)>,
    /// `grid.cells` if set.
    pub cells: Option<i32>,
    /// Start time.
    pub start_time: f64,
}

#[derive(serde::Serialize, serde::Deserialize)]
struct Payload {
    phase: Phase,
    time: f64,
    inputs: [f64; 2],
    derivs: [[f64; 2]; 2],
    force: [f64; 2],
    dt: f64,
    div_max: f64,
    substeps: i32,
    last_successful_time: f64,
    terminated: bool,
    h_prev: f64,
    coupling: super::instance::Coupling,
    scene_name: String,
    real_params: Vec<(u32, f64)>,
    cells: Option<i32>,
    start_time: f64,
    scene_toml: Option<String>,
    snapshot: Option<Snapshot>,
}

impl StateCopy {
    /// Deep copy of an instance's state.
    pub fn capture(inst: &Instance) -> Self {
        StateCopy {
            dy: inst.dy.clone(),
            scene_name: inst.scene_name.clone(),
            real_params: inst.real_params.clone(),
            cells: inst.cells,
            start_time: inst.start_time,
        }
    }

    /// Puts the state back into an instance.
    pub fn apply(&self, inst: &mut Instance) {
        inst.dy = self.dy.clone();
        inst.scene_name = self.scene_name.clone();
        inst.real_params = self.real_params.clone();
        inst.cells = self.cells;
        inst.start_time = self.start_time;
    }

    /// Serialized bytes (header + payload).
    pub fn serialize(&self) -> Result<Vec<u8>, String> {
        let d = &self.dy;
        let p = Payload {
            phase: d.phase,
            time: d.time,
            inputs: d.inputs,
            derivs: d.derivs,
            force: d.force,
            dt: d.dt,
            div_max: d.div_max,
            substeps: d.substeps,
            last_successful_time: d.last_successful_time,
            terminated: d.terminated,
            h_prev: d.h_prev,
            coupling: d.coupling.clone(),
            scene_name: self.scene_name.clone(),
            real_params: self.real_params.clone(),
            cells: self.cells,
            start_time: self.start_time,
            scene_toml: d.sim.as_ref().map(|s| s.scene().to_toml()),
            snapshot: d.sim.as_ref().map(|s| s.snapshot()),
        };
        let body =
            bincode::serialize(&p).map_err(|e| format!("cannot serialize the state: {e}"))?;
        let mut out = Vec::with_capacity(HEADER + body.len());
        out.extend_from_slice(MAGIC);
        out.extend_from_slice(&VERSION.to_le_bytes());
        out.extend_from_slice(&(body.len() as u64).to_le_bytes());
        out.extend_from_slice(&body);
        Ok(out)
    }

    /// Parses serialized bytes; refuses a wrong magic, version or size, or a payload that
    /// does not decode or does not fit its scene.
    pub fn deserialize(bytes: &[u8]) -> Result<Self, String> {
        if bytes.len() < HEADER {
            return Err(format!(
                "serialized state of {} bytes is shorter than its {HEADER}-byte header",
                bytes.len()
            ));
        }
        if &bytes[..8] != MAGIC {
            return Err("not an EulerBush FMU state (bad magic bytes)".into());
        }
        let version = u32::from_le_bytes(bytes[8..12].try_into().unwrap());
        if version != VERSION {
            return Err(format!(
                "serialized state has format version {version}; this FMU reads version {VERSION}"
            ));
        }
        let len = u64::from_le_bytes(bytes[12..20].try_into().unwrap()) as usize;
        if len != bytes.len() - HEADER {
            return Err(format!(
                "serialized state says {len} payload bytes but carries {}",
                bytes.len() - HEADER
            ));
        }
        let p: Payload = bincode::deserialize(&bytes[HEADER..])
            .map_err(|e| format!("serialized state does not decode: {e}"))?;
        let sim = match (&p.scene_toml, &p.snapshot) {
            (Some(t), Some(snap)) => {
                let sc = Scene::from_toml("serialized FMU state", t, &[])
                    .map_err(|e| format!("serialized state: {e}"))?;
                let mut sim = Simulation::new(&sc).map_err(|e| format!("serialized state: {e}"))?;
                sim.restore(snap).map_err(|e| e.to_string())?;
                Some(sim)
            }
            (None, None) => None,
            _ => return Err("serialized state: scene and snapshot must come together".into()),
        };
        let finite = [p.time, p.force[0], p.force[1], p.inputs[0], p.inputs[1]]
            .iter()
            .all(|x| x.is_finite());
        if !finite {
            return Err("serialized state holds non-finite values".into());
        }
        Ok(StateCopy {
            dy: Dynamic {
                phase: p.phase,
                time: p.time,
                inputs: p.inputs,
                derivs: p.derivs,
                force: p.force,
                dt: p.dt,
                div_max: p.div_max,
                substeps: p.substeps,
                last_successful_time: p.last_successful_time,
                terminated: p.terminated,
                h_prev: p.h_prev,
                coupling: p.coupling,
                sim,
            },
            scene_name: p.scene_name,
            real_params: p.real_params,
            cells: p.cells,
            start_time: p.start_time,
        })
    }
}
