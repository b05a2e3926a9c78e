//! The rigid shaft (a circular cylinder along z) and the rigid housing: exact volume
//! fractions from the geometry, node kinds, imposed motion and the reaction force.

use crate::fields::{FIXED, FREE, SHAFT};
use crate::grid::Grid;
use crate::scene::shapes::disc_rect_fraction;

/// How the shaft moves.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub enum Motion {
    /// Displacement A e(t) sin(w t) along `dir`, e a C2 ramp from 0 to 1 over `ramp` seconds.
    Sine {
        /// Amplitude (m).
        amplitude: f64,
        /// Angular frequency (rad/s).
        omega: f64,
        /// Ramp duration (s); 0 for none.
        ramp: f64,
        /// Unit direction.
        dir: [f64; 2],
    },
    /// Driven from outside (an FMU input): a cubic per axis in tau = t - t0, valid over
    /// the current communication step, `x_k(t) = sum_i c[k][i] tau^i`.
    Polynomial {
        /// Start of the interval (s).
        t0: f64,
        /// Length of the interval (s), for speed bounds.
        len: f64,
        /// Coefficients per axis.
        c: [[f64; 4]; 2],
    },
}

/// Displacement, velocity and acceleration of the shaft at a time (x and y).
#[derive(Debug, Clone, Copy, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Kinematics {
    /// Displacement (m).
    pub x: [f64; 2],
    /// Velocity (m/s).
    pub v: [f64; 2],
    /// Acceleration (m/s^2).
    pub a: [f64; 2],
}

impl Motion {
    /// The step that resolves a sinusoidal drive with `steps_per_period` steps a period
    /// (infinity for other motions).
    pub fn resolving_step(&self, steps_per_period: u32) -> f64 {
        match *self {
            Motion::Sine { omega, .. } if omega > 0.0 => {
                2.0 * std::f64::consts::PI / omega / f64::from(steps_per_period.max(1))
            }
            _ => f64::INFINITY,
        }
    }

    /// Kinematics at time t.
    pub fn at(&self, t: f64) -> Kinematics {
        match *self {
            Motion::Sine {
                amplitude,
                omega,
                ramp,
                dir,
            } => {
                let (e, de, dde) = if ramp > 0.0 && t < ramp {
                    let s = (t / ramp).max(0.0);
                    (
                        s * s * s * (10.0 - 15.0 * s + 6.0 * s * s),
                        30.0 * s * s * (1.0 - s) * (1.0 - s) / ramp,
                        60.0 * s * (1.0 - s) * (1.0 - 2.0 * s) / (ramp * ramp),
                    )
                } else {
                    (1.0, 0.0, 0.0)
                };
                let (sn, cs) = (omega * t).sin_cos();
                let x = amplitude * e * sn;
                let v = amplitude * (de * sn + e * omega * cs);
                let a = amplitude * (dde * sn + 2.0 * de * omega * cs - e * omega * omega * sn);
                Kinematics {
                    x: [x * dir[0], x * dir[1]],
                    v: [v * dir[0], v * dir[1]],
                    a: [a * dir[0], a * dir[1]],
                }
            }
            Motion::Polynomial { t0, c, .. } => {
                let tau = t - t0;
                let mut k = Kinematics::default();
                for ax in 0..2 {
                    let q = c[ax];
                    k.x[ax] = q[0] + tau * (q[1] + tau * (q[2] + tau * q[3]));
                    k.v[ax] = q[1] + tau * (2.0 * q[2] + 3.0 * tau * q[3]);
                    k.a[ax] = 2.0 * q[2] + 6.0 * tau * q[3];
                }
                k
            }
        }
    }

    /// An upper bound of the speed over the motion (or over the current interval).
    pub fn max_speed(&self) -> f64 {
        match *self {
            // the quintic ramp adds at most 1.875 A / ramp to the plain sine's A w
            Motion::Sine {
                amplitude,
                omega,
                ramp,
                ..
            } => {
                let ramp_term = if ramp > 0.0 { 1.875 / ramp } else { 0.0 };
                amplitude * (omega + ramp_term)
            }
            Motion::Polynomial { len, c, .. } => {
                let mut s2 = 0.0;
                for q in c {
                    let b = q[1].abs() + 2.0 * q[2].abs() * len + 3.0 * q[3].abs() * len * len;
                    s2 += b * b;
                }
                f64::sqrt(s2)
            }
        }
    }
}

/// The shaft's geometry and drive.
#[derive(Debug, Clone, PartialEq)]
pub struct Shaft {
    /// Radius (m).
    pub radius: f64,
    /// Rest position of the centre (m).
    pub rest: [f64; 2],
    /// Unit drive direction (for the K, C fit of a sine drive).
    pub dir: [f64; 2],
    /// Motion law.
    pub motion: Motion,
    /// Density of the shaft material.
    pub density: f64,
}

impl Shaft {
    /// Centre at displacement `x`.
    pub fn centre(&self, x: [f64; 2]) -> [f64; 2] {
        [self.rest[0] + x[0], self.rest[1] + x[1]]
    }
}

/// Index range of cells along axis k that can intersect [lo, hi].
fn cell_range<const D: usize>(grid: &Grid<D>, k: usize, lo: f64, hi: f64) -> (usize, usize) {
    let a = ((lo - grid.min[k]) / grid.h[k]).floor().max(0.0) as usize;
    let b = (((hi - grid.min[k]) / grid.h[k]).ceil().max(0.0) as usize).min(grid.n[k]);
    (a.min(grid.n[k]), b)
}

/// Exact area fraction of a disc (centre, radius) in every cell, into `phi`, touching
/// only cells within `reach` of the centre (others are set to zero if they were not).
pub fn disc_fraction<const D: usize>(
    grid: &Grid<D>,
    centre: [f64; 2],
    radius: f64,
    reach: f64,
    phi: &mut [f64],
) {
    let (i0, i1) = cell_range(grid, 0, centre[0] - reach, centre[0] + reach);
    let (j0, j1) = cell_range(grid, 1, centre[1] - reach, centre[1] + reach);
    let nz = if D == 3 { grid.n[2] } else { 1 };
    for j in j0..j1 {
        for i in i0..i1 {
            let x0 = grid.min[0] + i as f64 * grid.h[0] - centre[0];
            let y0 = grid.min[1] + j as f64 * grid.h[1] - centre[1];
            let f = disc_rect_fraction(radius, x0, x0 + grid.h[0], y0, y0 + grid.h[1]);
            for kz in 0..nz {
                let c = i + grid.n[0] * (j + grid.n[1] * kz);
                phi[c] = f;
            }
        }
    }
}

/// Marks nodes inside the disc, or outside it by less than `snap`, as [`SHAFT`] (within
/// `reach` of the centre), clearing the previous shaft marks there back to the static kinds.
#[allow(clippy::too_many_arguments)]
pub fn mark_shaft_nodes<const D: usize>(
    grid: &Grid<D>,
    centre: [f64; 2],
    radius: f64,
    snap: f64,
    reach: f64,
    base: &[u8],
    kind: &mut [u8],
) {
    let i0 = ((centre[0] - reach - grid.min[0]) / grid.h[0])
        .floor()
        .max(0.0) as usize;
    let i1 = (((centre[0] + reach - grid.min[0]) / grid.h[0]).ceil() as usize + 1).min(grid.nn[0]);
    let j0 = ((centre[1] - reach - grid.min[1]) / grid.h[1])
        .floor()
        .max(0.0) as usize;
    let j1 = (((centre[1] + reach - grid.min[1]) / grid.h[1]).ceil() as usize + 1).min(grid.nn[1]);
    let nz = if D == 3 { grid.nn[2] } else { 1 };
    let r2 = (radius + snap).powi(2);
    for j in j0..j1 {
        for i in i0..i1 {
            let x = grid.min[0] + i as f64 * grid.h[0] - centre[0];
            let y = grid.min[1] + j as f64 * grid.h[1] - centre[1];
            let inside = x * x + y * y < r2;
            for kz in 0..nz {
                let a = i + grid.nn[0] * (j + grid.nn[1] * kz);
                kind[a] = if base[a] == FREE && inside {
                    SHAFT
                } else {
                    base[a]
                };
            }
        }
    }
}

/// Housing fraction (1 - disc fraction) and fixed nodes outside the bore, or inside it by
/// less than `snap`.
pub fn housing<const D: usize>(
    grid: &Grid<D>,
    centre: [f64; 2],
    radius: f64,
    snap: f64,
    phi: &mut [f64],
    base: &mut [u8],
) {
    let mut disc = vec![0.0; grid.ncells];
    disc_fraction(
        grid,
        centre,
        radius,
        radius + grid.h[0] + grid.h[1],
        &mut disc,
    );
    for (p, d) in phi.iter_mut().zip(&disc) {
        *p = 1.0 - d;
    }
    for a in 0..grid.nnodes {
        let x = grid.node_pos(grid.node_ijk(a));
        let r2 = (x[0] - centre[0]).powi(2) + (x[1] - centre[1]).powi(2);
        if r2 >= (radius - snap).powi(2) {
            base[a] = FIXED;
        }
    }
}

/// Pressure force on the shaft's nodes: sum over cells of p_c V grad N_a(centre) for the
/// nodes a marked [`SHAFT`], over cells within `reach` of the centre.
pub fn pressure_force<const D: usize>(
    grid: &Grid<D>,
    centre: [f64; 2],
    reach: f64,
    p: &[f64],
    kind: &[u8],
) -> [f64; D] {
    let (i0, i1) = cell_range(grid, 0, centre[0] - reach, centre[0] + reach);
    let (j0, j1) = cell_range(grid, 1, centre[1] - reach, centre[1] + reach);
    let nz = if D == 3 { grid.n[2] } else { 1 };
    let mut f = [0.0; D];
    for kz in 0..nz {
        for j in j0..j1 {
            for i in i0..i1 {
                let ijk: [usize; D] = std::array::from_fn(|k| [i, j, kz][k]);
                let c = grid.cell_index(ijk);
                let nodes = grid.cell_nodes(ijk);
                for a in 0..Grid::<D>::NODES {
                    if kind[nodes[a]] == SHAFT {
                        for k in 0..D {
                            f[k] += p[c] * grid.vol * grid.dn_c[a][k];
                        }
                    }
                }
            }
        }
    }
    f
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A cell wholly inside the disc has a shaft fraction of exactly 1, one clear of it
    /// exactly 0, and the housing's fraction is exactly 0 in the cells wholly inside its
    /// bore. (Dividing the area by h0 h1 left about 1e-16 in such cells, so that every
    /// cell of the shaft and of the bore looked cut: at bush-model1's 128 cells, 10573
    /// cut cells for the stable-step scan and the swept-area fluxes instead of about 700.)
    #[test]
    fn whole_cells_have_exact_fractions() {
        let grid = Grid::<2>::new([40, 36], [0.0031, 0.0029], [-0.062, -0.05], [false; 2]);
        let (centre, radius) = ([0.0013, -0.0021], 0.0337);
        let mut phi = vec![0.0; grid.ncells];
        disc_fraction(&grid, centre, radius, 1.0, &mut phi);
        let mut ho = vec![0.0; grid.ncells];
        let mut base = vec![FREE; grid.nnodes];
        housing(&grid, centre, radius, 0.0, &mut ho, &mut base);
        let (mut inside, mut outside, mut cut) = (0, 0, 0);
        for c in 0..grid.ncells {
            let ijk = grid.cell_ijk(c);
            let d: Vec<f64> = (0..4)
                .map(|o| {
                    let x = grid.node_pos([ijk[0] + (o & 1), ijk[1] + (o >> 1)]);
                    ((x[0] - centre[0]).powi(2) + (x[1] - centre[1]).powi(2)).sqrt()
                })
                .collect();
            if d.iter().all(|&r| r < radius * (1.0 - 1e-9)) {
                assert_eq!((phi[c], ho[c]), (1.0, 0.0), "cell {ijk:?} inside");
                inside += 1;
            } else if phi[c] > 0.0 && phi[c] < 1.0 {
                assert!((phi[c] + ho[c] - 1.0).abs() < 1e-14);
                cut += 1;
            } else {
                outside += 1;
            }
        }
        assert!(
            inside > 300 && cut > 50 && outside > 300,
            "{inside} {cut} {outside}"
        );
        // a cell clear of the circle
        assert_eq!((phi[0], ho[0]), (0.0, 1.0));
    }
}
