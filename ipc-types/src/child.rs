//! The child-process contract of ARCHITECTURE.md in one place, so that every process binary is
//! a few lines: the standard arguments (`--settings FILE`, `--prefix P`, `--check`), the
//! settings file (TOML, parsed by the process's own `deny_unknown_fields` type, then
//! validated), logging, the transport under the run's prefix, and the exit codes (0 after a
//! clean stop, 1 when the run failed, 2 when the settings are wrong).

use std::fmt::Display;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

use clap::{CommandFactory, FromArgMatches};
use serde::de::DeserializeOwned;

use crate::transport::{prefix_from_env, Transport};

/// The arguments every process binary takes.
#[derive(Debug, clap::Parser)]
pub struct ChildArgs {
    /// Settings file (TOML), as written by the supervisor.
    #[arg(long, value_name = "FILE")]
    pub settings: Option<PathBuf>,
    /// iceoryx2 prefix of the run (default: $DEXPIPE_PREFIX, else dexpipe_).
    #[arg(long, value_name = "P")]
    pub prefix: Option<String>,
    /// Check the settings and exit (0, or 2 with the reason).
    #[arg(long)]
    pub check: bool,
}

/// Settings that cannot be used.
#[derive(Debug, thiserror::Error)]
pub enum SettingsError {
    /// The file cannot be read.
    #[error("cannot read {path}: {source}")]
    Read {
        path: String,
        #[source]
        source: std::io::Error,
    },
    /// The TOML does not parse, or a key is unknown or of the wrong type.
    #[error("{path}: invalid {process} settings: {message}")]
    Parse {
        path: String,
        process: String,
        message: String,
    },
    /// A value is out of range.
    #[error("invalid {process} settings: {message}")]
    Invalid { process: String, message: String },
}

/// A setting whose value cannot be used: its key and why. Every process's settings check
/// returns it; [`load_settings`] reports it as [`SettingsError::Invalid`].
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("key `{key}`: {reason}")]
pub struct InvalidSetting {
    /// The offending key, as written in the settings (`camera.fx_px`).
    pub key: String,
    /// What is wrong with its value.
    pub reason: String,
}

impl InvalidSetting {
    pub fn new(key: impl Into<String>, reason: impl Into<String>) -> Self {
        InvalidSetting {
            key: key.into(),
            reason: reason.into(),
        }
    }
}

/// Reads the settings of `process` from `path` (defaults without a file) and validates them.
pub fn load_settings<S: DeserializeOwned + Default, E: Display>(
    process: &str,
    path: Option<&Path>,
    validate: impl Fn(&S) -> Result<(), E>,
) -> Result<S, SettingsError> {
    let settings = match path {
        Some(path) => {
            let text = std::fs::read_to_string(path).map_err(|source| SettingsError::Read {
                path: path.display().to_string(),
                source,
            })?;
            toml::from_str::<S>(&text).map_err(|err| SettingsError::Parse {
                path: path.display().to_string(),
                process: process.to_string(),
                message: err.to_string().trim_end().to_string(),
            })?
        }
        None => S::default(),
    };
    validate(&settings).map_err(|err| SettingsError::Invalid {
        process: process.to_string(),
        message: err.to_string(),
    })?;
    Ok(settings)
}

/// The whole `main` of a process binary: parses [`ChildArgs`] (with `about` as the help text),
/// loads and validates the settings, exits after `--check`, opens the transport of `process`
/// under the run's prefix and runs `node` until it returns (on SIGINT/SIGTERM).
pub fn main<S, E1, E2>(
    process: &'static str,
    about: &'static str,
    validate: impl Fn(&S) -> Result<(), E1>,
    node: impl FnOnce(S, &Transport) -> Result<(), E2>,
) -> ExitCode
where
    S: DeserializeOwned + Default + std::fmt::Debug,
    E1: Display,
    E2: Display,
{
    env_logger::Builder::from_env(env_logger::Env::default().default_filter_or("info")).init();
    let command = ChildArgs::command()
        .name(process)
        .about(about)
        .version(env!("CARGO_PKG_VERSION"));
    let args = match ChildArgs::from_arg_matches(&command.get_matches()) {
        Ok(args) => args,
        Err(err) => err.exit(),
    };
    let settings = match load_settings(process, args.settings.as_deref(), validate) {
        Ok(settings) => settings,
        Err(err) => {
            eprintln!("{process}: {err}");
            return ExitCode::from(2);
        }
    };
    if args.check {
        return ExitCode::SUCCESS;
    }
    let prefix = args.prefix.unwrap_or_else(prefix_from_env);
    let transport = match Transport::open(process, &prefix) {
        Ok(transport) => transport,
        Err(err) => {
            eprintln!("{process}: cannot open the transport under the prefix {prefix:?}: {err}");
            return ExitCode::FAILURE;
        }
    };
    log::info!("running under the prefix {prefix:?} with {settings:?}");
    match node(settings, &transport) {
        Ok(()) => {
            log::info!("stopped");
            ExitCode::SUCCESS
        }
        Err(err) => {
            eprintln!("{process}: {err}");
            ExitCode::FAILURE
        }
    }
}
