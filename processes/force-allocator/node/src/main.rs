//! `force-allocator`: the minimum-norm contact forces that balance gravity (in the object frame)
//! plus a configured wrench, published on `force/setpoint` at the control rate and whenever the
//! grasp changes (see `force_allocator_node`).

use std::process::ExitCode;

use force_allocator_node::{self as node, AllocatorSettings, PROCESS_NAME};

fn main() -> ExitCode {
    dexpipe_runtime::child::main(
        PROCESS_NAME,
        "Minimum-norm contact forces that balance the object's wrench inside the friction cones, on force/setpoint (thesis ch. 2).",
        |settings: &AllocatorSettings, _model| settings.validate(),
        |settings: AllocatorSettings, model, transport| {
            node::run(settings, &model.world, transport)
        },
    )
}
