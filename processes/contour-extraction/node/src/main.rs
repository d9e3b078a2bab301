//! `contour-extraction`: thresholds every `camera/frame` in place and publishes the selected
//! object's outer contour on `vision/contour` (see `contour_extraction_node`).

use std::process::ExitCode;

use contour_extraction::ExtractorConfig;
use contour_extraction_node::{self as node, PROCESS_NAME};

fn main() -> ExitCode {
    dexpipe_runtime::child::main(
        PROCESS_NAME,
        "Extract the object's outer contour with moments from every camera/frame, in place, onto vision/contour (thesis ch. 3).",
        |settings: &ExtractorConfig, _model| settings.validate(),
        |settings: ExtractorConfig, _model, transport| node::run(&settings, transport),
    )
}
