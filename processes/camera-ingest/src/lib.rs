//! camera-ingest: the frames of the pipeline (thesis ch. 3: the eye-in-hand camera of
//! Fig. 3.1 looking at a planar object).
//!
//! Two sources:
//! - **synthetic**: a pinhole camera ([`Intrinsics`], a pose `world_from_camera`) looking at
//!   the object plane (world z = 0). The object ([`ObjectShape`]) is the thesis ellipse
//!   x = s cos t, y = 3 s sin t ([`ObjectShape::thesis_ellipse`], s = 0.02 m by default), a
//!   concave polygon, any polygon, or a mask image. The [`Renderer`] maps the object through
//!   the plane homography [`image_from_plane`] (eq. 3.1-3.2 with the plane z = 0:
//!   H = K [r1 r2 t]) and fills it by scanline polygon fill straight into the caller's frame
//!   buffer (the loaned shared-memory sample): no intermediate frame, no copy. Options:
//!   anti-aliasing, an illumination gradient, seeded Gaussian noise ([`RenderOptions`]). The
//!   camera pose comes from the plant (eye-in-hand) or a scripted path
//!   ([`CameraPoseSource`], [`ScriptedPath`]). [`FrameGeometry`] is what `FrameHeader` carries.
//!   Inside, the pinhole model works with nalgebra; what leaves the crate is the geometry
//!   vocabulary of `dexpipe_world::geometry`: the homography as a `Homography`, the pose as a
//!   `Transform` ([`transform_from_isometry`], [`isometry_from_transform`]).
//! - **files**: [`FileSource`], a directory of PNG/JPEG frames in name order, optionally
//!   looping; unreadable files are reported and skipped.
//!
//! Frames are 8-bit grey, single channel, row stride >= width; sizes from 320x240 to
//! 1920x1080 ([`MIN_FRAME_SIZE_PX`], [`MAX_FRAME_SIZE_PX`]); [`DEFAULT_RATE_HZ`] frames per
//! second. By default the object is bright (grey 200) on a dark background (grey 40).
//!
//! Everything here is deterministic and clock-free: time and frame sequence numbers are
//! inputs.

mod camera;
mod file_source;
mod path;
mod pose;
mod render;
mod shape;

pub use camera::{
    image_from_plane, look_at, project, Intrinsics, MAX_FRAME_SIZE_PX, MIN_FRAME_SIZE_PX,
};
pub use dexpipe_world::Polygon;
pub use file_source::{FileSource, FRAME_EXTENSIONS};
pub use path::{CameraPoseSource, ScriptedPath, Waypoint};
pub use pose::{isometry_from_transform, transform_from_isometry};
pub use render::{FrameGeometry, FrameLayout, PlanarPose, RenderOptions, Renderer, Scene};
pub use shape::{Mask, ObjectShape};

/// The default frame rate, in Hz.
pub const DEFAULT_RATE_HZ: f64 = 30.0;

/// Why a camera could not be configured or a frame produced.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CameraError {
    #[error("invalid intrinsics: {0}")]
    Intrinsics(String),
    #[error("invalid pose: {0}")]
    Pose(String),
    #[error("invalid shape: {0}")]
    Shape(String),
    #[error("invalid render options: {0}")]
    Render(String),
    #[error("invalid frame layout: {0}")]
    Layout(String),
    #[error("cannot read frame {name}: {message}")]
    Source { name: String, message: String },
}
