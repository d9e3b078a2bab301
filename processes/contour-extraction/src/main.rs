//! `contour-extraction`: thresholds every `camera/frame` in place and publishes the selected
//! object's outer contour on `vision/contour` (see `contour_extraction::node`).

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::Context as _;
use clap::Parser;
use contour_extraction::node::{self, ExtractorSettings, PROCESS_NAME};
use ipc_types::Transport;

/// Extract the object's contour from every camera frame (thesis ch. 3).
#[derive(Parser)]
#[command(name = "contour-extraction", version, about, long_about = None)]
struct Args {
    /// Settings file (TOML), as written by the supervisor.
    #[arg(long, value_name = "FILE")]
    settings: Option<PathBuf>,
    /// iceoryx2 prefix of the run (default: $DEXPIPE_PREFIX, else dexpipe_).
    #[arg(long, value_name = "P")]
    prefix: Option<String>,
    /// Check the settings and exit (0, or 2 with the reason).
    #[arg(long)]
    check: bool,
}

fn load_settings(path: Option<&Path>) -> anyhow::Result<ExtractorSettings> {
    let settings = match path {
        Some(path) => {
            let text = std::fs::read_to_string(path)
                .with_context(|| format!("cannot read {}", path.display()))?;
            toml::from_str::<ExtractorSettings>(&text).with_context(|| {
                format!("{}: invalid contour-extraction settings", path.display())
            })?
        }
        None => ExtractorSettings::default(),
    };
    settings
        .validate()
        .context("invalid contour-extraction settings")?;
    Ok(settings)
}

fn run(args: Args) -> anyhow::Result<()> {
    let settings = load_settings(args.settings.as_deref())?;
    if args.check {
        return Ok(());
    }
    let prefix = args.prefix.unwrap_or_else(ipc_types::prefix_from_env);
    let transport = Transport::open(PROCESS_NAME, &prefix)
        .with_context(|| format!("cannot open the transport under the prefix {prefix:?}"))?;
    log::info!("extracting contours under the prefix {prefix:?} with {settings:?}");
    node::run(&settings, &transport)?;
    log::info!("stopped");
    Ok(())
}

fn main() -> ExitCode {
    env_logger::Builder::from_env(env_logger::Env::default().default_filter_or("info")).init();
    let args = Args::parse();
    let check = args.check;
    match run(args) {
        Ok(()) => ExitCode::SUCCESS,
        Err(err) => {
            eprintln!("contour-extraction: {err:#}");
            ExitCode::from(if check { 2 } else { 1 })
        }
    }
}
