//! Every shipped `config/*.toml` is a promise: each one is run here as a user runs it (`dexpipe
//! run FILE`, its whole duration, recording on), under a prefix of its own, and must succeed,
//! write a recording that verifies and leave nothing in shared memory. Each file also declares
//! the physical world once: no process table may repeat `[world]` or `[hand]`; and where a file
//! runs both the allocator and the controller, the allocator's least force covers the
//! controller's touch force.

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Duration;

use dexpipe_tests::{rerun_cli, run_config, serial, Scratch};

fn configs() -> Vec<PathBuf> {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../config");
    let mut files: Vec<PathBuf> = std::fs::read_dir(&dir)
        .expect("config directory")
        .map(|e| e.expect("entry").path())
        .filter(|p| p.extension().is_some_and(|e| e == "toml"))
        .collect();
    files.sort();
    assert!(files.len() >= 3, "config/*.toml: {files:?}");
    files
}

#[test]
fn no_process_table_repeats_the_world_or_the_hand() {
    for file in configs() {
        let text = std::fs::read_to_string(&file).expect("read");
        let doc: toml::Table = text.parse().expect("TOML");
        let processes = doc
            .get("processes")
            .and_then(|p| p.as_table())
            .expect("[processes]");
        for (name, table) in processes {
            let settings = table.get("settings").and_then(|s| s.as_table());
            for key in ["world", "hand"] {
                assert!(
                    !table.as_table().is_some_and(|t| t.contains_key(key))
                        && !settings.is_some_and(|s| s.contains_key(key)),
                    "{}: processes.{name} repeats [{key}]",
                    file.display()
                );
            }
        }
    }
}

/// The allocator allocates every load-bearing contact at least the force the controller holds
/// a loaded finger at (`min_normal_force_n >= task.touch_force_n`): else the controller raises
/// a finger above its allocation and the forces no longer balance the object's weight.
#[test]
fn the_allocators_least_force_covers_the_controllers_touch_force() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../config/two-hosts");
    let mut files = configs();
    files.extend(
        std::fs::read_dir(&dir)
            .expect("config/two-hosts")
            .map(|e| e.expect("entry").path())
            .filter(|p| p.extension().is_some_and(|e| e == "toml")),
    );
    let mut checked = 0;
    for file in files {
        let doc: toml::Table = std::fs::read_to_string(&file)
            .expect("read")
            .parse()
            .expect("TOML");
        let settings = |process: &str| {
            doc.get("processes").and_then(|p| p.get(process)).map(|t| {
                t.get("settings")
                    .cloned()
                    .unwrap_or(toml::Value::Table(toml::Table::new()))
            })
        };
        let (Some(allocator), Some(controller)) =
            (settings("force-allocator"), settings("contact-controller"))
        else {
            continue;
        };
        let allocator: force_allocator_node::AllocatorSettings =
            allocator.try_into().expect("the allocator's settings");
        let controller: contact_controller_node::ControllerSettings =
            controller.try_into().expect("the controller's settings");
        assert!(
            allocator.min_normal_force_n >= controller.task.touch_force_n,
            "{}: force-allocator min_normal_force_n {} < contact-controller task.touch_force_n {}",
            file.display(),
            allocator.min_normal_force_n,
            controller.task.touch_force_n
        );
        checked += 1;
    }
    assert!(checked >= 3, "{checked} configs run both");
}

#[test]
fn every_shipped_config_runs_to_success_as_a_user_runs_it() {
    let _serial = serial();
    let rerun = rerun_cli().expect(
        "the rerun CLI is needed to verify recordings: pip install rerun-sdk==0.36.3 (.ci/run installs it)",
    );
    // The default run's recording: config/replay.toml replays `dexpipe.rrd` of its working
    // directory, as a user's `dexpipe run` leaves it there.
    let kept = Scratch::new("config_default_recording");
    let mut default_recording = None;
    let mut files = configs();
    // The replay after the run it replays.
    files.sort_by_key(|f| f.ends_with("replay.toml"));
    for file in files {
        let name = file.file_stem().and_then(|s| s.to_str()).expect("name");
        let scratch = Scratch::new(&format!("config_{name}"));
        if name == "replay" {
            let recorded: &PathBuf = default_recording.as_ref().expect("pipeline.toml ran first");
            std::fs::copy(recorded, scratch.path.join("dexpipe.rrd")).expect("copy dexpipe.rrd");
        }
        // The longest shipped run is 21 s; starting on a busy 2-core machine takes a while.
        let run = run_config(&file, &scratch, name, Duration::from_secs(120));
        assert_eq!(run.code, 0, "{}:\n{}", file.display(), run.output);
        if name == "replay" {
            // Every recorded frame went through the extractor: none was skipped or lost.
            let replayed = run
                .output
                .lines()
                .find(|l| l.contains("dexpipe-recording: replayed"))
                .expect("the replay's report");
            assert!(
                replayed.contains("\"camera/frame\"") && !replayed.contains("not seen consumed"),
                "{replayed}"
            );
        }
        let rrd = run.rrd;
        if name == "pipeline" {
            let copy = kept.path.join("dexpipe.rrd");
            std::fs::copy(&rrd, &copy).expect("keep the default run's recording");
            default_recording = Some(copy);
        }
        let verify = Command::new(&rerun)
            .args(["rrd", "verify"])
            .arg(&rrd)
            .output()
            .expect("rerun rrd verify");
        assert!(
            verify.status.success(),
            "{}: the recording does not verify: {}",
            file.display(),
            String::from_utf8_lossy(&verify.stderr)
        );
    }
}

/// `config/hardware.toml` is `config/pipeline.toml` with the plant behind its protocol: the
/// `plant-simulator` table replaced by `plant-bridge` and the `fake-hand` device (whose `plant`
/// table is the simulator's settings, less `realtime`: a device keeps its own clock), the
/// plant's name in the other tables' dependencies, and the run's name; nothing else.
#[test]
fn the_hardware_config_differs_from_the_pipeline_only_in_the_plant() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../config");
    let read = |name: &str| -> toml::Table {
        std::fs::read_to_string(dir.join(name))
            .expect("read")
            .parse()
            .expect("TOML")
    };
    let (pipeline, hardware) = (read("pipeline.toml"), read("hardware.toml"));
    let table = |doc: &toml::Table, key: &str| doc.get(key).and_then(|v| v.as_table()).cloned();
    let without_name = |doc: &toml::Table| {
        let mut p = table(doc, "pipeline").expect("[pipeline]");
        p.remove("name");
        p
    };
    assert_eq!(without_name(&pipeline), without_name(&hardware));
    assert_eq!(table(&pipeline, "world"), table(&hardware, "world"));
    assert_eq!(table(&pipeline, "hand"), table(&hardware, "hand"));
    let keys: Vec<&String> = pipeline.keys().chain(hardware.keys()).collect();
    for key in keys {
        assert!(
            ["pipeline", "world", "hand", "processes"].contains(&key.as_str()),
            "an unexpected table [{key}]"
        );
    }
    let mut sim_processes = table(&pipeline, "processes").expect("processes");
    let mut hw_processes = table(&hardware, "processes").expect("processes");
    let simulator = sim_processes
        .remove("plant-simulator")
        .expect("the pipeline's plant");
    let bridge = hw_processes.remove("plant-bridge").expect("the bridge");
    let device = hw_processes.remove("fake-hand").expect("the fake hand");
    assert_eq!(bridge["binary"].as_str(), Some("plant-bridge"));
    assert_eq!(bridge["depends_on"], simulator["depends_on"]);
    assert_eq!(device["binary"].as_str(), Some("fake-hand"));
    // The fake hand simulates what the pipeline's plant simulates.
    let mut plant = simulator["settings"].as_table().expect("settings").clone();
    plant.remove("realtime");
    assert_eq!(device["settings"]["plant"].as_table(), Some(&plant));
    // Every other process table is the pipeline's, the plant renamed in the dependencies.
    let renamed = |mut t: toml::Value| {
        for key in ["depends_on", "stop_after"] {
            if let Some(list) = t.get_mut(key).and_then(|l| l.as_array_mut()) {
                for name in list.iter_mut() {
                    if name.as_str() == Some("plant-simulator") {
                        *name = toml::Value::String("plant-bridge".into());
                    }
                }
            }
        }
        t
    };
    let sim_others: toml::Table = sim_processes
        .into_iter()
        .map(|(k, v)| (k, renamed(v)))
        .collect();
    assert_eq!(sim_others, hw_processes);
    assert!(
        sim_others.len() >= 6,
        "the comparison covers the pipeline: {:?}",
        sim_others.keys().collect::<Vec<_>>()
    );
}
