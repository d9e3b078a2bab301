//! Homography from point correspondences (step 7 of the pipeline in the
//! module doc; thesis section 3.4.3, "Computation of the Homography", eq.
//! 3.2): exact four-point solve with `h33 = 1`, normalised DLT beyond four,
//! both in Hartley-normalised coordinates, with degenerate configurations
//! rejected. The solve is nalgebra linear algebra; what leaves this file is
//! the vocabulary's [`Homography`], which also maps the points.

use dexpipe_world::geometry::Homography;
use nalgebra::{Matrix3, SMatrix, SVector};

use super::{HomographyError, Point, MAX_PEAKS, MIN_PEAKS};

/// Collinearity tolerance for correspondences: a triangle of three of four
/// points (or, for more than four points, the whole point set) whose height is
/// below this fraction of its longest side (spread) counts as collinear.
pub const COLLINEARITY_TOLERANCE: f64 = 1e-2;

/// Iteration cap of the SVD, so non-convergence is an error, not a hang.
const SVD_MAX_ITERATIONS: usize = 1000;
/// Relative threshold below which a singular value counts as zero.
const RANK_TOLERANCE: f64 = 1e-10;

/// The vocabulary's homography of a matrix of the solve (same entries, row-major).
pub(super) fn homography_of(m: &Matrix3<f64>) -> Homography {
    Homography::from_rows(std::array::from_fn(|r| std::array::from_fn(|c| m[(r, c)])))
}

/// Similarity `T` moving a point set's centroid to the origin and its mean
/// distance from it to sqrt 2 (Hartley normalisation).
#[derive(Debug, Clone, Copy)]
struct Normaliser {
    cx: f64,
    cy: f64,
    scale: f64,
}

impl Normaliser {
    fn new(points: &[Point]) -> Result<Self, HomographyError> {
        let n = points.len() as f64;
        let (sx, sy) = points
            .iter()
            .fold((0.0, 0.0), |(sx, sy), p| (sx + p[0], sy + p[1]));
        let (cx, cy) = (sx / n, sy / n);
        let mean_px = points
            .iter()
            .map(|p| (p[0] - cx).hypot(p[1] - cy))
            .sum::<f64>()
            / n;
        let magnitude = cx.abs().max(cy.abs()).max(1.0);
        if !(mean_px.is_finite() && mean_px > 1e-9 * magnitude) {
            return Err(HomographyError::DegenerateConfiguration("points coincide"));
        }
        Ok(Self {
            cx,
            cy,
            scale: std::f64::consts::SQRT_2 / mean_px,
        })
    }

    fn apply(&self, p: Point) -> Point {
        [(p[0] - self.cx) * self.scale, (p[1] - self.cy) * self.scale]
    }

    fn matrix(&self) -> Matrix3<f64> {
        let s = self.scale;
        Matrix3::new(s, 0.0, -s * self.cx, 0.0, s, -s * self.cy, 0.0, 0.0, 1.0)
    }

    fn inverse_matrix(&self) -> Matrix3<f64> {
        let r = 1.0 / self.scale;
        Matrix3::new(r, 0.0, self.cx, 0.0, r, self.cy, 0.0, 0.0, 1.0)
    }
}

/// Whether any three of `points` are (nearly) collinear or coincident.
pub(super) fn has_collinear_triple(points: &[Point]) -> bool {
    let n = points.len();
    for a in 0..n {
        for b in a + 1..n {
            for c in b + 1..n {
                let (Some(p), Some(q), Some(r)) = (points.get(a), points.get(b), points.get(c))
                else {
                    return true;
                };
                let u = [q[0] - p[0], q[1] - p[1]];
                let v = [r[0] - p[0], r[1] - p[1]];
                let w = [r[0] - q[0], r[1] - q[1]];
                let longest_sq = (u[0] * u[0] + u[1] * u[1])
                    .max(v[0] * v[0] + v[1] * v[1])
                    .max(w[0] * w[0] + w[1] * w[1]);
                let twice_area = (u[0] * v[1] - u[1] * v[0]).abs();
                // twice_area / longest = height; compare height / longest.
                let limit = COLLINEARITY_TOLERANCE * longest_sq;
                if twice_area.is_nan() || limit.is_nan() || twice_area <= limit {
                    return true;
                }
            }
        }
    }
    false
}

/// Whether the whole (normalised) point set lies near a single line: the
/// smaller principal spread is below the tolerance times the larger.
fn is_nearly_collinear_set(points: &[Point]) -> bool {
    let (mut sxx, mut sxy, mut syy) = (0.0, 0.0, 0.0);
    for p in points {
        sxx += p[0] * p[0];
        sxy += p[0] * p[1];
        syy += p[1] * p[1];
    }
    let trace = sxx + syy;
    let det = sxx * syy - sxy * sxy;
    let disc = (0.25 * (sxx - syy).powi(2) + sxy * sxy).sqrt();
    let largest = 0.5 * trace + disc;
    let smallest = (det / largest.max(f64::MIN_POSITIVE)).max(0.0);
    let (minor, limit) = (smallest.sqrt(), COLLINEARITY_TOLERANCE * largest.sqrt());
    minor.is_nan() || limit.is_nan() || minor <= limit
}

/// Homography `H` with `points2 ~ H * points1` from 4 to [`MAX_PEAKS`]
/// correspondences (pixels).
///
/// Four points: exact solve of the 8x8 system with `h33 = 1` (eq. 3.2) in
/// Hartley-normalised coordinates; rejected when three of the four points of
/// either set are collinear within [`COLLINEARITY_TOLERANCE`]. More points:
/// normalised DLT, the right singular vector of the smallest singular value of
/// the `2n x 9` system; rejected when either set is nearly collinear or the
/// null space is not one-dimensional. The result is scaled so that `h33 = 1`
/// (unit Frobenius norm if `h33` is about 0) and rejected when singular, not
/// finite, or when the correspondences lie on both sides of its vanishing
/// line.
pub fn homography_from_correspondences(
    points1: &[Point],
    points2: &[Point],
) -> Result<Homography, HomographyError> {
    if points1.len() != points2.len() {
        return Err(HomographyError::LengthMismatch {
            len1: points1.len(),
            len2: points2.len(),
        });
    }
    let count = points1.len();
    if !(MIN_PEAKS..=MAX_PEAKS).contains(&count) {
        return Err(HomographyError::CorrespondenceCount { count });
    }
    for (input, set) in [(1u8, points1), (2u8, points2)] {
        if let Some(index) = set
            .iter()
            .position(|p| !(p[0].is_finite() && p[1].is_finite()))
        {
            return Err(HomographyError::NonFinitePoint { input, index });
        }
    }
    let t1 = Normaliser::new(points1)?;
    let t2 = Normaliser::new(points2)?;
    let mut n1 = [[0.0; 2]; MAX_PEAKS];
    let mut n2 = [[0.0; 2]; MAX_PEAKS];
    for ((d1, d2), (p1, p2)) in n1
        .iter_mut()
        .zip(n2.iter_mut())
        .zip(points1.iter().zip(points2))
    {
        *d1 = t1.apply(*p1);
        *d2 = t2.apply(*p2);
    }
    let n1 = n1.get(..count).unwrap_or(&[]);
    let n2 = n2.get(..count).unwrap_or(&[]);

    let normalised = if count == 4 {
        if has_collinear_triple(n1) || has_collinear_triple(n2) {
            return Err(HomographyError::DegenerateConfiguration(
                "three of four points are collinear",
            ));
        }
        solve_four(n1, n2)?
    } else {
        if is_nearly_collinear_set(n1) || is_nearly_collinear_set(n2) {
            return Err(HomographyError::DegenerateConfiguration(
                "points are nearly collinear",
            ));
        }
        solve_dlt(n1, n2)?
    };

    let h = t2.inverse_matrix() * normalised * t1.matrix();
    let norm = h.norm();
    if !(norm.is_finite() && norm > 0.0) {
        return Err(HomographyError::Numerical("homography not finite"));
    }
    let h = if h.m33.abs() > 1e-12 * norm {
        h / h.m33
    } else {
        h / norm
    };
    let h_norm = h.norm();
    let det = h.determinant();
    if !(det.is_finite() && h_norm.is_finite() && det.abs() > 1e-12 * h_norm.powi(3)) {
        return Err(HomographyError::DegenerateConfiguration(
            "singular homography",
        ));
    }
    let h = homography_of(&h);
    let mut sign = 0.0;
    for p in points1 {
        let w = h.apply_homogeneous([p[0], p[1], 1.0])[2];
        if h.apply(*p).is_err() || (sign != 0.0 && w.signum() != sign) {
            return Err(HomographyError::DegenerateConfiguration(
                "points on both sides of the vanishing line",
            ));
        }
        sign = w.signum();
    }
    Ok(h)
}

/// The two DLT rows of one normalised correspondence `(x, y) -> (u, v)`.
fn dlt_rows(p: Point, q: Point) -> [[f64; 9]; 2] {
    let ([x, y], [u, v]) = (p, q);
    [
        [x, y, 1.0, 0.0, 0.0, 0.0, -u * x, -u * y, -u],
        [0.0, 0.0, 0.0, x, y, 1.0, -v * x, -v * y, -v],
    ]
}

/// Exact 4-point solve with `h33 = 1` (8x8 linear system).
fn solve_four(n1: &[Point], n2: &[Point]) -> Result<Matrix3<f64>, HomographyError> {
    let mut rows = [[0.0f64; 9]; 8];
    for (pair, (p, q)) in rows.chunks_exact_mut(2).zip(n1.iter().zip(n2)) {
        for (dst, src) in pair.iter_mut().zip(dlt_rows(*p, *q)) {
            *dst = src;
        }
    }
    let at = |r: usize, c: usize| rows.get(r).and_then(|row| row.get(c)).copied();
    let a = SMatrix::<f64, 8, 8>::from_fn(|r, c| at(r, c).unwrap_or(0.0));
    // Move the h33 column to the right-hand side: A h = -a9.
    let rhs = SVector::<f64, 8>::from_fn(|r, _| -at(r, 8).unwrap_or(0.0));
    let h = a
        .lu()
        .solve(&rhs)
        .ok_or(HomographyError::DegenerateConfiguration(
            "singular 8x8 system",
        ))?;
    if h.iter().any(|x| !x.is_finite()) {
        return Err(HomographyError::DegenerateConfiguration(
            "singular 8x8 system",
        ));
    }
    let h = |i: usize| h.get(i).copied().unwrap_or(0.0);
    Ok(Matrix3::new(
        h(0),
        h(1),
        h(2),
        h(3),
        h(4),
        h(5),
        h(6),
        h(7),
        1.0,
    ))
}

/// Normalised DLT for 5..=MAX_PEAKS points via the SVD of the zero-padded
/// `16 x 9` system (padding rows do not change the right singular vectors).
fn solve_dlt(n1: &[Point], n2: &[Point]) -> Result<Matrix3<f64>, HomographyError> {
    let mut rows = [[0.0f64; 9]; 2 * MAX_PEAKS];
    for (pair, (p, q)) in rows.chunks_exact_mut(2).zip(n1.iter().zip(n2)) {
        for (dst, src) in pair.iter_mut().zip(dlt_rows(*p, *q)) {
            *dst = src;
        }
    }
    let a = SMatrix::<f64, { 2 * MAX_PEAKS }, 9>::from_fn(|r, c| {
        rows.get(r)
            .and_then(|row| row.get(c))
            .copied()
            .unwrap_or(0.0)
    });
    let svd = a
        .try_svd_unordered(false, true, f64::EPSILON, SVD_MAX_ITERATIONS)
        .ok_or(HomographyError::Numerical("SVD did not converge"))?;
    let v_t = svd
        .v_t
        .ok_or(HomographyError::Numerical("SVD returned no V"))?;
    let sv = &svd.singular_values;
    let mut smallest = (f64::INFINITY, 0usize);
    let mut largest = 0.0f64;
    for (i, &s) in sv.iter().enumerate() {
        if !s.is_finite() {
            return Err(HomographyError::Numerical("SVD not finite"));
        }
        largest = largest.max(s);
        if s < smallest.0 {
            smallest = (s, i);
        }
    }
    let second = sv
        .iter()
        .enumerate()
        .filter(|&(i, _)| i != smallest.1)
        .map(|(_, &s)| s)
        .fold(f64::INFINITY, f64::min);
    if second.is_nan() || second <= RANK_TOLERANCE * largest {
        return Err(HomographyError::DegenerateConfiguration(
            "DLT null space is not one-dimensional",
        ));
    }
    let row = v_t.row(smallest.1);
    let h = |c: usize| row.get(c).copied().unwrap_or(0.0);
    Ok(Matrix3::new(
        h(0),
        h(1),
        h(2),
        h(3),
        h(4),
        h(5),
        h(6),
        h(7),
        h(8),
    ))
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    /// The Frobenius norm of `a - b`.
    fn distance(a: &Homography, b: &Homography) -> f64 {
        let (a, b) = (a.rows(), b.rows());
        a.iter()
            .flatten()
            .zip(b.iter().flatten())
            .map(|(x, y)| (x - y).powi(2))
            .sum::<f64>()
            .sqrt()
    }

    #[test]
    fn four_point_solve_is_exact() {
        let h = Homography::from_rows([[1.1, 0.05, 12.0], [-0.03, 0.95, -7.0], [2e-4, -1e-4, 1.0]]);
        let p1 = [[10.0, 20.0], [300.0, 25.0], [280.0, 200.0], [30.0, 220.0]];
        let p2: Vec<Point> = p1.iter().map(|p| h.apply(*p).unwrap()).collect();
        let e = homography_from_correspondences(&p1, &p2).unwrap();
        assert!(distance(&e, &h) < 1e-9, "{e:?}");
        // DLT with 6 points.
        let p1 = [
            [10.0, 20.0],
            [300.0, 25.0],
            [280.0, 200.0],
            [30.0, 220.0],
            [150.0, 90.0],
            [60.0, 170.0],
        ];
        let p2: Vec<Point> = p1.iter().map(|p| h.apply(*p).unwrap()).collect();
        let e = homography_from_correspondences(&p1, &p2).unwrap();
        assert!(distance(&e, &h) < 1e-9, "{e:?}");
    }

    #[test]
    fn a_matrix_of_the_solve_becomes_the_same_homography() {
        let m = Matrix3::new(1.1, 0.05, 12.0, -0.03, 0.95, -7.0, 2e-4, -1e-4, 1.0);
        let h = homography_of(&m);
        assert_eq!(h.rows()[0], [1.1, 0.05, 12.0]);
        assert_eq!(h.rows()[2], [2e-4, -1e-4, 1.0]);
        let v = m * nalgebra::Vector3::new(3.0, 4.0, 1.0);
        assert_eq!(h.apply_homogeneous([3.0, 4.0, 1.0]), [v.x, v.y, v.z]);
    }

    #[test]
    fn degenerate_correspondences_are_rejected() {
        let good = [[0.0, 0.0], [10.0, 0.0], [10.0, 10.0], [0.0, 10.0]];
        let collinear3 = [[0.0, 0.0], [5.0, 0.0], [10.0, 0.0], [0.0, 10.0]];
        let all_line = [[0.0, 0.0], [1.0, 1.0], [2.0, 2.0], [3.0, 3.0], [4.0, 4.0]];
        let same = [[1.0, 1.0]; 4];
        assert!(matches!(
            homography_from_correspondences(&collinear3, &good),
            Err(HomographyError::DegenerateConfiguration(_))
        ));
        assert!(matches!(
            homography_from_correspondences(&good, &collinear3),
            Err(HomographyError::DegenerateConfiguration(_))
        ));
        assert!(homography_from_correspondences(&all_line, &all_line).is_err());
        assert!(homography_from_correspondences(&same, &good).is_err());
        assert!(matches!(
            homography_from_correspondences(&good[..3], &good[..3]),
            Err(HomographyError::CorrespondenceCount { count: 3 })
        ));
        assert!(matches!(
            homography_from_correspondences(&good, &good[..3]),
            Err(HomographyError::LengthMismatch { .. })
        ));
        let mut nan = good;
        nan[2][1] = f64::NAN;
        assert!(matches!(
            homography_from_correspondences(&good, &nan),
            Err(HomographyError::NonFinitePoint { input: 2, index: 2 })
        ));
        // A "crossing" quadrilateral is a reflection-free but impossible map
        // with points on both sides of the vanishing line, or fine: must not panic.
        let bow = [[0.0, 0.0], [10.0, 10.0], [10.0, 0.0], [0.0, 10.0]];
        let _ = homography_from_correspondences(&good, &bow);
    }
}
