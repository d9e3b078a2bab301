//! The discretised object boundary `B_d = {p_i}` with the inward normal directions `theta_i`
//! (thesis sec. 1.2.1), built from explicit samples, a parametric curve, a polygon or a closed
//! contour (pixel or object-plane coordinates).

use std::f64::consts::PI;

use dexpipe_world::geometry::Homography;

use crate::closure::Contact;
use crate::PlannerError;

/// The largest number of samples a boundary may have.
pub const MAX_BOUNDARY_POINTS: usize = 4096;

/// A closed, discretised object boundary: points in order along the curve and the direction of
/// the inward normal at each, plus the object's centre (area centroid of the sample polygon) and
/// radius (largest distance of a sample from the centre), used to scale torques.
#[derive(Debug, Clone, PartialEq)]
pub struct Boundary {
    points_m: Vec<[f64; 2]>,
    normals_rad: Vec<f64>,
    centre_m: [f64; 2],
    radius_m: f64,
}

impl Boundary {
    /// A boundary from explicit samples and inward normal directions (rad). At least three
    /// samples, all finite, not all at one point.
    pub fn new(points_m: Vec<[f64; 2]>, normals_rad: Vec<f64>) -> Result<Self, PlannerError> {
        if points_m.len() != normals_rad.len() {
            return Err(PlannerError::InvalidBoundary(format!(
                "{} points but {} normals",
                points_m.len(),
                normals_rad.len()
            )));
        }
        check_count(points_m.len())?;
        if let Some(i) = points_m
            .iter()
            .position(|p| !(p[0].is_finite() && p[1].is_finite()))
        {
            return Err(PlannerError::InvalidBoundary(format!(
                "point {i} is not finite"
            )));
        }
        if let Some(i) = normals_rad.iter().position(|t| !t.is_finite()) {
            return Err(PlannerError::InvalidBoundary(format!(
                "normal {i} is not finite"
            )));
        }
        let (area, centroid) = signed_area_and_centroid(&points_m);
        let centre_m = if area.abs() > 0.0 && centroid.iter().all(|v| v.is_finite()) {
            centroid
        } else {
            mean(&points_m)
        };
        let radius_m = points_m
            .iter()
            .map(|p| (p[0] - centre_m[0]).hypot(p[1] - centre_m[1]))
            .fold(0.0, f64::max);
        if radius_m.is_nan() || radius_m <= 0.0 {
            return Err(PlannerError::InvalidBoundary(
                "all points coincide".to_string(),
            ));
        }
        let normals_rad = normals_rad.into_iter().map(wrap_angle).collect();
        Ok(Self {
            points_m,
            normals_rad,
            centre_m,
            radius_m,
        })
    }

    /// The ellipse `x = a cos t, y = b sin t` sampled at `t_i = 2 pi i / n` (counter-clockwise),
    /// with exact inward normals. Thesis Example 1 is `ellipse(1.0, 3.0, 40)`; its 1-based index
    /// `i` is index `i - 1` here.
    pub fn ellipse(semi_x_m: f64, semi_y_m: f64, n: usize) -> Result<Self, PlannerError> {
        if !(semi_x_m.is_finite() && semi_y_m.is_finite() && semi_x_m > 0.0 && semi_y_m > 0.0) {
            return Err(PlannerError::InvalidBoundary(
                "ellipse semi-axes must be positive and finite".to_string(),
            ));
        }
        check_count(n)?;
        let mut points = Vec::with_capacity(n);
        let mut normals = Vec::with_capacity(n);
        for i in 0..n {
            let t = 2.0 * PI * i as f64 / n as f64;
            let (s, c) = t.sin_cos();
            points.push([semi_x_m * c, semi_y_m * s]);
            // Outward normal of a counter-clockwise curve is (y', -x') = (b cos t, a sin t).
            normals.push((-semi_x_m * s).atan2(-semi_y_m * c));
        }
        Self::new(points, normals)
    }

    /// A closed parametric curve `curve(t)`, `t` in `[0, 2 pi)`, sampled at `t_i = 2 pi i / n`;
    /// normals from the tangent by a central difference, oriented inward whichever way the curve
    /// turns.
    pub fn from_parametric(
        n: usize,
        curve: impl Fn(f64) -> [f64; 2],
    ) -> Result<Self, PlannerError> {
        check_count(n)?;
        let h = 1e-6;
        let points: Vec<[f64; 2]> = (0..n)
            .map(|i| curve(2.0 * PI * i as f64 / n as f64))
            .collect();
        let tangents: Vec<[f64; 2]> = (0..n)
            .map(|i| {
                let t = 2.0 * PI * i as f64 / n as f64;
                let (a, b) = (curve(t + h), curve(t - h));
                [a[0] - b[0], a[1] - b[1]]
            })
            .collect();
        Self::from_points_and_tangents(points, &tangents)
    }

    /// A polygon (vertices in order, either orientation, not repeated at the end) resampled to
    /// `n` points equally spaced in arc length, the first half a spacing after vertex 0; each
    /// sample takes the inward normal of its edge (the bisector if it falls on a vertex).
    pub fn from_polygon(vertices_m: &[[f64; 2]], n: usize) -> Result<Self, PlannerError> {
        check_count(n)?;
        let verts = clean_closed_polyline(vertices_m)?;
        let (area, _) = signed_area_and_centroid(&verts);
        let inward_sign = if area > 0.0 { 1.0 } else { -1.0 };
        let m = verts.len();
        let mut cumulative = Vec::with_capacity(m + 1);
        cumulative.push(0.0);
        for e in 0..m {
            let (a, b) = (verts[e], verts[(e + 1) % m]);
            let last = cumulative[e];
            cumulative.push(last + (b[0] - a[0]).hypot(b[1] - a[1]));
        }
        let perimeter = cumulative[m];
        let edge_normal = |e: usize| -> [f64; 2] {
            let (a, b) = (verts[e % m], verts[(e + 1) % m]);
            let t = [b[0] - a[0], b[1] - a[1]];
            let l = t[0].hypot(t[1]);
            [-inward_sign * t[1] / l, inward_sign * t[0] / l]
        };
        let mut points = Vec::with_capacity(n);
        let mut normals = Vec::with_capacity(n);
        let mut e = 0;
        for i in 0..n {
            let s = (i as f64 + 0.5) * perimeter / n as f64;
            while e + 1 < m && cumulative[e + 1] < s {
                e += 1;
            }
            let (a, b) = (verts[e], verts[(e + 1) % m]);
            let len = cumulative[e + 1] - cumulative[e];
            let u = ((s - cumulative[e]) / len).clamp(0.0, 1.0);
            points.push([a[0] + u * (b[0] - a[0]), a[1] + u * (b[1] - a[1])]);
            let tol = 1e-9 * perimeter;
            let mut nrm = edge_normal(e);
            if s - cumulative[e] < tol {
                let prev = edge_normal(e + m - 1);
                nrm = [nrm[0] + prev[0], nrm[1] + prev[1]];
            } else if cumulative[e + 1] - s < tol {
                let next = edge_normal(e + 1);
                nrm = [nrm[0] + next[0], nrm[1] + next[1]];
            }
            normals.push(nrm[1].atan2(nrm[0]));
        }
        Self::new(points, normals)
    }

    /// A closed contour (e.g. the pixel chain of a border follower, or the same mapped to the
    /// object plane with [`plane_from_image`]) resampled to `n` points equally spaced in arc
    /// length, the first at the contour's first point. The inward normal at each sample comes
    /// from a smoothed tangent: the average of the chords `P(s + h m / 4) - P(s - h m / 4)`,
    /// `m = 1..4`, over the window half-width `h = window_m`, by default one sample spacing
    /// (perimeter / n), which removes the pixel staircase.
    pub fn from_contour(
        contour: &[[f64; 2]],
        n: usize,
        window_m: Option<f64>,
    ) -> Result<Self, PlannerError> {
        check_count(n)?;
        let pts = clean_closed_polyline(contour)?;
        let m = pts.len();
        let mut cumulative = Vec::with_capacity(m + 1);
        cumulative.push(0.0);
        for e in 0..m {
            let (a, b) = (pts[e], pts[(e + 1) % m]);
            let last = cumulative[e];
            cumulative.push(last + (b[0] - a[0]).hypot(b[1] - a[1]));
        }
        let perimeter = cumulative[m];
        let h = match window_m {
            None => perimeter / n as f64,
            Some(w) if w.is_finite() && w > 0.0 => w.min(perimeter / 2.0),
            Some(w) => {
                return Err(PlannerError::InvalidBoundary(format!(
                    "smoothing window {w} must be positive and finite"
                )))
            }
        };
        let at = |s: f64| -> [f64; 2] {
            let s = s.rem_euclid(perimeter);
            // The edge e with cumulative[e] <= s < cumulative[e + 1].
            let e = match cumulative.binary_search_by(|c| c.total_cmp(&s)) {
                Ok(i) => i.min(m - 1),
                Err(i) => i.saturating_sub(1).min(m - 1),
            };
            let (a, b) = (pts[e], pts[(e + 1) % m]);
            let len = cumulative[e + 1] - cumulative[e];
            let u = if len > 0.0 {
                ((s - cumulative[e]) / len).clamp(0.0, 1.0)
            } else {
                0.0
            };
            [a[0] + u * (b[0] - a[0]), a[1] + u * (b[1] - a[1])]
        };
        let mut points = Vec::with_capacity(n);
        let mut tangents = Vec::with_capacity(n);
        for i in 0..n {
            let s = i as f64 * perimeter / n as f64;
            points.push(at(s));
            let mut t = [0.0, 0.0];
            for k in 1..=4 {
                let d = h * k as f64 / 4.0;
                let (a, b) = (at(s + d), at(s - d));
                t[0] += a[0] - b[0];
                t[1] += a[1] - b[1];
            }
            tangents.push(t);
        }
        Self::from_points_and_tangents(points, &tangents)
    }

    fn from_points_and_tangents(
        points: Vec<[f64; 2]>,
        tangents: &[[f64; 2]],
    ) -> Result<Self, PlannerError> {
        let (area, _) = signed_area_and_centroid(&points);
        if area.is_nan() || area == 0.0 {
            return Err(PlannerError::InvalidBoundary(
                "the curve encloses no area".to_string(),
            ));
        }
        // Inward is to the left of a counter-clockwise curve, to the right otherwise.
        let sign = area.signum();
        let mut normals = Vec::with_capacity(tangents.len());
        for (i, t) in tangents.iter().enumerate() {
            if !t[0].is_finite() || !t[1].is_finite() || t[0] == 0.0 && t[1] == 0.0 {
                return Err(PlannerError::InvalidBoundary(format!(
                    "no tangent at sample {i}"
                )));
            }
            normals.push((sign * t[0]).atan2(-sign * t[1]));
        }
        Self::new(points, normals)
    }

    /// The number of samples `N`.
    pub fn len(&self) -> usize {
        self.points_m.len()
    }

    /// Always false: a boundary has at least three samples.
    pub fn is_empty(&self) -> bool {
        self.points_m.is_empty()
    }

    /// The samples `p_i`, object frame, m.
    pub fn points_m(&self) -> &[[f64; 2]] {
        &self.points_m
    }

    /// The inward normal directions `theta_i`, rad, in `(-pi, pi]`.
    pub fn normals_rad(&self) -> &[f64] {
        &self.normals_rad
    }

    /// The contact at sample `index`, if it exists.
    pub fn contact(&self, index: usize) -> Option<Contact> {
        Some(Contact {
            position_m: *self.points_m.get(index)?,
            normal_rad: *self.normals_rad.get(index)?,
        })
    }

    /// The object's centre (area centroid of the sample polygon), m.
    pub fn centre_m(&self) -> [f64; 2] {
        self.centre_m
    }

    /// The object's radius: the largest distance of a sample from the centre, m.
    pub fn radius_m(&self) -> f64 {
        self.radius_m
    }
}

/// Maps image points (pixels) to the object plane through the inverse of the homography
/// `image_from_plane` (`x_image ~ H x_plane`). An error when the homography has no inverse or
/// a point maps to infinity.
pub fn plane_from_image(
    image_from_plane: &Homography,
    pixels: &[[f64; 2]],
) -> Result<Vec<[f64; 2]>, PlannerError> {
    let plane_from_image = image_from_plane.inverse()?;
    Ok(pixels
        .iter()
        .map(|&p| plane_from_image.apply(p))
        .collect::<Result<_, _>>()?)
}

fn check_count(n: usize) -> Result<(), PlannerError> {
    if !(3..=MAX_BOUNDARY_POINTS).contains(&n) {
        return Err(PlannerError::InvalidBoundary(format!(
            "{n} samples; expected 3 to {MAX_BOUNDARY_POINTS}"
        )));
    }
    Ok(())
}

/// Finite points with consecutive duplicates (and a repeated first point at the end) removed;
/// at least three left, enclosing some area.
fn clean_closed_polyline(points: &[[f64; 2]]) -> Result<Vec<[f64; 2]>, PlannerError> {
    if let Some(i) = points
        .iter()
        .position(|p| !(p[0].is_finite() && p[1].is_finite()))
    {
        return Err(PlannerError::InvalidBoundary(format!(
            "point {i} is not finite"
        )));
    }
    let mut out: Vec<[f64; 2]> = Vec::with_capacity(points.len());
    for p in points {
        if out.last() != Some(p) {
            out.push(*p);
        }
    }
    while out.len() > 1 && out.first() == out.last() {
        out.pop();
    }
    if out.len() < 3 {
        return Err(PlannerError::InvalidBoundary(format!(
            "{} distinct points; a closed curve needs at least 3",
            out.len()
        )));
    }
    let (area, _) = signed_area_and_centroid(&out);
    if area.is_nan() || area == 0.0 {
        return Err(PlannerError::InvalidBoundary(
            "the curve encloses no area".to_string(),
        ));
    }
    Ok(out)
}

/// Shoelace signed area (positive counter-clockwise) and area centroid of a closed polygon.
/// The closed contour `points` (in the object frame) made counter-clockwise and started where
/// it crosses the frame's `+x` axis (`y = 0`, `x > 0`; the crossing farthest out when there
/// are several), the crossing point itself first. Resampled by [`Boundary::from_contour`], the
/// samples then name the same boundary points on every view of the object, whatever pixel the
/// border follower started at: sample 0 on the `+x` axis, indices counter-clockwise (as
/// [`Boundary::ellipse`]'s). A contour that never crosses the axis is only reoriented.
pub fn canonical_contour(points: &[[f64; 2]]) -> Vec<[f64; 2]> {
    let mut pts = points.to_vec();
    if signed_area_and_centroid(&pts).0 < 0.0 {
        pts.reverse();
    }
    let m = pts.len();
    let mut start: Option<(f64, usize)> = None;
    for i in 0..m {
        let (a, b) = (pts[i], pts[(i + 1) % m]);
        // Counter-clockwise, the curve crosses the +x axis upward.
        if a[1] <= 0.0 && b[1] > 0.0 {
            let x = a[0] + (b[0] - a[0]) * (-a[1] / (b[1] - a[1]));
            if x > 0.0 && start.is_none_or(|(best, _)| x > best) {
                start = Some((x, i));
            }
        }
    }
    let Some((x, i)) = start else {
        return pts;
    };
    let mut out = Vec::with_capacity(m + 1);
    out.push([x, 0.0]);
    out.extend_from_slice(&pts[i + 1..]);
    out.extend_from_slice(&pts[..=i]);
    out
}

fn signed_area_and_centroid(points: &[[f64; 2]]) -> (f64, [f64; 2]) {
    let n = points.len();
    if n == 0 {
        return (0.0, [0.0, 0.0]);
    }
    // About the first point, for precision far from the origin.
    let o = points[0];
    let (mut a2, mut cx, mut cy) = (0.0, 0.0, 0.0);
    for i in 0..n {
        let p = [points[i][0] - o[0], points[i][1] - o[1]];
        let q = [points[(i + 1) % n][0] - o[0], points[(i + 1) % n][1] - o[1]];
        let w = p[0] * q[1] - q[0] * p[1];
        a2 += w;
        cx += (p[0] + q[0]) * w;
        cy += (p[1] + q[1]) * w;
    }
    let area = a2 / 2.0;
    (area, [o[0] + cx / (3.0 * a2), o[1] + cy / (3.0 * a2)])
}

fn mean(points: &[[f64; 2]]) -> [f64; 2] {
    let n = points.len().max(1) as f64;
    points
        .iter()
        .fold([0.0, 0.0], |acc, p| [acc[0] + p[0] / n, acc[1] + p[1] / n])
}

fn wrap_angle(a: f64) -> f64 {
    let w = a.rem_euclid(2.0 * PI);
    if w > PI {
        w - 2.0 * PI
    } else {
        w
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_canonical_contour_samples_the_same_points_whatever_its_start_and_direction() {
        // The thesis ellipse as a fine polygon, started at an arbitrary vertex, clockwise.
        let n = 360;
        let ring: Vec<[f64; 2]> = (0..n)
            .map(|i| {
                let t = 2.0 * PI * (i as f64 + 0.3) / n as f64;
                [0.02 * t.cos(), 0.06 * t.sin()]
            })
            .collect();
        let reference = Boundary::from_contour(&canonical_contour(&ring), 40, None).unwrap();
        let mut shifted: Vec<[f64; 2]> = ring[137..].iter().chain(&ring[..137]).copied().collect();
        shifted.reverse();
        let other = Boundary::from_contour(&canonical_contour(&shifted), 40, None).unwrap();
        for (a, b) in reference.points_m().iter().zip(other.points_m()) {
            assert!(
                (a[0] - b[0]).abs() < 1e-9 && (a[1] - b[1]).abs() < 1e-9,
                "{a:?} {b:?}"
            );
        }
        // Sample 0 on the +x axis, sample N/4 near the top: counter-clockwise.
        assert!((reference.points_m()[0][1]).abs() < 1e-12 && reference.points_m()[0][0] > 0.0);
        assert!(reference.points_m()[10][1] > 0.05);
        // Without the canonical start the samples depend on where the contour started.
        let raw = Boundary::from_contour(&shifted, 40, None).unwrap();
        assert!((raw.points_m()[0][0] - reference.points_m()[0][0]).abs() > 1e-3);
    }

    fn angle_diff(a: f64, b: f64) -> f64 {
        wrap_angle(a - b).abs()
    }

    #[test]
    fn ellipse_matches_example_1_points_and_has_inward_normals() {
        let b = Boundary::ellipse(1.0, 3.0, 40).expect("ellipse");
        // Thesis: (p_i)_1 = [0.891 1.3621] is index 4 (1-based), (p_k)_1 = [-0.9877 0.4682].
        let p4 = b.points_m()[3];
        assert!((p4[0] - 0.891).abs() < 1e-3 && (p4[1] - 1.362).abs() < 1e-3);
        let p20 = b.points_m()[19];
        assert!((p20[0] + 0.9877).abs() < 1e-4 && (p20[1] - 0.469).abs() < 2e-3);
        for (p, t) in b.points_m().iter().zip(b.normals_rad()) {
            // Inward: points towards the centre side; normal to the ellipse gradient.
            let n = [t.cos(), t.sin()];
            assert!(n[0] * p[0] + n[1] * p[1] < 0.0);
            let grad = [2.0 * p[0], 2.0 * p[1] / 9.0];
            let cross = grad[0] * n[1] - grad[1] * n[0];
            assert!(cross.abs() < 1e-12 * (grad[0].hypot(grad[1])));
        }
        assert!(b.centre_m()[0].abs() < 1e-12 && b.centre_m()[1].abs() < 1e-12);
        assert!((b.radius_m() - 3.0).abs() < 1e-12);
    }

    #[test]
    fn parametric_and_contour_normals_match_the_exact_ellipse() {
        let exact = Boundary::ellipse(1.0, 3.0, 40).expect("ellipse");
        let param = Boundary::from_parametric(40, |t| [t.cos(), 3.0 * t.sin()]).expect("param");
        for (a, b) in exact.normals_rad().iter().zip(param.normals_rad()) {
            assert!(angle_diff(*a, *b) < 1e-8);
        }
        // Clockwise parametrisation: still inward.
        let cw = Boundary::from_parametric(40, |t| [t.cos(), -3.0 * t.sin()]).expect("cw");
        for (p, t) in cw.points_m().iter().zip(cw.normals_rad()) {
            assert!(t.cos() * p[0] + t.sin() * p[1] < 0.0);
        }
        // A pixel-staircase circle of radius 100 px (y down, like an image), resampled to 60.
        let mut chain = Vec::new();
        let r = 100.0f64;
        for i in 0..2000 {
            let a = 2.0 * PI * i as f64 / 2000.0;
            let p = [(r * a.cos()).round() + 300.0, (r * a.sin()).round() + 200.0];
            if chain.last() != Some(&p) {
                chain.push(p);
            }
        }
        let b = Boundary::from_contour(&chain, 60, None).expect("contour");
        assert_eq!(b.len(), 60);
        for (p, t) in b.points_m().iter().zip(b.normals_rad()) {
            let radial_in = (200.0 - p[1]).atan2(300.0 - p[0]);
            assert!(angle_diff(*t, radial_in) < 0.05, "{p:?} {t} {radial_in}");
        }
    }

    #[test]
    fn polygon_samples_lie_on_edges_with_edge_normals() {
        // Clockwise unit square.
        let square = [[0.0, 0.0], [0.0, 1.0], [1.0, 1.0], [1.0, 0.0]];
        let b = Boundary::from_polygon(&square, 8).expect("square");
        assert_eq!(b.len(), 8);
        for (p, t) in b.points_m().iter().zip(b.normals_rad()) {
            let n = [t.cos(), t.sin()];
            // Inward: a small step along the normal stays inside the square.
            let q = [p[0] + 0.01 * n[0], p[1] + 0.01 * n[1]];
            assert!(
                q[0] > 0.0 && q[0] < 1.0 && q[1] > 0.0 && q[1] < 1.0,
                "{p:?} {n:?}"
            );
            // Axis aligned.
            assert!((n[0].abs() - 1.0).abs() < 1e-12 || (n[1].abs() - 1.0).abs() < 1e-12);
        }
        // A sample on a vertex takes the bisector.
        let tri = [[0.0, 0.0], [3.0, 0.0], [0.0, 4.0]];
        let b = Boundary::from_polygon(&tri, 12).expect("triangle");
        assert!(b
            .points_m()
            .iter()
            .all(|p| p[0] >= -1e-12 && p[1] >= -1e-12));
    }

    #[test]
    fn bad_inputs_are_errors() {
        assert!(Boundary::new(vec![[0.0, 0.0]; 3], vec![0.0; 3]).is_err());
        assert!(Boundary::new(vec![[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]], vec![0.0; 2]).is_err());
        assert!(
            Boundary::new(vec![[0.0, f64::NAN], [1.0, 0.0], [0.0, 1.0]], vec![0.0; 3]).is_err()
        );
        assert!(Boundary::from_polygon(&[[0.0, 0.0], [1.0, 1.0], [2.0, 2.0]], 10).is_err());
        assert!(Boundary::from_polygon(&[[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]], 2).is_err());
        assert!(Boundary::from_contour(&[[0.0, 0.0], [1.0, 0.0]], 10, None).is_err());
        assert!(Boundary::ellipse(-1.0, 1.0, 10).is_err());
    }

    #[test]
    fn homography_maps_image_to_plane() {
        // image = [[500, 0, 320], [0, 500, 240], [0, 0, 1]] * plane (1 m -> 500 px).
        let h = Homography::from_rows([[500.0, 0.0, 320.0], [0.0, 500.0, 240.0], [0.0, 0.0, 1.0]]);
        let q = plane_from_image(&h, &[[320.0, 240.0], [820.0, 740.0]]).expect("map");
        assert!(q[0][0].abs() < 1e-12 && q[0][1].abs() < 1e-12);
        assert!((q[1][0] - 1.0).abs() < 1e-12 && (q[1][1] - 1.0).abs() < 1e-12);
        // A projective one round-trips.
        let h = [[2.0, 0.1, 5.0], [-0.2, 1.5, 3.0], [0.001, 0.002, 1.0]];
        let plane = [0.3, -0.7];
        let x = [
            h[0][0] * plane[0] + h[0][1] * plane[1] + h[0][2],
            h[1][0] * plane[0] + h[1][1] * plane[1] + h[1][2],
            h[2][0] * plane[0] + h[2][1] * plane[1] + h[2][2],
        ];
        let q = plane_from_image(&Homography::from_rows(h), &[[x[0] / x[2], x[1] / x[2]]])
            .expect("map");
        assert!((q[0][0] - 0.3).abs() < 1e-12 && (q[0][1] + 0.7).abs() < 1e-12);
        let singular = Homography::from_rows([[1.0, 2.0, 3.0], [2.0, 4.0, 6.0], [0.0, 0.0, 1.0]]);
        assert!(plane_from_image(&singular, &[]).is_err());
    }
}
