//! Benchmark: ns per cell per step of the whole step and of each phase, on 1 and 2
//! threads, for annulus-elastic and annulus-fluid at a few resolutions.
//!
//!     cargo run --release --example bench_step [STEPS] [REPEATS]
//!
//! Each configuration runs STEPS steps after 20 warm-up steps, REPEATS times; the best
//! run and the spread (worst/best - 1) are printed, with the speed-up of 2 threads over 1
//! measured in the same run.

use eulerbush::simulation::substep;
use eulerbush::{Scene, Sim};
use std::time::Instant;

fn run(scene: &str, cells: usize, steps: usize) -> (f64, [f64; 4], f64) {
    let sc = Scene::load(scene, &[format!("grid.cells={cells}")]).unwrap();
    let mut s = Sim::<2>::new(&sc).unwrap();
    for _ in 0..20 {
        let dt = substep(s.stable_dt(), 1.0);
        s.step_dt(dt).unwrap();
    }
    let p0 = s.stats.phases;
    let i0 = s.stats.poisson_iterations;
    let t0 = Instant::now();
    for _ in 0..steps {
        let dt = substep(s.stable_dt(), 1.0);
        s.step_dt(dt).unwrap();
    }
    let wall = t0.elapsed().as_secs_f64();
    let n = (steps * s.grid.ncells) as f64;
    let p = s.stats.phases;
    let phases = [
        (p.momentum - p0.momentum) * 1e9 / n,
        (p.projection - p0.projection) * 1e9 / n,
        (p.advection - p0.advection + p.b_source - p0.b_source) * 1e9 / n,
        (p.shaft - p0.shaft) * 1e9 / n,
    ];
    let its = (s.stats.poisson_iterations - i0) as f64 / steps as f64;
    (wall * 1e9 / n, phases, its)
}

fn main() {
    let steps: usize = std::env::args()
        .nth(1)
        .and_then(|a| a.parse().ok())
        .unwrap_or(200);
    let reps: usize = std::env::args()
        .nth(2)
        .and_then(|a| a.parse().ok())
        .unwrap_or(3);
    println!("scene            cells threads  best ns/cell/step  spread   momentum projection transport shaft  V-cycles/step");
    for (scene, cells) in [
        ("annulus-elastic", 64),
        ("annulus-elastic", 128),
        ("annulus-elastic", 256),
        ("annulus-fluid", 128),
    ] {
        let mut best1 = 0.0;
        for threads in [1, 2] {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap();
            let mut res = vec![];
            for _ in 0..reps {
                res.push(pool.install(|| run(scene, cells, steps)));
            }
            res.sort_by(|a, b| a.0.partial_cmp(&b.0).unwrap());
            let (best, ph, its) = res[0];
            let worst = res.last().unwrap().0;
            if threads == 1 {
                best1 = best;
            }
            println!(
                "{scene:<16} {cells:>5} {threads:>7}  {best:>17.1}  {:>5.1}%   {:>8.1} {:>10.1} {:>9.1} {:>5.1}  {its:>5.2}{}",
                100.0 * (worst / best - 1.0),
                ph[0],
                ph[1],
                ph[2],
                ph[3],
                if threads == 2 { format!("   speed-up {:.2}x", best1 / best) } else { String::new() }
            );
        }
    }
}
