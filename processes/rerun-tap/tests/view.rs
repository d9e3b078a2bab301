//! `dexpipe run --view`: the default pipeline streams to a live viewer (here the rerun CLI's
//! headless server, saving what it receives) while the tap still writes its recording, which
//! verifies and opens on the tap's layout; and with no viewer there, the recording is written
//! whole and the tap stops on time.

use std::net::TcpStream;
use std::os::unix::process::CommandExt;
use std::path::Path;
use std::process::{Command, Stdio};
use std::time::Duration;

use dexpipe_tests::{leftovers, rerun_cli, serial, unique_prefix, Scratch, Supervisor};

/// A port nothing listens on (the OS's pick, released).
fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0")
        .and_then(|l| l.local_addr())
        .map(|a| a.port())
        .expect("a free port")
}

fn run_with_view(scratch: &Scratch, name: &str, url: &str) -> (Supervisor, String) {
    let prefix = unique_prefix(name);
    let rrd = scratch.path.join("run.rrd");
    let logs = scratch.path.join("logs");
    let sup = Supervisor::start_in(
        &scratch.path,
        &[
            "run",
            "--prefix",
            &prefix,
            "--log-dir",
            logs.to_str().expect("path"),
            "--record",
            rrd.to_str().expect("path"),
            "--view",
            url,
        ],
    );
    (sup, prefix)
}

/// The recording loads (`rerun rrd verify`) and its recorder closed it (the tap's end
/// marker). With a live viewer the tap sends its series every 0.1 s, so a run of more than a
/// few seconds passes `footer_max_chunks` and its file has no footer to check.
fn verify(rerun: &Path, rrd: &Path) {
    if let Err(err) = rerun_tap::recording::Recording::read(rrd) {
        panic!("{}: {err}", rrd.display());
    }
    let out = Command::new(rerun)
        .args(["rrd", "verify", "--check-footers", "false"])
        .arg(rrd)
        .output()
        .expect("rerun rrd verify");
    assert!(
        out.status.success(),
        "{}: {}",
        rrd.display(),
        String::from_utf8_lossy(&out.stderr)
    );
}

/// SIGINT to the viewer's process group (it saves and exits); SIGTERM after 20 s (a server
/// once sat on a SIGINT for minutes in a clean-clone run).
fn stop_viewer(viewer: &mut std::process::Child) {
    let group = -(viewer.id() as i32);
    // SAFETY: kill(2) with a process group id; no memory is involved.
    unsafe { libc::kill(group, libc::SIGINT) };
    let deadline = std::time::Instant::now() + Duration::from_secs(20);
    while viewer.try_wait().ok().flatten().is_none() {
        if std::time::Instant::now() > deadline {
            eprintln!("the viewer ignored SIGINT for 20 s: SIGTERM");
            // SAFETY: as above.
            unsafe { libc::kill(group, libc::SIGTERM) };
            let _ = viewer.wait();
            return;
        }
        std::thread::sleep(Duration::from_millis(20));
    }
}

#[test]
fn the_viewer_receives_the_run_while_the_recording_is_written() {
    let _serial = serial();
    let rerun = rerun_cli().expect("the rerun CLI: pip install rerun-sdk==0.36.3");
    let scratch = Scratch::new("view_live");
    let port = free_port();
    let received = scratch.path.join("viewer.rrd");
    // Its own process group: `rerun` is a Python launcher in front of the native server, and
    // the stop below goes to both.
    let mut viewer = Command::new(&rerun)
        .args(["--port", &port.to_string(), "--save"])
        .arg(&received)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .process_group(0)
        .spawn()
        .expect("start the rerun server");
    dexpipe_tests::wait_until(Duration::from_secs(30), "the viewer listening", || {
        TcpStream::connect(("127.0.0.1", port)).is_ok()
    });
    let url = format!("rerun+http://127.0.0.1:{port}/proxy");
    let (mut sup, prefix) = run_with_view(&scratch, "view_live", &url);
    // Live: the viewer has the run's data while the run is still going.
    dexpipe_tests::wait_until(
        Duration::from_secs(60),
        "data at the viewer mid-run",
        || {
            let size = std::fs::metadata(&received).map_or(0, |m| m.len());
            assert!(
                sup.child.try_wait().ok().flatten().is_none(),
                "the run ended before the viewer received 1 MB"
            );
            size > 1_000_000
        },
    );
    let code = sup.wait_exit(Duration::from_secs(120));
    stop_viewer(&mut viewer);
    assert_eq!(code, 0, "{}", sup.output());
    let rrd = scratch.path.join("run.rrd");
    verify(&rerun, &rrd);
    // The viewer got about all of it (its copy may only drop while it lags).
    let (file, live) = (
        std::fs::metadata(&rrd).map_or(0, |m| m.len()),
        std::fs::metadata(&received).map_or(0, |m| m.len()),
    );
    assert!(
        live * 10 >= file * 9,
        "viewer {live} bytes, file {file} bytes"
    );
    // The recording opens on the tap's layout.
    let print = Command::new(&rerun)
        .args(["rrd", "print"])
        .arg(&rrd)
        .output()
        .expect("rerun rrd print");
    let printed = String::from_utf8_lossy(&print.stdout);
    // Each view is an entity `/view/<id>` of the blueprint (its properties in more than one
    // chunk): count the distinct ones.
    let views: std::collections::BTreeSet<&str> = printed
        .lines()
        .filter_map(|l| l.split(" - /view/").nth(1))
        .filter_map(|rest| rest.split_whitespace().next())
        .filter_map(|entity| entity.split('/').next())
        .collect();
    assert_eq!(views.len(), rerun_tap::blueprint::VIEWS, "{views:?}");
    assert!(
        printed.contains(" - /viewport"),
        "no viewport in the blueprint"
    );
    assert!(leftovers(&prefix).is_empty(), "{:?}", leftovers(&prefix));
}

#[test]
fn without_a_viewer_the_recording_is_whole_and_the_tap_stops_on_time() {
    let _serial = serial();
    let rerun = rerun_cli().expect("the rerun CLI: pip install rerun-sdk==0.36.3");
    let scratch = Scratch::new("view_none");
    let url = format!("rerun+http://127.0.0.1:{}/proxy", free_port());
    let (mut sup, prefix) = run_with_view(&scratch, "view_none", &url);
    let code = sup.wait_exit(Duration::from_secs(120));
    let output = sup.output();
    assert_eq!(code, 0, "{output}");
    assert!(
        !output.contains("did not stop within the grace period"),
        "{output}"
    );
    verify(&rerun, &scratch.path.join("run.rrd"));
    assert!(leftovers(&prefix).is_empty(), "{:?}", leftovers(&prefix));
}
