//! `[world]`: gravity and the object.

use crate::{InvalidSetting, Shape};

/// The world of a run (`[world]`).
///
/// Frames: the object lies in the world's `z = 0` plane, which is vertical: the world's `y`
/// axis points up, so gravity (default `[0, -9.81, 0]`) acts in the object's plane; the
/// eye-in-hand camera looks at that plane along `-z`.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct World {
    /// Gravitational acceleration in the world frame, m/s^2.
    pub gravity_m_per_s2: [f64; 3],
    /// `[world.object]`.
    pub object: WorldObject,
}

impl Default for World {
    fn default() -> Self {
        World {
            gravity_m_per_s2: [0.0, -9.81, 0.0],
            object: WorldObject::default(),
        }
    }
}

/// The object to grasp (`[world.object]`).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct WorldObject {
    /// Its boundary, in its own frame.
    pub shape: Shape,
    /// Mass, kg (uniform density).
    pub mass_kg: f64,
    /// Coulomb friction coefficient between a fingertip and the object.
    pub friction_coefficient: f64,
    /// Position of the object frame's origin on the world plane `z = 0`, m.
    pub position_m: [f64; 2],
    /// Rotation of the object frame about the world's `z` axis, rad.
    pub yaw_rad: f64,
}

impl Default for WorldObject {
    /// The thesis ellipse (s = 0.02 m), 0.1 kg, mu = 0.3 (the thesis's examples), at the origin.
    fn default() -> Self {
        WorldObject {
            shape: Shape::default(),
            mass_kg: 0.1,
            friction_coefficient: 0.3,
            position_m: [0.0, 0.0],
            yaw_rad: 0.0,
        }
    }
}

impl WorldObject {
    /// A point of the world plane `z = 0` in the object frame at the object's declared pose
    /// (where it rests before it is grasped), m.
    pub fn object_from_plane(&self, plane_m: [f64; 2]) -> [f64; 2] {
        let (s, c) = self.yaw_rad.sin_cos();
        let [dx, dy] = [
            plane_m[0] - self.position_m[0],
            plane_m[1] - self.position_m[1],
        ];
        [c * dx + s * dy, -s * dx + c * dy]
    }

    /// A point of the object frame on the world plane at the object's declared pose, m (the
    /// inverse of [`object_from_plane`](Self::object_from_plane)).
    pub fn plane_from_object(&self, object_m: [f64; 2]) -> [f64; 2] {
        let (s, c) = self.yaw_rad.sin_cos();
        let [x, y] = object_m;
        [
            self.position_m[0] + c * x - s * y,
            self.position_m[1] + s * x + c * y,
        ]
    }
}

impl World {
    /// Checks every key (named from the top: `world.object.mass_kg`).
    pub fn validate(&self) -> Result<(), InvalidSetting> {
        if let Some(i) = self.gravity_m_per_s2.iter().position(|g| !g.is_finite()) {
            return Err(InvalidSetting::new(
                "world.gravity_m_per_s2",
                format!("component {i} is not finite"),
            ));
        }
        if self.gravity_m_per_s2[2] != 0.0 {
            return Err(InvalidSetting::new(
                "world.gravity_m_per_s2",
                "must lie in the object's plane (z component 0)",
            ));
        }
        let o = &self.object;
        o.shape.validate("world.object.shape")?;
        InvalidSetting::within("world.object.mass_kg", o.mass_kg, 1e-6, 1e3)?;
        // 0 is frictionless (no force closure); a process that needs friction says so.
        InvalidSetting::within(
            "world.object.friction_coefficient",
            o.friction_coefficient,
            0.0,
            10.0,
        )?;
        for (i, p) in o.position_m.iter().enumerate() {
            InvalidSetting::within(&format!("world.object.position_m[{i}]"), *p, -100.0, 100.0)?;
        }
        InvalidSetting::within("world.object.yaw_rad", o.yaw_rad, -10.0, 10.0)
    }

    /// The magnitude of gravity, m/s^2.
    pub fn gravity_norm_m_per_s2(&self) -> f64 {
        self.gravity_m_per_s2
            .iter()
            .map(|g| g * g)
            .sum::<f64>()
            .sqrt()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn object_and_plane_coordinates_are_inverse_at_the_declared_pose() {
        let object = WorldObject {
            position_m: [0.01, -0.02],
            yaw_rad: 0.7,
            ..WorldObject::default()
        };
        let p = [0.003, 0.04];
        let back = object.object_from_plane(object.plane_from_object(p));
        assert!((back[0] - p[0]).abs() < 1e-15 && (back[1] - p[1]).abs() < 1e-15);
        // The frame's origin lies at the declared position.
        assert_eq!(object.plane_from_object([0.0, 0.0]), [0.01, -0.02]);
    }

    #[test]
    fn the_default_world_is_valid_and_checks_name_their_key() {
        World::default().validate().unwrap();
        let mut w = World::default();
        w.object.mass_kg = 0.0;
        assert_eq!(w.validate().unwrap_err().key, "world.object.mass_kg");
        let w = World {
            gravity_m_per_s2: [0.0, -9.81, 1.0],
            ..World::default()
        };
        assert_eq!(w.validate().unwrap_err().key, "world.gravity_m_per_s2");
        for mu in [f64::NAN, -0.1] {
            let mut w = World::default();
            w.object.friction_coefficient = mu;
            assert_eq!(
                w.validate().unwrap_err().key,
                "world.object.friction_coefficient"
            );
        }
    }

    #[test]
    fn unknown_keys_are_refused() {
        assert!(toml::from_str::<World>("[object]\nmu = 0.3").is_err());
        let w: World = toml::from_str("[object]\nfriction_coefficient = 0.5").unwrap();
        assert_eq!(w.object.friction_coefficient, 0.5);
        assert_eq!(w.object.mass_kg, 0.1);
    }
}
