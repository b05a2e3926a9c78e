//! The one variable table of the FMU: value reference, name, type, causality, unit. Both
//! the accessors and modelDescription.xml come from it.

use crate::Scene;

/// FMI base type of a variable.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Ty {
    /// fmi2Real.
    Real,
    /// fmi2Integer.
    Integer,
    /// fmi2String.
    String,
}

/// FMI causality.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Causality {
    /// Fixed parameter, set before initialization ends.
    Parameter,
    /// Continuous input.
    Input,
    /// Output.
    Output,
}

/// What a variable is bound to inside the FMU.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Binding {
    /// Shaft displacement input, axis 0 or 1.
    ShaftInput(usize),
    /// Bush force output, axis 0 or 1.
    Force(usize),
    /// Last core time step (s).
    TimeStep,
    /// Max |div v| after the last projection (1/s).
    DivMax,
    /// Core steps taken in the last DoStep.
    Substeps,
    /// The scene (preset name, resource file or absolute path).
    SceneName,
    /// Threads of the instance's pool.
    Threads,
    /// A scene key set by its dotted path.
    SceneKey(&'static str),
}

/// One row of the table.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Var {
    /// Value reference (unique within its type).
    pub vr: u32,
    /// Name (the scene's dotted key for parameters).
    pub name: &'static str,
    /// Type.
    pub ty: Ty,
    /// Causality.
    pub causality: Causality,
    /// Unit name (declared in UnitDefinitions).
    pub unit: Option<&'static str>,
    /// Description.
    pub description: &'static str,
    /// Binding.
    pub binding: Binding,
}

const fn real(
    vr: u32,
    name: &'static str,
    causality: Causality,
    unit: &'static str,
    description: &'static str,
    binding: Binding,
) -> Var {
    Var {
        vr,
        name,
        ty: Ty::Real,
        causality,
        unit: Some(unit),
        description,
        binding,
    }
}

/// The variable table, in modelDescription order.
pub const VARIABLES: &[Var] = &[
    real(
        0,
        "shaft.x",
        Causality::Input,
        "m",
        "shaft displacement from rest, x",
        Binding::ShaftInput(0),
    ),
    real(
        1,
        "shaft.y",
        Causality::Input,
        "m",
        "shaft displacement from rest, y",
        Binding::ShaftInput(1),
    ),
    real(
        2,
        "force.x",
        Causality::Output,
        "N",
        "force of the bush (rubber and fluid) on the shaft, x, without the shaft's inertia",
        Binding::Force(0),
    ),
    real(
        3,
        "force.y",
        Causality::Output,
        "N",
        "force of the bush on the shaft, y",
        Binding::Force(1),
    ),
    real(
        4,
        "solver.time_step",
        Causality::Output,
        "s",
        "last time step of the Eulerian core",
        Binding::TimeStep,
    ),
    real(
        5,
        "solver.div_max",
        Causality::Output,
        "1/s",
        "max |div v| after the last projection",
        Binding::DivMax,
    ),
    real(
        6,
        "axial_length",
        Causality::Parameter,
        "m",
        "axial length of the bush (forces of the cross-section are per metre times this)",
        Binding::SceneKey("axial_length"),
    ),
    real(
        7,
        "materials.rubber.density",
        Causality::Parameter,
        "kg/m3",
        "rubber density",
        Binding::SceneKey("materials.rubber.density"),
    ),
    real(
        8,
        "materials.rubber.shear_modulus",
        Causality::Parameter,
        "Pa",
        "rubber shear modulus G",
        Binding::SceneKey("materials.rubber.shear_modulus"),
    ),
    real(
        9,
        "materials.rubber.viscosity",
        Causality::Parameter,
        "Pa.s",
        "rubber Kelvin-Voigt viscosity",
        Binding::SceneKey("materials.rubber.viscosity"),
    ),
    real(
        10,
        "materials.fluid.density",
        Causality::Parameter,
        "kg/m3",
        "fluid density",
        Binding::SceneKey("materials.fluid.density"),
    ),
    real(
        11,
        "materials.fluid.viscosity",
        Causality::Parameter,
        "Pa.s",
        "fluid viscosity",
        Binding::SceneKey("materials.fluid.viscosity"),
    ),
    real(
        12,
        "materials.shaft.density",
        Causality::Parameter,
        "kg/m3",
        "shaft density",
        Binding::SceneKey("materials.shaft.density"),
    ),
    Var {
        vr: 0,
        name: "grid.cells",
        ty: Ty::Integer,
        causality: Causality::Parameter,
        unit: None,
        description: "cells along the longest side of the mesh",
        binding: Binding::SceneKey("grid.cells"),
    },
    Var {
        vr: 2,
        name: "solver.threads",
        ty: Ty::Integer,
        causality: Causality::Parameter,
        unit: None,
        description: "threads of this instance's own pool (results do not depend on it)",
        binding: Binding::Threads,
    },
    Var {
        vr: 1,
        name: "solver.substeps",
        ty: Ty::Integer,
        causality: Causality::Output,
        unit: None,
        description: "core time steps taken in the last fmi2DoStep",
        binding: Binding::Substeps,
    },
    Var {
        vr: 0,
        name: "scene",
        ty: Ty::String,
        causality: Causality::Parameter,
        unit: None,
        description:
            "scene: a preset name, a TOML file in the FMU's resources, or an absolute path",
        binding: Binding::SceneName,
    },
];

/// Units used by the table, with their SI base-unit exponents (kg, m, s).
pub const UNITS: &[(&str, i32, i32, i32)] = &[
    ("m", 0, 1, 0),
    ("N", 1, 1, -2),
    ("s", 0, 0, 1),
    ("1/s", 0, 0, -1),
    ("kg/m3", 1, -3, 0),
    ("Pa", 1, -1, -2),
    ("Pa.s", 1, -1, -1),
];

/// Finds a variable by type and value reference.
pub fn lookup(ty: Ty, vr: u32) -> Option<&'static Var> {
    VARIABLES.iter().find(|v| v.ty == ty && v.vr == vr)
}

/// Values the fallback presets give parameters the default scene lacks (so that every
/// parameter has a start value).
fn fallback(key: &str) -> f64 {
    match key {
        "materials.rubber.density" => 1000.0,
        "materials.rubber.shear_modulus" => 1.0e8,
        "materials.rubber.viscosity" => 0.0,
        "materials.fluid.density" => 1000.0,
        "materials.fluid.viscosity" => 100.0,
        "materials.shaft.density" => 5000.0,
        _ => 0.0,
    }
}

/// Whether `scene` has the key a parameter binds to (materials present, etc.).
pub fn scene_has(scene: &Scene, key: &str) -> bool {
    match key.strip_prefix("materials.") {
        Some(rest) => {
            let (mat, prop) = rest.split_once('.').unwrap_or((rest, ""));
            match scene.materials.get(mat) {
                None => false,
                Some(m) => match prop {
                    "shear_modulus" => m.model == crate::scene::Model::NeoHookean,
                    "viscosity" => m.model != crate::scene::Model::Rigid,
                    _ => true,
                },
            }
        }
        None => true,
    }
}

/// Start value of a Real parameter bound to `key`, read from `scene`.
pub fn real_start(scene: &Scene, key: &str) -> f64 {
    if !scene_has(scene, key) {
        return fallback(key);
    }
    match key {
        "axial_length" => scene.axial_length,
        _ => {
            let rest = key.strip_prefix("materials.").unwrap_or("");
            let (mat, prop) = rest.split_once('.').unwrap_or((rest, ""));
            let m = &scene.materials[mat];
            match prop {
                "density" => m.density,
                "shear_modulus" => m.shear_modulus.unwrap_or(0.0),
                "viscosity" => m.viscosity.unwrap_or(0.0),
                _ => 0.0,
            }
        }
    }
}

/// Start value of `grid.cells` for `scene` (cells along the longest side).
pub fn cells_start(scene: &Scene) -> i32 {
    crate::scene::validate::resolve_grid(&scene.name, scene.dimension as usize, &scene.grid)
        .map(|g| g.cells_longest() as i32)
        .unwrap_or(0)
}
