//! Geometry of the cross-section: point tests for painted regions and the exact area of
//! a disc cut by an axis-aligned rectangle (for the rigid shaft and housing).

use super::schema::Shape;

impl Shape {
    /// True if the point (x, y) lies inside the shape.
    pub fn contains(&self, x: f64, y: f64) -> bool {
        match self {
            Shape::Circle { centre, radius } => {
                let (dx, dy) = (x - centre[0], y - centre[1]);
                dx * dx + dy * dy < radius * radius
            }
            Shape::Annulus {
                centre,
                inner,
                outer,
            } => {
                let r2 = (x - centre[0]).powi(2) + (y - centre[1]).powi(2);
                r2 > inner * inner && r2 < outer * outer
            }
            Shape::Box { min, max } => x > min[0] && x < max[0] && y > min[1] && y < max[1],
            Shape::Sector {
                centre,
                inner,
                outer,
                theta_min,
                theta_max,
            } => {
                let (dx, dy) = (x - centre[0], y - centre[1]);
                let r2 = dx * dx + dy * dy;
                if r2 <= inner * inner || r2 >= outer * outer {
                    return false;
                }
                let th = dy.atan2(dx).to_degrees();
                // bring theta into [theta_min, theta_min + 360)
                let t = theta_min + (th - theta_min).rem_euclid(360.0);
                t < *theta_max
            }
            Shape::Polygon { points } => {
                let n = points.len();
                let mut inside = false;
                let mut j = n - 1;
                for i in 0..n {
                    let (xi, yi) = (points[i][0], points[i][1]);
                    let (xj, yj) = (points[j][0], points[j][1]);
                    if (yi > y) != (yj > y) && x < (xj - xi) * (y - yi) / (yj - yi) + xi {
                        inside = !inside;
                    }
                    j = i;
                }
                inside
            }
        }
    }
}

/// Integral of sqrt(r^2 - x^2) dx from 0 to x, |x| <= r.
fn chord_integral(x: f64, r: f64) -> f64 {
    let x = x.clamp(-r, r);
    0.5 * (x * (r * r - x * x).max(0.0).sqrt() + r * r * (x / r).asin())
}

/// The share of the rectangle [x0, x1] x [y0, y1] that the disc of radius `r` centred at
/// the origin covers: [`disc_rect_area`] over the rectangle's own area, so exactly 1 for a
/// rectangle inside the disc and exactly 0 for one clear of it. (Dividing by a cell area
/// h0 h1 instead leaves 1 +- 1e-16 in a cell inside, since x0 + h - x0 is not h, which
/// makes every cell of a rigid body, and through the housing's 1 - fraction every cell
/// of its bore, look cut.)
pub fn disc_rect_fraction(r: f64, x0: f64, x1: f64, y0: f64, y1: f64) -> f64 {
    let rect = (x1 - x0) * (y1 - y0);
    if rect <= 0.0 {
        return 0.0;
    }
    disc_rect_area(r, x0, x1, y0, y1) / rect
}

/// Exact area of the intersection of the disc of radius `r` centred at the origin with
/// the rectangle [x0, x1] x [y0, y1].
pub fn disc_rect_area(r: f64, x0: f64, x1: f64, y0: f64, y1: f64) -> f64 {
    let a = x0.max(-r);
    let b = x1.min(r);
    if b <= a || y1 <= y0 {
        return 0.0;
    }
    // the rectangle inside the disc, or clear of it (the nearest point outside)
    let far = |lo: f64, hi: f64| lo.abs().max(hi.abs());
    let near = |lo: f64, hi: f64| {
        if lo > 0.0 {
            lo
        } else if hi < 0.0 {
            -hi
        } else {
            0.0
        }
    };
    let r2 = r * r;
    if far(x0, x1).powi(2) + far(y0, y1).powi(2) <= r2 {
        return (x1 - x0) * (y1 - y0);
    }
    if near(x0, x1).powi(2) + near(y0, y1).powi(2) >= r2 {
        return 0.0;
    }
    // breakpoints where the circle crosses y = y0 or y = y1
    let mut xs = [0.0; 6];
    xs[0] = a;
    xs[1] = b;
    let mut n = 2;
    for y in [y0, y1] {
        if y.abs() < r {
            let s = (r2 - y * y).sqrt();
            for x in [-s, s] {
                if x > a && x < b {
                    xs[n] = x;
                    n += 1;
                }
            }
        }
    }
    let xs = &mut xs[..n];
    xs.sort_by(|p, q| p.total_cmp(q));
    let mut area = 0.0;
    for w in xs.windows(2) {
        let (xa, xb) = (w[0], w[1]);
        if xb <= xa {
            continue;
        }
        let xm = 0.5 * (xa + xb);
        let s = (r * r - xm * xm).max(0.0).sqrt();
        let top_is_circle = s < y1;
        let bot_is_circle = -s > y0;
        let top = if top_is_circle { s } else { y1 };
        let bot = if bot_is_circle { -s } else { y0 };
        if top <= bot {
            continue;
        }
        let si = chord_integral(xb, r) - chord_integral(xa, r);
        let top_int = if top_is_circle { si } else { y1 * (xb - xa) };
        let bot_int = if bot_is_circle { -si } else { y0 * (xb - xa) };
        area += top_int - bot_int;
    }
    area.max(0.0)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn disc_area_matches_quadrature() {
        let r = 0.7;
        let cases = [
            (-1.0, 1.0, -1.0, 1.0),
            (0.0, 1.0, 0.0, 1.0),
            (0.2, 0.5, -0.3, 0.6),
            (-0.9, -0.4, 0.1, 0.9),
            (0.6, 0.8, -0.1, 0.1),
        ];
        for (x0, x1, y0, y1) in cases {
            let n = 2000;
            let mut q = 0.0;
            for i in 0..n {
                for j in 0..n {
                    let x = x0 + (i as f64 + 0.5) * (x1 - x0) / n as f64;
                    let y = y0 + (j as f64 + 0.5) * (y1 - y0) / n as f64;
                    if x * x + y * y < r * r {
                        q += 1.0;
                    }
                }
            }
            q *= (x1 - x0) * (y1 - y0) / (n * n) as f64;
            let a = disc_rect_area(r, x0, x1, y0, y1);
            assert!((a - q).abs() < 2e-5, "{a} vs {q}");
        }
        let full = disc_rect_area(r, -1.0, 1.0, -1.0, 1.0);
        assert!((full - std::f64::consts::PI * r * r).abs() < 1e-14);
    }

    #[test]
    fn sector_wraps_angles() {
        let s = Shape::Sector {
            centre: [0.0, 0.0],
            inner: 1.0,
            outer: 2.0,
            theta_min: 145.0,
            theta_max: 215.0,
        };
        assert!(s.contains(-1.5, 0.0));
        assert!(!s.contains(1.5, 0.0));
        assert!(s.contains(-1.5, -0.3));
    }
}
