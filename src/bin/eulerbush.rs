//! The `eulerbush` command line: run, sweep, verify, presets, show.

use clap::{Parser, Subcommand};
use eulerbush::output::{self, SweepRow};
use eulerbush::scene::{DEFAULT_SCENE, PRESETS};
use eulerbush::{Error, Scene, Simulation};
use indicatif::{ProgressBar, ProgressStyle};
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
    },
    /// Run a scene at several drive frequencies and fit K and C at each.
    Sweep {
        /// Preset name or path.
        scene: String,
        /// Frequencies in Hz, comma-separated (e.g. 200,300,400).
        #[arg(long, value_delimiter = ',', required = true)]
        freq: Vec<f64>,
        /// Override a key (repeatable).
        #[arg(long = "set", value_name = "KEY=VALUE")]
        sets: Vec<String>,
        /// Output directory.
        #[arg(long, default_value = "out")]
        out: PathBuf,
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

fn run_one(scene: &Scene, out: &std::path::Path, quiet: bool) -> Result<eulerbush::Outputs, Error> {
    let mut sim = Simulation::new(scene)?;
    let pb = progress_bar(quiet);
    let res = sim.run(&mut |t, te| {
        pb.set_position((1000.0 * t / te) as u64);
        pb.set_message(format!("{t:.4e} s"));
    });
    pb.finish_and_clear();
    let o = res?;
    output::ensure_dir(out)?;
    output::write_history(out, &o)?;
    output::write_summary(out, scene, &o)?;
    Ok(o)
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
        } => {
            let name = scene.unwrap_or_else(|| DEFAULT_SCENE.to_string());
            let sc = Scene::load(&name, &sets)?;
            let o = run_one(&sc, &out, quiet)?;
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
            scene,
            freq,
            sets,
            out,
        } => {
            let mut rows = vec![];
            for f in freq {
                if !(f.is_finite() && f > 0.0) {
                    return Err(Error::Invalid(format!(
                        "--freq: {f} is not a positive frequency in Hz"
                    )));
                }
                let mut s = sets.clone();
                s.push(format!("drive.frequency={f}"));
                let sc = Scene::load(&scene, &s)?;
                let dir = out.join(format!("f{f}"));
                let o = run_one(&sc, &dir, false)?;
                let fit = o.fit.ok_or_else(|| {
                    Error::Invalid(format!(
                        "{scene}: no K/C fit (needs a drive and >= 2 periods)"
                    ))
                })?;
                println!(
                    "{f} Hz: K = {:.6e} N/m, C = {:.6e} N s/m, r2 = {:.5}",
                    fit.k, fit.c, fit.r2
                );
                rows.push(SweepRow {
                    freq: f,
                    k: fit.k,
                    c: fit.c,
                    r2: fit.r2,
                    wall_s: o.wall_s,
                });
            }
            output::ensure_dir(&out)?;
            output::write_kc(&out, &rows)?;
            println!("wrote {}", out.join("kc.csv").display());
        }
        Cmd::Verify { quick, out, cases } => {
            eulerbush::verify::run_cli(quick, &out, &cases)?;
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
                        eulerbush::fmi2::model_description::xml(
                            &sc,
                            eulerbush::fmi2::instance::DEFAULT_SCENE_FILE,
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
