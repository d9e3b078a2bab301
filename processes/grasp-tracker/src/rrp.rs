//! Grasp tracking with RRP coordinates (thesis section 3.4.1, "translation based on RRP
//! coordinates").
//!
//! A planar object is seen by a moving eye-in-hand camera. Its outer border (a closed,
//! 8-connected pixel contour) is approximated once by a closed uniform cubic B-spline
//! ([`ClosedBSpline`]). From frame to frame the spline is tracked in the 4-DoF similarity
//! shape space (translation, rotation about the optical axis, scale) by [`ActiveContour`].
//! The spline sampled at `m` uniform parameter values gives the *reference points*; a grasp
//! point on the border is stored as an [`RrpCoord`] (index of a reference point plus the
//! position between it and the next one) and is re-projected on every frame with
//! [`point_of`] against the current reference points.
//!
//! Conventions: image coordinates in pixels, `x` to the right, `y` down. No clocks, no
//! randomness, no panics on any input; the tracking hot path reuses buffers owned by the
//! tracker (after the first frames have grown them, no allocation happens per frame).

use nalgebra::{DMatrix, Matrix4, Vector4};
use thiserror::Error;

pub use crate::geometry::Point;

/// Largest accepted absolute coordinate, in pixels. Larger values are rejected as
/// [`RrpError::OutOfRange`] so that no intermediate computation can overflow.
pub const MAX_COORD_PX: f64 = 1.0e7;

/// Smallest scale a [`Similarity`] may have.
pub const MIN_SCALE: f64 = 1.0e-9;

/// Largest scale a [`Similarity`] may have.
pub const MAX_SCALE: f64 = 1.0e9;

/// Minimum number of points of a contour.
pub const MIN_CONTOUR_POINTS: usize = 3;

/// Errors of this module.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum RrpError {
    /// Fewer points than required.
    #[error("too few points: got {got}, need at least {min}")]
    TooFewPoints {
        /// Number of points given.
        got: usize,
        /// Minimum number of points.
        min: usize,
    },
    /// More points than supported.
    #[error("too many points: got {got}, at most {max} supported")]
    TooManyPoints {
        /// Number of points given.
        got: usize,
        /// Maximum number of points.
        max: usize,
    },
    /// A coordinate or value is NaN or infinite.
    #[error("non-finite coordinate or value")]
    NonFinite,
    /// A coordinate exceeds [`MAX_COORD_PX`] in magnitude.
    #[error("coordinate out of range (|value| > {MAX_COORD_PX} px)")]
    OutOfRange,
    /// The geometry does not determine the requested quantity (zero length, coincident
    /// points, collapsed pose, ...).
    #[error("degenerate geometry: {0}")]
    Degenerate(&'static str),
    /// A least-squares system could not be solved.
    #[error("singular least-squares system: {0}")]
    Singular(&'static str),
    /// Two point sets that must correspond have different lengths.
    #[error("point sets differ in length: {src} source vs {dst} target")]
    LengthMismatch {
        /// Length of the source set.
        src: usize,
        /// Length of the target set (or of the weights).
        dst: usize,
    },
    /// Weights are negative, non-finite or all zero.
    #[error("invalid weights: {0}")]
    InvalidWeights(&'static str),
    /// A setting or argument is outside its valid range.
    #[error("invalid setting `{field}`: {reason}")]
    InvalidSettings {
        /// Name of the setting or argument.
        field: &'static str,
        /// What is wrong with it.
        reason: &'static str,
    },
}

// ---------------------------------------------------------------------------------------
// Small vector helpers.
// ---------------------------------------------------------------------------------------

#[inline]
fn sub(a: Point, b: Point) -> Point {
    [a[0] - b[0], a[1] - b[1]]
}

#[inline]
fn dot(a: Point, b: Point) -> f64 {
    a[0] * b[0] + a[1] * b[1]
}

#[inline]
fn norm2(a: Point) -> f64 {
    dot(a, a)
}

#[inline]
fn lerp(a: Point, b: Point, t: f64) -> Point {
    [a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1])]
}

#[inline]
fn is_finite_point(p: Point) -> bool {
    p[0].is_finite() && p[1].is_finite()
}

/// Checks count, finiteness and range of a point set.
fn validate_points(points: &[Point], min: usize) -> Result<(), RrpError> {
    if points.len() < min {
        return Err(RrpError::TooFewPoints {
            got: points.len(),
            min,
        });
    }
    for p in points {
        if !is_finite_point(*p) {
            return Err(RrpError::NonFinite);
        }
        if p[0].abs() > MAX_COORD_PX || p[1].abs() > MAX_COORD_PX {
            return Err(RrpError::OutOfRange);
        }
    }
    Ok(())
}

// ---------------------------------------------------------------------------------------
// Similarity.
// ---------------------------------------------------------------------------------------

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
        if !a.is_finite() || !b.is_finite() || !is_finite_point(translation_px) {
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
        norm2(dz).sqrt() * radius_px.abs() + norm2(dc).sqrt()
    }

    /// Closed-form weighted least-squares similarity mapping `src` onto `dst`
    /// (2-D Umeyama/Procrustes, minimising `sum w_i |T(src_i) - dst_i|^2`).
    ///
    /// Needs at least two points with non-zero weight, coordinates within
    /// [`MAX_COORD_PX`], and a source set that does not collapse to a single point; `weights` (if given) must be finite, non-negative and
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
            var += w * norm2(u);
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

// ---------------------------------------------------------------------------------------
// Closed uniform cubic B-spline.
// ---------------------------------------------------------------------------------------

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
            length += norm2(sub(q, *p)).sqrt();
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

// ---------------------------------------------------------------------------------------
// Uniform grid over the segments of a contour (closest point on a polyline).
// ---------------------------------------------------------------------------------------

#[derive(Debug, Clone, Copy, Default)]
struct Segment {
    start_px: Point,
    dir_px: Point,
    inv_len2: f64,
    len_px: f64,
    arc0_px: f64,
}

#[derive(Debug, Clone, Copy)]
struct Hit {
    point_px: Point,
    dist2_px2: f64,
    arc_px: f64,
}

/// Uniform grid hash of the segments of a closed polyline; rebuilt once per frame into
/// reused buffers. Each segment is binned by its midpoint (one cell per segment); a query
/// widens the search by half the longest segment to stay exact.
#[derive(Debug, Clone, Default)]
struct SegmentGrid {
    min_px: Point,
    cell_px: f64,
    inv_cell: f64,
    nx: usize,
    ny: usize,
    perimeter_px: f64,
    /// Half the longest segment: a segment's points lie this close to its midpoint.
    slack_px: f64,
    /// Segments in contour order.
    segments: Vec<Segment>,
    /// Cell of each segment's midpoint.
    cell_of: Vec<usize>,
    /// `cell_start[c] .. cell_start[c + 1]` indexes `binned` for cell `c`.
    cell_start: Vec<usize>,
    /// Segments sorted by cell.
    binned: Vec<Segment>,
}

impl SegmentGrid {
    /// Cell size relative to `sqrt(bounding-box area / segment count)`.
    const CELL_FACTOR: f64 = 1.5;

    /// Builds the grid. `contour` must have been validated (>= 3 finite, in-range points).
    fn build(&mut self, contour: &[Point]) {
        let n = contour.len();
        self.segments.clear();
        let mut lo = [f64::INFINITY; 2];
        let mut hi = [f64::NEG_INFINITY; 2];
        let mut arc = 0.0;
        let mut max_len: f64 = 0.0;
        let next = contour.iter().cycle().skip(1);
        for (a, b) in contour.iter().zip(next) {
            let d = sub(*b, *a);
            let l2 = norm2(d);
            let len = l2.sqrt();
            self.segments.push(Segment {
                start_px: *a,
                dir_px: d,
                inv_len2: if l2 > 0.0 { 1.0 / l2 } else { 0.0 },
                len_px: len,
                arc0_px: arc,
            });
            arc += len;
            max_len = max_len.max(len);
            lo = [lo[0].min(a[0]), lo[1].min(a[1])];
            hi = [hi[0].max(a[0]), hi[1].max(a[1])];
        }
        self.perimeter_px = arc;
        self.slack_px = 0.5 * max_len;
        self.min_px = lo;
        let w = (hi[0] - lo[0]).max(1.0);
        let h = (hi[1] - lo[1]).max(1.0);
        // About one segment per cell, not below the longest segment nor 1 px; at most
        // 4n + 64 cells.
        let mut cell = (Self::CELL_FACTOR * (w * h / n.max(1) as f64).sqrt())
            .max(max_len)
            .max(1.0);
        let cap = 4 * n + 64;
        loop {
            self.nx = ((w / cell) as usize).saturating_add(1);
            self.ny = ((h / cell) as usize).saturating_add(1);
            if self.nx.saturating_mul(self.ny) <= cap {
                break;
            }
            cell *= 2.0;
        }
        self.cell_px = cell;
        self.inv_cell = 1.0 / cell;
        let ncells = self.nx * self.ny;
        self.cell_start.clear();
        self.cell_start.resize(ncells + 1, 0);
        self.cell_of.clear();
        for seg in &self.segments {
            let mx = seg.start_px[0] + 0.5 * seg.dir_px[0];
            let my = seg.start_px[1] + 0.5 * seg.dir_px[1];
            let c = self.cell_coord(my, self.min_px[1], self.ny) * self.nx
                + self.cell_coord(mx, self.min_px[0], self.nx);
            self.cell_of.push(c);
            if let Some(count) = self.cell_start.get_mut(c + 1) {
                *count += 1;
            }
        }
        let mut acc = 0usize;
        for c in self.cell_start.iter_mut() {
            acc += *c;
            *c = acc;
        }
        // cell_start[c] is now the start of cell c; use cell_start[c + 1] as a write cursor
        // that ends at the start of cell c + 1... by filling from the back.
        self.binned.clear();
        self.binned.resize(acc, Segment::default());
        for (seg, &c) in self.segments.iter().zip(&self.cell_of).rev() {
            if let Some(end) = self.cell_start.get_mut(c + 1) {
                *end -= 1;
                if let Some(slot) = self.binned.get_mut(*end) {
                    *slot = *seg;
                }
            }
        }
        // Each cell_start[c + 1] went down by the count of cell c, i.e. to the start of c;
        // shift back by one cell.
        self.cell_start.rotate_left(1);
        if let Some(last) = self.cell_start.last_mut() {
            *last = acc;
        }
    }

    #[inline]
    fn cell_coord(&self, v: f64, origin: f64, n: usize) -> usize {
        // For `f > 0` the cast truncates, which is the floor; no libm call.
        let f = (v - origin) * self.inv_cell;
        if f >= (n - 1) as f64 {
            n - 1
        } else if f > 0.0 {
            f as usize
        } else {
            0
        }
    }

    /// Visits cell `(ix, iy)` unless no segment binned there can beat `best`.
    #[inline]
    fn visit(&self, ix: usize, iy: usize, q: Point, best: &mut Hit) {
        let cell = iy * self.nx + ix;
        let (Some(&lo), Some(&hi)) = (self.cell_start.get(cell), self.cell_start.get(cell + 1))
        else {
            return;
        };
        if lo == hi {
            return;
        }
        // Midpoints binned in a cell lie in its rectangle; their segments lie within
        // `slack_px` of it.
        let x_lo = self.min_px[0] + ix as f64 * self.cell_px;
        let y_lo = self.min_px[1] + iy as f64 * self.cell_px;
        let dx = (x_lo - q[0]).max(q[0] - (x_lo + self.cell_px)).max(0.0);
        let dy = (y_lo - q[1]).max(q[1] - (y_lo + self.cell_px)).max(0.0);
        let reach = best.dist2_px2.sqrt() + self.slack_px;
        if dx * dx + dy * dy > reach * reach {
            return;
        }
        for seg in self.binned.get(lo..hi).unwrap_or(&[]) {
            let w = sub(q, seg.start_px);
            let t = (dot(w, seg.dir_px) * seg.inv_len2).clamp(0.0, 1.0);
            let p = [
                seg.start_px[0] + t * seg.dir_px[0],
                seg.start_px[1] + t * seg.dir_px[1],
            ];
            let d2 = norm2(sub(q, p));
            if d2 < best.dist2_px2 {
                *best = Hit {
                    point_px: p,
                    dist2_px2: d2,
                    arc_px: seg.arc0_px + t * seg.len_px,
                };
            }
        }
    }

    /// Closest point of the polyline to `q` (exact; ring search around the query cell).
    #[cfg(test)]
    fn closest(&self, q: Point) -> Hit {
        self.closest_from(
            q,
            Hit {
                point_px: q,
                dist2_px2: f64::INFINITY,
                arc_px: 0.0,
            },
        )
    }

    /// Like `closest`, starting from a candidate `best` (a point of the polyline with its
    /// squared distance to `q`, or an infinite distance); the result is still exact.
    fn closest_from(&self, q: Point, mut best: Hit) -> Hit {
        if self.nx == 0 || self.ny == 0 {
            return best;
        }
        let cx = self.cell_coord(q[0], self.min_px[0], self.nx);
        let cy = self.cell_coord(q[1], self.min_px[1], self.ny);
        let rmax = self.nx.max(self.ny);
        for r in 0..=rmax {
            let x0 = cx.saturating_sub(r);
            let x1 = (cx + r).min(self.nx - 1);
            let y0 = cy.saturating_sub(r);
            let y1 = (cy + r).min(self.ny - 1);
            for iy in y0..=y1 {
                if iy + r == cy || iy == cy + r {
                    for ix in x0..=x1 {
                        self.visit(ix, iy, q, &mut best);
                    }
                } else {
                    if cx >= r {
                        self.visit(cx - r, iy, q, &mut best);
                    }
                    if r > 0 && cx + r < self.nx {
                        self.visit(cx + r, iy, q, &mut best);
                    }
                }
            }
            // Unvisited midpoints lie outside the block [x0, x1] x [y0, y1], at least
            // `bound` from q (a border at the grid edge has nothing beyond it); their
            // segments are at least `bound - slack` away.
            let mut bound = f64::INFINITY;
            if x0 > 0 {
                bound = bound.min(q[0] - (self.min_px[0] + x0 as f64 * self.cell_px));
            }
            if x1 + 1 < self.nx {
                bound = bound.min(self.min_px[0] + (x1 + 1) as f64 * self.cell_px - q[0]);
            }
            if y0 > 0 {
                bound = bound.min(q[1] - (self.min_px[1] + y0 as f64 * self.cell_px));
            }
            if y1 + 1 < self.ny {
                bound = bound.min(self.min_px[1] + (y1 + 1) as f64 * self.cell_px - q[1]);
            }
            if bound == f64::INFINITY {
                break;
            }
            let reach = bound - self.slack_px;
            if reach > 0.0 && best.dist2_px2 <= reach * reach {
                break;
            }
        }
        best
    }
}

// ---------------------------------------------------------------------------------------
// Settings, fit report, tracker.
// ---------------------------------------------------------------------------------------

/// Settings of [`ActiveContour`].
#[derive(Debug, Clone, Copy, PartialEq, serde::Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct RrpSettings {
    /// Number of B-spline control points (4..=1024).
    pub num_control: usize,
    /// Number `m` of reference points (uniform spline samples), 8..=65536. The default, 32,
    /// keeps a frame under 50 us on a 300-point contour; a grasp point between two reference
    /// points lies on their chord, up to a few px off a sharply curved contour, which the
    /// tracker's refinement onto the contour removes.
    pub num_reference_points: usize,
    /// Maximum number of ICP iterations per [`ActiveContour::track`] call (1..=1000).
    pub max_iterations: usize,
    /// Convergence threshold: the iteration stops when no reference point moves more
    /// than this, in pixels (> 0).
    pub convergence_px: f64,
    /// Outlier gate as a multiple of the median sample-to-contour distance (>= 1).
    pub gate_factor: f64,
    /// The gate is never tighter than this, in pixels (> 0).
    pub min_gate_px: f64,
    /// Weight of the point-to-line term along the spline normal, in `[0, 1)`; the rest
    /// (`1 - normal_weight`) weighs the point-to-point term. 0 is plain point-to-point
    /// Procrustes ICP.
    pub normal_weight: f64,
    /// [`TrackFit::lost`] is set when the final RMS distance exceeds this, in pixels.
    pub loss_rms_px: f64,
    /// [`TrackFit::lost`] is set when a stretch of the contour longer than this fraction
    /// of its length has no closest point of any reference point, in `(0, 1]`.
    pub loss_gap_fraction: f64,
}

impl Default for RrpSettings {
    fn default() -> Self {
        Self {
            num_control: 32,
            num_reference_points: 32,
            max_iterations: 20,
            convergence_px: 0.05,
            gate_factor: 3.0,
            min_gate_px: 2.0,
            normal_weight: 0.9,
            loss_rms_px: 3.0,
            loss_gap_fraction: 0.2,
        }
    }
}

impl RrpSettings {
    /// Checks every field's range.
    pub fn validate(&self) -> Result<(), RrpError> {
        let bad = |field, reason| Err(RrpError::InvalidSettings { field, reason });
        if !(ClosedBSpline::MIN_CONTROL..=ClosedBSpline::MAX_CONTROL).contains(&self.num_control) {
            return bad("num_control", "must be in 4..=1024");
        }
        if !(8..=65536).contains(&self.num_reference_points) {
            return bad("num_reference_points", "must be in 8..=65536");
        }
        if !(1..=1000).contains(&self.max_iterations) {
            return bad("max_iterations", "must be in 1..=1000");
        }
        if !(self.convergence_px.is_finite() && self.convergence_px > 0.0) {
            return bad("convergence_px", "must be finite and > 0");
        }
        if !(self.gate_factor.is_finite() && self.gate_factor >= 1.0) {
            return bad("gate_factor", "must be finite and >= 1");
        }
        if !(self.min_gate_px.is_finite() && self.min_gate_px > 0.0) {
            return bad("min_gate_px", "must be finite and > 0");
        }
        if !(0.0..1.0).contains(&self.normal_weight) {
            return bad("normal_weight", "must be in [0, 1)");
        }
        if !(self.loss_rms_px.is_finite() && self.loss_rms_px > 0.0) {
            return bad("loss_rms_px", "must be finite and > 0");
        }
        if !(self.loss_gap_fraction > 0.0 && self.loss_gap_fraction <= 1.0) {
            return bad("loss_gap_fraction", "must be in (0, 1]");
        }
        Ok(())
    }
}

/// Result of one [`ActiveContour::track`] call.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrackFit {
    /// Final pose (reference spline -> current image).
    pub pose: Similarity,
    /// RMS distance from the reference points to the contour at the final pose, all
    /// points (no gating), in pixels.
    pub rms_px: f64,
    /// Largest reference-point-to-contour distance at the final pose, in pixels.
    pub max_px: f64,
    /// Longest stretch of contour arc length with no reference point's closest point on
    /// it, in pixels (detects a spline collapsed onto part of the contour).
    pub max_gap_px: f64,
    /// Contour perimeter in pixels.
    pub contour_length_px: f64,
    /// Fraction of reference points inside the outlier gate at the final pose.
    pub inlier_fraction: f64,
    /// Number of pose updates performed.
    pub iterations: usize,
    /// Whether the pose change fell below `convergence_px` within `max_iterations`.
    pub converged: bool,
    /// `rms_px > loss_rms_px` or `max_gap_px > loss_gap_fraction * contour_length_px`:
    /// the caller should treat the target as lost and re-initialise the pose.
    pub lost: bool,
}

/// The RRP coordinate of a contour point: the reference point `reference` and the
/// position `interp` in `[0, 1)` along the segment from reference point `reference` to
/// reference point `reference + 1` (cyclically).
///
/// `interp` is the continuous form of the thesis's integer interpolation index
/// (`interp_index / points_per_segment`).
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize)]
pub struct RrpCoord {
    /// Index of the reference point starting the segment.
    pub reference: usize,
    /// Fraction along the segment `reference -> reference + 1`, in `[0, 1)`.
    pub interp: f64,
}

/// RRP coordinate of `point`: its closest point on the closed polygon through
/// `reference_points`. `None` if there are fewer than 2 reference points or the inputs
/// are not finite.
pub fn rrp_of(point: Point, reference_points: &[Point]) -> Option<RrpCoord> {
    let n = reference_points.len();
    if n < 2 || !is_finite_point(point) {
        return None;
    }
    let mut best: Option<(usize, f64, f64)> = None;
    for (i, a) in reference_points.iter().enumerate() {
        let b = reference_points.get((i + 1) % n)?;
        let d = sub(*b, *a);
        let l2 = norm2(d);
        let t = if l2 > 0.0 {
            (dot(sub(point, *a), d) / l2).clamp(0.0, 1.0)
        } else {
            0.0
        };
        let d2 = norm2(sub(point, lerp(*a, *b, t)));
        if d2.is_finite() && best.is_none_or(|(_, _, bd)| d2 < bd) {
            best = Some((i, t, d2));
        }
    }
    let (i, t, _) = best?;
    if t >= 1.0 {
        Some(RrpCoord {
            reference: (i + 1) % n,
            interp: 0.0,
        })
    } else {
        Some(RrpCoord {
            reference: i,
            interp: t,
        })
    }
}

/// Point at RRP coordinate `coord` on the closed polygon through `reference_points`.
/// `None` if the index is out of range, `interp` is not in `[0, 1]`, or there are fewer
/// than 2 reference points.
pub fn point_of(coord: RrpCoord, reference_points: &[Point]) -> Option<Point> {
    let n = reference_points.len();
    if n < 2 || !(0.0..=1.0).contains(&coord.interp) {
        return None;
    }
    let a = reference_points.get(coord.reference)?;
    let b = reference_points.get((coord.reference + 1) % n)?;
    Some(lerp(*a, *b, coord.interp))
}

/// Active contour tracked in the 4-DoF similarity shape space of a reference spline.
///
/// The current spline is `pose(Q0)` (control points `Q0` of the reference spline); its
/// reference points are `pose(r_j)` where `r_j` are the `m` uniform samples of the
/// reference spline.
#[derive(Debug, Clone)]
pub struct ActiveContour {
    settings: RrpSettings,
    spline: ClosedBSpline,
    /// Reference samples, centred on their centroid and divided by their RMS radius.
    unit: Vec<Point>,
    /// Unit normals of the reference spline at the samples.
    normals: Vec<Point>,
    centroid_px: Point,
    radius_px: f64,
    max_unit_radius: f64,
    pose: Similarity,
    current_px: Vec<Point>,
    matched_px: Vec<Point>,
    dist_px: Vec<f64>,
    arc_px: Vec<f64>,
    scratch: Vec<f64>,
    grid: SegmentGrid,
}

impl ActiveContour {
    /// Fits the reference spline on `reference_contour` and starts at the identity pose.
    pub fn new(reference_contour: &[Point], settings: RrpSettings) -> Result<Self, RrpError> {
        settings.validate()?;
        let spline = ClosedBSpline::fit(reference_contour, settings.num_control)?;
        let m = settings.num_reference_points;
        let mut samples = Vec::with_capacity(m);
        spline.sample_into(m, &mut samples);
        let mut centroid = [0.0, 0.0];
        for p in &samples {
            centroid = [centroid[0] + p[0], centroid[1] + p[1]];
        }
        centroid = [centroid[0] / m as f64, centroid[1] / m as f64];
        let radius = (samples
            .iter()
            .map(|p| norm2(sub(*p, centroid)))
            .sum::<f64>()
            / m as f64)
            .sqrt();
        if !radius.is_finite() || radius <= 1.0e-3 {
            return Err(RrpError::Degenerate("reference contour has no extent"));
        }
        let unit: Vec<Point> = samples
            .iter()
            .map(|p| {
                let d = sub(*p, centroid);
                [d[0] / radius, d[1] / radius]
            })
            .collect();
        let max_unit_radius = unit.iter().map(|u| norm2(*u).sqrt()).fold(0.0, f64::max);
        let normals = (0..m)
            .map(|j| {
                let d = spline.derivative(j as f64 / m as f64);
                let l = norm2(d).sqrt();
                if l > 1.0e-12 {
                    [-d[1] / l, d[0] / l]
                } else {
                    [0.0, 0.0]
                }
            })
            .collect();
        Ok(Self {
            settings,
            spline,
            unit,
            normals,
            centroid_px: centroid,
            radius_px: radius,
            max_unit_radius,
            pose: Similarity::IDENTITY,
            current_px: samples,
            matched_px: vec![[0.0, 0.0]; m],
            dist_px: vec![0.0; m],
            arc_px: vec![0.0; m],
            scratch: vec![0.0; m],
            grid: SegmentGrid::default(),
        })
    }

    /// Settings in use.
    pub fn settings(&self) -> &RrpSettings {
        &self.settings
    }

    /// The reference spline (control points `Q0`, pose identity).
    pub fn reference_spline(&self) -> &ClosedBSpline {
        &self.spline
    }

    /// The current spline `pose(Q0)` (allocates).
    pub fn current_spline(&self) -> ClosedBSpline {
        self.spline.transformed(&self.pose)
    }

    /// Current pose (reference spline -> image).
    pub fn pose(&self) -> Similarity {
        self.pose
    }

    /// Sets the current pose (e.g. re-initialised from image moments after a loss).
    pub fn set_pose(&mut self, pose: Similarity) {
        self.pose = pose;
        self.update_current();
    }

    /// Current reference points `pose(r_j)`, `j = 0 .. num_reference_points`.
    pub fn reference_points(&self) -> &[Point] {
        &self.current_px
    }

    /// Reference points `pose(r_j)` are `zeta * unit_j + tau`.
    fn scaled_params(&self, pose: &Similarity) -> ([f64; 2], Point) {
        let [a, b] = pose.linear();
        (
            [a * self.radius_px, b * self.radius_px],
            pose.apply(self.centroid_px),
        )
    }

    fn update_current(&mut self) {
        let (z, tau) = self.scaled_params(&self.pose);
        for (c, u) in self.current_px.iter_mut().zip(&self.unit) {
            *c = [
                z[0] * u[0] - z[1] * u[1] + tau[0],
                z[1] * u[0] + z[0] * u[1] + tau[1],
            ];
        }
    }

    /// Closest contour points of the current reference points. With `warm`, the previous
    /// matches (on the same contour) seed the search with an upper bound.
    fn match_current(&mut self, warm: bool) {
        for (((c, m), d), s) in self
            .current_px
            .iter()
            .zip(self.matched_px.iter_mut())
            .zip(self.dist_px.iter_mut())
            .zip(self.arc_px.iter_mut())
        {
            let seed = Hit {
                point_px: *m,
                dist2_px2: if warm {
                    norm2(sub(*c, *m))
                } else {
                    f64::INFINITY
                },
                arc_px: *s,
            };
            let hit = self.grid.closest_from(*c, seed);
            *m = hit.point_px;
            *d = hit.dist2_px2.sqrt();
            *s = hit.arc_px;
        }
    }

    /// Outlier gate in pixels from the current distances.
    fn gate_px(&mut self) -> f64 {
        self.scratch.clear();
        self.scratch.extend_from_slice(&self.dist_px);
        let mid = self.scratch.len() / 2;
        let median = if self.scratch.is_empty() {
            0.0
        } else {
            *self
                .scratch
                .select_nth_unstable_by(mid, |a, b| a.total_cmp(b))
                .1
        };
        (self.settings.gate_factor * median).max(self.settings.min_gate_px)
    }

    /// One weighted least-squares pose update (point-to-line along the model normal mixed
    /// with point-to-point), solved in centred, normalised coordinates.
    fn solve_pose(&self, gate_px: f64) -> Result<Similarity, RrpError> {
        let mu = self.settings.normal_weight;
        let iso = 1.0 - mu;
        let [a, b] = self.pose.linear();
        let s = a.hypot(b);
        let (cr, sr) = (a / s, b / s);
        // Upper triangle of the 4x4 normal matrix and the right-hand side, for the
        // parameters (zeta_a, zeta_b, tau_x, tau_y) of `x_j = zeta * u_j + tau`.
        let mut hs = [0.0f64; 10];
        let mut gs = [0.0f64; 4];
        let mut used = 0usize;
        for (((u, n0), q), d) in self
            .unit
            .iter()
            .zip(&self.normals)
            .zip(&self.matched_px)
            .zip(&self.dist_px)
        {
            if d.is_nan() || *d > gate_px {
                continue;
            }
            used += 1;
            let n = [cr * n0[0] - sr * n0[1], sr * n0[0] + cr * n0[1]];
            let m11 = mu * n[0] * n[0] + iso;
            let m12 = mu * n[0] * n[1];
            let m22 = mu * n[1] * n[1] + iso;
            // Jacobian columns j1 = (ux, uy), j2 = (-uy, ux), j3 = e_x, j4 = e_y; with
            // M = mu n n^T + (1 - mu) I: M j1 = p, M j2 = r, M j3 = (m11, m12), M j4 = (m12, m22).
            let p = [m11 * u[0] + m12 * u[1], m12 * u[0] + m22 * u[1]];
            let r = [m12 * u[0] - m11 * u[1], m22 * u[0] - m12 * u[1]];
            let terms = [
                dot(*u, p),
                dot(*u, r),
                p[0],
                p[1],
                r[1] * u[0] - r[0] * u[1],
                r[0],
                r[1],
                m11,
                m12,
                m22,
            ];
            for (acc, t) in hs.iter_mut().zip(terms) {
                *acc += t;
            }
            let rhs = [
                dot(p, *q),
                dot(r, *q),
                m11 * q[0] + m12 * q[1],
                m12 * q[0] + m22 * q[1],
            ];
            for (acc, t) in gs.iter_mut().zip(rhs) {
                *acc += t;
            }
        }
        let [h11, h12, h13, h14, h22, h23, h24, h33, h34, h44] = hs;
        #[rustfmt::skip]
        let h = Matrix4::new(
            h11, h12, h13, h14,
            h12, h22, h23, h24,
            h13, h23, h33, h34,
            h14, h24, h34, h44,
        );
        let g = Vector4::from(gs);
        if used < 2 {
            return Err(RrpError::Degenerate("too few inlier matches"));
        }
        let theta = h
            .cholesky()
            .ok_or(RrpError::Singular("pose normal equations"))?
            .solve(&g);
        let z = [theta[0] / self.radius_px, theta[1] / self.radius_px];
        let c = self.centroid_px;
        let t = [
            theta[2] - (z[0] * c[0] - z[1] * c[1]),
            theta[3] - (z[1] * c[0] + z[0] * c[1]),
        ];
        Similarity::from_linear(z[0], z[1], t)
    }

    /// Tracks the spline onto `contour` (closed polyline of border pixels in
    /// border-following order), starting from the current pose. The matching is by closest
    /// point, so the contour's start point, length and traversal direction do not matter.
    ///
    /// Iterates closest-point matching (exact point-to-segment, grid hash) and a robust
    /// similarity re-fit until no reference point moves more than `convergence_px` or
    /// `max_iterations` updates were made. On success the pose and the reference points are
    /// updated even when [`TrackFit::lost`] is set. On error (invalid contour, collapsed
    /// fit) the pose is left unchanged.
    pub fn track(&mut self, contour: &[Point]) -> Result<TrackFit, RrpError> {
        validate_points(contour, MIN_CONTOUR_POINTS)?;
        self.grid.build(contour);
        if !self.grid.perimeter_px.is_finite() || self.grid.perimeter_px <= 1.0e-9 {
            return Err(RrpError::Degenerate("contour has zero length"));
        }
        let start_pose = self.pose;
        let mut iterations = 0usize;
        let mut converged = false;
        loop {
            self.update_current();
            self.match_current(iterations > 0);
            if converged || iterations >= self.settings.max_iterations {
                break;
            }
            let gate = self.gate_px();
            let new_pose = match self.solve_pose(gate) {
                Ok(p) => p,
                Err(e) => {
                    self.set_pose(start_pose);
                    return Err(e);
                }
            };
            iterations += 1;
            let change = new_pose.max_difference_px(
                &self.pose,
                self.centroid_px,
                self.max_unit_radius * self.radius_px,
            );
            self.pose = new_pose;
            if !change.is_finite() {
                self.set_pose(start_pose);
                return Err(RrpError::Degenerate("pose update is not finite"));
            }
            if change < self.settings.convergence_px {
                converged = true;
            }
        }
        Ok(self.report(iterations, converged))
    }

    fn report(&mut self, iterations: usize, converged: bool) -> TrackFit {
        let m = self.dist_px.len().max(1) as f64;
        let rms = (self.dist_px.iter().map(|d| d * d).sum::<f64>() / m).sqrt();
        let max = self.dist_px.iter().copied().fold(0.0, f64::max);
        let gate = self.gate_px();
        let inliers = self.dist_px.iter().filter(|d| **d <= gate).count();
        let length = self.grid.perimeter_px;
        self.scratch.clear();
        self.scratch.extend_from_slice(&self.arc_px);
        self.scratch.sort_unstable_by(|a, b| a.total_cmp(b));
        let mut max_gap = match (self.scratch.first(), self.scratch.last()) {
            (Some(first), Some(last)) => first + length - last,
            _ => length,
        };
        for w in self.scratch.windows(2) {
            if let [a, b] = w {
                max_gap = max_gap.max(b - a);
            }
        }
        let lost = !rms.is_finite()
            || rms > self.settings.loss_rms_px
            || max_gap > self.settings.loss_gap_fraction * length;
        TrackFit {
            pose: self.pose,
            rms_px: rms,
            max_px: max,
            max_gap_px: max_gap,
            contour_length_px: length,
            inlier_fraction: inliers as f64 / m,
            iterations,
            converged,
            lost,
        }
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;
    use std::f64::consts::PI;

    const CENTER: Point = [320.0, 240.0];

    fn dist(a: Point, b: Point) -> f64 {
        norm2(sub(a, b)).sqrt()
    }

    /// `p -> c + t + s R(theta) (p - c)`.
    fn about_center(scale: f64, rot_deg: f64, t: Point) -> Similarity {
        let r = Similarity::new(scale, rot_deg.to_radians(), [0.0, 0.0]).unwrap();
        let rc = r.apply(CENTER);
        Similarity::new(
            scale,
            rot_deg.to_radians(),
            [CENTER[0] + t[0] - rc[0], CENTER[1] + t[1] - rc[1]],
        )
        .unwrap()
    }

    /// L polygon (unit 18 px), centroid at CENTER.
    fn l_shape() -> Vec<Point> {
        crate::test_shapes::l_shape(18.0, 0.0, [CENTER[0] - 54.0, CENTER[1] - 36.0])
    }

    /// 1:3 ellipse (semi-axes 90 x 30 px, tilted 15 deg), dense polyline.
    fn ellipse(a: f64, b: f64) -> Vec<Point> {
        let tilt = 15f64.to_radians();
        (0..2000)
            .map(|i| {
                let t = 2.0 * PI * i as f64 / 2000.0;
                let (x, y) = (a * t.cos(), b * t.sin());
                [
                    CENTER[0] + x * tilt.cos() - y * tilt.sin(),
                    CENTER[1] + x * tilt.sin() + y * tilt.cos(),
                ]
            })
            .collect()
    }

    /// Pixel contour of the closed boundary mapped by `pose`: 1 px arc-length steps,
    /// rounded to integers, duplicates removed, started at the raster-first pixel.
    fn raster(boundary: &[Point], pose: &Similarity) -> Vec<Point> {
        let mapped: Vec<Point> = boundary.iter().map(|p| pose.apply(*p)).collect();
        let out = crate::test_shapes::rasterise(&mapped);
        for w in out.windows(2) {
            assert!((w[0][0] - w[1][0]).abs() <= 1.0 && (w[0][1] - w[1][1]).abs() <= 1.0);
        }
        out
    }

    /// Largest distance between two poses over the given points.
    fn pose_err(a: &Similarity, b: &Similarity, pts: &[Point]) -> f64 {
        pts.iter()
            .map(|p| dist(a.apply(*p), b.apply(*p)))
            .fold(0.0, f64::max)
    }

    struct SeqStats {
        mean_px: f64,
        max_px: f64,
        max_pose_err_px: f64,
        max_rms_px: f64,
        max_iter: usize,
    }

    fn run_sequence(boundary: &[Point], settings: RrpSettings) -> SeqStats {
        let c0 = raster(boundary, &Similarity::IDENTITY);
        let mut tracker = ActiveContour::new(&c0, settings).unwrap();
        let grasp: Vec<Point> = (0..6).map(|k| c0[(2 * k + 1) * c0.len() / 12]).collect();
        let coords: Vec<RrpCoord> = grasp
            .iter()
            .map(|g| rrp_of(*g, tracker.reference_points()).unwrap())
            .collect();
        let (mut sum, mut count, mut max, mut max_pose, mut max_rms, mut max_iter) =
            (0.0, 0, 0.0f64, 0.0f64, 0.0f64, 0);
        for k in 1..30 {
            let lam = k as f64 / 29.0;
            let truth = about_center(1.0 + 0.5 * lam, 45.0 * lam, [48.0 * lam, 36.0 * lam]);
            let ck = raster(boundary, &truth);
            let fit = tracker.track(&ck).unwrap();
            assert!(!fit.lost, "frame {k}: {fit:?}");
            assert!(fit.converged, "frame {k}: {fit:?}");
            max_rms = max_rms.max(fit.rms_px);
            max_iter = max_iter.max(fit.iterations);
            max_pose = max_pose.max(pose_err(&fit.pose, &truth, &c0));
            for (g, c) in grasp.iter().zip(&coords) {
                let p = point_of(*c, tracker.reference_points()).unwrap();
                let e = dist(p, truth.apply(*g));
                sum += e;
                count += 1;
                max = max.max(e);
            }
        }
        SeqStats {
            mean_px: sum / count as f64,
            max_px: max,
            max_pose_err_px: max_pose,
            max_rms_px: max_rms,
            max_iter,
        }
    }

    /// The active contour's own accuracy: with 64 reference points the chords between them
    /// follow the ellipse's ends closely enough that what is measured is the tracking. (The
    /// tracker's default of 32 halves the time; the chord error it adds at sharp curvature is
    /// taken out by the refinement onto the contour, see tests/tracking.rs.)
    fn check_sequence(name: &str, boundary: &[Point]) {
        let settings = RrpSettings {
            num_reference_points: 64,
            ..RrpSettings::default()
        };
        let s = run_sequence(boundary, settings);
        println!(
            "{name}: grasp err mean {:.3} px max {:.3} px; pose err max {:.3} px; \
             rms max {:.3} px; iterations max {}",
            s.mean_px, s.max_px, s.max_pose_err_px, s.max_rms_px, s.max_iter
        );
        assert!(s.mean_px < 1.0, "{name}: mean {}", s.mean_px);
        assert!(s.max_px < 2.5, "{name}: max {}", s.max_px);
    }

    #[test]
    fn sequence_l_shape() {
        check_sequence("L", &l_shape());
    }

    #[test]
    fn sequence_ellipse() {
        check_sequence("ellipse", &ellipse(90.0, 30.0));
    }

    /// A single inter-frame motion at the specified limits, in every sign combination.
    #[test]
    fn converges_for_max_motion() {
        for (name, boundary) in [("L", l_shape()), ("ellipse", ellipse(90.0, 30.0))] {
            let c0 = raster(&boundary, &Similarity::IDENTITY);
            let mut worst: f64 = 0.0;
            for sx in [-1.0, 1.0] {
                for sr in [-1.0, 1.0] {
                    for ss in [1.0 / 1.08, 1.08] {
                        let truth = about_center(ss, 8.0 * sr, [8.0 * sx, 6.0]);
                        let mut tr = ActiveContour::new(&c0, RrpSettings::default()).unwrap();
                        let fit = tr.track(&raster(&boundary, &truth)).unwrap();
                        let e = pose_err(&fit.pose, &truth, &c0);
                        worst = worst.max(e);
                        assert!(!fit.lost && fit.converged, "{name} {sx} {sr} {ss}: {fit:?}");
                        assert!(e < 1.5, "{name} {sx} {sr} {ss}: pose err {e}");
                    }
                }
            }
            println!("{name}: max-motion worst pose err {worst:.3} px");
        }
    }

    #[test]
    fn large_jump_or_other_shape_is_lost() {
        let l = l_shape();
        let c0 = raster(&l, &Similarity::IDENTITY);
        let lost = |contour: &[Point]| {
            let mut tr = ActiveContour::new(&c0, RrpSettings::default()).unwrap();
            match tr.track(contour) {
                Ok(fit) => {
                    println!("{fit:?}");
                    fit.lost
                }
                Err(e) => {
                    println!("{e}");
                    true
                }
            }
        };
        // Far jump (no overlap).
        assert!(lost(&raster(&l, &about_center(1.0, 0.0, [250.0, 0.0]))));
        // Rotated by half a turn.
        assert!(lost(&raster(&l, &about_center(1.0, 180.0, [0.0, 0.0]))));
        // A different shape at the same place.
        assert!(lost(&raster(&ellipse(70.0, 60.0), &Similarity::IDENTITY)));
        // The right shape is not lost, in either traversal direction.
        let mut ok = raster(&l, &about_center(1.02, 2.0, [2.0, 1.0]));
        assert!(!lost(&ok));
        ok.reverse();
        assert!(!lost(&ok));
    }

    #[test]
    fn degenerate_inputs_give_errors() {
        let s = RrpSettings::default();
        assert!(ActiveContour::new(&[], s).is_err());
        assert!(ActiveContour::new(&[[0.0, 0.0], [5.0, 5.0]], s).is_err());
        assert!(ActiveContour::new(&[[0.0, 0.0], [f64::NAN, 1.0], [3.0, 3.0]], s).is_err());
        assert!(ActiveContour::new(&[[1.0, 1.0]; 50], s).is_err());
        assert!(ActiveContour::new(&[[0.0, 0.0], [1e300, 1.0], [3.0, 3.0]], s).is_err());
        let c0 = raster(&l_shape(), &Similarity::IDENTITY);
        let mut tr = ActiveContour::new(&c0, s).unwrap();
        let before = tr.pose();
        assert!(tr.track(&[]).is_err());
        assert!(tr.track(&[[0.0, 0.0], [1.0, 0.0]]).is_err());
        assert!(tr
            .track(&[[0.0, 0.0], [f64::INFINITY, 0.0], [1.0, 1.0]])
            .is_err());
        assert!(tr.track(&[[7.0, 7.0]; 10]).is_err());
        assert_eq!(tr.pose(), before);
        let bad = RrpSettings {
            num_control: 2,
            ..s
        };
        assert!(bad.validate().is_err());
        assert!(RrpSettings {
            normal_weight: 1.0,
            ..s
        }
        .validate()
        .is_err());
        assert!(RrpSettings {
            convergence_px: f64::NAN,
            ..s
        }
        .validate()
        .is_err());
        assert!(s.validate().is_ok());
        assert!(ClosedBSpline::fit(&c0, 3).is_err());
        assert!(Similarity::new(0.0, 0.0, [0.0, 0.0]).is_err());
        assert!(Similarity::new(1.0, f64::NAN, [0.0, 0.0]).is_err());
        assert!(rrp_of([f64::NAN, 0.0], tr.reference_points()).is_none());
        assert!(rrp_of([0.0, 0.0], &[[1.0, 1.0]]).is_none());
        let c = RrpCoord {
            reference: 10_000,
            interp: 0.5,
        };
        assert!(point_of(c, tr.reference_points()).is_none());
        let c = RrpCoord {
            reference: 0,
            interp: f64::NAN,
        };
        assert!(point_of(c, tr.reference_points()).is_none());
    }

    /// Pseudo-random garbage never panics.
    #[test]
    fn fuzz_no_panic() {
        let mut state = 0x2545_f491_4f6c_dd1du64;
        let mut next = move || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            state
        };
        let specials = [f64::NAN, f64::INFINITY, -1e8, 0.0, 1e-300, 5e6];
        let c0 = raster(&ellipse(90.0, 30.0), &Similarity::IDENTITY);
        let mut tr = ActiveContour::new(&c0, RrpSettings::default()).unwrap();
        for _ in 0..300 {
            let n = (next() % 60) as usize;
            let pts: Vec<Point> = (0..n)
                .map(|_| {
                    let r = next();
                    if r % 50 == 0 {
                        [specials[(r / 50 % 6) as usize], 1.0]
                    } else {
                        [(r % 700) as f64, ((r >> 20) % 500) as f64]
                    }
                })
                .collect();
            let _ = ActiveContour::new(&pts, RrpSettings::default());
            let _ = ClosedBSpline::fit(&pts, 4 + n % 30);
            let _ = tr.track(&pts);
            let half = pts.len() / 2;
            let _ = Similarity::fit(&pts[..half], &pts[half..2 * half], None);
            if let Some(p) = pts.first() {
                let _ = rrp_of(*p, &pts);
            }
        }
        // After garbage, re-initialise and track the right shape again.
        tr.set_pose(Similarity::IDENTITY);
        assert!(!tr.track(&c0).unwrap().lost);
    }

    #[test]
    fn similarity_fit_compose_inverse() {
        let t = Similarity::new(1.3, 0.7, [12.0, -5.0]).unwrap();
        let src: Vec<Point> = (0..10)
            .map(|i| [i as f64 * 3.0, (i * i) as f64 * 0.5])
            .collect();
        let dst: Vec<Point> = src.iter().map(|p| t.apply(*p)).collect();
        let f = Similarity::fit(&src, &dst, None).unwrap();
        assert!((f.scale() - 1.3).abs() < 1e-12 && (f.rotation_rad() - 0.7).abs() < 1e-12);
        assert!(dist(f.translation_px(), [12.0, -5.0]) < 1e-9);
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
        assert!(dist(t.compose(&u).unwrap().apply(p), t.apply(u.apply(p))) < 1e-12);
        assert!(Similarity::fit(&[[1.0, 1.0]; 4], &dst[..4], None).is_err());
        assert!(Similarity::fit(&src, &dst[..4], None).is_err());
        assert!(Similarity::fit(&src, &dst, Some(&[0.0; 10])).is_err());
        assert!(Similarity::fit(&src, &dst, Some(&[-1.0; 10])).is_err());
        assert!(Similarity::fit(&src, &[[2.0, 2.0]; 10], None).is_err());
    }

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
            let r = dist(*p, [100.0, 80.0]);
            assert!((r - 50.0).abs() < 0.05, "radius {r}");
        }
        assert!(dist(s.eval(0.0), s.eval(1.0)) < 1e-9);
        assert!(dist(s.eval(0.25), s.eval(-0.75)) < 1e-9);
        // Uniform arc-length parameterisation: a quarter of the parameter is a quarter turn.
        assert!(dist(s.eval(0.25), [100.0, 130.0]) < 0.5);
        assert!(dist(s.eval(f64::NAN), s.eval(0.0)) < 1e-12);
        // Derivative matches a finite difference.
        let h = 1e-6;
        let fd = sub(s.eval(0.3 + h), s.eval(0.3 - h));
        let d = s.derivative(0.3);
        assert!(dist([fd[0] / (2.0 * h), fd[1] / (2.0 * h)], d) < 1e-3);
    }

    #[test]
    fn rrp_roundtrip_on_square() {
        let sq = [[0.0, 0.0], [10.0, 0.0], [10.0, 10.0], [0.0, 10.0]];
        let c = rrp_of([4.0, -1.0], &sq).unwrap();
        assert_eq!(c.reference, 0);
        assert!((c.interp - 0.4).abs() < 1e-12);
        let c = rrp_of([-1.0, 7.0], &sq).unwrap();
        assert_eq!(c.reference, 3);
        assert!((c.interp - 0.3).abs() < 1e-12);
        assert!(dist(point_of(c, &sq).unwrap(), [0.0, 7.0]) < 1e-12);
        // Closest to a vertex at the end of a segment: reported as the next one, interp 0.
        let c = rrp_of([11.0, -1.0], &sq).unwrap();
        assert!(c.interp < 1.0);
        assert!(dist(point_of(c, &sq).unwrap(), [10.0, 0.0]) < 1e-12);
    }

    /// Grid closest point equals brute force (pixel contour, coarse polygon with long
    /// segments, random zigzag), also for queries outside the grid.
    #[test]
    fn grid_matches_brute_force() {
        let zigzag: Vec<Point> = (0..97)
            .map(|i| [(i * 37 % 101) as f64 * 5.0, (i * i % 89) as f64 * 4.0])
            .collect();
        // Short steps mixed with long chords (segments reaching beyond their cell).
        let chords: Vec<Point> = raster(&ellipse(150.0, 120.0), &Similarity::IDENTITY)
            .into_iter()
            .enumerate()
            .filter(|(i, _)| i % 60 == 0 || i % 60 > 40)
            .map(|(_, p)| p)
            .collect();
        let mut state = 12345u64;
        for c in [
            raster(&ellipse(90.0, 30.0), &Similarity::IDENTITY),
            l_shape(),
            zigzag,
            chords,
        ] {
            let mut g = SegmentGrid::default();
            g.build(&c);
            for _ in 0..2000 {
                state = state
                    .wrapping_mul(6364136223846793005)
                    .wrapping_add(1442695040888963407);
                let q = [
                    (state >> 33) as f64 % 800.0 - 80.0,
                    (state >> 13) as f64 % 640.0 - 80.0,
                ];
                let hit = g.closest(q);
                let n = c.len();
                let brute = (0..n)
                    .map(|i| {
                        let (a, b) = (c[i], c[(i + 1) % n]);
                        let d = sub(b, a);
                        let t = (dot(sub(q, a), d) / norm2(d)).clamp(0.0, 1.0);
                        norm2(sub(q, lerp(a, b, t)))
                    })
                    .fold(f64::INFINITY, f64::min);
                assert!((hit.dist2_px2 - brute).abs() < 1e-9, "{q:?}");
                assert!((norm2(sub(q, hit.point_px)) - brute).abs() < 1e-9);
            }
        }
    }

    /// Timing of `track` for a ~300-point contour:
    /// `cargo test --release -- --ignored --nocapture bench_track`.
    #[test]
    #[ignore]
    fn bench_track_300() {
        let boundary = ellipse(72.0, 24.0);
        let frames: Vec<Vec<Point>> = (0..30)
            .map(|k| {
                let lam = k as f64 / 29.0;
                raster(
                    &boundary,
                    &about_center(1.0 + 0.1 * lam, 10.0 * lam, [10.0 * lam, 5.0 * lam]),
                )
            })
            .collect();
        let mut tr = ActiveContour::new(&frames[0], RrpSettings::default()).unwrap();
        let reps = 200;
        let start = std::time::Instant::now();
        let mut iters = 0;
        for _ in 0..reps {
            tr.set_pose(Similarity::IDENTITY);
            for f in &frames[1..] {
                iters += tr.track(f).unwrap().iterations;
            }
        }
        let calls = reps * (frames.len() - 1);
        let us = start.elapsed().as_secs_f64() * 1e6 / calls as f64;
        // Reference cost on this machine: brute-force closest points, 64 x N segments.
        let c = &frames[1];
        let n = c.len();
        let start = std::time::Instant::now();
        let mut acc = 0.0;
        for _ in 0..reps {
            for q in tr.reference_points() {
                acc += (0..n)
                    .map(|i| {
                        let (a, b) = (c[i], c[(i + 1) % n]);
                        let d = sub(b, a);
                        let t = (dot(sub(*q, a), d) / norm2(d)).clamp(0.0, 1.0);
                        norm2(sub(*q, lerp(a, b, t)))
                    })
                    .fold(f64::INFINITY, f64::min);
            }
        }
        let brute_us = start.elapsed().as_secs_f64() * 1e6 / reps as f64;
        println!("one brute-force matching round (64 x {n}): {brute_us:.2} us ({acc:.1})");
        println!(
            "contour {} points, m = {}: {us:.2} us per track call, {:.2} iterations per call",
            frames[1].len(),
            tr.reference_points().len(),
            iters as f64 / calls as f64
        );
    }
}
