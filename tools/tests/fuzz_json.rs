//! The JSON toolbox on arbitrary JSON (issue 14, item 6): every command that reads a JSON
//! problem (`read_problem`), run as `dexpipe-tool <command> FILE` runs it, answers with JSON or
//! an error naming a field, never a panic.
//!
//! Each command starts from a valid problem (which must be answered: so the cases below reach
//! the computation, not only the parser); every value in it (leaves, arrays, objects) is then
//! replaced by each of a list of adversarial values, and `PROPTEST_CASES` (default 64)
//! random JSON values are put at random places, or are the whole problem.

use std::panic::{catch_unwind, AssertUnwindSafe};
use std::path::Path;

use clap::{Args, FromArgMatches};
use dexpipe_tools::{commands, ToolError};
use proptest::prelude::*;
use serde_json::{json, Value};

type Run = fn(&Path) -> Result<Value, ToolError>;

/// `dexpipe-tool <command> FILE`: the command's arguments parsed from the command line.
fn args<A: Args + FromArgMatches>(file: &Path) -> A {
    let command = A::augment_args(clap::Command::new("fuzz"));
    let matches = command
        .try_get_matches_from(["fuzz", &file.to_string_lossy()])
        .expect("a file argument parses");
    A::from_arg_matches(&matches).expect("the command's arguments")
}

/// Every JSON command with a problem it answers.
fn commands() -> Vec<(&'static str, Run, Value)> {
    use commands::*;
    let rectangle = json!([[0.0, 0.0], [0.04, 0.0], [0.04, 0.03], [0.0, 0.03]]);
    vec![
        (
            "allocate",
            |f| allocate::run(args(f)),
            json!({
                "contacts": [
                    {"position_m": [0.02, 0.0], "normal": [-1.0, 0.0]},
                    {"position_m": [-0.02, 0.0], "normal": [1.0, 0.0]},
                    {"position_m": [0.0, 0.06], "normal": [0.0, -1.0]}
                ],
                "mu": 0.3, "faces": 8, "wrench": [0.0, -0.981, 0.0, 0.0, 0.0, 0.0]
            }),
        ),
        (
            "force-closure",
            |f| force_closure::run(args(f)),
            json!({"polygon": rectangle, "samples": 20, "mu": 0.3, "triples": [[0, 5, 10], [1, 2, 3]]}),
        ),
        (
            "regrasp",
            |f| regrasp::run(args(f)),
            json!({"polygon": rectangle, "samples": 20, "mu": 0.5, "start": [0, 7, 14], "goal": [2, 9, 16]}),
        ),
        (
            "design-controller",
            |f| design_controller::run(args(f)),
            json!({"kc_n_per_m": 1e4, "bc_ns_per_m": 300.0, "mass_kg": 1000.0, "force_setpoint_n": 5.0}),
        ),
        (
            "simulate-contact",
            |f| simulate_contact::run(args(f)),
            json!({
                "kc_n_per_m": 1e4, "bc_ns_per_m": 300.0, "mass_kg": 1000.0,
                "force_setpoint_n": 5.0, "x0_m": -0.001, "duration_s": 0.3
            }),
        ),
        (
            "simulate-grasp",
            |f| simulate_grasp::run(args(f)),
            json!({
                "shape": {"kind": "ellipse", "a_m": 0.02, "b_m": 0.06},
                "mass_kg": 0.1, "mu": 0.3, "gravity_m_per_s2": [0.0, -9.81],
                "contacts": [
                    {"point_m": [0.02, 0.0], "normal": [-1.0, 0.0]},
                    {"point_m": [-0.02, 0.0], "normal": [1.0, 0.0]},
                    {"point_m": [0.0, 0.06], "normal": [0.0, -1.0]}
                ],
                "normal_forces_n": [5.0, 5.0, 5.0],
                "duration_s": 0.2
            }),
        ),
    ]
}

/// Paths (object keys and array indices) of every value below the root of `value`.
fn value_paths(value: &Value) -> Vec<Vec<String>> {
    fn walk(value: &Value, path: &mut Vec<String>, out: &mut Vec<Vec<String>>) {
        let children: Vec<(String, &Value)> = match value {
            Value::Object(o) => o.iter().map(|(k, v)| (k.clone(), v)).collect(),
            Value::Array(a) => a
                .iter()
                .enumerate()
                .map(|(i, v)| (i.to_string(), v))
                .collect(),
            _ => Vec::new(),
        };
        for (step, child) in children {
            path.push(step);
            out.push(path.clone());
            walk(child, path, out);
            path.pop();
        }
    }
    let mut out = Vec::new();
    walk(value, &mut Vec::new(), &mut out);
    out
}

fn replaced(value: &Value, path: &[String], with: Value) -> Value {
    let mut root = value.clone();
    let mut at = &mut root;
    for step in path {
        at = match at {
            Value::Object(o) => o.get_mut(step).expect("path from value_paths"),
            Value::Array(a) => {
                let i: usize = step.parse().expect("an index");
                a.get_mut(i).expect("path from value_paths")
            }
            _ => unreachable!("path from value_paths"),
        };
    }
    *at = with;
    root
}

/// JSON has no NaN or infinity: the edges are zero, signs, tiny, huge and past every integer
/// type, and every other type. (No mid-range values: a valid 3000 s simulation is slow, not
/// wrong.)
fn adversarial_values() -> Vec<Value> {
    vec![
        json!(0),
        json!(-1),
        json!(-0.0),
        json!(0.5),
        json!(1e-300),
        json!(1e300),
        json!(-1e300),
        json!(4294967296u64),
        json!(u64::MAX),
        json!(i64::MIN),
        json!(true),
        json!(null),
        json!(""),
        json!("x".repeat(10_000)),
        json!([]),
        json!([1e300, 1e300, 1e300]),
        json!((0..2000).collect::<Vec<_>>()),
        json!({}),
    ]
}

/// Any JSON value, small numbers more often than large ones.
fn any_json() -> impl Strategy<Value = Value> {
    let leaf = prop_oneof![
        Just(Value::Null),
        any::<bool>().prop_map(Value::Bool),
        (-4i64..64).prop_map(|i| json!(i)),
        any::<i64>().prop_map(|i| json!(i)),
        (-2.0f64..2.0).prop_map(|f| json!(f)),
        any::<f64>().prop_map(|f| json!(f)),
        prop::collection::vec(any::<char>(), 0..8)
            .prop_map(|c| json!(c.into_iter().collect::<String>())),
    ];
    leaf.prop_recursive(3, 24, 4, |inner| {
        prop_oneof![
            prop::collection::vec(inner.clone(), 0..5).prop_map(Value::Array),
            prop::collection::btree_map("[a-z_]{1,8}", inner, 0..4)
                .prop_map(|m| Value::Object(m.into_iter().collect())),
        ]
    })
}

/// Runs `run` on `problem`: `Err` with the panic's message if it panicked, else whether it
/// answered.
fn no_panic(run: Run, file: &Path, problem: &Value) -> Result<bool, String> {
    std::fs::write(file, problem.to_string()).expect("scratch problem file");
    match catch_unwind(AssertUnwindSafe(|| run(file))) {
        Ok(Ok(_)) => Ok(true),
        Ok(Err(err)) => {
            if err.to_string().trim().is_empty() {
                return Err("an empty error message".into());
            }
            Ok(false)
        }
        Err(payload) => Err(payload
            .downcast_ref::<String>()
            .cloned()
            .or_else(|| payload.downcast_ref::<&str>().map(|s| s.to_string()))
            .unwrap_or_else(|| "a panic".into())),
    }
}

fn scratch_file(test: &str) -> std::path::PathBuf {
    std::env::temp_dir().join(format!("dexpipe_{test}_{}.json", std::process::id()))
}

#[test]
fn every_value_of_every_problem_on_adversarial_values() {
    let file = scratch_file("fuzz_json_adversarial");
    let mut failures = Vec::new();
    let mut cases = 0;
    for (name, run, problem) in commands() {
        assert_eq!(
            no_panic(run, &file, &problem),
            Ok(true),
            "{name}: the base problem is answered"
        );
        for path in value_paths(&problem) {
            for value in adversarial_values() {
                cases += 1;
                if let Err(panic) = no_panic(run, &file, &replaced(&problem, &path, value.clone()))
                {
                    failures.push(format!(
                        "{name}: {} = {value:.40}: panicked: {panic}",
                        path.join(".")
                    ));
                }
            }
        }
        for value in adversarial_values() {
            cases += 1;
            if let Err(panic) = no_panic(run, &file, &value) {
                failures.push(format!(
                    "{name}: the problem {value:.40}: panicked: {panic}"
                ));
            }
        }
    }
    let _ = std::fs::remove_file(&file);
    assert!(cases > 500, "only {cases} cases");
    assert!(
        failures.is_empty(),
        "{} panics:\n{}",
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
    fn random_json_at_random_places(
        pick in any::<prop::sample::Index>(),
        place in any::<prop::sample::Index>(),
        whole in any::<bool>(),
        value in any_json(),
    ) {
        let commands = commands();
        let (name, run, problem) = &commands[pick.index(commands.len())];
        let paths = value_paths(problem);
        let mutated = if whole {
            value
        } else {
            replaced(problem, &paths[place.index(paths.len())], value)
        };
        let file = scratch_file("fuzz_json_random");
        let result = no_panic(*run, &file, &mutated);
        let _ = std::fs::remove_file(&file);
        prop_assert!(result.is_ok(), "{name} on {mutated}: panicked: {:?}", result);
    }
}
