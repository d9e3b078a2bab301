//! The force-allocator process: the thin IPC adapter over the library.
//!
//! [`AllocatorNode`] is plain data in, message out and knows nothing of the transport: it takes
//! `grasp/plan`, `plant/state` and `control/command` messages and returns the
//! `force/setpoint` message to publish,
//! so it is tested without IPC. [`run`] is the loop that feeds it from the subscribers (woken
//! through a [`Waiter`], never busy-polling), publishes the setpoints and keeps the heartbeat.
//!
//! # The wrench balanced
//!
//! The object frame is the plan's (contacts given there, origin at the centre of mass, the
//! planar object in its `z = 0` plane). `plant/state`'s `world_from_object` gives its rotation
//! `R` in the world, and gravity is configured in the world frame
//! (`[world] gravity_m_per_s2`, default `[0, -9.81, 0]`: the world's `y` axis points up, so a
//! planar object whose plane is the world's `x-y` plane hangs in a vertical plane). The
//! external wrench of eq. 2.5, in the object frame and about its origin, is
//!
//! `w_ext = [Rᵀ m g; 0] + external_wrench`
//!
//! (gravity acts at the origin, the centre of mass, so it has no torque there), and the
//! setpoint's forces satisfy `G f = -w_ext`. Before the first plant state `R` is the identity
//! (the object frame taken as the world frame) and the heartbeat says so.
//!
//! # Which contacts bear the load
//!
//! Contact i of the plan is finger i's. The latest `control/command` says per finger whether
//! its contact bears load (`bears_load`: 0 while a regrasp move unloads, moves or re-contacts
//! that finger); until a command is seen, every contact does. The forces are allocated over
//! the contacts that bear load alone, so that they balance the wrench without the others;
//! the others get zero force in their slots, which are kept (`num_contacts` is the plan's, a
//! slot's index is its finger). No contact bearing load is published as `NoContacts` with
//! zero forces.
//!
//! # The least force
//!
//! Every contact bearing load gets at least `min_normal_force_n` (the controller holds a
//! loaded finger at its touch force or more, and a finger raised above its allocation would
//! unbalance the others). Where no forces of at least it balance the wrench (a grasp that
//! cannot squeeze), the thesis's problem is solved instead and the heartbeat says so.
//!
//! # When it publishes
//!
//! With contacts: every control period (`rate_hz`, the loop's own interval) and at once when
//! the contacts (or the friction coefficient) or the set of contacts bearing load change,
//! warm-started from the previous solve (one [`Allocator`] kept across periods, reset when
//! the set of contacts solved for, the contacts, `mu` or `faces` change) on the grasp
//! prepared once ([`PreparedGrasp`]: the decomposition of the grasp map and the cone rows in its null space kept while the
//! contacts, `mu` and `faces` stay, so that a period computes only what the wrench changes).
//! Without
//! contacts (no plan yet, or a plan without usable contacts): a `NoContacts` setpoint once per
//! [`HEARTBEAT_PERIOD`], and at once when the contacts go away.
//!
//! # Statuses
//!
//! `force/setpoint` knows `Optimal`, `Infeasible`, `RankDeficient` and `NoContacts`. The
//! library's `IterationLimit` (Algorithm 1 only) and a numerical failure are published as
//! `Infeasible` with zero forces (no force vector is trusted), logged, and named as such in the
//! heartbeat's text, which is `Degraded` whenever the last setpoint is not optimal.

use std::time::{Duration, Instant};

use dexpipe_runtime::{Transport, TransportError, Waiter, Woken};
use dexpipe_world::{InvalidSetting, World};
use ipc_types::{
    AllocationStatus, ControlCommand, ForceSetpoint, GraspPlan, PlanContact, PlantState,
    ProcessState, HEARTBEAT_PERIOD, MAX_CONTACTS,
};

use force_allocator::{Allocator, Contact, Method, PreparedGrasp, Status, MAX_FACES, MIN_FACES};

/// The process name: its node name and its heartbeat service `health/force-allocator`.
pub const PROCESS_NAME: &str = "force-allocator";

/// The highest control rate accepted, Hz.
pub const MAX_RATE_HZ: f64 = 10_000.0;
/// The largest `min_normal_force_n` accepted, N: far above what a finger of a hand applies.
pub const MAX_MIN_NORMAL_FORCE_N: f64 = 1_000.0;

/// How far from orthonormal (entrywise in `RᵀR - I`) the rotation of a plant state's
/// `world_from_object` may be; a worse one is rejected and the previous pose kept.
pub const ROTATION_TOLERANCE: f64 = 1e-6;

const _: () = assert!(MAX_CONTACTS <= force_allocator::MAX_CONTACTS);

/// The settings of the process (`[processes.force-allocator.settings]`); every key is optional.
#[derive(Debug, Clone, PartialEq, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct AllocatorSettings {
    /// Number of faces `m` of each linearised friction cone.
    pub faces: usize,
    /// `"active_set"` (the default) or `"dual_gradient"` (Algorithm 1). The object's mass and
    /// gravity are `[world]`'s; the friction coefficient is the plan's (the world's).
    pub method: Method,
    /// An extra external wrench on the object, `[force N; torque N m]` in the object frame
    /// about its origin, added to gravity's.
    pub external_wrench: [f64; 6],
    /// The control rate: setpoints are published this often while there are contacts, Hz.
    pub rate_hz: f64,
    /// The least normal force of every load-bearing contact, N (0: the thesis's problem).
    /// Keep it at least the controller's `task.touch_force_n`, the least force it holds a
    /// loaded finger at: a finger the controller raises above its allocation unbalances the
    /// others, and the object moves until the contacts' tangential forces make up for it.
    pub min_normal_force_n: f64,
}

impl Default for AllocatorSettings {
    fn default() -> Self {
        Self {
            faces: 8,
            method: Method::ActiveSet,
            external_wrench: [0.0; 6],
            rate_hz: 1000.0,
            min_normal_force_n: 0.5,
        }
    }
}

impl AllocatorSettings {
    /// Checks every key.
    pub fn validate(&self) -> Result<(), InvalidSetting> {
        let err = |key: &str, reason: String| Err(InvalidSetting::new(key, reason));
        if !(MIN_FACES..=MAX_FACES).contains(&self.faces) {
            return err(
                "faces",
                format!("{} must be between {MIN_FACES} and {MAX_FACES}", self.faces),
            );
        }
        if !self.external_wrench.iter().all(|v| v.is_finite()) {
            return err(
                "external_wrench",
                format!("{:?} must be finite", self.external_wrench),
            );
        }
        if !(self.min_normal_force_n.is_finite()
            && (0.0..=MAX_MIN_NORMAL_FORCE_N).contains(&self.min_normal_force_n))
        {
            return err(
                "min_normal_force_n",
                format!(
                    "{} must be in [0, {MAX_MIN_NORMAL_FORCE_N}] N",
                    self.min_normal_force_n
                ),
            );
        }
        if !(self.rate_hz.is_finite() && self.rate_hz > 0.0 && self.rate_hz <= MAX_RATE_HZ) {
            return err(
                "rate_hz",
                format!("{} must be in (0, {MAX_RATE_HZ}]", self.rate_hz),
            );
        }
        Ok(())
    }

    /// The control period, `1 / rate_hz`.
    pub fn period(&self) -> Duration {
        Duration::from_secs_f64(1.0 / self.rate_hz)
    }
}

/// The contacts of the current plan, ready for the library.
#[derive(Debug, Clone)]
struct Grasp {
    contacts: Vec<Contact>,
    mu: f64,
    /// The plan's contacts as received, to tell a change.
    wire: Vec<PlanContact>,
}

/// What the node allocates for.
#[derive(Debug, Clone)]
enum Input {
    /// No plan received yet.
    NoPlan,
    /// The last plan has no usable contacts: why.
    Unusable(String),
    /// The last plan's contacts.
    Grasp(Grasp),
}

/// The outcome of the last solve, for the heartbeat and for logging transitions.
#[derive(Debug, Clone, PartialEq)]
enum Outcome {
    Optimal,
    /// Optimal for the thesis's problem: no forces balance the wrench with every contact at
    /// `min_normal_force_n` or more (a grasp that is not force closure, such as fingers
    /// under the object, cannot squeeze).
    OptimalBelowLeastForce {
        min_normal_n: f64,
    },
    Infeasible,
    RankDeficient {
        rank: usize,
    },
    IterationLimit {
        iterations: usize,
    },
    Failed(String),
}

impl Outcome {
    fn text(&self, contacts: usize) -> String {
        match self {
            Outcome::Optimal => format!("optimal, {contacts} contacts"),
            Outcome::OptimalBelowLeastForce { min_normal_n } => format!(
                "optimal, {contacts} contacts, some below the least force {min_normal_n} N: no \
                 forces of at least it balance the wrench on this grasp"
            ),
            Outcome::Infeasible => {
                format!("infeasible: {contacts} contacts cannot balance the wrench in the cones")
            }
            Outcome::RankDeficient { rank } => format!(
                "rank deficient: grasp map of rank {rank} ({contacts} contacts) misses the wrench"
            ),
            Outcome::IterationLimit { .. } => {
                "iteration limit reached, published as infeasible".to_string()
            }
            Outcome::Failed(reason) => format!("solve failed, published as infeasible: {reason}"),
        }
    }
}

/// The node's logic without the transport: plans and plant states in, `force/setpoint` out.
#[derive(Debug, Clone)]
pub struct AllocatorNode {
    settings: AllocatorSettings,
    allocator: Allocator,
    /// The grasp of the last solve, prepared for the next wrenches.
    prepared: Option<PreparedGrasp>,
    input: Input,
    /// `seq` of the last plan received.
    plan_seq: u64,
    /// Indices of the contacts of the allocator's last problem (its warm start is for them).
    solved_contacts: Vec<usize>,
    /// Whether contact i bears load (finger i's `bears_load` in the latest command).
    bears_load: [bool; MAX_CONTACTS],
    /// Rotation of `world_from_object` (row-major), from the last accepted plant state.
    world_from_object: [[f64; 3]; 3],
    /// Stamp of the last accepted plant state.
    state_stamp_ns: Option<u64>,
    warned_pose: bool,
    outcome: Option<Outcome>,
    /// `[world]`'s object mass, kg.
    object_mass_kg: f64,
    /// `[world]`'s gravity in the world frame, m/s².
    gravity_world_m_per_s2: [f64; 3],
}

impl AllocatorNode {
    /// A node with validated `settings` balancing the weight of `world`'s object, waiting
    /// for its first plan.
    pub fn new(settings: AllocatorSettings, world: &World) -> Result<Self, InvalidSetting> {
        settings.validate()?;
        world.validate()?;
        Ok(Self {
            allocator: Allocator::new(settings.method),
            prepared: None,
            object_mass_kg: world.object.mass_kg,
            gravity_world_m_per_s2: world.gravity_m_per_s2,
            settings,
            input: Input::NoPlan,
            plan_seq: 0,
            solved_contacts: Vec::new(),
            bears_load: [true; MAX_CONTACTS],
            world_from_object: [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
            state_stamp_ns: None,
            warned_pose: false,
            outcome: None,
        })
    }

    /// The settings.
    pub fn settings(&self) -> &AllocatorSettings {
        &self.settings
    }

    /// True when the current plan has usable contacts (setpoints at the control rate).
    pub fn has_contacts(&self) -> bool {
        matches!(self.input, Input::Grasp(_))
    }

    /// Number of contacts allocated for (0 without a usable plan).
    pub fn contact_count(&self) -> usize {
        match &self.input {
            Input::Grasp(g) => g.contacts.len(),
            _ => 0,
        }
    }

    /// Indices of the contacts that bear load now (all of the plan's until a command says
    /// otherwise).
    pub fn loaded_contacts(&self) -> Vec<usize> {
        (0..self.contact_count())
            .filter(|&i| self.bears_load[i])
            .collect()
    }

    /// Takes a `control/command`: which fingers' contacts bear load (fingers past its
    /// `num_fingers` do). Returns true when that changed: the caller re-solves and publishes
    /// at once.
    pub fn on_command(&mut self, command: &ControlCommand) -> bool {
        let n = (command.num_fingers as usize).min(command.fingers.len());
        let mut mask = [true; MAX_CONTACTS];
        for (slot, f) in mask.iter_mut().zip(&command.fingers[..n]) {
            *slot = f.bears_load == 1;
        }
        let changed = mask != self.bears_load;
        if changed {
            log::debug!("contacts bearing load: {mask:?}");
            self.bears_load = mask;
        }
        changed
    }

    /// Stamp of the last accepted plant state: the setpoints' origin.
    pub fn origin_stamp_ns(&self) -> Option<u64> {
        self.state_stamp_ns
    }

    /// Handles one plan. Returns true when the contacts (positions, normals, count) or the
    /// friction coefficient changed, or they became (un)usable: the caller re-solves and
    /// publishes at once.
    pub fn on_plan(&mut self, plan: &GraspPlan) -> bool {
        self.plan_seq = plan.header.seq;
        let next = self.input_of(plan);
        let changed = match (&self.input, &next) {
            (Input::Grasp(a), Input::Grasp(b)) => a.wire != b.wire || a.mu != b.mu,
            (Input::Unusable(a), Input::Unusable(b)) => a != b,
            (Input::NoPlan, Input::NoPlan) => false,
            _ => true,
        };
        if changed {
            match &next {
                Input::Grasp(g) => log::info!(
                    "plan {}: {} contacts, mu = {}",
                    plan.header.seq,
                    g.contacts.len(),
                    g.mu
                ),
                Input::Unusable(why) => log::warn!("{why}"),
                Input::NoPlan => {}
            }
            self.input = next;
        }
        changed
    }

    fn input_of(&self, plan: &GraspPlan) -> Input {
        let seq = plan.header.seq;
        let n = (plan.num_contacts as usize).min(MAX_CONTACTS);
        if n == 0 {
            let status = ipc_types::PlanStatus::from_wire(plan.status)
                .map_or("unknown status", |s| s.name());
            return Input::Unusable(format!("plan {seq} has no contacts ({status})"));
        }
        let mu = plan.mu;
        if !(mu.is_finite() && mu > 0.0) {
            return Input::Unusable(format!(
                "plan {seq}: friction coefficient {mu} is not > 0 (the world's friction_coefficient)"
            ));
        }
        let wire = plan.contacts[..n].to_vec();
        let mut contacts = Vec::with_capacity(n);
        for (i, c) in wire.iter().enumerate() {
            match contact_from_plan(c) {
                Some(contact) => contacts.push(contact),
                None => {
                    return Input::Unusable(format!(
                        "plan {seq}: contact {i} has a zero normal {:?}",
                        c.normal
                    ))
                }
            }
        }
        Input::Grasp(Grasp { contacts, mu, wire })
    }

    /// Takes the object's orientation from a plant state. Returns false (and keeps the
    /// previous pose) when the rotation of `world_from_object` is not a rotation.
    pub fn on_state(&mut self, state: &PlantState) -> bool {
        let t = &state.world_from_object;
        let r: [[f64; 3]; 3] = std::array::from_fn(|i| std::array::from_fn(|j| t[i][j]));
        if !is_rotation(&r) {
            if !self.warned_pose {
                self.warned_pose = true;
                log::warn!(
                    "plant state {}: world_from_object's rotation {r:?} is not orthonormal; \
                     keeping the previous pose",
                    state.header.seq
                );
            }
            return false;
        }
        self.warned_pose = false;
        self.world_from_object = r;
        self.state_stamp_ns = Some(state.header.stamp_ns);
        true
    }

    /// Gravity's force on the object in the object frame, `Rᵀ m g`, N.
    pub fn gravity_object_n(&self) -> [f64; 3] {
        let m = self.object_mass_kg;
        let g = self.gravity_world_m_per_s2;
        let r = &self.world_from_object;
        std::array::from_fn(|j| m * (0..3).map(|i| r[i][j] * g[i]).sum::<f64>())
    }

    /// The external wrench `w_ext` balanced now: gravity's (no torque about the centre of
    /// mass) plus the configured one, object frame.
    pub fn wrench_ext(&self) -> [f64; 6] {
        let gravity = self.gravity_object_n();
        let mut wrench = self.settings.external_wrench;
        for (w, g) in wrench.iter_mut().zip(gravity) {
            *w += g;
        }
        wrench
    }

    /// Solves for the current contacts and wrench (warm-started) and returns the setpoint to
    /// publish; `NoContacts` without usable contacts. `solve_ns` is measured around the
    /// library call; `header.origin_stamp_ns` is the plant state's stamp (0 before any).
    pub fn setpoint(&mut self) -> ForceSetpoint {
        let wrench = self.wrench_ext();
        let mut message = ForceSetpoint {
            plan_seq: self.plan_seq,
            wrench,
            ..ForceSetpoint::default()
        };
        message.header.origin_stamp_ns = self.state_stamp_ns.unwrap_or(0);
        let Input::Grasp(grasp) = &self.input else {
            message.status = AllocationStatus::NoContacts.to_wire();
            self.outcome = None;
            return message;
        };
        let n = grasp.contacts.len();
        message.num_contacts = n as u32;
        let active: Vec<usize> = (0..n).filter(|&i| self.bears_load[i]).collect();
        if active.is_empty() {
            message.status = AllocationStatus::NoContacts.to_wire();
            self.outcome = None;
            return message;
        }
        if active != self.solved_contacts {
            self.allocator.reset();
            self.solved_contacts.clone_from(&active);
        }
        let contacts: Vec<Contact> = active.iter().map(|&i| grasp.contacts[i]).collect();
        let started = Instant::now();
        let faces = self.settings.faces;
        let min_normal_n = self.settings.min_normal_force_n;
        let prepared = match self.prepared.take() {
            Some(p) if p.is_for(&contacts, grasp.mu, faces, min_normal_n) => Ok(p),
            _ => {
                // A new grasp (contacts moved, another mu): the old active set is not its.
                self.allocator.reset();
                PreparedGrasp::from_contacts(&contacts, grasp.mu, faces)
                    .and_then(|p| p.with_min_normal_force(min_normal_n))
            }
        };
        let mut below_least_force = false;
        let result = prepared.and_then(|mut p| {
            let mut solution = self.allocator.solve_prepared(&mut p, wrench);
            if min_normal_n > 0.0 && matches!(&solution, Ok(s) if s.status == Status::Infeasible) {
                // The least force is a wish, not the grasp's: without it the thesis's
                // problem, whose forces the controller raises where they are below it.
                p.set_min_normal_force(0.0)?;
                solution = self.allocator.solve_prepared(&mut p, wrench);
                p.set_min_normal_force(min_normal_n)?;
                below_least_force = true;
            }
            self.prepared = Some(p);
            solution
        });
        message.solve_ns = u64::try_from(started.elapsed().as_nanos()).unwrap_or(u64::MAX);
        let outcome = match result {
            Ok(solution) => {
                message.iterations = u32::try_from(solution.iterations).unwrap_or(u32::MAX);
                match solution.status {
                    Status::Optimal => {
                        for (&i, f) in active.iter().zip(&solution.forces_n) {
                            message.forces_n[i] = *f;
                        }
                        message.norm_n = solution.norm_n;
                        if below_least_force {
                            Outcome::OptimalBelowLeastForce { min_normal_n }
                        } else {
                            Outcome::Optimal
                        }
                    }
                    Status::Infeasible => Outcome::Infeasible,
                    Status::RankDeficient => Outcome::RankDeficient {
                        rank: solution.grasp_map_rank,
                    },
                    Status::IterationLimit => Outcome::IterationLimit {
                        iterations: solution.iterations,
                    },
                }
            }
            Err(e) => Outcome::Failed(e.to_string()),
        };
        message.status = match outcome {
            Outcome::Optimal | Outcome::OptimalBelowLeastForce { .. } => AllocationStatus::Optimal,
            Outcome::RankDeficient { .. } => AllocationStatus::RankDeficient,
            Outcome::Infeasible | Outcome::IterationLimit { .. } | Outcome::Failed(_) => {
                AllocationStatus::Infeasible
            }
        }
        .to_wire();
        if self.outcome.as_ref() != Some(&outcome) {
            let text = outcome.text(active.len());
            match &outcome {
                Outcome::Optimal => log::info!("plan {}: {text}", self.plan_seq),
                Outcome::IterationLimit { iterations } => log::warn!(
                    "plan {}: {text} ({iterations} iterations, wrench {wrench:?})",
                    self.plan_seq
                ),
                _ => log::warn!("plan {}: {text} (wrench {wrench:?})", self.plan_seq),
            }
            self.outcome = Some(outcome);
        }
        message
    }

    /// The state and status text for the heartbeat.
    pub fn health(&self) -> (ProcessState, String) {
        let loaded = self.loaded_contacts();
        let n = loaded.len();
        let (state, mut text) = match (&self.input, &self.outcome) {
            (Input::NoPlan, _) => (
                ProcessState::Degraded,
                "waiting for a grasp plan".to_string(),
            ),
            (Input::Unusable(why), _) => (ProcessState::Degraded, why.clone()),
            (Input::Grasp(_), _) if n == 0 => (
                ProcessState::Degraded,
                "no contact bears load: zero forces".to_string(),
            ),
            (Input::Grasp(_), None) => (ProcessState::Degraded, "not solved yet".to_string()),
            (Input::Grasp(_), Some(Outcome::Optimal)) => {
                (ProcessState::Running, Outcome::Optimal.text(n))
            }
            (Input::Grasp(_), Some(other)) => (ProcessState::Degraded, other.text(n)),
        };
        let unloaded: Vec<String> = (0..self.contact_count())
            .filter(|i| !loaded.contains(i))
            .map(|i| i.to_string())
            .collect();
        if !unloaded.is_empty() {
            text.push_str(&format!("; unloaded: contacts {}", unloaded.join(", ")));
        }
        if self.has_contacts() && self.state_stamp_ns.is_none() {
            text.push_str("; no plant/state yet: object frame = world");
            return (ProcessState::Degraded, text);
        }
        (state, text)
    }
}

/// The library contact of a plan contact: the normal normalised, `t1 = normalise(ẑ × n)` (in
/// the object plane for a planar grasp, where this is [`Contact::planar`]'s frame), or
/// `x̂ × n` when `n` is along `z`, and `t2 = n × t1`. `None` for a zero normal.
fn contact_from_plan(c: &PlanContact) -> Option<Contact> {
    let length = norm3(&c.normal);
    if !(length.is_finite() && length > 1e-12) {
        return None;
    }
    let n = c.normal.map(|v| v / length);
    let along_z = n[0] * n[0] + n[1] * n[1] < 1e-12;
    let axis = if along_z {
        [1.0, 0.0, 0.0]
    } else {
        [0.0, 0.0, 1.0]
    };
    let t1 = cross3(&axis, &n);
    let l1 = norm3(&t1);
    let t1 = t1.map(|v| v / l1);
    let t2 = cross3(&n, &t1);
    Contact::new(c.position_m, n, t1, t2).ok()
}

fn norm3(v: &[f64; 3]) -> f64 {
    (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt()
}

fn cross3(a: &[f64; 3], b: &[f64; 3]) -> [f64; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

fn is_rotation(r: &[[f64; 3]; 3]) -> bool {
    for i in 0..3 {
        for j in 0..3 {
            let dot: f64 = (0..3).map(|k| r[k][i] * r[k][j]).sum();
            let expected = if i == j { 1.0 } else { 0.0 };
            // Written so that a NaN fails too.
            let orthonormal = (dot - expected).abs() <= ROTATION_TOLERANCE;
            if !orthonormal {
                return false;
            }
        }
    }
    let det = r[0][0] * (r[1][1] * r[2][2] - r[1][2] * r[2][1])
        - r[0][1] * (r[1][0] * r[2][2] - r[1][2] * r[2][0])
        + r[0][2] * (r[1][0] * r[2][1] - r[1][1] * r[2][0]);
    det > 0.0
}

/// Why the node stopped other than by a signal.
#[derive(Debug, thiserror::Error)]
pub enum NodeError {
    /// The settings are unusable.
    #[error("invalid force-allocator settings: {0}")]
    Settings(#[from] InvalidSetting),
    /// The transport failed.
    #[error(transparent)]
    Transport(#[from] TransportError),
}

/// The process loop: subscribes `grasp/plan`, `plant/state` and `control/command`, publishes
/// `force/setpoint` and the heartbeat, until SIGINT or SIGTERM.
pub fn run(
    settings: AllocatorSettings,
    world: &World,
    transport: &Transport,
) -> Result<(), NodeError> {
    let period = settings.period();
    let mut node = AllocatorNode::new(settings, world)?;
    let plans = transport.subscriber::<GraspPlan>()?;
    let states = transport.subscriber::<PlantState>()?;
    let commands = transport.subscriber::<ControlCommand>()?;
    let mut setpoints = transport.publisher::<ForceSetpoint>()?;
    let waiter = Waiter::new()?;
    let on_plan = waiter.attach(&plans)?;
    let on_command = waiter.attach(&commands)?;
    let control = waiter.every(period)?;
    // A cycle is one solve (timed by the solver itself), held to the control period.
    let cycles = transport.cycle_timer(Some(period));
    let mut heartbeat = transport.heartbeat()?.start(&waiter, node.health())?;
    let mut woken = Woken::default();
    // `Err(Stop::Signal)` (SIGINT or SIGTERM) ends the loop.
    while let Ok(()) = waiter.wait(HEARTBEAT_PERIOD, &mut woken)? {
        let tick = woken.fired(&control);
        let mut changed = false;
        // (A plan already waiting when the loop starts fires `on_plan` on the first wait.)
        if woken.fired(&on_plan) {
            while let Some(plan) = plans.receive() {
                changed |= node.on_plan(&plan);
            }
        }
        if woken.fired(&on_command) {
            if let Some(command) = commands.latest() {
                changed |= node.on_command(&command);
            }
        }
        if tick || changed {
            if let Some(state) = states.latest() {
                node.on_state(&state);
            }
        }
        let publish = changed
            || (tick && node.has_contacts())
            || (heartbeat.due(&woken) && !node.has_contacts());
        if publish {
            let setpoint = node.setpoint();
            if node.has_contacts() {
                cycles.record(Duration::from_nanos(setpoint.solve_ns));
            }
            setpoints.publish(node.origin_stamp_ns(), |m| *m = setpoint)?;
        }
        heartbeat.report_if_due(&woken, || node.health())?;
    }
    heartbeat.last_beat("stopping on a signal");
    Ok(())
}

#[cfg(test)]
mod tests;
