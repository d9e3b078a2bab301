//! The configuration loaders on arbitrary values for every key (issue 14, item 6): each shipped
//! `config/*.toml` with one value (a leaf, an array or a table) replaced by a value of any type
//! or range, read by the supervisor (`PipelineConfig::parse`) and, for every process it
//! concerns, by that process's own `--check` path (`dexpipe_runtime::child::load_settings` with
//! the validation its `main.rs` passes), then its node built from the accepted settings. Each
//! must answer with a value or an error, never a panic (and never take seconds).
//!
//! Every value is replaced by each of a fixed list of adversarial values (zero, negative,
//! huge, NaN, infinite, past `u32`, wrong type, empty, long), then by `PROPTEST_CASES` random
//! values (default 64 per file) at random places.

use std::panic::{catch_unwind, AssertUnwindSafe};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use dexpipe_runtime::child::load_settings;
use dexpipe_world::Model;
use proptest::prelude::*;
use toml::{Table, Value};

/// One step of a path into a TOML document.
#[derive(Debug, Clone)]
enum Step {
    Key(String),
    Index(usize),
}

type TomlPath = Vec<Step>;

fn show(path: &TomlPath) -> String {
    let mut out = String::new();
    for step in path {
        match step {
            Step::Key(k) if out.is_empty() => out.push_str(k),
            Step::Key(k) => {
                out.push('.');
                out.push_str(k);
            }
            Step::Index(i) => out.push_str(&format!("[{i}]")),
        }
    }
    out
}

/// Every value below the top level of `table` (tables, arrays and their elements, leaves),
/// depth first.
fn value_paths(table: &Table) -> Vec<TomlPath> {
    fn walk(value: &Value, path: &mut TomlPath, out: &mut Vec<TomlPath>) {
        match value {
            Value::Table(t) => {
                for (k, v) in t {
                    path.push(Step::Key(k.clone()));
                    out.push(path.clone());
                    walk(v, path, out);
                    path.pop();
                }
            }
            Value::Array(a) => {
                for (i, v) in a.iter().enumerate() {
                    path.push(Step::Index(i));
                    out.push(path.clone());
                    walk(v, path, out);
                    path.pop();
                }
            }
            _ => {}
        }
    }
    let mut out = Vec::new();
    let root = Value::Table(table.clone());
    if let Value::Table(t) = &root {
        for (k, v) in t {
            let mut path = vec![Step::Key(k.clone())];
            // The top-level tables themselves are kept: replacing `[pipeline]` by a number
            // only tests the TOML type check.
            walk(v, &mut path, &mut out);
        }
    }
    out
}

/// `table` with the value at `path` replaced by `value`.
fn replaced(table: &Table, path: &TomlPath, value: Value) -> Table {
    let mut root = Value::Table(table.clone());
    let mut at = &mut root;
    for step in path {
        at = match (step, at) {
            (Step::Key(k), Value::Table(t)) => t.get_mut(k).expect("path from value_paths"),
            (Step::Index(i), Value::Array(a)) => a.get_mut(*i).expect("path from value_paths"),
            _ => unreachable!("path from value_paths"),
        };
    }
    *at = value;
    match root {
        Value::Table(t) => t,
        _ => unreachable!(),
    }
}

/// Values at the edges of every range and of every type.
fn adversarial_values() -> Vec<Value> {
    let floats = [
        0.0,
        -0.0,
        -1.0,
        0.5,
        1e-300,
        1e20,
        1e300,
        -1e300,
        f64::MAX,
        f64::NAN,
        f64::INFINITY,
        f64::NEG_INFINITY,
    ];
    let integers = [
        0,
        1,
        -1,
        2,
        255,
        256,
        100_000,
        i64::from(u32::MAX),
        i64::from(u32::MAX) + 1,
        i64::MAX,
        i64::MIN,
    ];
    let mut values: Vec<Value> = floats.into_iter().map(Value::Float).collect();
    values.extend(integers.into_iter().map(Value::Integer));
    values.extend([
        Value::Boolean(true),
        Value::String(String::new()),
        Value::String("x".repeat(10_000)),
        Value::String("nan".into()),
        Value::Array(Vec::new()),
        Value::Array(vec![Value::Float(f64::NAN); 3]),
        Value::Array(vec![Value::Float(1e300); 6]),
        Value::Array(vec![Value::Integer(i64::MAX); 3]),
        Value::Array((0..2000).map(Value::Integer).collect()),
        Value::Table(Table::new()),
    ]);
    values
}

/// A TOML value of any type: leaves near and far from every range, nested arrays and tables.
fn any_value() -> impl Strategy<Value = Value> {
    let leaf = prop_oneof![
        any::<i64>().prop_map(Value::Integer),
        (-4i64..2000).prop_map(Value::Integer),
        any::<f64>().prop_map(Value::Float),
        (-3.0f64..3.0).prop_map(Value::Float),
        prop::sample::select(vec![
            f64::NAN,
            f64::INFINITY,
            f64::NEG_INFINITY,
            1e300,
            -0.0
        ])
        .prop_map(Value::Float),
        any::<bool>().prop_map(Value::Boolean),
        prop::collection::vec(any::<char>(), 0..8)
            .prop_map(|c| Value::String(c.into_iter().collect())),
    ];
    leaf.prop_recursive(2, 16, 4, |inner| {
        prop_oneof![
            prop::collection::vec(inner.clone(), 0..5).prop_map(Value::Array),
            prop::collection::btree_map("[a-z_]{1,6}", inner, 0..3)
                .prop_map(|m| Value::Table(m.into_iter().collect())),
        ]
    })
}

/// The shipped pipeline files, by name.
fn shipped_configs() -> Vec<(String, Table)> {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../config");
    let mut configs: Vec<(String, Table)> = std::fs::read_dir(&dir)
        .expect("config/")
        .filter_map(Result::ok)
        .map(|e| e.path())
        .filter(|p| p.extension().is_some_and(|e| e == "toml"))
        .map(|p| {
            let text = std::fs::read_to_string(&p).expect("readable config");
            let name = p
                .file_name()
                .expect("file name")
                .to_string_lossy()
                .into_owned();
            (
                name,
                text.parse::<Table>().expect("a shipped config parses"),
            )
        })
        .collect();
    configs.sort_by(|a, b| a.0.cmp(&b.0));
    assert!(
        configs.len() >= 4,
        "only {} configs in {}",
        configs.len(),
        dir.display()
    );
    configs
}

/// Runs `f`, turning a panic into its message.
fn no_panic<T>(f: impl FnOnce() -> T) -> Result<T, String> {
    catch_unwind(AssertUnwindSafe(f)).map_err(|payload| {
        payload
            .downcast_ref::<String>()
            .cloned()
            .or_else(|| payload.downcast_ref::<&str>().map(|s| s.to_string()))
            .unwrap_or_else(|| "a panic".into())
    })
}

/// Loads `file` as process `process`'s settings the way its `main.rs` does, then builds its
/// node from what was accepted. `Ok(true)`: accepted.
fn check_process(binary: &str, process: &str, file: &Path) -> Result<bool, String> {
    fn load<S: serde::de::DeserializeOwned>(
        process: &str,
        file: &Path,
        validate: impl Fn(&S, &Model) -> Result<(), dexpipe_world::InvalidSetting>,
        build: impl FnOnce(S, &Model) -> Result<(), String>,
    ) -> Result<bool, String> {
        match load_settings::<S>(process, Some(file), validate) {
            Ok((settings, model)) => {
                // A node refusing what its check accepted is a bug too, but not a panic:
                // it is reported as a failure of the case.
                build(settings, &model)
                    .map_err(|e| format!("accepted, then the node refused: {e}"))?;
                Ok(true)
            }
            Err(err) => {
                let text = err.to_string();
                if text.trim().is_empty() {
                    return Err("an empty error message".into());
                }
                Ok(false)
            }
        }
    }
    let s = |e: &dyn std::fmt::Display| e.to_string();
    match binary {
        "rerun-tap" => load(
            process,
            file,
            |t: &rerun_tap::TapSettings, _| t.validate(),
            |_, _| Ok(()),
        ),
        "contour-extraction" => load(
            process,
            file,
            |c: &contour_extraction::ExtractorConfig, _| c.validate(),
            |c, _| {
                contour_extraction_node::ExtractorNode::new(&c)
                    .map(drop)
                    .map_err(|e| s(&e))
            },
        ),
        "grasp-planner" => load(
            process,
            file,
            |p: &grasp_planner_node::PlannerSettings, _| p.validate(),
            |p, m| {
                grasp_planner_node::PlannerNode::new(p, &m.world)
                    .map(drop)
                    .map_err(|e| s(&e))
            },
        ),
        "grasp-tracker" => load(
            process,
            file,
            |t: &grasp_tracker_node::TrackerNodeSettings, m| t.validate(m),
            |t, m| {
                grasp_tracker_node::TrackerNode::new(t, m)
                    .map(drop)
                    .map_err(|e| s(&e))
            },
        ),
        "force-allocator" => load(
            process,
            file,
            |a: &force_allocator_node::AllocatorSettings, _| a.validate(),
            |a, m| {
                force_allocator_node::AllocatorNode::new(a, &m.world)
                    .map(drop)
                    .map_err(|e| s(&e))
            },
        ),
        "plant-simulator" => load(
            process,
            file,
            |p: &plant_simulator_node::PlantSettings, m| p.validate(m),
            |p, m| {
                plant_simulator_node::PlantNode::new(&p, m)
                    .map(drop)
                    .map_err(|e| s(&e))
            },
        ),
        "camera-ingest" => load(
            process,
            file,
            |c: &camera_ingest_node::CameraSettings, m| c.validate(&m.world),
            |c, m| {
                camera_ingest_node::Source::new(&c, &m.world)
                    .map(drop)
                    .map_err(|e| s(&e))
            },
        ),
        "contact-controller" => load(
            process,
            file,
            |c: &contact_controller_node::ControllerSettings, m| c.validate(&m.hand),
            |c, m| {
                contact_controller_node::ControllerNode::new(c, &m.hand)
                    .map(drop)
                    .map_err(|e| s(&e))
            },
        ),
        "plant-bridge" => load(
            process,
            file,
            |b: &plant_bridge_node::BridgeSettings, m| b.validate(m),
            |b, _| b.addresses().map(drop).map_err(|e| s(&e)),
        ),
        "fake-hand" => load(
            process,
            file,
            |f: &fake_hand::FakeHandSettings, m| f.validate(m),
            |f, m| {
                fake_hand::FakeHand::new(&f, m, 1)
                    .map(drop)
                    .map_err(|e| s(&e))
            },
        ),
        "dexpipe-recording" => load(
            process,
            file,
            |_: &rerun_tap::cli::ReplaySettings, _| Ok(()),
            |_, _| Ok(()),
        ),
        other => Err(format!(
            "no loader for the binary {other:?}: add it to this test"
        )),
    }
}

/// The processes of the original config: (name, binary).
fn processes(table: &Table) -> Vec<(String, String)> {
    table
        .get("processes")
        .and_then(Value::as_table)
        .map(|p| {
            p.iter()
                .filter_map(|(name, section)| {
                    let binary = section.get("binary")?.as_str()?;
                    Some((name.clone(), binary.to_string()))
                })
                .collect()
        })
        .unwrap_or_default()
}

struct Fuzz {
    scratch: PathBuf,
    bin_dir: PathBuf,
    cases: usize,
}

impl Fuzz {
    fn new(test: &str) -> Self {
        let scratch = std::env::temp_dir().join(format!("dexpipe_{test}_{}", std::process::id()));
        std::fs::create_dir_all(&scratch).expect("scratch directory");
        Fuzz {
            scratch,
            bin_dir: dexpipe_tests::bin_dir(),
            cases: 0,
        }
    }

    /// Every failure of the mutated `table` of `config` (mutated at `path`): the supervisor's
    /// parse, then the settings of every process the change reaches.
    fn failures(
        &mut self,
        config: &str,
        original: &[(String, String)],
        path: &TomlPath,
        table: &Table,
    ) -> Vec<String> {
        self.cases += 1;
        let at = show(path);
        let mut failures = Vec::new();
        let mut timed = |what: &str, f: &mut dyn FnMut() -> Result<(), String>| {
            let start = Instant::now();
            if let Err(e) = f() {
                failures.push(format!("{config}, {at} replaced: {what}: {e}"));
            }
            let took = start.elapsed();
            if took > Duration::from_secs(5) {
                failures.push(format!("{config}, {at} replaced: {what} took {took:?}"));
            }
        };
        let Ok(text) = toml::to_string(table) else {
            // Not representable as a TOML document (e.g. a table inside an inline array):
            // nothing a user can write.
            return failures;
        };
        timed("the supervisor", &mut || {
            no_panic(|| {
                dexpipe_supervisor::PipelineConfig::parse(&text, config, Some(&self.bin_dir))
                    .map(drop)
                    .map_err(|e| e.to_string())
            })
            .map(drop)
        });
        let reaches = |name: &str| match path.first() {
            Some(Step::Key(k)) if k == "world" || k == "hand" => true,
            Some(Step::Key(k)) if k == "processes" => {
                matches!(path.get(1), Some(Step::Key(n)) if n == name)
            }
            _ => false,
        };
        for (name, binary) in original.iter().filter(|(n, _)| reaches(n)) {
            // What the supervisor writes to <log_dir>/<name>.settings.toml.
            let mut child = table
                .get("processes")
                .and_then(|p| p.get(name))
                .and_then(|s| s.get("settings"))
                .and_then(Value::as_table)
                .cloned()
                .unwrap_or_default();
            for key in Model::TABLES {
                if let Some(v) = table.get(key) {
                    child.insert(key.to_string(), v.clone());
                }
            }
            let Ok(child_text) = toml::to_string(&child) else {
                continue;
            };
            let file = self.scratch.join(format!("{name}.settings.toml"));
            std::fs::write(&file, child_text).expect("scratch settings file");
            timed(name, &mut || {
                no_panic(|| check_process(binary, name, &file).map(drop))?
            });
        }
        failures
    }
}

impl Drop for Fuzz {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.scratch);
    }
}

#[test]
fn every_key_of_every_shipped_config_on_adversarial_values() {
    let mut fuzz = Fuzz::new("fuzz_adversarial");
    let values = adversarial_values();
    let mut failures = Vec::new();
    for (config, table) in shipped_configs() {
        let original = processes(&table);
        // The unmutated file passes: what the cases change is what fails.
        let unchanged = fuzz.failures(&config, &original, &Vec::new(), &table);
        assert!(unchanged.is_empty(), "{unchanged:?}");
        for (name, binary) in &original {
            let path = vec![Step::Key("processes".into()), Step::Key(name.clone())];
            let f = fuzz.failures(&config, &original, &path, &table);
            assert!(f.is_empty(), "{binary}: {f:?}");
        }
        for path in value_paths(&table) {
            for value in &values {
                let mutated = replaced(&table, &path, value.clone());
                failures.extend(fuzz.failures(&config, &original, &path, &mutated));
            }
        }
    }
    eprintln!("{} cases", fuzz.cases);
    assert!(fuzz.cases > 1000, "only {} cases", fuzz.cases);
    assert!(
        failures.is_empty(),
        "{} failures:\n{}",
        failures.len(),
        failures.join("\n")
    );
}

proptest! {
    #![proptest_config(ProptestConfig {
        cases: std::env::var("PROPTEST_CASES").ok().and_then(|c| c.parse().ok()).unwrap_or(64),
        failure_persistence: None,
        ..ProptestConfig::default()
    })]

    #[test]
    fn random_values_at_random_keys(
        pick in any::<prop::sample::Index>(),
        place in any::<prop::sample::Index>(),
        value in any_value(),
    ) {
        let configs = shipped_configs();
        let (config, table) = &configs[pick.index(configs.len())];
        let paths = value_paths(table);
        let path = &paths[place.index(paths.len())];
        let mut fuzz = Fuzz::new("fuzz_random");
        let failures = fuzz.failures(config, &processes(table), path, &replaced(table, path, value));
        prop_assert!(failures.is_empty(), "{}", failures.join("\n"));
    }
}
