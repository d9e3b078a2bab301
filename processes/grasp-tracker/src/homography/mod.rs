//! Homography between two views of a planar object, estimated from the
//! object's outer contours (thesis section 3.4.3, Algorithms 4 and 5).
//!
//! Pipeline, per pair of contours (`contour1` from image 1, `contour2` from
//! image 2):
//!
//! 1. **Resampling.** Each closed contour is resampled uniformly by arc length
//!    into a fixed number of samples ([`HomographySettings::samples`],
//!    default 256), independent of its pixel length. Sample `t` of a contour of
//!    length `L` lies at arc length `t * L / samples` from the contour's first
//!    point. Because both contours carry the same number of samples, the
//!    thesis' length ratio `kappa = l2 / l1` (eq. 3.3-3.5) is absorbed by the
//!    normalisation: index `i` on contour 1 and index `kappa * i` on contour 2
//!    (in arc-length units) are the same normalised sample index `i`.
//! 2. **Curvature.** At each sample the signed turning angle (radians) between
//!    the chord from sample `i - k` to `i` and the chord from `i` to `i + k` is
//!    computed, with `k = round(window_fraction * samples)` (at least 1), so
//!    the window is a fixed fraction of the contour length and scale
//!    invariant. The sign is normalised with the contour's orientation (sign
//!    of its shoelace area), so convex corners are positive and concave
//!    corners negative whichever way the border is traversed.
//! 3. **Peaks.** The [`HomographySettings::num_peaks`] samples of contour 1
//!    with the highest *absolute* curvature are chosen among the cyclic local
//!    maxima of `|curvature|` that reach
//!    [`HomographySettings::min_peak_turn_rad`], greedily, with non-maximum
//!    suppression: a chosen peak suppresses all samples closer than `k`
//!    samples (one curvature window). Absolute value means concave corners
//!    count as features too. With four peaks (solved exactly), a peak on a
//!    line through two chosen ones is passed over for the next strongest:
//!    three corners along one straight edge make the exact solve degenerate.
//! 4. **Cyclic offset (extension of eq. 3.3).** The thesis assumes that both
//!    contours start at corresponding points. Border following starts at the
//!    raster-first pixel, which jumps when the object rotates, so the module
//!    first finds the circular shift `s` minimising
//!    `sum_i |v1(i) - v2(i + s)|` and centres the search of eq. 3.3 at
//!    `i_c = kappa * i + s` instead of `kappa * i`. All `samples` shifts are
//!    evaluated (no local search, so any start-point jump is found), first
//!    on every `D`-th sample of v1 (`D = max(1, k / 2)`, half the curvature
//!    span, so every curvature peak still contributes `>= 4` terms), then with
//!    all samples for the `2D - 1` shifts around the best one. Cost
//!    O(samples² / D); first minimum wins.
//! 5. **Matching (eq. 3.3-3.5).** For each peak `i`, `j` is searched in
//!    `[i_c - xi, i_c + xi]` (`xi = match_radius_fraction * samples`)
//!    minimising `d(j) = sum_{k=-n..n} |v1(i + k) - v2(j + k)|`
//!    (`n = neighbourhood_fraction * samples`, indices cyclic).
//! 6. **Sub-sample refinement** ([`SubsampleRefinement`]) and conversion of
//!    the matched normalised positions into pixel positions interpolated on
//!    the original contour polylines.
//! 7. **Homography.** Exactly four correspondences: direct linear solve with
//!    `h33 = 1` (8x8 system, eq. 3.2) in Hartley-normalised coordinates; more
//!    than four: normalised DLT (SVD of the `2n x 9` system). Degenerate
//!    configurations are rejected with an error.
//!
//! Limitation: for objects with a rotational symmetry the cyclic offset is
//! ambiguous (e.g. a rectangle matches itself after half a turn), and the
//! estimate may be the symmetric solution.
//!
//! All work after the first call reuses buffers held in
//! [`HomographyEstimator`]; nothing allocates as long as contours are not
//! longer than any seen before (or than the capacity given to
//! [`HomographyEstimator::with_capacity`]). All computations are
//! deterministic.
//!
//! This file holds the settings, the result and the estimator that runs the
//! steps above; steps 1 and 6 (arc length) are in `arc_length.rs`, 2 and 3
//! (curvature vector, peaks) in `curvature.rs`, 4 to 6 (cyclic offset,
//! matching, refinement) in `matching.rs`, 7 in `dlt.rs`.

mod arc_length;
mod curvature;
mod dlt;
mod matching;

use dexpipe_world::geometry::Homography;

use arc_length::{prepare_contour, resample, sample_to_point};
use curvature::{curvature, find_peaks};
pub use dlt::{homography_from_correspondences, COLLINEARITY_TOLERANCE};
use matching::{
    best_cyclic_offset, cyclic, match_cost, strongest_local_max, tent_fit_max, v_fit_min,
};

pub use crate::geometry::Point;

/// Smallest accepted [`HomographySettings::num_peaks`] (a homography needs 4
/// correspondences).
pub const MIN_PEAKS: usize = 4;
/// Largest accepted [`HomographySettings::num_peaks`] and largest number of
/// correspondences accepted by [`homography_from_correspondences`].
pub const MAX_PEAKS: usize = 8;
/// Smallest accepted number of points of an input contour.
pub const MIN_CONTOUR_POINTS: usize = 8;
/// Smallest accepted [`HomographySettings::samples`].
pub const MIN_SAMPLES: usize = 32;
/// Largest accepted [`HomographySettings::samples`].
pub const MAX_SAMPLES: usize = 4096;

/// Errors of homography estimation.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum HomographyError {
    /// A setting is outside its documented range.
    #[error("invalid setting `{name}`: {reason}")]
    InvalidSettings {
        /// Name of the offending field of [`HomographySettings`].
        name: &'static str,
        /// What is wrong with it.
        reason: &'static str,
    },
    /// A contour has too few points.
    #[error("contour {contour} has {len} points, at least {min} are required")]
    ContourTooShort {
        /// Which contour (1 or 2).
        contour: u8,
        /// Number of points given.
        len: usize,
        /// Minimum number of points.
        min: usize,
    },
    /// A contour or correspondence point has a NaN or infinite coordinate.
    #[error("point {index} of input {input} is not finite")]
    NonFinitePoint {
        /// Which input (1 or 2: contour or correspondence list).
        input: u8,
        /// Index of the first non-finite point.
        index: usize,
    },
    /// A contour encloses no area (all points collinear or coincident), so it
    /// has no orientation and no corners.
    #[error("contour {contour} encloses no area")]
    DegenerateContour {
        /// Which contour (1 or 2).
        contour: u8,
    },
    /// The contours are traversed in opposite directions, which no physical
    /// camera motion can produce.
    #[error("contours have opposite traversal orientation")]
    OrientationMismatch,
    /// Contour 1 has fewer usable curvature peaks than a homography needs.
    #[error("found {found} curvature peaks, at least {MIN_PEAKS} are required")]
    NotEnoughPeaks {
        /// Number of peaks found.
        found: usize,
    },
    /// The matched points on contour 2 are not in the cyclic order of the
    /// peaks on contour 1 (or two peaks matched the same point).
    #[error("matched points on contour 2 violate the cyclic order of contour 1")]
    InconsistentMatches,
    /// The two correspondence lists differ in length.
    #[error("correspondence lists differ in length ({len1} vs {len2})")]
    LengthMismatch {
        /// Length of the first list.
        len1: usize,
        /// Length of the second list.
        len2: usize,
    },
    /// Unsupported number of correspondences.
    #[error("{count} correspondences given, {MIN_PEAKS} to {MAX_PEAKS} are supported")]
    CorrespondenceCount {
        /// Number given.
        count: usize,
    },
    /// The correspondences do not determine a homography (coincident or
    /// collinear points, singular system or result).
    #[error("degenerate configuration: {0}")]
    DegenerateConfiguration(&'static str),
    /// A numerical step failed (overflow, non-convergence).
    #[error("numerical failure: {0}")]
    Numerical(&'static str),
}

/// How matched positions are refined below one sample.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Deserialize, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum SubsampleRefinement {
    /// Integer samples only (quantisation up to half a sample, about
    /// `length / (2 * samples)` pixels).
    None,
    /// Contour 1 stays at the integer peak sample; the match on contour 2 is
    /// refined by an equiangular (V-shaped) fit of the matching error `d` at
    /// `j - 1, j, j + 1` (exact for the V-shaped minimum of a sum of absolute
    /// differences).
    MatchCost,
    /// Both points are moved to their curvature peaks: on contour 1 by a
    /// tent fit of `|v1|` at the peak, on contour 2 to the strongest local
    /// maximum of same-signed curvature within half a window of the match,
    /// also tent-fitted. Corners are projective invariants, so this is the
    /// most accurate choice for objects with corners; when contour 2 has no
    /// such maximum near the match it falls back to [`Self::MatchCost`].
    CurvaturePeak,
}

/// Settings of [`HomographyEstimator`]; check with [`Self::validate`].
#[derive(Debug, Clone, Copy, PartialEq, serde::Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct HomographySettings {
    /// Number of arc-length samples per contour, in
    /// [`MIN_SAMPLES`]..=[`MAX_SAMPLES`] (default 256). Cost is
    /// O(samples²) for the cyclic offset search.
    pub samples: usize,
    /// Number of curvature peaks (correspondences) to use, in
    /// [`MIN_PEAKS`]..=[`MAX_PEAKS`] (default 8: least-squares DLT; 4: the
    /// thesis's exact 4-point solve, eq. 3.2). On real objects' silhouettes
    /// (`tests/tracking.rs`: a spanner, a rabbit) the four sharpest corners
    /// cluster (the spanner's jaw) and the exact solve extrapolates the rest of
    /// the object badly: mean errors of 21 px (the spanner's grasp lost on 10
    /// of 15 views) and 14 px; with eight peaks both stay under 1 px on average.
    pub num_peaks: usize,
    /// Curvature chord span `k` on each side of a sample, as a fraction of
    /// the contour length, in (0, 0.125] (default 0.03). Also the
    /// non-maximum-suppression distance between peaks.
    pub window_fraction: f64,
    /// Half-width `xi` of the correspondence search interval around the
    /// offset-corrected centre, as a fraction of the contour length, in
    /// [0, 0.25] (default 0.05).
    pub match_radius_fraction: f64,
    /// Half-width `n` of the curvature neighbourhood compared by the matching
    /// error `d` (eq. 3.4), as a fraction of the contour length, in
    /// (0, 0.25] (default 0.08).
    pub neighbourhood_fraction: f64,
    /// Minimum absolute turning angle of a peak, radians, in [0, pi)
    /// (default 0.3, about 17 degrees). Weaker maxima are noise, not corners.
    pub min_peak_turn_rad: f64,
    /// Sub-sample refinement of matched positions (default
    /// [`SubsampleRefinement::CurvaturePeak`]).
    pub refinement: SubsampleRefinement,
}

impl Default for HomographySettings {
    fn default() -> Self {
        Self {
            samples: 256,
            num_peaks: 8,
            window_fraction: 0.03,
            match_radius_fraction: 0.05,
            neighbourhood_fraction: 0.08,
            min_peak_turn_rad: 0.3,
            refinement: SubsampleRefinement::CurvaturePeak,
        }
    }
}

impl HomographySettings {
    /// Checks every field against its documented range.
    pub fn validate(&self) -> Result<(), HomographyError> {
        let invalid = |name, reason| Err(HomographyError::InvalidSettings { name, reason });
        if !(MIN_SAMPLES..=MAX_SAMPLES).contains(&self.samples) {
            return invalid("samples", "must be in MIN_SAMPLES..=MAX_SAMPLES");
        }
        if !(MIN_PEAKS..=MAX_PEAKS).contains(&self.num_peaks) {
            return invalid("num_peaks", "must be in MIN_PEAKS..=MAX_PEAKS");
        }
        if !(self.window_fraction > 0.0 && self.window_fraction <= 0.125) {
            return invalid("window_fraction", "must be finite and in (0, 0.125]");
        }
        if !(0.0..=0.25).contains(&self.match_radius_fraction) {
            return invalid("match_radius_fraction", "must be finite and in [0, 0.25]");
        }
        if !(self.neighbourhood_fraction > 0.0 && self.neighbourhood_fraction <= 0.25) {
            return invalid("neighbourhood_fraction", "must be finite and in (0, 0.25]");
        }
        if !(0.0..std::f64::consts::PI).contains(&self.min_peak_turn_rad) {
            return invalid("min_peak_turn_rad", "must be finite and in [0, pi)");
        }
        Ok(())
    }

    /// Curvature chord span `k` in samples (at least 1).
    fn window_samples(&self) -> usize {
        fraction_to_samples(self.window_fraction, self.samples).max(1)
    }

    /// Search half-width `xi` in samples.
    fn radius_samples(&self) -> usize {
        fraction_to_samples(self.match_radius_fraction, self.samples)
    }

    /// Matching neighbourhood half-width `n` in samples (at least 1).
    fn neighbourhood_samples(&self) -> usize {
        fraction_to_samples(self.neighbourhood_fraction, self.samples).max(1)
    }
}

/// Rounds `fraction * samples` to a sample count (inputs validated, so the
/// product is finite and small).
fn fraction_to_samples(fraction: f64, samples: usize) -> usize {
    let value = (fraction * samples as f64).round();
    if value.is_finite() && value > 0.0 {
        value as usize
    } else {
        0
    }
}

/// Result of [`HomographyEstimator::estimate`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Estimate {
    /// Homography mapping image-1 pixels to image-2 pixels, scaled so that
    /// `h33 = 1` (or to unit Frobenius norm when `h33` is about 0).
    pub image2_from_image1: Homography,
    /// Number of correspondences used (the first `correspondences` entries of
    /// `points1_px` / `points2_px` are valid).
    pub correspondences: usize,
    /// Correspondence points on contour 1, pixels, in contour order.
    pub points1_px: [Point; MAX_PEAKS],
    /// Matching points on contour 2, pixels.
    pub points2_px: [Point; MAX_PEAKS],
    /// Cyclic offset of contour 2's curvature vector relative to contour 1's,
    /// as a fraction of contour 2's length in [0, 1): arc fraction `f` on
    /// contour 1 corresponds roughly to `f + cyclic_offset_fraction` on
    /// contour 2.
    pub cyclic_offset_fraction: f64,
    /// Mean over correspondences of the matching error `d` divided by the
    /// neighbourhood size, radians per sample (0 for identical shapes).
    pub mean_match_cost_rad: f64,
    /// Root-mean-square transfer residual of the correspondences, pixels
    /// (about 0 with four correspondences, which are fitted exactly).
    pub rms_residual_px: f64,
}

impl Estimate {
    /// The valid correspondence points on contour 1, pixels.
    pub fn points1(&self) -> &[Point] {
        self.points1_px.get(..self.correspondences).unwrap_or(&[])
    }

    /// The valid correspondence points on contour 2, pixels.
    pub fn points2(&self) -> &[Point] {
        self.points2_px.get(..self.correspondences).unwrap_or(&[])
    }
}

/// Reusable work buffers (no allocation after they have grown once).
#[derive(Debug, Clone, Default)]
struct Buffers {
    /// Cumulative arc length of contour 1 (`len + 1` entries), pixels.
    cum1_px: Vec<f64>,
    /// Cumulative arc length of contour 2 (`len + 1` entries), pixels.
    cum2_px: Vec<f64>,
    /// Resampled points of the contour being processed.
    resampled: Vec<Point>,
    /// Curvature of contour 1, radians, stored twice (`2 * samples`).
    curvature1: Vec<f64>,
    /// Curvature of contour 2, radians, stored twice (`2 * samples` entries)
    /// so that every cyclic shift is a contiguous slice.
    curvature2: Vec<f64>,
    /// Peak candidate flags of contour 1.
    candidate: Vec<bool>,
    /// Every `D`-th sample of contour 1's curvature, single precision
    /// (coarse offset search).
    decimated1: Vec<f32>,
    /// The `D` phases of contour 2's doubled curvature, each
    /// `ceil(2 * samples / D)` long, concatenated, single precision (coarse
    /// offset search).
    phases2: Vec<f32>,
}

impl Buffers {
    fn reserve(&mut self, samples: usize, contour_points: usize) {
        // `reserve` guarantees capacity >= len + additional; buffers are
        // cleared before use, so reserve relative to the current length.
        let reserve = |v: &mut Vec<f64>, n: usize| v.reserve(n.saturating_sub(v.len()));
        reserve(&mut self.cum1_px, contour_points + 1);
        reserve(&mut self.cum2_px, contour_points + 1);
        reserve(&mut self.curvature1, 2 * samples);
        reserve(&mut self.curvature2, 2 * samples);
        self.resampled
            .reserve(samples.saturating_sub(self.resampled.len()));
        self.candidate
            .reserve(samples.saturating_sub(self.candidate.len()));
        self.decimated1
            .reserve(samples.saturating_sub(self.decimated1.len()));
        // D phases of ceil(2 samples / D) entries: at most 2 samples + D.
        self.phases2
            .reserve((3 * samples).saturating_sub(self.phases2.len()));
    }
}

/// Contour-to-contour homography estimator (thesis Algorithms 4 and 5) with
/// validated settings and reusable buffers.
#[derive(Debug, Clone)]
pub struct HomographyEstimator {
    settings: HomographySettings,
    buffers: Buffers,
}

impl HomographyEstimator {
    /// Creates an estimator after validating `settings`.
    pub fn new(settings: HomographySettings) -> Result<Self, HomographyError> {
        Self::with_capacity(settings, 0)
    }

    /// Creates an estimator whose buffers already hold contours of up to
    /// `max_contour_points` points, so that even the first call does not
    /// allocate for such contours.
    pub fn with_capacity(
        settings: HomographySettings,
        max_contour_points: usize,
    ) -> Result<Self, HomographyError> {
        settings.validate()?;
        let mut buffers = Buffers::default();
        buffers.reserve(settings.samples, max_contour_points);
        Ok(Self { settings, buffers })
    }

    /// The settings this estimator was built with.
    pub fn settings(&self) -> &HomographySettings {
        &self.settings
    }

    /// Curvature vectors (radians, convex positive) of the last processed
    /// contours 1 and 2, `samples` entries each; empty before the first call
    /// and possibly stale after a failed one. For diagnostics.
    pub fn last_curvatures(&self) -> (&[f64], &[f64]) {
        let n1 = self.buffers.curvature1.len() / 2;
        let n2 = self.buffers.curvature2.len() / 2;
        (
            self.buffers.curvature1.get(..n1).unwrap_or(&[]),
            self.buffers.curvature2.get(..n2).unwrap_or(&[]),
        )
    }

    /// Estimates the homography mapping image 1 to image 2 from the outer
    /// contours of the same planar object in both images.
    ///
    /// Both contours are closed polylines (last point connects to the first)
    /// traversed in the same direction; start points and lengths may differ.
    pub fn estimate(
        &mut self,
        contour1: &[Point],
        contour2: &[Point],
    ) -> Result<Estimate, HomographyError> {
        let s = self.settings;
        let n = s.samples;
        let k = s.window_samples();
        let b = &mut self.buffers;

        // Both arc-length buffers grow to the longer contour, so swapping the
        // roles of two contours never reallocates.
        b.reserve(n, contour1.len().max(contour2.len()));
        let info1 = prepare_contour(contour1, 1, &mut b.cum1_px)?;
        let info2 = prepare_contour(contour2, 2, &mut b.cum2_px)?;
        if info1.orientation != info2.orientation {
            return Err(HomographyError::OrientationMismatch);
        }

        resample(contour1, &b.cum1_px, info1.length_px, n, &mut b.resampled)?;
        curvature(&b.resampled, k, info1.orientation, &mut b.curvature1);
        b.curvature1.extend_from_within(..);
        resample(contour2, &b.cum2_px, info2.length_px, n, &mut b.resampled)?;
        curvature(&b.resampled, k, info2.orientation, &mut b.curvature2);
        b.curvature2.extend_from_within(..);

        let v1_doubled = b.curvature1.as_slice();
        let v1 = v1_doubled.get(..n).unwrap_or(&[]);
        let v2_doubled = b.curvature2.as_slice();
        let v2 = v2_doubled.get(..n).unwrap_or(&[]);

        let mut peaks = [0usize; MAX_PEAKS];
        // Four peaks are solved exactly, which three on one line make degenerate (the
        // corners along a straight edge): such a peak is passed over for the next one.
        let exact = s.num_peaks == MIN_PEAKS;
        let (cum1_px, n_f) = (&b.cum1_px, n as f64);
        let found = find_peaks(
            v1,
            k,
            s.min_peak_turn_rad,
            s.num_peaks,
            &mut b.candidate,
            &mut peaks,
            |chosen, i| {
                if !exact || chosen.len() < 2 {
                    return true;
                }
                let at =
                    |j: usize| sample_to_point(contour1, cum1_px, info1.length_px, j as f64, n_f);
                let mut points = [[0.0; 2]; MIN_PEAKS];
                for (slot, &j) in points.iter_mut().zip(chosen.iter().chain([&i])) {
                    match at(j) {
                        Ok(p) => *slot = p,
                        Err(_) => return false,
                    }
                }
                !dlt::has_collinear_triple(&points[..=chosen.len()])
            },
        );
        if found < MIN_PEAKS {
            return Err(HomographyError::NotEnoughPeaks { found });
        }
        let peaks = peaks.get_mut(..found).unwrap_or(&mut []);
        peaks.sort_unstable();

        let stride = (k / 2).min(n / 16).max(1);
        let offset = best_cyclic_offset(v1, v2_doubled, stride, &mut b.decimated1, &mut b.phases2);
        let radius = s.radius_samples() as isize;
        let half = s.neighbourhood_samples() as isize;
        let n_f = n as f64;

        let mut points1 = [[0.0; 2]; MAX_PEAKS];
        let mut points2 = [[0.0; 2]; MAX_PEAKS];
        let mut positions2 = [0.0f64; MAX_PEAKS];
        let mut total_cost = 0.0;
        for (m, &peak) in peaks.iter().enumerate() {
            let i = peak as isize;
            let centre = i + offset as isize;
            let cost = |j: isize| match_cost(v1_doubled, v2_doubled, n, i, j, half);
            let mut best_j = centre;
            let mut best_cost = f64::INFINITY;
            for delta in -radius..=radius {
                let c = cost(centre + delta);
                let better =
                    c < best_cost || (c == best_cost && delta.abs() < (best_j - centre).abs());
                if better {
                    best_cost = c;
                    best_j = centre + delta;
                }
            }
            total_cost += best_cost / (2 * half + 1) as f64;

            let (pos1, pos2) = match s.refinement {
                SubsampleRefinement::None => (i as f64, best_j as f64),
                SubsampleRefinement::MatchCost => {
                    let d = v_fit_min(cost(best_j - 1), best_cost, cost(best_j + 1));
                    (i as f64, best_j as f64 + d)
                }
                SubsampleRefinement::CurvaturePeak => {
                    let sign = if cyclic(v1, i) >= 0.0 { 1.0 } else { -1.0 };
                    let d1 = tent_fit_max(
                        sign * cyclic(v1, i - 1),
                        sign * cyclic(v1, i),
                        sign * cyclic(v1, i + 1),
                    );
                    match strongest_local_max(v2, best_j, (k as isize / 2).max(1), sign) {
                        Some(j2) => {
                            let d2 = tent_fit_max(
                                sign * cyclic(v2, j2 - 1),
                                sign * cyclic(v2, j2),
                                sign * cyclic(v2, j2 + 1),
                            );
                            (i as f64 + d1, j2 as f64 + d2)
                        }
                        None => {
                            let d = v_fit_min(cost(best_j - 1), best_cost, cost(best_j + 1));
                            (i as f64, best_j as f64 + d)
                        }
                    }
                }
            };
            let pos2 = pos2.rem_euclid(n_f);
            let p1 = sample_to_point(contour1, &b.cum1_px, info1.length_px, pos1, n_f)?;
            let p2 = sample_to_point(contour2, &b.cum2_px, info2.length_px, pos2, n_f)?;
            if let (Some(a), Some(c), Some(q)) = (
                points1.get_mut(m),
                points2.get_mut(m),
                positions2.get_mut(m),
            ) {
                *a = p1;
                *c = p2;
                *q = pos2;
            }
        }

        // Orientation-preserving maps keep the cyclic order of the peaks.
        let positions2 = positions2.get(..found).unwrap_or(&[]);
        if let Some(&first) = positions2.first() {
            let mut previous = 0.0;
            for &p in positions2.iter().skip(1) {
                let d = (p - first).rem_euclid(n_f);
                if d <= previous {
                    return Err(HomographyError::InconsistentMatches);
                }
                previous = d;
            }
        }

        let p1 = points1.get(..found).unwrap_or(&[]);
        let p2 = points2.get(..found).unwrap_or(&[]);
        let h = homography_from_correspondences(p1, p2)?;
        let mut sum_sq = 0.0;
        for (a, c) in p1.iter().zip(p2) {
            let m = h.apply(*a).map_err(|_| {
                HomographyError::DegenerateConfiguration("correspondence maps to infinity")
            })?;
            sum_sq += (m[0] - c[0]).powi(2) + (m[1] - c[1]).powi(2);
        }
        Ok(Estimate {
            image2_from_image1: h,
            correspondences: found,
            points1_px: points1,
            points2_px: points2,
            cyclic_offset_fraction: offset as f64 / n_f,
            mean_match_cost_rad: total_cost / found as f64,
            rms_residual_px: (sum_sq / found as f64).sqrt(),
        })
    }
}

#[cfg(test)]
mod tests {
    #![allow(
        clippy::unwrap_used,
        clippy::expect_used,
        clippy::panic,
        clippy::indexing_slicing
    )]
    use super::*;
    use crate::test_shapes::rasterise;
    use dlt::homography_of;
    use nalgebra::Matrix3;

    fn l_polygon(unit_px: f64, ox: f64, oy: f64) -> Vec<Point> {
        crate::test_shapes::l_shape(unit_px, 0.0, [ox, oy])
    }

    fn map_all(h: &Matrix3<f64>, pts: &[Point]) -> Vec<Point> {
        let h = homography_of(h);
        pts.iter().map(|p| h.apply(*p).unwrap()).collect()
    }

    /// Dense (1 px) unrounded samples of the polygon border.
    fn dense_border(vertices: &[Point]) -> Vec<Point> {
        let mut out = Vec::new();
        for (m, a) in vertices.iter().enumerate() {
            let b = vertices[(m + 1) % vertices.len()];
            let steps = (b[0] - a[0]).hypot(b[1] - a[1]).ceil() as usize;
            for s in 0..steps {
                let t = s as f64 / steps as f64;
                out.push([a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1])]);
            }
        }
        out
    }

    /// Mean and max transfer error (px) of `h_est` against `h_true` on the
    /// dense border of `polygon1`.
    fn transfer_error(h_est: &Homography, h_true: &Matrix3<f64>, polygon1: &[Point]) -> (f64, f64) {
        let pts = dense_border(polygon1);
        let h_true = homography_of(h_true);
        let mut sum = 0.0;
        let mut max: f64 = 0.0;
        for p in &pts {
            let a = h_est.apply(*p).unwrap();
            let b = h_true.apply(*p).unwrap();
            let e = (a[0] - b[0]).hypot(a[1] - b[1]);
            sum += e;
            max = max.max(e);
        }
        (sum / pts.len() as f64, max)
    }

    /// Similarity about `(cx, cy)`: rotate by `deg`, scale `s`, translate.
    fn similarity(deg: f64, s: f64, cx: f64, cy: f64, tx: f64, ty: f64) -> Matrix3<f64> {
        let (sn, cs) = deg.to_radians().sin_cos();
        let to = Matrix3::new(1., 0., -cx, 0., 1., -cy, 0., 0., 1.);
        let rs = Matrix3::new(s * cs, -s * sn, 0., s * sn, s * cs, 0., 0., 0., 1.);
        let back = Matrix3::new(1., 0., cx + tx, 0., 1., cy + ty, 0., 0., 1.);
        back * rs * to
    }

    fn rot_x(a: f64) -> Matrix3<f64> {
        let (s, c) = a.to_radians().sin_cos();
        Matrix3::new(1., 0., 0., 0., c, -s, 0., s, c)
    }
    fn rot_y(a: f64) -> Matrix3<f64> {
        let (s, c) = a.to_radians().sin_cos();
        Matrix3::new(c, 0., s, 0., 1., 0., -s, 0., c)
    }
    fn rot_z(a: f64) -> Matrix3<f64> {
        let (s, c) = a.to_radians().sin_cos();
        Matrix3::new(c, -s, 0., s, c, 0., 0., 0., 1.)
    }

    /// Plane-to-image homography `K [r1 r2 t]`.
    fn plane_homography(r: &Matrix3<f64>, t: [f64; 3]) -> Matrix3<f64> {
        let k = Matrix3::new(600., 0., 320., 0., 600., 240., 0., 0., 1.);
        let m = Matrix3::new(r.m11, r.m12, t[0], r.m21, r.m22, t[1], r.m31, r.m32, t[2]);
        k * m
    }

    /// Runs the estimator on polygon1 -> h_true(polygon1), both rasterised.
    fn run_case(
        settings: HomographySettings,
        polygon1: &[Point],
        h_true: &Matrix3<f64>,
    ) -> (f64, f64) {
        let polygon2 = map_all(h_true, polygon1);
        let c1 = rasterise(polygon1);
        let c2 = rasterise(&polygon2);
        let mut est = HomographyEstimator::new(settings).unwrap();
        let e = est.estimate(&c1, &c2).unwrap();
        transfer_error(&e.image2_from_image1, h_true, polygon1)
    }

    /// The exact four-point solve on the notched triangle at about the size the tracking
    /// test's camera sees it: its four sharpest corners include three along its base (its two base corners and a corner of
    /// the notch), and taken as they come the exact solve is degenerate (checked: without the
    /// pass-over this fails with "three of four points are collinear"). The collinear one is
    /// passed over, and the estimate holds.
    #[test]
    fn a_peak_collinear_with_two_chosen_is_passed_over() {
        // Mirrored, as a camera looking down at the object plane sees it (image y down).
        let mirrored: Vec<Point> = crate::test_shapes::notched_triangle_units()
            .iter()
            .map(|[x, y]| [*x, -*y])
            .collect();
        let polygon = crate::test_shapes::place(&mirrored, 7.0, 0.0, [140.0, 200.0]);
        for h in similarity_cases() {
            let four = HomographySettings {
                num_peaks: MIN_PEAKS,
                ..HomographySettings::default()
            };
            let (mean, max) = run_case(four, &polygon, &h);
            assert!(mean < 1.0 && max < 2.5, "mean {mean} px, max {max} px");
        }
    }

    fn similarity_cases() -> Vec<Matrix3<f64>> {
        let mut v = Vec::new();
        for &(deg, s, tx, ty) in &[
            (0.0, 1.0, 7.0, -3.0),
            (10.0, 1.2, -20.0, 15.0),
            (-25.0, 0.7, 30.0, 10.0),
            (40.0, 1.4, 0.0, 0.0),
            (-40.0, 0.85, -15.0, -25.0),
            (33.0, 1.0, 12.0, 5.0),
        ] {
            v.push(similarity(deg, s, 320.0, 240.0, tx, ty));
        }
        v
    }

    /// Object plane: L in metres (0.025 m per unit) centred at (4, 3) units.
    fn plane_polygon() -> Vec<Point> {
        l_polygon(0.025, -0.1, -0.075)
    }

    fn perspective_cases() -> Vec<(Matrix3<f64>, Vec<Point>)> {
        let h1 = plane_homography(&Matrix3::identity(), [0.0, 0.0, 0.7]);
        let polygon1 = map_all(&h1, &plane_polygon());
        let mut v = Vec::new();
        for &(tilt_x, tilt_y, yaw, t) in &[
            (20.0, 0.0, 0.0, [0.0, 0.0, 0.7]),
            (25.0, 10.0, 30.0, [0.02, -0.01, 0.75]),
            (-30.0, 5.0, -20.0, [-0.02, 0.02, 0.65]),
            (10.0, -25.0, 15.0, [0.01, 0.0, 0.8]),
            (28.0, -12.0, -38.0, [0.0, 0.03, 0.7]),
        ] {
            let r = rot_z(yaw) * rot_x(tilt_x) * rot_y(tilt_y);
            let h2 = plane_homography(&r, t);
            let h_true = h2 * h1.try_inverse().unwrap();
            v.push((h_true, polygon1.clone()));
        }
        v
    }

    fn settings_with(refinement: SubsampleRefinement, num_peaks: usize) -> HomographySettings {
        HomographySettings {
            refinement,
            num_peaks,
            ..HomographySettings::default()
        }
    }

    fn report(label: &str, settings: HomographySettings) -> (f64, f64) {
        let polygon1 = l_polygon(20.0, 240.0, 180.0);
        let mut worst_mean: f64 = 0.0;
        let mut worst_max: f64 = 0.0;
        for h in similarity_cases() {
            let (mean, max) = run_case(settings, &polygon1, &h);
            println!("{label} similarity: mean {mean:.3} px, max {max:.3} px");
            worst_mean = worst_mean.max(mean);
            worst_max = worst_max.max(max);
        }
        for (h, polygon1) in perspective_cases() {
            let (mean, max) = run_case(settings, &polygon1, &h);
            println!("{label} perspective: mean {mean:.3} px, max {max:.3} px");
            worst_mean = worst_mean.max(mean);
            worst_max = worst_max.max(max);
        }
        println!("{label}: worst mean {worst_mean:.3} px, worst max {worst_max:.3} px");
        (worst_mean, worst_max)
    }

    /// Reference: exhaustive full-resolution cyclic SAD.
    fn exhaustive_offset(v1: &[f64], v2: &[f64]) -> usize {
        let n = v1.len();
        (0..n)
            .map(|s| {
                let c: f64 = (0..n).map(|i| (v1[i] - v2[(i + s) % n]).abs()).sum();
                (c, s)
            })
            .fold((f64::INFINITY, 0), |b, x| if x.0 < b.0 { x } else { b })
            .1
    }

    #[test]
    fn coarse_to_fine_offset_equals_exhaustive() {
        let polygon1 = l_polygon(20.0, 240.0, 180.0);
        let mut cases: Vec<(Matrix3<f64>, Vec<Point>)> = similarity_cases()
            .into_iter()
            .map(|h| (h, polygon1.clone()))
            .collect();
        cases.extend(perspective_cases());
        let mut est = HomographyEstimator::new(HomographySettings::default()).unwrap();
        for (h, p1) in cases {
            let c1 = rasterise(&p1);
            let c2 = rasterise(&map_all(&h, &p1));
            let e = est.estimate(&c1, &c2).unwrap();
            let (v1, v2) = est.last_curvatures();
            let reference = exhaustive_offset(v1, v2);
            assert_eq!(
                (e.cyclic_offset_fraction * v1.len() as f64).round() as usize,
                reference
            );
        }
    }

    #[test]
    fn default_settings_are_valid() {
        HomographySettings::default().validate().unwrap();
    }

    #[test]
    fn similarity_and_perspective_within_tolerance_four_points() {
        let (mean, _) = report("4pt", HomographySettings::default());
        assert!(mean < 1.5, "worst mean transfer error {mean} px");
    }

    #[test]
    fn similarity_and_perspective_within_tolerance_six_points_dlt() {
        let (mean, _) = report("6pt", settings_with(SubsampleRefinement::CurvaturePeak, 6));
        assert!(mean < 1.5, "worst mean transfer error {mean} px");
    }

    #[test]
    fn refinement_variants_report() {
        for r in [
            SubsampleRefinement::None,
            SubsampleRefinement::MatchCost,
            SubsampleRefinement::CurvaturePeak,
        ] {
            for p in [4, 6] {
                let (mean, _) = report(&format!("{r:?}/{p}"), settings_with(r, p));
                assert!(mean < 3.0, "{r:?} {p}: {mean}");
            }
        }
    }

    #[test]
    fn composed_projective_matrix() {
        let polygon1 = l_polygon(20.0, 240.0, 180.0);
        let p = Matrix3::new(1., 0., 0., 0., 1., 0., 4e-4, -3e-4, 1.);
        let cases = [
            similarity(15.0, 1.1, 320.0, 240.0, 10.0, -5.0) * p,
            p * similarity(-30.0, 0.9, 320.0, 240.0, 0.0, 8.0),
        ];
        for h in cases {
            let h = h / h.m33;
            let (mean, max) = run_case(HomographySettings::default(), &polygon1, &h);
            println!("composed: mean {mean:.3} px, max {max:.3} px");
            assert!(mean < 1.5, "mean {mean}");
        }
    }

    #[test]
    fn identical_contour_with_shifted_start_gives_identity() {
        let c1 = rasterise(&l_polygon(20.0, 240.0, 180.0));
        let mut c2 = c1.clone();
        c2.rotate_left(137);
        let mut est = HomographyEstimator::new(HomographySettings::default()).unwrap();
        let e = est.estimate(&c1, &c2).unwrap();
        let h = e.image2_from_image1;
        let (mean, _) = transfer_error(&h, &Matrix3::identity(), &l_polygon(20.0, 240.0, 180.0));
        assert!(mean < 0.2, "mean {mean}");
        // Every corner of the L: it has six, the default asks for up to eight.
        assert_eq!(e.correspondences, 6);
        assert!(e.mean_match_cost_rad < 0.05);
    }

    #[test]
    fn degenerate_contours_are_rejected() {
        let mut est = HomographyEstimator::new(HomographySettings::default()).unwrap();
        let good = rasterise(&l_polygon(20.0, 240.0, 180.0));
        assert!(matches!(
            est.estimate(&[], &good),
            Err(HomographyError::ContourTooShort { contour: 1, .. })
        ));
        assert!(matches!(
            est.estimate(&good, &[[0.0, 0.0]; 3]),
            Err(HomographyError::ContourTooShort { contour: 2, .. })
        ));
        let line: Vec<Point> = (0..100)
            .map(|i| [i as f64, 2.0 * i as f64])
            .chain((0..100).rev().map(|i| [i as f64, 2.0 * i as f64]))
            .collect();
        assert!(matches!(
            est.estimate(&line, &good),
            Err(HomographyError::DegenerateContour { contour: 1 })
        ));
        let same = vec![[5.0, 5.0]; 50];
        assert!(matches!(
            est.estimate(&good, &same),
            Err(HomographyError::DegenerateContour { contour: 2 })
        ));
        let mut nan = good.clone();
        nan[17][0] = f64::NAN;
        assert!(matches!(
            est.estimate(&good, &nan),
            Err(HomographyError::NonFinitePoint {
                input: 2,
                index: 17
            })
        ));
        let mut inf = good.clone();
        inf[3][1] = f64::INFINITY;
        assert!(est.estimate(&inf, &good).is_err());
        let reversed: Vec<Point> = good.iter().rev().copied().collect();
        assert_eq!(
            est.estimate(&good, &reversed),
            Err(HomographyError::OrientationMismatch)
        );
        // A circle has no corners.
        let circle: Vec<Point> = (0..400)
            .map(|i| {
                let a = i as f64 * std::f64::consts::TAU / 400.0;
                [300.0 + 80.0 * a.cos(), 200.0 + 80.0 * a.sin()]
            })
            .collect();
        assert!(matches!(
            est.estimate(&circle, &circle),
            Err(HomographyError::NotEnoughPeaks { .. })
        ));
        // Fewer than four corners / distinct points.
        let triangle = rasterise(&[[100.0, 100.0], [300.0, 120.0], [180.0, 290.0]]);
        assert!(matches!(
            est.estimate(&triangle, &triangle),
            Err(HomographyError::NotEnoughPeaks { found: 3 })
        ));
        let three: Vec<Point> = [[10.0, 10.0], [90.0, 15.0], [40.0, 70.0]]
            .iter()
            .flat_map(|p| [*p; 4])
            .collect();
        assert!(matches!(
            est.estimate(&three, &three),
            Err(HomographyError::NotEnoughPeaks { .. })
        ));
        // Still works afterwards.
        est.estimate(&good, &good).unwrap();
    }

    #[test]
    fn invalid_settings_are_rejected() {
        let d = HomographySettings::default();
        let bad = [
            HomographySettings { samples: 8, ..d },
            HomographySettings { num_peaks: 3, ..d },
            HomographySettings { num_peaks: 9, ..d },
            HomographySettings {
                window_fraction: 0.0,
                ..d
            },
            HomographySettings {
                window_fraction: f64::NAN,
                ..d
            },
            HomographySettings {
                match_radius_fraction: -0.1,
                ..d
            },
            HomographySettings {
                neighbourhood_fraction: f64::INFINITY,
                ..d
            },
            HomographySettings {
                min_peak_turn_rad: 4.0,
                ..d
            },
        ];
        for s in bad {
            assert!(s.validate().is_err(), "{s:?}");
            assert!(HomographyEstimator::new(s).is_err());
        }
    }

    #[test]
    fn buffers_do_not_grow_after_first_call() {
        let polygon1 = l_polygon(20.0, 240.0, 180.0);
        let h = similarity(20.0, 0.9, 320.0, 240.0, 5.0, 5.0);
        let c1 = rasterise(&polygon1);
        let c2 = rasterise(&map_all(&h, &polygon1));
        let mut est = HomographyEstimator::new(HomographySettings::default()).unwrap();
        est.estimate(&c1, &c2).unwrap();
        let caps = |b: &Buffers| {
            [
                b.cum1_px.capacity(),
                b.cum2_px.capacity(),
                b.resampled.capacity(),
                b.curvature1.capacity(),
                b.curvature2.capacity(),
                b.candidate.capacity(),
                b.decimated1.capacity(),
                b.phases2.capacity(),
            ]
        };
        let before = caps(&est.buffers);
        for _ in 0..5 {
            est.estimate(&c2, &c1).unwrap();
            est.estimate(&c1, &c2).unwrap();
        }
        assert_eq!(before, caps(&est.buffers));
    }

    #[test]
    fn deterministic() {
        let polygon1 = l_polygon(20.0, 240.0, 180.0);
        let h = similarity(-17.0, 1.1, 320.0, 240.0, 5.0, 5.0);
        let c1 = rasterise(&polygon1);
        let c2 = rasterise(&map_all(&h, &polygon1));
        let mut a = HomographyEstimator::new(HomographySettings::default()).unwrap();
        let mut b = HomographyEstimator::new(HomographySettings::default()).unwrap();
        let first = a.estimate(&c1, &c2).unwrap();
        let _ = b.estimate(&c2, &c1);
        assert_eq!(first, b.estimate(&c1, &c2).unwrap());
        assert_eq!(first, a.estimate(&c1, &c2).unwrap());
    }

    /// Tiny deterministic generator for garbage inputs.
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

    #[test]
    fn garbage_input_never_panics() {
        let mut rng = Lcg(42);
        let mut est = HomographyEstimator::new(HomographySettings {
            num_peaks: 8,
            ..HomographySettings::default()
        })
        .unwrap();
        let specials = [
            f64::NAN,
            f64::INFINITY,
            -f64::INFINITY,
            1e308,
            -1e308,
            0.0,
            1e-300,
        ];
        for round in 0..400 {
            let len1 = (rng.next() * 60.0) as usize;
            let len2 = (rng.next() * 60.0) as usize;
            let mut gen = |len: usize| -> Vec<Point> {
                (0..len)
                    .map(|_| {
                        if round % 7 == 0 && rng.next() < 0.05 {
                            [specials[(rng.next() * 7.0) as usize % 7], rng.next()]
                        } else {
                            [(rng.next() * 20.0).round(), (rng.next() * 20.0).round()]
                        }
                    })
                    .collect()
            };
            let c1 = gen(len1);
            let c2 = gen(len2);
            let _ = est.estimate(&c1, &c2);
            let n = 4 + round % 5;
            let _ = homography_from_correspondences(
                c1.get(..n).unwrap_or(&[]),
                c2.get(..n).unwrap_or(&[]),
            );
        }
        // Huge coordinates.
        let big: Vec<Point> = rasterise(&l_polygon(20.0, 240.0, 180.0))
            .iter()
            .map(|p| [p[0] * 1e300, p[1] * 1e300])
            .collect();
        let _ = est.estimate(&big, &big);
    }

    /// Timing: `cargo test --release -- --ignored --nocapture timing`.
    #[test]
    #[ignore]
    fn timing() {
        // Perimeter 28 units * 11 px = about 308 px.
        let polygon1 = l_polygon(11.0, 270.0, 200.0);
        let h = similarity(25.0, 1.0, 320.0, 240.0, 5.0, 5.0);
        let c1 = rasterise(&polygon1);
        let c2 = rasterise(&map_all(&h, &polygon1));
        println!("contour points: {} and {}", c1.len(), c2.len());
        for peaks in [4, 6] {
            let mut est = HomographyEstimator::new(HomographySettings {
                num_peaks: peaks,
                ..HomographySettings::default()
            })
            .unwrap();
            // Minimum and median over batches, robust to other processes.
            let (batches, iterations) = (40, 500);
            let mut per_us = Vec::new();
            let mut acc = 0.0;
            for _ in 0..batches {
                let start = std::time::Instant::now();
                for _ in 0..iterations {
                    let e = est
                        .estimate(std::hint::black_box(&c1), std::hint::black_box(&c2))
                        .unwrap();
                    acc += e.image2_from_image1.rows()[0][2];
                }
                per_us.push(start.elapsed().as_secs_f64() / iterations as f64 * 1e6);
            }
            per_us.sort_by(|a, b| a.partial_cmp(b).unwrap());
            println!(
                "{peaks} peaks: min {:.2} us, median {:.2} us per estimate ({acc:.1})",
                per_us[0],
                per_us[batches / 2]
            );
        }
    }
}
