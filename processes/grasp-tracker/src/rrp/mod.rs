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
//!
//! This file holds the error type, the point helpers, the settings, the RRP coordinates
//! and the active contour; the similarity is in `similarity.rs`, the B-spline in
//! `bspline.rs`, the closest-point grid over the contour in `spatial_index.rs`.

mod bspline;
mod similarity;
mod spatial_index;
#[cfg(test)]
mod test_support;

use dexpipe_world::geometry::point::{dot, is_finite, lerp, norm_squared, sub};
use nalgebra::{Matrix4, Vector4};
use thiserror::Error;

pub use bspline::ClosedBSpline;
pub use similarity::{Similarity, MAX_SCALE, MIN_SCALE};
use spatial_index::{Hit, SegmentGrid};

pub use crate::geometry::Point;

/// Largest accepted absolute coordinate, in pixels. Larger values are rejected as
/// [`RrpError::OutOfRange`] so that no intermediate computation can overflow.
pub const MAX_COORD_PX: f64 = 1.0e7;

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

/// Checks count, finiteness and range of a point set.
fn validate_points(points: &[Point], min: usize) -> Result<(), RrpError> {
    if points.len() < min {
        return Err(RrpError::TooFewPoints {
            got: points.len(),
            min,
        });
    }
    for p in points {
        if !is_finite(*p) {
            return Err(RrpError::NonFinite);
        }
        if p[0].abs() > MAX_COORD_PX || p[1].abs() > MAX_COORD_PX {
            return Err(RrpError::OutOfRange);
        }
    }
    Ok(())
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
    if n < 2 || !is_finite(point) {
        return None;
    }
    let mut best: Option<(usize, f64, f64)> = None;
    for (i, a) in reference_points.iter().enumerate() {
        let b = reference_points.get((i + 1) % n)?;
        let d = sub(*b, *a);
        let l2 = norm_squared(d);
        let t = if l2 > 0.0 {
            (dot(sub(point, *a), d) / l2).clamp(0.0, 1.0)
        } else {
            0.0
        };
        let d2 = norm_squared(sub(point, lerp(*a, *b, t)));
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
            .map(|p| norm_squared(sub(*p, centroid)))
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
        let max_unit_radius = unit
            .iter()
            .map(|u| norm_squared(*u).sqrt())
            .fold(0.0, f64::max);
        let normals = (0..m)
            .map(|j| {
                let d = spline.derivative(j as f64 / m as f64);
                let l = norm_squared(d).sqrt();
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
                    norm_squared(sub(*c, *m))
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
    use super::test_support::{ellipse, l_shape, pose_err, raster, CENTER};
    use super::*;
    use dexpipe_world::geometry::point::distance;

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
                let e = distance(p, truth.apply(*g));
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
    fn rrp_roundtrip_on_square() {
        let sq = [[0.0, 0.0], [10.0, 0.0], [10.0, 10.0], [0.0, 10.0]];
        let c = rrp_of([4.0, -1.0], &sq).unwrap();
        assert_eq!(c.reference, 0);
        assert!((c.interp - 0.4).abs() < 1e-12);
        let c = rrp_of([-1.0, 7.0], &sq).unwrap();
        assert_eq!(c.reference, 3);
        assert!((c.interp - 0.3).abs() < 1e-12);
        assert!(distance(point_of(c, &sq).unwrap(), [0.0, 7.0]) < 1e-12);
        // Closest to a vertex at the end of a segment: reported as the next one, interp 0.
        let c = rrp_of([11.0, -1.0], &sq).unwrap();
        assert!(c.interp < 1.0);
        assert!(distance(point_of(c, &sq).unwrap(), [10.0, 0.0]) < 1e-12);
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
                        let t = (dot(sub(*q, a), d) / norm_squared(d)).clamp(0.0, 1.0);
                        norm_squared(sub(*q, lerp(a, b, t)))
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
