//! The curvature vector of a resampled contour and its highest peaks (steps 2
//! and 3 of the pipeline in the module doc; thesis section 3.4.3, Algorithm
//! 5): the signed turning angle over a chord span that is a fixed fraction of
//! the contour length, and greedy non-maximum-suppressed peak picking.

use super::{Point, MAX_PEAKS};

/// Signed turning angle (radians, convex positive) between the chords
/// `p[i-k] -> p[i]` and `p[i] -> p[i+k]`, cyclic, into `out`.
pub(super) fn curvature(points: &[Point], k: usize, orientation: f64, out: &mut Vec<f64>) {
    out.clear();
    let n = points.len();
    if n == 0 {
        return;
    }
    let k = k % n;
    // Rotated views as chained slices (cheaper than `cycle().skip()`).
    let (Some((head_b, tail_b)), Some((head_a, tail_a))) =
        (points.split_at_checked(n - k), points.split_at_checked(k))
    else {
        return;
    };
    let back = tail_b.iter().chain(head_b);
    let ahead = tail_a.iter().chain(head_a);
    for ((p, q), r) in points.iter().zip(back).zip(ahead) {
        let a = [p[0] - q[0], p[1] - q[1]];
        let b = [r[0] - p[0], r[1] - p[1]];
        let cross = a[0] * b[1] - a[1] * b[0];
        let dot = a[0] * b[0] + a[1] * b[1];
        out.push(orientation * fast_atan2(cross, dot));
    }
}

/// `atan2(y, x)` in radians with a minimax polynomial, absolute error below
/// 1.2e-5 rad (far below the angular noise of pixel contours), about four
/// times faster than `f64::atan2`. Returns 0 for `(0, 0)`; deterministic.
fn fast_atan2(y: f64, x: f64) -> f64 {
    use std::f64::consts::{FRAC_PI_2, PI};
    let (ax, ay) = (x.abs(), y.abs());
    let (lo, hi) = (ax.min(ay), ax.max(ay));
    if hi.is_nan() || hi <= 0.0 {
        return 0.0;
    }
    let a = lo / hi;
    let s = a * a;
    let mut r = a
        * (0.999_866_0
            + s * (-0.330_299_5 + s * (0.180_141_0 + s * (-0.085_133_0 + s * 0.020_835_1))));
    if ay > ax {
        r = FRAC_PI_2 - r;
    }
    if x < 0.0 {
        r = PI - r;
    }
    if y < 0.0 {
        -r
    } else {
        r
    }
}

/// Greedy non-maximum-suppressed peak picking on `|v|`; returns the number of
/// peaks written to `peaks` (at most `max_peaks`). A candidate `accept` refuses
/// (given the peaks chosen so far) is passed over without suppressing its
/// neighbours, and the next strongest is tried.
pub(super) fn find_peaks(
    v: &[f64],
    separation: usize,
    min_abs: f64,
    max_peaks: usize,
    candidate: &mut Vec<bool>,
    peaks: &mut [usize; MAX_PEAKS],
    mut accept: impl FnMut(&[usize], usize) -> bool,
) -> usize {
    let n = v.len();
    candidate.clear();
    if n < 3 {
        return 0;
    }
    let prev = v.iter().cycle().skip(n - 1);
    let next = v.iter().cycle().skip(1);
    for ((x, p), q) in v.iter().zip(prev).zip(next) {
        let (x, p, q) = (x.abs(), p.abs(), q.abs());
        candidate.push(x >= min_abs && x > p && x >= q);
    }
    let mut found = 0;
    while found < max_peaks.min(MAX_PEAKS) {
        let mut best: Option<(usize, f64)> = None;
        for (i, (x, &c)) in v.iter().zip(candidate.iter()).enumerate() {
            if c && best.is_none_or(|(_, b)| x.abs() > b) {
                best = Some((i, x.abs()));
            }
        }
        let Some((index, _)) = best else { break };
        if !accept(&peaks[..found], index) {
            if let Some(c) = candidate.get_mut(index) {
                *c = false;
            }
            continue;
        }
        peaks[found] = index;
        found += 1;
        // Suppress everything closer than `separation` samples (cyclic).
        let reach = separation.saturating_sub(1).min(n / 2);
        for d in 0..=2 * reach {
            let j = (index + n + d - reach) % n;
            if let Some(c) = candidate.get_mut(j) {
                *c = false;
            }
        }
        if let Some(c) = candidate.get_mut(index) {
            *c = false;
        }
    }
    found
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fast_atan2_matches_std() {
        let mut worst: f64 = 0.0;
        for i in 0..2000 {
            for &r in &[1e-3, 1.0, 250.0] {
                let a = -std::f64::consts::PI + i as f64 * std::f64::consts::TAU / 2000.0;
                let (y, x) = (r * a.sin(), r * a.cos());
                let d = (fast_atan2(y, x) - y.atan2(x)).abs();
                // +-pi are the same angle.
                worst = worst.max(d.min((d - std::f64::consts::TAU).abs()));
            }
        }
        assert!(worst < 1.2e-5, "worst {worst}");
        assert_eq!(fast_atan2(0.0, 0.0), 0.0);
    }
}
