//! Closed contours by arc length (steps 1 and 6 of the pipeline in the
//! module doc, thesis section 3.4.3, "Extraction of correspondences"):
//! validation with the cumulative arc lengths and the orientation, uniform
//! resampling into a fixed number of samples (which absorbs the length ratio
//! `kappa` of eq. 3.3), and the pixel position of a fractional sample.

use super::{HomographyError, Point, MIN_CONTOUR_POINTS};

/// Contours enclosing less than this fraction of their squared length are
/// treated as degenerate (no area, no orientation).
const MIN_AREA_RATIO: f64 = 1e-6;

/// Per-contour quantities from validation.
#[derive(Debug, Clone, Copy)]
pub(super) struct ContourInfo {
    pub(super) length_px: f64,
    /// +1 or -1: sign of the shoelace area.
    pub(super) orientation: f64,
}

/// Validates a contour and fills its cumulative arc lengths.
pub(super) fn prepare_contour(
    contour: &[Point],
    which: u8,
    cum_px: &mut Vec<f64>,
) -> Result<ContourInfo, HomographyError> {
    if contour.len() < MIN_CONTOUR_POINTS {
        return Err(HomographyError::ContourTooShort {
            contour: which,
            len: contour.len(),
            min: MIN_CONTOUR_POINTS,
        });
    }
    if let Some(index) = contour
        .iter()
        .position(|p| !(p[0].is_finite() && p[1].is_finite()))
    {
        return Err(HomographyError::NonFinitePoint {
            input: which,
            index,
        });
    }
    cum_px.clear();
    cum_px.push(0.0);
    let mut length_px = 0.0;
    let mut twice_area = 0.0;
    let origin = contour.first().copied().unwrap_or([0.0; 2]);
    for (a, b) in contour
        .iter()
        .zip(contour.iter().skip(1).chain(contour.first()))
    {
        let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
        // Overflow to infinity is caught below, so plain sqrt suffices.
        length_px += (dx * dx + dy * dy).sqrt();
        cum_px.push(length_px);
        let (ax, ay) = (a[0] - origin[0], a[1] - origin[1]);
        let (bx, by) = (b[0] - origin[0], b[1] - origin[1]);
        twice_area += ax * by - bx * ay;
    }
    if !(length_px.is_finite() && twice_area.is_finite()) {
        return Err(HomographyError::Numerical(
            "contour length or area overflowed",
        ));
    }
    if length_px <= 0.0 || 0.5 * twice_area.abs() <= MIN_AREA_RATIO * length_px * length_px {
        return Err(HomographyError::DegenerateContour { contour: which });
    }
    Ok(ContourInfo {
        length_px,
        orientation: twice_area.signum(),
    })
}

/// Point at arc length `s_px` in `[0, length)` on a closed polyline with
/// cumulative lengths `cum_px` (`contour.len() + 1` entries).
fn arc_point(contour: &[Point], cum_px: &[f64], s_px: f64) -> Option<Point> {
    let last = contour.len().checked_sub(1)?;
    let m = cum_px
        .partition_point(|&c| c <= s_px)
        .saturating_sub(1)
        .min(last);
    segment_point(contour, cum_px, m, s_px)
}

/// Point at arc length `s_px` on segment `m` (from point `m` to `m + 1`,
/// cyclic), clamped to the segment.
fn segment_point(contour: &[Point], cum_px: &[f64], m: usize, s_px: f64) -> Option<Point> {
    let a = *contour.get(m)?;
    let b = *contour.get(m + 1).or_else(|| contour.first())?;
    let s0 = *cum_px.get(m)?;
    let s1 = *cum_px.get(m + 1)?;
    let len = s1 - s0;
    let t = if len > 0.0 {
        ((s_px - s0) / len).clamp(0.0, 1.0)
    } else {
        0.0
    };
    Some([a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1])])
}

/// Pixel position of fractional sample `pos` (of `samples`) on a contour.
pub(super) fn sample_to_point(
    contour: &[Point],
    cum_px: &[f64],
    length_px: f64,
    pos: f64,
    samples: f64,
) -> Result<Point, HomographyError> {
    let s_px = (pos * length_px / samples).rem_euclid(length_px);
    arc_point(contour, cum_px, s_px).ok_or(HomographyError::Numerical("arc-length lookup failed"))
}

/// Uniform arc-length resampling into `out` (`samples` points).
pub(super) fn resample(
    contour: &[Point],
    cum_px: &[f64],
    length_px: f64,
    samples: usize,
    out: &mut Vec<Point>,
) -> Result<(), HomographyError> {
    out.clear();
    let step_px = length_px / samples as f64;
    let failed = HomographyError::Numerical("arc-length lookup failed");
    let last = contour.len().checked_sub(1).ok_or(failed.clone())?;
    // Walk the segments once: sample arc lengths increase monotonically.
    let mut m = 0usize;
    for t in 0..samples {
        let s_px = t as f64 * step_px;
        while m < last && cum_px.get(m + 1).is_some_and(|&c| c <= s_px) {
            m += 1;
        }
        let p = segment_point(contour, cum_px, m, s_px).ok_or(failed.clone())?;
        out.push(p);
    }
    Ok(())
}
