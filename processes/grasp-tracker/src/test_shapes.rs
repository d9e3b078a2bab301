//! Shapes shared by the unit tests: the L bracket, a notched triangle and pixel-like contours
//! of polygons.

#![allow(clippy::unwrap_used)]

use crate::geometry::Point;

/// camera-ingest's concave example in units: an L 8 x 6 with arms 2 wide.
const L_UNITS: [Point; 6] = [
    [0.0, 0.0],
    [8.0, 0.0],
    [8.0, 2.0],
    [2.0, 2.0],
    [2.0, 6.0],
    [0.0, 6.0],
];

/// The L's vertices, `unit_px` px per unit, rotated by `angle_rad` about its corner (0, 0),
/// then moved by `offset`.
pub(crate) fn l_shape(unit_px: f64, angle_rad: f64, offset: Point) -> Vec<Point> {
    place(&L_UNITS, unit_px, angle_rad, offset)
}

/// `dexpipe_world::Polygon::notched_triangle` in its 5 mm units (centred: the notch's walls at
/// x = -1 and 2, its floor at y = 0, the base at y = -3).
pub(crate) fn notched_triangle_units() -> Vec<Point> {
    dexpipe_world::Polygon::notched_triangle()
        .vertices_m()
        .iter()
        .map(|[x, y]| [x / 0.005, y / 0.005])
        .collect()
}

/// The expansion grasp across the notch, halfway up its walls, units.
pub(crate) const NOTCH_WALLS_UNITS: [Point; 2] = [[-1.0, -1.5], [2.0, -1.5]];

/// [`notched_triangle_units`], `unit_px` px per unit, rotated by `angle_rad` about (0, 0),
/// then moved by `offset`.
pub(crate) fn notched_triangle(unit_px: f64, angle_rad: f64, offset: Point) -> Vec<Point> {
    place(&notched_triangle_units(), unit_px, angle_rad, offset)
}

/// `units` scaled by `unit_px`, rotated by `angle_rad` about (0, 0), then moved by `offset`.
pub(crate) fn place(units: &[Point], unit_px: f64, angle_rad: f64, offset: Point) -> Vec<Point> {
    let (s, c) = angle_rad.sin_cos();
    units
        .iter()
        .map(|[x, y]| {
            let (x, y) = (x * unit_px, y * unit_px);
            [c * x - s * y + offset[0], s * x + c * y + offset[1]]
        })
        .collect()
}

/// The border of a closed polygon sampled at `step_px` (at most), not rounded.
pub(crate) fn densify(vertices: &[Point], step_px: f64) -> Vec<Point> {
    let mut out = Vec::new();
    for (i, a) in vertices.iter().enumerate() {
        let b = vertices[(i + 1) % vertices.len()];
        let n = ((b[0] - a[0]).hypot(b[1] - a[1]) / step_px).ceil().max(1.0) as usize;
        for k in 0..n {
            let t = k as f64 / n as f64;
            out.push([a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1])]);
        }
    }
    out
}

/// The border of a closed polygon sampled at <= 1 px steps, rounded to integer pixels,
/// consecutive duplicates removed, started at the raster-first pixel (smallest y, then
/// smallest x): like a border-following result.
pub(crate) fn rasterise(vertices: &[Point]) -> Vec<Point> {
    let mut out: Vec<Point> = Vec::new();
    for p in densify(vertices, 1.0) {
        let p = [p[0].round(), p[1].round()];
        if out.last() != Some(&p) {
            out.push(p);
        }
    }
    while out.len() > 1 && out.first() == out.last() {
        out.pop();
    }
    let start = (0..out.len())
        .min_by(|&i, &j| {
            (out[i][1], out[i][0])
                .partial_cmp(&(out[j][1], out[j][0]))
                .unwrap()
        })
        .unwrap();
    out.rotate_left(start);
    out
}
