//! Camera frames to contours to tracked grasps through the supervisor: camera-ingest
//! (synthetic, scripted pose, or a frame directory) -> contour-extraction (-> grasp-tracker),
//! observed by a probe on the run's prefix.
//!
//! The supervisor starts contour-extraction before camera-ingest (`depends_on`), so the
//! extractor subscribes before the first frame. The probe can only join once the run has
//! started (the supervisor refuses a prefix in use), so it may miss the first frames; what it
//! sees still proves that no frame is skipped: the extractor's contour `header.seq` counts its
//! publications, so a contour with `header.seq == source_frame_seq == s` says that exactly one
//! contour was published for each of the frames 1..=s, in order.

#![allow(clippy::unwrap_used)]

use std::path::Path;
use std::time::{Duration, Instant};

use dexpipe_runtime::{Transport, Waiter, Woken};
use dexpipe_tests::*;
use ipc_types::{Contour, ContourStatus, TrackMethod, TrackStatus, TrackedGrasp};

const RUN_TIMEOUT: Duration = Duration::from_secs(20);

fn config(camera_settings: &str) -> String {
    config_with(camera_settings, "", "")
}

/// The vision pipeline with `extra` processes, which the camera also waits for (`after`,
/// e.g. `, "grasp-tracker"`).
fn config_with(camera_settings: &str, extra: &str, after: &str) -> String {
    format!(
        r#"
[pipeline]
name = "vision"
grace_period_s = 3.0
{extra}
[processes.contour-extraction]
binary = "contour-extraction"
restart = "never"
stop_after = ["camera-ingest"]
[processes.contour-extraction.settings]
threshold = "otsu"
selection = "largest"

[processes.camera-ingest]
binary = "camera-ingest"
source = true
restart = "never"
depends_on = ["contour-extraction"{after}]
[processes.camera-ingest.settings]
{camera_settings}
"#
    )
}

/// A frame as the probe saw it.
#[derive(Debug, Clone)]
struct SeenFrame {
    seq: u64,
    width: u32,
    height: u32,
    has_geometry: bool,
    pixels: Option<Vec<u8>>,
}

/// What the probe collected.
#[derive(Debug, Default)]
struct Seen {
    frames: Vec<SeenFrame>,
    contours: Vec<Contour>,
    tracked: Vec<TrackedGrasp>,
}

/// Runs the pipeline of `cfg` under `prefix` and collects what the probe sees until
/// `expected` frames and contours (and, with `tracking`, tracked grasps) arrived and the
/// supervisor exited. Returns the exit code and the console.
fn run_and_probe(
    scratch: &Scratch,
    prefix: &str,
    cfg: &str,
    expected: usize,
    keep_pixels: bool,
    tracking: bool,
) -> (Seen, i32, String) {
    let cfg = scratch.write("run.toml", cfg);
    let logs = scratch.path.join("logs");
    let mut seen = Seen::default();
    let code;
    let output;
    {
        let mut sup = Supervisor::start(&[
            "run",
            cfg.to_str().unwrap(),
            "--prefix",
            prefix,
            "--log-dir",
            logs.to_str().unwrap(),
        ]);
        // The supervisor refuses a prefix that live processes use, so the probe joins once the
        // run has started: when the extractor is ready, just before the camera starts.
        sup.wait_for_line(RUN_TIMEOUT, |l| l.contains("contour-extraction is ready"));
        let probe = Transport::open("test-probe", prefix).unwrap();
        let frames = probe.frame_subscriber().unwrap();
        let contours = probe.subscriber::<Contour>().unwrap();
        let tracked = probe.subscriber::<TrackedGrasp>().unwrap();
        let waiter = Waiter::new().unwrap();
        let on_frame = waiter.attach(&frames).unwrap();
        let on_contour = waiter.attach(&contours).unwrap();
        let on_tracked = waiter.attach(&tracked).unwrap();
        let expected_tracked = if tracking { expected } else { 0 };
        let mut woken = Woken::default();
        let deadline = Instant::now() + RUN_TIMEOUT;
        let mut exited = None;
        while Instant::now() < deadline {
            let _ = waiter.wait(Duration::from_millis(50), &mut woken).unwrap();
            if woken.fired(&on_frame) || woken.is_empty() {
                while let Some(frame) = frames.receive() {
                    let h = frame.header();
                    seen.frames.push(SeenFrame {
                        seq: h.header.seq,
                        width: h.width_px,
                        height: h.height_px,
                        has_geometry: h.has_world_from_camera == 1 && h.has_image_from_plane == 1,
                        pixels: keep_pixels.then(|| frame.pixels().to_vec()),
                    });
                }
            }
            if woken.fired(&on_contour) || woken.is_empty() {
                while let Some(contour) = contours.receive() {
                    seen.contours.push(*contour);
                }
            }
            if woken.fired(&on_tracked) || woken.is_empty() {
                while let Some(grasp) = tracked.receive() {
                    seen.tracked.push(*grasp);
                }
            }
            if exited.is_none() {
                exited = sup.child.try_wait().unwrap();
            }
            let complete = seen.frames.len() >= expected
                && seen.contours.len() >= expected
                && seen.tracked.len() >= expected_tracked;
            if exited.is_some() {
                if !complete {
                    // Give late samples a last look, then stop waiting.
                    while let Some(contour) = contours.receive() {
                        seen.contours.push(*contour);
                    }
                    while let Some(grasp) = tracked.receive() {
                        seen.tracked.push(*grasp);
                    }
                }
                break;
            }
        }
        code = sup.wait_exit(RUN_TIMEOUT);
        output = sup.output();
    }
    // The probe outlived the supervisor, so the prefix's node counter (iceoryx2 keeps it until
    // no live node uses the prefix) is the test's to remove, as the supervisor does at exit.
    dexpipe_runtime::admin::remove_stale_resources(prefix).unwrap();
    (seen, code, output)
}

fn log_of(logs: &Path, process: &str) -> String {
    std::fs::read_to_string(logs.join(format!("{process}.log"))).unwrap_or_default()
}

/// The frames the probe saw are consecutive and end at frame `n` (the camera's last); the
/// contours are consecutive, end at frame `n`, cover every frame seen, and each has
/// `header.seq == source_frame_seq`: the extractor published exactly one contour per frame
/// from frame 1 on, none skipped, none twice. Returns the first frame seq seen.
fn assert_every_frame_has_its_contour(seen: &Seen, n: u64, width: u32, height: u32) -> u64 {
    let frame_seqs: Vec<u64> = seen.frames.iter().map(|f| f.seq).collect();
    let first = *frame_seqs.first().expect("the probe saw no frame");
    assert_eq!(
        frame_seqs,
        (first..=n).collect::<Vec<_>>(),
        "frames seen by the probe"
    );
    // The probe joined before most of the run: the check covers most frames directly.
    assert!(
        first <= 1 + n / 4,
        "the probe joined late, at frame {first} of {n}"
    );
    assert!(seen
        .frames
        .iter()
        .all(|f| f.width == width && f.height == height));
    let contour_seqs: Vec<u64> = seen.contours.iter().map(|c| c.source_frame_seq).collect();
    let c0 = *contour_seqs.first().expect("the probe saw no contour");
    assert!(
        c0 <= first,
        "contour of frame {c0} first, frame {first} seen first"
    );
    assert_eq!(
        contour_seqs,
        (c0..=n).collect::<Vec<_>>(),
        "one contour per frame, in order, none skipped"
    );
    for c in &seen.contours {
        c.validate().unwrap();
        assert_eq!(
            c.header.seq, c.source_frame_seq,
            "contours published before frame {}",
            c.source_frame_seq
        );
        assert_eq!((c.image_width_px, c.image_height_px), (width, height));
    }
    first
}

fn synthetic_run(name: &str, width: u32, height: u32, rate_hz: f64, frames: u64) {
    let _serial = serial();
    let scratch = Scratch::new(name);
    let prefix = unique_prefix(name);
    let cfg = config(&format!(
        "source = \"synthetic\"\ncamera_pose = \"scripted\"\nwidth_px = {width}\nheight_px = {height}\nrate_hz = {rate_hz}\nframe_count = {frames}\n[processes.camera-ingest.settings.render]\nnoise_sigma_grey = 2.0"
    ));
    let (seen, code, output) =
        run_and_probe(&scratch, &prefix, &cfg, frames as usize, false, false);
    assert_eq!(code, 0, "the run failed:\n{output}");
    assert!(output.contains("every source finished"), "{output}");
    assert_every_frame_has_its_contour(&seen, frames, width, height);
    assert!(seen.frames.iter().all(|f| f.has_geometry));
    for c in &seen.contours {
        assert_eq!(c.status, ContourStatus::Found.to_wire(), "{c:?}");
        assert!(c.len > 20 && c.area_px2 > 100.0);
        assert_eq!(c.has_image_from_plane, 1);
        let [cx, cy] = c.centroid_px;
        assert!(cx > 0.0 && cx < f64::from(width) && cy > 0.0 && cy < f64::from(height));
    }
    // The scripted approach moves the camera closer: the object grows.
    let (first, last) = (&seen.contours[0], &seen.contours[seen.contours.len() - 1]);
    assert!(
        last.area_px2 > first.area_px2,
        "{} -> {}",
        first.area_px2,
        last.area_px2
    );
    let logs = scratch.path.join("logs");
    assert!(
        !log_of(&logs, "camera-ingest").contains("ERROR"),
        "{}",
        log_of(&logs, "camera-ingest")
    );
    assert!(
        leftovers(&prefix).is_empty(),
        "left: {:?}",
        leftovers(&prefix)
    );
}

#[test]
fn every_frame_at_640x480_30hz_gets_its_contour() {
    synthetic_run("vision_vga", 640, 480, 30.0, 90);
}

/// At 1920x1080 the debug build is slow: the workspace crates are not optimised in the dev
/// profile, and on this loaded 2-core machine the renderer alone takes about 0.25 s per
/// 1080p frame (about 4 frames/s were reached when asked for 30 Hz). So this runs at 4 Hz;
/// the release renderer takes 15-30 ms per 1080p frame (camera-ingest README benchmark).
#[test]
fn every_frame_at_1920x1080_gets_its_contour() {
    synthetic_run("vision_1080p", 1920, 1080, 4.0, 16);
}

/// The L bracket on the scripted oblique approach (tilt, roll, descent: 6 DoF), tracked by the
/// homography: one `grasp/tracked` per contour, in order, synthesised on the first and
/// translated on every later one, on the object's contour.
#[test]
fn every_contour_gets_its_tracked_grasp() {
    let _serial = serial();
    let scratch = Scratch::new("vision_tracked");
    let prefix = unique_prefix("vision_tracked");
    let frames = 60;
    let tracker = r#"
[processes.grasp-tracker]
binary = "grasp-tracker"
restart = "never"
stop_after = ["contour-extraction"]
[processes.grasp-tracker.settings]
method = "homography"
[world.object]
shape = { kind = "l_bracket" }
[hand]
fingers = 2
"#;
    let cfg = config_with(
        &format!(
            "source = \"synthetic\"\ncamera_pose = \"scripted\"\nrate_hz = 20.0\nframe_count = {frames}\n[processes.camera-ingest.settings.render]\nnoise_sigma_grey = 2.0"
        ),
        tracker,
        r#", "grasp-tracker""#,
    );
    let (seen, code, output) = run_and_probe(&scratch, &prefix, &cfg, frames as usize, false, true);
    assert_eq!(code, 0, "the run failed:\n{output}");
    // Shutdown follows the data flow (the camera has finished by itself): the tracker is
    // stopped after the extractor has exited, so the last contour's grasp is not lost.
    assert!(
        output.contains("stopped:  contour-extraction -> grasp-tracker\n"),
        "{output}"
    );
    assert_every_frame_has_its_contour(&seen, frames, 640, 480);
    // The tracker subscribed before the first frame, so its n-th grasp is for contour n.
    let seqs: Vec<u64> = seen.tracked.iter().map(|t| t.contour_seq).collect();
    let t0 = *seqs.first().expect("no grasp/tracked seen");
    assert_eq!(
        seqs,
        (t0..=frames).collect::<Vec<_>>(),
        "one grasp per contour, in order"
    );
    let by_seq = |s: u64| seen.contours.iter().find(|c| c.header.seq == s);
    for t in &seen.tracked {
        t.validate().unwrap();
        assert_eq!(t.header.seq, t.contour_seq);
        assert_eq!(t.method, TrackMethod::Homography.to_wire());
        let expected = if t.contour_seq == 1 {
            TrackStatus::Synthesised
        } else {
            TrackStatus::Translated
        };
        assert_eq!(
            t.status,
            expected.to_wire(),
            "contour {}: {t:?}",
            t.contour_seq
        );
        assert_eq!(t.num_points, 2);
        assert_eq!(t.has_plane_points, 1);
        assert!(t.compute_ns > 0);
        // The points lie on the contour they were tracked on.
        if let Some(c) = by_seq(t.contour_seq) {
            for p in &t.image_points_px[..2] {
                let d = c
                    .points()
                    .iter()
                    .map(|q| (f64::from(q[0]) - p[0]).hypot(f64::from(q[1]) - p[1]))
                    .fold(f64::MAX, f64::min);
                assert!(
                    d < 1.5,
                    "contour {}: point {p:?} is {d} px off",
                    t.contour_seq
                );
            }
        }
    }
    let log = log_of(&scratch.path.join("logs"), "grasp-tracker");
    assert!(!log.contains("ERROR"), "{log}");
    assert!(
        leftovers(&prefix).is_empty(),
        "left: {:?}",
        leftovers(&prefix)
    );
}

/// A grey test frame: a bright rectangle at a position that depends on `k`.
fn test_frame(k: u32) -> image::GrayImage {
    image::GrayImage::from_fn(320, 240, |x, y| {
        let x0 = 40 + 30 * k;
        let inside = (x0..x0 + 60).contains(&x) && (80..160).contains(&y);
        image::Luma([if inside { 210 } else { 30 }])
    })
}

#[test]
fn the_file_source_skips_a_corrupt_file_logs_it_and_finishes() {
    let _serial = serial();
    let scratch = Scratch::new("vision_files");
    let prefix = unique_prefix("vision_files");
    let dir = scratch.path.join("frames");
    std::fs::create_dir_all(&dir).unwrap();
    let mut expected = Vec::new();
    for (k, name) in ["f0.png", "f1.png", "f3.png", "f4.png"].iter().enumerate() {
        let img = test_frame(k as u32);
        img.save(dir.join(name)).unwrap();
        expected.push(img);
    }
    std::fs::write(
        dir.join("f2_corrupt.png"),
        b"\x89PNG\r\n\x1a\nthis is no png at all",
    )
    .unwrap();
    let cfg = config(&format!(
        "source = \"files\"\ndirectory = \"{}\"\nrate_hz = 10.0\nlooping = false",
        dir.display()
    ));
    let (seen, code, output) = run_and_probe(&scratch, &prefix, &cfg, 4, true, false);
    assert_eq!(code, 0, "the run failed:\n{output}");
    assert!(output.contains("every source finished"), "{output}");
    // At 10 Hz the probe joins before the first frame.
    assert_eq!(assert_every_frame_has_its_contour(&seen, 4, 320, 240), 1);
    for frame in &seen.frames {
        let img = &expected[frame.seq as usize - 1];
        assert_eq!(
            frame.pixels.as_deref(),
            Some(img.as_raw().as_slice()),
            "frame {} is not its file's image",
            frame.seq
        );
        assert!(!frame.has_geometry);
    }
    for c in &seen.contours {
        assert_eq!(c.status, ContourStatus::Found.to_wire());
        // The rectangle's border polygon runs through the border pixel centres.
        let x0 = 40.0 + 30.0 * (c.source_frame_seq - 1) as f64;
        assert_eq!(c.area_px2, 59.0 * 79.0);
        assert_eq!(c.centroid_px, [x0 + 29.5, 119.5]);
        assert_eq!(c.has_image_from_plane, 0);
    }
    let log = log_of(&scratch.path.join("logs"), "camera-ingest");
    assert!(
        log.contains("ERROR") && log.contains("f2_corrupt.png"),
        "the corrupt file is not reported in the log:\n{log}"
    );
    assert!(
        leftovers(&prefix).is_empty(),
        "left: {:?}",
        leftovers(&prefix)
    );
}
