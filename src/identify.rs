//! Least-squares identification of F = -(K x + C v) (paper Eq. 15, with the force the bush
//! exerts on the shaft, so that K > 0), time-weighted over the samples given.

use serde::Serialize;

/// Running sums of a time-weighted least-squares fit of y = K x + C v, y = -F.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct FitSums {
    w: f64,
    xx: f64,
    xv: f64,
    vv: f64,
    xy: f64,
    vy: f64,
    y: f64,
    yy: f64,
}

/// Result of a fit.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Fit {
    /// Stiffness (N/m).
    pub k: f64,
    /// Damping (N s/m).
    pub c: f64,
    /// Coefficient of determination of the fit.
    pub r2: f64,
}

impl FitSums {
    /// Adds a sample (displacement, velocity, force on the shaft) with weight w (its time span).
    pub fn add(&mut self, x: f64, v: f64, f: f64, w: f64) {
        let y = -f;
        self.w += w;
        self.xx += w * x * x;
        self.xv += w * x * v;
        self.vv += w * v * v;
        self.xy += w * x * y;
        self.vy += w * v * y;
        self.y += w * y;
        self.yy += w * y * y;
    }

    /// Solves the normal equations; None if there is no data or the design is singular.
    pub fn solve(&self) -> Option<Fit> {
        let det = self.xx * self.vv - self.xv * self.xv;
        if self.w <= 0.0 || det.abs() <= 1e-300 || !det.is_finite() {
            return None;
        }
        let k = (self.xy * self.vv - self.vy * self.xv) / det;
        let c = (self.vy * self.xx - self.xy * self.xv) / det;
        // residual sum of squares: sum (y - Kx - Cv)^2
        let ss_res = self.yy - 2.0 * (k * self.xy + c * self.vy)
            + k * k * self.xx
            + 2.0 * k * c * self.xv
            + c * c * self.vv;
        let mean = self.y / self.w;
        let ss_tot = self.yy - self.w * mean * mean;
        let r2 = if ss_tot > 0.0 {
            1.0 - ss_res.max(0.0) / ss_tot
        } else {
            0.0
        };
        Some(Fit { k, c, r2 })
    }
}

/// Fits samples given as slices.
pub fn fit(x: &[f64], v: &[f64], f: &[f64], w: &[f64]) -> Option<Fit> {
    let mut s = FitSums::default();
    for i in 0..x.len() {
        s.add(x[i], v[i], f[i], w[i]);
    }
    s.solve()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn recovers_k_and_c_from_an_ellipse() {
        let (k, c, om) = (3.0e6, 250.0, 2.0 * std::f64::consts::PI * 300.0);
        let n = 1000;
        let dt = 1.0 / 300.0 / n as f64;
        let mut s = FitSums::default();
        for i in 0..n {
            let t = i as f64 * dt;
            let x = 1e-3 * (om * t).sin();
            let v = 1e-3 * om * (om * t).cos();
            s.add(x, v, -(k * x + c * v), dt);
        }
        let f = s.solve().unwrap();
        assert!((f.k - k).abs() < 1e-6 * k);
        assert!((f.c - c).abs() < 1e-6 * c);
        assert!((f.r2 - 1.0).abs() < 1e-9);
    }
}
