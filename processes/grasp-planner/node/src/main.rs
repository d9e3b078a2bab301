//! `grasp-planner`: plans the initial three-finger grasp and the regrasp sequence on the first
//! contour of the object and publishes it on `grasp/plan` (see `grasp_planner_node`).

use std::process::ExitCode;

use grasp_planner_node::{self as node, PlannerSettings, PROCESS_NAME};

fn main() -> ExitCode {
    dexpipe_runtime::child::main(
        PROCESS_NAME,
        "Plan the initial three-finger grasp and the regrasp sequence on the object's contour onto grasp/plan (thesis ch. 1).",
        |settings: &PlannerSettings, _model| settings.validate(),
        |settings: PlannerSettings, model, transport| {
            node::run(settings, &model.world, transport)
        },
    )
}
