//! The `eulerbush` command line: run, sweep, verify, presets, show.

use clap::{Parser, Subcommand};
use eulerbush::identify::SweepEvent;
use eulerbush::output::{self, RowStatus};
use eulerbush::scene::{DEFAULT_SCENE, PRESETS};
use eulerbush::{Error, Scene, Simulation};
use indicatif::{MultiProgress, ProgressBar, ProgressStyle};
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(Parser)]
#[command(
    name = "eulerbush",
    version,
    about = "Full-Eulerian simulator of rubber and hydro bushes"
)]
struct Cli {
    /// Threads for the kernels (default 1, or RAYON_NUM_THREADS); results do not depend on
    /// it. On a 2-core machine two threads pay only on large grids (see the README).
    #[arg(long, global = true)]
    threads: Option<usize>,
    #[command(subcommand)]
    cmd: Cmd,
}

#[derive(Subcommand)]
enum Cmd {
    /// Run a scene (a preset name or a TOML file; default: annulus-elastic).
    Run {
        /// Preset name or path to a scene TOML file.
        scene: Option<String>,
        /// Override a key by its dotted path, VALUE read as TOML (repeatable).
        #[arg(long = "set", value_name = "KEY=VALUE")]
        sets: Vec<String>,
        /// Output directory.
        #[arg(long, default_value = "out")]
        out: PathBuf,
        /// No progress bar.
        #[arg(long)]
        quiet: bool,
        /// Also write the fields every N steps (and the last state) as VTK ImageData,
        /// DIR/vtk/SCENE_NNNNNNN.vti, with the series DIR/vtk/SCENE.pvd for ParaView.
        #[arg(long, value_name = "N")]
        vtk: Option<u64>,
    },
    /// Run one or more scenes at several drive frequencies, side by side, and fit K and C
    /// at each: DIR/kc.csv, loops.png, kc.png, f<FREQ>/{history.csv,summary.json,flow.png}
    /// (with several scenes, one such directory per scene and DIR/kc.png comparing them).
    Sweep {
        /// Preset names or paths.
        #[arg(required = true, num_args = 1..)]
        scenes: Vec<String>,
        /// Frequencies in Hz, comma-separated (e.g. 200,300,400).
        #[arg(long, value_delimiter = ',', required = true)]
        freq: Vec<f64>,
        /// Periods per run (at least 2; default: the scene's drive.periods).
        #[arg(long)]
        periods: Option<f64>,
        /// Override a key (repeatable).
        #[arg(long = "set", value_name = "KEY=VALUE")]
        sets: Vec<String>,
        /// Output directory.
        #[arg(long, default_value = "out")]
        out: PathBuf,
        /// Runs side by side (default: cores / --threads).
        #[arg(long)]
        jobs: Option<usize>,
        /// No progress bars.
        #[arg(long)]
        quiet: bool,
        /// Skip the pictures.
        #[arg(long)]
        no_pictures: bool,
    },
    /// Verification against exact solutions at several resolutions.
    Verify {
        /// Smaller resolutions and shorter runs.
        #[arg(long)]
        quick: bool,
        /// Output directory.
        #[arg(long, default_value = "out/verify")]
        out: PathBuf,
        /// Only these cases (comma-separated).
        #[arg(long, value_delimiter = ',')]
        cases: Vec<String>,
    },
    /// Stiff and extreme cases, each ending ok or with a clean error (DIR/stress.csv).
    Stress {
        /// Small grids and few periods (about a minute).
        #[arg(long)]
        quick: bool,
        /// Output directory.
        #[arg(long, default_value = "out/stress")]
        out: PathBuf,
        /// Only these cases (comma-separated).
        #[arg(long, value_delimiter = ',')]
        cases: Vec<String>,
        /// Cases run side by side (default: the cores).
        #[arg(long)]
        jobs: Option<usize>,
    },
    /// Performance: ns per cell per step by phase, the pressure solver alone, the FMU's
    /// real-time factor, each against a memory-bandwidth probe of the same run (see
    /// docs/performance.md).
    Bench {
        /// Shorter blocks, smaller 3D and Poisson sizes (about a minute).
        #[arg(long)]
        quick: bool,
        /// Write every figure as JSON to this file.
        #[arg(long)]
        json: Option<PathBuf>,
        /// Thread counts to measure (comma-separated).
        #[arg(long = "thread-counts", value_delimiter = ',', default_value = "1,2")]
        thread_counts: Vec<usize>,
        /// Only these step cases (comma-separated).
        #[arg(long, value_delimiter = ',')]
        cases: Vec<String>,
        /// Leave out the step cases.
        #[arg(long)]
        no_cases: bool,
        /// Leave out the Poisson solver.
        #[arg(long)]
        no_poisson: bool,
        /// Leave out the FMU.
        #[arg(long)]
        no_fmu: bool,
    },
    /// Pack the FMI 2.0 Co-Simulation FMU (DIR/EulerBush.fmu).
    Fmu {
        /// Output directory.
        #[arg(long, default_value = "out")]
        out: PathBuf,
        /// Pack a standalone FMU for one designed bush: this scene becomes the default.
        #[arg(long)]
        scene: Option<PathBuf>,
        /// The cdylib to pack (default: libeulerbush.so next to this executable).
        #[arg(long)]
        lib: Option<PathBuf>,
        /// Also write the modelDescription.xml of this FMU to this path.
        #[arg(long)]
        model_description: Option<PathBuf>,
    },
    /// List the embedded presets.
    Presets,
    /// Print a preset as TOML.
    Show {
        /// Preset name.
        name: String,
    },
}

fn progress_bar(quiet: bool) -> ProgressBar {
    if quiet {
        return ProgressBar::hidden();
    }
    let pb = ProgressBar::new(1000);
    pb.set_style(
        ProgressStyle::with_template(
            "{bar:40} {percent:>3}% t = {msg} [{elapsed_precise} < {eta}]",
        )
        .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    pb
}

fn run_one(
    scene: &Scene,
    out: &std::path::Path,
    quiet: bool,
    vtk: Option<u64>,
) -> Result<eulerbush::Outputs, Error> {
    let mut sim = Simulation::new(scene)?;
    let mut series = match vtk {
        Some(n) => Some(output::vtk::VtkSeries::new(
            &out.join("vtk"),
            &scene.name,
            n,
            scene.end_time(),
        )?),
        None => None,
    };
    let pb = progress_bar(quiet);
    let res = sim.run_observed(
        &mut |t, te| {
            pb.set_position((1000.0 * t / te) as u64);
            pb.set_message(format!("{t:.4e} s"));
        },
        series
            .as_mut()
            .map(|s| s as &mut dyn output::frame::Observer),
    );
    if let Some(s) = &series {
        println!(
            "{} VTK frames, series {}",
            s.entries().len(),
            s.pvd_path().display()
        );
    }
    pb.finish_and_clear();
    output::write_run(out, scene, res)
}

fn real_main() -> Result<(), Error> {
    let cli = Cli::parse();
    let n = match cli.threads {
        Some(0) => return Err(Error::Invalid("--threads: expected at least 1".into())),
        Some(n) => n,
        None => std::env::var("RAYON_NUM_THREADS")
            .ok()
            .and_then(|v| v.parse().ok())
            .filter(|&n: &usize| n > 0)
            .unwrap_or(1),
    };
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(n)
        .build()
        .map_err(|e| Error::Invalid(format!("--threads {n}: {e}")))?;
    // the whole command runs on a worker of the pool, so that the kernels' parallel loops
    // start from inside it (no hand-off from an outside thread for every loop)
    pool.install(|| command(cli.cmd))
}

fn command(cmd: Cmd) -> Result<(), Error> {
    match cmd {
        Cmd::Run {
            scene,
            sets,
            out,
            quiet,
            vtk,
        } => {
            let name = scene.unwrap_or_else(|| DEFAULT_SCENE.to_string());
            let sc = Scene::load(&name, &sets)?;
            if vtk == Some(0) {
                return Err(Error::Invalid(
                    "--vtk: expected a number of steps >= 1 between frames, got 0".into(),
                ));
            }
            let o = run_one(&sc, &out, quiet, vtk)?;
            if o.stats.poisson_unconverged > 0 {
                eprintln!(
                    "warning: {} pressure solves ended above their tolerance (worst relative residual {:.3e}; solver.poisson_max_iterations or a CG breakdown); see summary.json",
                    o.stats.poisson_unconverged, o.stats.poisson_residual_worst
                );
            }
            if o.stats.viscous_passes_unconverged > 0 {
                eprintln!(
                    "warning: {} steps ended their implicit viscous passes at the cap before the pressure converged (viscous_passes_unconverged in summary.json); more solver.viscous_passes, a smaller time.safety or solver.viscous = \"explicit\" avoids it",
                    o.stats.viscous_passes_unconverged
                );
            }
            if o.stats.map_folds > 0 {
                eprintln!(
                    "warning: the reference map folded at {} Gauss points (grad xi without a positive determinant; they kept the carried B of the step, reference_map_folds in summary.json): the grid is too coarse for the strain at the rigid surfaces; refine it or take solver.strain = \"b\"",
                    o.stats.map_folds
                );
            }
            if o.stats.map_extension_fallbacks > 0 {
                eprintln!(
                    "warning: the reference map could not be extended across a rigid surface at {} node-steps (no rubber 2 to 4 cells out along the normal: another rigid body, a fluid or the grid's edge; reference_map_extension_fallbacks in summary.json): those nodes took the body's own map, whose kink the stencils then see",
                    o.stats.map_extension_fallbacks
                );
            }
            if o.stats.map_fluid_fallbacks > 0 {
                eprintln!(
                    "note: the reference map could not be continued into the fluid at {} node-steps (nodes of cells holding rubber with no node of the rubber's own within 2 nodes: a rubber wall or fragment thinner than the grid resolves; reference_map_fluid_fallbacks in summary.json). No stress and no stencil of the rubber's nodes reads them while they are not the rubber's own; they keep their advected map, which a node starts from if the rubber covers it",
                    o.stats.map_fluid_fallbacks
                );
            }
            match o.fit {
                Some(f) => println!(
                    "{}: K = {:.6e} N/m, C = {:.6e} N s/m, r2 = {:.6}, {} steps, {:.1} s wall, {:.0} ns/cell/step -> {}",
                    sc.name,
                    f.k,
                    f.c,
                    f.r2,
                    o.steps,
                    o.wall_s,
                    o.ns_per_cell_step,
                    out.display()
                ),
                None => println!(
                    "{}: {} steps, {:.1} s wall, {:.0} ns/cell/step -> {}",
                    sc.name,
                    o.steps,
                    o.wall_s,
                    o.ns_per_cell_step,
                    out.display()
                ),
            }
        }
        Cmd::Sweep {
            scenes,
            freq,
            periods,
            sets,
            out,
            jobs,
            quiet,
            no_pictures,
        } => {
            let threads = rayon::current_num_threads();
            let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
            let jobs = match jobs {
                Some(0) => return Err(Error::Invalid("--jobs: expected at least 1".into())),
                Some(j) => j,
                None => (cores / threads).max(1),
            };
            let spec = eulerbush::identify::SweepSpec {
                scenes,
                freqs: freq,
                sets,
                periods,
                out: out.clone(),
                jobs,
                threads,
                pictures: !no_pictures,
            };
            let njobs = spec.scenes.len() * spec.freqs.len();
            let mp = MultiProgress::new();
            if quiet {
                mp.set_draw_target(indicatif::ProgressDrawTarget::hidden());
            }
            let style = ProgressStyle::with_template(
                "{prefix:>24} {bar:30} {percent:>3}% [{elapsed_precise} < {eta}]",
            )
            .unwrap_or_else(|_| ProgressStyle::default_bar());
            let bars: Vec<ProgressBar> = (0..njobs)
                .map(|_| {
                    let b = mp.add(ProgressBar::new(1000));
                    b.set_style(style.clone());
                    b
                })
                .collect();
            println!(
                "sweep: {njobs} runs, {jobs} side by side, {threads} kernel thread(s) each -> {}",
                out.display()
            );
            let report = eulerbush::identify::sweep(&spec, &|j, ev| match ev {
                SweepEvent::Started(label) => bars[j].set_prefix(label),
                SweepEvent::Progress(t, te) => bars[j].set_position((1000.0 * t / te) as u64),
                SweepEvent::Done(row) => {
                    bars[j].finish();
                    let line = match &row.status {
                        RowStatus::Failed(m) => format!("{} Hz: FAILED: {m}", row.freq),
                        st => format!(
                            "{} Hz: K = {:.4e} N/m, C = {:.4e} N s/m, loss angle {:.2} deg, r2 = {:.4}{}, {} cells, regions {}, {:.1} s",
                            row.freq,
                            row.k,
                            row.c,
                            row.loss_angle_deg(),
                            row.r2,
                            match st {
                                RowStatus::PoorFit => {
                                    " (POOR FIT: r2 < 0.9, K and C do not describe this force)"
                                }
                                RowStatus::Unsettled => {
                                    " (UNSETTLED: the last two periods' K or C differ; not yet periodic)"
                                }
                                RowStatus::RegionsChanged(_) => {
                                    " (REGIONS CHANGED: a duct broke or a pocket split; see kc.csv)"
                                }
                                _ => "",
                            },
                            row.cells,
                            row.regions,
                            row.wall_s
                        ),
                    };
                    let _ = mp.println(format!("{}: {line}", bars[j].prefix()));
                }
            })?;
            for b in &bars {
                b.finish_and_clear();
            }
            for (name, dir, rows) in &report.scenes {
                println!("{name}: {}", dir.join("kc.csv").display());
                for r in rows {
                    println!("  {:>8} Hz  K = {:.4e} N/m  C = {:.4e} N s/m  loss angle {:6.2} deg  r2 = {:.4}  {}", r.freq, r.k, r.c, r.loss_angle_deg(), r.r2, r.status.csv());
                }
            }
            for p in &report.pictures {
                println!("picture: {}", p.display());
            }
            let poor = report.count(|s| *s == RowStatus::PoorFit);
            if poor > 0 {
                println!("warning: {poor} fit(s) with r2 < 0.9 (status poor-fit in kc.csv)");
            }
            let unsettled = report.count(|s| *s == RowStatus::Unsettled);
            let split = report.count(|s| matches!(s, RowStatus::RegionsChanged(_)));
            if split > 0 {
                println!(
                    "warning: {split} run(s) ended with a material in a different number of connected regions (status regions-changed in kc.csv): a duct under about two cells wide breaks; refine the grid"
                );
            }
            if unsettled > 0 {
                println!(
                    "warning: {unsettled} run(s) not yet periodic (status unsettled in kc.csv): more --periods, or --set drive.skip_periods=N"
                );
            }
            let failed = report.failures();
            if failed > 0 {
                return Err(Error::Solver {
                    time: f64::NAN,
                    message: format!(
                        "{failed} of {njobs} sweep runs failed (status error in kc.csv); the others are written"
                    ),
                });
            }
        }
        Cmd::Bench {
            quick,
            json,
            thread_counts,
            cases,
            no_cases,
            no_poisson,
            no_fmu,
        } => {
            if thread_counts.is_empty() || thread_counts.contains(&0) {
                return Err(Error::Invalid(
                    "--thread-counts: expected a comma-separated list of counts of at least 1"
                        .into(),
                ));
            }
            let sel = eulerbush::bench::Selection {
                cases,
                no_cases,
                no_poisson,
                no_fmu,
            };
            let report = eulerbush::bench::run(quick, &thread_counts, &sel)?;
            if let Some(path) = json {
                if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
                    std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
                }
                let text = serde_json::to_string_pretty(&report)
                    .map_err(|e| Error::Invalid(format!("bench: cannot write JSON: {e}")))?;
                std::fs::write(&path, text).map_err(|e| Error::io(&path, e))?;
                println!("wrote {}", path.display());
            }
        }
        Cmd::Verify { quick, out, cases } => {
            eulerbush::verify::run_cli(quick, &out, &cases)?;
        }
        Cmd::Stress {
            quick,
            out,
            cases,
            jobs,
        } => {
            use eulerbush::stress;
            let mut all = stress::cases(quick);
            if !cases.is_empty() {
                for c in &cases {
                    if !all.iter().any(|k| &k.name == c) {
                        let names: Vec<_> = all.iter().map(|k| k.name.as_str()).collect();
                        return Err(Error::Invalid(format!(
                            "--cases: unknown case `{c}`; the cases are {}",
                            names.join(", ")
                        )));
                    }
                }
                all.retain(|k| cases.contains(&k.name));
            }
            let workers = match jobs {
                Some(0) => return Err(Error::Invalid("--jobs: expected at least 1".into())),
                Some(j) => j,
                None => std::thread::available_parallelism().map_or(1, |n| n.get()),
            };
            let rows = stress::run(&all, workers)?;
            for r in &rows {
                println!(
                    "{:<28} {:<6} {:>8.1} s  {}",
                    r.case, r.outcome, r.wall_s, r.detail
                );
            }
            stress::write_csv(&out, &rows)?;
            println!("wrote {}", out.join("stress.csv").display());
            if rows.iter().any(|r| r.panicked) {
                return Err(Error::Invalid(
                    "stress: a case panicked (a bug; see stress.csv)".into(),
                ));
            }
        }
        Cmd::Fmu {
            out,
            scene,
            lib,
            model_description,
        } => {
            let lib = match lib {
                Some(l) => l,
                None => eulerbush::fmi2::package::default_library().ok_or_else(|| {
                    Error::Invalid(
                        "eulerbush fmu: libeulerbush.so not found next to the executable; build it with `cargo build --release` or pass --lib PATH".into(),
                    )
                })?,
            };
            let path = eulerbush::fmi2::package::pack(&out, scene.as_deref(), &lib)?;
            if let Some(md) = model_description {
                let xml = match &scene {
                    Some(p) => {
                        let sc = Scene::load(&p.display().to_string(), &[])?;
                        let text = std::fs::read_to_string(p).map_err(|e| Error::io(p, e))?;
                        eulerbush::fmi2::model_description::xml(
                            &sc,
                            eulerbush::fmi2::instance::DEFAULT_SCENE_FILE,
                            &eulerbush::fmi2::guid_for(Some(&text)),
                        )
                    }
                    None => eulerbush::fmi2::model_description::default_xml(),
                };
                std::fs::write(&md, xml).map_err(|e| Error::io(&md, e))?;
            }
            println!("wrote {}", path.display());
        }
        Cmd::Presets => {
            for p in PRESETS {
                let sc = Scene::from_toml(p.name, p.toml, &[])?;
                println!("{:<18} {}", p.name, sc.description);
            }
        }
        Cmd::Show { name } => {
            let text = eulerbush::scene::preset_text(&name)
                .ok_or_else(|| Error::UnknownScene(name.clone()))?;
            print!("{text}");
        }
    }
    Ok(())
}

fn main() -> ExitCode {
    match real_main() {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
            if e.is_input_error() {
                ExitCode::from(2)
            } else {
                ExitCode::from(1)
            }
        }
    }
}
