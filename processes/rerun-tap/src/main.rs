//! `rerun-tap`: record every dexpipe stream to an `.rrd` file or stream it to a live viewer
//! (see `rerun_tap`). The child contract is `dexpipe_runtime::child`'s, like every process's.

use std::process::ExitCode;

use rerun_tap::{SinkArgs, TapSettings, PROCESS_NAME};

fn main() -> ExitCode {
    // Before the first batch is allocated: freed batches go back to the system.
    rerun_tap::heap::return_freed_memory();
    dexpipe_runtime::child::main_with(
        PROCESS_NAME,
        "Subscribe to every dexpipe stream and log it to rerun: an .rrd recording (--record) or a live viewer (--connect).",
        |settings: &TapSettings, _model| settings.validate(),
        |settings: TapSettings, _model, sink: SinkArgs, transport| {
            rerun_tap::run(settings, &sink.sink(), transport)
        },
    )
}
