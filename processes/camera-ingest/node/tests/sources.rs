//! The camera sources without IPC: synthetic and file frames made into a plain `Vec<u8>`, the
//! way the run loop makes them into the loaned shared-memory slice (`next_frame`, then
//! `render_into` / `copy_into`). An integration test of its own so that it can install a
//! logger for the whole binary and see a skipped file logged.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::path::{Path, PathBuf};
use std::sync::Mutex;

use camera_ingest::{
    image_from_plane, transform_from_isometry, CameraError, Renderer, ScriptedPath,
};
use camera_ingest_node::{
    scene, CameraSettings, FileCamera, PoseSetting, SourceSetting, SyntheticCamera,
};
use dexpipe_world::World;
use ipc_types::PixelFormat;

/// Keeps every log record of this test binary.
struct Captured;

static RECORDS: Mutex<Vec<String>> = Mutex::new(Vec::new());
static LOGGER: Captured = Captured;

impl log::Log for Captured {
    fn enabled(&self, _: &log::Metadata<'_>) -> bool {
        true
    }
    fn log(&self, record: &log::Record<'_>) {
        if let Ok(mut records) = RECORDS.lock() {
            records.push(format!("{} {}", record.level(), record.args()));
        }
    }
    fn flush(&self) {}
}

/// Installs the capturing logger (the first test to call it does; later calls find it).
fn capture_logs() {
    let _ = log::set_logger(&LOGGER);
    log::set_max_level(log::LevelFilter::Trace);
}

/// A directory of its own under the system's temporary directory, removed on drop.
struct TempDir(PathBuf);

impl TempDir {
    fn new(name: &str) -> Self {
        let dir = std::env::temp_dir().join(format!(
            "dexpipe-camera-sources-{}-{name}",
            std::process::id()
        ));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        TempDir(dir)
    }
    fn path(&self) -> &Path {
        &self.0
    }
}

impl Drop for TempDir {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

fn scripted() -> CameraSettings {
    CameraSettings {
        camera_pose: PoseSetting::Scripted,
        ..CameraSettings::default()
    }
}

/// Frame `frame_seq` at `t_s` of the scripted path, rendered by a renderer of its own.
fn reference_render(settings: &CameraSettings, t_s: f64, frame_seq: u64) -> Vec<u8> {
    let mut renderer = Renderer::new(
        settings.synthetic_intrinsics().unwrap(),
        settings.render_options().unwrap(),
    )
    .unwrap();
    let layout = renderer.packed_layout();
    let mut out = vec![0u8; layout.stride * layout.height];
    let pose = ScriptedPath::default_approach()
        .world_from_camera_at(t_s)
        .unwrap();
    renderer
        .render_into(
            &scene(&World::default()).unwrap(),
            &pose,
            frame_seq,
            &mut out,
            layout,
        )
        .unwrap();
    out
}

/// Hands `write` a slice one byte shorter than `payload_len`: a layout error, and not a byte
/// written.
fn assert_a_short_slice_is_refused(
    payload_len: usize,
    write: impl FnOnce(&mut [u8]) -> Result<(), CameraError>,
) {
    let mut short = vec![7u8; payload_len - 1];
    assert!(matches!(write(&mut short), Err(CameraError::Layout(_))));
    assert!(short.iter().all(|&p| p == 7), "bytes were written");
}

#[test]
fn scripted_frames_render_into_a_vec_as_the_renderer_draws_them() {
    let settings = scripted();
    let mut camera = SyntheticCamera::new(&settings, &World::default()).unwrap();
    let pose = ScriptedPath::default_approach()
        .world_from_camera_at(0.0)
        .unwrap();
    let frame = camera.next_frame(None).unwrap().expect("a scripted pose");
    let h = *frame.header();
    assert_eq!((h.width_px, h.height_px, h.stride_bytes), (640, 480, 640));
    assert_eq!(h.format, PixelFormat::Mono8.to_wire());
    assert_eq!((h.has_world_from_camera, h.has_image_from_plane), (1, 1));
    assert_eq!(h.world_from_camera, transform_from_isometry(&pose).rows());
    let intrinsics = settings.synthetic_intrinsics().unwrap();
    assert_eq!(
        h.image_from_plane,
        image_from_plane(&intrinsics, &pose).rows()
    );
    assert_eq!(camera.frames(), 0, "described, not yet made");

    let mut pixels = vec![0u8; h.payload_len()];
    camera.render_into(&frame, &mut pixels).unwrap();
    assert_eq!(camera.frames(), 1);
    assert_eq!(pixels, reference_render(&settings, 0.0, 1));
    let written = camera.last_written().unwrap();
    assert_eq!(
        (written.addr, written.len),
        (pixels.as_ptr() as usize, pixels.len())
    );
    assert!(
        pixels.iter().filter(|&&p| p > 150).count() > 1000,
        "the object is in view"
    );

    // The second frame is seen from the path at 1 / rate_hz, with frame 2's noise.
    let frame = camera.next_frame(None).unwrap().unwrap();
    camera.render_into(&frame, &mut pixels).unwrap();
    assert_eq!(camera.frames(), 2);
    assert_eq!(
        pixels,
        reference_render(&settings, 1.0 / settings.rate_hz, 2)
    );
}

#[test]
fn eye_in_hand_makes_no_frame_before_the_first_plant_pose() {
    let settings = CameraSettings::default();
    assert_eq!(settings.camera_pose, PoseSetting::Plant);
    let mut camera = SyntheticCamera::new(&settings, &World::default()).unwrap();
    assert!(camera.next_frame(None).unwrap().is_none());
    assert_eq!(camera.frames(), 0);
    let pose = camera_ingest::look_at([0.02, 0.01, 0.4], [0.0, 0.0, 0.0], 0.2).unwrap();
    let frame = camera
        .next_frame(Some(&pose))
        .unwrap()
        .expect("a plant pose");
    assert_eq!(frame.world_from_camera(), &pose);
    assert_eq!(
        frame.header().world_from_camera,
        transform_from_isometry(&pose).rows()
    );
    let mut pixels = vec![0u8; frame.header().payload_len()];
    camera.render_into(&frame, &mut pixels).unwrap();
    assert_eq!(camera.frames(), 1);
    assert!(pixels.iter().filter(|&&p| p > 150).count() > 1000);
}

#[test]
fn a_failed_render_makes_no_frame_and_writes_nothing() {
    let settings = scripted();
    let mut camera = SyntheticCamera::new(&settings, &World::default()).unwrap();
    // A pose that is not finite: no frame is described, so the loop loans nothing.
    let eye_in_hand = SyntheticCamera::new(&CameraSettings::default(), &World::default()).unwrap();
    let nan = nalgebra::Isometry3::translation(f64::NAN, 0.0, 0.0);
    assert!(matches!(
        eye_in_hand.next_frame(Some(&nan)),
        Err(camera_ingest_node::NodeError::Camera(CameraError::Pose(_)))
    ));
    assert_eq!(eye_in_hand.frames(), 0);

    // A slice too short for the frame: an error, not a byte written, nothing counted.
    let frame = camera.next_frame(None).unwrap().unwrap();
    assert_a_short_slice_is_refused(frame.header().payload_len(), |short| {
        camera.render_into(&frame, short)
    });
    assert_eq!(camera.frames(), 0);
    assert!(camera.last_written().is_none());

    // The failure used up nothing: the next frame is still frame 1 at t = 0.
    let frame = camera.next_frame(None).unwrap().unwrap();
    let mut pixels = vec![0u8; frame.header().payload_len()];
    camera.render_into(&frame, &mut pixels).unwrap();
    assert_eq!(pixels, reference_render(&settings, 0.0, 1));
}

/// A grey image whose every pixel depends on its position and on `salt`.
fn pattern(width: u32, height: u32, salt: u32) -> image::GrayImage {
    image::GrayImage::from_fn(width, height, |x, y| {
        image::Luma([((x * 7 + y * 13 + salt) % 251) as u8])
    })
}

#[test]
fn file_frames_copy_the_pngs_and_a_corrupt_file_is_skipped_and_logged() {
    capture_logs();
    let dir = TempDir::new("files");
    let first = pattern(320, 240, 0);
    let last = pattern(400, 300, 99);
    first.save(dir.path().join("a.png")).unwrap();
    std::fs::write(dir.path().join("b.png"), b"not a png at all").unwrap();
    last.save(dir.path().join("c.png")).unwrap();
    let settings = CameraSettings {
        source: SourceSetting::Files,
        directory: Some(dir.path().to_path_buf()),
        ..CameraSettings::default()
    };
    settings.validate(&World::default()).unwrap();
    let mut camera = FileCamera::new(&settings).unwrap();
    // Sized for the largest readable file.
    assert_eq!(camera.frame_bytes(), 400 * 300);

    let frame = camera.next_frame().unwrap().expect("a.png");
    assert_eq!(frame.name(), "a.png");
    let h = *frame.header();
    assert_eq!((h.width_px, h.height_px, h.stride_bytes), (320, 240, 320));
    assert_eq!(h.format, PixelFormat::Mono8.to_wire());
    assert_eq!((h.has_world_from_camera, h.has_image_from_plane), (0, 0));
    assert_eq!(h.intrinsics, settings.file_intrinsics(320, 240).unwrap());
    let mut pixels = vec![0u8; h.payload_len()];
    camera.copy_into(&frame, &mut pixels).unwrap();
    assert_eq!(pixels, first.as_raw().as_slice());
    assert_eq!(camera.frames(), 1);

    // b.png is skipped on the way to c.png, and said so.
    let frame = camera.next_frame().unwrap().expect("c.png");
    assert_eq!(frame.name(), "c.png");
    assert_eq!(camera.skipped(), 1);
    let logged = RECORDS.lock().unwrap().clone();
    assert!(
        logged
            .iter()
            .any(|r| r.starts_with("ERROR") && r.contains("b.png")),
        "{logged:?}"
    );
    // A slice too short: an error, nothing written or counted.
    assert_a_short_slice_is_refused(frame.header().payload_len(), |short| {
        camera.copy_into(&frame, short)
    });
    assert_eq!(camera.frames(), 1);
    let mut pixels = vec![0u8; frame.header().payload_len()];
    camera.copy_into(&frame, &mut pixels).unwrap();
    assert_eq!(pixels, last.as_raw().as_slice());
    assert_eq!(camera.frames(), 2);

    // Not looping: the directory is exhausted.
    assert!(camera.next_frame().unwrap().is_none());
    assert_eq!((camera.frames(), camera.skipped()), (2, 1));
}
