//! Push maps: the map around a push start, rotated so that every push points the same way (+x of the crop,
//! to the right), as the push scorer's input. One function serves training data and inference, so the two can
//! never differ (the reference code preprocessed them differently).

use serde::{Deserialize, Serialize};
use vpush_core::setting::{check, check_positive};
use vpush_map::OccupancyHeightMap;

use crate::{PushError, PushProposal};

/// Channels of a push map: height above the board (normalised), occupancy probability.
pub const PUSH_MAP_CHANNELS: usize = 2;

/// The crop's size and scale.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PushMapConfig {
    /// Pixels per side (square).
    pub size: usize,
    /// Side of a pixel, metres.
    pub pixel_m: f32,
    /// Heights are divided by this (the clear height of the shelf) into [0, 1].
    pub height_scale_m: f32,
}

impl Default for PushMapConfig {
    fn default() -> Self {
        // 32 pixels of 1 cm: 32 cm around the start, the push (up to 10 cm) and the objects it may disturb. A
        // quarter of the pixels of 64 x 5 mm, so building the crops and scoring them fits the 20 ms decision.
        Self {
            size: 32,
            pixel_m: 0.01,
            height_scale_m: 0.38,
        }
    }
}

impl PushMapConfig {
    /// Checks every value.
    pub fn validate(&self) -> Result<(), PushError> {
        check("push.push_map.size", self.size, 1, 1024)?;
        check_positive("push.push_map.pixel_m", self.pixel_m, 0.5)?;
        check_positive("push.push_map.height_scale_m", self.height_scale_m, 10.0)?;
        Ok(())
    }
}

/// One push map: `PUSH_MAP_CHANNELS x size x size`, channel-major, rows from the crop's -y to +y.
#[derive(Clone, Debug, PartialEq)]
pub struct PushMap {
    /// Pixels per side.
    pub size: usize,
    /// The values.
    pub values: Vec<f32>,
}

fn value_of_byte(b: u8) -> f32 {
    f32::from(b) / 255.0
}

impl PushMap {
    /// The value of a channel at (row, col).
    pub fn at(&self, channel: usize, row: usize, col: usize) -> f32 {
        self.values[(channel * self.size + row) * self.size + col]
    }

    /// The values as stored in a push dataset: each in [0, 1] rounded to one of 256 steps.
    pub fn to_bytes(&self) -> Vec<u8> {
        self.values
            .iter()
            .map(|v| (v.clamp(0.0, 1.0) * 255.0).round() as u8)
            .collect()
    }

    /// A push map read back from [`Self::to_bytes`]; `bytes` must hold `PUSH_MAP_CHANNELS x size x size` values.
    pub fn from_bytes(size: usize, bytes: &[u8]) -> Result<Self, PushError> {
        if bytes.len() != PUSH_MAP_CHANNELS * size * size {
            return Err(PushError::PushMap(format!(
                "{} bytes is not a {PUSH_MAP_CHANNELS} x {size} x {size} push map",
                bytes.len()
            )));
        }
        Ok(Self {
            size,
            values: bytes.iter().map(|&b| value_of_byte(b)).collect(),
        })
    }

    /// The map as a scorer sees it: quantised exactly as the training data was stored, so inference and
    /// training inputs cannot differ (the reference code's did).
    pub fn quantised(&self) -> Self {
        Self {
            size: self.size,
            values: self.to_bytes().into_iter().map(value_of_byte).collect(),
        }
    }
}

/// The push map of a proposal. Pixel (r, c) samples the map at the start plus (c - centre) pixels along the
/// push direction and (r - centre) pixels to its left, nearest cell; outside the map it reads as unknown
/// (height 0, probability 0.5), unknown cells as height 0 and probability 0.5.
pub fn push_map(
    map: &OccupancyHeightMap,
    proposal: &PushProposal,
    config: &PushMapConfig,
) -> Result<PushMap, PushError> {
    let positive = |v: f32| v > 0.0 && v.is_finite();
    let valid = config.size > 0
        && positive(config.pixel_m)
        && positive(config.height_scale_m)
        && proposal.direction_rad.is_finite()
        && proposal.start_m.iter().all(|v| v.is_finite());
    if !valid {
        return Err(PushError::PushMap(format!(
            "push map needs a positive size and scales and a finite proposal: {config:?}, {proposal:?}"
        )));
    }
    let n = config.size;
    let mut values = vec![0.0f32; PUSH_MAP_CHANNELS * n * n];
    let (forward, left) = {
        let [dx, dy] = proposal.direction();
        ([dx, dy], [-dy, dx])
    };
    let centre = (n as f32 - 1.0) / 2.0;
    let grid = map.grid();
    for r in 0..n {
        for c in 0..n {
            let (u, v) = (
                (c as f32 - centre) * config.pixel_m,
                (r as f32 - centre) * config.pixel_m,
            );
            let x = proposal.start_m[0] + u * forward[0] + v * left[0];
            let y = proposal.start_m[1] + u * forward[1] + v * left[1];
            let (height, probability) = match grid.cell_of(x, y) {
                Some((row, col)) => {
                    let i = grid.index(row, col);
                    if map.observation_counts()[i] == 0 {
                        (0.0, 0.5)
                    } else {
                        let h = map.height_m()[i];
                        let h = if h.is_finite() { h } else { 0.0 };
                        (
                            (h / config.height_scale_m).clamp(0.0, 1.0),
                            map.probability_at(i),
                        )
                    }
                }
                None => (0.0, 0.5),
            };
            values[r * n + c] = height;
            values[(n + r) * n + c] = probability;
        }
    }
    Ok(PushMap { size: n, values })
}
