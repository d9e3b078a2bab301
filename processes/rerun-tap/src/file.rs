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
//!
//! A restarted recorder continues its predecessor's file ([`RecordingFile::continue_after`])
//! rather than starting it over: the dead recorder's last, half-written message is cut off and
//! a second RRD stream of the same recording follows (rerun reads concatenated streams as one).
//! What the dead recorder had not yet written (at most `file_batch_s` of each stream) is lost.
//! A continued file has no footer (a footer's offsets count from its own stream's start, which
//! is no longer the file's).

use std::fs::File;
use std::io::{BufReader, BufWriter, Read, Seek, SeekFrom};
use std::path::{Path, PathBuf};
use std::sync::Mutex;
use std::time::Duration;

use re_log_encoding::rrd::DecoderApp;
use re_log_encoding::{
    Decodable, Encoder, EncodingOptions, MessageHeader, MessageKind, StreamFooter, StreamHeader,
    RRD_FOURCC,
};
use re_sdk::external::re_log_types::{LogMsg, RecordingId, StoreKind};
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
        Self::start_stream(path, file, batching, footer_max_chunks)
    }

    /// Continues the recording at `path`, as a restarted recorder does: cuts the file after
    /// its last whole frame (a killed writer's half-written message goes) and starts a second
    /// stream there, without a footer. Returns the file and the recording's id, which the
    /// continuation must log under to be the same recording; a missing or empty file (the dead
    /// recorder wrote nothing) is created as by [`Self::create`], with no id to keep. Refuses
    /// a file that does not begin as an RRD stream rather than overwrite it.
    pub fn continue_after(
        path: &Path,
        batching: ChunkBatcherConfig,
    ) -> Result<(Self, Option<RecordingId>), String> {
        let at = |err: std::io::Error| format!("{}: {err}", path.display());
        let mut file = match std::fs::OpenOptions::new()
            .read(true)
            .write(true)
            .open(path)
        {
            Ok(file) => file,
            Err(err) if err.kind() == std::io::ErrorKind::NotFound => {
                return Ok((Self::create(path, batching, 0)?, None));
            }
            Err(err) => return Err(at(err)),
        };
        let whole = whole_frames_len(&mut file).map_err(at)?;
        let Some(whole) = whole else {
            return Err(format!(
                "{}: not continuing it: it does not begin as an .rrd recording",
                path.display()
            ));
        };
        let file_len = file.metadata().map_err(at)?.len();
        if whole == 0 {
            return Ok((Self::create(path, batching, 0)?, None));
        }
        let id = recording_id(path)?;
        file.set_len(whole).map_err(at)?;
        file.seek(SeekFrom::End(0)).map_err(at)?;
        log::info!(
            "{}: continuing the recording after its first {whole} bytes ({} bytes of an \
             unfinished message cut off)",
            path.display(),
            file_len - whole
        );
        Ok((Self::start_stream(path, file, batching, 0)?, id))
    }

    /// Writes a stream header at `file`'s position and returns the sink writing after it.
    fn start_stream(
        path: &Path,
        file: File,
        batching: ChunkBatcherConfig,
        footer_max_chunks: u64,
    ) -> Result<Self, String> {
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

/// The length of the whole frames `file` begins with (stream headers, messages, end-of-stream
/// footers, any number of concatenated streams): where a writer killed mid-message left off.
/// `None` when the file does not begin with a stream header; 0 for a file shorter than one.
fn whole_frames_len(file: &mut File) -> std::io::Result<Option<u64>> {
    let file_len = file.metadata()?.len();
    file.seek(SeekFrom::Start(0))?;
    let mut reader = BufReader::new(&mut *file);
    let mut read_exact_at = |pos: u64, buf: &mut [u8]| -> std::io::Result<bool> {
        if pos.saturating_add(buf.len() as u64) > file_len {
            return Ok(false);
        }
        reader.seek(SeekFrom::Start(pos))?;
        reader.read_exact(buf)?;
        Ok(true)
    };
    let mut header = [0u8; StreamHeader::ENCODED_SIZE_BYTES];
    if !read_exact_at(0, &mut header)? {
        return Ok(Some(0));
    }
    if StreamHeader::from_rrd_bytes(&header).is_err() {
        return Ok(None);
    }
    let mut pos = header.len() as u64;
    loop {
        // A stream header (of a concatenated stream) begins with the four-cc, a message
        // header with its kind, a small little-endian integer: they cannot be confused.
        let mut peek = [0u8; 4];
        if !read_exact_at(pos, &mut peek)? {
            return Ok(Some(pos));
        }
        if peek == RRD_FOURCC {
            if !read_exact_at(pos, &mut header)? || StreamHeader::from_rrd_bytes(&header).is_err() {
                return Ok(Some(pos));
            }
            pos += header.len() as u64;
            continue;
        }
        let mut bytes = [0u8; MessageHeader::ENCODED_SIZE_BYTES];
        if !read_exact_at(pos, &mut bytes)? {
            return Ok(Some(pos));
        }
        let Ok(message) = MessageHeader::from_rrd_bytes(&bytes) else {
            return Ok(Some(pos));
        };
        // A corrupt length may be anything: saturating, it only ends the scan.
        let mut end = pos
            .saturating_add(bytes.len() as u64)
            .saturating_add(message.len);
        // An end-of-stream message with a payload (the footer) is followed by the stream
        // footer that points at it.
        if message.kind == MessageKind::End && message.len > 0 {
            end = end.saturating_add(StreamFooter::ENCODED_SIZE_BYTES as u64);
        }
        if end > file_len {
            return Ok(Some(pos));
        }
        pos = end;
    }
}

/// The id of the recording (not the blueprint) that the file at `path` holds, from its first
/// messages.
fn recording_id(path: &Path) -> Result<Option<RecordingId>, String> {
    let file = File::open(path).map_err(|err| format!("{}: {err}", path.display()))?;
    for message in DecoderApp::decode_lazy(BufReader::new(file)) {
        let Ok(message) = message else {
            break;
        };
        let store = message.store_id();
        if store.kind() == StoreKind::Recording {
            return Ok(Some(store.recording_id().clone()));
        }
    }
    Ok(None)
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

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::expect_used)]

    use super::*;
    use crate::recording::Recording;

    /// A recording of `rows` rows of one series, each row its own chunk, written by this sink
    /// (`continue_after` when `append`); returns the recording's id.
    fn write(path: &Path, rows: u32, first: u32, append: bool) -> RecordingId {
        let batching = ChunkBatcherConfig::ALWAYS_TEST_ONLY;
        let mut builder = re_sdk::RecordingStreamBuilder::new("file-test");
        let file = if append {
            let (file, id) = RecordingFile::continue_after(path, batching).unwrap();
            if let Some(id) = id {
                builder = builder.recording_id(id);
            }
            file
        } else {
            RecordingFile::create(path, batching, 2048).unwrap()
        };
        let rec = builder.batcher_config(batching).buffered().unwrap();
        rec.set_sink(Box::new(file));
        crate::raw::log_schema_version(&rec).unwrap();
        for i in first..first + rows {
            rec.set_time_sequence("seq", i64::from(i));
            crate::raw::log_bytes(&rec, "plant/state", i.to_le_bytes().to_vec()).unwrap();
        }
        crate::raw::log_end(&rec, u64::from(rows)).unwrap();
        let id = rec.store_info().unwrap().recording_id().clone();
        drop(rec);
        id
    }

    fn recorded(path: &Path) -> Vec<u32> {
        let recording = Recording::read(path).unwrap();
        let mut got: Vec<u32> = recording
            .stream("plant/state")
            .iter()
            .map(|b| u32::from_le_bytes(b[..4].try_into().unwrap()))
            .collect();
        got.sort_unstable();
        got
    }

    #[test]
    fn a_cut_anywhere_is_found_at_the_last_whole_frame_and_the_file_continues_from_there() {
        let dir = std::env::temp_dir().join(format!("dexpipe_file_test_{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let whole = dir.join("whole.rrd");
        let id = write(&whole, 40, 0, false);
        let bytes = std::fs::read(&whole).unwrap();
        let mut file = File::open(&whole).unwrap();
        assert_eq!(
            whole_frames_len(&mut file).unwrap(),
            Some(bytes.len() as u64)
        );

        // Every cut, from inside the stream header to the last byte: the whole frames before
        // it are found, a frame boundary, and the rest goes.
        let cut = dir.join("cut.rrd");
        let mut boundaries = std::collections::BTreeSet::new();
        let step = (bytes.len() / 600).max(1);
        for at in (0..bytes.len()).step_by(step).chain([bytes.len() - 1]) {
            std::fs::write(&cut, &bytes[..at]).unwrap();
            let found = whole_frames_len(&mut File::open(&cut).unwrap())
                .unwrap()
                .unwrap();
            assert!(found <= at as u64, "{found} > {at}");
            // What is kept decodes to its end without an error.
            let kept = &bytes[..found as usize];
            let mut decoder = DecoderApp::decode_lazy(kept);
            assert!(
                decoder.by_ref().all(|m| m.is_ok()),
                "cut at {at}, kept {found}"
            );
            assert_eq!(decoder.num_bytes_processed(), found, "cut at {at}");
            boundaries.insert(found);
        }
        // Many cuts, each at the start of a message: one boundary per message, about.
        assert!(boundaries.len() > 40, "{} boundaries", boundaries.len());

        // Cut in the middle of the series, then continued as a restarted recorder does: the
        // same recording, every row before the cut that was whole and every row after.
        let at = bytes.len() / 2;
        std::fs::write(&cut, &bytes[..at]).unwrap();
        let continued_id = write(&cut, 10, 100, true);
        assert_eq!(continued_id, id, "the continuation is the same recording");
        let got = recorded(&cut);
        let before: Vec<u32> = got.iter().copied().filter(|&i| i < 100).collect();
        assert!(
            !before.is_empty() && before.iter().enumerate().all(|(k, &i)| k as u32 == i),
            "the rows before the cut, from the first: {before:?}"
        );
        assert!(before.len() < 40, "the cut lost the rows after it");
        assert_eq!(
            got.iter()
                .copied()
                .filter(|&i| i >= 100)
                .collect::<Vec<_>>(),
            (100..110).collect::<Vec<_>>()
        );
        // A second restart finds the end of both streams.
        let twice = got.len();
        assert_eq!(write(&cut, 5, 200, true), id);
        let got = recorded(&cut);
        assert_eq!(got.len(), twice + 5);
        assert_eq!(got[twice..], [200, 201, 202, 203, 204]);

        // A corrupt length (here the largest) ends the scan at the header before it.
        let mut corrupt = bytes[..StreamHeader::ENCODED_SIZE_BYTES].to_vec();
        corrupt.extend_from_slice(&2u64.to_le_bytes());
        corrupt.extend_from_slice(&u64::MAX.to_le_bytes());
        corrupt.extend_from_slice(&[0u8; 64]);
        std::fs::write(&cut, &corrupt).unwrap();
        assert_eq!(
            whole_frames_len(&mut File::open(&cut).unwrap()).unwrap(),
            Some(StreamHeader::ENCODED_SIZE_BYTES as u64)
        );

        // Nothing to continue: started; not a recording: refused, untouched.
        let missing = dir.join("missing.rrd");
        write(&missing, 3, 0, true);
        assert_eq!(recorded(&missing), vec![0, 1, 2]);
        let other = dir.join("other.rrd");
        std::fs::write(&other, b"not a recording at all").unwrap();
        let err = RecordingFile::continue_after(&other, ChunkBatcherConfig::NEVER).unwrap_err();
        assert!(err.contains("does not begin as an .rrd recording"), "{err}");
        assert_eq!(std::fs::read(&other).unwrap(), b"not a recording at all");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
