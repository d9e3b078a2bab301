//! A live viewer beside the recording file: rerun's sink for both, built so that the viewer
//! can never hold up the file. A gRPC sink blocks its sender while no viewer takes its data
//! (and blocks for good when it is dropped unconnected), so the viewer gets its own thread
//! behind a bounded queue: a full queue drops the viewer's copy (counted, warned once), the
//! file gets every message, and at exit the viewer's thread is left to the process's end
//! instead of being waited for.

use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Arc;
use std::time::Duration;

use crossbeam::channel::{bounded, Sender, TrySendError};
use re_sdk::external::re_log_types::LogMsg;
use re_sdk::external::re_uri::ProxyUri;
use re_sdk::log::ChunkBatcherConfig;
use re_sdk::sink::{GrpcSink, LogSink, SinkFlushError};

use crate::file::RecordingFile;

/// Messages (chunks, not rows) the viewer may lag behind the file.
pub const VIEWER_QUEUE: usize = 1024;

/// The file sink, and a copy of every message to a viewer on its own thread.
pub struct FileAndViewerSink {
    file: RecordingFile,
    viewer: Sender<LogMsg>,
    dropped: Arc<AtomicU64>,
    batching: ChunkBatcherConfig,
}

impl FileAndViewerSink {
    /// Writes to `file` (batched by `batching`) and streams to the viewer at `viewer`.
    pub fn new(file: RecordingFile, viewer: ProxyUri, batching: ChunkBatcherConfig) -> Self {
        let (tx, rx) = bounded::<LogMsg>(VIEWER_QUEUE);
        // Detached: an unconnected gRPC sink blocks in its drop; the process's end ends it.
        let spawned = std::thread::Builder::new()
            .name("viewer".into())
            .spawn(move || {
                let sink = GrpcSink::new(viewer);
                while let Ok(msg) = rx.recv() {
                    sink.send(msg);
                }
                // Everything sent reaches a viewer that is there; none: give up after a while.
                let _ = sink.flush_blocking(Duration::from_secs(1));
                std::mem::forget(sink);
            });
        if let Err(err) = spawned {
            log::warn!("no viewer: its thread could not start: {err}");
        }
        Self {
            file,
            viewer: tx,
            dropped: Arc::new(AtomicU64::new(0)),
            batching,
        }
    }
}

impl LogSink for FileAndViewerSink {
    fn send(&self, msg: LogMsg) {
        match self.viewer.try_send(msg.clone()) {
            Ok(()) | Err(TrySendError::Disconnected(_)) => {}
            Err(TrySendError::Full(_)) => {
                if self.dropped.fetch_add(1, Ordering::Relaxed) == 0 {
                    log::warn!(
                        "the viewer is not keeping up (or not there): its copy of the stream \
                         is dropped while its queue of {VIEWER_QUEUE} is full; the file gets \
                         everything"
                    );
                }
            }
        }
        LogSink::send(&self.file, msg);
    }

    fn flush_blocking(&self, timeout: Duration) -> Result<(), SinkFlushError> {
        LogSink::flush_blocking(&self.file, timeout)
    }

    fn default_batcher_config(&self) -> ChunkBatcherConfig {
        self.batching
    }
}
