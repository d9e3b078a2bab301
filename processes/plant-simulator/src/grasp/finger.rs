//! A finger of the hand: the chapter 4 actuator (thesis eq. 4.3, `m x'' = u - f_c`, with the
//! Kelvin-Voigt contact of eq. 4.4 or its unilateral variant) moving along a closing axis
//! fixed in the world, plus the tangential spring of its friction.
//!
//! The axis is placed by a pre-shape given in the object frame (a point on or near the
//! boundary and an inward unit direction, from the planned contact), mapped to the world at
//! the object's pose when the pre-shape is commanded. The finger reaches it at bounded linear
//! and angular speeds, lifted clear of the object (it touches nothing on the way), and arrives
//! retracted by a stand-off with zero velocity; from then on it closes along the axis under
//! the actuator force command. Its position `s` is measured along the axis from the axis
//! origin (the planned contact point), positive inward.
//!
//! A slide moves the axis to a new pre-shape at the same bounded speeds without lifting: the
//! finger stays under its actuator command and in contact, and the plant shifts the tip along
//! the moving axis so that its penetration stays what it was (see [`super::plant`]). The
//! fingertip rolls: its contact point moves along the boundary without slipping on it and
//! carries its friction spring's stretch along, so a slide transmits the friction it did
//! before and drags nothing (a modelling choice: a sliding tip would drag the object with
//! `mu f_n` that no allocation accounts for).

use super::body::RigidObject;
use super::error::{invalid, non_negative, positive, GraspError};
use super::friction::TangentialModel;
use super::polygon::AxisHint;
use super::pose::{cross, dot, finite, norm, sub, Pose2, Rot2, Vec2};
use crate::contact::{ContactKind, ContactModel};

/// How far a given contact point may lie from the boundary, m.
pub const BOUNDARY_TOLERANCE_M: f64 = 1e-3;

/// How far a commanded pre-shape's point may lie from the boundary, m: the point comes from a
/// contact planned on a vision-made contour, which is off the true boundary by the contour's
/// error (more than a millimetre while the camera is still far), and the finger closes along
/// the axis until it touches wherever the axis meets the boundary.
pub const PRESHAPE_TOLERANCE_M: f64 = 5e-3;

/// How far a given normal or direction may be from unit length.
pub const UNIT_TOLERANCE: f64 = 1e-6;

/// The physical parameters of one finger.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FingerParams {
    /// Moving mass along the closing axis, kg (> 0).
    pub mass_kg: f64,
    /// Normal contact: Kelvin-Voigt or unilateral, on the penetration along the axis.
    pub contact: ContactModel,
    /// Tangential spring-damper of the friction law.
    pub tangential: TangentialModel,
}

impl FingerParams {
    /// The thesis's sec. 4.6 example in SI units: unit mass (1000 kg with x in mm), 10 N/mm
    /// (1e4 N/m) and 0.3 N s/mm (300 N s/m), unilateral; the tangential spring-damper has the
    /// same stiffness and damping as the normal one.
    pub fn thesis_default() -> Self {
        Self {
            mass_kg: 1000.0,
            contact: ContactModel {
                stiffness_n_per_m: 1e4,
                damping_ns_per_m: 300.0,
                kind: ContactKind::Unilateral,
            },
            tangential: TangentialModel {
                stiffness_n_per_m: 1e4,
                damping_ns_per_m: 300.0,
            },
        }
    }

    pub(crate) fn validate(&self, field: &str) -> Result<(), GraspError> {
        positive(&format!("{field}.mass_kg"), self.mass_kg)?;
        positive(
            &format!("{field}.contact.stiffness_n_per_m"),
            self.contact.stiffness_n_per_m,
        )?;
        non_negative(
            &format!("{field}.contact.damping_ns_per_m"),
            self.contact.damping_ns_per_m,
        )?;
        self.tangential.validate(&format!("{field}.tangential"))
    }
}

/// Where a finger is to close, in the object frame (from the planned contact).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PreShape {
    /// A point on or near the boundary (within [`PRESHAPE_TOLERANCE_M`] for a command,
    /// [`BOUNDARY_TOLERANCE_M`] for a given contact), object frame, m.
    pub point_m: Vec2,
    /// The closing direction, a unit vector into the object, object frame.
    pub inward_direction: Vec2,
}

impl PreShape {
    /// Checks the point is within `tolerance_m` of `object`'s boundary and the direction is a
    /// unit vector pointing into the object there; `index` names the contact.
    pub(crate) fn validate(
        &self,
        object: &RigidObject,
        index: usize,
        tolerance_m: f64,
    ) -> Result<(), GraspError> {
        if !(finite(self.point_m) && finite(self.inward_direction)) {
            return Err(invalid(
                format!("contacts[{index}]"),
                "point and direction must be finite",
            ));
        }
        let length = norm(self.inward_direction);
        if (length - 1.0).abs() > UNIT_TOLERANCE {
            return Err(GraspError::NormalNotUnit {
                contact: index,
                norm: length,
            });
        }
        let p = object.object_to_centroid_frame(self.point_m);
        let b = object.polygon.closest_boundary_point(p);
        if b.distance_m > tolerance_m {
            return Err(GraspError::PointOffBoundary {
                contact: index,
                distance_m: b.distance_m,
                limit_m: tolerance_m,
            });
        }
        if dot(self.inward_direction, object.polygon.inward_normal(b.edge)) <= 0.0 {
            return Err(GraspError::NormalNotInward { contact: index });
        }
        Ok(())
    }
}

/// How a finger moves to a new pre-shape (or slides); also the plant's settings table
/// `[preshape]`.
#[derive(Debug, Clone, Copy, PartialEq, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PreShapeMotion {
    /// Largest speed of the axis origin and of the tip along it, m/s (> 0, default 0.1).
    pub speed_m_per_s: f64,
    /// Largest turning rate of the axis, rad/s (> 0, default 2).
    pub angular_speed_rad_per_s: f64,
    /// How far outside the planned point the tip arrives, m (>= 0, default 0.002).
    pub standoff_m: f64,
}

impl Default for PreShapeMotion {
    fn default() -> Self {
        Self {
            speed_m_per_s: 0.1,
            angular_speed_rad_per_s: 2.0,
            standoff_m: 2e-3,
        }
    }
}

impl PreShapeMotion {
    /// Both speeds finite and positive, the stand-off finite and non-negative.
    pub fn validate(&self) -> Result<(), GraspError> {
        positive("preshape.speed_m_per_s", self.speed_m_per_s)?;
        positive(
            "preshape.angular_speed_rad_per_s",
            self.angular_speed_rad_per_s,
        )?;
        non_negative("preshape.standoff_m", self.standoff_m)
    }
}

/// A finger's closing axis in the world: the tip is at `origin + s direction`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ClosingAxis {
    /// Origin (the planned contact point when the axis was placed), world, m.
    pub origin_world_m: Vec2,
    /// Unit closing direction, world.
    pub direction_world: Vec2,
}

impl ClosingAxis {
    /// The axis of `preshape` with the object at `world_from_object`.
    pub fn from_preshape(world_from_object: &Pose2, preshape: &PreShape) -> Self {
        Self {
            origin_world_m: world_from_object.transform_point(preshape.point_m),
            direction_world: world_from_object.rotate(preshape.inward_direction),
        }
    }
}

/// The axis a fraction `w` (0 to 1) of the way from `from` to `to`, turning by `turn_rad`:
/// the origin on the straight line, the direction turned at a constant rate.
fn axis_between(from: &ClosingAxis, to: &ClosingAxis, turn_rad: f64, w: f64) -> ClosingAxis {
    let o0 = from.origin_world_m;
    let o1 = to.origin_world_m;
    ClosingAxis {
        origin_world_m: [o0[0] + w * (o1[0] - o0[0]), o0[1] + w * (o1[1] - o0[1])],
        direction_world: Rot2::new(w * turn_rad).apply(from.direction_world),
    }
}

/// The signed angle from `from`'s direction to `to`'s, rad.
fn turn_between(from: &ClosingAxis, to: &ClosingAxis) -> f64 {
    let (d0, d1) = (from.direction_world, to.direction_world);
    cross(d0, d1).atan2(dot(d0, d1))
}

/// A slide of the axis along the boundary in progress.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Slide {
    from: ClosingAxis,
    to: ClosingAxis,
    turn_rad: f64,
    elapsed_s: f64,
    duration_s: f64,
}

/// A move to a new axis in progress.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Transit {
    from: ClosingAxis,
    to: ClosingAxis,
    from_position_m: f64,
    to_position_m: f64,
    turn_rad: f64,
    elapsed_s: f64,
    duration_s: f64,
}

/// One finger's state.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct FingerState {
    pub(crate) params: FingerParams,
    pub(crate) axis: ClosingAxis,
    /// Tip position along the axis, m.
    pub(crate) position_m: f64,
    /// Tip velocity along the axis, m/s.
    pub(crate) velocity_m_per_s: f64,
    /// A pre-shape move, while the finger is lifted clear of the object.
    pub(crate) transit: Option<Transit>,
    /// A slide, while the finger keeps its contact.
    pub(crate) slide: Option<Slide>,
    /// Velocity of the axis origin while it slides, world, m/s (0 otherwise).
    pub(crate) axis_velocity_m_per_s: Vec2,
    /// The friction anchor, a material point of the object relative to its centroid
    /// (object-frame axes); `None` out of contact.
    pub(crate) anchor_m: Option<Vec2>,
    /// Total slip of the contact so far (distance the anchor was moved), m.
    pub(crate) slip_m: f64,
    /// The friction spring's stretch at the last evaluation, m: a sliding (rolling) fingertip
    /// carries it along with its moving contact point.
    pub(crate) stretch_m: f64,
    /// Where the axis crossed the boundary last time.
    pub(crate) hint: AxisHint,
}

impl FingerState {
    pub(crate) fn new(
        params: FingerParams,
        axis: ClosingAxis,
        position_m: f64,
        velocity_m_per_s: f64,
    ) -> Self {
        Self {
            params,
            axis,
            position_m,
            velocity_m_per_s,
            transit: None,
            slide: None,
            axis_velocity_m_per_s: [0.0; 2],
            anchor_m: None,
            slip_m: 0.0,
            stretch_m: 0.0,
            hint: AxisHint::default(),
        }
    }

    /// Whether a transit or a slide runs.
    pub(crate) fn moving(&self) -> bool {
        self.transit.is_some() || self.slide.is_some()
    }

    /// Starts the move to `to`; the finger lets go of the object (a slide in progress ends).
    pub(crate) fn start_transit(&mut self, to: ClosingAxis, motion: &PreShapeMotion) {
        let from = self.axis;
        let turn_rad = turn_between(&from, &to);
        let to_position_m = -motion.standoff_m;
        let travel_m = norm(sub(to.origin_world_m, from.origin_world_m))
            .max((to_position_m - self.position_m).abs());
        let duration_s =
            (travel_m / motion.speed_m_per_s).max(turn_rad.abs() / motion.angular_speed_rad_per_s);
        self.transit = Some(Transit {
            from,
            to,
            from_position_m: self.position_m,
            to_position_m,
            turn_rad,
            elapsed_s: 0.0,
            duration_s,
        });
        self.velocity_m_per_s = 0.0;
        self.anchor_m = None;
        self.slide = None;
        self.axis_velocity_m_per_s = [0.0; 2];
    }

    /// Starts the slide to `to` at the bounded speeds of `motion` (its stand-off does not
    /// apply: the finger keeps its contact); a transit in progress ends where it is.
    pub(crate) fn start_slide(&mut self, to: ClosingAxis, motion: &PreShapeMotion) {
        let from = self.axis;
        let turn_rad = turn_between(&from, &to);
        let travel_m = norm(sub(to.origin_world_m, from.origin_world_m));
        let duration_s =
            (travel_m / motion.speed_m_per_s).max(turn_rad.abs() / motion.angular_speed_rad_per_s);
        self.transit = None;
        self.slide = Some(Slide {
            from,
            to,
            turn_rad,
            elapsed_s: 0.0,
            duration_s,
        });
    }

    /// Advances a slide by `h` seconds and returns the new axis (`None` if not sliding). The
    /// caller shifts the tip along it to keep the penetration.
    pub(crate) fn advance_slide(&mut self, h: f64) -> Option<ClosingAxis> {
        let mut s = self.slide?;
        s.elapsed_s += h;
        let before = self.axis.origin_world_m;
        if s.elapsed_s >= s.duration_s {
            self.axis = s.to;
            self.slide = None;
        } else {
            self.axis = axis_between(&s.from, &s.to, s.turn_rad, s.elapsed_s / s.duration_s);
            self.slide = Some(s);
        }
        self.axis_velocity_m_per_s = if self.slide.is_some() {
            let moved = sub(self.axis.origin_world_m, before);
            [moved[0] / h, moved[1] / h]
        } else {
            [0.0; 2]
        };
        Some(self.axis)
    }

    /// Advances a move by `h` seconds (nothing if not moving).
    pub(crate) fn advance_transit(&mut self, h: f64) {
        let Some(mut t) = self.transit else {
            return;
        };
        t.elapsed_s += h;
        if t.elapsed_s >= t.duration_s {
            self.axis = t.to;
            self.position_m = t.to_position_m;
            self.velocity_m_per_s = 0.0;
            self.transit = None;
            return;
        }
        let w = t.elapsed_s / t.duration_s;
        self.axis = axis_between(&t.from, &t.to, t.turn_rad, w);
        self.position_m = t.from_position_m + w * (t.to_position_m - t.from_position_m);
        self.transit = Some(t);
    }

    /// One semi-implicit Euler step of `m s'' = u - f_axial` over `h` seconds.
    pub(crate) fn integrate(&mut self, h: f64, actuator_force_n: f64, axial_force_n: f64) {
        self.velocity_m_per_s += h * (actuator_force_n - axial_force_n) / self.params.mass_kg;
        self.position_m += h * self.velocity_m_per_s;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn axis(o: Vec2, d: Vec2) -> ClosingAxis {
        ClosingAxis {
            origin_world_m: o,
            direction_world: d,
        }
    }

    #[test]
    fn a_preshape_is_reached_at_the_bounded_speed() {
        let mut f = FingerState::new(
            FingerParams::thesis_default(),
            axis([0.0, 0.0], [1.0, 0.0]),
            0.0,
            0.0,
        );
        let motion = PreShapeMotion {
            speed_m_per_s: 0.1,
            angular_speed_rad_per_s: 1.0,
            standoff_m: 2e-3,
        };
        // 10 mm away and a quarter turn: the turn (1.57 s) is slower than the travel (0.1 s).
        f.start_transit(axis([0.0, 0.01], [0.0, 1.0]), &motion);
        let h = 1e-3;
        let mut steps = 0;
        while f.transit.is_some() {
            let before = f.axis;
            f.advance_transit(h);
            let moved = norm(sub(f.axis.origin_world_m, before.origin_world_m));
            let turned = cross(before.direction_world, f.axis.direction_world).asin();
            assert!(moved <= motion.speed_m_per_s * h * (1.0 + 1e-9));
            assert!(turned.abs() <= motion.angular_speed_rad_per_s * h * (1.0 + 1e-9));
            steps += 1;
            assert!(steps < 10_000);
        }
        assert_eq!(steps, 1571);
        assert_eq!(f.axis.direction_world, [0.0, 1.0]);
        assert_eq!(f.position_m, -2e-3);
    }
}
