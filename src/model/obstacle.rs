//! Star-shaped obstacles: obstacle functions O_i (eq 33) and star-to-disk maps T_i (eqs 34-35).

use crate::Scalar;
use nalgebra::{Point2, UnitComplex, Vector2};

/// A superellipse `|x'/a|^n + |y'/b|^n = 1` in its own rotated frame (ellipse: n = 2; circle: a = b).
#[derive(Debug, Clone, PartialEq)]
pub struct Superellipse {
    /// Centre in the world frame, m.
    pub center: Point2<f64>,
    /// Semi-axes (a, b) along the shape's own x' and y', m.
    pub semi_axes: Vector2<f64>,
    /// The exponent n (2: ellipse; 4: the paper's quartic obstacles).
    pub exponent: f64,
    /// Rotation of the shape's frame from the world frame (counter-clockwise).
    pub rotation: UnitComplex<f64>,
}

impl Superellipse {
    /// `|x'/a|^n + |y'/b|^n` at `(x, y)`, generic over dual numbers for exact derivatives.
    #[inline]
    pub fn level<D: Scalar>(&self, x: D, y: D) -> D {
        let dx = x - self.center.x;
        let dy = y - self.center.y;
        let (c, s) = (self.rotation.re, self.rotation.im);
        // Rotate the offset into the shape's frame (by -rotation).
        let u = dx * c + dy * s;
        let v = dy * c - dx * s;
        abs_pow(u * (1.0 / self.semi_axes.x), self.exponent)
            + abs_pow(v * (1.0 / self.semi_axes.y), self.exponent)
    }

    /// The same shape grown outwards by `d` on each semi-axis (`d < 0` shrinks it).
    pub fn grown(&self, d: f64) -> Self {
        Superellipse {
            semi_axes: self.semi_axes.add_scalar(d),
            ..self.clone()
        }
    }

    /// Outward unit normal at a boundary point.
    pub fn normal(&self, p: &Point2<f64>) -> Vector2<f64> {
        let (_, g) = num_dual::gradient(
            |v: nalgebra::SVector<_, 2>| self.level(v[0], v[1]),
            &Vector2::new(p.x, p.y),
        );
        g.normalize()
    }

    /// The least uniform growth of the semi-axes (shrink for `d < 0`) for which the shape
    /// contains every disk of radius `d` centred on the footprint (or, shrunk, lies at least
    /// `|d|` inside it), found on the offset curve; `None` if shrinking leaves nothing.
    pub fn inflated(&self, d: f64) -> Option<Self> {
        if d == 0.0 {
            return Some(self.clone());
        }
        let offsets: Vec<Point2<f64>> = (0..INFLATION_SAMPLES)
            .map(|k| {
                let p = self.boundary_point(
                    2.0 * std::f64::consts::PI * k as f64 / INFLATION_SAMPLES as f64,
                );
                p + self.normal(&p) * d
            })
            .collect();
        let ok = |g: f64| {
            let s = self.grown(g.copysign(d));
            offsets.iter().all(|q| {
                let l = s.level(q.x, q.y);
                if d > 0.0 {
                    l <= 1.0
                } else {
                    l >= 1.0
                }
            })
        };
        if !offsets
            .iter()
            .all(|q| q.coords.iter().all(|c| c.is_finite()))
        {
            return None;
        }
        let (mut lo, mut hi) = (d.abs(), d.abs());
        let mut doublings = 0;
        while !ok(hi) {
            lo = hi;
            hi *= 2.0;
            doublings += 1;
            if doublings > 64 || (d < 0.0 && hi >= self.semi_axes.min()) {
                return None;
            }
        }
        for _ in 0..48 {
            let mid = 0.5 * (lo + hi);
            if ok(mid) {
                hi = mid
            } else {
                lo = mid
            }
        }
        // A hair more than the sampled optimum covers the gaps between samples.
        let g = hi * 1.001;
        let s = self.grown(g.copysign(d));
        (s.semi_axes.min() > 0.0).then_some(s)
    }

    /// The boundary point in the direction `phi` (shape frame angle) from the centre.
    pub fn boundary_point(&self, phi: f64) -> Point2<f64> {
        let (c, s) = (phi.cos(), phi.sin());
        let n = self.exponent;
        // Radius along the ray: r^n (|c/a|^n + |s/b|^n) = 1.
        let k = (c / self.semi_axes.x).abs().powf(n) + (s / self.semi_axes.y).abs().powf(n);
        let r = k.powf(-1.0 / n);
        self.center + self.rotation * Vector2::new(r * c, r * s)
    }
}

/// Points on the offset curve used to size an inflation.
const INFLATION_SAMPLES: usize = 2880;

/// `x^(1/n)` for `x > 0` with exact derivatives: square roots for n = 2 and 4, where `powf`
/// would cost a call to `pow`.
#[inline]
pub fn root<D: Scalar>(x: D, n: f64) -> D {
    if n == 2.0 {
        x.sqrt()
    } else if n == 4.0 {
        x.sqrt().sqrt()
    } else {
        x.powf(1.0 / n)
    }
}

/// `|x|^n` with exact derivatives: integer powers where `n` is an integer, and the
/// limit 0 at `x = 0` where `n > 2` is not (there `powf` would give NaN).
#[inline(always)]
pub fn abs_pow<D: Scalar>(x: D, n: f64) -> D {
    // Integer test without a call to `trunc`.
    if n.abs() <= i32::MAX as f64 && (n as i32) as f64 == n {
        // The common exponents as constants, so the `powi` inside `powi` folds away.
        match n as i32 {
            2 => x.powi(2),
            4 => x.powi(4),
            k if k % 2 == 0 => x.powi(k),
            k => x.abs().powi(k),
        }
    } else if x.re() == 0.0 {
        x * 0.0
    } else {
        x.abs().powf(n)
    }
}

/// Which side of the shape is the obstacle.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Side {
    /// O_0: the workspace is the inside of the outer boundary.
    Boundary,
    /// O_i, i >= 1: the obstacle is the inside of the shape.
    Inner,
}

/// An obstacle O_i with its model disk (ρ_i, p_i) and star centre q_i.
#[derive(Debug, Clone, PartialEq)]
pub struct StarObstacle {
    /// The name messages give: the world file's `name`, else its place in the file
    /// (`boundary`, `obstacles[0]`, ...).
    pub name: String,
    /// The shape whose level set 1 is the obstacle's boundary (inflated).
    pub shape: Superellipse,
    /// Whether the obstacle is the outside (O_0) or the inside of the shape.
    pub side: Side,
    /// ρ_i: radius of the model disk.
    pub disk_radius: f64,
    /// p_i: centre of the model disk.
    pub disk_center: Point2<f64>,
    /// q_i: centre of the star.
    pub star_center: Point2<f64>,
}

impl StarObstacle {
    /// Obstacle function O_i (eq 33): zero on the boundary, positive in free space.
    #[inline]
    pub fn value<D: Scalar>(&self, x: D, y: D) -> D {
        let l = self.shape.level(x, y);
        match self.side {
            Side::Inner => l - 1.0,
            Side::Boundary => -l + 1.0,
        }
    }

    /// O_i at a point, without derivatives.
    pub fn at(&self, p: &Point2<f64>) -> f64 {
        self.value(p.x, p.y)
    }

    /// Star-to-disk map T_i (eq 34; eq 35 for the boundary), given O_i(r) already evaluated.
    #[inline]
    pub fn to_disk<D: Scalar>(&self, x: D, y: D, o: D) -> (D, D) {
        let dx = x - self.star_center.x;
        let dy = y - self.star_center.y;
        let d2 = dx * dx + dy * dy;
        if d2.re() == 0.0 {
            // The ray is undefined at q_i: T_0 -> p_0 there (1 - O_0 -> 0); inner q_i are never free.
            return (x * 0.0 + self.disk_center.x, y * 0.0 + self.disk_center.y);
        }
        let stretch = match self.side {
            Side::Inner => o + 1.0,
            Side::Boundary => -o + 1.0,
        };
        let k = stretch * self.disk_radius / d2.sqrt();
        (dx * k + self.disk_center.x, dy * k + self.disk_center.y)
    }

    /// Ô_i (eq 39): the model disk's own obstacle function.
    #[inline]
    pub fn model_value<D: Scalar>(&self, xh: D, yh: D) -> D {
        let dx = xh - self.disk_center.x;
        let dy = yh - self.disk_center.y;
        let q = dx * dx + dy * dy;
        let rho2 = self.disk_radius * self.disk_radius;
        match self.side {
            Side::Inner => q - rho2,
            Side::Boundary => -q + rho2,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    fn quartic() -> Superellipse {
        Superellipse {
            center: Point2::new(-1.5, 0.0),
            semi_axes: Vector2::new(1.0, 1.0),
            exponent: 4.0,
            rotation: UnitComplex::new(0.0),
        }
    }

    #[test]
    fn level_matches_the_papers_obstacle_function() {
        let s = quartic();
        let (x, y) = (0.3_f64, -0.7_f64);
        let paper = (x + 1.5).powi(4) + y.powi(4);
        assert!((s.level(x, y) - paper).abs() < 1e-14);
    }

    #[test]
    fn boundary_points_lie_on_the_boundary() {
        let mut s = quartic();
        s.rotation = UnitComplex::new(0.4);
        s.semi_axes = Vector2::new(1.3, 0.6);
        s.exponent = 2.5;
        for k in 0..64 {
            let p = s.boundary_point(2.0 * PI * k as f64 / 64.0);
            assert!((s.level(p.x, p.y) - 1.0).abs() < 1e-12, "k = {k}");
        }
    }

    #[test]
    fn abs_pow_is_finite_at_zero_for_real_exponents() {
        use num_dual::Dual2_64;
        let x = Dual2_64::from_re(0.0).derivative();
        let y = abs_pow(x, 2.5);
        assert_eq!((y.re, y.v1, y.v2), (0.0, 0.0, 0.0));
        let y = abs_pow(Dual2_64::from_re(-2.0).derivative(), 3.0);
        assert!((y.re - 8.0).abs() < 1e-14 && (y.v1 + 12.0).abs() < 1e-12);
    }
}
