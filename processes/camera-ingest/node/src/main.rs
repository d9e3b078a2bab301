//! `camera-ingest`: publishes `camera/frame`, rendered by the synthetic camera straight into
//! shared memory or read from a directory of image files (see `camera_ingest_node`).

use std::process::ExitCode;

use camera_ingest_node::{self as node, CameraSettings, PROCESS_NAME};

fn main() -> ExitCode {
    dexpipe_runtime::child::main(
        PROCESS_NAME,
        "Render the planar object seen from the eye-in-hand camera (or read image files) straight into shared-memory frames on camera/frame (thesis ch. 3).",
        |settings: &CameraSettings, model| settings.validate(&model.world),
        |settings: CameraSettings, model, transport| {
            node::run(&settings, &model.world, transport)
        },
    )
}
