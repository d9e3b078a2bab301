//! The grasp-tracker process: the thin IPC adapter over [`GraspTracker`].
//!
//! [`TrackerNode`] is plain data in, message out: it takes `vision/contour` and `grasp/plan`
//! messages and returns the `grasp/tracked` message for every contour, so it is tested
//! without IPC. [`run`] feeds it from the subscribers (woken through a [`Waiter`]), publishes
//! and keeps the heartbeat, whose status line carries the per-frame timing.
//!
//! Three-finger grasps: when `seed_from_plan` is on and a `grasp/plan` with three contacts has
//! arrived, the tracked grasp is the plan's current grasp, mapped from the object plane into
//! the view through the contour's `image_from_plane` and moved onto the contour; so the
//! tracked grasp is the one the controller executes. It is taken again whenever the plan's
//! contacts change (a regrasp step) and instead of any synthesis. Without a plan (or without
//! the homography) the tracker synthesises its own grasp.

use dexpipe_runtime::{CycleTimer, Transport, TransportError, Waiter, Woken};
use dexpipe_world::geometry::Homography;
use dexpipe_world::{InvalidSetting, Model, WorldObject};
use ipc_types::{
    Contour, ContourStatus, GraspPlan, ProcessState, TrackMethod, TrackStatus, TrackedGrasp,
    HEARTBEAT_PERIOD, MAX_CONTACTS,
};

use grasp_tracker::homography::{HomographyError, HomographySettings};
use grasp_tracker::rrp::{RrpError, RrpSettings};
use grasp_tracker::{
    AnalysisSettings, Grasp, GraspKind, GraspTracker, HomographyFrom, Method, Point, Status,
    TrackError, TrackOutput, TrackerSettings,
};

/// The process name: its node name and its heartbeat service `health/grasp-tracker`.
pub const PROCESS_NAME: &str = "grasp-tracker";

// A grasp of the library fits `grasp/tracked` exactly.
const _: () = assert!(grasp_tracker::MAX_FINGERS == MAX_CONTACTS);

/// The settings of the process (`[processes.grasp-tracker.settings]`); every key is optional.
#[derive(Debug, Clone, PartialEq, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TrackerNodeSettings {
    /// Translation method: "relative", "homography" or "rrp". The grasp has `[hand]`'s
    /// fingers (2 or 3) and is synthesised and analysed with `[world.object]`'s friction.
    pub method: Method,
    /// Three fingers: track the grasp planner's start grasp instead of synthesising one.
    pub seed_from_plan: bool,
    /// Candidate contacts of the synthesis (default: 120 for two fingers, 36 for three).
    pub candidates: Option<usize>,
    /// The analysis' tolerances.
    pub analysis: AnalysisSettings,
    /// The homography method.
    pub homography: HomographySettings,
    /// The view the homography maps from: "reference_view" (the synthesis view) or
    /// "previous_view" (consecutive views, thesis Fig. 3.14).
    pub homography_from: HomographyFrom,
    /// The RRP method.
    pub rrp: RrpSettings,
}

impl Default for TrackerNodeSettings {
    fn default() -> Self {
        let t = TrackerSettings::new(Method::Relative, 3);
        Self {
            method: t.method,
            seed_from_plan: true,
            candidates: None,
            analysis: t.analysis,
            homography: t.homography,
            homography_from: t.homography_from,
            rrp: t.rrp,
        }
    }
}

impl TrackerNodeSettings {
    /// The library's settings for the hand's fingers and the world object's friction.
    pub fn tracker(&self, model: &Model) -> TrackerSettings {
        let mut t = TrackerSettings::new(self.method, model.hand.fingers);
        t.synthesis.mu = model.world.object.friction_coefficient;
        if let Some(c) = self.candidates {
            t.synthesis.candidates = c;
        }
        t.analysis = self.analysis;
        t.homography = self.homography;
        t.homography_from = self.homography_from;
        t.rrp = self.rrp;
        t
    }

    /// Checks every key.
    pub fn validate(&self, model: &Model) -> Result<(), InvalidSetting> {
        if !(2..=3).contains(&model.hand.fingers) {
            return Err(InvalidSetting::new(
                "hand.fingers",
                format!(
                    "the tracker grasps with 2 or 3 fingers, got {}",
                    model.hand.fingers
                ),
            ));
        }
        // Each part names its own key (`homography.samples`), from the top of the file.
        self.homography.validate().map_err(|e| match e {
            HomographyError::InvalidSettings { name, reason } => {
                InvalidSetting::new(format!("homography.{name}"), reason)
            }
            other => InvalidSetting::new("homography", other.to_string()),
        })?;
        self.rrp.validate().map_err(|e| match e {
            RrpError::InvalidSettings { field, reason } => {
                InvalidSetting::new(format!("rrp.{field}"), reason)
            }
            other => InvalidSetting::new("rrp", other.to_string()),
        })?;
        self.tracker(model).validate().map_err(|e| match e {
            // The library says `key: why`, its keys relative to the tracker's settings.
            TrackError::Settings(text) => match text.split_once(": ") {
                Some(("fingers", why)) => InvalidSetting::new("hand.fingers", why),
                Some(("mu", why)) => InvalidSetting::new("world.object.friction_coefficient", why),
                Some((key, why)) => InvalidSetting::new(key, why),
                None => InvalidSetting::new("(settings)", text),
            },
            other => InvalidSetting::new("(settings)", other.to_string()),
        })
    }
}

/// Counts of what the node did, for the heartbeat.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct TrackCounts {
    /// Contours seen.
    pub contours: u64,
    /// Grasps synthesised (or seeded from the plan).
    pub synthesised: u64,
    /// Grasps translated.
    pub translated: u64,
    /// Views without a grasp.
    pub lost: u64,
}

/// The node: the tracker, the latest plan, the counts.
#[derive(Debug)]
pub struct TrackerNode {
    settings: TrackerNodeSettings,
    /// The hand's fingers: the grasp's.
    fingers: usize,
    /// The object and its pose at rest (the plan's contacts are in its frame).
    world_object: WorldObject,
    tracker: GraspTracker,
    plan: Option<GraspPlan>,
    /// The plan contacts the tracked grasp was seeded from.
    seeded_from: Option<[[f64; 3]; MAX_CONTACTS]>,
    points: Vec<Point>,
    counts: TrackCounts,
    compute_ns: (u64, u64),
    last_note: Option<String>,
}

impl TrackerNode {
    /// A node for the `model`'s hand and object; the settings are validated.
    pub fn new(settings: TrackerNodeSettings, model: &Model) -> Result<Self, TrackError> {
        Ok(Self {
            tracker: GraspTracker::new(settings.tracker(model))?,
            settings,
            fingers: model.hand.fingers,
            world_object: model.world.object.clone(),
            plan: None,
            seeded_from: None,
            points: Vec::new(),
            counts: TrackCounts::default(),
            compute_ns: (0, 0),
            last_note: None,
        })
    }

    /// The counts so far.
    pub fn counts(&self) -> TrackCounts {
        self.counts
    }

    /// Takes a `grasp/plan`; its start grasp seeds three-finger tracking.
    pub fn on_plan(&mut self, plan: &GraspPlan) {
        if plan.num_contacts as usize == self.fingers {
            self.plan = Some(*plan);
        }
    }

    /// The `grasp/tracked` message for `contour` (header left for the publisher).
    pub fn on_contour(&mut self, contour: &Contour) -> TrackedGrasp {
        self.counts.contours += 1;
        let mut out = TrackedGrasp {
            contour_seq: contour.header.seq,
            method: wire_method(self.settings.method).to_wire(),
            ..TrackedGrasp::default()
        };
        out.header.origin_stamp_ns = contour.header.origin_stamp_ns;
        let result = if contour.status == ContourStatus::Found.to_wire() {
            self.points.clear();
            self.points.extend(
                contour
                    .points()
                    .iter()
                    .map(|p| [f64::from(p[0]), f64::from(p[1])]),
            );
            // A plan whose contacts the tracker has not taken yet (the first, or one moved by a
            // regrasp step) replaces the tracked grasp; so does any synthesis while there is
            // a plan.
            let contacts = self.plan_contacts();
            let new_plan = contacts.is_some() && contacts != self.seeded_from;
            let tracked = (!new_plan).then(|| self.tracker.track(&self.points));
            let wants_seed = tracked
                .as_ref()
                .is_none_or(|r| r.status == Status::Synthesised);
            match (wants_seed, contacts) {
                (true, Some(contacts)) => match self.seed(contour, &contacts) {
                    Some(grasp) => TrackOutput {
                        status: Status::Synthesised,
                        grasp: Some(grasp),
                        verdict: grasp_tracker::Verdict::default(),
                        note: Some("tracking the planner's grasp".into()),
                    },
                    None => tracked.unwrap_or_else(|| self.tracker.track(&self.points)),
                },
                _ => tracked.unwrap_or_else(|| self.tracker.track(&self.points)),
            }
        } else {
            TrackOutput {
                status: Status::Lost,
                grasp: None,
                verdict: grasp_tracker::Verdict::default(),
                note: Some("no object in the view".into()),
            }
        };
        if result.note != self.last_note {
            if let Some(note) = &result.note {
                log::info!(
                    "contour {}: {:?}: {note}",
                    contour.header.seq,
                    result.status
                );
            }
            self.last_note.clone_from(&result.note);
        }
        match result.status {
            Status::Synthesised => self.counts.synthesised += 1,
            Status::Translated => self.counts.translated += 1,
            Status::Lost => self.counts.lost += 1,
        }
        out.status = match result.status {
            Status::Synthesised => TrackStatus::Synthesised,
            Status::Translated => TrackStatus::Translated,
            Status::Lost => TrackStatus::Lost,
        }
        .to_wire();
        out.failed_criteria = result.verdict.failed;
        if let Some(grasp) = result.grasp {
            let points = grasp.points_px();
            let n = points.len().min(MAX_CONTACTS);
            out.num_points = n as u32;
            out.image_points_px[..n].copy_from_slice(&points[..n]);
            out.grasp_type = match grasp.kind {
                GraspKind::Squeezing => ipc_types::GraspType::Squeezing,
                GraspKind::Expansion => ipc_types::GraspType::Expansion,
            }
            .to_wire();
            if contour.has_image_from_plane == 1 {
                let image_from_plane = Homography::from(contour.image_from_plane);
                if let Ok(plane) = grasp_planner::plane_from_image(&image_from_plane, &points[..n])
                {
                    out.plane_points_m[..n].copy_from_slice(&plane);
                    out.has_plane_points = 1;
                }
            }
        }
        out
    }

    /// The object-plane positions of the plan's contacts, when tracking seeds from it.
    fn plan_contacts(&self) -> Option<[[f64; 3]; MAX_CONTACTS]> {
        if !self.settings.seed_from_plan {
            return None;
        }
        let plan = self.plan.as_ref()?;
        let mut out = [[0.0; 3]; MAX_CONTACTS];
        let n = (plan.num_contacts as usize).min(MAX_CONTACTS);
        for (slot, c) in out.iter_mut().zip(&plan.contacts[..n]) {
            *slot = c.position_m;
        }
        Some(out)
    }

    /// The plan's grasp (its contacts' positions) on this view, made the tracker's reference;
    /// `None` when the view has no `image_from_plane` or the grasp does not fit the contour.
    fn seed(&mut self, contour: &Contour, contacts: &[[f64; 3]; MAX_CONTACTS]) -> Option<Grasp> {
        if contour.has_image_from_plane != 1 {
            return None;
        }
        let image_from_plane = Homography::from(contour.image_from_plane);
        let mut points = [[0.0; 2]; MAX_CONTACTS];
        let n = self.fingers.min(MAX_CONTACTS);
        for (slot, &[x, y, _]) in points.iter_mut().zip(&contacts[..n]) {
            // The plan's contacts are in the object frame; the view maps the world plane.
            *slot = image_from_plane
                .apply(self.world_object.plane_from_object([x, y]))
                .ok()?;
        }
        let grasp = Grasp::new(&points[..n], GraspKind::Squeezing).ok()?;
        match self.tracker.start_from(&self.points, &grasp) {
            Ok(g) => {
                self.seeded_from = Some(*contacts);
                Some(g)
            }
            Err(err) => {
                log::warn!("cannot track the planner's grasp: {err}; tracking a synthesised one");
                None
            }
        }
    }

    /// Records the compute time of the last contour, ns.
    pub fn record_compute(&mut self, ns: u64) {
        self.compute_ns = (ns, self.compute_ns.1.max(ns));
    }

    /// The heartbeat's state and status line.
    pub fn health(&self) -> (ProcessState, String) {
        let c = self.counts;
        if c.contours == 0 {
            return (ProcessState::Running, "waiting for contours".into());
        }
        let state = if c.synthesised + c.translated == 0 {
            ProcessState::Degraded
        } else {
            ProcessState::Running
        };
        (
            state,
            format!(
                "{} {}-finger: {} translated, {} synthesised, {} lost; {:.1} us/frame (max {:.1})",
                self.settings.method.name(),
                self.fingers,
                c.translated,
                c.synthesised,
                c.lost,
                self.compute_ns.0 as f64 / 1e3,
                self.compute_ns.1 as f64 / 1e3
            ),
        )
    }
}

fn wire_method(method: Method) -> TrackMethod {
    match method {
        Method::Relative => TrackMethod::Relative,
        Method::Homography => TrackMethod::Homography,
        Method::Rrp => TrackMethod::Rrp,
    }
}

/// Why the node stopped other than by a signal.
#[derive(Debug, thiserror::Error)]
pub enum NodeError {
    /// The settings are unusable.
    #[error(transparent)]
    Settings(#[from] TrackError),
    /// The transport failed.
    #[error(transparent)]
    Transport(#[from] TransportError),
}

/// Tracks every contour waiting on `contours`, in order, none skipped, and publishes each
/// grasp with its compute time, a cycle of `cycles`.
fn track_waiting(
    node: &mut TrackerNode,
    contours: &dexpipe_runtime::Subscriber<Contour>,
    tracked: &mut dexpipe_runtime::Publisher<TrackedGrasp>,
    cycles: &CycleTimer,
) -> Result<(), TransportError> {
    while let Some(contour) = contours.receive() {
        let cycle = cycles.start();
        let mut message = node.on_contour(&contour);
        let ns = cycle.finish().as_nanos() as u64;
        message.compute_ns = ns;
        node.record_compute(ns);
        let origin = message.header.origin_stamp_ns;
        tracked.publish(Some(origin), |m| *m = message)?;
    }
    Ok(())
}

/// The process loop: subscribes `vision/contour` and `grasp/plan`, publishes `grasp/tracked`
/// for every contour and the heartbeat, until SIGINT or SIGTERM.
pub fn run(
    settings: TrackerNodeSettings,
    model: &Model,
    transport: &Transport,
) -> Result<(), NodeError> {
    let mut node = TrackerNode::new(settings, model)?;
    let contours = transport.subscriber::<Contour>()?;
    let plans = transport.subscriber::<GraspPlan>()?;
    let mut tracked = transport.publisher::<TrackedGrasp>()?;
    let waiter = Waiter::new()?;
    let on_contour = waiter.attach(&contours)?;
    let on_plan = waiter.attach(&plans)?;
    // A cycle is the tracking of one contour; it has no period.
    let cycles = transport.cycle_timer(None);
    let mut heartbeat = transport.heartbeat()?.start(&waiter, node.health())?;
    let mut woken = Woken::default();
    // `Err(Stop::Signal)` (SIGINT or SIGTERM) ends the loop.
    while let Ok(()) = waiter.wait(HEARTBEAT_PERIOD, &mut woken)? {
        // The plan first, so that a contour arriving with it is seeded from it. (A plan
        // already waiting when the loop starts fires `on_plan` on the first wait.)
        if woken.fired(&on_plan) {
            if let Some(plan) = plans.latest() {
                node.on_plan(&plan);
            }
        }
        if woken.fired(&on_contour) {
            track_waiting(&mut node, &contours, &mut tracked, &cycles)?;
        }
        heartbeat.report_if_due(&woken, || node.health())?;
    }
    // The contours already received are tracked before leaving (the supervisor stops the
    // tracker once the extractor has exited, so its last contours may be waiting here).
    track_waiting(&mut node, &contours, &mut tracked, &cycles)?;
    heartbeat.last_beat("stopping on a signal");
    Ok(())
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]

    use super::*;
    use ipc_types::{Message, PlanContact, MAX_CONTOUR_POINTS};

    /// The L bracket in the plane (m), seen at 1000 px/m plus an offset: its contour message.
    fn contour(seq: u64, status: ContourStatus) -> Contour {
        let l: [[f64; 2]; 6] = [
            [0.0, 0.0],
            [0.08, 0.0],
            [0.08, 0.02],
            [0.02, 0.02],
            [0.02, 0.06],
            [0.0, 0.06],
        ];
        contour_of(seq, status, &l, 1000.0)
    }

    /// The polygon `polygon_m` in the plane, seen at `px_per_m` plus an offset (100, 50) px:
    /// its contour message, one point per pixel of its border.
    fn contour_of(
        seq: u64,
        status: ContourStatus,
        polygon_m: &[[f64; 2]],
        px_per_m: f64,
    ) -> Contour {
        let mut c = Contour::zeroed();
        c.status = status.to_wire();
        c.has_image_from_plane = 1;
        c.image_from_plane = [
            [px_per_m, 0.0, 100.0],
            [0.0, px_per_m, 50.0],
            [0.0, 0.0, 1.0],
        ];
        c.header.seq = seq;
        if status == ContourStatus::Found {
            let l = polygon_m;
            let mut n = 0;
            for i in 0..l.len() {
                let (a, b) = (l[i], l[(i + 1) % l.len()]);
                let steps =
                    ((b[0] - a[0]).abs().max((b[1] - a[1]).abs()) * px_per_m).round() as usize;
                for k in 0..steps {
                    let t = k as f64 / steps as f64;
                    let x = 100.0 + px_per_m * (a[0] + t * (b[0] - a[0]));
                    let y = 50.0 + px_per_m * (a[1] + t * (b[1] - a[1]));
                    c.points_px[n] = [x as f32, y as f32];
                    n += 1;
                }
            }
            assert!(n < MAX_CONTOUR_POINTS);
            c.len = n as u32;
        }
        c
    }

    /// Two fingers at mu = 0.2 on a triangle nothing can squeeze, with a notch in its base:
    /// the message says the grasp is an expansion grasp (the L bracket's is squeezing).
    #[test]
    fn an_expansion_grasp_is_published_as_one() {
        let mut model = Model::default();
        model.hand.fingers = 2;
        model.world.object.friction_coefficient = 0.2;
        let mut node = TrackerNode::new(TrackerNodeSettings::default(), &model).unwrap();
        // Moved into the view: the offset and scale of `contour_of` put its corner at (100, 50) px.
        let notched: Vec<[f64; 2]> = dexpipe_world::Polygon::notched_triangle()
            .vertices_m()
            .iter()
            .map(|[x, y]| [x + 0.04, y + 0.02])
            .collect();
        let mut out = node.on_contour(&contour_of(1, ContourStatus::Found, &notched, 4000.0));
        out.header.schema_version = ipc_types::SCHEMA_VERSION;
        out.header.seq = 1;
        out.validate().unwrap();
        assert_eq!(out.status, TrackStatus::Synthesised.to_wire());
        assert_eq!(out.grasp_type, ipc_types::GraspType::Expansion.to_wire());
        let mut node = TrackerNode::new(TrackerNodeSettings::default(), &model).unwrap();
        let mut bracket = node.on_contour(&contour(1, ContourStatus::Found));
        bracket.header.schema_version = ipc_types::SCHEMA_VERSION;
        bracket.header.seq = 1;
        bracket.validate().unwrap();
        assert_eq!(bracket.num_points, 2);
        assert_eq!(
            bracket.grasp_type,
            ipc_types::GraspType::Squeezing.to_wire()
        );
    }

    fn plan(points_m: [[f64; 2]; 3]) -> GraspPlan {
        let mut p = GraspPlan::zeroed();
        p.num_contacts = 3;
        for (slot, [x, y]) in p.contacts.iter_mut().zip(points_m) {
            *slot = PlanContact {
                position_m: [x, y, 0.0],
                ..PlanContact::default()
            };
        }
        p
    }

    #[test]
    fn the_planners_grasp_seeds_three_finger_tracking() {
        let mut node = TrackerNode::new(TrackerNodeSettings::default(), &Model::default()).unwrap();
        // A contour before any plan: the tracker's own grasp.
        let own = node.on_contour(&contour(1, ContourStatus::Found));
        assert_eq!(own.status, TrackStatus::Synthesised.to_wire());
        let grasp_m = [[0.05, 0.0], [0.05, 0.02], [0.0, 0.04]];
        node.on_plan(&plan(grasp_m));
        let mut out = node.on_contour(&contour(1, ContourStatus::Found));
        // The publisher stamps the header; the rest is the node's.
        out.header.schema_version = ipc_types::SCHEMA_VERSION;
        out.header.seq = 1;
        out.validate().unwrap();
        assert_eq!(out.status, TrackStatus::Synthesised.to_wire());
        assert_eq!((out.num_points, out.has_plane_points), (3, 1));
        for (i, [x, y]) in grasp_m.iter().enumerate() {
            let [u, v] = out.image_points_px[i];
            assert!(
                (u - (100.0 + 1000.0 * x)).abs() < 0.6 && (v - (50.0 + 1000.0 * y)).abs() < 0.6,
                "{u} {v}"
            );
            let [px, py] = out.plane_points_m[i];
            assert!((px - x).abs() < 6e-4 && (py - y).abs() < 6e-4);
        }
        // The same view again: translated, nothing failed.
        let again = node.on_contour(&contour(2, ContourStatus::Found));
        assert_eq!(again.status, TrackStatus::Translated.to_wire());
        assert_eq!(again.failed_criteria, 0);
        assert_eq!(again.contour_seq, 2);
        assert_eq!(again.image_points_px[..3], out.image_points_px[..3]);
        // The same plan republished changes nothing; a regrasp step moves the grasp.
        node.on_plan(&plan(grasp_m));
        let same = node.on_contour(&contour(3, ContourStatus::Found));
        assert_eq!(same.status, TrackStatus::Translated.to_wire());
        let moved_m = [[0.07, 0.0], [0.05, 0.02], [0.0, 0.04]];
        node.on_plan(&plan(moved_m));
        let moved = node.on_contour(&contour(4, ContourStatus::Found));
        assert_eq!(moved.status, TrackStatus::Synthesised.to_wire());
        assert!(
            (moved.image_points_px[0][0] - 170.0).abs() < 0.6,
            "{:?}",
            moved.image_points_px[0]
        );
        assert_eq!(node.counts().synthesised, 3);
    }

    #[test]
    fn without_a_plan_it_synthesises_and_a_view_without_object_is_lost() {
        let settings = TrackerNodeSettings {
            method: Method::Rrp,
            ..TrackerNodeSettings::default()
        };
        let mut two = Model::default();
        two.hand.fingers = 2;
        let mut node = TrackerNode::new(settings, &two).unwrap();
        assert_eq!(
            node.on_contour(&contour(1, ContourStatus::Found)).status,
            TrackStatus::Synthesised.to_wire()
        );
        let lost = node.on_contour(&contour(2, ContourStatus::NoObject));
        assert_eq!(
            (lost.status, lost.num_points),
            (TrackStatus::Lost.to_wire(), 0)
        );
        assert_eq!(lost.method, TrackMethod::Rrp.to_wire());
        assert_eq!(
            node.on_contour(&contour(3, ContourStatus::Found)).status,
            TrackStatus::Translated.to_wire()
        );
        assert_eq!(
            node.counts(),
            TrackCounts {
                contours: 3,
                synthesised: 1,
                translated: 1,
                lost: 1
            }
        );
        let (state, text) = node.health();
        assert_eq!(state, ProcessState::Running);
        assert!(text.contains("rrp 2-finger: 1 translated"), "{text}");
    }

    #[test]
    fn bad_settings_name_the_key() {
        let mut four = Model::default();
        four.hand.fingers = 4;
        let mut nan = Model::default();
        nan.world.object.friction_coefficient = f64::NAN;
        let few = TrackerNodeSettings {
            candidates: Some(2),
            ..TrackerNodeSettings::default()
        };
        for (settings, model, key) in [
            (TrackerNodeSettings::default(), four, "hand.fingers"),
            (TrackerNodeSettings::default(), nan, "mu"),
            (few, Model::default(), "candidates"),
        ] {
            let err = settings.validate(&model).unwrap_err().to_string();
            assert!(err.contains(key), "{err}");
        }
        let text = "method = \"sideways\"\n";
        assert!(toml::from_str::<TrackerNodeSettings>(text).is_err());
        assert!(toml::from_str::<TrackerNodeSettings>("fingers = 2\n").is_err());
        let ok: TrackerNodeSettings =
            toml::from_str("method = \"homography\"\n[homography]\nnum_peaks = 6\n").unwrap();
        let mut two = Model::default();
        two.hand.fingers = 2;
        assert_eq!(ok.tracker(&two).homography.num_peaks, 6);
        assert_eq!(ok.tracker(&two).synthesis.fingers, 2);
        ok.validate(&two).unwrap();
    }
}
