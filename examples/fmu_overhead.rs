//! Benchmark: the cost of fmi2DoStep against the core's own stepping.
//!
//! Runs annulus-elastic (32 cells) for 2 ms three ways, each repeated: the core stepping
//! alone (`Sim::step_dt` in equal sub-steps), and the FMU instance's `do_step` with
//! communication steps of 10 us (about 4 core steps each) and 2.5 us (about one). Prints the
//! best wall time, the spread, and the overhead against the core measured in the same run.
//!
//!     cargo run --release --example fmu_overhead [REPEATS]

use eulerbush::fmi2::instance::{Instance, Status};
use eulerbush::simulation::substep;
use eulerbush::{Scene, Sim};
use std::time::Instant;

const T_END: f64 = 2e-3;
const CELLS: i32 = 32;

fn input(t: f64) -> f64 {
    1e-4 * (2.0 * std::f64::consts::PI * 200.0 * t).sin()
}

fn core() -> (f64, u64) {
    let sc = Scene::load(
        "annulus-elastic",
        &[format!("grid.cells={CELLS}"), "drive.ramp_periods=0".into()],
    )
    .unwrap();
    let mut s = Sim::<2>::new(&sc).unwrap();
    let t0 = Instant::now();
    while s.time < T_END - 1e-15 {
        let dt = substep(s.stable_dt(), T_END - s.time);
        s.step_dt(dt).unwrap();
    }
    (t0.elapsed().as_secs_f64(), s.stats.steps)
}

fn fmu(h: f64) -> (f64, u64) {
    let mut i = Instance::new("bench", None, false).unwrap();
    i.set_integer(&[0], &[CELLS]);
    i.enter_initialization();
    i.exit_initialization();
    let n = (T_END / h).round() as usize;
    let mut steps = 0u64;
    let t0 = Instant::now();
    for k in 0..n {
        let t = k as f64 * h;
        i.set_real(&[0], &[input(t)]);
        assert_eq!(i.do_step(t, h), Status::Ok);
        steps += i.dy.substeps as u64;
    }
    (t0.elapsed().as_secs_f64(), steps)
}

fn stats(v: &[f64]) -> (f64, f64) {
    let best = v.iter().cloned().fold(f64::INFINITY, f64::min);
    let worst = v.iter().cloned().fold(0.0, f64::max);
    (best, (worst - best) / best)
}

fn main() {
    let reps: usize = std::env::args()
        .nth(1)
        .and_then(|a| a.parse().ok())
        .unwrap_or(5);
    let mut c = vec![];
    let mut f10 = vec![];
    let mut f25 = vec![];
    let (mut sc, mut s10, mut s25) = (0, 0, 0);
    // the FMU instance runs on its own 1-thread pool: run the core alone on one too
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .unwrap();
    for _ in 0..reps {
        let (w, n) = pool.install(core);
        c.push(w);
        sc = n;
        let (w, n) = fmu(1e-5);
        f10.push(w);
        s10 = n;
        let (w, n) = fmu(2.5e-6);
        f25.push(w);
        s25 = n;
    }
    let (bc, spc) = stats(&c);
    let (b10, sp10) = stats(&f10);
    let (b25, sp25) = stats(&f25);
    let cells = 1024.0;
    println!("annulus-elastic, {CELLS} cells, {T_END} s, best of {reps} (spread = worst/best - 1)");
    println!(
        "core alone         {bc:.3} s  spread {:.0}%  {sc} steps  {:.0} ns/cell/step",
        100.0 * spc,
        bc * 1e9 / (sc as f64 * cells)
    );
    for (name, b, sp, n) in [
        ("DoStep h = 10 us ", b10, sp10, s10),
        ("DoStep h = 2.5 us", b25, sp25, s25),
    ] {
        println!(
            "{name}  {b:.3} s  spread {:.0}%  {n} steps  {:.0} ns/cell/step  overhead per core step {:+.1}%",
            100.0 * sp,
            b * 1e9 / (n as f64 * cells),
            100.0 * ((b / n as f64) / (bc / sc as f64) - 1.0)
        );
    }
}
