//! `dexpipe-measure`: reliability figures of a running default pipeline (README, "Reliability").
//!
//! Each command starts `dexpipe run` (the `dexpipe` next to this binary) on the shipped
//! `config/pipeline.toml`, under its own iceoryx2 prefix and a scratch log directory, joins the
//! run as one more node, measures, stops the run with SIGTERM and checks that nothing of its
//! prefix is left in /dev/shm.
//!
//! - `kill-to-resume`: SIGKILLs each process with an output stream in turn (its pid from its
//!   heartbeat) and measures the time from the kill to the first message on that stream
//!   published after it (its stamp is `CLOCK_MONOTONIC`, like the kill's).
//! - `latency`: per hop and end to end, from the stamps of every message of one run: a
//!   message's `stamp_ns` is when it was published, its `origin_stamp_ns` that of the frame or
//!   plant state it was derived from. A plant state's answer is the first command (and the
//!   first setpoint) of its origin; the later ones, published on the controller's (the
//!   allocator's) own timer while no new state came, are counted apart.
//! - `soak`: resident memory of every process and the drop counters of its heartbeat, sampled
//!   through a long run; fails when memory grew more than 5 % after the warm-up (the peak of
//!   the last window against that of the first, so that a batch's sawtooth is not growth), a
//!   drop counter grew, the task failed, or the prefix left files behind.

use std::collections::BTreeMap;
use std::fs::File;
use std::path::PathBuf;
use std::process::{Child, Command, ExitCode, Stdio};
use std::time::{Duration, Instant};

use anyhow::{bail, Context as _};
use clap::{Parser, Subcommand};
use dexpipe_runtime::{
    admin, monotonic_now_ns, FrameSubscriber, Subscriber, Transport, Waiter, Woken,
};
use ipc_types::*;

/// The shipped default pipeline.
const PIPELINE: &str = include_str!("../../../config/pipeline.toml");

#[derive(Parser)]
#[command(
    name = "dexpipe-measure",
    about = "Reliability figures of a running default pipeline"
)]
struct Cli {
    #[command(subcommand)]
    command: Measure,
}

#[derive(Subcommand)]
enum Measure {
    /// SIGKILL each process with an output stream in turn: time from the kill to the first
    /// new message on its stream (each is killed once: the supervisor restarts a first exit
    /// at once, and backs off only in a crash loop).
    KillToResume {
        /// Longest wait for a killed process's stream, s.
        #[arg(long, default_value_t = 30.0)]
        timeout_s: f64,
    },
    /// Latency per hop and end to end from the stamps of one run.
    Latency {
        /// Seconds of messages measured (after the task reaches its hold).
        #[arg(long, default_value_t = 20.0)]
        seconds: f64,
    },
    /// Resident memory and drop counters through a long run.
    Soak {
        /// Length of the run, s.
        #[arg(long, default_value_t = 600.0)]
        seconds: f64,
        /// Warm-up excluded from the memory growth, s.
        #[arg(long, default_value_t = 60.0)]
        warm_up_s: f64,
        /// Seconds between samples.
        #[arg(long, default_value_t = 10.0)]
        every_s: f64,
    },
}

/// A `dexpipe run` of the default pipeline under its own prefix.
struct Run {
    child: Child,
    prefix: String,
    scratch: PathBuf,
    processes: Vec<String>,
}

impl Run {
    /// Starts the default pipeline for `duration_s`, with `edit` applied to its table.
    fn start(
        name: &str,
        duration_s: f64,
        edit: impl FnOnce(&mut toml::Table),
    ) -> anyhow::Result<Self> {
        let prefix = dexpipe_tests::unique_prefix(name);
        let scratch = std::env::temp_dir().join(format!("{prefix}run"));
        std::fs::create_dir_all(&scratch)?;
        let mut table: toml::Table = PIPELINE.parse().context("config/pipeline.toml")?;
        edit(&mut table);
        let processes = table
            .get("processes")
            .and_then(toml::Value::as_table)
            .map(|p| p.keys().cloned().collect())
            .unwrap_or_default();
        let config = scratch.join("pipeline.toml");
        std::fs::write(&config, toml::to_string(&table)?)?;
        let console = File::create(scratch.join("console.log"))?;
        // `dexpipe` is built next to this binary (`target/<profile>/`).
        let dexpipe = std::env::current_exe()?
            .parent()
            .context("the directory of dexpipe-measure")?
            .join("dexpipe");
        let child = Command::new(&dexpipe)
            .arg("run")
            .arg(&config)
            .args(["--prefix", &prefix, "--duration", &duration_s.to_string()])
            .arg("--log-dir")
            .arg(scratch.join("logs"))
            .arg("--record")
            .arg(scratch.join("run.rrd"))
            .stdin(Stdio::null())
            .stdout(console.try_clone()?)
            .stderr(console)
            .spawn()
            .with_context(|| format!("cannot start {}", dexpipe.display()))?;
        eprintln!("started {} under the prefix {prefix}", dexpipe.display());
        let mut run = Run {
            child,
            prefix,
            scratch,
            processes,
        };
        // The supervisor refuses a prefix in use: join only once its first child runs.
        let deadline = Instant::now() + Duration::from_secs(60);
        loop {
            let children_up = admin::list_nodes(&run.prefix)
                .map(|nodes| {
                    nodes
                        .iter()
                        .any(|n| n.alive && run.processes.contains(&n.name))
                })
                .unwrap_or(false);
            if children_up {
                return Ok(run);
            }
            if run.child.try_wait()?.is_some() || Instant::now() > deadline {
                bail!("the pipeline did not start:\n{}", run.console());
            }
            std::thread::sleep(Duration::from_millis(20));
        }
    }

    /// SIGTERM, the exit code, and the prefix's files left behind.
    fn stop(mut self) -> anyhow::Result<(i32, Vec<PathBuf>)> {
        dexpipe_tests::send_signal(self.child.id(), libc::SIGTERM);
        let deadline = Instant::now() + Duration::from_secs(60);
        let code = loop {
            if let Some(status) = self.child.try_wait()? {
                break status.code().unwrap_or(-1);
            }
            if Instant::now() > deadline {
                let _ = self.child.kill();
                bail!(
                    "dexpipe did not stop within 60 s ({})",
                    self.scratch.display()
                );
            }
            std::thread::sleep(Duration::from_millis(20));
        };
        let left = admin::resource_files(&self.prefix);
        // The console log, the logs and the recording are kept when the run failed or could
        // not be stopped, to see why.
        if code == 0 {
            let _ = std::fs::remove_dir_all(&self.scratch);
        } else {
            eprintln!(
                "dexpipe exited {code}: its console log, logs and recording are kept in {}",
                self.scratch.display()
            );
        }
        Ok((code, left))
    }

    fn console(&self) -> String {
        std::fs::read_to_string(self.scratch.join("console.log")).unwrap_or_default()
    }
}

impl Drop for Run {
    /// A run left on an error: stopped like `stop` (SIGKILL after 30 s), then the prefix's
    /// stale resources removed, so that an aborted measurement leaves nothing in /dev/shm.
    fn drop(&mut self) {
        if let Ok(None) = self.child.try_wait() {
            dexpipe_tests::send_signal(self.child.id(), libc::SIGTERM);
            let deadline = Instant::now() + Duration::from_secs(30);
            while matches!(self.child.try_wait(), Ok(None)) && Instant::now() < deadline {
                std::thread::sleep(Duration::from_millis(20));
            }
            let _ = self.child.kill();
            let _ = self.child.wait();
            let _ = admin::remove_stale_resources(&self.prefix);
        }
    }
}

/// The streams of the run, one subscriber each, and every process's heartbeat.
struct Streams {
    frames: FrameSubscriber,
    contours: Subscriber<Contour>,
    plans: Subscriber<GraspPlan>,
    tracked: Subscriber<TrackedGrasp>,
    setpoints: Subscriber<ForceSetpoint>,
    commands: Subscriber<ControlCommand>,
    states: Subscriber<PlantState>,
    health: BTreeMap<String, Subscriber<Health>>,
}

/// The last heartbeat of each process.
type Beats = BTreeMap<String, Health>;

/// (stamp_ns, origin_stamp_ns) of one message, by stream.
type Stamps = BTreeMap<&'static str, Vec<(u64, u64)>>;

impl Streams {
    fn open(transport: &Transport, processes: &[String]) -> anyhow::Result<Self> {
        let mut health = BTreeMap::new();
        for p in processes {
            health.insert(p.clone(), transport.health_subscriber(p)?);
        }
        Ok(Streams {
            frames: transport.frame_subscriber()?,
            contours: transport.subscriber()?,
            plans: transport.subscriber()?,
            tracked: transport.subscriber()?,
            setpoints: transport.subscriber()?,
            commands: transport.subscriber()?,
            states: transport.subscriber()?,
            health,
        })
    }

    /// Receives everything waiting (until `deadline`, or `timeout` if nothing comes): the
    /// stamps of each stream, the latest heartbeats.
    fn pump(
        &self,
        waiter: &Waiter,
        timeout: Duration,
        stamps: &mut Stamps,
        beats: &mut Beats,
    ) -> anyhow::Result<()> {
        let mut woken = Woken::default();
        let _ = waiter.wait(timeout, &mut woken)?;
        fn drain<T: Message>(s: &Subscriber<T>, out: &mut Vec<(u64, u64)>) {
            while let Some(m) = s.receive() {
                out.push((m.header().stamp_ns, m.header().origin_stamp_ns));
            }
        }
        while let Some(f) = self.frames.receive() {
            let h = &f.header().header;
            stamps
                .entry(CAMERA_FRAME.name)
                .or_default()
                .push((h.stamp_ns, h.origin_stamp_ns));
        }
        drain(
            &self.contours,
            stamps.entry(Contour::SERVICE.name).or_default(),
        );
        drain(
            &self.plans,
            stamps.entry(GraspPlan::SERVICE.name).or_default(),
        );
        drain(
            &self.tracked,
            stamps.entry(TrackedGrasp::SERVICE.name).or_default(),
        );
        drain(
            &self.setpoints,
            stamps.entry(ForceSetpoint::SERVICE.name).or_default(),
        );
        drain(
            &self.commands,
            stamps.entry(ControlCommand::SERVICE.name).or_default(),
        );
        drain(
            &self.states,
            stamps.entry(PlantState::SERVICE.name).or_default(),
        );
        for (name, s) in &self.health {
            while let Some(h) = s.receive() {
                beats.insert(name.clone(), *h);
            }
        }
        Ok(())
    }
}

/// The attachments of every subscriber of `streams` to `waiter`, kept alive by the caller.
macro_rules! attach_all {
    ($waiter:expr, $s:expr) => {{
        let mut all = vec![
            $waiter.attach(&$s.frames)?,
            $waiter.attach(&$s.contours)?,
            $waiter.attach(&$s.plans)?,
            $waiter.attach(&$s.tracked)?,
            $waiter.attach(&$s.setpoints)?,
            $waiter.attach(&$s.commands)?,
            $waiter.attach(&$s.states)?,
        ];
        for h in $s.health.values() {
            all.push($waiter.attach(h)?);
        }
        all
    }};
}

/// The process whose output each stream is.
const OUTPUTS: [(&str, &str); 7] = [
    ("camera-ingest", CAMERA_FRAME.name),
    ("contour-extraction", "vision/contour"),
    ("grasp-planner", "grasp/plan"),
    ("grasp-tracker", "grasp/tracked"),
    ("force-allocator", "force/setpoint"),
    ("contact-controller", "control/command"),
    ("plant-simulator", "plant/state"),
];

fn secs(s: f64) -> anyhow::Result<Duration> {
    Duration::try_from_secs_f64(s).with_context(|| format!("{s} s is not a duration"))
}

/// Pumps until `ready` holds for the stamps collected since the call, or `timeout`.
fn pump_until(
    streams: &Streams,
    waiter: &Waiter,
    timeout: Duration,
    beats: &mut Beats,
    mut ready: impl FnMut(&Stamps) -> bool,
) -> anyhow::Result<Option<Stamps>> {
    let deadline = Instant::now() + timeout;
    let mut stamps = Stamps::new();
    while Instant::now() < deadline {
        streams.pump(waiter, Duration::from_millis(100), &mut stamps, beats)?;
        if ready(&stamps) {
            return Ok(Some(stamps));
        }
    }
    Ok(None)
}

fn kill_to_resume(timeout_s: f64) -> anyhow::Result<bool> {
    let run = Run::start("kill_to_resume", 3600.0, |_| {})?;
    let transport = Transport::open("dexpipe-measure", &run.prefix)?;
    let streams = Streams::open(&transport, &run.processes)?;
    let waiter = Waiter::new()?;
    let _attached = attach_all!(waiter, streams);
    let mut beats = Beats::new();
    let all_flowing = |s: &Stamps| {
        OUTPUTS
            .iter()
            .filter(|(_, stream)| *stream != "grasp/plan")
            .all(|(_, stream)| s.get(stream).is_some_and(|v| !v.is_empty()))
    };
    if pump_until(&streams, &waiter, secs(60.0)?, &mut beats, all_flowing)?.is_none() {
        bail!(
            "the pipeline's streams did not all flow within 60 s:\n{}",
            run.console()
        );
    }
    println!("kill-to-resume: default pipeline, restart policy as shipped (a first exit at once)");
    println!("| process | stream | kill -> first new message (ms) | under 500 ms |");
    println!("|---|---|---|---|");
    let mut all_met = true;
    for (process, stream) in OUTPUTS {
        // Every stream flowing again (the previous kill's effects are over); the planner
        // publishes once per plan, so it is not waited for.
        if pump_until(&streams, &waiter, secs(30.0)?, &mut beats, all_flowing)?.is_none() {
            bail!(
                "the streams did not flow again before killing {process}:\n{}",
                run.console()
            );
        }
        let Some(health) = beats.get(process) else {
            bail!("no heartbeat from {process}");
        };
        let pid = health.pid;
        let killed_ns = monotonic_now_ns();
        // SAFETY: kill has no memory preconditions; the pid is the process's own heartbeat's.
        if unsafe { libc::kill(pid as i32, libc::SIGKILL) } != 0 {
            bail!("cannot SIGKILL {process} (pid {pid})");
        }
        let resumed = pump_until(&streams, &waiter, secs(timeout_s)?, &mut beats, |s| {
            s.get(stream)
                .is_some_and(|v| v.iter().any(|&(stamp, _)| stamp > killed_ns))
        })?;
        let first = resumed.and_then(|s| {
            s.get(stream).and_then(|v| {
                v.iter()
                    .map(|&(stamp, _)| stamp)
                    .filter(|&t| t > killed_ns)
                    .min()
            })
        });
        match first {
            Some(stamp) => {
                let ms = (stamp - killed_ns) as f64 / 1e6;
                let met = ms < 500.0;
                all_met &= met;
                println!(
                    "| {process} (pid {pid}) | {stream} | {ms:.1} | {} |",
                    if met { "yes" } else { "no" }
                );
            }
            None => {
                all_met = false;
                println!("| {process} (pid {pid}) | {stream} | none within {timeout_s} s | no |");
            }
        }
    }
    drop(_attached);
    drop(streams);
    drop(transport);
    let (code, left) = run.stop()?;
    println!(
        "dexpipe exited {code}; files of the prefix left: {}",
        left.len()
    );
    Ok(all_met && left.is_empty())
}

/// p50 and p99 of `values` (ns) in µs, and their count.
fn percentiles(mut values: Vec<u64>) -> Option<(f64, f64, usize)> {
    if values.is_empty() {
        return None;
    }
    values.sort_unstable();
    let at = |q: f64| values[((values.len() - 1) as f64 * q).round() as usize] as f64 / 1e3;
    Some((at(0.5), at(0.99), values.len()))
}

fn latency(seconds: f64) -> anyhow::Result<bool> {
    let run = Run::start("latency", seconds + 120.0, |_| {})?;
    let transport = Transport::open("dexpipe-measure", &run.prefix)?;
    let streams = Streams::open(&transport, &run.processes)?;
    let waiter = Waiter::new()?;
    let _attached = attach_all!(waiter, streams);
    let mut beats = Beats::new();
    // The task holds: set-points flow and the tracker tracks.
    let holding = |s: &Stamps| {
        ["force/setpoint", "grasp/tracked", "control/command"]
            .iter()
            .all(|k| s.get(k).is_some_and(|v| v.len() > 5))
    };
    if pump_until(&streams, &waiter, secs(90.0)?, &mut beats, holding)?.is_none() {
        bail!(
            "the task did not reach its hold within 90 s:\n{}",
            run.console()
        );
    }
    let mut stamps = Stamps::new();
    let end = Instant::now() + secs(seconds)?;
    while Instant::now() < end {
        streams.pump(&waiter, Duration::from_millis(100), &mut stamps, &mut beats)?;
    }
    let get = |k: &str| stamps.get(k).cloned().unwrap_or_default();
    let (frames, contours, tracked) = (
        get(CAMERA_FRAME.name),
        get("vision/contour"),
        get("grasp/tracked"),
    );
    let (setpoints, commands) = (get("force/setpoint"), get("control/command"));
    // Each frame's publication, by its stamp; each contour's, by its frame's.
    let frame_at: std::collections::BTreeSet<u64> = frames.iter().map(|&(s, _)| s).collect();
    let contour_at: BTreeMap<u64, u64> = contours.iter().map(|&(s, o)| (o, s)).collect();
    // Publication minus origin stamp, of the messages that carry an origin.
    let since_origin = |stamps: &[(u64, u64)]| -> Vec<u64> {
        stamps
            .iter()
            .filter(|(s, o)| *o > 0 && s >= o)
            .map(|&(s, o)| s - o)
            .collect()
    };
    // The control loop's messages answer plant states, but the controller also publishes on
    // its own timer when no state came in a period (and the allocator on its own interval),
    // stamped with the newest state it has: such a message measures how late the next state
    // is, not how fast it was answered. Each state's answer is the first message of its origin.
    let answers = |stamps: &[(u64, u64)]| -> (Vec<u64>, usize) {
        let mut seen = std::collections::HashSet::new();
        let first: Vec<(u64, u64)> = stamps
            .iter()
            .copied()
            .filter(|&(_, o)| seen.insert(o))
            .collect();
        (since_origin(&first), stamps.len() - first.len())
    };
    let (allocation, allocation_repeats) = answers(&setpoints);
    let (control, control_repeats) = answers(&commands);
    let hops: Vec<(&str, Vec<u64>)> = vec![
        (
            "camera/frame -> vision/contour (extraction)",
            contours
                .iter()
                .filter(|(_, o)| frame_at.contains(o))
                .map(|&(s, o)| s - o)
                .collect(),
        ),
        (
            "vision/contour -> grasp/tracked (tracking)",
            tracked
                .iter()
                .filter_map(|&(s, o)| contour_at.get(&o).map(|&c| s.saturating_sub(c)))
                .collect(),
        ),
        (
            "camera/frame -> grasp/tracked (vision, end to end)",
            since_origin(&tracked),
        ),
        (
            "plant/state -> force/setpoint (allocation, each state's first)",
            allocation,
        ),
        (
            "plant/state -> control/command (control round trip, each state's answer)",
            control,
        ),
        (
            "plant/state -> control/command (every command, the timer's included)",
            since_origin(&commands),
        ),
    ];
    println!("latency: default pipeline, {seconds} s of messages after the hold began");
    println!("| hop | p50 (µs) | p99 (µs) | messages |");
    println!("|---|---|---|---|");
    let mut all = true;
    for (hop, values) in hops {
        match percentiles(values) {
            Some((p50, p99, n)) => println!("| {hop} | {p50:.0} | {p99:.0} | {n} |"),
            None => {
                all = false;
                println!("| {hop} | - | - | 0 |");
            }
        }
    }
    println!(
        "not counted above: {control_repeats} commands published on the controller's own timer \
         (no new state in a period) and {allocation_repeats} setpoints on an earlier state"
    );
    drop(_attached);
    drop(streams);
    drop(transport);
    let (code, left) = run.stop()?;
    println!(
        "dexpipe exited {code}; files of the prefix left: {}",
        left.len()
    );
    Ok(all && left.is_empty())
}

/// `field` (`VmRSS`, `RssAnon`) of `/proc/<pid>/status`, KiB.
fn status_kib(pid: u32, field: &str) -> Option<u64> {
    let status = std::fs::read_to_string(format!("/proc/{pid}/status")).ok()?;
    status
        .lines()
        .find_map(|l| l.strip_prefix(field)?.strip_prefix(':'))
        .and_then(|v| v.split_whitespace().next())
        .and_then(|v| v.parse().ok())
}

/// What a heartbeat says was lost: invalid and missed inputs.
fn drops(h: &Health) -> u64 {
    h.invalid_in + h.missed_in
}

/// One process at one time of a soak.
struct Sample {
    t_s: f64,
    pid: u32,
    rss_kib: u64,
    /// The anonymous part of `rss_kib` (heap and other private memory); the rest is mapped
    /// files (code) and shared memory, paged in as first touched.
    anon_kib: u64,
    drops: u64,
    overruns: u64,
}

fn soak(seconds: f64, warm_up_s: f64, every_s: f64) -> anyhow::Result<bool> {
    let run = Run::start("soak", seconds + 60.0, |_| {})?;
    let transport = Transport::open("dexpipe-measure", &run.prefix)?;
    let streams = Streams::open(&transport, &run.processes)?;
    let waiter = Waiter::new()?;
    let _attached = attach_all!(waiter, streams);
    let mut beats = Beats::new();
    let start = Instant::now();
    let every = secs(every_s)?;
    let mut next = start;
    let mut samples: BTreeMap<String, Vec<Sample>> = BTreeMap::new();
    let mut stamps = Stamps::new();
    while start.elapsed() < secs(seconds)? {
        streams.pump(&waiter, Duration::from_millis(100), &mut stamps, &mut beats)?;
        stamps.clear();
        if Instant::now() >= next {
            next += every;
            let t = start.elapsed().as_secs_f64();
            for (name, h) in &beats {
                if let (Some(rss), Some(anon)) =
                    (status_kib(h.pid, "VmRSS"), status_kib(h.pid, "RssAnon"))
                {
                    samples.entry(name.clone()).or_default().push(Sample {
                        t_s: t,
                        pid: h.pid,
                        rss_kib: rss,
                        anon_kib: anon,
                        drops: drops(h),
                        overruns: h.cycle_overruns,
                    });
                }
            }
        }
    }
    // The RSS of a process that works in batches (the tap: 5 s of rows, then a file write) is
    // a sawtooth, so two single samples can land on a trough and a crest. Growth compares
    // the crests: the largest sample of the first window after the warm-up against that of
    // the last window of the same length.
    let window_s = (seconds - warm_up_s).max(every_s) / 3.0;
    let window_s = window_s.min(120.0).max(every_s);
    println!(
        "soak: default pipeline, {seconds} s, sampled every {every_s} s, warm-up {warm_up_s} s; \
         growth: the largest RSS of the last {window_s:.0} s against that of the first \
         {window_s:.0} s after the warm-up"
    );
    println!("| process | RSS peak, first window (KiB) | RSS peak, last window (KiB) | growth | RSS range after warm-up (KiB) | of it anonymous: peaks, first and last window (KiB) | drops after warm-up | drops at the end | cycle overruns (end) | restarts |");
    println!("|---|---|---|---|---|---|---|---|---|---|");
    let mut ok = true;
    for name in &run.processes {
        let Some(v) = samples.get(name) else {
            ok = false;
            println!("| {name} | - | - | - | - | - | - | - | - | no heartbeat |");
            continue;
        };
        let after: Vec<&Sample> = v.iter().filter(|s| s.t_s >= warm_up_s).collect();
        let (Some(warm), Some(last)) = (after.first(), after.last()) else {
            ok = false;
            println!("| {name} | - | - | - | - | - | - | - | - | no sample after the warm-up |");
            continue;
        };
        let first_window: Vec<&Sample> = after
            .iter()
            .copied()
            .filter(|s| s.t_s < warm.t_s + window_s)
            .collect();
        let last_window: Vec<&Sample> = after
            .iter()
            .copied()
            .filter(|s| s.t_s > last.t_s - window_s)
            .collect();
        let peak = |w: &[&Sample], f: fn(&Sample) -> u64| w.iter().map(|s| f(s)).max().unwrap_or(0);
        let (rss_first, rss_last) = (
            peak(&first_window, |s| s.rss_kib),
            peak(&last_window, |s| s.rss_kib),
        );
        let (anon_first, anon_last) = (
            peak(&first_window, |s| s.anon_kib),
            peak(&last_window, |s| s.anon_kib),
        );
        let low = after.iter().map(|s| s.rss_kib).min().unwrap_or(0);
        let high = peak(&after, |s| s.rss_kib);
        let growth = (rss_last as f64 - rss_first as f64) / (rss_first.max(1)) as f64 * 100.0;
        let pids: std::collections::BTreeSet<u32> = v.iter().map(|s| s.pid).collect();
        let restarts = pids.len() - 1;
        let good = growth < 5.0 && last.drops == warm.drops && restarts == 0;
        ok &= good;
        println!(
            "| {name} | {rss_first} | {rss_last} | {growth:+.1} % | {low} to {high} | {anon_first}, {anon_last} | {} | {} | {} | {restarts} |",
            warm.drops,
            last.drops,
            last.overruns
        );
    }
    drop(_attached);
    drop(streams);
    drop(transport);
    let (code, left) = run.stop()?;
    println!(
        "dexpipe exited {code} (0: the task succeeded); files of the prefix left in /dev/shm and \
         the iceoryx2 root: {}",
        left.len()
    );
    for f in &left {
        println!("  left: {}", f.display());
    }
    Ok(ok && code == 0 && left.is_empty())
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Measure::KillToResume { timeout_s } => kill_to_resume(timeout_s),
        Measure::Latency { seconds } => latency(seconds),
        Measure::Soak {
            seconds,
            warm_up_s,
            every_s,
        } => soak(seconds, warm_up_s, every_s),
    };
    match result {
        Ok(true) => ExitCode::SUCCESS,
        Ok(false) => {
            eprintln!("dexpipe-measure: a target was not met (see above)");
            ExitCode::FAILURE
        }
        Err(err) => {
            eprintln!("dexpipe-measure: {err:#}");
            ExitCode::from(2)
        }
    }
}
