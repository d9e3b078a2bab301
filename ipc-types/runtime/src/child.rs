//! The child-process contract of ARCHITECTURE.md in one place, so that every process binary is
//! a few lines: the standard arguments (`--settings FILE`, `--prefix P`, `--check`), the
//! settings file (TOML, parsed by the process's own `deny_unknown_fields` type, then
//! validated), logging, the transport under the run's prefix, and the exit codes (0 after a
//! clean stop, 1 when the run failed, 2 when the settings are wrong).

use std::fmt::Display;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

use clap::{CommandFactory, FromArgMatches};
use dexpipe_world::{InvalidSetting, Model};
use serde::de::DeserializeOwned;

use crate::{prefix_from_env, process_from_env, Transport};

/// The arguments every process binary takes, and the process's own (`A`, e.g. the tap's
/// `--record`; [`NoArgs`] for none).
#[derive(Debug, clap::Parser)]
pub struct ChildArgs<A: clap::Args> {
    /// Settings file (TOML), as written by the supervisor.
    #[arg(long, value_name = "FILE")]
    pub settings: Option<PathBuf>,
    /// iceoryx2 prefix of the run (default: $DEXPIPE_PREFIX, else dexpipe_).
    #[arg(long, value_name = "P")]
    pub prefix: Option<String>,
    /// Check the settings and exit (0, or 2 with the reason).
    #[arg(long)]
    pub check: bool,
    /// The process's own arguments.
    #[command(flatten)]
    pub own: A,
}

/// No arguments beyond the standard ones.
#[derive(Debug, Clone, Copy, clap::Args)]
pub struct NoArgs;

/// Settings that cannot be used. Every key is named from the top of the pipeline file
/// (`processes.contact-controller.settings.design.p2`, `world.object.mass_kg`).
#[derive(Debug, thiserror::Error)]
pub enum SettingsError {
    /// The file cannot be read.
    #[error("cannot read {path}: {source}")]
    Read {
        path: String,
        #[source]
        source: std::io::Error,
    },
    /// The file is not TOML.
    #[error("{path}: {message}")]
    Syntax { path: String, message: String },
    /// A key is unknown, missing or of the wrong type.
    #[error("{path}: {key}: {message}")]
    Key {
        path: String,
        key: String,
        message: String,
    },
    /// A value is out of range.
    #[error(transparent)]
    Invalid(#[from] InvalidSetting),
}

/// Reads the settings of `process` from `path` (defaults without a file) and validates them.
///
/// The file is the process's own settings table (`[processes.<process>.settings]` of the
/// pipeline file) with the run's `[world]` and `[hand]` tables beside it, as the supervisor
/// writes it; both tables are optional (their defaults are the thesis's examples). The
/// process's keys are parsed with its `deny_unknown_fields` type `S`, then `validate` checks
/// them against the model.
pub fn load_settings<S: DeserializeOwned>(
    process: &str,
    path: Option<&Path>,
    validate: impl Fn(&S, &Model) -> Result<(), InvalidSetting>,
) -> Result<(S, Model), SettingsError> {
    let file = path.map_or_else(
        || "<no settings file>".to_string(),
        |p| p.display().to_string(),
    );
    let mut table = match path {
        Some(path) => {
            let text = std::fs::read_to_string(path).map_err(|source| SettingsError::Read {
                path: path.display().to_string(),
                source,
            })?;
            text.parse::<toml::Table>()
                .map_err(|err| SettingsError::Syntax {
                    path: path.display().to_string(),
                    message: err.to_string().trim_end().to_string(),
                })?
        }
        None => toml::Table::new(),
    };
    let mut model = toml::Table::new();
    for key in Model::TABLES {
        if let Some(value) = table.remove(key) {
            model.insert(key.to_string(), value);
        }
    }
    let model: Model = deserialize_at(&file, "", model)?;
    model.validate()?;
    let own = format!("processes.{process}.settings");
    let settings: S = deserialize_at(&file, &own, table)?;
    validate(&settings, &model).map_err(|err| {
        if err.is_model_key() {
            err
        } else {
            err.under(&own)
        }
    })?;
    Ok((settings, model))
}

/// Deserializes `table` of the settings file `file`, naming a bad key from `base`
/// (`base.design.p2`).
fn deserialize_at<T: DeserializeOwned>(
    file: &str,
    base: &str,
    table: toml::Table,
) -> Result<T, SettingsError> {
    serde_path_to_error::deserialize(toml::Value::Table(table)).map_err(|err| {
        let path = err.path().to_string();
        let key = match (base.is_empty(), path == ".") {
            (_, true) if base.is_empty() => "(top level)".to_string(),
            (_, true) => base.to_string(),
            (true, false) => path,
            (false, false) => format!("{base}.{path}"),
        };
        SettingsError::Key {
            path: file.to_string(),
            key,
            message: err.into_inner().to_string().trim_end().to_string(),
        }
    })
}

/// The whole `main` of a process binary: parses [`ChildArgs`] (with `about` as the help text),
/// loads and validates the settings, exits after `--check`, opens the transport (named by [`PROCESS_ENV`], else `process`)
/// under the run's prefix and runs `node` until it returns (on SIGINT/SIGTERM).
pub fn main<S, E>(
    process: &'static str,
    about: &'static str,
    validate: impl Fn(&S, &Model) -> Result<(), InvalidSetting>,
    node: impl FnOnce(S, Model, &Transport) -> Result<(), E>,
) -> ExitCode
where
    S: DeserializeOwned + std::fmt::Debug,
    E: Display,
{
    main_with(
        process,
        about,
        validate,
        |settings, model, _: NoArgs, transport| node(settings, model, transport),
    )
}

/// [`main`] for a process with arguments of its own (`A`), handed to `node`.
pub fn main_with<S, A, E>(
    process: &'static str,
    about: &'static str,
    validate: impl Fn(&S, &Model) -> Result<(), InvalidSetting>,
    node: impl FnOnce(S, Model, A, &Transport) -> Result<(), E>,
) -> ExitCode
where
    S: DeserializeOwned + std::fmt::Debug,
    A: clap::Args,
    E: Display,
{
    env_logger::Builder::from_env(env_logger::Env::default().default_filter_or("info")).init();
    let command = ChildArgs::<A>::command()
        .name(process)
        .about(about)
        .version(env!("CARGO_PKG_VERSION"));
    let args = match ChildArgs::<A>::from_arg_matches(&command.get_matches()) {
        Ok(args) => args,
        Err(err) => err.exit(),
    };
    // The supervisor's name for this process (its table and heartbeat), else the binary's.
    let name = process_from_env(process);
    let (settings, model) = match load_settings(&name, args.settings.as_deref(), validate) {
        Ok(loaded) => loaded,
        Err(err) => {
            eprintln!("{process}: {err}");
            return ExitCode::from(2);
        }
    };
    if args.check {
        return ExitCode::SUCCESS;
    }
    let prefix = args.prefix.unwrap_or_else(prefix_from_env);
    let transport = match Transport::open(&name, &prefix) {
        Ok(transport) => transport,
        Err(err) => {
            eprintln!("{process}: cannot open the transport under the prefix {prefix:?}: {err}");
            return ExitCode::FAILURE;
        }
    };
    log::info!("running under the prefix {prefix:?} with {settings:?} in {model:?}");
    match node(settings, model, args.own, &transport) {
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
