//! The per-finger controllers: position (eq. 4.5), force (eq. 4.6), their saturated variants
//! (sec. 4.7) and the hybrid switch with force hysteresis (sec. 4.4.3), plus the
//! position-switching baseline of sec. 4.3.

use crate::design::Design;
use crate::ControlError;

/// First-order low-pass `y += alpha (x - y)`, `alpha = 1 - exp(-dt / tau)` (the exact
/// discretisation, so the time constant does not depend on the period). `tau = 0` passes the
/// input through. The first sample initialises the state.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LowPass {
    time_constant_s: f64,
    state: Option<f64>,
}

impl LowPass {
    /// A filter with time constant `time_constant_s` (negative or non-finite values act as 0).
    pub fn new(time_constant_s: f64) -> Self {
        let time_constant_s = if time_constant_s.is_finite() && time_constant_s > 0.0 {
            time_constant_s
        } else {
            0.0
        };
        Self {
            time_constant_s,
            state: None,
        }
    }

    /// Filters one sample taken `dt_s` after the previous one.
    pub fn update(&mut self, x: f64, dt_s: f64) -> f64 {
        let y = match self.state {
            Some(y) if self.time_constant_s > 0.0 => {
                y + (1.0 - (-dt_s / self.time_constant_s).exp()) * (x - y)
            }
            _ => x,
        };
        self.state = Some(y);
        y
    }

    /// Forgets the state.
    pub fn reset(&mut self) {
        self.state = None;
    }
}

/// The logic variable q of the hybrid controller.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Mode {
    /// q = 0: position controller.
    #[default]
    Position,
    /// q = 1: force controller.
    Force,
}

/// How the controller decides between position and force control (`switching =
/// "hysteresis"` or `"position"`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Switching {
    /// The thesis's hybrid controller: q 0 -> 1 when the (filtered) measured force reaches
    /// gamma2, q 1 -> 0 when it falls to gamma1 (sec. 4.4.3).
    Hysteresis,
    /// The baseline of sec. 4.3 that the thesis improves on: force control while the measured
    /// position is at or beyond the surface (x1 >= 0), position control otherwise.
    Position,
}

/// When position control (q = 0) detects the contact and hands over to force control.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum ContactDetection {
    /// At gamma2 (sec. 4.4.3): the finger closes on an object that stays put (on its
    /// support, or fixed), so the contact force under position control passes gamma2.
    #[default]
    Impact,
    /// At the middle of the hysteresis band, (gamma1 + gamma2) / 2: the finger closes on an
    /// object the other fingers hold. Their force control lets it give way, so the finger's
    /// position controller pushes it along until its own spring (k_p toward x1^d) balances
    /// the others, and the contact can settle inside the band without ever reaching gamma2
    /// (1.78 N against gamma2 = 1.98 N for a jump on the default pipeline's ellipse). The
    /// middle of the band is still far above gamma1 against the force noise, so the force
    /// controller does not hand back at once.
    Yielding,
}

/// What the task asks of one finger now.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum FingerGoal {
    /// Make contact (position control toward x1^d) and regulate the normal force to
    /// `force_setpoint_n` once contact is detected.
    Contact {
        /// f_c^d, N.
        force_setpoint_n: f64,
        /// Which force counts as contact under position control.
        detection: ContactDetection,
    },
    /// Leave contact and hold `position_m` (surface at 0, so a retract point is negative):
    /// in force mode the set-point drops to 0 until the force falls to gamma1, then position
    /// control, with contact detection disabled.
    Retract {
        /// Where to hold, m.
        position_m: f64,
    },
}

impl FingerGoal {
    /// Contact with `force_setpoint_n`, detected at gamma2 (an object that stays put).
    pub const fn contact(force_setpoint_n: f64) -> Self {
        Self::Contact {
            force_setpoint_n,
            detection: ContactDetection::Impact,
        }
    }
}

/// One finger's measurement, as received on `plant/state`.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct FingerMeasurement {
    /// Position along the closing axis (surface at 0, penetration > 0), m.
    pub position_m: f64,
    /// Velocity, m/s.
    pub velocity_m_per_s: f64,
    /// Measured contact force, N.
    pub force_n: f64,
}

impl FingerMeasurement {
    /// Whether every field is finite.
    pub fn is_finite(&self) -> bool {
        self.position_m.is_finite() && self.velocity_m_per_s.is_finite() && self.force_n.is_finite()
    }
}

/// One finger's command.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct FingerOutput {
    /// Actuator force u, N.
    pub actuator_force_n: f64,
    /// The mode the command was computed in.
    pub mode: Mode,
    /// Position set-point in use, m.
    pub position_setpoint_m: f64,
    /// Force set-point in use, N.
    pub force_setpoint_n: f64,
    /// The force the switching logic saw (after the detection filter), N.
    pub detection_force_n: f64,
    /// Whether q changed in this step.
    pub switched: bool,
}

/// The gains of one finger, taken from a [`Design`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Gains {
    /// k_p, N/m.
    pub kp_n_per_m: f64,
    /// k_d, N s/m.
    pub kd_ns_per_m: f64,
    /// k_f.
    pub kf: f64,
    /// x1^d, m.
    pub x1d_m: f64,
    /// gamma1, N.
    pub gamma1_n: f64,
    /// gamma2, N.
    pub gamma2_n: f64,
    /// (u_P, k, u_F) of sec. 4.7, if saturated.
    pub saturation: Option<(f64, f64, f64)>,
    /// Contact-detection filter time constant, s.
    pub detection_filter_time_constant_s: f64,
}

impl From<&Design> for Gains {
    fn from(d: &Design) -> Self {
        Self {
            kp_n_per_m: d.kp_n_per_m,
            kd_ns_per_m: d.kd_ns_per_m,
            kf: d.kf,
            x1d_m: d.x1d_m,
            gamma1_n: d.gamma1_n,
            gamma2_n: d.gamma2_n,
            saturation: d.saturation.map(|s| {
                (
                    s.position_saturation_n,
                    s.damping_ns_per_m,
                    s.force_saturation_n,
                )
            }),
            detection_filter_time_constant_s: d.detection_filter_time_constant_s,
        }
    }
}

fn sat(value: f64, level: f64) -> f64 {
    value.clamp(-level, level)
}

/// Position controller kappa_P of eq. 4.5: `-k_p (x1 - x1d) - k_d x2`.
pub fn position_control(g: &Gains, m: &FingerMeasurement, x1d_m: f64) -> f64 {
    -g.kp_n_per_m * (m.position_m - x1d_m) - g.kd_ns_per_m * m.velocity_m_per_s
}

/// Force controller kappa_F of eq. 4.6: `f_c + k_f (f_c^d - f_c)`.
pub fn force_control(g: &Gains, force_n: f64, force_setpoint_n: f64) -> f64 {
    force_n + g.kf * (force_setpoint_n - force_n)
}

/// The hybrid controller of one finger (thesis sec. 4.4.3; saturated as in sec. 4.7 when the
/// design has saturation levels).
///
/// The force law uses the raw measured force (a filter inside the loop would add phase lag
/// to the force loop); only the switching decision uses the low-passed force.
#[derive(Debug, Clone)]
pub struct FingerController {
    gains: Gains,
    switching: Switching,
    mode: Mode,
    filter: LowPass,
    switches: u64,
}

impl FingerController {
    /// A controller in position mode (q = 0).
    pub fn new(gains: Gains, switching: Switching) -> Self {
        Self {
            filter: LowPass::new(gains.detection_filter_time_constant_s),
            gains,
            switching,
            mode: Mode::Position,
            switches: 0,
        }
    }

    /// The gains in use.
    pub fn gains(&self) -> &Gains {
        &self.gains
    }

    /// q now.
    pub fn mode(&self) -> Mode {
        self.mode
    }

    /// Mode switches so far (both directions).
    pub fn switches(&self) -> u64 {
        self.switches
    }

    /// Back to q = 0 with a fresh filter (e.g. after stale inputs); keeps the switch count.
    pub fn reset(&mut self) {
        self.mode = Mode::Position;
        self.filter.reset();
    }

    /// One control period: takes the measurement sampled now, `dt_s` after the previous one,
    /// and returns the actuator force to hold until the next period.
    pub fn step(
        &mut self,
        m: &FingerMeasurement,
        goal: FingerGoal,
        dt_s: f64,
    ) -> Result<FingerOutput, ControlError> {
        if !m.is_finite() {
            return Err(ControlError::NonFinite {
                field: "measurement",
            });
        }
        if !(dt_s.is_finite() && dt_s > 0.0) {
            return Err(ControlError::InvalidStep { dt_s });
        }
        let g = self.gains;
        let (retracting, force_setpoint_n, position_setpoint_m, contact_n) = match goal {
            FingerGoal::Contact {
                force_setpoint_n,
                detection,
            } if force_setpoint_n.is_finite() => {
                let contact_n = match detection {
                    ContactDetection::Impact => g.gamma2_n,
                    ContactDetection::Yielding => 0.5 * (g.gamma1_n + g.gamma2_n),
                };
                (false, force_setpoint_n.max(0.0), g.x1d_m, contact_n)
            }
            FingerGoal::Retract { position_m } if position_m.is_finite() => {
                (true, 0.0, position_m, f64::INFINITY)
            }
            _ => return Err(ControlError::NonFinite { field: "goal" }),
        };
        let detection_force_n = self.filter.update(m.force_n, dt_s);
        let before = self.mode;
        self.mode = match self.switching {
            Switching::Hysteresis => match self.mode {
                Mode::Position if !retracting && detection_force_n >= contact_n => Mode::Force,
                Mode::Force if detection_force_n <= g.gamma1_n => Mode::Position,
                q => q,
            },
            Switching::Position => {
                if m.position_m >= 0.0 && !retracting {
                    Mode::Force
                } else {
                    Mode::Position
                }
            }
        };
        let switched = self.mode != before;
        if switched {
            self.switches += 1;
        }
        let actuator_force_n = match (self.mode, g.saturation) {
            (Mode::Position, None) => position_control(&g, m, position_setpoint_m),
            (Mode::Position, Some((u_p, k, _))) => {
                sat(position_control(&g, m, position_setpoint_m), u_p) - k * m.velocity_m_per_s
            }
            (Mode::Force, None) => force_control(&g, m.force_n, force_setpoint_n),
            (Mode::Force, Some((_, _, u_f))) => {
                sat(force_control(&g, m.force_n, force_setpoint_n), u_f)
            }
        };
        Ok(FingerOutput {
            actuator_force_n,
            mode: self.mode,
            position_setpoint_m,
            force_setpoint_n,
            detection_force_n,
            switched,
        })
    }
}
