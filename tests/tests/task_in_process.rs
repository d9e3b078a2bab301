//! The whole task closed in one process, without IPC: the planner, the allocator, the
//! controller and the plant nodes (each the plain-data core its process runs) exchanging the
//! wire messages period by period, with the shipped `config/pipeline.toml`'s settings. The
//! camera and the tracker are left out: the planner is handed the object's boundary and the
//! grasp counts as tracked. Deterministic, so every step of a regrasp path can be checked.
//!
//! - With the planner's friction margin (the pipeline's settings): pre-shape, close and hold
//!   on Example 1's boundary, held throughout; the same on an object more slippery than
//!   modelled (the plant's mu a quarter of the world's, below the third the margin covers): not held.
//! - Thesis Example 1's path planned without a margin: dropped.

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
}

/// Runs the task for `duration_s` with the pipeline's settings, the planner's changed by
/// `change_plan` and the plant's replaced by `plant`.
fn run_task(
    change_plan: impl FnOnce(&mut PlannerSettings),
    plant: PlantSettings,
    duration_s: f64,
) -> Outcome {
    let doc = pipeline();
    let model = Model {
        world: doc["world"].clone().try_into().expect("[world]"),
        hand: doc["hand"].clone().try_into().expect("[hand]"),
    };
    let mut planner_settings: PlannerSettings = settings(&doc, "grasp-planner");
    change_plan(&mut planner_settings);
    let mut planner = PlannerNode::new(planner_settings, &model.world).expect("planner");
    // Thesis Example 1's boundary: the ellipse, s = 0.02 m, N = 40.
    let boundary = Boundary::ellipse(0.02, 0.06, 40).expect("Example 1's boundary");
    let mut plan: GraspPlan = planner
        .on_boundary(boundary, 1, 1)
        .expect("plan")
        .expect("a plan");
    let planned_moves = plan.num_steps as usize;
    let allocator_settings: AllocatorSettings = settings(&doc, "force-allocator");
    let mut allocator = AllocatorNode::new(allocator_settings, &model.world).expect("allocator");
    allocator.on_plan(&plan);
    let controller_settings: ControllerSettings = settings(&doc, "contact-controller");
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
    };
    let mut command = ControlCommand::default();
    for seq in 1..=periods {
        let state = plant.step();
        let mut msg = PlantState::default();
        PlantNode::fill(&state, &mut msg);
        msg.header.seq = seq;
        msg.header.stamp_ns = seq * 1_000_000;
        allocator.on_state(&msg);
        allocator.on_command(&command);
        controller.on_setpoint(&allocator.setpoint());
        let (next, _) = controller.step(Some(&msg));
        command = next;
        if let Some(advanced) = planner.on_progress(command.completed_steps) {
            plan = advanced;
            allocator.on_plan(&plan);
            controller.on_plan(&plan);
        }
        plant.on_command(&command).expect("a valid command");
        let status = ObjectStatus::from_wire(msg.object_status);
        outcome.ever_dropped |= status == Some(ObjectStatus::Dropped);
        outcome.final_status = status;
        outcome.max_displacement_m = msg.max_displacement_m;
        outcome.max_rotation_rad = msg.max_rotation_rad;
        if msg.first_slip_ns > 0 {
            outcome.first_not_held_s = Some(msg.first_slip_ns as f64 * 1e-9);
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
         {:.3} mm, {:.3} deg, {} of {} regrasp steps, phases {:?}",
        o.final_status,
        o.ever_dropped,
        o.first_not_held_s,
        o.max_displacement_m * 1e3,
        o.max_rotation_rad.to_degrees(),
        o.completed_steps,
        o.planned_moves,
        o.phases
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
    let o = run_task(|_| {}, settings(&doc, "plant-simulator"), 12.0);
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
