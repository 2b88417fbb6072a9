//! The on-disk format of measured pushes (`vpush-pushes/1`), the training data of the push scorer.
//!
//! A file is the magic `VPPUSHS1`, a little-endian `u32` header length and the header as JSON
//! ([`PushDatasetHeader`]: the push-map geometry, the seeds, the producer's configuration and git revision), then
//! records. A record is a little-endian `u32` length, the [`PushMeasurement`] as JSON (human-readable, and the
//! label rule is applied to it when the data is read, so it can change without simulating again), then the push
//! map as `PUSH_MAP_CHANNELS x size x size` bytes ([`PushMap::to_bytes`]).

use std::io::{Read, Write};

use serde::{Deserialize, Serialize};
use vpush_push::{PushMap, PushMapConfig, PushMeasurement, PushSample, PUSH_MAP_CHANNELS};

use crate::framing::{
    check_record_crc, check_record_seed, read_framed_header, read_record_start,
    write_checked_record, write_framed_header,
};
use crate::FormatError;

/// The file's magic bytes.
pub const PUSH_DATASET_MAGIC: &[u8; 8] = b"VPPUSHS2";

/// Everything a reader needs, and where the data came from.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PushDatasetHeader {
    /// Format name and version.
    pub format: String,
    /// Geometry of the stored push maps.
    pub push_map: PushMapConfig,
    /// Channels per push map.
    pub channels: usize,
    /// Scene seeds covered, `[start, end)`.
    pub seeds: [u64; 2],
    /// What produced the data (planner, views, configuration), free-form.
    pub source: serde_json::Value,
    /// The producer's git revision.
    pub git_rev: String,
}

impl PushDatasetHeader {
    /// A header for push maps of `push_map`'s geometry.
    pub fn new(
        push_map: PushMapConfig,
        seeds: [u64; 2],
        source: serde_json::Value,
        git_rev: &str,
    ) -> Self {
        Self {
            format: "vpush-pushes/2".into(),
            push_map,
            channels: PUSH_MAP_CHANNELS,
            seeds,
            source,
            git_rev: git_rev.into(),
        }
    }

    fn map_bytes(&self) -> usize {
        self.channels * self.push_map.size * self.push_map.size
    }
}

fn data_error(message: String) -> FormatError {
    FormatError::Invalid(format!("push dataset: {message}"))
}

/// Writes a push dataset file.
pub struct PushDatasetWriter<W: Write> {
    out: W,
    header: PushDatasetHeader,
    records: usize,
}

impl<W: Write> PushDatasetWriter<W> {
    /// Starts a file with its header.
    pub fn new(mut out: W, header: PushDatasetHeader) -> Result<Self, FormatError> {
        write_framed_header(&mut out, PUSH_DATASET_MAGIC, &header)?;
        Ok(Self {
            out,
            header,
            records: 0,
        })
    }

    /// Appends a sample; its push map must have the header's size.
    pub fn write(&mut self, sample: &PushSample) -> Result<(), FormatError> {
        let bytes = sample.push_map.to_bytes();
        if bytes.len() != self.header.map_bytes() {
            return Err(data_error(format!(
                "a push map of {} values, the header's {}",
                bytes.len(),
                self.header.map_bytes()
            )));
        }
        let json =
            serde_json::to_vec(&sample.measurement).map_err(|e| data_error(e.to_string()))?;
        let len = u32::try_from(json.len()).map_err(|_| data_error("record too large".into()))?;
        let mut record = Vec::with_capacity(4 + json.len() + bytes.len());
        record.extend_from_slice(&len.to_le_bytes());
        record.extend_from_slice(&json);
        record.extend_from_slice(&bytes);
        write_checked_record(&mut self.out, &record)?;
        self.records += 1;
        Ok(())
    }

    /// Flushes and returns the number of records written.
    pub fn finish(mut self) -> Result<usize, FormatError> {
        self.out.flush().map_err(|e| data_error(e.to_string()))?;
        Ok(self.records)
    }
}

/// Reads a push dataset file sample by sample.
pub struct PushDatasetReader<R: Read> {
    input: R,
    header: PushDatasetHeader,
}

impl<R: Read> PushDatasetReader<R> {
    /// Opens a file: checks the magic and the header.
    pub fn new(mut input: R) -> Result<Self, FormatError> {
        let header: PushDatasetHeader =
            read_framed_header(&mut input, PUSH_DATASET_MAGIC, "push dataset")?;
        if header.channels != PUSH_MAP_CHANNELS
            || header.push_map.size == 0
            || header.push_map.size > 1024
        {
            return Err(data_error(format!(
                "header has {} channels of {} pixels; this build reads {PUSH_MAP_CHANNELS} channels",
                header.channels, header.push_map.size
            )));
        }
        Ok(Self { input, header })
    }

    /// The header.
    pub fn header(&self) -> &PushDatasetHeader {
        &self.header
    }

    /// The next sample, `None` at a clean end of file; a truncated or malformed record is an error.
    pub fn next_sample(&mut self) -> Result<Option<PushSample>, FormatError> {
        let mut len = [0u8; 4];
        if !read_record_start(&mut self.input, &mut len)? {
            return Ok(None);
        }
        let len = u32::from_le_bytes(len) as usize;
        if len > 1 << 20 {
            return Err(data_error(format!(
                "a record of {len} bytes is not plausible"
            )));
        }
        let truncated = |_| data_error("truncated record".into());
        let map_bytes = self.header.map_bytes();
        let mut record = vec![0u8; 4 + len + map_bytes];
        record[..4].copy_from_slice(&(len as u32).to_le_bytes());
        self.input.read_exact(&mut record[4..]).map_err(truncated)?;
        check_record_crc(&mut self.input, &record, "push dataset")?;
        let (json, bytes) = record[4..].split_at(len);
        let measurement: PushMeasurement =
            serde_json::from_slice(json).map_err(|e| data_error(format!("record: {e}")))?;
        check_record_seed(measurement.seed, self.header.seeds, "push dataset")?;
        Ok(Some(PushSample {
            measurement,
            push_map: PushMap::from_bytes(self.header.push_map.size, bytes)?,
        }))
    }

    /// Every remaining sample.
    pub fn read_all(mut self) -> Result<Vec<PushSample>, FormatError> {
        let mut out = Vec::new();
        while let Some(sample) = self.next_sample()? {
            out.push(sample);
        }
        Ok(out)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use vpush_push::PushProposal;

    fn sample(seed: u64, index: usize, size: usize) -> PushSample {
        PushSample {
            measurement: PushMeasurement {
                seed,
                index,
                proposal: PushProposal {
                    start_m: [0.1, 0.8],
                    start_cell: [10, 20],
                    direction_rad: 0.5,
                    length_m: 0.05,
                    object_label: 4,
                },
                entropy_before: 0.25,
                entropy_after: 0.2,
                total_displacement_m: 0.05,
                max_displacement_m: 0.05,
                moved: 1,
                dropped: 0,
                blocked: false,
                stalled: false,
                deepest_overlap_m: 0.0,
                below_board_m: 0.0,
            },
            push_map: PushMap::from_bytes(
                size,
                &(0..PUSH_MAP_CHANNELS * size * size)
                    .map(|i| (i * 7 % 256) as u8)
                    .collect::<Vec<_>>(),
            )
            .expect("push map"),
        }
    }

    fn file(samples: &[PushSample]) -> Vec<u8> {
        let config = PushMapConfig {
            size: 8,
            ..PushMapConfig::default()
        };
        let header = PushDatasetHeader::new(config, [3, 5], serde_json::json!({}), "abc");
        let mut out = Vec::new();
        let mut writer = PushDatasetWriter::new(&mut out, header).expect("writer");
        for s in samples {
            writer.write(s).expect("write");
        }
        assert_eq!(writer.finish().expect("flush"), samples.len());
        out
    }

    #[test]
    fn samples_round_trip_and_a_damaged_file_is_an_error() {
        let samples = vec![sample(3, 0, 8), sample(4, 7, 8)];
        let bytes = file(&samples);
        let reader = PushDatasetReader::new(bytes.as_slice()).expect("reader");
        assert_eq!(reader.header().seeds, [3, 5]);
        assert_eq!(reader.read_all().expect("read"), samples);
        // Cut inside the last record: an error, not a short read.
        let cut = &bytes[..bytes.len() - 5];
        let reader = PushDatasetReader::new(cut).expect("header is intact");
        assert!(reader.read_all().is_err());
        let mut bad = bytes.clone();
        bad[0] = b'X';
        assert!(PushDatasetReader::new(bad.as_slice()).is_err());
        // A push map of another size than the header's is refused when writing.
        let config = PushMapConfig {
            size: 8,
            ..PushMapConfig::default()
        };
        let header = PushDatasetHeader::new(config, [0, 1], serde_json::json!({}), "abc");
        let mut writer = PushDatasetWriter::new(Vec::new(), header).expect("writer");
        assert!(writer.write(&sample(0, 0, 4)).is_err());
    }
}
