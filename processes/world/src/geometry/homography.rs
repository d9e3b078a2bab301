//! The planar projective map: 3 x 3 row-major, `[λu, λv, λ]ᵀ = H [x, y, 1]ᵀ`.

use super::point::is_finite;
use super::{GeometryError, Point2};

/// Below this fraction of `|h31 x| + |h32 y| + |h33|`, a point's homogeneous coordinate `w`
/// counts as zero: the point lies on the vanishing line and maps to infinity.
const AT_INFINITY_TOLERANCE: f64 = 1e-12;

/// Below this fraction of the cube of the largest entry, a determinant counts as zero.
const SINGULAR_TOLERANCE: f64 = 1e-12;

/// A homography of the plane, 3 x 3 row-major: a point `p = [x, y]` maps to
/// `[u / w, v / w]` with `[u, v, w]ᵀ = H [x, y, 1]ᵀ`. Named for its frames, target first:
/// `image_from_plane` takes object-plane metres to pixels.
///
/// The scale is the builder's (a homography and its multiples by a non-zero factor are the
/// same map); nothing here normalises it, so `w` keeps a meaning where the builder gave it
/// one (in camera-ingest's `image_from_plane`, the point's depth in m). The rows are taken as
/// given: [`apply`](Self::apply) and [`inverse`](Self::inverse) say when they cannot be used.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Homography {
    rows: [[f64; 3]; 3],
}

impl Default for Homography {
    fn default() -> Self {
        Self::IDENTITY
    }
}

impl Homography {
    /// The identity map.
    pub const IDENTITY: Homography = Homography {
        rows: [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
    };

    /// The homography of these rows (row-major, as the wire carries it).
    pub const fn from_rows(rows: [[f64; 3]; 3]) -> Self {
        Homography { rows }
    }

    /// The rows (row-major, as the wire carries them).
    pub const fn rows(&self) -> [[f64; 3]; 3] {
        self.rows
    }

    /// Whether every entry is finite.
    pub fn is_finite(&self) -> bool {
        self.rows.iter().flatten().all(|v| v.is_finite())
    }

    /// `H v` for a homogeneous `v = [x, y, w]`, without the division: for callers that work
    /// in homogeneous coordinates (clipping at a depth, testing the sign of `w`).
    #[inline]
    pub fn apply_homogeneous(&self, v: [f64; 3]) -> [f64; 3] {
        let h = &self.rows;
        [
            h[0][0] * v[0] + h[0][1] * v[1] + h[0][2] * v[2],
            h[1][0] * v[0] + h[1][1] * v[1] + h[1][2] * v[2],
            h[2][0] * v[0] + h[2][1] * v[1] + h[2][2] * v[2],
        ]
    }

    /// Maps `p`: `[u / w, v / w]`. [`GeometryError::AtInfinity`] when `w` is about zero
    /// (below `1e-12 (|h31 x| + |h32 y| + |h33|)`: the point is on the vanishing line),
    /// [`GeometryError::NotFinite`] when the point or its image is not finite.
    #[inline]
    pub fn apply(&self, p: Point2) -> Result<Point2, GeometryError> {
        let [x, y] = p;
        let [u, v, w] = self.apply_homogeneous([x, y, 1.0]);
        if !(is_finite(p) && w.is_finite()) {
            return Err(GeometryError::NotFinite { point: p });
        }
        let [h31, h32, h33] = self.rows[2];
        let magnitude = (h31 * x).abs() + (h32 * y).abs() + h33.abs();
        if w == 0.0 || w.abs() <= AT_INFINITY_TOLERANCE * magnitude {
            return Err(GeometryError::AtInfinity { point: p, w });
        }
        let q = [u / w, v / w];
        if is_finite(q) {
            Ok(q)
        } else {
            Err(GeometryError::NotFinite { point: p })
        }
    }

    /// The inverse map (`plane_from_image` of an `image_from_plane`), the adjugate divided by
    /// the determinant, so that `h.inverse()?.compose(&h)` is the identity up to rounding and
    /// the sign of `w` is kept. [`GeometryError::NonFiniteHomography`] when an entry is not
    /// finite, [`GeometryError::Singular`] when `|det| <= 1e-12 max|h_ij|³`.
    pub fn inverse(&self) -> Result<Homography, GeometryError> {
        if !self.is_finite() {
            return Err(GeometryError::NonFiniteHomography);
        }
        let [[m11, m12, m13], [m21, m22, m23], [m31, m32, m33]] = self.rows;
        let minor_11 = m22 * m33 - m32 * m23;
        let minor_12 = m21 * m33 - m31 * m23;
        let minor_13 = m21 * m32 - m31 * m22;
        let det = m11 * minor_11 - m12 * minor_12 + m13 * minor_13;
        let scale = self
            .rows
            .iter()
            .flatten()
            .map(|v| v.abs())
            .fold(0.0, f64::max);
        if !det.is_finite() || det.abs() <= SINGULAR_TOLERANCE * scale * scale * scale {
            return Err(GeometryError::Singular { det, scale });
        }
        Ok(Homography {
            rows: [
                [
                    minor_11 / det,
                    (m13 * m32 - m33 * m12) / det,
                    (m12 * m23 - m22 * m13) / det,
                ],
                [
                    -minor_12 / det,
                    (m11 * m33 - m31 * m13) / det,
                    (m13 * m21 - m23 * m11) / det,
                ],
                [
                    minor_13 / det,
                    (m12 * m31 - m32 * m11) / det,
                    (m11 * m22 - m21 * m12) / det,
                ],
            ],
        })
    }

    /// `self ∘ first`: the map that applies `first`, then `self` (the matrix product
    /// `self · first`). With frames: `a_from_b.compose(&b_from_c)` is `a_from_c`.
    pub fn compose(&self, first: &Homography) -> Homography {
        let (a, b) = (&self.rows, &first.rows);
        Homography {
            rows: std::array::from_fn(|r| {
                std::array::from_fn(|c| a[r][0] * b[0][c] + a[r][1] * b[1][c] + a[r][2] * b[2][c])
            }),
        }
    }
}

impl From<[[f64; 3]; 3]> for Homography {
    fn from(rows: [[f64; 3]; 3]) -> Self {
        Homography::from_rows(rows)
    }
}

impl From<Homography> for [[f64; 3]; 3] {
    fn from(h: Homography) -> Self {
        h.rows
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]

    use super::*;

    /// Object plane (m) to pixels: rotation, 4000 px/m, translation and a mild perspective.
    fn projective() -> Homography {
        let (s, a) = (4000.0, 0.3_f64);
        Homography::from_rows([
            [s * a.cos(), -s * a.sin(), 320.0],
            [s * a.sin(), s * a.cos(), 240.0],
            [0.5, -0.3, 1.0],
        ])
    }

    fn close(a: Point2, b: Point2, tol: f64) -> bool {
        (a[0] - b[0]).abs() <= tol && (a[1] - b[1]).abs() <= tol
    }

    #[test]
    fn apply_divides_by_w() {
        let h = Homography::from_rows([[2.0, 0.0, 1.0], [0.0, 3.0, -1.0], [0.0, 0.0, 2.0]]);
        assert_eq!(h.apply([1.0, 1.0]).unwrap(), [1.5, 1.0]);
        assert_eq!(h.apply_homogeneous([1.0, 1.0, 1.0]), [3.0, 2.0, 2.0]);
        assert_eq!(Homography::IDENTITY.apply([3.0, 4.0]).unwrap(), [3.0, 4.0]);
        assert_eq!(Homography::default(), Homography::IDENTITY);
    }

    #[test]
    fn a_point_on_the_vanishing_line_maps_to_infinity() {
        // w = 1e-2 x + 1: zero at x = -100.
        let h = Homography::from_rows([[1., 0., 0.], [0., 1., 0.], [1e-2, 0., 1.]]);
        assert_eq!(
            h.apply([-100.0, 5.0]),
            Err(GeometryError::AtInfinity {
                point: [-100.0, 5.0],
                w: 0.0
            })
        );
        // Near it, but not on it: a (far) finite point.
        let far = h.apply([-99.0, 5.0]).unwrap();
        assert!((far[0] + 9900.0).abs() < 1e-6, "{far:?}");
        assert!(matches!(
            h.apply([f64::NAN, 5.0]),
            Err(GeometryError::NotFinite { .. })
        ));
        assert!(matches!(
            Homography::from_rows([[f64::INFINITY, 0., 0.], [0., 1., 0.], [0., 0., 1.]])
                .apply([1.0, 1.0]),
            Err(GeometryError::NotFinite { .. })
        ));
        let message = h.apply([-100.0, 5.0]).unwrap_err().to_string();
        assert!(message.contains("(-100, 5) maps to infinity"), "{message}");
    }

    #[test]
    fn inverse_round_trips() {
        let h = projective();
        let inv = h.inverse().unwrap();
        for p in [[0.0, 0.0], [0.03, -0.02], [-0.05, 0.04]] {
            let image = h.apply(p).unwrap();
            assert!(close(inv.apply(image).unwrap(), p, 1e-12));
        }
        for (a, b) in inv
            .compose(&h)
            .rows()
            .iter()
            .flatten()
            .zip(Homography::IDENTITY.rows().iter().flatten())
        {
            assert!((a - b).abs() < 1e-12, "{:?}", inv.compose(&h));
        }
        // The inverse keeps the sign of w: points with w > 0 map back to w > 0.
        let v = h.apply_homogeneous([0.01, 0.02, 1.0]);
        assert!(inv.apply_homogeneous(v)[2] > 0.0);
        assert!(h
            .inverse()
            .unwrap()
            .inverse()
            .unwrap()
            .apply([0.01, 0.0])
            .is_ok());
    }

    #[test]
    fn singular_and_non_finite_homographies_have_no_inverse() {
        let rank_two = Homography::from_rows([[1.0, 2.0, 3.0], [2.0, 4.0, 6.0], [0.0, 0.0, 1.0]]);
        assert!(matches!(
            rank_two.inverse(),
            Err(GeometryError::Singular { .. })
        ));
        assert!(matches!(
            Homography::from_rows([[0.0; 3]; 3]).inverse(),
            Err(GeometryError::Singular { .. })
        ));
        let mut rows = projective().rows();
        rows[1][2] = f64::NAN;
        assert_eq!(
            Homography::from_rows(rows).inverse(),
            Err(GeometryError::NonFiniteHomography)
        );
        assert!(!Homography::from_rows(rows).is_finite());
        assert!(projective().is_finite());
    }

    #[test]
    fn composition_applies_the_right_hand_map_first() {
        let translate = Homography::from_rows([[1., 0., 10.], [0., 1., 0.], [0., 0., 1.]]);
        let scale = Homography::from_rows([[2., 0., 0.], [0., 2., 0.], [0., 0., 1.]]);
        let p = [1.0, 1.0];
        // scale after translate: (1 + 10) * 2; translate after scale: 1 * 2 + 10.
        assert_eq!(scale.compose(&translate).apply(p).unwrap(), [22.0, 2.0]);
        assert_eq!(translate.compose(&scale).apply(p).unwrap(), [12.0, 2.0]);
        let (a, b) = (projective(), scale.compose(&translate));
        let q = [0.01, -0.02];
        let direct = a.apply(b.apply(q).unwrap()).unwrap();
        assert!(close(a.compose(&b).apply(q).unwrap(), direct, 1e-9));
    }

    #[test]
    fn wire_rows_round_trip() {
        let rows = projective().rows();
        let h: Homography = rows.into();
        let back: [[f64; 3]; 3] = h.into();
        assert_eq!(back, rows);
    }
}
