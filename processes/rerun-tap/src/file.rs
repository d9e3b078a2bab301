//! The recording file: rerun's RRD stream, with its end-of-file manifest only while that stays
//! small.
//!
//! rerun's encoder keeps a manifest entry for every chunk in memory until the file is closed,
//! to write it as the footer that `rerun rrd verify` checks and random access uses (rerun
//! issue #12623): about 1 KB a chunk, so a recorder that runs for hours grows without bound.
//! This sink keeps the manifest for the first `footer_max_chunks` chunks (a short run, such as
//! the default pipeline's, ends with a footer); past them it drops it, once, logged, and the
//! tap's memory stays flat. Such a file verifies with `rerun rrd verify --check-footers false`,
//! and `rerun rrd optimize IN.rrd -o OUT.rrd` writes a copy with a manifest. Either way the
//! tap marks a recording it closed itself with [`crate::raw::log_end`], which the recording
//! reader checks.

use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};
use std::sync::Mutex;
use std::time::Duration;

use re_log_encoding::{Encoder, EncodingOptions};
use re_sdk::external::re_log_types::LogMsg;
use re_sdk::log::ChunkBatcherConfig;
use re_sdk::sink::{LogSink, SinkFlushError};

/// An `.rrd` file being written.
pub struct RecordingFile {
    path: PathBuf,
    encoder: Mutex<Writing>,
    batching: ChunkBatcherConfig,
    footer_max_chunks: u64,
}

struct Writing {
    /// `None` once a write failed (logged once; later messages are not written).
    encoder: Option<Encoder<BufWriter<File>>>,
    /// Messages written.
    messages: u64,
    /// Whether the footer is still kept.
    footer: bool,
}

impl std::fmt::Debug for RecordingFile {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("RecordingFile")
            .field("path", &self.path)
            .finish_non_exhaustive()
    }
}

impl RecordingFile {
    /// Creates (or truncates) `path` and writes the stream header; rows are batched into
    /// chunks by `batching`; the footer is kept for the first `footer_max_chunks` messages
    /// (0: none).
    pub fn create(
        path: &Path,
        batching: ChunkBatcherConfig,
        footer_max_chunks: u64,
    ) -> Result<Self, String> {
        let file = File::create(path).map_err(|err| format!("{}: {err}", path.display()))?;
        let mut encoder = Encoder::new_eager(
            re_sdk::build_info().version,
            EncodingOptions::PROTOBUF_COMPRESSED,
            BufWriter::new(file),
        )
        .map_err(|err| format!("{}: {err}", path.display()))?;
        let footer = footer_max_chunks > 0;
        if !footer {
            encoder.do_not_emit_footer();
        }
        Ok(Self {
            path: path.to_path_buf(),
            encoder: Mutex::new(Writing {
                encoder: Some(encoder),
                messages: 0,
                footer,
            }),
            batching,
            footer_max_chunks,
        })
    }

    fn writing(&self) -> std::sync::MutexGuard<'_, Writing> {
        // A panic while writing leaves the encoder as it was; writing on is still right.
        self.encoder
            .lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner)
    }
}

impl LogSink for RecordingFile {
    fn send(&self, msg: LogMsg) {
        let mut writing = self.writing();
        let Writing {
            encoder,
            messages,
            footer,
        } = &mut *writing;
        let Some(writer) = encoder.as_mut() else {
            return;
        };
        if let Err(err) = writer.append(&msg) {
            log::error!(
                "{}: cannot write the recording, nothing more is written: {err}",
                self.path.display()
            );
            *encoder = None;
            return;
        }
        *messages += 1;
        if *footer && *messages >= self.footer_max_chunks {
            writer.do_not_emit_footer();
            *footer = false;
            log::info!(
                "{}: past {} chunks the recording's end-of-file manifest is no longer kept, so \
                 the recorder's memory stays flat (footer_max_chunks; `rerun rrd verify \
                 --check-footers false` verifies it, `rerun rrd optimize` adds one)",
                self.path.display(),
                self.footer_max_chunks
            );
        }
    }

    fn flush_blocking(&self, _timeout: Duration) -> Result<(), SinkFlushError> {
        match self.writing().encoder.as_mut() {
            Some(writing) => writing
                .flush_blocking()
                .map_err(|err| SinkFlushError::failed(format!("{}: {err}", self.path.display()))),
            None => Err(SinkFlushError::failed(format!(
                "{}: an earlier write failed",
                self.path.display()
            ))),
        }
    }

    fn default_batcher_config(&self) -> ChunkBatcherConfig {
        self.batching
    }
}

impl Drop for RecordingFile {
    fn drop(&mut self) {
        if let Some(mut writing) = self.writing().encoder.take() {
            if let Err(err) = writing.finish().and_then(|()| writing.flush_blocking()) {
                log::error!(
                    "{}: cannot finish the recording: {err}",
                    self.path.display()
                );
            }
        }
    }
}
