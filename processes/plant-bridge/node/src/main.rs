//! `plant-bridge`: the plant played by a device over UDP (see `plant_bridge_node` and
//! PROTOCOL.md).

use std::process::ExitCode;

use plant_bridge_node::{self as node, BridgeSettings, PROCESS_NAME};

fn main() -> ExitCode {
    dexpipe_runtime::child::main(
        PROCESS_NAME,
        "Bridge the plant to a device: every control/command as a UDP command frame, every state frame of the device on plant/state, Fault when the device misses its deadline (PROTOCOL.md).",
        |settings: &BridgeSettings, model| settings.validate(model),
        |settings: BridgeSettings, model, transport| node::run(settings, &model, transport),
    )
}
