//! The dexpipe supervisor: launches a pipeline from its TOML configuration, watches the
//! children's heartbeats, restarts them by policy, shuts them down in order, and inspects a
//! running pipeline (`topics`, `echo`, `status`).
//!
//! - [`config`]: the configuration schema, its checks and the dependency order;
//! - [`machine`]: the supervision logic as a pure state machine (events in, actions out);
//! - [`supervisor`]: the driver of a run (it performs the machine's actions) and its summary;
//! - [`inspect`]: the inspection commands.
//!
//! Every child process binary follows one contract: it reads the run's iceoryx2 prefix from
//! `DEXPIPE_PREFIX`, its settings from `--settings FILE` (a TOML table), validates them and
//! exits with code 2 on `--check`, publishes a heartbeat on `health/<name>` at 10 Hz, and
//! exits cleanly on SIGINT/SIGTERM.

pub mod child;
pub mod config;
pub mod console;
mod deadline;
pub mod inspect;
pub mod machine;
mod notice;
mod stop_order;
pub mod supervisor;
pub mod task;

pub use config::{ConfigError, PipelineConfig, DEFAULT_PIPELINE, DEFAULT_PIPELINE_NAME};
pub use supervisor::{check, run, summary, RunError, RunOptions, RunReport};
pub use task::{Incident, TaskReport};
