//! Reading a recording back: the exact messages the tap kept ([`raw`]), per stream, in the
//! order they were published.

use std::collections::BTreeMap;
use std::io::BufReader;
use std::path::{Path, PathBuf};

use ipc_types::MsgHeader;
use re_log_encoding::rrd::DecoderApp;
use re_sdk::external::arrow::array::{Array, ListArray, UInt8Array};
use re_sdk::log::{Chunk, LogMsg};
use re_sdk::ComponentIdentifier;

use crate::raw::{self, RAW_ROOT};

/// Why a file cannot be read as a recording.
#[derive(Debug, thiserror::Error)]
pub enum RecordingError {
    /// The file cannot be opened or read.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// Why.
        source: std::io::Error,
    },
    /// The file is not an rrd recording.
    #[error("{path}: not a rerun recording ({reason})")]
    NotARecording {
        /// The file.
        path: PathBuf,
        /// What the decoder said.
        reason: String,
    },
    /// The file ends before the recording's end (cut while it was written, or copied short).
    #[error("{path}: truncated recording ({reason})")]
    Truncated {
        /// The file.
        path: PathBuf,
        /// What is missing.
        reason: String,
    },
    /// The recording holds no raw messages (written by a tap that did not keep them).
    #[error(
        "{path}: a recording without raw messages (no `{RAW_ROOT}` entity): it cannot be replayed"
    )]
    NoRawMessages {
        /// The file.
        path: PathBuf,
    },
    /// The recording was written with another schema version.
    #[error("{path}: recorded with schema version {found}, this build speaks {expected}")]
    SchemaVersion {
        /// The file.
        path: PathBuf,
        /// The recording's version.
        found: f64,
        /// This build's.
        expected: u32,
    },
}

/// The raw messages of one recording.
#[derive(Debug, Default)]
pub struct Recording {
    /// The recording's schema version (`raw`'s `schema_version`).
    pub schema_version: Option<f64>,
    /// Per service name (`plant/state`, `camera/frame`, `health/<process>`), the recorded
    /// messages' bytes, in publishing order (by `seq`).
    pub streams: BTreeMap<String, Vec<Vec<u8>>>,
    /// Whether the recorder closed the recording (`raw`'s end marker).
    pub closed: bool,
}

impl Recording {
    /// Reads every raw message of the recording at `path`, refusing a file that is not a
    /// recording, one that is truncated, one without raw messages or one written with another
    /// schema version.
    pub fn read(path: &Path) -> Result<Self, RecordingError> {
        let io = |source| RecordingError::Io {
            path: path.to_path_buf(),
            source,
        };
        let file_len = std::fs::metadata(path).map_err(io)?.len();
        let file = std::fs::File::open(path).map_err(io)?;
        let mut messages = DecoderApp::decode_lazy(BufReader::new(file));
        let mut recording = Recording::default();
        let mut any = false;
        for message in messages.by_ref() {
            let message = message.map_err(|err| {
                if any {
                    RecordingError::Truncated {
                        path: path.to_path_buf(),
                        reason: err.to_string(),
                    }
                } else {
                    RecordingError::NotARecording {
                        path: path.to_path_buf(),
                        reason: err.to_string(),
                    }
                }
            })?;
            any = true;
            if let LogMsg::ArrowMsg(_, arrow) = &message {
                let chunk =
                    Chunk::from_arrow_msg(arrow).map_err(|err| RecordingError::NotARecording {
                        path: path.to_path_buf(),
                        reason: err.to_string(),
                    })?;
                recording.add(&chunk);
            }
        }
        if !any {
            return Err(RecordingError::NotARecording {
                path: path.to_path_buf(),
                reason: "no rerun stream in it".into(),
            });
        }
        let read = messages.num_bytes_processed();
        if read < file_len {
            return Err(RecordingError::Truncated {
                path: path.to_path_buf(),
                reason: format!("{read} of its {file_len} bytes form whole messages"),
            });
        }
        // A recording the tap closed carries its end marker (one written by rerun's own file
        // sink, as by older taps, ends with a footer instead).
        if !(recording.closed || messages.rrd_manifests().is_ok_and(|m| !m.is_empty())) {
            return Err(RecordingError::Truncated {
                path: path.to_path_buf(),
                reason: "its recorder did not close it (no end marker)".into(),
            });
        }
        match recording.schema_version {
            None => Err(RecordingError::NoRawMessages {
                path: path.to_path_buf(),
            }),
            Some(found) if found != f64::from(ipc_types::SCHEMA_VERSION) => {
                Err(RecordingError::SchemaVersion {
                    path: path.to_path_buf(),
                    found,
                    expected: ipc_types::SCHEMA_VERSION,
                })
            }
            Some(_) => {
                for messages in recording.streams.values_mut() {
                    messages.sort_by_key(|bytes| stamp_of(bytes));
                }
                Ok(recording)
            }
        }
    }

    fn add(&mut self, chunk: &Chunk) {
        let path = chunk.entity_path().to_string();
        let path = path.trim_start_matches('/');
        if path == RAW_ROOT {
            let field = ComponentIdentifier::from(raw::SCHEMA_VERSION_FIELD);
            if let Some(list) = chunk.components().get_array(field) {
                self.schema_version = first_f64(list).or(self.schema_version);
            }
            let end = ComponentIdentifier::from(raw::END_FIELD);
            self.closed |= chunk.components().get_array(end).is_some();
            return;
        }
        let Some(service) = path
            .strip_prefix(RAW_ROOT)
            .and_then(|rest| rest.strip_prefix('/'))
        else {
            return;
        };
        let field = ComponentIdentifier::from(raw::BYTES_FIELD);
        let Some(rows) = chunk.components().get_array(field) else {
            return;
        };
        let stream = self.streams.entry(service.to_string()).or_default();
        for row in 0..rows.len() {
            if rows.is_null(row) {
                continue;
            }
            let blobs = rows.value(row);
            let Some(blobs) = blobs.as_any().downcast_ref::<ListArray>() else {
                continue;
            };
            for blob in 0..blobs.len() {
                let bytes = blobs.value(blob);
                if let Some(bytes) = bytes.as_any().downcast_ref::<UInt8Array>() {
                    stream.push(bytes.values().to_vec());
                }
            }
        }
    }

    /// The messages of `service` (none when it was not recorded).
    pub fn stream(&self, service: &str) -> &[Vec<u8>] {
        self.streams.get(service).map_or(&[], Vec::as_slice)
    }
}

fn first_f64(list: &ListArray) -> Option<f64> {
    use re_sdk::external::arrow::array::Float64Array;
    (0..list.len()).find_map(|row| {
        let values = list.value(row);
        values
            .as_any()
            .downcast_ref::<Float64Array>()
            .and_then(|v| v.iter().flatten().next())
    })
}

/// The publishing stamp (`header.stamp_ns`, `CLOCK_MONOTONIC`) of recorded message bytes,
/// whose [`MsgHeader`] is first; 0 when too short.
pub fn stamp_of(bytes: &[u8]) -> u64 {
    let at = std::mem::offset_of!(MsgHeader, stamp_ns);
    bytes
        .get(at..at + 8)
        .and_then(|b| b.try_into().ok())
        .map_or(0, u64::from_ne_bytes)
}
