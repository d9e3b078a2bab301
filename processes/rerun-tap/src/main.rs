//! `rerun-tap`: record every dexpipe stream to an `.rrd` file or stream it to a live viewer.

use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Duration;

use anyhow::{bail, Context as _};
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
    /// Check the settings and exit.
    #[arg(long)]
    check: bool,
}

/// How often the tap drains its subscribers: it is a recorder, so it batches (10 ms keeps the
/// 1 kHz streams' 256-deep buffers far from overflowing) instead of waking per message.
const DRAIN_PERIOD: Duration = Duration::from_millis(10);
const DISCOVERY_PERIOD: Duration = Duration::from_secs(1);
/// Longest the final flush may take (well inside the supervisor's grace period).
const FLUSH_TIMEOUT: Duration = Duration::from_secs(2);

fn load_settings(path: Option<&PathBuf>) -> anyhow::Result<TapSettings> {
    let settings = match path {
        Some(path) => {
            let text = std::fs::read_to_string(path)
                .with_context(|| format!("cannot read {}", path.display()))?;
            toml::from_str::<TapSettings>(&text)
                .with_context(|| format!("{}: invalid rerun-tap settings", path.display()))?
        }
        None => TapSettings::default(),
    };
    settings.validate()?;
    Ok(settings)
}

fn run(args: Args) -> anyhow::Result<()> {
    let settings = load_settings(args.settings.as_ref())?;
    let sink = match (&args.record, &args.connect) {
        (Some(file), _) => Sink::File(file.clone()),
        (None, Some(url)) => Sink::Viewer(url.clone()),
        (None, None) => bail!("give --record FILE or --connect [URL]"),
    };
    if args.check {
        return Ok(());
    }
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
    heartbeat.set_state(ProcessState::Stopping, "flushing the recording");
    let _ = heartbeat.beat();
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

fn main() -> ExitCode {
    env_logger::Builder::from_env(env_logger::Env::default().default_filter_or("info")).init();
    let args = Args::parse();
    let check = args.check;
    match run(args) {
        Ok(()) => ExitCode::SUCCESS,
        Err(err) => {
            eprintln!("rerun-tap: {err:#}");
            ExitCode::from(if check { 2 } else { 1 })
        }
    }
}
