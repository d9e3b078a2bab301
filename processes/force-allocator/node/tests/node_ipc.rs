//! The real `force-allocator` binary over IPC: NoContacts before a plan, a plan and plant
//! states in, balanced setpoints out that follow the object's turn, a clean exit on SIGTERM and
//! nothing left in shared memory.

use std::f64::consts::PI;

use dexpipe_tests::NodeRun;

use dexpipe_runtime::{Publisher, Transport};
use force_allocator::{Contact, GraspMap};
use ipc_types::{
    AllocationStatus, ForceSetpoint, GraspPlan, ObjectStatus, PlanContact, PlanStatus, PlantState,
    PlantStatus, ProcessState, IDENTITY_TRANSFORM,
};

const A_M: f64 = 0.05;
const B_M: f64 = 0.03;
const MU: f64 = 0.5;
const MASS_KG: f64 = 0.2;

fn on_ellipse(t: f64) -> PlanContact {
    let (nx, ny) = (-t.cos() / A_M, -t.sin() / B_M);
    let l = (nx * nx + ny * ny).sqrt();
    PlanContact {
        boundary_index: 0,
        finger: 0,
        position_m: [A_M * t.cos(), B_M * t.sin(), 0.0],
        normal: [nx / l, ny / l, 0.0],
    }
}

fn contacts() -> Vec<PlanContact> {
    [PI / 2.0, 7.0 * PI / 6.0, 11.0 * PI / 6.0]
        .into_iter()
        .map(on_ellipse)
        .collect()
}

/// Publishes one plant state with the object turned by `theta` about the world's `z`.
fn publish_state(states: &mut Publisher<PlantState>, theta: f64) {
    let (c, s) = (theta.cos(), theta.sin());
    let mut pose = IDENTITY_TRANSFORM;
    pose[0][0] = c;
    pose[0][1] = -s;
    pose[1][0] = s;
    pose[1][1] = c;
    states
        .publish(None, |m| {
            m.object_status = ObjectStatus::Held.to_wire();
            m.status = PlantStatus::Ok.to_wire();
            m.world_from_camera = IDENTITY_TRANSFORM;
            m.world_from_object = pose;
        })
        .expect("publish a plant state");
}

/// Gravity in the object frame for a turn `theta` about `z`: `Rᵀ m g`, `g = [0, -9.81, 0]`.
fn gravity(theta: f64) -> [f64; 3] {
    let mg = MASS_KG * 9.81;
    [-mg * theta.sin(), -mg * theta.cos(), 0.0]
}

/// `|G f + w| / |w|` of a setpoint.
fn residual(setpoint: &ForceSetpoint) -> f64 {
    let library: Vec<Contact> = contacts()
        .iter()
        .map(|c| {
            Contact::planar(
                [c.position_m[0], c.position_m[1]],
                [c.normal[0], c.normal[1]],
            )
            .expect("contact")
        })
        .collect();
    let g = GraspMap::from_contacts(&library).expect("grasp map");
    let n = setpoint.num_contacts as usize;
    let w = g
        .wrench_of(&setpoint.forces_n[..n])
        .expect("three contacts");
    let r: f64 = w
        .iter()
        .zip(&setpoint.wrench)
        .map(|(a, b)| (a + b) * (a + b))
        .sum();
    let scale: f64 = setpoint.wrench.iter().map(|v| v * v).sum();
    (r / scale).sqrt()
}

fn matches_gravity(setpoint: &ForceSetpoint, theta: f64) -> bool {
    let g = gravity(theta);
    setpoint.wrench[..3]
        .iter()
        .zip(&g)
        .all(|(a, b)| (a - b).abs() < 1e-12)
        && setpoint.wrench[3..] == [0.0; 3]
}

#[test]
fn allocator_process_balances_the_turning_weight_and_exits_cleanly() {
    let prefix = format!("dxfa_{}_", std::process::id());
    let settings = format!(
        "faces = 8\nmethod = \"active_set\"\n\
         external_wrench = [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]\nrate_hz = 1000.0\n\
         [world]\ngravity_m_per_s2 = [0.0, -9.81, 0.0]\n[world.object]\nmass_kg = {MASS_KG:?}\n"
    );
    let mut run = NodeRun::start(
        env!("CARGO_BIN_EXE_force-allocator"),
        "force-allocator",
        &prefix,
        &settings,
    );

    {
        let transport = Transport::open("node-ipc-test", &prefix).expect("transport");
        let health = transport
            .health_subscriber("force-allocator")
            .expect("health subscriber");
        let setpoints = transport
            .subscriber::<ForceSetpoint>()
            .expect("setpoint subscriber");
        let mut plans = transport.publisher::<GraspPlan>().expect("plan publisher");
        let mut states = transport
            .publisher::<PlantState>()
            .expect("state publisher");

        let first = run.wait_for("the first heartbeat", || health.receive().map(|m| *m));
        assert_eq!(first.process_name(), "force-allocator");
        assert_eq!(first.pid, run.pid());
        assert_eq!(first.state, ProcessState::Degraded.to_wire());

        // Before any plan: NoContacts, at a low rate.
        let idle = run.wait_for("a NoContacts setpoint", || setpoints.receive().map(|m| *m));
        assert_eq!(idle.status, AllocationStatus::NoContacts.to_wire());
        assert_eq!(idle.num_contacts, 0);

        let theta = 0.3;
        publish_state(&mut states, theta);
        let plan_seq = plans
            .publish(None, |p| {
                p.contour_seq = 1;
                p.status = PlanStatus::Planned.to_wire();
                let cs = contacts();
                p.num_contacts = cs.len() as u32;
                p.contacts[..cs.len()].copy_from_slice(&cs);
                p.force_closure = 1;
                p.mu = MU;
                p.quality = 0.1;
            })
            .expect("publish the plan");

        let balanced = run.wait_for("an optimal setpoint for the plan", || {
            publish_state(&mut states, theta);
            std::iter::from_fn(|| setpoints.receive().map(|m| *m)).find(|s| {
                s.status == AllocationStatus::Optimal.to_wire() && matches_gravity(s, theta)
            })
        });
        assert_eq!(balanced.validate(), Ok(()));
        assert_eq!(balanced.plan_seq, plan_seq);
        assert_eq!(balanced.num_contacts, 3);
        assert!(residual(&balanced) < 1e-9, "{balanced:?}");
        // |sum of the forces| = mg <= sqrt(3) |f|.
        assert!(balanced.norm_n >= MASS_KG * 9.81 / 3f64.sqrt() * (1.0 - 1e-12));
        assert!(balanced.solve_ns > 0);
        assert!(balanced.header.origin_stamp_ns <= balanced.header.stamp_ns);
        assert!(balanced.header.origin_stamp_ns > idle.header.stamp_ns);

        // The object turns: the setpoint follows.
        let turned = 2.0;
        let followed = run.wait_for("a setpoint for the turned object", || {
            publish_state(&mut states, turned);
            std::iter::from_fn(|| setpoints.receive().map(|m| *m)).find(|s| {
                s.status == AllocationStatus::Optimal.to_wire() && matches_gravity(s, turned)
            })
        });
        assert!(residual(&followed) < 1e-9, "{followed:?}");
        assert_ne!(followed.forces_n, balanced.forces_n);

        // Setpoints come at the control rate, not only on change: several more with no new
        // input (bounded wait, no assertion on speed).
        let before = followed.header.seq;
        run.wait_for("setpoints at the control rate", || {
            std::iter::from_fn(|| setpoints.receive().map(|m| *m))
                .find(|s| s.header.seq > before + 20)
        });

        let running = run.wait_for("a running heartbeat", || {
            std::iter::from_fn(|| health.receive().map(|m| *m))
                .find(|m| m.state == ProcessState::Running.to_wire())
        });
        assert!(running.status().contains("optimal"), "{}", running.status());
        assert!(running.msgs_in >= 2, "{running:?}");
        assert!(running.msgs_out >= 3, "{running:?}");
        assert_eq!(running.invalid_in, 0);
        assert!(running.last_cycle_ns > 0);
    }

    run.stop_cleanly();
}
