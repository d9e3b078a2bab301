//! The physical grasp closed through the whole pipeline (issue: "the object must be able to
//! fall"): the shipped `config/pipeline.toml` pre-shapes, closes and holds the thesis ellipse,
//! lifted off its support, regrasps it along the planner's path to the configured goal (every
//! step reached in order) and holds it there; the same run on an object more slippery than the
//! model (the plant's friction coefficient a quarter of the world's, below the third the
//! planner's margin covers) fails with the slip reported. (`configs.rs` runs the same file and
//! verifies its recording.)

use std::path::{Path, PathBuf};
use std::time::Duration;

use dexpipe_tests::{run_config, serial, FinishedRun, Scratch};

/// A 20 s run and its start on a busy 2-core machine.
const TIMEOUT: Duration = Duration::from_secs(180);

fn pipeline_toml() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../config/pipeline.toml")
}

#[test]
fn the_default_pipeline_makes_the_grasp_and_holds_the_ellipse() {
    let _serial = serial();
    let scratch = Scratch::new("grasp_default");
    let FinishedRun { code, output, .. } =
        run_config(&pipeline_toml(), &scratch, "grasp_default", TIMEOUT);
    assert_eq!(code, 0, "{output}");
    assert!(output.contains("object held at the end"), "{output}");
    for phase in ["pre-shape", "close", "hold", "regrasp"] {
        assert!(output.contains(phase), "phase {phase} missing:\n{output}");
    }
    // The planner's path to the configured goal, every step reached in order and counted by
    // the supervisor's summary.
    let doc: toml::Table = std::fs::read_to_string(pipeline_toml())
        .expect("pipeline.toml")
        .parse()
        .expect("TOML");
    let goal: Vec<i64> = doc["processes"]["grasp-planner"]["settings"]["goal"]
        .as_array()
        .expect("the shipped pipeline sets a goal")
        .iter()
        .map(|v| v.as_integer().expect("a sample"))
        .collect();
    let planned = format!("-> {goal:?}: ");
    let moves: usize = output
        .lines()
        .find_map(|l| {
            let (_, rest) = l.split_once(planned.as_str())?;
            rest.split_once(" moves")?.0.parse().ok()
        })
        .unwrap_or_else(|| panic!("no regrasp path to the goal planned:\n{output}"));
    assert!(moves >= 2, "{output}");
    let reached: Vec<usize> = output
        .lines()
        .filter_map(|l| {
            let (_, rest) = l.split_once("regrasp step ")?;
            let (k, rest) = rest.split_once(" of ")?;
            rest.ends_with(" reached").then(|| k.parse().ok())?
        })
        .collect();
    assert_eq!(reached, (1..=moves).collect::<Vec<_>>(), "{output}");
    assert!(
        output.contains(&format!("regrasp steps completed: {moves}")),
        "{output}"
    );
}

#[test]
fn an_object_more_slippery_than_modelled_slips_and_fails_the_run() {
    let _serial = serial();
    let scratch = Scratch::new("grasp_slippery");
    let text = std::fs::read_to_string(pipeline_toml()).expect("pipeline.toml");
    let doc: toml::Table = text.parse().expect("TOML");
    let mu = doc["world"]["object"]["friction_coefficient"]
        .as_float()
        .expect("mu");
    let config = scratch.write(
        "slippery.toml",
        &format!(
            "{text}\n[processes.plant-simulator.settings.world_override]\n\
             friction_coefficient = {}\n",
            mu / 4.0
        ),
    );
    let FinishedRun { code, output, .. } = run_config(&config, &scratch, "grasp_slippery", TIMEOUT);
    assert_eq!(code, 1, "{output}");
    assert!(
        output.contains("(pipeline.require_held)")
            && (output.contains("slipp") || output.contains("dropped at t =")),
        "{output}"
    );
    assert!(
        output.contains("sliding") || output.contains("moved"),
        "{output}"
    );
}
