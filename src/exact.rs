//! Exact solutions used by verification (REFERENCE.md sections 1 and 2), implemented
//! independently of the solver.

use num_complex::Complex64 as C64;
use std::f64::consts::PI;

const EULER_GAMMA: f64 = 0.577_215_664_901_532_9;

/// Static plane-strain stiffness per unit length of a bonded incompressible annulus,
/// K' = 4 pi G / (ln beta - (beta^2 - 1)/(beta^2 + 1)).
pub fn annulus_static_stiffness(g: f64, a: f64, b: f64) -> f64 {
    let beta = b / a;
    4.0 * PI * g / (beta.ln() - (beta * beta - 1.0) / (beta * beta + 1.0))
}

/// Bessel functions J0, J1, Y0, Y1 of a complex argument by their power series
/// (accurate for |z| up to about 15).
pub fn bessel01(z: C64) -> (C64, C64, C64, C64) {
    let q = z * z * 0.25;
    let half = z * 0.5;
    let mut j0 = C64::new(0.0, 0.0);
    let mut j1 = C64::new(0.0, 0.0);
    let mut y0s = C64::new(0.0, 0.0);
    let mut y1s = C64::new(0.0, 0.0);
    // term_m = (-q)^m / (m!)^2 ; term1_m = half * (-q)^m / (m! (m+1)!)
    let mut t0 = C64::new(1.0, 0.0);
    let mut t1 = half;
    let mut hm = 0.0; // harmonic number H_m
    for m in 0..200 {
        let mf = m as f64;
        if m > 0 {
            t0 = t0 * (-q) / (mf * mf);
            t1 = t1 * (-q) / (mf * (mf + 1.0));
            hm += 1.0 / mf;
        }
        j0 += t0;
        j1 += t1;
        if m > 0 {
            // Y0 series: sum_{m>=1} (-1)^{m+1} H_m q^m/(m!)^2 = -sum H_m t0
            y0s -= t0 * hm;
        }
        // psi(m+1) + psi(m+2) = -2 gamma + 2 H_m + 1/(m+1)
        let psi = -2.0 * EULER_GAMMA + 2.0 * hm + 1.0 / (mf + 1.0);
        y1s += t1 * psi;
        if m > 5
            && t0.norm() < 1e-18 * j0.norm().max(1e-300)
            && t1.norm() < 1e-18 * j1.norm().max(1e-300)
        {
            break;
        }
    }
    let ln = (z * 0.5).ln();
    let y0 = (ln + EULER_GAMMA) * j0 * (2.0 / PI) + y0s * (2.0 / PI);
    let y1 = ln * j1 * (2.0 / PI) - C64::new(2.0 / PI, 0.0) / z - y1s / PI;
    (j0, j1, y0, y1)
}

/// Solves a small dense complex system by Gaussian elimination with partial pivoting.
fn solve4(mut a: [[C64; 4]; 4], mut b: [C64; 4]) -> [C64; 4] {
    for col in 0..4 {
        let piv = (col..4)
            .max_by(|&i, &j| a[i][col].norm().total_cmp(&a[j][col].norm()))
            .unwrap_or(col);
        a.swap(col, piv);
        b.swap(col, piv);
        for r in col + 1..4 {
            let f = a[r][col] / a[col][col];
            for c in col..4 {
                let t = a[col][c];
                a[r][c] -= f * t;
            }
            let t = b[col];
            b[r] -= f * t;
        }
    }
    let mut x = [C64::new(0.0, 0.0); 4];
    for r in (0..4).rev() {
        let mut s = b[r];
        for c in r + 1..4 {
            s -= a[r][c] * x[c];
        }
        x[r] = s / a[r][r];
    }
    x
}

/// Dynamic stiffness per unit length Z = K + i w C of a bonded Kelvin-Voigt annulus
/// (G* = G + i w mu) with inertia, the rigid shaft (radius a) oscillating along x inside
/// a fixed housing (radius b). Returns (K, C) in N/m per m and N s/m per m.
/// By the power series while |k| b is below 15, by Hankel's asymptotic expansion, scaled
/// so that nothing overflows, where |k| a is 20 or more (a thin Stokes layer); NaN between.
pub fn annulus_dynamic(g: f64, mu: f64, rho: f64, freq: f64, a: f64, b: f64) -> (f64, f64) {
    let w = 2.0 * PI * freq;
    let gs = C64::new(g, w * mu);
    let k = (C64::new(rho * w * w, 0.0) / gs).sqrt();
    let kb = k.norm() * b;
    if k.norm() * a >= 20.0 {
        return annulus_dynamic_thin_layer(gs, k, rho, w, a, b);
    }
    if kb.is_nan() || kb > 15.0 {
        return (f64::NAN, f64::NAN);
    }
    let row = |r: f64| {
        let z = k * r;
        let (j0, j1, y0, y1) = bessel01(z);
        let dj1 = j0 - j1 / z;
        let dy1 = y0 - y1 / z;
        let f = [C64::new(r, 0.0), C64::new(1.0 / r, 0.0), j1, y1];
        let df = [
            C64::new(1.0, 0.0),
            C64::new(-1.0 / (r * r), 0.0),
            k * dj1,
            k * dy1,
        ];
        let ddj1 = -dj1 / z - (C64::new(1.0, 0.0) - C64::new(1.0, 0.0) / (z * z)) * j1;
        let ddy1 = -dy1 / z - (C64::new(1.0, 0.0) - C64::new(1.0, 0.0) / (z * z)) * y1;
        let ddf = [
            C64::new(0.0, 0.0),
            C64::new(2.0 / (r * r * r), 0.0),
            k * k * ddj1,
            k * k * ddy1,
        ];
        (f, df, ddf)
    };
    let (fa, dfa, ddfa) = row(a);
    let (fb, dfb, _) = row(b);
    let x = 1.0;
    let m = [fa, dfa, fb, dfb];
    let rhs = [
        C64::new(x * a, 0.0),
        C64::new(x, 0.0),
        C64::new(0.0, 0.0),
        C64::new(0.0, 0.0),
    ];
    let coef = solve4(m, rhs);
    let fpp: C64 = (0..4).map(|i| coef[i] * ddfa[i]).sum();
    let force = (gs * fpp - rho * w * w * (coef[0] * a - coef[1] / a)) * (PI * a);
    let z = -force / x;
    (z.re, z.im / w)
}

/// Hankel's asymptotic series of order `nu` (0 or 1): S(z) = sum_m (+-i)^m a_m / z^m, with
/// H^(1,2)_nu(z) = sqrt(2 / (pi z)) exp(+-i (z - nu pi/2 - pi/4)) S(z) (`sign` +1 for the
/// first kind, -1 for the second), summed until the terms stop decreasing or reach 1e-17.
fn hankel_series(nu: u32, z: C64, sign: f64) -> C64 {
    let mu = 4.0 * (nu * nu) as f64;
    let mut term = C64::new(1.0, 0.0);
    let mut sum = term;
    let unit = C64::new(0.0, sign);
    for m in 1..60 {
        let mf = m as f64;
        let next = term * (mu - (2.0 * mf - 1.0).powi(2)) / (8.0 * mf) * unit / z;
        if next.norm() >= term.norm() {
            break;
        }
        term = next;
        sum += term;
        if term.norm() < 1e-17 {
            break;
        }
    }
    sum
}

/// H^(kind)_nu(z) / H^(kind)_1(z0), from the asymptotic series, without forming either
/// (each alone overflows or underflows for a thin Stokes layer).
fn hankel_ratio(nu: u32, z: C64, z0: C64, sign: f64) -> C64 {
    let phase = C64::new(0.0, sign) * (z - z0 + (1.0 - nu as f64) * PI / 2.0);
    (z0 / z).sqrt() * phase.exp() * hankel_series(nu, z, sign) / hankel_series(1, z0, sign)
}

/// [`annulus_dynamic`] for a thin Stokes layer (|k| a >= 20): the basis
/// f = A r + B / r + C H1(k r) / H1(k b) + D H2(k r) / H2(k a), each Hankel function
/// normalised where it is largest on [a, b].
fn annulus_dynamic_thin_layer(gs: C64, k: C64, rho: f64, w: f64, a: f64, b: f64) -> (f64, f64) {
    let one = C64::new(1.0, 0.0);
    // value, first and second r-derivatives of H_1(k r) / H_1(k r0) of one kind
    let hankel = |r: f64, r0: f64, sign: f64| {
        let z = k * r;
        let h1 = hankel_ratio(1, z, k * r0, sign);
        let h0 = hankel_ratio(0, z, k * r0, sign);
        let d1 = h0 - h1 / z;
        let dd1 = -d1 / z - (one - one / (z * z)) * h1;
        (h1, k * d1, k * k * dd1)
    };
    let row = |r: f64| {
        let (c, dc, ddc) = hankel(r, b, 1.0);
        let (d, dd, ddd) = hankel(r, a, -1.0);
        let f = [C64::new(r, 0.0), C64::new(1.0 / r, 0.0), c, d];
        let df = [one, C64::new(-1.0 / (r * r), 0.0), dc, dd];
        let ddf = [
            C64::new(0.0, 0.0),
            C64::new(2.0 / (r * r * r), 0.0),
            ddc,
            ddd,
        ];
        (f, df, ddf)
    };
    let (fa, dfa, ddfa) = row(a);
    let (fb, dfb, _) = row(b);
    let rhs = [
        C64::new(a, 0.0),
        one,
        C64::new(0.0, 0.0),
        C64::new(0.0, 0.0),
    ];
    let coef = solve4([fa, dfa, fb, dfb], rhs);
    let fpp: C64 = (0..4).map(|i| coef[i] * ddfa[i]).sum();
    let force = (gs * fpp - rho * w * w * (coef[0] * a - coef[1] / a)) * (PI * a);
    let z = -force;
    (z.re, z.im / w)
}

/// The oscillating solid/fluid sandwich of REFERENCE.md section 2: complex amplitudes
/// U(y) of the periodic state u(y, t) = Im[U(y) e^{i w t}].
#[derive(Debug, Clone, Copy)]
pub struct Sandwich {
    /// Wall velocity amplitude.
    pub vw: f64,
    /// Angular frequency.
    pub w: f64,
    /// Solid shear modulus.
    pub g: f64,
    /// Solid viscosity.
    pub mus: f64,
    /// Fluid viscosity.
    pub muf: f64,
    /// Solid density.
    pub rhos: f64,
    /// Fluid density.
    pub rhof: f64,
    /// Solid half-thickness.
    pub ls: f64,
    /// Fluid layer thickness.
    pub lf: f64,
}

impl Sandwich {
    /// The reference parameters (Vw = 1, w = pi, G = 5, mus = 0, mu_f = 1, rho = 1, Ls = Lf = 0.5).
    pub fn reference() -> Self {
        Sandwich {
            vw: 1.0,
            w: PI,
            g: 5.0,
            mus: 0.0,
            muf: 1.0,
            rhos: 1.0,
            rhof: 1.0,
            ls: 0.5,
            lf: 0.5,
        }
    }

    fn constants(&self) -> (C64, C64, C64, C64, C64) {
        let i = C64::new(0.0, 1.0);
        let eta = C64::new(self.mus, 0.0) + C64::new(self.g, 0.0) / (i * self.w);
        let ks = (i * self.w * self.rhos / eta).sqrt();
        let kf = (i * self.w * self.rhof / self.muf).sqrt();
        let denom = (ks * self.ls).sinh() * (kf * self.lf).cosh()
            + eta * ks * (ks * self.ls).cosh() * (kf * self.lf).sinh() / (self.muf * kf);
        let c = C64::new(self.vw, 0.0) / denom;
        let d = eta * ks * (ks * self.ls).cosh() * c / (self.muf * kf);
        (eta, ks, kf, c, d)
    }

    /// Complex velocity amplitude U(y) and its derivative U'(y).
    pub fn amplitude(&self, y: f64) -> (C64, C64) {
        let (_, ks, kf, c, d) = self.constants();
        if y <= self.ls {
            (c * (ks * y).sinh(), c * ks * (ks * y).cosh())
        } else {
            let z = y - self.ls;
            let a = c * (ks * self.ls).sinh();
            (
                a * (kf * z).cosh() + d * (kf * z).sinh(),
                a * kf * (kf * z).sinh() + d * kf * (kf * z).cosh(),
            )
        }
    }

    /// Velocity u(y, t).
    pub fn velocity(&self, y: f64, t: f64) -> f64 {
        let (u, _) = self.amplitude(y);
        (u * C64::new(0.0, self.w * t).exp()).im
    }

    /// Shear strain d xi / dy (xi the displacement, u = d xi/dt) at (y, t), from the solid
    /// branch of the solution (extended smoothly past the interface).
    pub fn shear_strain(&self, y: f64, t: f64) -> f64 {
        let (_, ks, _, c, _) = self.constants();
        let du = c * ks * (ks * y).cosh();
        (du * C64::new(0.0, self.w * t).exp() / C64::new(0.0, self.w)).im
    }
}

/// Inviscid limit of the fluid annulus (Stokes layer thin against the gap): potential
/// flow, whose force is the added mass rho pi a^2 (b^2 + a^2) / (b^2 - a^2) per unit
/// length: K = -w^2 times it, C = 0 (N/m per m).
pub fn annulus_potential(rho: f64, freq: f64, a: f64, b: f64) -> (f64, f64) {
    let w = 2.0 * PI * freq;
    let m = rho * PI * a * a * (b * b + a * a) / (b * b - a * a);
    (-w * w * m, 0.0)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bessel_values() {
        let (j0, j1, y0, y1) = bessel01(C64::new(1.0, 0.0));
        assert!((j0.re - 0.765_197_686_557_966_6).abs() < 1e-14);
        assert!((j1.re - 0.440_050_585_744_933_5).abs() < 1e-14);
        assert!((y0.re - 0.088_256_964_215_676_96).abs() < 1e-13);
        assert!((y1.re + 0.781_212_821_300_288_7).abs() < 1e-13);
        // Wronskian J1 Y0 - J0 Y1 = 2 / (pi z), also for complex arguments
        for z in [C64::new(7.5, 0.0), C64::new(2.0, 2.0), C64::new(0.3, -1.1)] {
            let (j0, j1, y0, y1) = bessel01(z);
            let w = j1 * y0 - j0 * y1;
            let want = C64::new(2.0 / PI, 0.0) / z;
            assert!(
                (w - want).norm() < 1e-10 * want.norm(),
                "{z}: {w} vs {want}"
            );
        }
    }

    /// The thin-layer branch (Hankel asymptotics): REFERENCE.md's figures for the paper's
    /// fluid (|k| b about 330), the potential-flow added mass as mu -> 0, and a layer
    /// damping that scales as sqrt(mu) there (the Stokes layer's shear stress).
    #[test]
    fn annulus_thin_stokes_layer() {
        for (f, kr, cr) in [
            (200.0, -3.2026e5, 8.2275),
            (300.0, -7.1637e5, 10.051),
            (400.0, -1.26908e6, 11.587),
        ] {
            let (k, c) = annulus_dynamic(0.0, 7.7e-3, 500.0, f, 0.01, 0.03);
            assert!((k / kr - 1.0).abs() < 1e-4, "{f}: {k}");
            assert!((c / cr - 1.0).abs() < 1e-4, "{f}: {c}");
        }
        let (kp, _) = annulus_potential(500.0, 300.0, 0.01, 0.03);
        let (k1, c1) = annulus_dynamic(0.0, 1e-10, 500.0, 300.0, 0.01, 0.03);
        let (_, c4) = annulus_dynamic(0.0, 4e-10, 500.0, 300.0, 0.01, 0.03);
        assert!((k1 / kp - 1.0).abs() < 1e-3, "{k1} vs {kp}");
        assert!((c4 / c1 - 2.0).abs() < 1e-3, "{c1} {c4}");
    }

    /// The REFERENCE.md table (a = 10 mm, b = 30 mm).
    #[test]
    fn annulus_reference_table() {
        let (k, _) = annulus_dynamic(1e8, 0.0, 1000.0, 200.0, 0.01, 0.03);
        assert!((k / 4.2070e9 - 1.0).abs() < 1e-4, "{k}");
        let (k, c) = annulus_dynamic(0.0, 100.0, 1000.0, 10.0, 0.01, 0.03);
        assert!((k / -3.1526e3 - 1.0).abs() < 1e-4, "{k}");
        assert!((c / 4.2083e3 - 1.0).abs() < 1e-4, "{c}");
        let ks = annulus_static_stiffness(1.0, 0.01, 0.03);
        assert!((ks / 42.08 - 1.0).abs() < 1e-3);
        // low-frequency limit of the dynamic solution is the static formula
        let (k, _) = annulus_dynamic(1e8, 0.0, 1000.0, 1.0, 0.01, 0.03);
        assert!((k / (1e8 * ks) - 1.0).abs() < 1e-6);
    }

    #[test]
    fn sandwich_reference_values() {
        let s = Sandwich::reference();
        let (u, _) = s.amplitude(0.5);
        assert!((u.norm() - 0.6795).abs() < 5e-4);
        let ref_t2 = [
            0.0, 0.0923, 0.1827, 0.2695, 0.3511, 0.4257, 0.2947, 0.1836, 0.0956, 0.0335, 0.0,
        ];
        let ref_t28 = [
            0.0, -0.0072, -0.0142, -0.0209, -0.0273, -0.0331, 0.1355, 0.2825, 0.4074, 0.5095,
            0.5878,
        ];
        for i in 0..=10 {
            let y = i as f64 * 0.1;
            assert!((s.velocity(y, 2.0) - ref_t2[i]).abs() < 6e-4, "y={y}");
            assert!((s.velocity(y, 2.8) - ref_t28[i]).abs() < 6e-4, "y={y}");
        }
    }
}
