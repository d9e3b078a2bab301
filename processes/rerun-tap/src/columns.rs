//! High-rate time series buffered as columns and sent to rerun one chunk per entity at a time
//! (`RecordingStream::send_columns`), instead of one logged row per message.
//!
//! The default pipeline has three 1 kHz streams, each logged as several scalar entities and
//! its raw bytes: tens of thousands of rows a second. Logged row by row, every row is a
//! `PendingRow` (a time point map, a component map, arrays of one value) that rerun's batcher
//! keeps until its next flush; that cost the tap about 70 MB at a 2 s file batch and grew its
//! memory over a long run. Buffered here, a row costs its values and two time stamps, and the
//! batcher receives finished chunks.

use std::collections::BTreeMap;

use re_sdk::log::TimeColumn;
use re_sdk::{AsComponents, RecordingStream, RecordingStreamError};
use re_sdk_types::{archetypes, components, AnyValues};

/// Most rows a series buffers before it is sent, whatever the flush period.
pub const MAX_ROWS: usize = 8192;

/// Where a row lies on the recording's timelines: its message's stamp and sequence number.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct RowTime {
    /// `stamp` timeline (a duration), ns.
    pub stamp_ns: i64,
    /// `seq` timeline.
    pub seq: i64,
}

/// The buffered rows of every series, by entity path.
#[derive(Debug, Default)]
pub struct Columns {
    series: BTreeMap<String, Series>,
}

#[derive(Debug)]
struct Series {
    stamps_ns: Vec<i64>,
    seqs: Vec<i64>,
    values: Values,
}

#[derive(Debug)]
enum Values {
    /// `Scalars` rows: each row's values, one after the other, and each row's count.
    Scalars {
        values: Vec<f64>,
        lengths: Vec<usize>,
    },
    /// Rows of one `Blob` under a named component.
    Blobs {
        field: &'static str,
        blobs: Vec<Vec<u8>>,
    },
}

impl Values {
    fn same_kind(&self, other: &Values) -> bool {
        match (self, other) {
            (Values::Scalars { .. }, Values::Scalars { .. }) => true,
            (Values::Blobs { field: a, .. }, Values::Blobs { field: b, .. }) => a == b,
            _ => false,
        }
    }
}

impl Series {
    fn new(values: Values) -> Self {
        Self {
            stamps_ns: Vec::new(),
            seqs: Vec::new(),
            values,
        }
    }

    fn len(&self) -> usize {
        self.stamps_ns.len()
    }

    /// Sends the buffered rows as one chunk and empties the series (keeping its buffers).
    fn send(&mut self, rec: &RecordingStream, path: &str) -> Result<(), RecordingStreamError> {
        if self.stamps_ns.is_empty() {
            return Ok(());
        }
        let indexes = [
            TimeColumn::new_duration_nanos("stamp", self.stamps_ns.drain(..)),
            TimeColumn::new_sequence("seq", self.seqs.drain(..)),
        ];
        let column = match &mut self.values {
            Values::Scalars { values, lengths } => {
                let batches = archetypes::Scalars::new(values.drain(..)).as_serialized_batches();
                partitioned(batches, lengths.drain(..))?
            }
            Values::Blobs { field, blobs } => {
                let rows = blobs.len();
                let batches = AnyValues::default()
                    .with_component::<components::Blob>(*field, blobs.drain(..))
                    .as_serialized_batches();
                partitioned(batches, std::iter::repeat_n(1, rows))?
            }
        };
        rec.send_columns(path, indexes, column)
    }
}

/// The component columns of `batches`, each cut into rows of `lengths`.
fn partitioned(
    batches: Vec<re_sdk::SerializedComponentBatch>,
    lengths: impl Iterator<Item = usize>,
) -> Result<Vec<re_sdk::SerializedComponentColumn>, RecordingStreamError> {
    let lengths: Vec<usize> = lengths.collect();
    batches
        .into_iter()
        .map(|batch| batch.partitioned(lengths.iter().copied()))
        .collect::<Result<_, _>>()
        .map_err(RecordingStreamError::from)
}

impl Columns {
    /// Adds a `Scalars` row to `path`; sends the series when it holds [`MAX_ROWS`].
    pub fn push_scalars(
        &mut self,
        rec: &RecordingStream,
        path: &str,
        time: RowTime,
        row: impl IntoIterator<Item = f64>,
    ) -> Result<(), RecordingStreamError> {
        let series = self.series_for(
            rec,
            path,
            Values::Scalars {
                values: Vec::new(),
                lengths: Vec::new(),
            },
        )?;
        if let Values::Scalars { values, lengths } = &mut series.values {
            let before = values.len();
            values.extend(row);
            lengths.push(values.len() - before);
        }
        series.stamps_ns.push(time.stamp_ns);
        series.seqs.push(time.seq);
        self.send_if_full(rec, path)
    }

    /// Adds a row of one blob (component `field`) to `path`; sends the series when it holds
    /// [`MAX_ROWS`].
    pub fn push_blob(
        &mut self,
        rec: &RecordingStream,
        path: &str,
        field: &'static str,
        time: RowTime,
        bytes: Vec<u8>,
    ) -> Result<(), RecordingStreamError> {
        let series = self.series_for(
            rec,
            path,
            Values::Blobs {
                field,
                blobs: Vec::new(),
            },
        )?;
        if let Values::Blobs { blobs, .. } = &mut series.values {
            blobs.push(bytes);
        }
        series.stamps_ns.push(time.stamp_ns);
        series.seqs.push(time.seq);
        self.send_if_full(rec, path)
    }

    /// Sends every buffered row.
    pub fn send_all(&mut self, rec: &RecordingStream) -> Result<(), RecordingStreamError> {
        for (path, series) in &mut self.series {
            series.send(rec, path)?;
        }
        Ok(())
    }

    /// Rows buffered in all series.
    pub fn buffered_rows(&self) -> usize {
        self.series.values().map(Series::len).sum()
    }

    /// The series of `path`, created for `values`' kind; a series of another kind under the
    /// same path is sent first and replaced (one path, one kind, in practice).
    fn series_for(
        &mut self,
        rec: &RecordingStream,
        path: &str,
        values: Values,
    ) -> Result<&mut Series, RecordingStreamError> {
        let replace = match self.series.get_mut(path) {
            Some(series) if series.values.same_kind(&values) => false,
            Some(series) => {
                series.send(rec, path)?;
                true
            }
            None => true,
        };
        if replace {
            self.series.insert(path.to_string(), Series::new(values));
        }
        // Just found or inserted.
        Ok(self
            .series
            .get_mut(path)
            .expect("the series of a path was just made"))
    }

    fn send_if_full(
        &mut self,
        rec: &RecordingStream,
        path: &str,
    ) -> Result<(), RecordingStreamError> {
        match self.series.get_mut(path) {
            Some(series) if series.len() >= MAX_ROWS => series.send(rec, path),
            _ => Ok(()),
        }
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]

    use super::*;
    use re_sdk::external::arrow::array::{Array, Float64Array, ListArray};
    use re_sdk::log::{Chunk, LogMsg};
    use re_sdk::ComponentIdentifier;

    fn chunks(storage: &re_sdk::sink::MemorySinkStorage, path: &str) -> Vec<Chunk> {
        storage
            .take()
            .into_iter()
            .filter_map(|msg| match msg {
                LogMsg::ArrowMsg(_, arrow) => Some(Chunk::from_arrow_msg(&arrow).unwrap()),
                _ => None,
            })
            .filter(|c| c.entity_path().to_string().trim_start_matches('/') == path)
            .collect()
    }

    fn at(k: i64) -> RowTime {
        RowTime {
            stamp_ns: 1_000_000 * k,
            seq: k,
        }
    }

    #[test]
    fn buffered_scalar_rows_come_out_as_one_chunk_with_their_times_and_values() {
        let (rec, storage) = re_sdk::RecordingStreamBuilder::new("columns-test")
            .memory()
            .unwrap();
        let mut columns = Columns::default();
        for k in 0..10 {
            let row = (0..3).map(|f| (10 * k + f) as f64);
            columns
                .push_scalars(&rec, "plant/force_n", at(k), row)
                .unwrap();
        }
        assert_eq!(columns.buffered_rows(), 10);
        rec.flush_blocking().unwrap();
        assert!(
            chunks(&storage, "plant/force_n").is_empty(),
            "sent before asked"
        );
        columns.send_all(&rec).unwrap();
        assert_eq!(columns.buffered_rows(), 0);
        rec.flush_blocking().unwrap();
        let chunks = chunks(&storage, "plant/force_n");
        assert_eq!(chunks.len(), 1);
        let chunk = &chunks[0];
        assert_eq!(chunk.num_rows(), 10);
        let seq = chunk.timelines().get(&"seq".into()).unwrap();
        assert_eq!(seq.times_raw(), (0..10).collect::<Vec<i64>>().as_slice());
        let stamp = chunk.timelines().get(&"stamp".into()).unwrap();
        assert_eq!(stamp.times_raw()[9], 9_000_000);
        let field = ComponentIdentifier::from("Scalars:scalars");
        let rows: &ListArray = chunk.components().get_array(field).unwrap();
        for k in 0..10 {
            let values = rows.value(k);
            let values = values.as_any().downcast_ref::<Float64Array>().unwrap();
            let want: Vec<f64> = (0..3).map(|f| (10 * k + f) as f64).collect();
            assert_eq!(values.values().to_vec(), want, "row {k}");
        }
    }

    #[test]
    fn a_full_series_is_sent_without_waiting_for_the_period() {
        let (rec, storage) = re_sdk::RecordingStreamBuilder::new("columns-test")
            .memory()
            .unwrap();
        let mut columns = Columns::default();
        for k in 0..(MAX_ROWS as i64 + 5) {
            columns
                .push_blob(&rec, "raw/plant/state", "bytes", at(k), vec![k as u8; 4])
                .unwrap();
        }
        assert_eq!(columns.buffered_rows(), 5);
        rec.flush_blocking().unwrap();
        let sent = chunks(&storage, "raw/plant/state");
        assert_eq!(sent.len(), 1);
        assert_eq!(sent[0].num_rows(), MAX_ROWS);
    }
}
