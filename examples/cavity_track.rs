//! Writes the cavity disc's centroid track as CSV (t,x,y): `cavity_track CELLS T_END`.
fn main() {
    let a: Vec<String> = std::env::args().collect();
    let n: usize = a.get(1).and_then(|s| s.parse().ok()).unwrap_or(64);
    let t: f64 = a.get(2).and_then(|s| s.parse().ok()).unwrap_or(12.0);
    let r = eulerbush::verify::cavity_disc_run(n, t).expect("cavity run");
    println!("t,x,y");
    for p in r.track.iter().step_by(20) {
        println!("{},{},{}", p[0], p[1], p[2]);
    }
    eprintln!(
        "area {:?}, steps {}, wall {:.1} s",
        r.area, r.steps, r.wall_s
    );
}
