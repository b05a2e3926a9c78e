//! A picture of the state at one instant, in plain dimension-free arrays: what VTK files
//! and flow plots are drawn from. The solver state is copied out, never referenced, so a
//! frame outlives the step it was taken after.

use crate::error::Result;
use crate::fields::Fields;
use crate::grid::Grid;
use crate::material::{neo_hookean_dev, Law, Material};
use crate::simulation::Sim;
use crate::step::momentum;

/// The fields of one instant on the point lattice of the mesh (2D scenes have one layer
/// of cells and `n[2] = 0`), x fastest.
#[derive(Debug, Clone)]
pub struct Frame {
    /// Dimension of the simulation (2 or 3).
    pub dim: usize,
    /// Cells per axis (`n[2] = 0` in 2D).
    pub n: [usize; 3],
    /// Spacing per axis (m; `h[2]` is the slab thickness per cell, 1 in 2D).
    pub h: [f64; 3],
    /// Lower corner (m).
    pub min: [f64; 3],
    /// Time (s).
    pub time: f64,
    /// Steps taken.
    pub step: u64,
    /// Shaft displacement (m, x and y).
    pub shaft_x: [f64; 2],
    /// Shaft velocity (m/s).
    pub shaft_v: [f64; 2],
    /// Force of the bush on the shaft (N), at the start of the last step.
    pub force: [f64; 2],
    /// Volume fraction of each material present, by name (the rigid bodies `shaft` and
    /// `housing` under those names), one value per cell.
    pub fractions: Vec<(String, Vec<f64>)>,
    /// Velocity (m/s) at the points: (n0 + 1)(n1 + 1)(n2 + 1) points, x fastest; periodic
    /// axes repeat their first layer as the last. Central differences keep it at the half
    /// step: v(time - dt/2) of the last step.
    pub velocity: [Vec<f64>; 3],
    /// The reference map's displacement u = x - xi (m) at the same points, where the scene
    /// carries a map (`solver.strain = "reference-map"`).
    pub map_displacement: Option<[Vec<f64>; 3]>,
    /// Cell pressure (Pa).
    pub pressure: Vec<f64>,
    /// Cell mean of the first elastic material's B, (xx, yy, zz, xy, yz, xz); the
    /// identity in cells without that material (its stored B is stale there).
    pub b: Option<(String, Vec<[f64; 6]>)>,
    /// Von Mises stress of the mixture's deviatoric Cauchy stress (Pa): sum over the
    /// deformable materials of fraction x (G dev B or 2 mu D), with the out-of-plane
    /// components of plane strain included.
    pub von_mises: Vec<f64>,
}

impl Frame {
    /// Number of cells.
    pub fn ncells(&self) -> usize {
        self.n[0] * self.n[1] * self.n[2].max(1)
    }

    /// Points per axis.
    pub fn np(&self) -> [usize; 3] {
        [self.n[0] + 1, self.n[1] + 1, self.n[2] + 1]
    }

    /// Fraction array of a material by name.
    pub fn fraction(&self, name: &str) -> Option<&[f64]> {
        self.fractions
            .iter()
            .find(|(n, _)| n == name)
            .map(|(_, v)| v.as_slice())
    }

    /// Velocity at a point (x, y) of the first layer (2D picture), bilinear in the points.
    /// None outside the mesh.
    pub fn velocity_at(&self, p: [f64; 2]) -> Option<[f64; 2]> {
        let np = self.np();
        let fx = (p[0] - self.min[0]) / self.h[0];
        let fy = (p[1] - self.min[1]) / self.h[1];
        if !(fx >= 0.0 && fy >= 0.0 && fx <= self.n[0] as f64 && fy <= self.n[1] as f64) {
            return None;
        }
        let i = (fx.floor() as usize).min(self.n[0] - 1);
        let j = (fy.floor() as usize).min(self.n[1] - 1);
        let (s, t) = (fx - i as f64, fy - j as f64);
        let at = |a: usize, b: usize, k: usize| self.velocity[k][a + np[0] * b];
        let v = |k| {
            (1.0 - s) * (1.0 - t) * at(i, j, k)
                + s * (1.0 - t) * at(i + 1, j, k)
                + (1.0 - s) * t * at(i, j + 1, k)
                + s * t * at(i + 1, j + 1, k)
        };
        Some([v(0), v(1)])
    }

    /// Number of face-connected regions of the cells where material `name` fills more
    /// than half the cell (periodic axes wrap). A sealed pocket is one region, two chambers
    /// joined by a duct one; a duct that has broken (a thin channel of fluid a VOF method
    /// does not keep once it is under about two cells wide) makes more. 0 if the material
    /// is absent.
    pub fn regions(&self, name: &str) -> usize {
        let Some(f) = self.fraction(name) else {
            return 0;
        };
        let n = [self.n[0], self.n[1], self.n[2].max(1)];
        let inside: Vec<bool> = f.iter().map(|&v| v > 0.5).collect();
        let mut label = vec![false; inside.len()];
        let mut count = 0;
        let mut stack = vec![];
        for start in 0..inside.len() {
            if !inside[start] || label[start] {
                continue;
            }
            count += 1;
            label[start] = true;
            stack.push(start);
            while let Some(c) = stack.pop() {
                let ijk = [c % n[0], (c / n[0]) % n[1], c / (n[0] * n[1])];
                for k in 0..3 {
                    if n[k] == 1 {
                        continue;
                    }
                    // periodic only along z (the slab); x and y end at walls
                    let wrap = k == 2;
                    for d in [-1isize, 1] {
                        let mut m = ijk;
                        let i = ijk[k] as isize + d;
                        if i < 0 || i >= n[k] as isize {
                            if !wrap {
                                continue;
                            }
                            m[k] = i.rem_euclid(n[k] as isize) as usize;
                        } else {
                            m[k] = i as usize;
                        }
                        let q = m[0] + n[0] * (m[1] + n[1] * m[2]);
                        if inside[q] && !label[q] {
                            label[q] = true;
                            stack.push(q);
                        }
                    }
                }
            }
        }
        count
    }

    /// The cell of the first layer holding (x, y), if inside.
    pub fn cell_at(&self, p: [f64; 2]) -> Option<usize> {
        let fx = (p[0] - self.min[0]) / self.h[0];
        let fy = (p[1] - self.min[1]) / self.h[1];
        if !(fx >= 0.0 && fy >= 0.0 && fx < self.n[0] as f64 && fy < self.n[1] as f64) {
            return None;
        }
        Some(fx as usize + self.n[0] * fy as usize)
    }
}

/// Decides which steps are pictured, and receives the pictures.
pub trait Observer {
    /// Whether a frame is wanted of the state at `time` after `step` steps (step 0 is the
    /// initial state).
    fn wants(&mut self, time: f64, step: u64) -> bool;
    /// Receives a frame; an error stops the run.
    fn observe(&mut self, frame: Frame) -> Result<()>;
}

impl<const D: usize> Sim<D> {
    /// Copies the state into a [`Frame`].
    pub fn frame(&self) -> Frame {
        frame_of(
            &self.grid,
            &self.mats,
            &self.fields,
            self.time,
            self.stats.steps,
            (self.kin.x, self.kin.v, self.force()),
        )
    }
}

fn frame_of<const D: usize>(
    g: &Grid<D>,
    mats: &[Material],
    f: &Fields<D>,
    time: f64,
    step: u64,
    (x, v, force): ([f64; 2], [f64; 2], [f64; 2]),
) -> Frame {
    let n = std::array::from_fn(|k| if k < D { g.n[k] } else { 0 });
    let h = std::array::from_fn(|k| if k < D { g.h[k] } else { 1.0 });
    let min = std::array::from_fn(|k| if k < D { g.min[k] } else { 0.0 });
    let np: [usize; 3] = std::array::from_fn(|k| if k < D { g.n[k] + 1 } else { 1 });
    let npts = np.iter().product();
    let mut velocity: [Vec<f64>; 3] = std::array::from_fn(|_| vec![0.0; npts]);
    let mut map_displacement: Option<[Vec<f64>; 3]> = f
        .map_u
        .as_ref()
        .map(|_| std::array::from_fn(|_| vec![0.0; npts]));
    for p in 0..npts {
        let ijk3 = [p % np[0], (p / np[0]) % np[1], p / (np[0] * np[1])];
        let ijk: [usize; D] = std::array::from_fn(|k| ijk3[k]);
        // node_index wraps periodic axes, so the last layer repeats the first
        let a = g.node_index(ijk);
        for k in 0..D {
            velocity[k][p] = f.v[k][a];
        }
        if let (Some(md), Some(u)) = (map_displacement.as_mut(), f.map_u.as_ref()) {
            for k in 0..D {
                md[k][p] = u[k][a];
            }
        }
    }
    let nc = g.ncells;
    let ndef = mats.len();
    let mut fractions = vec![];
    if let Some(s) = &f.phi_shaft {
        fractions.push(("shaft".to_string(), s.clone()));
    }
    if let Some(s) = &f.phi_housing {
        fractions.push(("housing".to_string(), s.clone()));
    }
    let mut def: Vec<Vec<f64>> = vec![vec![0.0; nc]; ndef];
    for c in 0..nc {
        let fr = momentum::fractions(f, ndef, c);
        for m in 0..ndef {
            def[m][c] = fr.def[m];
        }
    }
    for (m, d) in mats.iter().zip(&def) {
        fractions.push((m.name.clone(), d.clone()));
    }
    let elastic: Vec<usize> = (0..ndef).filter(|&m| mats[m].is_elastic()).collect();
    let ns = Grid::<D>::SYM;
    let ng = Grid::<D>::GPS;
    let to6 = |s: &[f64]| -> [f64; 6] {
        if D == 2 {
            [s[0], s[1], 1.0, s[2], 0.0, 0.0]
        } else {
            [s[0], s[1], s[2], s[3], s[4], s[5]]
        }
    };
    let bmean = |e: usize, c: usize| -> Vec<f64> {
        let mut m = vec![0.0; ns];
        for gp in 0..ng {
            let off = (c * ng + gp) * ns;
            for (q, mq) in m.iter_mut().enumerate() {
                *mq += f.b[e][off + q] / ng as f64;
            }
        }
        m
    };
    let b = elastic.first().map(|&m| {
        let vals = (0..nc)
            .map(|c| {
                if def[m][c] > 0.0 {
                    to6(&bmean(0, c))
                } else {
                    [1.0, 1.0, 1.0, 0.0, 0.0, 0.0]
                }
            })
            .collect();
        (mats[m].name.clone(), vals)
    });
    let mut von_mises = vec![0.0; nc];
    let mut eidx = 0;
    let elastic_slot: Vec<Option<usize>> = mats
        .iter()
        .map(|m| {
            if m.is_elastic() {
                eidx += 1;
                Some(eidx - 1)
            } else {
                None
            }
        })
        .collect();
    for c in 0..nc {
        let ijk = g.cell_ijk(c);
        let nodes = g.cell_nodes(ijk);
        // velocity gradient at the centre
        let mut grad = [[0.0; 3]; 3];
        for (a, &node) in nodes.iter().enumerate().take(Grid::<D>::NODES) {
            for i in 0..D {
                for j in 0..D {
                    grad[i][j] += f.v[i][node] * g.dn_c[a][j];
                }
            }
        }
        let mut s = [0.0; 6];
        for m in 0..ndef {
            let phi = def[m][c];
            if phi <= 0.0 {
                continue;
            }
            let mu = match mats[m].law {
                Law::NeoHookean { mu, .. } | Law::Newtonian { mu } => mu,
                Law::Rigid => 0.0,
            };
            if let (Law::NeoHookean { g: gm, .. }, Some(e)) = (mats[m].law, elastic_slot[m]) {
                let bm = bmean(e, c);
                let mut dev = vec![0.0; ns];
                neo_hookean_dev::<D>(gm, &bm, &mut dev);
                let d6 = to6(&dev);
                // the zz entry of plane strain: minus the in-plane deviatoric trace
                let zz = if D == 2 { -(d6[0] + d6[1]) } else { d6[2] };
                let full = [d6[0], d6[1], zz, d6[3], d6[4], d6[5]];
                for q in 0..6 {
                    s[q] += phi * full[q];
                }
            }
            if mu > 0.0 {
                let d = |i: usize, j: usize| 0.5 * (grad[i][j] + grad[j][i]);
                let tr = (d(0, 0) + d(1, 1) + d(2, 2)) / 3.0;
                let dv = [
                    d(0, 0) - tr,
                    d(1, 1) - tr,
                    d(2, 2) - tr,
                    d(0, 1),
                    d(1, 2),
                    d(0, 2),
                ];
                for q in 0..6 {
                    s[q] += phi * 2.0 * mu * dv[q];
                }
            }
        }
        let j2 = 0.5 * (s[0] * s[0] + s[1] * s[1] + s[2] * s[2])
            + s[3] * s[3]
            + s[4] * s[4]
            + s[5] * s[5];
        von_mises[c] = (3.0 * j2).sqrt();
    }
    Frame {
        dim: D,
        n,
        h,
        min,
        time,
        step,
        shaft_x: x,
        shaft_v: v,
        force,
        fractions,
        velocity,
        map_displacement,
        pressure: f.p.clone(),
        b,
        von_mises,
    }
}

/// Keeps frames at given times: the first state at or after each (the solver's step does
/// not land on them exactly; the frame's own time says where it is).
#[derive(Debug, Clone)]
pub struct AtTimes {
    times: Vec<f64>,
    next: usize,
    /// The frames taken so far, in time order.
    pub frames: Vec<Frame>,
}

impl AtTimes {
    /// Frames at these times (sorted here).
    pub fn new(mut times: Vec<f64>) -> Self {
        times.sort_by(f64::total_cmp);
        AtTimes {
            times,
            next: 0,
            frames: vec![],
        }
    }

    /// Frames at the phases 0, 90, 180 and 270 degrees of the last whole drive period
    /// ending at `t_end` (period `1 / freq`).
    pub fn last_period_quarters(t_end: f64, freq: f64) -> Self {
        let p = 1.0 / freq;
        Self::new((0..4).map(|k| t_end - p + 0.25 * p * k as f64).collect())
    }
}

impl Observer for AtTimes {
    fn wants(&mut self, time: f64, _step: u64) -> bool {
        self.next < self.times.len() && time >= self.times[self.next] * (1.0 - 1e-12)
    }

    fn observe(&mut self, frame: Frame) -> Result<()> {
        // one step may pass several targets; it stands for each
        while self.next < self.times.len() && frame.time >= self.times[self.next] * (1.0 - 1e-12) {
            self.next += 1;
            self.frames.push(frame.clone());
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Scene;

    /// A cell of the annulus that holds only deformable material (r = 20 mm on the x axis).
    fn pure_cell(fr: &Frame, name: &str) -> usize {
        let c = fr.cell_at([0.0201, 0.0001]).unwrap();
        assert!((fr.fraction(name).unwrap()[c] - 1.0).abs() < 1e-12);
        c
    }

    #[test]
    fn von_mises_of_simple_shear_in_rubber_and_in_fluid() {
        // rubber: B = [[1 + g^2, g], [g, 1]] (simple shear g, plane strain), whose
        // G dev B has von Mises G g sqrt(3 + g^2)
        let sc = Scene::load("annulus-elastic", &["grid.cells=24".into()]).unwrap();
        let mut sim = Sim::<2>::new(&sc).unwrap();
        let gam = 0.3;
        sim.set_b(0, |_| vec![1.0 + gam * gam, 1.0, gam]);
        let fr = sim.frame();
        let c = pure_cell(&fr, "rubber");
        let exact = 1e8 * gam * (3.0 + gam * gam).sqrt();
        assert!(
            (fr.von_mises[c] - exact).abs() < 1e-9 * exact,
            "{}",
            fr.von_mises[c]
        );
        let b = &fr.b.as_ref().unwrap().1[c];
        assert_eq!(*b, [1.0 + gam * gam, 1.0, 1.0, gam, 0.0, 0.0]);
        // inside the shaft: no rubber, B reported as the identity
        let cs = fr.cell_at([0.0001, 0.0001]).unwrap();
        assert!((fr.fraction("shaft").unwrap()[cs] - 1.0).abs() < 1e-12);
        assert_eq!(fr.b.as_ref().unwrap().1[cs], [1.0, 1.0, 1.0, 0.0, 0.0, 0.0]);

        // fluid: v = (s y, 0), D_xy = s / 2, deviatoric stress 2 mu D: von Mises sqrt(3) mu s
        let sc = Scene::load("annulus-fluid", &["grid.cells=24".into()]).unwrap();
        let mut sim = Sim::<2>::new(&sc).unwrap();
        let s = 40.0;
        sim.set_velocity(|x| [s * x[1], 0.0]);
        let fr = sim.frame();
        let c = pure_cell(&fr, "fluid");
        let exact = 3f64.sqrt() * 100.0 * s;
        assert!(
            (fr.von_mises[c] - exact).abs() < 1e-9 * exact,
            "{}",
            fr.von_mises[c]
        );
        // the velocity lattice interpolates a linear field exactly where all four
        // points are free
        let p = [0.0203, 0.0011];
        let v = fr.velocity_at(p).unwrap();
        assert!(
            (v[0] - s * p[1]).abs() < 1e-12 && v[1].abs() < 1e-15,
            "{v:?}"
        );
        assert!(fr.velocity_at([1.0, 0.0]).is_none());
    }

    #[test]
    fn regions_count_a_duct_that_joins_two_chambers_once() {
        // bush-model1: both chambers, connectors and track are one region; without the
        // track and connectors (the first two regions alone) the chambers are two
        let sc = Scene::load("bush-model1", &["grid.cells=64".into()]).unwrap();
        let sim = Sim::<2>::new(&sc).unwrap();
        let fr = sim.frame();
        assert_eq!(fr.regions("fluid"), 1);
        assert_eq!(fr.regions("rubber"), 1);
        assert_eq!(fr.regions("steel"), 0);
        let mut sealed = sc.clone();
        sealed.regions.truncate(2);
        let sim = Sim::<2>::new(&sealed).unwrap();
        assert_eq!(sim.frame().regions("fluid"), 2);
    }

    #[test]
    fn a_z_periodic_slab_repeats_its_first_point_layer() {
        let sc = Scene::load(
            "annulus-fluid",
            &["grid.cells=16".into(), "dimension=3".into()],
        )
        .unwrap();
        let mut sim = Sim::<3>::new(&sc).unwrap();
        sim.set_velocity(|x| [x[1], -x[0], 0.0]);
        let fr = sim.frame();
        let np = fr.np();
        assert_eq!(fr.n[2], 2);
        let layer = np[0] * np[1];
        assert_eq!(fr.velocity[0].len(), layer * np[2]);
        assert_eq!(
            fr.velocity[0][..layer],
            fr.velocity[0][layer * (np[2] - 1)..]
        );
        assert_eq!(fr.ncells(), 16 * 16 * 2);
        assert_eq!(fr.pressure.len(), fr.ncells());
    }
}
