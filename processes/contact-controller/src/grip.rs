//! The grip's stiffness: a virtual spring-damper on each loaded finger's estimate of where the
//! object's surface is, added to its force set-point while the object is held.
//!
//! Force control alone leaves the object free to drift: fingers that each regulate their
//! normal force do not care where the object is, and two of them on nearly opposite axes (the
//! two that hold while the third jumps) leave the motion along their common line without any
//! stiffness but the projection of their tangential springs. The heavy fingers of the thesis
//! (unit mass in N-mm-s, 1000 kg) then carry the object away at millimetres per second from a
//! force error of hundredths of a newton, while every contact sticks.
//!
//! Each loaded finger in force mode therefore anchors, when it starts to bear the load, the
//! surface position it measures, `p = x - f_c / k_c` (its position along the axis less the
//! contact's compression: where the object's surface is, from the finger's own encoder and
//! force sensor and the hand's contact stiffness), and from then on asks for
//! `f_d + clamp(-k (p - p_anchor) - b v)`: a finger pushed back by the object asks for more
//! force, one the object moves away from asks for less. A change of the allocated force moves
//! `x` and `f_c` together and leaves `p` where it was, so it is not resisted. The correction is
//! bounded so that the set-point stays between the touch force and twice the allocated one.
//! The anchor is dropped while the finger's axis moves (a slide), when it stops bearing load
//! and when the inputs go stale.

use crate::control::FingerMeasurement;
use crate::MAX_FINGERS;

/// The grip's stiffness: also the controller's settings table
/// `[processes.contact-controller.settings.grip]` (every key optional; both 0 turn it off).
#[derive(Debug, Clone, Copy, PartialEq, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct GripStiffness {
    /// Force set-point change per metre the object's surface moves toward the finger, N/m
    /// (>= 0). Default 2000.
    pub stiffness_n_per_m: f64,
    /// Force set-point change per metre per second of the finger's velocity, N s/m (>= 0).
    /// Default 2000.
    pub damping_ns_per_m: f64,
}

impl Default for GripStiffness {
    fn default() -> Self {
        Self {
            stiffness_n_per_m: 2000.0,
            damping_ns_per_m: 2000.0,
        }
    }
}

/// Each finger's anchor and the correction it asks for.
#[derive(Debug, Clone, PartialEq)]
pub struct Grip {
    gains: GripStiffness,
    contact_stiffness_n_per_m: f64,
    touch_force_n: f64,
    anchors_m: [Option<f64>; MAX_FINGERS],
}

impl Grip {
    /// A grip with no anchors, for a contact of stiffness `contact_stiffness_n_per_m` (> 0)
    /// and fingers that keep at least `touch_force_n` while they touch.
    pub fn new(gains: GripStiffness, contact_stiffness_n_per_m: f64, touch_force_n: f64) -> Self {
        Self {
            gains,
            contact_stiffness_n_per_m,
            touch_force_n,
            anchors_m: [None; MAX_FINGERS],
        }
    }

    /// The surface position finger `m` measures, m.
    fn surface_m(&self, m: &FingerMeasurement) -> f64 {
        m.position_m - m.force_n / self.contact_stiffness_n_per_m
    }

    /// The set-point of loaded finger `finger` (measured `m`) for the allocated
    /// `force_setpoint_n`; anchors the finger on its first call.
    pub fn hold(&mut self, finger: usize, m: &FingerMeasurement, force_setpoint_n: f64) -> f64 {
        let surface_m = self.surface_m(m);
        let Some(anchor) = self.anchors_m.get_mut(finger) else {
            return force_setpoint_n;
        };
        let anchor_m = *anchor.get_or_insert(surface_m);
        let correction_n = -self.gains.stiffness_n_per_m * (surface_m - anchor_m)
            - self.gains.damping_ns_per_m * m.velocity_m_per_s;
        let low = self.touch_force_n.min(force_setpoint_n);
        (force_setpoint_n + correction_n).clamp(low, 2.0 * force_setpoint_n.max(low))
    }

    /// Finger `finger` does not hold now (it moves, is unloaded or is not in force mode).
    pub fn release(&mut self, finger: usize) {
        if let Some(a) = self.anchors_m.get_mut(finger) {
            *a = None;
        }
    }

    /// Drops every anchor (the inputs went stale).
    pub fn reset(&mut self) {
        self.anchors_m = [None; MAX_FINGERS];
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn at(position_m: f64, force_n: f64, velocity_m_per_s: f64) -> FingerMeasurement {
        FingerMeasurement {
            position_m,
            velocity_m_per_s,
            force_n,
        }
    }

    #[test]
    fn resists_the_object_moving_and_not_a_change_of_force() {
        let mut grip = Grip::new(GripStiffness::default(), 1e4, 0.5);
        assert_eq!(grip.hold(0, &at(1e-4, 1.0, 0.0), 1.0), 1.0, "anchored");
        // The finger pressed 0.5 mm further for 5 N more: the surface has not moved.
        assert!((grip.hold(0, &at(6e-4, 6.0, 0.0), 6.0) - 6.0).abs() < 1e-9);
        // The object pushed the finger back 0.1 mm at the same force: more force.
        assert!((grip.hold(0, &at(5e-4, 6.0, 0.0), 6.0) - 6.2).abs() < 1e-9);
        // ... and moved away: less, never under the touch force nor over twice the set-point.
        assert!((grip.hold(0, &at(7e-4, 6.0, 0.0), 6.0) - 5.8).abs() < 1e-9);
        assert_eq!(grip.hold(0, &at(1.0, 6.0, 0.0), 6.0), 0.5);
        assert_eq!(grip.hold(0, &at(-1.0, 6.0, 0.0), 6.0), 12.0);
        // Damping on the finger's velocity.
        assert!((grip.hold(0, &at(6e-4, 6.0, 1e-3), 6.0) - 4.0).abs() < 1e-9);
        // Released: a new anchor where the finger is now.
        grip.release(0);
        assert_eq!(grip.hold(0, &at(1.0, 6.0, 0.0), 6.0), 6.0);
        grip.reset();
        assert_eq!(grip.hold(0, &at(-1.0, 6.0, 0.0), 6.0), 6.0);
        // Off: the allocated force as it is; an unknown finger too.
        let mut off = Grip::new(
            GripStiffness {
                stiffness_n_per_m: 0.0,
                damping_ns_per_m: 0.0,
            },
            1e4,
            0.5,
        );
        off.hold(1, &at(0.0, 1.0, 0.0), 1.0);
        assert_eq!(off.hold(1, &at(1.0, 1.0, 1.0), 1.0), 1.0);
        assert_eq!(grip.hold(MAX_FINGERS, &at(1.0, 1.0, 1.0), 1.0), 1.0);
    }
}
