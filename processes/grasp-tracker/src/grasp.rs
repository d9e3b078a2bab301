//! Grasps and their descriptions (thesis sec. 3.3.1): location, RRP and relative coordinates,
//! the grasp type, the object and the gripper.

use crate::geometry::{
    add_scaled, cross, dot, nearest_on_contour, norm, sub, ContourMoments, Point,
};
use crate::rrp::RrpCoord;
use crate::TrackError;

/// Most fingers a grasp has (the capacity of `grasp/tracked`; the node asserts that they agree).
pub const MAX_FINGERS: usize = 4;

/// Type of grasp (thesis sec. 3.3.1).
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum GraspKind {
    /// Executed by closing the fingers around the object.
    Squeezing,
    /// Executed by opening the fingers (inside a slot of the object).
    Expansion,
}

/// The grasp points on one contour, px.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Grasp {
    points_px: [Point; MAX_FINGERS],
    len: usize,
    /// The type of grasp.
    pub kind: GraspKind,
}

impl Grasp {
    /// A grasp of 2 to [`MAX_FINGERS`] finite points.
    pub fn new(points_px: &[Point], kind: GraspKind) -> Result<Self, TrackError> {
        if !(2..=MAX_FINGERS).contains(&points_px.len()) {
            return Err(TrackError::Grasp(format!(
                "{} points; a grasp has 2 to {MAX_FINGERS}",
                points_px.len()
            )));
        }
        if !points_px.iter().flatten().all(|v| v.is_finite()) {
            return Err(TrackError::Grasp("a grasp point is not finite".into()));
        }
        let mut all = [[0.0; 2]; MAX_FINGERS];
        all[..points_px.len()].copy_from_slice(points_px);
        Ok(Self {
            points_px: all,
            len: points_px.len(),
            kind,
        })
    }

    /// The grasp points, px, one per finger.
    pub fn points_px(&self) -> &[Point] {
        &self.points_px[..self.len]
    }

    /// Number of fingers.
    pub fn fingers(&self) -> usize {
        self.len
    }

    pub(crate) fn with_points(&self, points_px: &[Point]) -> Self {
        let mut g = *self;
        g.points_px[..self.len].copy_from_slice(&points_px[..self.len]);
        g
    }
}

/// Location coordinates of a grasp point: the contour and the index of the contour point.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
pub struct LocationCoord {
    /// Index of the contour (0: the external contour).
    pub contour: usize,
    /// Index of the point within the contour.
    pub point: usize,
}

/// Relative coordinates of a two-finger grasp (thesis sec. 3.3.1, Fig. 3.5), invariant under
/// image-plane translation, rotation about the optical axis and scale.
///
/// Distances are normalised by `sqrt(area)`: the thesis writes "normalised using the area",
/// but a length divided by an area scales as `1/s` under a scale change `s` and is not
/// invariant; divided by `sqrt(area)` it is.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct RelativeCoords {
    /// Signed distance from the centroid, along the `I_min` axis, of the grasp line's
    /// intersection with that axis, over `sqrt(area)`.
    pub d_c: f64,
    /// Angle from the `I_min` axis to the grasp line (from finger 1 to finger 2), degrees.
    pub alpha_m_deg: f64,
    /// Signed distance of each grasp point from the intersection, along the grasp line, over
    /// `sqrt(area)`.
    pub d: [f64; 2],
}

/// The full description of a grasp on a contour.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct GraspDescription {
    /// Type of grasp.
    pub kind: GraspKind,
    /// Index of the object in the image (0: the selected object).
    pub object: usize,
    /// Index of the gripper the grasp is for.
    pub gripper: usize,
    /// Location coordinates of every point.
    pub location: Vec<LocationCoord>,
    /// RRP coordinates of every point, when reference points were given.
    pub rrp: Vec<RrpCoord>,
    /// Relative coordinates (two-finger grasps whose line is not parallel to `I_min`).
    pub relative: Option<RelativeCoords>,
}

impl GraspDescription {
    /// Describes `grasp` on `contour` (the external contour, index 0), with RRP coordinates
    /// against `reference_points` (e.g. samples of the tracked B-spline; empty: none).
    pub fn of(
        grasp: &Grasp,
        contour: &[Point],
        moments: &ContourMoments,
        reference_points: &[Point],
        gripper: usize,
    ) -> Self {
        let location = grasp
            .points_px()
            .iter()
            .filter_map(|&p| nearest_on_contour(contour, p))
            .map(|(pos, _)| LocationCoord {
                contour: 0,
                point: if pos.t > 0.5 {
                    (pos.segment + 1) % contour.len()
                } else {
                    pos.segment
                },
            })
            .collect();
        let rrp = if reference_points.len() >= 3 {
            grasp
                .points_px()
                .iter()
                .filter_map(|&p| crate::rrp::rrp_of(p, reference_points))
                .collect()
        } else {
            Vec::new()
        };
        Self {
            kind: grasp.kind,
            object: 0,
            gripper,
            location,
            rrp,
            relative: RelativeCoords::of(grasp, moments, moments.major_axis_rad),
        }
    }
}

/// The principal frame of a view: centroid, signed `I_min` direction and `sqrt(area)`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Frame {
    pub centroid_px: Point,
    pub axis_rad: f64,
    pub scale_px: f64,
}

impl Frame {
    pub fn new(m: &ContourMoments, axis_rad: f64) -> Self {
        Self {
            centroid_px: m.centroid_px,
            axis_rad,
            scale_px: m.scale_px(),
        }
    }

    /// The point in the normalised principal frame.
    pub fn frame_of(&self, p: Point) -> Point {
        let (s, c) = self.axis_rad.sin_cos();
        let d = sub(p, self.centroid_px);
        [
            (c * d[0] + s * d[1]) / self.scale_px,
            (-s * d[0] + c * d[1]) / self.scale_px,
        ]
    }

    /// The image point of a point of the normalised principal frame.
    pub fn image_of(&self, q: Point) -> Point {
        let (s, c) = self.axis_rad.sin_cos();
        [
            self.centroid_px[0] + self.scale_px * (c * q[0] - s * q[1]),
            self.centroid_px[1] + self.scale_px * (s * q[0] + c * q[1]),
        ]
    }
}

impl RelativeCoords {
    /// The relative coordinates of a two-finger grasp in the view of `moments`, with the
    /// `I_min` axis pointing along `axis_rad`; `None` for other grasps and for a grasp line
    /// parallel to the axis (no intersection).
    pub fn of(grasp: &Grasp, moments: &ContourMoments, axis_rad: f64) -> Option<Self> {
        let [p1, p2] = match grasp.points_px() {
            [a, b] => [*a, *b],
            _ => return None,
        };
        let frame = Frame::new(moments, axis_rad);
        let g = sub(p2, p1);
        let len = norm(g);
        let u = [axis_rad.cos(), axis_rad.sin()];
        if len <= 0.0 {
            return None;
        }
        let g = [g[0] / len, g[1] / len];
        let denom = cross(u, g);
        if denom.abs() < 1e-3 {
            return None;
        }
        // centroid + lambda u = p1 + mu g
        let lambda = cross(sub(p1, frame.centroid_px), g) / denom;
        let x = add_scaled(frame.centroid_px, u, lambda);
        let alpha = (g[1].atan2(g[0]) - axis_rad).to_degrees();
        Some(Self {
            d_c: lambda / frame.scale_px,
            alpha_m_deg: wrap_deg(alpha),
            d: [
                dot(sub(p1, x), g) / frame.scale_px,
                dot(sub(p2, x), g) / frame.scale_px,
            ],
        })
    }

    /// The grasp points these coordinates give in a view with principal frame `frame`.
    pub(crate) fn apply(&self, frame: &Frame) -> [Point; 2] {
        let u = [frame.axis_rad.cos(), frame.axis_rad.sin()];
        let x = add_scaled(frame.centroid_px, u, self.d_c * frame.scale_px);
        let beta = frame.axis_rad + self.alpha_m_deg.to_radians();
        let g = [beta.cos(), beta.sin()];
        [
            add_scaled(x, g, self.d[0] * frame.scale_px),
            add_scaled(x, g, self.d[1] * frame.scale_px),
        ]
    }
}

fn wrap_deg(a: f64) -> f64 {
    let w = (a + 180.0).rem_euclid(360.0) - 180.0;
    if w == -180.0 {
        180.0
    } else {
        w
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]

    use super::*;
    use crate::test_shapes::l_shape;

    #[test]
    fn relative_coordinates_are_invariant_under_similarities() {
        let a = l_shape(20.0, 0.0, [100.0, 100.0]);
        let ma = ContourMoments::of(&a).unwrap();
        let grasp = Grasp::new(&[[200.0, 100.0], [200.0, 140.0]], GraspKind::Squeezing).unwrap();
        let rel = RelativeCoords::of(&grasp, &ma, ma.major_axis_rad).unwrap();
        let (angle, scale, offset) = (0.7f64, 1.6, [300.0, 50.0]);
        let b = l_shape(20.0 * scale, angle, offset);
        let mb = ContourMoments::of(&b).unwrap();
        let frame = Frame::new(&mb, mb.major_axis_rad);
        let moved = rel.apply(&frame);
        let (s, c) = angle.sin_cos();
        for (p, q) in grasp.points_px().iter().zip(moved) {
            let (x, y) = ((p[0] - 100.0) * scale, (p[1] - 100.0) * scale);
            let truth = [c * x - s * y + offset[0], s * x + c * y + offset[1]];
            assert!(
                crate::geometry::distance_px(truth, q) < 1e-9,
                "{truth:?} {q:?}"
            );
        }
        let again = RelativeCoords::of(
            &Grasp::new(&moved, GraspKind::Squeezing).unwrap(),
            &mb,
            mb.major_axis_rad,
        )
        .unwrap();
        assert!(
            (again.d_c - rel.d_c).abs() < 1e-12
                && (again.alpha_m_deg - rel.alpha_m_deg).abs() < 1e-9
        );
        // The frame form agrees.
        let fa = Frame::new(&ma, ma.major_axis_rad);
        let q = fa.frame_of(grasp.points_px()[0]);
        assert!(crate::geometry::distance_px(frame.image_of(q), moved[0]) < 1e-9);
    }

    #[test]
    fn descriptions_name_contour_points() {
        let a = l_shape(20.0, 0.0, [100.0, 100.0]);
        let m = ContourMoments::of(&a).unwrap();
        let grasp = Grasp::new(&[[260.0, 100.0], [260.0, 140.0]], GraspKind::Squeezing).unwrap();
        let d = GraspDescription::of(&grasp, &a, &m, &a, 0);
        assert_eq!(d.location.len(), 2);
        assert_eq!(d.rrp.len(), 2);
        assert!(d.relative.is_some());
        assert!(Grasp::new(&[[0.0, 0.0]], GraspKind::Squeezing).is_err());
        assert!(Grasp::new(&[[0.0, f64::NAN], [1.0, 1.0]], GraspKind::Squeezing).is_err());
    }
}
