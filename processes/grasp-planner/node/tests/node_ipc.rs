//! The real `grasp-planner` binary over IPC: a contour in, a plan out, progress followed, a
//! clean exit on SIGTERM and nothing left in shared memory.

use std::f64::consts::PI;

use dexpipe_tests::NodeRun;

use dexpipe_runtime::{monotonic_now_ns, Transport};
use dexpipe_world::geometry::Homography;
use grasp_planner::{
    canonical_contour, plane_from_image, Boundary, MoveCosts, PlanStatus, RegraspPlanner,
};
use ipc_types::{
    CommandStatus, Contour, ContourStatus, ControlCommand, GraspPlan, ProcessState, TaskPhase,
    MAX_CONTOUR_POINTS,
};

const A_M: f64 = 0.05;
const B_M: f64 = 0.03;
const N: usize = 40;
/// Not the default world's 0.3: the plan's `mu` must come from the `[world]` in the settings.
const MU: f64 = 0.4;
/// The planner's default `friction_safety_factor`.
const MARGIN: f64 = 2.0;

fn homography() -> [[f64; 3]; 3] {
    let (s, a) = (4000.0, -0.4_f64);
    [
        [s * a.cos(), -s * a.sin(), 300.0],
        [s * a.sin(), s * a.cos(), 250.0],
        [0.4, 0.2, 1.0],
    ]
}

fn ellipse_pixels(h: &[[f64; 3]; 3]) -> Vec<[f32; 2]> {
    (0..720)
        .map(|k| {
            let t = 2.0 * PI * k as f64 / 720.0;
            let v = [A_M * t.cos(), B_M * t.sin(), 1.0];
            let x: [f64; 3] =
                std::array::from_fn(|r| h[r][0] * v[0] + h[r][1] * v[1] + h[r][2] * v[2]);
            [(x[0] / x[2]) as f32, (x[1] / x[2]) as f32]
        })
        .collect()
}

/// The library's plan on the same contour: the synthesised grasp and a goal two or more moves
/// away (the grasp turned by half the boundary, force closure on the centrally symmetric
/// ellipse).
fn reference(pixels: &[[f32; 2]], h: &[[f64; 3]; 3]) -> ([usize; 3], [usize; 3], Vec<[usize; 3]>) {
    let px: Vec<[f64; 2]> = pixels
        .iter()
        .map(|p| [f64::from(p[0]), f64::from(p[1])])
        .collect();
    let plane = plane_from_image(&Homography::from(*h), &px).expect("map");
    // As the node samples it: from the object frame's +x axis, counter-clockwise.
    let boundary = Boundary::from_contour(&canonical_contour(&plane), N, None).expect("boundary");
    let planner = RegraspPlanner::new(boundary, MU / MARGIN).expect("planner");
    let start = planner.synthesize_grasp().expect("grasp").contacts;
    let goal = start.map(|i| (i + N / 2) % N);
    let plan = planner
        .plan(start, goal, MoveCosts::default())
        .expect("search");
    assert_eq!(plan.status, PlanStatus::Reached);
    assert!(plan.moves.len() >= 2);
    (start, goal, plan.moves.iter().map(|m| m.contacts).collect())
}

fn contacts_of(plan: &GraspPlan) -> [usize; 3] {
    std::array::from_fn(|f| plan.contacts[f].boundary_index as usize)
}

#[test]
fn planner_process_plans_follows_progress_and_exits_cleanly() {
    let prefix = format!("dxgp_{}_", std::process::id());
    let h = homography();
    let pixels = ellipse_pixels(&h);
    let (start, goal, configs) = reference(&pixels, &h);

    let settings = format!(
        "boundary_points = {N}\ngoal = [{}, {}, {}]\nslide_cost = 1.0\n\
         jump_cost = 1.0\nmetres_per_pixel = 0.001\n[world.object]\nfriction_coefficient = {MU:?}\n",
        goal[0], goal[1], goal[2]
    );
    let mut run = NodeRun::start(
        env!("CARGO_BIN_EXE_grasp-planner"),
        "grasp-planner",
        &prefix,
        &settings,
    );

    {
        let transport = Transport::open("node-ipc-test", &prefix).expect("transport");
        let health = transport
            .health_subscriber("grasp-planner")
            .expect("health subscriber");
        let plans = transport
            .subscriber::<GraspPlan>()
            .expect("plan subscriber");
        let mut contours = transport.publisher::<Contour>().expect("contour publisher");
        let mut commands = transport
            .publisher::<ControlCommand>()
            .expect("command publisher");

        // Ready: its first heartbeat, sent after it subscribed.
        let first = run.wait_for("the first heartbeat", || health.receive().map(|m| *m));
        assert_eq!(first.process_name(), "grasp-planner");
        assert_eq!(first.pid, run.pid());
        assert!(plans.receive().is_none(), "no plan before a contour");

        let origin = monotonic_now_ns();
        contours
            .publish(Some(origin), |c| {
                c.source_frame_seq = 11;
                c.status = ContourStatus::Found.to_wire();
                c.image_width_px = 640;
                c.image_height_px = 480;
                c.has_image_from_plane = 1;
                c.image_from_plane = h;
                c.len = pixels.len() as u32;
                assert!(pixels.len() <= MAX_CONTOUR_POINTS);
                c.points_px[..pixels.len()].copy_from_slice(&pixels);
            })
            .expect("publish the contour");

        let plan = run.wait_for("a grasp plan", || plans.receive().map(|p| *p));
        assert_eq!(plan.validate(), Ok(()));
        assert_eq!(
            ipc_types::PlanStatus::from_wire(plan.status),
            Some(ipc_types::PlanStatus::Planned)
        );
        assert_eq!(plan.header.origin_stamp_ns, origin);
        assert_eq!(plan.contour_seq, 1);
        assert_eq!((plan.num_contacts, plan.force_closure), (3, 1));
        // Planned with the default margin on friction.
        assert_eq!(plan.mu, MU / MARGIN);
        assert!(plan.quality > 0.0);
        assert_eq!(contacts_of(&plan), start);
        assert_eq!(plan.num_steps as usize, configs.len());
        assert_eq!(plan.current_step, 0);
        for (step, config) in plan.steps.iter().zip(&configs) {
            assert_eq!(step.contacts, config.map(|i| i as u32));
        }
        for c in &plan.contacts[..3] {
            let [x, y, z] = c.position_m;
            let r = (x / A_M).powi(2) + (y / B_M).powi(2);
            assert!(
                (r - 1.0).abs() < 1e-3 && z == 0.0,
                "({x}, {y}, {z}) off the ellipse"
            );
        }

        commands
            .publish(None, |c| {
                c.phase = TaskPhase::Regrasp.to_wire();
                c.status = CommandStatus::Ok.to_wire();
                c.completed_steps = 1;
            })
            .expect("publish the command");
        let advanced = run.wait_for("current_step 1", || {
            std::iter::from_fn(|| plans.receive().map(|p| *p)).find(|p| p.current_step == 1)
        });
        assert_eq!(advanced.validate(), Ok(()));
        assert_eq!(contacts_of(&advanced), configs[0]);
        assert_eq!(advanced.header.origin_stamp_ns, origin);
        assert!(advanced.header.seq > plan.header.seq);

        // The heartbeat after the progress: running, at step 1, with the counters.
        let running = run.wait_for("a heartbeat at step 1", || {
            std::iter::from_fn(|| health.receive().map(|m| *m)).find(|m| {
                m.state == ProcessState::Running.to_wire() && m.status().contains("step 1 of")
            })
        });
        assert!(running.msgs_in >= 2, "{running:?}");
        assert!(running.msgs_out >= 2, "{running:?}");
        assert_eq!(running.invalid_in, 0);
        assert!(
            running.last_cycle_ns > 0,
            "the plan's compute time is recorded"
        );
    }

    run.stop_cleanly();
}
