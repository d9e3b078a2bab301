//! `plant-simulator`: the simulated hand and arm on `control/command` and `plant/state` (see
//! `plant_simulator_node`).

use std::process::ExitCode;

use plant_simulator_node::{self as node, PlantSettings, PROCESS_NAME};

fn main() -> ExitCode {
    dexpipe_runtime::child::main(
        PROCESS_NAME,
        "Simulate the hand: finger dynamics with Kelvin-Voigt contact, noisy sensing, the camera approach and the object, on plant/state (thesis ch. 4).",
        |settings: &PlantSettings, model| settings.validate(model),
        |settings: PlantSettings, model, transport| node::run(settings, &model, transport),
    )
}
