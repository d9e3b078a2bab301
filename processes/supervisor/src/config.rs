//! The pipeline configuration: TOML, parsed with `deny_unknown_fields`, checked as a whole
//! (dependencies, cycles, binaries) before anything starts.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use dexpipe_world::{Hand, Model, World};
use serde::Deserialize;

/// The default pipeline, embedded so that `dexpipe run` works on a fresh machine.
pub const DEFAULT_PIPELINE: &str = include_str!("../../../config/pipeline.toml");
/// The name the embedded default pipeline is reported under.
pub const DEFAULT_PIPELINE_NAME: &str = "<embedded config/pipeline.toml>";

/// A configuration that cannot be used. Each variant names the file and, where it applies,
/// the key.
#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    /// The file cannot be read.
    #[error("{file}: cannot read: {source}")]
    Read {
        file: String,
        #[source]
        source: std::io::Error,
    },
    /// The TOML does not parse, or a key is unknown, missing or of the wrong type.
    #[error("{file}: {message}")]
    Parse { file: String, message: String },
    /// A key holds a value out of its range.
    #[error("{file}: key `{key}`: {message}")]
    Value {
        file: String,
        key: String,
        message: String,
    },
    /// A process's `depends_on` or `stop_after` (the `key`) names one that is not configured.
    #[error("{file}: key `processes.{process}.{key}`: no process named {missing:?} is configured")]
    UnknownDependency {
        file: String,
        process: String,
        key: &'static str,
        missing: String,
    },
    /// The `depends_on` or `stop_after` lists (the `key`) form a cycle.
    #[error("{file}: the `{key}` lists form a cycle: {}", cycle.join(" -> "))]
    Cycle {
        file: String,
        key: &'static str,
        cycle: Vec<String>,
    },
    /// A process's binary cannot be found.
    #[error("{file}: key `processes.{process}.binary`: cannot find the executable {binary:?} (looked next to dexpipe in {searched} and on PATH)")]
    MissingBinary {
        file: String,
        process: String,
        binary: String,
        searched: String,
    },
}

/// When a child is restarted.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum RestartPolicy {
    /// Never: the run fails when the child dies (if it is required).
    Never,
    /// When it exits with a non-zero code, dies of a signal, or goes silent.
    OnFailure,
    /// Whenever it exits or goes silent.
    Always,
}

/// The `[pipeline]` table.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PipelineSection {
    /// A name for logs and the summary.
    #[serde(default = "default_name")]
    pub name: String,
    /// The iceoryx2 prefix of the run: every shared-memory file of the run starts with it.
    #[serde(default = "default_prefix")]
    pub prefix: String,
    /// Run length, s; absent: until SIGINT/SIGTERM or until every source has finished.
    pub duration_s: Option<f64>,
    /// Time the children get to exit after the stop request, s.
    #[serde(default = "default_grace")]
    pub grace_period_s: f64,
    /// Time a child gets to publish its first heartbeat, s.
    #[serde(default = "default_startup")]
    pub startup_timeout_s: f64,
    /// Heartbeat silence after which a running child counts as hung, s.
    #[serde(default = "default_silence")]
    pub heartbeat_timeout_s: f64,
    /// Directory of the per-child log files.
    #[serde(default = "default_log_dir")]
    pub log_dir: PathBuf,
    /// Recording written by the recorder process when `--record` is not given.
    pub record: Option<PathBuf>,
    /// When true the run succeeds only if the plant reported the object held at some point.
    #[serde(default)]
    pub require_held: bool,
}

fn default_name() -> String {
    "pipeline".into()
}
fn default_prefix() -> String {
    dexpipe_runtime::DEFAULT_PREFIX.into()
}
fn default_grace() -> f64 {
    3.0
}
fn default_startup() -> f64 {
    15.0
}
fn default_silence() -> f64 {
    1.5
}
fn default_log_dir() -> PathBuf {
    PathBuf::from("dexpipe-logs")
}
fn default_crash_loop_window() -> f64 {
    10.0
}
fn default_crash_loop_backoff() -> f64 {
    0.5
}
fn default_crash_loop_backoff_max() -> f64 {
    8.0
}
fn default_limit() -> u32 {
    3
}
/// Most restarts `restart_limit` may allow: far more than a run can use, and few enough that
/// the restart count (a `u32`) can never overflow.
pub const MAX_RESTART_LIMIT: u32 = 10_000;
/// Shortest `heartbeat_timeout_s`: two heartbeat periods, so that a child is never killed as
/// silent between two of its beats.
pub const MIN_HEARTBEAT_TIMEOUT_S: f64 = 2.0 * ipc_types::HEARTBEAT_PERIOD.as_secs_f64();

fn default_true() -> bool {
    true
}

/// One `[processes.<name>]` table.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ProcessSection {
    /// Executable name (looked up next to `dexpipe`, then on PATH) or path.
    pub binary: String,
    /// Extra command-line arguments.
    #[serde(default)]
    pub args: Vec<String>,
    /// Processes that must be ready (first heartbeat) before this one starts.
    #[serde(default)]
    pub depends_on: Vec<String>,
    /// Processes that must have exited before this one is sent SIGTERM at shutdown: its
    /// upstream in the data flow, so that what they sent last is still received. Every
    /// process but the sources is stopped after every source anyway, and the recorder after
    /// everything else.
    #[serde(default)]
    pub stop_after: Vec<String>,
    /// A source produces data from outside (camera, plant): stopped first at shutdown.
    #[serde(default)]
    pub source: bool,
    /// The recorder (rerun tap): receives `--record FILE`, stopped last.
    #[serde(default)]
    pub recorder: bool,
    /// When false, the run does not fail when this process fails for good.
    #[serde(default = "default_true")]
    pub required: bool,
    /// Restart policy.
    #[serde(default = "default_restart")]
    pub restart: RestartPolicy,
    /// An exit within this long of the previous exit (of the process it restarted) continues
    /// a crash loop, s. The first exit of a loop is restarted at once.
    #[serde(default = "default_crash_loop_window")]
    pub crash_loop_window_s: f64,
    /// Delay before the second restart of a crash loop, doubled for each further one, s.
    #[serde(default = "default_crash_loop_backoff")]
    pub crash_loop_backoff_s: f64,
    /// Longest delay before a restart in a crash loop, s.
    #[serde(default = "default_crash_loop_backoff_max")]
    pub crash_loop_backoff_max_s: f64,
    /// Most restarts in one run.
    #[serde(default = "default_limit")]
    pub restart_limit: u32,
    /// Run the child under the real-time FIFO scheduler at this priority (1..=99): the
    /// 1 kHz loop's processes, so that the rest of the pipeline cannot delay their answer.
    /// Not applied (a warning) where the supervisor may not (no CAP_SYS_NICE, or an
    /// RLIMIT_RTPRIO below it).
    #[serde(default)]
    pub realtime_priority: Option<u8>,
    /// Environment variables for the child.
    #[serde(default)]
    pub env: BTreeMap<String, String>,
    /// The process's own settings; handed to it as a TOML file with `--settings FILE`.
    pub settings: Option<toml::Table>,
}

fn default_restart() -> RestartPolicy {
    RestartPolicy::OnFailure
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
struct FileSchema {
    pipeline: PipelineSection,
    /// `[world]`, declared once for every process.
    #[serde(default)]
    world: World,
    /// `[hand]`, declared once for every process.
    #[serde(default)]
    hand: Hand,
    #[serde(default)]
    processes: BTreeMap<String, ProcessSection>,
}

/// A process of a checked configuration.
#[derive(Debug, Clone)]
pub struct ProcessSpec {
    /// The process name (its heartbeat service is `health/<name>`).
    pub name: String,
    /// The resolved executable.
    pub executable: PathBuf,
    /// Its configuration.
    pub section: ProcessSection,
}

/// A checked pipeline configuration.
#[derive(Debug, Clone)]
pub struct PipelineConfig {
    /// Where it came from, for messages.
    pub source_name: String,
    /// The `[pipeline]` table.
    pub pipeline: PipelineSection,
    /// `[world]` and `[hand]`: written into every child's settings file.
    pub model: Model,
    /// The processes in start order (every process after its dependencies).
    pub processes: Vec<ProcessSpec>,
}

impl PipelineConfig {
    /// Reads and checks the configuration in `path`.
    pub fn load(path: &Path, bin_dir: Option<&Path>) -> Result<Self, ConfigError> {
        let file = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|source| ConfigError::Read {
            file: file.clone(),
            source,
        })?;
        Self::parse(&text, &file, bin_dir)
    }

    /// Parses and checks configuration text; `file` names it in errors.
    pub fn parse(text: &str, file: &str, bin_dir: Option<&Path>) -> Result<Self, ConfigError> {
        let schema: FileSchema = toml::from_str(text).map_err(|err| ConfigError::Parse {
            file: file.to_string(),
            message: err.to_string().trim_end().replace('\n', "\n  "),
        })?;
        check_values(&schema, file)?;
        let order = order_by(&schema.processes, OrderBy::DependsOn, file)?;
        check_stop_order(&schema.processes, file)?;
        let processes = order
            .into_iter()
            .map(|name| {
                let section = schema.processes[&name].clone();
                let executable = resolve_binary(&section.binary, bin_dir).ok_or_else(|| {
                    ConfigError::MissingBinary {
                        file: file.to_string(),
                        process: name.clone(),
                        binary: section.binary.clone(),
                        searched: bin_dir
                            .map(|d| d.display().to_string())
                            .unwrap_or_else(|| "<unknown>".into()),
                    }
                })?;
                Ok(ProcessSpec {
                    name,
                    executable,
                    section,
                })
            })
            .collect::<Result<Vec<_>, ConfigError>>()?;
        Ok(Self {
            source_name: file.to_string(),
            pipeline: schema.pipeline,
            model: Model {
                world: schema.world,
                hand: schema.hand,
            },
            processes,
        })
    }
}

fn check_values(schema: &FileSchema, file: &str) -> Result<(), ConfigError> {
    let err = |key: String, message: &str| ConfigError::Value {
        file: file.to_string(),
        key,
        message: message.to_string(),
    };
    schema.world.validate().map_err(|e| err(e.key, &e.reason))?;
    schema.hand.validate().map_err(|e| err(e.key, &e.reason))?;
    for (name, section) in &schema.processes {
        for table in Model::TABLES {
            if section
                .settings
                .as_ref()
                .is_some_and(|s| s.contains_key(table))
            {
                return Err(err(
                    format!("processes.{name}.settings.{table}"),
                    &format!(
                        "[{table}] is declared once, at the top of the file, for every process; \
                         a process table may not repeat it"
                    ),
                ));
            }
        }
    }
    let p = &schema.pipeline;
    let positive = [
        ("pipeline.grace_period_s", p.grace_period_s),
        ("pipeline.startup_timeout_s", p.startup_timeout_s),
        ("pipeline.heartbeat_timeout_s", p.heartbeat_timeout_s),
    ];
    for (key, value) in positive {
        if !(value.is_finite() && value > 0.0) {
            return Err(err(
                key.into(),
                &format!("expected a positive number of seconds, got {value}"),
            ));
        }
    }
    if p.heartbeat_timeout_s < MIN_HEARTBEAT_TIMEOUT_S {
        return Err(err(
            "pipeline.heartbeat_timeout_s".into(),
            &format!(
                "expected at least {MIN_HEARTBEAT_TIMEOUT_S} s (two heartbeat periods: a \
                 shorter silence is a healthy child between two beats), got {}",
                p.heartbeat_timeout_s
            ),
        ));
    }
    if let Some(d) = p.duration_s {
        if !(d.is_finite() && d > 0.0) {
            return Err(err(
                "pipeline.duration_s".into(),
                &format!("expected a positive number of seconds, got {d}"),
            ));
        }
    }
    if p.prefix.is_empty()
        || p.prefix.len() > 64
        || !p
            .prefix
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-' || c == '.')
    {
        return Err(err(
            "pipeline.prefix".into(),
            "expected 1 to 64 characters of [A-Za-z0-9_.-]",
        ));
    }
    if schema.processes.is_empty() {
        return Err(err("processes".into(), "expected at least one process"));
    }
    let recorders = schema.processes.values().filter(|s| s.recorder).count();
    if recorders > 1 {
        return Err(err(
            "processes.*.recorder".into(),
            "at most one process can be the recorder",
        ));
    }
    for (name, s) in &schema.processes {
        if name.is_empty()
            || name.len() > ipc_types::PROCESS_NAME_LEN
            || !name
                .chars()
                .all(|c| c.is_ascii_alphanumeric() || c == '-' || c == '_')
        {
            return Err(err(
                format!("processes.{name}"),
                "process names are 1 to 32 characters of [A-Za-z0-9_-]",
            ));
        }
        for (key, value) in [
            ("crash_loop_window_s", s.crash_loop_window_s),
            ("crash_loop_backoff_s", s.crash_loop_backoff_s),
            ("crash_loop_backoff_max_s", s.crash_loop_backoff_max_s),
        ] {
            if !(value.is_finite() && value >= 0.0) {
                return Err(err(
                    format!("processes.{name}.{key}"),
                    &format!("expected a non-negative number of seconds, got {value}"),
                ));
            }
        }
        if s.restart_limit > MAX_RESTART_LIMIT {
            return Err(err(
                format!("processes.{name}.restart_limit"),
                &format!(
                    "expected at most {MAX_RESTART_LIMIT} restarts, got {}",
                    s.restart_limit
                ),
            ));
        }
        if let Some(p) = s.realtime_priority {
            if !(1..=99).contains(&p) {
                return Err(err(
                    format!("processes.{name}.realtime_priority"),
                    &format!("expected a SCHED_FIFO priority in 1..=99, got {p}"),
                ));
            }
        }
        if s.binary.is_empty() {
            return Err(err(
                format!("processes.{name}.binary"),
                "expected an executable name",
            ));
        }
    }
    Ok(())
}

/// Which of a process's lists an order follows.
#[derive(Clone, Copy)]
enum OrderBy {
    DependsOn,
    StopAfter,
}

impl OrderBy {
    fn key(self) -> &'static str {
        match self {
            OrderBy::DependsOn => "depends_on",
            OrderBy::StopAfter => "stop_after",
        }
    }

    fn list(self, section: &ProcessSection) -> &[String] {
        match self {
            OrderBy::DependsOn => &section.depends_on,
            OrderBy::StopAfter => &section.stop_after,
        }
    }
}

/// Every process after the ones its `by` list names (Kahn's algorithm, ties by name), or the
/// unknown name or the cycle.
fn order_by(
    processes: &BTreeMap<String, ProcessSection>,
    by: OrderBy,
    file: &str,
) -> Result<Vec<String>, ConfigError> {
    for (name, s) in processes {
        if let Some(missing) = by.list(s).iter().find(|d| !processes.contains_key(*d)) {
            return Err(ConfigError::UnknownDependency {
                file: file.to_string(),
                process: name.clone(),
                key: by.key(),
                missing: missing.clone(),
            });
        }
    }
    let mut order: Vec<String> = Vec::with_capacity(processes.len());
    while order.len() < processes.len() {
        let next = processes.iter().find(|(name, s)| {
            !order.contains(name) && by.list(s).iter().all(|d| order.contains(d))
        });
        match next {
            Some((name, _)) => order.push(name.clone()),
            None => {
                return Err(ConfigError::Cycle {
                    file: file.to_string(),
                    key: by.key(),
                    cycle: find_cycle(processes, by, &order),
                })
            }
        }
    }
    Ok(order)
}

/// A cycle among the processes not yet ordered: follow unordered list entries until a name
/// repeats.
fn find_cycle(
    processes: &BTreeMap<String, ProcessSection>,
    by: OrderBy,
    ordered: &[String],
) -> Vec<String> {
    let Some(start) = processes.keys().find(|n| !ordered.contains(n)) else {
        return Vec::new();
    };
    let mut path = vec![start.clone()];
    loop {
        let last = &path[path.len() - 1];
        let next = by
            .list(&processes[last])
            .iter()
            .find(|d| !ordered.contains(d))
            .cloned();
        let Some(next) = next else { return path };
        if let Some(pos) = path.iter().position(|n| *n == next) {
            let mut cycle = path[pos..].to_vec();
            cycle.push(next);
            return cycle;
        }
        path.push(next);
    }
}

/// The shutdown order is acyclic: the `stop_after` lists are, a source waits for sources
/// only (every other process waits for the sources), and nothing waits for the recorder
/// (it waits for everything).
fn check_stop_order(
    processes: &BTreeMap<String, ProcessSection>,
    file: &str,
) -> Result<(), ConfigError> {
    order_by(processes, OrderBy::StopAfter, file)?;
    for (name, s) in processes {
        for after in &s.stop_after {
            let other = &processes[after];
            let message = if other.recorder {
                Some(format!(
                    "{after:?} is the recorder, which is stopped after every other process"
                ))
            } else if s.source && !other.source {
                Some(format!(
                    "{name:?} is a source and {after:?} is not: sources are stopped first"
                ))
            } else {
                None
            };
            if let Some(message) = message {
                return Err(ConfigError::Value {
                    file: file.to_string(),
                    key: format!("processes.{name}.stop_after"),
                    message,
                });
            }
        }
    }
    Ok(())
}

fn is_executable(path: &Path) -> bool {
    use std::os::unix::fs::PermissionsExt;
    path.metadata()
        .map(|m| m.is_file() && m.permissions().mode() & 0o111 != 0)
        .unwrap_or(false)
}

/// Resolves `binary`: a path with a slash as is; a bare name next to the `dexpipe` binary,
/// then on PATH.
pub fn resolve_binary(binary: &str, bin_dir: Option<&Path>) -> Option<PathBuf> {
    if binary.contains('/') {
        let path = PathBuf::from(binary);
        return is_executable(&path).then_some(path);
    }
    let beside = bin_dir.map(|d| d.join(binary));
    let on_path = std::env::var_os("PATH")
        .map(|p| {
            std::env::split_paths(&p)
                .map(|d| d.join(binary))
                .collect::<Vec<_>>()
        })
        .unwrap_or_default();
    beside.into_iter().chain(on_path).find(|p| is_executable(p))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(text: &str) -> Result<PipelineConfig, ConfigError> {
        PipelineConfig::parse(text, "test.toml", Some(Path::new("/bin")))
    }

    const BASE: &str = r#"
[pipeline]
prefix = "t_"
[processes.a]
binary = "true"
[processes.b]
binary = "true"
depends_on = ["a"]
[processes.c]
binary = "true"
depends_on = ["b", "a"]
"#;

    #[test]
    fn orders_by_dependency() {
        let config = parse(BASE).expect("valid");
        let names: Vec<_> = config.processes.iter().map(|p| p.name.as_str()).collect();
        assert_eq!(names, ["a", "b", "c"]);
    }

    #[test]
    fn unknown_key_names_file_and_key() {
        let text = BASE.replace("prefix = \"t_\"", "prefix = \"t_\"\nspeed = 3");
        let err = parse(&text).unwrap_err().to_string();
        assert!(err.starts_with("test.toml:"), "{err}");
        assert!(err.contains("speed"), "{err}");
        let text = BASE.replace(
            "binary = \"true\"\ndepends_on = [\"a\"]",
            "binary = \"true\"\ndepend_on = [\"a\"]",
        );
        let err = parse(&text).unwrap_err().to_string();
        assert!(err.contains("depend_on"), "{err}");
    }

    #[test]
    fn wrong_type_says_what_was_expected() {
        let text = BASE.replace(
            "prefix = \"t_\"",
            "prefix = \"t_\"\ngrace_period_s = \"long\"",
        );
        let err = parse(&text).unwrap_err().to_string();
        assert!(err.contains("grace_period_s"), "{err}");
        assert!(err.contains("expected"), "{err}");
    }

    #[test]
    fn cycle_is_reported() {
        let text = BASE.replace(
            "[processes.a]\nbinary = \"true\"",
            "[processes.a]\nbinary = \"true\"\ndepends_on = [\"c\"]",
        );
        match parse(&text).unwrap_err() {
            ConfigError::Cycle { cycle, .. } => {
                assert_eq!(cycle.first(), cycle.last());
                assert!(cycle.len() >= 3, "{cycle:?}");
            }
            other => panic!("expected a cycle, got {other}"),
        }
    }

    #[test]
    fn missing_binary_and_dependency() {
        let text = BASE.replace(
            "[processes.c]\nbinary = \"true\"",
            "[processes.c]\nbinary = \"no-such-binary-dexpipe\"",
        );
        assert!(matches!(
            parse(&text).unwrap_err(),
            ConfigError::MissingBinary { .. }
        ));
        let text = BASE.replace("depends_on = [\"a\"]", "depends_on = [\"x\"]");
        assert!(matches!(
            parse(&text).unwrap_err(),
            ConfigError::UnknownDependency { .. }
        ));
    }

    #[test]
    fn out_of_range_values() {
        let text = BASE.replace("prefix = \"t_\"", "prefix = \"t/../\"");
        assert!(parse(&text)
            .unwrap_err()
            .to_string()
            .contains("pipeline.prefix"));
        let text = BASE.replace("prefix = \"t_\"", "prefix = \"t_\"\nduration_s = -1.0");
        assert!(parse(&text).unwrap_err().to_string().contains("duration_s"));
    }

    #[test]
    fn every_number_is_bounded_and_named_from_the_top_of_the_file() {
        let pipeline =
            |line: &str| BASE.replace("prefix = \"t_\"", &format!("prefix = \"t_\"\n{line}"));
        let process = |line: &str| {
            BASE.replace(
                "[processes.a]\nbinary = \"true\"",
                &format!("[processes.a]\nbinary = \"true\"\n{line}"),
            )
        };
        let cases = [
            (
                pipeline("grace_period_s = 0.0"),
                "test.toml: key `pipeline.grace_period_s`: expected a positive number of seconds, got 0",
            ),
            (
                pipeline("startup_timeout_s = nan"),
                "test.toml: key `pipeline.startup_timeout_s`: expected a positive number of seconds, got NaN",
            ),
            (
                pipeline("heartbeat_timeout_s = inf"),
                "test.toml: key `pipeline.heartbeat_timeout_s`: expected a positive number of seconds, got inf",
            ),
            (
                pipeline("heartbeat_timeout_s = 0.15"),
                "test.toml: key `pipeline.heartbeat_timeout_s`: expected at least 0.2 s (two heartbeat \
                 periods: a shorter silence is a healthy child between two beats), got 0.15",
            ),
            (
                pipeline("duration_s = -inf"),
                "test.toml: key `pipeline.duration_s`: expected a positive number of seconds, got -inf",
            ),
            (
                process("crash_loop_backoff_s = -0.5"),
                "test.toml: key `processes.a.crash_loop_backoff_s`: expected a non-negative number of seconds, got -0.5",
            ),
            (
                process("crash_loop_backoff_max_s = -1.0"),
                "test.toml: key `processes.a.crash_loop_backoff_max_s`: expected a non-negative number of seconds, got -1",
            ),
            (
                process("crash_loop_window_s = -2.0"),
                "test.toml: key `processes.a.crash_loop_window_s`: expected a non-negative number of seconds, got -2",
            ),
            (
                process("restart_limit = 10001"),
                "test.toml: key `processes.a.restart_limit`: expected at most 10000 restarts, got 10001",
            ),
            (
                process("realtime_priority = 0"),
                "test.toml: key `processes.a.realtime_priority`: expected a SCHED_FIFO priority in 1..=99, got 0",
            ),
            (
                process("realtime_priority = 100"),
                "test.toml: key `processes.a.realtime_priority`: expected a SCHED_FIFO priority in 1..=99, got 100",
            ),
        ];
        for (text, expected) in cases {
            assert_eq!(parse(&text).unwrap_err().to_string(), expected);
        }
        // The bounds themselves are accepted.
        parse(&pipeline("heartbeat_timeout_s = 0.2")).expect("two heartbeat periods");
        parse(&process(
            "restart_limit = 10000\ncrash_loop_backoff_s = 0.0",
        ))
        .expect("the limit");
        parse(&process("realtime_priority = 1")).expect("the lowest");
        parse(&process("realtime_priority = 99")).expect("the highest");
        // A restart_limit past u32 is a type error naming the key, not a wrapped number.
        let err = parse(&process("restart_limit = 4294967296"))
            .unwrap_err()
            .to_string();
        assert!(err.contains("restart_limit"), "{err}");
    }

    #[test]
    fn stop_after_is_checked_like_depends_on() {
        // Valid: c stops after b, b after a.
        let text = BASE
            .replace(
                "depends_on = [\"a\"]",
                "depends_on = [\"a\"]\nstop_after = [\"a\"]",
            )
            .replace("depends_on = [\"b\", \"a\"]", "stop_after = [\"b\"]");
        let config = parse(&text).expect("valid");
        let c = config.processes.iter().find(|p| p.name == "c").unwrap();
        assert_eq!(c.section.stop_after, ["b"]);

        let unknown = BASE.replace("depends_on = [\"a\"]", "stop_after = [\"x\"]");
        let err = parse(&unknown).unwrap_err().to_string();
        assert!(err.contains("processes.b.stop_after"), "{err}");
        assert!(err.contains("\"x\""), "{err}");

        let cycle = BASE.replace(
            "[processes.a]\nbinary = \"true\"",
            "[processes.a]\nbinary = \"true\"\nstop_after = [\"b\"]",
        );
        let cycle = cycle.replace("depends_on = [\"a\"]", "stop_after = [\"a\"]");
        match parse(&cycle).unwrap_err() {
            ConfigError::Cycle { key, cycle, .. } => {
                assert_eq!(key, "stop_after");
                assert_eq!(cycle.first(), cycle.last());
            }
            other => panic!("expected a cycle, got {other}"),
        }
    }

    #[test]
    fn stop_after_cannot_contradict_sources_or_the_recorder() {
        // A source waiting for a non-source would wait forever: the non-source waits for it.
        let text = BASE.replace(
            "[processes.a]\nbinary = \"true\"",
            "[processes.a]\nbinary = \"true\"\nsource = true\nstop_after = [\"b\"]",
        );
        let err = parse(&text).unwrap_err().to_string();
        assert!(err.contains("processes.a.stop_after"), "{err}");
        assert!(err.contains("sources are stopped first"), "{err}");
        // Nothing can wait for the recorder: it stops last.
        let text = BASE
            .replace(
                "[processes.a]\nbinary = \"true\"",
                "[processes.a]\nbinary = \"true\"\nrecorder = true",
            )
            .replace("depends_on = [\"b\", \"a\"]", "stop_after = [\"a\"]");
        let err = parse(&text).unwrap_err().to_string();
        assert!(err.contains("processes.c.stop_after"), "{err}");
        assert!(err.contains("recorder"), "{err}");
    }
}
