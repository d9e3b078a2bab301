//! The rigid transform of space: 4 x 4 row-major homogeneous, `[R t; 0 0 0 1]`.

use super::Homography;

/// A rigid transform (rotation `R`, translation `t` in m), 4 x 4 row-major homogeneous
/// `[R t; 0 0 0 1]`, as the wire carries it. Named for its frames, target first:
/// `world_from_camera` takes camera coordinates into the world (its translation is the
/// camera's position in the world).
///
/// The rows are taken as given (the wire's, the plant's): the rotation block is assumed
/// orthonormal and the last row `[0, 0, 0, 1]`, which is what [`inverse`](Self::inverse)
/// relies on. A producer that needs the check re-orthonormalises at its own boundary (the
/// camera's nalgebra isometry does).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Transform {
    rows: [[f64; 4]; 4],
}

impl Default for Transform {
    fn default() -> Self {
        Self::IDENTITY
    }
}

impl Transform {
    /// The identity transform.
    pub const IDENTITY: Transform = Transform {
        rows: [
            [1.0, 0.0, 0.0, 0.0],
            [0.0, 1.0, 0.0, 0.0],
            [0.0, 0.0, 1.0, 0.0],
            [0.0, 0.0, 0.0, 1.0],
        ],
    };

    /// The transform of these rows (row-major homogeneous, as the wire carries it).
    pub const fn from_rows(rows: [[f64; 4]; 4]) -> Self {
        Transform { rows }
    }

    /// `p -> R p + t`, from the rotation's rows and the translation in m.
    pub fn from_rotation_translation(rotation: [[f64; 3]; 3], translation_m: [f64; 3]) -> Self {
        let mut rows = Self::IDENTITY.rows;
        for ((row, r), t) in rows.iter_mut().zip(rotation).zip(translation_m) {
            *row = [r[0], r[1], r[2], t];
        }
        Transform { rows }
    }

    /// The rows (row-major homogeneous, as the wire carries them).
    pub const fn rows(&self) -> [[f64; 4]; 4] {
        self.rows
    }

    /// The rotation block `R`, row-major.
    pub fn rotation(&self) -> [[f64; 3]; 3] {
        let r = &self.rows;
        std::array::from_fn(|i| [r[i][0], r[i][1], r[i][2]])
    }

    /// The translation `t`, m.
    pub fn translation_m(&self) -> [f64; 3] {
        let r = &self.rows;
        [r[0][3], r[1][3], r[2][3]]
    }

    /// Whether every entry is finite.
    pub fn is_finite(&self) -> bool {
        self.rows.iter().flatten().all(|v| v.is_finite())
    }

    /// Maps a point: `R p + t`.
    #[inline]
    pub fn apply(&self, p: [f64; 3]) -> [f64; 3] {
        let r = &self.rows;
        std::array::from_fn(|i| r[i][0] * p[0] + r[i][1] * p[1] + r[i][2] * p[2] + r[i][3])
    }

    /// The inverse (`camera_from_world` of a `world_from_camera`): `[Rᵀ, -Rᵀ t]`.
    pub fn inverse(&self) -> Transform {
        let r = self.rotation();
        let t = self.translation_m();
        let rt: [[f64; 3]; 3] = std::array::from_fn(|i| [r[0][i], r[1][i], r[2][i]]);
        let back = std::array::from_fn(|i| -(rt[i][0] * t[0] + rt[i][1] * t[1] + rt[i][2] * t[2]));
        Transform::from_rotation_translation(rt, back)
    }

    /// `self ∘ first`: the transform that applies `first`, then `self` (the matrix product
    /// `self · first`). With frames: `world_from_camera.compose(&camera_from_tool)` is
    /// `world_from_tool`.
    pub fn compose(&self, first: &Transform) -> Transform {
        let (a, b) = (&self.rows, &first.rows);
        Transform {
            rows: std::array::from_fn(|r| {
                std::array::from_fn(|c| {
                    a[r][0] * b[0][c] + a[r][1] * b[1][c] + a[r][2] * b[2][c] + a[r][3] * b[3][c]
                })
            }),
        }
    }

    /// The homography `[r1 r2 t]` that takes the source frame's plane z = 0, as `[x, y, 1]`,
    /// to homogeneous coordinates of the target frame: for `camera_from_world`, the world
    /// plane z = 0 to normalised camera coordinates, `w` being the point's depth; the
    /// intrinsics' K composed after it is the plane's `image_from_plane` (thesis eq.
    /// 3.1-3.2).
    pub fn plane_z0_homography(&self) -> Homography {
        let r = &self.rows;
        Homography::from_rows(std::array::from_fn(|i| [r[i][0], r[i][1], r[i][3]]))
    }
}

impl From<[[f64; 4]; 4]> for Transform {
    fn from(rows: [[f64; 4]; 4]) -> Self {
        Transform::from_rows(rows)
    }
}

impl From<Transform> for [[f64; 4]; 4] {
    fn from(t: Transform) -> Self {
        t.rows
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]

    use super::*;

    /// Rotation by `angle` about z, then about x by `tilt`.
    fn rotation(angle: f64, tilt: f64) -> [[f64; 3]; 3] {
        let (s, c) = angle.sin_cos();
        let (st, ct) = tilt.sin_cos();
        let rz = [[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]];
        let rx = [[1.0, 0.0, 0.0], [0.0, ct, -st], [0.0, st, ct]];
        std::array::from_fn(|i| std::array::from_fn(|j| (0..3).map(|k| rx[i][k] * rz[k][j]).sum()))
    }

    fn world_from_camera() -> Transform {
        Transform::from_rotation_translation(rotation(0.4, 2.9), [0.02, -0.01, 0.4])
    }

    fn close(a: [f64; 3], b: [f64; 3]) -> bool {
        a.iter().zip(b).all(|(x, y)| (x - y).abs() < 1e-12)
    }

    #[test]
    fn apply_rotates_then_translates() {
        let quarter = Transform::from_rotation_translation(
            rotation(std::f64::consts::FRAC_PI_2, 0.0),
            [1.0, 2.0, 3.0],
        );
        assert!(close(quarter.apply([1.0, 0.0, 0.0]), [1.0, 3.0, 3.0]));
        assert_eq!(quarter.translation_m(), [1.0, 2.0, 3.0]);
        assert_eq!(quarter.rows()[3], [0.0, 0.0, 0.0, 1.0]);
        assert_eq!(Transform::IDENTITY.apply([1.0, 2.0, 3.0]), [1.0, 2.0, 3.0]);
        assert_eq!(Transform::default(), Transform::IDENTITY);
    }

    #[test]
    fn inverse_round_trips() {
        let t = world_from_camera();
        let camera_from_world = t.inverse();
        for p in [[0.0, 0.0, 0.0], [0.1, -0.2, 0.3], [-1.0, 2.0, 0.5]] {
            assert!(close(camera_from_world.apply(t.apply(p)), p));
            assert!(close(t.apply(camera_from_world.apply(p)), p));
        }
        for (a, b) in camera_from_world
            .compose(&t)
            .rows()
            .iter()
            .flatten()
            .zip(Transform::IDENTITY.rows().iter().flatten())
        {
            assert!((a - b).abs() < 1e-12);
        }
        // The camera's position in the world is where the camera origin goes.
        assert!(close(t.apply([0.0; 3]), t.translation_m()));
        assert!(close(camera_from_world.apply(t.translation_m()), [0.0; 3]));
    }

    #[test]
    fn composition_applies_the_right_hand_transform_first() {
        let turn = Transform::from_rotation_translation(
            rotation(std::f64::consts::FRAC_PI_2, 0.0),
            [0.0; 3],
        );
        let shift = Transform::from_rotation_translation(rotation(0.0, 0.0), [1.0, 0.0, 0.0]);
        let p = [1.0, 0.0, 0.0];
        // Turn after shift: (2, 0, 0) turned is (0, 2, 0); shift after turn: (0, 1, 0) + x.
        assert!(close(turn.compose(&shift).apply(p), [0.0, 2.0, 0.0]));
        assert!(close(shift.compose(&turn).apply(p), [1.0, 1.0, 0.0]));
        let (a, b) = (world_from_camera(), turn.compose(&shift));
        let q = [0.3, -0.1, 0.7];
        assert!(close(a.compose(&b).apply(q), a.apply(b.apply(q))));
    }

    #[test]
    fn the_plane_homography_is_the_transform_on_z_zero() {
        let camera_from_world = world_from_camera().inverse();
        let h = camera_from_world.plane_z0_homography();
        let (x, y) = (0.03, -0.02);
        let v = h.apply_homogeneous([x, y, 1.0]);
        assert!(close(v, camera_from_world.apply([x, y, 0.0])));
        // w is the depth: the camera above the plane sees it in front.
        assert!(v[2] > 0.0);
    }

    #[test]
    fn wire_rows_round_trip_and_finiteness() {
        let rows = world_from_camera().rows();
        let t: Transform = rows.into();
        let back: [[f64; 4]; 4] = t.into();
        assert_eq!(back, rows);
        assert!(t.is_finite());
        let mut nan = rows;
        nan[0][0] = f64::NAN;
        assert!(!Transform::from(nan).is_finite());
    }
}
