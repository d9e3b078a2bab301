//! `dexpipe-tool`: the JSON command-line toolbox.
//!
//! Every command reads a JSON problem (from a file argument or stdin), runs exactly the library
//! code that the pipeline processes run, and prints a JSON answer on stdout. Malformed input is
//! reported with the path of the offending field and a non-zero exit code; nothing panics on
//! input.
//!
//! Each command lives in its own module under [`commands`] with a `clap::Args` struct and a
//! `run(args) -> Result<serde_json::Value, ToolError>` function.

// Lets command modules name this crate the way the binary does (`dexpipe_tools::...`).
extern crate self as dexpipe_tools;

pub mod commands;

use std::io::Read;
use std::path::{Path, PathBuf};

use serde::de::DeserializeOwned;

/// Parses a command-line value the way the pipeline file spells it (`bright_object`): the
/// library's own enum, one casing everywhere. For clap's `value_parser`.
pub fn parse_setting<T: DeserializeOwned>(value: &str) -> Result<T, String> {
    use serde::de::IntoDeserializer;
    T::deserialize(IntoDeserializer::<serde::de::value::Error>::into_deserializer(value))
        .map_err(|e| e.to_string())
}

/// Why a command could not produce an answer.
#[derive(Debug, thiserror::Error)]
pub enum ToolError {
    /// The command line itself is wrong (exit code 2).
    #[error("{0}")]
    Usage(String),
    /// An input file or stdin could not be read (exit code 2).
    #[error("cannot read {path}: {source}")]
    Io {
        path: String,
        #[source]
        source: std::io::Error,
    },
    /// The input is not the JSON the command expects; `field` is the path of the offending
    /// field, e.g. `contacts[2].normal` (exit code 2).
    #[error("invalid input at `{field}`: {message}")]
    Input { field: String, message: String },
    /// The input is well-formed but the computation could not be carried out (exit code 1).
    #[error("{0}")]
    Failed(String),
}

impl ToolError {
    /// The process exit code for this error.
    pub fn exit_code(&self) -> i32 {
        match self {
            ToolError::Failed(_) => 1,
            ToolError::Usage(_) | ToolError::Io { .. } | ToolError::Input { .. } => 2,
        }
    }

    /// An input error for a field that deserialised but holds a value the command rejects.
    pub fn input(field: impl Into<String>, message: impl Into<String>) -> Self {
        ToolError::Input {
            field: field.into(),
            message: message.into(),
        }
    }
}

/// Reads the JSON text of a problem from `file`, or from stdin when `file` is `None` or `-`.
pub fn read_input(file: Option<&Path>) -> Result<String, ToolError> {
    let mut text = String::new();
    match file {
        Some(path) if path != Path::new("-") => {
            text = std::fs::read_to_string(path).map_err(|source| ToolError::Io {
                path: path.display().to_string(),
                source,
            })?;
        }
        _ => {
            std::io::stdin()
                .read_to_string(&mut text)
                .map_err(|source| ToolError::Io {
                    path: "<stdin>".into(),
                    source,
                })?;
        }
    }
    Ok(text)
}

/// Parses `text` as `T`, naming the path of the offending field on error.
pub fn parse_json<T: DeserializeOwned>(text: &str) -> Result<T, ToolError> {
    let de = &mut serde_json::Deserializer::from_str(text);
    serde_path_to_error::deserialize(de).map_err(|err| {
        let path = err.path().to_string();
        let field = if path == "." {
            "<root>".to_string()
        } else {
            path
        };
        ToolError::Input {
            field,
            message: err.into_inner().to_string(),
        }
    })
}

/// Reads and parses the problem of a command that takes an optional input file.
pub fn read_problem<T: DeserializeOwned>(file: Option<&PathBuf>) -> Result<T, ToolError> {
    parse_json(&read_input(file.map(PathBuf::as_path))?)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[derive(Debug, serde::Deserialize)]
    #[serde(deny_unknown_fields)]
    #[allow(dead_code)]
    struct Problem {
        mu: f64,
        contacts: Vec<Contact>,
    }

    #[derive(Debug, serde::Deserialize)]
    #[serde(deny_unknown_fields)]
    #[allow(dead_code)]
    struct Contact {
        normal: [f64; 2],
    }

    #[test]
    fn malformed_input_names_the_field() {
        let err = parse_json::<Problem>(
            r#"{"mu": 0.3, "contacts": [{"normal": [1, 0]}, {"normal": "x"}]}"#,
        )
        .expect_err("must fail");
        match err {
            ToolError::Input { field, .. } => assert_eq!(field, "contacts[1].normal"),
            other => panic!("unexpected error {other:?}"),
        }
        let err = parse_json::<Problem>(r#"{"mu": 0.3}"#).expect_err("must fail");
        assert!(err.to_string().contains("contacts"), "{err}");
        assert_eq!(err.exit_code(), 2);
    }

    #[test]
    fn not_json_is_an_input_error() {
        let err = parse_json::<Problem>("mu = 3").expect_err("must fail");
        assert!(matches!(err, ToolError::Input { .. }));
    }
}
