//! The object's shape (`[world.object] shape = { kind = .. }`) and the polygon it becomes.

use std::path::PathBuf;

use crate::InvalidSetting;

/// Vertices of a polygon made from a curved shape (an ellipse): 512 deviate from the true
/// thesis ellipse by less than `3 s 2e-5`.
pub const CURVE_SEGMENTS: usize = 512;

/// The planar object's boundary in its own frame (x, y on the object plane, m; origin at the
/// shape's own origin).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum Shape {
    /// An ellipse `x = a cos t, y = b sin t` about the origin. The thesis's (ch. 1 Example 1,
    /// ch. 3's tracked object) is `x = s cos t, y = 3 s sin t`: `a_m = s, b_m = 3 s`.
    Ellipse { a_m: f64, b_m: f64 },
    /// A concave example: an L-shaped bracket, 8 cm x 6 cm with 2 cm wide arms, its bounding
    /// box centred on the origin.
    LBracket,
    /// A simple polygon (convex or concave, either orientation), vertices in m.
    Polygon { points_m: Vec<[f64; 2]> },
    /// A mask image on the object plane (grey > 127 is object), centred on the origin, image
    /// columns along +x and rows along -y, `metres_per_pixel` per pixel. Only the renderer
    /// reads the image; the model has no polygon for it.
    Mask {
        path: PathBuf,
        metres_per_pixel: f64,
    },
}

impl Default for Shape {
    /// The thesis ellipse with s = 0.02 m (4 cm x 12 cm).
    fn default() -> Self {
        Shape::Ellipse {
            a_m: 0.02,
            b_m: 0.06,
        }
    }
}

impl Shape {
    /// Checks the parameters; `key` is the shape's own key (`world.object.shape`).
    pub fn validate(&self, key: &str) -> Result<(), InvalidSetting> {
        match self {
            Shape::Ellipse { a_m, b_m } => {
                InvalidSetting::positive(&format!("{key}.a_m"), *a_m)?;
                InvalidSetting::positive(&format!("{key}.b_m"), *b_m)
            }
            Shape::LBracket => Ok(()),
            Shape::Polygon { points_m } => Polygon::new(points_m.clone())
                .map(|_| ())
                .map_err(|err| InvalidSetting::new(format!("{key}.points_m"), err.to_string())),
            Shape::Mask {
                metres_per_pixel, ..
            } => InvalidSetting::positive(&format!("{key}.metres_per_pixel"), *metres_per_pixel),
        }
    }

    /// The boundary as a polygon (an ellipse with [`CURVE_SEGMENTS`] vertices); `None` for a
    /// mask, whose boundary is only known once its image is read.
    pub fn polygon(&self) -> Option<Result<Polygon, ShapeError>> {
        match self {
            Shape::Ellipse { a_m, b_m } => Some(Polygon::ellipse(*a_m, *b_m, CURVE_SEGMENTS)),
            Shape::LBracket => Some(Ok(Polygon::l_bracket())),
            Shape::Polygon { points_m } => Some(Polygon::new(points_m.clone())),
            Shape::Mask { .. } => None,
        }
    }
}

/// Why a polygon cannot be built.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ShapeError {
    #[error("a polygon needs >= 3 vertices, got {0}")]
    TooFewVertices(usize),
    #[error("polygon vertex {0} is not finite")]
    NotFinite(usize),
    #[error("the polygon encloses no area")]
    NoArea,
    #[error("an ellipse needs finite semi-axes > 0, got {a_m} and {b_m}")]
    Ellipse { a_m: f64, b_m: f64 },
}

/// A simple polygon, vertices in m in the object frame, either orientation.
#[derive(Debug, Clone, PartialEq)]
pub struct Polygon {
    vertices_m: Vec<[f64; 2]>,
}

impl Default for Polygon {
    /// The default [`Shape`]'s: the thesis ellipse with s = 0.02 m, [`CURVE_SEGMENTS`] vertices.
    fn default() -> Self {
        Polygon {
            vertices_m: ellipse_vertices(0.02, 0.06, CURVE_SEGMENTS),
        }
    }
}

fn ellipse_vertices(a_m: f64, b_m: f64, segments: usize) -> Vec<[f64; 2]> {
    (0..segments)
        .map(|i| {
            let t = std::f64::consts::TAU * i as f64 / segments as f64;
            [a_m * t.cos(), b_m * t.sin()]
        })
        .collect()
}

impl Polygon {
    /// At least three finite vertices enclosing a non-zero area.
    pub fn new(vertices_m: Vec<[f64; 2]>) -> Result<Self, ShapeError> {
        if vertices_m.len() < 3 {
            return Err(ShapeError::TooFewVertices(vertices_m.len()));
        }
        if let Some(i) = vertices_m
            .iter()
            .position(|v| !(v[0].is_finite() && v[1].is_finite()))
        {
            return Err(ShapeError::NotFinite(i));
        }
        let polygon = Polygon { vertices_m };
        if polygon.area_m2() <= 0.0 {
            return Err(ShapeError::NoArea);
        }
        Ok(polygon)
    }

    /// The ellipse `x = a cos t, y = b sin t` with `segments` vertices (`t = 2 pi i / segments`).
    pub fn ellipse(a_m: f64, b_m: f64, segments: usize) -> Result<Self, ShapeError> {
        if !(a_m.is_finite() && a_m > 0.0 && b_m.is_finite() && b_m > 0.0) {
            return Err(ShapeError::Ellipse { a_m, b_m });
        }
        Polygon::new(ellipse_vertices(a_m, b_m, segments))
    }

    /// The L bracket of [`Shape::LBracket`].
    pub fn l_bracket() -> Self {
        let l = [
            [0.0, 0.0],
            [0.08, 0.0],
            [0.08, 0.02],
            [0.02, 0.02],
            [0.02, 0.06],
            [0.0, 0.06],
        ];
        Polygon {
            vertices_m: l.iter().map(|[x, y]| [x - 0.04, y - 0.03]).collect(),
        }
    }

    /// A lopsided triangle 80 mm wide and 40 mm high with a notch 15 mm wide and deep cut into
    /// its base (vertices in 5 mm units: base (0, 0)-(16, 0), apex (5, 8), the notch from x = 6
    /// to 9 and 3 deep; centred on (7, 3)). No two of its sides face each other closely enough
    /// for a two-finger squeezing grasp at mu = 0.2 (their inward normals are at least 32
    /// degrees from opposite, the cones' sum 22.6), and the notch's walls face away from each
    /// other: two fingers can only open inside the notch. The grasp tracker's expansion-grasp
    /// example.
    pub fn notched_triangle() -> Self {
        let units = [
            [0.0, 0.0],
            [6.0, 0.0],
            [6.0, 3.0],
            [9.0, 3.0],
            [9.0, 0.0],
            [16.0, 0.0],
            [5.0, 8.0],
        ];
        Polygon {
            vertices_m: units
                .iter()
                .map(|[x, y]| [(x - 7.0) * 0.005, (y - 3.0) * 0.005])
                .collect(),
        }
    }

    pub fn vertices_m(&self) -> &[[f64; 2]] {
        &self.vertices_m
    }

    /// Enclosed area (shoelace), m^2.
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn polygons_are_checked() {
        assert_eq!(
            Polygon::new(vec![[0.0, 0.0], [1.0, 0.0]]),
            Err(ShapeError::TooFewVertices(2))
        );
        assert_eq!(
            Polygon::new(vec![[0.0, 0.0], [1.0, f64::NAN], [0.0, 1.0]]),
            Err(ShapeError::NotFinite(1))
        );
        assert_eq!(
            Polygon::new(vec![[0.0, 0.0], [1.0, 0.0], [2.0, 0.0]]),
            Err(ShapeError::NoArea)
        );
        assert!(Polygon::ellipse(0.0, 1.0, 8).is_err());
    }

    #[test]
    fn areas_match_the_closed_forms() {
        let ellipse = Polygon::ellipse(0.02, 0.06, CURVE_SEGMENTS).unwrap();
        assert_eq!(ellipse, Polygon::default());
        let exact = std::f64::consts::PI * 0.02 * 0.06;
        assert!((ellipse.area_m2() - exact).abs() < 1e-4 * exact);
        // The L: an 8 x 2 cm bar and a 2 x 4 cm arm.
        assert!((Polygon::l_bracket().area_m2() - (0.0016 + 0.0008)).abs() < 1e-12);
    }

    #[test]
    fn shapes_parse_with_their_kind() {
        #[derive(serde::Deserialize)]
        struct Doc {
            shape: Shape,
        }
        let doc: Doc =
            toml::from_str("shape = { kind = \"ellipse\", a_m = 0.02, b_m = 0.06 }").unwrap();
        assert_eq!(doc.shape, Shape::default());
        let doc: Doc = toml::from_str("shape = { kind = \"l_bracket\" }").unwrap();
        assert_eq!(doc.shape, Shape::LBracket);
        assert!(
            toml::from_str::<Doc>("shape = { kind = \"ellipse\", a_m = 1, b_m = 1, c = 1 }")
                .is_err()
        );
        assert!(toml::from_str::<Doc>("shape = { kind = \"blob\" }").is_err());
        let bad = Shape::Ellipse {
            a_m: -1.0,
            b_m: 1.0,
        };
        assert_eq!(
            bad.validate("world.object.shape").unwrap_err().key,
            "world.object.shape.a_m"
        );
    }
}
