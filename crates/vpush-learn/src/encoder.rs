//! The trained VAE as the environment's map encoder.

use std::sync::Arc;

use vpush_map::OccupancyHeightMap;
use vpush_plan::{MapEncoder, LATENT_LEN};

use crate::map_input::input_from_map;
use crate::Vae;

/// Fills the observation's latent with tanh(mu / 2) of the VAE's latent mean: the observation lives in
/// [-1, 1], and the means of a unit-Gaussian prior mostly lie within +-2.
#[derive(Clone, Debug)]
pub struct VaeEncoder {
    vae: Arc<Vae>,
}

impl VaeEncoder {
    /// An encoder around a trained model (its latent must be [`LATENT_LEN`] long).
    pub fn new(vae: Arc<Vae>) -> Result<Self, crate::LearnError> {
        if vae.config().latent != LATENT_LEN {
            return Err(crate::LearnError::InvalidConfig(format!(
                "the observation holds {LATENT_LEN} latent values, the VAE has {}",
                vae.config().latent
            )));
        }
        Ok(Self { vae })
    }

    /// The observation latent of a map.
    pub fn latent(&self, map: &OccupancyHeightMap) -> Result<Vec<f32>, crate::LearnError> {
        let mu = self.vae.encode_mean(&input_from_map(map))?;
        Ok(mu.iter().map(|m| (0.5 * m).tanh()).collect())
    }
}

impl MapEncoder for VaeEncoder {
    fn encode(&self, map: &OccupancyHeightMap, latent: &mut [f32]) {
        // Shapes are fixed by construction, so this cannot fail short of a bug; zeros are the neutral latent.
        match self.latent(map) {
            Ok(v) if v.len() == latent.len() => latent.copy_from_slice(&v),
            _ => latent.fill(0.0),
        }
    }
}
