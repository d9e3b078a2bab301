//! The camera pose at the crate's boundary: inside, the pinhole model works with nalgebra's
//! [`Isometry3`]; outside (the header of a frame, `plant/state`), a pose is the vocabulary's
//! rigid [`Transform`], whose rows the wire carries.

use dexpipe_world::geometry::Transform;
use nalgebra::{Isometry3, Matrix3, Rotation3, Translation3, UnitQuaternion, Vector3};

/// The rigid transform of an isometry (same map, 4 x 4 row-major homogeneous).
pub fn transform_from_isometry(iso: &Isometry3<f64>) -> Transform {
    let m = iso.to_homogeneous();
    Transform::from_rows(std::array::from_fn(|r| std::array::from_fn(|c| m[(r, c)])))
}

/// The isometry of a rigid transform, its rotation block re-orthonormalised (a pose from
/// another process may have drifted from orthonormal by rounding); `None` when it is not
/// finite.
pub fn isometry_from_transform(t: &Transform) -> Option<Isometry3<f64>> {
    if !t.is_finite() {
        return None;
    }
    let r = t.rotation();
    let rotation = Rotation3::from_matrix(&Matrix3::from_fn(|i, j| r[i][j]));
    let translation = Translation3::from(Vector3::from(t.translation_m()));
    Some(Isometry3::from_parts(
        translation,
        UnitQuaternion::from_rotation_matrix(&rotation),
    ))
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]

    use super::*;

    #[test]
    fn transforms_round_trip() {
        let iso = crate::look_at([0.1, -0.05, 0.6], [0.0, 0.0, 0.0], 0.3).unwrap();
        let t = transform_from_isometry(&iso);
        assert_eq!(t.rows()[3], [0.0, 0.0, 0.0, 1.0]);
        let back = isometry_from_transform(&t).unwrap();
        let d = back.to_homogeneous() - iso.to_homogeneous();
        assert!(d.abs().max() < 1e-12, "{d}");
        let mut nan = t.rows();
        nan[0][0] = f64::NAN;
        assert!(isometry_from_transform(&Transform::from_rows(nan)).is_none());
    }

    #[test]
    fn the_transform_maps_points_like_the_isometry() {
        let iso = crate::look_at([0.1, -0.05, 0.6], [0.0, 0.0, 0.0], 0.3).unwrap();
        let t = transform_from_isometry(&iso);
        let p = nalgebra::Point3::new(0.02, -0.03, 0.01);
        let (a, b) = (iso * p, t.apply([p.x, p.y, p.z]));
        assert!((a - nalgebra::Point3::from(b)).norm() < 1e-15);
        let (a, b) = (iso.inverse() * p, t.inverse().apply([p.x, p.y, p.z]));
        assert!((a - nalgebra::Point3::from(b)).norm() < 1e-15);
    }
}
