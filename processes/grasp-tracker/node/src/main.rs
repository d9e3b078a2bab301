//! `grasp-tracker`: tracks a grasp on the object's contour from view to view and publishes it
//! on `grasp/tracked` for every contour (see `grasp_tracker_node`).

use std::process::ExitCode;

use grasp_tracker_node::{self as node, TrackerNodeSettings, PROCESS_NAME};

fn main() -> ExitCode {
    dexpipe_runtime::child::main(
        PROCESS_NAME,
        "Track a grasp on the object's contour across views: synthesis, translation (relative coordinates, homography or RRP), analysis, re-synthesis, onto grasp/tracked (thesis ch. 3).",
        |settings: &TrackerNodeSettings, model| settings.validate(model),
        |settings: TrackerNodeSettings, model, transport| node::run(settings, &model, transport),
    )
}
