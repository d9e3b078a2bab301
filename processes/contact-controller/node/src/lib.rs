//! The contact-controller process: the [`HandController`] on `plant/state` ->
//! `control/command`.
//!
//! The loop has its own interval timer at the control period, so that it keeps publishing
//! commands when the plant is gone: each period without a fresh `plant/state` is a
//! `HandController::step(None, ..)`. After `stale_limit_periods` of them the command is
//! `Hold` (the last Ok command again, for `hold_periods`; the heartbeat says `Degraded`), then
//! `Safe` (no force, fingers retract; the heartbeat says `Fault`), until states return.
//! With `react_to_state = true` (the default) a `plant/state` is answered as soon as it
//! arrives rather than at the next tick, which keeps the round trip short; the tick then only
//! steps when no state came in its period.
//!
//! `grasp/plan`, `grasp/tracked` and `force/setpoint` are read as their latest valid message.
//! With `require_plan = false` and `require_tracking = false` (the defaults) a missing or
//! not-ready plan or track does not hold the task in its approach, so that the controller and
//! the plant run on their own (`config/contact.toml`).
//!
//! A ready plan's contacts (contact i is finger i's) are the pre-shapes the fingers are placed
//! on before they close, and its steps' targets those of the regrasp moves; the plant's
//! `preshape_id`, `moving` and `in_contact` are the evidence the sequencer advances on. The
//! command carries each finger's axis (motion, pre-shape id, point, direction), whether the
//! allocator is to count its contact (`bears_load`) and the steps completed, on which the
//! planner advances the plan's `current_step`.

use std::time::{Duration, Instant};

use dexpipe_runtime::{Transport, TransportError, Waiter, Woken};
use dexpipe_world::{Hand, InvalidSetting};
use ipc_types::{
    AllocationStatus, CommandStatus as WireStatus, ControlCommand, ControlMode,
    FingerMotion as WireMotion, ForceSetpoint, GraspPlan, PlanStatus, PlantState, ProcessState,
    TaskPhase as WirePhase, TrackedGrasp, HEARTBEAT_PERIOD,
};
use serde::Deserialize;

use contact_controller::{
    design, CommandMode, CommandStatus, DesignChoices, DesignError, DesignRequest,
    FingerMeasurement, FingerMotion, FingerProgress, Gains, GripStiffness, HandCommand, HandConfig,
    HandController, MoveKind, PlanInput, PlanarContact, PlantProgress, PlantSample, RegraspMove,
    SequencerConfig, SequencerInputs, Switching, TaskPhase, TaskTiming, TrackStatus, MAX_FINGERS,
};

/// The process name: its node name and its heartbeat service `health/contact-controller`.
pub const PROCESS_NAME: &str = "contact-controller";

/// Most `stale_limit_periods`: a watchdog that waits longer than this many control periods
/// (1 s at 1 kHz) for a plant state no longer protects the hand.
pub const MAX_STALE_LIMIT_PERIODS: u32 = 1000;

/// Most `hold_periods` (5 s at 1 kHz): a hand that repeats its last command for longer
/// without news of the plant is no longer in control of it.
pub const MAX_HOLD_PERIODS: u32 = 5000;

/// The settings of the process (`[processes.contact-controller.settings]`); every key is
/// optional. The contact the gains are designed for, the fingers, the force sensor's noise and
/// the control period are `[hand]`'s: the plant's own.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ControllerSettings {
    /// Force set-point f_c^d the gains are designed for (and the default normal force), N.
    pub force_setpoint_n: f64,
    /// The free choices of the design (`[processes.contact-controller.settings.design]`).
    pub design: DesignChoices,
    /// `"hysteresis"` (the thesis) or `"position"` (the baseline of sec. 4.3).
    pub switching: Switching,
    /// Periods without a fresh plant state before the last command is held.
    pub stale_limit_periods: u32,
    /// Periods of holding the last command before the safe command (0: safe at once).
    pub hold_periods: u32,
    /// Answer a plant state as soon as it arrives (else at the next tick).
    pub react_to_state: bool,
    /// The task's timing and open position (`[processes.contact-controller.settings.task]`).
    pub task: TaskTiming,
    /// The grip's stiffness while the object is held (`[processes.contact-controller.settings.grip]`).
    pub grip: GripStiffness,
    /// Wait for a force-closure `grasp/plan` before closing.
    pub require_plan: bool,
    /// Wait for a tracked grasp on `grasp/tracked` before closing.
    pub require_tracking: bool,
}

impl Default for ControllerSettings {
    fn default() -> Self {
        Self {
            force_setpoint_n: 5.0,
            design: DesignChoices::default(),
            switching: Switching::Hysteresis,
            stale_limit_periods: 3,
            hold_periods: 0,
            react_to_state: true,
            task: TaskTiming::default(),
            grip: GripStiffness::default(),
            require_plan: false,
            require_tracking: false,
        }
    }
}

/// The settings key (from the top of the pipeline file for the hand's) of a design input.
fn design_key(field: &str) -> String {
    match field {
        "kc_n_per_m" => "hand.contact_stiffness_n_per_m".into(),
        "bc_ns_per_m" => "hand.contact_damping_ns_per_m".into(),
        "mass_kg" => "hand.finger_mass_kg".into(),
        "force_noise_sigma_n" => "hand.force_noise_sigma_n".into(),
        "control_period_s" => "hand.control_period_s".into(),
        other => other.into(),
    }
}

impl ControllerSettings {
    /// The design request of every finger of `hand`.
    pub fn design_request(&self, hand: &Hand) -> DesignRequest {
        DesignRequest {
            kc_n_per_m: hand.contact_stiffness_n_per_m,
            bc_ns_per_m: hand.contact_damping_ns_per_m,
            mass_kg: hand.finger_mass_kg,
            force_setpoint_n: self.force_setpoint_n,
            force_noise_sigma_n: hand.force_noise_sigma_n,
            control_period_s: hand.control_period_s,
            choices: self.design,
        }
    }

    /// The hand's configuration (runs the design).
    pub fn hand_config(&self, hand: &Hand) -> Result<HandConfig, InvalidSetting> {
        let err = |key: &str, reason: String| Err(InvalidSetting::new(key, reason));
        if hand.fingers > MAX_FINGERS {
            return err(
                "hand.fingers",
                format!("{} must be at most {MAX_FINGERS}", hand.fingers),
            );
        }
        if !(1..=MAX_STALE_LIMIT_PERIODS).contains(&self.stale_limit_periods) {
            return err(
                "stale_limit_periods",
                format!(
                    "must be in 1..={MAX_STALE_LIMIT_PERIODS}, got {}",
                    self.stale_limit_periods
                ),
            );
        }
        if self.hold_periods > MAX_HOLD_PERIODS {
            return err(
                "hold_periods",
                format!(
                    "must be in 0..={MAX_HOLD_PERIODS}, got {}",
                    self.hold_periods
                ),
            );
        }
        let task = &self.task;
        for (key, v) in [
            ("task.hold_s", task.hold_s),
            ("task.unload_s", task.unload_s),
            ("task.contact_settle_s", task.contact_settle_s),
            ("grip.stiffness_n_per_m", self.grip.stiffness_n_per_m),
            ("grip.damping_ns_per_m", self.grip.damping_ns_per_m),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return err(key, format!("must be finite and >= 0, got {v}"));
            }
        }
        if !task.open_position_m.is_finite() {
            return err(
                "task.open_position_m",
                format!("must be finite, got {}", task.open_position_m),
            );
        }
        if !(task.force_rate_n_per_s.is_finite() && task.force_rate_n_per_s > 0.0) {
            return err(
                "task.force_rate_n_per_s",
                format!(
                    "must be finite and > 0 (held set-points would never follow), got {}",
                    task.force_rate_n_per_s
                ),
            );
        }
        let d = design(&self.design_request(hand)).map_err(|e| match e {
            DesignError::InvalidInput { field, reason } => {
                InvalidSetting::new(design_key(field), reason)
            }
            infeasible => InvalidSetting::new("design", infeasible.to_string()),
        })?;
        // Force mode is left at gamma1: a finger that keeps touching must stay above it.
        if !(task.touch_force_n.is_finite() && task.touch_force_n > d.gamma1_n) {
            return err(
                "task.touch_force_n",
                format!(
                    "{} N must be above the design's gamma1 = {:.4} N (the hysteresis would \
                     leave force mode)",
                    task.touch_force_n, d.gamma1_n
                ),
            );
        }
        Ok(HandConfig {
            fingers: vec![Gains::from(&d); hand.fingers],
            switching: self.switching,
            stale_limit_periods: self.stale_limit_periods,
            hold_periods: self.hold_periods,
            sequencer: SequencerConfig {
                num_fingers: hand.fingers,
                default_force_n: self.force_setpoint_n,
                timing: self.task,
            },
            grip: self.grip,
            contact_stiffness_n_per_m: hand.contact_stiffness_n_per_m,
        })
    }

    /// Checks every key (including the controller design) for `hand`.
    pub fn validate(&self, hand: &Hand) -> Result<(), InvalidSetting> {
        let config = self.hand_config(hand)?;
        HandController::new(config)
            .map(|_| ())
            .map_err(|e| InvalidSetting::new("design", e.to_string()))
    }
}

/// The node's logic without the transport: messages in, `control/command` out.
#[derive(Debug, Clone)]
pub struct ControllerNode {
    settings: ControllerSettings,
    hand: HandController,
    inputs: SequencerInputs,
    /// `seq` and stamp of the newest plant state seen.
    last_state: Option<(u64, u64)>,
    last_command: Option<HandCommand>,
    /// `seq` of the latest `grasp/plan` (a set-point names the plan it was allocated for).
    plan_seq: u64,
    /// `[hand]`'s control period, s.
    period_s: f64,
    /// The plant restarts already logged.
    plant_restarts_logged: u64,
}

impl ControllerNode {
    /// A node with validated `settings` controlling `hand`.
    pub fn new(settings: ControllerSettings, hand: &Hand) -> Result<Self, InvalidSetting> {
        let period_s = hand.control_period_s;
        let hand = HandController::new(settings.hand_config(hand)?)
            .map_err(|e| InvalidSetting::new("design", e.to_string()))?;
        let mut node = Self {
            period_s,
            settings,
            hand,
            inputs: SequencerInputs::default(),
            last_state: None,
            last_command: None,
            plan_seq: 0,
            plant_restarts_logged: 0,
        };
        node.inputs.plan = node.default_plan();
        if !node.settings.require_tracking {
            node.inputs.tracked = TrackStatus::Synthesised;
        }
        Ok(node)
    }

    fn default_plan(&self) -> PlanInput {
        PlanInput {
            grasp_ready: !self.settings.require_plan,
            ..PlanInput::default()
        }
    }

    /// The hand controller.
    pub fn hand(&self) -> &HandController {
        &self.hand
    }

    /// The inputs the sequencer reads.
    pub fn inputs(&self) -> &SequencerInputs {
        &self.inputs
    }

    /// Takes a `grasp/plan`: the plan (named by its contour's `seq`), its current contacts
    /// (contact i is finger i's, in the object's plane) when it is a ready force-closure
    /// grasp, every step's move and target, and its current step. A contact or target whose
    /// normal is not a direction ends the list there (no pre-shape onto it).
    pub fn on_plan(&mut self, plan: &GraspPlan) {
        let status = PlanStatus::from_wire(plan.status);
        let ready = matches!(status, Some(PlanStatus::Planned | PlanStatus::Done))
            && plan.force_closure == 1;
        let num_contacts = (plan.num_contacts as usize).min(plan.contacts.len());
        let contacts = if ready {
            plan.contacts[..num_contacts]
                .iter()
                .map_while(|c| {
                    planar_contact(
                        [c.position_m[0], c.position_m[1]],
                        [c.normal[0], c.normal[1]],
                    )
                })
                .collect()
        } else {
            Vec::new()
        };
        let n = (plan.num_steps as usize).min(plan.steps.len());
        let moves = plan.steps[..n]
            .iter()
            .map_while(|s| {
                Some(RegraspMove {
                    finger: s.finger as usize,
                    kind: match ipc_types::MoveKind::from_wire(s.kind) {
                        Some(ipc_types::MoveKind::Jump) => MoveKind::Jump,
                        _ => MoveKind::Slide,
                    },
                    target: planar_contact(s.point_m, s.normal)?,
                })
            })
            .collect();
        self.plan_seq = plan.header.seq;
        self.inputs.plan = PlanInput {
            grasp_ready: ready || !self.settings.require_plan,
            plan_id: plan.contour_seq,
            contacts,
            moves,
            current_step: plan.current_step as usize,
        };
    }

    /// Takes a `grasp/tracked`.
    pub fn on_tracked(&mut self, tracked: &TrackedGrasp) {
        let status = match ipc_types::TrackStatus::from_wire(tracked.status) {
            Some(ipc_types::TrackStatus::Synthesised) => TrackStatus::Synthesised,
            Some(ipc_types::TrackStatus::Translated) => TrackStatus::Translated,
            _ => TrackStatus::Lost,
        };
        self.inputs.tracked = if status == TrackStatus::Lost && !self.settings.require_tracking {
            TrackStatus::Synthesised
        } else {
            status
        };
    }

    /// Takes a `force/setpoint`: the normal components of an optimal allocation.
    pub fn on_setpoint(&mut self, setpoint: &ForceSetpoint) {
        self.inputs.allocation_for_plan = setpoint.plan_seq == self.plan_seq;
        if AllocationStatus::from_wire(setpoint.status) != Some(AllocationStatus::Optimal) {
            self.inputs.normal_forces_n = None;
            return;
        }
        let n = (setpoint.num_contacts as usize).min(MAX_FINGERS);
        let mut forces = [self.settings.force_setpoint_n; MAX_FINGERS];
        for (f, c) in forces.iter_mut().zip(&setpoint.forces_n[..n]) {
            *f = c[0];
        }
        self.inputs.normal_forces_n = Some(forces);
    }

    /// One control period: `state` is the plant state received in it, if any. Returns the
    /// command to publish with the `seq` and stamp of the plant state it answers (the newest
    /// seen; 0 before any).
    pub fn step(&mut self, state: Option<&PlantState>) -> (ControlCommand, u64) {
        let sample = state.map(|s| {
            self.last_state = Some((s.header.seq, s.header.stamp_ns));
            let n = (s.num_fingers as usize).min(MAX_FINGERS);
            let mut fingers = [FingerMeasurement::default(); MAX_FINGERS];
            let mut progress = PlantProgress {
                approach_complete: s.approach_complete == 1,
                ..PlantProgress::default()
            };
            for ((out, p), f) in fingers
                .iter_mut()
                .zip(&mut progress.fingers)
                .zip(&s.fingers[..n])
            {
                *out = FingerMeasurement {
                    position_m: f.position_m,
                    velocity_m_per_s: f.velocity_m_per_s,
                    force_n: f.force_n,
                };
                *p = FingerProgress {
                    preshape_id: f.preshape_id,
                    moving: f.moving == 1,
                    in_contact: f.in_contact == 1,
                };
            }
            PlantSample {
                num_fingers: n,
                fingers,
                progress,
                fault: ipc_types::PlantStatus::from_wire(s.status)
                    == Some(ipc_types::PlantStatus::Fault),
                time_s: s.sim_time_ns as f64 * 1e-9,
            }
        });
        let command = self.hand.step(sample.as_ref(), &self.inputs, self.period_s);
        if self.hand.plant_restarts() != self.plant_restarts_logged {
            self.plant_restarts_logged = self.hand.plant_restarts();
            log::warn!(
                "the plant's clock went back: a new plant or device; closing again ({} so far)",
                self.plant_restarts_logged
            );
        }
        let (seq, stamp) = self.last_state.unwrap_or((0, 0));
        let mut msg = ControlCommand {
            state_seq: seq,
            phase: wire_phase(command.phase).to_wire(),
            status: match command.status {
                CommandStatus::Ok => WireStatus::Ok,
                CommandStatus::Safe => WireStatus::Safe,
                CommandStatus::Hold => WireStatus::Hold,
            }
            .to_wire(),
            num_fingers: command.num_fingers as u32,
            completed_steps: u32::try_from(command.completed_steps).unwrap_or(u32::MAX),
            ..ControlCommand::default()
        };
        for (out, f) in msg
            .fingers
            .iter_mut()
            .zip(&command.fingers[..command.num_fingers])
        {
            out.actuator_force_n = f.actuator_force_n;
            out.position_setpoint_m = f.position_setpoint_m;
            out.force_setpoint_n = f.force_setpoint_n;
            out.mode = match f.mode {
                CommandMode::Off => ControlMode::Off,
                CommandMode::Position => ControlMode::Position,
                CommandMode::Force => ControlMode::Force,
            }
            .to_wire();
            out.motion = match f.axis.motion {
                FingerMotion::Hold => WireMotion::Hold,
                FingerMotion::Place => WireMotion::Place,
                FingerMotion::Slide => WireMotion::Slide,
            }
            .to_wire();
            out.preshape_id = f.axis.preshape_id;
            out.preshape_point_m = f.axis.preshape.point_m;
            out.preshape_direction = f.axis.preshape.normal;
            out.bears_load = u32::from(f.bears_load);
        }
        self.last_command = Some(command);
        (msg, stamp)
    }

    /// The state and status text for the heartbeat: `Fault` while the command is safe; the
    /// stage and what it waits for otherwise (`regrasp 3/9 jump finger 0: waiting for
    /// pre-shape 7`).
    pub fn health(&self) -> (ProcessState, String) {
        let phase = wire_phase(self.hand.phase());
        match &self.last_command {
            None => (ProcessState::Starting, "no period run yet".into()),
            Some(c) if c.status == CommandStatus::Safe => (
                ProcessState::Fault,
                format!(
                    "safe: no fresh, fault-free plant/state for {} periods (phase {phase})",
                    self.hand.watchdog().missed_periods()
                ),
            ),
            Some(c) if c.status == CommandStatus::Hold => (
                ProcessState::Degraded,
                format!(
                    "holding the last command: no fresh, fault-free plant/state for {} periods \
                     (phase {phase})",
                    self.hand.watchdog().missed_periods()
                ),
            ),
            Some(c) => {
                let modes: Vec<&str> = c.fingers[..c.num_fingers]
                    .iter()
                    .map(|f| match f.mode {
                        CommandMode::Off => "off",
                        CommandMode::Position => "position",
                        CommandMode::Force => "force",
                    })
                    .collect();
                let stage = match (c.phase, c.active_move) {
                    (TaskPhase::Regrasp { step, .. }, Some(mv)) => format!(
                        "regrasp {}/{} {} finger {}",
                        step + 1,
                        self.inputs.plan.moves.len(),
                        mv.kind,
                        mv.finger
                    ),
                    _ => format!("phase {phase}"),
                };
                (
                    ProcessState::Running,
                    format!(
                        "{stage}: {}; modes {}, {} regrasp steps done",
                        c.awaiting,
                        modes.join("/"),
                        c.completed_steps
                    ),
                )
            }
        }
    }
}

fn wire_phase(phase: TaskPhase) -> WirePhase {
    match phase {
        TaskPhase::Idle => WirePhase::Idle,
        TaskPhase::Approach => WirePhase::Approach,
        TaskPhase::PreShape => WirePhase::PreShape,
        TaskPhase::Close => WirePhase::Close,
        TaskPhase::Hold => WirePhase::Hold,
        TaskPhase::Regrasp { .. } => WirePhase::Regrasp,
        TaskPhase::Release => WirePhase::Release,
        TaskPhase::Done => WirePhase::Done,
    }
}

/// A contact in the object's plane with its normal made a unit vector; `None` when the
/// normal is not a direction.
fn planar_contact(point_m: [f64; 2], normal: [f64; 2]) -> Option<PlanarContact> {
    let length = normal[0].hypot(normal[1]);
    (length.is_finite() && length > 1e-9 && point_m.iter().all(|v| v.is_finite())).then(|| {
        PlanarContact {
            point_m,
            normal: normal.map(|v| v / length),
        }
    })
}

/// Why the node stopped other than by a signal.
#[derive(Debug, thiserror::Error)]
pub enum NodeError {
    /// The settings are unusable.
    #[error("invalid contact-controller settings: {0}")]
    Settings(#[from] InvalidSetting),
    /// The transport failed.
    #[error(transparent)]
    Transport(#[from] TransportError),
}

/// The process loop: subscribes `plant/state`, `grasp/plan`, `grasp/tracked` and
/// `force/setpoint`, publishes `control/command` and the heartbeat, until SIGINT or SIGTERM.
pub fn run(
    settings: ControllerSettings,
    hand: &Hand,
    transport: &Transport,
) -> Result<(), NodeError> {
    run_until(settings, hand, transport, None)
}

/// [`run`], ending also at `deadline` (for benchmarks and tests in one process).
pub fn run_until(
    settings: ControllerSettings,
    hand: &Hand,
    transport: &Transport,
    deadline: Option<Instant>,
) -> Result<(), NodeError> {
    let period = Duration::from_secs_f64(hand.control_period_s);
    let react = settings.react_to_state;
    let mut node = ControllerNode::new(settings, hand)?;
    let states = transport.subscriber::<PlantState>()?;
    let plans = transport.subscriber::<GraspPlan>()?;
    let tracked = transport.subscriber::<TrackedGrasp>()?;
    let setpoints = transport.subscriber::<ForceSetpoint>()?;
    let mut commands = transport.publisher::<ControlCommand>()?;
    let waiter = Waiter::new()?;
    let tick = waiter.every(period)?;
    let on_state = waiter.attach(&states)?;
    // A cycle is one step and its command, held to the control period.
    let cycles = transport.cycle_timer(Some(period));
    let mut heartbeat = transport.heartbeat()?.start(&waiter, node.health())?;
    let mut woken = Woken::default();
    let mut stepped_this_period = false;
    let mut reported_status = WireStatus::Ok.to_wire();
    while let Ok(()) = waiter.wait(HEARTBEAT_PERIOD, &mut woken)? {
        if deadline.is_some_and(|d| Instant::now() >= d) {
            break;
        }
        let ticked = woken.fired(&tick);
        let state_event = woken.fired(&on_state);
        if !(ticked || state_event) {
            heartbeat.report_if_due(&woken, || node.health())?;
            continue;
        }
        // With react_to_state, answer a state on arrival; otherwise only at ticks.
        let take_state = if react { true } else { ticked };
        let fresh = if take_state { states.latest() } else { None };
        let must_step = fresh.is_some() || (ticked && !stepped_this_period);
        if must_step {
            let cycle = cycles.start();
            if let Some(p) = plans.latest() {
                node.on_plan(&p);
            }
            if let Some(t) = tracked.latest() {
                node.on_tracked(&t);
            }
            if let Some(s) = setpoints.latest() {
                node.on_setpoint(&s);
            }
            let (msg, origin) = node.step(fresh.as_deref());
            drop(fresh);
            commands.publish((origin > 0).then_some(origin), |m| *m = msg)?;
            cycle.finish();
            stepped_this_period = true;
            // Holding or going safe, or leaving either, is news for the supervisor now, not
            // at the next beat: a plant restarted at once can end a fault within one
            // heartbeat period.
            if msg.status != reported_status {
                heartbeat.report(node.health())?;
                reported_status = msg.status;
            }
        }
        if ticked {
            // A new period starts: the next tick steps unless a state arrives first.
            stepped_this_period = false;
        }
        heartbeat.report_if_due(&woken, || node.health())?;
    }
    heartbeat.last_beat("stopping on a signal");
    Ok(())
}

#[cfg(test)]
mod node_tests {
    use super::*;

    #[test]
    fn defaults_validate_and_unknown_keys_are_refused() {
        let s: ControllerSettings = toml::from_str("").expect("empty settings");
        assert_eq!(s, ControllerSettings::default());
        s.validate(&Hand::default()).expect("defaults are valid");
        assert!(toml::from_str::<ControllerSettings>("stale_limit = 3").is_err());
        // The hand's facts are not the controller's keys.
        assert!(toml::from_str::<ControllerSettings>("stiffness_n_per_m = 1e4").is_err());
        let s: ControllerSettings =
            toml::from_str("switching = \"position\"\n[design]\nsaturated = true")
                .expect("settings");
        s.validate(&Hand::default()).expect("valid");
    }

    #[test]
    fn bad_settings_name_their_key() {
        let key = |text: &str| {
            toml::from_str::<ControllerSettings>(text)
                .expect("parse")
                .validate(&Hand::default())
                .expect_err("invalid")
                .key
        };
        assert_eq!(key("stale_limit_periods = 0"), "stale_limit_periods");
        assert_eq!(key("hold_periods = 5001"), "hold_periods");
        assert_eq!(key("force_setpoint_n = -1.0"), "force_setpoint_n");
        assert_eq!(key("[design]\np2 = -1.0"), "design.p2");
        assert_eq!(key("[task]\nhold_s = -1.0"), "task.hold_s");
        assert_eq!(key("[task]\nunload_s = -0.1"), "task.unload_s");
        assert_eq!(
            key("[task]\ncontact_settle_s = -0.1"),
            "task.contact_settle_s"
        );
        assert_eq!(
            key("[task]\ncontact_settle_s = nan"),
            "task.contact_settle_s"
        );
        // The default design's gamma1 is about 0.35 N.
        assert_eq!(key("[task]\ntouch_force_n = 0.3"), "task.touch_force_n");
        let s: ControllerSettings = toml::from_str("[task]\ntouch_force_n = 0.4").expect("parse");
        s.validate(&Hand::default()).expect("above gamma1");
        // The move timers are gone: moves advance on the plant's evidence.
        assert!(toml::from_str::<ControllerSettings>("[task]\nslide_s = 0.5").is_err());
        assert!(toml::from_str::<ControllerSettings>("hold_s = 1.0").is_err());
        // A design input that is the hand's is named as the hand's key.
        let soft = Hand {
            contact_stiffness_n_per_m: -1.0,
            ..Hand::default()
        };
        assert_eq!(
            ControllerSettings::default()
                .validate(&soft)
                .expect_err("invalid")
                .key,
            "hand.contact_stiffness_n_per_m"
        );
        let five = Hand {
            fingers: 5,
            ..Hand::default()
        };
        assert_eq!(
            ControllerSettings::default()
                .validate(&five)
                .expect_err("invalid")
                .key,
            "hand.fingers"
        );
    }

    fn state(seq: u64, position_m: f64) -> PlantState {
        let mut s = PlantState {
            num_fingers: 3,
            approach_complete: 1,
            ..PlantState::default()
        };
        s.header.seq = seq;
        s.header.stamp_ns = 1000 + seq;
        for f in &mut s.fingers[..3] {
            f.position_m = position_m;
        }
        s
    }

    #[test]
    fn answers_states_and_goes_safe_on_the_third_missed_period() {
        let mut node =
            ControllerNode::new(ControllerSettings::default(), &Hand::default()).expect("node");
        let (first, _) = node.step(None);
        assert_eq!(first.status, WireStatus::Safe.to_wire());
        for seq in 1..=5 {
            let (cmd, origin) = node.step(Some(&state(seq, -1e-3)));
            assert_eq!(cmd.state_seq, seq);
            assert_eq!(origin, 1000 + seq);
            assert_eq!(cmd.status, WireStatus::Ok.to_wire());
            assert_eq!(cmd.num_fingers, 3);
        }
        assert_eq!(node.health().0, ProcessState::Running);
        let statuses: Vec<u32> = (0..3).map(|_| node.step(None).0.status).collect();
        assert_eq!(
            statuses,
            [
                WireStatus::Ok.to_wire(),
                WireStatus::Ok.to_wire(),
                WireStatus::Safe.to_wire()
            ]
        );
        let (safe, _) = node.step(None);
        assert_eq!(safe.state_seq, 5);
        assert!(safe.fingers[..3]
            .iter()
            .all(|f| f.actuator_force_n == 0.0 && f.mode == ControlMode::Off.to_wire()));
        assert_eq!(node.health().0, ProcessState::Fault);
        let (back, _) = node.step(Some(&state(6, -1e-3)));
        assert_eq!(back.status, WireStatus::Ok.to_wire());
        assert_eq!(back.state_seq, 6);
    }

    #[test]
    fn holds_the_last_command_for_hold_periods_then_goes_safe() {
        let settings = ControllerSettings {
            hold_periods: 2,
            ..ControllerSettings::default()
        };
        let mut node = ControllerNode::new(settings, &Hand::default()).expect("node");
        let mut last_ok = None;
        for seq in 1..=5 {
            last_ok = Some(node.step(Some(&state(seq, -1e-3))).0);
        }
        let last_ok = last_ok.expect("ok");
        let run: Vec<(ControlCommand, ProcessState)> = (0..5)
            .map(|_| {
                let (c, _) = node.step(None);
                (c, node.health().0)
            })
            .collect();
        let statuses: Vec<u32> = run.iter().map(|(c, _)| c.status).collect();
        let (ok, hold, safe) = (
            WireStatus::Ok.to_wire(),
            WireStatus::Hold.to_wire(),
            WireStatus::Safe.to_wire(),
        );
        assert_eq!(statuses, [ok, ok, hold, hold, safe]);
        let (held, state) = &run[2];
        assert_eq!(*state, ProcessState::Degraded);
        assert_eq!(run[4].1, ProcessState::Fault);
        for (h, f) in held.fingers.iter().zip(&last_ok.fingers) {
            assert_eq!(h.actuator_force_n, f.actuator_force_n);
            assert_eq!(h.mode, f.mode);
            assert_eq!(h.motion, WireMotion::Hold.to_wire());
        }
    }

    #[test]
    fn plan_and_tracking_gate_the_close_only_when_required() {
        let settings = ControllerSettings {
            require_plan: true,
            require_tracking: true,
            ..ControllerSettings::default()
        };
        let mut node = ControllerNode::new(settings, &Hand::default()).expect("node");
        for seq in 1..=10 {
            node.step(Some(&state(seq, -1e-3)));
        }
        assert_eq!(node.hand().phase(), TaskPhase::Approach);
        let mut plan = GraspPlan {
            status: PlanStatus::Planned.to_wire(),
            force_closure: 1,
            num_steps: 1,
            ..empty_plan()
        };
        plan.steps[0].kind = ipc_types::MoveKind::Jump.to_wire();
        plan.steps[0].finger = 2;
        plan.steps[0].point_m = [0.01, 0.02];
        plan.steps[0].normal = [0.0, -2.0];
        node.on_plan(&plan);
        let mv = node.inputs().plan.moves[0];
        assert_eq!((mv.kind, mv.finger), (MoveKind::Jump, 2));
        assert_eq!(mv.target.point_m, [0.01, 0.02]);
        assert_eq!(mv.target.normal, [0.0, -1.0], "normalised");
        assert!(
            node.inputs().plan.contacts.is_empty(),
            "the plan has no contacts"
        );
        node.step(Some(&state(11, -1e-3)));
        assert_eq!(node.hand().phase(), TaskPhase::Approach, "no track yet");
        node.on_tracked(&TrackedGrasp {
            status: ipc_types::TrackStatus::Translated.to_wire(),
            ..TrackedGrasp::default()
        });
        node.step(Some(&state(12, -1e-3)));
        assert_eq!(node.hand().phase(), TaskPhase::Close);
        // Without the requirements the default run closes at once.
        let mut free =
            ControllerNode::new(ControllerSettings::default(), &Hand::default()).expect("node");
        free.step(Some(&state(1, -1e-3)));
        free.step(Some(&state(2, -1e-3)));
        assert_eq!(free.hand().phase(), TaskPhase::Close);
    }

    /// A force-closure plan of three contacts on a circle, finger 0 jumps, then finger 2
    /// slides.
    fn two_move_plan() -> GraspPlan {
        let mut plan = GraspPlan {
            status: PlanStatus::Planned.to_wire(),
            force_closure: 1,
            num_contacts: 3,
            num_steps: 2,
            contour_seq: 5,
            ..empty_plan()
        };
        for (i, c) in plan.contacts[..3].iter_mut().enumerate() {
            let (sin, cos) = (2.0 * i as f64).sin_cos();
            c.finger = i as u32;
            c.position_m = [0.04 * cos, 0.04 * sin, 0.0];
            c.normal = [-cos, -sin, 0.0];
        }
        plan.steps[0].finger = 0;
        plan.steps[0].kind = ipc_types::MoveKind::Jump.to_wire();
        plan.steps[0].point_m = [0.04 * 1f64.cos(), 0.04 * 1f64.sin()];
        plan.steps[0].normal = [-(1f64.cos()), -(1f64.sin())];
        plan.steps[1].finger = 2;
        plan.steps[1].kind = ipc_types::MoveKind::Slide.to_wire();
        plan.steps[1].point_m = [0.04 * 4.2f64.cos(), 0.04 * 4.2f64.sin()];
        plan.steps[1].normal = [-(4.2f64.cos()), -(4.2f64.sin())];
        plan
    }

    #[test]
    fn commands_carry_pre_shapes_loads_and_the_stage() {
        let mut node =
            ControllerNode::new(ControllerSettings::default(), &Hand::default()).expect("node");
        node.on_plan(&two_move_plan());
        assert_eq!(node.inputs().plan.contacts.len(), 3);
        assert_eq!(node.inputs().plan.plan_id, 5);
        // An allocation for every finger (and, as far as this node knows, for any two: a jump
        // the others cannot hold alone is not made).
        let mut setpoint = ForceSetpoint {
            status: AllocationStatus::Optimal.to_wire(),
            num_contacts: 3,
            ..ForceSetpoint::default()
        };
        for f in &mut setpoint.forces_n[..3] {
            f[0] = 5.0;
        }
        node.on_setpoint(&setpoint);
        node.step(Some(&state(1, -1e-3)));
        let (cmd, _) = node.step(Some(&state(2, -1e-3)));
        assert_eq!(cmd.phase, WirePhase::PreShape.to_wire());
        let mut sent = cmd;
        sent.header.seq = 1;
        sent.header.stamp_ns = 1;
        sent.header.schema_version = ipc_types::SCHEMA_VERSION;
        assert_eq!(sent.validate(), Ok(()));
        let ids: Vec<u32> = cmd.fingers[..3].iter().map(|f| f.preshape_id).collect();
        for (i, f) in cmd.fingers[..3].iter().enumerate() {
            assert_eq!(f.motion, WireMotion::Place.to_wire());
            assert_ne!(f.preshape_id, 0);
            assert_eq!(f.bears_load, 1);
            let c = two_move_plan().contacts[i];
            assert_eq!(f.preshape_point_m, [c.position_m[0], c.position_m[1]]);
            assert!((f.preshape_direction[0] - c.normal[0]).abs() < 1e-12);
        }
        let text = node.health().1;
        assert!(text.contains("waiting for pre-shapes"), "{text}");
        // The plant reports the pre-shapes reached, then the fingers touch.
        let reached = |seq: u64, force_n: f64| {
            let mut s = state(seq, 1e-4);
            for (f, id) in s.fingers[..3].iter_mut().zip(&ids) {
                f.preshape_id = *id;
                f.force_n = force_n;
                f.in_contact = u32::from(force_n > 0.0);
            }
            s
        };
        let (cmd, _) = node.step(Some(&reached(3, 0.0)));
        assert_eq!(cmd.phase, WirePhase::Close.to_wire());
        assert_eq!(cmd.fingers[0].motion, WireMotion::Hold.to_wire(), "arrived");
        let mut seq = 4;
        let mut next = |node: &mut ControllerNode| {
            seq += 1;
            node.step(Some(&reached(seq, 5.0))).0
        };
        next(&mut node);
        assert_eq!(next(&mut node).phase, WirePhase::Hold.to_wire());
        // After hold_s (1 s at 1 kHz) the jump of finger 0 unloads it.
        let mut cmd = next(&mut node);
        for _ in 0..1100 {
            if cmd.phase == WirePhase::Regrasp.to_wire() {
                break;
            }
            cmd = next(&mut node);
        }
        assert_eq!(cmd.phase, WirePhase::Regrasp.to_wire());
        let loads: Vec<u32> = cmd.fingers[..3].iter().map(|f| f.bears_load).collect();
        assert_eq!(loads, [0, 1, 1]);
        assert_eq!(cmd.completed_steps, 0);
        let text = node.health().1;
        assert!(
            text.starts_with("regrasp 1/2 jump finger 0: unloading"),
            "{text}"
        );
        // The allocator answers the load mask: fingers 1 and 2 alone.
        setpoint.forces_n[0][0] = 0.0;
        node.on_setpoint(&setpoint);
        // After unload_s it is placed onto its new contact with a new id.
        for _ in 0..310 {
            cmd = next(&mut node);
        }
        let jump = cmd.fingers[0];
        assert_eq!(jump.motion, WireMotion::Place.to_wire());
        assert!(jump.preshape_id > ids.iter().copied().max().unwrap_or(0));
        assert_eq!(jump.preshape_point_m, two_move_plan().steps[0].point_m);
        let text = node.health().1;
        assert!(
            text.starts_with(&format!(
                "regrasp 1/2 jump finger 0: waiting for pre-shape {}",
                jump.preshape_id
            )),
            "{text}"
        );
        assert_eq!(
            cmd.completed_steps, 0,
            "no step without the plant's evidence"
        );
    }

    fn empty_plan() -> GraspPlan {
        GraspPlan {
            header: ipc_types::MsgHeader::default(),
            contour_seq: 0,
            status: 0,
            num_contacts: 0,
            contacts: [ipc_types::PlanContact::default(); ipc_types::MAX_CONTACTS],
            force_closure: 0,
            num_steps: 0,
            current_step: 0,
            mu: 0.0,
            quality: 0.0,
            steps: [ipc_types::RegraspStep::default(); ipc_types::MAX_REGRASP_STEPS],
            ..<GraspPlan as ipc_types::Message>::zeroed()
        }
    }

    #[test]
    fn an_optimal_allocation_sets_the_normal_forces() {
        let mut node =
            ControllerNode::new(ControllerSettings::default(), &Hand::default()).expect("node");
        let mut sp = ForceSetpoint {
            status: AllocationStatus::Optimal.to_wire(),
            num_contacts: 2,
            ..ForceSetpoint::default()
        };
        sp.forces_n[0] = [3.0, 0.1, 0.0];
        sp.forces_n[1] = [4.0, 0.0, 0.2];
        node.on_setpoint(&sp);
        assert_eq!(node.inputs().normal_forces_n, Some([3.0, 4.0, 5.0, 5.0]));
        sp.status = AllocationStatus::Infeasible.to_wire();
        node.on_setpoint(&sp);
        assert_eq!(node.inputs().normal_forces_n, None);
    }
}
