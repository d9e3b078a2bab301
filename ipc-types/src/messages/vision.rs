//! `camera/frame` (the [`FrameHeader`] of the pixel slice) and `vision/contour`.

use super::*;
use crate::ZeroCopySend;

// ---------------------------------------------------------------------------------------------
// camera/frame
// ---------------------------------------------------------------------------------------------

wire_enum! {
    /// Pixel layout of a camera frame.
    pub enum PixelFormat {
        /// 8-bit grey, one byte per pixel.
        Mono8 = 1 => "mono8",
    }
}

/// Pinhole intrinsics, pixels.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
pub struct Intrinsics {
    /// Focal length along x, px.
    pub fx_px: f64,
    /// Focal length along y, px.
    pub fy_px: f64,
    /// Principal point x, px.
    pub cx_px: f64,
    /// Principal point y, px.
    pub cy_px: f64,
}

/// The user header of a `camera/frame` sample; the payload is the `[u8]` pixel slice of
/// `stride * height` bytes.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
#[type_name("ipc_types::messages::FrameHeader")]
pub struct FrameHeader {
    /// Common header.
    pub header: MsgHeader,
    /// Width, px.
    pub width_px: u32,
    /// Height, px.
    pub height_px: u32,
    /// Bytes per row, at least `width_px` for mono8.
    pub stride_bytes: u32,
    /// A [`PixelFormat`].
    pub format: u32,
    /// Intrinsics of the camera that took the frame.
    pub intrinsics: Intrinsics,
    /// 1 when `world_from_camera` is known.
    pub has_world_from_camera: u32,
    /// 1 when `image_from_plane` is known.
    pub has_image_from_plane: u32,
    /// Pose of the camera in the world (camera: x right, y down, z forward).
    pub world_from_camera: Transform,
    /// Homography from object-plane coordinates (m, z = 0) to pixels.
    pub image_from_plane: Matrix3,
}

impl FrameHeader {
    /// Bytes the pixel payload must hold.
    pub fn payload_len(&self) -> usize {
        self.stride_bytes as usize * self.height_px as usize
    }

    /// Checks the header and that `payload_len` bytes arrived.
    pub fn validate(&self, payload_len: usize) -> Result<(), InvalidMessage> {
        self.header.validate()?;
        let format = known("format", PixelFormat::from_wire(self.format))?;
        let PixelFormat::Mono8 = format;
        if self.width_px == 0 || self.height_px == 0 {
            return Err(invalid("width_px", "empty frame"));
        }
        if self.stride_bytes < self.width_px {
            return Err(invalid("stride_bytes", "stride shorter than a row"));
        }
        if payload_len < self.payload_len() {
            return Err(invalid("payload", "fewer bytes than stride * height"));
        }
        let i = &self.intrinsics;
        finite("intrinsics", &[i.fx_px, i.fy_px, i.cx_px, i.cy_px])?;
        if flag("has_world_from_camera", self.has_world_from_camera)? {
            finite_rows("world_from_camera", &self.world_from_camera)?;
        }
        if flag("has_image_from_plane", self.has_image_from_plane)? {
            finite_rows("image_from_plane", &self.image_from_plane)?;
        }
        Ok(())
    }
}

// ---------------------------------------------------------------------------------------------
// vision/contour
// ---------------------------------------------------------------------------------------------

wire_enum! {
    /// Outcome of contour extraction on one frame.
    pub enum ContourStatus {
        /// An object was found; the contour fields are set.
        Found = 1 => "found",
        /// The frame holds no object; the contour is empty.
        NoObject = 2 => "no object",
    }
}

/// The selected object's outer contour in one frame.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[type_name("ipc_types::messages::Contour")]
pub struct Contour {
    /// Common header; `origin_stamp_ns` is the frame's stamp.
    pub header: MsgHeader,
    /// `seq` of the camera frame this contour was extracted from.
    pub source_frame_seq: u64,
    /// A [`ContourStatus`].
    pub status: u32,
    /// Number of valid entries in `points_px`.
    pub len: u32,
    /// Frame width, px.
    pub image_width_px: u32,
    /// Frame height, px.
    pub image_height_px: u32,
    /// Threshold used, grey level.
    pub threshold: u32,
    /// 1 when `image_from_plane` is known (copied from the frame).
    pub has_image_from_plane: u32,
    /// Homography from object-plane coordinates (m) to pixels, from the frame.
    pub image_from_plane: Matrix3,
    /// Area, px^2.
    pub area_px2: f64,
    /// Centroid (x right, y down), px.
    pub centroid_px: [f64; 2],
    /// Second-order central moments mu20, mu11, mu02, px^4.
    pub central_moments_px4: [f64; 3],
    /// Angle of the principal axis from the image x axis, rad.
    pub principal_axis_rad: f64,
    /// Outer border pixels in border-following order (x right, y down), px.
    pub points_px: [[f32; 2]; MAX_CONTOUR_POINTS],
}

impl Contour {
    /// The valid points.
    pub fn points(&self) -> &[[f32; 2]] {
        &self.points_px[..(self.len as usize).min(MAX_CONTOUR_POINTS)]
    }

    /// Checks every field.
    pub fn validate(&self) -> Result<(), InvalidMessage> {
        self.header.validate()?;
        let status = known("status", ContourStatus::from_wire(self.status))?;
        let len = within("len", self.len, MAX_CONTOUR_POINTS)?;
        if status == ContourStatus::NoObject && len != 0 {
            return Err(invalid("len", "a no-object contour has points"));
        }
        self.points_px[..len]
            .iter()
            .try_for_each(|p| finite_f32("points_px", p))?;
        finite("area_px2", &[self.area_px2, self.principal_axis_rad])?;
        finite("centroid_px", &self.centroid_px)?;
        finite("central_moments_px4", &self.central_moments_px4)?;
        if flag("has_image_from_plane", self.has_image_from_plane)? {
            finite_rows("image_from_plane", &self.image_from_plane)?;
        }
        Ok(())
    }
}
