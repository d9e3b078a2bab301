//! The plant-simulator process: the [`Plant`] on `control/command` and `plant/state`.
//!
//! Every control period the node applies the `control/command`s received, in order (one that the
//! subscriber drops as structurally invalid, e.g. a NaN actuator force, or that the plant
//! rejects, e.g. a wrong finger count, is counted in `rejected_commands` and the last valid
//! command stays applied), advances the simulation by one period and publishes `plant/state`.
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
    ControlCommand, ControlMode, PlantState as PlantStateMsg, ProcessState, HEARTBEAT_PERIOD,
};
use serde::Deserialize;

use plant_simulator::{
    CameraKeyframe, CameraPath, ContactModel, FingerCommand, FingerConfig, FingerMode, GripConfig,
    NoiseConfig, ObjectKeyframe, ObjectPath, ObjectStatus, Plant, PlantConfig, PlantError,
    PlantState, PlantStatus, SafeRetract, MAX_FINGERS,
};

/// The process name: its node name and its heartbeat service `health/plant-simulator`.
pub const PROCESS_NAME: &str = "plant-simulator";

/// The fingers' initial state (`[initial]`): every finger starts here on its closing axis.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct InitialSettings {
    /// Position (surface at 0, penetration > 0), m.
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

/// The held/slipping decision (`[grip]`); the friction coefficient, the mass and gravity are
/// `[world]`'s (or `[world_override]`'s).
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct GripSettings {
    /// Fingers in contact needed to hold.
    pub min_contacts: usize,
}

impl Default for GripSettings {
    fn default() -> Self {
        Self {
            min_contacts: GripConfig::default().min_contacts,
        }
    }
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

/// One object keyframe (`[[object.keyframes]]`).
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ObjectKeyframeSettings {
    /// When, s.
    pub time_s: f64,
    /// Rotation about the axis, rad.
    pub angle_rad: f64,
}

/// The object's scripted orientation path (`[object]`), about `axis` through `[world]`'s
/// object position.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ObjectSettings {
    /// Rotation axis (non-zero).
    pub axis: [f64; 3],
    /// Orientation keyframes (at least one).
    pub keyframes: Vec<ObjectKeyframeSettings>,
}

impl Default for ObjectSettings {
    fn default() -> Self {
        Self {
            axis: [1.0, 0.0, 0.0],
            keyframes: vec![ObjectKeyframeSettings {
                time_s: 0.0,
                angle_rad: 0.0,
            }],
        }
    }
}

/// The retract servo of safe commands (`[safe_retract]`); unset gains scale with the largest
/// finger mass m: `25 m` N/m and `10 m` N s/m.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize, Default)]
#[serde(deny_unknown_fields, default)]
pub struct SafeRetractSettings {
    /// Stiffness, N/m.
    pub stiffness_n_per_m: Option<f64>,
    /// Damping, N s/m.
    pub damping_ns_per_m: Option<f64>,
}

/// The settings of the process (`[processes.plant-simulator.settings]`); every key is
/// optional. The fingers, their contact, the force sensor's noise and the control period are
/// `[hand]`'s; the object's friction, mass, position and gravity are `[world]`'s, unless
/// `[world_override]` says the real object differs.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PlantSettings {
    /// Every finger's initial state.
    pub initial: InitialSettings,
    /// The other measurement noise and the seed (the force noise is `[hand]`'s).
    pub noise: NoiseConfig,
    /// Integrator sub-steps per control period.
    pub substeps: u32,
    /// The camera approach.
    pub camera: CameraSettings,
    /// The object's scripted orientation.
    pub object: ObjectSettings,
    /// The held/slipping decision.
    pub grip: GripSettings,
    /// Where the real object differs from the world's model.
    pub world_override: WorldOverride,
    /// The retract servo of safe commands.
    pub safe_retract: SafeRetractSettings,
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
            object: ObjectSettings::default(),
            grip: GripSettings::default(),
            world_override: WorldOverride::default(),
            safe_retract: SafeRetractSettings::default(),
            realtime: true,
            speedup: 1.0,
        }
    }
}

fn from_plant(e: PlantError) -> InvalidSetting {
    match e {
        PlantError::InvalidConfig { field, reason } => InvalidSetting::new(field, reason),
        other => InvalidSetting::new("settings", other.to_string()),
    }
}

impl PlantSettings {
    /// Checks every key (by building the plant's configuration for `model`).
    pub fn validate(&self, model: &Model) -> Result<(), InvalidSetting> {
        let config = self.plant_config(model)?;
        Plant::new(config).map(|_| ()).map_err(from_plant)
    }

    /// The plant's configuration: `model`'s hand and object with these settings.
    pub fn plant_config(&self, model: &Model) -> Result<PlantConfig, InvalidSetting> {
        let err = |key: &str, reason: String| Err(InvalidSetting::new(key, reason));
        let (hand, world) = (&model.hand, &model.world);
        if hand.fingers > MAX_FINGERS {
            return err(
                "hand.fingers",
                format!("{} must be at most {MAX_FINGERS}", hand.fingers),
            );
        }
        if !(self.speedup.is_finite() && self.speedup > 0.0 && self.speedup <= 1000.0) {
            return err("speedup", format!("{} must be in (0, 1000]", self.speedup));
        }
        let period_s = hand.control_period_s;
        if period_s / self.speedup < 1e-5 {
            return err(
                "speedup",
                format!(
                    "hand.control_period_s / speedup = {} s is below the 10 us the timer can pace",
                    period_s / self.speedup
                ),
            );
        }
        let finger = FingerConfig {
            mass_kg: hand.finger_mass_kg,
            contact: ContactModel {
                stiffness_n_per_m: hand.contact_stiffness_n_per_m,
                damping_ns_per_m: hand.contact_damping_ns_per_m,
                kind: hand.contact,
            },
            initial_position_m: self.initial.position_m,
            initial_velocity_m_per_s: self.initial.velocity_m_per_s,
        };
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
        let [x_m, y_m] = world.object.position_m;
        let object_path = ObjectPath::new(
            [x_m, y_m, 0.0],
            world.object.yaw_rad,
            self.object.axis,
            self.object
                .keyframes
                .iter()
                .map(|k| ObjectKeyframe {
                    time_s: k.time_s,
                    angle_rad: k.angle_rad,
                })
                .collect(),
        )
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
        Ok(PlantConfig {
            fingers: vec![finger; hand.fingers],
            period_s,
            substeps: self.substeps,
            noise: NoiseConfig {
                force_sigma_n: hand.force_noise_sigma_n,
                ..self.noise
            },
            camera_path,
            object_path,
            grip: GripConfig {
                friction_coefficient: over
                    .friction_coefficient
                    .unwrap_or(world.object.friction_coefficient),
                object_mass_kg: over.mass_kg.unwrap_or(world.object.mass_kg),
                gravity_m_per_s2: world.gravity_norm_m_per_s2(),
                min_contacts: self.grip.min_contacts,
            },
            safe_retract: SafeRetract {
                stiffness_n_per_m: self
                    .safe_retract
                    .stiffness_n_per_m
                    .unwrap_or(25.0 * hand.finger_mass_kg),
                damping_ns_per_m: self
                    .safe_retract
                    .damping_ns_per_m
                    .unwrap_or(10.0 * hand.finger_mass_kg),
            },
        })
    }

    /// Wall-clock time between two steps of `period_s` when `realtime`.
    pub fn tick(&self, period_s: f64) -> Duration {
        Duration::from_secs_f64(period_s / self.speedup)
    }
}

/// The node's logic without the transport: commands in, `plant/state` out.
#[derive(Debug, Clone)]
pub struct PlantNode {
    plant: Plant,
    period_s: f64,
    /// Commands the subscriber dropped as invalid (counted into `rejected_commands`).
    dropped_invalid: u64,
    /// The last command handed in was dropped or rejected and no valid one followed.
    last_rejected: bool,
}

impl PlantNode {
    /// A node with validated `settings`, at simulated time 0.
    pub fn new(settings: &PlantSettings, model: &Model) -> Result<Self, InvalidSetting> {
        let plant = Plant::new(settings.plant_config(model)?).map_err(from_plant)?;
        Ok(Self {
            plant,
            period_s: model.hand.control_period_s,
            dropped_invalid: 0,
            last_rejected: false,
        })
    }

    /// The simulated plant.
    pub fn plant(&self) -> &Plant {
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
    /// fit it (wrong number of fingers, non-finite numbers) and keeps the last valid one.
    pub fn on_command(&mut self, command: &ControlCommand) -> Result<(), PlantError> {
        let n = (command.num_fingers as usize).min(MAX_FINGERS);
        let mut fingers = [FingerCommand::default(); MAX_FINGERS];
        for (out, f) in fingers.iter_mut().zip(&command.fingers[..n]) {
            *out = FingerCommand {
                actuator_force_n: f.actuator_force_n,
                position_setpoint_m: f.position_setpoint_m,
                mode: match ControlMode::from_wire(f.mode) {
                    Some(ControlMode::Position) => FingerMode::Position,
                    Some(ControlMode::Force) => FingerMode::Force,
                    Some(ControlMode::Off) | None => FingerMode::Off,
                },
            };
        }
        let safe = ipc_types::CommandStatus::from_wire(command.status)
            == Some(ipc_types::CommandStatus::Safe);
        let result = self.plant.apply_command(&fingers[..n], safe);
        self.last_rejected = result.is_err();
        result
    }

    /// Commands rejected so far: dropped by the subscriber plus rejected by the plant.
    pub fn rejected_commands(&self) -> u64 {
        self.dropped_invalid + self.plant.rejected_commands()
    }

    /// Advances one period and returns the state to publish.
    pub fn step(&mut self) -> PlantState {
        // The period was validated, so the step cannot fail.
        if let Err(e) = self.plant.step(self.period_s) {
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
        msg.object_status = match state.object_status {
            ObjectStatus::Free => ipc_types::ObjectStatus::Free,
            ObjectStatus::Held => ipc_types::ObjectStatus::Held,
            ObjectStatus::Slipping => ipc_types::ObjectStatus::Slipping,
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
        }
        msg.world_from_camera = state.world_from_camera;
        msg.world_from_object = state.world_from_object;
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
        // The hand's facts are not the plant's keys.
        assert!(toml::from_str::<PlantSettings>("[noise]\nforce_sigma_n = 0.5").is_err());
        assert!(toml::from_str::<PlantSettings>("contact = \"unilateral\"").is_err());
        let s: PlantSettings =
            toml::from_str("speedup = 4.0\n[noise]\nposition_sigma_m = 1e-5").expect("settings");
        s.validate(&Model::default()).expect("valid");
        assert_eq!(s.tick(1e-3), Duration::from_micros(250));
        let mut model = Model::default();
        model.hand.force_noise_sigma_n = 0.5;
        model.world.object.friction_coefficient = 0.4;
        let over: PlantSettings =
            toml::from_str("[world_override]\nfriction_coefficient = 0.2").expect("override");
        let config = over.plant_config(&model).expect("config");
        assert_eq!(config.noise.force_sigma_n, 0.5);
        assert_eq!(config.grip.friction_coefficient, 0.2);
        assert_eq!(
            s.plant_config(&model)
                .expect("config")
                .grip
                .friction_coefficient,
            0.4
        );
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
        assert_eq!(key("[camera]\napproach_s = -1.0"), "camera.approach_s");
        assert_eq!(
            key("[world_override]\nmass_kg = -1.0"),
            "world_override.mass_kg"
        );
    }

    fn command(n: u32, force: f64) -> ControlCommand {
        let mut c = ControlCommand {
            num_fingers: n,
            status: ipc_types::CommandStatus::Ok.to_wire(),
            ..ControlCommand::default()
        };
        for f in &mut c.fingers[..n as usize] {
            f.actuator_force_n = force;
            f.mode = ControlMode::Position.to_wire();
        }
        c
    }

    #[test]
    fn rejected_and_dropped_commands_are_counted_and_the_last_valid_one_kept() {
        let mut node = PlantNode::new(&PlantSettings::default(), &Model::default()).expect("node");
        node.on_command(&command(3, 2.0)).expect("valid");
        assert!(node.on_command(&command(2, 2.0)).is_err());
        assert!(node.on_command(&command(3, f64::NAN)).is_err());
        node.on_invalid_commands(4);
        assert_eq!(node.rejected_commands(), 6);
        let state = node.step();
        assert_eq!(state.status, PlantStatus::Fault);
        assert_eq!(state.rejected_commands, 6);
        let (applied, safe) = node.plant().applied_command();
        assert!(!safe);
        assert!(applied.iter().all(|f| f.actuator_force_n == 2.0));
        let mut msg = PlantStateMsg::default();
        PlantNode::fill(&state, &mut msg);
        msg.header.seq = 1;
        msg.header.schema_version = ipc_types::SCHEMA_VERSION;
        msg.validate().expect("a valid message");
        assert_eq!(msg.rejected_commands, 6);
        assert_eq!(msg.num_fingers, 3);
        node.on_command(&command(3, 1.0)).expect("valid");
        assert_eq!(node.step().status, PlantStatus::Ok);
    }
}
