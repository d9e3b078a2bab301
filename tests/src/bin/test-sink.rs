//! Test fixture: consumes `test/sequence` and `plant/state`, checks order, and writes what it
//! saw to a result file when it stops. Follows the child contract of the supervisor.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Context as _;
use clap::Parser;
use dexpipe_runtime::*;
use dexpipe_tests::Sequence;
use ipc_types::*;

#[derive(Parser)]
struct Args {
    #[arg(long)]
    settings: Option<PathBuf>,
    #[arg(long)]
    check: bool,
}

#[derive(Debug, Default, serde::Deserialize)]
#[serde(deny_unknown_fields)]
struct Settings {
    /// Where to write the result (`key=value` lines) at exit.
    result: Option<PathBuf>,
}

fn run(args: Args) -> anyhow::Result<()> {
    let (settings, _model) =
        child::load_settings("test-sink", args.settings.as_deref(), |_: &Settings, _| {
            Ok(())
        })?;
    if args.check {
        return Ok(());
    }
    let transport = Transport::open("test-sink", &prefix_from_env())?;
    let sequence = transport.subscriber::<Sequence>()?;
    let states = transport.subscriber::<PlantState>()?;
    let waiter = Waiter::new()?;
    let on_sequence = waiter.attach(&sequence)?;
    let on_state = waiter.attach(&states)?;
    let consuming = || (ProcessState::Running, "consuming".to_string());
    let mut heartbeat = transport.heartbeat()?.start(&waiter, consuming())?;
    let mut woken = Woken::default();
    let mut counts = Counts::default();
    while waiter.wait(HEARTBEAT_PERIOD, &mut woken)?.is_ok() {
        if woken.fired(&on_sequence) || woken.fired(&on_state) {
            counts.drain(&sequence, &states);
        }
        heartbeat.report_if_due(&woken, consuming)?;
    }
    // Stopping: consume what is already delivered before reporting.
    counts.drain(&sequence, &states);
    let Counts {
        seq_received,
        seq_in_order,
        last_value,
        states_received,
        states_out_of_order,
        ..
    } = counts;
    if let Some(path) = settings.result {
        let text = format!(
            "sequence_received={seq_received}\nsequence_in_order={seq_in_order}\nsequence_last={last_value}\n\
             states_received={states_received}\nstates_invalid={}\nstates_missed={}\nstates_out_of_order={states_out_of_order}\n",
            states.invalid_count(),
            states.missed_count(),
        );
        std::fs::write(&path, text).with_context(|| format!("cannot write {}", path.display()))?;
    }
    Ok(())
}

#[derive(Default)]
struct Counts {
    seq_received: u64,
    seq_in_order: u64,
    last_value: u64,
    states_received: u64,
    last_state_seq: u64,
    states_out_of_order: u64,
}

impl Counts {
    fn drain(&mut self, sequence: &Subscriber<Sequence>, states: &Subscriber<PlantState>) {
        while let Some(m) = sequence.receive() {
            self.seq_received += 1;
            if m.value == self.last_value + 1 {
                self.seq_in_order += 1;
            }
            self.last_value = m.value;
        }
        while let Some(s) = states.receive() {
            self.states_received += 1;
            if s.header.seq <= self.last_state_seq {
                self.states_out_of_order += 1;
            }
            self.last_state_seq = s.header.seq;
        }
    }
}

fn main() -> ExitCode {
    env_logger::Builder::from_env(env_logger::Env::default().default_filter_or("info")).init();
    let args = Args::parse();
    let check = args.check;
    match run(args) {
        Ok(()) => ExitCode::SUCCESS,
        Err(err) => {
            eprintln!("test-sink: {err:#}");
            ExitCode::from(if check { 2 } else { 1 })
        }
    }
}
