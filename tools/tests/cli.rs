//! The `dexpipe-tool` command line: JSON in, JSON out, exit code 2 on bad input.

use std::io::Write as _;
use std::path::Path;
use std::process::{Command, Stdio};

fn tool(args: &[&str], stdin: &str) -> (i32, String, String) {
    let mut child = Command::new(Path::new(env!("CARGO_BIN_EXE_dexpipe-tool")))
        .args(args)
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("start dexpipe-tool");
    child
        .stdin
        .take()
        .expect("stdin")
        .write_all(stdin.as_bytes())
        .expect("write stdin");
    let out = child.wait_with_output().expect("dexpipe-tool output");
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

#[test]
fn design_controller_answers_json_on_stdin_with_json() {
    let problem =
        r#"{"kc_n_per_m": 1e4, "bc_ns_per_m": 300, "mass_kg": 1000, "force_setpoint_n": 5}"#;
    let (code, out, err) = tool(&["design-controller"], problem);
    assert_eq!(code, 0, "{err}");
    let answer: serde_json::Value = serde_json::from_str(&out).expect("JSON answer");
    assert!(answer.is_object(), "{answer}");
}

#[test]
fn an_unknown_field_exits_2_naming_it() {
    let (code, out, err) = tool(&["allocate"], r#"{"bogus": 1}"#);
    assert_eq!(code, 2, "{out}{err}");
    assert!(err.contains("bogus"), "{err}");
    let (code, _, err) = tool(&["allocate"], "not json");
    assert_eq!(code, 2, "{err}");
}
