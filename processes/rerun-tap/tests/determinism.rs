//! Replay is deterministic where the pipeline is: a default run is recorded, its recorded
//! camera frames are replayed into a fresh contour extractor under another prefix, and every
//! contour it extracts equals, point by point, the one the run's extractor extracted from the
//! same frame (found in the recording by its origin stamp).

use std::path::Path;
use std::time::Duration;

use dexpipe_runtime::{admin, Transport};
use ipc_types::*;
use rerun_tap::raw;
use rerun_tap::recording::Recording;

#[test]
fn replayed_frames_give_the_recorded_contours_point_by_point() {
    let _serial = dexpipe_tests::serial();
    let scratch = dexpipe_tests::Scratch::new("replay_determinism");
    let config = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../config/pipeline.toml");
    let run = dexpipe_tests::run_config(
        &config,
        &scratch,
        "replay_determinism",
        Duration::from_secs(120),
    );
    assert_eq!(run.code, 0, "{}", run.output);
    let recording = Recording::read(&run.rrd).expect("the run's recording reads back");

    // The recorded contour of each recorded frame, by the frame's stamp.
    let contours: Vec<Contour> = recording
        .stream(Contour::SERVICE.name)
        .iter()
        .map(|b| raw::decode_message(Contour::SERVICE.name, b).expect("a contour"))
        .collect();
    let expected: Vec<Contour> = recording
        .stream(CAMERA_FRAME.name)
        .iter()
        .map(|b| {
            let (frame, _) = raw::decode_frame(b).expect("a frame");
            *contours
                .iter()
                .find(|c| c.header.origin_stamp_ns == frame.header.stamp_ns)
                .expect("the run extracted a contour from every recorded frame")
        })
        .collect();
    assert!(
        expected.len() >= 3,
        "only {} frames recorded",
        expected.len()
    );
    assert!(expected
        .iter()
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
        let (code, _, stderr) = dexpipe_tests::run_to_end(
            Path::new(env!("CARGO_BIN_EXE_dexpipe-recording")),
            &[
                "replay",
                run.rrd.to_str().expect("path"),
                "--prefix",
                &prefix,
                "--streams",
                CAMERA_FRAME.name,
                "--speed",
                "4",
            ],
        );
        assert_eq!(code, 0, "{stderr}");
        extractor.wait_for("a contour per replayed frame", || {
            while let Some(contour) = out.receive() {
                got.push(*contour);
            }
            (got.len() >= expected.len()).then_some(())
        });
    }
    extractor.stop_cleanly();
    admin::remove_unused_node_counter(&prefix);
    assert!(dexpipe_tests::leftovers(&prefix).is_empty());

    assert_eq!(got.len(), expected.len());
    for (i, (got, want)) in got.iter().zip(&expected).enumerate() {
        assert_eq!(got.status, want.status, "frame {i}");
        assert_eq!(
            got.points(),
            want.points(),
            "frame {i}: the contour's points"
        );
        assert_eq!(got.area_px2, want.area_px2, "frame {i}");
        assert_eq!(got.principal_axis_rad, want.principal_axis_rad, "frame {i}");
    }
}
