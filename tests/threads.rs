//! Results do not depend on the number of threads: work is chunked independently of the
//! pool (chunks of `par::CHUNK` cells) and reductions add chunk sums in order. The grids
//! here are large enough for several chunks.

use eulerbush::simulation::substep;
use eulerbush::{Scene, Sim};

type Out = (Vec<f64>, Vec<f64>, Vec<f64>, [f64; 2], Vec<Vec<f64>>);

fn run(scene: &str, cells: usize, threads: usize) -> Out {
    let sc = Scene::load(scene, &[format!("grid.cells={cells}")]).unwrap();
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap();
    pool.install(|| {
        let mut s = Sim::<2>::new(&sc).unwrap();
        for _ in 0..30 {
            let dt = substep(s.stable_dt(), 1.0);
            s.step_dt(dt).unwrap();
        }
        let b = s.fields.b.first().cloned().unwrap_or_default();
        (
            s.fields.v[0].clone(),
            s.fields.p.clone(),
            b,
            s.force(),
            s.fields.phi.clone(),
        )
    })
}

// 160^2 cells: above the size below which kernels stay on the calling thread, several chunks
const CELLS: usize = 160;
const _: () = assert!(CELLS * CELLS > eulerbush::par::PAR_MIN + 2 * eulerbush::par::CHUNK);

#[test]
fn one_and_three_threads_give_the_same_bits() {
    for scene in ["annulus-elastic", "annulus-fluid", "bush-model1"] {
        let a = run(scene, CELLS, 1);
        let b = run(scene, CELLS, 3);
        assert!(
            a.0 == b.0 && a.1 == b.1 && a.2 == b.2 && a.3 == b.3 && a.4 == b.4,
            "{scene}"
        );
        assert!(a.3[0] != 0.0);
    }
}
