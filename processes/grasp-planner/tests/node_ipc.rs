//! The real `grasp-planner` binary over IPC: a contour in, a plan out, progress followed, a
//! clean exit on SIGTERM and nothing left in shared memory.

use std::f64::consts::PI;
use std::path::PathBuf;
use std::process::{Child, Command, ExitStatus, Stdio};
use std::time::{Duration, Instant};

use grasp_planner::{plane_from_image, Boundary, MoveCosts, PlanStatus, RegraspPlanner};
use ipc_types::{
    monotonic_now_ns, CommandStatus, Contour, ContourStatus, ControlCommand, GraspPlan,
    ProcessState, TaskPhase, Transport, MAX_CONTOUR_POINTS,
};

const DEADLINE: Duration = Duration::from_secs(30);
const POLL: Duration = Duration::from_millis(5);
const A_M: f64 = 0.05;
const B_M: f64 = 0.03;
const N: usize = 40;
const MU: f64 = 0.3;

/// Kills the child if the test fails before it exits, and removes the run's files.
struct Run {
    child: Option<Child>,
    prefix: String,
    settings: PathBuf,
}

impl Drop for Run {
    fn drop(&mut self) {
        if let Some(child) = &mut self.child {
            let _ = child.kill();
            let _ = child.wait();
        }
        let _ = std::fs::remove_file(&self.settings);
        if std::thread::panicking() {
            let _ = ipc_types::admin::remove_stale_resources(&self.prefix);
        }
    }
}

impl Run {
    fn child(&mut self) -> &mut Child {
        self.child.as_mut().expect("the child runs")
    }

    /// Fails the test when the child has exited early.
    fn assert_alive(&mut self) {
        if let Some(status) = self.child().try_wait().expect("try_wait") {
            panic!("grasp-planner exited early: {status}");
        }
    }

    fn wait_exit(&mut self) -> ExitStatus {
        let started = Instant::now();
        loop {
            if let Some(status) = self.child().try_wait().expect("try_wait") {
                self.child = None;
                return status;
            }
            assert!(started.elapsed() < DEADLINE, "grasp-planner did not exit");
            std::thread::sleep(POLL);
        }
    }
}

/// Polls `condition` until it returns `Some`, failing after [`DEADLINE`] or when the child
/// exits.
fn wait_for<T>(run: &mut Run, what: &str, mut condition: impl FnMut() -> Option<T>) -> T {
    let started = Instant::now();
    loop {
        if let Some(value) = condition() {
            return value;
        }
        run.assert_alive();
        assert!(started.elapsed() < DEADLINE, "timed out waiting for {what}");
        std::thread::sleep(POLL);
    }
}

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
    let plane = plane_from_image(h, &px).expect("map");
    let boundary = Boundary::from_contour(&plane, N, None).expect("boundary");
    let planner = RegraspPlanner::new(boundary, MU).expect("planner");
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

    let settings = std::env::temp_dir().join(format!("{prefix}planner.toml"));
    std::fs::write(
        &settings,
        format!(
            "mu = {MU:?}\nboundary_points = {N}\ngoal = [{}, {}, {}]\nslide_cost = 1.0\n\
             jump_cost = 1.0\nmetres_per_pixel = 0.001\n",
            goal[0], goal[1], goal[2]
        ),
    )
    .expect("write the settings");
    let check = Command::new(env!("CARGO_BIN_EXE_grasp-planner"))
        .arg("--check")
        .arg("--settings")
        .arg(&settings)
        .env("DEXPIPE_PREFIX", &prefix)
        .status()
        .expect("run --check");
    assert!(check.success(), "--check: {check}");

    let child = Command::new(env!("CARGO_BIN_EXE_grasp-planner"))
        .arg("--settings")
        .arg(&settings)
        .env("DEXPIPE_PREFIX", &prefix)
        .env("RUST_LOG", "info")
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .spawn()
        .expect("start grasp-planner");
    let mut run = Run {
        child: Some(child),
        prefix: prefix.clone(),
        settings,
    };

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
        let first = wait_for(&mut run, "the first heartbeat", || {
            health.receive().map(|m| *m)
        });
        assert_eq!(first.process_name(), "grasp-planner");
        assert_eq!(first.pid, run.child().id());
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

        let plan = wait_for(&mut run, "a grasp plan", || plans.receive().map(|p| *p));
        assert_eq!(plan.validate(), Ok(()));
        assert_eq!(
            ipc_types::PlanStatus::from_wire(plan.status),
            Some(ipc_types::PlanStatus::Planned)
        );
        assert_eq!(plan.header.origin_stamp_ns, origin);
        assert_eq!(plan.contour_seq, 1);
        assert_eq!((plan.num_contacts, plan.force_closure), (3, 1));
        assert_eq!(plan.mu, MU);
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
        let advanced = wait_for(&mut run, "current_step 1", || {
            std::iter::from_fn(|| plans.receive().map(|p| *p)).find(|p| p.current_step == 1)
        });
        assert_eq!(advanced.validate(), Ok(()));
        assert_eq!(contacts_of(&advanced), configs[0]);
        assert_eq!(advanced.header.origin_stamp_ns, origin);
        assert!(advanced.header.seq > plan.header.seq);

        // The heartbeat after the progress: running, at step 1, with the counters.
        let running = wait_for(&mut run, "a heartbeat at step 1", || {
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

    let pid = run.child().id() as libc::pid_t;
    // SAFETY: kill only sends a signal to our own child, which has not been reaped yet.
    assert_eq!(unsafe { libc::kill(pid, libc::SIGTERM) }, 0);
    let status = run.wait_exit();
    assert_eq!(status.code(), Some(0), "exit status {status}");
    // Everything the processes opened (node, services, ports, events) went with them. The one
    // file iceoryx2 0.10 keeps on purpose is its per-prefix persistent node counter
    // (`<prefix>…_node.<version>.global_mgmt`, never owned by a node); the run's owner (the
    // supervisor, here the test) removes it once no live node uses the prefix.
    let left: Vec<_> = ipc_types::admin::resource_files(&prefix)
        .into_iter()
        .filter(|p| !is_global_node_counter(p))
        .collect();
    assert!(left.is_empty(), "left behind: {left:?}");
    let nodes = ipc_types::admin::list_nodes(&prefix).expect("list nodes");
    assert!(nodes.is_empty(), "nodes left: {nodes:?}");
    ipc_types::admin::remove_stale_resources(&prefix).expect("cleanup of the run's prefix");
    let left = ipc_types::admin::resource_files(&prefix);
    assert!(left.is_empty(), "left behind: {left:?}");
}

fn is_global_node_counter(path: &std::path::Path) -> bool {
    path.file_name()
        .and_then(|n| n.to_str())
        .is_some_and(|n| n.contains("_node.") && n.ends_with(".global_mgmt"))
}

#[test]
fn check_rejects_invalid_settings_with_exit_code_2() {
    let path = std::env::temp_dir().join(format!("dxgp_{}_bad.toml", std::process::id()));
    for (text, key) in [
        ("mu = -1.0\n", "mu"),
        ("goal = [0, 0, 5]\n", "goal"),
        ("friction = 0.3\n", "friction"),
    ] {
        std::fs::write(&path, text).expect("write");
        let out = Command::new(env!("CARGO_BIN_EXE_grasp-planner"))
            .arg("--check")
            .arg("--settings")
            .arg(&path)
            .output()
            .expect("run --check");
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{text}: {stderr}");
        assert!(stderr.contains(key), "{text}: {stderr}");
    }
    let _ = std::fs::remove_file(&path);
}
