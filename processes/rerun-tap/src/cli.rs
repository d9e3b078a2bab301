//! `dexpipe-recording`: what can be done with a recording besides looking at it (`replay`,
//! `summary`); `dexpipe replay` runs it, so that only this crate links rerun.

use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Parser, Subcommand};

use crate::recording::Recording;
use crate::replay::{replay_into, ReplayError, ReplayOptions};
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
    /// timing (scaled by --speed). Exits 2 on a file that is not a recording of this schema
    /// version, or a truncated one.
    Replay(ReplayArgs),
    /// Print what a run did as JSON, read from its recording alone: task phases with their
    /// times, the plant's verdict, regrasp steps completed, restarts and drop counters per
    /// process, message counts and rates per stream.
    Summary {
        /// The recording (.rrd) written by the tap.
        recording: PathBuf,
    },
}

/// The arguments of `replay` (also `dexpipe replay`'s).
#[derive(clap::Args)]
struct ReplayArgs {
    /// The recording (.rrd) written by the tap.
    recording: PathBuf,
    /// iceoryx2 prefix of the pipeline to publish into.
    #[arg(long, value_name = "P")]
    prefix: String,
    /// The streams to publish (default: every recorded stream but the heartbeats).
    #[arg(long, value_delimiter = ',', value_name = "STREAM,...")]
    streams: Vec<String>,
    /// Recorded time per replayed time (2: twice as fast).
    #[arg(long, value_name = "X", default_value_t = 1.0)]
    speed: f64,
    /// Start this many seconds after the recording's first replayed message.
    #[arg(long, value_name = "S")]
    from: Option<f64>,
    /// Stop this many seconds after the recording's first replayed message.
    #[arg(long, value_name = "S")]
    to: Option<f64>,
}

/// Parses the command line and runs the command: exit 0, 1 (the transport failed) or 2 (the
/// command line or the recording is wrong).
pub fn main() -> ExitCode {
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
            let recording = match Recording::read(&args.recording) {
                Ok(recording) => recording,
                Err(err) => return fail(&err, 2),
            };
            let options = ReplayOptions {
                streams: args.streams,
                speed: args.speed,
                from_s: args.from,
                to_s: args.to,
            };
            match replay_into(&args.prefix, &recording, &options) {
                Ok(replayed) => {
                    let total: u64 = replayed.per_stream.values().sum();
                    eprintln!(
                        "dexpipe-recording: replayed {total} messages {:?}{}",
                        replayed.per_stream,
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
