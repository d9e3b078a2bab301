//! The plant's verdict on a grasp, from the object's motion relative to the hand, never from
//! a force sum.
//!
//! The hand is fixed in the world, so the object's pose in the hand frame differs from its
//! world pose by a constant and the verdict compares world poses. When the grasp is
//! established, the object's pose (centroid and orientation) becomes the reference. From then
//! on, each control period:
//! - Dropped (final): no contact pushes on the object any more, or it moved or turned past the
//!   drop limits (default 20 mm, 20 deg);
//! - Slipping: it moved or turned past the hold tolerance (default 1 mm, 1 deg), or some
//!   contact keeps sliding: contacts at the friction cap at the end of every period for at
//!   least `slide_persistence_s` (default 20 ms). A contact that touches the cap for a few
//!   periods while the load redistributes (the statically indeterminate tangential forces
//!   settle on the contacts' stiffness, not on the allocator's split) and sticks again is
//!   not a slip; one that stays at the cap is, and the motion limits catch the rest. A
//!   commanded slide, and a contact the hand lets go of (its finger unloading to leave for a
//!   new contact: [`super::GraspPlant::let_go`]), slide on purpose and are not counted;
//! - Held otherwise.
//!
//! An object lifted off its support first comes to rest where the true contacts balance
//! its weight (`settle_s`): the reference is that pose, and until then only the drop limits
//! judge it. Before that it is Free (never grasped). The first time the verdict is not Held is the first
//! slip time; the largest displacement and rotation since the reference are kept.

use super::error::{positive, GraspError};

/// Below this centroid speed a lifted object counts as at rest in the hand, m/s.
const SETTLED_SPEED_M_PER_S: f64 = 1e-3;
/// Below this angular speed a lifted object counts as at rest in the hand, rad/s (1 deg/s).
const SETTLED_SPEED_RAD_PER_S: f64 = 0.017_453_292_519_943_295;
use super::pose::{norm, sub, wrap_angle, Vec2};

/// What the plant says of the grasp.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Verdict {
    /// Never grasped.
    Free,
    /// Held: within the hold tolerance and no contact sliding.
    Held,
    /// Moved past the hold tolerance, or a contact slides.
    Slipping,
    /// No contact holds it, or it moved past the drop limit. Final.
    Dropped,
}

/// Thresholds of the verdict; also the plant's settings table `[verdict]`.
#[derive(Debug, Clone, Copy, PartialEq, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct VerdictConfig {
    /// Largest centroid displacement that still counts as held, m (default 0.001).
    pub hold_tolerance_m: f64,
    /// Largest rotation that still counts as held, deg (default 1).
    pub hold_tolerance_deg: f64,
    /// Displacement past which the object counts as dropped, m (default 0.02).
    pub drop_limit_m: f64,
    /// Rotation past which the object counts as dropped, deg (default 20).
    pub drop_limit_deg: f64,
    /// How long contacts must stay at the friction cap to count as sliding, s (default
    /// 0.02; 0: at once).
    pub slide_persistence_s: f64,
    /// After the arm lifts the object, the longest it may take to come to rest in the hand,
    /// s (default 1): the verdict's reference is the pose where it comes to rest (below 1
    /// mm/s and 1 deg/s), or where it is after this long; until then only the drop limits
    /// judge it. The object settles where the true contacts balance its weight, which is not
    /// exactly where the support held it.
    pub settle_s: f64,
}

impl Default for VerdictConfig {
    fn default() -> Self {
        Self {
            hold_tolerance_m: 1e-3,
            hold_tolerance_deg: 1.0,
            drop_limit_m: 20e-3,
            drop_limit_deg: 20.0,
            slide_persistence_s: 0.02,
            settle_s: 1.0,
        }
    }
}

impl VerdictConfig {
    /// Every threshold finite and positive, each drop limit at least its hold tolerance.
    pub fn validate(&self) -> Result<(), GraspError> {
        positive("verdict.hold_tolerance_m", self.hold_tolerance_m)?;
        positive("verdict.hold_tolerance_deg", self.hold_tolerance_deg)?;
        positive("verdict.drop_limit_m", self.drop_limit_m)?;
        positive("verdict.drop_limit_deg", self.drop_limit_deg)?;
        if !(self.settle_s.is_finite() && self.settle_s >= 0.0) {
            return Err(super::error::invalid(
                "verdict.settle_s",
                "must be finite and non-negative",
            ));
        }
        if !(self.slide_persistence_s.is_finite() && self.slide_persistence_s >= 0.0) {
            return Err(super::error::invalid(
                "verdict.slide_persistence_s",
                "must be finite and non-negative",
            ));
        }
        if self.drop_limit_m < self.hold_tolerance_m
            || self.drop_limit_deg < self.hold_tolerance_deg
        {
            return Err(super::error::invalid(
                "verdict",
                "drop limits must not be below the hold tolerances",
            ));
        }
        Ok(())
    }
}

/// What the monitor sees of the plant at the end of a control period.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MotionSample {
    /// Simulated time, s.
    pub time_s: f64,
    /// Object centroid, world, m.
    pub centroid_world_m: Vec2,
    /// Object orientation, rad.
    pub theta_rad: f64,
    /// Contacts pushing on the object (normal force > 0).
    pub loaded_contacts: usize,
    /// Contacts at the friction cap.
    pub sliding_contacts: usize,
    /// Speed of the centroid, m/s.
    pub speed_m_per_s: f64,
    /// Angular speed, rad/s.
    pub angular_speed_rad_per_s: f64,
}

/// Keeps the verdict of one grasp.
#[derive(Debug, Clone, PartialEq)]
pub struct GraspMonitor {
    config: VerdictConfig,
    reference: Option<(Vec2, f64)>,
    established_s: Option<f64>,
    verdict: Verdict,
    max_displacement_m: f64,
    max_rotation_rad: f64,
    first_slip_s: Option<f64>,
    /// Since when some contact has been at the friction cap without a break, s.
    sliding_since_s: Option<f64>,
    /// While the lifted object comes to rest: the latest time it may still settle, s.
    settling_until_s: Option<f64>,
}

impl GraspMonitor {
    /// A monitor with nothing grasped yet.
    pub fn new(config: VerdictConfig) -> Self {
        Self {
            config,
            reference: None,
            established_s: None,
            verdict: Verdict::Free,
            max_displacement_m: 0.0,
            max_rotation_rad: 0.0,
            first_slip_s: None,
            sliding_since_s: None,
            settling_until_s: None,
        }
    }

    /// The grasp is established now: `sample`'s pose becomes the reference and the record
    /// starts afresh (the verdict is Held until the next update says otherwise).
    pub fn establish(&mut self, sample: &MotionSample) {
        self.reference = Some((sample.centroid_world_m, sample.theta_rad));
        self.established_s = Some(sample.time_s);
        self.verdict = Verdict::Held;
        self.max_displacement_m = 0.0;
        self.max_rotation_rad = 0.0;
        self.first_slip_s = None;
        self.sliding_since_s = None;
        self.settling_until_s = None;
    }

    /// As [`establish`](Self::establish), for an object just lifted off its support: the
    /// reference is taken again where it comes to rest in the hand (`settle_s`).
    pub fn establish_lifted(&mut self, sample: &MotionSample) {
        self.establish(sample);
        self.settling_until_s = Some(sample.time_s + self.config.settle_s);
    }

    /// Judges `sample` and returns the verdict.
    pub fn update(&mut self, sample: &MotionSample) -> Verdict {
        let Some((c0, theta0)) = self.reference else {
            return self.verdict;
        };
        if let Some(until_s) = self.settling_until_s {
            let displacement_m = norm(sub(sample.centroid_world_m, c0));
            let rotation_rad = wrap_angle(sample.theta_rad - theta0).abs();
            self.max_displacement_m = self.max_displacement_m.max(displacement_m);
            self.max_rotation_rad = self.max_rotation_rad.max(rotation_rad);
            let c = &self.config;
            if sample.loaded_contacts == 0
                || displacement_m > c.drop_limit_m
                || rotation_rad > c.drop_limit_deg.to_radians()
            {
                self.settling_until_s = None;
                self.verdict = Verdict::Dropped;
                self.first_slip_s.get_or_insert(sample.time_s);
                return self.verdict;
            }
            let at_rest = sample.speed_m_per_s <= SETTLED_SPEED_M_PER_S
                && sample.angular_speed_rad_per_s <= SETTLED_SPEED_RAD_PER_S;
            if !(at_rest || sample.time_s >= until_s) {
                return self.verdict;
            }
            // At rest in the hand: this pose is the grasp's, and the record starts there.
            self.reference = Some((sample.centroid_world_m, sample.theta_rad));
            self.settling_until_s = None;
            self.max_displacement_m = 0.0;
            self.max_rotation_rad = 0.0;
        }
        let Some((c0, theta0)) = self.reference else {
            return self.verdict;
        };
        let displacement_m = norm(sub(sample.centroid_world_m, c0));
        let rotation_rad = wrap_angle(sample.theta_rad - theta0).abs();
        self.max_displacement_m = self.max_displacement_m.max(displacement_m);
        self.max_rotation_rad = self.max_rotation_rad.max(rotation_rad);
        let c = &self.config;
        self.sliding_since_s = match (sample.sliding_contacts, self.sliding_since_s) {
            (0, _) => None,
            (_, None) => Some(sample.time_s),
            (_, since) => since,
        };
        // The period's own length counts: a slide seen at one sample has lasted a period.
        let keeps_sliding = self
            .sliding_since_s
            .is_some_and(|since| sample.time_s - since >= c.slide_persistence_s - 1e-12);
        self.verdict = if self.verdict == Verdict::Dropped
            || sample.loaded_contacts == 0
            || displacement_m > c.drop_limit_m
            || rotation_rad > c.drop_limit_deg.to_radians()
        {
            Verdict::Dropped
        } else if displacement_m > c.hold_tolerance_m
            || rotation_rad > c.hold_tolerance_deg.to_radians()
            || keeps_sliding
        {
            Verdict::Slipping
        } else {
            Verdict::Held
        };
        if self.verdict != Verdict::Held && self.first_slip_s.is_none() {
            // A persistent slide started when the contacts reached the cap.
            self.first_slip_s = Some(match (keeps_sliding, self.sliding_since_s) {
                (true, Some(since)) => since,
                _ => sample.time_s,
            });
        }
        self.verdict
    }

    /// The verdict now.
    pub fn verdict(&self) -> Verdict {
        self.verdict
    }

    /// When the grasp was established, s.
    pub fn established_s(&self) -> Option<f64> {
        self.established_s
    }

    /// Largest centroid displacement since the grasp was established, m.
    pub fn max_displacement_m(&self) -> f64 {
        self.max_displacement_m
    }

    /// Largest rotation since the grasp was established, rad.
    pub fn max_rotation_rad(&self) -> f64 {
        self.max_rotation_rad
    }

    /// The first time the verdict was not Held, s.
    pub fn first_slip_s(&self) -> Option<f64> {
        self.first_slip_s
    }

    /// The thresholds.
    pub fn config(&self) -> &VerdictConfig {
        &self.config
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample(t: f64, y: f64, theta: f64, loaded: usize, sliding: usize) -> MotionSample {
        MotionSample {
            time_s: t,
            centroid_world_m: [0.0, y],
            theta_rad: theta,
            loaded_contacts: loaded,
            sliding_contacts: sliding,
            speed_m_per_s: 0.0,
            angular_speed_rad_per_s: 0.0,
        }
    }

    fn instant() -> VerdictConfig {
        VerdictConfig {
            slide_persistence_s: 0.0,
            ..VerdictConfig::default()
        }
    }

    #[test]
    fn a_contact_that_stays_at_the_cap_is_a_slip_and_a_brief_touch_of_it_is_not() {
        let mut m = GraspMonitor::new(VerdictConfig::default());
        m.establish(&sample(0.0, 0.0, 0.0, 3, 0));
        // 10 ms at the cap, then sticking again: held throughout.
        for k in 1..=10 {
            assert_eq!(
                m.update(&sample(k as f64 * 1e-3, 0.0, 0.0, 3, 1)),
                Verdict::Held
            );
        }
        assert_eq!(m.update(&sample(0.011, 0.0, 0.0, 3, 0)), Verdict::Held);
        assert_eq!(m.first_slip_s(), None);
        // At the cap from 0.1 s on: slipping once it lasted 20 ms, dated from its start.
        let verdicts: Vec<Verdict> = (0..=25)
            .map(|k| m.update(&sample(0.1 + k as f64 * 1e-3, 0.0, 0.0, 3, 2)))
            .collect();
        assert_eq!(verdicts[19], Verdict::Held);
        assert_eq!(verdicts[20], Verdict::Slipping);
        assert_eq!(m.first_slip_s(), Some(0.1));
    }

    #[test]
    fn free_until_established_then_judged_by_motion() {
        let mut m = GraspMonitor::new(instant());
        assert_eq!(m.update(&sample(0.0, 0.0, 0.0, 3, 0)), Verdict::Free);
        m.establish(&sample(0.1, 0.0, 0.0, 3, 0));
        assert_eq!(m.update(&sample(0.2, -0.5e-3, 0.0, 3, 0)), Verdict::Held);
        assert_eq!(m.first_slip_s(), None);
        assert_eq!(
            m.update(&sample(0.3, -0.5e-3, 0.0, 3, 1)),
            Verdict::Slipping,
            "a contact slides"
        );
        assert_eq!(m.first_slip_s(), Some(0.3));
        assert_eq!(
            m.update(&sample(0.4, -0.5e-3, 0.0, 3, 0)),
            Verdict::Held,
            "stuck again"
        );
        assert_eq!(
            m.update(&sample(0.5, -2e-3, 0.0, 3, 0)),
            Verdict::Slipping,
            "moved"
        );
        assert_eq!(
            m.update(&sample(0.6, -2e-3, 0.03, 3, 0)),
            Verdict::Slipping,
            "turned"
        );
        assert_eq!(m.update(&sample(0.7, -21e-3, 0.0, 3, 0)), Verdict::Dropped);
        assert_eq!(
            m.update(&sample(0.8, 0.0, 0.0, 3, 0)),
            Verdict::Dropped,
            "final"
        );
        assert!((m.max_displacement_m() - 21e-3).abs() < 1e-15);
        assert!((m.max_rotation_rad() - 0.03).abs() < 1e-15);
        assert_eq!(m.first_slip_s(), Some(0.3));
    }

    #[test]
    fn a_lifted_object_is_judged_from_where_it_comes_to_rest() {
        let moving = |t: f64, y: f64, speed: f64| MotionSample {
            speed_m_per_s: speed,
            ..sample(t, y, 0.0, 3, 0)
        };
        let mut m = GraspMonitor::new(VerdictConfig::default());
        m.establish_lifted(&moving(5.0, 0.0, 0.0));
        // It sags 2 mm while the load moves onto the fingers, then rests: held from there.
        assert_eq!(m.update(&moving(5.1, -1e-3, 0.02)), Verdict::Held);
        assert_eq!(m.update(&moving(5.2, -2e-3, 0.02)), Verdict::Held);
        assert_eq!(m.update(&moving(5.3, -2e-3, 0.0)), Verdict::Held);
        assert_eq!(m.update(&moving(6.0, -2.5e-3, 0.0)), Verdict::Held);
        assert_eq!(m.first_slip_s(), None);
        assert_eq!(
            m.update(&moving(6.5, -3.2e-3, 0.0)),
            Verdict::Slipping,
            "1.2 mm from rest"
        );
        // One that never comes to rest is judged from where it is after settle_s.
        let mut m = GraspMonitor::new(VerdictConfig::default());
        m.establish_lifted(&moving(5.0, 0.0, 0.0));
        for k in 1..=10 {
            let t = 5.0 + 0.1 * k as f64;
            assert_eq!(m.update(&moving(t, -5e-3 * (t - 5.0), 5e-3)), Verdict::Held);
        }
        assert_eq!(m.update(&moving(6.3, -6.5e-3, 5e-3)), Verdict::Slipping);
        // And one that falls away while settling is dropped.
        let mut m = GraspMonitor::new(VerdictConfig::default());
        m.establish_lifted(&moving(5.0, 0.0, 0.0));
        assert_eq!(m.update(&moving(5.2, -0.03, 0.5)), Verdict::Dropped);
    }

    #[test]
    fn no_loaded_contact_is_a_drop() {
        let mut m = GraspMonitor::new(instant());
        m.establish(&sample(0.0, 0.0, 0.0, 2, 0));
        assert_eq!(m.update(&sample(0.001, 0.0, 0.0, 0, 0)), Verdict::Dropped);
        assert_eq!(m.first_slip_s(), Some(0.001));
    }
}
