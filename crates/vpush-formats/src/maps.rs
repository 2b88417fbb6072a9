//! A compact on-disk format for map snapshots, the training data of learned map encoders.
//!
//! A file is the magic `VPMAPDS1`, a little-endian `u32` header length, the header as JSON ([`DatasetHeader`]:
//! the grid of the stored crop, the layers, the seeds, the producer's configuration and git revision), then
//! records. A record is the episode seed (`u64`), the step (`u16`) and two layers over the crop, row-major:
//! occupancy as `u8` (0 = never observed, else 1 + round(254 p)) and height above the board as `u16`
//! millimetres (`u16::MAX` = never observed), then the CRC-32 of the record's bytes (`u32`). One 390 x 195
//! board interior takes 228 kB. A reader checks every record's checksum and that its seed lies in the
//! header's range, so a damaged or spliced file is refused, not read.

use std::io::{Read, Write};

use serde::{Deserialize, Serialize};

use vpush_map::{CellRect, OccupancyHeightMap};

use crate::framing::io;
use crate::framing::{
    check_record_crc, check_record_seed, read_framed_header, read_record_start,
    write_checked_record, write_framed_header,
};
use crate::FormatError;

/// The file's magic bytes.
pub const DATASET_MAGIC: &[u8; 8] = b"VPMAPDS2";

/// Everything a reader needs to interpret the records, and where they came from.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct DatasetHeader {
    /// Format name and version.
    pub format: String,
    /// Rows of the stored crop (along world y).
    pub rows: usize,
    /// Columns of the stored crop (along world x).
    pub cols: usize,
    /// Cell edge, metres.
    pub cell_size_m: f32,
    /// World x of the crop's left edge, metres.
    pub x_min_m: f32,
    /// World y of the crop's front edge, metres.
    pub y_min_m: f32,
    /// The layers of each record, in order.
    pub layers: Vec<String>,
    /// Episode seeds covered, `[start, end)`.
    pub seeds: [u64; 2],
    /// What produced the maps (planner names, steps per episode, ...), free-form.
    pub source: serde_json::Value,
    /// The producer's git revision.
    pub git_rev: String,
}

impl DatasetHeader {
    /// The header for crops of a map's evaluation region.
    pub fn for_region(
        map: &OccupancyHeightMap,
        seeds: [u64; 2],
        source: serde_json::Value,
        git_rev: &str,
    ) -> Self {
        let r = map.evaluation_region();
        let g = map.grid();
        Self {
            format: "vpush-maps/2".into(),
            rows: r.row_end - r.row_begin,
            cols: r.col_end - r.col_begin,
            cell_size_m: g.cell_size_m,
            x_min_m: g.x_min_m + r.col_begin as f32 * g.cell_size_m,
            y_min_m: g.y_min_m + r.row_begin as f32 * g.cell_size_m,
            layers: vec!["occupancy_u8".into(), "height_mm_u16".into()],
            seeds,
            source,
            git_rev: git_rev.into(),
        }
    }

    fn cells(&self) -> usize {
        self.rows * self.cols
    }
}

/// One stored map.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct MapSnapshot {
    /// The episode's seed.
    pub seed: u64,
    /// The step within the episode (0 = after 3P).
    pub step: u16,
    /// Occupancy per cell: 0 never observed, else 1 + round(254 p).
    pub occupancy: Vec<u8>,
    /// Height above the board per cell, millimetres; `u16::MAX` never observed.
    pub height_mm: Vec<u16>,
}

impl MapSnapshot {
    /// The evaluation region of a map.
    pub fn of_region(map: &OccupancyHeightMap, seed: u64, step: u16) -> Self {
        let r: CellRect = map.evaluation_region();
        let mut height_mm = Vec::with_capacity(r.cell_count());
        for row in r.row_begin..r.row_end {
            for col in r.col_begin..r.col_end {
                let i = map.grid().index(row, col);
                let h = map.height_m()[i];
                height_mm.push(if map.observation_counts()[i] == 0 || !h.is_finite() {
                    u16::MAX
                } else {
                    (h * 1000.0).round().clamp(0.0, 65534.0) as u16
                });
            }
        }
        Self {
            seed,
            step,
            occupancy: Self::occupancy_of_region(map),
            height_mm,
        }
    }

    /// The occupancy layer of [`Self::of_region`] alone (what a learned encoder reads of a live map): 0 for a
    /// never-observed cell, else 1 + round(254 p). Equal log-odds (free board, clamped objects) reuse the byte
    /// computed before instead of another exponential, with the same result.
    pub fn occupancy_of_region(map: &OccupancyHeightMap) -> Vec<u8> {
        let r: CellRect = map.evaluation_region();
        let mut occupancy = Vec::with_capacity(r.cell_count());
        // A direct-mapped memo of log-odds bits to bytes: a map holds few distinct log-odds (sums of the
        // hit and miss steps, clamped), so almost every cell skips the exponential, with the same result.
        const MEMO: usize = 256;
        let byte_of = |l: f32| {
            let p = vpush_map::probability_of_log_odds(l);
            1 + (254.0 * p).round().clamp(0.0, 254.0) as u8
        };
        let mut memo = [(0.0f32.to_bits(), byte_of(0.0)); MEMO];
        for row in r.row_begin..r.row_end {
            let cells = map.grid().index(row, r.col_begin)..map.grid().index(row, r.col_end);
            let (Some(counts), Some(log_odds)) = (
                map.observation_counts().get(cells.clone()),
                map.log_odds().get(cells),
            ) else {
                // The region lies inside the grid by construction; a row outside would read as unobserved.
                occupancy.resize(occupancy.len() + (r.col_end - r.col_begin), 0);
                continue;
            };
            occupancy.extend(counts.iter().zip(log_odds).map(|(&count, &l)| {
                if count == 0 {
                    return 0;
                }
                let bits = l.to_bits();
                let slot = &mut memo[((bits ^ (bits >> 13)) as usize) % MEMO];
                if slot.0 != bits {
                    *slot = (bits, byte_of(l));
                }
                slot.1
            }));
        }
        occupancy
    }

    /// The occupancy probability of a cell, or `None` where never observed.
    pub fn probability(&self, index: usize) -> Option<f32> {
        match self.occupancy.get(index).copied() {
            None | Some(0) => None,
            Some(v) => Some(f32::from(v - 1) / 254.0),
        }
    }
}

/// Writes a dataset file.
pub struct DatasetWriter<W: Write> {
    out: W,
    header: DatasetHeader,
    records: usize,
}

impl<W: Write> DatasetWriter<W> {
    /// Starts a file with its header.
    pub fn new(mut out: W, header: DatasetHeader) -> Result<Self, FormatError> {
        write_framed_header(&mut out, DATASET_MAGIC, &header)?;
        Ok(Self {
            out,
            header,
            records: 0,
        })
    }

    /// Appends a snapshot; its layers must match the header's crop.
    pub fn write(&mut self, snapshot: &MapSnapshot) -> Result<(), FormatError> {
        let n = self.header.cells();
        if snapshot.occupancy.len() != n || snapshot.height_mm.len() != n {
            return Err(FormatError::Invalid(format!(
                "snapshot has {} and {} cells, the header's crop {n}",
                snapshot.occupancy.len(),
                snapshot.height_mm.len()
            )));
        }
        let mut record = Vec::with_capacity(10 + 3 * n);
        record.extend_from_slice(&snapshot.seed.to_le_bytes());
        record.extend_from_slice(&snapshot.step.to_le_bytes());
        record.extend_from_slice(&snapshot.occupancy);
        record.extend(snapshot.height_mm.iter().flat_map(|h| h.to_le_bytes()));
        write_checked_record(&mut self.out, &record)?;
        self.records += 1;
        Ok(())
    }

    /// Flushes and returns the number of records written.
    pub fn finish(mut self) -> Result<usize, FormatError> {
        self.out.flush().map_err(io)?;
        Ok(self.records)
    }
}

/// Reads a dataset file record by record.
pub struct DatasetReader<R: Read> {
    input: R,
    header: DatasetHeader,
}

impl<R: Read> DatasetReader<R> {
    /// Opens a file: checks the magic and parses the header.
    pub fn new(mut input: R) -> Result<Self, FormatError> {
        let header: DatasetHeader = read_framed_header(&mut input, DATASET_MAGIC, "map dataset")?;
        if header.rows == 0 || header.cols == 0 || header.cells() > 1 << 26 {
            return Err(FormatError::Invalid(
                "dataset header has an empty or implausible crop".into(),
            ));
        }
        Ok(Self { input, header })
    }

    /// The header.
    pub fn header(&self) -> &DatasetHeader {
        &self.header
    }

    /// The next record, `None` at a clean end of file; a truncated record is an error.
    pub fn next_record(&mut self) -> Result<Option<MapSnapshot>, FormatError> {
        let n = self.header.cells();
        let mut record = vec![0u8; 10 + 3 * n];
        if !read_record_start(&mut self.input, &mut record[..10])? {
            return Ok(None);
        }
        let truncated = |_| FormatError::Truncated {
            what: "map dataset".into(),
        };
        self.input
            .read_exact(&mut record[10..])
            .map_err(truncated)?;
        check_record_crc(&mut self.input, &record, "map dataset")?;
        let mut seed_bytes = [0u8; 8];
        seed_bytes.copy_from_slice(&record[..8]);
        let seed = u64::from_le_bytes(seed_bytes);
        check_record_seed(seed, self.header.seeds, "map dataset")?;
        let step = u16::from_le_bytes([record[8], record[9]]);
        let occupancy = record[10..10 + n].to_vec();
        let height_mm = record[10 + n..]
            .chunks_exact(2)
            .map(|b| u16::from_le_bytes([b[0], b[1]]))
            .collect();
        Ok(Some(MapSnapshot {
            seed,
            step,
            occupancy,
            height_mm,
        }))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use vpush_map::MapConfig;

    fn sample_map() -> OccupancyHeightMap {
        let mut map = OccupancyHeightMap::new(MapConfig::default()).expect("map");
        let r = map.evaluation_region();
        for col in r.col_begin..r.col_begin + 50 {
            let i = map.grid().index(r.row_begin + 3, col);
            map.observe_cell(i, 0.123, 17);
            let j = map.grid().index(r.row_begin + 4, col);
            map.observe_cell(j, 0.0, 1);
        }
        map
    }

    #[test]
    fn the_occupancy_layer_reusing_equal_log_odds_is_the_per_cell_quantisation() {
        let mut map = sample_map();
        // Runs of equal values broken by others, so reuse and recomputation both happen.
        let r = map.evaluation_region();
        for (k, col) in (r.col_begin..r.col_begin + 40).enumerate() {
            let i = map.grid().index(r.row_begin + 5, col);
            for _ in 0..(k % 3) {
                map.observe_cell(i, 0.2, 9);
            }
            map.observe_cell(i, 0.0, 1);
        }
        let mut want = Vec::new();
        for row in r.row_begin..r.row_end {
            for col in r.col_begin..r.col_end {
                let i = map.grid().index(row, col);
                want.push(if map.observation_counts()[i] == 0 {
                    0
                } else {
                    1 + (254.0 * map.probability_at(i)).round().clamp(0.0, 254.0) as u8
                });
            }
        }
        let got = MapSnapshot::occupancy_of_region(&map);
        assert_eq!(got, want);
        assert!(got.iter().collect::<std::collections::HashSet<_>>().len() > 3);
    }

    #[test]
    fn snapshots_round_trip_through_a_file() {
        let map = sample_map();
        let header = DatasetHeader::for_region(
            &map,
            [10, 12],
            serde_json::json!({"planner": "random"}),
            "abc",
        );
        let a = MapSnapshot::of_region(&map, 10, 0);
        let b = MapSnapshot::of_region(
            &OccupancyHeightMap::new(MapConfig::default()).expect("map"),
            11,
            3,
        );
        let mut writer = DatasetWriter::new(Vec::new(), header.clone()).expect("header");
        writer.write(&a).expect("a");
        writer.write(&b).expect("b");
        let bytes = {
            let DatasetWriter { out, .. } = writer;
            out
        };
        let mut reader = DatasetReader::new(bytes.as_slice()).expect("opens");
        assert_eq!(reader.header(), &header);
        assert_eq!(reader.next_record().expect("reads"), Some(a.clone()));
        assert_eq!(reader.next_record().expect("reads"), Some(b));
        assert_eq!(reader.next_record().expect("clean end"), None);
        // A hit is p = 0.70, a miss 0.40; heights to the millimetre.
        let i = 3 * header.cols;
        assert!((a.probability(i).expect("observed") - 0.7006).abs() < 0.004);
        assert_eq!(a.height_mm[i], 123);
        assert!((a.probability(i + header.cols).expect("observed") - 0.401).abs() < 0.004);
        assert_eq!(a.probability(0), None);
        assert_eq!(a.height_mm[0], u16::MAX);
    }

    #[test]
    fn bad_magic_and_truncated_records_are_errors() {
        assert!(DatasetReader::new(&b"NOTMAPS1\0\0\0\0"[..]).is_err());
        let map = sample_map();
        let header = DatasetHeader::for_region(&map, [0, 1], serde_json::Value::Null, "abc");
        let mut writer = DatasetWriter::new(Vec::new(), header).expect("header");
        writer
            .write(&MapSnapshot::of_region(&map, 0, 0))
            .expect("write");
        let DatasetWriter { out: mut bytes, .. } = writer;
        bytes.truncate(bytes.len() - 100);
        let mut reader = DatasetReader::new(bytes.as_slice()).expect("header is intact");
        assert!(reader.next_record().is_err());
    }
}
