//! `dexpipe-recording`: what can be done with a recording besides looking at it (`replay`,
//! `summary`); `dexpipe replay` runs it, so that only this crate links rerun.

use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Parser, Subcommand};

use crate::recording::Recording;
use crate::replay::{replay_into, Consumed, Pace, ReplayError, ReplayOptions};
use crate::summary::summarise;

/// Replay a dexpipe recording into a running pipeline, or summarise it.
#[derive(Parser)]
#[command(name = "dexpipe-recording", version, about, long_about = None)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Publish a recording's messages into a running pipeline, with their recorded relative
    /// timing (scaled by --speed) or as fast as the pipeline consumes them. Exits 2 on a file
    /// that is not a recording of this schema version, or a truncated one. Beats on
    /// health/<process> while it runs, so it can be a process (a source) of a pipeline file.
    Replay(ReplayArgs),
    /// Print what a run did as JSON, read from its recording alone: task phases with their
    /// times, the plant's verdict, regrasp steps completed, restarts and drop counters per
    /// process, message counts and rates per stream.
    Summary {
        /// The recording (.rrd) written by the tap.
        recording: PathBuf,
    },
}

/// A replay's own settings in a pipeline file: none (it is configured by its `args`), so
/// that a key there is an error rather than ignored.
#[derive(Debug, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ReplaySettings {}

/// The arguments of `replay` (also `dexpipe replay`'s).
#[derive(clap::Args)]
struct ReplayArgs {
    /// The recording (.rrd) written by the tap.
    recording: PathBuf,
    /// iceoryx2 prefix of the pipeline to publish into (default: $DEXPIPE_PREFIX, as a
    /// supervisor sets it, else dexpipe_).
    #[arg(long, value_name = "P")]
    prefix: Option<String>,
    /// The streams to publish (default: every recorded stream but the heartbeats).
    #[arg(long, value_delimiter = ',', value_name = "STREAM,...")]
    streams: Vec<String>,
    /// Recorded time per replayed time (2: twice as fast; default 1, and none with
    /// --as-fast-as-consumed alone).
    #[arg(long, value_name = "X")]
    speed: Option<f64>,
    /// Publish each message of the paced stream (--pace-on) only once a message derived from
    /// the one before has appeared on a stream that is not replayed (e.g. its contour), the
    /// others in recorded order between them; without --speed the recorded timing is ignored,
    /// with it the replay's clock stops while it waits.
    #[arg(long)]
    as_fast_as_consumed: bool,
    /// The stream --as-fast-as-consumed waits on (default: camera/frame when it is replayed,
    /// else the first replayed stream).
    #[arg(long, value_name = "STREAM", requires = "as_fast_as_consumed")]
    pace_on: Option<String>,
    /// With --as-fast-as-consumed: how long to wait for a message's consumption before going
    /// on (counted as not consumed).
    #[arg(
        long,
        value_name = "S",
        default_value_t = 2.0,
        requires = "as_fast_as_consumed"
    )]
    consume_timeout: f64,
    /// Start this many seconds after the recording's first replayed message.
    #[arg(long, value_name = "S")]
    from: Option<f64>,
    /// Stop this many seconds after the recording's first replayed message.
    #[arg(long, value_name = "S")]
    to: Option<f64>,
    /// The settings file a supervisor hands every process: the run's world and hand, and no
    /// settings of the replay's own (any key of its table is refused).
    #[arg(long, value_name = "FILE")]
    settings: Option<PathBuf>,
    /// Read and check the whole recording and the options, publish nothing (0, or 2 with the
    /// reason), as a supervisor does before starting a pipeline.
    #[arg(long)]
    check: bool,
}

/// Parses the command line and runs the command: exit 0, 1 (the transport failed) or 2 (the
/// command line or the recording is wrong).
pub fn main() -> ExitCode {
    env_logger::Builder::from_env(env_logger::Env::default().default_filter_or("info")).init();
    let cli = Cli::parse();
    match cli.command {
        Command::Summary { recording } => match Recording::read(&recording) {
            Ok(recording) => match serde_json::to_string_pretty(&summarise(&recording)) {
                Ok(json) => {
                    println!("{json}");
                    ExitCode::SUCCESS
                }
                Err(err) => fail(&err, 1),
            },
            Err(err) => fail(&err, 2),
        },
        Command::Replay(args) => {
            if let Some(settings) = &args.settings {
                let process = dexpipe_runtime::process_from_env("dexpipe-recording");
                let loaded = dexpipe_runtime::child::load_settings::<ReplaySettings>(
                    &process,
                    Some(settings),
                    |_, _| Ok(()),
                );
                if let Err(err) = loaded {
                    return fail(&err, 2);
                }
            }
            let recording = match Recording::read(&args.recording) {
                Ok(recording) => recording,
                Err(err) => return fail(&err, 2),
            };
            let options = ReplayOptions {
                streams: args.streams,
                pace: if args.as_fast_as_consumed {
                    Pace {
                        speed: args.speed,
                        consumed: Some(Consumed {
                            on: args.pace_on,
                            timeout_s: args.consume_timeout,
                        }),
                    }
                } else {
                    Pace::recorded(args.speed.unwrap_or(1.0))
                },
                from_s: args.from,
                to_s: args.to,
            };
            if args.check {
                return match options.check(&recording) {
                    Ok(()) => ExitCode::SUCCESS,
                    Err(err) => fail(&err, 2),
                };
            }
            let prefix = args.prefix.unwrap_or_else(dexpipe_runtime::prefix_from_env);
            match replay_into(&prefix, &recording, &options) {
                Ok(replayed) => {
                    let total: u64 = replayed.per_stream.values().sum();
                    eprintln!(
                        "dexpipe-recording: replayed {total} messages {:?}{}{}",
                        replayed.per_stream,
                        if replayed.not_consumed > 0 {
                            format!(", {} not seen consumed", replayed.not_consumed)
                        } else {
                            String::new()
                        },
                        if replayed.complete {
                            ""
                        } else {
                            " (stopped by a signal)"
                        }
                    );
                    ExitCode::SUCCESS
                }
                Err(err @ (ReplayError::Options(_) | ReplayError::Decode(_))) => fail(&err, 2),
                Err(err @ ReplayError::Transport(_)) => fail(&err, 1),
            }
        }
    }
}

fn fail(err: &dyn std::fmt::Display, code: u8) -> ExitCode {
    eprintln!("dexpipe-recording: {err}");
    ExitCode::from(code)
}
