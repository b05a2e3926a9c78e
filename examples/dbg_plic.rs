use eulerbush::geometry::plic::*;
fn main() {
    let mut worst: f64 = 0.0;
    let mut seed = 12345u64;
    let mut rnd = || { seed ^= seed << 13; seed ^= seed >> 7; seed ^= seed << 17; (seed % 1000000) as f64 / 1e6 };
    for _ in 0..200 {
        let m = [rnd() * 2.0 - 1.0, rnd() * 2.0 - 1.0];
        let f = rnd();
        let alpha = plane_constant(m, f);
        for k in 0..2 {
            for &(lo, nu) in &[(0.5, 0.5), (0.0, 0.5), (0.75, 0.25), (0.0, 0.25)] {
                let mut ms = m; ms[k] *= nu;
                let v = nu * volume_fraction(ms, alpha - m[k] * lo);
                let ns = 400; let mut cnt = 0;
                for i in 0..ns { for j in 0..ns {
                    let mut p = [(i as f64 + 0.5) / ns as f64, (j as f64 + 0.5) / ns as f64];
                    p[k] = lo + nu * p[k];
                    if m[0] * p[0] + m[1] * p[1] <= alpha { cnt += 1; }
                }}
                let vs = nu * cnt as f64 / (ns * ns) as f64;
                worst = worst.max((v - vs).abs());
            }
        }
    }
    println!("worst {worst:.2e}");
}
