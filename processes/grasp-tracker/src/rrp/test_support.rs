//! Shapes, their pixel contours under a pose, and distances shared by the unit tests of
//! the `rrp` files.

use std::f64::consts::PI;

use dexpipe_world::geometry::point::distance;

use super::{Point, Similarity};

pub(super) const CENTER: Point = [320.0, 240.0];

/// L polygon (unit 18 px), centroid at CENTER.
pub(super) fn l_shape() -> Vec<Point> {
    crate::test_shapes::l_shape(18.0, 0.0, [CENTER[0] - 54.0, CENTER[1] - 36.0])
}

/// 1:3 ellipse (semi-axes 90 x 30 px, tilted 15 deg), dense polyline.
pub(super) fn ellipse(a: f64, b: f64) -> Vec<Point> {
    let tilt = 15f64.to_radians();
    (0..2000)
        .map(|i| {
            let t = 2.0 * PI * i as f64 / 2000.0;
            let (x, y) = (a * t.cos(), b * t.sin());
            [
                CENTER[0] + x * tilt.cos() - y * tilt.sin(),
                CENTER[1] + x * tilt.sin() + y * tilt.cos(),
            ]
        })
        .collect()
}

/// Pixel contour of the closed boundary mapped by `pose`: 1 px arc-length steps,
/// rounded to integers, duplicates removed, started at the raster-first pixel.
pub(super) fn raster(boundary: &[Point], pose: &Similarity) -> Vec<Point> {
    let mapped: Vec<Point> = boundary.iter().map(|p| pose.apply(*p)).collect();
    let out = crate::test_shapes::rasterise(&mapped);
    for w in out.windows(2) {
        assert!((w[0][0] - w[1][0]).abs() <= 1.0 && (w[0][1] - w[1][1]).abs() <= 1.0);
    }
    out
}

/// Largest distance between two poses over the given points.
pub(super) fn pose_err(a: &Similarity, b: &Similarity, pts: &[Point]) -> f64 {
    pts.iter()
        .map(|p| distance(a.apply(*p), b.apply(*p)))
        .fold(0.0, f64::max)
}
