//! The pinhole camera: intrinsics, pose, projection and the object-plane homography.

use dexpipe_world::geometry::Homography;
use nalgebra::{Isometry3, Matrix3, Point3, Rotation3, Translation3, UnitQuaternion, Vector3};

use crate::{transform_from_isometry, CameraError};

/// Smallest supported frame, in px.
pub const MIN_FRAME_SIZE_PX: (u32, u32) = (320, 240);
/// Largest supported frame, in px (the `camera/frame` allocation is sized for it).
pub const MAX_FRAME_SIZE_PX: (u32, u32) = (1920, 1080);

/// Pinhole intrinsics, in px. Pixel coordinates: u right, v down, pixel centres at integer
/// coordinates (pixel (0, 0) covers [-0.5, 0.5] x [-0.5, 0.5]); the camera frame has x right,
/// y down, z along the optical axis (OpenCV's convention).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Intrinsics {
    pub fx_px: f64,
    pub fy_px: f64,
    pub cx_px: f64,
    pub cy_px: f64,
    pub width_px: u32,
    pub height_px: u32,
}

impl Intrinsics {
    /// Validated intrinsics: positive finite focal lengths, a finite principal point, and a
    /// size between [`MIN_FRAME_SIZE_PX`] and [`MAX_FRAME_SIZE_PX`].
    pub fn new(
        fx_px: f64,
        fy_px: f64,
        cx_px: f64,
        cy_px: f64,
        width_px: u32,
        height_px: u32,
    ) -> Result<Self, CameraError> {
        if !(fx_px.is_finite() && fy_px.is_finite() && fx_px > 0.0 && fy_px > 0.0) {
            return Err(CameraError::Intrinsics(format!(
                "focal lengths must be finite and > 0, got fx {fx_px}, fy {fy_px}"
            )));
        }
        if !(cx_px.is_finite() && cy_px.is_finite()) {
            return Err(CameraError::Intrinsics(format!(
                "principal point must be finite, got ({cx_px}, {cy_px})"
            )));
        }
        let (min, max) = (MIN_FRAME_SIZE_PX, MAX_FRAME_SIZE_PX);
        if !(min.0..=max.0).contains(&width_px) || !(min.1..=max.1).contains(&height_px) {
            return Err(CameraError::Intrinsics(format!(
                "frame size {width_px}x{height_px} px is outside {}x{}..={}x{}",
                min.0, min.1, max.0, max.1
            )));
        }
        Ok(Intrinsics {
            fx_px,
            fy_px,
            cx_px,
            cy_px,
            width_px,
            height_px,
        })
    }

    /// Square pixels, the principal point at the image centre, and the given horizontal field
    /// of view (rad, in (0, pi)).
    pub fn from_horizontal_fov(
        width_px: u32,
        height_px: u32,
        horizontal_fov_rad: f64,
    ) -> Result<Self, CameraError> {
        if !(horizontal_fov_rad > 0.0 && horizontal_fov_rad < std::f64::consts::PI) {
            return Err(CameraError::Intrinsics(format!(
                "horizontal field of view must be in (0, pi) rad, got {horizontal_fov_rad}"
            )));
        }
        let f = f64::from(width_px) / 2.0 / (horizontal_fov_rad / 2.0).tan();
        Self::new(
            f,
            f,
            (f64::from(width_px) - 1.0) / 2.0,
            (f64::from(height_px) - 1.0) / 2.0,
            width_px,
            height_px,
        )
    }

    /// The calibration matrix K: the homography from normalised camera coordinates
    /// `[x / z, y / z, 1]` to pixels.
    pub fn k(&self) -> Homography {
        Homography::from_rows([
            [self.fx_px, 0.0, self.cx_px],
            [0.0, self.fy_px, self.cy_px],
            [0.0, 0.0, 1.0],
        ])
    }
}

/// Projects a world point to pixel coordinates; `None` when it is not in front of the camera
/// (depth <= 0). Does not clip to the image.
pub fn project(
    intrinsics: &Intrinsics,
    world_from_camera: &Isometry3<f64>,
    point_world_m: &Point3<f64>,
) -> Option<[f64; 2]> {
    let p = world_from_camera.inverse_transform_point(point_world_m);
    if p.z <= 0.0 {
        return None;
    }
    Some([
        intrinsics.fx_px * p.x / p.z + intrinsics.cx_px,
        intrinsics.fy_px * p.y / p.z + intrinsics.cy_px,
    ])
}

/// The homography from the object plane (world z = 0, coordinates (x_m, y_m)) to the image:
/// `[λu, λv, λ]^T = H [x_m, y_m, 1]^T` with `H = K [r1 r2 t]`, where `camera_from_world =
/// [R | t]` and r1, r2 are the first two columns of R (thesis eq. 3.1-3.2 for the plane-to-image
/// case). Not normalised: λ is the point's depth in the camera frame, in m, so λ > 0 exactly for
/// points in front of the camera.
pub fn image_from_plane(intrinsics: &Intrinsics, world_from_camera: &Isometry3<f64>) -> Homography {
    let camera_from_world = transform_from_isometry(&world_from_camera.inverse());
    intrinsics
        .k()
        .compose(&camera_from_world.plane_z0_homography())
}

/// A camera pose looking from `eye_m` at `target_m` (world frame, m), rolled by `roll_rad` about
/// its optical axis. At zero roll the image's up direction (camera -y) is the world +y axis
/// projected onto the image plane, so a camera looking straight down (-z) sees world x to the
/// right and world y up.
pub fn look_at(
    eye_m: [f64; 3],
    target_m: [f64; 3],
    roll_rad: f64,
) -> Result<Isometry3<f64>, CameraError> {
    let eye = Vector3::from(eye_m);
    let target = Vector3::from(target_m);
    let finite = eye.iter().chain(target.iter()).all(|v| v.is_finite()) && roll_rad.is_finite();
    let forward = target - eye;
    if !finite || forward.norm() < 1e-9 {
        return Err(CameraError::Pose(format!(
            "look_at needs finite, distinct eye {eye_m:?} and target {target_m:?} and a finite roll"
        )));
    }
    let z = forward.normalize();
    let world_y = Vector3::y();
    let up = world_y - z * world_y.dot(&z);
    if up.norm() < 1e-6 {
        return Err(CameraError::Pose(
            "look_at: the optical axis is parallel to world y, the roll reference".into(),
        ));
    }
    let y0 = -up.normalize();
    let x0 = y0.cross(&z);
    let (s, c) = roll_rad.sin_cos();
    let x = x0 * c + y0 * s;
    let y = z.cross(&x);
    let rot = Rotation3::from_matrix_unchecked(Matrix3::from_columns(&[x, y, z]));
    Ok(Isometry3::from_parts(
        Translation3::from(eye),
        UnitQuaternion::from_rotation_matrix(&rot),
    ))
}
