//! EulerBush: a full-Eulerian, fixed-mesh simulator of rubber and hydro bushes.
//!
//! One mixture momentum equation for a rigid shaft, incompressible neo-Hookean rubber and
//! a Newtonian fluid, weighted by volume fractions, on a fixed Q1 mesh: explicit finite
//! elements for the intermediate velocity, a SMAC projection on cell centres, upwind
//! transport of velocity and the left Cauchy-Green tensor B.
//!
//! The public face: [`Scene`] (what to simulate), [`Simulation`] (2D or 3D, chosen by the
//! scene) and [`Outputs`] (force history, K and C, run statistics).

// Kernels index small fixed-size tensors (i, j, k over dimensions, a over nodes) the way
// the formulas are written; iterator chains would hide that.
#![allow(clippy::needless_range_loop)]
// the summary.json literal in output/ nests deeper than serde_json's default allows
#![recursion_limit = "256"]

pub mod bench;
pub mod error;
pub mod exact;
pub mod fields;
pub mod fmi2;
pub mod geometry;
pub mod grid;
pub mod identify;
pub mod material;
pub mod output;
pub mod par;
pub mod scene;
pub mod simulation;
pub mod step;
pub mod stress;
pub mod verify;

pub use error::{Error, Result};
pub use scene::Scene;
pub use simulation::{Outputs, Sample, Sim};

macro_rules! dispatch {
    ($self:expr, $s:ident => $e:expr) => {
        match $self {
            Simulation::D2($s) => $e,
            Simulation::D3($s) => $e,
        }
    };
}

/// A simulation of either dimension, as the scene's `dimension` asks.
#[derive(Debug, Clone)]
pub enum Simulation {
    /// Plane-strain cross-section.
    D2(Box<Sim<2>>),
    /// 3D (z-periodic slab of a cross-section).
    D3(Box<Sim<3>>),
}

impl Simulation {
    /// Builds the simulation a scene describes.
    pub fn new(scene: &Scene) -> Result<Self> {
        Ok(match scene.dimension {
            2 => Simulation::D2(Box::new(Sim::new(scene)?)),
            3 => Simulation::D3(Box::new(Sim::new(scene)?)),
            d => {
                return Err(Error::scene(
                    &scene.name,
                    "dimension",
                    format!("expected 2 or 3, got {d}"),
                ))
            }
        })
    }

    /// Runs to the end time; `progress(t, t_end)` is called now and then.
    pub fn run(&mut self, progress: &mut dyn FnMut(f64, f64)) -> Result<Outputs> {
        match self {
            Simulation::D2(s) => s.run(progress),
            Simulation::D3(s) => s.run(progress),
        }
    }

    /// [`Simulation::run`] with an observer that is shown the state after the steps it
    /// asks for (VTK series, flow pictures).
    pub fn run_observed(
        &mut self,
        progress: &mut dyn FnMut(f64, f64),
        observer: Option<&mut dyn output::frame::Observer>,
    ) -> Result<Outputs> {
        dispatch!(self, s => s.run_observed(progress, observer))
    }

    /// A [`output::frame::Frame`] of the current state.
    pub fn frame(&self) -> output::frame::Frame {
        dispatch!(self, s => s.frame())
    }

    /// Current time (s).
    pub fn time(&self) -> f64 {
        dispatch!(self, s => s.time)
    }

    /// The force of the bush on the shaft (N, x and y) at the start of the last step.
    pub fn force(&self) -> [f64; 2] {
        dispatch!(self, s => s.force())
    }

    /// The stable time step now.
    pub fn stable_dt(&self) -> f64 {
        dispatch!(self, s => s.stable_dt())
    }

    /// Advances by `dt`.
    pub fn step_dt(&mut self, dt: f64) -> Result<()> {
        dispatch!(self, s => s.step_dt(dt))
    }

    /// Sets the clock (an FMU's start time).
    pub fn set_time(&mut self, t: f64) {
        dispatch!(self, s => s.set_time(t))
    }

    /// Sets the shaft's motion law.
    pub fn set_motion(&mut self, m: step::shaft::Motion) {
        dispatch!(self, s => s.set_motion(m))
    }

    /// Shaft kinematics at the current time.
    pub fn kinematics(&self) -> step::shaft::Kinematics {
        dispatch!(self, s => s.kin)
    }

    /// Report of the last step.
    pub fn last(&self) -> simulation::StepReport {
        dispatch!(self, s => s.last)
    }

    /// Run statistics so far.
    pub fn stats(&self) -> simulation::RunStats {
        dispatch!(self, s => s.stats)
    }

    /// Whether the scene has a shaft.
    pub fn has_shaft(&self) -> bool {
        dispatch!(self, s => s.shaft.is_some())
    }

    /// True if every state value is finite.
    pub fn all_finite(&self) -> bool {
        dispatch!(self, s => s.fields.all_finite())
    }

    /// The changing state as plain vectors.
    pub fn snapshot(&self) -> simulation::Snapshot {
        dispatch!(self, s => s.snapshot())
    }

    /// The grid in the cross-section's plane: its lower corner, cell sizes and cell
    /// counts along x and y.
    pub fn plane_grid(&self) -> ([f64; 2], [f64; 2], [usize; 2]) {
        dispatch!(self, s => {
            let g = &s.grid;
            ([g.min[0], g.min[1]], [g.h[0], g.h[1]], [g.n[0], g.n[1]])
        })
    }

    /// [`Simulation::snapshot`] into `snap`, reusing its arrays.
    pub fn snapshot_into(&self, snap: &mut simulation::Snapshot) {
        dispatch!(self, s => s.snapshot_into(snap))
    }

    /// Restores a snapshot of the same scene.
    pub fn restore(&mut self, snap: &simulation::Snapshot) -> Result<()> {
        dispatch!(self, s => s.restore(snap))
    }

    /// The scene it runs.
    pub fn scene(&self) -> &Scene {
        dispatch!(self, s => &s.scene)
    }
}
