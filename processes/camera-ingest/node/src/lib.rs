//! The camera-ingest process: the thin IPC adapter over the library.
//!
//! Two sources, chosen by `source` in [`CameraSettings`]:
//! - [`SyntheticCamera`] renders the object seen from the camera pose (eye-in-hand: the latest
//!   `plant/state`'s `world_from_camera`; or the library's scripted approach, evaluated at
//!   `frame index / rate_hz` so that a run is deterministic) straight into the caller's
//!   pixel slice: in the process, the loaned shared-memory slice, so no intermediate frame,
//!   no copy.
//! - [`FileCamera`] reads a directory of PNG/JPEG frames in name order; an unreadable file is
//!   logged (`log::error!`, naming it) and skipped, never a crash. The decoded image is copied
//!   into the caller's slice (the decoder's output is the one copy a file frame costs). At the
//!   end of a non-looping directory the source has finished and the process exits 0.
//!
//! A source knows nothing of the transport. A frame is made in two steps: `next_frame`
//! describes it ([`SyntheticFrame`], [`FileFrame`]: the [`FrameHeader`] with size, stride,
//! mono8, intrinsics, and for synthetic frames `world_from_camera` and the `image_from_plane`
//! homography with their flags), and is where everything that can fail fails (no pose yet, a
//! pose that is not finite, a corrupt file); then `render_into` / `copy_into` writes the
//! `stride * height` bytes into a `&mut [u8]` and counts the frame. The sources' `publish`
//! methods are the only IPC: they loan the slice the header asks for from the frame publisher
//! and hand it to the second step, so a frame that cannot be made loans and publishes
//! nothing. The frame publisher is sized for the largest configured frame. [`run`] paces
//! frames with a [`Waiter`] interval at `rate_hz` and times each frame's work against the
//! period with a [`CycleTimer`](dexpipe_runtime::CycleTimer) (the heartbeat's
//! `last_cycle_ns`, and a cycle overrun when it exceeds the period).

use std::path::PathBuf;
use std::time::Duration;

use dexpipe_runtime::{FramePublisher, Transport, TransportError, Waiter, Woken};
use dexpipe_world::{InvalidSetting, World};
use ipc_types::{FrameHeader, PixelFormat, PlantState, ProcessState, HEARTBEAT_PERIOD};
use nalgebra::Isometry3;

use camera_ingest::{
    image_from_plane, isometry_from_transform, transform_from_isometry, CameraError,
    CameraPoseSource, FileSource, FrameLayout, Intrinsics, ObjectShape, PlanarPose, RenderOptions,
    Renderer, Scene, ScriptedPath, MAX_FRAME_SIZE_PX, MIN_FRAME_SIZE_PX,
};

/// The process name: its node name and its heartbeat service `health/camera-ingest`.
pub const PROCESS_NAME: &str = "camera-ingest";

/// Highest accepted `rate_hz`.
pub const MAX_RATE_HZ: f64 = 1000.0;

/// Where frames come from (`source`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SourceSetting {
    /// Rendered by the synthetic camera.
    Synthetic,
    /// Read from a directory of PNG/JPEG files.
    Files,
}

/// Where the synthetic camera's pose comes from (`camera_pose`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PoseSetting {
    /// Eye-in-hand: the latest `plant/state`'s `world_from_camera`; no frame before the first.
    Plant,
    /// The library's default scripted approach, at time `frame index / rate_hz`.
    Scripted,
}

/// The settings of the process (`[processes.camera-ingest.settings]`); every key is optional.
#[derive(Debug, Clone, PartialEq, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CameraSettings {
    /// `"synthetic"` or `"files"`.
    pub source: SourceSetting,
    /// Frames per second (0 < rate <= [`MAX_RATE_HZ`]).
    pub rate_hz: f64,
    /// Frames to publish before the source finishes and the process exits 0; 0: no limit.
    pub frame_count: u64,
    /// Synthetic frame width, px (320..=1920).
    pub width_px: u32,
    /// Synthetic frame height, px (240..=1080).
    pub height_px: u32,
    /// Horizontal field of view, degrees (square pixels, centred principal point); used when
    /// `fx_px` is not given. Default 60.
    pub horizontal_fov_deg: Option<f64>,
    /// Focal length along x, px (then `horizontal_fov_deg` must not be given).
    pub fx_px: Option<f64>,
    /// Focal length along y, px (default: `fx_px`).
    pub fy_px: Option<f64>,
    /// Principal point x, px (default: `(width - 1) / 2`).
    pub cx_px: Option<f64>,
    /// Principal point y, px (default: `(height - 1) / 2`).
    pub cy_px: Option<f64>,
    /// How synthetic frames look (`[processes.camera-ingest.settings.render]`). The object
    /// drawn is `[world.object]`'s shape at its pose.
    pub render: RenderOptions,
    /// `"plant"` or `"scripted"`.
    pub camera_pose: PoseSetting,
    /// The frame directory (required with `source = "files"`).
    pub directory: Option<PathBuf>,
    /// Restart at the first file after the last (files).
    pub looping: bool,
}

impl Default for CameraSettings {
    fn default() -> Self {
        Self {
            source: SourceSetting::Synthetic,
            rate_hz: camera_ingest::DEFAULT_RATE_HZ,
            frame_count: 0,
            width_px: 640,
            height_px: 480,
            horizontal_fov_deg: None,
            fx_px: None,
            fy_px: None,
            cx_px: None,
            cy_px: None,
            render: RenderOptions::default(),
            camera_pose: PoseSetting::Plant,
            directory: None,
            looping: false,
        }
    }
}

/// The default horizontal field of view, degrees.
pub const DEFAULT_HORIZONTAL_FOV_DEG: f64 = 60.0;

fn bad<T>(key: &str, reason: impl Into<String>) -> Result<T, InvalidSetting> {
    Err(InvalidSetting::new(key, reason))
}

impl CameraSettings {
    /// Checks every key (reads the world's mask image and lists the frame directory, touches
    /// no IPC).
    pub fn validate(&self, world: &World) -> Result<(), InvalidSetting> {
        if !(self.rate_hz.is_finite() && self.rate_hz > 0.0 && self.rate_hz <= MAX_RATE_HZ) {
            return bad(
                "rate_hz",
                format!("{} must be in (0, {MAX_RATE_HZ}]", self.rate_hz),
            );
        }
        match self.source {
            SourceSetting::Synthetic => {
                let (min, max) = (MIN_FRAME_SIZE_PX, MAX_FRAME_SIZE_PX);
                if !(min.0..=max.0).contains(&self.width_px) {
                    return bad(
                        "width_px",
                        format!("{} must be in {}..={}", self.width_px, min.0, max.0),
                    );
                }
                if !(min.1..=max.1).contains(&self.height_px) {
                    return bad(
                        "height_px",
                        format!("{} must be in {}..={}", self.height_px, min.1, max.1),
                    );
                }
                self.synthetic_intrinsics()?;
                scene(world)?;
                self.render_options()?;
            }
            SourceSetting::Files => {
                let Some(dir) = &self.directory else {
                    return bad("directory", "required with source = \"files\"");
                };
                FileSource::open(dir, self.looping)
                    .map_err(|e| InvalidSetting::new("directory", e.to_string()))
                    .map(drop)?;
                self.file_intrinsics(640, 480)?;
            }
        }
        Ok(())
    }

    fn focal_override(&self) -> Result<Option<(f64, f64)>, InvalidSetting> {
        match (self.fx_px, self.horizontal_fov_deg) {
            (Some(_), Some(_)) => bad(
                "horizontal_fov_deg",
                "give either fx_px (and fy_px, cx_px, cy_px) or horizontal_fov_deg, not both",
            ),
            (Some(fx), None) => Ok(Some((fx, self.fy_px.unwrap_or(fx)))),
            (None, _) if self.fy_px.is_some() => bad("fy_px", "needs fx_px"),
            (None, _) => Ok(None),
        }
    }

    fn fov_rad(&self) -> f64 {
        self.horizontal_fov_deg
            .unwrap_or(DEFAULT_HORIZONTAL_FOV_DEG)
            .to_radians()
    }

    /// The synthetic camera's intrinsics.
    pub fn synthetic_intrinsics(&self) -> Result<Intrinsics, InvalidSetting> {
        let (w, h) = (self.width_px, self.height_px);
        let intr = match self.focal_override()? {
            Some((fx, fy)) => Intrinsics::new(
                fx,
                fy,
                self.cx_px.unwrap_or((f64::from(w) - 1.0) / 2.0),
                self.cy_px.unwrap_or((f64::from(h) - 1.0) / 2.0),
                w,
                h,
            ),
            None => Intrinsics::from_horizontal_fov(w, h, self.fov_rad()).and_then(|i| {
                Intrinsics::new(
                    i.fx_px,
                    i.fy_px,
                    self.cx_px.unwrap_or(i.cx_px),
                    self.cy_px.unwrap_or(i.cy_px),
                    w,
                    h,
                )
            }),
        };
        let key = if self.fx_px.is_some() {
            "fx_px"
        } else {
            "horizontal_fov_deg"
        };
        intr.map_err(|e| InvalidSetting::new(key, e.to_string()))
    }

    /// The intrinsics reported for a file frame of `width` x `height` px.
    pub fn file_intrinsics(
        &self,
        width: u32,
        height: u32,
    ) -> Result<ipc_types::Intrinsics, InvalidSetting> {
        let (fx, fy) = match self.focal_override()? {
            Some(f) => f,
            None => {
                let fov = self.fov_rad();
                if !(fov > 0.0 && fov < std::f64::consts::PI) {
                    return bad("horizontal_fov_deg", "must be in (0, 180) degrees");
                }
                let f = f64::from(width) / 2.0 / (fov / 2.0).tan();
                (f, f)
            }
        };
        let intr = ipc_types::Intrinsics {
            fx_px: fx,
            fy_px: fy,
            cx_px: self.cx_px.unwrap_or((f64::from(width) - 1.0) / 2.0),
            cy_px: self.cy_px.unwrap_or((f64::from(height) - 1.0) / 2.0),
        };
        if !(fx.is_finite() && fy.is_finite() && fx > 0.0 && fy > 0.0) {
            return bad("fx_px", "focal lengths must be finite and > 0");
        }
        if !(intr.cx_px.is_finite() && intr.cy_px.is_finite()) {
            return bad("cx_px", "the principal point must be finite");
        }
        Ok(intr)
    }

    /// The render options.
    pub fn render_options(&self) -> Result<RenderOptions, InvalidSetting> {
        let options = self.render;
        let intr = self.synthetic_intrinsics()?;
        Renderer::new(intr, options).map_err(|e| {
            let key = match e {
                CameraError::Render(ref m) if m.contains("antialias") => "antialias_samples",
                CameraError::Render(ref m) if m.contains("noise") => "noise_sigma_grey",
                _ => "gradient",
            };
            InvalidSetting::new(key, e.to_string()).under("render")
        })?;
        Ok(options)
    }

    /// The period between frames.
    pub fn period(&self) -> Duration {
        Duration::from_secs_f64(1.0 / self.rate_hz)
    }
}

/// The synthetic scene: `[world.object]`'s shape at its pose on the world plane.
pub fn scene(world: &World) -> Result<Scene, InvalidSetting> {
    let object = &world.object;
    let shape = ObjectShape::from_world(&object.shape)
        .map_err(|e| InvalidSetting::new("world.object.shape", e.to_string()))?;
    Ok(Scene {
        shape,
        plane_from_object: PlanarPose {
            x_m: object.position_m[0],
            y_m: object.position_m[1],
            yaw_rad: object.yaw_rad,
        },
    })
}

/// The object's pose on the world plane from a `plant/state` `world_from_object` (row-major
/// 4x4): `None` unless it is a rotation about the world's z axis (the plane's normal) with a
/// translation in the plane, within 1e-6.
pub fn planar_pose(world_from_object: &[[f64; 4]; 4]) -> Option<PlanarPose> {
    let m = world_from_object;
    let planar = (m[2][2] - 1.0).abs() < 1e-6
        && m[0][2].abs() < 1e-6
        && m[1][2].abs() < 1e-6
        && m[2][0].abs() < 1e-6
        && m[2][1].abs() < 1e-6
        && m[2][3].abs() < 1e-6;
    planar.then(|| PlanarPose {
        x_m: m[0][3],
        y_m: m[1][3],
        yaw_rad: m[1][0].atan2(m[0][0]),
    })
}

/// Why the node stopped.
#[derive(Debug, thiserror::Error)]
pub enum NodeError {
    /// The settings are unusable.
    #[error("invalid camera-ingest settings: {0}")]
    Settings(#[from] InvalidSetting),
    /// The camera library failed.
    #[error(transparent)]
    Camera(#[from] CameraError),
    /// The transport failed.
    #[error(transparent)]
    Transport(#[from] TransportError),
}

/// The pixel slice the camera last wrote: where it lay and how long it was (to show that
/// frames are rendered in place; see the zero-copy test).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct WrittenSlice {
    /// Address of the first byte written.
    pub addr: usize,
    /// Bytes.
    pub len: usize,
}

/// The synthetic source: renders the scene into the caller's pixel slice (in the process,
/// the loaned frame).
#[derive(Debug)]
pub struct SyntheticCamera {
    renderer: Renderer,
    scene: Scene,
    poses: CameraPoseSource,
    layout: FrameLayout,
    rate_hz: f64,
    frames: u64,
    last_written: Option<WrittenSlice>,
}

impl SyntheticCamera {
    /// A camera from validated settings (any `source`: the synthetic keys are used) drawing
    /// the world's object.
    pub fn new(settings: &CameraSettings, world: &World) -> Result<Self, NodeError> {
        let intrinsics = settings.synthetic_intrinsics()?;
        let renderer = Renderer::new(intrinsics, settings.render_options()?)?;
        let layout = renderer.packed_layout();
        let poses = match settings.camera_pose {
            PoseSetting::Plant => CameraPoseSource::Plant,
            PoseSetting::Scripted => CameraPoseSource::Scripted(ScriptedPath::default_approach()),
        };
        Ok(Self {
            renderer,
            scene: scene(world)?,
            poses,
            layout,
            rate_hz: settings.rate_hz,
            frames: 0,
            last_written: None,
        })
    }

    /// Bytes of one frame, `stride * height` (what the frame publisher must hold).
    pub fn frame_bytes(&self) -> usize {
        self.layout.stride * self.layout.height
    }

    /// Frames published so far.
    pub fn frames(&self) -> u64 {
        self.frames
    }

    /// Draws the object at `plane_from_object` from now on (eye-in-hand: the plant's pose
    /// of the object, so that a slip is seen).
    pub fn follow_object(&mut self, plane_from_object: PlanarPose) {
        self.scene.plane_from_object = plane_from_object;
    }

    /// Where the last frame was written.
    pub fn last_written(&self) -> Option<WrittenSlice> {
        self.last_written
    }

    /// The header of a frame seen from `world_from_camera` (its `header` field is stamped by
    /// the publisher).
    pub fn header(&self, world_from_camera: &Isometry3<f64>) -> FrameHeader {
        let i = self.renderer.intrinsics();
        FrameHeader {
            width_px: self.layout.width as u32,
            height_px: self.layout.height as u32,
            stride_bytes: self.layout.stride as u32,
            format: PixelFormat::Mono8.to_wire(),
            intrinsics: ipc_types::Intrinsics {
                fx_px: i.fx_px,
                fy_px: i.fy_px,
                cx_px: i.cx_px,
                cy_px: i.cy_px,
            },
            has_world_from_camera: 1,
            has_image_from_plane: 1,
            world_from_camera: transform_from_isometry(world_from_camera).into(),
            image_from_plane: image_from_plane(i, world_from_camera).into(),
            ..FrameHeader::default()
        }
    }

    /// The next frame: its header and the pose it is seen from. `plant_pose` is the latest
    /// plant camera pose (eye-in-hand). `Ok(None)`: no pose yet (eye-in-hand before the first
    /// plant state). An error when the pose is not finite: such a frame is not made.
    pub fn next_frame(
        &self,
        plant_pose: Option<&Isometry3<f64>>,
    ) -> Result<Option<SyntheticFrame>, NodeError> {
        let t_s = self.frames as f64 / self.rate_hz;
        let Some(pose) = self.poses.world_from_camera(t_s, plant_pose)? else {
            return Ok(None);
        };
        let header = self.header(&pose);
        let finite = header
            .world_from_camera
            .iter()
            .flatten()
            .all(|v| v.is_finite())
            && header
                .image_from_plane
                .iter()
                .flatten()
                .all(|v| v.is_finite());
        if !finite {
            return Err(CameraError::Pose("camera pose is not finite".into()).into());
        }
        Ok(Some(SyntheticFrame {
            header,
            world_from_camera: pose,
            frame_seq: self.frames + 1,
        }))
    }

    /// Renders `frame` (the one [`next_frame`](Self::next_frame) described last) into
    /// `pixels` (at least its `stride * height` bytes: in the process, the loaned
    /// shared-memory slice) and counts it. An error (a slice too short) writes nothing and
    /// counts nothing.
    pub fn render_into(
        &mut self,
        frame: &SyntheticFrame,
        pixels: &mut [u8],
    ) -> Result<(), CameraError> {
        self.renderer.render_into(
            &self.scene,
            &frame.world_from_camera,
            frame.frame_seq,
            pixels,
            self.layout,
        )?;
        self.last_written = Some(WrittenSlice {
            addr: pixels.as_ptr() as usize,
            len: pixels.len(),
        });
        self.frames += 1;
        Ok(())
    }

    /// Publishes the next frame, rendered straight into the loaned shared-memory slice.
    /// `plant_pose` is the latest plant camera pose (eye-in-hand). `Ok(None)`: no pose yet
    /// (eye-in-hand before the first plant state) or a frame that failed to render (logged):
    /// nothing published.
    pub fn publish(
        &mut self,
        publisher: &mut FramePublisher,
        plant_pose: Option<&Isometry3<f64>>,
    ) -> Result<Option<u64>, NodeError> {
        let Some(frame) = self.next_frame(plant_pose)? else {
            return Ok(None);
        };
        // The pose was checked by next_frame; a frame that fails to render is not published.
        Ok(publish_frame(publisher, &frame.header, |pixels| {
            self.render_into(&frame, pixels)
        })?)
    }
}

/// A synthetic frame described before it is rendered ([`SyntheticCamera::next_frame`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SyntheticFrame {
    header: FrameHeader,
    world_from_camera: Isometry3<f64>,
    frame_seq: u64,
}

impl SyntheticFrame {
    /// The frame's header (its `header` field is stamped by the publisher); its
    /// `payload_len()` is the bytes to render into.
    pub fn header(&self) -> &FrameHeader {
        &self.header
    }

    /// The pose the frame is seen from.
    pub fn world_from_camera(&self) -> &Isometry3<f64> {
        &self.world_from_camera
    }
}

/// What the file source did on one tick.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum FileStep {
    /// Published the frame of this file with this seq.
    Published { name: String, seq: u64 },
    /// This file's frame could not be copied into the frame buffer: not published (logged).
    Dropped { name: String },
    /// The directory is exhausted (not looping): the source has finished.
    Finished,
}

/// The file source: a directory of frames in name order.
#[derive(Debug)]
pub struct FileCamera {
    source: FileSource,
    settings: CameraSettings,
    capacity: usize,
    frames: u64,
    skipped: u64,
}

impl FileCamera {
    /// Lists the directory and sizes the frames: the largest frame among the files whose
    /// header can be read (within 1920x1080), or 1920x1080 when none can.
    pub fn new(settings: &CameraSettings) -> Result<Self, NodeError> {
        let dir = settings
            .directory
            .clone()
            .ok_or_else(|| InvalidSetting::new("directory", "required with source = \"files\""))?;
        let source = FileSource::open(&dir, settings.looping)?;
        let (mw, mh) = MAX_FRAME_SIZE_PX;
        let capacity = source
            .files()
            .iter()
            .filter_map(|p| image::image_dimensions(p).ok())
            .filter(|&(w, h)| w <= mw && h <= mh)
            .map(|(w, h)| w as usize * h as usize)
            .max()
            .unwrap_or(mw as usize * mh as usize);
        Ok(Self {
            source,
            settings: settings.clone(),
            capacity,
            frames: 0,
            skipped: 0,
        })
    }

    /// Bytes of the largest frame (what the frame publisher must hold).
    pub fn frame_bytes(&self) -> usize {
        self.capacity
    }

    /// Frames published so far.
    pub fn frames(&self) -> u64 {
        self.frames
    }

    /// Files skipped so far (unreadable, or too large).
    pub fn skipped(&self) -> u64 {
        self.skipped
    }

    /// The next readable file's frame: its header and its decoded pixels. Unreadable files,
    /// and files larger than the frames are sized for, are logged and skipped on the way.
    /// `Ok(None)`: the directory is exhausted (not looping).
    pub fn next_frame(&mut self) -> Result<Option<FileFrame>, NodeError> {
        loop {
            let (name, image) = match self.source.next() {
                None => return Ok(None),
                Some(Err(err)) => {
                    log::error!("skipping a frame file: {err}");
                    self.skipped += 1;
                    continue;
                }
                Some(Ok(frame)) => frame,
            };
            let (w, h) = image.dimensions();
            let bytes = w as usize * h as usize;
            if bytes > self.capacity || w > MAX_FRAME_SIZE_PX.0 || h > MAX_FRAME_SIZE_PX.1 {
                log::error!(
                    "skipping frame file {name}: {w}x{h} px is larger than the {} B frames are sized for (at most {}x{} px)",
                    self.capacity,
                    MAX_FRAME_SIZE_PX.0,
                    MAX_FRAME_SIZE_PX.1
                );
                self.skipped += 1;
                continue;
            }
            let header = FrameHeader {
                width_px: w,
                height_px: h,
                stride_bytes: w,
                format: PixelFormat::Mono8.to_wire(),
                intrinsics: self.settings.file_intrinsics(w, h)?,
                ..FrameHeader::default()
            };
            return Ok(Some(FileFrame {
                name,
                header,
                image,
            }));
        }
    }

    /// Copies `frame` into `pixels` (at least its `stride * height` bytes: in the process,
    /// the loaned shared-memory slice) and counts it. An error (a slice too short) writes
    /// nothing and counts nothing.
    pub fn copy_into(&mut self, frame: &FileFrame, pixels: &mut [u8]) -> Result<(), CameraError> {
        let raw = frame.image.as_raw();
        let Some(dst) = pixels.get_mut(..raw.len()) else {
            return Err(CameraError::Layout(format!(
                "frame buffer of {} B is smaller than the {} B of {}",
                pixels.len(),
                raw.len(),
                frame.name
            )));
        };
        dst.copy_from_slice(raw);
        self.frames += 1;
        Ok(())
    }

    /// Publishes the next readable file's frame, copied into the loaned shared-memory slice;
    /// unreadable files on the way are logged and skipped.
    pub fn publish(&mut self, publisher: &mut FramePublisher) -> Result<FileStep, NodeError> {
        let Some(frame) = self.next_frame()? else {
            return Ok(FileStep::Finished);
        };
        let published = publish_frame(publisher, &frame.header, |pixels| {
            self.copy_into(&frame, pixels)
        })?;
        Ok(match published {
            Some(seq) => FileStep::Published {
                name: frame.name,
                seq,
            },
            None => FileStep::Dropped { name: frame.name },
        })
    }
}

/// A file frame described before it is copied ([`FileCamera::next_frame`]).
#[derive(Debug, Clone, PartialEq)]
pub struct FileFrame {
    name: String,
    header: FrameHeader,
    image: image::GrayImage,
}

impl FileFrame {
    /// The file's name.
    pub fn name(&self) -> &str {
        &self.name
    }

    /// The frame's header (its `header` field is stamped by the publisher); its
    /// `payload_len()` is the bytes to copy into.
    pub fn header(&self) -> &FrameHeader {
        &self.header
    }
}

/// Publishes the frame `header` describes: loans its `stride * height` bytes from the
/// publisher and hands them to `write` (a source's `render_into` or `copy_into`). The slice is
/// exactly what the header asks for and the source checked everything else when it described
/// the frame, so `write` cannot fail here; were it to, the sample is already sent, and the
/// error is logged.
fn publish_frame(
    publisher: &mut FramePublisher,
    header: &FrameHeader,
    write: impl FnOnce(&mut [u8]) -> Result<(), CameraError>,
) -> Result<Option<u64>, TransportError> {
    match publisher.try_publish(*header, None, write)? {
        Ok(seq) => Ok(Some(seq)),
        Err(err) => {
            // Not sent: a consumer never sees the previous frame's pixels under a new seq.
            log::error!("a frame was not rendered and is not published: {err}");
            Ok(None)
        }
    }
}

/// The configured source.
#[derive(Debug)]
pub enum Source {
    Synthetic(SyntheticCamera),
    Files(FileCamera),
}

impl Source {
    /// The source of validated `settings`.
    pub fn new(settings: &CameraSettings, world: &World) -> Result<Self, NodeError> {
        Ok(match settings.source {
            SourceSetting::Synthetic => Source::Synthetic(SyntheticCamera::new(settings, world)?),
            SourceSetting::Files => Source::Files(FileCamera::new(settings)?),
        })
    }

    /// Bytes the frame publisher must hold.
    pub fn frame_bytes(&self) -> usize {
        match self {
            Source::Synthetic(c) => c.frame_bytes(),
            Source::Files(c) => c.frame_bytes(),
        }
    }

    /// Frames published so far.
    pub fn frames(&self) -> u64 {
        match self {
            Source::Synthetic(c) => c.frames(),
            Source::Files(c) => c.frames(),
        }
    }
}

/// The process loop: publishes `camera/frame` at `rate_hz` (subscribing `plant/state` for the
/// eye-in-hand pose) and the heartbeat, until SIGINT or SIGTERM, until `frame_count` frames
/// were published, or until a non-looping directory is exhausted (both: the source finished,
/// `Ok`).
pub fn run(
    settings: &CameraSettings,
    world: &World,
    transport: &Transport,
) -> Result<(), NodeError> {
    settings.validate(world)?;
    let mut source = Source::new(settings, world)?;
    let mut frames = transport.frame_publisher(source.frame_bytes())?;
    let eye_in_hand =
        settings.source == SourceSetting::Synthetic && settings.camera_pose == PoseSetting::Plant;
    let states = if eye_in_hand {
        Some(transport.subscriber::<PlantState>()?)
    } else {
        None
    };
    let waiter = Waiter::new()?;
    let period = settings.period();
    let tick = waiter.every(period)?;
    let on_state = match &states {
        Some(s) => Some(waiter.attach(s)?),
        None => None,
    };
    let cycles = transport.cycle_timer(Some(period));
    let health = |source: &Source, waiting: bool| {
        let status = if waiting {
            "waiting for the first plant/state camera pose".to_string()
        } else {
            format!("{} frames published", source.frames())
        };
        (ProcessState::Running, status)
    };
    let mut heartbeat = transport
        .heartbeat()?
        .start(&waiter, health(&source, eye_in_hand))?;
    let mut plant_pose: Option<Isometry3<f64>> = None;
    let mut warned_object_pose = false;
    let mut woken = Woken::default();
    let mut finished = false;
    while let Ok(()) = waiter.wait(HEARTBEAT_PERIOD, &mut woken)? {
        if let (Some(on_state), Some(states)) = (&on_state, &states) {
            if woken.fired(on_state) {
                if let Some(state) = states.latest() {
                    plant_pose = isometry_from_transform(&state.world_from_camera.into());
                    if let Source::Synthetic(camera) = &mut source {
                        match planar_pose(&state.world_from_object) {
                            Some(pose) => camera.follow_object(pose),
                            None if !warned_object_pose => {
                                log::warn!(
                                    "plant/state {}: world_from_object is not a pose on the \
                                     world plane; the object is drawn where it was",
                                    state.header.seq
                                );
                                warned_object_pose = true;
                            }
                            None => {}
                        }
                    }
                }
            }
        }
        if woken.fired(&tick) {
            let cycle = cycles.start();
            match &mut source {
                Source::Synthetic(camera) => {
                    camera.publish(&mut frames, plant_pose.as_ref())?;
                }
                Source::Files(camera) => {
                    if let FileStep::Finished = camera.publish(&mut frames)? {
                        log::info!(
                            "end of the frame directory: {} frames published, {} files skipped",
                            camera.frames(),
                            camera.skipped()
                        );
                        finished = true;
                    }
                }
            }
            cycle.finish();
            if settings.frame_count > 0 && source.frames() >= settings.frame_count {
                log::info!(
                    "{} frames published: the source has finished",
                    source.frames()
                );
                finished = true;
            }
        }
        if heartbeat.due(&woken) || finished {
            let waiting = eye_in_hand && plant_pose.is_none();
            heartbeat.report(health(&source, waiting))?;
        }
        if finished {
            heartbeat.last_beat("the source has finished");
            return Ok(());
        }
    }
    heartbeat.last_beat("stopping on a signal");
    Ok(())
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]

    use super::*;

    #[test]
    fn the_plant_object_pose_is_taken_only_when_it_lies_in_the_world_plane() {
        let (s, c) = 0.3f64.sin_cos();
        let yawed = [
            [c, -s, 0.0, 0.01],
            [s, c, 0.0, -0.02],
            [0.0, 0.0, 1.0, 0.0],
            [0.0, 0.0, 0.0, 1.0],
        ];
        let pose = planar_pose(&yawed).unwrap();
        assert!((pose.yaw_rad - 0.3).abs() < 1e-12);
        assert_eq!((pose.x_m, pose.y_m), (0.01, -0.02));
        // Tilted about the world x axis: not a pose on the plane.
        let tilted = [
            [1.0, 0.0, 0.0, 0.0],
            [0.0, c, -s, 0.0],
            [0.0, s, c, 0.0],
            [0.0, 0.0, 0.0, 1.0],
        ];
        assert!(planar_pose(&tilted).is_none());
        // A moved object is drawn where the plant says: the frame changes.
        let settings = CameraSettings {
            camera_pose: PoseSetting::Scripted,
            ..CameraSettings::default()
        };
        let mut camera = SyntheticCamera::new(&settings, &World::default()).unwrap();
        let frame = camera.next_frame(None).unwrap().unwrap();
        let mut before = vec![0u8; camera.frame_bytes()];
        camera.render_into(&frame, &mut before).unwrap();
        camera.follow_object(PlanarPose {
            x_m: 0.0,
            y_m: -0.005,
            yaw_rad: 0.0,
        });
        let mut after = vec![0u8; camera.frame_bytes()];
        camera.render_into(&frame, &mut after).unwrap();
        assert_ne!(before, after);
    }

    #[test]
    fn defaults_validate_and_unknown_keys_are_rejected() {
        let s: CameraSettings = toml::from_str("").unwrap();
        assert_eq!(s, CameraSettings::default());
        s.validate(&World::default()).unwrap();
        assert!(toml::from_str::<CameraSettings>("widht_px = 640").is_err());
        assert!(toml::from_str::<CameraSettings>("source = \"webcam\"").is_err());
    }

    #[test]
    fn sizes_rates_and_intrinsics_are_checked() {
        let world = World::default();
        let with = |text: &str| {
            toml::from_str::<CameraSettings>(text)
                .unwrap()
                .validate(&world)
        };
        assert_eq!(with("width_px = 319").unwrap_err().key, "width_px");
        assert_eq!(with("height_px = 1081").unwrap_err().key, "height_px");
        with("width_px = 1920\nheight_px = 1080").unwrap();
        with("width_px = 320\nheight_px = 240").unwrap();
        assert_eq!(with("rate_hz = 0.0").unwrap_err().key, "rate_hz");
        assert_eq!(
            with("fx_px = 500.0\nhorizontal_fov_deg = 60.0")
                .unwrap_err()
                .key,
            "horizontal_fov_deg"
        );
        assert_eq!(with("fx_px = -1.0").unwrap_err().key, "fx_px");
        assert_eq!(with("fy_px = 500.0").unwrap_err().key, "fy_px");
        assert_eq!(
            with("render.antialias_samples = 0").unwrap_err().key,
            "render.antialias_samples"
        );
        assert_eq!(
            with("render.noise_sigma_grey = -1.0").unwrap_err().key,
            "render.noise_sigma_grey"
        );
        let mut missing_mask = World::default();
        missing_mask.object.shape = dexpipe_world::Shape::Mask {
            path: "no/such/mask.png".into(),
            metres_per_pixel: 5e-4,
        };
        assert_eq!(
            CameraSettings::default()
                .validate(&missing_mask)
                .unwrap_err()
                .key,
            "world.object.shape"
        );
        assert_eq!(with("source = \"files\"").unwrap_err().key, "directory");
        let s: CameraSettings = toml::from_str("fx_px = 500.0\ncx_px = 300.0").unwrap();
        let i = s.synthetic_intrinsics().unwrap();
        assert_eq!(
            (i.fx_px, i.fy_px, i.cx_px, i.cy_px),
            (500.0, 500.0, 300.0, 239.5)
        );
    }

    #[test]
    fn the_header_carries_the_geometry_of_the_scripted_pose() {
        let s: CameraSettings = toml::from_str("camera_pose = \"scripted\"").unwrap();
        let camera = SyntheticCamera::new(&s, &World::default()).unwrap();
        assert_eq!(camera.frame_bytes(), 640 * 480);
        let pose = ScriptedPath::default_approach()
            .world_from_camera_at(0.0)
            .unwrap();
        let h = camera.header(&pose);
        h.validate(640 * 480).unwrap_err(); // seq 0: the publisher stamps it
        assert_eq!((h.width_px, h.height_px, h.stride_bytes), (640, 480, 640));
        assert_eq!((h.has_world_from_camera, h.has_image_from_plane), (1, 1));
        let hp = image_from_plane(&s.synthetic_intrinsics().unwrap(), &pose);
        // The object origin projects where the homography says.
        let p = hp.apply_homogeneous([0.0, 0.0, 1.0]);
        let q = h.image_from_plane;
        assert!((q[0][2] - p[0]).abs() < 1e-12 && (q[2][2] - p[2]).abs() < 1e-12);
        assert!((h.intrinsics.cx_px - 319.5).abs() < 1e-12);
    }
}
