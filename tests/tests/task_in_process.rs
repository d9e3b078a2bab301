//! The whole task closed in one process, without IPC: the planner, the allocator, the
//! controller and the plant nodes (each the plain-data core its process runs) exchanging the
//! wire messages period by period, with the shipped `config/pipeline.toml`'s settings. The
//! camera and the tracker are left out: the planner is handed the object's boundary and the
//! grasp counts as tracked. Deterministic, so every step of a regrasp path can be checked.
//!
//! - With the planner's friction margin (the pipeline's settings): pre-shape, close, hold and
//!   the shipped regrasp path on Example 1's boundary, held throughout; the same path with the
//!   jump's finger loaded before its contact settles: slipping for a moment; the same grasp
//!   on an object more slippery than modelled (the plant's mu a quarter of the world's, below
//!   the third the margin covers): not held.
//! - Thesis Example 1's path planned without a margin: dropped.
//! - Example 1's path with the margins on a grippier object: every step executed, in order,
//!   the object within the hold tolerance throughout and held at the end; the same path
//!   without the allocator's least force (the controller then raises fingers above their
//!   allocation): out of the tolerance.
//!
//! `DEXPIPE_TRACE_TASK=1 cargo test -p dexpipe-tests --test task_in_process -- --nocapture`
//! prints the plan and, every 50 ms (`DEXPIPE_TRACE_TASK=N`: every N periods), the phase, the verdict, the motion in the hand, each
//! finger's set-point, normal and tangential force, and the controller's status text.

use contact_controller_node::ControllerSettings;
use dexpipe_world::Model;
use force_allocator_node::{AllocatorNode, AllocatorSettings};
use grasp_planner::Boundary;
use grasp_planner_node::{PlannerNode, PlannerSettings};
use ipc_types::{
    ControlCommand, GraspPlan, ObjectStatus, PlantState, TaskPhase, TrackStatus, TrackedGrasp,
};
use plant_simulator_node::{PlantNode, PlantSettings};
use serde::de::DeserializeOwned;

/// The shipped default pipeline, parsed.
fn pipeline() -> toml::Table {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../config/pipeline.toml");
    std::fs::read_to_string(path)
        .expect("pipeline.toml")
        .parse()
        .expect("TOML")
}

fn settings<T: DeserializeOwned>(doc: &toml::Table, process: &str) -> T {
    doc["processes"][process]["settings"]
        .clone()
        .try_into()
        .unwrap_or_else(|e| panic!("{process}'s settings: {e}"))
}

/// What the run did.
#[derive(Debug)]
struct Outcome {
    final_status: Option<ObjectStatus>,
    ever_dropped: bool,
    first_not_held_s: Option<f64>,
    max_displacement_m: f64,
    max_rotation_rad: f64,
    planned_moves: usize,
    completed_steps: u32,
    phases: Vec<TaskPhase>,
    /// Each regrasp step as it completed: (steps completed, time s, largest displacement in
    /// the hand so far m).
    steps_at: Vec<(u32, f64, f64)>,
}

/// Runs the task for `duration_s` with the pipeline's settings, the planner's changed by
/// `change_plan` and the plant's replaced by `plant`.
fn run_task(
    change_plan: impl FnOnce(&mut PlannerSettings),
    plant: PlantSettings,
    duration_s: f64,
) -> Outcome {
    run_task_in(&pipeline(), change_plan, plant, duration_s)
}

/// [`run_task`] on the pipeline file `doc`.
fn run_task_in(
    doc: &toml::Table,
    change_plan: impl FnOnce(&mut PlannerSettings),
    plant: PlantSettings,
    duration_s: f64,
) -> Outcome {
    let model = Model {
        world: doc["world"].clone().try_into().expect("[world]"),
        hand: doc["hand"].clone().try_into().expect("[hand]"),
    };
    let mut planner_settings: PlannerSettings = settings(doc, "grasp-planner");
    change_plan(&mut planner_settings);
    let mut planner = PlannerNode::new(planner_settings, &model.world).expect("planner");
    // Thesis Example 1's boundary: the ellipse, s = 0.02 m, N = 40.
    let boundary = Boundary::ellipse(0.02, 0.06, 40).expect("Example 1's boundary");
    let mut plan: GraspPlan = planner
        .on_boundary(boundary, 1, 1)
        .expect("plan")
        .expect("a plan");
    plan.header.seq = 1;
    let planned_moves = plan.num_steps as usize;
    if std::env::var_os("DEXPIPE_TRACE_TASK").is_some() {
        eprintln!("plan: {:?}", &plan.steps[..planned_moves]);
    }
    let allocator_settings: AllocatorSettings = settings(doc, "force-allocator");
    let mut allocator = AllocatorNode::new(allocator_settings, &model.world).expect("allocator");
    allocator.on_plan(&plan);
    let controller_settings: ControllerSettings = settings(doc, "contact-controller");
    let mut controller =
        contact_controller_node::ControllerNode::new(controller_settings, &model.hand)
            .expect("controller");
    controller.on_plan(&plan);
    controller.on_tracked(&TrackedGrasp {
        status: TrackStatus::Translated.to_wire(),
        ..TrackedGrasp::default()
    });
    let mut plant = PlantNode::new(&plant, &model).expect("plant");
    let periods = (duration_s / model.hand.control_period_s).round() as u64;
    let mut outcome = Outcome {
        final_status: None,
        ever_dropped: false,
        first_not_held_s: None,
        max_displacement_m: 0.0,
        max_rotation_rad: 0.0,
        planned_moves,
        completed_steps: 0,
        phases: Vec::new(),
        steps_at: Vec::new(),
    };
    let mut command = ControlCommand::default();
    // `DEXPIPE_TRACE_TASK=N`: a line every N periods (1 or anything else than a number: 50).
    let trace_every = std::env::var("DEXPIPE_TRACE_TASK")
        .ok()
        .map(|v| v.parse::<u64>().ok().filter(|&n| n > 1).unwrap_or(50));
    for seq in 1..=periods {
        let state = plant.step();
        let mut msg = PlantState::default();
        PlantNode::fill(&state, &mut msg);
        msg.header.seq = seq;
        msg.header.stamp_ns = seq * 1_000_000;
        allocator.on_state(&msg);
        allocator.on_command(&command);
        let setpoint = allocator.setpoint();
        controller.on_setpoint(&setpoint);
        let (next, _) = controller.step(Some(&msg));
        command = next;
        if let Some(advanced) = planner.on_progress(command.completed_steps) {
            // As the transport numbers what it publishes.
            plan = GraspPlan {
                header: ipc_types::MsgHeader {
                    seq: plan.header.seq + 1,
                    ..advanced.header
                },
                ..advanced
            };
            allocator.on_plan(&plan);
            controller.on_plan(&plan);
        }
        plant.on_command(&command).expect("a valid command");
        if trace_every.is_some_and(|every| seq % every == 0) {
            let f = |i: usize| {
                let c = &command.fingers[i];
                let s = &msg.fingers[i];
                format!(
                    "[al {:.2}/{:.2} sp {:.2} fn {:.2} ft {:.2}{}{}{}]",
                    setpoint.forces_n[i][0],
                    setpoint.forces_n[i][1],
                    c.force_setpoint_n,
                    s.force_n,
                    s.tangential_force_n,
                    if s.sliding != 0 { " SLIDE" } else { "" },
                    if c.bears_load == 0 { " free" } else { "" },
                    if s.in_contact == 0 { " off" } else { "" },
                )
            };
            eprintln!(
                "t {:.2} ph {:?} st {} obj {:?} d {:.3}mm r {:.2}deg {} {} {} | {}",
                seq as f64 * 1e-3,
                TaskPhase::from_wire(command.phase),
                command.completed_steps,
                ObjectStatus::from_wire(msg.object_status),
                msg.max_displacement_m * 1e3,
                msg.max_rotation_rad.to_degrees(),
                f(0),
                f(1),
                f(2),
                controller.health().1
            );
        }
        let status = ObjectStatus::from_wire(msg.object_status);
        outcome.ever_dropped |= status == Some(ObjectStatus::Dropped);
        outcome.final_status = status;
        outcome.max_displacement_m = msg.max_displacement_m;
        outcome.max_rotation_rad = msg.max_rotation_rad;
        if msg.first_slip_ns > 0 {
            outcome.first_not_held_s = Some(msg.first_slip_ns as f64 * 1e-9);
        }
        if command.completed_steps != outcome.completed_steps {
            outcome.steps_at.push((
                command.completed_steps,
                seq as f64 * model.hand.control_period_s,
                msg.max_displacement_m,
            ));
        }
        outcome.completed_steps = command.completed_steps;
        if let Some(phase) = TaskPhase::from_wire(command.phase) {
            if outcome.phases.last() != Some(&phase) {
                outcome.phases.push(phase);
            }
        }
    }
    outcome
}

fn report(what: &str, o: &Outcome) {
    eprintln!(
        "{what}: {:?} at the end, dropped {}, first not held {:?} s, largest motion in the hand \
         {:.3} mm, {:.3} deg, {} of {} regrasp steps, phases {:?}, steps (done, t s, moved mm) {:?}",
        o.final_status,
        o.ever_dropped,
        o.first_not_held_s,
        o.max_displacement_m * 1e3,
        o.max_rotation_rad.to_degrees(),
        o.completed_steps,
        o.planned_moves,
        o.phases,
        o.steps_at
            .iter()
            .map(|&(n, t, d)| (n, (t * 1e3).round() / 1e3, (d * 1e6).round() / 1e3))
            .collect::<Vec<_>>()
    );
}

fn mu(doc: &toml::Table) -> f64 {
    doc["world"]["object"]["friction_coefficient"]
        .as_float()
        .expect("mu")
}

#[test]
fn with_the_friction_margin_the_grasp_is_made_and_held() {
    let doc = pipeline();
    let o = run_task(|p| p.goal = None, settings(&doc, "plant-simulator"), 12.0);
    report("default", &o);
    for phase in [TaskPhase::PreShape, TaskPhase::Close, TaskPhase::Hold] {
        assert!(o.phases.contains(&phase), "{o:?}");
    }
    // Held at the end, never dropped, and never moved past the hold tolerance in the hand (a
    // contact may slide for a moment while the load settles on the contacts' stiffness).
    assert_eq!(o.final_status, Some(ObjectStatus::Held), "{o:?}");
    assert!(!o.ever_dropped, "{o:?}");
    assert!(
        o.max_displacement_m < 1e-3 && o.max_rotation_rad < 1f64.to_radians(),
        "{o:?}"
    );
}

/// The shipped pipeline's own regrasp path (its `goal`): slides, then a jump whose finger
/// unloads, leaves, is placed on its new contact and closes again, each step on the plant's
/// evidence; the object is held throughout (never once not held) and at the end.
#[test]
fn the_shipped_regrasp_path_is_executed_with_the_object_held_throughout() {
    let doc = pipeline();
    let o = run_task(|_| {}, settings(&doc, "plant-simulator"), 14.0);
    report("the shipped goal", &o);
    shipped_path_executed(&o);
    assert_eq!(o.first_not_held_s, None, "{o:?}");
    assert_eq!(o.final_status, Some(ObjectStatus::Held), "{o:?}");
    assert!(
        o.max_displacement_m < 1e-3 && o.max_rotation_rad < 1f64.to_radians(),
        "{o:?}"
    );
}

/// Every step of the shipped path was completed, in order.
fn shipped_path_executed(o: &Outcome) {
    assert!(o.planned_moves >= 2, "{o:?}");
    let order: Vec<u32> = o.steps_at.iter().map(|s| s.0).collect();
    assert_eq!(
        order,
        (1..=o.planned_moves as u32).collect::<Vec<_>>(),
        "{o:?}"
    );
    assert!(!o.ever_dropped, "{o:?}");
}

/// The same path with the jump's finger loaded as soon as it is in force control at its new
/// point (`task.contact_settle_s = 0`): its contact, made under position control on the held
/// object, is still sliding when it starts to bear load, and the plant calls the object
/// slipping for a moment.
#[test]
fn a_jump_loaded_before_its_contact_settles_slips() {
    let mut doc = pipeline();
    doc["processes"]["contact-controller"]["settings"]["task"]
        .as_table_mut()
        .expect("task")
        .insert("contact_settle_s".into(), toml::Value::Float(0.0));
    let o = run_task_in(&doc, |_| {}, settings(&doc, "plant-simulator"), 14.0);
    report("the shipped goal, loaded at first contact", &o);
    shipped_path_executed(&o);
    assert!(o.first_not_held_s.is_some(), "{o:?}");
}

#[test]
fn the_same_grasp_on_a_more_slippery_object_than_modelled_is_not_held() {
    let doc = pipeline();
    let mut plant: PlantSettings = settings(&doc, "plant-simulator");
    plant.world_override.friction_coefficient = Some(mu(&doc) / 4.0);
    let o = run_task(|_| {}, plant, 12.0);
    report("mu a quarter of the world's in the plant", &o);
    assert!(o.first_not_held_s.is_some(), "{o:?}");
    assert_ne!(o.final_status, Some(ObjectStatus::Held), "{o:?}");
}

/// Thesis Example 1's path (start [4, 1, 20], goal [18, 4, 22], 1-based) planned for the
/// true friction coefficient, as the thesis does: the minimum-norm forces then sit on the
/// friction cones' edges, and the plant drops the object (already in the hold, before the
/// first jump, whose two remaining contacts could hold it only at one cone's edge).
#[test]
fn the_thesis_example_1_path_without_a_friction_margin_drops_the_object() {
    let doc = pipeline();
    let o = run_task(
        |p| {
            p.friction_safety_factor = 1.0;
            p.start = Some([3, 0, 19]);
            p.goal = Some([17, 3, 21]);
        },
        settings(&doc, "plant-simulator"),
        12.0,
    );
    report("Example 1 without a margin", &o);
    assert!(o.planned_moves >= 5, "the thesis path: {o:?}");
    assert!(o.ever_dropped, "{o:?}");
}

/// Thesis Example 1's start and goal on an object with three times the friction the planner
/// plans for (mu 0.9, `friction_safety_factor` 3: the grasps and slides of the thesis's mu
/// 0.3), jumps only onto pairs force closure at half of it (`jump_friction_factor` 2: a pair at
/// its cones' edge needs 64 N of squeeze), loaded fingers kept at 1 N or more by the controller
/// and allocated at least `min_normal_force_n` by the allocator.
fn example_1_path(min_normal_force_n: f64) -> Outcome {
    let mut doc = pipeline();
    doc["world"]["object"]["friction_coefficient"] = toml::Value::Float(0.9);
    let controller = doc["processes"]["contact-controller"]["settings"]
        .as_table_mut()
        .expect("settings");
    let task = controller
        .entry("task")
        .or_insert(toml::Value::Table(toml::Table::new()));
    task.as_table_mut()
        .expect("task")
        .insert("touch_force_n".into(), toml::Value::Float(1.0));
    doc["processes"]["force-allocator"]["settings"]
        .as_table_mut()
        .expect("settings")
        .insert(
            "min_normal_force_n".into(),
            toml::Value::Float(min_normal_force_n),
        );
    let o = run_task_in(
        &doc,
        |p| {
            p.friction_safety_factor = 3.0;
            p.jump_friction_factor = 2.0;
            p.start = Some([3, 0, 19]);
            p.goal = Some([17, 3, 21]);
        },
        settings(&doc, "plant-simulator"),
        16.0,
    );
    report(
        &format!("Example 1, mu 0.9 planned for 0.3, allocated >= {min_normal_force_n} N"),
        &o,
    );
    o
}

/// With the allocator's least force at the controller's touch force, every step of the
/// planned path is executed on the plant's evidence, in order, and the object stays within
/// the hold tolerance in the hand (1 mm, 1 deg) throughout and is held at the end. (A
/// contact may still slide for a moment while the set-points move to a new grasp's
/// allocation: `first_not_held_s` is printed.)
#[test]
fn the_example_1_path_is_executed_with_the_object_in_the_hand() {
    let o = example_1_path(1.0);
    assert!(o.planned_moves >= 4, "{o:?}");
    assert_eq!(o.completed_steps as usize, o.planned_moves, "{o:?}");
    let order: Vec<u32> = o.steps_at.iter().map(|s| s.0).collect();
    assert_eq!(order, (1..=o.planned_moves as u32).collect::<Vec<_>>());
    assert!(!o.ever_dropped, "{o:?}");
    assert_eq!(o.final_status, Some(ObjectStatus::Held), "{o:?}");
    assert!(
        o.max_displacement_m < 1e-3 && o.max_rotation_rad < 1f64.to_radians(),
        "{o:?}"
    );
}

/// The same path with an allocation that may leave a loaded contact below the controller's
/// touch force (the thesis's problem, no least force): the controller raises that finger to
/// the touch force, the forces balance nothing, and the object moves past the hold tolerance.
#[test]
fn the_example_1_path_without_a_least_allocated_force_moves_the_object_out_of_tolerance() {
    let o = example_1_path(0.0);
    assert!(!o.ever_dropped, "{o:?}");
    assert!(
        o.max_displacement_m >= 1e-3 || o.max_rotation_rad >= 1f64.to_radians(),
        "{o:?}"
    );
}
