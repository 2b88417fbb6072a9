//! Interrupted and concurrent runs of the real binary.
//!
//! - Training killed at random moments (SIGKILL, SIGTERM, SIGINT) and resumed ends with the same weights and
//!   the same `log.csv` (timing columns aside) as the uninterrupted run, or refuses with one clear line; a
//!   mixed checkpoint generation is never accepted.
//! - Two runs into one `--out` directory: one fails at once naming the lock, the other's files are complete
//!   and consistent (one seed, one config, pictures that decode).
//!
//! Short by default; the campaign of the hardening issue is
//!
//! ```sh
//! VPUSH_TEST_BIN=target/release/vpush VPUSH_KILL_RUNS=50 VPUSH_CONCURRENT_ROUNDS=100 \
//!     cargo test --release -p vpush --test interruption -- --nocapture --test-threads 1
//! ```

mod common;

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use common::{binary, env_or, repo_root};

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("vpush-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("scratch directory");
    dir
}

/// A small but complete training run: updates start early, checkpoints and log rows fall on several grids.
const TRAIN_CONFIG: &str = "[camera]\nwidth = 160\nheight = 120\n\n[train]\nlearning_starts = 24\nsteps_per_update = 2\n\n[train.tqc]\nhidden = [32, 32]\nbatch = 16\nbuffer = 512\n";

fn train_args(dir: &Path, steps: u64) -> Vec<String> {
    let vae = repo_root().join("models/vae");
    [
        "train",
        "agent",
        "--config",
        &dir.join("train.toml").display().to_string(),
        "--vae",
        &vae.display().to_string(),
        "--steps",
        &steps.to_string(),
        "--workers",
        "2",
        "--checkpoint-every",
        "16",
        "--log-every",
        "10",
        "--out",
        &dir.join("out").display().to_string(),
    ]
    .iter()
    .map(|s| s.to_string())
    .collect()
}

fn run_to_end(bin: &Path, args: &[String]) -> (bool, String) {
    let out = Command::new(bin)
        .args(args)
        .env("RAYON_NUM_THREADS", "1")
        .output()
        .expect("vpush runs");
    (
        out.status.success(),
        String::from_utf8_lossy(&out.stderr).to_string(),
    )
}

/// `log.csv` without the timing columns (wall time and rates), which differ between any two runs.
fn log_without_timings(path: &Path) -> Vec<String> {
    std::fs::read_to_string(path)
        .unwrap_or_default()
        .lines()
        .map(|line| {
            line.split(',')
                .enumerate()
                .filter(|(i, _)| !(2..=4).contains(i))
                .map(|(_, v)| v)
                .collect::<Vec<_>>()
                .join(",")
        })
        .collect()
}

fn send_signal(pid: u32, signal: &str) {
    let _ = Command::new("kill")
        .args([signal, &pid.to_string()])
        .status();
}

#[test]
fn training_killed_at_random_moments_resumes_to_the_uninterrupted_weights() {
    let bin = binary();
    let runs = env_or("VPUSH_KILL_RUNS", 2usize);
    let steps = env_or("VPUSH_KILL_STEPS", 400u64);
    let dir = scratch("kill-reference");
    std::fs::write(dir.join("train.toml"), TRAIN_CONFIG).expect("config");
    let t0 = Instant::now();
    let (ok, stderr) = run_to_end(&bin, &train_args(&dir, steps));
    assert!(ok, "the uninterrupted run failed: {stderr}");
    let reference_s = t0.elapsed().as_secs_f64();
    let reference_actor = std::fs::read(dir.join("out/actor.safetensors")).expect("actor");
    let reference_log = log_without_timings(&dir.join("out/log.csv"));

    let mut rng = ChaCha8Rng::seed_from_u64(env_or("VPUSH_KILL_SEED", 0u64));
    let (mut identical, mut refused) = (0, 0);
    for run in 0..runs {
        let case = scratch(&format!("kill-{run}"));
        std::fs::write(case.join("train.toml"), TRAIN_CONFIG).expect("config");
        let args = train_args(&case, steps);
        let mut child = Command::new(&bin)
            .args(&args)
            .env("RAYON_NUM_THREADS", "1")
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .expect("spawn");
        let wait = Duration::from_secs_f64(rng.random_range(0.0..reference_s * 1.1));
        std::thread::sleep(wait);
        let signal = ["-KILL", "-TERM", "-INT"][rng.random_range(0..3)];
        send_signal(child.id(), signal);
        let _ = child.wait();
        let mut resumed = args.clone();
        resumed.push("--resume".into());
        let (ok, stderr) = run_to_end(&bin, &resumed);
        if !ok {
            let lines: Vec<&str> = stderr
                .lines()
                .filter(|l| l.starts_with("vpush: error:"))
                .collect();
            assert_eq!(
                lines.len(),
                1,
                "run {run}: resume failed without one clear line: {stderr}"
            );
            assert!(
                lines[0].contains("no complete checkpoint generation"),
                "run {run} ({signal} after {wait:?}): resume refused for another reason: {stderr}"
            );
            refused += 1;
            continue;
        }
        let actor = std::fs::read(case.join("out/actor.safetensors")).expect("actor");
        assert!(
            actor == reference_actor,
            "run {run} ({signal} after {wait:?}): resumed weights differ from the uninterrupted run"
        );
        assert_eq!(
            log_without_timings(&case.join("out/log.csv")),
            reference_log,
            "run {run} ({signal} after {wait:?}): the log differs from the uninterrupted run"
        );
        identical += 1;
        let _ = std::fs::remove_dir_all(&case);
    }
    println!(
        "kill test: {runs} runs killed at random moments within {reference_s:.1} s: {identical} resumed to identical weights and log, {refused} refused (killed before the first checkpoint)"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_resume_refuses_a_mixed_generation_and_falls_back_to_the_previous_one() {
    let bin = binary();
    let dir = scratch("mixed-generation");
    std::fs::write(dir.join("train.toml"), TRAIN_CONFIG).expect("config");
    let (ok, stderr) = run_to_end(&bin, &train_args(&dir, 40));
    assert!(ok, "{stderr}");
    let root = dir.join("out/checkpoint");
    let mut generations: Vec<PathBuf> = std::fs::read_dir(&root)
        .expect("checkpoint directory")
        .flatten()
        .map(|e| e.path())
        .collect();
    generations.sort();
    assert_eq!(
        generations.len(),
        2,
        "two generations kept: {generations:?}"
    );
    // The newest generation gets the older one's agent: a mixed generation.
    std::fs::copy(
        generations[0].join("agent.safetensors"),
        generations[1].join("agent.safetensors"),
    )
    .expect("copy");
    let mut resumed = train_args(&dir, 48);
    resumed.push("--resume".into());
    let (ok, stderr) = run_to_end(&bin, &resumed);
    assert!(ok, "{stderr}");
    assert!(
        stderr.contains("skipping checkpoint generation") && stderr.contains("checksum"),
        "the mixed generation must be named and skipped: {stderr}"
    );
    let older = generations[0]
        .file_name()
        .and_then(|n| n.to_str())
        .unwrap_or_default();
    assert!(
        stderr.contains(older),
        "resumed from the previous generation: {stderr}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

/// `(seed, config text)` a finished map run recorded, with every picture decoded.
fn map_run_is_consistent(out: &Path) -> Result<u64, String> {
    let report: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(out.join("report.json")).map_err(|e| e.to_string())?,
    )
    .map_err(|e| format!("report.json: {e}"))?;
    let seed = report["seed"].as_u64().ok_or("report.json has no seed")?;
    let scene: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(out.join("scene.json")).map_err(|e| e.to_string())?,
    )
    .map_err(|e| format!("scene.json: {e}"))?;
    if scene["seed"].as_u64() != Some(seed) {
        return Err(format!(
            "scene.json is of seed {}, report.json of {seed}",
            scene["seed"]
        ));
    }
    for entry in std::fs::read_dir(out).map_err(|e| e.to_string())?.flatten() {
        let path = entry.path();
        let name = path
            .file_name()
            .and_then(|n| n.to_str())
            .unwrap_or_default()
            .to_string();
        if name.ends_with(".tmp") {
            return Err(format!("temporary file {name} left behind"));
        }
        if name.ends_with(".png") {
            let bytes = std::fs::read(&path).map_err(|e| e.to_string())?;
            // A PNG ends with its IEND chunk: nothing may follow it.
            if !bytes.ends_with(&[0x49, 0x45, 0x4E, 0x44, 0xAE, 0x42, 0x60, 0x82]) {
                return Err(format!("{name} does not end with IEND"));
            }
        }
    }
    Ok(seed)
}

#[test]
fn two_runs_into_one_output_directory_never_mix() {
    let bin = binary();
    let rounds = env_or("VPUSH_CONCURRENT_ROUNDS", 3usize);
    let dir = scratch("concurrent");
    let out = dir.join("out");
    let (mut one_failed, mut both_finished) = (0, 0);
    for round in 0..rounds {
        let (seed_a, seed_b) = (2 * round as u64, 2 * round as u64 + 1);
        let spawn = |seed: u64| {
            Command::new(&bin)
                .args(["map", "--seed", &seed.to_string(), "--out"])
                .arg(&out)
                .stdout(Stdio::null())
                .stderr(Stdio::piped())
                .spawn()
                .expect("spawn")
        };
        let (a, b) = (spawn(seed_a), spawn(seed_b));
        let (a, b) = (
            a.wait_with_output().expect("a"),
            b.wait_with_output().expect("b"),
        );
        let failed: Vec<String> = [&a, &b]
            .iter()
            .filter(|o| !o.status.success())
            .map(|o| String::from_utf8_lossy(&o.stderr).to_string())
            .collect();
        for message in &failed {
            assert!(
                message.trim().lines().count() == 1
                    && message.contains("in use by another vpush run"),
                "round {round}: the losing run must fail with the lock's message: {message}"
            );
        }
        assert!(failed.len() < 2, "round {round}: both runs failed");
        let seed = map_run_is_consistent(&out).unwrap_or_else(|e| panic!("round {round}: {e}"));
        assert!(seed == seed_a || seed == seed_b);
        if failed.len() == 1 {
            one_failed += 1;
        } else {
            both_finished += 1;
        }
    }
    println!(
        "concurrent runs: {rounds} rounds, {one_failed} with one run refused by the lock, {both_finished} where the runs did not overlap; every output complete and of one seed"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

/// `vpush` with `args`, which must succeed.
fn vpush_ok(bin: &Path, args: &[&str]) -> String {
    let out = Command::new(bin).args(args).output().expect("vpush runs");
    let stderr = String::from_utf8_lossy(&out.stderr).to_string();
    assert!(out.status.success(), "vpush {}: {stderr}", args.join(" "));
    stderr
}

/// A CSV log without its last column (wall time).
fn log_without_wall_time(path: &Path) -> Vec<String> {
    std::fs::read_to_string(path)
        .unwrap_or_default()
        .lines()
        .map(|l| l.rsplit_once(',').map_or(l, |(rest, _)| rest).to_string())
        .collect()
}

#[test]
fn an_epoch_trainer_resumed_from_its_generation_matches_the_uninterrupted_run() {
    let bin = binary();
    let dir = scratch("vae-resume");
    let p = |name: &str| dir.join(name).display().to_string();
    std::fs::write(dir.join("c.toml"), "[camera]\nwidth = 160\nheight = 120\n").expect("config");
    vpush_ok(
        &bin,
        &[
            "dataset",
            "maps",
            "--episodes",
            "10",
            "--steps",
            "1",
            "--config",
            &p("c.toml"),
            "--out",
            &p("data"),
        ],
    );
    let train = |out: &str, epochs: &str, resume: bool| {
        let data = p("data");
        let mut args = vec![
            "train", "vae", "--data", &data, "--epochs", epochs, "--out", out,
        ];
        if resume {
            args.push("--resume");
        }
        vpush_ok(&bin, &args)
    };
    train(&p("whole"), "3", false);
    train(&p("parts"), "2", false);
    // A newer generation that never got its manifest: the resume must skip it and say so.
    let torn = dir.join("parts/checkpoint/gen-00000000000000000003");
    std::fs::create_dir_all(&torn).expect("torn generation");
    std::fs::write(torn.join("trainer.safetensors"), b"torn").expect("write");
    let stderr = train(&p("parts"), "3", true);
    assert!(
        stderr.contains("skipping checkpoint generation") && stderr.contains("no manifest"),
        "{stderr}"
    );
    assert!(
        std::fs::read(dir.join("whole/vae.safetensors")).ok()
            == std::fs::read(dir.join("parts/vae.safetensors")).ok(),
        "the best weights differ between the uninterrupted and the resumed run"
    );
    assert_eq!(
        log_without_wall_time(&dir.join("whole/vae-log.csv")),
        log_without_wall_time(&dir.join("parts/vae-log.csv"))
    );
    let _ = std::fs::remove_dir_all(&dir);
}
