//! Closed-contour geometry in pixels: moments up to third order, arc-length walking, inward
//! normals, the nearest contour point, line-contour intersections, uniform resampling.
//!
//! A contour is a closed polyline (`&[Point]`, the last point joins the first), in either
//! orientation; every function here is written for both.

use dexpipe_world::geometry::Point2;

use crate::TrackError;

/// A point in the image, px (x right, y down): the vocabulary's [`Point2`].
pub type Point = Point2;

/// Distance between two points, px.
pub use dexpipe_world::geometry::point::distance as distance_px;
pub(crate) use dexpipe_world::geometry::point::{add_scaled, cross, dot, norm, sub};

/// The smallest angle between two directions given as angles, rad in [0, pi].
pub(crate) fn angle_between_rad(a: f64, b: f64) -> f64 {
    let d = (a - b).rem_euclid(std::f64::consts::TAU);
    d.min(std::f64::consts::TAU - d)
}

/// Checks that a contour can be worked on: at least three points, all finite.
pub fn check_contour(contour: &[Point]) -> Result<(), TrackError> {
    if contour.len() < 3 {
        return Err(TrackError::Contour(format!(
            "{} points; a contour needs at least 3",
            contour.len()
        )));
    }
    if let Some(i) = contour
        .iter()
        .position(|p| !(p[0].is_finite() && p[1].is_finite()))
    {
        return Err(TrackError::Contour(format!("point {i} is not finite")));
    }
    Ok(())
}

/// Moments of the region enclosed by a contour polygon (Green's theorem), in px.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ContourMoments {
    /// Enclosed area m00, px^2 (positive).
    pub area_px2: f64,
    /// +1 when the polygon is counter-clockwise in the (x, y) coordinates (positive shoelace
    /// area; on screen, with y down, that is clockwise), -1 otherwise.
    pub orientation: f64,
    /// Centroid, px.
    pub centroid_px: Point,
    /// Central moments mu20, mu11, mu02, px^4.
    pub mu_px4: [f64; 3],
    /// Direction of the axis of minimum inertia `I_min` (the major axis), rad, with its sign
    /// chosen by the third-order moment along it (see [`ContourMoments::skewness`]).
    pub major_axis_rad: f64,
    /// Normalised third-order moment along the major axis, `∫u³ dA / (A σ_u³)` with u the
    /// coordinate along `major_axis_rad`: non-negative by the choice of the axis' sign. Near
    /// zero for shapes symmetric about the minor axis, whose axis' sign is then arbitrary.
    pub skewness: f64,
    /// `λ_min / λ_max` of the inertia tensor, in (0, 1]: 1 for an isotropic shape.
    pub elongation: f64,
}

impl ContourMoments {
    /// The moments of `contour`; an error when it encloses no area.
    pub fn of(contour: &[Point]) -> Result<Self, TrackError> {
        check_contour(contour)?;
        // Work about the first point: the sums stay well conditioned far from the origin.
        let o = contour[0];
        let (mut s00, mut s10, mut s01, mut s20, mut s11, mut s02) = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0);
        let n = contour.len();
        for i in 0..n {
            let [xi, yi] = sub(contour[i], o);
            let [xj, yj] = sub(contour[(i + 1) % n], o);
            let c = xi * yj - xj * yi;
            s00 += c;
            s10 += (xi + xj) * c;
            s01 += (yi + yj) * c;
            s20 += (xi * xi + xi * xj + xj * xj) * c;
            s02 += (yi * yi + yi * yj + yj * yj) * c;
            s11 += (xi * yj + 2.0 * xi * yi + 2.0 * xj * yj + xj * yi) * c;
        }
        let signed_area = s00 / 2.0;
        let scale = contour
            .iter()
            .map(|p| norm(sub(*p, o)))
            .fold(0.0, f64::max)
            .max(1.0);
        if signed_area.is_nan() || signed_area.abs() <= 1e-9 * scale * scale {
            return Err(TrackError::Contour("the contour encloses no area".into()));
        }
        let orientation = signed_area.signum();
        let m00 = signed_area;
        let (m10, m01) = (s10 / 6.0, s01 / 6.0);
        let (m20, m11, m02) = (s20 / 12.0, s11 / 24.0, s02 / 12.0);
        let c = [m10 / m00, m01 / m00];
        let mu = [
            (m20 - m10 * c[0]) * orientation,
            (m11 - m10 * c[1]) * orientation,
            (m02 - m01 * c[1]) * orientation,
        ];
        let theta = 0.5 * (2.0 * mu[1]).atan2(mu[0] - mu[2]);
        // Third-order moment along the axis: ∫u³ dA over the polygon in the principal frame.
        let (s, co) = theta.sin_cos();
        let centre = [c[0] + o[0], c[1] + o[1]];
        let to_u = |p: Point| {
            let d = sub(p, centre);
            [co * d[0] + s * d[1], -s * d[0] + co * d[1]]
        };
        let mut s30 = 0.0;
        for i in 0..n {
            let [ui, vi] = to_u(contour[i]);
            let [uj, vj] = to_u(contour[(i + 1) % n]);
            let c = ui * vj - uj * vi;
            s30 += (ui * ui * ui + ui * ui * uj + ui * uj * uj + uj * uj * uj) * c;
        }
        let m30 = s30 / 20.0 * orientation;
        let area = m00.abs();
        let half_trace = 0.5 * (mu[0] + mu[2]);
        let root = (0.25 * (mu[0] - mu[2]).powi(2) + mu[1] * mu[1]).sqrt();
        let (l_max, l_min) = (half_trace + root, (half_trace - root).max(0.0));
        let sigma_u = (l_max / area).sqrt();
        let skew = if sigma_u > 0.0 {
            m30 / (area * sigma_u.powi(3))
        } else {
            0.0
        };
        let (major_axis_rad, skewness) = if skew < 0.0 {
            (theta + std::f64::consts::PI, -skew)
        } else {
            (theta, skew)
        };
        Ok(Self {
            area_px2: area,
            orientation,
            centroid_px: centre,
            mu_px4: mu,
            major_axis_rad,
            skewness,
            elongation: if l_max > 0.0 { l_min / l_max } else { 1.0 },
        })
    }

    /// The object's length scale `sqrt(area)`, px: the normaliser of the relative
    /// coordinates.
    pub fn scale_px(&self) -> f64 {
        self.area_px2.sqrt()
    }

    /// The major axis' direction for a translation from a view whose axis was `previous_rad`:
    /// the skewness decides when it is at least `min_skewness`; otherwise (a shape nearly
    /// symmetric about its minor axis) the direction nearer `previous_rad`.
    pub fn axis_towards(&self, previous_rad: f64, min_skewness: f64) -> f64 {
        if self.skewness >= min_skewness {
            return self.major_axis_rad;
        }
        let flipped = self.major_axis_rad + std::f64::consts::PI;
        if angle_between_rad(self.major_axis_rad, previous_rad)
            <= angle_between_rad(flipped, previous_rad)
        {
            self.major_axis_rad
        } else {
            flipped
        }
    }
}

/// A position on a contour: segment `segment` (from point `segment` to the next) at fraction
/// `t` in [0, 1].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ContourPosition {
    /// Index of the segment's first point.
    pub segment: usize,
    /// Fraction along the segment.
    pub t: f64,
    /// The point, px.
    pub point: Point,
}

/// The point of `contour` nearest to `p` (point-to-segment), with its distance in px.
pub fn nearest_on_contour(contour: &[Point], p: Point) -> Option<(ContourPosition, f64)> {
    let n = contour.len();
    let mut best: Option<(ContourPosition, f64)> = None;
    for i in 0..n {
        let a = contour[i];
        let d = sub(contour[(i + 1) % n], a);
        let len2 = dot(d, d);
        let t = if len2 > 0.0 {
            (dot(sub(p, a), d) / len2).clamp(0.0, 1.0)
        } else {
            0.0
        };
        let q = add_scaled(a, d, t);
        let dist2 = dot(sub(p, q), sub(p, q));
        if best.is_none_or(|(_, b)| dist2 < b) {
            best = Some((
                ContourPosition {
                    segment: i,
                    t,
                    point: q,
                },
                dist2,
            ));
        }
    }
    best.map(|(pos, d2)| (pos, d2.sqrt()))
}

/// The points where the line through `a` and `b` crosses `contour`, as `(s, position)` with
/// the point at `a + s (b - a)`, appended to `out` (cleared first), sorted by `s`.
pub fn line_intersections(
    contour: &[Point],
    a: Point,
    b: Point,
    out: &mut Vec<(f64, ContourPosition)>,
) {
    out.clear();
    let d = sub(b, a);
    if dot(d, d) <= 0.0 {
        return;
    }
    let n = contour.len();
    for i in 0..n {
        let p = contour[i];
        let e = sub(contour[(i + 1) % n], p);
        let denom = cross(d, e);
        if denom.abs() <= 1e-12 * norm(d) * norm(e) {
            continue;
        }
        let ap = sub(p, a);
        // a + s d = p + t e
        let s = cross(ap, e) / denom;
        let t = cross(ap, d) / denom;
        // Half-open in t so that a line through a vertex is counted once.
        if (0.0..1.0).contains(&t) {
            out.push((
                s,
                ContourPosition {
                    segment: i,
                    t,
                    point: add_scaled(p, e, t),
                },
            ));
        }
    }
    out.sort_by(|x, y| x.0.total_cmp(&y.0));
}

/// The point `distance_px` along the contour from `pos` (forwards when positive).
pub fn walk(contour: &[Point], pos: ContourPosition, distance_px: f64) -> Point {
    let n = contour.len();
    let seg_len = |i: usize| distance_px_between(contour, i);
    let (mut i, mut t, mut left) = (pos.segment % n, pos.t, distance_px);
    // At most two laps, so a degenerate contour cannot loop forever.
    for _ in 0..2 * n {
        let len = seg_len(i);
        if left >= 0.0 {
            let room = (1.0 - t) * len;
            if left <= room && len > 0.0 {
                return add_scaled(
                    contour[i],
                    sub(contour[(i + 1) % n], contour[i]),
                    t + left / len,
                );
            }
            left -= room;
            i = (i + 1) % n;
            t = 0.0;
        } else {
            let room = t * len;
            if -left <= room && len > 0.0 {
                return add_scaled(
                    contour[i],
                    sub(contour[(i + 1) % n], contour[i]),
                    t + left / len,
                );
            }
            left += room;
            i = (i + n - 1) % n;
            t = 1.0;
        }
    }
    pos.point
}

fn distance_px_between(contour: &[Point], i: usize) -> f64 {
    let n = contour.len();
    distance_px(contour[i], contour[(i + 1) % n])
}

/// Perimeter of the closed contour, px.
pub fn perimeter_px(contour: &[Point]) -> f64 {
    (0..contour.len())
        .map(|i| distance_px_between(contour, i))
        .sum()
}

/// The inward normal at `pos`, rad: the normal of the chord between the points
/// `half_window_px` before and after it along the contour, towards the interior.
pub fn inward_normal_rad(
    contour: &[Point],
    pos: ContourPosition,
    half_window_px: f64,
    orientation: f64,
) -> f64 {
    let ahead = walk(contour, pos, half_window_px);
    let behind = walk(contour, pos, -half_window_px);
    let [tx, ty] = sub(ahead, behind);
    // Left of the direction of travel is inside for a positive (counter-clockwise in x, y)
    // polygon.
    let [nx, ny] = if orientation > 0.0 {
        [-ty, tx]
    } else {
        [ty, -tx]
    };
    ny.atan2(nx)
}

/// How much the contour turns across `pos`, rad: the angle between the chords to the points
/// `half_window_px` behind and ahead. Near zero on a straight or gently curved stretch, large
/// at a corner.
pub fn turning_rad(contour: &[Point], pos: ContourPosition, half_window_px: f64) -> f64 {
    let ahead = sub(walk(contour, pos, half_window_px), pos.point);
    let behind = sub(pos.point, walk(contour, pos, -half_window_px));
    if norm(ahead) <= 0.0 || norm(behind) <= 0.0 {
        return std::f64::consts::PI;
    }
    angle_between_rad(ahead[1].atan2(ahead[0]), behind[1].atan2(behind[0]))
}

/// `count` positions spaced uniformly by arc length along the contour, starting at its first
/// point, into `out` (cleared first).
pub fn resample_uniform(contour: &[Point], count: usize, out: &mut Vec<ContourPosition>) {
    out.clear();
    let n = contour.len();
    let total = perimeter_px(contour);
    if count == 0 || n < 2 || total <= 0.0 {
        return;
    }
    let step = total / count as f64;
    let (mut i, mut start) = (0usize, 0.0);
    for k in 0..count {
        let target = k as f64 * step;
        while i < n {
            let len = distance_px_between(contour, i);
            if target <= start + len || i == n - 1 {
                let t = if len > 0.0 {
                    ((target - start) / len).clamp(0.0, 1.0)
                } else {
                    0.0
                };
                out.push(ContourPosition {
                    segment: i,
                    t,
                    point: add_scaled(contour[i], sub(contour[(i + 1) % n], contour[i]), t),
                });
                break;
            }
            start += len;
            i += 1;
        }
    }
}

/// Even-odd point-in-polygon test.
pub fn inside(contour: &[Point], p: Point) -> bool {
    let n = contour.len();
    let mut c = false;
    for i in 0..n {
        let a = contour[i];
        let b = contour[(i + 1) % n];
        if (a[1] > p[1]) != (b[1] > p[1]) {
            let x = a[0] + (p[1] - a[1]) * (b[0] - a[0]) / (b[1] - a[1]);
            if p[0] < x {
                c = !c;
            }
        }
    }
    c
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]

    use super::*;

    fn square(side: f64) -> Vec<Point> {
        vec![[0.0, 0.0], [side, 0.0], [side, side], [0.0, side]]
    }

    #[test]
    fn moments_of_a_rectangle_are_exact_in_both_orientations() {
        let mut r = vec![[10.0, 20.0], [50.0, 20.0], [50.0, 30.0], [10.0, 30.0]];
        for _ in 0..2 {
            let m = ContourMoments::of(&r).unwrap();
            assert!((m.area_px2 - 400.0).abs() < 1e-9);
            assert!(
                (m.centroid_px[0] - 30.0).abs() < 1e-9 && (m.centroid_px[1] - 25.0).abs() < 1e-9
            );
            assert!((m.mu_px4[0] - 40.0f64.powi(3) * 10.0 / 12.0).abs() < 1e-6);
            assert!((m.mu_px4[2] - 10.0f64.powi(3) * 40.0 / 12.0).abs() < 1e-6);
            assert!(m.mu_px4[1].abs() < 1e-6);
            assert!(m.skewness.abs() < 1e-9, "symmetric: {}", m.skewness);
            assert!((m.elongation - 100.0 / 1600.0).abs() < 1e-9);
            r.reverse();
        }
    }

    #[test]
    fn the_axis_sign_follows_the_heavy_end_of_an_l() {
        // An L lying along x, its heavy end (the vertical arm) at small x.
        let l = [
            [0.0, 0.0],
            [80.0, 0.0],
            [80.0, 20.0],
            [20.0, 20.0],
            [20.0, 60.0],
            [0.0, 60.0],
        ];
        let m = ContourMoments::of(&l).unwrap();
        assert!(m.skewness > 0.1, "{}", m.skewness);
        // Rotating the shape by any angle rotates the signed axis by the same angle.
        for deg in [0.0f64, 37.0, 120.0, 200.0, 300.0] {
            let (s, c) = deg.to_radians().sin_cos();
            let rot: Vec<Point> = l
                .iter()
                .map(|[x, y]| [c * x - s * y + 300.0, s * x + c * y + 200.0])
                .collect();
            let r = ContourMoments::of(&rot).unwrap();
            let turned = angle_between_rad(r.major_axis_rad, m.major_axis_rad + deg.to_radians());
            assert!(turned < 1e-9, "{deg}: {turned}");
        }
    }

    #[test]
    fn nearest_point_intersections_and_walking() {
        let s = square(10.0);
        let (pos, d) = nearest_on_contour(&s, [5.0, -3.0]).unwrap();
        assert_eq!(pos.segment, 0);
        assert!((d - 3.0).abs() < 1e-12 && (pos.point[0] - 5.0).abs() < 1e-12);
        let mut hits = Vec::new();
        line_intersections(&s, [-5.0, 5.0], [0.0, 5.0], &mut hits);
        assert_eq!(hits.len(), 2);
        assert!((hits[0].1.point[0]).abs() < 1e-12 && (hits[1].1.point[0] - 10.0).abs() < 1e-12);
        // Through a vertex: counted once per crossing.
        line_intersections(&s, [-1.0, -1.0], [0.0, 0.0], &mut hits);
        assert_eq!(hits.len(), 2, "{hits:?}");
        let there = walk(&s, pos, 7.0);
        assert!((there[0] - 10.0).abs() < 1e-12 && (there[1] - 2.0).abs() < 1e-12);
        let back = walk(&s, pos, -7.0);
        assert!((back[0]).abs() < 1e-12 && (back[1] - 2.0).abs() < 1e-12);
        assert!((perimeter_px(&s) - 40.0).abs() < 1e-12);
    }

    #[test]
    fn normals_point_inside_and_corners_turn() {
        for s in [square(10.0), square(10.0).into_iter().rev().collect()] {
            let m = ContourMoments::of(&s).unwrap();
            let (pos, _) = nearest_on_contour(&s, [5.0, 0.0]).unwrap();
            let theta = inward_normal_rad(&s, pos, 2.0, m.orientation);
            assert!(
                angle_between_rad(theta, std::f64::consts::FRAC_PI_2) < 1e-9,
                "{theta}"
            );
            assert!(turning_rad(&s, pos, 2.0) < 1e-9);
            let (corner, _) = nearest_on_contour(&s, [10.0, 0.0]).unwrap();
            assert!((turning_rad(&s, corner, 2.0) - std::f64::consts::FRAC_PI_2).abs() < 1e-9);
        }
    }

    #[test]
    fn uniform_resampling_and_inside() {
        let s = square(10.0);
        let mut out = Vec::new();
        resample_uniform(&s, 8, &mut out);
        assert_eq!(out.len(), 8);
        assert!((out[1].point[0] - 5.0).abs() < 1e-12 && (out[3].point[1] - 5.0).abs() < 1e-12);
        assert!(inside(&s, [5.0, 5.0]) && !inside(&s, [15.0, 5.0]));
    }

    #[test]
    fn bad_contours_are_errors() {
        assert!(ContourMoments::of(&[[0.0, 0.0], [1.0, 1.0]]).is_err());
        assert!(ContourMoments::of(&[[0.0, 0.0], [1.0, 1.0], [2.0, 2.0]]).is_err());
        assert!(ContourMoments::of(&[[0.0, 0.0], [f64::NAN, 1.0], [2.0, 0.0]]).is_err());
    }
}
