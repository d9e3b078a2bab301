//! The contour-extraction process: the thin IPC adapter over the library.
//!
//! [`ExtractorNode`] knows nothing of the transport: [`ExtractorNode::extract_into`] takes a
//! frame's [`FrameHeader`] and its pixels as a borrowed `&[u8]` (in the process: the
//! shared-memory sample of `camera/frame`, read in place, never copied) and fills a
//! `vision/contour` message in place (in the process: the loaned sample of the contour
//! publisher). [`run`] is the loop: it sleeps on the frame subscriber's event through a
//! [`Waiter`] (never a busy poll), takes the newest frame waiting (latest wins: a slow
//! extractor skips frames rather than falling behind), publishes one contour per processed
//! frame (status `no object` when the frame shows none, never nothing), and keeps the
//! heartbeat with the last per-frame compute time.

use dexpipe_runtime::{CycleTimer, Transport, TransportError, Waiter, Woken};
use dexpipe_world::InvalidSetting;
use ipc_types::{
    Contour, ContourStatus, FrameHeader, ProcessState, HEARTBEAT_PERIOD, MAX_CONTOUR_POINTS,
};

use contour_extraction::{decimate, ContourExtractor, ExtractError, ExtractorConfig, ObjectStatus};

/// The process name: its node name and its heartbeat service `health/contour-extraction`.
pub const PROCESS_NAME: &str = "contour-extraction";

/// Why the node stopped.
#[derive(Debug, thiserror::Error)]
pub enum NodeError {
    /// The settings are unusable.
    #[error("invalid contour-extraction settings: {0}")]
    Settings(#[from] InvalidSetting),
    /// The extractor rejected its configuration.
    #[error("invalid extractor configuration: {0}")]
    Extractor(#[from] ExtractError),
    /// The transport failed.
    #[error(transparent)]
    Transport(#[from] TransportError),
}

/// The pixel slice the node last read: where it lay and how long it was (to show that frames
/// are read in place; see the zero-copy test of camera-ingest).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ReadSlice {
    /// Address of the first byte read.
    pub addr: usize,
    /// Bytes.
    pub len: usize,
}

/// The node's logic without the transport: a frame in, a contour message out.
#[derive(Debug)]
pub struct ExtractorNode {
    extractor: ContourExtractor,
    last_read: Option<ReadSlice>,
    frames: u64,
    objects: u64,
}

impl ExtractorNode {
    /// A node with validated `settings`.
    pub fn new(settings: &ExtractorConfig) -> Result<Self, NodeError> {
        settings.validate()?;
        Ok(Self {
            extractor: ContourExtractor::new(*settings)?,
            last_read: None,
            frames: 0,
            objects: 0,
        })
    }

    /// Extracts the object of the frame described by `header` from `pixels` (read in place,
    /// never copied) and fills `out` (a zeroed message, e.g. the loaned sample) with the
    /// contour: `source_frame_seq` is the frame's seq, status `Found` with the points
    /// (decimated to [`MAX_CONTOUR_POINTS`] when there are more), area, centroid, central
    /// moments and principal axis, or status `NoObject` with no points; the image size,
    /// the threshold and the frame's `image_from_plane` in both cases. The header stamp is the
    /// publisher's business. On an error (a frame the extractor cannot take) `out` says "no
    /// object" and the error is returned for the log.
    pub fn extract_into(
        &mut self,
        header: &FrameHeader,
        pixels: &[u8],
        out: &mut Contour,
    ) -> Result<(), ExtractError> {
        self.last_read = Some(ReadSlice {
            addr: pixels.as_ptr() as usize,
            len: pixels.len(),
        });
        self.frames += 1;
        out.source_frame_seq = header.header.seq;
        out.image_width_px = header.width_px;
        out.image_height_px = header.height_px;
        out.has_image_from_plane = header.has_image_from_plane;
        out.image_from_plane = header.image_from_plane;
        out.status = ContourStatus::NoObject.to_wire();
        out.len = 0;
        let extraction = self.extractor.extract(
            pixels,
            header.width_px as usize,
            header.height_px as usize,
            header.stride_bytes as usize,
        )?;
        out.threshold = u32::from(extraction.threshold());
        if let ObjectStatus::Object(object) = extraction.object() {
            self.objects += 1;
            let m = object.moments;
            out.status = ContourStatus::Found.to_wire();
            out.area_px2 = m.area_px2;
            out.centroid_px = m.centroid_px;
            out.central_moments_px4 = [m.mu20_px4, m.mu11_px4, m.mu02_px4];
            out.principal_axis_rad = object.principal_axis_rad;
            let mut n = 0;
            for (slot, p) in out
                .points_px
                .iter_mut()
                .zip(decimate(object.points, MAX_CONTOUR_POINTS))
            {
                *slot = [p.x as f32, p.y as f32];
                n += 1;
            }
            out.len = n as u32;
        }
        Ok(())
    }

    /// The pixel slice of the last frame read.
    pub fn last_read(&self) -> Option<ReadSlice> {
        self.last_read
    }

    /// The heartbeat's state and status line.
    pub fn health(&self) -> (ProcessState, String) {
        if self.frames == 0 {
            (ProcessState::Running, "waiting for frames".to_string())
        } else {
            (
                ProcessState::Running,
                format!("{} frames, {} with an object", self.frames, self.objects),
            )
        }
    }
}

/// Processes the newest frame waiting on `frames`, if any, and publishes its contour on
/// `contours`: the pixels are read in place from shared memory and the contour is written in
/// place into the loaned sample. The compute time is a cycle of `cycles`. Returns the frame's
/// seq and the compute time in ns.
pub fn process_latest(
    node: &mut ExtractorNode,
    frames: &dexpipe_runtime::FrameSubscriber,
    contours: &mut dexpipe_runtime::Publisher<Contour>,
    cycles: &CycleTimer,
) -> Result<Option<(u64, u64)>, TransportError> {
    let Some(frame) = frames.latest() else {
        return Ok(None);
    };
    let cycle = cycles.start();
    let header = frame.header();
    let mut failure = None;
    contours.publish(Some(header.header.stamp_ns), |out| {
        failure = node.extract_into(header, frame.pixels(), out).err();
    })?;
    let took = cycle.finish();
    if let Some(err) = failure {
        log::error!("frame {}: {err}; published as no object", header.header.seq);
    }
    Ok(Some((header.header.seq, took.as_nanos() as u64)))
}

/// The process loop: subscribes `camera/frame`, publishes `vision/contour` and the heartbeat,
/// until SIGINT or SIGTERM.
pub fn run(settings: &ExtractorConfig, transport: &Transport) -> Result<(), NodeError> {
    let mut node = ExtractorNode::new(settings)?;
    let frames = transport.frame_subscriber()?;
    let mut contours = transport.publisher::<Contour>()?;
    let waiter = Waiter::new()?;
    let on_frame = waiter.attach(&frames)?;
    // One cycle per frame, however often frames come: no budget.
    let cycles = transport.cycle_timer(None);
    let mut heartbeat = transport.heartbeat()?.start(&waiter, node.health())?;
    let mut woken = Woken::default();
    // `Err(Stop::Signal)` (SIGINT or SIGTERM) ends the loop.
    while let Ok(()) = waiter.wait(HEARTBEAT_PERIOD, &mut woken)? {
        if woken.fired(&on_frame) {
            process_latest(&mut node, &frames, &mut contours, &cycles)?;
        }
        heartbeat.report_if_due(&woken, || node.health())?;
    }
    // A frame already received is processed before leaving (the supervisor stops the
    // extractor once the camera has exited, so the camera's last frame may be waiting).
    process_latest(&mut node, &frames, &mut contours, &cycles)?;
    heartbeat.last_beat("stopping on a signal");
    Ok(())
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]

    use super::*;
    use contour_extraction::{Polarity, Selection, ThresholdMode};
    use ipc_types::{MsgHeader, PixelFormat};

    fn header(w: u32, h: u32, seq: u64) -> FrameHeader {
        FrameHeader {
            header: MsgHeader {
                seq,
                ..MsgHeader::default()
            },
            width_px: w,
            height_px: h,
            stride_bytes: w,
            format: PixelFormat::Mono8.to_wire(),
            has_image_from_plane: 1,
            image_from_plane: [[1.0, 0.0, 2.0], [0.0, 1.0, 3.0], [0.0, 0.0, 1.0]],
            ..FrameHeader::default()
        }
    }

    fn zeroed_contour() -> Box<Contour> {
        Box::new(Contour {
            header: MsgHeader::default(),
            source_frame_seq: 0,
            status: 0,
            len: 0,
            image_width_px: 0,
            image_height_px: 0,
            threshold: 0,
            has_image_from_plane: 0,
            image_from_plane: [[0.0; 3]; 3],
            area_px2: 0.0,
            centroid_px: [0.0; 2],
            central_moments_px4: [0.0; 3],
            principal_axis_rad: 0.0,
            points_px: [[0.0; 2]; MAX_CONTOUR_POINTS],
        })
    }

    #[test]
    fn a_square_is_found_with_its_moments_and_the_frame_seq() {
        let (w, h) = (40u32, 30u32);
        let mut px = vec![10u8; (w * h) as usize];
        for y in 10..20 {
            for x in 5..25 {
                px[(y * w + x) as usize] = 220;
            }
        }
        let mut node = ExtractorNode::new(&ExtractorConfig::default()).unwrap();
        let mut out = zeroed_contour();
        node.extract_into(&header(w, h, 7), &px, &mut out).unwrap();
        assert_eq!(out.source_frame_seq, 7);
        assert_eq!(out.status, ContourStatus::Found.to_wire());
        // The border polygon through pixel centres: 19 x 9 px rectangle, 56 border pixels.
        assert_eq!(out.len, 56);
        assert_eq!(out.area_px2, 19.0 * 9.0);
        assert_eq!(out.centroid_px, [14.5, 14.5]);
        assert_eq!(out.points()[0], [5.0, 10.0]);
        assert_eq!(out.image_width_px, w);
        assert_eq!(out.image_height_px, h);
        assert_eq!(out.has_image_from_plane, 1);
        assert_eq!(out.image_from_plane[0][2], 2.0);
        assert!(out.threshold >= 10 && out.threshold < 220);
        let mu20 = 19f64.powi(3) * 9.0 / 12.0;
        assert!((out.central_moments_px4[0] - mu20).abs() < 1e-9);
        assert!(out.principal_axis_rad.abs() < 1e-12);
        let read = node.last_read().unwrap();
        assert_eq!(read.addr, px.as_ptr() as usize);
        assert_eq!(read.len, px.len());
    }

    #[test]
    fn an_empty_frame_is_no_object_with_no_points() {
        let (w, h) = (32u32, 24u32);
        let px = vec![40u8; (w * h) as usize];
        let mut node = ExtractorNode::new(&ExtractorConfig::default()).unwrap();
        let mut out = zeroed_contour();
        node.extract_into(&header(w, h, 3), &px, &mut out).unwrap();
        assert_eq!(out.status, ContourStatus::NoObject.to_wire());
        assert_eq!(out.len, 0);
        assert_eq!(out.source_frame_seq, 3);
        let mut header = header(w, h, 4);
        header.stride_bytes = w - 1;
        assert!(node.extract_into(&header, &px, &mut out).is_err());
        assert_eq!(out.status, ContourStatus::NoObject.to_wire());
        assert_eq!(out.source_frame_seq, 4);
    }

    #[test]
    fn settings_parse_with_defaults_and_reject_unknown_keys() {
        let s: ExtractorConfig = toml::from_str("").unwrap();
        assert_eq!(s, ExtractorConfig::default());
        let s: ExtractorConfig = toml::from_str(
            "threshold = { fixed = 100 }\npolarity = \"dark_object\"\nselection = \"nearest\"\nmin_object_area_px2 = 4.0",
        )
        .unwrap();
        s.validate().unwrap();
        assert_eq!(s.threshold, ThresholdMode::Fixed(100));
        assert_eq!(s.polarity, Polarity::DarkObject);
        assert_eq!(s.selection, Selection::NearestToLast);
        assert!(toml::from_str::<ExtractorConfig>("treshold = \"otsu\"").is_err());
        assert!(toml::from_str::<ExtractorConfig>("threshold = \"mean\"").is_err());
        let bad = ExtractorConfig {
            min_object_area_px2: -1.0,
            ..ExtractorConfig::default()
        };
        assert_eq!(bad.validate().unwrap_err().key, "min_object_area_px2");
        let bad = ExtractorConfig {
            threshold: ThresholdMode::Fixed(255),
            ..ExtractorConfig::default()
        };
        assert_eq!(bad.validate().unwrap_err().key, "threshold.fixed");
    }
}
