//! Deterministic data parallelism: work is split into fixed-size chunks, so results do not
//! depend on the number of threads (reductions add the chunk partials along a halving
//! tree fixed by their count, [`tree_sum`]), and
//! kernels run on whichever rayon pool is current (an FMU instance installs its own).

use rayon::prelude::*;

/// Elements per parallel chunk.
pub const CHUNK: usize = 4096;

/// Below this many elements a kernel runs on the calling thread: a parallel region costs
/// microseconds, more than a small (coarse multigrid) level's work.
pub const PAR_MIN: usize = 4 * CHUNK;

/// Runs `f(chunk_index, chunk)` over `out` in chunks of [`CHUNK`], in parallel when `out`
/// is large enough.
pub fn for_each_chunk<F>(out: &mut [f64], f: F)
where
    F: Fn(usize, &mut [f64]) + Sync + Send,
{
    for_each_chunk_of(out, CHUNK, f);
}

/// [`for_each_chunk`] with chunks of `chunk` elements (whole grid lines, say).
pub fn for_each_chunk_of<T: Send, F>(out: &mut [T], chunk: usize, f: F)
where
    F: Fn(usize, &mut [T]) + Sync + Send,
{
    let parallel = out.len() >= PAR_MIN;
    for_each_chunk_when(out, chunk, parallel, f);
}

/// [`for_each_chunk_of`], in parallel when `parallel` says so (for kernels whose work is
/// set by another array than the one they write: a restriction writes a coarse level but
/// reads the fine one).
pub fn for_each_chunk_when<T: Send, F>(out: &mut [T], chunk: usize, parallel: bool, f: F)
where
    F: Fn(usize, &mut [T]) + Sync + Send,
{
    if parallel {
        out.par_chunks_mut(chunk)
            .enumerate()
            .for_each(|(i, c)| f(i, c));
    } else {
        out.chunks_mut(chunk).enumerate().for_each(|(i, c)| f(i, c));
    }
}

/// Runs `f(first_item, block)` over `out` seen as items of `per_item` values, in blocks of
/// [`CHUNK`] items, in parallel when there are enough items.
pub fn for_each_item_block<F>(out: &mut [f64], per_item: usize, f: F)
where
    F: Fn(usize, &mut [f64]) + Sync + Send,
{
    let block = CHUNK * per_item;
    if out.len() < PAR_MIN * per_item {
        out.chunks_mut(block)
            .enumerate()
            .for_each(|(i, c)| f(i * CHUNK, c));
    } else {
        out.par_chunks_mut(block)
            .enumerate()
            .for_each(|(i, c)| f(i * CHUNK, c));
    }
}

/// [`for_each_item_block`] returning the sum of what `f(first_item, block)` returns, the
/// blocks' values added as [`sum_ranges`] adds its blocks' (in order on the serial path,
/// along [`tree_sum`]'s tree on the parallel one): with `f` returning its block's part of
/// a [`sum_ranges`] over the items, the same bits, in one pass with the update.
pub fn update_item_blocks_and_sum<F>(out: &mut [f64], per_item: usize, f: F) -> f64
where
    F: Fn(usize, &mut [f64]) -> f64 + Sync + Send,
{
    let block = CHUNK * per_item;
    if out.len() < PAR_MIN * per_item {
        return out
            .chunks_mut(block)
            .enumerate()
            .map(|(i, c)| f(i * CHUNK, c))
            .sum();
    }
    tree_sum_mut(0, out, &mut [], block, &|i, x, _| f(i * CHUNK, x))
}

/// Runs `f(range)` over 0..n in blocks of [`CHUNK`], in parallel when n is large enough.
pub fn for_each_range<F>(n: usize, f: F)
where
    F: Fn(std::ops::Range<usize>) + Sync + Send,
{
    let blocks = n.div_ceil(CHUNK);
    let run = |b: usize| f(b * CHUNK..((b + 1) * CHUNK).min(n));
    if n < PAR_MIN {
        (0..blocks).for_each(run);
    } else {
        (0..blocks).into_par_iter().for_each(run);
    }
}

/// Sum of `f(range)` over 0..n in blocks of [`CHUNK`], in parallel when n is large
/// enough. The serial path adds the block sums in order; the parallel one adds them along
/// [`tree_sum`]'s fixed tree. Either way the bits do not depend on the threads.
pub fn sum_ranges<F>(n: usize, f: F) -> f64
where
    F: Fn(std::ops::Range<usize>) -> f64 + Sync + Send,
{
    let blocks = n.div_ceil(CHUNK);
    let run = |b: usize| f(b * CHUNK..((b + 1) * CHUNK).min(n));
    if n < PAR_MIN {
        (0..blocks).map(run).sum()
    } else {
        tree_sum(0, blocks, &run, &|a, b| a + b)
    }
}

/// [`sum_ranges`] for `M` sums at once: `f(range)` returns each sum's part over the block,
/// and the blocks' parts are added entry by entry as [`sum_ranges`] adds them (the same
/// bits for any thread count). For kernels that take several dot products of the same
/// arrays in one pass.
pub fn sum_ranges_array<const M: usize, F>(n: usize, f: F) -> [f64; M]
where
    F: Fn(std::ops::Range<usize>) -> [f64; M] + Sync + Send,
{
    let blocks = n.div_ceil(CHUNK);
    let run = |b: usize| f(b * CHUNK..((b + 1) * CHUNK).min(n));
    let add = |mut s: [f64; M], p: [f64; M]| {
        for (x, y) in s.iter_mut().zip(p) {
            *x += y;
        }
        s
    };
    if n < PAR_MIN {
        (0..blocks).map(run).fold([0.0; M], add)
    } else {
        tree_sum(0, blocks, &run, &add)
    }
}

/// The sum of `part(b)` over the blocks `lo..hi` (at least one): the range is halved at
/// its middle block, each half summed the same way (the two in parallel) and the two
/// sums added. The tree depends only on the number of blocks, so the bits do not depend
/// on the threads, and no block's part is stored: a parallel reduction allocates nothing.
pub fn tree_sum<T, P, A>(lo: usize, hi: usize, part: &P, add: &A) -> T
where
    T: Send,
    P: Fn(usize) -> T + Sync,
    A: Fn(T, T) -> T + Sync,
{
    if hi - lo <= 1 {
        return part(lo);
    }
    let mid = lo + (hi - lo) / 2;
    let (a, b) = rayon::join(
        || tree_sum(lo, mid, part, add),
        || tree_sum(mid, hi, part, add),
    );
    add(a, b)
}

/// The sum of `parts` added along the tree of [`tree_sum`] over `parts.len()` blocks (at
/// least one), on the calling thread: a serial loop that stores its block sums gets the
/// bits of the parallel reduction.
pub fn tree_add(parts: &[f64]) -> f64 {
    if parts.len() <= 1 {
        return parts[0];
    }
    let (a, b) = parts.split_at(parts.len() / 2);
    tree_add(a) + tree_add(b)
}

/// [`tree_sum`] over the chunks of `block` values of two slices of one length (the first
/// chunk numbered `first`), with `part(chunk_index, a_chunk, b_chunk)` free to write both.
fn tree_sum_mut<P>(first: usize, a: &mut [f64], b: &mut [f64], block: usize, part: &P) -> f64
where
    P: Fn(usize, &mut [f64], &mut [f64]) -> f64 + Sync,
{
    let blocks = a.len().div_ceil(block);
    if blocks <= 1 {
        return part(first, a, b);
    }
    let mid = blocks / 2;
    let (a0, a1) = a.split_at_mut(mid * block);
    let (b0, b1) = if b.is_empty() {
        (&mut [][..], &mut [][..])
    } else {
        b.split_at_mut(mid * block)
    };
    let (x, y) = rayon::join(
        || tree_sum_mut(first, a0, b0, block, part),
        || tree_sum_mut(first + mid, a1, b1, block, part),
    );
    x + y
}

/// Dot product, the same bits for any thread count (chunk sums added in order, or along
/// [`tree_sum`]'s tree on large vectors).
pub fn dot(a: &[f64], b: &[f64]) -> f64 {
    assert_eq!(a.len(), b.len(), "dot: slices of one length");
    if a.len() < PAR_MIN {
        return a
            .chunks(CHUNK)
            .zip(b.chunks(CHUNK))
            .map(|(x, y)| chunk_dot(x, y))
            .sum();
    }
    let n = a.len();
    let part = |i: usize| {
        let r = i * CHUNK..((i + 1) * CHUNK).min(n);
        chunk_dot(&a[r.clone()], &b[r])
    };
    tree_sum(0, n.div_ceil(CHUNK), &part, &|x, y| x + y)
}

/// Runs `f(chunk_index, a_chunk, b_chunk)` over `a` and `b` (of equal length) in chunks of
/// [`CHUNK`], in parallel when they are large enough, and returns the sum of what `f`
/// returns, the chunks' values added as [`dot`] adds them: with `f` returning its chunk's
/// part of a dot product computed as [`dot`] computes it, the same bits as updating first
/// and calling [`dot`] after, in one pass.
pub fn update_and_sum<F>(a: &mut [f64], b: &mut [f64], f: F) -> f64
where
    F: Fn(usize, &mut [f64], &mut [f64]) -> f64 + Sync + Send,
{
    assert_eq!(a.len(), b.len(), "update_and_sum: slices of one length");
    if a.len() < PAR_MIN {
        return a
            .chunks_mut(CHUNK)
            .zip(b.chunks_mut(CHUNK))
            .enumerate()
            .map(|(i, (x, y))| f(i, x, y))
            .sum();
    }
    tree_sum_mut(0, a, b, CHUNK, &f)
}

/// [`update_and_sum`] over one slice: `f(chunk_index, a_chunk)`.
pub fn update_and_sum1<F>(a: &mut [f64], f: F) -> f64
where
    F: Fn(usize, &mut [f64]) -> f64 + Sync + Send,
{
    if a.len() < PAR_MIN {
        return a.chunks_mut(CHUNK).enumerate().map(|(i, x)| f(i, x)).sum();
    }
    tree_sum_mut(0, a, &mut [], CHUNK, &|i, x, _| f(i, x))
}

/// Runs `f(chunk_index, a_chunk)` over `a` in chunks of [`CHUNK`], in parallel when it is
/// large enough, and returns the largest of what `f` returns and 0 (a maximum, so the
/// same whatever the order; NaN is passed over as `f64::max` passes it over).
pub fn update_and_max<F>(a: &mut [f64], f: F) -> f64
where
    F: Fn(usize, &mut [f64]) -> f64 + Sync + Send,
{
    if a.len() < PAR_MIN {
        return a
            .chunks_mut(CHUNK)
            .enumerate()
            .map(|(i, x)| f(i, x))
            .fold(0.0, f64::max);
    }
    a.par_chunks_mut(CHUNK)
        .enumerate()
        .map(|(i, x)| f(i, x))
        .reduce(|| 0.0, f64::max)
}

/// The largest |x| over `a`, and at least 0, in parallel when `a` is large enough (a
/// maximum, so the same whatever the order; NaN is passed over as `f64::max` passes it).
pub fn max_abs(a: &[f64]) -> f64 {
    let part = |c: &[f64]| c.iter().fold(0.0f64, |m, x| m.max(x.abs()));
    if a.len() < PAR_MIN {
        return part(a);
    }
    a.par_chunks(CHUNK).map(part).reduce(|| 0.0, f64::max)
}

/// Whether any entry of `a` is below 0, in parallel when `a` is large enough.
pub fn any_negative(a: &[f64]) -> bool {
    if a.len() < PAR_MIN {
        return a.iter().any(|&x| x < 0.0);
    }
    a.par_chunks(CHUNK).any(|c| c.iter().any(|&x| x < 0.0))
}

/// The part of [`dot`] that one chunk contributes (the same operations in the same order).
#[inline]
pub fn chunk_dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(p, q)| p * q).sum::<f64>()
}

/// Sum of `a` where `mask` > 0, and the count of such entries.
pub fn masked_sum(a: &[f64], mask: &[f64]) -> (f64, usize) {
    let part = |(x, m): (&[f64], &[f64])| {
        let mut s = 0.0;
        let mut n = 0;
        for (v, w) in x.iter().zip(m) {
            if *w > 0.0 {
                s += v;
                n += 1;
            }
        }
        (s, n)
    };
    let add = |(s, n): (f64, usize), (a, b): (f64, usize)| (s + a, n + b);
    assert_eq!(a.len(), mask.len(), "masked_sum: slices of one length");
    if a.len() < PAR_MIN {
        return a
            .chunks(CHUNK)
            .zip(mask.chunks(CHUNK))
            .map(part)
            .fold((0.0, 0), add);
    }
    let n = a.len();
    let block = |i: usize| {
        let r = i * CHUNK..((i + 1) * CHUNK).min(n);
        part((&a[r.clone()], &mask[r]))
    };
    tree_sum(0, n.div_ceil(CHUNK), &block, &add)
}

/// A raw pointer that may be shared between threads that write disjoint elements.
#[derive(Clone, Copy)]
pub struct SharedMut(pub *mut f64);
// SAFETY: users write only indices no other thread touches in the same parallel region.
unsafe impl Send for SharedMut {}
unsafe impl Sync for SharedMut {}

impl SharedMut {
    /// Writes element i.
    ///
    /// # Safety
    /// No other thread may read or write element i in the same parallel region.
    #[inline(always)]
    pub unsafe fn write(self, i: usize, v: f64) {
        *self.0.add(i) = v;
    }

    /// Reads element i.
    ///
    /// # Safety
    /// No other thread may write element i in the same parallel region.
    #[inline(always)]
    pub unsafe fn read(self, i: usize) -> f64 {
        *self.0.add(i)
    }
}

/// Up to `N` arrays of `per` values an item (cell or node), which the blocks of a
/// parallel kernel share out: each block takes its own items' part of each
/// ([`Split::block`]). It holds the arrays' addresses, not a list of the parts, so that
/// sharing them out allocates nothing.
pub struct Split<'a, T, const N: usize> {
    ptr: [Ptr<T>; N],
    len: [usize; N],
    n: usize,
    per: usize,
    arrays: std::marker::PhantomData<&'a mut [T]>,
}

/// An array's address, shared by the threads of a [`Split`].
struct Ptr<T>(*mut T);
impl<T> Clone for Ptr<T> {
    fn clone(&self) -> Self {
        *self
    }
}
impl<T> Copy for Ptr<T> {}
// SAFETY: the blocks of a Split touch disjoint items (Split::block's contract)
unsafe impl<T: Send> Send for Ptr<T> {}
unsafe impl<T: Send> Sync for Ptr<T> {}

impl<'a, T, const N: usize> Split<'a, T, N> {
    /// The arrays (at most `N`), of `per` values an item.
    pub fn new(arrays: impl Iterator<Item = &'a mut [T]>, per: usize) -> Self {
        let mut s = Split {
            ptr: [Ptr(std::ptr::null_mut()); N],
            len: [0; N],
            n: 0,
            per,
            arrays: std::marker::PhantomData,
        };
        for a in arrays {
            assert!(s.n < N, "Split: at most {N} arrays");
            s.ptr[s.n] = Ptr(a.as_mut_ptr());
            s.len[s.n] = a.len();
            s.n += 1;
        }
        s
    }

    /// Items `first..first + items` of each array, and empty slices past the arrays held.
    ///
    /// # Safety
    /// While the parts live, nothing else may read or write those items of the arrays
    /// (each block is taken by one caller at a time).
    pub unsafe fn block(&self, first: usize, items: usize) -> [&'a mut [T]; N] {
        let hi = first
            .checked_add(items)
            .and_then(|e| e.checked_mul(self.per))
            .expect("Split::block: items past usize");
        let lo = first * self.per;
        std::array::from_fn(|i| {
            if i < self.n {
                assert!(hi <= self.len[i], "Split::block: items past the array");
                // SAFETY: in bounds (checked), and the caller's promise keeps it unaliased
                unsafe { std::slice::from_raw_parts_mut(self.ptr[i].0.add(lo), hi - lo) }
            } else {
                &mut []
            }
        })
    }
}

/// Runs `job(i)` for i in 0..n on `workers` threads side by side (each job whole on one
/// worker, the next job taken as soon as a worker is free), each worker with its own
/// rayon pool of `threads` threads for the kernels. Results come back in job order.
pub fn run_jobs<T, F>(n: usize, workers: usize, threads: usize, job: F) -> Result<Vec<T>, String>
where
    T: Send,
    F: Fn(usize) -> T + Sync,
{
    use std::sync::atomic::{AtomicUsize, Ordering};
    use std::sync::Mutex;
    let next = AtomicUsize::new(0);
    let slots: Mutex<Vec<Option<T>>> = Mutex::new((0..n).map(|_| None).collect());
    let workers = workers.clamp(1, n.max(1));
    let pools = (0..workers)
        .map(|_| {
            rayon::ThreadPoolBuilder::new()
                .num_threads(threads.max(1))
                .build()
                .map_err(|e| format!("thread pool of {threads} threads: {e}"))
        })
        .collect::<Result<Vec<_>, _>>()?;
    std::thread::scope(|s| {
        for pool in &pools {
            let (next, slots, job) = (&next, &slots, &job);
            s.spawn(move || loop {
                let i = next.fetch_add(1, Ordering::SeqCst);
                if i >= n {
                    break;
                }
                let r = pool.install(|| job(i));
                if let Ok(mut g) = slots.lock() {
                    g[i] = Some(r);
                }
            });
        }
    });
    let slots = slots
        .into_inner()
        .map_err(|_| "a sweep worker panicked".to_string())?;
    slots
        .into_iter()
        .enumerate()
        .map(|(i, s)| s.ok_or_else(|| format!("job {i} did not finish (its worker panicked)")))
        .collect()
}

#[cfg(test)]
mod job_tests {
    use super::*;

    /// A pool of two threads for the tests of the parallel paths.
    fn two_threads() -> rayon::ThreadPool {
        rayon::ThreadPoolBuilder::new()
            .num_threads(2)
            .build()
            .unwrap()
    }

    #[test]
    fn jobs_run_side_by_side_and_come_back_in_order() {
        let t0 = std::time::Instant::now();
        let out = run_jobs(4, 2, 1, |i| {
            std::thread::sleep(std::time::Duration::from_millis(150));
            (i, rayon::current_num_threads())
        })
        .unwrap();
        // two workers: 4 jobs of 150 ms take about 300 ms, one worker would take 600
        assert!(t0.elapsed().as_millis() < 550, "{:?}", t0.elapsed());
        assert_eq!(out, vec![(0, 1), (1, 1), (2, 1), (3, 1)]);
    }

    /// An update fused with a dot product gives the bits of the update followed by
    /// [`dot`]: on the serial path and on the parallel one, with a short last chunk, on
    /// two threads.
    #[test]
    fn fused_update_and_dot_match_dot() {
        let pool = two_threads();
        pool.install(|| {
            for n in [3 * CHUNK + 17, PAR_MIN + 1234] {
                let x0: Vec<f64> = (0..n).map(|i| (i as f64 * 0.37).sin()).collect();
                let r0: Vec<f64> = (0..n).map(|i| (i as f64 * 0.11).cos()).collect();
                let p: Vec<f64> = (0..n).map(|i| (i as f64 * 0.05).sin() * 1e-3).collect();
                let alpha = 0.731;
                let (mut x1, mut r1) = (x0.clone(), r0.clone());
                for i in 0..n {
                    x1[i] += alpha * p[i];
                    r1[i] -= alpha * x0[i];
                }
                let want = dot(&r1, &r1);
                let (mut x2, mut r2) = (x0.clone(), r0.clone());
                let got = update_and_sum(&mut x2, &mut r2, |ci, xs, rs| {
                    let c0 = ci * CHUNK;
                    for i in 0..xs.len() {
                        xs[i] += alpha * p[c0 + i];
                        rs[i] -= alpha * x0[c0 + i];
                    }
                    chunk_dot(rs, rs)
                });
                assert_eq!(got.to_bits(), want.to_bits(), "{n}");
                assert_eq!((&x1, &r1), (&x2, &r2));
                let want1 = dot(&r1, &x1);
                let got1 = update_and_sum1(&mut x2, |ci, xs| {
                    chunk_dot(&r1[ci * CHUNK..ci * CHUNK + xs.len()], xs)
                });
                assert_eq!(got1.to_bits(), want1.to_bits(), "{n}");
            }
        });
    }

    /// [`update_item_blocks_and_sum`] updates every item and returns the bits of
    /// [`sum_ranges`] over the updated items: serial and parallel paths, a short last
    /// block and several blocks, items of 3 values, on two threads.
    #[test]
    fn update_item_blocks_and_sum_matches_sum_ranges() {
        let pool = two_threads();
        pool.install(|| {
            for n in [3 * CHUNK + 17, PAR_MIN + 1234, 5 * PAR_MIN + 7] {
                // blocks of very different magnitudes, so that the order of their
                // additions shows in the bits
                let scale = [1e16, 1.0, -1e16, 1.0];
                let v: Vec<f64> = (0..3 * n)
                    .map(|i| (i as f64 * 0.37).sin() * scale[(i / 3 / CHUNK) % 4])
                    .collect();
                let mut want = v.clone();
                for x in want.iter_mut() {
                    *x = *x * 1.5 + 0.25;
                }
                let term = |c: usize, x: &[f64]| x[3 * c] + 0.5 * x[3 * c + 1] - x[3 * c + 2];
                let sum = sum_ranges(n, |r| {
                    let mut s = 0.0;
                    for c in r {
                        s += term(c, &want);
                    }
                    0.5 * s
                });
                let mut got = v.clone();
                let fused = update_item_blocks_and_sum(&mut got, 3, |first, block| {
                    let mut s = 0.0;
                    for (j, item) in block.chunks_mut(3).enumerate() {
                        for x in item.iter_mut() {
                            *x = *x * 1.5 + 0.25;
                        }
                        assert_eq!(item[0], want[3 * (first + j)]);
                        s += term(0, item);
                    }
                    0.5 * s
                });
                assert_eq!(got, want, "{n}");
                assert_eq!(fused.to_bits(), sum.to_bits(), "{n}");
                // the two ways of adding the blocks differ here, so the bits can tell
                // which one was taken
                let parts: Vec<f64> = (0..n.div_ceil(CHUNK))
                    .map(|b| {
                        let mut s = 0.0;
                        for c in b * CHUNK..((b + 1) * CHUNK).min(n) {
                            s += term(c, &want);
                        }
                        0.5 * s
                    })
                    .collect();
                let in_order: f64 = parts.iter().sum();
                assert_ne!(in_order.to_bits(), tree_add(&parts).to_bits(), "{n}");
            }
        });
    }

    /// [`update_and_max`] writes every chunk and returns the largest value (and at least
    /// 0) on the serial path and on the parallel one, on two threads, passing over NaN as
    /// a running `f64::max` does.
    #[test]
    fn update_and_max_matches_a_running_maximum() {
        let pool = two_threads();
        pool.install(|| {
            for n in [3 * CHUNK + 17, PAR_MIN + 1234] {
                let v: Vec<f64> = (0..n).map(|i| (i as f64 * 0.37).sin() - 0.9).collect();
                let mut want = (v.clone(), 0.0f64);
                for x in want.0.iter_mut() {
                    *x *= 2.0;
                    want.1 = want.1.max(x.abs());
                }
                let mut got = v.clone();
                let m = update_and_max(&mut got, |ci, xs| {
                    let mut m: f64 = 0.0;
                    for (j, x) in xs.iter_mut().enumerate() {
                        *x = 2.0 * v[ci * CHUNK + j];
                        m = m.max(x.abs());
                    }
                    m
                });
                assert_eq!((got, m.to_bits()), (want.0, want.1.to_bits()), "{n}");
                let mut neg = vec![-1.0; n];
                let with_nan =
                    update_and_max(&mut neg, |ci, xs| if ci == 1 { f64::NAN } else { xs[0] });
                assert_eq!(with_nan, 0.0, "{n}");
                // max_abs and any_negative against their serial definitions, with the
                // extreme and the one negative entry in the last chunk
                let mut w: Vec<f64> = (0..n)
                    .map(|i| 0.5 + 0.4 * (i as f64 * 0.37).sin())
                    .collect();
                w[n - 3] = -7.5;
                w[5] = f64::NAN;
                assert_eq!(max_abs(&w), 7.5, "{n}");
                assert!(any_negative(&w), "{n}");
                w[n - 3] = 0.25;
                let serial = w.iter().fold(0.0f64, |m, x| m.max(x.abs()));
                assert_eq!(max_abs(&w).to_bits(), serial.to_bits(), "{n}");
                assert!(!any_negative(&w), "{n}");
            }
        });
    }

    /// The serial [`tree_add`] of stored block sums gives the bits of [`tree_sum`] on two
    /// threads, and differs from adding them left to right (so the test can tell).
    #[test]
    fn tree_add_matches_tree_sum() {
        let pool = two_threads();
        let mut differs = false;
        for n in 1..40 {
            let parts: Vec<f64> = (0..n)
                .map(|i| (i as f64 * 1.7).sin() * 10f64.powi(i % 7))
                .collect();
            let want = pool.install(|| tree_sum(0, n as usize, &|b| parts[b], &|a, b| a + b));
            assert_eq!(tree_add(&parts).to_bits(), want.to_bits(), "{n}");
            differs |= parts.iter().sum::<f64>().to_bits() != want.to_bits();
        }
        assert!(differs);
    }
}
