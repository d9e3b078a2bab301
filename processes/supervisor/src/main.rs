//! `dexpipe`: parse the command line, run the command, map the outcome to an exit code
//! (0 success, 1 the run failed, 2 the configuration or the command line is wrong).

use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Duration;

use anyhow::Context as _;
use clap::{Parser, Subcommand};
use dexpipe_supervisor::{inspect, ConfigError, PipelineConfig, RunError, RunOptions};

/// Launch and inspect a dexpipe grasping pipeline.
#[derive(Parser)]
#[command(name = "dexpipe", version, about, long_about = None)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Run a pipeline: start its processes in dependency order, supervise, stop on Ctrl-C,
    /// at the end of the duration, or when every source has finished.
    Run {
        /// Pipeline configuration (TOML); without it the embedded config/pipeline.toml.
        config: Option<PathBuf>,
        /// Run length in seconds (overrides pipeline.duration_s).
        #[arg(long, value_name = "S")]
        duration: Option<f64>,
        /// Write the rerun recording to FILE (overrides pipeline.record).
        #[arg(long, value_name = "FILE")]
        record: Option<PathBuf>,
        /// iceoryx2 prefix of the run (overrides pipeline.prefix).
        #[arg(long, value_name = "P")]
        prefix: Option<String>,
        /// Directory for the per-process logs (overrides pipeline.log_dir).
        #[arg(long, value_name = "DIR")]
        log_dir: Option<PathBuf>,
        /// Also stream to a live rerun viewer at URL (default: a local viewer's
        /// rerun+http://127.0.0.1:9876/proxy), while the recording is still written; the tap
        /// starts a viewer there when none listens and one can be started.
        #[arg(long, value_name = "URL", num_args = 0..=1, default_missing_value = DEFAULT_VIEWER)]
        view: Option<String>,
        /// Check the configuration (and every process's settings) and exit.
        #[arg(long)]
        check: bool,
    },
    /// List the services of a running pipeline.
    Topics {
        /// iceoryx2 prefix of the run.
        #[arg(long, default_value = dexpipe_runtime::DEFAULT_PREFIX)]
        prefix: String,
    },
    /// Print the messages of one service of a running pipeline.
    Echo {
        /// Service name, e.g. plant/state or health/plant-simulator.
        service: String,
        /// iceoryx2 prefix of the run.
        #[arg(long, default_value = dexpipe_runtime::DEFAULT_PREFIX)]
        prefix: String,
        /// Stop after N messages.
        #[arg(short = 'n', long, value_name = "N")]
        count: Option<u64>,
    },
    /// Print the latest heartbeat of every process of a running pipeline.
    Status {
        /// iceoryx2 prefix of the run.
        #[arg(long, default_value = dexpipe_runtime::DEFAULT_PREFIX)]
        prefix: String,
    },
    /// Print the wire format as JSON: the schema version, every message type's size,
    /// alignment and field offsets, every service's payload type name and QoS (for clients
    /// in other languages, e.g. the Python client's layout check).
    Layouts,
    /// Publish a recording's messages into a running pipeline: `dexpipe replay RUN.rrd
    /// --prefix P [--streams camera/frame,plant/state] [--speed X] [--as-fast-as-consumed]
    /// [--from S --to S]`. Runs
    /// `dexpipe-recording replay` (installed beside `dexpipe`: only the tap's crate reads
    /// rerun recordings); exits 2 on a file that is not a recording of this schema version.
    #[command(disable_help_flag = true)]
    Replay {
        /// The arguments of `dexpipe-recording replay` (`--help` lists them).
        #[arg(trailing_var_arg = true, allow_hyphen_values = true, num_args = 0..)]
        args: Vec<std::ffi::OsString>,
    },
    /// Print what a recorded run did as JSON, from its recording alone (`dexpipe
    /// recording-summary RUN.rrd`): task phases with their times, the plant's verdict,
    /// regrasp steps, restarts and drops per process, count and rate per stream. Runs
    /// `dexpipe-recording summary`.
    #[command(disable_help_flag = true)]
    RecordingSummary {
        /// The arguments of `dexpipe-recording summary` (`--help` lists them).
        #[arg(trailing_var_arg = true, allow_hyphen_values = true, num_args = 0..)]
        args: Vec<std::ffi::OsString>,
    },
}

/// Where `--view` streams without a URL: the port a local rerun viewer listens on.
const DEFAULT_VIEWER: &str = "rerun+http://127.0.0.1:9876/proxy";

/// The binary that reads recordings (rerun-tap's), installed beside `dexpipe`.
const RECORDING_TOOL: &str = "dexpipe-recording";

/// Runs `dexpipe-recording <command> args...` and exits with its code (2 when it is missing).
fn run_recording_tool(command: &str, args: &[std::ffi::OsString]) -> ExitCode {
    let Some(exe) = bin_dir().map(|dir| dir.join(RECORDING_TOOL)) else {
        eprintln!("dexpipe: cannot locate its own directory to find {RECORDING_TOOL}");
        return ExitCode::from(2);
    };
    match std::process::Command::new(&exe)
        .arg(command)
        .args(args)
        .status()
    {
        Ok(status) => match status.code() {
            Some(code) => ExitCode::from(u8::try_from(code).unwrap_or(1)),
            None => ExitCode::FAILURE,
        },
        Err(err) => {
            eprintln!("dexpipe: cannot run {}: {err}", exe.display());
            ExitCode::from(2)
        }
    }
}

fn bin_dir() -> Option<PathBuf> {
    std::env::current_exe()
        .ok()
        .and_then(|exe| exe.parent().map(PathBuf::from))
}

fn load(config: Option<&PathBuf>) -> Result<PipelineConfig, ConfigError> {
    let bin_dir = bin_dir();
    match config {
        Some(path) => PipelineConfig::load(path, bin_dir.as_deref()),
        None => PipelineConfig::parse(
            dexpipe_supervisor::DEFAULT_PIPELINE,
            dexpipe_supervisor::DEFAULT_PIPELINE_NAME,
            bin_dir.as_deref(),
        ),
    }
}

fn main() -> ExitCode {
    env_logger::Builder::from_env(env_logger::Env::default().default_filter_or("warn")).init();
    let cli = Cli::parse();
    match cli.command {
        Command::Run {
            config,
            duration,
            record,
            prefix,
            log_dir,
            view,
            check,
        } => {
            let config = match load(config.as_ref()) {
                Ok(config) => config,
                Err(err) => {
                    eprintln!("dexpipe: {err}");
                    return ExitCode::from(2);
                }
            };
            if let Some(d) = duration {
                if !(d.is_finite() && d > 0.0) {
                    eprintln!("dexpipe: --duration: expected a positive number of seconds");
                    return ExitCode::from(2);
                }
            }
            let options = RunOptions {
                duration_s: duration,
                record,
                prefix,
                log_dir,
                view,
            };
            if check {
                if let Err(err) = dexpipe_supervisor::check(&config, &options) {
                    eprintln!("dexpipe: {err}");
                    return ExitCode::from(2);
                }
                println!(
                    "{}: {} processes in start order: {}",
                    config.source_name,
                    config.processes.len(),
                    config
                        .processes
                        .iter()
                        .map(|p| p.name.as_str())
                        .collect::<Vec<_>>()
                        .join(", ")
                );
                return ExitCode::SUCCESS;
            }
            match dexpipe_supervisor::run(&config, &options) {
                Ok(report) => {
                    eprint!("{}", dexpipe_supervisor::summary(&report));
                    if report.succeeded() {
                        ExitCode::SUCCESS
                    } else {
                        ExitCode::FAILURE
                    }
                }
                Err(err @ RunError::Settings { .. }) => {
                    eprintln!("dexpipe: {err}");
                    ExitCode::from(2)
                }
                Err(err) => {
                    eprintln!(
                        "dexpipe: {:#}",
                        anyhow::Error::from(err).context("the run could not start")
                    );
                    ExitCode::FAILURE
                }
            }
        }
        Command::Topics { prefix } => report(inspect::topics(&prefix).map(|t| print!("{t}"))),
        Command::Echo {
            service,
            prefix,
            count,
        } => report(inspect::echo(&prefix, &service, count)),
        Command::Status { prefix } => {
            report(inspect::status(&prefix, Duration::from_millis(500)).map(|t| print!("{t}")))
        }
        Command::Replay { args } => run_recording_tool("replay", &args),
        Command::RecordingSummary { args } => run_recording_tool("summary", &args),
        Command::Layouts => {
            print!("{}", ipc_types::layouts::wire_format().to_json());
            ExitCode::SUCCESS
        }
    }
}

fn report(result: Result<(), inspect::InspectError>) -> ExitCode {
    match result.context("inspection failed") {
        Ok(()) => ExitCode::SUCCESS,
        Err(err) => {
            eprintln!("dexpipe: {err:#}");
            ExitCode::FAILURE
        }
    }
}
