//! `contact-controller`: the hybrid force/position controller of every finger and the task
//! sequencer on `plant/state` -> `control/command` (see `contact_controller::node`).

use std::process::ExitCode;

use contact_controller::node::{self, ControllerSettings, PROCESS_NAME};

fn main() -> ExitCode {
    ipc_types::child::main(
        PROCESS_NAME,
        "Hybrid position/force control with force-hysteresis contact detection and the task phases, on control/command (thesis ch. 4).",
        ControllerSettings::validate,
        |settings: ControllerSettings, transport| node::run(settings, transport),
    )
}
