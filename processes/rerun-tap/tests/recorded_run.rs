//! One default run, recorded, and what its recording gives back:
//! - replay is deterministic where the pipeline is: the recorded camera frames replayed into a
//!   fresh contour extractor under another prefix, as fast as it takes them, give one contour
//!   per frame, and point by point the contours the run's extractor extracted from the same
//!   frames (found in the recording by origin stamp);
//! - `dexpipe-recording summary` agrees with the supervisor's own summary of the run;
//! - a recorder SIGKILLed mid-run is restarted and continues the run's recording: the file
//!   reads back whole, from the run's start, and still summarises as the supervisor did.

use std::path::Path;
use std::time::Duration;

use dexpipe_tests::{ready_pid, send_signal, wait_until, Scratch};

use dexpipe_runtime::{admin, Transport};
use ipc_types::*;
use rerun_tap::raw;
use rerun_tap::recording::Recording;

#[test]
fn a_recorded_run_replays_its_contours_and_summarises_as_the_supervisor_did() {
    let _serial = dexpipe_tests::serial();
    let scratch = dexpipe_tests::Scratch::new("replay_determinism");
    // The default run, with a heartbeat timeout that a loaded test machine does not reach: a
    // recorder killed as silent continues the recording but loses what it had not written,
    // and the comparisons below need every frame's contour.
    let default = std::fs::read_to_string(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../../config/pipeline.toml"),
    )
    .expect("config/pipeline.toml");
    let patient = default.replace("heartbeat_timeout_s = 1.5", "heartbeat_timeout_s = 10.0");
    assert_ne!(
        patient, default,
        "config/pipeline.toml's heartbeat_timeout_s moved"
    );
    let config = scratch.write("pipeline.toml", &patient);
    let run = dexpipe_tests::run_config(
        &config,
        &scratch,
        "replay_determinism",
        Duration::from_secs(120),
    );
    assert_eq!(run.code, 0, "{}", run.output);
    let recording = Recording::read(&run.rrd).expect("the run's recording reads back");
    summary_agrees_with_the_supervisor(&run.rrd, &run.output);

    // The recorded contour of each recorded frame, by the frame's stamp (none when the run's
    // extractor skipped that frame for a newer one).
    let contours: Vec<Contour> = recording
        .stream(Contour::SERVICE.name)
        .iter()
        .map(|b| raw::decode_message(Contour::SERVICE.name, b).expect("a contour"))
        .collect();
    let expected: Vec<Option<Contour>> = recording
        .stream(CAMERA_FRAME.name)
        .iter()
        .map(|b| {
            let (frame, _) = raw::decode_frame(b).expect("a frame");
            contours
                .iter()
                .find(|c| c.header.origin_stamp_ns == frame.header.stamp_ns)
                .copied()
        })
        .collect();
    let with_contour = expected.iter().flatten().count();
    assert!(
        with_contour >= 3 && 2 * with_contour >= expected.len(),
        "{with_contour} of {} recorded frames have their recorded contour",
        expected.len()
    );
    assert!(expected
        .iter()
        .flatten()
        .any(|c| c.status == ContourStatus::Found.to_wire() && c.len > 0));

    // A fresh extractor with the default run's settings, under a prefix of its own.
    let prefix = dexpipe_tests::unique_prefix("replay_extract");
    let mut extractor = dexpipe_tests::NodeRun::start(
        dexpipe_tests::binary("contour-extraction")
            .to_str()
            .expect("path"),
        "contour-extraction",
        &prefix,
        // config/pipeline.toml's [processes.contour-extraction.settings].
        "threshold = \"otsu\"\npolarity = \"bright_object\"\nselection = \"largest\"\n\
         min_object_area_px2 = 16.0\n",
    );
    let mut got = Vec::new();
    {
        let transport = Transport::open("determinism-test", &prefix).expect("transport");
        let health = transport
            .health_subscriber("contour-extraction")
            .expect("health subscriber");
        let out = transport
            .subscriber::<Contour>()
            .expect("contour subscriber");
        extractor.wait_for("the extractor's first heartbeat", || {
            health.receive().map(|_| ())
        });
        let mut replay = std::process::Command::new(env!("CARGO_BIN_EXE_dexpipe-recording"))
            .args([
                "replay",
                run.rrd.to_str().expect("path"),
                "--prefix",
                &prefix,
                "--streams",
                CAMERA_FRAME.name,
                // Each frame once the extractor's contour of the one before is out: none is
                // skipped, however slow this build's extractor.
                "--as-fast-as-consumed",
            ])
            .stdin(std::process::Stdio::null())
            .stderr(std::process::Stdio::piped())
            .spawn()
            .expect("dexpipe-recording replay");
        // The contours are taken while the replay runs: a run has more frames than the
        // subscriber's buffer holds.
        let replayed = extractor.wait_for("the replay's end", || {
            while let Some(contour) = out.receive() {
                got.push(*contour);
            }
            replay.try_wait().expect("the replay's status")
        });
        let mut stderr = String::new();
        std::io::Read::read_to_string(
            &mut replay.stderr.take().expect("the replay's stderr"),
            &mut stderr,
        )
        .expect("the replay's stderr");
        assert!(replayed.success(), "{stderr}");
        assert!(!stderr.contains("not seen consumed"), "{stderr}");
        // The replayed frames are numbered from 1: a contour names its frame.
        let last = expected.len() as u64;
        extractor.wait_for("the contour of the last replayed frame", || {
            while let Some(contour) = out.receive() {
                got.push(*contour);
            }
            got.iter().any(|c| c.source_frame_seq == last).then_some(())
        });
    }
    extractor.stop_cleanly();
    admin::remove_unused_node_counter(&prefix);
    assert!(dexpipe_tests::leftovers(&prefix).is_empty());

    let mut compared = 0;
    for got in &got {
        let i = (got.source_frame_seq as usize).wrapping_sub(1);
        let Some(Some(want)) = expected.get(i) else {
            continue;
        };
        assert_eq!(got.status, want.status, "frame {i}");
        assert_eq!(
            got.points(),
            want.points(),
            "frame {i}: the contour's points"
        );
        assert_eq!(got.area_px2, want.area_px2, "frame {i}");
        assert_eq!(got.principal_axis_rad, want.principal_axis_rad, "frame {i}");
        compared += 1;
    }
    // Every replayed frame was extracted, so every recorded contour has its replayed twin.
    let mut seqs: Vec<u64> = got.iter().map(|c| c.source_frame_seq).collect();
    seqs.dedup();
    assert_eq!(
        seqs,
        (1..=expected.len() as u64).collect::<Vec<_>>(),
        "one contour per replayed frame, in order"
    );
    assert_eq!(
        compared, with_contour,
        "compared {compared} of {with_contour} contours"
    );
}

#[test]
fn a_killed_recorder_is_restarted_and_continues_the_run_s_recording() {
    let _serial = dexpipe_tests::serial();
    let scratch = Scratch::new("recorder_killed");
    let default = std::fs::read_to_string(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../../config/pipeline.toml"),
    )
    .expect("config/pipeline.toml");
    // The tap writes every 0.5 s, so that it has written a good part of the run when it is
    // killed; patient heartbeats, so that only the kill restarts it.
    let config = default
        .replace(
            "[processes.rerun-tap.settings]\n",
            "[processes.rerun-tap.settings]\nfile_batch_s = 0.5\n",
        )
        .replace("heartbeat_timeout_s = 1.5", "heartbeat_timeout_s = 10.0");
    assert!(config.contains("file_batch_s = 0.5") && config.contains("= 10.0"));
    let config = scratch.write("pipeline.toml", &config);
    let mut run = dexpipe_tests::start_config(&config, &scratch, "recorder_killed");
    let timeout = Duration::from_secs(60);
    let ready = run
        .sup
        .wait_for_line(timeout, |l| l.contains("rerun-tap is ready (pid "));
    let pid = ready_pid(&ready).expect("the tap's pid");
    let size = |rrd: &Path| std::fs::metadata(rrd).map_or(0, |m| m.len());
    wait_until(timeout, "the recording to pass 2 MB", || {
        size(&run.rrd) > 2_000_000
    });
    let killed_at = size(&run.rrd);
    send_signal(pid, libc::SIGKILL);
    run.sup.wait_for_line(timeout, |l| {
        l.contains(&format!("rerun-tap (pid {pid}) ended")) && l.contains("restarting")
    });
    let run = run.finish(Duration::from_secs(120));
    assert_eq!(run.code, 0, "{}", run.output);
    let (rrd, output) = (&run.rrd, &run.output);
    let log = std::fs::read_to_string(run.logs.join("rerun-tap.log")).unwrap_or_default();
    assert!(
        log.contains("continuing the recording after its first"),
        "the restarted tap's log:\n{log}"
    );

    // Whole, from the run's start (the plant's first states), and one recording: its summary
    // has the run's every phase in order and the tap's restart, as the supervisor saw them.
    let recording = Recording::read(rrd).expect("the continued recording reads back");
    assert!(
        size(rrd) > killed_at,
        "nothing was written after the restart"
    );
    let first_state = recording
        .stream(PlantState::SERVICE.name)
        .iter()
        .map(|b| {
            raw::decode_message::<PlantState>(PlantState::SERVICE.name, b)
                .expect("a plant state")
                .header
                .seq
        })
        .min()
        .expect("plant states");
    assert!(
        first_state < 100,
        "the recording begins at plant state {first_state}"
    );
    summary_agrees_with_the_supervisor(rrd, output);
    let restarts = output
        .lines()
        .map(|l| l.split_whitespace().collect::<Vec<_>>())
        .find(|cols| cols.first() == Some(&"rerun-tap") && cols.len() >= 8)
        .map(|cols| cols[2].to_string());
    assert_eq!(restarts.as_deref(), Some("1"), "{output}");
    if let Some(rerun) = dexpipe_tests::rerun_cli() {
        let out = std::process::Command::new(rerun)
            .args(["rrd", "verify", "--check-footers", "false"])
            .arg(rrd)
            .output()
            .expect("rerun rrd verify");
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
    }
}

/// The supervisor's summary lines (`dexpipe_supervisor::summary`) against the recording's.
fn summary_agrees_with_the_supervisor(rrd: &Path, supervisor: &str) {
    let (code, json, stderr) = dexpipe_tests::run_to_end(
        Path::new(env!("CARGO_BIN_EXE_dexpipe-recording")),
        &["summary", rrd.to_str().expect("path")],
    );
    assert_eq!(code, 0, "{stderr}");
    // `dexpipe recording-summary` runs it.
    let (code, via_dexpipe, stderr) = dexpipe_tests::run_to_end(
        &dexpipe_tests::binary("dexpipe"),
        &["recording-summary", rrd.to_str().expect("path")],
    );
    assert_eq!(code, 0, "{stderr}");
    assert_eq!(via_dexpipe, json);
    let summary: serde_json::Value = serde_json::from_str(&json).expect("JSON");
    let line = |start: &str| {
        supervisor
            .lines()
            .map(str::trim)
            .find_map(|l| l.strip_prefix(start))
            .unwrap_or_else(|| panic!("no `{start}` line in:\n{supervisor}"))
            .trim()
            .to_string()
    };
    let phases: Vec<&str> = summary["phases"]
        .as_array()
        .expect("phases")
        .iter()
        .map(|p| p["phase"].as_str().expect("a phase"))
        .collect();
    assert_eq!(phases.join(" -> "), line("task:     phases"), "{json}");
    let times: Vec<f64> = summary["phases"]
        .as_array()
        .expect("phases")
        .iter()
        .map(|p| p["at_s"].as_f64().expect("a time"))
        .collect();
    assert!(times.windows(2).all(|w| w[0] <= w[1]), "{json}");
    let end = summary["verdict"]["final_status"]
        .as_str()
        .expect("a verdict");
    assert!(
        line("object ").starts_with(&format!("{end} at the end")),
        "{json}\n{supervisor}"
    );
    let steps = summary["regrasp_steps_completed"].as_u64().expect("steps");
    if steps > 0 {
        assert_eq!(
            line("regrasp steps completed:"),
            steps.to_string(),
            "{json}"
        );
    }
    // Every process's restarts and drop counters, as in the supervisor's table.
    let processes = summary["processes"].as_object().expect("processes");
    assert!(processes.len() >= 7, "{json}");
    for (name, p) in processes {
        let row: Vec<&str> = supervisor
            .lines()
            .map(str::split_whitespace)
            .map(Iterator::collect::<Vec<_>>)
            .find(|cols| cols.first() == Some(&name.as_str()) && cols.len() >= 8)
            .unwrap_or_else(|| panic!("no row for {name} in:\n{supervisor}"));
        assert_eq!(row[2], p["restarts"].to_string(), "{name} restarts");
        // The tap stops last: its own final heartbeat is after the counters the supervisor saw.
        if name != "rerun-tap" {
            assert_eq!(row[5], p["invalid_in"].to_string(), "{name} invalid_in");
        }
    }
    let plant = &summary["streams"]["plant/state"];
    assert!(plant["messages"].as_u64().expect("count") > 0, "{json}");
    assert!(plant["rate_hz"].as_f64().expect("rate") > 0.0, "{json}");
}
