//! Files a run writes: history.csv, summary.json (the command-line contract of DESIGN.md),
//! kc.csv for sweeps, and plots.

pub mod frame;
pub mod plot;
pub mod vtk;

use crate::error::{Error, Result};
use crate::simulation::Outputs;
use crate::Scene;
use serde_json::json;
use std::io::Write;
use std::path::Path;

fn create(path: &Path) -> Result<std::io::BufWriter<std::fs::File>> {
    let f = std::fs::File::create(path).map_err(|e| Error::io(path, e))?;
    Ok(std::io::BufWriter::new(f))
}

/// Creates the output directory.
pub fn ensure_dir(dir: &Path) -> Result<()> {
    std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))
}

/// Writes DIR/history.csv: time_s,shaft_x_m,shaft_y_m,shaft_vx_m_s,shaft_vy_m_s,force_x_N,force_y_N.
pub fn write_history(dir: &Path, out: &Outputs) -> Result<()> {
    let path = dir.join("history.csv");
    let mut w = create(&path)?;
    let mut s =
        String::from("time_s,shaft_x_m,shaft_y_m,shaft_vx_m_s,shaft_vy_m_s,force_x_N,force_y_N\n");
    for r in &out.history {
        s.push_str(&format!(
            "{:.9e},{:.9e},{:.9e},{:.9e},{:.9e},{:.9e},{:.9e}\n",
            r.t, r.x[0], r.x[1], r.v[0], r.v[1], r.f[0], r.f[1]
        ));
    }
    w.write_all(s.as_bytes()).map_err(|e| Error::io(&path, e))?;
    w.flush().map_err(|e| Error::io(&path, e))
}

/// The summary as JSON (what summary.json holds).
pub fn summary_json(scene: &Scene, out: &Outputs) -> serde_json::Value {
    let st = &out.stats;
    let n = (out.steps.max(1) as f64) * out.ncells as f64;
    let ph = &st.phases;
    let (k, c, r2) = match out.fit {
        Some(f) => (json!(f.k), json!(f.c), json!(f.r2)),
        None => (json!(null), json!(null), json!(null)),
    };
    let transport = json!({
        "b_fallbacks": st.b_fallbacks,
        "b_kept": st.b_kept,
        "reference_map_folds": st.map_folds,
        "reference_map_extension_fallbacks": st.map_extension_fallbacks,
        "reference_map_fluid_fallbacks": st.map_fluid_fallbacks,
        "b_det_nonpositive": st.b_det_nonpositive,
        "max_courant": st.max_courant,
        "clip_volume_m3": st.clip_volume,
        "fill_passes_max": st.reconcile_passes_max,
        "fill_residual_max": st.reconcile_residual_max,
        "fill_defect_m3": st.fill_defect,
        "fill_moved_m3": st.fill_moved,
    });
    let energy = out.energy.map(|e| {
        let part = |b: &crate::step::energy::EnergyBudget| {
            let n = &b.numerical;
            json!({
                "work_J": b.work,
                "viscous_J": b.viscous,
                "kinetic_change_J": b.kinetic_change,
                "elastic_change_J": b.elastic_change,
                "numerical_J": {
                    "momentum": n.momentum,
                    "projection": n.projection,
                    "transport": n.transport,
                    "advection": n.advection,
                    "rigid": n.rigid,
                    "total": n.total(),
                },
                "C_work_Ns_per_m": finite(b.work_damping()),
                "C_viscous_Ns_per_m": finite(b.viscous_damping()),
                "C_numerical_Ns_per_m": finite(b.numerical_damping()),
            })
        };
        json!({
            "run": part(&e.run),
            "window": part(&e.window),
            "kinetic_end_J": e.kinetic,
            "elastic_end_J": e.elastic,
            "numerical_share_of_C": out.numerical_share_of_c(),
        })
    });
    json!({
        "scene": scene.name,
        "dimension": scene.dimension,
        "K_N_per_m": k,
        "C_Ns_per_m": c,
        "r2": r2,
        "cells": out.cells,
        "total_cells": out.ncells,
        "steps": out.steps,
        "dt_s": out.dt_mean,
        "dt_min_s": st.dt_min,
        "dt_max_s": st.dt_max,
        "dt_material_limit_s": out.material_dt,
        "safety": scene.time.safety,
        "end_time_s": scene.end_time(),
        "wall_s": out.wall_s,
        "ns_per_cell_step": out.ns_per_cell_step,
        "phase_ns_per_cell_step": {
            "momentum": ph.momentum * 1e9 / n,
            "projection": ph.projection * 1e9 / n,
            "b_source": ph.b_source * 1e9 / n,
            "advection": ph.advection * 1e9 / n,
            "interface": ph.interface * 1e9 / n,
            "shaft": ph.shaft * 1e9 / n,
        },
        "bytes_per_cell": out.bytes_per_cell,
        "state_bytes_per_cell": out.state_bytes_per_cell,
        "fields": out.fields,
        "scheme": format!("{:?}", scene.solver.scheme).to_lowercase(),
        "projection": format!("{:?}", scene.solver.projection.resolve(scene.dimension as usize)).to_lowercase(),
        "poisson_tolerance": scene.solver.poisson_tolerance,
        "poisson_iterations_mean": st.poisson_iterations as f64 / out.steps.max(1) as f64,
        "poisson_iterations_max": st.poisson_iterations_max,
        "poisson_unconverged_solves": st.poisson_unconverged,
        "viscous_implicit": out.viscous_implicit,
        "viscous_iterations_max": st.viscous_iterations_max,
        "viscous_passes_max": st.viscous_passes_max,
        "viscous_passes_unconverged": st.viscous_passes_unconverged,
        "viscous_passes_mean": st.viscous_passes as f64 / out.steps.max(1) as f64,
        "viscous_iterations_mean": st.viscous_iterations as f64 / out.steps.max(1) as f64,
        "poisson_residual_worst": st.poisson_residual_worst,
        "projection_null_share_max": st.null_share_max,
        "multigrid_levels": out.multigrid_levels,
        "div_max_per_s": st.div_max,
        "div_rms_mean_per_s": st.div_rms_mean / scene.end_time().max(1e-300),
        "fit_skip_periods": scene.drive.as_ref().map(|d| d.skip_periods),
        "period_fits": out.period_fits.iter().map(|(p, f)| json!({
            "period": p, "K_N_per_m": f.k, "C_Ns_per_m": f.c, "r2": f.r2
        })).collect::<Vec<_>>(),
        "material_regions": {
            "materials": out.material_names,
            "initial": out.regions_initial,
            "final": out.regions,
        },
        "material_volumes_m3": out.volumes,
        "material_volumes_initial_m3": out.volumes_initial,
        "transport": transport,
        "energy_budget": energy,
        "axial_length_m": scene.axial_length,
        "error": out.failure,
    })
}

/// A number for JSON: null when it is not finite.
fn finite(x: f64) -> serde_json::Value {
    if x.is_finite() {
        json!(x)
    } else {
        json!(null)
    }
}

/// Writes a run's history.csv and summary.json under `dir`, also for a run that failed
/// (its outputs up to the failure, with the failure as summary.json's `error`); passes
/// the run's result on.
pub fn write_run(dir: &Path, scene: &Scene, run: Result<Outputs>) -> Result<Outputs> {
    match run {
        Ok(o) => {
            ensure_dir(dir)?;
            write_history(dir, &o)?;
            write_summary(dir, scene, &o)?;
            Ok(o)
        }
        Err(Error::RunFailed { error, mut partial }) => {
            partial.failure = Some(error.to_string());
            ensure_dir(dir)?;
            write_history(dir, &partial)?;
            write_summary(dir, scene, &partial)?;
            Err(Error::RunFailed { error, partial })
        }
        Err(e) => Err(e),
    }
}

/// Writes DIR/summary.json.
pub fn write_summary(dir: &Path, scene: &Scene, out: &Outputs) -> Result<()> {
    let path = dir.join("summary.json");
    let text = serde_json::to_string_pretty(&summary_json(scene, out)).unwrap_or_default();
    std::fs::write(&path, text + "\n").map_err(|e| Error::io(&path, e))
}

/// How one frequency of a sweep ended.
#[derive(Debug, Clone, PartialEq)]
pub enum RowStatus {
    /// Finished, fit trusted.
    Ok,
    /// Finished, but r2 < [`crate::identify::POOR_FIT_R2`].
    PoorFit,
    /// Finished with a good fit, but a material's face-connected regions changed in number
    /// (this text names which, e.g. `fluid 1->3`): a duct broke or a pocket split, so the
    /// bush at the end is not the one designed.
    RegionsChanged(String),
    /// Finished with a good fit, but the last two periods' fits differ by more than
    /// [`crate::identify::UNSETTLED_K`] in K or [`crate::identify::UNSETTLED_C`] in C: not
    /// yet periodic (run more periods, or skip more with `drive.skip_periods`).
    Unsettled,
    /// Stopped with this error (K, C, r2 are NaN).
    Failed(String),
}

impl RowStatus {
    /// The word kc.csv holds (commas and newlines of a message replaced).
    pub fn csv(&self) -> String {
        match self {
            RowStatus::Ok => "ok".into(),
            RowStatus::PoorFit => format!("poor-fit(r2<{})", crate::identify::POOR_FIT_R2),
            RowStatus::RegionsChanged(m) => format!("regions-changed({m})"),
            RowStatus::Unsettled => format!(
                "unsettled(last-period change K>{}|C>{})",
                crate::identify::UNSETTLED_K,
                crate::identify::UNSETTLED_C
            ),
            RowStatus::Failed(m) => format!("error: {}", m.replace([',', '\n', '\r'], ";")),
        }
    }
}

/// A row of a frequency sweep.
#[derive(Debug, Clone, PartialEq)]
pub struct SweepRow {
    /// Frequency (Hz).
    pub freq: f64,
    /// Stiffness (N/m).
    pub k: f64,
    /// Damping (N s/m).
    pub c: f64,
    /// Fit quality.
    pub r2: f64,
    /// Wall time (s).
    pub wall_s: f64,
    /// Cells along the longest side.
    pub cells: usize,
    /// Steps taken.
    pub steps: u64,
    /// Relative change of K and of C between the fits of the last two periods (NaN with
    /// fewer than two periods in the fit).
    pub last_change: [f64; 2],
    /// Face-connected regions of each deformable material at the start and the end, as
    /// `rubber 1->1; fluid 1->1` (empty for a failed run).
    pub regions: String,
    /// Share of C the energy budget finds numerical (see
    /// [`crate::Outputs::numerical_share_of_c`]; NaN without a budget or a fit).
    pub numerical_share: f64,
    /// How it ended.
    pub status: RowStatus,
}

impl SweepRow {
    /// The row's K, C and r2 as a fit.
    pub fn fit(&self) -> crate::identify::Fit {
        crate::identify::Fit {
            k: self.k,
            c: self.c,
            r2: self.r2,
        }
    }

    /// Loss angle (degrees), atan(C w / K).
    pub fn loss_angle_deg(&self) -> f64 {
        self.fit().loss_angle_deg(self.freq)
    }
}

/// Writes DIR/kc.csv: `freq_hz,K_N_per_m,C_Ns_per_m,r2,wall_s` (the contract's columns,
/// in order), then `loss_angle_deg,loss_factor,numerical_share_of_C,cells,steps,
/// K_last_change_rel,C_last_change_rel,regions,status`; `status` is `ok`, `poor-fit(r2<0.9)`, `unsettled(...)` or
/// `error: MESSAGE` (then K, C, r2 are NaN).
pub fn write_kc(dir: &Path, rows: &[SweepRow]) -> Result<()> {
    let path = dir.join("kc.csv");
    let mut s = String::from(
        "freq_hz,K_N_per_m,C_Ns_per_m,r2,wall_s,loss_angle_deg,loss_factor,numerical_share_of_C,cells,steps,K_last_change_rel,C_last_change_rel,regions,status\n",
    );
    for r in rows {
        s.push_str(&format!(
            "{},{:.9e},{:.9e},{:.9},{:.3},{:.6},{:.6e},{:.4e},{},{},{:.4e},{:.4e},{},{}\n",
            r.freq,
            r.k,
            r.c,
            r.r2,
            r.wall_s,
            r.loss_angle_deg(),
            r.fit().loss_factor(r.freq),
            r.numerical_share,
            r.cells,
            r.steps,
            r.last_change[0],
            r.last_change[1],
            r.regions.replace([',', '\n'], ";"),
            r.status.csv()
        ));
    }
    std::fs::write(&path, s).map_err(|e| Error::io(&path, e))
}
