//! Planar geometry of the vertical plane: 2-vectors, rotations, the pose of a frame in the
//! world (`x`, `y`, `theta`) and a planar twist. Angles are counter-clockwise, in radians.

/// A point or vector of the plane, `[x, y]` (m for points, the unit of the quantity otherwise).
pub type Vec2 = [f64; 2];

pub(crate) fn add(a: Vec2, b: Vec2) -> Vec2 {
    [a[0] + b[0], a[1] + b[1]]
}

pub(crate) fn sub(a: Vec2, b: Vec2) -> Vec2 {
    [a[0] - b[0], a[1] - b[1]]
}

pub(crate) fn scale(a: Vec2, k: f64) -> Vec2 {
    [a[0] * k, a[1] * k]
}

pub(crate) fn dot(a: Vec2, b: Vec2) -> f64 {
    a[0] * b[0] + a[1] * b[1]
}

/// The planar cross product `a x b` (the z component).
pub(crate) fn cross(a: Vec2, b: Vec2) -> f64 {
    a[0] * b[1] - a[1] * b[0]
}

/// `a` turned by +90 degrees (`z x a`): the velocity of the point `a` under a unit spin.
pub(crate) fn perp(a: Vec2) -> Vec2 {
    [-a[1], a[0]]
}

pub(crate) fn norm(a: Vec2) -> f64 {
    a[0].hypot(a[1])
}

pub(crate) fn finite(a: Vec2) -> bool {
    a[0].is_finite() && a[1].is_finite()
}

/// A rotation by an angle, kept as its cosine and sine.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Rot2 {
    pub(crate) cos: f64,
    pub(crate) sin: f64,
}

impl Rot2 {
    pub(crate) fn new(angle_rad: f64) -> Self {
        let (sin, cos) = angle_rad.sin_cos();
        Self { cos, sin }
    }

    /// `R v`.
    pub(crate) fn apply(&self, v: Vec2) -> Vec2 {
        [
            self.cos * v[0] - self.sin * v[1],
            self.sin * v[0] + self.cos * v[1],
        ]
    }

    /// `R^T v`.
    pub(crate) fn apply_inverse(&self, v: Vec2) -> Vec2 {
        [
            self.cos * v[0] + self.sin * v[1],
            -self.sin * v[0] + self.cos * v[1],
        ]
    }
}

/// The pose of a frame in another, e.g. `world_from_object`: a point `p` given in the object
/// frame is at `R(theta) p + [x, y]` in the world.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Pose2 {
    /// Translation along x, m.
    pub x_m: f64,
    /// Translation along y, m.
    pub y_m: f64,
    /// Rotation, rad (counter-clockwise).
    pub theta_rad: f64,
}

impl Pose2 {
    /// The pose `(x, y, theta)`.
    pub const fn new(x_m: f64, y_m: f64, theta_rad: f64) -> Self {
        Self {
            x_m,
            y_m,
            theta_rad,
        }
    }

    /// The identity.
    pub const fn identity() -> Self {
        Self::new(0.0, 0.0, 0.0)
    }

    /// The translation `[x, y]`, m.
    pub fn translation_m(&self) -> Vec2 {
        [self.x_m, self.y_m]
    }

    /// Rotates a vector (no translation).
    pub fn rotate(&self, v: Vec2) -> Vec2 {
        Rot2::new(self.theta_rad).apply(v)
    }

    /// Maps a point: `R p + t`.
    pub fn transform_point(&self, p: Vec2) -> Vec2 {
        add(self.rotate(p), self.translation_m())
    }

    /// Maps a point back: `R^T (p - t)`.
    pub fn inverse_transform_point(&self, p: Vec2) -> Vec2 {
        Rot2::new(self.theta_rad).apply_inverse(sub(p, self.translation_m()))
    }

    /// `self * other` (`a_from_b * b_from_c = a_from_c`).
    pub fn compose(&self, other: &Pose2) -> Pose2 {
        let t = self.transform_point(other.translation_m());
        Pose2::new(t[0], t[1], self.theta_rad + other.theta_rad)
    }

    /// The inverse pose (`b_from_a` from `a_from_b`).
    pub fn inverse(&self) -> Pose2 {
        let t = Rot2::new(self.theta_rad).apply_inverse(self.translation_m());
        Pose2::new(-t[0], -t[1], -self.theta_rad)
    }

    /// Whether every field is finite.
    pub fn is_finite(&self) -> bool {
        self.x_m.is_finite() && self.y_m.is_finite() && self.theta_rad.is_finite()
    }
}

/// A planar twist: linear velocity of a reference point and angular velocity.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Twist2 {
    /// Velocity along world x, m/s.
    pub vx_m_per_s: f64,
    /// Velocity along world y, m/s.
    pub vy_m_per_s: f64,
    /// Angular velocity, rad/s (counter-clockwise).
    pub omega_rad_per_s: f64,
}

impl Twist2 {
    /// Whether every field is finite.
    pub fn is_finite(&self) -> bool {
        self.vx_m_per_s.is_finite()
            && self.vy_m_per_s.is_finite()
            && self.omega_rad_per_s.is_finite()
    }
}

/// `a` wrapped into `(-pi, pi]`.
pub(crate) fn wrap_angle(a: f64) -> f64 {
    let two_pi = 2.0 * std::f64::consts::PI;
    let w = a - two_pi * (a / two_pi).round();
    if w <= -std::f64::consts::PI {
        w + two_pi
    } else {
        w
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pose_maps_and_unmaps_points() {
        let p = Pose2::new(1.0, -2.0, 0.7);
        let q = [0.3, 0.4];
        let w = p.transform_point(q);
        let back = p.inverse_transform_point(w);
        assert!((back[0] - q[0]).abs() < 1e-15 && (back[1] - q[1]).abs() < 1e-15);
        let id = p.compose(&p.inverse());
        assert!(id.x_m.abs() < 1e-15 && id.y_m.abs() < 1e-15 && id.theta_rad.abs() < 1e-15);
        // A quarter turn maps x onto y.
        let r = Pose2::new(0.0, 0.0, std::f64::consts::FRAC_PI_2).rotate([1.0, 0.0]);
        assert!(r[0].abs() < 1e-15 && (r[1] - 1.0).abs() < 1e-15);
    }

    #[test]
    fn angles_wrap_into_minus_pi_pi() {
        use std::f64::consts::PI;
        assert!((wrap_angle(3.0 * PI) - PI).abs() < 1e-12);
        assert!((wrap_angle(-0.5) + 0.5).abs() < 1e-15);
        assert!((wrap_angle(2.0 * PI + 0.1) - 0.1).abs() < 1e-12);
        assert!(wrap_angle(-PI) > 0.0);
    }
}
