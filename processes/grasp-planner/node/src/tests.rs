//! `PlannerNode` without IPC: contours in, `grasp/plan` out.

use std::f64::consts::PI;

use ipc_types::{Contour, ContourStatus, GraspPlan, MsgHeader, ProcessState, MAX_CONTOUR_POINTS};

use super::*;
use grasp_planner::Move;

const A_M: f64 = 0.05;
const B_M: f64 = 0.03;

/// Object plane (m) to pixels: rotation, scale 4000 px/m, translation and a mild perspective.
fn homography() -> [[f64; 3]; 3] {
    let (s, a) = (4000.0, 0.3_f64);
    [
        [s * a.cos(), -s * a.sin(), 320.0],
        [s * a.sin(), s * a.cos(), 240.0],
        [0.5, -0.3, 1.0],
    ]
}

fn apply(h: &[[f64; 3]; 3], p: [f64; 2]) -> [f64; 2] {
    let v = [p[0], p[1], 1.0];
    let x: [f64; 3] = std::array::from_fn(|r| h[r][0] * v[0] + h[r][1] * v[1] + h[r][2] * v[2]);
    [x[0] / x[2], x[1] / x[2]]
}

fn ellipse_plane(n: usize) -> Vec<[f64; 2]> {
    (0..n)
        .map(|k| {
            let t = 2.0 * PI * k as f64 / n as f64;
            [A_M * t.cos(), B_M * t.sin()]
        })
        .collect()
}

fn contour(seq: u64, points_px: &[[f64; 2]], h: Option<[[f64; 3]; 3]>) -> Box<Contour> {
    let mut c = Box::new(Contour {
        header: MsgHeader {
            seq,
            stamp_ns: 2_000_000 + seq,
            origin_stamp_ns: 1_000_000 + seq,
            schema_version: ipc_types::SCHEMA_VERSION,
            reserved: 0,
        },
        source_frame_seq: seq,
        status: ContourStatus::Found.to_wire(),
        len: points_px.len() as u32,
        image_width_px: 640,
        image_height_px: 480,
        threshold: 128,
        has_image_from_plane: u32::from(h.is_some()),
        image_from_plane: h.unwrap_or_default(),
        area_px2: 0.0,
        centroid_px: [0.0; 2],
        central_moments_px4: [0.0; 3],
        principal_axis_rad: 0.0,
        points_px: [[0.0; 2]; MAX_CONTOUR_POINTS],
    });
    for (slot, p) in c.points_px.iter_mut().zip(points_px) {
        *slot = [p[0] as f32, p[1] as f32];
    }
    c
}

fn ellipse_contour(seq: u64) -> Box<Contour> {
    let h = homography();
    let px: Vec<_> = ellipse_plane(600)
        .into_iter()
        .map(|p| apply(&h, p))
        .collect();
    contour(seq, &px, Some(h))
}

/// The plan as the publisher would stamp it, checked by the consumers' validation.
fn assert_valid(plan: &GraspPlan) {
    let mut stamped = *plan;
    stamped.header.seq = 1;
    stamped.header.stamp_ns = plan.header.origin_stamp_ns + 10;
    stamped.header.schema_version = ipc_types::SCHEMA_VERSION;
    stamped.validate().expect("a valid grasp/plan message");
}

/// The library's own answer on the same contour.
fn reference_planner(c: &Contour, settings: &PlannerSettings) -> RegraspPlanner {
    let px: Vec<[f64; 2]> = c
        .points()
        .iter()
        .map(|p| [f64::from(p[0]), f64::from(p[1])])
        .collect();
    let plane = plane_from_image(&Homography::from(c.image_from_plane), &px).expect("map");
    // The default world object rests at the origin: the plane is its frame.
    let boundary =
        Boundary::from_contour(&canonical_contour(&plane), settings.boundary_points, None)
            .expect("boundary");
    let mu = World::default().object.friction_coefficient / settings.friction_safety_factor;
    RegraspPlanner::new(boundary, mu).expect("planner")
}

fn contacts_of(plan: &GraspPlan) -> [usize; 3] {
    std::array::from_fn(|f| plan.contacts[f].boundary_index as usize)
}

#[test]
fn ellipse_through_a_homography_gives_contacts_on_the_ellipse_in_metres() {
    let mut node =
        PlannerNode::new(PlannerSettings::default(), &World::default()).expect("settings");
    assert_eq!(node.health().0, ProcessState::Degraded);
    assert!(node.message().is_none());
    let c = ellipse_contour(7);
    let plan = node.on_contour(&c).expect("a plan");
    assert_valid(&plan);
    assert_eq!(
        ipc_types::PlanStatus::from_wire(plan.status),
        Some(ipc_types::PlanStatus::Planned)
    );
    assert_eq!(plan.header.origin_stamp_ns, c.header.origin_stamp_ns);
    assert_eq!(plan.contour_seq, 7);
    assert_eq!(plan.num_contacts, 3);
    assert_eq!(plan.force_closure, 1);
    assert!(plan.quality > 0.0, "quality {}", plan.quality);
    // The world's 0.3 with the default margin of 2.
    assert_eq!(plan.mu, 0.15);
    assert_eq!((plan.num_steps, plan.current_step), (0, 0));
    for (f, contact) in plan.contacts[..3].iter().enumerate() {
        assert_eq!(contact.finger as usize, f);
        let [x, y, z] = contact.position_m;
        assert_eq!(z, 0.0);
        let r = (x / A_M).powi(2) + (y / B_M).powi(2);
        assert!(
            (r - 1.0).abs() < 1e-3,
            "contact {f} at ({x}, {y}) is off the ellipse: {r}"
        );
        let [nx, ny, nz] = contact.normal;
        assert_eq!(nz, 0.0);
        assert!((nx.hypot(ny) - 1.0).abs() < 1e-12);
        // The inward normal of the ellipse is minus its gradient.
        let (gx, gy) = (-x / (A_M * A_M), -y / (B_M * B_M));
        let cos = (nx * gx + ny * gy) / gx.hypot(gy);
        assert!(
            cos > 0.99,
            "contact {f}: normal ({nx}, {ny}) is not inward ({cos})"
        );
    }
    // Distinct samples, and exactly the library's synthesised grasp on the same contour.
    let idx = contacts_of(&plan);
    assert!(idx[0] != idx[1] && idx[1] != idx[2] && idx[0] != idx[2]);
    let reference = reference_planner(&c, node.settings());
    let grasp = reference.synthesize_grasp().expect("a grasp");
    assert_eq!(idx, grasp.contacts);
    assert!((plan.quality - grasp.quality).abs() < 1e-12);
    // The boundary and the grid I_k of the first contact travel for the recording's pictures.
    let n = reference.boundary().points_m().len();
    assert_eq!(plan.num_boundary as usize, n);
    assert_eq!(plan.start, idx.map(|i| i as u32));
    assert_eq!(plan.grid_contact as usize, idx[0]);
    for (got, want) in plan.boundary_m[..n]
        .iter()
        .zip(reference.boundary().points_m())
    {
        assert!((got[0] as f64 - want[0]).abs() < 1e-6 && (got[1] as f64 - want[1]).abs() < 1e-6);
    }
    let mut fc_cells = 0;
    for i in 0..n {
        for j in 0..n {
            let want = reference.grids().is_force_closure(i, j, idx[0]);
            assert_eq!(plan.grid_bit(i, j), want, "grid cell ({i}, {j})");
            fc_cells += usize::from(want);
        }
    }
    assert!(fc_cells > 0);
    assert_eq!(node.health().0, ProcessState::Running);
    // Planned once: later contours change nothing, the same plan is re-published.
    assert!(node.has_plan());
    assert!(node.on_contour(&ellipse_contour(8)).is_none());
    assert_eq!(node.message(), Some(plan));
}

/// A goal reachable from the synthesised grasp in at least two moves: the grasp turned by half
/// the boundary (the ellipse is centrally symmetric, so that is a force-closure grasp too).
fn goal_and_reference(settings: &PlannerSettings) -> ([usize; 3], [usize; 3], RegraspPlan) {
    let reference = reference_planner(&ellipse_contour(1), settings);
    let start = reference.synthesize_grasp().expect("grasp").contacts;
    let n = settings.boundary_points;
    let goal = start.map(|i| (i + n / 2) % n);
    let plan = reference
        .plan(start, goal, settings.costs())
        .expect("search");
    assert_eq!(plan.status, PlanStatus::Reached, "{start:?} -> {goal:?}");
    assert!(plan.moves.len() >= 2, "{:?}", plan.moves);
    (start, goal, plan)
}

#[test]
fn progress_advances_the_current_step_and_contacts() {
    let mut settings = PlannerSettings::default();
    let (start, goal, reference) = goal_and_reference(&settings);
    settings.goal = Some(goal);
    let mut node = PlannerNode::new(settings, &World::default()).expect("settings");
    // Progress before any plan is ignored.
    assert!(node.on_progress(3).is_none());
    let plan = node.on_contour(&ellipse_contour(1)).expect("plan");
    assert_valid(&plan);
    let total = reference.moves.len();
    assert_eq!(plan.num_steps as usize, total);
    assert_eq!(plan.current_step, 0);
    assert_eq!(contacts_of(&plan), start);
    assert_eq!(
        ipc_types::PlanStatus::from_wire(plan.status),
        Some(ipc_types::PlanStatus::Planned)
    );
    for (step, m) in plan.steps[..total].iter().zip(&reference.moves) {
        let Move {
            contacts,
            finger,
            kind,
            ..
        } = *m;
        assert_eq!(step.contacts, contacts.map(|i| i as u32));
        assert_eq!(step.finger as usize, finger);
        assert_eq!(step.kind, wire_kind(kind).to_wire());
    }
    assert!(node.on_progress(0).is_none(), "no step completed yet");
    let after_one = node.on_progress(1).expect("advanced");
    assert_valid(&after_one);
    assert_eq!(after_one.current_step, 1);
    assert_eq!(contacts_of(&after_one), reference.moves[0].contacts);
    assert_eq!(after_one.force_closure, 1);
    assert!(
        node.on_progress(1).is_none(),
        "a repeated count changes nothing"
    );
    assert!(
        node.on_progress(0).is_none(),
        "a count going back is ignored"
    );
    assert!(node.health().1.contains(&format!("step 1 of {total}")));
    let done = node.on_progress(total as u32 + 5).expect("to the end");
    assert_valid(&done);
    assert_eq!(done.current_step as usize, total);
    assert_eq!(contacts_of(&done), goal);
    assert_eq!(
        ipc_types::PlanStatus::from_wire(done.status),
        Some(ipc_types::PlanStatus::Done)
    );
    assert!(node.on_progress(total as u32 + 6).is_none());
    assert_eq!(node.message(), Some(done));
}

#[test]
fn a_goal_that_is_not_force_closure_is_unreachable() {
    let settings = PlannerSettings {
        goal: Some([0, 1, 2]),
        ..PlannerSettings::default()
    };
    let mut node = PlannerNode::new(settings, &World::default()).expect("settings");
    let plan = node.on_contour(&ellipse_contour(3)).expect("plan");
    assert_valid(&plan);
    assert_eq!(
        ipc_types::PlanStatus::from_wire(plan.status),
        Some(ipc_types::PlanStatus::Unreachable)
    );
    assert_eq!(plan.num_contacts, 3, "the initial grasp is still published");
    assert_eq!(plan.force_closure, 1);
    assert_eq!((plan.num_steps, plan.current_step), (0, 0));
    assert!(node.on_progress(1).is_none());
    let (state, text) = node.health();
    assert_eq!(state, ProcessState::Running);
    assert!(text.contains("unreachable"), "{text}");
}

#[test]
fn no_object_and_degenerate_contours_say_why_and_wait() {
    let mut node =
        PlannerNode::new(PlannerSettings::default(), &World::default()).expect("settings");
    let mut none = contour(1, &[], None);
    none.status = ContourStatus::NoObject.to_wire();
    assert!(node.on_contour(&none).is_none());
    let (state, text) = node.health();
    assert_eq!(state, ProcessState::Degraded);
    assert!(text.contains("no object"), "{text}");

    let cases: [(&str, Box<Contour>); 4] = [
        (
            "two points",
            contour(2, &[[10.0, 10.0], [20.0, 10.0]], None),
        ),
        (
            "collinear",
            contour(
                3,
                &[[0.0, 0.0], [10.0, 10.0], [20.0, 20.0], [30.0, 30.0]],
                None,
            ),
        ),
        ("empty", contour(4, &[], None)),
        (
            "singular homography",
            contour(
                5,
                &[[0.0, 0.0], [100.0, 0.0], [100.0, 100.0], [0.0, 100.0]],
                Some([[0.0; 3]; 3]),
            ),
        ),
    ];
    for (what, c) in &cases {
        assert!(node.on_contour(c).is_none(), "{what}");
        assert!(!node.has_plan(), "{what}");
        assert!(node.message().is_none(), "{what}");
        let (state, text) = node.health();
        assert_eq!(state, ProcessState::Degraded, "{what}");
        assert!(
            text.contains(&format!("contour {} unusable", c.header.seq)),
            "{what}: {text}"
        );
    }
    // Still waiting: the next good contour is planned on.
    assert!(node.on_contour(&ellipse_contour(9)).is_some());
    assert_eq!(node.health().0, ProcessState::Running);
}

#[test]
fn no_friction_means_no_force_closure() {
    let mut frictionless = World::default();
    frictionless.object.friction_coefficient = 0.0;
    let mut node = PlannerNode::new(PlannerSettings::default(), &frictionless).expect("settings");
    let plan = node
        .on_contour(&ellipse_contour(4))
        .expect("a plan saying so");
    assert_valid(&plan);
    assert_eq!(
        ipc_types::PlanStatus::from_wire(plan.status),
        Some(ipc_types::PlanStatus::NoForceClosure)
    );
    assert_eq!((plan.num_contacts, plan.force_closure), (0, 0));
    assert_eq!(plan.header.origin_stamp_ns, 1_000_004);
    let (state, text) = node.health();
    assert_eq!(state, ProcessState::Degraded);
    assert!(text.contains("no force-closure grasp"), "{text}");
}

#[test]
fn without_a_homography_pixels_are_scaled() {
    let settings = PlannerSettings {
        metres_per_pixel: 0.002,
        ..PlannerSettings::default()
    };
    let (cx, cy, a, b) = (300.0, 200.0, 100.0, 60.0);
    let px: Vec<_> = (0..500)
        .map(|k| {
            let t = 2.0 * PI * k as f64 / 500.0;
            [cx + a * t.cos(), cy + b * t.sin()]
        })
        .collect();
    let mut node = PlannerNode::new(settings, &World::default()).expect("settings");
    let plan = node.on_contour(&contour(1, &px, None)).expect("plan");
    assert_valid(&plan);
    assert_eq!(plan.force_closure, 1);
    for c in &plan.contacts[..3] {
        let [x, y, _] = c.position_m;
        let (u, v) = (x / 0.002, y / 0.002);
        let r = ((u - cx) / a).powi(2) + ((v - cy) / b).powi(2);
        assert!((r - 1.0).abs() < 1e-3, "({u}, {v}) px off the ellipse: {r}");
    }
}

#[test]
fn plain_points_give_the_same_plan_as_the_message() {
    let c = ellipse_contour(5);
    let px: Vec<[f64; 2]> = c
        .points()
        .iter()
        .map(|p| [f64::from(p[0]), f64::from(p[1])])
        .collect();
    let mut a = PlannerNode::new(PlannerSettings::default(), &World::default()).expect("settings");
    let mut b = a.clone();
    let from_message = a.on_contour(&c).expect("plan");
    let from_points = b
        .on_points(&px, Some(&c.image_from_plane), 5, c.header.origin_stamp_ns)
        .expect("usable")
        .expect("plan");
    assert_eq!(from_message, from_points);
    assert!(b
        .on_points(&[[0.0, 0.0]], None, 6, 0)
        .expect("ignored once planned")
        .is_none());
    let mut c2 = PlannerNode::new(PlannerSettings::default(), &World::default()).expect("settings");
    let err = c2
        .on_points(&[[0.0, 0.0]], None, 6, 0)
        .expect_err("one point");
    assert!(err.contains("boundary"), "{err}");
}

#[test]
fn a_sequence_over_the_message_capacity_is_truncated() {
    let m = Move {
        finger: 0,
        from: 0,
        to: 1,
        kind: MoveKind::Slide,
        contacts: [1, 5, 9],
    };
    let plan = RegraspPlan {
        status: PlanStatus::Reached,
        start: [0, 5, 9],
        goal: [1, 5, 9],
        moves: vec![m; MAX_REGRASP_STEPS + 6],
        cost: 70.0,
    };
    assert_eq!(truncated(plan.clone()).moves.len(), MAX_REGRASP_STEPS);
    let short = RegraspPlan {
        moves: vec![m; 3],
        ..plan
    };
    assert_eq!(truncated(short.clone()), short);
}

#[test]
fn settings_parse_with_defaults_and_reject_unknown_keys() {
    let empty: PlannerSettings = toml::from_str("").expect("all keys optional");
    assert_eq!(empty, PlannerSettings::default());
    let full: PlannerSettings = toml::from_str(
        "boundary_points = 50\ngoal = [17, 3, 21]\nslide_cost = 1.0\njump_cost = 2.0\nmetres_per_pixel = 0.0005\n",
    )
    .expect("every key");
    assert_eq!(full.goal, Some([17, 3, 21]));
    assert_eq!((full.boundary_points, full.jump_cost), (50, 2.0));
    full.validate().expect("valid");
    let unknown = toml::from_str::<PlannerSettings>("boundary_points = 40\nmu = 0.3\n");
    assert!(unknown.expect_err("unknown key").to_string().contains("mu"));
}

#[test]
fn invalid_settings_name_the_key() {
    let base = PlannerSettings::default();
    let cases = [
        (
            "boundary_points",
            PlannerSettings {
                boundary_points: 2,
                ..base.clone()
            },
        ),
        (
            "boundary_points",
            PlannerSettings {
                boundary_points: MAX_NODE_BOUNDARY_POINTS + 1,
                ..base.clone()
            },
        ),
        (
            "goal",
            PlannerSettings {
                goal: Some([0, 1, 40]),
                ..base.clone()
            },
        ),
        (
            "goal",
            PlannerSettings {
                goal: Some([3, 1, 3]),
                ..base.clone()
            },
        ),
        (
            "slide_cost",
            PlannerSettings {
                slide_cost: 0.0,
                ..base.clone()
            },
        ),
        (
            "jump_cost",
            PlannerSettings {
                jump_cost: f64::INFINITY,
                ..base.clone()
            },
        ),
        (
            "metres_per_pixel",
            PlannerSettings {
                metres_per_pixel: -1.0,
                ..base.clone()
            },
        ),
        (
            "friction_safety_factor",
            PlannerSettings {
                friction_safety_factor: 0.5,
                ..base.clone()
            },
        ),
        (
            "jump_friction_factor",
            PlannerSettings {
                jump_friction_factor: f64::NAN,
                ..base.clone()
            },
        ),
    ];
    for (key, settings) in cases {
        let err = settings.validate().expect_err(key);
        assert_eq!(err.key, key, "{err}");
        assert!(PlannerNode::new(settings, &World::default()).is_err());
    }
    base.validate().expect("the defaults are valid");
}
