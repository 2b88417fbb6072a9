//! The on-disk format of view-gain labels (`vpush-view-gains/1`), the training data of the view-gain predictor.
//!
//! A file is the magic `VPVGAIN1`, a little-endian `u32` header length and the header as JSON
//! ([`ViewGainHeader`]: the map input's shape, the seeds, the producer's configuration and git revision), then
//! records, one per planning step. A record is a little-endian `u32` length, the step's candidates and their true
//! gains as JSON ([`ViewGainStep`]), then the map input of that step as `channels x rows x cols` bytes, and the
//! CRC-32 of all of it.

use std::io::{Read, Write};

use serde::{Deserialize, Serialize};

use crate::framing::{
    check_record_crc, check_record_seed, read_framed_header, read_record_start,
    write_checked_record, write_framed_header,
};
use crate::FormatError;

/// The file's magic bytes.
pub const VIEW_GAIN_MAGIC: &[u8; 8] = b"VPVGAIN1";

/// Everything a reader needs, and where the labels came from.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ViewGainHeader {
    /// Format name and version.
    pub format: String,
    /// Channels of the stored map input.
    pub channels: usize,
    /// Rows of the stored map input.
    pub rows: usize,
    /// Columns of the stored map input.
    pub cols: usize,
    /// Scene seeds covered, `[start, end)`.
    pub seeds: [u64; 2],
    /// What produced the labels (policy, label camera, configuration), free-form.
    pub source: serde_json::Value,
    /// The producer's git revision.
    pub git_rev: String,
    /// Probe rays across and down the image of the walk whose scores the steps carry; files written before it
    /// was recorded walked with the candidates' 24 x 18 ([`LEGACY_WALK_RAYS`]).
    #[serde(default = "legacy_walk_rays")]
    pub walk_rays: [u32; 2],
}

/// The walk's probe rays in files written before the header recorded them.
pub const LEGACY_WALK_RAYS: [u32; 2] = [24, 18];

/// The walk's probe rays in the header of files labelled without walk scores (`vpush dataset views
/// --no-walk`): none.
pub const NO_WALK_RAYS: [u32; 2] = [0, 0];

fn legacy_walk_rays() -> [u32; 2] {
    LEGACY_WALK_RAYS
}

impl ViewGainHeader {
    /// A header for map inputs of `channels x rows x cols` bytes.
    pub fn new(
        shape: [usize; 3],
        seeds: [u64; 2],
        source: serde_json::Value,
        git_rev: &str,
    ) -> Self {
        Self {
            format: "vpush-view-gains/1".into(),
            channels: shape[0],
            rows: shape[1],
            cols: shape[2],
            seeds,
            source,
            git_rev: git_rev.into(),
            walk_rays: LEGACY_WALK_RAYS,
        }
    }

    /// The same header for steps whose walk scores were probed with `walk_rays` rays.
    pub fn with_walk_rays(self, walk_rays: [u32; 2]) -> Self {
        Self { walk_rays, ..self }
    }

    fn input_bytes(&self) -> usize {
        self.channels * self.rows * self.cols
    }
}

/// One planning step: the reachable unvisited candidates and what each would have revealed.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ViewGainStep {
    /// The scene's seed.
    pub seed: u64,
    /// Views taken after 3P before this step.
    pub step: u16,
    /// Each candidate's tool-tip pose: x, y, z (metres), yaw, pitch (degrees).
    pub poses: Vec<[f32; 5]>,
    /// The unknown cells of the board interior each candidate's view reveals, measured by rendering it.
    pub gains: Vec<f32>,
    /// The ray walk's scores of each candidate on the step's map, in [`WALK_SCORE_NAMES`]' order: the view
    /// ranker's map inputs, which the stored map input (a coarse summary) cannot give back. Empty in files
    /// written before they were recorded.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub walk: Vec<[f32; WALK_SCORES]>,
}

/// Ray-walk scores recorded per candidate.
pub const WALK_SCORES: usize = 6;

/// What each recorded ray-walk score is: GMC's local gain (expected unknown cells revealed) with the default
/// hidden-surface rate, with none and with 15 per metre, GMC's utility times the number of open candidates (1
/// is the mean), RSE's score, and the coverage blocks the view's rays end in.
pub const WALK_SCORE_NAMES: [&str; WALK_SCORES] = [
    "revealed",
    "revealed-no-hidden",
    "revealed-dense-hidden",
    "gmc-utility",
    "rse",
    "covered-blocks",
];

/// A step with its map input.
#[derive(Clone, Debug, PartialEq)]
pub struct ViewGainSample {
    /// The candidates and their gains.
    pub step: ViewGainStep,
    /// The map input, `channels x rows x cols` bytes.
    pub input: Vec<u8>,
}

fn data_error(message: String) -> FormatError {
    FormatError::Invalid(format!("view-gain dataset: {message}"))
}

/// Writes a view-gain file.
pub struct ViewGainWriter<W: Write> {
    out: W,
    header: ViewGainHeader,
    records: usize,
}

impl<W: Write> ViewGainWriter<W> {
    /// Starts a file with its header.
    pub fn new(mut out: W, header: ViewGainHeader) -> Result<Self, FormatError> {
        write_framed_header(&mut out, VIEW_GAIN_MAGIC, &header)?;
        Ok(Self {
            out,
            header,
            records: 0,
        })
    }

    /// Appends a step; its input must have the header's shape, and every candidate a finite gain.
    pub fn write(&mut self, sample: &ViewGainSample) -> Result<(), FormatError> {
        if sample.input.len() != self.header.input_bytes() {
            return Err(data_error(format!(
                "a map input of {} bytes, the header's {}",
                sample.input.len(),
                self.header.input_bytes()
            )));
        }
        check_step(&sample.step)?;
        let json = serde_json::to_vec(&sample.step).map_err(|e| data_error(e.to_string()))?;
        let len = u32::try_from(json.len()).map_err(|_| data_error("record too large".into()))?;
        let mut record = Vec::with_capacity(4 + json.len() + sample.input.len());
        record.extend_from_slice(&len.to_le_bytes());
        record.extend_from_slice(&json);
        record.extend_from_slice(&sample.input);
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

/// One gain per pose, every value finite.
fn check_step(step: &ViewGainStep) -> Result<(), FormatError> {
    if step.poses.len() != step.gains.len() {
        return Err(data_error(format!(
            "{} poses and {} gains",
            step.poses.len(),
            step.gains.len()
        )));
    }
    if !step.walk.is_empty() && step.walk.len() != step.poses.len() {
        return Err(data_error(format!(
            "{} poses and {} walk scores",
            step.poses.len(),
            step.walk.len()
        )));
    }
    let finite = step
        .poses
        .iter()
        .flatten()
        .chain(&step.gains)
        .chain(step.walk.iter().flatten())
        .all(|v| v.is_finite());
    if !finite {
        return Err(data_error(format!(
            "scene {} step {}: a pose or gain is not finite",
            step.seed, step.step
        )));
    }
    Ok(())
}

/// Reads a view-gain file step by step.
pub struct ViewGainReader<R: Read> {
    input: R,
    header: ViewGainHeader,
}

impl<R: Read> ViewGainReader<R> {
    /// Opens a file: checks the magic and the header.
    pub fn new(mut input: R) -> Result<Self, FormatError> {
        let header: ViewGainHeader =
            read_framed_header(&mut input, VIEW_GAIN_MAGIC, "view-gain dataset")?;
        if header.input_bytes() == 0 || header.input_bytes() > 1 << 24 {
            return Err(data_error(format!(
                "header has a map input of {} x {} x {}",
                header.channels, header.rows, header.cols
            )));
        }
        Ok(Self { input, header })
    }

    /// The header.
    pub fn header(&self) -> &ViewGainHeader {
        &self.header
    }

    /// The next step, `None` at a clean end of file; a truncated or malformed record is an error.
    pub fn next_sample(&mut self) -> Result<Option<ViewGainSample>, FormatError> {
        let mut len = [0u8; 4];
        if !read_record_start(&mut self.input, &mut len)? {
            return Ok(None);
        }
        let len = u32::from_le_bytes(len) as usize;
        if len > 1 << 22 {
            return Err(data_error(format!(
                "a record of {len} bytes is not plausible"
            )));
        }
        let input_bytes = self.header.input_bytes();
        let mut record = vec![0u8; 4 + len + input_bytes];
        record[..4].copy_from_slice(&(len as u32).to_le_bytes());
        self.input
            .read_exact(&mut record[4..])
            .map_err(|_| data_error("truncated record".into()))?;
        check_record_crc(&mut self.input, &record, "view-gain dataset")?;
        let (json, input) = record[4..].split_at(len);
        let step: ViewGainStep =
            serde_json::from_slice(json).map_err(|e| data_error(format!("record: {e}")))?;
        check_record_seed(step.seed, self.header.seeds, "view-gain dataset")?;
        check_step(&step)?;
        Ok(Some(ViewGainSample {
            step,
            input: input.to_vec(),
        }))
    }

    /// Every remaining step.
    pub fn read_all(mut self) -> Result<Vec<ViewGainSample>, FormatError> {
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

    fn sample(seed: u64, step: u16) -> ViewGainSample {
        ViewGainSample {
            step: ViewGainStep {
                seed,
                step,
                poses: vec![[0.1, 0.5, 1.2, 10.0, 30.0], [0.2, 0.4, 1.1, -5.0, 45.0]],
                gains: vec![1234.0, 0.0],
                walk: if step == 0 {
                    Vec::new()
                } else {
                    vec![[1.0, 2.0, 3.0, 4.0, 5.0, 6.0], [0.5; WALK_SCORES]]
                },
            },
            input: (0..2 * 3 * 4).map(|i| (i * 7 % 256) as u8).collect(),
        }
    }

    fn file(samples: &[ViewGainSample]) -> Vec<u8> {
        let header = ViewGainHeader::new([2, 3, 4], [3, 5], serde_json::json!({}), "abc");
        let mut out = Vec::new();
        let mut writer = ViewGainWriter::new(&mut out, header).expect("writer");
        for s in samples {
            writer.write(s).expect("write");
        }
        assert_eq!(writer.finish().expect("flush"), samples.len());
        out
    }

    #[test]
    fn steps_round_trip_and_a_damaged_or_spliced_file_is_an_error() {
        let samples = vec![sample(3, 0), sample(4, 2)];
        let bytes = file(&samples);
        let reader = ViewGainReader::new(bytes.as_slice()).expect("reader");
        assert_eq!(reader.header().seeds, [3, 5]);
        assert_eq!(reader.read_all().expect("read"), samples);
        let cut = &bytes[..bytes.len() - 3];
        assert!(ViewGainReader::new(cut)
            .expect("header")
            .read_all()
            .is_err());
        let mut flipped = bytes.clone();
        let last = flipped.len() - 10;
        flipped[last] ^= 1;
        assert!(ViewGainReader::new(flipped.as_slice())
            .expect("header")
            .read_all()
            .is_err());
        // A seed outside the header's range.
        let spliced = file(&[sample(9, 0)]);
        assert!(ViewGainReader::new(spliced.as_slice())
            .expect("header")
            .read_all()
            .is_err());
    }

    #[test]
    fn inputs_of_the_wrong_shape_and_non_finite_gains_are_refused_when_writing() {
        let header = ViewGainHeader::new([2, 3, 4], [0, 10], serde_json::json!({}), "abc");
        let mut writer = ViewGainWriter::new(Vec::new(), header).expect("writer");
        let mut short = sample(1, 0);
        short.input.pop();
        assert!(writer.write(&short).is_err());
        let mut infinite = sample(1, 0);
        infinite.step.gains[1] = f32::NEG_INFINITY;
        assert!(writer.write(&infinite).is_err());
        let mut unpaired = sample(1, 0);
        unpaired.step.gains.pop();
        assert!(writer.write(&unpaired).is_err());
        assert_eq!(writer.finish().expect("flush"), 0);
    }
}
