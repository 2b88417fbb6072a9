use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use vpush_learn::*;
fn main() {
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let mut buffer = ReplayBuffer::new(1000, 43, 5).unwrap();
    for _ in 0..1000 {
        let o: Vec<f32> = (0..43).map(|_| rng.random_range(-1.0..1.0)).collect();
        let a: Vec<f32> = (0..5).map(|_| rng.random_range(-1.0..1.0)).collect();
        buffer.push(&o, &a, 0.5, &o, false).unwrap();
    }
    let mut agent = Tqc::new(TqcConfig::default(), 43, 5, 1).unwrap();
    let batch = buffer.sample(256, &mut rng).unwrap();
    for _ in 0..8 {
        agent.update(&batch).unwrap();
    }
}
