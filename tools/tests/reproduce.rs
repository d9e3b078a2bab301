//! `dexpipe-tool reproduce`: every row within its tolerance, and `REPRODUCTION.md` at the
//! repository root is exactly its current output.

use std::path::Path;
use std::process::Command;

#[test]
fn reproduce_holds_and_reproduction_md_is_its_output() {
    let out = Command::new(Path::new(env!("CARGO_BIN_EXE_dexpipe-tool")))
        .arg("reproduce")
        .output()
        .expect("run dexpipe-tool reproduce");
    let text = String::from_utf8_lossy(&out.stdout).into_owned();
    let outside: Vec<&str> = text.lines().filter(|l| l.contains("**OUTSIDE**")).collect();
    assert!(
        out.status.success(),
        "exit {:?}: {}\n{}",
        out.status.code(),
        String::from_utf8_lossy(&out.stderr),
        outside.join("\n")
    );
    assert!(outside.is_empty(), "{}", outside.join("\n"));
    // Every thesis table the command covers has rows.
    for table in [
        "| Table 1.1 |",
        "| Table 2.1 |",
        "| Table 2.2 |",
        "| Table 2.3 |",
        "| Table 4.1 |",
        "| Sec. 4.6.1 |",
    ] {
        assert!(text.contains(table), "no {table} rows");
    }
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../REPRODUCTION.md");
    let file = std::fs::read_to_string(&path).unwrap_or_default();
    assert!(
        file == text,
        "{} is not the current output: regenerate it with \
         `cargo run -p dexpipe-tools -- reproduce > REPRODUCTION.md`",
        path.display()
    );
}
