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

pub mod error;
pub mod exact;
pub mod fields;
pub mod grid;
pub mod identify;
pub mod material;
pub mod output;
pub mod scene;
pub mod simulation;
pub mod step;
pub mod verify;

pub use error::{Error, Result};
pub use scene::Scene;
pub use simulation::{Outputs, Sample, Sim};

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

    /// Current time (s).
    pub fn time(&self) -> f64 {
        match self {
            Simulation::D2(s) => s.time,
            Simulation::D3(s) => s.time,
        }
    }
}
