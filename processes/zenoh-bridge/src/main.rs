//! `zenoh-bridge`: chosen streams of the run exported to Zenoh, remote ones imported (see
//! `zenoh_bridge`).

use std::process::ExitCode;

use zenoh_bridge::{BridgeArgs, BridgeSettings, PROCESS_NAME};

fn main() -> ExitCode {
    dexpipe_runtime::child::main_with(
        PROCESS_NAME,
        "Bridge the run to Zenoh: the `export` streams published on dexpipe/<pipeline>/<stream>, the `import` streams of a remote bridge published locally, every received payload checked (type, length, schema version).",
        |settings: &BridgeSettings, model| settings.validate(model),
        |settings: BridgeSettings, model, args: BridgeArgs, transport| {
            zenoh_bridge::run(settings, &model, args, transport)
        },
    )
}
