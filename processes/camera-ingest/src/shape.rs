//! The planar object as the renderer draws it: the `[world]` shape's polygon
//! (`dexpipe_world::Polygon`: the thesis ellipse, the L bracket, any user polygon) or a mask
//! image, in the object frame on the world plane z = 0.

use std::path::Path;

use dexpipe_world::{Polygon, Shape};

use crate::CameraError;

/// A planar object in its own frame (x_m, y_m on the object plane).
#[derive(Debug, Clone, PartialEq)]
pub enum ObjectShape {
    /// A simple polygon (convex or concave), filled with the even-odd rule.
    Polygon(Polygon),
    /// A mask image.
    Mask(Mask),
}

impl ObjectShape {
    /// The shape of `[world.object]`: its polygon, or its mask image read from disk.
    pub fn from_world(shape: &Shape) -> Result<Self, CameraError> {
        match shape {
            Shape::Mask {
                path,
                metres_per_pixel,
            } => Mask::from_file(path, *metres_per_pixel).map(ObjectShape::Mask),
            other => match other.polygon() {
                Some(polygon) => polygon
                    .map(ObjectShape::Polygon)
                    .map_err(|e| CameraError::Shape(e.to_string())),
                None => Err(CameraError::Shape(format!("no polygon for {other:?}"))),
            },
        }
    }

    /// The ellipse of the thesis (ch. 1, Example 1, and ch. 3's tracked object):
    /// x = s cos t, y = 3 s sin t, as a polygon of `segments` vertices (`scale_m` = s).
    pub fn thesis_ellipse(scale_m: f64, segments: usize) -> Result<Self, CameraError> {
        Polygon::ellipse(scale_m, 3.0 * scale_m, segments)
            .map(ObjectShape::Polygon)
            .map_err(|e| CameraError::Shape(e.to_string()))
    }

    /// The concave example of [`Shape::LBracket`].
    pub fn concave_example() -> Self {
        ObjectShape::Polygon(Polygon::l_bracket())
    }
}

impl Default for ObjectShape {
    /// The default world's object: the thesis ellipse with s = 0.02 m.
    fn default() -> Self {
        ObjectShape::Polygon(Polygon::default())
    }
}

/// A mask image on the object plane: pixels with a value > 127 are object. The image is
/// centred on the object origin; image column index grows along object +x and image row
/// index along object -y (so the mask appears upright to a camera at zero roll looking down).
#[derive(Debug, Clone, PartialEq)]
pub struct Mask {
    width_px: u32,
    height_px: u32,
    inside: Vec<bool>,
    metres_per_pixel: f64,
}

impl Mask {
    /// A mask from 8-bit grey pixels, row-major, `width_px * height_px` of them.
    pub fn from_grey(
        width_px: u32,
        height_px: u32,
        grey: &[u8],
        metres_per_pixel: f64,
    ) -> Result<Self, CameraError> {
        let n = width_px as usize * height_px as usize;
        if n == 0 || grey.len() != n {
            return Err(CameraError::Shape(format!(
                "mask of {width_px}x{height_px} px needs {n} > 0 pixels, got {}",
                grey.len()
            )));
        }
        if !(metres_per_pixel.is_finite() && metres_per_pixel > 0.0) {
            return Err(CameraError::Shape(format!(
                "mask metres_per_pixel must be > 0, got {metres_per_pixel}"
            )));
        }
        Ok(Mask {
            width_px,
            height_px,
            inside: grey.iter().map(|&g| g > 127).collect(),
            metres_per_pixel,
        })
    }

    /// Reads a mask image (any format the `image` crate was built with: PNG, JPEG),
    /// converted to grey.
    pub fn from_file(path: &Path, metres_per_pixel: f64) -> Result<Self, CameraError> {
        let img = image::ImageReader::open(path)
            .map_err(|e| CameraError::Shape(format!("cannot open mask {}: {e}", path.display())))?
            .with_guessed_format()
            .map_err(|e| CameraError::Shape(format!("cannot read mask {}: {e}", path.display())))?
            .decode()
            .map_err(|e| CameraError::Shape(format!("cannot decode mask {}: {e}", path.display())))?
            .to_luma8();
        let (w, h) = img.dimensions();
        Self::from_grey(w, h, img.as_raw(), metres_per_pixel)
    }

    /// Whether the object-frame point (x_m, y_m) is inside the object (nearest mask pixel).
    #[inline]
    pub fn contains(&self, x_m: f64, y_m: f64) -> bool {
        let col = x_m / self.metres_per_pixel + f64::from(self.width_px) / 2.0;
        let row = f64::from(self.height_px) / 2.0 - y_m / self.metres_per_pixel;
        if !(col >= 0.0 && row >= 0.0) {
            return false;
        }
        let (c, r) = (col as usize, row as usize);
        if c >= self.width_px as usize || r >= self.height_px as usize {
            return false;
        }
        self.inside
            .get(r * self.width_px as usize + c)
            .copied()
            .unwrap_or(false)
    }
}
