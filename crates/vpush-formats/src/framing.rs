//! The framing every vpush dataset file shares: 8 magic bytes, a little-endian `u32` header length, the header
//! as JSON, then records each followed by its CRC-32.

use std::io::{Read, Write};

use serde::de::DeserializeOwned;
use serde::Serialize;

use crate::FormatError;

/// Writes the framing every vpush dataset file starts with: 8 magic bytes, a little-endian `u32` length and the
/// header as JSON.
pub fn write_framed_header<W: Write, H: Serialize>(
    out: &mut W,
    magic: &[u8; 8],
    header: &H,
) -> Result<(), FormatError> {
    let json = serde_json::to_vec(header).map_err(|e| FormatError::Header(e.to_string()))?;
    let len =
        u32::try_from(json.len()).map_err(|_| FormatError::Header("header too large".into()))?;
    out.write_all(magic).map_err(io)?;
    out.write_all(&len.to_le_bytes()).map_err(io)?;
    out.write_all(&json).map_err(io)
}

/// Reads what [`write_framed_header`] wrote; `what` names the format in errors.
pub fn read_framed_header<R: Read, H: DeserializeOwned>(
    input: &mut R,
    magic: &[u8; 8],
    what: &str,
) -> Result<H, FormatError> {
    let mut found = [0u8; 8];
    input.read_exact(&mut found).map_err(io)?;
    if &found != magic {
        return Err(FormatError::BadMagic {
            what: what.to_string(),
        });
    }
    let mut len = [0u8; 4];
    input.read_exact(&mut len).map_err(io)?;
    let len = u32::from_le_bytes(len) as usize;
    if len > 16 << 20 {
        return Err(FormatError::Header(format!(
            "{what} header of {len} bytes is not plausible"
        )));
    }
    let mut json = vec![0u8; len];
    input.read_exact(&mut json).map_err(io)?;
    serde_json::from_slice(&json).map_err(|e| FormatError::Header(format!("{what} header: {e}")))
}

/// Fills `head` with the start of the next record: `false` at a clean end of file, an error when the file
/// ends inside it.
pub fn read_record_start<R: Read>(input: &mut R, head: &mut [u8]) -> Result<bool, FormatError> {
    let mut got = 0;
    while got < head.len() {
        let k = input.read(&mut head[got..]).map_err(io)?;
        if k == 0 {
            return if got == 0 {
                Ok(false)
            } else {
                Err(FormatError::Truncated {
                    what: "dataset".into(),
                })
            };
        }
        got += k;
    }
    Ok(true)
}

/// Writes one record's bytes followed by their CRC-32.
pub fn write_checked_record<W: Write>(out: &mut W, record: &[u8]) -> Result<(), FormatError> {
    out.write_all(record).map_err(io)?;
    out.write_all(&vpush_core::checksum::crc32(record).to_le_bytes())
        .map_err(io)
}

/// Reads the CRC-32 that follows a record and compares it with the record's bytes.
pub fn check_record_crc<R: Read>(
    input: &mut R,
    record: &[u8],
    what: &str,
) -> Result<(), FormatError> {
    let mut stored = [0u8; 4];
    input
        .read_exact(&mut stored)
        .map_err(|_| FormatError::Truncated {
            what: what.to_string(),
        })?;
    if u32::from_le_bytes(stored) != vpush_core::checksum::crc32(record) {
        return Err(FormatError::Checksum {
            what: what.to_string(),
        });
    }
    Ok(())
}

/// A record's seed must lie in the header's `[start, end)` (an end of `u64::MAX` includes it: the last seed
/// has no successor to name).
pub fn check_record_seed(seed: u64, seeds: [u64; 2], what: &str) -> Result<(), FormatError> {
    if seed < seeds[0] || (seed >= seeds[1] && seeds[1] != u64::MAX) {
        return Err(FormatError::SeedOutsideHeader {
            what: what.to_string(),
            seed,
            range: seeds,
        });
    }
    Ok(())
}

pub(crate) fn io(e: std::io::Error) -> FormatError {
    FormatError::Io(e)
}
