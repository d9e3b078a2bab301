//! `rerun-tap`: record every dexpipe stream to an `.rrd` file or stream it to a live viewer.

use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Duration;

use anyhow::bail;
use clap::Parser;
use ipc_types::{ProcessState, Transport, Waiter, Woken, HEARTBEAT_PERIOD};
use rerun_tap::{Sink, Tap, TapSettings};

/// Subscribe to every dexpipe stream and log it to rerun.
#[derive(Parser)]
#[command(name = "rerun-tap", version, about, long_about = None)]
struct Args {
    /// Write an .rrd recording to FILE.
    #[arg(long, value_name = "FILE", conflicts_with = "connect")]
    record: Option<PathBuf>,
    /// Stream to a live viewer (default URL of `rerun`'s viewer when given without a value).
    #[arg(long, value_name = "URL", num_args = 0..=1, default_missing_value = "rerun+http://127.0.0.1:9876/proxy")]
    connect: Option<String>,
    /// Settings file (TOML), as written by the supervisor.
    #[arg(long, value_name = "FILE")]
    settings: Option<PathBuf>,
    /// iceoryx2 prefix of the run (default: $DEXPIPE_PREFIX, else dexpipe_).
    #[arg(long, value_name = "P")]
    prefix: Option<String>,
    /// Check the settings and the sink and exit (0, or 2 with the reason).
    #[arg(long)]
    check: bool,
}

/// How often the tap drains its subscribers: it is a recorder, so it batches (10 ms keeps the
/// 1 kHz streams' 256-deep buffers far from overflowing) instead of waking per message.
const DRAIN_PERIOD: Duration = Duration::from_millis(10);
const DISCOVERY_PERIOD: Duration = Duration::from_secs(1);
/// Longest the final flush may take (well inside the supervisor's grace period).
const FLUSH_TIMEOUT: Duration = Duration::from_secs(2);

fn main() -> ExitCode {
    env_logger::Builder::from_env(env_logger::Env::default().default_filter_or("info")).init();
    let args = Args::parse();
    let (err, code) = match setup(&args) {
        Ok(_) if args.check => return ExitCode::SUCCESS,
        Ok((settings, sink)) => match run(args, settings, sink) {
            Ok(()) => return ExitCode::SUCCESS,
            Err(err) => (err, 1),
        },
        Err(err) => (err, 2),
    };
    eprintln!("rerun-tap: {err:#}");
    ExitCode::from(code)
}

/// The settings (the child contract of `ipc_types::child`) and the sink.
fn setup(args: &Args) -> anyhow::Result<(TapSettings, Sink)> {
    let settings = ipc_types::child::load_settings(
        "rerun-tap",
        args.settings.as_deref(),
        TapSettings::validate,
    )?;
    let sink = match (&args.record, &args.connect) {
        (Some(file), _) => Sink::File(file.clone()),
        (None, Some(url)) => Sink::Viewer(url.clone()),
        (None, None) => bail!("give --record FILE or --connect [URL]"),
    };
    Ok((settings, sink))
}

fn run(args: Args, settings: TapSettings, sink: Sink) -> anyhow::Result<()> {
    let prefix = args.prefix.unwrap_or_else(ipc_types::prefix_from_env);
    let transport = Transport::open("rerun-tap", &prefix)?;
    let mut heartbeat = transport.heartbeat()?;
    let mut tap = Tap::new(&transport, settings, &sink)?;
    tap.discover_health()?;
    let waiter = Waiter::new()?;
    let drain = waiter.every(DRAIN_PERIOD)?;
    let beat = waiter.every(HEARTBEAT_PERIOD)?;
    let discover = waiter.every(DISCOVERY_PERIOD)?;
    let mut woken = Woken::default();
    heartbeat.set_state(ProcessState::Running, &format!("recording to {sink:?}"));
    heartbeat.beat()?;
    while waiter.wait(DISCOVERY_PERIOD, &mut woken)?.is_ok() {
        if woken.fired(&drain) {
            let started = std::time::Instant::now();
            tap.drain()?;
            transport
                .counters()
                .set_last_cycle_ns(started.elapsed().as_nanos() as u64);
        }
        if woken.fired(&discover) {
            tap.discover_health()?;
        }
        if woken.fired(&beat) {
            heartbeat.beat()?;
        }
    }
    heartbeat.last_beat("flushing the recording");
    tap.drain()?;
    tap.flush(FLUSH_TIMEOUT)?;
    let counts = tap.counts();
    log::info!(
        "recorded {:?}; {} frames skipped by the image rate",
        counts.per_stream,
        counts.frames_skipped
    );
    Ok(())
}
