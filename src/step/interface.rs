//! Per-material transport: PLIC reconstruction and geometric, direction-split
//! volume fluxes for the deformable materials, and the left Cauchy-Green tensor B of an
//! elastic material carried by that material's own volume flux.
//!
//! # Volume
//!
//! Each deformable material m has a volume fraction `alpha_m` (share of the cell volume).
//! One sweep per axis, the order alternating every step (x, y[, z] then z, y, x). In a sweep
//! along k every face gets, from its donor cell (upwind), the volume that crosses it in
//! the step, as a fraction `nu = |u| dt / h_k` of the cell, split between the materials:
//!
//! - the rigid part of the swept slab is known exactly from the rigid geometry (shaft disc
//!   and housing bore at the start of the step) and carries no deformable material;
//! - with one deformable material it takes the rest; with two, material 0 takes the part
//!   of the slab below its PLIC plane (normal from the 3^D stencil of `alpha_0`: centred
//!   columns in 2D, Youngs in 3D; plane constant from `alpha_0` in closed form,
//!   [`crate::geometry::plic`]) and material 1 the remainder, each bounded by what the
//!   donor holds.
//!
//! The update of a sweep is Weymouth and Yue's (2010): the flux difference plus the
//! dilatation term `c_m (nu_+ - nu_-)`, with `c_m = [alpha_m > 1/2]` frozen over the step,
//! which keeps the intermediate fractions bounded. After the last sweep the dilatation
//! terms' sum `c_m dt div_h(u)` is taken off again, so that what remains is the flux
//! difference alone: every material's volume is conserved to round-off whatever the
//! discrete divergence of the velocity (the projection is not exactly divergence-free).
//!
//! # Rigid bodies and the fill rule
//!
//! The shaft keeps its exact geometric fraction. The volume it sweeps into a cell must
//! leave through the cell's faces; the velocity field does most of that (the shaft's nodes
//! move with it), and what the fluxes do not match, together with the divergence the
//! Poisson residual leaves in the fluxes, is a mismatch `e = sum_m alpha_m - (1 -
//! phi_rigid)` at the new shaft position. [`reconcile`] can first move it between face
//! neighbours (a conservative diffusion of `e` carrying the sender's composition,
//! `solver.reconcile_passes`, none by default: the diffusion spreads the shaft's mismatch
//! into cells that hold fluid), and then rescales each cell's materials in proportion to
//! fill it. That rescale is not conservative and is counted (`defect`, and `moved` for its
//! absolute sum). In the bush presets it acts in the cells the rigid bodies cut, which
//! hold rubber only, so the fluid keeps its volume to the Poisson residual; a fluid that
//! reaches those cells loses or gains volume there.
//!
//! # B
//!
//! `Q = alpha B` (per Gauss-point sub-field and component) moves with the elastic
//! material's own face fluxes: `Q_f = F_m B_f`. `B_f` is the donor's B (first-order upwind,
//! the paper's scheme) or, with [`Scheme::Tvd`], a second-order time-centred value
//! `B_d + (1 - nu)/2 psi (B_a - B_d)` with van Leer's limiter psi(r) of one ratio per
//! sub-field, r = (B_d - B_u) : (B_a - B_d) / |B_a - B_d|^2, so that `B_f` is a convex
//! combination of two symmetric positive definite tensors; with [`Scheme::Quickest`],
//! Leonard's unlimited third-order face value (see there). A donor whose upstream cell
//! holds none of the material (the shaft behind a cut cell) takes the first-order value.
//! A cell and face without the material carries no B: no B comes out of the shaft, the
//! housing or the fluid. Where a second-order update would leave B not positive definite,
//! the cell takes the first-order update, and where that would not either it keeps its B
//! (both counted). det B = 1 is restored afterwards by the caller, not kept by the
//! transport (mixing SPD tensors raises det B).

use crate::geometry::plic;
use crate::grid::Grid;
use crate::par::{Split, CHUNK};
use crate::scene::schema::Scheme;
use crate::scene::shapes::disc_rect_area;
use rayon::prelude::*;

/// Fractions below this count as no material.
pub const EMPTY: f64 = 1e-12;

/// The rigid bodies' cross-section, for the rigid part of swept slabs.
#[derive(Debug, Clone, Copy, Default)]
pub struct RigidShapes {
    /// Shaft disc (centre, radius) at the start of the step.
    pub shaft: Option<([f64; 2], f64)>,
    /// Housing bore (centre, radius): the housing is everything outside it.
    pub housing: Option<([f64; 2], f64)>,
}

impl RigidShapes {
    /// Rigid area (m^2) in the rectangle [x0, x1] x [y0, y1].
    pub fn area(&self, x0: f64, x1: f64, y0: f64, y1: f64) -> f64 {
        let mut a = 0.0;
        if let Some((c, r)) = self.shaft {
            a += disc_rect_area(r, x0 - c[0], x1 - c[0], y0 - c[1], y1 - c[1]);
        }
        if let Some((c, r)) = self.housing {
            let rect = (x1 - x0) * (y1 - y0);
            a += rect - disc_rect_area(r, x0 - c[0], x1 - c[0], y0 - c[1], y1 - c[1]);
        }
        a
    }
}

/// An elastic material's B and the deformable material it belongs to.
pub struct Carried<'a> {
    /// Index of the deformable material (into the fractions).
    pub material: usize,
    /// B, `[cell][gauss point][component]`.
    pub b: &'a mut [f64],
}

/// Counters of one transport.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct TransportReport {
    /// Cells whose second-order B update was replaced by the first-order one.
    pub b_fallbacks: u64,
    /// Cell sweeps in which no update kept B positive definite, so B was left as it was
    /// (none expected below the Courant limit; counted so that nothing is silent).
    pub b_kept: u64,
    /// Largest face Courant number of the step (the split update is bounded up to 1/2).
    pub max_courant: f64,
    /// Cells where a fraction had to be clipped at zero (volume counted in the defect).
    pub clipped: u64,
    /// Volume (as cell fractions, summed) added by clipping negative fractions.
    pub clip_volume: f64,
    /// Gauss points whose B was left with det B not positive (or not finite) where
    /// [`Transport::normalise`] scales B to det 1: left as they are, for the caller.
    pub det_failed: u64,
}

/// Scratch space of the transport (sized once).
#[derive(Debug, Clone, Default)]
pub struct InterfaceWork {
    /// Face Courant numbers per axis: `u dt / h_k` on the + face of each cell.
    pub cour: Vec<Vec<f64>>,
    cind: Vec<Vec<f64>>,
    /// Spare buffers per carried B (one in 2D, two in 3D): the sweeps write B through them
    /// and back to the state.
    spare: [Vec<Vec<f64>>; 2],
    /// The same per deformable material's fraction.
    aspare: [Vec<Vec<f64>>; 2],
    /// Face fluxes of the sweeps: every cell's in 2D ([`SweepCx::two_passes`]), each
    /// task's of three layers in 3D ([`SweepCx::layer_walk`]).
    faces: Vec<f64>,
    /// Fractions of the one deformable material when it is not stored (the free volume).
    pub vol: Vec<f64>,
    /// Whether a normalising transport's last sweep keeps, in `traces`, each cell's
    /// tr B - D summed over its Gauss points, of every carried B (one per cell, B after
    /// B), as [`crate::step::energy::elastic_keeping_traces`] keeps them: for the energy
    /// budget, which then need not read B again.
    pub keep_traces: bool,
    /// Those traces (see `keep_traces`); what they were where the last transport kept none.
    pub traces: Vec<f64>,
}

impl InterfaceWork {
    /// Bytes allocated.
    pub fn bytes(&self) -> usize {
        let s = |v: &Vec<Vec<f64>>| v.iter().map(|x| x.len()).sum::<usize>();
        8 * (s(&self.cour)
            + s(&self.cind)
            + self.spare.iter().map(s).sum::<usize>()
            + self.aspare.iter().map(s).sum::<usize>()
            + self.faces.len()
            + self.vol.len()
            + self.traces.len())
    }
}

/// Face Courant numbers from the nodal velocity: the mean normal velocity of the face's
/// nodes (the flux the Q1 divergence of the cell sees) times dt / h_k.
pub fn face_courant<const D: usize>(
    grid: &Grid<D>,
    v: &[Vec<f64>; D],
    dt: f64,
    cour: &mut Vec<Vec<f64>>,
) {
    cour.resize(D, vec![]);
    let half = (Grid::<D>::NODES / 2) as f64;
    for k in 0..D {
        cour[k].resize(grid.ncells, 0.0);
        let s = dt / (grid.h[k] * half);
        let vk = &v[k];
        crate::par::for_each_chunk(&mut cour[k], |ci, out| {
            let c0 = ci * CHUNK;
            let mut ijk = grid.cell_ijk(c0);
            for o in out.iter_mut() {
                let nodes = grid.cell_nodes(ijk);
                let mut u = 0.0;
                for a in 0..Grid::<D>::NODES {
                    if a >> k & 1 == 1 {
                        u += vk[nodes[a]];
                    }
                }
                *o = u * s;
                grid.next_cell(&mut ijk);
            }
        });
    }
}

/// The value of the cell field `f` at offset `o` from cell `ijk`: wrapped along a periodic
/// axis, clamped at a wall (so a stencil sees zero gradient across the wall).
#[inline]
fn at_offset<const D: usize>(grid: &Grid<D>, f: &[f64], ijk: [usize; D], o: [isize; D]) -> f64 {
    let q: [usize; D] = std::array::from_fn(|k| {
        let i = ijk[k] as isize + o[k];
        let n = grid.n[k] as isize;
        if grid.periodic[k] {
            i.rem_euclid(n) as usize
        } else {
            i.clamp(0, n - 1) as usize
        }
    });
    f[grid.cell_index(q)]
}

/// Youngs normal of the fraction field `f` at cell `ijk`, in the cell's unit coordinates
/// (`m_k = -df/dx_k h_k`, pointing out of the material); indices beyond a wall are clamped.
#[inline]
fn youngs<const D: usize>(grid: &Grid<D>, f: &[f64], ijk: [usize; D]) -> [f64; D] {
    let mut m = [0.0; D];
    let npts = 3usize.pow(D as u32);
    for p in 0..npts {
        let mut o = [0isize; D];
        let mut r = p;
        for oo in o.iter_mut() {
            *oo = (r % 3) as isize - 1;
            r /= 3;
        }
        let val = at_offset(grid, f, ijk, o);
        for k in 0..D {
            if o[k] == 0 {
                continue;
            }
            let mut w = o[k] as f64;
            for j in 0..D {
                if j != k && o[j] == 0 {
                    w *= 2.0;
                }
            }
            // -grad f: the normal points from more material to less
            m[k] -= w * val;
        }
    }
    m
}

/// Interface normal of cell `ijk` (unit-cell coordinates, pointing out of the material).
/// In 3D the Youngs normal; in 2D the centred-columns normal (heights summed over the
/// 3 x 3 block along the axis the Youngs normal is closer to), which is second-order
/// accurate for smooth interfaces where Youngs is first order.
#[inline]
fn normal<const D: usize>(grid: &Grid<D>, f: &[f64], ijk: [usize; D]) -> [f64; D] {
    let my = youngs(grid, f, ijk);
    if D != 2 {
        return my;
    }
    let val = |di: isize, dj: isize| {
        let mut o = [0isize; D];
        o[0] = di;
        o[1] = dj;
        at_offset(grid, f, ijk, o)
    };
    // heights along axis `a` (the column direction), slope along the other axis `b`
    let a = if my[1].abs() >= my[0].abs() { 1 } else { 0 };
    let b = 1 - a;
    let sum = |ob: isize| {
        (-1..=1)
            .map(|oa| {
                let mut o = [0isize; 2];
                o[a] = oa;
                o[b] = ob;
                val(o[0], o[1])
            })
            .sum::<f64>()
    };
    let slope = 0.5 * (sum(1) - sum(-1));
    let mut m = [0.0; D];
    m[a] = if my[a] >= 0.0 { 1.0 } else { -1.0 };
    m[b] = -slope;
    m
}

/// Part of the slab `xi_k in [lo, lo + nu]` of a unit cell below the plane `m . xi <= alpha`,
/// as a fraction of the cell.
#[inline]
fn slab<const D: usize>(m: [f64; D], alpha: f64, k: usize, lo: f64, nu: f64) -> f64 {
    let mut ms = m;
    ms[k] *= nu;
    nu * plic::volume_fraction(ms, alpha - m[k] * lo)
}

/// The second-order B flux of a face, `qf = sf (B_d + (1 - nu)/2 psi (B_a - B_d))` per
/// Gauss-point sub-field, with van Leer's limiter of one ratio per tensor: the upstream
/// difference projected on the downstream one (off-diagonal components weigh twice, as
/// in B : B). A function of its own so that the compiler sees the output apart from the
/// inputs.
#[inline]
fn limited_flux<const D: usize>(
    qf: &mut [f64],
    bd: &[f64],
    ba: &[f64],
    bu: &[f64],
    sf: f64,
    nu: f64,
) {
    let ns = Grid::<D>::SYM;
    for g in 0..Grid::<D>::GPS {
        let o = g * ns;
        let (mut num, mut den) = (0.0, 0.0);
        for j in o..o + ns {
            let wgt = if j - o < D { 1.0 } else { 2.0 };
            let dda = ba[j] - bd[j];
            num += wgt * (bd[j] - bu[j]) * dda;
            den += wgt * dda * dda;
        }
        let psi = if den > 1e-30 {
            van_leer(num / den)
        } else {
            0.0
        };
        let w = 0.5 * (1.0 - nu) * psi;
        for j in o..o + ns {
            qf[j] = sf * (bd[j] + w * (ba[j] - bd[j]));
        }
    }
}

/// A cell whose deformable part is this much one material is away from its interfaces
/// (the quickest scheme's third-order stencil needs three such cells).
const FULL: f64 = 1.0 - 1e-9;

/// About this many cells make one group of lines of a sweep ([`Transport::sweep`]).
const GROUP_CELLS: usize = 2048;

/// The fewest cells of a layer in a group of lines across the fastest axis (a run of
/// consecutive cells in memory).
const MIN_RUN: usize = 8;

/// The third-order B flux of a face, `qf = sf B_f` with Leonard's QUICKEST face value
/// `B_f = (B_d + B_a)/2 - nu/2 (B_a - B_d) - (1 - nu^2)/6 (B_a - 2 B_d + B_u)` per
/// component (unlimited).
#[inline]
fn quickest_flux(qf: &mut [f64], bd: &[f64], ba: &[f64], bu: &[f64], sf: f64, nu: f64) {
    let c3 = (1.0 - nu * nu) / 6.0;
    for j in 0..qf.len() {
        let (d, a, u) = (bd[j], ba[j], bu[j]);
        qf[j] = sf * (0.5 * (d + a) - 0.5 * nu * (a - d) - c3 * (a - 2.0 * d + u));
    }
}

/// `out = s x` (a first-order B flux).
#[inline]
fn scaled(out: &mut [f64], x: &[f64], s: f64) {
    for (o, v) in out.iter_mut().zip(x) {
        *o = s * v;
    }
}

/// A cell's new `B = (keep B_own + Q_in - Q_out) / alpha_new` (`inv = 1 / alpha_new`;
/// no inflow at a wall).
#[inline]
fn flux_update(b: &mut [f64], own: &[f64], qin: Option<&[f64]>, qout: &[f64], keep: f64, inv: f64) {
    match qin {
        Some(qin) => {
            for j in 0..b.len() {
                b[j] = (keep * own[j] + qin[j] - qout[j]) * inv;
            }
        }
        None => {
            for j in 0..b.len() {
                b[j] = (keep * own[j] + 0.0 - qout[j]) * inv;
            }
        }
    }
}

/// van Leer's limiter.
#[inline]
fn van_leer(r: f64) -> f64 {
    if r <= 0.0 {
        0.0
    } else {
        2.0 * r / (1.0 + r)
    }
}

/// The determinant of a symmetric tensor (components as in [`crate::material`]) that is
/// positive definite (as [`crate::material::det`] takes it), None where it is not.
#[inline]
fn spd_det<const D: usize>(b: &[f64]) -> Option<f64> {
    if D == 2 {
        // (det of the full 2 x 2 matrix: the same products)
        let d = b[0] * b[1] - b[2] * b[2];
        (b[0] > 0.0 && d > 0.0).then_some(d)
    } else {
        let m = crate::material::sym_to_full::<3>(b);
        if m[0][0] > 0.0 && m[0][0] * m[1][1] - m[0][1] * m[0][1] > 0.0 {
            let d = crate::material::det::<3>(&m);
            (d > 0.0).then_some(d)
        } else {
            None
        }
    }
}

/// What one transport needs besides the state.
pub struct Transport<'a, const D: usize> {
    /// The mesh.
    pub grid: &'a Grid<D>,
    /// Scheme for B.
    pub scheme: Scheme,
    /// Rigid fraction of each cell at the start of the step (None without rigid bodies).
    pub rigid_frac: Option<&'a [f64]>,
    /// The rigid cross-section at the start of the step.
    pub rigid: RigidShapes,
    /// Reverse the sweep order (alternate every step).
    pub reverse: bool,
    /// Scale each carried B to det B = 1 ([`crate::material::normalise_det`]) as the last
    /// sweep writes it, instead of in a pass of its own after the transport; a Gauss
    /// point whose det B is not positive is left as it is and counted
    /// ([`TransportReport::det_failed`]).
    pub normalise: bool,
}

impl<const D: usize> Transport<'_, D> {
    /// Moves the fractions `al` (one array per deformable material) and the carried B by
    /// the face Courant numbers in `work.cour` (see [`face_courant`]).
    pub fn run(
        &self,
        al: &mut [&mut [f64]],
        carried: &mut [Carried],
        work: &mut InterfaceWork,
    ) -> TransportReport {
        self.run_walking(al, carried, work, D == 3)
    }

    /// [`Transport::run`], its sweeps walking the layers ([`SweepCx::layer_walk`]) or
    /// in two passes ([`SweepCx::two_passes`]): the same bits either way.
    fn run_walking(
        &self,
        al: &mut [&mut [f64]],
        carried: &mut [Carried],
        work: &mut InterfaceWork,
        layers: bool,
    ) -> TransportReport {
        let grid = self.grid;
        let nm = al.len();
        assert!(
            (1..=2).contains(&nm) && carried.len() <= nm,
            "Transport::run: one or two deformable materials, at most one B each"
        );
        let nc = grid.ncells;
        work.cind.resize(nm, vec![]);
        for m in 0..nm {
            work.cind[m].resize(nc, 0.0);
            let a = &*al[m];
            crate::par::for_each_chunk(&mut work.cind[m], |ci, out| {
                for (j, x) in out.iter_mut().enumerate() {
                    *x = if a[ci * CHUNK + j] > 0.5 { 1.0 } else { 0.0 };
                }
            });
        }
        let mut rep = TransportReport {
            max_courant: work
                .cour
                .iter()
                .map(|ck| crate::par::max_abs(ck))
                .fold(0.0f64, f64::max),
            ..Default::default()
        };
        let ncar = carried.len();
        // the fractions and B move through the state's arrays and D - 1 spare ones: sweep i
        // reads buffer i and writes buffer i + 1 (mod D), buffer 0 the state's, so the
        // last sweep writes the state (no copy of old values, and none at the end)
        let mut spare = std::mem::take(&mut work.spare);
        let mut aspare = std::mem::take(&mut work.aspare);
        for s in 0..2 {
            // (in 2D the second spares stay empty)
            let used = s < D - 1;
            spare[s].resize(ncar, vec![]);
            for (v, car) in spare[s].iter_mut().zip(carried.iter()) {
                v.resize(if used { car.b.len() } else { 0 }, 0.0);
            }
            aspare[s].resize(nm, vec![]);
            for v in aspare[s].iter_mut() {
                v.resize(if used { nc } else { 0 }, 0.0);
            }
        }
        let mats: [usize; 2] = std::array::from_fn(|i| carried.get(i).map_or(0, |c| c.material));
        if work.keep_traces && self.normalise {
            work.traces.resize(ncar * nc, 0.0);
        }
        for i in 0..D {
            let k = if self.reverse { D - 1 - i } else { i };
            let (from, to) = (i, (i + 1) % D);
            let [s0, s1] = &mut spare;
            let mut bsrc: [&[f64]; 2] = [&[], &[]];
            let mut bdst: [&mut [f64]; 2] = [&mut [], &mut []];
            for (ci, (car, (x, y))) in carried
                .iter_mut()
                .zip(s0.iter_mut().zip(s1.iter_mut()))
                .enumerate()
            {
                (bsrc[ci], bdst[ci]) = buffers(&mut *car.b, x, y, from, to);
            }
            let [s0, s1] = &mut aspare;
            let mut asrc: [&[f64]; 2] = [&[], &[]];
            let mut adst: [&mut [f64]; 2] = [&mut [], &mut []];
            for (m, (a, (x, y))) in al
                .iter_mut()
                .zip(s0.iter_mut().zip(s1.iter_mut()))
                .enumerate()
            {
                (asrc[m], adst[m]) = buffers(a, x, y, from, to);
            }
            self.sweep(
                k,
                &asrc[..nm],
                &mut adst[..nm],
                &mats[..ncar],
                &bsrc[..ncar],
                &mut bdst[..ncar],
                work,
                &mut rep,
                layers,
                i + 1 == D,
            );
        }
        work.spare = spare;
        work.aspare = aspare;
        // take the dilatation terms off again: pure flux form, conservative (each cell on
        // its own, in parallel; a cell is at most one material's)
        let walk = Walk::new(grid);
        let (cour, cind) = (&work.cour, &work.cind);
        for (a, cm) in al.iter_mut().zip(cind) {
            crate::par::for_each_chunk(a, |ci, out| {
                let c0 = ci * CHUNK;
                let mut ijk = grid.cell_ijk(c0);
                for (j, x) in out.iter_mut().enumerate() {
                    let c = c0 + j;
                    if cm[c] > 0.0 {
                        let mut div = 0.0;
                        for k in 0..D {
                            let sm = walk.neighbour(&ijk, c, k, -1).map_or(0.0, |n| cour[k][n]);
                            div += cour[k][c] - sm;
                        }
                        *x -= div;
                    }
                    grid.next_cell(&mut ijk);
                }
            });
        }
        // round-off negatives are clipped and counted, in cell order where there are any
        if al.iter().any(|a| crate::par::any_negative(a)) {
            for c in 0..nc {
                for a in al.iter_mut() {
                    if a[c] < 0.0 {
                        rep.clipped += 1;
                        rep.clip_volume -= a[c];
                        a[c] = 0.0;
                    }
                }
            }
        }
        rep
    }

    /// One direction's sweep: the fractions from `asrc` into `adst`, and each carried B
    /// (of material `mats[i]`) from `bsrc[i]` into `bdst[i]`, every cell written. Each
    /// face's fluxes are computed once ([`SweepCx::face`]) and each cell updated from its
    /// two faces ([`SweepCx::update`]), in a walk along the axis (`layers`) or in two
    /// passes over the grid; the `last` sweep of a normalising transport also scales B.
    #[allow(clippy::too_many_arguments)]
    fn sweep(
        &self,
        k: usize,
        asrc: &[&[f64]],
        adst: &mut [&mut [f64]],
        mats: &[usize],
        bsrc: &[&[f64]],
        bdst: &mut [&mut [f64]],
        work: &mut InterfaceWork,
        rep: &mut TransportReport,
        layers: bool,
        last: bool,
    ) {
        let grid = self.grid;
        let nm = asrc.len();
        let nc = grid.ncells;
        let ng = Grid::<D>::GPS;
        let ns = Grid::<D>::SYM;
        let per = ng * ns;
        let ncar = mats.len();
        let walk = Walk::new(grid);
        // tvd or quickest: face values above first order (quickest falls back to tvd's)
        let higher = self.scheme != Scheme::Upwind;
        let third = self.scheme == Scheme::Quickest;
        let cell_area = grid.h[0] * grid.h[1];
        let cour = &work.cour[k];
        let cind = &work.cind;
        let cars: [CarriedRef; 2] = std::array::from_fn(|i| CarriedRef {
            material: mats.get(i).copied().unwrap_or(0),
            b: bsrc.get(i).copied().unwrap_or(&[]),
        });
        let cars = &cars[..ncar];
        let cx = SweepCx {
            grid,
            rigid_frac: self.rigid_frac,
            rigid: self.rigid,
            walk,
            k,
            cour,
            cind,
            asrc,
            bsrc,
            mats,
            cars,
            nm,
            ncar,
            per,
            higher,
            third,
            cell_area,
            normalise: last && self.normalise,
            traces: (last && self.normalise && work.keep_traces)
                .then_some(crate::par::SharedMut(work.traces.as_mut_ptr())),
        };

        let parallel = nc >= crate::par::PAR_MIN;
        let [fallbacks, kept, det_failed] = if layers {
            cx.layer_walk(adst, bdst, &mut work.faces, parallel)
        } else {
            cx.two_passes(adst, bdst, &mut work.faces, parallel)
        };
        rep.b_fallbacks += fallbacks;
        rep.b_kept += kept;
        rep.det_failed += det_failed;
    }
}

/// What the cells and faces of one sweep read ([`Transport::sweep`]).
struct SweepCx<'a, const D: usize> {
    grid: &'a Grid<D>,
    rigid_frac: Option<&'a [f64]>,
    rigid: RigidShapes,
    walk: Walk<D>,
    /// The sweep's axis.
    k: usize,
    /// Face Courant numbers along k.
    cour: &'a [f64],
    /// The frozen indicators of the dilatation term, per material.
    cind: &'a [Vec<f64>],
    /// The fractions and the carried B of the sweep's start.
    asrc: &'a [&'a [f64]],
    bsrc: &'a [&'a [f64]],
    /// The material of each carried B, and the two as one.
    mats: &'a [usize],
    cars: &'a [CarriedRef<'a>],
    nm: usize,
    ncar: usize,
    /// Values of B per cell.
    per: usize,
    /// Face values above first order (tvd or quickest), and third order (quickest).
    higher: bool,
    third: bool,
    cell_area: f64,
    /// det B = 1 after the update (the last sweep of a normalising transport).
    normalise: bool,
    /// Where that sweep writes each cell's trace of each carried B
    /// ([`InterfaceWork::keep_traces`]; B after B, `ncells` each).
    traces: Option<crate::par::SharedMut>,
}

impl<const D: usize> SweepCx<'_, D> {
    /// Values of one face: each material's volume flux, then each carried B's flux.
    fn face_len(&self) -> usize {
        self.nm + self.ncar * self.per
    }

    /// The sweep in two passes over the grid: every cell's + face into `faces_buf`, then
    /// every cell's update, in blocks of cells (in 2D, where B is small, faster than
    /// [`SweepCx::layer_walk`]; docs/performance.md, "The sweep's faces"). Returns the
    /// counts of [`SweepCx::update`].
    fn two_passes(
        &self,
        adst: &mut [&mut [f64]],
        bdst: &mut [&mut [f64]],
        faces_buf: &mut Vec<f64>,
        parallel: bool,
    ) -> [u64; 3] {
        let (grid, walk, k, per) = (self.grid, &self.walk, self.k, self.per);
        let nc = grid.ncells;
        let fs = self.face_len();
        // blocks of a quarter CHUNK: nothing here sums floats over cells (the counts are
        // integers), so the blocks change no bit, and the cells with PLIC planes and
        // higher-order B fluxes, which lie in a band, spread over more of them
        let bsize = CHUNK / 4;
        if faces_buf.len() < nc * fs {
            faces_buf.resize(nc * fs, 0.0);
        }
        let faces = &mut faces_buf[..nc * fs];
        crate::par::for_each_chunk_when(faces, bsize * fs, parallel, |blk, out| {
            let c0 = blk * bsize;
            let mut ijk = grid.cell_ijk(c0);
            for (j, f) in out.chunks_exact_mut(fs).enumerate() {
                self.face(c0 + j, &ijk, f);
                grid.next_cell(&mut ijk);
            }
        });
        let faces = &*faces;
        let asplit = Split::<f64, 2>::new(adst.iter_mut().map(|a| &mut a[..]), 1);
        let bsplit = Split::<f64, 2>::new(bdst.iter_mut().map(|b| &mut b[..]), per);
        let run = |blk: usize| -> [u64; 3] {
            let c0 = blk * bsize;
            let cells = bsize.min(nc - c0);
            // SAFETY: block blk alone takes cells c0..c0 + cells of the destination
            // arrays, which nothing else reads or writes meanwhile
            let (mut ao, mut bo) = unsafe { (asplit.block(c0, cells), bsplit.block(c0, cells)) };
            let mut counts = [0u64; 3];
            let mut ijk = grid.cell_ijk(c0);
            for c in c0..c0 + cells {
                let cm = walk.neighbour(&ijk, c, k, -1);
                let fin = cm.map(|n| &faces[n * fs..(n + 1) * fs]);
                let fout = &faces[c * fs..(c + 1) * fs];
                let r = self.update(c, cm, &ijk, fin, fout, &mut ao, &mut bo, c - c0);
                counts = add_counts(counts, r);
                grid.next_cell(&mut ijk);
            }
            counts
        };
        let blocks = nc.div_ceil(bsize);
        if parallel {
            crate::par::tree_sum(0, blocks, &run, &add_counts)
        } else {
            (0..blocks).map(run).fold([0; 3], add_counts)
        }
    }

    /// The sweep as a walk along k, layer by layer, in groups of neighbouring lines: a
    /// face's fluxes go into a buffer of the group's faces of one layer and are taken by
    /// the two cells on either side of it, so that no whole-grid array of face fluxes is
    /// written and read back. The cells of layer t are updated as soon as the + faces of
    /// layer t are known, from those and the + faces of layer t - 1 (on a periodic axis,
    /// the last layer's + faces first). Everything reads the fractions and B of the
    /// sweep's start, so the groups are independent (in parallel on large grids), and
    /// each face and cell gets the operations of [`SweepCx::two_passes`]: the same bits.
    fn layer_walk(
        &self,
        adst: &mut [&mut [f64]],
        bdst: &mut [&mut [f64]],
        faces_buf: &mut Vec<f64>,
        parallel: bool,
    ) -> [u64; 3] {
        let (grid, walk, k, per) = (self.grid, &self.walk, self.k, self.per);
        let nc = grid.ncells;
        let fs = self.face_len();
        // the lines along k: `sk` apart, `nk` cells each, in slabs of sk nk cells. A group
        // is the lines through a run of w consecutive cells of a slab's first layer (about
        // GROUP_CELLS cells in all); along x a line is contiguous, a group is one line and a
        // task takes several
        let (sk, nk) = (walk.stride[k], grid.n[k]);
        let nouter = nc / (sk * nk);
        // (below the parallel threshold, whole layers: the longest runs in memory)
        let (w, pieces, lines_per_task) = if sk == 1 {
            let lines = if parallel { GROUP_CELLS / nk } else { nouter };
            (1, 1, lines.max(1))
        } else {
            let w = if parallel { GROUP_CELLS / nk } else { sk };
            let w = w.clamp(MIN_RUN.min(sk), sk);
            (w, sk.div_ceil(w), 1)
        };
        let ntasks = if sk == 1 {
            nouter.div_ceil(lines_per_task)
        } else {
            nouter * pieces
        };
        // per task: the faces of one layer before (- faces), of this layer (+ faces), and
        // on a periodic axis those of the last layer
        let slot = w * fs;
        let tbuf = 3 * slot;
        if faces_buf.len() < ntasks * tbuf {
            faces_buf.resize(ntasks * tbuf, 0.0);
        }
        let periodic = walk.periodic[k];
        let asplit = Split::<f64, 2>::new(adst.iter_mut().map(|a| &mut a[..]), 1);
        let bsplit = Split::<f64, 2>::new(bdst.iter_mut().map(|b| &mut b[..]), per);
        let run = |(task, buf): (usize, &mut [f64])| -> [u64; 3] {
            let (lines, r0, r1) = if sk == 1 {
                let l0 = task * lines_per_task;
                (l0..(l0 + lines_per_task).min(nouter), 0, 1)
            } else {
                let (o, p) = (task / pieces, task % pieces);
                (o..o + 1, p * w, ((p + 1) * w).min(sk))
            };
            let width = r1 - r0;
            let (s01, wrap) = buf.split_at_mut(2 * slot);
            let (s0, s1) = s01.split_at_mut(slot);
            let slots = [s0, s1];
            let mut counts = [0u64; 3];
            for o in lines {
                let base = o * sk * nk + r0;
                let ijk0 = grid.cell_ijk(base);
                let faces_of = |t: usize, out: &mut [f64]| {
                    let mut ijk = ijk0;
                    ijk[k] = t;
                    for j in 0..width {
                        self.face(base + t * sk + j, &ijk, &mut out[j * fs..(j + 1) * fs]);
                        grid.next_cell(&mut ijk);
                    }
                };
                // SAFETY: along x the line's cells are contiguous and this task's alone
                let mut line =
                    (sk == 1).then(|| unsafe { (asplit.block(base, nk), bsplit.block(base, nk)) });
                let (mut prev, mut cur) = (0, 1);
                // on a periodic axis a first step takes the last layer's + faces
                let pre = usize::from(periodic);
                for step in 0..nk + pre {
                    let into_wrap = step < pre;
                    let t = if into_wrap { nk - 1 } else { step - pre };
                    let last_wrapped = periodic && !into_wrap && t + 1 == nk;
                    if !last_wrapped {
                        let out: &mut [f64] = if into_wrap { wrap } else { slots[cur] };
                        faces_of(t, out);
                    }
                    if into_wrap {
                        continue;
                    }
                    let first = base + t * sk;
                    // the destination's cells of this layer (along x: of the whole line),
                    // from item `off`
                    let mut layer;
                    let ((ao, bo), off) = match &mut line {
                        Some(l) => (l, t),
                        None => {
                            // SAFETY: cells first..first + width of the destination arrays
                            // are this task's alone (tasks take disjoint runs of lines)
                            layer =
                                unsafe { (asplit.block(first, width), bsplit.block(first, width)) };
                            (&mut layer, 0)
                        }
                    };
                    let minus: Option<&[f64]> = if t > 0 {
                        Some(&*slots[prev])
                    } else if periodic {
                        Some(&*wrap)
                    } else {
                        None
                    };
                    let plus: &[f64] = if last_wrapped { wrap } else { &*slots[cur] };
                    let mut ijk = ijk0;
                    ijk[k] = t;
                    for j in 0..width {
                        let fin = minus.map(|f| &f[j * fs..(j + 1) * fs]);
                        let fout = &plus[j * fs..(j + 1) * fs];
                        let c = first + j;
                        let cm = walk.neighbour(&ijk, c, k, -1);
                        let r = self.update(c, cm, &ijk, fin, fout, ao, bo, off + j);
                        counts = add_counts(counts, r);
                        grid.next_cell(&mut ijk);
                    }
                    // this layer's + faces are the next layer's - faces
                    std::mem::swap(&mut prev, &mut cur);
                }
            }
            counts
        };
        let bufs = &mut faces_buf[..ntasks * tbuf];
        if parallel {
            bufs.par_chunks_mut(tbuf)
                .enumerate()
                .map(run)
                .reduce(|| [0; 3], add_counts)
        } else {
            bufs.chunks_mut(tbuf)
                .enumerate()
                .map(run)
                .fold([0; 3], add_counts)
        }
    }

    /// The fluxes through the + face of cell c (multi-index ijk) into `out`: each
    /// material's volume flux, then each carried B's flux.
    #[inline(always)]
    fn face(&self, c: usize, ijk: &[usize; D], out: &mut [f64]) {
        let (grid, walk, k, cour, asrc, cars) = (
            self.grid, &self.walk, self.k, self.cour, self.asrc, self.cars,
        );
        let (nm, per, higher, third, cell_area) =
            (self.nm, self.per, self.higher, self.third, self.cell_area);
        let s = cour[c];
        let nb = walk.neighbour(ijk, c, k, 1);
        let (Some(cp), true) = (nb, s != 0.0) else {
            out.fill(0.0);
            return;
        };
        let (d, a) = if s > 0.0 { (c, cp) } else { (cp, c) };
        let nu = s.abs();
        let mut dijk = *ijk;
        if s <= 0.0 {
            dijk[k] = if ijk[k] + 1 < grid.n[k] {
                ijk[k] + 1
            } else {
                0
            };
        }
        let free: f64 = (0..nm).map(|m| asrc[m][d]).sum();
        // deformable part of the swept slab
        let rf = self.rigid_frac.map_or(0.0, |r| r[d]);
        let fdef = if rf <= 0.0 {
            nu
        } else if rf >= 1.0 - EMPTY {
            0.0
        } else if k < 2 {
            let lo = if s > 0.0 { 1.0 - nu } else { 0.0 };
            let x0 = grid.min[0] + dijk[0] as f64 * grid.h[0];
            let y0 = grid.min[1] + dijk[1] as f64 * grid.h[1];
            let (mut r0, mut r1) = ([x0, y0], [x0 + grid.h[0], y0 + grid.h[1]]);
            r0[k] += lo * grid.h[k];
            r1[k] = r0[k] + nu * grid.h[k];
            nu - self.rigid.area(r0[0], r1[0], r0[1], r1[1]) / cell_area
        } else {
            // along z the cross-section does not change
            nu * (1.0 - rf)
        };
        let fdef = fdef.clamp(0.0, nu.min(free.max(0.0)));
        let sign = s.signum();
        let mut fm = [0.0; 2];
        if nm == 1 {
            fm[0] = fdef;
        } else {
            let (a0, a1) = (asrc[0][d], asrc[1][d]);
            let f0 = if a0 <= EMPTY {
                0.0
            } else if a1 <= EMPTY {
                fdef
            } else {
                let mv = normal(grid, asrc[0], dijk);
                if mv.iter().all(|x| x.abs() < 1e-14) {
                    fdef * a0 / (a0 + a1)
                } else {
                    let alpha = plic::plane_constant(mv, a0.clamp(0.0, 1.0));
                    let lo = if s > 0.0 { 1.0 - nu } else { 0.0 };
                    slab(mv, alpha, k, lo, nu)
                }
            };
            fm[0] = f0.max((fdef - a1).max(0.0)).min(fdef.min(a0));
            fm[1] = fdef - fm[0];
        }
        for m in 0..nm {
            out[m] = sign * fm[m];
        }
        // B flux: upwind or limited second-order face value
        let uu = if s > 0.0 {
            walk.neighbour(&dijk, d, k, -1)
        } else {
            walk.neighbour(&dijk, d, k, 1)
        };
        for (ci, car) in cars.iter().enumerate() {
            let mm = car.material;
            let f = fm[mm];
            let qf = &mut out[nm + ci * per..nm + (ci + 1) * per];
            if f <= 0.0 {
                qf.fill(0.0);
                continue;
            }
            let bd = &car.b[d * per..(d + 1) * per];
            let up = uu.filter(|&u| higher && asrc[mm][a] > EMPTY && asrc[mm][u] > EMPTY);
            let Some(u) = up else {
                scaled(qf, bd, sign * f);
                continue;
            };
            let ba = &car.b[a * per..(a + 1) * per];
            let bu = &car.b[u * per..(u + 1) * per];
            // third order where the stencil's three cells hold no other deformable
            // material; at interfaces the bounded tvd value
            let full = |c: usize| {
                let all: f64 = (0..nm).map(|m| asrc[m][c]).sum();
                asrc[mm][c] >= FULL * all
            };
            if third && full(d) && full(a) && full(u) {
                quickest_flux(qf, bd, ba, bu, sign * f, nu);
            } else {
                limited_flux::<D>(qf, bd, ba, bu, sign * f, nu);
            }
        }
    }

    /// The update of cell c (its - neighbour cm, item j of the blocks ao, bo) from the
    /// fluxes of its - face (None at a wall) and of its + face: the flux difference plus
    /// the dilatation term, and in the last sweep det B = 1 ([`Transport::normalise`]).
    /// Returns the counts of first-order fallbacks, of kept B and of Gauss points whose det
    /// B is not positive.
    #[allow(clippy::too_many_arguments)]
    #[inline(always)]
    fn update(
        &self,
        c: usize,
        cm: Option<usize>,
        ijk: &[usize; D],
        fin: Option<&[f64]>,
        fout: &[f64],
        ao: &mut [&mut [f64]; 2],
        bo: &mut [&mut [f64]; 2],
        j: usize,
    ) -> [u64; 3] {
        let (walk, k, cour, cind, asrc, bsrc, mats) = (
            &self.walk, self.k, self.cour, self.cind, self.asrc, self.bsrc, self.mats,
        );
        let (nm, ncar, per, higher) = (self.nm, self.ncar, self.per, self.higher);
        let ng = Grid::<D>::GPS;
        let ns = Grid::<D>::SYM;
        let sm = cm.map_or(0.0, |n| cour[n]);
        let dil = cour[c] - sm;
        let mut anew = [0.0; 2];
        let mut aold = [0.0; 2];
        for m in 0..nm {
            let fi = fin.map_or(0.0, |f| f[m]);
            aold[m] = asrc[m][c];
            anew[m] = aold[m] + fi - fout[m] + cind[m][c] * dil;
            ao[m][j] = anew[m];
        }
        let mut counts = [0u64; 3];
        for ci in 0..ncar {
            let mm = mats[ci];
            let b = &mut bo[ci][j * per..(j + 1) * per];
            let bold = bsrc[ci];
            // the determinants of the updated B's Gauss points, where the check found them
            // all positive definite (the last sweep scales by them)
            let mut dets = [0.0; crate::grid::MAX_NODES];
            let mut have_dets = false;
            'cell: {
                if anew[mm] <= EMPTY {
                    // emptied: B keeps the last material's value (it carries nothing
                    // until material comes back)
                    b.copy_from_slice(&bold[c * per..(c + 1) * per]);
                    break 'cell;
                }
                let inv = 1.0 / anew[mm];
                let keep = aold[mm] + cind[mm][c] * dil;
                let own = &bold[c * per..(c + 1) * per];
                let q = nm + ci * per;
                let qout = &fout[q..q + per];
                let qin = fin.map(|f| &f[q..q + per]);
                flux_update(b, own, qin, qout, keep, inv);
                let check = |b: &[f64], dets: &mut [f64; crate::grid::MAX_NODES]| {
                    (0..ng).all(|g| {
                        spd_det::<D>(&b[g * ns..(g + 1) * ns])
                            .map(|d| dets[g] = d)
                            .is_some()
                    })
                };
                let mut ok = check(b, &mut dets);
                if higher && !ok {
                    // this cell takes first-order fluxes on its two faces
                    counts[0] += 1;
                    let fi = fin.map_or(0.0, |f| f[mm]);
                    let fo = fout[mm];
                    let din = if fi > 0.0 { cm.unwrap_or(c) } else { c };
                    let dout = if fo < 0.0 {
                        walk.neighbour(ijk, c, k, 1).unwrap_or(c)
                    } else {
                        c
                    };
                    for jj in 0..per {
                        let qin = fi * bold[din * per + jj];
                        let qout = fo * bold[dout * per + jj];
                        b[jj] = (keep * own[jj] + qin - qout) * inv;
                    }
                    ok = check(b, &mut dets);
                }
                if !ok {
                    // not even the first-order update is positive definite (a step past
                    // the transport's Courant limit): the cell keeps its B, counted
                    counts[1] += 1;
                    b.copy_from_slice(own);
                }
                have_dets = ok;
            }
            if self.normalise {
                for (g, x) in b.chunks_exact_mut(ns).enumerate() {
                    let scaled = if have_dets {
                        crate::material::normalise_det_by::<D>(x, dets[g])
                    } else {
                        crate::material::normalise_det::<D>(x)
                    };
                    if !scaled {
                        counts[2] += 1;
                    }
                }
            }
            if let Some(t) = self.traces {
                // SAFETY: the sweep updates each cell once, so no other task writes this
                // entry, and nothing reads the traces during the sweep
                unsafe {
                    t.write(
                        ci * self.grid.ncells + c,
                        crate::step::energy::cell_trace_excess::<D>(b),
                    );
                }
            }
        }
        counts
    }
}

/// Buffer `from` to read and buffer `to` to write of the three a sweep cycles through:
/// 0 the state's, 1 and 2 the spares.
fn buffers<'a>(
    state: &'a mut [f64],
    s1: &'a mut [f64],
    s2: &'a mut [f64],
    from: usize,
    to: usize,
) -> (&'a [f64], &'a mut [f64]) {
    match (from, to) {
        (0, 1) => (state, s1),
        (1, 0) => (s1, state),
        (1, 2) => (s1, s2),
        (2, 0) => (s2, state),
        _ => unreachable!("sweep buffers {from} -> {to}"),
    }
}

/// The counts of [`SweepCx::update`] (fallbacks, kept B, det B not positive), added.
fn add_counts(x: [u64; 3], y: [u64; 3]) -> [u64; 3] {
    [x[0] + y[0], x[1] + y[1], x[2] + y[2]]
}

/// A carried B, read-only.
struct CarriedRef<'a> {
    material: usize,
    b: &'a [f64],
}

/// Face neighbours of a cell from its multi-index (kept by walking the cells in index
/// order, [`Grid::next_cell`]) by strides, instead of dividing the linear index.
#[derive(Debug, Clone, Copy)]
struct Walk<const D: usize> {
    n: [usize; D],
    stride: [usize; D],
    periodic: [bool; D],
}

impl<const D: usize> Walk<D> {
    fn new(grid: &Grid<D>) -> Self {
        let mut stride = [1; D];
        for k in 1..D {
            stride[k] = stride[k - 1] * grid.n[k - 1];
        }
        Walk {
            n: grid.n,
            stride,
            periodic: grid.periodic,
        }
    }

    /// Neighbour of cell `c` (multi-index `ijk`) along k in direction `dir`: wrapped on a
    /// periodic axis, None at a wall (as [`Grid::cell_neighbour`]).
    #[inline(always)]
    fn neighbour(&self, ijk: &[usize; D], c: usize, k: usize, dir: isize) -> Option<usize> {
        let (i, n, st) = (ijk[k], self.n[k], self.stride[k]);
        if dir > 0 {
            if i + 1 < n {
                Some(c + st)
            } else if self.periodic[k] {
                Some(c + st - n * st)
            } else {
                None
            }
        } else if i > 0 {
            Some(c - st)
        } else if self.periodic[k] {
            Some(c + (n - 1) * st)
        } else {
            None
        }
    }
}

/// What [`reconcile`] did.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct ReconcileReport {
    /// Diffusion passes taken.
    pub passes: u32,
    /// Largest |mismatch| left for the local rescale (cell fraction).
    pub residual: f64,
    /// Signed volume (cell fractions, summed) the local rescale added to each material:
    /// the part of the fill rule that is not conservative.
    pub defect: [f64; 2],
    /// Sum of |change| of that rescale over cells and materials (cell fractions): the
    /// volume moved locally even where `defect` sums to nothing.
    pub moved: f64,
}

/// Makes the deformable fractions `al` fill what the rigid bodies leave (`1 - rigid[c]`,
/// at the new shaft position) in every cell. The mismatch `e` moves between face
/// neighbours that can both hold material (a conservative Jacobi diffusion of `e`, each
/// transfer carrying the sender's composition) for at most `max_passes` passes; what is
/// left above round-off is then rescaled in each cell in proportion to its materials (a
/// cell emptied of all takes material 0, the background). The volume each material gains
/// or loses by this last part, which is not conservative, is reported (`defect`).
pub fn reconcile<const D: usize>(
    grid: &Grid<D>,
    al: &mut [Vec<f64>],
    rigid: Option<&[f64]>,
    max_passes: u32,
    e: &mut Vec<f64>,
    t: &mut Vec<Vec<f64>>,
) -> ReconcileReport {
    let nc = grid.ncells;
    let nm = al.len();
    let free = |c: usize| 1.0 - rigid.map_or(0.0, |r| r[c]);
    let tol = 1e-13;
    e.resize(nc, 0.0);
    t.resize(D, vec![]);
    for tk in t.iter_mut() {
        tk.resize(nc, 0.0);
    }
    let kappa = 1.0 / (4.0 * D as f64);
    let mut rep = ReconcileReport::default();
    // what cell c holds of the deformable materials
    let held = |al: &[Vec<f64>], c: usize| -> f64 { (0..nm).map(|m| al[m][c]).sum() };
    // e[c] = value(c) for every cell, in parallel, and the largest |e|
    fn fill(e: &mut [f64], value: impl Fn(usize) -> f64 + Sync) -> f64 {
        crate::par::update_and_max(e, |ci, es| {
            let mut m: f64 = 0.0;
            for (j, ec) in es.iter_mut().enumerate() {
                *ec = value(ci * CHUNK + j);
                m = m.max(ec.abs());
            }
            m
        })
    }
    // what cell c (multi-index ijk) sends across its + face along k, with mismatches e
    let transfer = |c: usize, ijk: [usize; D], k: usize, e: &[f64], al: &[Vec<f64>]| -> f64 {
        let Some(n) = grid.cell_neighbour(ijk, k, 1) else {
            return 0.0;
        };
        let (fc, fnb) = (free(c) > EMPTY, free(n) > EMPTY);
        let raw = match (fc, fnb) {
            (true, true) => kappa * (e[c] - e[n]),
            (false, true) => kappa * e[c].max(0.0),
            (true, false) => -kappa * e[n].max(0.0),
            (false, false) => 0.0,
        };
        // a sender gives at most 1/(2D) of what it holds per face
        let (sc, sn) = (held(al, c), held(al, n));
        let cap = 1.0 / (2.0 * D as f64);
        if raw > 0.0 {
            raw.min(cap * sc)
        } else {
            raw.max(-cap * sn)
        }
    };
    // the mismatch, the transfers and the checks for round-off negatives run in
    // parallel (each cell's value on its own, and a maximum); the transfers are applied
    // in order, as each one reads the composition the ones before left
    loop {
        let alr = &*al;
        let emax = fill(e, |c| held(alr, c) - free(c));
        rep.residual = emax;
        if emax <= tol || rep.passes >= max_passes {
            break;
        }
        rep.passes += 1;
        // transfer across the + face of each cell, positive from c to its + neighbour
        let er = &*e;
        for (k, tk) in t.iter_mut().enumerate() {
            crate::par::for_each_chunk(tk, |ci, ts| {
                let c0 = ci * CHUNK;
                let mut ijk = grid.cell_ijk(c0);
                for (j, tc) in ts.iter_mut().enumerate() {
                    *tc = transfer(c0 + j, ijk, k, er, alr);
                    grid.next_cell(&mut ijk);
                }
            });
        }
        // apply with the sender's composition at the time of the transfer (the caps above
        // come from the sums before the pass)
        for k in 0..D {
            for c in 0..nc {
                let tr = t[k][c];
                if tr == 0.0 {
                    continue;
                }
                let ijk = grid.cell_ijk(c);
                let n = grid
                    .cell_neighbour(ijk, k, 1)
                    .expect("transfer only across faces");
                let (from, to, amt) = if tr > 0.0 { (c, n, tr) } else { (n, c, -tr) };
                let s = held(al, from);
                if s <= 0.0 {
                    continue;
                }
                let mut part = [0.0; 2];
                for m in 0..nm {
                    part[m] = amt * al[m][from] / s;
                }
                for m in 0..nm {
                    al[m][from] -= part[m];
                    al[m][to] += part[m];
                }
            }
        }
    }
    // round-off negatives (transfers of nearly all a cell holds) are clipped, and counted
    // (in cell order, where there are any)
    if al.iter().any(|a| crate::par::any_negative(a)) {
        for c in 0..nc {
            for m in 0..nm {
                if al[m][c] < 0.0 {
                    rep.defect[m] -= al[m][c];
                    al[m][c] = 0.0;
                }
            }
        }
    }
    if rep.residual > tol {
        // what is left: each cell's materials are rescaled in proportion to fill it. The
        // cells off by more than the tolerance are marked in parallel (in e), and rescaled
        // in cell order (the defect's sums)
        let alr = &*al;
        let off = |c: usize| (held(alr, c) - free(c).max(0.0)).abs() > tol;
        let marked = fill(e, |c| if off(c) { 1.0 } else { 0.0 });
        // (a cell's own rescale is the only change before its turn, so the marks hold)
        for c in (0..nc).filter(|&c| marked > 0.0 && e[c] > 0.0) {
            let fr = free(c).max(0.0);
            let sum = held(al, c);
            for m in 0..nm {
                let new = if sum > EMPTY {
                    al[m][c] * fr / sum
                } else if m == 0 {
                    fr
                } else {
                    0.0
                };
                rep.defect[m] += new - al[m][c];
                rep.moved += (new - al[m][c]).abs();
                al[m][c] = new;
            }
        }
    }
    rep
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A tiny deterministic generator for the property tests.
    struct Lcg(u64);
    impl Lcg {
        fn next(&mut self) -> f64 {
            self.0 = self
                .0
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (self.0 >> 11) as f64 / (1u64 << 53) as f64
        }
    }

    /// SPD, det 1: R(theta) diag(l, 1/l) R(theta)^T as [xx, yy, xy].
    fn spd2(l: f64, th: f64) -> [f64; 3] {
        let (s, c) = th.sin_cos();
        let (a, b) = (l, 1.0 / l);
        [
            a * c * c + b * s * s,
            a * s * s + b * c * c,
            (a - b) * s * c,
        ]
    }

    fn smooth_b(x: f64) -> [f64; 3] {
        let w = 2.0 * std::f64::consts::PI * x;
        spd2(1.5 + 0.3 * w.sin(), 0.5 * w.cos())
    }

    /// L1 error of B after carrying a smooth SPD field once around a periodic box.
    fn translate_error(n: usize, scheme: Scheme) -> f64 {
        let h = 1.0 / n as f64;
        let ny = 2;
        let grid = Grid::<2>::new([n, ny], [h, h], [0.0, 0.0], [true, true]);
        let per = Grid::<2>::GPS * 3;
        let mut b = vec![0.0; grid.ncells * per];
        for c in 0..grid.ncells {
            let xc = grid.cell_centre(grid.cell_ijk(c));
            for g in 0..4 {
                let v = smooth_b(xc[0] + grid.gp_off[g][0]);
                b[c * per + 3 * g..c * per + 3 * g + 3].copy_from_slice(&v);
            }
        }
        let b0 = b.clone();
        let nu = 0.4;
        let steps = (n as f64 / nu).round() as usize;
        let nu = n as f64 / steps as f64;
        let mut work = InterfaceWork {
            cour: vec![vec![nu; grid.ncells], vec![0.0; grid.ncells]],
            ..Default::default()
        };
        let mut vol = vec![1.0; grid.ncells];
        for s in 0..steps {
            let tr = Transport {
                grid: &grid,
                scheme,
                rigid_frac: None,
                rigid: RigidShapes::default(),
                reverse: s % 2 == 1,
                normalise: false,
            };
            let mut al: Vec<&mut [f64]> = vec![&mut vol[..]];
            let mut car = [Carried {
                material: 0,
                b: &mut b[..],
            }];
            let rep = tr.run(&mut al, &mut car, &mut work);
            assert_eq!(rep.b_kept, 0);
        }
        b.iter().zip(&b0).map(|(x, y)| (x - y).abs()).sum::<f64>() / b.len() as f64
    }

    /// The tvd face value is second order for a smooth tensor field carried once around a
    /// periodic box (fitted over 32..128, against about 1 for upwind), and always more
    /// accurate than upwind; the quickest face value third order.
    #[test]
    fn tvd_b_is_second_order_for_smooth_fields() {
        let ns = [32usize, 64, 128];
        let fit = |e: &[f64]| crate::verify::fitted_order_over(&ns, e);
        let tvd: Vec<f64> = ns
            .iter()
            .map(|&n| translate_error(n, Scheme::Tvd))
            .collect();
        let up: Vec<f64> = ns
            .iter()
            .map(|&n| translate_error(n, Scheme::Upwind))
            .collect();
        let (pt, pu) = (fit(&tvd), fit(&up));
        assert!(pt > 1.6, "tvd order {pt}: {tvd:?}");
        // upwind is still pre-asymptotic here (measured 0.77)
        assert!((0.6..1.2).contains(&pu), "upwind order {pu}: {up:?}");
        eprintln!("tvd {pt}: {tvd:?}; upwind {pu}: {up:?}");
        for (t, u) in tvd.iter().zip(&up) {
            assert!(t < u);
        }
        // QUICKEST's face value is third order, and more accurate than tvd at every size
        let q: Vec<f64> = ns
            .iter()
            .map(|&n| translate_error(n, Scheme::Quickest))
            .collect();
        let pq = fit(&q);
        eprintln!("quickest {pq}: {q:?}");
        assert!(pq > 2.5, "quickest order {pq}: {q:?}");
        for (a, t) in q.iter().zip(&tvd) {
            assert!(a < t);
        }
    }

    /// Random face fluxes on a disc: a smooth random periodic stream function (divergence
    /// free) plus a non-solenoidal noise of 1e-3 per face, as a Poisson residual or a
    /// projection error leaves: each material's volume is kept to round-off, fractions
    /// stay non-negative with no more than round-off clipped, a random SPD B stays
    /// positive definite. (With
    /// fractions random cell by cell the per-face bounds of the split can drain a cell
    /// from both sides; the clipping that then happens is counted, `clip_volume`.)
    #[test]
    fn conservative_with_a_divergence_error() {
        let n = 24;
        let h = 1.0 / n as f64;
        let grid = Grid::<2>::new([n, n], [h, h], [0.0, 0.0], [true, true]);
        let mut rng = Lcg(7);
        // a disc of material 0 (exact cell areas) and a random SPD B
        let mut a0: Vec<f64> = (0..grid.ncells)
            .map(|c| {
                let [i, j] = grid.cell_ijk(c);
                let (x0, y0) = (i as f64 * h - 0.5, j as f64 * h - 0.45);
                disc_rect_area(0.27, x0, x0 + h, y0, y0 + h) / (h * h)
            })
            .collect();
        let mut a1: Vec<f64> = a0.iter().map(|a| 1.0 - a).collect();
        let mut b: Vec<f64> = (0..grid.ncells * 4)
            .flat_map(|_| spd2(1.0 + rng.next(), 3.0 * rng.next()))
            .collect();
        let total = |v: &[f64]| v.iter().sum::<f64>();
        let (v0, v1) = (total(&a0), total(&a1));
        let mut clipped = 0.0;
        for scheme in [Scheme::Upwind, Scheme::Tvd] {
            for s in 0..20 {
                // a smooth random periodic stream function at the nodes (a few Fourier
                // modes), faces from its differences: largest face Courant number ~0.3
                let modes: Vec<[f64; 4]> = (0..4)
                    .map(|_| [rng.next(), rng.next(), 6.3 * rng.next(), 6.3 * rng.next()])
                    .collect();
                let tau = 2.0 * std::f64::consts::PI;
                let at = |i: usize, j: usize| {
                    let (x, y) = (i as f64 / n as f64, j as f64 / n as f64);
                    modes
                        .iter()
                        .enumerate()
                        .map(|(k, m)| {
                            let (kx, ky) = ((k % 2 + 1) as f64, (k / 2 + 1) as f64);
                            0.4 / n as f64
                                * m[0]
                                * (tau * kx * x + m[2]).sin()
                                * (tau * ky * y + m[3]).cos()
                                * n as f64
                                * h
                                * (1.0 + m[1])
                        })
                        .sum::<f64>()
                        * n as f64
                        / 4.0
                };
                let mut cour = vec![vec![0.0; grid.ncells]; 2];
                for j in 0..n {
                    for i in 0..n {
                        let c = i + n * j;
                        cour[0][c] = at(i + 1, j + 1) - at(i + 1, j) + 1e-3 * (rng.next() - 0.5);
                        cour[1][c] = -(at(i + 1, j + 1) - at(i, j + 1)) + 1e-3 * (rng.next() - 0.5);
                    }
                }
                let mut work = InterfaceWork {
                    cour,
                    ..Default::default()
                };
                let tr = Transport {
                    grid: &grid,
                    scheme,
                    rigid_frac: None,
                    rigid: RigidShapes::default(),
                    reverse: s % 2 == 1,
                    normalise: false,
                };
                let mut al: Vec<&mut [f64]> = vec![&mut a0[..], &mut a1[..]];
                let mut car = [Carried {
                    material: 0,
                    b: &mut b[..],
                }];
                let rep = tr.run(&mut al, &mut car, &mut work);
                assert_eq!(rep.b_kept, 0);
                clipped += rep.clip_volume;
            }
        }
        // only round-off negatives are clipped
        assert!(clipped < 1e-14, "clipped {clipped:e}");
        assert!(((total(&a0) - v0) / v0).abs() < 1e-13);
        assert!(((total(&a1) - v1) / v1).abs() < 1e-13);
        assert!(a0.iter().chain(&a1).all(|&a| a >= 0.0));
        assert!(b.chunks(3).all(|t| spd_det::<2>(t).is_some()));
    }

    /// One transport step (x, y[, z], or reversed) of two materials around a rigid disc,
    /// and of one, with random face Courant numbers (some zero) and a random SPD B but at
    /// one Gauss point, whose det is negative, by both traversals of the sweeps: the
    /// fractions, B and the counts must be the same bits.
    /// Returns the counts of first-order fallbacks and of kept B, summed.
    fn both_traversals<const D: usize>(n: [usize; D], periodic: [bool; D], seed: u64) -> u64 {
        let h = [1.0 / n[0] as f64; D];
        let grid = Grid::<D>::new(n, h, [0.0; D], periodic);
        let nc = grid.ncells;
        let mut rng = Lcg(seed);
        let shaft = ([0.52, 0.47], 0.21);
        let rigid = RigidShapes {
            shaft: Some(shaft),
            housing: None,
        };
        let cell_rect = |c: usize| {
            let ijk = grid.cell_ijk(c);
            let (x0, y0) = (ijk[0] as f64 * h[0], ijk[1] as f64 * h[1]);
            (x0 - shaft.0[0], y0 - shaft.0[1])
        };
        let rigid_frac: Vec<f64> = (0..nc)
            .map(|c| {
                let (x0, y0) = cell_rect(c);
                disc_rect_area(shaft.1, x0, x0 + h[0], y0, y0 + h[1]) / (h[0] * h[1])
            })
            .collect();
        // material 0 below a wavy line, 1 above it, both filling what the disc leaves
        let a0: Vec<f64> = (0..nc)
            .map(|c| {
                let (x0, y0) = cell_rect(c);
                let s = (0.5 + 4.0 * (0.1 - y0 - 0.05 * (9.0 * x0).sin())).clamp(0.0, 1.0);
                s * (1.0 - rigid_frac[c])
            })
            .collect();
        let a1: Vec<f64> = (0..nc).map(|c| 1.0 - rigid_frac[c] - a0[c]).collect();
        let mut b: Vec<f64> = (0..nc * Grid::<D>::GPS)
            .flat_map(|_| {
                let mut t = [0.0; 6];
                for (j, x) in t.iter_mut().enumerate().take(Grid::<D>::SYM) {
                    *x = if j < D {
                        1.0 + 0.4 * rng.next()
                    } else {
                        0.15 * (rng.next() - 0.5)
                    };
                }
                t.into_iter().take(Grid::<D>::SYM)
            })
            .collect();
        // one Gauss point no deformation has (det B = -1), in a cell of material 0
        let bad = (0..nc)
            .find(|&c| a0[c] > 0.9 && rigid_frac[c] == 0.0)
            .expect("a cell of material 0")
            * Grid::<D>::GPS
            * Grid::<D>::SYM;
        b[bad + 1] = -b[bad + 1];
        assert!(!crate::material::has_positive_det::<D>(&b[bad..]));
        let cour: Vec<Vec<f64>> = (0..D)
            .map(|_| {
                (0..nc)
                    .map(|_| {
                        let r = rng.next();
                        if r < 0.1 {
                            0.0
                        } else {
                            0.6 * (r - 0.55)
                        }
                    })
                    .collect()
            })
            .collect();
        // one material: what the disc leaves
        let single: Vec<f64> = (0..nc).map(|c| 1.0 - rigid_frac[c]).collect();
        let mut counted = 0;
        let mut out_plain: Option<Vec<f64>> = None;
        for (scheme, reverse, normalise) in [Scheme::Upwind, Scheme::Tvd, Scheme::Quickest]
            .into_iter()
            .flat_map(|s| [(s, false, false), (s, true, false), (s, false, true)])
        {
            for two in [true, false] {
                let tr = Transport {
                    grid: &grid,
                    scheme,
                    rigid_frac: Some(&rigid_frac),
                    rigid,
                    reverse,
                    normalise,
                };
                let out: Vec<_> = [false, true]
                    .into_iter()
                    .map(|layers| {
                        let (mut f0, mut f1, mut bb) = if two {
                            (a0.clone(), a1.clone(), b.clone())
                        } else {
                            (single.clone(), vec![], b.clone())
                        };
                        let mut work = InterfaceWork {
                            cour: cour.clone(),
                            keep_traces: true,
                            ..Default::default()
                        };
                        let mut al: Vec<&mut [f64]> = if two {
                            vec![&mut f0[..], &mut f1[..]]
                        } else {
                            vec![&mut f0[..]]
                        };
                        let mut car = [Carried {
                            material: 0,
                            b: &mut bb[..],
                        }];
                        let rep = tr.run_walking(&mut al, &mut car, &mut work, layers);
                        (f0, f1, bb, rep, work.traces)
                    })
                    .collect();
                let (p, w) = (&out[0], &out[1]);
                let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
                let what =
                    format!("{n:?} {scheme:?} reverse {reverse} normalise {normalise} two {two}");
                assert_eq!(bits(&p.0), bits(&w.0), "material 0, {what}");
                assert_eq!(bits(&p.1), bits(&w.1), "material 1, {what}");
                assert_eq!(bits(&p.2), bits(&w.2), "B, {what}");
                assert_eq!(p.3, w.3, "counts, {what}");
                // the last sweep of a normalising transport keeps each cell's trace of B
                // as the energy budget sums it; the others keep none
                if normalise {
                    let per = Grid::<D>::GPS * Grid::<D>::SYM;
                    let want: Vec<f64> =
                        p.2.chunks_exact(per)
                            .map(crate::step::energy::cell_trace_excess::<D>)
                            .collect();
                    assert_eq!(bits(&p.4), bits(&want), "traces, {what}");
                    assert_eq!(bits(&w.4), bits(&want), "traces, {what}");
                } else {
                    assert!(p.4.is_empty() && w.4.is_empty(), "{what}");
                }
                let start = if two { &a0 } else { &single };
                assert!(
                    bits(&p.0) != bits(start) && bits(&p.2) != bits(&b),
                    "{what}"
                );
                assert_eq!(p.3.det_failed > 0, normalise, "{what}");
                counted += p.3.b_fallbacks + p.3.b_kept;
                if normalise && two {
                    // as the pass after the transport would have scaled it
                    let mut once = out_plain.take().expect("the plain run first");
                    for g in once.chunks_exact_mut(Grid::<D>::SYM) {
                        let _ = crate::material::normalise_det::<D>(g);
                    }
                    assert_eq!(bits(&once), bits(&p.2), "normalised B, {what}");
                } else if !reverse && two {
                    out_plain = Some(p.2.clone());
                }
            }
        }
        counted
    }

    /// The sweeps' two traversals ([`SweepCx::two_passes`], [`SweepCx::layer_walk`]) give
    /// the same bits: 2D and 3D, walls and periodic axes (one, two and more cells), on one
    /// thread and (above the parallel threshold) in parallel, with groups of lines that
    /// do not divide a layer.
    #[test]
    fn two_passes_and_the_layer_walk_give_the_same_bits() {
        let counted = both_traversals([20, 17], [true, false], 3)
            + both_traversals([13, 16], [false, true], 4)
            + both_traversals([9, 8, 5], [false, false, true], 5)
            + both_traversals([10, 9, 2], [true, false, true], 6)
            + both_traversals([12, 11, 1], [false, true, false], 7)
            + both_traversals([9, 8, 1], [true, false, true], 10)
            + both_traversals([26, 26, 25], [false, false, false], 8)
            + both_traversals([70, 40, 6], [false, true, true], 11)
            + both_traversals([130, 129], [false, true], 9);
        // the random fields and the bad Gauss point reach the first-order fallback and the
        // kept B (804 counted)
        assert!(counted > 0);
    }

    /// The fill rule's diffusion passes move volume conservatively; what the rescale then
    /// changes is exactly what it reports, and every cell is filled afterwards.
    #[test]
    fn fill_rule_books_what_it_changes() {
        let n = 16;
        let h = 1.0 / n as f64;
        let grid = Grid::<2>::new([n, n], [h, h], [0.0, 0.0], [false, false]);
        let mut rng = Lcg(11);
        let rigid: Vec<f64> = (0..grid.ncells)
            .map(|c| {
                if c % 7 == 0 {
                    1.0
                } else if c % 5 == 0 {
                    0.3
                } else {
                    0.0
                }
            })
            .collect();
        for passes in [0, 4] {
            let mut al: Vec<Vec<f64>> = vec![vec![0.0; grid.ncells]; 2];
            for c in 0..grid.ncells {
                let free = 1.0 - rigid[c];
                let s = rng.next();
                let err = 0.02 * (2.0 * rng.next() - 1.0);
                al[0][c] = (free * s + err).max(0.0);
                al[1][c] = free * (1.0 - s);
            }
            let before: Vec<f64> = al.iter().map(|a| a.iter().sum()).collect();
            let (mut e, mut t) = (vec![], vec![]);
            let rep = reconcile(&grid, &mut al, Some(&rigid), passes, &mut e, &mut t);
            for m in 0..2 {
                let after: f64 = al[m].iter().sum();
                assert!(
                    (after - before[m] - rep.defect[m]).abs() < 1e-12,
                    "passes {passes}, material {m}: {after} - {} vs {}",
                    before[m],
                    rep.defect[m]
                );
            }
            for c in 0..grid.ncells {
                assert!((al[0][c] + al[1][c] - (1.0 - rigid[c])).abs() < 1e-12);
                assert!(al[0][c] >= 0.0 && al[1][c] >= 0.0);
            }
            assert_eq!(rep.passes, passes);
        }
    }
}
