//! The observation a learned planner sees: 43 values in [-1, 1], laid out as the paper's agent expects.

use std::ops::Range;

use vpush_map::OccupancyHeightMap;

/// Length of the observation vector (the paper's 43).
pub const OBSERVATION_LEN: usize = 43;
/// Length of the map latent inside the observation.
pub const LATENT_LEN: usize = 32;

/// Where each quantity sits in the observation vector. Everything that reads or writes an observation by index
/// goes through these, so the layout has one definition.
pub struct Observation;

impl Observation {
    /// The map latent of the [`MapEncoder`].
    pub const LATENT: Range<usize> = 0..LATENT_LEN;
    /// The last normalised action (5 values).
    pub const LAST_ACTION: Range<usize> = LATENT_LEN..LATENT_LEN + 5;
    /// The last step's information gain, mapped from [0, 1].
    pub const IG: usize = LATENT_LEN + 5;
    /// The last step's motion cost, relative to the action space's diagonal.
    pub const MOTION_COST: usize = LATENT_LEN + 6;
    /// 1 if the last step was refused as a collision, -1 otherwise.
    pub const COLLISION: usize = LATENT_LEN + 7;
    /// The centre of the largest unknown region, x then y, normalised to the evaluation region; then its
    /// height, normalised to the action space's z range.
    pub const TARGET: Range<usize> = LATENT_LEN + 8..OBSERVATION_LEN;
}

/// Maps the map to the observation's 32 latent values. Zeros until the VAE exists.
pub trait MapEncoder: Send + Sync {
    /// Fills `latent` (length [`LATENT_LEN`]) from the map, each value in [-1, 1].
    fn encode(&self, map: &OccupancyHeightMap, latent: &mut [f32]);
}

/// The encoder used before a VAE is trained: all zeros.
pub struct ZeroEncoder;

impl MapEncoder for ZeroEncoder {
    fn encode(&self, _map: &OccupancyHeightMap, latent: &mut [f32]) {
        latent.fill(0.0);
    }
}
