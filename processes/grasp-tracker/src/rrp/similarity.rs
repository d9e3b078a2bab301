//! The 2-D similarity `p -> s R(theta) p + t`: the 4-DoF shape space of the active
//! contour (thesis section 3.4.1: translations on the image plane, rotations about its
//! normal, changes of scale), with composition, inverse and the closed-form weighted
//! least-squares fit.

use dexpipe_world::geometry::point::{dot, is_finite, norm_squared, sub};

use super::{validate_points, Point, RrpError};

/// Smallest scale a [`Similarity`] may have.
pub const MIN_SCALE: f64 = 1.0e-9;

/// Largest scale a [`Similarity`] may have.
pub const MAX_SCALE: f64 = 1.0e9;

/// A 2-D similarity `p -> s R(theta) p + t`, stored as `z = a + i b = s e^{i theta}` and `t`.
///
/// Invariant: all values finite and `MIN_SCALE <= s <= MAX_SCALE`, so the inverse always
/// exists.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Similarity {
    a: f64,
    b: f64,
    t: Point,
}

impl Default for Similarity {
    fn default() -> Self {
        Self::IDENTITY
    }
}

impl Similarity {
    /// The identity transform.
    pub const IDENTITY: Self = Self {
        a: 1.0,
        b: 0.0,
        t: [0.0, 0.0],
    };

    /// Builds `p -> scale * R(rotation_rad) * p + translation_px`.
    ///
    /// `rotation_rad` is counter-clockwise in a y-up frame, i.e. clockwise on screen
    /// (image y points down).
    pub fn new(scale: f64, rotation_rad: f64, translation_px: Point) -> Result<Self, RrpError> {
        if !scale.is_finite() || !rotation_rad.is_finite() {
            return Err(RrpError::NonFinite);
        }
        let (s, c) = rotation_rad.sin_cos();
        Self::from_linear(scale * c, scale * s, translation_px)
    }

    /// Builds `p -> [a x - b y + tx, b x + a y + ty]` (linear part `a + i b`).
    pub fn from_linear(a: f64, b: f64, translation_px: Point) -> Result<Self, RrpError> {
        if !a.is_finite() || !b.is_finite() || !is_finite(translation_px) {
            return Err(RrpError::NonFinite);
        }
        let s = a.hypot(b);
        if !(MIN_SCALE..=MAX_SCALE).contains(&s) {
            return Err(RrpError::Degenerate("similarity scale out of range"));
        }
        Ok(Self {
            a,
            b,
            t: translation_px,
        })
    }

    /// Scale factor `s > 0`.
    pub fn scale(&self) -> f64 {
        self.a.hypot(self.b)
    }

    /// Rotation angle in radians, in `(-pi, pi]`.
    pub fn rotation_rad(&self) -> f64 {
        self.b.atan2(self.a)
    }

    /// Translation in pixels (the image of the origin).
    pub fn translation_px(&self) -> Point {
        self.t
    }

    /// Linear part `[a, b]` with `a = s cos(theta)`, `b = s sin(theta)`.
    pub fn linear(&self) -> [f64; 2] {
        [self.a, self.b]
    }

    /// Applies the transform to a point.
    #[inline]
    pub fn apply(&self, p: Point) -> Point {
        [
            self.a * p[0] - self.b * p[1] + self.t[0],
            self.b * p[0] + self.a * p[1] + self.t[1],
        ]
    }

    /// Applies only the rotation-and-scale part (for direction vectors).
    #[inline]
    pub fn apply_linear(&self, v: Point) -> Point {
        [self.a * v[0] - self.b * v[1], self.b * v[0] + self.a * v[1]]
    }

    /// `self ∘ other`: first `other`, then `self`.
    pub fn compose(&self, other: &Similarity) -> Result<Self, RrpError> {
        let a = self.a * other.a - self.b * other.b;
        let b = self.a * other.b + self.b * other.a;
        Self::from_linear(a, b, self.apply(other.t))
    }

    /// The inverse transform.
    pub fn inverse(&self) -> Result<Self, RrpError> {
        let s2 = self.a * self.a + self.b * self.b;
        let ia = self.a / s2;
        let ib = -self.b / s2;
        let t = [
            -(ia * self.t[0] - ib * self.t[1]),
            -(ib * self.t[0] + ia * self.t[1]),
        ];
        Self::from_linear(ia, ib, t)
    }

    /// Largest displacement, in pixels, between `self` and `other` over the points `p`
    /// with `|p - center_px| <= radius_px`.
    pub fn max_difference_px(&self, other: &Similarity, center_px: Point, radius_px: f64) -> f64 {
        let dz = [self.a - other.a, self.b - other.b];
        let dc = sub(self.apply(center_px), other.apply(center_px));
        norm_squared(dz).sqrt() * radius_px.abs() + norm_squared(dc).sqrt()
    }

    /// Closed-form weighted least-squares similarity mapping `src` onto `dst`
    /// (2-D Umeyama/Procrustes, minimising `sum w_i |T(src_i) - dst_i|^2`).
    ///
    /// Needs at least two points with non-zero weight, coordinates within
    /// [`MAX_COORD_PX`](super::MAX_COORD_PX), and a source set that does not collapse to a single point; `weights` (if given) must be finite, non-negative and
    /// not all zero.
    pub fn fit(src: &[Point], dst: &[Point], weights: Option<&[f64]>) -> Result<Self, RrpError> {
        if src.len() != dst.len() {
            return Err(RrpError::LengthMismatch {
                src: src.len(),
                dst: dst.len(),
            });
        }
        validate_points(src, 2)?;
        validate_points(dst, 2)?;
        if let Some(w) = weights {
            if w.len() != src.len() {
                return Err(RrpError::LengthMismatch {
                    src: src.len(),
                    dst: w.len(),
                });
            }
            if w.iter().any(|x| !x.is_finite() || *x < 0.0) {
                return Err(RrpError::InvalidWeights("weights must be finite and >= 0"));
            }
        }
        let weight = |i: usize| weights.and_then(|w| w.get(i).copied()).unwrap_or(1.0);
        let mut sw = 0.0;
        let mut cs = [0.0, 0.0];
        let mut cd = [0.0, 0.0];
        let mut nonzero = 0usize;
        for (i, (p, q)) in src.iter().zip(dst).enumerate() {
            let w = weight(i);
            if w > 0.0 {
                nonzero += 1;
            }
            sw += w;
            cs = [cs[0] + w * p[0], cs[1] + w * p[1]];
            cd = [cd[0] + w * q[0], cd[1] + w * q[1]];
        }
        if !sw.is_finite() || sw <= 0.0 {
            return Err(RrpError::InvalidWeights("weights sum to zero"));
        }
        if nonzero < 2 {
            return Err(RrpError::TooFewPoints {
                got: nonzero,
                min: 2,
            });
        }
        cs = [cs[0] / sw, cs[1] / sw];
        cd = [cd[0] / sw, cd[1] / sw];
        let mut var = 0.0;
        let mut num_a = 0.0;
        let mut num_b = 0.0;
        for (i, (p, q)) in src.iter().zip(dst).enumerate() {
            let w = weight(i);
            let u = sub(*p, cs);
            let v = sub(*q, cd);
            var += w * norm_squared(u);
            num_a += w * dot(u, v);
            num_b += w * (u[0] * v[1] - u[1] * v[0]);
        }
        // Weighted mean squared spread of the source below (1e-6 px)^2: coincident points.
        let spread_px2 = var / sw;
        if spread_px2.is_nan() || spread_px2 <= 1.0e-12 {
            return Err(RrpError::Degenerate("source points coincide"));
        }
        let a = num_a / var;
        let b = num_b / var;
        let t = [
            cd[0] - (a * cs[0] - b * cs[1]),
            cd[1] - (b * cs[0] + a * cs[1]),
        ];
        Self::from_linear(a, b, t)
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;
    use crate::rrp::test_support::pose_err;
    use dexpipe_world::geometry::point::distance;

    #[test]
    fn similarity_fit_compose_inverse() {
        let t = Similarity::new(1.3, 0.7, [12.0, -5.0]).unwrap();
        let src: Vec<Point> = (0..10)
            .map(|i| [i as f64 * 3.0, (i * i) as f64 * 0.5])
            .collect();
        let dst: Vec<Point> = src.iter().map(|p| t.apply(*p)).collect();
        let f = Similarity::fit(&src, &dst, None).unwrap();
        assert!((f.scale() - 1.3).abs() < 1e-12 && (f.rotation_rad() - 0.7).abs() < 1e-12);
        assert!(distance(f.translation_px(), [12.0, -5.0]) < 1e-9);
        // Weights: an outlier with zero weight does not matter.
        let mut dst2 = dst.clone();
        dst2[3] = [1000.0, 1000.0];
        let mut w = vec![1.0; 10];
        w[3] = 0.0;
        let f2 = Similarity::fit(&src, &dst2, Some(&w)).unwrap();
        assert!(pose_err(&f2, &t, &src) < 1e-9);
        let id = t.compose(&t.inverse().unwrap()).unwrap();
        assert!(pose_err(&id, &Similarity::IDENTITY, &src) < 1e-9);
        let u = Similarity::new(0.5, -1.0, [3.0, 4.0]).unwrap();
        let p = [7.0, -2.0];
        assert!(distance(t.compose(&u).unwrap().apply(p), t.apply(u.apply(p))) < 1e-12);
        assert!(Similarity::fit(&[[1.0, 1.0]; 4], &dst[..4], None).is_err());
        assert!(Similarity::fit(&src, &dst[..4], None).is_err());
        assert!(Similarity::fit(&src, &dst, Some(&[0.0; 10])).is_err());
        assert!(Similarity::fit(&src, &dst, Some(&[-1.0; 10])).is_err());
        assert!(Similarity::fit(&src, &[[2.0, 2.0]; 10], None).is_err());
    }
}
