//! A time step allocates nothing once the simulation has run its first steps: every
//! scratch array is sized when the simulation is built or on first use, and kept. A
//! counting allocator wraps the system's and counts every allocation and reallocation of
//! any thread while `COUNTING` is set. The file is its own harness (`harness = false` in
//! Cargo.toml): libtest's threads would allocate meanwhile. The thread pools live through
//! the whole test: a pool's exited threads leave garbage that rayon's deques free (and
//! may allocate for) at some later point, outside this code's control.

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};

use eulerbush::fmi2::instance::{Instance, Status};
use eulerbush::simulation::substep;
use eulerbush::{Scene, Sim};

struct Counting;

static COUNTING: AtomicBool = AtomicBool::new(false);
static CALLS: AtomicUsize = AtomicUsize::new(0);

fn note() {
    if COUNTING.load(Ordering::Relaxed) {
        CALLS.fetch_add(1, Ordering::Relaxed);
    }
}

// SAFETY: every call is forwarded to the system allocator unchanged
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        note();
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        note();
        unsafe { System.alloc_zeroed(layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        note();
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

/// Allocations (and reallocations) of any thread during `f`.
fn calls_during(f: impl FnOnce()) -> usize {
    CALLS.store(0, Ordering::SeqCst);
    COUNTING.store(true, Ordering::SeqCst);
    f();
    COUNTING.store(false, Ordering::SeqCst);
    CALLS.load(Ordering::SeqCst)
}

/// Allocations in `counted` steps of the scene after `warm` steps, on `pool`.
fn step_calls<const D: usize>(
    sc: &Scene,
    pool: &rayon::ThreadPool,
    warm: usize,
    counted: usize,
) -> usize {
    pool.install(|| {
        let mut s = Sim::<D>::new(sc).unwrap();
        let go = |s: &mut Sim<D>| {
            let dt = substep(s.stable_dt(), 1.0);
            s.step_dt(dt).unwrap();
        };
        for _ in 0..warm {
            go(&mut s);
        }
        let n = calls_during(|| {
            for _ in 0..counted {
                go(&mut s);
            }
        });
        // the steps did something
        assert!(s.force()[0] != 0.0);
        n
    })
}

fn scene_calls(scene: &str, sets: &[&str], pool: &rayon::ThreadPool) -> usize {
    let sets: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
    let sc = Scene::load(scene, &sets).unwrap();
    match sc.dimension {
        3 => step_calls::<3>(&sc, pool, 5, 5),
        // past step 64, where the state's finiteness is checked
        _ => step_calls::<2>(&sc, pool, 20, 50),
    }
}

/// Allocations in `calls` fmi2DoStep calls of `h` (a 1 mm, 200 Hz sine of the shaft) of
/// the default scene at `cells` cells on `threads` threads, after the first call.
fn fmu_calls(cells: i32, threads: i32, h: f64, calls: usize) -> usize {
    let mut i = Instance::new("alloc", None, false).unwrap();
    assert_eq!(i.set_integer(&[0, 2], &[cells, threads]), Status::Ok);
    assert_eq!(i.enter_initialization(), Status::Ok);
    assert_eq!(i.exit_initialization(), Status::Ok);
    let mut t = 0.0;
    let step = |i: &mut Instance, t: &mut f64| {
        let x = 1e-3 * (2.0 * std::f64::consts::PI * 200.0 * *t).sin();
        assert_eq!(i.set_real(&[0], &[x]), Status::Ok);
        assert_eq!(i.do_step(*t, h), Status::Ok);
        *t += h;
    };
    step(&mut i, &mut t);
    let n = calls_during(|| {
        for _ in 0..calls {
            step(&mut i, &mut t);
        }
    });
    // the shaft moved
    assert!(i.dy.force[0] != 0.0);
    n
}

/// Communication steps counted: more than two blocks of rayon's job queue.
const FMU_STEPS: usize = 140;

/// Communication steps counted on two threads.
const FMU_STEPS_2: usize = 20;

// the two-thread FMU's grid runs the parallel kernels
const _: () = assert!(128 * 128 >= eulerbush::par::PAR_MIN);

fn main() {
    // the detector sees an allocation
    assert!(calls_during(|| drop(std::hint::black_box(vec![1u8; 64]))) >= 1);
    let cases: &[(&str, &[&str], usize)] = &[
        // the default 2D path: consistent projection, PLIC, B, the energy budget
        ("bush-model1", &["grid.cells=32"], 1),
        (
            "bush-model1",
            &["grid.cells=32", "solver.projection=\"compact\""],
            1,
        ),
        // parallel kernels (above par::PAR_MIN cells) on two threads: both projections,
        // the reference map, a 3D slab
        ("bush-model1", &["grid.cells=160"], 2),
        (
            "bush-model1",
            &["grid.cells=160", "solver.projection=\"compact\""],
            2,
        ),
        (
            "annulus-elastic",
            &["grid.cells=160", "solver.strain=\"reference-map\""],
            2,
        ),
        (
            "annulus-elastic",
            &["dimension=3", "grid.cells=96", "grid.cells_z=2"],
            2,
        ),
        (
            "annulus-elastic",
            &[
                "dimension=3",
                "grid.cells=96",
                "grid.cells_z=2",
                "solver.projection=\"consistent\"",
            ],
            2,
        ),
        // implicit viscosity (Uzawa passes, viscous CG)
        ("annulus-fluid", &["grid.cells=24"], 1),
        // the reference map
        (
            "annulus-elastic",
            &["grid.cells=32", "solver.strain=\"reference-map\""],
            1,
        ),
        // the rubber ring with its fluid pocket
        ("rubber-pocket", &["grid.cells=32"], 1),
        // a 3D slab, both projections
        ("annulus-elastic", &["dimension=3", "grid.cells=16"], 1),
        (
            "annulus-elastic",
            &[
                "dimension=3",
                "grid.cells=16",
                "solver.projection=\"consistent\"",
            ],
            1,
        ),
    ];
    let pools: Vec<rayon::ThreadPool> = (1..=2)
        .map(|t| {
            rayon::ThreadPoolBuilder::new()
                .num_threads(t)
                .build()
                .unwrap()
        })
        .collect();
    let mut failed = vec![];
    for (scene, sets, threads) in cases {
        let n = scene_calls(scene, sets, &pools[threads - 1]);
        if n != 0 {
            failed.push(format!(
                "{scene} {sets:?} on {threads} threads: {n} allocations"
            ));
        }
    }
    // the FMU's communication steps after the first, which allocates the rollback copy;
    // the shaft rests through the first (its input is 0 at t = 0), so the steps counted are
    // the first that project anything: nothing is left to allocate on first use. Each call
    // hands its steps to the instance's pool from the importer's thread, which queues one
    // job in rayon's injector; crossbeam's queue allocates a block of 63 slots when it
    // fills one (about 1.5 KB), and nothing else may allocate.
    let mut fmu = |what: &str, cells: i32, threads: i32, h: f64, calls: usize| {
        let n = fmu_calls(cells, threads, h, calls);
        let blocks = calls.div_ceil(63);
        if n > blocks {
            failed.push(format!(
                "fmi2DoStep{what}: {n} allocations in {calls} communication steps, more than the {blocks} of rayon's job queue"
            ));
        }
        (n, blocks)
    };
    let (n, queue_blocks) = fmu("", 24, 1, 1e-4, FMU_STEPS);
    // the same on two threads, on a grid large enough for the parallel kernels (128^2 =
    // par::PAR_MIN cells; shorter calls: each takes a few core steps)
    let (n2, _) = fmu(" on 2 threads", 128, 2, 1e-5, FMU_STEPS_2);
    assert!(failed.is_empty(), "{}", failed.join("\n"));
    println!(
        "steps_allocate_nothing_after_the_first: {} scenes, no allocation; {FMU_STEPS} fmi2DoStep calls, {n} (rayon's job queue: at most {queue_blocks}); {FMU_STEPS_2} on 2 threads, {n2}",
        cases.len()
    );
}
