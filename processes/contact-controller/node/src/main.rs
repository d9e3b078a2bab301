//! `contact-controller`: the hybrid force/position controller of every finger and the task
//! sequencer on `plant/state` -> `control/command` (see `contact_controller_node`).

use std::process::ExitCode;

use contact_controller_node::{self as node, ControllerSettings, PROCESS_NAME};

fn main() -> ExitCode {
    dexpipe_runtime::child::main(
        PROCESS_NAME,
        "Hybrid position/force control with force-hysteresis contact detection and the task phases, on control/command (thesis ch. 4).",
        |settings: &ControllerSettings, model| settings.validate(&model.hand),
        |settings: ControllerSettings, model, transport| {
            node::run(settings, &model.hand, transport)
        },
    )
}
