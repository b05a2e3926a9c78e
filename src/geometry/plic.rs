//! PLIC (piecewise-linear interface) geometry in a unit box, 2D and 3D, in closed form.
//!
//! The material in a cell is the half-space `{x in [0,1]^D : m . x <= alpha}` (coordinates
//! scaled by the cell size, so for a cell of size h the normal is `m_k = n_k h_k`; `m`
//! points out of the material).
//!
//! # Conventions
//!
//! * `m` is any finite real vector: components of either sign, zero or tiny, not
//!   normalised. `m = 0` is the degenerate "no plane" case: the box is full when
//!   `alpha >= 0` and empty otherwise.
//! * [`volume_fraction`] is in `[0, 1]` and non-decreasing in `alpha` (up to one or two
//!   units of rounding where two branches of the formula meet); it is invariant under
//!   `(m, alpha) -> (t m, t alpha)` for `t > 0`, and
//!   `volume_fraction(m, alpha) + volume_fraction(-m, -alpha) == 1` up to rounding.
//! * [`plane_constant`] is its inverse; `f` is clamped to `[0, 1]`, `f <= 0` gives the
//!   smallest corner value of `m . x` and `f >= 1` the largest.
//! * Only `D = 2` and `D = 3` are supported (another `D` is a compile-time error).
//!   NaN in `m`, `alpha` or `f` gives NaN.
//!
//! # Method
//!
//! Following Scardovelli and Zaleski (J. Comput. Phys. 164, 2000): a negative component
//! is made positive by the reflection `x_k -> 1 - x_k` (which shifts `alpha`), the
//! normal is divided by the sum of its components, so that `c_k >= 0`, `sum c_k = 1`, and
//! `a` (the scaled `alpha`) lies in `[0, 1]`; the components are sorted,
//! `c1 <= c2 <= c3`, and the symmetry `V(a) = 1 - V(1 - a)` reduces the work to
//! `a <= 1/2`, `f <= 1/2`. There the volume is a piecewise polynomial in `a`, with
//! breakpoints at `c1`, `c2`, `min(c1 + c2, c3)`; its inverse is a square root and a
//! linear function in 2D, and a cube root, a square root, two cubics (solved with the
//! trigonometric formula) and a linear function in 3D.
//!
//! The textbook form of the 3D volume, `sum_k +-(a - c.v_k)^3 / (6 c1 c2 c3)` over box
//! corners, loses all precision when `c1` is small. Here every branch is written so that
//! nothing is divided by a vanishing component unless the quotient is bounded
//! (for instance `(a - c2)^3 / c1` with `0 <= a - c2 <= c1`), and the two cubics are
//! written in shifted, depressed form (`a = c1 + c2 - c1 u`, `a = 1/2 + b`) whose
//! roots are well separated for every normal. Degenerate normals (one or two components
//! zero or many orders of magnitude smaller than the largest) thus need no special
//! case: the formulas reduce continuously to the lower-dimensional ones, and both
//! functions are accurate to about 1e-15 in volume fraction for every input.

use std::f64::consts::PI;

/// `2 pi / 3`, the phase between the roots of the trigonometric cubic formula.
const TWO_THIRDS_PI: f64 = 2.0 * PI / 3.0;

/// Range of `sum |m_k|` on the fast path; outside it (zero, tiny, huge or NaN) the normal
/// is rescaled first, so that nothing below over- or underflows.
const SUM_MIN: f64 = 1e-280;
const SUM_MAX: f64 = 1e280;

/// A normalised smallest component below which the cubic branches are replaced by the
/// midpoint of their (then negligible) range of `a`: the error is below this in `f`.
const C_TINY: f64 = 1e-200;

/// Fraction of the unit box `[0,1]^D` lying in `{x : m . x <= alpha}`.
///
/// `m` need not be normalised and may have components of any sign, zero or tiny; for
/// `m = 0` the result is 1 if `alpha >= 0` and 0 otherwise. The result is in `[0, 1]`,
/// non-decreasing in `alpha`, and exact up to about 1e-15. Closed form, no iteration.
pub fn volume_fraction<const D: usize>(m: [f64; D], alpha: f64) -> f64 {
    const { assert!(D == 2 || D == 3, "plic: only D = 2 and D = 3 are supported") };
    let (abs, neg, pos) = split(&m);
    let s = pos - neg;
    if !(SUM_MIN..=SUM_MAX).contains(&s) {
        return volume_fraction_rescaled(m, alpha);
    }
    let inv = 1.0 / s;
    // Reflected, normalised plane constant: the box becomes {y : c . y <= a}, c >= 0.
    let a = (alpha - neg) * inv;
    if a <= 0.0 {
        return 0.0;
    }
    if a >= 1.0 {
        return 1.0;
    }
    let (low, flip) = if a > 0.5 { (1.0 - a, true) } else { (a, false) };
    let v = if D == 2 {
        let (c1, c2) = sort2(abs[0] * inv, abs[1] * inv);
        volume2_half(c1, c2, low)
    } else {
        let (c1, c2, c3) = sort3(abs[0] * inv, abs[1] * inv, abs[2] * inv);
        volume3_half(c1, c2, c3, low)
    };
    if flip {
        1.0 - v
    } else {
        v
    }
}

/// The plane constant `alpha` with `volume_fraction(m, alpha) == f` (f clamped to [0, 1]).
///
/// `f <= 0` gives the smallest corner value `min_x m . x` (the sum of the negative
/// components), `f >= 1` the largest (the sum of the positive ones); for `m = 0` the
/// result is 0. Closed form (square and cube roots, trigonometric cubic formula), no
/// iteration; the round trip `volume_fraction(m, plane_constant(m, f))` reproduces `f`
/// to about 1e-15 for every normal.
pub fn plane_constant<const D: usize>(m: [f64; D], f: f64) -> f64 {
    const { assert!(D == 2 || D == 3, "plic: only D = 2 and D = 3 are supported") };
    let (abs, neg, pos) = split(&m);
    let s = pos - neg;
    if !(SUM_MIN..=SUM_MAX).contains(&s) {
        return plane_constant_rescaled(m, f);
    }
    if f <= 0.0 {
        return neg;
    }
    if f >= 1.0 {
        return pos;
    }
    let inv = 1.0 / s;
    let (low, flip) = if f > 0.5 { (1.0 - f, true) } else { (f, false) };
    let a = if D == 2 {
        let (c1, c2) = sort2(abs[0] * inv, abs[1] * inv);
        plane2_half(c1, c2, low)
    } else {
        let (c1, c2, c3) = sort3(abs[0] * inv, abs[1] * inv, abs[2] * inv);
        plane3_half(c1, c2, c3, low)
    };
    // Undo the normalisation and the reflections, from the nearer end of the range.
    if flip {
        pos - s * a
    } else {
        neg + s * a
    }
}

/// `|m_k|` (padded with zeros to length 3), the sum of the negative components and the
/// sum of the others.
#[inline(always)]
fn split<const D: usize>(m: &[f64; D]) -> ([f64; 3], f64, f64) {
    let mut abs = [0.0; 3];
    let mut neg = 0.0;
    let mut pos = 0.0;
    for (ak, &mk) in abs.iter_mut().zip(m.iter()) {
        if mk < 0.0 {
            neg += mk;
        } else {
            pos += mk;
        }
        *ak = mk.abs();
    }
    (abs, neg, pos)
}

/// The largest `|m_k|`; `Err(NaN)` when a component is not finite, `Err(0)` when `m = 0`.
fn max_abs<const D: usize>(m: &[f64; D]) -> Result<f64, f64> {
    if m.iter().any(|x| !x.is_finite()) {
        return Err(f64::NAN);
    }
    let mx = m.iter().fold(0.0f64, |acc, x| acc.max(x.abs()));
    if mx == 0.0 {
        Err(0.0)
    } else {
        Ok(mx)
    }
}

/// [`volume_fraction`] for a zero, tiny, huge or non-finite normal.
#[cold]
#[inline(never)]
fn volume_fraction_rescaled<const D: usize>(m: [f64; D], alpha: f64) -> f64 {
    match max_abs(&m) {
        // After the division the sum is in [1, D]: the fast path.
        Ok(mx) => volume_fraction(m.map(|x| x / mx), alpha / mx),
        Err(e) if e.is_nan() => f64::NAN,
        Err(_) if alpha >= 0.0 => 1.0,
        Err(_) if alpha.is_nan() => f64::NAN,
        Err(_) => 0.0,
    }
}

/// [`plane_constant`] for a zero, tiny, huge or non-finite normal.
#[cold]
#[inline(never)]
fn plane_constant_rescaled<const D: usize>(m: [f64; D], f: f64) -> f64 {
    match max_abs(&m) {
        Ok(mx) => mx * plane_constant(m.map(|x| x / mx), f),
        Err(e) if e.is_nan() || f.is_nan() => f64::NAN,
        Err(_) => 0.0,
    }
}

#[inline(always)]
fn sort2(a: f64, b: f64) -> (f64, f64) {
    if a > b {
        (b, a)
    } else {
        (a, b)
    }
}

#[inline(always)]
fn sort3(a: f64, b: f64, c: f64) -> (f64, f64, f64) {
    let (a, b) = sort2(a, b);
    let (b, c) = sort2(b, c);
    let (a, b) = sort2(a, b);
    (a, b, c)
}

/// 2D area below `c1 y1 + c2 y2 = a`, for `0 <= c1 <= c2`, `c1 + c2 = 1`, `0 < a <= 1/2`.
#[inline(always)]
fn volume2_half(c1: f64, c2: f64, a: f64) -> f64 {
    if a <= c1 {
        // Triangle (c1 >= a > 0 here).
        0.5 * (a / c1) * (a / c2)
    } else {
        // Trapezoid: the line crosses y1 = 0 and y1 = 1 (c2 >= 1/2 >= a).
        (a - 0.5 * c1) / c2
    }
}

/// Inverse of [`volume2_half`] for `0 < f <= 1/2`.
#[inline(always)]
fn plane2_half(c1: f64, c2: f64, f: f64) -> f64 {
    let v1 = 0.5 * c1 / c2;
    if f <= v1 {
        (2.0 * c1 * c2 * f).sqrt().min(c1)
    } else {
        (c2 * f + 0.5 * c1).clamp(c1, 0.5)
    }
}

/// 3D volume below `c . y = a`, for sorted `0 <= c1 <= c2 <= c3`, `sum c = 1`,
/// `0 < a <= 1/2`.
///
/// With `P = c1 c2 c3` the textbook pieces are `a^3 / 6P` (a <= c1),
/// `(a^3 - (a - c1)^3) / 6P` (c1 <= a <= c2), minus `(a - c2)^3 / 6P` (c2 <= a <= c1 + c2),
/// minus `(a - c3)^3 / 6P` (c3 <= a), and `(a - (c1 + c2)/2) / c3` (c1 + c2 <= a <= c3).
/// The first difference is divided by `c1` exactly, and the subtracted cubes only appear
/// where their base is at most `c1`, so no quotient below is large.
#[inline(always)]
fn volume3_half(c1: f64, c2: f64, c3: f64, a: f64) -> f64 {
    if a <= c1 {
        // Tetrahedron (c1 >= a > 0).
        (a / c1) * (a / c2) * (a / c3) * (1.0 / 6.0)
    } else if a <= c2 {
        // (a^3 - (a - c1)^3) / (6 c1 c2 c3), c2 >= a > 0.
        (3.0 * a * (a - c1) + c1 * c1) / (6.0 * c2 * c3)
    } else {
        let c12 = c1 + c2;
        if a < c12 {
            // c2 < a < c1 + c2, so c1 > 0 and t / c1, s / c1 are in [0, 1).
            let t = a - c2;
            let mut num = 3.0 * a * (a - c1) + c1 * c1 - t * t * (t / c1);
            if a > c3 {
                let s = a - c3;
                num -= s * s * (s / c1);
            }
            num / (6.0 * c2 * c3)
        } else {
            // The plane crosses every vertical edge: c1 + c2 <= a <= 1/2 <= c3.
            (a - 0.5 * c12) / c3
        }
    }
}

/// Inverse of [`volume3_half`] for `0 < f <= 1/2`.
#[inline(always)]
fn plane3_half(c1: f64, c2: f64, c3: f64, f: f64) -> f64 {
    let c23 = c2 * c3;
    let v1 = c1 * c1 / (6.0 * c23);
    if f <= v1 {
        return (6.0 * f * c23 * c1).cbrt().min(c1);
    }
    let v2 = (3.0 * c2 * (c2 - c1) + c1 * c1) / (6.0 * c23);
    if f <= v2 {
        // 3 (a - c1/2)^2 + c1^2/4 = 6 c2 c3 f; the radicand is at least c1^2 / 4.
        let r = 2.0 * c23 * f - c1 * c1 * (1.0 / 12.0);
        return (0.5 * c1 + r.max(0.0).sqrt()).clamp(c1, c2);
    }
    let c12 = c1 + c2;
    if c3 >= c12 {
        // Regime 3 ends at a = c1 + c2 with V = (c1 + c2) / (2 c3), then linear.
        let v3 = 0.5 * c12 / c3;
        if f <= v3 {
            cubic_two_cuts(c1, c2, c3, f, v2).clamp(c2, c12)
        } else {
            (c3 * f + 0.5 * c12).clamp(c12, 0.5)
        }
    } else {
        // Regime 3 ends at a = c3 (< c1 + c2, so c1 > c3 - c2 >= 0), then the last cubic.
        let t = c3 - c2;
        let v3 = (3.0 * c3 * (c3 - c1) + c1 * c1 - t * t * (t / c1)) / (6.0 * c23);
        if f <= v3 {
            cubic_two_cuts(c1, c2, c3, f, v2).clamp(c2, c3)
        } else {
            cubic_three_cuts(c1, c2, c3, f).clamp(c3, 0.5)
        }
    }
}

/// Root `a` in `[c2, min(c1 + c2, c3)]` of `6 c2 c3 f = 3a^2 - 3 a c1 + c1^2 - (a - c2)^3 / c1`,
/// given `v2 = V(c2) < f`.
///
/// With `a = c1 + c2 - c1 u`, `u` in `[0, 1]`, and `g = 6 c2 c3 (f - v2) / c1` this is the
/// depressed cubic `u^3 - (6 c2 / c1) u + (6 c2 - c1 - g) / c1 = 0`, whose middle root is
/// `u`; its other two roots lie beyond `+-1.7` for every normal, so the trigonometric
/// formula is well conditioned (its argument stays in `[-0.89, 0]`).
#[inline(always)]
fn cubic_two_cuts(c1: f64, c2: f64, c3: f64, f: f64, v2: f64) -> f64 {
    if c1 < C_TINY {
        // The range [c2, c1 + c2] is negligibly narrow.
        return c2 + 0.5 * c1;
    }
    let g = 6.0 * c2 * c3 * (f - v2) / c1;
    let x = (g + c1 - 6.0 * c2) / (4.0 * c2) * (c1 / (2.0 * c2)).sqrt();
    let u = 2.0 * (2.0 * c2 / c1).sqrt() * (x.clamp(-1.0, 1.0).acos() / 3.0 - TWO_THIRDS_PI).cos();
    c1 + c2 - c1 * u.clamp(0.0, 1.0)
}

/// Root `a` in `[c3, 1/2]` of `6 c1 c2 c3 f = a^3 - (a - c1)^3 - (a - c2)^3 - (a - c3)^3`,
/// for `c3 < c1 + c2` and `V(c3) < f <= 1/2`.
///
/// With `a = 1/2 + b` and `sum c = 1` this is `b^3 - (3/4) w b - (3/2) c1 c2 c3 (1 - 2f) = 0`,
/// `w = 1 - 2 sum c^2 = c1 (2 c2 + 2 c3 - c1) - (c3 - c2)^2 > 0`, whose middle root is `b`
/// (in `[c3 - 1/2, 0]`); the other two stay well apart from it for every such normal.
#[inline(always)]
fn cubic_three_cuts(c1: f64, c2: f64, c3: f64, f: f64) -> f64 {
    if c1 < C_TINY {
        // The range [c3, 1/2] is narrower than c1 / 2.
        return 0.5 * (c3 + 0.5);
    }
    let dc = c3 - c2;
    let w = c1 * (2.0 * (c2 + c3) - c1) - dc * dc;
    let sw = w.sqrt();
    let x = 6.0 * c1 * c2 * c3 * (1.0 - 2.0 * f) / (w * sw);
    let b = sw * (x.clamp(-1.0, 1.0).acos() / 3.0 - TWO_THIRDS_PI).cos();
    0.5 + b
}

#[cfg(test)]
mod tests {
    use super::*;

    /// xorshift64*: a tiny deterministic generator for the test inputs.
    struct Rng(u64);

    impl Rng {
        fn new(seed: u64) -> Self {
            Rng(seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1)
        }
        fn next_u64(&mut self) -> u64 {
            let mut x = self.0;
            x ^= x >> 12;
            x ^= x << 25;
            x ^= x >> 27;
            self.0 = x;
            x.wrapping_mul(0x2545_F491_4F6C_DD1D)
        }
        /// Uniform in [0, 1).
        fn unit(&mut self) -> f64 {
            (self.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
        }
        /// Uniform in [lo, hi).
        fn range(&mut self, lo: f64, hi: f64) -> f64 {
            lo + (hi - lo) * self.unit()
        }
        fn below(&mut self, n: u64) -> u64 {
            self.next_u64() % n
        }
    }

    /// Component values that stress the degenerate cases.
    const SPECIAL: [f64; 10] = [
        0.0,
        1e-300,
        1e-13,
        1e-12,
        1e-8,
        1.0,
        1.0 + 1e-12,
        2.0,
        0.5,
        1e-3,
    ];

    /// A pseudo-random normal of one of several kinds: generic, with special components,
    /// axis-aligned, diagonal, near the breakpoint c3 = c1 + c2; random signs and scale.
    fn normal<const D: usize>(rng: &mut Rng) -> [f64; D] {
        loop {
            let m = normal_or_zero(rng);
            if m.iter().any(|&x| x != 0.0) {
                return m;
            }
        }
    }

    fn normal_or_zero<const D: usize>(rng: &mut Rng) -> [f64; D] {
        let mut m = [0.0; D];
        match rng.below(6) {
            0 | 1 => m.iter_mut().for_each(|x| *x = rng.range(-1.0, 1.0)),
            2 => m
                .iter_mut()
                .for_each(|x| *x = SPECIAL[rng.below(SPECIAL.len() as u64) as usize]),
            3 => {
                // Mixture of generic and special components.
                for x in m.iter_mut() {
                    *x = if rng.below(2) == 0 {
                        rng.unit()
                    } else {
                        SPECIAL[rng.below(SPECIAL.len() as u64) as usize]
                    };
                }
            }
            4 => {
                // Axis-aligned or diagonal, slightly perturbed or not.
                let k = rng.below(D as u64) as usize;
                let diag = rng.below(2) == 0;
                let eps = [0.0, 1e-14, 1e-10, 1e-6][rng.below(4) as usize];
                for (i, x) in m.iter_mut().enumerate() {
                    *x = if diag || i == k { 1.0 } else { 0.0 } + eps * rng.unit();
                }
            }
            _ => {
                // Near c3 = c1 + c2 (3D), or near-equal components (2D).
                let c1 = rng.unit();
                let c2 = rng.unit();
                let d = [0.0, 1e-13, -1e-13, 1e-9, -1e-9][rng.below(5) as usize];
                if D == 3 {
                    m[0] = c1;
                    m[1] = c2;
                    m[D - 1] = c1 + c2 + d;
                } else {
                    m[0] = c1;
                    m[1] = c1 + d;
                }
            }
        }
        for x in m.iter_mut() {
            if rng.below(2) == 0 {
                *x = -*x;
            }
        }
        let scale = 10f64.powf(rng.range(-6.0, 6.0));
        m.map(|x| x * scale)
    }

    /// Smallest and largest values of m . x over the box corners.
    fn corner_range<const D: usize>(m: &[f64; D]) -> (f64, f64) {
        let lo = m.iter().filter(|&&x| x < 0.0).sum();
        let hi = m.iter().filter(|&&x| x > 0.0).sum();
        (lo, hi)
    }

    /// Area of `{y in [0,1]^2 : p y0 + q y1 <= beta}` by Sutherland-Hodgman clipping of the
    /// unit square and the shoelace formula (independent of the module's formulas).
    fn clipped_area(p: f64, q: f64, beta: f64) -> f64 {
        let square = [[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]];
        let mut poly: Vec<[f64; 2]> = Vec::with_capacity(6);
        for i in 0..4 {
            let a = square[i];
            let b = square[(i + 1) % 4];
            let da = p * a[0] + q * a[1] - beta;
            let db = p * b[0] + q * b[1] - beta;
            if da <= 0.0 {
                poly.push(a);
            }
            if (da < 0.0 && db > 0.0) || (da > 0.0 && db < 0.0) {
                let t = da / (da - db);
                poly.push([a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1])]);
            }
        }
        let n = poly.len();
        let mut twice = 0.0;
        for i in 0..n {
            let a = poly[i];
            let b = poly[(i + 1) % n];
            twice += a[0] * b[1] - b[0] * a[1];
        }
        (0.5 * twice).clamp(0.0, 1.0)
    }

    /// Cells of the composite Simpson rule in [`reference_volume3`].
    const SIMPSON_CELLS: usize = 2000;
    /// Error bound of [`reference_volume3`]: the slice area `A(x)` is C^1 and piecewise
    /// quadratic with at most 4 kinks of `A''`, `|A''| <= m_x^2 / (|m_y| |m_z|) <= 1` when
    /// `x` is the axis of the smallest `|m_k|`. Simpson is exact on quadratics; a cell with
    /// a kink errs by at most `|jump A''| / 2 * h^3 / 3 <= h^3 / 3`, so the total is below
    /// `4 h^3 / 3` = 1.7e-10 for h = 1/2000. Plus rounding.
    const REF3_TOL: f64 =
        4.0 / 3.0 / (SIMPSON_CELLS * SIMPSON_CELLS * SIMPSON_CELLS) as f64 + 1e-13;

    /// 3D reference: composite Simpson in the axis of the smallest `|m_k|` of the exact
    /// clipped area of the 2D slice in the other two axes.
    fn reference_volume3(m: [f64; 3], alpha: f64) -> f64 {
        let mut axes = [0usize, 1, 2];
        axes.sort_by(|&i, &j| m[i].abs().partial_cmp(&m[j].abs()).unwrap());
        let (mx, p, q) = (m[axes[0]], m[axes[1]], m[axes[2]]);
        let area = |x: f64| clipped_area(p, q, alpha - mx * x);
        let h = 1.0 / SIMPSON_CELLS as f64;
        let mut sum = 0.0;
        let mut left = area(0.0);
        for i in 0..SIMPSON_CELLS {
            let x0 = i as f64 * h;
            let right = area(x0 + h);
            sum += left + 4.0 * area(x0 + 0.5 * h) + right;
            left = right;
        }
        sum * h / 6.0
    }

    /// A plane constant in (a little beyond) the range where the fraction varies.
    fn random_alpha<const D: usize>(rng: &mut Rng, m: &[f64; D]) -> f64 {
        let (lo, hi) = corner_range(m);
        let w = hi - lo;
        lo + w * rng.range(-0.05, 1.05)
    }

    #[test]
    fn area_2d_matches_polygon_clipping() {
        let mut rng = Rng::new(1);
        let mut worst: f64 = 0.0;
        for _ in 0..20_000 {
            let m: [f64; 2] = normal(&mut rng);
            let alpha = random_alpha(&mut rng, &m);
            let exact = clipped_area(m[0], m[1], alpha);
            let v = volume_fraction(m, alpha);
            assert!(
                (v - exact).abs() <= 1e-13,
                "m = {m:?}, alpha = {alpha:e}: {v} vs {exact}"
            );
            worst = worst.max((v - exact).abs());
        }
        // Hand-checked values.
        let close = |a: f64, b: f64| (a - b).abs() <= 2e-16;
        assert!(close(volume_fraction([1.0, 1.0], 0.5), 0.125));
        assert!(close(volume_fraction([1.0, 1.0], 1.0), 0.5));
        assert!(close(volume_fraction([2.0, 1.0], 2.0), 0.75));
        assert!(close(volume_fraction([0.0, -4.0], -1.0), 0.75));
        assert!(close(volume_fraction([-1.0, 3.0], 0.0), 1.0 / 6.0));
        println!("2D area vs clipping: worst {worst:e}");
    }

    #[test]
    fn volume_3d_matches_quadrature() {
        let mut rng = Rng::new(2);
        let mut worst: f64 = 0.0;
        for i in 0..500 {
            let m: [f64; 3] = normal(&mut rng);
            // Some alphas at the breakpoints of the piecewise formula.
            let alpha = if i % 5 == 0 {
                let (lo, _) = corner_range(&m);
                let mut c = m.map(f64::abs);
                c.sort_by(|a, b| a.partial_cmp(b).unwrap());
                lo + [c[0], c[1], c[0] + c[1], c[2], c[0] + c[2]][rng.below(5) as usize]
            } else {
                random_alpha(&mut rng, &m)
            };
            let reference = reference_volume3(m, alpha);
            let v = volume_fraction(m, alpha);
            assert!(
                (v - reference).abs() <= REF3_TOL,
                "m = {m:?}, alpha = {alpha:e}: {v} vs {reference}"
            );
            worst = worst.max((v - reference).abs());
        }
        // Hand-checked values: a corner tetrahedron, the half cube, a slab.
        assert!((volume_fraction([1.0, 1.0, 1.0], 1.0) - 1.0 / 6.0).abs() < 1e-16);
        assert!((volume_fraction([1.0, 1.0, 1.0], 1.5) - 0.5).abs() < 1e-16);
        assert!((volume_fraction([1.0, 2.0, 3.0], 0.6) - 0.006).abs() < 1e-16);
        assert!((volume_fraction([0.0, 0.0, -2.0], -0.5) - 0.75).abs() < 1e-16);
        println!("3D volume vs quadrature: worst {worst:e} (bound {REF3_TOL:e})");
    }

    /// Exact volume fraction for an integer normal and plane constant, as `num / den`:
    /// after reflecting negative components, inclusion-exclusion over the box corners,
    /// `sum_v (-1)^|v| (alpha - m.v)_+^D / (D! prod m_k)`, in i128 (no rounding at all).
    fn exact_fraction<const D: usize>(m: [i64; D], alpha: i64) -> (i128, i128) {
        let neg: i64 = m.iter().filter(|&&x| x < 0).sum();
        let c = m.map(|x| x.unsigned_abs() as i128);
        let a = (alpha - neg) as i128;
        let mut num = 0i128;
        for v in 0..1usize << D {
            let mut r = a;
            let mut sign = 1;
            for (k, ck) in c.iter().enumerate() {
                if v >> k & 1 == 1 {
                    r -= ck;
                    sign = -sign;
                }
            }
            if r > 0 {
                num += sign * r.pow(D as u32);
            }
        }
        let fact = if D == 2 { 2 } else { 6 };
        (num, fact * c.iter().product::<i128>())
    }

    #[test]
    fn volume_matches_exact_integer_cases() {
        let mut rng = Rng::new(9);
        let mut worst: f64 = 0.0;
        for i in 0..200_000 {
            // Magnitudes from 1 to 2e6, so normalised components down to about 2.5e-7.
            let mut m = [0i64; 3];
            for x in m.iter_mut() {
                let mag = 10f64.powf(rng.range(0.0, 6.3)) as i64;
                *x = if rng.below(2) == 0 {
                    mag.max(1)
                } else {
                    -mag.max(1)
                };
            }
            if i % 3 == 0 {
                // The breakpoint c3 = c1 + c2, exactly or nearly.
                let s = m[0].abs() + m[1].abs() + rng.below(5) as i64 - 2;
                m[2] = if m[2] < 0 { -s.max(1) } else { s.max(1) };
            }
            let lo: i64 = m.iter().filter(|&&x| x < 0).sum();
            let hi: i64 = m.iter().filter(|&&x| x > 0).sum();
            let alpha = if i % 2 == 0 {
                lo + (rng.unit() * (hi - lo) as f64) as i64
            } else {
                // Near a kink: a corner value plus a small offset.
                let v = rng.below(8);
                let corner: i64 = (0..3).filter(|k| v >> k & 1 == 1).map(|k| m[k]).sum();
                corner + rng.below(7) as i64 - 3
            };
            let mf = m.map(|x| x as f64);
            let (num, den) = exact_fraction(m, alpha);
            let exact = num as f64 / den as f64;
            let v3 = volume_fraction(mf, alpha as f64);
            assert!(
                (v3 - exact).abs() <= 2e-15,
                "m = {m:?}, alpha = {alpha}: {v3} vs {exact}"
            );
            let m2 = [m[0], m[1]];
            let alpha2 = alpha.clamp(
                m2.iter().filter(|&&x| x < 0).sum(),
                m2.iter().filter(|&&x| x > 0).sum(),
            );
            let (num, den) = exact_fraction(m2, alpha2);
            let exact2 = num as f64 / den as f64;
            let v2 = volume_fraction([mf[0], mf[1]], alpha2 as f64);
            assert!(
                (v2 - exact2).abs() <= 2e-15,
                "m = {m2:?}, alpha = {alpha2}: {v2} vs {exact2}"
            );
            worst = worst.max((v3 - exact).abs()).max((v2 - exact2).abs());
        }
        println!("volume vs exact integer cases: worst {worst:e}");
    }

    /// Worst round-trip error over many normals and fractions, checked against `tol`.
    fn round_trip<const D: usize>(seed: u64, normals: usize) -> f64 {
        let mut rng = Rng::new(seed);
        let mut worst: f64 = 0.0;
        let fixed = [
            0.0,
            1.0,
            1e-14,
            1.0 - 1e-14,
            0.5,
            1e-300,
            1e-6,
            0.25,
            0.75,
            1.0 / 6.0,
        ];
        for _ in 0..normals {
            let m: [f64; D] = normal(&mut rng);
            let (lo, hi) = corner_range(&m);
            // Fractions at the breakpoints of the volume function and near them.
            let mut c = m.map(f64::abs);
            c.sort_by(|a, b| a.partial_cmp(b).unwrap());
            let mut fs: Vec<f64> = fixed.to_vec();
            for br in [c[0], c[D - 2], c[0] + c[D - 2], c[D - 1]] {
                let v = volume_fraction(m.map(f64::abs), br);
                fs.extend([v, v * (1.0 + 1e-12), v * (1.0 - 1e-12), 1.0 - v]);
            }
            fs.extend((0..40).map(|_| rng.unit()));
            fs.extend((0..10).map(|_| 10f64.powf(rng.range(-16.0, 0.0))));
            fs.extend((0..10).map(|_| 1.0 - 10f64.powf(rng.range(-16.0, 0.0))));
            for f in fs {
                let alpha = plane_constant(m, f);
                let back = volume_fraction(m, alpha);
                let err = (back - f.clamp(0.0, 1.0)).abs();
                assert!(
                    err <= 1e-12,
                    "m = {m:?}, f = {f:e}: alpha = {alpha:e} gives {back:e}"
                );
                let slack = 1e-15 * (hi - lo);
                assert!(
                    alpha >= lo - slack && alpha <= hi + slack,
                    "m = {m:?}, f = {f}"
                );
                worst = worst.max(err);
            }
        }
        worst
    }

    #[test]
    fn round_trip_2d() {
        let worst = round_trip::<2>(3, 5000);
        println!("2D round trip: worst {worst:e}");
    }

    #[test]
    fn round_trip_3d() {
        let worst = round_trip::<3>(4, 5000);
        println!("3D round trip: worst {worst:e}");
    }

    #[test]
    fn round_trip_degenerate_normals() {
        // Exhaustive sign and magnitude combinations of the special components.
        let mut worst: f64 = 0.0;
        let vals = [
            0.0,
            1e-300,
            1e-200,
            1e-13,
            1e-12,
            1e-5,
            0.3,
            0.5,
            1.0,
            1.0 + 1e-13,
        ];
        let fs = [
            1e-14,
            1e-10,
            0.01,
            0.1,
            1.0 / 6.0,
            0.3,
            0.5,
            0.7,
            0.99,
            1.0 - 1e-14,
        ];
        for &x in &vals {
            for &y in &vals {
                for &z in &vals {
                    for signs in 0..8 {
                        let sg = |k: i32| if signs >> k & 1 == 1 { -1.0 } else { 1.0 };
                        let m = [sg(0) * x, sg(1) * y, sg(2) * z];
                        for &f in &fs {
                            let e3 = (volume_fraction(m, plane_constant(m, f)) - f).abs();
                            let m2 = [m[0], m[1]];
                            let e2 = (volume_fraction(m2, plane_constant(m2, f)) - f).abs();
                            // A zero normal has no plane: the fraction is 0 or 1 only.
                            let e3 = if x == 0.0 && y == 0.0 && z == 0.0 {
                                0.0
                            } else {
                                e3
                            };
                            let e2 = if x == 0.0 && y == 0.0 { 0.0 } else { e2 };
                            assert!(e3 <= 1e-12 && e2 <= 1e-12, "m = {m:?}, f = {f}");
                            worst = worst.max(e3).max(e2);
                        }
                    }
                }
            }
        }
        println!("degenerate round trip: worst {worst:e}");
    }

    #[test]
    fn monotone_in_alpha_and_f() {
        let mut rng = Rng::new(5);
        for _ in 0..300 {
            let m3: [f64; 3] = normal(&mut rng);
            let m2 = [m3[0], m3[1]];
            let (lo3, hi3) = corner_range(&m3);
            let (lo2, hi2) = corner_range(&m2);
            let n = 2000;
            let (mut p3, mut p2, mut q3, mut q2) = (0.0, 0.0, f64::NEG_INFINITY, f64::NEG_INFINITY);
            for i in 0..=n {
                let t = i as f64 / n as f64 * 1.2 - 0.1;
                let v3 = volume_fraction(m3, lo3 + t * (hi3 - lo3));
                let v2 = volume_fraction(m2, lo2 + t * (hi2 - lo2));
                // Two units of rounding where two branches meet.
                assert!(v3 >= p3 - 4e-16 && v2 >= p2 - 4e-16, "m = {m3:?}, t = {t}");
                assert!((0.0..=1.0).contains(&v3) && (0.0..=1.0).contains(&v2));
                p3 = v3;
                p2 = v2;
                let f = i as f64 / n as f64;
                let a3 = plane_constant(m3, f);
                let a2 = plane_constant(m2, f);
                let s3 = 4e-16 * (hi3 - lo3);
                let s2 = 4e-16 * (hi2 - lo2);
                assert!(a3 >= q3 - s3 && a2 >= q2 - s2, "m = {m3:?}, f = {f}");
                q3 = a3;
                q2 = a2;
            }
        }
    }

    #[test]
    fn complement_symmetry() {
        let mut rng = Rng::new(6);
        for _ in 0..20_000 {
            let m3: [f64; 3] = normal(&mut rng);
            let a3 = random_alpha(&mut rng, &m3);
            let s3 = volume_fraction(m3, a3) + volume_fraction(m3.map(|x| -x), -a3);
            assert!((s3 - 1.0).abs() <= 1e-14, "m = {m3:?}, alpha = {a3}: {s3}");
            let m2: [f64; 2] = normal(&mut rng);
            let a2 = random_alpha(&mut rng, &m2);
            let s2 = volume_fraction(m2, a2) + volume_fraction(m2.map(|x| -x), -a2);
            assert!((s2 - 1.0).abs() <= 1e-14, "m = {m2:?}, alpha = {a2}: {s2}");
        }
    }

    #[test]
    fn scale_invariance() {
        let mut rng = Rng::new(7);
        // Includes factors that push sum |m| outside the fast path.
        let factors = [
            1e-300, 1e-290, 1e-150, 1e-5, 0.37, 3.0, 1e7, 1e150, 1e290, 1e300,
        ];
        for _ in 0..3000 {
            let m: [f64; 3] = normal(&mut rng);
            let alpha = random_alpha(&mut rng, &m);
            let f = rng.unit();
            let v = volume_fraction(m, alpha);
            let v2 = volume_fraction([m[0], m[1]], alpha);
            let pc = plane_constant(m, f);
            let (lo, hi) = corner_range(&m);
            for &t in &factors {
                let mt = m.map(|x| x * t);
                let lost = |(x, y): (&f64, &f64)| *x != 0.0 && y.abs() < 1e-290;
                if mt.iter().any(|x| !x.is_finite()) || m.iter().zip(&mt).any(lost) {
                    // Overflow, or underflow into a loss of the components' precision.
                    continue;
                }
                let vt = volume_fraction(mt, alpha * t);
                assert!((vt - v).abs() <= 1e-14, "m = {m:?}, t = {t}: {vt} vs {v}");
                let v2t = volume_fraction([mt[0], mt[1]], alpha * t);
                assert!(
                    (v2t - v2).abs() <= 1e-14,
                    "m = {m:?}, t = {t}: {v2t} vs {v2}"
                );
                let pct = plane_constant(mt, f) / t;
                assert!((pct - pc).abs() <= 1e-14 * (hi - lo), "m = {m:?}, t = {t}");
            }
        }
        // Huge components whose sum overflows, and tiny ones whose sum is subnormal.
        let big = [1e308, -1e308, 1e308];
        assert!((volume_fraction(big, 0.0) - volume_fraction([1.0, -1.0, 1.0], 0.0)).abs() < 1e-15);
        assert!(
            (plane_constant(big, 0.5) / 1e308 - plane_constant([1.0, -1.0, 1.0], 0.5)).abs()
                < 1e-15
        );
        let tiny = [3e-320, 1e-320, 0.0];
        assert!((volume_fraction(tiny, 2e-320) - 0.5).abs() < 1e-3);
        assert!((plane_constant([1e-310, 1e-310], 0.5) - 1e-310).abs() < 1e-313);
    }

    #[test]
    fn axis_aligned_and_diagonal_normals() {
        let fs = [0.0, 1e-14, 0.1, 1.0 / 3.0, 0.5, 0.9, 1.0 - 1e-14, 1.0];
        for &f in &fs {
            assert!((plane_constant([1.0, 0.0], f) - f).abs() <= 1e-16);
            assert!((plane_constant([0.0, 2.0], f) - 2.0 * f).abs() <= 2e-16);
            assert!((plane_constant([-1.0, 0.0, 0.0], f) - (f - 1.0)).abs() <= 2e-16);
            assert!((plane_constant([0.0, 0.0, -3.0], f) - 3.0 * (f - 1.0)).abs() <= 5e-16);
            assert!((plane_constant([0.0, 1e-13, 1.0], f) - f).abs() <= 2e-13);
            assert!((volume_fraction([0.0, 1.0, 0.0], f) - f).abs() <= 1e-16);
            assert!((volume_fraction([0.0, 0.0, -1.0], f - 1.0) - f).abs() <= 1e-16);
        }
        // Diagonals: corner triangle 2D alpha = sqrt(2 f) and tetrahedron alpha = cbrt(6 f).
        for &f in &[1e-12, 0.01, 0.1, 1.0 / 6.0] {
            let a3 = plane_constant([1.0, 1.0, 1.0], f);
            assert!((a3 - (6.0 * f).cbrt()).abs() <= 1e-15, "f = {f}: {a3}");
            let g = 1.0 - f;
            let a3n = plane_constant([-1.0, -1.0, -1.0], g);
            assert!(
                (a3n + (6.0 * (1.0 - g)).cbrt()).abs() <= 1e-15,
                "f = {f}: {a3n}"
            );
        }
        for &f in &[1e-12, 0.01, 0.1, 0.5] {
            let a2 = plane_constant([1.0, 1.0], f);
            assert!((a2 - (2.0 * f).sqrt()).abs() <= 1e-15, "f = {f}: {a2}");
        }
        assert!((plane_constant([1.0, 1.0, 1.0], 0.5) - 1.5).abs() <= 1e-15);
    }

    #[test]
    fn clamping_and_special_inputs() {
        let m = [0.5, -2.0, 1.0];
        assert_eq!(plane_constant(m, -0.5), -2.0);
        assert_eq!(plane_constant(m, 0.0), -2.0);
        assert_eq!(plane_constant(m, 1.0), 1.5);
        assert_eq!(plane_constant(m, 7.0), 1.5);
        assert_eq!(plane_constant([-1.0, -2.0], 2.0), 0.0);
        assert_eq!(volume_fraction(m, -2.0), 0.0);
        assert_eq!(volume_fraction(m, 1.5), 1.0);
        assert_eq!(volume_fraction(m, f64::INFINITY), 1.0);
        assert_eq!(volume_fraction(m, f64::NEG_INFINITY), 0.0);
        // The zero normal.
        assert_eq!(volume_fraction([0.0, 0.0], 0.0), 1.0);
        assert_eq!(volume_fraction([0.0, -0.0, 0.0], 1e-300), 1.0);
        assert_eq!(volume_fraction([0.0, 0.0, 0.0], -1e-300), 0.0);
        assert_eq!(plane_constant([0.0, 0.0, 0.0], 0.3), 0.0);
        // NaN propagates.
        assert!(volume_fraction(m, f64::NAN).is_nan());
        assert!(plane_constant(m, f64::NAN).is_nan());
        assert!(volume_fraction([f64::NAN, 1.0], 0.5).is_nan());
        assert!(plane_constant([1.0, f64::NAN, 0.0], 0.5).is_nan());
        // Exact ends of the fraction.
        let mut rng = Rng::new(8);
        for _ in 0..1000 {
            let m: [f64; 3] = normal(&mut rng);
            assert_eq!(volume_fraction(m, plane_constant(m, 0.0)), 0.0, "m = {m:?}");
            let (lo, hi) = corner_range(&m);
            assert!(volume_fraction(m, lo - 1e-3 * (hi - lo)) == 0.0);
            assert!(volume_fraction(m, hi + 1e-3 * (hi - lo)) == 1.0);
            assert!(volume_fraction(m, plane_constant(m, 1.0)) >= 1.0 - 1e-15);
        }
    }
}
