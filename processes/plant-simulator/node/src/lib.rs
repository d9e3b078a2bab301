//! The plant-simulator process: the [`HandPlant`] on `control/command` and `plant/state`.
//!
//! Every control period the node applies the `control/command`s received, in order: each
//! finger's actuator force and mode, its pre-shape motion (a new `preshape_id` starts a Place
//! or Slide to `preshape_point_m`/`preshape_direction`, object frame), the task phase (the
//! first Ok command in Hold or Regrasp lifts the object off its support) and the safe status
//! (the plant's own retract servo). A command the subscriber drops as structurally invalid
//! (e.g. a NaN actuator force) or that the plant rejects (a wrong finger count, a pre-shape
//! off the boundary) is counted in `rejected_commands` and the last valid command stays
//! applied. The node then advances the simulation by one period and publishes `plant/state`:
//! the noisy fingers with their reached pre-shape, motion and slip, the verdict, the
//! object's pose from the physics and the grasp record.
//!
//! Pacing: with `realtime = true` a [`Waiter`] interval of `hand.control_period_s / speedup`
//! drives the loop (`speedup = 1` is real time, `speedup = 10` runs simulated time ten times
//! faster). With `realtime = false` the plant runs in lockstep with the controller: it steps as
//! soon as the command answering its last state arrives, and after one control period of wall
//! time without one.
//! A period whose work takes longer than its wall-clock budget counts as a cycle overrun.

use std::time::{Duration, Instant};

use dexpipe_runtime::{Transport, TransportError, Waiter, Woken};
use dexpipe_world::{InvalidSetting, Model};
use ipc_types::{
    CommandStatus, ControlCommand, ControlMode, PlantState as PlantStateMsg, ProcessState,
    TaskPhase, HEARTBEAT_PERIOD,
};
use serde::Deserialize;

use plant_simulator::grasp::{
    GraspError, PreShape, PreShapeMotion, Verdict, VerdictConfig, WrenchKeyframe, WrenchSchedule,
    MAX_SUBSTEPS,
};
use plant_simulator::{
    CameraKeyframe, CameraPath, FingerCommand, FingerMode, FingerMotion, HandPhase, HandPlant,
    HandPlantConfig, NoiseConfig, PlantError, PlantState, PlantStatus, SafeRetract, MAX_FINGERS,
};

/// The process name: its node name and its heartbeat service `health/plant-simulator`.
pub const PROCESS_NAME: &str = "plant-simulator";

/// The fingers' initial state (`[initial]`): every finger starts here on its initial closing
/// axis.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct InitialSettings {
    /// Position along the axis from where it enters the object, inward positive, m.
    pub position_m: f64,
    /// Velocity, m/s.
    pub velocity_m_per_s: f64,
}

impl Default for InitialSettings {
    /// 1 mm outside the surface, at rest (the thesis's sec. 4.6 start).
    fn default() -> Self {
        Self {
            position_m: -1e-3,
            velocity_m_per_s: 0.0,
        }
    }
}

/// Where the real object differs from `[world]`'s model of it (`[world_override]`): the plant
/// simulates these values while every other process plans with the world's. Empty by
/// default; a test sets it to run a mis-modelled world.
#[derive(Debug, Clone, Copy, PartialEq, Default, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct WorldOverride {
    /// The true friction coefficient.
    pub friction_coefficient: Option<f64>,
    /// The true mass, kg.
    pub mass_kg: Option<f64>,
}

/// One camera keyframe (`[[camera.keyframes]]`).
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CameraKeyframeSettings {
    /// When, s.
    pub time_s: f64,
    /// Camera centre in the world, m.
    pub position_m: [f64; 3],
    /// Rotation about the world z axis, rad.
    #[serde(default)]
    pub yaw_rad: f64,
    /// Tilt of the optical axis from straight down, rad.
    #[serde(default)]
    pub tilt_rad: f64,
}

/// The camera approach (`[camera]`): a straight approach from `start_m` to `end_m` over
/// `approach_s`, unless `keyframes` is given.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CameraSettings {
    /// Start of the straight approach, m.
    pub start_m: [f64; 3],
    /// End of the straight approach (the pre-grasp pose), m.
    pub end_m: [f64; 3],
    /// Duration of the straight approach, s.
    pub approach_s: f64,
    /// A keyframed path instead of the straight approach (non-empty to use).
    pub keyframes: Vec<CameraKeyframeSettings>,
}

impl Default for CameraSettings {
    fn default() -> Self {
        Self {
            start_m: [0.0, 0.0, 0.5],
            end_m: [0.0, 0.0, 0.3],
            approach_s: 1.0,
            keyframes: Vec::new(),
        }
    }
}

/// The retract servo of safe commands (`[safe_retract]`); unset gains scale with the finger
/// mass m: `25 m` N/m and `10 m` N s/m.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize, Default)]
#[serde(deny_unknown_fields, default)]
pub struct SafeRetractSettings {
    /// Stiffness, N/m.
    pub stiffness_n_per_m: Option<f64>,
    /// Damping, N s/m.
    pub damping_ns_per_m: Option<f64>,
}

/// The settings of the process (`[processes.plant-simulator.settings]`); every key is
/// optional. The object's shape, friction, mass, pose and gravity are `[world]`'s (unless
/// `[world_override]` says the real object differs); the fingers, their contact, the force
/// sensor's noise and the control period are `[hand]`'s.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PlantSettings {
    /// Every finger's initial state.
    pub initial: InitialSettings,
    /// The other measurement noise and the seed (the force noise is `[hand]`'s).
    pub noise: NoiseConfig,
    /// Fewest integrator sub-steps per control period (the stability bound may take more).
    pub substeps: u32,
    /// The camera approach.
    pub camera: CameraSettings,
    /// Where the real object differs from the world's model.
    pub world_override: WorldOverride,
    /// The retract servo of safe commands.
    pub safe_retract: SafeRetractSettings,
    /// The verdict's thresholds.
    pub verdict: VerdictConfig,
    /// How fingers reach pre-shapes and slide.
    pub preshape: PreShapeMotion,
    /// External wrench keyframes on the object, world frame (none by default).
    pub external_wrench: Vec<WrenchKeyframe>,
    /// The arm lifts the object off its support once the hand holds it (default); `false`:
    /// it stays on its support, a fixed object to regulate contact forces against.
    pub lift: bool,
    /// Paced by the wall clock (else lockstep with the controller).
    pub realtime: bool,
    /// Simulated seconds per wall-clock second when `realtime`, (0, 1000].
    pub speedup: f64,
}

impl Default for PlantSettings {
    fn default() -> Self {
        Self {
            initial: InitialSettings::default(),
            noise: NoiseConfig::default(),
            substeps: 10,
            camera: CameraSettings::default(),
            world_override: WorldOverride::default(),
            safe_retract: SafeRetractSettings::default(),
            verdict: VerdictConfig::default(),
            preshape: PreShapeMotion::default(),
            external_wrench: Vec::new(),
            lift: true,
            realtime: true,
            speedup: 1.0,
        }
    }
}

/// The setting a plant error is about.
fn from_plant(e: PlantError) -> InvalidSetting {
    match e {
        PlantError::InvalidConfig { field, reason } => InvalidSetting::new(field, reason),
        PlantError::Grasp(e) => from_grasp(e),
        other => InvalidSetting::new("settings", other.to_string()),
    }
}

/// The setting a physics error is about (its fields are named like the settings' keys).
fn from_grasp(e: GraspError) -> InvalidSetting {
    match &e {
        GraspError::InvalidParameter { field, .. } => {
            InvalidSetting::new(field.clone(), e.to_string())
        }
        _ => InvalidSetting::new("settings", e.to_string()),
    }
}

impl PlantSettings {
    /// Checks every key (by building the plant for `model`).
    pub fn validate(&self, model: &Model) -> Result<(), InvalidSetting> {
        HandPlant::new(self.plant_config(model)?)
            .map(|_| ())
            .map_err(from_plant)
    }

    /// The plant's configuration: `model`'s object and hand with these settings.
    pub fn plant_config(&self, model: &Model) -> Result<HandPlantConfig, InvalidSetting> {
        let err = |key: &str, reason: String| Err(InvalidSetting::new(key, reason));
        if !(self.speedup.is_finite() && self.speedup > 0.0 && self.speedup <= 1000.0) {
            return err("speedup", format!("{} must be in (0, 1000]", self.speedup));
        }
        let period_s = model.hand.control_period_s;
        if period_s / self.speedup < 1e-5 {
            return err(
                "speedup",
                format!(
                    "hand.control_period_s / speedup = {} s is below the 10 us the timer can pace",
                    period_s / self.speedup
                ),
            );
        }
        if !(1..=MAX_SUBSTEPS).contains(&self.substeps) {
            return err(
                "substeps",
                format!("{} must be in 1..={MAX_SUBSTEPS}", self.substeps),
            );
        }
        let camera_path = if self.camera.keyframes.is_empty() {
            if !(self.camera.approach_s.is_finite() && self.camera.approach_s >= 0.0) {
                return err(
                    "camera.approach_s",
                    format!("{} must be finite and >= 0", self.camera.approach_s),
                );
            }
            CameraPath::straight_approach(
                self.camera.start_m,
                self.camera.end_m,
                self.camera.approach_s,
            )
        } else {
            CameraPath::new(
                self.camera
                    .keyframes
                    .iter()
                    .map(|k| CameraKeyframe {
                        time_s: k.time_s,
                        position_m: k.position_m,
                        yaw_rad: k.yaw_rad,
                        tilt_rad: k.tilt_rad,
                    })
                    .collect(),
            )
        }
        .map_err(from_plant)?;
        let over = &self.world_override;
        for (key, value) in [
            (
                "world_override.friction_coefficient",
                over.friction_coefficient,
            ),
            ("world_override.mass_kg", over.mass_kg),
        ] {
            if let Some(v) = value {
                InvalidSetting::within(key, v, 0.0, 1e3)?;
            }
        }
        self.verdict.validate().map_err(from_grasp)?;
        self.preshape.validate().map_err(from_grasp)?;
        let external_wrench =
            WrenchSchedule::new(self.external_wrench.clone()).map_err(from_grasp)?;
        let mut config = HandPlantConfig::from_model(model).map_err(from_plant)?;
        if let Some(mu) = over.friction_coefficient {
            config.friction_coefficient = mu;
        }
        if let Some(mass_kg) = over.mass_kg {
            config.object.mass_kg = mass_kg;
        }
        let default_retract = config.safe_retract;
        config.safe_retract = SafeRetract {
            stiffness_n_per_m: self
                .safe_retract
                .stiffness_n_per_m
                .unwrap_or(default_retract.stiffness_n_per_m),
            damping_ns_per_m: self
                .safe_retract
                .damping_ns_per_m
                .unwrap_or(default_retract.damping_ns_per_m),
        };
        config.min_substeps = self.substeps;
        config.initial_position_m = self.initial.position_m;
        config.initial_velocity_m_per_s = self.initial.velocity_m_per_s;
        config.noise = NoiseConfig {
            force_sigma_n: model.hand.force_noise_sigma_n,
            ..self.noise
        };
        config.camera_path = camera_path;
        config.verdict = self.verdict;
        config.preshape_motion = self.preshape;
        config.external_wrench = external_wrench;
        config.lift = self.lift;
        Ok(config)
    }

    /// Wall-clock time between two steps of `period_s` when `realtime`.
    pub fn tick(&self, period_s: f64) -> Duration {
        Duration::from_secs_f64(period_s / self.speedup)
    }
}

/// The node's logic without the transport: commands in, `plant/state` out.
#[derive(Debug, Clone)]
pub struct PlantNode {
    plant: HandPlant,
    /// Commands the subscriber dropped as invalid (counted into `rejected_commands`).
    dropped_invalid: u64,
    /// The last command handed in was dropped or rejected and no valid one followed.
    last_rejected: bool,
}

/// The plant's command for one wire finger command.
fn finger_command(f: &ipc_types::FingerCommand) -> FingerCommand {
    FingerCommand {
        actuator_force_n: f.actuator_force_n,
        position_setpoint_m: f.position_setpoint_m,
        mode: match ControlMode::from_wire(f.mode) {
            Some(ControlMode::Position) => FingerMode::Position,
            Some(ControlMode::Force) => FingerMode::Force,
            Some(ControlMode::Off) | None => FingerMode::Off,
        },
        motion: match ipc_types::FingerMotion::from_wire(f.motion) {
            Some(ipc_types::FingerMotion::Place) => FingerMotion::Place,
            Some(ipc_types::FingerMotion::Slide) => FingerMotion::Slide,
            Some(ipc_types::FingerMotion::Hold) | None => FingerMotion::Hold,
        },
        preshape_id: f.preshape_id,
        preshape: PreShape {
            point_m: f.preshape_point_m,
            inward_direction: f.preshape_direction,
        },
        bears_load: f.bears_load != 0,
    }
}

impl PlantNode {
    /// A node with validated `settings`, at simulated time 0.
    pub fn new(settings: &PlantSettings, model: &Model) -> Result<Self, InvalidSetting> {
        let plant = HandPlant::new(settings.plant_config(model)?).map_err(from_plant)?;
        Ok(Self {
            plant,
            dropped_invalid: 0,
            last_rejected: false,
        })
    }

    /// The simulated plant.
    pub fn plant(&self) -> &HandPlant {
        &self.plant
    }

    /// Counts `count` commands the subscriber dropped as structurally invalid (a NaN, an
    /// unknown mode): they are rejected commands too; the last valid command stays applied.
    pub fn on_invalid_commands(&mut self, count: u64) {
        if count > 0 {
            self.dropped_invalid += count;
            self.last_rejected = true;
        }
    }

    /// Applies a received (structurally valid) command; the plant rejects one that does not
    /// fit it (wrong number of fingers, non-finite numbers, an unreachable pre-shape) and
    /// keeps the last valid one.
    pub fn on_command(&mut self, command: &ControlCommand) -> Result<(), PlantError> {
        let n = (command.num_fingers as usize).min(MAX_FINGERS);
        let mut fingers = [FingerCommand::default(); MAX_FINGERS];
        for (out, f) in fingers.iter_mut().zip(&command.fingers[..n]) {
            *out = finger_command(f);
        }
        let phase = match TaskPhase::from_wire(command.phase) {
            Some(TaskPhase::Hold | TaskPhase::Regrasp) => HandPhase::Holding,
            _ => HandPhase::NotHolding,
        };
        let status = CommandStatus::from_wire(command.status);
        if status == Some(CommandStatus::Hold) {
            // The controller lost its inputs a moment ago: what is applied stays applied (on
            // a plant that has applied nothing yet, nothing).
            self.last_rejected = false;
            return Ok(());
        }
        let safe = status == Some(CommandStatus::Safe);
        let result = self.plant.apply_command(&fingers[..n], phase, safe);
        self.last_rejected = result.is_err();
        result
    }

    /// Commands rejected so far: dropped by the subscriber plus rejected by the plant.
    pub fn rejected_commands(&self) -> u64 {
        self.dropped_invalid + self.plant.rejected_commands()
    }

    /// Advances one period and returns the state to publish.
    pub fn step(&mut self) -> PlantState {
        // Only a diverged simulation fails a step (the physics says to report it).
        if let Err(e) = self.plant.step() {
            log::error!("step failed: {e}");
        }
        let mut state = self.plant.state();
        state.rejected_commands = self.rejected_commands();
        if self.last_rejected {
            state.status = PlantStatus::Fault;
        }
        state
    }

    /// Fills the `plant/state` message.
    pub fn fill(state: &PlantState, msg: &mut PlantStateMsg) {
        msg.sim_time_ns = state.time_ns;
        msg.num_fingers = state.num_fingers as u32;
        msg.object_status = match state.verdict {
            Verdict::Free => ipc_types::ObjectStatus::Free,
            Verdict::Held => ipc_types::ObjectStatus::Held,
            Verdict::Slipping => ipc_types::ObjectStatus::Slipping,
            Verdict::Dropped => ipc_types::ObjectStatus::Dropped,
        }
        .to_wire();
        msg.status = match state.status {
            PlantStatus::Ok => ipc_types::PlantStatus::Ok,
            PlantStatus::Fault => ipc_types::PlantStatus::Fault,
        }
        .to_wire();
        msg.rejected_commands = u32::try_from(state.rejected_commands).unwrap_or(u32::MAX);
        msg.approach_complete = u32::from(state.approach_complete);
        for (out, f) in msg
            .fingers
            .iter_mut()
            .zip(&state.fingers[..state.num_fingers])
        {
            out.position_m = f.position_m;
            out.velocity_m_per_s = f.velocity_m_per_s;
            out.force_n = f.force_n;
            out.in_contact = u32::from(f.in_contact);
            out.preshape_id = f.preshape_id;
            out.moving = u32::from(f.moving);
            out.sliding = u32::from(f.sliding);
            out.tangential_force_n = f.tangential_force_n;
        }
        msg.world_from_camera = state.world_from_camera;
        msg.world_from_object = state.world_from_object;
        msg.max_displacement_m = state.max_displacement_m;
        msg.max_rotation_rad = state.max_rotation_rad;
        msg.first_slip_ns = state.first_slip_ns.unwrap_or(0);
    }

    /// The state and status text for the heartbeat.
    pub fn health(&self, commands_seen: bool) -> (ProcessState, String) {
        let text = format!(
            "t = {:.3} s, rejected_commands = {}{}",
            self.plant.time_s(),
            self.rejected_commands(),
            if commands_seen {
                ""
            } else {
                ", no command yet"
            }
        );
        let state = if self.last_rejected {
            ProcessState::Degraded
        } else {
            ProcessState::Running
        };
        (state, text)
    }
}

/// Why the node stopped other than by a signal.
#[derive(Debug, thiserror::Error)]
pub enum NodeError {
    /// The settings are unusable.
    #[error("invalid plant-simulator settings: {0}")]
    Settings(#[from] InvalidSetting),
    /// The transport failed.
    #[error(transparent)]
    Transport(#[from] TransportError),
}

/// The process loop: subscribes `control/command`, publishes `plant/state` and the heartbeat,
/// until SIGINT or SIGTERM.
pub fn run(settings: PlantSettings, model: &Model, transport: &Transport) -> Result<(), NodeError> {
    let mut node = PlantNode::new(&settings, model)?;
    let period_s = model.hand.control_period_s;
    let commands = transport.subscriber::<ControlCommand>()?;
    let mut states = transport.publisher::<PlantStateMsg>()?;
    let waiter = Waiter::new()?;
    let wall_period = if settings.realtime {
        settings.tick(period_s)
    } else {
        Duration::from_secs_f64(period_s)
    };
    let on_tick = waiter.every(wall_period)?;
    let on_command = waiter.attach(&commands)?;
    // A cycle is one step and its state, held to the wall-clock period.
    let cycles = transport.cycle_timer(Some(wall_period));
    let mut seen_invalid = 0u64;
    let mut commands_seen = false;
    let mut warned_reject = false;
    let mut heartbeat = transport
        .heartbeat()?
        .start(&waiter, node.health(commands_seen))?;
    let mut woken = Woken::default();
    let mut last_step = Instant::now();
    while let Ok(()) = waiter.wait(HEARTBEAT_PERIOD, &mut woken)? {
        // Lockstep: the command answering the last state arrived -> step now.
        let mut step_now = woken.fired(&on_tick) && settings.realtime;
        if !settings.realtime {
            step_now = woken.fired(&on_tick) && last_step.elapsed() >= wall_period;
        }
        if woken.fired(&on_command) || step_now {
            // Every command is checked (and a rejected one counted) in arrival order; the
            // last valid one stays applied.
            while let Some(command) = commands.receive() {
                commands_seen = true;
                if !settings.realtime && command.state_seq == states.last_seq() {
                    step_now = true;
                }
                match node.on_command(&command) {
                    Ok(()) => warned_reject = false,
                    Err(e) => {
                        if !warned_reject {
                            log::warn!("command {} rejected: {e}", command.header.seq);
                            warned_reject = true;
                        }
                    }
                }
            }
            let invalid = commands.invalid_count();
            // (The subscriber logs the dropped ones once per burst.)
            node.on_invalid_commands(invalid - seen_invalid);
            seen_invalid = invalid;
        }
        if step_now {
            let cycle = cycles.start();
            last_step = Instant::now();
            let state = node.step();
            states.publish(None, |m| PlantNode::fill(&state, m))?;
            cycle.finish();
        }
        heartbeat.report_if_due(&woken, || node.health(commands_seen))?;
    }
    heartbeat.last_beat("stopping on a signal");
    Ok(())
}

#[cfg(test)]
mod node_tests {
    use super::*;

    #[test]
    fn defaults_validate_and_unknown_keys_are_refused() {
        let s: PlantSettings = toml::from_str("").expect("empty settings");
        assert_eq!(s, PlantSettings::default());
        s.validate(&Model::default()).expect("defaults are valid");
        assert!(toml::from_str::<PlantSettings>("speeedup = 2.0").is_err());
        assert!(toml::from_str::<PlantSettings>("[initial]\nposition = 1.0").is_err());
        // The hand's facts are not the plant's keys; the old scripted object is gone.
        assert!(toml::from_str::<PlantSettings>("[noise]\nforce_sigma_n = 0.5").is_err());
        assert!(toml::from_str::<PlantSettings>("contact = \"unilateral\"").is_err());
        assert!(toml::from_str::<PlantSettings>("[object]\naxis = [1.0, 0.0, 0.0]").is_err());
        assert!(toml::from_str::<PlantSettings>("[grip]\nmin_contacts = 2").is_err());
        let s: PlantSettings = toml::from_str(
            "speedup = 4.0\n\
             [noise]\nposition_sigma_m = 1e-5\n\
             [verdict]\nhold_tolerance_deg = 2.0\n\
             [preshape]\nspeed_m_per_s = 0.05\n\
             [[external_wrench]]\ntime_s = 0.5\nwrench = [0.0, -1.0, 0.0]",
        )
        .expect("settings");
        s.validate(&Model::default()).expect("valid");
        assert_eq!(s.tick(1e-3), Duration::from_micros(250));
        let mut model = Model::default();
        model.hand.force_noise_sigma_n = 0.5;
        model.world.object.friction_coefficient = 0.4;
        let config = s.plant_config(&model).expect("config");
        assert_eq!(config.noise.force_sigma_n, 0.5);
        assert_eq!(config.friction_coefficient, 0.4);
        assert_eq!(config.verdict.hold_tolerance_deg, 2.0);
        assert_eq!(config.preshape_motion.speed_m_per_s, 0.05);
        assert_eq!(config.external_wrench.at(1.0), [0.0, -1.0, 0.0]);
        let over: PlantSettings =
            toml::from_str("[world_override]\nfriction_coefficient = 0.2\nmass_kg = 0.3")
                .expect("override");
        let config = over.plant_config(&model).expect("config");
        assert_eq!(config.friction_coefficient, 0.2);
        assert_eq!(config.object.mass_kg, 0.3);
    }

    #[test]
    fn bad_settings_name_their_key() {
        let key = |text: &str| {
            toml::from_str::<PlantSettings>(text)
                .expect("parse")
                .validate(&Model::default())
                .expect_err("invalid")
                .key
        };
        assert_eq!(key("speedup = 0.0"), "speedup");
        assert_eq!(key("substeps = 0"), "substeps");
        assert_eq!(key("[camera]\napproach_s = -1.0"), "camera.approach_s");
        assert_eq!(
            key("[world_override]\nmass_kg = -1.0"),
            "world_override.mass_kg"
        );
        assert_eq!(key("[verdict]\ndrop_limit_m = 0.0"), "verdict.drop_limit_m");
        assert_eq!(
            key("[preshape]\nangular_speed_rad_per_s = -2.0"),
            "preshape.angular_speed_rad_per_s"
        );
        assert_eq!(
            key(
                "[[external_wrench]]\ntime_s = 1.0\nwrench = [0.0, 0.0, 0.0]\n\
                 [[external_wrench]]\ntime_s = 0.5\nwrench = [0.0, 0.0, 0.0]"
            ),
            "external_wrench[1].time_s"
        );
        assert_eq!(key("[initial]\nposition_m = inf"), "initial.position_m");
    }

    fn command(n: u32, force: f64) -> ControlCommand {
        let mut c = ControlCommand {
            num_fingers: n,
            status: CommandStatus::Ok.to_wire(),
            phase: TaskPhase::Close.to_wire(),
            ..ControlCommand::default()
        };
        for f in &mut c.fingers[..n as usize] {
            f.actuator_force_n = force;
            f.mode = ControlMode::Force.to_wire();
        }
        c
    }

    #[test]
    fn rejected_and_dropped_commands_are_counted_and_the_last_valid_one_kept() {
        let mut node = PlantNode::new(&PlantSettings::default(), &Model::default()).expect("node");
        node.on_command(&command(3, 2.0)).expect("valid");
        assert!(node.on_command(&command(2, 2.0)).is_err());
        assert!(node.on_command(&command(3, f64::NAN)).is_err());
        let mut off = command(3, 2.0);
        off.fingers[0].motion = ipc_types::FingerMotion::Place.to_wire();
        off.fingers[0].preshape_id = 1;
        off.fingers[0].preshape_point_m = [0.5, 0.0];
        off.fingers[0].preshape_direction = [-1.0, 0.0];
        assert!(matches!(
            node.on_command(&off),
            Err(PlantError::RejectedPreShape { finger: 0, .. })
        ));
        node.on_invalid_commands(4);
        assert_eq!(node.rejected_commands(), 7);
        let state = node.step();
        assert_eq!(state.status, PlantStatus::Fault);
        assert_eq!(state.rejected_commands, 7);
        let (applied, safe) = node.plant().applied_command();
        assert!(!safe);
        assert!(applied.iter().all(|f| f.actuator_force_n == 2.0));
        let mut msg = PlantStateMsg::default();
        PlantNode::fill(&state, &mut msg);
        msg.header.seq = 1;
        msg.header.schema_version = ipc_types::SCHEMA_VERSION;
        msg.validate().expect("a valid message");
        assert_eq!(msg.rejected_commands, 7);
        assert_eq!(msg.num_fingers, 3);
        assert_eq!(
            msg.object_status,
            ipc_types::ObjectStatus::Free.to_wire(),
            "on its support"
        );
        node.on_command(&command(3, 1.0)).expect("valid");
        assert_eq!(node.step().status, PlantStatus::Ok);
    }

    #[test]
    fn a_hold_command_keeps_what_is_applied_and_starts_nothing() {
        let mut node = PlantNode::new(&PlantSettings::default(), &Model::default()).expect("node");
        node.on_command(&command(3, 2.0)).expect("valid");
        // A hold whose fields differ (a Hold-phase command that would release the support,
        // other forces): none of it is applied.
        let mut hold = command(3, 7.0);
        hold.status = CommandStatus::Hold.to_wire();
        hold.phase = TaskPhase::Hold.to_wire();
        node.on_command(&hold).expect("a hold is accepted");
        let (applied, safe) = node.plant().applied_command();
        assert!(!safe);
        assert!(applied.iter().all(|f| f.actuator_force_n == 2.0));
        assert!(node.plant().grasp().is_supported());
        assert_eq!(node.step().status, PlantStatus::Ok);
        assert_eq!(node.rejected_commands(), 0);
    }

    #[test]
    fn a_pre_shape_and_the_hold_phase_reach_the_plant_and_its_state() {
        let mut node = PlantNode::new(&PlantSettings::default(), &Model::default()).expect("node");
        let mut c = command(3, 0.0);
        // Finger 0 from the top of the thesis ellipse to its right side.
        c.phase = TaskPhase::PreShape.to_wire();
        c.fingers[0].motion = ipc_types::FingerMotion::Place.to_wire();
        c.fingers[0].preshape_id = 5;
        c.fingers[0].preshape_point_m = [0.02, 0.0];
        c.fingers[0].preshape_direction = [-1.0, 0.0];
        node.on_command(&c).expect("valid");
        let mut msg = PlantStateMsg::default();
        PlantNode::fill(&node.step(), &mut msg);
        assert_eq!((msg.fingers[0].moving, msg.fingers[0].preshape_id), (1, 0));
        for _ in 0..1000 {
            node.step();
        }
        PlantNode::fill(&node.step(), &mut msg);
        assert_eq!((msg.fingers[0].moving, msg.fingers[0].preshape_id), (0, 5));
        assert!(node.plant().grasp().is_supported());
        // Hold with no finger on the object: the arm lifts it and it falls out.
        c.phase = TaskPhase::Hold.to_wire();
        node.on_command(&c).expect("valid");
        let state = node.step();
        PlantNode::fill(&state, &mut msg);
        assert_eq!(
            msg.object_status,
            ipc_types::ObjectStatus::Dropped.to_wire()
        );
        assert_eq!(msg.first_slip_ns, state.time_ns);
        assert!(msg.world_from_object[1][3] < 0.0, "it fell");
    }
}
