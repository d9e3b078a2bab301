//! Test fixture: publishes `test/sequence` and `plant/state` at a fixed rate (optionally with
//! malformed messages mixed in) and one message of every other stream at 30 Hz, so that a
//! recording holds every stream. Follows the child contract of the supervisor.

use std::path::PathBuf;
use std::process::ExitCode;
use std::time::{Duration, Instant};

use clap::Parser;
use dexpipe_runtime::*;
use dexpipe_tests::Sequence;
use dexpipe_world::InvalidSetting;
use ipc_types::*;

#[derive(Parser)]
struct Args {
    #[arg(long)]
    settings: Option<PathBuf>,
    #[arg(long)]
    check: bool,
}

#[derive(Debug, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
struct Settings {
    /// Messages per second on test/sequence and plant/state.
    rate_hz: f64,
    /// Messages to send, then exit 0 (0: until stopped).
    count: u64,
    /// Also publish every other stream at 30 Hz.
    all_streams: bool,
    /// Without `all_streams`, still publish `vision/contour` at 30 Hz (a square, status
    /// Found): a planner's input, with no other grasp/plan publisher beside it.
    contours: bool,
    /// Every Nth plant/state message is malformed (alternately NaN and a length over
    /// capacity); 0: none.
    malformed_every: u64,
}

impl Default for Settings {
    fn default() -> Self {
        Self {
            rate_hz: 1000.0,
            count: 0,
            all_streams: true,
            contours: false,
            malformed_every: 0,
        }
    }
}

const SIDE_PERIOD: Duration = Duration::from_millis(33);
const WIDTH: u32 = 320;
const HEIGHT: u32 = 240;

fn run(args: Args) -> anyhow::Result<()> {
    let (settings, _model) = child::load_settings(
        "test-source",
        args.settings.as_deref(),
        |s: &Settings, _| InvalidSetting::positive("rate_hz", s.rate_hz),
    )?;
    if args.check {
        return Ok(());
    }
    let transport = Transport::open("test-source", &prefix_from_env())?;
    let mut sequence = transport.publisher::<Sequence>()?;
    let mut states = transport.publisher::<PlantState>()?;
    let mut side = if settings.all_streams {
        Some(SideStreams {
            frames: transport.frame_publisher((WIDTH * HEIGHT) as usize)?,
            contours: transport.publisher()?,
            plans: transport.publisher()?,
            tracked: transport.publisher()?,
            setpoints: transport.publisher()?,
            commands: transport.publisher()?,
        })
    } else {
        None
    };
    let mut contours_only = if !settings.all_streams && settings.contours {
        Some(transport.publisher::<Contour>()?)
    } else {
        None
    };
    let waiter = Waiter::new()?;
    let tick = waiter.every(Duration::from_secs_f64(1.0 / settings.rate_hz))?;
    let side_tick = waiter.every(SIDE_PERIOD)?;
    let publishing = || (ProcessState::Running, "publishing".to_string());
    let mut heartbeat = transport.heartbeat()?.start(&waiter, publishing())?;
    let mut woken = Woken::default();
    let started = Instant::now();
    let mut sent = 0u64;
    while waiter.wait(HEARTBEAT_PERIOD, &mut woken)?.is_ok() {
        if woken.fired(&tick) {
            // Catch up on late ticks so that the rate holds on average.
            let due = (started.elapsed().as_secs_f64() * settings.rate_hz) as u64 + 1;
            let due = if settings.count > 0 {
                due.min(settings.count)
            } else {
                due
            };
            while sent < due {
                sent += 1;
                let value = sent;
                sequence.publish(None, |m| {
                    m.value = value;
                    m.payload = 1.0;
                })?;
                let malformed =
                    settings.malformed_every > 0 && sent.is_multiple_of(settings.malformed_every);
                let kind = (sent / settings.malformed_every.max(1)) % 2;
                states.publish(None, |s| {
                    s.sim_time_ns = value * 1_000_000;
                    s.num_fingers = 3;
                    s.object_status = ObjectStatus::Held.to_wire();
                    s.status = PlantStatus::Ok.to_wire();
                    s.world_from_camera = IDENTITY_TRANSFORM;
                    s.world_from_object = IDENTITY_TRANSFORM;
                    for (i, f) in s.fingers.iter_mut().take(3).enumerate() {
                        f.position_m = 1e-3 * (value as f64 * 1e-3 + i as f64).sin();
                        f.force_n = 5.0;
                        f.in_contact = 1;
                    }
                    if malformed {
                        if kind == 0 {
                            s.fingers[0].force_n = f64::NAN;
                        } else {
                            s.num_fingers = 99;
                        }
                    }
                })?;
            }
            if settings.count > 0 && sent >= settings.count {
                heartbeat.report(publishing())?;
                log::info!("sent {sent} messages, finishing");
                break;
            }
        }
        if woken.fired(&side_tick) {
            if let Some(side) = &mut side {
                side.publish(sent)?;
            }
            if let Some(contours) = &mut contours_only {
                publish_square(contours, 0)?;
            }
        }
        heartbeat.report_if_due(&woken, publishing)?;
    }
    Ok(())
}

struct SideStreams {
    frames: FramePublisher,
    contours: Publisher<Contour>,
    plans: Publisher<GraspPlan>,
    tracked: Publisher<TrackedGrasp>,
    setpoints: Publisher<ForceSetpoint>,
    commands: Publisher<ControlCommand>,
}

impl SideStreams {
    fn publish(&mut self, n: u64) -> Result<(), TransportError> {
        let header = FrameHeader {
            width_px: WIDTH,
            height_px: HEIGHT,
            stride_bytes: WIDTH,
            format: PixelFormat::Mono8.to_wire(),
            intrinsics: Intrinsics {
                fx_px: 300.0,
                fy_px: 300.0,
                cx_px: 160.0,
                cy_px: 120.0,
            },
            ..FrameHeader::default()
        };
        let frame_seq = self.frames.publish(header, None, |pixels| {
            for (i, p) in pixels.iter_mut().enumerate() {
                *p = ((i as u64 + n) % 251) as u8;
            }
        })?;
        publish_square(&mut self.contours, frame_seq)?;
        self.plans.publish(None, |p| {
            p.status = PlanStatus::Planned.to_wire();
            p.num_contacts = 3;
            for (i, c) in p.contacts.iter_mut().take(3).enumerate() {
                c.boundary_index = i as u32;
                c.finger = i as u32;
                c.position_m = [0.01 * i as f64, 0.0, 0.0];
                c.normal = [1.0, 0.0, 0.0];
            }
            p.force_closure = 1;
            p.mu = 0.3;
            p.num_boundary = 4;
            p.boundary_m[..4].copy_from_slice(&[
                [0.0, 0.0],
                [0.01, 0.0],
                [0.01, 0.01],
                [0.0, 0.01],
            ]);
            p.start = [0, 1, 2];
            p.set_grid_bit(1, 2);
        })?;
        self.tracked.publish(None, |t| {
            t.method = TrackMethod::Relative.to_wire();
            t.status = TrackStatus::Translated.to_wire();
            t.num_points = 2;
            t.image_points_px[0] = [100.0, 120.0];
            t.image_points_px[1] = [220.0, 120.0];
        })?;
        self.setpoints.publish(None, |f| {
            f.status = AllocationStatus::Optimal.to_wire();
            f.num_contacts = 3;
            f.forces_n[0] = [2.0, 0.1, 0.0];
            f.norm_n = 2.0;
        })?;
        self.commands.publish(None, |c| {
            c.phase = TaskPhase::Hold.to_wire();
            c.status = CommandStatus::Ok.to_wire();
            c.num_fingers = 3;
        })?;
        Ok(())
    }
}

/// A 120 x 80 px rectangle found in frame `frame_seq`.
fn publish_square(contours: &mut Publisher<Contour>, frame_seq: u64) -> Result<(), TransportError> {
    contours.publish(None, |c| {
        c.source_frame_seq = frame_seq;
        c.status = ContourStatus::Found.to_wire();
        c.image_width_px = WIDTH;
        c.image_height_px = HEIGHT;
        let square = [[100.0, 80.0], [220.0, 80.0], [220.0, 160.0], [100.0, 160.0]];
        c.points_px[..4].copy_from_slice(&square);
        c.len = 4;
        c.area_px2 = 120.0 * 80.0;
        c.centroid_px = [160.0, 120.0];
    })?;
    Ok(())
}

fn main() -> ExitCode {
    env_logger::Builder::from_env(env_logger::Env::default().default_filter_or("info")).init();
    let args = Args::parse();
    let check = args.check;
    match run(args) {
        Ok(()) => ExitCode::SUCCESS,
        Err(err) => {
            eprintln!("test-source: {err:#}");
            ExitCode::from(if check { 2 } else { 1 })
        }
    }
}
