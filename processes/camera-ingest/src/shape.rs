//! The planar objects: polygons (the thesis ellipse, a concave example, any user polygon) and
//! mask images, in the object frame on the world plane z = 0.

use std::path::Path;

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
    /// The ellipse of the thesis (ch. 1, Example 1, and ch. 3's tracked object):
    /// x = s cos t, y = 3 s sin t, as a polygon of `segments` vertices. The thesis gives it
    /// without units; `scale_m` sets s (e.g. 0.02 m gives a 4 cm x 12 cm ellipse, the
    /// default of [`ObjectShape::default`]). 512 segments deviate from the true ellipse by less
    /// than 3 s 2e-5.
    pub fn thesis_ellipse(scale_m: f64, segments: usize) -> Result<Self, CameraError> {
        if !(scale_m.is_finite() && scale_m > 0.0) || segments < 3 {
            return Err(CameraError::Shape(format!(
                "ellipse needs scale_m > 0 and >= 3 segments, got {scale_m} and {segments}"
            )));
        }
        let vertices_m = (0..segments)
            .map(|i| {
                let t = std::f64::consts::TAU * i as f64 / segments as f64;
                [scale_m * t.cos(), 3.0 * scale_m * t.sin()]
            })
            .collect();
        Polygon::new(vertices_m).map(ObjectShape::Polygon)
    }

    /// A concave example: an L-shaped bracket, 8 cm x 6 cm with 2 cm wide arms, its bounding
    /// box centred on the object origin.
    pub fn concave_example() -> Self {
        let l = [
            [0.0, 0.0],
            [0.08, 0.0],
            [0.08, 0.02],
            [0.02, 0.02],
            [0.02, 0.06],
            [0.0, 0.06],
        ];
        ObjectShape::Polygon(Polygon {
            vertices_m: l.iter().map(|[x, y]| [x - 0.04, y - 0.03]).collect(),
        })
    }
}

impl Default for ObjectShape {
    /// The thesis ellipse with s = 0.02 m and 512 segments.
    fn default() -> Self {
        let vertices_m = (0..512)
            .map(|i| {
                let t = std::f64::consts::TAU * f64::from(i) / 512.0;
                [0.02 * t.cos(), 0.06 * t.sin()]
            })
            .collect();
        ObjectShape::Polygon(Polygon { vertices_m })
    }
}

/// A simple polygon, vertices in m in the object frame, either orientation.
#[derive(Debug, Clone, PartialEq)]
pub struct Polygon {
    vertices_m: Vec<[f64; 2]>,
}

impl Polygon {
    /// At least three finite vertices enclosing a non-zero area.
    pub fn new(vertices_m: Vec<[f64; 2]>) -> Result<Self, CameraError> {
        if vertices_m.len() < 3 {
            return Err(CameraError::Shape(format!(
                "a polygon needs >= 3 vertices, got {}",
                vertices_m.len()
            )));
        }
        if let Some(i) = vertices_m
            .iter()
            .position(|v| !(v[0].is_finite() && v[1].is_finite()))
        {
            return Err(CameraError::Shape(format!(
                "polygon vertex {i} is not finite"
            )));
        }
        let p = Polygon { vertices_m };
        if p.area_m2() <= 0.0 {
            return Err(CameraError::Shape("the polygon encloses no area".into()));
        }
        Ok(p)
    }

    pub fn vertices_m(&self) -> &[[f64; 2]] {
        &self.vertices_m
    }

    /// Enclosed area (shoelace), in m^2.
    pub fn area_m2(&self) -> f64 {
        let n = self.vertices_m.len();
        let twice: f64 = (0..n)
            .map(|i| {
                let a = self.vertices_m[i];
                let b = self.vertices_m[(i + 1) % n];
                a[0] * b[1] - b[0] * a[1]
            })
            .sum();
        twice.abs() / 2.0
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
