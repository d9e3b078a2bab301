//! The grasp-planner process: the thin IPC adapter over the library.
//!
//! [`PlannerNode`] is plain data in, message out and knows nothing of the transport: it takes
//! the `vision/contour` messages and the controller's `completed_steps` and returns the
//! `grasp/plan` message to publish, so it is tested without IPC. [`run`] is the loop that feeds
//! it from the subscribers (woken through a [`Waiter`], never busy-polling), publishes its
//! plans and keeps the heartbeat; the planning itself runs in a worker thread
//! ([`PlanWorker`]), so that a long one never silences the heartbeat.
//!
//! On the first contour with status `Found` whose boundary can be built, the node maps the
//! contour to the object plane (inverse of the contour's `image_from_plane` homography when it
//! has one, else pixels times `metres_per_pixel`), then into the object frame at the object's
//! declared pose (`[world.object]` `position_m`, `yaw_rad`: the object rests there until it is
//! grasped), resamples the boundary to
//! `boundary_points` samples, synthesises the three-finger grasp of highest quality, plans the
//! regrasp to the configured `goal` (if any) and publishes the plan. The plan is made once;
//! later contours are drained and ignored. The plan's current step and current contacts then
//! follow the controller's `completed_steps`; it is re-published on every advance and once per
//! [`REPUBLISH_PERIOD`] regardless.

use std::sync::mpsc;
use std::time::{Duration, Instant};

use dexpipe_runtime::{Transport, TransportError, Waiter, Waker, Woken};
use dexpipe_world::geometry::Homography;
use dexpipe_world::{InvalidSetting, World, WorldObject};
use ipc_types::{
    Contour, ContourStatus, ControlCommand, GraspPlan, MsgHeader, PlanContact, ProcessState,
    RegraspStep, HEARTBEAT_PERIOD, MAX_CONTACTS, MAX_REGRASP_STEPS,
};

use grasp_planner::{
    canonical_contour, plane_from_image, Boundary, Friction, MoveCosts, MoveKind, PlanExecutor,
    PlanStatus, ProgressReport, RegraspPlan, RegraspPlanner, MAX_GRID_POINTS,
};

/// The process name: its node name and its heartbeat service `health/grasp-planner`.
pub const PROCESS_NAME: &str = "grasp-planner";

/// The plan is re-published at least this often, so that a consumer that (re)starts late gets
/// it even when nothing changes.
pub const REPUBLISH_PERIOD: Duration = Duration::from_secs(1);

/// The largest `boundary_points` accepted: the planner's setup and search grow as `N^3`
/// (about one second at `N = 200` on one core, see the README's benchmark). The node plans in
/// a worker thread ([`PlanWorker`]), so its heartbeat goes on meanwhile; the bound keeps the
/// wait for the first plan in seconds.
pub const MAX_NODE_BOUNDARY_POINTS: usize = 200;

const _: () = assert!(MAX_NODE_BOUNDARY_POINTS <= MAX_GRID_POINTS);

/// The settings of the process (`[processes.grasp-planner.settings]`); every key is optional.
#[derive(Debug, Clone, PartialEq, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PlannerSettings {
    /// Number of boundary samples `N` the contour is resampled to.
    pub boundary_points: usize,
    /// The regrasp goal: the boundary samples of fingers 0, 1 and 2 (0-based, distinct, below
    /// `boundary_points`; sample 0 on the object frame's +x axis, counter-clockwise). Without
    /// one the plan is the initial grasp alone.
    pub goal: Option<[usize; 3]>,
    /// The start grasp (as `goal`) instead of the synthesised one of highest quality; it must
    /// be force closure.
    pub start: Option<[usize; 3]>,
    /// Cost of one slide in the regrasp search (positive).
    pub slide_cost: f64,
    /// Cost of one jump in the regrasp search (positive).
    pub jump_cost: f64,
    /// Scale of the pixel coordinates used when a contour carries no `image_from_plane`
    /// homography, m per pixel.
    pub metres_per_pixel: f64,
    /// The margin on friction: the grasp, the regrasp path and (through the plan's `mu`) the
    /// allocator's forces are planned for `[world.object]`'s friction coefficient divided by
    /// this (>= 1). Without one the minimum-norm forces sit on the cones' edges, and the
    /// physical grasp shares its tangential load by the contacts' stiffness rather than by
    /// the allocation, so it slips (tools/tests/allocated_grasp.rs measures 2 as enough for
    /// the thesis ellipse under the default noise); a jump whose two remaining contacts hold
    /// only at the edge of their cones is not planned.
    pub friction_safety_factor: f64,
    /// A further margin for jumps (>= 1): a finger jumps only while the two that stay are a
    /// two-finger force-closure grasp for the planned friction coefficient divided by this.
    /// 1 is the thesis's rule; a pair at the edge of its cones needs a squeeze that grows
    /// without bound (64 N for the thesis ellipse's Example 1 at mu 0.3), and the contacts'
    /// compliance under it moves the object in the hand.
    pub jump_friction_factor: f64,
}

impl Default for PlannerSettings {
    fn default() -> Self {
        Self {
            boundary_points: 40,
            goal: None,
            start: None,
            slide_cost: 1.0,
            jump_cost: 1.0,
            metres_per_pixel: 1e-3,
            friction_safety_factor: 2.0,
            jump_friction_factor: 1.0,
        }
    }
}

impl PlannerSettings {
    /// Checks every key.
    pub fn validate(&self) -> Result<(), InvalidSetting> {
        let err = |key: &str, reason: String| Err(InvalidSetting::new(key, reason));
        if !(3..=MAX_NODE_BOUNDARY_POINTS).contains(&self.boundary_points) {
            return err(
                "boundary_points",
                format!(
                    "{} must be between 3 and {MAX_NODE_BOUNDARY_POINTS}",
                    self.boundary_points
                ),
            );
        }
        for (key, grasp) in [("goal", self.goal), ("start", self.start)] {
            let Some(g) = grasp else { continue };
            if let Some(i) = g.iter().find(|&&i| i >= self.boundary_points) {
                return err(
                    key,
                    format!(
                        "sample {i} out of range: indices are 0-based and below boundary_points = {}",
                        self.boundary_points
                    ),
                );
            }
            if g[0] == g[1] || g[1] == g[2] || g[0] == g[2] {
                return err(
                    key,
                    format!("{g:?}: the fingers must be on distinct samples"),
                );
            }
        }
        for (key, factor) in [
            ("friction_safety_factor", self.friction_safety_factor),
            ("jump_friction_factor", self.jump_friction_factor),
        ] {
            if !(factor.is_finite() && (1.0..=100.0).contains(&factor)) {
                return err(key, format!("{factor} must be in [1, 100]"));
            }
        }
        for (key, value) in [
            ("slide_cost", self.slide_cost),
            ("jump_cost", self.jump_cost),
            ("metres_per_pixel", self.metres_per_pixel),
        ] {
            if !(value.is_finite() && value > 0.0) {
                return err(key, format!("{value} must be positive and finite"));
            }
        }
        Ok(())
    }

    fn costs(&self) -> MoveCosts {
        MoveCosts {
            slide: self.slide_cost,
            jump: self.jump_cost,
        }
    }
}

/// The plan made on one contour.
#[derive(Debug, Clone)]
struct Planned {
    planner: RegraspPlanner,
    contour_seq: u64,
    origin_stamp_ns: u64,
    /// The synthesised grasp (finger `f` on sample `start[f]`).
    start: [usize; 3],
    /// Follows the controller; `None` without a goal or when the goal is not reached.
    executor: Option<PlanExecutor>,
    /// Set when a goal was configured and the search did not reach it.
    unreachable: Option<String>,
}

/// Where the node stands.
#[derive(Debug, Clone)]
enum Stage {
    /// No plan yet: the reason, for the heartbeat.
    Waiting(String),
    /// The boundary of this contour has no three-finger force-closure grasp.
    NoForceClosure {
        contour_seq: u64,
        origin_stamp_ns: u64,
    },
    /// A grasp is planned.
    Planned(Box<Planned>),
}

/// The node's logic without the transport: contours and progress in, `grasp/plan` out.
#[derive(Debug, Clone)]
pub struct PlannerNode {
    settings: PlannerSettings,
    /// The friction coefficient planned with, the plan's `mu`: the world object's divided by
    /// `friction_safety_factor`.
    mu: f64,
    /// The object and its pose at rest.
    world_object: WorldObject,
    stage: Stage,
    warned_pixels: bool,
    warned_progress: bool,
}

impl PlannerNode {
    /// A node with validated `settings`, planning for the friction of `world`'s object,
    /// waiting for its first contour.
    pub fn new(settings: PlannerSettings, world: &World) -> Result<Self, InvalidSetting> {
        settings.validate()?;
        Friction::new(world.object.friction_coefficient)
            .map_err(|e| InvalidSetting::new("world.object.friction_coefficient", e.to_string()))?;
        let mu = world.object.friction_coefficient / settings.friction_safety_factor;
        Ok(Self {
            settings,
            mu,
            world_object: world.object.clone(),
            stage: Stage::Waiting("waiting for the first contour".to_string()),
            warned_pixels: false,
            warned_progress: false,
        })
    }

    /// The settings.
    pub fn settings(&self) -> &PlannerSettings {
        &self.settings
    }

    /// True once a contour has been planned on (with or without a force-closure grasp): later
    /// contours are ignored.
    pub fn has_plan(&self) -> bool {
        !matches!(self.stage, Stage::Waiting(_))
    }

    /// Handles one contour. Before the first plan, a `Found` contour is planned on and the
    /// plan to publish is returned; a no-object or unusable contour returns `None` and says
    /// why in [`health`](Self::health). After the first plan, contours are ignored (`None`).
    pub fn on_contour(&mut self, contour: &Contour) -> Option<GraspPlan> {
        if self.has_plan() {
            return None;
        }
        let seq = contour.header.seq;
        if ContourStatus::from_wire(contour.status) != Some(ContourStatus::Found) {
            self.wait_for(format!("no object in contour {seq}"));
            return None;
        }
        let pixels: Vec<[f64; 2]> = contour
            .points()
            .iter()
            .map(|p| [f64::from(p[0]), f64::from(p[1])])
            .collect();
        let homography = (contour.has_image_from_plane == 1).then_some(&contour.image_from_plane);
        if homography.is_none() && !self.warned_pixels {
            self.warned_pixels = true;
            log::warn!(
                "contour {seq} has no image_from_plane homography: planning on pixel coordinates \
                 scaled by metres_per_pixel = {}",
                self.settings.metres_per_pixel
            );
        }
        match self.plan_on(&pixels, homography, seq, contour.header.origin_stamp_ns) {
            Ok(()) => self.message(),
            Err(reason) => {
                self.wait_for(format!("contour {seq} unusable: {reason}"));
                None
            }
        }
    }

    fn wait_for(&mut self, reason: String) {
        if !matches!(&self.stage, Stage::Waiting(r) if *r == reason) {
            log::warn!("{reason}");
        }
        self.stage = Stage::Waiting(reason);
    }

    /// Plans on a contour given as plain data: its points in pixels, the homography that maps
    /// the object plane (m) to pixels when known, the contour's `seq` and origin stamp.
    /// Returns the plan to publish; `Err` says why the contour cannot be used (the node keeps
    /// waiting for another). Ignored (`Ok(None)`) once a plan exists.
    pub fn on_points(
        &mut self,
        points_px: &[[f64; 2]],
        image_from_plane: Option<&[[f64; 3]; 3]>,
        contour_seq: u64,
        origin_stamp_ns: u64,
    ) -> Result<Option<GraspPlan>, String> {
        if self.has_plan() {
            return Ok(None);
        }
        self.plan_on(points_px, image_from_plane, contour_seq, origin_stamp_ns)?;
        Ok(self.message())
    }

    fn plan_on(
        &mut self,
        points_px: &[[f64; 2]],
        image_from_plane: Option<&[[f64; 3]; 3]>,
        contour_seq: u64,
        origin_stamp_ns: u64,
    ) -> Result<(), String> {
        let plane: Vec<[f64; 2]> = match image_from_plane {
            Some(h) => {
                plane_from_image(&Homography::from(*h), points_px).map_err(|e| e.to_string())?
            }
            None => {
                let scale = self.settings.metres_per_pixel;
                points_px
                    .iter()
                    .map(|p| [p[0] * scale, p[1] * scale])
                    .collect()
            }
        };
        // The plan is made in the object frame (what the hand's pre-shapes and the allocator
        // read): the first contour sees the object at rest at its declared pose.
        // Sample 0 on the object frame's +x axis, counter-clockwise: `goal` names the same
        // boundary points on every run, whatever pixel the contour started at.
        let object = canonical_contour(
            &plane
                .iter()
                .map(|&p| self.world_object.object_from_plane(p))
                .collect::<Vec<_>>(),
        );
        let boundary = Boundary::from_contour(&object, self.settings.boundary_points, None)
            .map_err(|e| e.to_string())?;
        self.plan_boundary(boundary, contour_seq, origin_stamp_ns)
    }

    /// Plans on a boundary already in the object frame (e.g. thesis Example 1's
    /// `Boundary::ellipse`), as if a contour had given it. Ignored (`Ok(None)`) once a plan
    /// exists; `Err` when `start` or `goal` does not fit it.
    pub fn on_boundary(
        &mut self,
        boundary: Boundary,
        contour_seq: u64,
        origin_stamp_ns: u64,
    ) -> Result<Option<GraspPlan>, String> {
        if self.has_plan() {
            return Ok(None);
        }
        self.plan_boundary(boundary, contour_seq, origin_stamp_ns)?;
        Ok(self.message())
    }

    fn plan_boundary(
        &mut self,
        boundary: Boundary,
        contour_seq: u64,
        origin_stamp_ns: u64,
    ) -> Result<(), String> {
        if let Some(i) = [self.settings.start, self.settings.goal]
            .iter()
            .flatten()
            .flatten()
            .find(|&&i| i >= boundary.len())
        {
            return Err(format!(
                "sample {i} of start/goal is past the boundary's {} samples",
                boundary.len()
            ));
        }
        let planner = RegraspPlanner::new(boundary, self.mu)
            .and_then(|p| p.with_jump_friction(self.mu / self.settings.jump_friction_factor))
            .map_err(|e| e.to_string())?;
        let synthesised = match self.settings.start {
            Some(start) if planner.is_force_closure(start) => Some(grasp_planner::GraspChoice {
                contacts: start,
                quality: planner.quality(start),
            }),
            Some(start) => {
                log::warn!(
                    "contour {contour_seq}: the configured start {start:?} is not force closure"
                );
                None
            }
            // The best grasp for the true friction among those force closure with the
            // margin (the margin's own best crowds two fingers onto one side).
            None => Friction::new(self.world_object.friction_coefficient)
                .ok()
                .and_then(|truth| planner.synthesize_grasp_judged(&truth))
                .map(|g| grasp_planner::GraspChoice {
                    contacts: g.contacts,
                    quality: planner.quality(g.contacts),
                }),
        };
        let Some(grasp) = synthesised else {
            log::warn!(
                "contour {contour_seq}: no three-finger force-closure grasp on the boundary \
                 (N = {}, mu = {})",
                self.settings.boundary_points,
                self.mu
            );
            self.stage = Stage::NoForceClosure {
                contour_seq,
                origin_stamp_ns,
            };
            return Ok(());
        };
        let start = grasp.contacts;
        log::info!(
            "contour {contour_seq}: grasp {start:?} of quality {:.4}",
            grasp.quality
        );
        let (executor, unreachable) = match self.settings.goal {
            None => (None, None),
            Some(goal) => match planner.plan(start, goal, self.settings.costs()) {
                Ok(plan) if plan.status == PlanStatus::Reached => {
                    let plan = truncated(plan);
                    log::info!(
                        "regrasp {start:?} -> {goal:?}: {} moves, cost {}",
                        plan.moves.len(),
                        plan.cost
                    );
                    match PlanExecutor::new(&plan) {
                        Ok(executor) => (Some(executor), None),
                        Err(e) => (None, Some(e.to_string())),
                    }
                }
                Ok(plan) => (None, Some(plan.status.message().to_string())),
                Err(e) => (None, Some(e.to_string())),
            },
        };
        if let Some(why) = &unreachable {
            log::warn!("regrasp {start:?} -> {:?}: {why}", self.settings.goal);
        }
        self.stage = Stage::Planned(Box::new(Planned {
            planner,
            contour_seq,
            origin_stamp_ns,
            start,
            executor,
            unreachable,
        }));
        Ok(())
    }

    /// Handles the controller's count of completed regrasp steps. Returns the updated plan
    /// when the current step advanced, `None` otherwise (no plan, no sequence, no change, or a
    /// count that goes back, which is ignored).
    pub fn on_progress(&mut self, completed_steps: u32) -> Option<GraspPlan> {
        let Stage::Planned(planned) = &mut self.stage else {
            return None;
        };
        let executor = planned.executor.as_mut()?;
        let before = executor.completed();
        let total = executor.moves().len();
        let target = completed_steps as usize;
        if target > total && !self.warned_progress {
            self.warned_progress = true;
            log::warn!("the controller reports {target} completed steps of a {total}-step plan");
        }
        while executor.completed() < target.min(total) {
            let step = executor.completed();
            if let Err(e) = executor.report(ProgressReport::Completed { step }) {
                log::error!("progress report for step {step}: {e}");
                break;
            }
        }
        if executor.completed() == before {
            return None;
        }
        log::info!("regrasp step {} of {total} reached", executor.completed());
        self.message()
    }

    /// The plan to publish now, if any (for the periodic re-publication).
    pub fn message(&self) -> Option<GraspPlan> {
        let mut plan = empty_plan(self.mu);
        match &self.stage {
            Stage::Waiting(_) => return None,
            Stage::NoForceClosure {
                contour_seq,
                origin_stamp_ns,
            } => {
                plan.header.origin_stamp_ns = *origin_stamp_ns;
                plan.contour_seq = *contour_seq;
                plan.status = ipc_types::PlanStatus::NoForceClosure.to_wire();
            }
            Stage::Planned(p) => {
                plan.header.origin_stamp_ns = p.origin_stamp_ns;
                plan.contour_seq = p.contour_seq;
                let (contacts, moves, completed) = match &p.executor {
                    Some(e) => (e.contacts(), e.moves(), e.completed()),
                    None => (p.start, &[][..], 0),
                };
                let status = if p.unreachable.is_some() {
                    ipc_types::PlanStatus::Unreachable
                } else if p.executor.is_some() && completed == moves.len() {
                    ipc_types::PlanStatus::Done
                } else {
                    ipc_types::PlanStatus::Planned
                };
                plan.status = status.to_wire();
                let boundary = p.planner.boundary();
                for (finger, (&index, slot)) in contacts.iter().zip(&mut plan.contacts).enumerate()
                {
                    let [x, y] = boundary.points_m()[index];
                    let theta = boundary.normals_rad()[index];
                    *slot = PlanContact {
                        boundary_index: index as u32,
                        finger: finger as u32,
                        position_m: [x, y, 0.0],
                        normal: [theta.cos(), theta.sin(), 0.0],
                    };
                }
                plan.num_contacts = contacts.len() as u32;
                plan.force_closure = u32::from(p.planner.is_force_closure(contacts));
                plan.quality = p.planner.quality(contacts);
                for (m, slot) in moves.iter().zip(&mut plan.steps) {
                    // The moving finger's new contact, for the hand's pre-shape.
                    let target = m.contacts[m.finger];
                    let theta = boundary.normals_rad()[target];
                    *slot = RegraspStep {
                        contacts: m.contacts.map(|i| i as u32),
                        finger: m.finger as u32,
                        kind: wire_kind(m.kind).to_wire(),
                        reserved: 0,
                        point_m: boundary.points_m()[target],
                        normal: [theta.cos(), theta.sin()],
                    };
                }
                let steps = moves.len().min(MAX_REGRASP_STEPS);
                plan.num_steps = steps as u32;
                plan.current_step = completed.min(steps) as u32;
                // The boundary and the grid I_k of the start grasp's first contact, for the
                // pictures of the recording.
                let points = boundary.points_m();
                let nb = points.len().min(ipc_types::MAX_BOUNDARY_POINTS);
                plan.num_boundary = nb as u32;
                for (slot, [x, y]) in plan.boundary_m.iter_mut().zip(&points[..nb]) {
                    *slot = [*x as f32, *y as f32];
                }
                plan.start = p.start.map(|i| i as u32);
                let k = p.start[0];
                plan.grid_contact = k as u32;
                if let Some(grid) = p.planner.grids().grid(k) {
                    let n = boundary.points_m().len();
                    for (cell, &fc) in grid.iter().enumerate() {
                        if fc {
                            plan.set_grid_bit(cell / n, cell % n);
                        }
                    }
                }
            }
        }
        Some(plan)
    }

    /// The state and status text for the heartbeat.
    pub fn health(&self) -> (ProcessState, String) {
        match &self.stage {
            Stage::Waiting(reason) => (ProcessState::Degraded, reason.clone()),
            Stage::NoForceClosure { contour_seq, .. } => (
                ProcessState::Degraded,
                format!(
                    "no force-closure grasp on contour {contour_seq} (mu = {})",
                    self.mu
                ),
            ),
            Stage::Planned(p) => {
                let text = match (&p.executor, &p.unreachable) {
                    (_, Some(why)) => format!("grasp {:?}; goal unreachable: {why}", p.start),
                    (None, None) => format!("grasp {:?}, no goal", p.start),
                    (Some(e), None) => format!(
                        "grasp {:?}, regrasp step {} of {}",
                        e.contacts(),
                        e.completed(),
                        e.moves().len()
                    ),
                };
                (ProcessState::Running, text)
            }
        }
    }
}

/// A plan of at most [`MAX_REGRASP_STEPS`] moves (the capacity of `grasp/plan`); a longer one
/// is cut there, with an error logged: its last configuration is still a force-closure grasp,
/// but not the goal.
fn truncated(mut plan: RegraspPlan) -> RegraspPlan {
    if plan.moves.len() > MAX_REGRASP_STEPS {
        log::error!(
            "the regrasp sequence has {} moves; grasp/plan carries {MAX_REGRASP_STEPS}: \
             truncated, the plan ends short of the goal",
            plan.moves.len()
        );
        plan.moves.truncate(MAX_REGRASP_STEPS);
    }
    plan
}

fn wire_kind(kind: MoveKind) -> ipc_types::MoveKind {
    match kind {
        MoveKind::Slide => ipc_types::MoveKind::Slide,
        MoveKind::Jump => ipc_types::MoveKind::Jump,
    }
}

fn empty_plan(mu: f64) -> GraspPlan {
    GraspPlan {
        header: MsgHeader::default(),
        contour_seq: 0,
        status: ipc_types::PlanStatus::Planned.to_wire(),
        num_contacts: 0,
        contacts: [PlanContact::default(); MAX_CONTACTS],
        force_closure: 0,
        num_steps: 0,
        current_step: 0,
        mu,
        quality: 0.0,
        steps: [RegraspStep::default(); MAX_REGRASP_STEPS],
        start: [0; 3],
        grid_contact: 0,
        num_boundary: 0,
        reserved: 0,
        boundary_m: [[0.0; 2]; ipc_types::MAX_BOUNDARY_POINTS],
        grid_bits: [0; ipc_types::GRID_BYTES],
    }
}

/// Why the node stopped other than by a signal.
#[derive(Debug, thiserror::Error)]
pub enum NodeError {
    /// The settings are unusable.
    #[error("invalid grasp-planner settings: {0}")]
    Settings(#[from] InvalidSetting),
    /// The transport failed.
    #[error(transparent)]
    Transport(#[from] TransportError),
    /// The planning thread could not be started.
    #[error("cannot start the planning thread: {0}")]
    Worker(std::io::Error),
}

/// Plans off the loop's thread. The planning of one contour grows as `N^3` in
/// `boundary_points` (about a second at `N = 200` in a release build, far longer in a debug
/// one), longer than the supervisor lets a heartbeat wait: a worker thread plans on a copy of
/// the node while the loop keeps beating and answering, and hands the node back with the plan
/// (waking the loop's [`Waiter`] through a [`Waker`]).
///
/// One contour is planned at a time; of the contours that arrive meanwhile the latest is kept,
/// and planned on if the one in the worker turns out unusable.
pub struct PlanWorker {
    jobs: mpsc::Sender<PlanJob>,
    done: mpsc::Receiver<Planning>,
    /// The contour being planned on, and since when.
    busy: Option<(u64, Instant)>,
    pending: Option<Box<Contour>>,
}

struct PlanJob {
    node: PlannerNode,
    contour: Box<Contour>,
}

/// A finished planning: the node after it, its plan (if any), how long it took.
struct Planning {
    node: PlannerNode,
    plan: Option<Box<GraspPlan>>,
    took: Duration,
}

/// Debug builds only, for the tests of a planning slower than the heartbeat timeout (the
/// optimised planner is now faster than any timeout the supervisor accepts): an extra delay of
/// `DEXPIPE_TEST_PLANNING_DELAY_MS` in every planning, on the worker as the planning itself.
/// Release builds ignore it.
pub const TEST_PLANNING_DELAY_ENV: &str = "DEXPIPE_TEST_PLANNING_DELAY_MS";

fn slowed_planning() -> Option<Duration> {
    if !cfg!(debug_assertions) {
        return None;
    }
    let ms: u64 = std::env::var(TEST_PLANNING_DELAY_ENV).ok()?.parse().ok()?;
    log::warn!("{TEST_PLANNING_DELAY_ENV}: every planning takes {ms} ms longer (a test)");
    Some(Duration::from_millis(ms.min(60_000)))
}

impl PlanWorker {
    /// Starts the worker thread; `waker` is woken after each planning.
    pub fn start(waker: Waker) -> std::io::Result<Self> {
        let (jobs, job_rx) = mpsc::channel::<PlanJob>();
        let (done_tx, done) = mpsc::channel();
        std::thread::Builder::new()
            .name("planning".into())
            .spawn(move || {
                // Ends when the loop drops its sender (or is gone).
                let slowed = slowed_planning();
                while let Ok(PlanJob { mut node, contour }) = job_rx.recv() {
                    let started = Instant::now();
                    if let Some(delay) = slowed {
                        std::thread::sleep(delay);
                    }
                    let plan = node.on_contour(&contour).map(Box::new);
                    let took = started.elapsed();
                    if done_tx.send(Planning { node, plan, took }).is_err() {
                        break;
                    }
                    waker.wake();
                }
            })?;
        Ok(Self {
            jobs,
            done,
            busy: None,
            pending: None,
        })
    }

    /// Hands `contour` to the worker with a copy of `node`, or keeps it for later when the
    /// worker is busy (the latest one kept). Ignored once `node` has a plan.
    pub fn offer(&mut self, node: &PlannerNode, contour: &Contour) {
        if node.has_plan() {
            return;
        }
        if self.busy.is_some() {
            self.pending = Some(Box::new(*contour));
            return;
        }
        self.send(node, Box::new(*contour));
    }

    fn send(&mut self, node: &PlannerNode, contour: Box<Contour>) {
        let seq = contour.header.seq;
        let job = PlanJob {
            node: node.clone(),
            contour,
        };
        if self.jobs.send(job).is_ok() {
            self.busy = Some((seq, Instant::now()));
        } else {
            log::error!("the planning thread is gone: contour {seq} is not planned");
        }
    }

    /// The planning that finished, if one did: `node` is replaced by the node after it (with
    /// its plan, or the reason it waits for another contour, then planning on the contour
    /// kept meanwhile). Returns the plan to publish and how long the planning took.
    pub fn finished(&mut self, node: &mut PlannerNode) -> Option<(Option<GraspPlan>, Duration)> {
        let planning = self.done.try_recv().ok()?;
        self.busy = None;
        *node = planning.node;
        if node.has_plan() {
            self.pending = None;
        } else if let Some(contour) = self.pending.take() {
            self.send(node, contour);
        }
        Some((planning.plan.map(|plan| *plan), planning.took))
    }

    /// The heartbeat's state while a contour is being planned on; `None` when idle.
    pub fn health(&self) -> Option<(ProcessState, String)> {
        self.busy.map(|(seq, since)| {
            (
                ProcessState::Degraded,
                format!(
                    "planning on contour {seq} for {:.1} s",
                    since.elapsed().as_secs_f64()
                ),
            )
        })
    }
}

/// The process loop: subscribes `vision/contour` and `control/command`, publishes
/// `grasp/plan` and the heartbeat, until SIGINT or SIGTERM. The planning runs in a
/// [`PlanWorker`], so the heartbeat goes on however long it takes.
pub fn run(
    settings: PlannerSettings,
    world: &World,
    transport: &Transport,
) -> Result<(), NodeError> {
    let mut node = PlannerNode::new(settings, world)?;
    let contours = transport.subscriber::<Contour>()?;
    let commands = transport.subscriber::<ControlCommand>()?;
    let mut plans = transport.publisher::<GraspPlan>()?;
    let waiter = Waiter::new()?;
    let on_contour = waiter.attach(&contours)?;
    let on_command = waiter.attach(&commands)?;
    let republish = waiter.every(REPUBLISH_PERIOD)?;
    let (on_planned, waker) = waiter.waker()?;
    let mut worker = PlanWorker::start(waker).map_err(NodeError::Worker)?;
    // A cycle is the planning of one contour; it has no period.
    let cycles = transport.cycle_timer(None);
    let mut heartbeat = transport.heartbeat()?.start(&waiter, node.health())?;
    let mut woken = Woken::default();
    let mut publish = |plan: GraspPlan| {
        let origin = plan.header.origin_stamp_ns;
        plans.publish(Some(origin), |m| *m = plan)
    };
    // `Err(Stop::Signal)` (SIGINT or SIGTERM) ends the loop; a planning still running is
    // left to the process's exit.
    while let Ok(()) = waiter.wait(HEARTBEAT_PERIOD, &mut woken)? {
        // (A contour already waiting when the loop starts, e.g. from the service's history,
        // fires `on_contour` on the first wait.)
        if woken.fired(&on_contour) {
            while let Some(contour) = contours.receive() {
                worker.offer(&node, &contour);
            }
        }
        if woken.fired(&on_planned) {
            while let Some((plan, took)) = worker.finished(&mut node) {
                if let Some(plan) = plan {
                    cycles.record(took);
                    publish(plan)?;
                    // Progress the controller reported while the planning ran.
                    if let Some(command) = commands.latest() {
                        if let Some(plan) = node.on_progress(command.completed_steps) {
                            publish(plan)?;
                        }
                    }
                }
            }
        }
        if woken.fired(&on_command) {
            if let Some(command) = commands.latest() {
                if let Some(plan) = node.on_progress(command.completed_steps) {
                    publish(plan)?;
                }
            }
        }
        if woken.fired(&republish) {
            if let Some(plan) = node.message() {
                publish(plan)?;
            }
        }
        heartbeat.report_if_due(&woken, || worker.health().unwrap_or_else(|| node.health()))?;
    }
    heartbeat.last_beat("stopping on a signal");
    Ok(())
}

#[cfg(test)]
mod tests;
