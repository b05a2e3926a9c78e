//! `eulerbush bench`: how fast the step, its phases, the pressure solver and the FMU run,
//! each figure measured against a memory-bandwidth probe (a triad) of the same run.
//!
//! - **Triad** `a = b + s c` over three arrays far larger than the caches, on 1 and on 2
//!   threads: bytes moved (24 per element, the STREAM convention) over the best time.
//! - **Step cases**: a scene built as `eulerbush run` would build it, a few warm-up steps,
//!   then repeated timed blocks of steps at the stable time step. Per block: ns per cell
//!   per step for the whole step and for each phase (the step's own phase clocks). The
//!   best block is reported with the spread (worst / best) of all blocks.
//! - **Bandwidth floor** of a case: the bytes it holds per cell (state and scratch, less
//!   the scratch only the parallel force assembly allocates) read once at the triad's rate
//!   for the same number of threads. A step that reads all it holds once takes that long
//!   from memory; the ratio says how far from it the step is (on grids that fit in the
//!   caches a step can in principle beat it). A stricter floor, `state_floor_ns`: the
//!   state alone read and written once, the least traffic of any step.
//! - **Poisson alone**: the pressure solver on a box with Neumann faces, a density of 1
//!   or, for contrast 1000, 1000 inside a centred disc (sphere) of radius 0.3 of the box,
//!   from a zero start to a relative residual of 1e-8.
//! - **FMU**: an [`Instance`] of the default FMU scene driven through the FMI calling
//!   sequence with a 200 Hz sinusoid; real-time factor = simulated time / wall time.

use crate::error::{Error, Result};
use crate::fields::FREE;
use crate::fmi2::instance::{Instance, Status};
use crate::grid::Grid;
use crate::simulation::{PhaseTimes, Sim};
use crate::step::projection::Poisson;
use crate::{Scene, Simulation};
use serde::Serialize;
use std::time::Instant;

/// The memory-bandwidth probe.
#[derive(Debug, Clone, Serialize)]
pub struct Triad {
    /// Threads.
    pub threads: usize,
    /// Best bandwidth (GB/s = bytes per ns).
    pub gb_per_s: f64,
    /// Worst / best over the repetitions.
    pub spread: f64,
}

/// Phase figures of a step case (ns per cell per step, or their multiples of the floor).
#[derive(Debug, Clone, Copy, Default, Serialize)]
pub struct Phases {
    /// Force assembly and predictor.
    pub momentum: f64,
    /// Poisson coefficients and hierarchy, solve, velocity correction, transport face
    /// fluxes, divergence norms.
    pub projection: f64,
    /// Velocity transport.
    pub advection: f64,
    /// Per-material transport (PLIC fractions and B).
    pub interface: f64,
    /// The upper-convected source of B at the Gauss points.
    pub b_source: f64,
    /// Shaft geometry, constraints, reaction force, the fill rule.
    pub shaft: f64,
}

/// One step case.
#[derive(Debug, Clone, Serialize)]
pub struct CaseResult {
    /// Case name.
    pub name: String,
    /// Scene (preset).
    pub scene: String,
    /// 2 or 3.
    pub dimension: usize,
    /// Cells along the longest side (the scene's `grid.cells`).
    pub cells: usize,
    /// All cells of the grid.
    pub total_cells: usize,
    /// Threads.
    pub threads: usize,
    /// Timed blocks.
    pub blocks: usize,
    /// Steps per block.
    pub steps_per_block: usize,
    /// Best whole step (ns per cell per step).
    pub ns_per_cell_step: f64,
    /// Worst block / best block.
    pub spread: f64,
    /// Steps per second (best block).
    pub steps_per_s: f64,
    /// The phases in the best block.
    pub phases: Phases,
    /// The same as multiples of `floor_ns`.
    pub phases_floor_multiple: Phases,
    /// Pressure iterations (= V-cycles) per step, over all timed blocks.
    pub poisson_iterations_per_step: f64,
    /// Bytes per cell that every step uses: state and scratch, less the scratch only the
    /// parallel force assembly allocates (so the floor does not depend on the threads).
    pub bytes_per_cell: f64,
    /// Those bytes read once at the triad's rate for this thread count (ns per cell).
    pub floor_ns: f64,
    /// `ns_per_cell_step / floor_ns`.
    pub floor_multiple: f64,
    /// Bytes of state per cell (velocity, pressure, B, fractions, node kinds).
    pub state_bytes_per_cell: f64,
    /// The state read and written once at the triad's rate (ns per cell): the least
    /// memory traffic of any step that updates the state, from memory.
    pub state_floor_ns: f64,
    /// `ns_per_cell_step / state_floor_ns`.
    pub state_floor_multiple: f64,
}

/// One Poisson solve.
#[derive(Debug, Clone, Serialize)]
pub struct PoissonResult {
    /// Cells along each axis.
    pub n: usize,
    /// 2 or 3.
    pub dimension: usize,
    /// Unknowns (n^dimension).
    pub unknowns: usize,
    /// Density ratio of the disc (sphere) to the rest.
    pub contrast: f64,
    /// Threads.
    pub threads: usize,
    /// V-cycles (= preconditioned CG iterations) to the tolerance.
    pub vcycles: u32,
    /// Relative residual reached.
    pub residual: f64,
    /// Relative residual asked for.
    pub tolerance: f64,
    /// The residual reached the tolerance within the 200-iteration cap.
    pub converged: bool,
    /// Solve time (best of the repetitions) per unknown (ns).
    pub ns_per_unknown: f64,
    /// The same per V-cycle.
    pub ns_per_unknown_per_vcycle: f64,
    /// Setting the coefficients of the hierarchy (ns per unknown).
    pub setup_ns_per_unknown: f64,
    /// Worst / best solve time.
    pub spread: f64,
    /// Bytes per unknown the solver holds.
    pub bytes_per_unknown: f64,
    /// Those bytes read once per V-cycle at the triad's rate (ns per unknown per cycle).
    pub floor_ns_per_cycle: f64,
    /// `ns_per_unknown_per_vcycle / floor_ns_per_cycle`.
    pub floor_multiple: f64,
}

/// The FMU's speed.
#[derive(Debug, Clone, Serialize)]
pub struct FmuResult {
    /// The scene (the FMU's default).
    pub scene: String,
    /// `grid.cells` (the FMU's start value).
    pub cells: usize,
    /// Threads (`solver.threads`).
    pub threads: usize,
    /// Communication step (s).
    pub communication_step_s: f64,
    /// Simulated time (s).
    pub simulated_s: f64,
    /// Wall time of the best repetition (s).
    pub wall_s: f64,
    /// Core steps per communication step.
    pub substeps_per_step: f64,
    /// Simulated / wall time (best repetition); above 1 is faster than real time.
    pub real_time_factor: f64,
    /// Wall time per cell per core step (ns), the calls of the FMI sequence included.
    pub ns_per_cell_step: f64,
    /// The scene's bandwidth floor at this thread count (ns per cell), as for the cases.
    pub floor_ns: f64,
    /// `ns_per_cell_step / floor_ns`.
    pub floor_multiple: f64,
    /// Worst / best wall time.
    pub spread: f64,
}

/// Everything one `eulerbush bench` measures.
#[derive(Debug, Clone, Serialize)]
pub struct Report {
    /// `--quick` was given.
    pub quick: bool,
    /// Logical CPUs the machine reports.
    pub cpus: usize,
    /// The CPU's model name (from /proc/cpuinfo where there is one).
    pub cpu: String,
    /// Bandwidth probes.
    pub triad: Vec<Triad>,
    /// Step cases.
    pub cases: Vec<CaseResult>,
    /// Pressure solver alone.
    pub poisson: Vec<PoissonResult>,
    /// The FMU.
    pub fmu: Vec<FmuResult>,
}

fn pool(threads: usize) -> Result<rayon::ThreadPool> {
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .map_err(|e| Error::Invalid(format!("bench: cannot start {threads} threads: {e}")))
}

fn spread(times: &[f64]) -> f64 {
    let best = times.iter().copied().fold(f64::INFINITY, f64::min);
    let worst = times.iter().copied().fold(0.0, f64::max);
    worst / best
}

/// The triad `a = b + s c` on `threads` threads over `n` elements, best of `reps`.
pub fn triad(threads: usize, n: usize, reps: usize) -> Result<Triad> {
    use rayon::prelude::*;
    let mut a = vec![0.0f64; n];
    let b = vec![1.0f64; n];
    let c = vec![2.0f64; n];
    let mut times = vec![];
    let chunk = n.div_ceil(threads * 8).max(1);
    pool(threads)?.install(|| {
        for r in 0..reps + 1 {
            let s = 0.5 + r as f64;
            let t = Instant::now();
            a.par_chunks_mut(chunk)
                .zip(b.par_chunks(chunk).zip(c.par_chunks(chunk)))
                .for_each(|(aa, (bb, cc))| {
                    for i in 0..aa.len() {
                        aa[i] = bb[i] + s * cc[i];
                    }
                });
            let dt = t.elapsed().as_secs_f64();
            if r > 0 {
                // the first pass faults the pages in
                times.push(dt);
            }
        }
    });
    // keep the stores alive
    if a.iter().step_by(4096).sum::<f64>().is_nan() {
        return Err(Error::Invalid("bench: triad went non-finite".into()));
    }
    let best = times.iter().copied().fold(f64::INFINITY, f64::min);
    Ok(Triad {
        threads,
        gb_per_s: 24.0 * n as f64 / best * 1e-9,
        spread: spread(&times),
    })
}

/// A step case to run.
#[derive(Debug, Clone)]
pub struct CaseSpec {
    /// Case name.
    pub name: String,
    /// Preset.
    pub scene: String,
    /// `--set` overrides.
    pub sets: Vec<String>,
    /// Warm-up steps.
    pub warmup: usize,
    /// Timed blocks.
    pub blocks: usize,
    /// Steps per block.
    pub steps: usize,
}

/// The step cases (`quick`: fewer and shorter blocks, the 3D case at 32^3).
pub fn case_specs(quick: bool) -> Vec<CaseSpec> {
    let c = |name: &str, scene: &str, sets: &[&str], warmup, blocks, steps| CaseSpec {
        name: name.into(),
        scene: scene.into(),
        sets: sets.iter().map(|s| s.to_string()).collect(),
        warmup,
        blocks,
        steps,
    };
    if quick {
        vec![
            c(
                "bush-model1-2d-64",
                "bush-model1",
                &["grid.cells=64"],
                100,
                3,
                100,
            ),
            c(
                "bush-model1-2d-128",
                "bush-model1",
                &["grid.cells=128"],
                40,
                3,
                30,
            ),
            c(
                "annulus-elastic-3d-32",
                "annulus-elastic",
                &["dimension=3", "grid.cells=32", "grid.cells_z=32"],
                2,
                3,
                4,
            ),
        ]
    } else {
        vec![
            c(
                "bush-model1-2d-64",
                "bush-model1",
                &["grid.cells=64"],
                300,
                5,
                300,
            ),
            c(
                "bush-model1-2d-128",
                "bush-model1",
                &["grid.cells=128"],
                150,
                5,
                100,
            ),
            c(
                "annulus-elastic-3d-64",
                "annulus-elastic",
                &["dimension=3", "grid.cells=64", "grid.cells_z=64"],
                3,
                5,
                6,
            ),
        ]
    }
}

fn add(a: &mut PhaseTimes, b: &PhaseTimes, sign: f64) {
    a.momentum += sign * b.momentum;
    a.projection += sign * b.projection;
    a.b_source += sign * b.b_source;
    a.advection += sign * b.advection;
    a.interface += sign * b.interface;
    a.shaft += sign * b.shaft;
}

fn time_sim<const D: usize>(
    sim: &mut Sim<D>,
    spec: &CaseSpec,
) -> Result<(Vec<f64>, PhaseTimes, f64, usize)> {
    let step = |sim: &mut Sim<D>| -> Result<()> {
        let dt = sim.stable_dt();
        sim.step_dt(dt)
    };
    for _ in 0..spec.warmup {
        step(sim)?;
    }
    let mut walls = vec![];
    let mut best_phases = PhaseTimes::default();
    let i_start = sim.stats.poisson_iterations;
    for _ in 0..spec.blocks {
        let p0 = sim.stats.phases;
        let t = Instant::now();
        for _ in 0..spec.steps {
            step(sim)?;
        }
        let w = t.elapsed().as_secs_f64();
        if walls.iter().all(|&b| w < b) {
            best_phases = sim.stats.phases;
            add(&mut best_phases, &p0, -1.0);
        }
        walls.push(w);
    }
    // over all timed blocks (the best block's own count depends on which block it was)
    let its = (sim.stats.poisson_iterations - i_start) as f64 / (spec.blocks * spec.steps) as f64;
    Ok((walls, best_phases, its, sim.grid.ncells))
}

/// Runs one step case on `threads` threads; `triad` is the probe for that thread count.
pub fn run_case(spec: &CaseSpec, threads: usize, triad: &Triad) -> Result<CaseResult> {
    let scene = Scene::load(&spec.scene, &spec.sets)?;
    let (walls, ph, its, ncells, bytes) = pool(threads)?.install(|| -> Result<_> {
        let mut sim = Simulation::new(&scene)?;
        Ok(match &mut sim {
            Simulation::D2(s) => {
                let (w, p, i, n) = time_sim(s, spec)?;
                (w, p, i, n, (s.floor_bytes_per_cell(), s.bytes_per_cell().0))
            }
            Simulation::D3(s) => {
                let (w, p, i, n) = time_sim(s, spec)?;
                (w, p, i, n, (s.floor_bytes_per_cell(), s.bytes_per_cell().0))
            }
        })
    })?;
    let best = walls.iter().copied().fold(f64::INFINITY, f64::min);
    let per = 1e9 / (ncells as f64 * spec.steps as f64);
    let ns = best * per;
    let (bytes, state_bytes) = bytes;
    let floor = bytes / triad.gb_per_s;
    let state_floor = 2.0 * state_bytes / triad.gb_per_s;
    let phases = |scale: f64| Phases {
        momentum: ph.momentum * scale,
        projection: ph.projection * scale,
        advection: ph.advection * scale,
        interface: ph.interface * scale,
        b_source: ph.b_source * scale,
        shaft: ph.shaft * scale,
    };
    let cells =
        crate::scene::validate::resolve_grid(&scene.name, scene.dimension as usize, &scene.grid)?
            .cells_longest();
    Ok(CaseResult {
        name: spec.name.clone(),
        scene: spec.scene.clone(),
        dimension: scene.dimension as usize,
        cells,
        total_cells: ncells,
        threads,
        blocks: spec.blocks,
        steps_per_block: spec.steps,
        ns_per_cell_step: ns,
        spread: spread(&walls),
        steps_per_s: spec.steps as f64 / best,
        phases: phases(per),
        phases_floor_multiple: phases(per / floor),
        poisson_iterations_per_step: its,
        bytes_per_cell: bytes,
        floor_ns: floor,
        floor_multiple: ns / floor,
        state_bytes_per_cell: state_bytes,
        state_floor_ns: state_floor,
        state_floor_multiple: ns / state_floor,
    })
}

/// Deterministic right-hand side in [-1, 1).
fn rhs(n: usize) -> Vec<f64> {
    lcg_values(n, 0x9e37_79b9_7f4a_7c15)
}

/// `n` deterministic values in [-1, 1) from a linear congruential sequence started at
/// `state` (each value from the next state's top 53 bits): reproducible inputs for the
/// benchmarks and the unit tests.
pub(crate) fn lcg_values(n: usize, state: u64) -> Vec<f64> {
    let mut s = state;
    (0..n)
        .map(|_| {
            s = s
                .wrapping_mul(6_364_136_223_846_793_005)
                .wrapping_add(1_442_695_040_888_963_407);
            (s >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
        })
        .collect()
}

fn poisson_case<const D: usize>(
    n: usize,
    contrast: f64,
    reps: usize,
) -> (u32, f64, Vec<f64>, f64, f64) {
    let grid = Grid::<D>::new([n; D], [1.0 / n as f64; D], [0.0; D], [false; D]);
    let rho: Vec<f64> = (0..grid.ncells)
        .map(|c| {
            let x = grid.cell_centre(grid.cell_ijk(c));
            let r2: f64 = x.iter().map(|v| (v - 0.5) * (v - 0.5)).sum();
            if r2 < 0.09 {
                contrast
            } else {
                1.0
            }
        })
        .collect();
    let kind = vec![FREE; grid.nnodes];
    let mut ps = Poisson::new(&grid);
    let t = Instant::now();
    ps.set_coefficients(&grid, &rho, &kind);
    let setup = t.elapsed().as_secs_f64();
    let b0 = rhs(grid.ncells);
    let mut x = vec![0.0; grid.ncells];
    let mut times = vec![];
    let mut last = (0, 0.0);
    for _ in 0..reps {
        let mut b = b0.clone();
        let t = Instant::now();
        let st = ps.solve(&mut b, &mut x, 1e-8, 200);
        times.push(t.elapsed().as_secs_f64());
        last = (st.iterations, st.relative_residual);
    }
    (last.0, last.1, times, setup, ps.bytes() as f64)
}

/// Times the pressure solver alone on `n^D` cells.
pub fn run_poisson(
    dimension: usize,
    n: usize,
    contrast: f64,
    threads: usize,
    reps: usize,
    triad: &Triad,
) -> Result<PoissonResult> {
    let (its, res, times, setup, bytes) = pool(threads)?.install(|| match dimension {
        2 => poisson_case::<2>(n, contrast, reps),
        _ => poisson_case::<3>(n, contrast, reps),
    });
    let unknowns = n.pow(dimension as u32);
    let best = times.iter().copied().fold(f64::INFINITY, f64::min);
    let ns = best * 1e9 / unknowns as f64;
    let per_cycle = ns / its.max(1) as f64;
    let bpu = bytes / unknowns as f64;
    let floor = bpu / triad.gb_per_s;
    Ok(PoissonResult {
        n,
        dimension,
        unknowns,
        contrast,
        threads,
        vcycles: its,
        residual: res,
        tolerance: 1e-8,
        converged: res <= 1e-8,
        ns_per_unknown: ns,
        ns_per_unknown_per_vcycle: per_cycle,
        setup_ns_per_unknown: setup * 1e9 / unknowns as f64,
        spread: spread(&times),
        bytes_per_unknown: bpu,
        floor_ns_per_cycle: floor,
        floor_multiple: per_cycle / floor,
    })
}

/// Drives an FMU instance of the default scene through the calling sequence: a 0.1 mm,
/// 200 Hz sinusoid sampled at every communication step `h`, for `t_end` simulated seconds.
pub fn run_fmu(
    threads: usize,
    h: f64,
    t_end: f64,
    reps: usize,
    triad: &Triad,
) -> Result<FmuResult> {
    let fail = |call: &str, i: &Instance| {
        let msg = i.log.last().map(|m| m.text.clone()).unwrap_or_default();
        Error::Invalid(format!("bench: FMU {call} failed: {msg}"))
    };
    let mut walls = vec![];
    let mut subs = 0.0;
    let mut cells = 0;
    let mut scene = String::new();
    let (mut ncells, mut bytes) = (0usize, 0.0);
    let steps = (t_end / h).round() as usize;
    for _ in 0..reps {
        let mut i = Instance::new("bench", None, false)?;
        scene = i.default_scene.name.clone();
        cells = crate::fmi2::variables::cells_start(&i.default_scene) as usize;
        if i.set_integer(&[2], &[threads as i32]) != Status::Ok {
            return Err(fail("fmi2SetInteger(solver.threads)", &i));
        }
        if i.setup_experiment(0.0, Some(t_end)) != Status::Ok
            || i.enter_initialization() != Status::Ok
            || i.exit_initialization() != Status::Ok
        {
            return Err(fail("initialization", &i));
        }
        let mut n_sub = 0;
        let t = Instant::now();
        for s in 0..steps {
            let tc = s as f64 * h;
            let x = 1e-4 * (2.0 * std::f64::consts::PI * 200.0 * (tc + h)).sin();
            if i.set_real(&[0], &[x]) != Status::Ok {
                return Err(fail("fmi2SetReal(shaft.x)", &i));
            }
            if i.do_step(tc, h) != Status::Ok {
                return Err(fail("fmi2DoStep", &i));
            }
            n_sub += i.dy.substeps;
            let mut f = [0.0];
            if i.get_real(&[2], &mut f) != Status::Ok || !f[0].is_finite() {
                return Err(fail("fmi2GetReal(force.x)", &i));
            }
        }
        walls.push(t.elapsed().as_secs_f64());
        subs = n_sub as f64 / steps as f64;
        if let Some(sim) = i.dy.sim.as_ref() {
            (ncells, bytes) = match sim {
                Simulation::D2(s) => (s.grid.ncells, s.floor_bytes_per_cell()),
                Simulation::D3(s) => (s.grid.ncells, s.floor_bytes_per_cell()),
            };
        }
        i.terminate();
    }
    let best = walls.iter().copied().fold(f64::INFINITY, f64::min);
    let ns = best * 1e9 / (subs * steps as f64 * ncells.max(1) as f64);
    let floor = bytes / triad.gb_per_s;
    Ok(FmuResult {
        scene,
        cells,
        threads,
        communication_step_s: h,
        simulated_s: steps as f64 * h,
        wall_s: best,
        substeps_per_step: subs,
        real_time_factor: steps as f64 * h / best,
        ns_per_cell_step: ns,
        floor_ns: floor,
        floor_multiple: ns / floor,
        spread: spread(&walls),
    })
}

fn cpu_name() -> String {
    std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with("model name"))
                .and_then(|l| l.split(':').nth(1))
                .map(|v| v.trim().to_string())
        })
        .unwrap_or_else(|| "unknown".into())
}

/// What to measure.
#[derive(Debug, Clone, Default)]
pub struct Selection {
    /// Only the step cases of these names (all when empty).
    pub cases: Vec<String>,
    /// Leave out the step cases.
    pub no_cases: bool,
    /// Leave out the Poisson solves.
    pub no_poisson: bool,
    /// Leave out the FMU.
    pub no_fmu: bool,
}

/// Runs what `sel` selects, printing each figure as it comes; `threads` lists the thread
/// counts.
pub fn run(quick: bool, threads: &[usize], sel: &Selection) -> Result<Report> {
    let all = case_specs(quick);
    for c in &sel.cases {
        if !all.iter().any(|s| &s.name == c) {
            let names: Vec<&str> = all.iter().map(|s| s.name.as_str()).collect();
            return Err(Error::Invalid(format!(
                "--cases: unknown case `{c}`; the cases{} are {}",
                if quick { " of --quick" } else { "" },
                names.join(", ")
            )));
        }
    }
    let specs: Vec<CaseSpec> = all
        .into_iter()
        .filter(|c| !sel.no_cases && (sel.cases.is_empty() || sel.cases.contains(&c.name)))
        .collect();
    let cpus = std::thread::available_parallelism().map_or(1, |n| n.get());
    // three arrays of 64 (quick) or 128 MiB each: beyond the last-level cache
    let n_triad = if quick { 1 << 23 } else { 1 << 24 };
    let mut report = Report {
        quick,
        cpus,
        cpu: cpu_name(),
        triad: vec![],
        cases: vec![],
        poisson: vec![],
        fmu: vec![],
    };
    println!("machine: {} ({} logical CPUs)", report.cpu, cpus);
    for &t in threads {
        let tr = triad(t, n_triad, if quick { 5 } else { 10 })?;
        println!(
            "triad       {t} thread(s): {:6.1} GB/s (spread {:.2})",
            tr.gb_per_s, tr.spread
        );
        report.triad.push(tr);
    }
    println!(
        "{:<24} {:>2} {:>9} {:>8} {:>6} {:>7} | {:>8} {:>8} {:>8} {:>8} {:>8} {:>8} | {:>5} {:>6} {:>6}",
        "case",
        "th",
        "cells",
        "ns/c/s",
        "spread",
        "steps/s",
        "momentum",
        "project",
        "advect",
        "interf",
        "B src",
        "shaft",
        "MG/st",
        "xfloor",
        "xstate"
    );
    for spec in &specs {
        for (ti, &t) in threads.iter().enumerate() {
            let r = run_case(spec, t, &report.triad[ti])?;
            println!(
                "{:<24} {:>2} {:>9} {:>8.1} {:>6.2} {:>7.1} | {:>8.1} {:>8.1} {:>8.1} {:>8.1} {:>8.1} {:>8.1} | {:>5.2} {:>6.1} {:>6.1}",
                r.name,
                t,
                r.total_cells,
                r.ns_per_cell_step,
                r.spread,
                r.steps_per_s,
                r.phases.momentum,
                r.phases.projection,
                r.phases.advection,
                r.phases.interface,
                r.phases.b_source,
                r.phases.shaft,
                r.poisson_iterations_per_step,
                r.floor_multiple,
                r.state_floor_multiple
            );
            report.cases.push(r);
        }
    }
    let sizes: Vec<(usize, usize)> = if sel.no_poisson {
        vec![]
    } else if quick {
        vec![(2, 256), (3, 32)]
    } else {
        vec![(2, 256), (2, 512), (3, 64), (3, 128)]
    };
    if !sizes.is_empty() {
        println!(
            "{:<14} {:>2} {:>8} {:>9} {:>7} {:>9} {:>10} {:>8} {:>6} {:>6}",
            "poisson",
            "th",
            "contrast",
            "unknowns",
            "cycles",
            "ns/unk",
            "ns/unk/cyc",
            "setup",
            "spread",
            "xfloor"
        );
    }
    for &(d, n) in &sizes {
        for contrast in [1.0, 1000.0] {
            for (ti, &t) in threads.iter().enumerate() {
                let r = run_poisson(
                    d,
                    n,
                    contrast,
                    t,
                    if quick { 2 } else { 3 },
                    &report.triad[ti],
                )?;
                println!(
                    "{:<14} {:>2} {:>8} {:>9} {:>7} {:>9.1} {:>10.1} {:>8.1} {:>6.2} {:>6.1}",
                    format!("{d}D {n}^{d}"),
                    t,
                    contrast,
                    r.unknowns,
                    if r.converged {
                        r.vcycles.to_string()
                    } else {
                        format!("{}!", r.vcycles)
                    },
                    r.ns_per_unknown,
                    r.ns_per_unknown_per_vcycle,
                    r.setup_ns_per_unknown,
                    r.spread,
                    r.floor_multiple
                );
                report.poisson.push(r);
            }
        }
    }
    for (ti, &t) in threads.iter().enumerate().filter(|_| !sel.no_fmu) {
        let r = run_fmu(
            t,
            1e-4,
            if quick { 0.005 } else { 0.02 },
            if quick { 2 } else { 3 },
            &report.triad[ti],
        )?;
        println!(
            "fmu {} ({} cells) {t} thread(s): h = {:.0e} s, {:.1} core steps per step, real-time factor {:.4} (spread {:.2}), {:.1} ns/cell/step ({:.1} x floor)",
            r.scene,
            r.cells,
            r.communication_step_s,
            r.substeps_per_step,
            r.real_time_factor,
            r.spread,
            r.ns_per_cell_step,
            r.floor_multiple
        );
        report.fmu.push(r);
    }
    Ok(report)
}
