//! The object: a rigid polygon of uniform density moving in the vertical plane under
//! gravity, the contact forces and an external wrench.
//!
//! The state is the centroid's world position and velocity, the orientation `theta` of the
//! object frame and the angular velocity; `m a = F + m g`, `I alpha = tau` about the centroid.
//! One integration step is semi-implicit (symplectic) Euler taken in the frame that falls
//! freely with gravity: `x += h v + h^2 (a_c + g / 2)`, `v += h (a_c + g)`, with `a_c` the
//! acceleration from every force but gravity. That is symplectic Euler for the contact
//! forces (same stability) and exact for the constant gravity, so a free fall has no
//! step-size error at all (plain symplectic Euler would drift by `g h t / 2`).

use super::error::{positive, GraspError};
use super::mass::{polygon_mass_properties, MassProperties};
use super::polygon::Polygon;
use super::pose::{add, finite, perp, scale, sub, Pose2, Rot2, Twist2, Vec2};

/// The object of a grasp.
#[derive(Debug, Clone, PartialEq)]
pub struct ObjectSpec {
    /// Boundary, a simple polygon in the object frame, m (either orientation).
    pub vertices_m: Vec<Vec2>,
    /// Mass, kg (> 0), spread uniformly.
    pub mass_kg: f64,
    /// Initial pose of the object frame in the world.
    pub world_from_object: Pose2,
    /// Initial velocity of the centroid (world frame) and angular velocity.
    pub twist: Twist2,
}

/// The rigid object and its state.
#[derive(Debug, Clone)]
pub(crate) struct RigidObject {
    pub(crate) mass: MassProperties,
    /// Boundary relative to the centroid, in object-frame axes.
    pub(crate) polygon: Polygon,
    /// Centroid in the object frame, m.
    centroid_object_m: Vec2,
    /// Centroid in the world, m.
    pub(crate) centroid_world_m: Vec2,
    /// Orientation of the object frame, rad.
    pub(crate) theta_rad: f64,
    /// Centroid velocity, world, m/s.
    pub(crate) velocity_m_per_s: Vec2,
    /// Angular velocity, rad/s.
    pub(crate) omega_rad_per_s: f64,
}

impl RigidObject {
    pub(crate) fn new(spec: &ObjectSpec) -> Result<Self, GraspError> {
        positive("object.mass_kg", spec.mass_kg)?;
        let mass = polygon_mass_properties(&spec.vertices_m, spec.mass_kg)?;
        if !(spec.world_from_object.is_finite() && spec.twist.is_finite()) {
            return Err(super::error::invalid(
                "object.world_from_object/twist",
                "must be finite",
            ));
        }
        let polygon = Polygon::new(&spec.vertices_m, mass.centroid_m)?;
        Ok(Self {
            centroid_world_m: spec.world_from_object.transform_point(mass.centroid_m),
            theta_rad: spec.world_from_object.theta_rad,
            velocity_m_per_s: [spec.twist.vx_m_per_s, spec.twist.vy_m_per_s],
            omega_rad_per_s: spec.twist.omega_rad_per_s,
            centroid_object_m: mass.centroid_m,
            polygon,
            mass,
        })
    }

    /// The pose of the object frame in the world.
    pub(crate) fn world_from_object(&self) -> Pose2 {
        let r = Rot2::new(self.theta_rad).apply(self.centroid_object_m);
        let t = sub(self.centroid_world_m, r);
        Pose2::new(t[0], t[1], self.theta_rad)
    }

    /// The velocity of the centroid and the angular velocity.
    pub(crate) fn twist(&self) -> Twist2 {
        Twist2 {
            vx_m_per_s: self.velocity_m_per_s[0],
            vy_m_per_s: self.velocity_m_per_s[1],
            omega_rad_per_s: self.omega_rad_per_s,
        }
    }

    /// Velocity of the material point at world position `p`, m/s.
    pub(crate) fn material_velocity(&self, p: Vec2) -> Vec2 {
        add(
            self.velocity_m_per_s,
            scale(perp(sub(p, self.centroid_world_m)), self.omega_rad_per_s),
        )
    }

    /// A point of the object frame in the frame of [`Self::polygon`] (at the centroid).
    pub(crate) fn object_to_centroid_frame(&self, p_object_m: Vec2) -> Vec2 {
        sub(p_object_m, self.centroid_object_m)
    }

    /// Where the ray from the centroid along the unit vector `direction_world` leaves the
    /// boundary for the last time (its outermost crossing), world, m.
    pub(crate) fn ray_exit_world_m(&self, direction_world: Vec2) -> Option<Vec2> {
        let rot = Rot2::new(self.theta_rad);
        let u = rot.apply_inverse(direction_world);
        // From a point outside the polygon back toward the centroid: the first entry.
        let far = 2.0 * self.polygon.radius_m() + 1.0;
        let o = scale(u, far);
        let d = scale(u, -1.0);
        let entry = self.polygon.nearest_entry(o, d, 0.0)?;
        Some(add(
            self.centroid_world_m,
            rot.apply(add(o, scale(d, entry.lambda_m))),
        ))
    }

    /// Advances by `h` seconds under `force_n` (world, at the centroid, gravity excluded),
    /// `torque_nm` about the centroid, and `gravity_m_per_s2`.
    pub(crate) fn integrate(
        &mut self,
        h: f64,
        force_n: Vec2,
        torque_nm: f64,
        gravity_m_per_s2: Vec2,
    ) {
        let a = scale(force_n, 1.0 / self.mass.mass_kg);
        let alpha = torque_nm / self.mass.inertia_kg_m2;
        let v = self.velocity_m_per_s;
        for k in 0..2 {
            self.centroid_world_m[k] += h * v[k] + h * h * (a[k] + 0.5 * gravity_m_per_s2[k]);
            self.velocity_m_per_s[k] = v[k] + h * (a[k] + gravity_m_per_s2[k]);
        }
        self.omega_rad_per_s += h * alpha;
        self.theta_rad += h * self.omega_rad_per_s;
    }

    /// Whether the state is finite.
    pub(crate) fn is_finite(&self) -> bool {
        finite(self.centroid_world_m)
            && finite(self.velocity_m_per_s)
            && self.theta_rad.is_finite()
            && self.omega_rad_per_s.is_finite()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn spec() -> ObjectSpec {
        ObjectSpec {
            // A 4 x 2 cm box whose frame origin is at a corner.
            vertices_m: vec![[0.0, 0.0], [0.04, 0.0], [0.04, 0.02], [0.0, 0.02]],
            mass_kg: 0.1,
            world_from_object: Pose2::new(0.5, 0.3, 0.4),
            twist: Twist2::default(),
        }
    }

    #[test]
    fn pose_round_trips_through_the_centroid() {
        let o = RigidObject::new(&spec()).expect("object");
        let p = o.world_from_object();
        assert!((p.x_m - 0.5).abs() < 1e-15 && (p.y_m - 0.3).abs() < 1e-15);
        assert!((p.theta_rad - 0.4).abs() < 1e-15);
        let c = o.world_from_object().transform_point([0.02, 0.01]);
        assert!((c[0] - o.centroid_world_m[0]).abs() < 1e-15);
        assert!((c[1] - o.centroid_world_m[1]).abs() < 1e-15);
    }

    #[test]
    fn a_torque_spins_it_up_at_tau_over_i() {
        let mut o = RigidObject::new(&spec()).expect("object");
        let i = o.mass.inertia_kg_m2;
        for _ in 0..1000 {
            o.integrate(1e-4, [0.0, 0.0], 1e-3, [0.0, 0.0]);
        }
        assert!((o.omega_rad_per_s - 1e-3 / i * 0.1).abs() < 1e-9);
        // The centroid stays put under a pure torque.
        let c0 = RigidObject::new(&spec()).expect("object").centroid_world_m;
        assert!((o.centroid_world_m[0] - c0[0]).abs() < 1e-15);
    }

    #[test]
    fn bad_objects_are_refused() {
        let mut s = spec();
        s.mass_kg = -1.0;
        assert!(RigidObject::new(&s).is_err());
        let mut s = spec();
        s.world_from_object.theta_rad = f64::NAN;
        assert!(RigidObject::new(&s).is_err());
    }
}
