//! TQC end to end on a task small enough to learn in seconds, and exact save / load / resume.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use vpush_learn::{ReplayBuffer, Tqc, TqcConfig};

fn small_config() -> TqcConfig {
    TqcConfig {
        hidden: vec![64, 64],
        batch: 64,
        learning_rate: 3e-3,
        buffer: 5_000,
        ..TqcConfig::default()
    }
}

/// One-step episodes: the observation is a target on a line, the reward is minus the distance of the action
/// to it.
fn reaching_transitions(agent: &Tqc, buffer: &mut ReplayBuffer, rng: &mut ChaCha8Rng, n: usize) {
    for _ in 0..n {
        let target: f32 = rng.random_range(-0.8..0.8);
        let action = agent.actor().act_stochastic(&[target], rng).expect("act")[0];
        buffer
            .push(
                &[target],
                &[action],
                -(action - target).abs(),
                &[target],
                true,
            )
            .expect("push");
    }
}

#[test]
fn tqc_learns_to_reach_a_target_on_a_line() {
    let mut agent = Tqc::new(small_config(), 1, 1, 7).expect("agent");
    let mut buffer = ReplayBuffer::new(5_000, 1, 1).expect("buffer");
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let error = |agent: &Tqc| {
        let targets: Vec<f32> = (0..9).map(|k| -0.8 + 0.2 * k as f32).collect();
        let actions = agent.actor().act_deterministic(&targets).expect("act");
        targets
            .iter()
            .zip(&actions)
            .map(|(t, a)| (t - a).abs())
            .sum::<f32>()
            / targets.len() as f32
    };
    let before = error(&agent);
    reaching_transitions(&agent, &mut buffer, &mut rng, 256);
    for _ in 0..400 {
        reaching_transitions(&agent, &mut buffer, &mut rng, 2);
        let batch = buffer.sample(64, &mut rng).expect("batch");
        agent.update(&batch).expect("update");
    }
    let after = error(&agent);
    assert!(
        after < 0.12 && after < before,
        "mean distance to the target {before:.3} before, {after:.3} after training"
    );
}

#[test]
fn a_saved_agent_continues_with_identical_actions_and_losses() {
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    let mut agent = Tqc::new(small_config(), 3, 2, 5).expect("agent");
    let mut buffer = ReplayBuffer::new(1_000, 3, 2).expect("buffer");
    for _ in 0..300 {
        let o: Vec<f32> = (0..3).map(|_| rng.random_range(-1.0..1.0)).collect();
        let a: Vec<f32> = (0..2).map(|_| rng.random_range(-1.0..1.0)).collect();
        buffer
            .push(&o, &a, o[0] * a[0], &o, rng.random_bool(0.2))
            .expect("push");
    }
    let batches: Vec<_> = (0..6)
        .map(|_| buffer.sample(64, &mut rng).expect("batch"))
        .collect();
    for batch in &batches[..3] {
        agent.update(batch).expect("update");
    }
    let dir = std::env::temp_dir().join(format!("vpush-tqc-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("dir");
    let path = dir.join("agent.safetensors");
    agent.save(&path).expect("save");
    let mut resumed = Tqc::new(small_config(), 3, 2, 999).expect("agent");
    resumed.load(&path).expect("load");
    for batch in &batches[3..] {
        let (a, b) = (
            agent.update(batch).expect("update"),
            resumed.update(batch).expect("update"),
        );
        assert_eq!(a, b, "losses and coefficients after resuming");
    }
    let obs = [0.1, -0.4, 0.7];
    assert_eq!(
        agent.actor().act_deterministic(&obs).expect("act"),
        resumed.actor().act_deterministic(&obs).expect("act")
    );
    assert_eq!(agent.updates(), resumed.updates());
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_truncated_checkpoint_is_a_clear_error() {
    let agent = Tqc::new(small_config(), 3, 2, 5).expect("agent");
    let dir = std::env::temp_dir().join(format!("vpush-tqc-bad-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("dir");
    let path = dir.join("agent.safetensors");
    agent.save(&path).expect("save");
    let bytes = std::fs::read(&path).expect("read");
    std::fs::write(&path, &bytes[..bytes.len() / 2]).expect("write");
    let mut other = Tqc::new(small_config(), 3, 2, 5).expect("agent");
    let error = other.load(&path).expect_err("half a file");
    assert!(error.to_string().contains("agent.safetensors"), "{error}");
    let mut wider = Tqc::new(TqcConfig::default(), 3, 2, 5).expect("agent");
    agent.save(&path).expect("save");
    let error = wider.load(&path).expect_err("another architecture");
    assert!(error.to_string().contains("shape"), "{error}");
    let _ = std::fs::remove_dir_all(&dir);
}
