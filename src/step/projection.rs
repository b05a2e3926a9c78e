//! SMAC pressure projection: a cell-centred, variable-coefficient Poisson equation for the
//! pressure correction (finite differences, face averages of 1/rho or of the inverse nodal
//! mass), solved by
//! conjugate gradients preconditioned with a geometric multigrid V-cycle, then the nodal
//! velocity correction with the Q1-P0 pressure gradient.
//!
//! Face conductance between cells c and n along axis k, with the mixture mass (the
//! default): `c_f = (free nodes on the face / nodes on the face) * 2 / (rho_c + rho_n) * V
//! / h_k^2`. With `solver.cut_cell_mass = "deformable"`: the mean over the face's nodes of
//! `V / M_a` (0 at constrained nodes) times `V / h_k^2`, with M_a the lumped mass the
//! velocity correction divides by (on a uniform material the same as the first form).
//! Faces whose nodes are all constrained (walls, housing, shaft interior) carry no
//! correction and so no flux: the equation sees them as Neumann boundaries. Cells whose
//! nodes are all constrained drop out.

use crate::fields::{Work, FREE};
use crate::grid::{Grid, MAX_NODES};
use crate::par::{self, SharedMut, CHUNK};
use rayon::prelude::*;

/// One multigrid level (the finest is the Poisson problem itself). Neighbour indices,
/// colours and parents are tabulated once; conductances change every step.
#[derive(Debug, Clone)]
struct Level<const D: usize> {
    n: [usize; D],
    stride: [usize; D],
    /// Conductance between cell c and its + neighbour along k (0 at a wall).
    cond: [Vec<f64>; D],
    /// + and - neighbours along k (the cell itself at a wall, where the conductance is 0).
    ip: [Vec<u32>; D],
    im: [Vec<u32>; D],
    /// Cells of each colour of the red-black ordering.
    colour: [Vec<u32>; 2],
    /// Whether no cell has a neighbour of its own colour (false along an odd periodic axis),
    /// so that each colour may be updated in parallel.
    rb_valid: bool,
    /// Coarse cell containing each cell (empty on the coarsest level).
    parent: Vec<u32>,
    /// Bit k set where the cell's + face along k leaves its aggregate (lies on a face of
    /// the coarse cell), so that the face's conductance goes into the coarse one.
    face_out: Vec<u8>,
    diag: Vec<f64>,
    /// Iterate, right-hand side and residual of one problem.
    x: Vec<f64>,
    b: Vec<f64>,
    r: Vec<f64>,
    /// The same for two problems that a V-cycle solves side by side on the same
    /// coefficients, interleaved per cell (empty until [`Level::pair`] is called).
    x2: Vec<[f64; 2]>,
    b2: Vec<[f64; 2]>,
    r2: Vec<[f64; 2]>,
    /// Coarsening ratio to the next level, per axis.
    ratio: [usize; D],
    ncells: usize,
    /// Whether the level's kernels run in parallel (see [`Level::parallel`]).
    par: bool,
}

impl<const D: usize> Level<D> {
    fn new(n: [usize; D], periodic: [bool; D]) -> Self {
        let ncells: usize = n.iter().product();
        let mut stride = [1; D];
        for k in 1..D {
            stride[k] = stride[k - 1] * n[k - 1];
        }
        let mut ip: [Vec<u32>; D] = std::array::from_fn(|_| vec![0; ncells]);
        let mut im: [Vec<u32>; D] = std::array::from_fn(|_| vec![0; ncells]);
        let mut colour = [vec![], vec![]];
        for c in 0..ncells {
            let ijk: [usize; D] = std::array::from_fn(|k| (c / stride[k]) % n[k]);
            for k in 0..D {
                let i = ijk[k];
                ip[k][c] = if i + 1 < n[k] {
                    c + stride[k]
                } else if periodic[k] && n[k] > 1 {
                    c + stride[k] - n[k] * stride[k]
                } else {
                    c
                } as u32;
                im[k][c] = if i > 0 {
                    c - stride[k]
                } else if periodic[k] && n[k] > 1 {
                    c + (n[k] - 1) * stride[k]
                } else {
                    c
                } as u32;
            }
            colour[ijk.iter().sum::<usize>() % 2].push(c as u32);
        }
        let rb_valid = (0..D).all(|k| !periodic[k] || n[k].is_multiple_of(2) || n[k] == 1);
        Level {
            n,
            stride,
            rb_valid,
            cond: std::array::from_fn(|_| vec![0.0; ncells]),
            ip,
            im,
            colour,
            parent: vec![],
            face_out: vec![],
            diag: vec![0.0; ncells],
            x: vec![0.0; ncells],
            b: vec![0.0; ncells],
            r: vec![0.0; ncells],
            x2: vec![],
            b2: vec![],
            r2: vec![],
            ratio: [1; D],
            ncells,
            par: ncells >= par::PAR_MIN,
        }
    }

    #[inline]
    fn ijk(&self, c: usize) -> [usize; D] {
        std::array::from_fn(|k| (c / self.stride[k]) % self.n[k])
    }

    /// Conductance of the - face of cell c along k: the + face conductance of the - neighbour
    /// (0 at a wall, where the neighbour table points at the cell itself).
    #[inline(always)]
    fn cond_minus(&self, k: usize, c: usize) -> f64 {
        let m = self.im[k][c] as usize;
        if m == c {
            0.0
        } else {
            self.cond[k][m]
        }
    }

    /// Zeroes the conductances of wall faces and fills `diag` from `cond`.
    fn finish(&mut self) {
        let (chunk, parallel) = (self.line_chunk(), self.parallel());
        for k in 0..D {
            let ip = &self.ip[k];
            par::for_each_chunk_when(&mut self.cond[k], chunk, parallel, |ci, out| {
                for (j, x) in out.iter_mut().enumerate() {
                    let c = ci * chunk + j;
                    if ip[c] as usize == c {
                        *x = 0.0;
                    }
                }
            });
        }
        let mut diag = std::mem::take(&mut self.diag);
        let this = &*self;
        par::for_each_chunk_when(&mut diag, chunk, parallel, |ci, out| {
            for (j, d) in out.iter_mut().enumerate() {
                let c = ci * chunk + j;
                let mut s = 0.0;
                for k in 0..D {
                    s += this.cond[k][c] + this.cond_minus(k, c);
                }
                *d = s;
            }
        });
        self.diag = diag;
    }

    /// Off-diagonal sum: sum_n c_cn x_n, through the neighbour tables.
    ///
    /// # Safety
    /// `x` points at `ncells` values, and no other thread writes the neighbours of c
    /// meanwhile.
    #[inline(always)]
    unsafe fn offdiag<L: Lanes>(&self, x: *const L, c: usize) -> L {
        let mut s = L::ZERO;
        for k in 0..D {
            let (xp, xm) = (
                *x.add(self.ip[k][c] as usize),
                *x.add(self.im[k][c] as usize),
            );
            s = s.add(
                xp.scale(self.cond[k][c])
                    .add(xm.scale(self.cond_minus(k, c))),
            );
        }
        s
    }

    /// Allocates the paired problems' vectors.
    fn pair(&mut self) {
        for v in [&mut self.x2, &mut self.b2, &mut self.r2] {
            v.resize(self.ncells, [0.0; 2]);
        }
    }

    /// Calls `f(c, sum_n c_cn x_n)` for the cells `range` (whole lines along axis 0, in
    /// order): interior cells of inner lines by strides, the rest through the tables (the
    /// same sums either way).
    #[inline(always)]
    fn offdiag_lines<L: Lanes>(
        &self,
        x: &[L],
        range: std::ops::Range<usize>,
        mut f: impl FnMut(usize, L),
    ) {
        let n0 = self.n[0];
        assert_eq!(x.len(), self.ncells, "one value per cell of the level");
        // SAFETY: x holds the level's cells (checked above); nothing writes it meanwhile
        let tabulated = |c: usize| unsafe { self.offdiag(x.as_ptr(), c) };
        for l in range.start / n0..range.end / n0 {
            let c0 = l * n0;
            let mut inner = n0 >= 3;
            let mut r = l;
            for k in 1..D {
                let i = r % self.n[k];
                r /= self.n[k];
                inner &= i > 0 && i + 1 < self.n[k];
            }
            if !inner {
                for c in c0..c0 + n0 {
                    f(c, tabulated(c));
                }
                continue;
            }
            f(c0, tabulated(c0));
            for c in c0 + 1..c0 + n0 - 1 {
                let mut s = L::ZERO;
                for k in 0..D {
                    let st = self.stride[k];
                    s = s.add(
                        x[c + st]
                            .scale(self.cond[k][c])
                            .add(x[c - st].scale(self.cond[k][c - st])),
                    );
                }
                f(c, s);
            }
            f(c0 + n0 - 1, tabulated(c0 + n0 - 1));
        }
    }

    /// Chunks of whole lines for the parallel kernels: about a quarter of the level,
    /// between [`LEVEL_CHUNK_MIN`] and [`CHUNK`] cells rounded down to whole lines (at
    /// least one), so that a coarse level above [`LEVEL_PAR_MIN`] splits over two threads
    /// too. (No kernel of a V-cycle sums over cells, so the chunks change no bit of its
    /// result.)
    fn line_chunk(&self) -> usize {
        let target = (self.ncells / 4).clamp(LEVEL_CHUNK_MIN, CHUNK);
        (target / self.n[0]).max(1) * self.n[0]
    }

    /// Whether the level's kernels run in parallel: those of at least [`par::PAR_MIN`]
    /// cells, and the coarse levels of at least [`LEVEL_PAR_MIN`] under such a level.
    fn parallel(&self) -> bool {
        self.par
    }

    fn apply(&self, x: &[f64], y: &mut [f64]) {
        let chunk = self.line_chunk();
        par::for_each_chunk_when(y, chunk, self.parallel(), |ci, ys| {
            let c0 = ci * chunk;
            self.offdiag_lines(x, c0..c0 + ys.len(), |c, s: f64| {
                ys[c - c0] = self.diag[c] * x[c] - s;
            });
        });
    }

    /// One red-black Gauss-Seidel sweep, colours in the given order, of the level's one
    /// problem (`L = f64`) or of its two paired ones (`L = [f64; 2]`); each colour in
    /// parallel when the colouring is valid.
    ///
    /// The cells are visited line by line along axis 0. On a line whose cells are all
    /// away from the faces of the other axes, the interior cells find their neighbours
    /// by strides (no index tables, so the loads are contiguous); the ends of such lines,
    /// and lines on a face, use the tabulated neighbours (walls, periodic wraps). The
    /// arithmetic is the same either way, and for each problem the same as when it is
    /// swept alone, so the result depends neither on the path nor on the pairing.
    fn smooth<L: Lanes>(&mut self, order: [usize; 2]) {
        let n = self.ncells;
        let xv = L::vectors(self).0;
        // the paired vectors exist only after Level::pair
        assert_eq!(xv.len(), n, "the smoother's vectors are allocated");
        let xp = SharedLanes(xv.as_mut_ptr());
        let this = &*self;
        let bv = L::b(this);
        assert_eq!(bv.len(), this.ncells);
        let n0 = this.n[0];
        let lines = this.ncells / n0;
        for col in order {
            let generic = |c: usize| {
                let d = this.diag[c];
                if d != 0.0 {
                    // SAFETY: within one colour no cell is another's neighbour (rb_valid),
                    // so every read is of the other colour and every write is distinct
                    unsafe {
                        let s = this.offdiag(xp.get() as *const L, c);
                        *xp.get().add(c) = bv[c].add(s).div(d);
                    }
                }
            };
            let line = |l: usize| {
                let c0 = l * n0;
                // colour of the line's first cell: the sum of its other indices
                let mut rest = 0;
                let mut inner = n0 >= 3;
                let mut r = l;
                for k in 1..D {
                    let i = r % this.n[k];
                    r /= this.n[k];
                    rest += i;
                    inner &= i > 0 && i + 1 < this.n[k];
                }
                let first = (col + rest) % 2;
                if !inner {
                    let mut i = first;
                    while i < n0 {
                        generic(c0 + i);
                        i += 2;
                    }
                    return;
                }
                if first == 0 {
                    generic(c0);
                }
                let mut i = if first == 0 { 2 } else { 1 };
                while i + 1 < n0 {
                    let c = c0 + i;
                    let d = this.diag[c];
                    if d != 0.0 {
                        let mut s = L::ZERO;
                        // SAFETY: as above; the neighbours are c +- stride[k], inside
                        // the grid on an inner line away from its ends
                        unsafe {
                            for k in 0..D {
                                let st = this.stride[k];
                                let (cp, cm) = (this.cond[k][c], this.cond[k][c - st]);
                                let (xa, xb) = (*xp.get().add(c + st), *xp.get().add(c - st));
                                s = s.add(xa.scale(cp).add(xb.scale(cm)));
                            }
                            *xp.get().add(c) = bv[c].add(s).div(d);
                        }
                    }
                    i += 2;
                }
                if (n0 - 1) % 2 == first {
                    generic(c0 + n0 - 1);
                }
            };
            if this.rb_valid && this.parallel() {
                let per = this.line_chunk() / n0;
                (0..lines.div_ceil(per)).into_par_iter().for_each(|b| {
                    (b * per..((b + 1) * per).min(lines)).for_each(line);
                });
            } else if this.rb_valid {
                (0..lines).for_each(line);
            } else {
                this.colour[col].iter().for_each(|&c| generic(c as usize));
            }
        }
    }

    /// Sums the residual of the level's problem (or problems) over each coarse cell into
    /// `cb`, the coarse level's right-hand side (`n` cells, written in chunks of `chunk`,
    /// whole lines). Each coarse cell gathers its children in increasing cell index: the
    /// order in which a scatter from the fine cells adds them, so the same bits.
    fn restrict<L: Lanes>(&self, n: [usize; D], chunk: usize, cb: &mut [L]) {
        let fr = L::r(self);
        assert_eq!(fr.len(), self.ncells, "one residual per cell of the level");
        assert_eq!(
            cb.len(),
            n.iter().product::<usize>(),
            "one value per coarse cell"
        );
        let (ratio, fnn) = (self.ratio, self.n);
        // the work is the fine level's
        let parallel = self.parallel();
        par::for_each_chunk_when(cb, chunk, parallel, |ci, out| {
            let c0 = ci * chunk;
            for line in c0 / n[0]..(c0 + out.len()) / n[0] {
                let (starts, count) = self.fine_lines(n, line);
                let row = &mut out[line * n[0] - c0..(line + 1) * n[0] - c0];
                for (i0, v) in row.iter_mut().enumerate() {
                    let first = i0 * ratio[0];
                    let last = (first + ratio[0]).min(fnn[0]);
                    let mut s = L::ZERO;
                    for &s0 in &starts[..count] {
                        for i in first..last {
                            s = s.add(fr[s0 + i]);
                        }
                    }
                    *v = s;
                }
            }
        });
    }

    /// The first cells of the fine lines (along axis 0) under line `line` of the coarse
    /// level of `n` cells, in increasing index, and their count.
    fn fine_lines(&self, n: [usize; D], line: usize) -> ([usize; 4], usize) {
        let (ratio, fnn) = (self.ratio, self.n);
        let mut starts = [0usize; 4];
        let mut count = 1;
        let mut rest = line;
        let mut stride = fnn[0];
        for k in 1..D {
            let ck = rest % n[k];
            rest /= n[k];
            let first = ck * ratio[k];
            let last = (first + ratio[k]).min(fnn[k]);
            // the slower axes' offsets repeat over this one's
            let prev = count;
            count = 0;
            let mut tmp = [0usize; 4];
            for i in first..last {
                for &s0 in &starts[..prev] {
                    tmp[count] = s0 + i * stride;
                    count += 1;
                }
            }
            starts = tmp;
            stride *= fnn[k];
        }
        (starts, count)
    }

    /// The residual b - A x of the level's one problem or of its two paired ones.
    fn residual<L: Lanes>(&mut self) {
        let mut r = std::mem::take(L::vectors(self).2);
        let this = &*self;
        let (x, b) = (L::x(this), L::b(this));
        let chunk = this.line_chunk();
        par::for_each_chunk_when(&mut r, chunk, this.parallel(), |ci, rs| {
            let c0 = ci * chunk;
            this.offdiag_lines(x, c0..c0 + rs.len(), |c, s| {
                rs[c - c0] = if this.diag[c] == 0.0 {
                    L::ZERO
                } else {
                    b[c].sub(x[c].scale(this.diag[c])).add(s)
                };
            });
        });
        *L::vectors(self).2 = r;
    }
}

/// One value per cell of the level's problem (`f64`), or of two problems solved side
/// by side (`[f64; 2]`, one per lane: the same operations on each as on a lone `f64`).
trait Lanes: Copy + Send + Sync + 'static {
    /// Zero in every lane.
    const ZERO: Self;
    /// Lane-wise sum.
    fn add(self, o: Self) -> Self;
    /// Lane-wise difference.
    fn sub(self, o: Self) -> Self;
    /// Every lane times `s`.
    fn scale(self, s: f64) -> Self;
    /// Every lane divided by `d`.
    fn div(self, d: f64) -> Self;
    /// The level's iterate, right-hand side and residual of this kind.
    fn vectors<const D: usize>(
        l: &mut Level<D>,
    ) -> (&mut Vec<Self>, &mut Vec<Self>, &mut Vec<Self>);
    /// The level's iterate of this kind.
    fn x<const D: usize>(l: &Level<D>) -> &[Self];
    /// The level's right-hand side of this kind.
    fn b<const D: usize>(l: &Level<D>) -> &[Self];
    /// The level's residual of this kind.
    fn r<const D: usize>(l: &Level<D>) -> &[Self];
}

impl Lanes for f64 {
    const ZERO: Self = 0.0;
    #[inline(always)]
    fn add(self, o: Self) -> Self {
        self + o
    }
    #[inline(always)]
    fn sub(self, o: Self) -> Self {
        self - o
    }
    #[inline(always)]
    fn scale(self, s: f64) -> Self {
        self * s
    }
    #[inline(always)]
    fn div(self, d: f64) -> Self {
        self / d
    }
    fn vectors<const D: usize>(
        l: &mut Level<D>,
    ) -> (&mut Vec<Self>, &mut Vec<Self>, &mut Vec<Self>) {
        (&mut l.x, &mut l.b, &mut l.r)
    }
    fn x<const D: usize>(l: &Level<D>) -> &[Self] {
        &l.x
    }
    fn b<const D: usize>(l: &Level<D>) -> &[Self] {
        &l.b
    }
    fn r<const D: usize>(l: &Level<D>) -> &[Self] {
        &l.r
    }
}

impl Lanes for [f64; 2] {
    const ZERO: Self = [0.0; 2];
    #[inline(always)]
    fn add(self, o: Self) -> Self {
        [self[0] + o[0], self[1] + o[1]]
    }
    #[inline(always)]
    fn sub(self, o: Self) -> Self {
        [self[0] - o[0], self[1] - o[1]]
    }
    #[inline(always)]
    fn scale(self, s: f64) -> Self {
        [self[0] * s, self[1] * s]
    }
    #[inline(always)]
    fn div(self, d: f64) -> Self {
        [self[0] / d, self[1] / d]
    }
    fn vectors<const D: usize>(
        l: &mut Level<D>,
    ) -> (&mut Vec<Self>, &mut Vec<Self>, &mut Vec<Self>) {
        (&mut l.x2, &mut l.b2, &mut l.r2)
    }
    fn x<const D: usize>(l: &Level<D>) -> &[Self] {
        &l.x2
    }
    fn b<const D: usize>(l: &Level<D>) -> &[Self] {
        &l.b2
    }
    fn r<const D: usize>(l: &Level<D>) -> &[Self] {
        &l.r2
    }
}

/// A raw pointer to per-cell values that threads share while writing disjoint cells.
#[derive(Clone, Copy)]
struct SharedLanes<L>(*mut L);

// SAFETY: the smoother writes each cell from one thread only and reads only cells that
// no thread writes in the same pass
unsafe impl<L> Send for SharedLanes<L> {}
unsafe impl<L> Sync for SharedLanes<L> {}

impl<L> SharedLanes<L> {
    /// The pointer (a method, so that closures capture the wrapper, not its field).
    #[inline(always)]
    fn get(self) -> *mut L {
        self.0
    }
}

/// Rebuilds the coarse levels of a hierarchy from its finest: the sum of the fine faces
/// over a coarse face, divided by the coarsening ratio across it.
fn rebuild_coarse<const D: usize>(levels: &mut [Level<D>]) {
    for l in 1..levels.len() {
        let (lo, hi) = levels.split_at_mut(l);
        let f = &lo[l - 1];
        let c = &mut hi[0];
        // each coarse face gathers the fine faces on it in increasing fine index (the
        // order of a scatter loop over the fine cells, so the same bits), in parallel
        // where the fine level is
        let (n, chunk) = (c.n, c.line_chunk());
        for k in 0..D {
            let (fcond, out_bits, r) = (&f.cond[k], &f.face_out, f.ratio[k] as f64);
            par::for_each_chunk_when(&mut c.cond[k], chunk, f.parallel(), |ci, out| {
                let c0 = ci * chunk;
                for line in c0 / n[0]..(c0 + out.len()) / n[0] {
                    let (starts, count) = f.fine_lines(n, line);
                    let row = &mut out[line * n[0] - c0..(line + 1) * n[0] - c0];
                    for (i0, v) in row.iter_mut().enumerate() {
                        let first = i0 * f.ratio[0];
                        let last = (first + f.ratio[0]).min(f.n[0]);
                        let mut s = 0.0;
                        for &s0 in &starts[..count] {
                            for fc in s0 + first..s0 + last {
                                if out_bits[fc] >> k & 1 == 1 {
                                    s += fcond[fc] / r;
                                }
                            }
                        }
                        *v = s;
                    }
                }
            });
        }
        c.finish();
    }
}

/// The levels of one hierarchy over a grid of `n` cells: halve every axis that `coarsen`
/// allows and that has an even count of at least 4 (or any non-periodic axis of at least
/// 4), down to a few cells.
fn hierarchy<const D: usize>(
    n: [usize; D],
    periodic: [bool; D],
    coarsen: [bool; D],
) -> Vec<Level<D>> {
    let mut levels = vec![Level::new(n, periodic)];
    loop {
        let last = levels.last().unwrap();
        let mut ratio = [1; D];
        let mut nc = last.n;
        for k in 0..D {
            let n = last.n[k];
            if coarsen[k] && n >= 4 && (!periodic[k] || n % 2 == 0) {
                ratio[k] = 2;
                nc[k] = n.div_ceil(2);
            }
        }
        if ratio.iter().all(|&r| r == 1) {
            break;
        }
        let mut coarse = Level::new(nc, periodic);
        // the fine level's threads go on to a coarse level that is still worth them; a
        // grid whose fine level is serial keeps its coarse levels serial too (measured:
        // the 64^2 hydro bush's projection on two threads took 1.1 times longer with its
        // 4096 fine cells in parallel)
        coarse.par |= levels[0].par && coarse.ncells >= LEVEL_PAR_MIN;
        let fine = levels.last_mut().unwrap();
        fine.ratio = ratio;
        fine.face_out = (0..fine.ncells)
            .map(|c| {
                let ijk = fine.ijk(c);
                (0..D)
                    .filter(|&k| ratio[k] == 1 || ijk[k] % 2 == 1 || ijk[k] + 1 == fine.n[k])
                    .fold(0u8, |m, k| m | 1 << k)
            })
            .collect();
        fine.parent = (0..fine.ncells)
            .map(|c| {
                let ijk = fine.ijk(c);
                (0..D)
                    .map(|k| ijk[k] / ratio[k] * coarse.stride[k])
                    .sum::<usize>() as u32
            })
            .collect();
        levels.push(coarse);
    }
    levels
}

/// The pressure solver: the level hierarchy and CG vectors, reused from step to step.
#[derive(Debug, Clone)]
pub struct Poisson<const D: usize> {
    levels: Vec<Level<D>>,
    /// 3D only: for each axis f, the hierarchy of the compact operator without its faces
    /// along f, coarsened across f only (the modulated solves of the modes that leave f
    /// out, see [`Poisson::precondition_consistent`]).
    reduced: Vec<Vec<Level<D>>>,
    /// The grid's periodic axes (for the reduced hierarchies, built on first use).
    periodic: [bool; D],
    /// For each spurious mode, the axis of the reduced hierarchy its modulated solve runs
    /// on (3D modes of two axes: the third), or None for the full one.
    mode_axis: Vec<Option<usize>>,
    /// Whether those modes use the reduced hierarchies (true; false runs every modulated
    /// solve on the full one, for comparison).
    pub reduced_modes: bool,
    /// 3D: the index of the corner mode (-1)^(i+j+k) among the modes.
    corner: Option<usize>,
    /// Whether the 3D corner mode's modulated solve is the squared one, S V (w V (S r))
    /// with w a fixed multiple (8) of the compact diagonal (true), or one V-cycle (false,
    /// for comparison; see the private `precondition_consistent`). Either way with or
    /// without the reduced hierarchies.
    pub corner_squared: bool,
    r: Vec<f64>,
    z: Vec<f64>,
    p: Vec<f64>,
    q: Vec<f64>,
    /// Fine-level diagonal (> 0 on active cells), for the null-space projection.
    mask: Vec<f64>,
    /// Multigrid pre- and post-smoothing sweeps of the compact solver (and of the
    /// consistent one when its modulated solves are off).
    pub sweeps: usize,
    /// The same in the V-cycles of the consistent preconditioner: 1 in 2D, 2 in 3D. In
    /// 2D one sweep takes more CG iterations but fewer passes (bush-model1 at 64 cells:
    /// 10.0 against 8.9 iterations a step, projection 314 and 317 against 338 and 354
    /// ns/cell/step; annulus-elastic 304 and 305 against 325 and 339; rubber-pocket at 48 cells
    /// 480 to 498 against 584 to 781). In 3D the red-black smoother damps less per sweep,
    /// and one sweep took the 3D slab at 24 cells from 32 to 52 iterations a step.
    pub consistent_sweeps: usize,
    /// The same in the V-cycles of the 3D line modes on their reduced hierarchies: 1. With
    /// 2, as the full hierarchy's, the CG counts hardly moved (24^3: 9.0 against 9.1
    /// iterations a step) for 11 % more instructions in the whole step (docs/verification.md,
    /// "The corner mode squared").
    pub reduced_sweeps: usize,
    /// Signs (-1)^(m . ijk) of the fine cells for each spurious pressure mode m of the
    /// Q1-P0 pair (m in {0, 1}^D with at least two axes set): the preconditioner of the
    /// consistent operator adds one compact solve per mode, modulated by these signs.
    modes: Vec<Vec<f64>>,
    /// Whether the consistent operator's preconditioner adds the modulated solves (true;
    /// false leaves the compact V-cycle alone, for comparison).
    pub modulated: bool,
    /// Accumulator of the modulated solves.
    acc: Vec<f64>,
    /// Orthonormal, mean-free basis of the spurious modes that lie in the null space of
    /// the consistent operator this step (set by [`Poisson::set_null_space`]).
    null: Vec<Vec<f64>>,
    /// How many of `null` hold modes this step (the rest are kept as storage).
    null_count: usize,
    /// Nodal scratch of the consistent operator, kept between steps.
    node_scratch: Vec<Vec<f64>>,
    /// The operator applied to each starting guess (see [`Poisson::solve_with`]), kept
    /// between steps.
    guess_products: Vec<Vec<f64>>,
}

/// The squared corner solve's weight, in units of the compact operator's diagonal: on a
/// uniform grid it puts the corner piece's preconditioned symbol at 48 A / L^2 in units of
/// the 7-point Laplacian L with unit faces (see [`Poisson::precondition_consistent`]),
/// where a Fourier analysis of the whole preconditioner on periodic grids gave the
/// smallest condition numbers for weights between 32 and 64.
const CORNER_WEIGHT: f64 = 8.0;

/// The most starting guesses [`Poisson::solve_with`] combines.
pub const MAX_GUESSES: usize = 8;

/// Coarse levels of at least this many cells run their kernels in parallel when their
/// hierarchy's fine level does (below [`par::PAR_MIN`], the grid kernels' threshold: with
/// the threads already at work on the fine level, a coarse level of a large grid is still
/// worth two of them).
const LEVEL_PAR_MIN: usize = 4096;

/// The smallest chunk of a level's parallel kernels, in cells.
const LEVEL_CHUNK_MIN: usize = 1024;

/// A guess whose part A-orthogonal to the guesses before it has less than this share of
/// its own A-norm squared is left out of the starting combination (it adds nothing but
/// round-off; consecutive corrections are often nearly parallel).
const GUESS_DROP: f64 = 1e-8;

/// What one solve did.
#[derive(Debug, Clone, Copy, Default)]
pub struct SolveStats {
    /// CG iterations (= V-cycles).
    pub iterations: u32,
    /// Final relative residual ||r|| / ||b||.
    pub relative_residual: f64,
    /// ||P b|| / ||b|| with P the projection on the operator's spurious null modes (the
    /// consistent operator only): the share of the divergence that no pressure removes.
    pub null_share: f64,
}

impl<const D: usize> Poisson<D> {
    /// Builds the hierarchy for a grid: halve every axis that has an even count of at
    /// least 4 (or any non-periodic axis of at least 4), down to a few cells.
    pub fn new(grid: &Grid<D>) -> Self {
        let levels = hierarchy(grid.n, grid.periodic, [true; D]);
        let n = grid.ncells;
        let modes = (0..1usize << D)
            // along an odd periodic axis the pattern does not close on itself: it is no
            // null mode there (set_null_space finds that), but S V S stays positive and
            // as symmetric as V (see precondition_consistent), and still helps
            .filter(|m| m.count_ones() >= 2)
            .map(|m| {
                (0..n)
                    .map(|c| {
                        let ijk = grid.cell_ijk(c);
                        let s: usize = (0..D).filter(|k| m >> k & 1 == 1).map(|k| ijk[k]).sum();
                        if s.is_multiple_of(2) {
                            1.0
                        } else {
                            -1.0
                        }
                    })
                    .collect()
            })
            .collect();
        // a mode of two axes takes the reduced hierarchy only where it closes on itself
        // along both (no odd periodic count, more than one cell): only then is it times
        // any function of the third axis a null mode, as the reduced operator's null
        // space (a constant per plane) assumes
        let closes = |k: usize| grid.n[k] > 1 && (!grid.periodic[k] || grid.n[k].is_multiple_of(2));
        let mode_axis = (0..1usize << D)
            .filter(|m| m.count_ones() >= 2)
            .map(|m| {
                let set = |k: usize| m >> k & 1 == 1;
                (D == 3 && m.count_ones() == 2 && (0..D).filter(|&k| set(k)).all(closes))
                    .then(|| (0..D).find(|&k| !set(k)).unwrap())
            })
            .collect();
        let corner = (0..1usize << D)
            .filter(|m| m.count_ones() >= 2)
            .position(|m| D == 3 && m.count_ones() == 3);
        Poisson {
            levels,
            reduced: vec![],
            periodic: grid.periodic,
            mode_axis,
            reduced_modes: true,
            corner,
            corner_squared: true,
            r: vec![0.0; n],
            z: vec![0.0; n],
            p: vec![0.0; n],
            q: vec![0.0; n],
            mask: vec![0.0; n],
            sweeps: 2,
            consistent_sweeps: if D == 2 { 1 } else { 2 },
            reduced_sweeps: 1,
            modes,
            modulated: true,
            acc: vec![0.0; n],
            null: vec![],
            null_count: 0,
            node_scratch: vec![],
            guess_products: vec![],
        }
    }

    /// Positive on the cells that take part in the pressure equation (set with the
    /// coefficients).
    pub fn active(&self) -> &[f64] {
        &self.mask
    }

    /// Number of multigrid levels.
    pub fn depth(&self) -> usize {
        self.levels.len()
    }

    /// Allocates now what the solves would allocate on first use: the paired vectors,
    /// the spurious modes' basis, the operator's nodal scratch and (in 3D) the reduced
    /// hierarchies of the consistent projection (`consistent`), and the products of
    /// `guesses` starting guesses. So the
    /// first step that projects allocates nothing either, whenever it comes (an FMU
    /// whose shaft rests for a while projects nothing until it moves).
    pub fn reserve(&mut self, grid: &Grid<D>, consistent: bool, guesses: usize) {
        let n = grid.ncells;
        if consistent {
            if self.modulated && !self.modes.is_empty() && self.levels[0].x2.is_empty() {
                self.levels.iter_mut().for_each(Level::pair);
            }
            if self.modulated && self.reduced_modes {
                self.ensure_reduced();
            }
            self.null
                .resize(self.modes.len().max(self.null.len()), vec![]);
            for v in self.null.iter_mut() {
                v.resize(n, 0.0);
            }
            self.node_scratch.resize(D, vec![]);
            for g in self.node_scratch.iter_mut() {
                g.resize(grid.nnodes, 0.0);
            }
        }
        let k = guesses.min(MAX_GUESSES);
        self.guess_products
            .resize(k.max(self.guess_products.len()), vec![]);
        for a in self.guess_products.iter_mut().take(k) {
            a.resize(n, 0.0);
        }
    }

    /// Bytes held by the solver.
    pub fn bytes(&self) -> usize {
        // per level (of the reduced hierarchies too, where the consistent projection
        // built them): conductances, diagonal, x, b, r (f64; and x, b, r of two lanes
        // once the consistent operator has paired them); neighbour tables and parents
        // (u32); the colour lists where the smoother reads them (no valid red-black
        // colouring by lines)
        let lv: usize = self
            .levels
            .iter()
            .chain(self.reduced.iter().flatten())
            .map(|l| {
                let colours = if l.rb_valid { 0 } else { l.ncells };
                let vectors = 3 * l.ncells + 2 * (l.x2.len() + l.b2.len() + l.r2.len());
                8 * (l.ncells * (D + 1) + vectors)
                    + 4 * (l.ncells * 2 * D + colours + l.parent.len())
            })
            .sum();
        // r, z, p, q, the mask and the modulated solves' accumulator; the guesses'
        // products; the modes' signs and orthonormal basis, and the consistent operator's
        // nodal scratch
        let products: usize = self.guess_products.iter().map(Vec::len).sum();
        let null: usize = self.null.iter().chain(&self.modes).map(Vec::len).sum();
        let nodal: usize = self.node_scratch.iter().map(Vec::len).sum();
        lv + 8 * (6 * self.r.len() + products + null + nodal)
    }

    /// Sets the fine-level conductances from the cells' density and the node kinds
    /// (`c_f = free share of the face * 2 / (rho_c + rho_n) * V / h_k^2`), and rebuilds the
    /// coarse levels (sum of the fine faces over a coarse face, divided by the coarsening
    /// ratio across it).
    pub fn set_coefficients(&mut self, grid: &Grid<D>, rho: &[f64], kind: &[u8]) {
        let face_nodes = (Grid::<D>::NODES / 2) as f64;
        self.set_faces(grid, |c, nb, k, nodes| {
            let free = (0..Grid::<D>::NODES)
                .filter(|&a| a >> k & 1 == 1 && kind[nodes[a]] == FREE)
                .count();
            free as f64 / face_nodes * 2.0 / (rho[c] + rho[nb]) * grid.vol / (grid.h[k] * grid.h[k])
        });
    }

    /// Sets the conductances from the lumped nodal masses `mass` that the velocity
    /// correction divides by: `c_f = mean over the face's nodes of (V / M_a, 0 where a is
    /// constrained) * V / h_k^2`, so that the compact equation sees the same inertia as
    /// the correction (on a uniform material, the density form). Rebuilds the coarse
    /// levels.
    pub fn set_coefficients_from_mass(&mut self, grid: &Grid<D>, mass: &[f64], kind: &[u8]) {
        let face_nodes = (Grid::<D>::NODES / 2) as f64;
        self.set_faces(grid, |_, _, k, nodes| {
            let mut s = 0.0;
            for (a, &node) in nodes.iter().enumerate().take(Grid::<D>::NODES) {
                if a >> k & 1 == 1 && kind[node] == FREE {
                    s += grid.vol / mass[node];
                }
            }
            s / face_nodes * grid.vol / (grid.h[k] * grid.h[k])
        });
    }

    /// Fine-level conductances from `face(c, n, k, nodes of c)`, the conductance of the
    /// face between cell c and its + neighbour n along k; then the coarse levels.
    fn set_faces(
        &mut self,
        grid: &Grid<D>,
        face: impl Fn(usize, usize, usize, &[usize; MAX_NODES]) -> f64 + Sync,
    ) {
        let fine = &mut self.levels[0];
        for k in 0..D {
            let ip = &fine.ip[k];
            let face = &face;
            par::for_each_chunk(&mut fine.cond[k], |ci, out| {
                let c0 = ci * CHUNK;
                let mut ijk = grid.cell_ijk(c0);
                for (j, o) in out.iter_mut().enumerate() {
                    let c = c0 + j;
                    let nodes = grid.cell_nodes(ijk);
                    grid.next_cell(&mut ijk);
                    // the + neighbour (the cell itself at a wall)
                    let nb = ip[c] as usize;
                    *o = if nb == c { 0.0 } else { face(c, nb, k, &nodes) };
                }
            });
        }
        fine.finish();
        self.mask.copy_from_slice(&fine.diag);
        rebuild_coarse(&mut self.levels);
        self.fill_reduced();
    }

    /// In 3D, builds the reduced hierarchies (one per axis f: the compact operator
    /// without its faces along f, coarsened across f only; see
    /// [`Poisson::precondition_consistent`]) if they are not there yet, from the current
    /// coefficients. Only the consistent projection needs them.
    fn ensure_reduced(&mut self) {
        if D != 3 || !self.reduced.is_empty() {
            return;
        }
        let (n, periodic) = (self.levels[0].n, self.periodic);
        self.reduced = (0..D)
            .map(|f| hierarchy(n, periodic, std::array::from_fn(|k| k != f)))
            .collect();
        self.fill_reduced();
    }

    /// The reduced hierarchies' coefficients from the full one's finest level: its faces
    /// but those along f.
    fn fill_reduced(&mut self) {
        let fine = &self.levels[0];
        for (f, red) in self.reduced.iter_mut().enumerate() {
            for k in 0..D {
                if k == f {
                    red[0].cond[k].fill(0.0);
                } else {
                    red[0].cond[k].copy_from_slice(&fine.cond[k]);
                }
            }
            red[0].finish();
            rebuild_coarse(red);
        }
    }

    /// One V-cycle from level `l` down, of the levels' one problem (`L = f64`) or of
    /// their two paired ones (`L = [f64; 2]`, each with the same arithmetic as when it is
    /// cycled alone).
    fn vcycle<L: Lanes>(levels: &mut [Level<D>], l: usize, sweeps: usize) {
        let nl = levels.len();
        if l + 1 == nl {
            let lv = &mut levels[l];
            for _ in 0..20 {
                lv.smooth::<L>([0, 1]);
                lv.smooth::<L>([1, 0]);
            }
            return;
        }
        for _ in 0..sweeps {
            levels[l].smooth::<L>([0, 1]);
        }
        levels[l].residual::<L>();
        {
            let (lo, hi) = levels.split_at_mut(l + 1);
            let coarse = &mut hi[0];
            let (n, chunk) = (coarse.n, coarse.line_chunk());
            let (cx, cb, _) = L::vectors(coarse);
            cx.fill(L::ZERO);
            lo[l].restrict::<L>(n, chunk, cb);
        }
        Self::vcycle::<L>(levels, l + 1, sweeps);
        {
            let (lo, hi) = levels.split_at_mut(l + 1);
            let f = &mut lo[l];
            let cx = L::x(&hi[0]);
            let mut fx = std::mem::take(L::vectors(f).0);
            let (fdiag, fparent) = (&f.diag, &f.parent);
            let (chunk, parallel) = (f.line_chunk(), f.parallel());
            par::for_each_chunk_when(&mut fx, chunk, parallel, |ci, xs| {
                for (j, xv) in xs.iter_mut().enumerate() {
                    let fc = ci * chunk + j;
                    if fdiag[fc] != 0.0 {
                        *xv = xv.add(cx[fparent[fc] as usize]);
                    }
                }
            });
            *L::vectors(f).0 = fx;
        }
        for _ in 0..sweeps {
            levels[l].smooth::<L>([1, 0]);
        }
    }

    /// The squared corner solve's second V-cycle, from zero, on the first one's result
    /// (still modulated) times [`CORNER_WEIGHT`] times the diagonal: that result is the
    /// finest level's single problem (`lane` None) or lane `lane` of its pair.
    fn corner_again(levels: &mut [Level<D>], sweeps: usize, lane: Option<usize>) {
        let fine = &mut levels[0];
        let (x, x2, diag, b) = (&fine.x, &fine.x2, &fine.diag, &mut fine.b);
        par::for_each_chunk_of(b, CHUNK, |ci, out| {
            for (i, b) in out.iter_mut().enumerate() {
                let c = ci * CHUNK + i;
                *b = CORNER_WEIGHT * diag[c] * lane.map_or(x[c], |m| x2[c][m]);
            }
        });
        fine.x.fill(0.0);
        Self::vcycle::<f64>(levels, 0, sweeps);
    }

    /// z = M^-1 r by one V-cycle from zero.
    fn precondition(&mut self) {
        let fine = &mut self.levels[0];
        fine.b.copy_from_slice(&self.r);
        fine.x.fill(0.0);
        Self::vcycle::<f64>(&mut self.levels, 0, self.sweeps);
        self.z.copy_from_slice(&self.levels[0].x);
    }

    /// Finds which spurious modes (restricted to the active cells) the consistent operator
    /// `op` maps to zero: those whose every free node has all its 2^D cells (no free node
    /// on an open, non-periodic domain face). The solve keeps the right-hand side, the
    /// residual and the iterates orthogonal to them: a divergence along such a mode is one
    /// that no pressure corrects, and CG on it would diverge.
    pub fn set_null_space(&mut self, op: &mut Consistent<'_, D>) {
        let mask = std::mem::take(&mut self.mask);
        let mut basis = std::mem::take(&mut self.null);
        let mut found = 0;
        for s in &self.modes {
            if basis.len() == found {
                basis.push(vec![0.0; mask.len()]);
            }
            let (done, rest) = basis.split_at_mut(found);
            let w = &mut rest[0];
            for ((x, &sg), &m) in w.iter_mut().zip(s).zip(&mask) {
                *x = if m > 0.0 { sg } else { 0.0 };
            }
            remove_masked_mean(w, &mask);
            for q in done.iter() {
                let d = par::dot(q, w);
                w.iter_mut().zip(q).for_each(|(x, &y)| *x -= d * y);
            }
            let wn = par::dot(w, w).sqrt();
            if wn == 0.0 {
                continue;
            }
            // |A w| against the scale of A on w: the compact operator's diagonal (the same
            // V / (rho h^2) scale)
            op.apply(w, &mut self.q);
            let aw = par::dot(&self.q, &self.q).sqrt();
            let scale: f64 = w
                .iter()
                .zip(&mask)
                .map(|(x, d)| (x * d).powi(2))
                .sum::<f64>()
                .sqrt();
            if aw <= 1e-10 * scale {
                w.iter_mut().for_each(|x| *x /= wn);
                found += 1;
            }
        }
        self.mask = mask;
        self.null = basis;
        self.null_count = found;
    }

    /// z = P^-1 r for the consistent operator D M^-1 D^T: the compact V-cycle plus, for each
    /// spurious mode S, S V (S r). On a uniform periodic grid the symbol of D M^-1 D^T
    /// vanishes at the modes' wave numbers as well as at zero, where the compact
    /// Laplacian's is largest; the modulated solves supply the inverse there, and the
    /// preconditioned symbol lies in [1, 2] in 2D.
    ///
    /// In 3D the modes of two axes a, b (with f the third) are not isolated: (-1)^(a+b)
    /// g(f) is null for any g, and near the line of wave numbers (pi, pi) in (a, b), any
    /// in f, the symbol is cos^2(xi_f / 2) times the Laplacian's across a and b alone. The
    /// compact solve, with its coupling along f, is far too strong there, and CG's count
    /// grew with N (the 3D slab over its first millisecond: 13, 37, 68 iterations a step
    /// at 16, 32, 48 cells). So
    /// those three modes are solved on a reduced hierarchy each: the compact faces but
    /// those along f, coarsened across f only.
    ///
    /// Near the corner mode (-1)^(i+j+k) the symbol is of fourth order: with xi the wave
    /// number from the corner, about (xi_x^2 xi_y^2 + xi_y^2 xi_z^2 + xi_z^2 xi_x^2) / 4
    /// in the units where the compact Laplacian's is |xi|^2. One modulated V-cycle there
    /// leaves the preconditioned symbol at O(|xi|^2) near the corner, a condition number
    /// growing as N^2. So the corner mode is solved squared: S V (w V (S r)), with w
    /// [`CORNER_WEIGHT`] times the compact diagonal, symmetric and positive as V is; its
    /// symbol w / L^2 is of fourth order too. The first V-cycle runs paired with the plain
    /// solve, the second alone on the full hierarchy. On periodic grids, with every V
    /// replaced by its operator's inverse, the whole preconditioner's condition number is
    /// 35, 139 and 554 at N = 16, 32, 64 with one V-cycle for the corner and 5.9, 9.6 and
    /// 19 with the squared one (the rest near the corner along the lines of the modes of
    /// two axes, whose reduced solves do not see the coupling along the third axis fade
    /// there). `corner_squared = false` keeps one V-cycle, for comparison.
    ///
    /// The sum is symmetric as it stands (S is diagonal, and each V-cycle is symmetric
    /// where the red-black colouring is valid; on a level with an odd periodic axis the
    /// colour lists are walked in the same order before and after, a small asymmetry);
    /// the solve removes z's mean over the active cells afterwards. The modulated inputs and outputs
    /// keep their own means: removing them as well changed no iteration count (bush-model1
    /// at 64 cells, 8.896 CG iterations a step either way) and costs two reductions a solve.
    fn precondition_consistent(&mut self) {
        if self.modes.is_empty() || !self.modulated {
            self.precondition();
            return;
        }
        if self.levels[0].x2.is_empty() {
            // the paired vectors, on the first use of the consistent operator (the compact
            // projection never needs them)
            self.levels.iter_mut().for_each(Level::pair);
        }
        if self.reduced_modes {
            self.ensure_reduced();
        }
        let modes = std::mem::take(&mut self.modes);
        // problem 0 is the compact solve of r, problem j > 0 that of r modulated by mode
        // j - 1; those on the full hierarchy run two at a time side by side, and the sum
        // is taken in the order of the problems either way; then the modes of the
        // reduced hierarchies, one at a time
        let on = self.reduced_modes;
        let axis_of = |q: usize| self.mode_axis[q].filter(|_| on);
        let squared = self.corner.filter(|_| self.corner_squared);
        let mut full = [0usize; 1 << 3];
        assert!(
            modes.len() < full.len(),
            "at most 3 dimensions (2^D - D - 1 modes)"
        );
        let mut nfull = 1;
        for q in 0..modes.len() {
            if axis_of(q).is_none() {
                full[nfull] = q + 1;
                nfull += 1;
            }
        }
        let sign = |j: usize| if j > 0 { Some(&modes[j - 1]) } else { None };
        let mut t = 0;
        while t + 1 < nfull {
            let r = &self.r;
            let (sa, sb) = (sign(full[t]), &modes[full[t + 1] - 1]);
            let fine = &mut self.levels[0];
            par::for_each_chunk_of(&mut fine.b2, CHUNK, |ci, out| {
                for (i, b) in out.iter_mut().enumerate() {
                    let c = ci * CHUNK + i;
                    *b = [sa.map_or(r[c], |s| s[c] * r[c]), sb[c] * r[c]];
                }
            });
            fine.x2.fill([0.0; 2]);
            Self::vcycle::<[f64; 2]>(&mut self.levels, 0, self.consistent_sweeps);
            let first = t == 0;
            // the squared corner solve takes its first V-cycle's result (still modulated)
            // times the weight as the right-hand side of a second one
            let square = squared == Some(full[t + 1] - 1);
            let x2 = &self.levels[0].x2;
            par::for_each_chunk_of(&mut self.acc, CHUNK, |ci, out| {
                for (i, a) in out.iter_mut().enumerate() {
                    let c = ci * CHUNK + i;
                    let [x, y] = x2[c];
                    let xa = sa.map_or(x, |ga| ga[c] * x);
                    // (the sums associate as they did before the squared solve)
                    *a = match (first, square) {
                        (true, true) => xa,
                        (true, false) => xa + sb[c] * y,
                        (false, true) => *a + xa,
                        (false, false) => *a + xa + sb[c] * y,
                    };
                }
            });
            if square {
                Self::corner_again(&mut self.levels, self.consistent_sweeps, Some(1));
                let x = &self.levels[0].x;
                par::for_each_chunk_of(&mut self.acc, CHUNK, |ci, out| {
                    for (i, a) in out.iter_mut().enumerate() {
                        let c = ci * CHUNK + i;
                        *a += sb[c] * x[c];
                    }
                });
            }
            t += 2;
        }
        // the last problem of the full hierarchy alone, then each reduced one
        let single = (t < nfull)
            .then_some(full[t])
            .into_iter()
            .map(|j| (j, None));
        let reduced = (0..modes.len()).filter_map(|q| axis_of(q).map(|f| (q + 1, Some(f))));
        for (j, axis) in single.chain(reduced) {
            let s = sign(j);
            let levels = match axis {
                Some(f) => &mut self.reduced[f][..],
                None => &mut self.levels[..],
            };
            let fine = &mut levels[0];
            let r = &self.r;
            par::for_each_chunk_of(&mut fine.b, CHUNK, |ci, out| {
                for (i, b) in out.iter_mut().enumerate() {
                    let c = ci * CHUNK + i;
                    *b = s.map_or(r[c], |s| s[c] * r[c]);
                }
            });
            fine.x.fill(0.0);
            let sweeps = if axis.is_some() {
                self.reduced_sweeps
            } else {
                self.consistent_sweeps
            };
            Self::vcycle::<f64>(levels, 0, sweeps);
            if j > 0 && squared == Some(j - 1) {
                // the corner left alone (every mode on the full hierarchy)
                Self::corner_again(levels, sweeps, None);
            }
            let x = &levels[0].x;
            par::for_each_chunk_of(&mut self.acc, CHUNK, |ci, out| {
                for (i, a) in out.iter_mut().enumerate() {
                    let c = ci * CHUNK + i;
                    let v = s.map_or(x[c], |s| s[c] * x[c]);
                    *a = if j == 0 { v } else { *a + v };
                }
            });
        }
        self.modes = modes;
        // acc is written whole by the first pair before it is read, so its old values
        // (the last z) do not matter
        std::mem::swap(&mut self.z, &mut self.acc);
    }

    /// Solves A x = b (the system is singular with Neumann faces: b's mean over active cells
    /// is removed and x is returned with zero mean there). `x` is overwritten.
    pub fn solve(&mut self, b: &mut [f64], x: &mut [f64], tol: f64, max_iter: u32) -> SolveStats {
        self.solve_with(b, x, tol, max_iter, None, &[])
    }

    /// As [`Poisson::solve`], but for the operator `op` when given (the compact one is then
    /// only the preconditioner), and from the best combination of the `guesses` (at most
    /// [`MAX_GUESSES`]; none: from zero). The start is the Galerkin one: the combination
    /// x0 = sum c_k w_k whose error has the least A-norm, (W^T A W) c = W^T b, solved by
    /// a Cholesky factorisation that leaves out a guess adding less than `GUESS_DROP`
    /// of its own A-norm squared (zero guesses, repeats). It costs one product A w_k a
    /// guess; one guess alone is its optimal multiple. The tolerance stays relative to
    /// `||b||`, so a good start saves iterations without loosening the solve. A guess's
    /// parts in the null space (constants, spurious modes, inactive cells) change neither
    /// A w nor w . b, and `x` is deflated before it is returned (also where the start
    /// meets the tolerance), so guesses need no deflation.
    pub fn solve_with(
        &mut self,
        b: &mut [f64],
        x: &mut [f64],
        tol: f64,
        max_iter: u32,
        mut op: Option<&mut Consistent<'_, D>>,
        guesses: &[&[f64]],
    ) -> SolveStats {
        assert!(
            guesses.len() <= MAX_GUESSES && guesses.iter().all(|w| w.len() == x.len()),
            "Poisson::solve_with: at most {MAX_GUESSES} guesses, one value per cell each"
        );
        let mask = std::mem::take(&mut self.mask);
        let active = &mask;
        let remove_mean = |v: &mut [f64]| remove_masked_mean(v, active);
        let null = std::mem::take(&mut self.null);
        let n_null = if op.is_some() { self.null_count } else { 0 };
        let deflate = |v: &mut [f64]| {
            let mut removed = 0.0;
            remove_mean(v);
            for q in &null[..n_null] {
                let d = par::dot(q, v);
                removed += d * d;
                v.iter_mut().zip(q).for_each(|(x, &y)| *x -= d * y);
            }
            removed
        };
        remove_mean(b);
        let b_full = par::dot(b, b).sqrt();
        let null_share = if b_full > 0.0 {
            deflate(b).sqrt() / b_full
        } else {
            0.0
        };
        let bnorm = par::dot(b, b).sqrt();
        // nothing left once the null modes are off (or only their round-off: CG cannot
        // reduce that below a tolerance relative to itself)
        if bnorm <= DEFLATED_ROUND_OFF * b_full {
            x.fill(0.0);
            self.mask = mask;
            self.null = null;
            return SolveStats {
                iterations: 0,
                relative_residual: 0.0,
                null_share,
            };
        }
        if !guesses.is_empty() {
            let k = guesses.len();
            let mut aw = std::mem::take(&mut self.guess_products);
            aw.resize(k.max(aw.len()), vec![]);
            for (w, a) in guesses.iter().zip(aw.iter_mut()) {
                a.resize(x.len(), 0.0);
                match op.as_deref_mut() {
                    Some(o) => o.apply(w, a),
                    None => self.levels[0].apply(w, a),
                }
            }
            let c = galerkin_weights(guesses, &aw[..k], b);
            // x0 = W c and r0 = b - (A W) c, and r0 . r0, in one pass
            let (r, aws) = (&mut self.r, &aw[..k]);
            let rr = par::update_and_sum(x, r, |ci, xs, rs| {
                let c0 = ci * CHUNK;
                let bs = &b[c0..c0 + xs.len()];
                xs.fill(0.0);
                rs.copy_from_slice(bs);
                for (j, &cj) in c[..k].iter().enumerate() {
                    if cj == 0.0 {
                        continue;
                    }
                    let (ws, as_) = (&guesses[j][c0..c0 + xs.len()], &aws[j][c0..c0 + xs.len()]);
                    for i in 0..xs.len() {
                        xs[i] += cj * ws[i];
                        rs[i] -= cj * as_[i];
                    }
                }
                par::chunk_dot(rs, rs)
            });
            self.guess_products = aw;
            let rn = rr.sqrt();
            if rn <= tol * bnorm {
                // the start is the answer: cleaned as CG's is at the end (its mean and
                // inactive cells, and spurious modes, where the active cells or the modes
                // moved since the guesses were solved)
                deflate(x);
                self.mask = mask;
                self.null = null;
                return SolveStats {
                    iterations: 0,
                    relative_residual: rn / bnorm,
                    null_share,
                };
            }
        } else {
            x.fill(0.0);
            self.r.copy_from_slice(b);
        }
        let consistent = op.is_some();
        if consistent {
            self.precondition_consistent();
        } else {
            self.precondition();
        }
        let mut rz = mean_free_dot(&mut self.z, &self.r, active);
        self.p.copy_from_slice(&self.z);
        let mut stats = SolveStats {
            iterations: 0,
            relative_residual: 1.0,
            null_share,
        };
        for it in 1..=max_iter {
            match op.as_deref_mut() {
                Some(o) => o.apply(&self.p, &mut self.q),
                None => self.levels[0].apply(&self.p, &mut self.q),
            }
            let pq: f64 = par::dot(&self.p, &self.q);
            if pq <= 0.0 {
                break;
            }
            let alpha = rz / pq;
            // the update of x and r, and r.r, in one pass
            let (pv, qv) = (&self.p, &self.q);
            let rn = par::update_and_sum(x, &mut self.r, |ci, xs, rs| {
                let c0 = ci * CHUNK;
                let (ps, qs) = (&pv[c0..c0 + xs.len()], &qv[c0..c0 + xs.len()]);
                for i in 0..xs.len() {
                    xs[i] += alpha * ps[i];
                    rs[i] -= alpha * qs[i];
                }
                par::chunk_dot(rs, rs)
            })
            .sqrt();
            stats = SolveStats {
                iterations: it,
                relative_residual: rn / bnorm,
                null_share,
            };
            if rn <= tol * bnorm {
                break;
            }
            if consistent {
                self.precondition_consistent();
            } else {
                self.precondition();
            }
            // the null modes' part of z is not removed: r is orthogonal to them, so it
            // changes neither r.z nor A p, and x is deflated at the end
            let rz_new = mean_free_dot(&mut self.z, &self.r, active);
            let beta = rz_new / rz;
            rz = rz_new;
            self.p
                .par_chunks_mut(CHUNK)
                .zip(self.z.par_chunks(CHUNK))
                .for_each(|(ps, zs)| {
                    for i in 0..ps.len() {
                        ps[i] = zs[i] + beta * ps[i];
                    }
                });
        }
        deflate(x);
        self.mask = mask;
        self.null = null;
        stats
    }

    /// Applies the fine operator (for tests and residual checks).
    pub fn apply_fine(&self, x: &[f64], y: &mut [f64]) {
        self.levels[0].apply(x, y);
    }

    /// Conductance of the + face along k of every fine cell (0 at a wall or a face whose
    /// nodes are all constrained), as the compact operator uses it.
    pub fn face_conductance(&self, k: usize) -> &[f64] {
        &self.levels[0].cond[k]
    }
}

/// Entries of [`galerkin_weights`]' one pass: for each guess i, w_i . b and then
/// w_i . A w_j for j <= i (row i starts at i (i + 3) / 2).
const GRAM_SUMS: usize = MAX_GUESSES * (MAX_GUESSES + 3) / 2;

/// The weights c of the Galerkin start: (W^T A W) c = W^T b for the guesses `w` and their
/// products `aw` = A w, by Cholesky in the guesses' order; a guess whose pivot is at most
/// [`GUESS_DROP`] times its diagonal (or not positive) gets weight 0 and no column.
fn galerkin_weights(w: &[&[f64]], aw: &[Vec<f64>], b: &[f64]) -> [f64; MAX_GUESSES] {
    let k = w.len();
    // w_i . b and the lower triangle of w_i . A w_j, in one pass over the arrays
    let sums = par::sum_ranges_array::<GRAM_SUMS, _>(b.len(), |range| {
        let mut s = [0.0; GRAM_SUMS];
        let bs = &b[range.clone()];
        for i in 0..k {
            let wi = &w[i][range.clone()];
            let row = i * (i + 3) / 2;
            s[row] = par::chunk_dot(wi, bs);
            for j in 0..=i {
                s[row + 1 + j] = par::chunk_dot(wi, &aw[j][range.clone()]);
            }
        }
        s
    });
    let mut g = [[0.0; MAX_GUESSES]; MAX_GUESSES];
    let mut wb = [0.0; MAX_GUESSES];
    for i in 0..k {
        let row = i * (i + 3) / 2;
        wb[i] = sums[row];
        for j in 0..=i {
            g[i][j] = sums[row + 1 + j];
        }
    }
    // lower factor l over the kept guesses: l l^T = g on them
    let mut l = [[0.0; MAX_GUESSES]; MAX_GUESSES];
    let mut keep = [false; MAX_GUESSES];
    for j in 0..k {
        let d = g[j][j]
            - (0..j)
                .filter(|&m| keep[m])
                .map(|m| l[j][m] * l[j][m])
                .sum::<f64>();
        // also false for a NaN: such a guess is left out
        if !(g[j][j] > 0.0 && d > GUESS_DROP * g[j][j]) {
            continue;
        }
        keep[j] = true;
        l[j][j] = d.sqrt();
        for i in j + 1..k {
            let s = g[i][j]
                - (0..j)
                    .filter(|&m| keep[m])
                    .map(|m| l[i][m] * l[j][m])
                    .sum::<f64>();
            l[i][j] = s / l[j][j];
        }
    }
    let mut y = [0.0; MAX_GUESSES];
    for i in (0..k).filter(|&i| keep[i]) {
        let s = wb[i]
            - (0..i)
                .filter(|&m| keep[m])
                .map(|m| l[i][m] * y[m])
                .sum::<f64>();
        y[i] = s / l[i][i];
    }
    let mut c = [0.0; MAX_GUESSES];
    for i in (0..k).rev().filter(|&i| keep[i]) {
        let s = y[i]
            - (i + 1..k)
                .filter(|&m| keep[m])
                .map(|m| l[m][i] * c[m])
                .sum::<f64>();
        c[i] = s / l[i][i];
    }
    c
}

/// Removes from `z` its mean over the cells where `mask` > 0 (zeroing it elsewhere), and
/// returns r.z: the bits of [`remove_masked_mean`] then [`par::dot`], with the second
/// pass over z and the dot in one.
fn mean_free_dot(z: &mut [f64], r: &[f64], mask: &[f64]) -> f64 {
    assert!(r.len() == z.len() && mask.len() == z.len());
    let m = masked_mean(z, mask);
    par::update_and_sum1(z, |ci, zs| {
        let c0 = ci * CHUNK;
        let (am, rs) = (&mask[c0..c0 + zs.len()], &r[c0..c0 + zs.len()]);
        subtract_masked(zs, am, m);
        par::chunk_dot(rs, zs)
    })
}

/// The mean of `v` over the cells where `mask` > 0.
fn masked_mean(v: &[f64], mask: &[f64]) -> f64 {
    let (s, n) = par::masked_sum(v, mask);
    s / n.max(1) as f64
}

/// `xs - m` where `mask` > 0, 0 elsewhere (one chunk).
#[inline]
fn subtract_masked(xs: &mut [f64], mask: &[f64], m: f64) {
    for (x, &a) in xs.iter_mut().zip(mask) {
        *x = if a > 0.0 { *x - m } else { 0.0 };
    }
}

/// Removes from `v` its mean over the cells where `mask` > 0 and zeroes it elsewhere.
fn remove_masked_mean(v: &mut [f64], mask: &[f64]) {
    let m = masked_mean(v, mask);
    v.par_chunks_mut(CHUNK)
        .zip(mask.par_chunks(CHUNK))
        .for_each(|(xs, am)| subtract_masked(xs, am, m));
}

/// Adds to the face Courant numbers per unit time (`u / h_k` on the + face of each cell)
/// the face velocity of a compact pressure correction `dp` applied with the kick `kick`:
/// `kick cond (dp_c - dp_n) / V`. Added to the face means of the predicted velocity, it
/// makes face fluxes whose divergence is the compact equation's residual: what the
/// material transport needs to keep volumes, where the nodal Q1 velocity of the
/// approximate projection is not divergence-free.
pub fn add_correction_flux<const D: usize>(
    grid: &Grid<D>,
    poisson: &Poisson<D>,
    dp: &[f64],
    kick: f64,
    cour: &mut [Vec<f64>],
) {
    for k in 0..D {
        let cond = poisson.face_conductance(k);
        for c in 0..grid.ncells {
            if cond[c] == 0.0 {
                continue;
            }
            let ijk = grid.cell_ijk(c);
            let n = grid
                .cell_neighbour(ijk, k, 1)
                .expect("a face with conductance has a neighbour");
            cour[k][c] += kick * cond[c] * (dp[c] - dp[n]) / grid.vol;
        }
    }
}

/// Adds the nodal force of a cell pressure field `p`, sum over cells of
/// p_c V grad N_a(centre) (the pressure part of the momentum assembly), to `f`.
pub fn add_pressure_force<const D: usize>(grid: &Grid<D>, p: &[f64], f: &mut [Vec<f64>; D]) {
    for (c, &pc) in p.iter().enumerate().take(grid.ncells) {
        if pc == 0.0 {
            continue;
        }
        let pv = pc * grid.vol;
        let nodes = grid.cell_nodes(grid.cell_ijk(c));
        for a in 0..Grid::<D>::NODES {
            for i in 0..D {
                f[i][nodes[a]] += pv * grid.dn_c[a][i];
            }
        }
    }
}

/// Volume-integrated Q1 divergence of the nodal velocity in every cell, into `div`.
pub fn divergence<const D: usize>(grid: &Grid<D>, v: &[Vec<f64>; D], div: &mut [f64]) {
    assert!(
        v.iter().all(|vk| vk.len() == grid.nnodes) && div.len() == grid.ncells,
        "divergence: one velocity per node and one value per cell"
    );
    let (noff, _) = grid.corner_offsets();
    let n0 = grid.n[0];
    // sum over the cell's nodes a and axes k of v_k(a) dN_a/dx_k at the centre, times V
    let cell = |nodes: &[usize; MAX_NODES]| {
        let mut s = 0.0;
        for a in 0..Grid::<D>::NODES {
            for k in 0..D {
                s += v[k][nodes[a]] * grid.dn_c[a][k];
            }
        }
        s * grid.vol
    };
    par::for_each_chunk(div, |ci, ds| {
        let start = ci * CHUNK;
        let end = start + ds.len();
        let mut c = start;
        // runs of cells along one line of axis 0: those whose nodes do not wrap across a
        // periodic face lie at fixed offsets from the first node, in contiguous loads;
        // the others take their nodes from the grid. Same sum in the same order either way.
        while c < end {
            let ijk = grid.cell_ijk(c);
            let line_end = c - ijk[0] + n0;
            let run_end = line_end.min(end);
            let wraps = (1..D).any(|k| grid.periodic[k] && ijk[k] + 1 == grid.nn[k]);
            let fast_end = if wraps {
                c
            } else if grid.periodic[0] && run_end == line_end {
                run_end - 1
            } else {
                run_end
            };
            if fast_end > c {
                let base = grid.node_index(ijk);
                for (j, d) in ds[c - start..fast_end - start].iter_mut().enumerate() {
                    let mut s = 0.0;
                    for a in 0..Grid::<D>::NODES {
                        for k in 0..D {
                            // SAFETY: the cell's nodes do not wrap, so base + j + noff[a]
                            // is a node of the grid
                            s += unsafe { *v[k].get_unchecked(base + j + noff[a]) }
                                * grid.dn_c[a][k];
                        }
                    }
                    *d = s * grid.vol;
                }
            }
            if fast_end < run_end {
                let mut rest = grid.cell_ijk(fast_end);
                for d in &mut ds[fast_end - start..run_end - start] {
                    *d = cell(&grid.cell_nodes(rest));
                    grid.next_cell(&mut rest);
                }
            }
            c = run_end;
        }
    });
}

/// Norms of the divergence: (max |div v|, L2 RMS of div v) in 1/s over the cells where
/// `active` > 0 (those in the pressure equation, i.e. with free nodes).
pub fn divergence_norms<const D: usize>(grid: &Grid<D>, div: &[f64], active: &[f64]) -> (f64, f64) {
    let mut mx: f64 = 0.0;
    let mut s2 = 0.0;
    let mut n = 0usize;
    for (d, &a) in div.iter().zip(active) {
        if a > 0.0 {
            let x = d / grid.vol;
            mx = mx.max(x.abs());
            s2 += x * x;
            n += 1;
        }
    }
    (mx, (s2 / n.max(1) as f64).sqrt())
}

/// The consistent projection operator A = D M^-1 D^T of the Q1-P0 pair (D the cell
/// divergence of nodal velocities, D^T the nodal pressure force, M the lumped mass on free
/// nodes), applied matrix-free. Its null space holds the constants and the checkerboards;
/// the right-hand side D v* is orthogonal to it.
pub struct Consistent<'a, const D: usize> {
    grid: &'a Grid<D>,
    work: &'a Work<D>,
    g: Vec<Vec<f64>>,
}

impl<'a, const D: usize> Consistent<'a, D> {
    /// The operator of the current mass and node kinds.
    pub fn new(grid: &'a Grid<D>, work: &'a Work<D>) -> Self {
        Self::with_scratch(grid, work, vec![])
    }

    /// The same, with nodal scratch from an earlier operator (resized as needed), so that
    /// a step allocates nothing.
    pub fn with_scratch(grid: &'a Grid<D>, work: &'a Work<D>, mut g: Vec<Vec<f64>>) -> Self {
        g.resize(D, vec![]);
        for gk in g.iter_mut() {
            gk.resize(grid.nnodes, 0.0);
        }
        Consistent { grid, work, g }
    }

    /// Gives the scratch back.
    pub fn into_scratch(self) -> Vec<Vec<f64>> {
        self.g
    }

    /// y = D M^-1 D^T x: each free node gathers the pressure force of its cells (in a
    /// fixed order, so that the bits do not depend on the thread count), divided by its
    /// mass; then the cell divergence.
    pub fn apply(&mut self, x: &[f64], y: &mut [f64]) {
        let grid = self.grid;
        let work = self.work;
        assert!(
            x.len() == grid.ncells && y.len() == grid.ncells,
            "Consistent::apply: one value per cell"
        );
        let out: [SharedMut; D] = std::array::from_fn(|k| SharedMut(self.g[k].as_mut_ptr()));
        let (_, coff) = grid.corner_offsets();
        let nn0 = grid.nn[0];
        // the pressure force gathered at node a, over its mass
        let per_mass = |a: usize, mut g: [f64; D]| -> [f64; D] {
            let s = grid.vol / work.mass[a];
            for gk in g.iter_mut() {
                *gk *= s;
            }
            g
        };
        // the same for a free node through the grid's tables (0 on a constrained one)
        let tabulated = |a: usize, ijk: [usize; D]| -> [f64; D] {
            let mut g = [0.0; D];
            if work.kind[a] != FREE {
                return g;
            }
            let (pairs, np) = grid.corner_cells(ijk);
            for &(c, o) in &pairs[..np] {
                let xc = x[c];
                for k in 0..D {
                    g[k] += xc * grid.dn_c[o][k];
                }
            }
            per_mass(a, g)
        };
        par::for_each_range(grid.nnodes, |range| {
            let mut a = range.start;
            // runs of nodes along a line of axis 0: those with all 2^D cells and none
            // across a periodic wrap read them at fixed offsets (in decreasing corner
            // number, increasing cell index, as corner_cells lists them); the others
            // through the tables. The same sums either way.
            while a < range.end {
                let ijk = grid.node_ijk(a);
                let line_end = (a - ijk[0] + nn0).min(range.end);
                let inner = (1..D).all(|k| ijk[k] >= 1 && ijk[k] < grid.n[k]);
                // nodes with 1 <= i < n0 on an inner line
                let (lo, hi) = if inner {
                    let first = a - ijk[0];
                    (
                        (first + 1).max(a).min(line_end),
                        (first + grid.n[0]).min(line_end),
                    )
                } else {
                    (line_end, line_end)
                };
                let put = |a: usize, g: [f64; D]| {
                    for k in 0..D {
                        // SAFETY: each node is written by its own block only
                        unsafe { out[k].write(a, g[k]) };
                    }
                };
                let mut t = ijk;
                for b in a..lo {
                    put(b, tabulated(b, t));
                    grid.next_node(&mut t);
                }
                if lo < hi {
                    let base0 = grid.cell_index(grid.node_ijk(lo));
                    for b in lo..hi {
                        let mut g = [0.0; D];
                        if work.kind[b] == FREE {
                            let base = base0 + (b - lo);
                            for o in (0..Grid::<D>::NODES).rev() {
                                // SAFETY: all 2^D cells of the node exist and none wraps
                                let xc = unsafe { *x.get_unchecked(base - coff[o]) };
                                for k in 0..D {
                                    g[k] += xc * grid.dn_c[o][k];
                                }
                            }
                            g = per_mass(b, g);
                        }
                        put(b, g);
                    }
                }
                let rest = hi.max(lo);
                if rest < line_end {
                    let mut t = grid.node_ijk(rest);
                    for b in rest..line_end {
                        put(b, tabulated(b, t));
                        grid.next_node(&mut t);
                    }
                }
                a = line_end;
            }
        });
        let g: &[Vec<f64>; D] = self.g.as_slice().try_into().expect("D nodal arrays");
        divergence(grid, g, y);
    }
}

/// Relative size, against the right-hand side before deflation, below which what is left
/// after it is round-off.
const DEFLATED_ROUND_OFF: f64 = 1e-12;

/// Relative size below which the discrete divergence is taken as round-off of its terms.
const ROUND_OFF: f64 = 1e-13;

/// One SMAC projection: solves for the pressure correction (from the best combination of
/// `guesses`, see [`Poisson::solve_with`]; none: from zero) into `dp`, corrects free nodes, adds the correction to `p`. With `consistent`, the equation is the Q1-P0 one (D M^-1 D^T, with the
/// compact Laplacian as preconditioner), so the corrected velocity has no discrete
/// divergence; otherwise the compact Laplacian itself. Returns the solver statistics.
#[allow(clippy::too_many_arguments)]
pub fn project<const D: usize>(
    grid: &Grid<D>,
    poisson: &mut Poisson<D>,
    work: &Work<D>,
    v: &mut [Vec<f64>; D],
    p: &mut [f64],
    dp: &mut [f64],
    rhs: &mut [f64],
    dt: f64,
    tol: f64,
    max_iter: u32,
    consistent: bool,
    guesses: &[&[f64]],
) -> SolveStats {
    divergence(grid, v, rhs);
    // a divergence at the round-off of its own terms (|v| V / h per cell) has nothing to
    // project: the consistent operator's CG cannot reduce noise that lies in its null
    // space (it breaks down), and the compact one would only stir it
    let vmax = v.iter().map(|vk| par::max_abs(vk)).fold(0.0f64, f64::max);
    let terms = vmax * grid.vol / grid.h_min() * (grid.ncells as f64).sqrt();
    if par::dot(rhs, rhs).sqrt() <= ROUND_OFF * terms {
        dp.fill(0.0);
        return SolveStats::default();
    }
    for r in rhs.iter_mut() {
        *r = -*r / dt;
    }
    let stats = if consistent {
        let scratch = std::mem::take(&mut poisson.node_scratch);
        let mut op = Consistent::with_scratch(grid, work, scratch);
        poisson.set_null_space(&mut op);
        let st = poisson.solve_with(rhs, dp, tol, max_iter, Some(&mut op), guesses);
        poisson.node_scratch = op.into_scratch();
        st
    } else {
        poisson.solve_with(rhs, dp, tol, max_iter, None, guesses)
    };
    // v_a += dt / m_a * sum_c dp_c V grad N_a(centre): each free node gathers its cells
    // in increasing index (the order of a scatter loop over cells), in parallel
    let out: [SharedMut; D] = std::array::from_fn(|k| SharedMut(v[k].as_mut_ptr()));
    let dp_r = &*dp;
    par::for_each_range(grid.nnodes, |range| {
        let mut ijk = grid.node_ijk(range.start);
        for a in range {
            if work.kind[a] == FREE {
                let (pairs, np) = grid.corner_cells(ijk);
                for &(c, o) in &pairs[..np] {
                    let d = dp_r[c];
                    if d == 0.0 {
                        continue;
                    }
                    let s = dt * d * grid.vol / work.mass[a];
                    for k in 0..D {
                        // SAFETY: each node is read and written by its own block only
                        unsafe { out[k].write(a, out[k].read(a) + s * grid.dn_c[o][k]) };
                    }
                }
            }
            grid.next_node(&mut ijk);
        }
    });
    par::for_each_chunk(p, |ci, ps| {
        for (pc, d) in ps.iter_mut().zip(&dp_r[ci * CHUNK..]) {
            if *d != 0.0 {
                *pc += d;
            }
        }
    });
    stats
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Largest |a - b| over two vectors.
    fn max_diff(a: &[f64], b: &[f64]) -> f64 {
        a.iter()
            .zip(b)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max)
    }

    /// Deterministic values in [-1, 1).
    fn noise(n: usize, seed: u64) -> Vec<f64> {
        crate::bench::lcg_values(n, seed)
    }

    /// The Galerkin weights solve (W^T A W) c = W^T b: checked against Gaussian
    /// elimination of the same small system (A diagonal and positive), with a zero guess
    /// and a repeated one among the guesses, which get weight 0 and leave the others'
    /// weights those of the system without them.
    #[test]
    fn galerkin_weights_solve_the_small_system() {
        let n = 3000;
        let d: Vec<f64> = noise(n, 1).iter().map(|x| 1.5 + x).collect();
        let w1 = noise(n, 2);
        let w2 = noise(n, 3);
        let w3: Vec<f64> = noise(n, 4)
            .iter()
            .zip(&w1)
            .map(|(a, b)| a + 0.5 * b)
            .collect();
        let zero = vec![0.0; n];
        let b = noise(n, 5);
        let times_a = |w: &[f64]| -> Vec<f64> { w.iter().zip(&d).map(|(x, a)| x * a).collect() };
        let ws: [&[f64]; 5] = [&w1, &zero, &w2, &w1, &w3];
        let aw: Vec<Vec<f64>> = ws.iter().map(|w| times_a(w)).collect();
        let c = galerkin_weights(&ws, &aw, &b);
        assert_eq!((c[1], c[3]), (0.0, 0.0), "{c:?}");
        // the 3 x 3 system of w1, w2, w3 by elimination
        let indep = [&w1, &w2, &w3];
        let dot = |x: &[f64], y: &[f64]| x.iter().zip(y).map(|(a, b)| a * b).sum::<f64>();
        let mut m = [[0.0; 4]; 3];
        for i in 0..3 {
            for j in 0..3 {
                m[i][j] = dot(indep[i], &times_a(indep[j]));
            }
            m[i][3] = dot(indep[i], &b);
        }
        for p in 0..3 {
            for i in p + 1..3 {
                let f = m[i][p] / m[p][p];
                for j in p..4 {
                    m[i][j] -= f * m[p][j];
                }
            }
        }
        let mut want = [0.0; 3];
        for i in (0..3).rev() {
            let s: f64 = (i + 1..3).map(|j| m[i][j] * want[j]).sum();
            want[i] = (m[i][3] - s) / m[i][i];
        }
        for (got, want) in [c[0], c[2], c[4]].iter().zip(want) {
            assert!(
                (got - want).abs() < 1e-12 * want.abs().max(1.0),
                "{c:?} against {want:?}"
            );
        }
    }

    /// A solution in the span of the guesses is found without an iteration (the start
    /// is the Galerkin one, so it recovers x = w1 - w2 from guesses w1 = x + y + 5 and
    /// w2 = y, which neither guess nor its best multiple is), returned with zero mean as
    /// a solve from zero is (the constant 5 lies in the null space, which the start does
    /// not see), and a start from the best multiple of one poor guess is never worse
    /// than from zero.
    #[test]
    fn a_solution_in_the_span_of_the_guesses_takes_no_iteration() {
        let n = 32;
        let h = 1.0 / n as f64;
        let grid = Grid::<2>::new([n, n], [h, h], [0.0, 0.0], [false, false]);
        let rho: Vec<f64> = (0..grid.ncells)
            .map(|c| if c % 7 < 3 { 1000.0 } else { 1.0 })
            .collect();
        let kind = vec![FREE; grid.nnodes];
        let mut ps = Poisson::new(&grid);
        ps.set_coefficients(&grid, &rho, &kind);
        let b0: Vec<f64> = (0..grid.ncells)
            .map(|c| {
                let x = grid.cell_centre(grid.cell_ijk(c));
                (3.0 * x[0]).sin() * (2.0 * x[1]).cos() + x[0]
            })
            .collect();
        let mut b = b0.clone();
        let mut x = vec![0.0; grid.ncells];
        let cold = ps.solve(&mut b, &mut x, 1e-12, 200);
        assert!(
            cold.relative_residual < 1e-12 && cold.iterations > 3,
            "{cold:?}"
        );
        let y = noise(grid.ncells, 7);
        let w1: Vec<f64> = x.iter().zip(&y).map(|(a, b)| a + b + 5.0).collect();
        let mut b = b0.clone();
        let mut x2 = vec![0.0; grid.ncells];
        let st = ps.solve_with(&mut b, &mut x2, 1e-8, 200, None, &[&w1, &y]);
        assert_eq!(st.iterations, 0, "{st:?}");
        assert!(st.relative_residual < 1e-8, "{st:?}");
        let err = max_diff(&x, &x2);
        let xmax = x.iter().map(|v| v.abs()).fold(0.0, f64::max);
        assert!(err < 1e-8 * xmax, "{err} against {xmax}");
        // one guess alone: it needs iterations, but no more than from zero
        let mut b = b0.clone();
        let mut x3 = vec![0.0; grid.ncells];
        let one = ps.solve_with(&mut b, &mut x3, 1e-12, 200, None, &[&w1]);
        assert!(
            one.iterations > 0 && one.iterations <= cold.iterations,
            "{one:?} {cold:?}"
        );
    }

    /// MG-PCG on a variable-coefficient Neumann problem converges to the tolerance in few
    /// iterations, independently of the resolution, and the solution satisfies A x = b.
    #[test]
    fn mgpcg_converges_with_contrast() {
        let mut its = vec![];
        for n in [32usize, 64] {
            let h = 1.0 / n as f64;
            let grid = Grid::<2>::new([n, n], [h, h], [0.0, 0.0], [false, false]);
            let mut rho = vec![1.0; grid.ncells];
            for c in 0..grid.ncells {
                let x = grid.cell_centre(grid.cell_ijk(c));
                if (x[0] - 0.5).powi(2) + (x[1] - 0.5).powi(2) < 0.09 {
                    rho[c] = 1000.0;
                }
            }
            let mut kind = vec![FREE; grid.nnodes];
            for a in 0..grid.nnodes {
                let ijk = grid.node_ijk(a);
                if ijk[0] == 0 || ijk[1] == 0 || ijk[0] == n || ijk[1] == n {
                    kind[a] = crate::fields::FIXED;
                }
            }
            let mut ps = Poisson::new(&grid);
            ps.set_coefficients(&grid, &rho, &kind);
            let mut b: Vec<f64> = (0..grid.ncells)
                .map(|c| {
                    let x = grid.cell_centre(grid.cell_ijk(c));
                    (3.0 * x[0]).sin() * (2.0 * x[1]).cos() + x[0]
                })
                .collect();
            let mut x = vec![0.0; grid.ncells];
            let st = ps.solve(&mut b, &mut x, 1e-10, 100);
            assert!(st.relative_residual < 1e-10, "{st:?}");
            let mut y = vec![0.0; grid.ncells];
            ps.apply_fine(&x, &mut y);
            let err = max_diff(&y, &b);
            let bmax = b.iter().map(|v| v.abs()).fold(0.0, f64::max);
            assert!(err < 1e-8 * bmax);
            its.push(st.iterations);
        }
        // mesh-independent convergence (within a few iterations)
        assert!(its[1] <= its[0] + 6, "{its:?}");
        assert!(its[1] < 40, "{its:?}");
    }

    /// The paired V-cycle (two problems on the same coefficients at once, interleaved per
    /// cell, as the consistent operator's preconditioner runs its compact and modulated
    /// solves) gives each problem exactly the bits of a V-cycle of its own, on a grid with
    /// walls, a periodic axis, an odd count and a 1000:1 contrast (the strided and the
    /// tabulated paths both, and the colour lists of the odd periodic coarse levels).
    #[test]
    fn paired_vcycle_matches_two_single_ones() {
        let (nx, ny) = (37usize, 24usize);
        let grid = Grid::<2>::new(
            [nx, ny],
            [1.0 / 37.0, 1.0 / 24.0],
            [0.0, 0.0],
            [false, true],
        );
        let rho: Vec<f64> = (0..grid.ncells)
            .map(|c| {
                let x = grid.cell_centre(grid.cell_ijk(c));
                if (x[0] - 0.4).powi(2) + (x[1] - 0.5).powi(2) < 0.09 {
                    1000.0
                } else {
                    1.0
                }
            })
            .collect();
        let work = Work::<2>::new(&grid);
        let mut ps = Poisson::new(&grid);
        ps.set_coefficients(&grid, &rho, &work.kind);
        let rhs = |k: f64| -> Vec<f64> {
            (0..grid.ncells)
                .map(|c| ((c as f64) * k).sin() + 0.3 * ((c * c) as f64 * 1e-3).cos())
                .collect()
        };
        let (b0, b1) = (rhs(0.37), rhs(1.91));
        let single = |ps: &mut Poisson<2>, b: &[f64]| {
            ps.levels[0].b.copy_from_slice(b);
            ps.levels[0].x.fill(0.0);
            Poisson::vcycle::<f64>(&mut ps.levels, 0, ps.sweeps);
            ps.levels[0].x.clone()
        };
        let (x0, x1) = (single(&mut ps, &b0), single(&mut ps, &b1));
        ps.levels.iter_mut().for_each(Level::pair);
        for (p, (&u, &v)) in ps.levels[0].b2.iter_mut().zip(b0.iter().zip(&b1)) {
            *p = [u, v];
        }
        ps.levels[0].x2.fill([0.0; 2]);
        Poisson::vcycle::<[f64; 2]>(&mut ps.levels, 0, ps.sweeps);
        assert!(x0.iter().any(|&v| v != 0.0));
        let lane = |m: usize| -> Vec<f64> { ps.levels[0].x2.iter().map(|p| p[m]).collect() };
        let same = |a: &[f64], b: &[f64]| a.iter().zip(b).all(|(p, q)| p.to_bits() == q.to_bits());
        assert!(same(&lane(0), &x0), "first problem");
        assert!(same(&lane(1), &x1), "second problem");
    }

    /// The consistent preconditioner, which runs its compact and modulated solves two at a
    /// time side by side, gives the bits of the same solves one by one summed in order
    /// (z = V r + sum over the modes S of S (V_S (S r)), V_S the full V-cycle or, for the
    /// 3D modes of two axes, that of the reduced operator): in 2D (one mode, one pair)
    /// and in 3D (four modes: the corner one paired with the plain solve and then solved
    /// again on its result times the weight, the three of two axes each alone on its
    /// reduced hierarchy; and with every mode on the full hierarchy, or all but one where
    /// a periodic count is odd, the corner squared wherever it falls).
    #[test]
    fn consistent_preconditioner_matches_its_solves_one_by_one() {
        // `reduced_modes`, and how many modes then run on a reduced hierarchy
        fn check<const D: usize>(grid: Grid<D>, reduced_modes: bool, reduced: usize) {
            let rho: Vec<f64> = (0..grid.ncells)
                .map(|c| if c % 13 < 4 { 1000.0 } else { 1.0 })
                .collect();
            let mut work = Work::<D>::new(&grid);
            for a in (0..grid.nnodes).step_by(17) {
                work.kind[a] = crate::fields::FIXED;
            }
            let mut ps = Poisson::new(&grid);
            ps.reduced_modes = reduced_modes;
            ps.set_coefficients(&grid, &rho, &work.kind);
            let r: Vec<f64> = (0..grid.ncells)
                .map(|c| ((c * 7) as f64 * 0.11).sin())
                .collect();
            ps.r.copy_from_slice(&r);
            ps.precondition_consistent();
            let z = ps.z.clone();
            // on the full hierarchy or on a reduced one
            let solve = |ps: &mut Poisson<D>, b: &[f64], axis: Option<usize>| {
                let (levels, sweeps) = match axis {
                    Some(f) => (&mut ps.reduced[f][..], ps.reduced_sweeps),
                    None => (&mut ps.levels[..], ps.consistent_sweeps),
                };
                levels[0].b.copy_from_slice(b);
                levels[0].x.fill(0.0);
                Poisson::vcycle::<f64>(levels, 0, sweeps);
                levels[0].x.clone()
            };
            let mut acc = solve(&mut ps, &r, None);
            // the full hierarchy's modes first, then the reduced ones, each in mode order
            let on = ps.reduced_modes;
            let axis_of = |ps: &Poisson<D>, q: usize| ps.mode_axis[q].filter(|_| on);
            let order: Vec<usize> = (0..ps.modes.len())
                .filter(|&q| axis_of(&ps, q).is_none())
                .chain((0..ps.modes.len()).filter(|&q| axis_of(&ps, q).is_some()))
                .collect();
            assert_eq!(
                order.iter().filter(|&&q| axis_of(&ps, q).is_some()).count(),
                reduced
            );
            for q in order {
                let s = ps.modes[q].clone();
                let b: Vec<f64> = r.iter().zip(&s).map(|(a, g)| g * a).collect();
                let axis = axis_of(&ps, q);
                let mut x = solve(&mut ps, &b, axis);
                if Some(q) == ps.corner {
                    // the squared corner solve: again, on the first one's result times
                    // the weight
                    let diag = &ps.levels[0].diag;
                    let b2: Vec<f64> = x
                        .iter()
                        .zip(diag)
                        .map(|(x, d)| CORNER_WEIGHT * d * x)
                        .collect();
                    x = solve(&mut ps, &b2, None);
                }
                for ((a, &x), &g) in acc.iter_mut().zip(&x).zip(&s) {
                    *a += g * x;
                }
            }
            assert!(z.iter().any(|&v| v != 0.0));
            let same = z.iter().zip(&acc).all(|(p, q)| p.to_bits() == q.to_bits());
            assert!(same, "{D}D, {} modes", ps.modes.len());
        }
        check(
            Grid::<2>::new([30, 26], [0.01, 0.01], [0.0, 0.0], [false, false]),
            true,
            0,
        );
        let slab = |nz: usize| {
            Grid::<3>::new(
                [12, 10, nz],
                [0.01, 0.01, 0.01],
                [0.0; 3],
                [false, false, true],
            )
        };
        // the three modes of two axes on reduced hierarchies, the corner paired first
        check(slab(8), true, 3);
        // every mode on the full hierarchy: the corner is left alone after two pairs
        check(slab(8), false, 0);
        // an odd periodic count: only the mode of x and y closes, and the corner is the
        // second of the second pair
        check(slab(7), true, 1);
    }

    /// The divergence and the consistent operator's nodal gather read runs of cells and
    /// nodes at fixed offsets; they give the bits of the grid's own node and cell lists
    /// (cell_nodes, corner_cells) for every cell and node, on grids whose chunks of 4096
    /// split lines (an odd count along a periodic axis 0), in 2D with walls and in a 3D
    /// slab periodic in z, with constrained nodes scattered over them.
    #[test]
    fn divergence_and_gather_by_runs_match_the_tables() {
        fn check<const D: usize>(grid: Grid<D>) {
            let mut work = Work::<D>::new(&grid);
            for a in 0..grid.nnodes {
                work.mass[a] = 1.0 + (a % 7) as f64 * 0.25;
                if a % 11 == 3 {
                    work.kind[a] = crate::fields::FIXED;
                }
            }
            let v: [Vec<f64>; D] = std::array::from_fn(|k| {
                (0..grid.nnodes)
                    .map(|a| ((a * (k + 2)) as f64 * 0.37).sin())
                    .collect()
            });
            let reference_div = |v: &[Vec<f64>; D]| -> Vec<f64> {
                (0..grid.ncells)
                    .map(|c| {
                        let nodes = grid.cell_nodes(grid.cell_ijk(c));
                        let mut s = 0.0;
                        for a in 0..Grid::<D>::NODES {
                            for k in 0..D {
                                s += v[k][nodes[a]] * grid.dn_c[a][k];
                            }
                        }
                        s * grid.vol
                    })
                    .collect()
            };
            let bits =
                |a: &[f64], b: &[f64]| a.iter().zip(b).all(|(p, q)| p.to_bits() == q.to_bits());
            let mut div = vec![0.0; grid.ncells];
            divergence(&grid, &v, &mut div);
            assert!(bits(&div, &reference_div(&v)), "divergence, {:?}", grid.n);
            let x: Vec<f64> = (0..grid.ncells)
                .map(|c| ((c * c) as f64 * 1e-3).cos())
                .collect();
            let g: [Vec<f64>; D] = std::array::from_fn(|k| {
                (0..grid.nnodes)
                    .map(|a| {
                        if work.kind[a] != FREE {
                            return 0.0;
                        }
                        let (pairs, np) = grid.corner_cells(grid.node_ijk(a));
                        let mut s = 0.0;
                        for &(c, o) in &pairs[..np] {
                            s += x[c] * grid.dn_c[o][k];
                        }
                        s * (grid.vol / work.mass[a])
                    })
                    .collect()
            });
            let mut y = vec![0.0; grid.ncells];
            Consistent::new(&grid, &work).apply(&x, &mut y);
            assert!(bits(&y, &reference_div(&g)), "gather, {:?}", grid.n);
        }
        check(Grid::<2>::new(
            [67, 70],
            [0.01, 0.012],
            [0.0, 0.0],
            [true, false],
        ));
        check(Grid::<2>::new(
            [45, 101],
            [0.01, 0.01],
            [0.0, 0.0],
            [false, false],
        ));
        check(Grid::<3>::new(
            [33, 29, 5],
            [0.01, 0.01, 0.02],
            [0.0; 3],
            [true, false, true],
        ));
    }

    /// A rigid rod along the last axis (a disc in 2D) through a unit box walled in x and y:
    /// density 1000 within 0.3 of (0.45, 0.5) and 1 outside, nodes fixed on the walls and
    /// within 0.13 of the axis, lumped nodal masses of the cells' density.
    fn rigid_rod<const D: usize>(grid: &Grid<D>) -> (Vec<f64>, Work<D>) {
        let inside = |x: [f64; D], r: f64| (x[0] - 0.45).powi(2) + (x[1] - 0.5).powi(2) < r * r;
        let rho: Vec<f64> = (0..grid.ncells)
            .map(|c| {
                if inside(grid.cell_centre(grid.cell_ijk(c)), 0.3) {
                    1000.0
                } else {
                    1.0
                }
            })
            .collect();
        let mut work = Work::<D>::new(grid);
        for a in 0..grid.nnodes {
            let ijk = grid.node_ijk(a);
            let wall = (0..2).any(|k| ijk[k] == 0 || ijk[k] == grid.n[k]);
            if wall || inside(grid.node_pos(ijk), 0.13) {
                work.kind[a] = crate::fields::FIXED;
            }
            let (cells, nc) = grid.node_cells(ijk);
            let share = grid.vol / (1 << D) as f64;
            work.mass[a] = cells[..nc].iter().map(|&c| rho[c] * share).sum();
        }
        (rho, work)
    }

    /// Solves the consistent equation for b = D v (in the operator's range) from zero to
    /// the relative residual `tol` (at most 2000 iterations), with the solver set up by
    /// `setup`, and checks that the solution satisfies A x = b to 100 tol of b's largest
    /// entry.
    fn solve_consistent<const D: usize>(
        grid: &Grid<D>,
        rho: &[f64],
        work: &Work<D>,
        v: &[Vec<f64>; D],
        tol: f64,
        setup: impl Fn(&mut Poisson<D>),
    ) -> SolveStats {
        let mut ps = Poisson::new(grid);
        setup(&mut ps);
        ps.set_coefficients(grid, rho, &work.kind);
        let mut b = vec![0.0; grid.ncells];
        divergence(grid, v, &mut b);
        let b0 = b.clone();
        let mut op = Consistent::new(grid, work);
        ps.set_null_space(&mut op);
        let mut x = vec![0.0; grid.ncells];
        let st = ps.solve_with(&mut b, &mut x, tol, 2000, Some(&mut op), &[]);
        assert!(st.relative_residual <= tol, "{:?}: {st:?}", grid.n);
        let mut y = vec![0.0; grid.ncells];
        op.apply(&x, &mut y);
        let err = max_diff(&y, &b0);
        let bmax = b0.iter().map(|v| v.abs()).fold(0.0, f64::max);
        assert!(err < 100.0 * tol * bmax, "{:?}: {err} vs {bmax}", grid.n);
        st
    }

    /// The consistent operator D M^-1 D^T with a rigid disc (density contrast 1000 around
    /// it) and walls: with the modulated preconditioner CG reaches 1e-10 in a number of
    /// iterations that hardly grows with N, and the solution satisfies A x = b; the compact
    /// V-cycle alone, which does not see the checkerboard end of the spectrum, needs several
    /// times as many and more with every refinement. Measured with the 2D default of one
    /// smoothing sweep: 26, 28, 29, 29 at N = 32, 64, 128, 256 (30 at 512), against 197,
    /// 368, 742 without the modulated solves; with two sweeps 25, 26, 26, 26 (26 at 512).
    #[test]
    fn consistent_operator_preconditioned_by_modulated_vcycles() {
        let mut with = vec![];
        let mut without = vec![];
        for n in [32usize, 64, 128, 256] {
            let h = 1.0 / n as f64;
            let grid = Grid::<2>::new([n, n], [h, h], [0.0, 0.0], [false, false]);
            let (rho, work) = rigid_rod(&grid);
            // b = D v of a smooth velocity on the free nodes: in the operator's range
            let mut v: [Vec<f64>; 2] = std::array::from_fn(|_| vec![0.0; grid.nnodes]);
            for a in 0..grid.nnodes {
                if work.kind[a] == FREE {
                    let ijk = grid.node_ijk(a);
                    let (x, y) = (ijk[0] as f64 * h, ijk[1] as f64 * h);
                    v[0][a] = (3.0 * x).sin() * (2.0 * y).cos();
                    v[1][a] = x * y + (5.0 * y).sin();
                }
            }
            for modulated in [true, false] {
                if !modulated && n > 128 {
                    // (the count doubles with each refinement; at N = 512 it stopped at
                    // a cap of 2000 with the residual at 4e-7)
                    continue;
                }
                let st =
                    solve_consistent(&grid, &rho, &work, &v, 1e-10, |ps| ps.modulated = modulated);
                if modulated {
                    with.push(st.iterations);
                } else {
                    without.push(st.iterations);
                }
            }
        }
        eprintln!("with {with:?}, without {without:?}");
        assert!(with.iter().all(|&i| i <= 32), "{with:?}");
        assert!(with[3] <= with[0] + 4, "{with:?}");
        assert!(without[2] >= 3 * with[2], "{with:?} {without:?}");
        assert!(without[2] > without[0], "{without:?}");
    }

    /// The 3D consistent operator (a rigid rod through a slab periodic in z, density
    /// contrast 1000 around it, walls in x and y): its spurious modes of two axes,
    /// (-1)^(j+k) g(i) and the like, are null for any g, and near them the operator acts
    /// as the Laplacian across the two axes only, with no coupling along the third. The
    /// modulated solves on the reduced hierarchies (the compact operator without the
    /// third axis's faces) see that: with the corner squared in both, 1.1, 1.5 and 2.0
    /// times fewer iterations than the full hierarchy's on the slabs at N = 16, 32, 48 and
    /// 2.1 on the cube 16^3 (exponents in N 0.82 against 1.33; asserted: fewer in every
    /// case, 1.8 times on the cube, an exponent at least 0.3 lower; with one corner
    /// V-cycle on the full hierarchy it was 412, 1446, over 2000 and 687). Near the corner mode
    /// (-1)^(i+j+k) the operator is of fourth order (the sum over pairs of axes of the
    /// products of their second differences), which one compact solve does not match:
    /// with it the count grows about as N^1.65 on the slab (213, 718, 1281 at N = 16, 32,
    /// 48, the reduced solves at one sweep). The squared corner solve, S V (w V (S r)),
    /// whose symbol there is of fourth order too, takes it to 147, 267, 362 (about
    /// N^0.8); on the cube 16^3 it is 123 against 126. Asserted: the squared solve takes
    /// fewer iterations on every slab,
    /// and its fitted exponent over the three slabs is at least 0.5 below the single
    /// one's (a Fourier analysis of the preconditioner on periodic grids gives condition
    /// numbers growing as N against N^2, so CG counts as N^0.5 against N).
    #[test]
    fn reduced_modes_take_the_3d_consistent_solve_to_fewer_iterations() {
        let mut with = vec![];
        let mut without = vec![];
        let mut single_corner = vec![];
        for (n, nz) in [(16usize, 2usize), (32, 2), (48, 2), (16, 16)] {
            let h = 1.0 / n as f64;
            let grid = Grid::<3>::new([n, n, nz], [h, h, h], [0.0; 3], [false, false, true]);
            let (rho, work) = rigid_rod(&grid);
            // b = D v of a smooth velocity on the free nodes, varying along z too
            let mut v: [Vec<f64>; 3] = std::array::from_fn(|_| vec![0.0; grid.nnodes]);
            for a in 0..grid.nnodes {
                if work.kind[a] == FREE {
                    let ijk = grid.node_ijk(a);
                    let (x, y, z) = (ijk[0] as f64 * h, ijk[1] as f64 * h, ijk[2] as f64 * h);
                    let zz = (std::f64::consts::PI * z / (nz as f64 * h)).sin();
                    v[0][a] = (3.0 * x).sin() * (2.0 * y).cos() * (1.0 + 0.3 * zz);
                    v[1][a] = x * y + (5.0 * y).sin();
                    v[2][a] = 0.2 * x * zz;
                }
            }
            for (reduced, squared) in [(true, true), (true, false), (false, true)] {
                let st = solve_consistent(&grid, &rho, &work, &v, 1e-8, |ps| {
                    ps.reduced_modes = reduced;
                    ps.corner_squared = squared;
                });
                match (reduced, squared) {
                    (true, true) => with.push(st.iterations),
                    (true, false) => single_corner.push(st.iterations),
                    _ => without.push(st.iterations),
                }
            }
        }
        eprintln!("with {with:?}, single corner {single_corner:?}, without {without:?}");
        // measured: 147, 267, 362, 123; 213, 718, 1281, 126; 164, 402, 711, 256
        for (w, wo) in with.iter().zip(&without) {
            assert!(w < wo, "{with:?} {without:?}");
        }
        assert!(
            with[3] as f64 * 1.8 <= without[3] as f64,
            "{with:?} {without:?}"
        );
        assert!(with[2] < 1000, "{with:?}");
        // least-squares slope of log(count) against log(N) over the three slabs (the
        // verification's fitted order, whose sign is that of a falling error)
        let slope = |c: &[u32]| {
            let counts: Vec<f64> = c.iter().map(|&k| f64::from(k)).collect();
            -crate::verify::fitted_order_over(&[16, 32, 48], &counts)
        };
        let (sq, one, full) = (
            slope(&with[..3]),
            slope(&single_corner[..3]),
            slope(&without[..3]),
        );
        eprintln!("exponents: squared {sq:.2}, single {one:.2}, full hierarchy {full:.2}");
        assert!(sq + 0.5 <= one, "{with:?} {single_corner:?}: {sq} {one}");
        assert!(sq + 0.3 <= full, "{with:?} {without:?}: {sq} {full}");
        for k in 0..3 {
            assert!(with[k] < single_corner[k], "{with:?} {single_corner:?}");
        }
    }

    /// The reduced hierarchies follow the coefficients: after they are set twice (from
    /// densities, then from nodal masses), each reduced finest level holds the full one's
    /// faces but those along its axis (zero there), every level keeps the count along
    /// that axis, and every level's faces and diagonal are those of hierarchies built
    /// afresh from the second setting. The 3D consistent preconditioner is symmetric and
    /// positive. A mode takes its reduced hierarchy only where it closes on itself along
    /// both its axes (not along an odd periodic count or a single cell).
    #[test]
    fn reduced_hierarchies_follow_the_coefficients() {
        let grid = Grid::<3>::new([12, 10, 8], [0.01; 3], [0.0; 3], [false, false, true]);
        let rho: Vec<f64> = (0..grid.ncells)
            .map(|c| if c % 13 < 4 { 1000.0 } else { 1.0 })
            .collect();
        let mut work = Work::<3>::new(&grid);
        for a in (0..grid.nnodes).step_by(17) {
            work.kind[a] = crate::fields::FIXED;
        }
        for a in 0..grid.nnodes {
            work.mass[a] = 1.0 + (a % 7) as f64;
        }
        let mut ps = Poisson::new(&grid);
        ps.reserve(&grid, true, 0);
        ps.set_coefficients(&grid, &rho, &work.kind);
        ps.set_coefficients_from_mass(&grid, &work.mass, &work.kind);
        let mut fresh = Poisson::new(&grid);
        fresh.set_coefficients_from_mass(&grid, &work.mass, &work.kind);
        fresh.ensure_reduced();
        assert_eq!(ps.mode_axis, vec![Some(2), Some(1), Some(0), None]);
        for f in 0..3 {
            let red = &ps.reduced[f];
            assert!(red.len() > 1);
            for k in 0..3 {
                if k == f {
                    assert!(red[0].cond[k].iter().all(|&c| c == 0.0), "{f}");
                } else {
                    assert_eq!(red[0].cond[k], ps.levels[0].cond[k], "{f} {k}");
                }
            }
            for (l, lv) in red.iter().enumerate() {
                assert_eq!(lv.n[f], grid.n[f], "{f}: level {l}");
                for k in 0..3 {
                    assert_eq!(lv.cond[k], fresh.reduced[f][l].cond[k], "{f} {l} {k}");
                }
                assert_eq!(lv.diag, fresh.reduced[f][l].diag, "{f} {l}");
            }
        }
        let u: Vec<f64> = (0..grid.ncells)
            .map(|c| ((c * 7) as f64 * 0.11).sin())
            .collect();
        let v: Vec<f64> = (0..grid.ncells)
            .map(|c| ((c * 3) as f64 * 0.29).cos())
            .collect();
        let apply = |ps: &mut Poisson<3>, x: &[f64]| {
            ps.r.copy_from_slice(x);
            ps.precondition_consistent();
            ps.z.clone()
        };
        let (pu, pv) = (apply(&mut ps, &u), apply(&mut ps, &v));
        let dot = |a: &[f64], b: &[f64]| a.iter().zip(b).map(|(x, y)| x * y).sum::<f64>();
        let (a, b) = (dot(&u, &pv), dot(&pu, &v));
        assert!((a - b).abs() <= 1e-12 * a.abs().max(b.abs()), "{a} {b}");
        assert!(dot(&u, &pu) > 0.0 && dot(&v, &pv) > 0.0);
        // an odd periodic count, or one cell, along z: the modes with z set stay on the
        // full hierarchy
        for nz in [3, 1] {
            let g = Grid::<3>::new([12, 10, nz], [0.01; 3], [0.0; 3], [false, false, true]);
            assert_eq!(Poisson::new(&g).mode_axis, vec![Some(2), None, None, None]);
        }
    }
}
