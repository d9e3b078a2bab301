//! The closed uniform cubic B-spline that models the object's outer border (thesis
//! section 3.4.1: B-splines as active contours, sampled for the reference points), with
//! its least-squares fit to a closed contour.

use nalgebra::DMatrix;

use dexpipe_world::geometry::point::{lerp, norm_squared, sub};

use super::{validate_points, Point, RrpError, Similarity, MIN_CONTOUR_POINTS};

/// Uniform cubic B-spline basis at local parameter `t` in `[0, 1]`.
#[inline]
fn basis(t: f64) -> [f64; 4] {
    let t2 = t * t;
    let t3 = t2 * t;
    let s = 1.0 - t;
    [
        s * s * s / 6.0,
        (3.0 * t3 - 6.0 * t2 + 4.0) / 6.0,
        (-3.0 * t3 + 3.0 * t2 + 3.0 * t + 1.0) / 6.0,
        t3 / 6.0,
    ]
}

/// Derivative of [`basis`] with respect to `t`.
#[inline]
fn basis_derivative(t: f64) -> [f64; 4] {
    let s = 1.0 - t;
    [
        -0.5 * s * s,
        (3.0 * t * t - 4.0 * t) / 2.0,
        (-3.0 * t * t + 2.0 * t + 1.0) / 2.0,
        0.5 * t * t,
    ]
}

/// Span index `k < n` and local parameter of the normalised periodic parameter `u`, and
/// the four control indices `k-1 .. k+2 (mod n)`. Requires `n >= 1`.
#[inline]
fn span(u: f64, n: usize) -> ([usize; 4], f64) {
    let u = if u.is_finite() {
        u.rem_euclid(1.0)
    } else {
        0.0
    };
    let v = u * n as f64;
    let kf = v.floor();
    let mut t = v - kf;
    // `v >= 0`, so the cast is exact for the floor; `rem_euclid` may round up to 1.0.
    let mut k = kf as usize;
    if k >= n {
        k = 0;
        t = 0.0;
    }
    ([(k + n - 1) % n, k, (k + 1) % n, (k + 2) % n], t)
}

/// A closed uniform cubic B-spline with `num_control` control points (pixels).
///
/// The curve is parameterised by the normalised periodic parameter `u` in `[0, 1)`;
/// control point `k` is attached to `u = k / num_control` (the curve passes near it).
#[derive(Debug, Clone, PartialEq)]
pub struct ClosedBSpline {
    control_px: Vec<Point>,
}

impl ClosedBSpline {
    /// Minimum number of control points.
    pub const MIN_CONTROL: usize = 4;
    /// Maximum number of control points.
    pub const MAX_CONTROL: usize = 1024;
    /// Minimum number of resampled contour points per spline span used by [`Self::fit`].
    const SAMPLES_PER_SPAN: usize = 8;

    /// Builds a spline from its control points.
    pub fn from_control_points(control_px: Vec<Point>) -> Result<Self, RrpError> {
        if control_px.len() > Self::MAX_CONTROL {
            return Err(RrpError::TooManyPoints {
                got: control_px.len(),
                max: Self::MAX_CONTROL,
            });
        }
        validate_points(&control_px, Self::MIN_CONTROL)?;
        Ok(Self { control_px })
    }

    /// Least-squares fit of a closed spline to a closed contour.
    ///
    /// The contour is resampled uniformly in arc length (at least 8 samples per span, at
    /// least as many samples as contour points); sample `i` of `S` gets the parameter
    /// `u = i / S` (uniform arc-length parameterisation, starting at the contour's first
    /// point). The periodic normal equations are solved by Cholesky. Allocates; meant for
    /// (re)synthesis, not for every frame.
    pub fn fit(contour: &[Point], num_control: usize) -> Result<Self, RrpError> {
        if !(Self::MIN_CONTROL..=Self::MAX_CONTROL).contains(&num_control) {
            return Err(RrpError::InvalidSettings {
                field: "num_control",
                reason: "must be in 4..=1024",
            });
        }
        validate_points(contour, MIN_CONTOUR_POINTS)?;
        let n_pts = contour.len();
        let mut cum = Vec::with_capacity(n_pts + 1);
        let mut length = 0.0;
        cum.push(0.0);
        for (i, p) in contour.iter().enumerate() {
            let q = contour[(i + 1) % n_pts];
            length += norm_squared(sub(q, *p)).sqrt();
            cum.push(length);
        }
        if !length.is_finite() || length <= 1.0e-9 {
            return Err(RrpError::Degenerate("contour has zero length"));
        }
        let n = num_control;
        let samples = n_pts.max(n * Self::SAMPLES_PER_SPAN);
        let mut h = DMatrix::<f64>::zeros(n, n);
        let mut rhs = DMatrix::<f64>::zeros(n, 2);
        let mut seg = 0usize;
        for s in 0..samples {
            let u = s as f64 / samples as f64;
            let arc = u * length;
            while seg + 1 < n_pts && cum[seg + 1] <= arc {
                seg += 1;
            }
            let seg_len = cum[seg + 1] - cum[seg];
            let f = if seg_len > 0.0 {
                ((arc - cum[seg]) / seg_len).clamp(0.0, 1.0)
            } else {
                0.0
            };
            let p = lerp(contour[seg], contour[(seg + 1) % n_pts], f);
            let (idx, t) = span(u, n);
            let w = basis(t);
            for (r, wr) in idx.iter().zip(w) {
                for (c, wc) in idx.iter().zip(w) {
                    h[(*r, *c)] += wr * wc;
                }
                rhs[(*r, 0)] += wr * p[0];
                rhs[(*r, 1)] += wr * p[1];
            }
        }
        let chol = h
            .cholesky()
            .ok_or(RrpError::Singular("B-spline normal equations"))?;
        let x = chol.solve(&rhs);
        let control_px: Vec<Point> = (0..n).map(|i| [x[(i, 0)], x[(i, 1)]]).collect();
        Self::from_control_points(control_px)
    }

    /// Number of control points.
    pub fn num_control(&self) -> usize {
        self.control_px.len()
    }

    /// Control points in pixels.
    pub fn control_points(&self) -> &[Point] {
        &self.control_px
    }

    /// Point at normalised parameter `u` (periodic with period 1; a non-finite `u` is
    /// treated as 0).
    pub fn eval(&self, u: f64) -> Point {
        let (idx, t) = span(u, self.control_px.len());
        self.combine(idx, basis(t))
    }

    /// Derivative `dP/du` at normalised parameter `u`, in pixels per unit of `u`.
    pub fn derivative(&self, u: f64) -> Point {
        let n = self.control_px.len();
        let (idx, t) = span(u, n);
        let d = self.combine(idx, basis_derivative(t));
        [d[0] * n as f64, d[1] * n as f64]
    }

    /// Clears `out` and fills it with `m` points at `u = j / m`, `j = 0 .. m`.
    pub fn sample_into(&self, m: usize, out: &mut Vec<Point>) {
        out.clear();
        out.extend((0..m).map(|j| self.eval(j as f64 / m as f64)));
    }

    /// Returns the spline with every control point mapped by `pose` (B-splines are affine
    /// invariant, so this is the spline mapped by `pose`).
    pub fn transformed(&self, pose: &Similarity) -> Self {
        Self {
            control_px: self.control_px.iter().map(|p| pose.apply(*p)).collect(),
        }
    }

    #[inline]
    fn combine(&self, idx: [usize; 4], w: [f64; 4]) -> Point {
        let mut p = [0.0, 0.0];
        for (i, wi) in idx.iter().zip(w) {
            if let Some(c) = self.control_px.get(*i) {
                p = [p[0] + wi * c[0], p[1] + wi * c[1]];
            }
        }
        p
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;
    use dexpipe_world::geometry::point::distance;
    use std::f64::consts::PI;

    #[test]
    fn spline_fits_circle_and_is_periodic() {
        let circle: Vec<Point> = (0..600)
            .map(|i| {
                let t = 2.0 * PI * i as f64 / 600.0;
                [100.0 + 50.0 * t.cos(), 80.0 + 50.0 * t.sin()]
            })
            .collect();
        let s = ClosedBSpline::fit(&circle, 24).unwrap();
        assert_eq!(s.num_control(), 24);
        let mut out = Vec::new();
        s.sample_into(100, &mut out);
        assert_eq!(out.len(), 100);
        for p in &out {
            let r = distance(*p, [100.0, 80.0]);
            assert!((r - 50.0).abs() < 0.05, "radius {r}");
        }
        assert!(distance(s.eval(0.0), s.eval(1.0)) < 1e-9);
        assert!(distance(s.eval(0.25), s.eval(-0.75)) < 1e-9);
        // Uniform arc-length parameterisation: a quarter of the parameter is a quarter turn.
        assert!(distance(s.eval(0.25), [100.0, 130.0]) < 0.5);
        assert!(distance(s.eval(f64::NAN), s.eval(0.0)) < 1e-12);
        // Derivative matches a finite difference.
        let h = 1e-6;
        let fd = sub(s.eval(0.3 + h), s.eval(0.3 - h));
        let d = s.derivative(0.3);
        assert!(distance([fd[0] / (2.0 * h), fd[1] / (2.0 * h)], d) < 1e-3);
    }
}
