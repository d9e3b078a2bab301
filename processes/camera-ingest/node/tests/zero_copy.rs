//! Zero copy from the renderer to the extractor, shown in one process.
//!
//! What this shows, and how: the camera node's [`SyntheticCamera::publish`] renders each frame
//! ([`SyntheticCamera::render_into`]) into the `&mut [u8]` that `FramePublisher::publish`
//! hands it (the loaned shared-memory slice), and records the address it wrote to; the
//! extractor node's [`process_latest`] runs the extractor on `Frame::pixels()` (a `&[u8]`
//! borrowed from the received sample) and records the address it read from. Here both nodes
//! live in one process on two iceoryx2 nodes (two `Transport`s), so both addresses can be
//! looked up in this process's `/proc/self/maps`:
//!
//! 1. both lie inside a mapping of a shared-memory file under `/dev/shm` of this run's prefix
//!    (so neither is a heap buffer), and they are the same byte of the same file (same device,
//!    inode and file offset): the bytes the renderer wrote are the bytes the extractor read.
//!    When iceoryx2 maps the segment once for the process, the two addresses are also equal;
//!    when the subscriber maps it a second time they differ, but the file offset is the
//!    identity that matters across processes too;
//! 2. a counting global allocator sees no allocation of frame size or more on the whole path
//!    (render, publish, receive, extract, publish the contour) once the extractor's scratch
//!    has been sized by a first frame: no intermediate frame buffer exists;
//! 3. the contour published carries the frame's seq and is the contour of a reference render
//!    of the same frame into a private buffer (the bytes read are the renderer's output).

#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::sync::atomic::{AtomicUsize, Ordering};

use camera_ingest::{RenderOptions, Renderer, Scene, ScriptedPath};
use camera_ingest_node::{scene, CameraSettings, PoseSetting, SyntheticCamera};
use contour_extraction::{ContourExtractor, ExtractorConfig, ObjectStatus};
use contour_extraction_node::{process_latest, ExtractorNode};
use dexpipe_runtime::Transport;
use dexpipe_world::World;
use ipc_types::{Contour, ContourStatus};

/// Counts allocations of at least `LARGE` bytes made on a thread while its `COUNTING` is set.
///
/// The flag is per thread: the other test of this binary runs beside this one and renders
/// frames of its own, which are not on the path measured here.
struct CountingAlloc;

thread_local! {
    static COUNTING: Cell<bool> = const { Cell::new(false) };
}
static LARGE: AtomicUsize = AtomicUsize::new(usize::MAX);
static LARGE_ALLOCS: AtomicUsize = AtomicUsize::new(0);

// SAFETY: forwards to the system allocator; the counters are atomics.
unsafe impl GlobalAlloc for CountingAlloc {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        if counting() && layout.size() >= LARGE.load(Ordering::Relaxed) {
            LARGE_ALLOCS.fetch_add(1, Ordering::Relaxed);
        }
        // SAFETY: same contract as the caller's.
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: same contract as the caller's.
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        if counting() && new_size >= LARGE.load(Ordering::Relaxed) {
            LARGE_ALLOCS.fetch_add(1, Ordering::Relaxed);
        }
        // SAFETY: same contract as the caller's.
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

/// This thread's flag; false while the thread-local is torn down.
fn counting() -> bool {
    COUNTING.try_with(Cell::get).unwrap_or(false)
}

#[global_allocator]
static ALLOC: CountingAlloc = CountingAlloc;

/// Where an address lies: the mapped file, its device and inode, and the offset in the file.
#[derive(Debug, Clone, PartialEq, Eq)]
struct FileByte {
    path: String,
    device: String,
    inode: u64,
    offset: u64,
}

fn locate(addr: usize) -> Option<FileByte> {
    let maps = std::fs::read_to_string("/proc/self/maps").expect("read /proc/self/maps");
    maps.lines().find_map(|line| {
        let mut fields = line.split_whitespace();
        let range = fields.next()?;
        let _perms = fields.next()?;
        let offset = u64::from_str_radix(fields.next()?, 16).ok()?;
        let device = fields.next()?.to_string();
        let inode: u64 = fields.next()?.parse().ok()?;
        let path = fields.collect::<Vec<_>>().join(" ");
        let (start, end) = range.split_once('-')?;
        let start = usize::from_str_radix(start, 16).ok()?;
        let end = usize::from_str_radix(end, 16).ok()?;
        (start <= addr && addr < end).then(|| FileByte {
            path,
            device,
            inode,
            offset: offset + (addr - start) as u64,
        })
    })
}

#[test]
fn the_extractor_reads_the_bytes_the_renderer_wrote_in_shared_memory() {
    let nanos = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.subsec_nanos())
        .unwrap_or(0);
    let prefix = format!("dxz_zero_copy_{}_{nanos}_", std::process::id());
    let settings = CameraSettings {
        camera_pose: PoseSetting::Scripted,
        render: RenderOptions {
            noise_sigma_grey: 3.0,
            ..RenderOptions::default()
        },
        ..CameraSettings::default()
    };
    settings.validate(&World::default()).unwrap();
    {
        let camera_side = Transport::open("zc-camera", &prefix).unwrap();
        let extractor_side = Transport::open("zc-extractor", &prefix).unwrap();
        let mut camera = SyntheticCamera::new(&settings, &World::default()).unwrap();
        let frame_bytes = camera.frame_bytes();
        assert_eq!(frame_bytes, 640 * 480);
        let mut frames_out = camera_side.frame_publisher(frame_bytes).unwrap();
        let frames_in = extractor_side.frame_subscriber().unwrap();
        let mut contours_out = extractor_side.publisher::<Contour>().unwrap();
        let contours_in = camera_side.subscriber::<Contour>().unwrap();
        let mut node = ExtractorNode::new(&ExtractorConfig::default()).unwrap();
        let cycles = extractor_side.cycle_timer(None);

        let mut reference = Renderer::new(
            settings.synthetic_intrinsics().unwrap(),
            settings.render_options().unwrap(),
        )
        .unwrap();
        let scene: Scene = scene(&World::default()).unwrap();
        let path = ScriptedPath::default_approach();
        let mut expected = vec![0u8; frame_bytes];

        let mut same_address = 0;
        for k in 1..=4u64 {
            // After the first frame (which sizes the extractor's scratch), the whole path must
            // allocate nothing of frame size.
            LARGE.store(frame_bytes, Ordering::Relaxed);
            LARGE_ALLOCS.store(0, Ordering::Relaxed);
            COUNTING.set(k > 1);
            let seq = camera.publish(&mut frames_out, None).unwrap().unwrap();
            let (frame_seq, _) = process_latest(&mut node, &frames_in, &mut contours_out, &cycles)
                .unwrap()
                .expect("the frame arrived");
            COUNTING.set(false);
            if k > 1 {
                assert_eq!(
                    LARGE_ALLOCS.load(Ordering::Relaxed),
                    0,
                    "frame {k}: an allocation of >= {frame_bytes} B on the path"
                );
            }
            assert_eq!((seq, frame_seq), (k, k));

            let written = camera.last_written().unwrap();
            let read = node.last_read().unwrap();
            assert_eq!(written.len, frame_bytes);
            assert_eq!(read.len, frame_bytes);
            let w = locate(written.addr).expect("the written slice is mapped");
            let r = locate(read.addr).expect("the read slice is mapped");
            assert!(
                w.path.starts_with("/dev/shm/") && w.path.contains(&prefix),
                "the renderer wrote into {w:?}, not this run's shared memory"
            );
            assert_eq!(
                w, r,
                "the extractor read other bytes than the renderer wrote"
            );
            // The whole frame lies in that one mapping.
            let last = locate(written.addr + frame_bytes - 1).unwrap();
            assert_eq!(last.inode, w.inode);
            assert_eq!(last.offset, w.offset + frame_bytes as u64 - 1);
            same_address += usize::from(written.addr == read.addr);

            // The bytes read are the renderer's output for this frame.
            let t = (k - 1) as f64 / settings.rate_hz;
            let pose = path.world_from_camera_at(t).unwrap();
            let layout = reference.packed_layout();
            reference
                .render_into(&scene, &pose, k, &mut expected, layout)
                .unwrap();
            let contour = contours_in.receive().expect("a contour per frame");
            assert_eq!(contour.source_frame_seq, k);
            assert_eq!(contour.status, ContourStatus::Found.to_wire());
            assert!(contour.len > 0 && contour.area_px2 > 100.0);
            assert_eq!(contour.has_image_from_plane, 1);
            // The same contour as from a private reference render of this frame.
            let mut check = ContourExtractor::new(ExtractorConfig::default()).unwrap();
            let ex = check.extract(&expected, 640, 480, 640).unwrap();
            let ObjectStatus::Object(object) = ex.object() else {
                panic!("the reference frame shows no object")
            };
            assert_eq!(contour.area_px2, object.moments.area_px2);
            assert_eq!(contour.len as usize, object.points.len());
            assert!(contour
                .points()
                .iter()
                .zip(object.points)
                .all(|(a, b)| a[0] == b.x as f32 && a[1] == b.y as f32));
        }
        eprintln!(
            "the written and the read slice had the same address in {same_address} of 4 frames"
        );
    }
    // Every node, service and port went with the nodes; iceoryx2 0.10 keeps its per-prefix
    // node counter (`…_node.<version>.global_mgmt`) until the run's owner removes it.
    dexpipe_runtime::admin::remove_stale_resources(&prefix).unwrap();
    assert!(
        dexpipe_runtime::admin::resource_files(&prefix).is_empty(),
        "left: {:?}",
        dexpipe_runtime::admin::resource_files(&prefix)
    );
}

/// Eye-in-hand: no frame before the first plant pose, then frames seen from the plant's pose.
#[test]
fn eye_in_hand_frames_wait_for_and_follow_the_plant_pose() {
    let prefix = format!("dxz_eye_in_hand_{}_", std::process::id());
    let settings = CameraSettings::default();
    assert_eq!(settings.camera_pose, PoseSetting::Plant);
    {
        let camera_side = Transport::open("eih-camera", &prefix).unwrap();
        let probe = Transport::open("eih-probe", &prefix).unwrap();
        let mut camera = SyntheticCamera::new(&settings, &World::default()).unwrap();
        let mut frames_out = camera_side.frame_publisher(camera.frame_bytes()).unwrap();
        let frames_in = probe.frame_subscriber().unwrap();
        assert_eq!(camera.publish(&mut frames_out, None).unwrap(), None);
        assert!(frames_in.receive().is_none(), "a frame without a pose");
        // A pose that is not finite makes no frame: an error, and nothing is loaned or sent
        // (the next frame is still seq 1).
        let nan = nalgebra::Isometry3::translation(f64::NAN, 0.0, 0.0);
        assert!(camera.publish(&mut frames_out, Some(&nan)).is_err());
        assert!(
            frames_in.receive().is_none(),
            "a frame from a pose that is not finite"
        );
        let pose = camera_ingest::look_at([0.02, 0.01, 0.4], [0.0, 0.0, 0.0], 0.2).unwrap();
        // The pose travels in plant/state as a row-major transform.
        let wire: ipc_types::Transform = camera_ingest::transform_from_isometry(&pose).into();
        let plant = camera_ingest::isometry_from_transform(&wire.into()).unwrap();
        assert_eq!(
            camera.publish(&mut frames_out, Some(&plant)).unwrap(),
            Some(1)
        );
        let frame = frames_in.receive().expect("the frame");
        let h = frame.header();
        assert_eq!(h.header.seq, 1);
        assert_eq!(h.has_world_from_camera, 1);
        let expected: ipc_types::Transform = camera_ingest::transform_from_isometry(&pose).into();
        for (a, b) in h
            .world_from_camera
            .iter()
            .flatten()
            .zip(expected.iter().flatten())
        {
            assert!(
                (a - b).abs() < 1e-12,
                "{:?} != {expected:?}",
                h.world_from_camera
            );
        }
        // The object is in view (grey 200 on 40): some pixels are bright.
        assert!(frame.pixels().iter().filter(|&&p| p > 150).count() > 1000);
    }
    dexpipe_runtime::admin::remove_stale_resources(&prefix).unwrap();
    assert!(dexpipe_runtime::admin::resource_files(&prefix).is_empty());
}
