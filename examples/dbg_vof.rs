use eulerbush::verify::vof::*;
fn cen(f: &[f64], n: usize) -> (f64, f64, f64) {
    let h = 1.0 / n as f64; let (mut s, mut x, mut y) = (0.0, 0.0, 0.0);
    for j in 0..n { for i in 0..n { let v = f[i + n * j]; s += v; x += v * (i as f64 + 0.5) * h; y += v * (j as f64 + 0.5) * h; } }
    (s * h * h, x / s, y / s)
}
fn main() {
    let n = 64;
    for (u, t, cfl) in [([0.0, 0.5], 0.5, 0.25), ([0.5, 0.0], 0.5, 0.25), ([0.0, 0.5], 0.5, 0.1), ([0.5,0.0], 0.5, 0.1)] {
        let r = run(Body::Disc([0.35, 0.35], 0.15), Flow::Translation(u), n, t, cfl);
        let (a0, x0, y0) = cen(&r.f0, n); let (a1, x1, y1) = cen(&r.f1, n);
        println!("u {u:?} t {t} cfl {cfl}: area {a0:.6} -> {a1:.6}; centroid moved ({:.6}, {:.6}) expected ({}, {})", x1 - x0, y1 - y0, u[0] * t, u[1] * t);
    }
}
