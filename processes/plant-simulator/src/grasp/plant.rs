//! The physical plant of a grasp: one rigid object in the vertical plane and up to
//! [`MAX_FINGERS`] fingers fixed in the world, advanced one control period at a time with the
//! actuator commands held over the period (zero-order hold).
//!
//! Each sub-step evaluates every contact at the current state, then advances the fingers and
//! the object with semi-implicit Euler (the object's in the freely falling frame, so gravity
//! is integrated exactly; see [`super::body`]):
//! 1. The finger's axis is mapped into the object frame and intersected with the polygon at
//!    the object's current pose (module `polygon`): a moving object moves its contacts.
//! 2. Normal force: the finger's [`crate::ContactModel`] on the penetration along the axis and its
//!    rate, `s' - (v_p . n) / (d . n)` with `v_p` the velocity of the object's material point
//!    at the contact (`d . n` is taken at least 0.5: axes more than 60 deg off the normal are
//!    far outside any friction cone anyway). It acts along the edge's inward normal.
//! 3. Friction: the regularised Coulomb law of [`super::friction`] along the edge's tangent.
//! 4. The object receives the contact force at the contact point; the finger, the reaction's
//!    component along its axis (which is also what its force sensor reads).
//! 5. A sliding finger's axis advances along its slide, and its tip is shifted along the new
//!    axis by the change of `lambda` (where the axis enters the boundary), so the penetration
//!    `s - lambda` stays what it was: the finger keeps pressing under its command while its
//!    contact point moves along the boundary, and friction drags the object with at most
//!    `mu f_n` (the axis's own velocity enters the friction's stretch rate).
//!
//! Support: a supported object (on its fixture or table) is kinematic and at rest. Contact
//! forces are computed and the fingers react to them, but the body is not integrated and the
//! verdict stays Free; [`GraspPlant::release_support`] frees it and establishes the grasp.
//!
//! Sub-step count: semi-implicit Euler on `M x'' = -B x' - K x` is stable when
//! `h lambda_B + h^2 lambda_K / 2 < 2` for the largest eigenvalues of `M^-1 B` and `M^-1 K`.
//! One contact adds `b (1/m + |r|^2 / I)` to `lambda_B` (its normal and tangential rows
//! together have that largest eigenvalue, `r` its lever arm), plus `b / m_finger`; with `|r|`
//! bounded by the polygon's radius `R` this gives a bound that holds wherever the contacts
//! move. The plant takes the smallest count, at least `min_substeps`, that makes the bound
//! 1 instead of 2: damped modes then never alternate in sign, and the factor 2 covers the
//! axis/normal misalignment allowed in 2. At the defaults (k = 1e4 N/m, b = 300 N s/m, a
//! 0.1 kg object) the bound is dominated by `b / m = 3000 /s` per contact times the lever-arm
//! factor: 25 sub-steps of 40 us for a 4 cm box in two fingers, 42 of 24 us for the thesis
//! ellipse (s = 2 cm) in three.
//!
//! Nothing reads a clock, does IO or draws noise; the same inputs give the same bits.

use super::body::{ObjectSpec, RigidObject};
use super::error::{invalid, non_negative, positive, GraspError};
use super::finger::{ClosingAxis, FingerParams, FingerState, PreShape, PreShapeMotion};
use super::friction::regularised_coulomb;
use super::mass::MassProperties;
use super::polygon::AxisHint;
use super::pose::{add, cross, dot, finite, scale, sub, Pose2, Rot2, Twist2, Vec2};
use super::verdict::{GraspMonitor, MotionSample, Verdict, VerdictConfig};
use super::wrench::WrenchSchedule;
use crate::MAX_FINGERS;

/// Smallest `d . n` used to turn the object's normal velocity into the axial penetration rate.
const MIN_AXIS_NORMAL_COS: f64 = 0.5;

/// Slip speed of a contact at the friction cap below which it counts as sticking, m/s (0.1
/// mm/s: far below any slip the verdict's 1 mm tolerance could see within a run).
const MIN_SLIDING_SPEED_M_PER_S: f64 = 1e-4;

/// Most sub-steps per period the plant accepts.
pub const MAX_SUBSTEPS: u32 = 100_000;

/// One finger at the start.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FingerSpec {
    /// Physical parameters.
    pub params: FingerParams,
    /// Closing axis, world.
    pub axis: ClosingAxis,
    /// Tip position along the axis, m.
    pub position_m: f64,
    /// Tip velocity along the axis, m/s.
    pub velocity_m_per_s: f64,
}

/// Everything that defines a plant.
#[derive(Debug, Clone, PartialEq)]
pub struct GraspPlantConfig {
    /// The object and its initial state.
    pub object: ObjectSpec,
    /// Coulomb friction coefficient at every contact (>= 0).
    pub friction_coefficient: f64,
    /// Gravity, world, m/s^2.
    pub gravity_m_per_s2: Vec2,
    /// The fingers (0 to [`MAX_FINGERS`]).
    pub fingers: Vec<FingerSpec>,
    /// Control period, s: one [`GraspPlant::step`].
    pub period_s: f64,
    /// Fewest sub-steps per period (the stability bound may ask for more).
    pub min_substeps: u32,
    /// How fingers move to a new pre-shape.
    pub preshape_motion: PreShapeMotion,
    /// External wrench on the object.
    pub external_wrench: WrenchSchedule,
    /// Verdict thresholds.
    pub verdict: VerdictConfig,
    /// The grasp is established by itself the first time this many contacts push on the
    /// unsupported object (0: only by [`GraspPlant::establish_grasp`]).
    pub establish_min_contacts: usize,
    /// The object starts on its support: at rest, not integrated, until
    /// [`GraspPlant::release_support`].
    pub supported: bool,
}

impl GraspPlantConfig {
    /// `object` and `fingers` with mu = 0.3, gravity 9.81 m/s^2 along -y, 1 kHz, at least
    /// 10 sub-steps, default pre-shape motion and verdict, no external wrench, established
    /// by two loaded contacts, unsupported.
    pub fn new(object: ObjectSpec, fingers: Vec<FingerSpec>) -> Self {
        Self {
            object,
            friction_coefficient: 0.3,
            gravity_m_per_s2: [0.0, -9.81],
            fingers,
            period_s: 1e-3,
            min_substeps: 10,
            preshape_motion: PreShapeMotion::default(),
            external_wrench: WrenchSchedule::none(),
            verdict: VerdictConfig::default(),
            establish_min_contacts: 2,
            supported: false,
        }
    }
}

/// The truth of one finger and its contact (what only a simulation knows, beside what a
/// finger senses: its position, velocity and `axial_force_n`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ContactTruth {
    /// The finger's axis is moving: to a pre-shape (lifted clear of the object) or along a
    /// slide (in contact).
    pub moving: bool,
    /// The tip is inside the object.
    pub in_contact: bool,
    /// Penetration along the axis, m (0 out of contact).
    pub penetration_m: f64,
    /// Normal force on the object, N (negative: a Kelvin-Voigt contact pulling).
    pub normal_force_n: f64,
    /// Friction force on the object along `tangent_world`, N.
    pub tangential_force_n: f64,
    /// The contact force along the finger's axis: what its force sensor reads, N.
    pub axial_force_n: f64,
    /// The contact is at the friction cap (slides).
    pub sliding: bool,
    /// Total slip of this contact since the start, m.
    pub slip_m: f64,
    /// Contact point (where the axis enters the object), world, m.
    pub point_world_m: Vec2,
    /// Inward unit normal of the boundary at the contact, world.
    pub inward_normal_world: Vec2,
    /// Unit tangent of the boundary at the contact (counter-clockwise), world.
    pub tangent_world: Vec2,
    /// The finger's closing axis, world.
    pub axis: ClosingAxis,
    /// Tip position along the axis, m.
    pub finger_position_m: f64,
    /// Tip velocity along the axis, m/s.
    pub finger_velocity_m_per_s: f64,
}

impl ContactTruth {
    fn free(f: &FingerState) -> Self {
        Self {
            moving: f.moving(),
            in_contact: false,
            penetration_m: 0.0,
            normal_force_n: 0.0,
            tangential_force_n: 0.0,
            axial_force_n: 0.0,
            sliding: false,
            slip_m: f.slip_m,
            point_world_m: [0.0; 2],
            inward_normal_world: [0.0; 2],
            tangent_world: [0.0; 2],
            axis: f.axis,
            finger_position_m: f.position_m,
            finger_velocity_m_per_s: f.velocity_m_per_s,
        }
    }
}

/// The plant's truth at the end of a period.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GraspTruth {
    /// Simulated time, s.
    pub time_s: f64,
    /// Pose of the object frame.
    pub world_from_object: Pose2,
    /// Object centroid, world, m.
    pub centroid_world_m: Vec2,
    /// Velocity of the centroid and angular velocity.
    pub object_twist: Twist2,
    /// Valid entries of `contacts`.
    pub num_fingers: usize,
    /// One per finger.
    pub contacts: [Option<ContactTruth>; MAX_FINGERS],
    /// The verdict.
    pub verdict: Verdict,
    /// Largest displacement since the grasp was established, m.
    pub max_displacement_m: f64,
    /// Largest rotation since the grasp was established, rad.
    pub max_rotation_rad: f64,
    /// First time the verdict was not Held, s.
    pub first_slip_s: Option<f64>,
}

/// One contact evaluated at one state.
#[derive(Debug, Clone, Copy, PartialEq)]
struct ContactEval {
    truth: ContactTruth,
    /// Force on the object, world, N.
    force_n: Vec2,
    /// Its torque about the centroid, N m.
    torque_nm: f64,
    /// The anchor after this evaluation.
    anchor_m: Option<Vec2>,
    /// Slip of this evaluation, m.
    slip_m: f64,
    /// The friction spring's stretch after this evaluation, m.
    stretch_m: f64,
    /// Where the axis crossed the boundary.
    hint: AxisHint,
    /// `lambda` of the pressed entry, m (`None` out of contact).
    lambda_m: Option<f64>,
}

/// The physical grasp plant.
#[derive(Debug, Clone)]
pub struct GraspPlant {
    object: RigidObject,
    fingers: Vec<FingerState>,
    friction_coefficient: f64,
    gravity_m_per_s2: Vec2,
    period_s: f64,
    substeps: u32,
    preshape_motion: PreShapeMotion,
    external_wrench: WrenchSchedule,
    monitor: GraspMonitor,
    establish_min_contacts: usize,
    supported: bool,
    periods: u64,
    /// The fingers the hand is letting go of ([`GraspPlant::let_go`]).
    letting_go: [bool; MAX_FINGERS],
    /// The contacts evaluated at the current state.
    now: [Option<ContactEval>; MAX_FINGERS],
}

impl GraspPlant {
    /// Validates `config` and builds the plant at time 0.
    pub fn new(config: GraspPlantConfig) -> Result<Self, GraspError> {
        let mut object = RigidObject::new(&config.object)?;
        if config.supported {
            object.velocity_m_per_s = [0.0; 2];
            object.omega_rad_per_s = 0.0;
        }
        if config.fingers.len() > MAX_FINGERS {
            return Err(GraspError::TooManyFingers {
                count: config.fingers.len(),
                max: MAX_FINGERS,
            });
        }
        non_negative("friction_coefficient", config.friction_coefficient)?;
        if !finite(config.gravity_m_per_s2) {
            return Err(invalid("gravity_m_per_s2", "must be finite"));
        }
        positive("period_s", config.period_s)?;
        if config.period_s > 1.0 {
            return Err(invalid("period_s", "must be at most 1 s"));
        }
        if config.min_substeps == 0 || config.min_substeps > MAX_SUBSTEPS {
            return Err(invalid("min_substeps", "must be in 1..=100000"));
        }
        config.preshape_motion.validate()?;
        config.verdict.validate()?;
        let mut fingers = Vec::with_capacity(config.fingers.len());
        for (i, f) in config.fingers.iter().enumerate() {
            f.params.validate(&format!("fingers[{i}]"))?;
            let d = f.axis.direction_world;
            if !(finite(f.axis.origin_world_m)
                && finite(d)
                && f.position_m.is_finite()
                && f.velocity_m_per_s.is_finite())
            {
                return Err(invalid(format!("fingers[{i}]"), "must be finite"));
            }
            let length = d[0].hypot(d[1]);
            if (length - 1.0).abs() > super::finger::UNIT_TOLERANCE {
                return Err(GraspError::NormalNotUnit {
                    contact: i,
                    norm: length,
                });
            }
            fingers.push(FingerState::new(
                f.params,
                f.axis,
                f.position_m,
                f.velocity_m_per_s,
            ));
        }
        let substeps = stable_substeps(&object.mass, object.polygon.radius_m(), &fingers, &config)?;
        let mut plant = Self {
            object,
            fingers,
            friction_coefficient: config.friction_coefficient,
            gravity_m_per_s2: config.gravity_m_per_s2,
            period_s: config.period_s,
            substeps,
            preshape_motion: config.preshape_motion,
            external_wrench: config.external_wrench,
            monitor: GraspMonitor::new(config.verdict),
            establish_min_contacts: config.establish_min_contacts,
            supported: config.supported,
            periods: 0,
            letting_go: [false; MAX_FINGERS],
            now: [None; MAX_FINGERS],
        };
        plant.refresh();
        plant.judge();
        Ok(plant)
    }

    /// Number of fingers.
    pub fn num_fingers(&self) -> usize {
        self.fingers.len()
    }

    /// Sub-steps per period.
    pub fn substeps(&self) -> u32 {
        self.substeps
    }

    /// Control period, s.
    pub fn period_s(&self) -> f64 {
        self.period_s
    }

    /// Simulated time, s.
    pub fn time_s(&self) -> f64 {
        self.periods as f64 * self.period_s
    }

    /// The object's mass properties (centroid in the object frame).
    pub fn mass_properties(&self) -> &MassProperties {
        &self.object.mass
    }

    /// Pose of the object frame in the world.
    pub fn world_from_object(&self) -> Pose2 {
        self.object.world_from_object()
    }

    /// The verdict now.
    pub fn verdict(&self) -> Verdict {
        self.monitor.verdict()
    }

    /// The verdict's record.
    pub fn monitor(&self) -> &GraspMonitor {
        &self.monitor
    }

    /// Whether `finger`'s axis is moving (to a pre-shape or along a slide); false for a
    /// finger that does not exist.
    pub fn is_moving(&self, finger: usize) -> bool {
        self.fingers.get(finger).is_some_and(|f| f.moving())
    }

    /// One finger's contact now.
    pub fn contact(&self, finger: usize) -> Option<ContactTruth> {
        self.now.get(finger).copied().flatten().map(|e| e.truth)
    }

    /// The truth now.
    pub fn truth(&self) -> GraspTruth {
        GraspTruth {
            time_s: self.time_s(),
            world_from_object: self.object.world_from_object(),
            centroid_world_m: self.object.centroid_world_m,
            object_twist: self.object.twist(),
            num_fingers: self.fingers.len(),
            contacts: self.now.map(|e| e.map(|e| e.truth)),
            verdict: self.monitor.verdict(),
            max_displacement_m: self.monitor.max_displacement_m(),
            max_rotation_rad: self.monitor.max_rotation_rad(),
            first_slip_s: self.monitor.first_slip_s(),
        }
    }

    /// Whether the object is still on its support.
    pub fn is_supported(&self) -> bool {
        self.supported
    }

    /// Takes the object off its support (the arm lifts it): from now on it moves under the
    /// contacts and gravity, and the grasp is established now. Nothing if already free.
    pub fn release_support(&mut self) {
        if self.supported {
            self.supported = false;
            let sample = self.sample();
            self.monitor.establish_lifted(&sample);
        }
    }

    /// Establishes the grasp now: the object's present pose becomes the verdict's reference.
    pub fn establish_grasp(&mut self) {
        let sample = self.sample();
        self.monitor.establish(&sample);
    }

    /// Checks that `preshape` is one `finger` could be sent to (or slid to): within
    /// [`super::finger::PRESHAPE_TOLERANCE_M`] of the boundary, its direction a unit vector
    /// into the object there.
    pub fn check_preshape(&self, finger: usize, preshape: &PreShape) -> Result<(), GraspError> {
        if finger >= self.fingers.len() {
            return Err(GraspError::RejectedCommand {
                reason: "no such finger",
            });
        }
        preshape.validate(&self.object, finger, super::finger::PRESHAPE_TOLERANCE_M)
    }

    /// Sends `finger` to `preshape` (object frame, mapped to the world at the object's pose
    /// now). It lets go at once, moves at the bounded speeds and arrives retracted.
    pub fn preshape(&mut self, finger: usize, preshape: &PreShape) -> Result<(), GraspError> {
        if finger >= self.fingers.len() {
            return Err(GraspError::RejectedCommand {
                reason: "no such finger",
            });
        }
        self.check_preshape(finger, preshape)?;
        let to = ClosingAxis::from_preshape(&self.object.world_from_object(), preshape);
        self.fingers[finger].start_transit(to, &self.preshape_motion);
        self.refresh();
        Ok(())
    }

    /// Slides `finger`'s axis from where it is to `preshape`'s (object frame, mapped to the
    /// world at the object's pose now) at the bounded speeds, without lifting: the finger
    /// stays under its actuator command, its penetration is kept as the axis moves (module
    /// doc, 5.) and its contact keeps acting. While it slides, its contact's sliding does not
    /// count in the verdict (it is commanded).
    pub fn slide(&mut self, finger: usize, preshape: &PreShape) -> Result<(), GraspError> {
        self.check_preshape(finger, preshape)?;
        let to = ClosingAxis::from_preshape(&self.object.world_from_object(), preshape);
        self.fingers[finger].start_slide(to, &self.preshape_motion);
        self.refresh();
        Ok(())
    }

    /// Whether the hand is letting go of `finger`'s contact (it is unloaded so that the
    /// others carry the object, to leave for a new contact): such a contact slides once its
    /// falling normal force no longer covers the tangential force its friction spring holds,
    /// and that is the finger leaving, not the object slipping, so its sliding does not count
    /// in the verdict (the object's motion limits still judge the grasp). False for every
    /// finger at the start.
    pub fn let_go(&mut self, finger: usize, letting_go: bool) {
        if let Some(flag) = self.letting_go.get_mut(finger) {
            *flag = letting_go;
        }
    }

    /// Advances one control period with the actuator forces `actuator_force_n` (N, one per
    /// finger, along each closing axis, inward positive) held constant over it. A finger
    /// moving to a pre-shape ignores its command; a sliding one follows it.
    pub fn step(&mut self, actuator_force_n: &[f64]) -> Result<(), GraspError> {
        if actuator_force_n.len() != self.fingers.len() {
            return Err(GraspError::RejectedCommand {
                reason: "one actuator force per finger",
            });
        }
        if !actuator_force_n.iter().all(|u| u.is_finite()) {
            return Err(GraspError::RejectedCommand {
                reason: "actuator force not finite",
            });
        }
        let h = self.period_s / f64::from(self.substeps);
        let t0 = self.time_s();
        let mut slip_before_m = [0.0; MAX_FINGERS];
        for (before, f) in slip_before_m.iter_mut().zip(&self.fingers) {
            *before = f.slip_m;
        }
        for k in 0..self.substeps {
            if k > 0 {
                self.refresh();
            }
            let rot = Rot2::new(self.object.theta_rad);
            let centroid_m = self.object.centroid_world_m;
            let polygon = &self.object.polygon;
            let [fx, fy, tz] = self.external_wrench.at(t0 + f64::from(k) * h);
            let mut force_n = [fx, fy];
            let mut torque_nm = tz;
            for (finger, (eval, u)) in self
                .fingers
                .iter_mut()
                .zip(self.now.iter().zip(actuator_force_n))
            {
                match eval {
                    Some(e) if finger.transit.is_none() => {
                        force_n = add(force_n, e.force_n);
                        torque_nm += e.torque_nm;
                        finger.anchor_m = e.anchor_m;
                        finger.slip_m += e.slip_m;
                        finger.stretch_m = e.stretch_m;
                        finger.integrate(h, *u, e.truth.axial_force_n);
                        if let Some(axis) = finger.advance_slide(h) {
                            // Keep the penetration: shift the tip by the change of lambda.
                            let entry = e.lambda_m.and_then(|lambda_m| {
                                let o = rot.apply_inverse(sub(axis.origin_world_m, centroid_m));
                                let d = rot.apply_inverse(axis.direction_world);
                                polygon
                                    .nearest_entry(o, d, lambda_m)
                                    .map(|c| c.lambda_m - lambda_m)
                            });
                            finger.position_m += entry.unwrap_or(0.0);
                        }
                    }
                    _ => finger.advance_transit(h),
                }
            }
            if !self.supported {
                self.object
                    .integrate(h, force_n, torque_nm, self.gravity_m_per_s2);
            }
        }
        self.periods += 1;
        self.refresh();
        // At the cap is sliding only when the contact point also moved on the object in this
        // period: a contact at the cap that holds still (impending slip) is not sliding.
        let min_slip_m = MIN_SLIDING_SPEED_M_PER_S * self.period_s;
        for ((now, f), before) in self.now.iter_mut().zip(&self.fingers).zip(slip_before_m) {
            if let Some(e) = now {
                e.truth.sliding &= f.slip_m - before > min_slip_m;
            }
        }
        if !self.object.is_finite() {
            return Err(GraspError::Diverged {
                time_s: self.time_s(),
            });
        }
        self.judge();
        Ok(())
    }

    /// Evaluates every contact at the current state into `self.now`.
    fn refresh(&mut self) {
        let rot = Rot2::new(self.object.theta_rad);
        for i in 0..self.fingers.len() {
            let e = self.evaluate(i, &rot);
            self.fingers[i].hint = e.hint;
            self.now[i] = Some(e);
        }
    }

    fn sample(&self) -> MotionSample {
        let twist = self.object.twist();
        MotionSample {
            time_s: self.time_s(),
            centroid_world_m: self.object.centroid_world_m,
            theta_rad: self.object.theta_rad,
            speed_m_per_s: twist.vx_m_per_s.hypot(twist.vy_m_per_s),
            angular_speed_rad_per_s: twist.omega_rad_per_s.abs(),
            loaded_contacts: self
                .now
                .iter()
                .flatten()
                .filter(|e| e.truth.normal_force_n > 0.0)
                .count(),
            // A commanded slide slides on purpose, and so does a contact let go of.
            sliding_contacts: self
                .now
                .iter()
                .zip(&self.fingers)
                .zip(&self.letting_go)
                .filter(|((e, f), &letting_go)| {
                    !letting_go && f.slide.is_none() && e.is_some_and(|e| e.truth.sliding)
                })
                .count(),
        }
    }

    /// Establishes the grasp if its condition holds for the first time, then judges (nothing
    /// while the object is supported: the verdict stays Free).
    fn judge(&mut self) {
        if self.supported {
            return;
        }
        let sample = self.sample();
        if self.monitor.established_s().is_none()
            && self.establish_min_contacts > 0
            && sample.loaded_contacts >= self.establish_min_contacts
        {
            self.monitor.establish(&sample);
        }
        self.monitor.update(&sample);
    }

    /// Finger `i`'s contact at the current state (`rot`: the object's rotation).
    fn evaluate(&self, i: usize, rot: &Rot2) -> ContactEval {
        let f = &self.fingers[i];
        let none = ContactEval {
            truth: ContactTruth::free(f),
            force_n: [0.0; 2],
            torque_nm: 0.0,
            anchor_m: None,
            slip_m: 0.0,
            stretch_m: 0.0,
            hint: AxisHint::default(),
            lambda_m: None,
        };
        if f.transit.is_some() {
            return none;
        }
        let object = &self.object;
        let c = object.centroid_world_m;
        let d = f.axis.direction_world;
        let o_body = rot.apply_inverse(sub(f.axis.origin_world_m, c));
        let d_body = rot.apply_inverse(d);
        let (hit, hint) = object
            .polygon
            .pressed_entry_hinted(o_body, d_body, f.position_m, f.hint);
        let Some(hit) = hit else {
            return ContactEval { hint, ..none };
        };
        let x = add(f.axis.origin_world_m, scale(d, hit.lambda_m));
        let n = rot.apply(object.polygon.inward_normal(hit.edge));
        let t = rot.apply(object.polygon.tangent(hit.edge));
        let v_material = object.material_velocity(x);
        let lambda_rate = dot(v_material, n) / dot(d, n).max(MIN_AXIS_NORMAL_COS);
        let penetration_m = f.position_m - hit.lambda_m;
        let normal_force_n = f
            .params
            .contact
            .force_n(penetration_m, f.velocity_m_per_s - lambda_rate);
        // A commanded slide is a rolling fingertip: its contact point moves along the
        // boundary without slipping on it, carrying the friction spring's stretch along (so
        // the slide transmits the friction it did before, and drags nothing).
        let rolling = f.slide.is_some();
        let stretch_m = if rolling {
            f.stretch_m
        } else {
            f.anchor_m
                .map_or(0.0, |a| dot(sub(add(c, rot.apply(a)), x), t))
        };
        let contact_velocity = if rolling {
            scale(d, lambda_rate)
        } else {
            add(scale(d, lambda_rate), f.axis_velocity_m_per_s)
        };
        let stretch_rate = dot(sub(v_material, contact_velocity), t);
        let friction = regularised_coulomb(
            &f.params.tangential,
            self.friction_coefficient,
            normal_force_n,
            stretch_m,
            stretch_rate,
        );
        let anchor_world = add(x, scale(t, friction.stretch_m));
        let force_n = add(scale(n, normal_force_n), scale(t, friction.force_n));
        ContactEval {
            truth: ContactTruth {
                moving: f.moving(),
                in_contact: true,
                penetration_m,
                normal_force_n,
                tangential_force_n: friction.force_n,
                axial_force_n: dot(force_n, d),
                sliding: friction.sliding,
                slip_m: f.slip_m,
                point_world_m: x,
                inward_normal_world: n,
                tangent_world: t,
                axis: f.axis,
                finger_position_m: f.position_m,
                finger_velocity_m_per_s: f.velocity_m_per_s,
            },
            force_n,
            torque_nm: cross(sub(x, c), force_n),
            anchor_m: Some(rot.apply_inverse(sub(anchor_world, c))),
            slip_m: (friction.stretch_m - stretch_m).abs(),
            stretch_m: friction.stretch_m,
            hint,
            lambda_m: Some(hit.lambda_m),
        }
    }
}

/// The sub-step count of the module doc: the smallest `n >= min_substeps` with
/// `h lambda_B + h^2 lambda_K / 2 <= 1`, `h = period / n`.
fn stable_substeps(
    mass: &MassProperties,
    radius_m: f64,
    fingers: &[FingerState],
    config: &GraspPlantConfig,
) -> Result<u32, GraspError> {
    let object_factor = 1.0 / mass.mass_kg + radius_m * radius_m / mass.inertia_kg_m2;
    let (mut lambda_b, mut lambda_k) = (0.0, 0.0);
    for f in fingers {
        let p = &f.params;
        let g = object_factor + 1.0 / p.mass_kg;
        lambda_b += p
            .contact
            .damping_ns_per_m
            .max(p.tangential.damping_ns_per_m)
            * g;
        lambda_k += p
            .contact
            .stiffness_n_per_m
            .max(p.tangential.stiffness_n_per_m)
            * g;
    }
    // Positive root of lambda_k / 2 h^2 + lambda_b h - 1 = 0, in its cancellation-free form.
    let h_max = 2.0 / (lambda_b + (lambda_b * lambda_b + 2.0 * lambda_k).sqrt());
    let needed = (config.period_s / h_max).ceil();
    if needed.is_nan() || needed > f64::from(MAX_SUBSTEPS) {
        return Err(invalid(
            "fingers",
            "contacts too stiff for the period: more than 100000 sub-steps needed",
        ));
    }
    Ok(config.min_substeps.max(needed as u32))
}
