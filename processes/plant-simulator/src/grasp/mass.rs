//! Mass properties of a simple polygon of uniform density: area, centroid and the polar
//! moment of inertia about the centroid, for a given mass.
//!
//! With the vertices `p_i` (either orientation) and `c_i = p_i x p_{i+1}`, Green's theorem
//! gives the signed area `A = 1/2 sum c_i`, the centroid `1/(6A) sum (p_i + p_{i+1}) c_i`, and
//! the second moments of area about the origin
//! `Iyy = 1/12 sum (x_i^2 + x_i x_{i+1} + x_{i+1}^2) c_i` and `Ixx` likewise in y. The polar moment about the centroid is `J = Ixx + Iyy - A |c|^2`;
//! the mass moment is `m J / A` (the orientation's sign cancels in the ratio). The sums run on
//! vertices shifted by the first one, which keeps them accurate far from the origin.
//! The polygon is assumed simple (not self-intersecting); that is not checked.

use super::error::{positive, GraspError};
use super::pose::Vec2;

/// Mass properties of a planar rigid body.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MassProperties {
    /// Area, m^2.
    pub area_m2: f64,
    /// Centroid (centre of mass), in the frame of the vertices, m.
    pub centroid_m: Vec2,
    /// Mass, kg.
    pub mass_kg: f64,
    /// Polar moment of inertia about the centroid (about the plane's normal), kg m^2.
    pub inertia_kg_m2: f64,
}

/// The mass properties of the simple polygon `vertices_m` (m, either orientation, not closed:
/// the last vertex joins the first) with `mass_kg` spread uniformly over its area.
pub fn polygon_mass_properties(
    vertices_m: &[Vec2],
    mass_kg: f64,
) -> Result<MassProperties, GraspError> {
    positive("mass_kg", mass_kg)?;
    if vertices_m.len() < 3 {
        return Err(GraspError::InvalidPolygon {
            reason: "needs at least 3 vertices",
        });
    }
    if !vertices_m
        .iter()
        .all(|v| v[0].is_finite() && v[1].is_finite())
    {
        return Err(GraspError::InvalidPolygon {
            reason: "a vertex is not finite",
        });
    }
    let o = vertices_m[0];
    let n = vertices_m.len();
    let (mut a2, mut cx, mut cy, mut jxx, mut jyy) = (0.0, 0.0, 0.0, 0.0, 0.0);
    let (mut min, mut max) = (o, o);
    for i in 0..n {
        let p = vertices_m[i];
        let q = vertices_m[(i + 1) % n];
        for k in 0..2 {
            min[k] = min[k].min(p[k]);
            max[k] = max[k].max(p[k]);
        }
        let (px, py) = (p[0] - o[0], p[1] - o[1]);
        let (qx, qy) = (q[0] - o[0], q[1] - o[1]);
        let c = px * qy - qx * py;
        a2 += c;
        cx += (px + qx) * c;
        cy += (py + qy) * c;
        jyy += (px * px + px * qx + qx * qx) * c;
        jxx += (py * py + py * qy + qy * qy) * c;
    }
    let extent = (max[0] - min[0]).max(max[1] - min[1]);
    if a2.is_nan() || a2.abs() <= 1e-12 * extent * extent {
        return Err(GraspError::InvalidPolygon {
            reason: "has no area (fewer than 3 distinct, non-collinear vertices)",
        });
    }
    let area_signed = 0.5 * a2;
    let c_rel = [cx / (3.0 * a2), cy / (3.0 * a2)];
    // Polar second moment about the shifted origin, divided by the signed area: the
    // orientation's sign cancels.
    let j_origin_per_area = (jxx + jyy) / 12.0 / area_signed;
    let j_centroid_per_area = j_origin_per_area - (c_rel[0] * c_rel[0] + c_rel[1] * c_rel[1]);
    Ok(MassProperties {
        area_m2: area_signed.abs(),
        centroid_m: [c_rel[0] + o[0], c_rel[1] + o[1]],
        mass_kg,
        inertia_kg_m2: mass_kg * j_centroid_per_area,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rel(a: f64, b: f64) -> f64 {
        ((a - b) / b).abs()
    }

    #[test]
    fn rectangle_matches_the_closed_form_in_either_orientation() {
        let (w, h, m) = (0.06, 0.02, 0.25);
        let (x0, y0) = (1.5, -0.7); // far from the origin
        let ccw = vec![[x0, y0], [x0 + w, y0], [x0 + w, y0 + h], [x0, y0 + h]];
        let mut cw = ccw.clone();
        cw.reverse();
        for vertices in [ccw, cw] {
            let p = polygon_mass_properties(&vertices, m).expect("rectangle");
            assert!(rel(p.area_m2, w * h) < 1e-12, "area {}", p.area_m2);
            assert!((p.centroid_m[0] - (x0 + w / 2.0)).abs() < 1e-14);
            assert!((p.centroid_m[1] - (y0 + h / 2.0)).abs() < 1e-14);
            let i = m * (w * w + h * h) / 12.0;
            assert!(
                rel(p.inertia_kg_m2, i) < 1e-10,
                "{} vs {i}",
                p.inertia_kg_m2
            );
            assert_eq!(p.mass_kg, m);
        }
    }

    #[test]
    fn thesis_ellipse_matches_the_closed_form() {
        // x = s cos t, y = 3 s sin t (thesis ch. 1, Example 1), a = s, b = 3 s.
        let (s, m, n) = (0.02, 0.1, 4096);
        let (a, b) = (s, 3.0 * s);
        let vertices: Vec<Vec2> = (0..n)
            .map(|i| {
                let t = 2.0 * std::f64::consts::PI * i as f64 / n as f64;
                [0.3 + a * t.cos(), -0.2 + b * t.sin()]
            })
            .collect();
        let p = polygon_mass_properties(&vertices, m).expect("ellipse");
        // The inscribed polygon's area and moment fall short by about (2 pi / n)^2 / 6 = 4e-7.
        assert!(rel(p.area_m2, std::f64::consts::PI * a * b) < 1e-6);
        assert!((p.centroid_m[0] - 0.3).abs() < 1e-12);
        assert!((p.centroid_m[1] + 0.2).abs() < 1e-12);
        let i = m * (a * a + b * b) / 4.0;
        assert!(rel(p.inertia_kg_m2, i) < 2e-6, "{} vs {i}", p.inertia_kg_m2);
    }

    #[test]
    fn degenerate_inputs_are_refused() {
        let line = [[0.0, 0.0], [1.0, 1.0], [2.0, 2.0]];
        assert!(matches!(
            polygon_mass_properties(&line, 1.0),
            Err(GraspError::InvalidPolygon { .. })
        ));
        assert!(matches!(
            polygon_mass_properties(&line[..2], 1.0),
            Err(GraspError::InvalidPolygon { .. })
        ));
        let tri = [[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]];
        assert!(matches!(
            polygon_mass_properties(&tri, 0.0),
            Err(GraspError::InvalidParameter { .. })
        ));
        let bad = [[0.0, 0.0], [f64::NAN, 0.0], [0.0, 1.0]];
        assert!(polygon_mass_properties(&bad, 1.0).is_err());
    }
}
