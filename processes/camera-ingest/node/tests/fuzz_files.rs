//! The file camera on truncated and corrupt images (issue 14, item 6): a frame directory
//! holds what a disk, a copy or a user left there, and every file is either a frame or a
//! logged, counted skip (`FileCamera::skipped`), never a panic; the good files around a bad
//! one are still frames. `PROPTEST_CASES` sets the cases (default 64).

use std::io::Cursor;
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::path::{Path, PathBuf};

use camera_ingest_node::{CameraSettings, FileCamera, SourceSetting};
use image::{GrayImage, ImageFormat, Luma};
use proptest::prelude::*;

/// A 64x48 frame of a bright disc, encoded as `format`.
fn encoded(format: ImageFormat) -> Vec<u8> {
    let image = GrayImage::from_fn(64, 48, |x, y| {
        let (dx, dy) = (x as f64 - 32.0, y as f64 - 24.0);
        Luma([if dx * dx + dy * dy < 200.0 { 200 } else { 40 }])
    });
    let mut bytes = Cursor::new(Vec::new());
    image.write_to(&mut bytes, format).expect("encodes");
    bytes.into_inner()
}

/// Damage done to an encoded image.
#[derive(Debug, Clone)]
struct Damage {
    /// Keep this fraction of the bytes (1: all).
    keep: f64,
    /// (position as a fraction of the length, new byte) pairs.
    flips: Vec<(f64, u8)>,
    /// Bytes of any value appended.
    tail: Vec<u8>,
}

fn damage() -> impl Strategy<Value = Damage> {
    (
        prop_oneof![Just(1.0), 0.0f64..1.0],
        prop::collection::vec((0.0f64..1.0, any::<u8>()), 0..12),
        prop::collection::vec(any::<u8>(), 0..64),
    )
        .prop_map(|(keep, flips, tail)| Damage { keep, flips, tail })
}

fn damaged(bytes: &[u8], d: &Damage) -> Vec<u8> {
    let mut out = bytes[..((bytes.len() as f64 * d.keep) as usize).min(bytes.len())].to_vec();
    let len = out.len();
    for &(at, byte) in &d.flips {
        if len > 0 {
            out[((len as f64 * at) as usize).min(len - 1)] = byte;
        }
    }
    out.extend_from_slice(&d.tail);
    out
}

struct Dir(PathBuf);

impl Dir {
    fn new(case: u64) -> Self {
        let dir =
            std::env::temp_dir().join(format!("dexpipe_fuzz_files_{}_{case}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).expect("scratch directory");
        Dir(dir)
    }
}

impl Drop for Dir {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

/// Reads every file of `dir` through the file camera: (frames, skipped), or the panic.
fn read_all(dir: &Path) -> Result<(u64, u64), String> {
    let read = catch_unwind(AssertUnwindSafe(|| {
        let settings = CameraSettings {
            source: SourceSetting::Files,
            directory: Some(dir.to_path_buf()),
            ..CameraSettings::default()
        };
        let mut camera = FileCamera::new(&settings).map_err(|e| e.to_string())?;
        let mut pixels = vec![0u8; camera.frame_bytes()];
        while let Some(frame) = camera.next_frame().map_err(|e| e.to_string())? {
            camera
                .copy_into(&frame, &mut pixels)
                .map_err(|e| e.to_string())?;
        }
        Ok::<_, String>((camera.frames(), camera.skipped()))
    }))
    .map_err(|payload| {
        payload
            .downcast_ref::<String>()
            .cloned()
            .or_else(|| payload.downcast_ref::<&str>().map(|s| s.to_string()))
            .unwrap_or_else(|| "a panic".into())
    });
    read.map_err(|panic| format!("panicked: {panic}"))?
}

proptest! {
    #![proptest_config(ProptestConfig {
        cases: std::env::var("PROPTEST_CASES").ok().and_then(|c| c.parse().ok()).unwrap_or(64),
        failure_persistence: None,
        ..ProptestConfig::default()
    })]

    #[test]
    fn damaged_frames_are_frames_or_counted_skips(
        png in damage(),
        jpeg in damage(),
        case in any::<u64>(),
    ) {
        let dir = Dir::new(case);
        let good_png = encoded(ImageFormat::Png);
        let good_jpeg = encoded(ImageFormat::Jpeg);
        // Name order: a good frame, the damaged ones, a good frame after them.
        std::fs::write(dir.0.join("0_good.png"), &good_png).expect("write");
        std::fs::write(dir.0.join("1_damaged.png"), damaged(&good_png, &png)).expect("write");
        std::fs::write(dir.0.join("2_damaged.jpg"), damaged(&good_jpeg, &jpeg)).expect("write");
        std::fs::write(dir.0.join("3_good.jpg"), &good_jpeg).expect("write");
        let (frames, skipped) = read_all(&dir.0).map_err(TestCaseError::fail)?;
        prop_assert_eq!(frames + skipped, 4, "every file is a frame or a counted skip");
        prop_assert!(frames >= 2, "the good files are frames: {} of 4", frames);
    }
}

/// The check above must be able to fail: a file cut to its first half is skipped and counted.
#[test]
fn a_truncated_file_is_a_counted_skip() {
    let dir = Dir::new(u64::MAX);
    let good = encoded(ImageFormat::Png);
    std::fs::write(dir.0.join("0_good.png"), &good).expect("write");
    std::fs::write(dir.0.join("1_cut.png"), &good[..good.len() / 2]).expect("write");
    std::fs::write(dir.0.join("2_empty.png"), b"").expect("write");
    std::fs::write(dir.0.join("3_text.jpg"), b"not a jpeg at all").expect("write");
    assert_eq!(read_all(&dir.0), Ok((1, 3)));
}
