//! Seeded standard-normal draws (Box-Muller), so exploration noise is reproducible bit for bit.

use rand::Rng;
use rand_chacha::ChaCha8Rng;

/// `n` draws from N(0, 1).
pub fn standard_normal(rng: &mut ChaCha8Rng, n: usize) -> Vec<f32> {
    let mut out = Vec::with_capacity(n + 1);
    while out.len() < n {
        // u1 in (0, 1]: ln(u1) stays finite.
        let u1 = 1.0 - rng.random::<f64>();
        let u2 = rng.random::<f64>();
        let r = (-2.0 * u1.ln()).sqrt();
        let theta = std::f64::consts::TAU * u2;
        out.push((r * theta.cos()) as f32);
        out.push((r * theta.sin()) as f32);
    }
    out.truncate(n);
    out
}

/// The state of a generator as (seed, stream, word position), enough to continue it exactly.
pub fn rng_state(rng: &ChaCha8Rng) -> ([u8; 32], u64, u128) {
    (rng.get_seed(), rng.get_stream(), rng.get_word_pos())
}

/// The generator of a saved state.
pub fn rng_from_state(seed: [u8; 32], stream: u64, word_pos: u128) -> ChaCha8Rng {
    use rand::SeedableRng;
    let mut rng = ChaCha8Rng::from_seed(seed);
    rng.set_stream(stream);
    rng.set_word_pos(word_pos);
    rng
}

/// A generator's state as tensors for a checkpoint, under `prefix`.
pub fn rng_tensors(
    rng: &ChaCha8Rng,
    prefix: &str,
) -> Result<Vec<(String, candle_core::Tensor)>, candle_core::Error> {
    let dev = &candle_core::Device::Cpu;
    let (seed, stream, pos) = rng_state(rng);
    Ok(vec![
        (
            format!("{prefix}seed"),
            candle_core::Tensor::new(&seed, dev)?,
        ),
        (
            format!("{prefix}pos"),
            candle_core::Tensor::new(
                &[
                    stream as i64,
                    (pos >> 64) as u64 as i64,
                    (pos & u128::from(u64::MAX)) as u64 as i64,
                ],
                dev,
            )?,
        ),
    ])
}

/// The generator saved by [`rng_tensors`].
pub fn rng_from_tensors(
    tensors: &std::collections::HashMap<String, candle_core::Tensor>,
    prefix: &str,
    path: &std::path::Path,
) -> Result<ChaCha8Rng, crate::LearnError> {
    let bad =
        || crate::LearnError::checkpoint(path, format!("malformed generator state '{prefix}'"));
    let seed: Vec<u8> = tensors
        .get(&format!("{prefix}seed"))
        .ok_or_else(bad)?
        .to_vec1()?;
    let pos: Vec<i64> = tensors
        .get(&format!("{prefix}pos"))
        .ok_or_else(bad)?
        .to_vec1()?;
    let (Ok(seed), [stream, hi, lo]) = (<[u8; 32]>::try_from(seed), pos.as_slice()) else {
        return Err(bad());
    };
    let word_pos = (u128::from(*hi as u64) << 64) | u128::from(*lo as u64);
    Ok(rng_from_state(seed, *stream as u64, word_pos))
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn draws_have_unit_variance_and_a_saved_generator_continues_exactly() {
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let x = standard_normal(&mut rng, 20_000);
        let mean = x.iter().sum::<f32>() / x.len() as f32;
        let var = x.iter().map(|v| (v - mean).powi(2)).sum::<f32>() / x.len() as f32;
        assert!(
            mean.abs() < 0.03 && (var - 1.0).abs() < 0.05,
            "{mean} {var}"
        );
        let (seed, stream, pos) = rng_state(&rng);
        let mut copy = rng_from_state(seed, stream, pos);
        assert_eq!(standard_normal(&mut rng, 7), standard_normal(&mut copy, 7));
    }
}
