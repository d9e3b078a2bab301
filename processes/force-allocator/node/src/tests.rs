//! The node without IPC: plans and plant states in, setpoints out.

use std::f64::consts::PI;

use ipc_types::{
    AllocationStatus, ForceSetpoint, GraspPlan, MsgHeader, PlanContact, PlanStatus, PlantState,
    ProcessState, RegraspStep, IDENTITY_TRANSFORM, MAX_REGRASP_STEPS,
};

use super::*;
use force_allocator::GraspMap;

const A_M: f64 = 0.05;
const B_M: f64 = 0.03;

/// Contact on the ellipse `x = a cos t, y = b sin t` with its inward normal.
fn on_ellipse(t: f64) -> PlanContact {
    let (x, y) = (A_M * t.cos(), B_M * t.sin());
    let (nx, ny) = (-t.cos() / A_M, -t.sin() / B_M);
    let l = (nx * nx + ny * ny).sqrt();
    PlanContact {
        boundary_index: 0,
        finger: 0,
        position_m: [x, y, 0.0],
        normal: [nx / l, ny / l, 0.0],
    }
}

fn plan(seq: u64, contacts: &[PlanContact], mu: f64) -> GraspPlan {
    let mut plan = GraspPlan {
        header: MsgHeader {
            seq,
            ..MsgHeader::default()
        },
        contour_seq: 1,
        status: PlanStatus::Planned.to_wire(),
        num_contacts: contacts.len() as u32,
        contacts: [PlanContact::default(); MAX_CONTACTS],
        force_closure: 1,
        num_steps: 0,
        current_step: 0,
        mu,
        quality: 0.1,
        steps: [RegraspStep::default(); MAX_REGRASP_STEPS],
        ..<GraspPlan as ipc_types::Message>::zeroed()
    };
    for (i, (slot, c)) in plan.contacts.iter_mut().zip(contacts).enumerate() {
        *slot = *c;
        slot.finger = i as u32;
    }
    plan
}

fn three_on_ellipse() -> Vec<PlanContact> {
    [PI / 2.0, 7.0 * PI / 6.0, 11.0 * PI / 6.0]
        .into_iter()
        .map(on_ellipse)
        .collect()
}

/// `world_from_object` turning the object by `about_z` about the world's `z` and then by
/// `about_x` about its `x`: `R = Rz Rx`.
fn state(stamp_ns: u64, about_z: f64, about_x: f64) -> PlantState {
    let (cz, sz) = (about_z.cos(), about_z.sin());
    let (cx, sx) = (about_x.cos(), about_x.sin());
    let rz = [[cz, -sz, 0.0], [sz, cz, 0.0], [0.0, 0.0, 1.0]];
    let rx = [[1.0, 0.0, 0.0], [0.0, cx, -sx], [0.0, sx, cx]];
    let mut t = IDENTITY_TRANSFORM;
    for i in 0..3 {
        for j in 0..3 {
            t[i][j] = (0..3).map(|k| rz[i][k] * rx[k][j]).sum();
        }
    }
    t[0][3] = 0.2;
    let mut s = PlantState {
        world_from_object: t,
        ..PlantState::default()
    };
    s.header.seq = 1;
    s.header.stamp_ns = stamp_ns;
    s.header.origin_stamp_ns = stamp_ns;
    s
}

/// The library contacts, built independently of the node (planar frames).
fn library_contacts(contacts: &[PlanContact]) -> Vec<Contact> {
    contacts
        .iter()
        .map(|c| {
            Contact::planar(
                [c.position_m[0], c.position_m[1]],
                [c.normal[0], c.normal[1]],
            )
            .expect("contact")
        })
        .collect()
}

/// `|G f + w_ext| / |w_ext|` of a setpoint.
fn residual(contacts: &[PlanContact], setpoint: &ForceSetpoint) -> f64 {
    let n = setpoint.num_contacts as usize;
    assert_eq!(n, contacts.len());
    let g = GraspMap::from_contacts(&library_contacts(contacts)).expect("grasp map");
    let w = g.wrench_of(&setpoint.forces_n[..n]).expect("wrench");
    let r: f64 = w
        .iter()
        .zip(&setpoint.wrench)
        .map(|(a, b)| (a + b) * (a + b))
        .sum::<f64>()
        .sqrt();
    let scale: f64 = setpoint.wrench.iter().map(|v| v * v).sum::<f64>().sqrt();
    r / scale
}

/// Checks the payload as a consumer would, with the header the publisher writes.
fn valid(setpoint: &ForceSetpoint) -> bool {
    let mut sent = *setpoint;
    sent.header.seq = 1;
    sent.header.stamp_ns = setpoint.header.origin_stamp_ns.max(1);
    sent.header.schema_version = ipc_types::SCHEMA_VERSION;
    sent.validate() == Ok(())
}

fn status(setpoint: &ForceSetpoint) -> AllocationStatus {
    AllocationStatus::from_wire(setpoint.status).expect("known status")
}

fn close(a: &[f64], b: &[f64], tol: f64) -> bool {
    a.iter().zip(b).all(|(x, y)| (x - y).abs() <= tol)
}

/// The node's defaults with the thesis's problem (no least normal force), whose answers the
/// tests compare with the library's.
fn thesis_settings() -> AllocatorSettings {
    AllocatorSettings {
        min_normal_force_n: 0.0,
        ..AllocatorSettings::default()
    }
}

#[test]
fn defaults_validate_and_bad_keys_are_named() {
    let defaults = AllocatorSettings::default();
    assert_eq!(defaults.validate(), Ok(()));
    assert_eq!(defaults.period(), Duration::from_millis(1));
    let parsed: AllocatorSettings = toml::from_str(
        "faces = 12\nmethod = \"dual_gradient\"\n\
         external_wrench = [0.0, 0.0, 0.0, 0.0, 0.0, 0.01]\nrate_hz = 500.0\n",
    )
    .expect("parse");
    assert_eq!(parsed.method, Method::DualGradient);
    assert_eq!(parsed.validate(), Ok(()));
    assert!(toml::from_str::<AllocatorSettings>("friction = 0.3\n").is_err());
    // The world's facts are not the allocator's keys.
    assert!(toml::from_str::<AllocatorSettings>("object_mass_kg = 0.1\n").is_err());
    assert!(toml::from_str::<AllocatorSettings>("method = \"simplex\"\n").is_err());
    let bad = [
        (
            "faces",
            AllocatorSettings {
                faces: 2,
                ..defaults.clone()
            },
        ),
        (
            "external_wrench",
            AllocatorSettings {
                external_wrench: [f64::INFINITY; 6],
                ..defaults.clone()
            },
        ),
        (
            "rate_hz",
            AllocatorSettings {
                rate_hz: 0.0,
                ..defaults.clone()
            },
        ),
        (
            "rate_hz",
            AllocatorSettings {
                rate_hz: 1e6,
                ..defaults.clone()
            },
        ),
    ];
    for (key, settings) in bad {
        let err = settings.validate().expect_err(key);
        assert_eq!(err.key, key);
        assert!(AllocatorNode::new(settings, &World::default()).is_err());
    }
    // A world the allocator cannot balance is refused too.
    let mut heavy = World::default();
    heavy.object.mass_kg = -1.0;
    assert_eq!(
        AllocatorNode::new(defaults, &heavy).expect_err("mass").key,
        "world.object.mass_kg"
    );
}

#[test]
fn no_plan_gives_no_contacts() {
    let mut node =
        AllocatorNode::new(AllocatorSettings::default(), &World::default()).expect("node");
    assert!(!node.has_contacts());
    let setpoint = node.setpoint();
    assert_eq!(status(&setpoint), AllocationStatus::NoContacts);
    assert_eq!(setpoint.num_contacts, 0);
    assert!(valid(&setpoint));
    let (health, text) = node.health();
    assert_eq!(health, ProcessState::Degraded);
    assert!(text.contains("waiting for a grasp plan"), "{text}");
    // A plan without contacts (no force closure) is no grasp either.
    let mut empty = plan(4, &[], 0.3);
    empty.status = PlanStatus::NoForceClosure.to_wire();
    assert!(node.on_plan(&empty));
    assert!(!node.has_contacts());
    let setpoint = node.setpoint();
    assert_eq!(status(&setpoint), AllocationStatus::NoContacts);
    assert_eq!(setpoint.plan_seq, 4);
    let (health, text) = node.health();
    assert_eq!(health, ProcessState::Degraded);
    assert!(text.contains("no contacts"), "{text}");
}

#[test]
fn three_contacts_balance_the_rotated_gravity() {
    let settings = thesis_settings();
    let mg = World::default().object.mass_kg * 9.81;
    let mut node = AllocatorNode::new(settings, &World::default()).expect("node");
    let contacts = three_on_ellipse();
    assert!(node.on_plan(&plan(7, &contacts, 0.5)));
    assert!(node.has_contacts());

    // Before any plant state the object frame is taken as the world frame.
    let upright = node.setpoint();
    assert_eq!(status(&upright), AllocationStatus::Optimal);
    assert!(close(
        &upright.wrench,
        &[0.0, -mg, 0.0, 0.0, 0.0, 0.0],
        1e-12
    ));
    assert_eq!(
        node.health().0,
        ProcessState::Degraded,
        "no plant state yet"
    );

    // Turned by 30° about z and 20° about x: gravity in the object frame is Rᵀ m g.
    let (az, ax) = (PI / 6.0, PI / 9.0);
    assert!(node.on_state(&state(123, az, ax)));
    let expected = [
        -mg * az.sin(),
        -mg * az.cos() * ax.cos(),
        mg * az.cos() * ax.sin(),
    ];
    assert!(close(&node.gravity_object_n(), &expected, 1e-12));
    let turned = node.setpoint();
    assert_eq!(status(&turned), AllocationStatus::Optimal);
    assert!(valid(&turned));
    assert_eq!(turned.plan_seq, 7);
    assert_eq!(turned.num_contacts, 3);
    assert_eq!(turned.header.origin_stamp_ns, 123);
    assert_eq!(node.origin_stamp_ns(), Some(123));
    assert!(close(&turned.wrench[..3], &expected, 1e-12));
    assert!(close(&turned.wrench[3..], &[0.0; 3], 0.0));
    assert!(residual(&contacts, &turned) < 1e-9);
    assert!(turned.forces_n[..3].iter().all(|f| f[0] > 0.0), "pushing");
    assert!(turned.forces_n[3] == [0.0; 3]);
    let norm: f64 = turned.forces_n[..3]
        .iter()
        .flatten()
        .map(|v| v * v)
        .sum::<f64>()
        .sqrt();
    assert!((norm - turned.norm_n).abs() < 1e-12);
    assert!(
        turned.norm_n >= mg / 3f64.sqrt() * (1.0 - 1e-12),
        "|sum f| = mg <= sqrt(3) |f|"
    );
    assert!(turned.solve_ns > 0);
    let (health, text) = node.health();
    assert_eq!(health, ProcessState::Running, "{text}");
    assert!(text.contains("optimal"), "{text}");

    // The same as a cold solve of the library (warm start changes nothing in the answer).
    let cold = Allocator::new(Method::ActiveSet)
        .solve(&library_contacts(&contacts), 0.5, 8, turned.wrench)
        .expect("solve");
    assert!((cold.norm_n - turned.norm_n).abs() <= 1e-9 * cold.norm_n);

    // A configured wrench is added in the object frame.
    let with_torque = AllocatorSettings {
        external_wrench: [0.0, 0.0, 0.0, 0.0, 0.0, 0.001],
        ..AllocatorSettings::default()
    };
    let mut node = AllocatorNode::new(with_torque, &World::default()).expect("node");
    node.on_plan(&plan(1, &contacts, 0.8));
    node.on_state(&state(5, az, 0.0));
    let setpoint = node.setpoint();
    assert_eq!(status(&setpoint), AllocationStatus::Optimal);
    assert!((setpoint.wrench[5] - 0.001).abs() < 1e-15);
    assert!(residual(&contacts, &setpoint) < 1e-9);
}

#[test]
fn a_turning_object_is_followed_with_warm_starts() {
    let mut node =
        AllocatorNode::new(AllocatorSettings::default(), &World::default()).expect("node");
    let contacts = three_on_ellipse();
    node.on_plan(&plan(1, &contacts, 0.5));
    let mut iterations = Vec::new();
    for k in 0..100 {
        let theta = 2.0 * PI * f64::from(k) / 100.0;
        assert!(node.on_state(&state(k as u64 + 1, theta, 0.0)));
        let setpoint = node.setpoint();
        assert_eq!(status(&setpoint), AllocationStatus::Optimal, "k = {k}");
        assert!(residual(&contacts, &setpoint) < 1e-9, "k = {k}");
        iterations.push(setpoint.iterations);
    }
    // Warm-started: most solves start from the right active set.
    let warm_zero = iterations[1..].iter().filter(|&&i| i == 0).count();
    assert!(warm_zero > 50, "iterations {iterations:?}");
}

/// The node's warm path (the grasp prepared once, the previous active set first) gives the
/// cold solve's forces, to 1e-9, all the way round and through a change of contacts.
#[test]
fn warm_path_forces_are_the_cold_solves() {
    let mut node = AllocatorNode::new(thesis_settings(), &World::default()).expect("node");
    let mut contacts = three_on_ellipse();
    node.on_plan(&plan(1, &contacts, 0.5));
    for k in 0..200 {
        if k == 120 {
            contacts[0] = on_ellipse(PI / 2.0 + 0.3);
            assert!(node.on_plan(&plan(2, &contacts, 0.5)));
        }
        let theta = 2.0 * PI * f64::from(k) / 100.0;
        assert!(node.on_state(&state(k as u64 + 1, theta, 0.0)));
        let setpoint = node.setpoint();
        let cold = Allocator::new(Method::ActiveSet)
            .solve(
                &library_contacts(&contacts),
                0.5,
                node.settings().faces,
                node.wrench_ext(),
            )
            .expect("cold solve");
        assert_eq!(status(&setpoint), AllocationStatus::Optimal, "k = {k}");
        assert_eq!(cold.status, Status::Optimal);
        if k == 0 || k == 120 {
            // A new grasp starts cold (the warm start was reset): the cold solve's steps.
            assert_eq!(setpoint.iterations as usize, cold.iterations, "k = {k}");
        }
        assert!(
            (setpoint.norm_n - cold.norm_n).abs() <= 1e-9 * cold.norm_n,
            "k = {k}"
        );
        for (a, b) in setpoint
            .forces_n
            .iter()
            .flatten()
            .zip(cold.forces_n.iter().flatten())
        {
            assert!((a - b).abs() <= 1e-9 * cold.norm_n, "k = {k}: {a} vs {b}");
        }
    }
}

#[test]
fn contacts_change_and_are_re_solved() {
    let mut node =
        AllocatorNode::new(AllocatorSettings::default(), &World::default()).expect("node");
    let contacts = three_on_ellipse();
    node.on_state(&state(9, 0.3, 0.0));
    assert!(node.on_plan(&plan(1, &contacts, 0.5)));
    let first = node.setpoint();
    assert_eq!(status(&first), AllocationStatus::Optimal);
    // The same plan again (a re-publication) is no change, but the seq follows.
    assert!(!node.on_plan(&plan(2, &contacts, 0.5)));
    assert_eq!(node.setpoint().plan_seq, 2);
    // A slide: one contact moves.
    let mut moved = contacts.clone();
    moved[0] = on_ellipse(PI / 2.0 + 0.3);
    assert!(node.on_plan(&plan(3, &moved, 0.5)));
    let second = node.setpoint();
    assert_eq!(status(&second), AllocationStatus::Optimal);
    assert_eq!(second.plan_seq, 3);
    assert!(residual(&moved, &second) < 1e-9);
    assert_ne!(first.forces_n, second.forces_n);
    // A change of mu alone is a change.
    assert!(node.on_plan(&plan(4, &moved, 0.6)));
    // A four-contact grasp.
    let mut four = moved.clone();
    four.push(on_ellipse(PI));
    assert!(node.on_plan(&plan(5, &four, 0.5)));
    let third = node.setpoint();
    assert_eq!(status(&third), AllocationStatus::Optimal);
    assert_eq!(third.num_contacts, 4);
    assert!(residual(&four, &third) < 1e-9);
}

#[test]
fn two_contact_plan_is_solved() {
    let mut node =
        AllocatorNode::new(AllocatorSettings::default(), &World::default()).expect("node");
    // The two ends of the major axis: the grasp map has rank 5 (the turn about the axis through
    // both contacts is free), and gravity in the plane is inside its range.
    let contacts = vec![on_ellipse(0.0), on_ellipse(PI)];
    assert!(node.on_plan(&plan(1, &contacts, 0.5)));
    assert!(node.on_state(&state(1, 0.4, 0.0)));
    let setpoint = node.setpoint();
    assert_eq!(status(&setpoint), AllocationStatus::Optimal);
    assert_eq!(setpoint.num_contacts, 2);
    assert!(residual(&contacts, &setpoint) < 1e-9);
    // From three contacts to two and back: the allocator is reset and still answers.
    let three = three_on_ellipse();
    assert!(node.on_plan(&plan(2, &three, 0.5)));
    assert_eq!(status(&node.setpoint()), AllocationStatus::Optimal);
    assert!(node.on_plan(&plan(3, &contacts, 0.5)));
    let again = node.setpoint();
    assert_eq!(status(&again), AllocationStatus::Optimal);
    assert!((again.norm_n - setpoint.norm_n).abs() <= 1e-9 * setpoint.norm_n);
    // Turned out of the plane, the weight along the object's z is still held (by friction).
    assert!(node.on_state(&state(2, 0.0, PI / 2.0)));
    let held = node.setpoint();
    assert_eq!(status(&held), AllocationStatus::Optimal);
    assert!(residual(&contacts, &held) < 1e-9);
    // A torque about the axis through both contacts is outside the range of the grasp map.
    let mut node = AllocatorNode::new(
        AllocatorSettings {
            external_wrench: [0.0, 0.0, 0.0, 1e-3, 0.0, 0.0],
            ..AllocatorSettings::default()
        },
        &World::default(),
    )
    .expect("node");
    assert!(node.on_plan(&plan(1, &contacts, 0.5)));
    assert!(node.on_state(&state(1, 0.4, 0.0)));
    let out = node.setpoint();
    assert_eq!(status(&out), AllocationStatus::RankDeficient);
    assert_eq!(out.forces_n, [[0.0; 3]; MAX_CONTACTS]);
    let (health, text) = node.health();
    assert_eq!(health, ProcessState::Degraded);
    assert!(text.contains("rank deficient"), "{text}");
}

/// Three fingers under a flat bottom, pushing up: no squeeze is possible.
fn under_a_flat_bottom() -> Vec<PlanContact> {
    [-0.02, 0.0, 0.02]
        .into_iter()
        .map(|x| PlanContact {
            boundary_index: 0,
            finger: 0,
            position_m: [x, -0.03, 0.0],
            normal: [0.0, 1.0, 0.0],
        })
        .collect()
}

/// The default least normal force: met on a force-closure grasp as gravity turns, every
/// loaded contact at it or more and the wrench balanced; where no forces of at least it
/// balance the wrench (fingers under the object cannot squeeze), the thesis's forces,
/// reported.
#[test]
fn the_least_normal_force_is_met_where_the_grasp_can_squeeze() {
    let mut node =
        AllocatorNode::new(AllocatorSettings::default(), &World::default()).expect("node");
    let least = node.settings().min_normal_force_n;
    assert_eq!(least, 0.5);
    let contacts = three_on_ellipse();
    assert!(node.on_plan(&plan(1, &contacts, 0.5)));
    let mut raised = 0;
    for k in 0..100 {
        let theta = 2.0 * PI * f64::from(k) / 100.0;
        assert!(node.on_state(&state(k as u64 + 1, theta, 0.0)));
        let out = node.setpoint();
        assert_eq!(status(&out), AllocationStatus::Optimal, "k = {k}");
        assert!(residual(&contacts, &out) < 1e-9, "k = {k}");
        assert!(
            out.forces_n[..3].iter().all(|f| f[0] >= least - 1e-9),
            "k = {k}: {:?}",
            out.forces_n
        );
        let thesis = Allocator::new(Method::ActiveSet)
            .solve(&library_contacts(&contacts), 0.5, 8, node.wrench_ext())
            .expect("solve");
        raised += usize::from(thesis.forces_n.iter().any(|f| f[0] < least));
    }
    assert!(
        raised > 10,
        "the least force changed {raised} of 100 allocations"
    );
    assert_eq!(node.health().0, ProcessState::Running);

    let mut cradled =
        AllocatorNode::new(AllocatorSettings::default(), &World::default()).expect("node");
    let under = under_a_flat_bottom();
    assert!(cradled.on_plan(&plan(1, &under, 0.3)));
    assert!(cradled.on_state(&state(1, 0.0, 0.0)));
    let out = cradled.setpoint();
    assert_eq!(status(&out), AllocationStatus::Optimal);
    assert!(residual(&under, &out) < 1e-9);
    let thesis = Allocator::new(Method::ActiveSet)
        .solve(&library_contacts(&under), 0.3, 8, cradled.wrench_ext())
        .expect("solve");
    assert!((thesis.norm_n - out.norm_n).abs() <= 1e-9 * thesis.norm_n);
    let (health, text) = cradled.health();
    assert_eq!(health, ProcessState::Degraded, "{text}");
    assert!(text.contains("below the least force 0.5 N"), "{text}");
}

#[test]
fn infeasible_case_is_reported() {
    let mut node = AllocatorNode::new(thesis_settings(), &World::default()).expect("node");
    // The object upside down (gravity along +y in its frame): the fingers would have to pull.
    let contacts = under_a_flat_bottom();
    assert!(node.on_plan(&plan(1, &contacts, 0.3)));
    assert!(node.on_state(&state(1, 0.0, 0.0)));
    let upright = node.setpoint();
    assert_eq!(status(&upright), AllocationStatus::Optimal);
    assert!(residual(&contacts, &upright) < 1e-9);
    assert_eq!(node.health().0, ProcessState::Running);
    assert!(node.on_state(&state(2, PI, 0.0)));
    let upside_down = node.setpoint();
    assert_eq!(status(&upside_down), AllocationStatus::Infeasible);
    assert_eq!(upside_down.forces_n, [[0.0; 3]; MAX_CONTACTS]);
    assert_eq!(upside_down.norm_n, 0.0);
    assert!(valid(&upside_down));
    let (health, text) = node.health();
    assert_eq!(health, ProcessState::Degraded);
    assert!(text.contains("infeasible"), "{text}");
}

#[test]
fn dual_gradient_gives_the_same_forces() {
    let settings = AllocatorSettings {
        method: Method::DualGradient,
        faces: 12,
        ..AllocatorSettings::default()
    };
    let mut slow = AllocatorNode::new(settings.clone(), &World::default()).expect("node");
    let mut fast = AllocatorNode::new(
        AllocatorSettings {
            method: Method::ActiveSet,
            ..settings
        },
        &World::default(),
    )
    .expect("node");
    let contacts = three_on_ellipse();
    for node in [&mut slow, &mut fast] {
        node.on_plan(&plan(1, &contacts, 0.5));
        node.on_state(&state(1, 1.0, 0.0));
    }
    let (a, b) = (slow.setpoint(), fast.setpoint());
    assert_eq!(status(&a), AllocationStatus::Optimal);
    assert_eq!(status(&b), AllocationStatus::Optimal);
    assert!((a.norm_n - b.norm_n).abs() <= 1e-8 * b.norm_n);
}

#[test]
fn unusable_plans_and_poses_are_rejected() {
    let mut node =
        AllocatorNode::new(AllocatorSettings::default(), &World::default()).expect("node");
    let mut contacts = three_on_ellipse();
    contacts[1].normal = [0.0; 3];
    assert!(node.on_plan(&plan(1, &contacts, 0.5)));
    assert!(!node.has_contacts());
    assert_eq!(status(&node.setpoint()), AllocationStatus::NoContacts);
    assert!(node.health().1.contains("zero normal"));
    // mu = 0 (a frictionless world) is no grasp.
    assert!(node.on_plan(&plan(2, &three_on_ellipse(), 0.0)));
    assert!(!node.has_contacts());
    assert!(node.on_plan(&plan(3, &three_on_ellipse(), 0.5)));
    assert!(node.has_contacts());
    // A pose whose rotation is not one is ignored; the previous one stays.
    assert!(node.on_state(&state(1, 0.5, 0.0)));
    let before = node.gravity_object_n();
    let mut skewed = state(2, 0.0, 0.0);
    skewed.world_from_object[0][0] = 2.0;
    assert!(!node.on_state(&skewed));
    let mut zero = state(3, 0.0, 0.0);
    zero.world_from_object = [[0.0; 4]; 4];
    assert!(!node.on_state(&zero));
    let mut mirrored = state(4, 0.0, 0.0);
    mirrored.world_from_object[2][2] = -1.0;
    assert!(!node.on_state(&mirrored));
    assert_eq!(node.gravity_object_n(), before);
    assert_eq!(node.origin_stamp_ns(), Some(1));
}

#[test]
fn plan_contacts_get_the_planar_frame() {
    for c in three_on_ellipse() {
        let ours = contact_from_plan(&c).expect("contact");
        let planar = Contact::planar(
            [c.position_m[0], c.position_m[1]],
            [c.normal[0], c.normal[1]],
        )
        .expect("planar");
        for (a, b) in [
            (ours.normal, planar.normal),
            (ours.tangent1, planar.tangent1),
            (ours.tangent2, planar.tangent2),
        ] {
            assert!(close(&a, &b, 1e-15), "{a:?} vs {b:?}");
        }
    }
    // A normal along z still gets an orthonormal frame.
    let up = PlanContact {
        normal: [0.0, 0.0, -2.0],
        ..PlanContact::default()
    };
    assert!(contact_from_plan(&up).is_some());
}

/// A command in which finger i bears load when `loads[i]`.
fn command(loads: &[bool]) -> ControlCommand {
    let mut c = ControlCommand {
        num_fingers: loads.len() as u32,
        ..ControlCommand::default()
    };
    for (f, &load) in c.fingers.iter_mut().zip(loads) {
        f.bears_load = u32::from(load);
    }
    c
}

/// Contact 1 on top, contacts 0 and 2 below it: turned by 60° the two below can hold the
/// weight alone, but the top one helps (the minimum-norm forces use it).
fn cradle() -> Vec<PlanContact> {
    [7.0 * PI / 6.0, PI / 2.0, 11.0 * PI / 6.0]
        .into_iter()
        .map(on_ellipse)
        .collect()
}

#[test]
fn an_unloaded_finger_gets_no_force_and_the_others_balance_the_wrench() {
    let mut node = AllocatorNode::new(thesis_settings(), &World::default()).expect("node");
    let contacts = cradle();
    assert!(node.on_plan(&plan(1, &contacts, 0.5)));
    assert!(node.on_state(&state(3, PI / 3.0, 0.0)));
    // Until a command says otherwise every contact bears load: the old behaviour.
    assert_eq!(node.loaded_contacts(), [0, 1, 2]);
    let all = node.setpoint();
    assert_eq!(status(&all), AllocationStatus::Optimal);
    assert!(residual(&contacts, &all) < 1e-9);
    assert!(
        all.forces_n[1][0] > 1e-3,
        "the top finger pushes: {:?}",
        all.forces_n
    );
    // The same mask again is no change.
    assert!(!node.on_command(&command(&[true, true, true])));
    // Finger 1 unloads: re-solve at once, over contacts 0 and 2 alone.
    assert!(node.on_command(&command(&[true, false, true])));
    assert_eq!(node.loaded_contacts(), [0, 2]);
    let two = node.setpoint();
    assert_eq!(status(&two), AllocationStatus::Optimal);
    assert!(valid(&two));
    assert_eq!(two.num_contacts, 3, "slots kept: index = finger");
    assert_eq!(two.forces_n[1], [0.0; 3]);
    let active = [contacts[0], contacts[2]];
    let g = GraspMap::from_contacts(&library_contacts(&active)).expect("grasp map");
    let w = g
        .wrench_of(&[two.forces_n[0], two.forces_n[2]])
        .expect("wrench");
    let scale: f64 = two.wrench.iter().map(|v| v * v).sum::<f64>().sqrt();
    assert!(
        w.iter()
            .zip(&two.wrench)
            .all(|(a, b)| (a + b).abs() <= 1e-9 * scale),
        "G_active f = {w:?}, w_ext = {:?}",
        two.wrench
    );
    // The full set's forces without contact 1 would not balance it: the mask matters.
    let w_all = g
        .wrench_of(&[all.forces_n[0], all.forces_n[2]])
        .expect("wrench");
    assert!(w_all
        .iter()
        .zip(&all.wrench)
        .any(|(a, b)| (a + b).abs() > 1e-3 * scale));
    let text = node.health().1;
    assert!(text.contains("unloaded: contacts 1"), "{text}");
    // Loaded again: the three-contact answer again (the warm start was reset).
    assert!(node.on_command(&command(&[true, true, true])));
    let back = node.setpoint();
    assert_eq!(status(&back), AllocationStatus::Optimal);
    assert!((back.norm_n - all.norm_n).abs() <= 1e-9 * all.norm_n);
    // No finger bearing load: zero forces, no contacts to allocate for.
    assert!(node.on_command(&command(&[false, false, false])));
    let none = node.setpoint();
    assert_eq!(status(&none), AllocationStatus::NoContacts);
    assert_eq!(none.forces_n, [[0.0; 3]; MAX_CONTACTS]);
    assert!(valid(&none));
    assert_eq!(node.health().0, ProcessState::Degraded);
}
