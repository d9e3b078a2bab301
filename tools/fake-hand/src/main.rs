//! `fake-hand`: the simulated hand behind the UDP plant protocol (see `fake_hand`).

use std::process::ExitCode;

use fake_hand::{FakeHandSettings, PROCESS_NAME};

fn main() -> ExitCode {
    dexpipe_runtime::child::main(
        PROCESS_NAME,
        "Play a hand device for plant-bridge: the plant simulator on its own clock behind the UDP plant protocol (PROTOCOL.md), with seeded latency, jitter, loss, duplication and reordering of its state frames, and a log of what it injected.",
        |settings: &FakeHandSettings, model| settings.validate(model),
        |settings: FakeHandSettings, model, transport| fake_hand::run(settings, &model, transport),
    )
}
