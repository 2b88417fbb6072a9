//! The fuzz campaign against the `vpush` binary: mutated configs through every command, mutated scene files,
//! mutated command lines, and edited model manifests and weights. Every case must end in bounded time with
//! either exit 0 and finite, unwrapped results, or a clean one-line error that wrote nothing. A panic, a
//! signal (an allocation abort is SIGABRT), a hang past the budget, a multi-line error or an exit-0 run with
//! NaN (`null`) or missing results fails the test and is listed.
//!
//! The default run is short (it is part of the test suite). The campaign is the same test with more cases,
//! against the release binary:
//!
//! ```sh
//! cargo build --release -p vpush
//! VPUSH_TEST_BIN=target/release/vpush VPUSH_FUZZ_CASES=2400 VPUSH_FUZZ_SEED=1 \
//!     cargo test --release -p vpush --test fuzz -- --nocapture
//! ```
//!
//! `VPUSH_FUZZ_REPORT=FILE` writes every case with its outcome as JSON lines.

mod cases;
#[path = "../common/mod.rs"]
mod common;

use std::collections::BTreeMap;
use std::io::Write as _;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Mutex;
use std::time::{Duration, Instant};

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use cases::{at_range_top, generate, inputs, range_top, sweep_cases};
use common::{binary, env_or};

/// One fuzz case: a command line run in a fresh directory holding `files`.
#[derive(Clone, Debug)]
pub(crate) struct Case {
    family: &'static str,
    what: String,
    args: Vec<String>,
    files: Vec<(String, Vec<u8>)>,
    /// Copied into the case directory (model directories to edit).
    copy_dirs: Vec<(PathBuf, String)>,
}

#[derive(Clone, Debug, PartialEq, Eq, PartialOrd, Ord)]
enum Outcome {
    Success,
    /// The error line.
    CleanError(String),
    /// Exit 0 with NaN (`null`) or missing numbers in the results.
    BadResult(String),
    /// An error that is not one line, or wrote files although it failed.
    UncleanError(String),
    Panic(String),
    Signal(String),
    Hang,
}

impl Outcome {
    fn is_failure(&self) -> bool {
        !matches!(self, Outcome::Success | Outcome::CleanError(_))
    }

    fn label(&self) -> &'static str {
        match self {
            Outcome::Success => "success",
            Outcome::CleanError(_) => "clean error",
            Outcome::BadResult(_) => "exit 0 with NaN or wrapped results",
            Outcome::UncleanError(_) => "unclean error",
            Outcome::Panic(_) => "panic",
            Outcome::Signal(_) => "signal (abort)",
            Outcome::Hang => "hang",
        }
    }
}

const NULLABLE_KEYS: [&str; 20] = [
    // A hand-written scene file has no seed.
    "seed",
    "test",
    "views_set_by",
    "entropy_reduction_p_vs_zero",
    "push_model",
    // Model files only where a learned model ran; the oracle's share only where the oracle and random ran.
    "push_model_files",
    "model",
    "paper_model",
    "oracle_share_pct",
    "joints",
    "unreachable_because",
    "largest_unknown_region",
    "target_entropy",
    "collision_with",
    "approach_rad",
    "p_value",
    "t",
    "mean_difference",
    "record",
    "entropy_reduction_pct",
];

fn nulls(value: &serde_json::Value, key: &str, out: &mut Vec<String>) {
    match value {
        serde_json::Value::Null if !NULLABLE_KEYS.contains(&key) => out.push(key.to_string()),
        serde_json::Value::Object(o) => o.iter().for_each(|(k, v)| nulls(v, k, out)),
        serde_json::Value::Array(a) => a.iter().for_each(|v| nulls(v, key, out)),
        _ => {}
    }
}

/// What a successful run's result files say: `null` numbers (NaN) or an evaluation of no scenes.
fn check_results(dir: &Path) -> Option<String> {
    let out = dir.join("out");
    let entries = std::fs::read_dir(&out).ok()?;
    for entry in entries.flatten() {
        let path = entry.path();
        if path.extension().and_then(|e| e.to_str()) != Some("json") {
            continue;
        }
        let text = std::fs::read_to_string(&path).ok()?;
        let value: serde_json::Value = match serde_json::from_str(&text) {
            Ok(v) => v,
            Err(e) => return Some(format!("{}: not JSON ({e})", path.display())),
        };
        let mut found = Vec::new();
        nulls(&value, "", &mut found);
        if !found.is_empty() {
            found.dedup();
            return Some(format!("{}: null at {found:?}", path.display()));
        }
        if let Some(seeds) = value.get("seeds").and_then(|s| s.as_array()) {
            if seeds.is_empty() {
                return Some(format!("{}: no seeds evaluated", path.display()));
            }
        }
    }
    None
}

/// Files the failed run left in its output directory, besides the lock.
fn files_written(dir: &Path) -> Vec<String> {
    let mut out = Vec::new();
    if let Ok(entries) = std::fs::read_dir(dir.join("out")) {
        for entry in entries.flatten() {
            let name = entry.file_name().to_string_lossy().to_string();
            if name != ".vpush.lock" && !name.ends_with(".lock") {
                out.push(name);
            }
        }
    }
    out
}

fn copy_dir(from: &Path, to: &Path) {
    let _ = std::fs::create_dir_all(to);
    if let Ok(entries) = std::fs::read_dir(from) {
        for entry in entries.flatten() {
            let _ = std::fs::copy(entry.path(), to.join(entry.file_name()));
        }
    }
}

fn run_case(bin: &Path, case: &Case, dir: &Path, budget: Duration) -> (Outcome, f64) {
    let _ = std::fs::remove_dir_all(dir);
    std::fs::create_dir_all(dir).expect("case directory");
    for (from, to) in &case.copy_dirs {
        copy_dir(from, &dir.join(to));
    }
    for (name, bytes) in &case.files {
        let path = dir.join(name);
        if let Some(parent) = path.parent() {
            let _ = std::fs::create_dir_all(parent);
        }
        std::fs::write(path, bytes).expect("case file");
    }
    let t0 = Instant::now();
    let mut child = Command::new(bin)
        .args(&case.args)
        .current_dir(dir)
        .env("RAYON_NUM_THREADS", "1")
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .expect("spawn vpush");
    // stderr on a thread, so a chatty child cannot block on a full pipe.
    let mut stderr = child.stderr.take().expect("stderr");
    let reader = std::thread::spawn(move || {
        let mut text = String::new();
        let _ = std::io::Read::read_to_string(&mut stderr, &mut text);
        text
    });
    let status = loop {
        match child.try_wait() {
            Ok(Some(status)) => break Some(status),
            Ok(None) if t0.elapsed() > budget => {
                let _ = child.kill();
                let _ = child.wait();
                break None;
            }
            Ok(None) => std::thread::sleep(Duration::from_millis(10)),
            Err(_) => break None,
        }
    };
    let seconds = t0.elapsed().as_secs_f64();
    let stderr = reader.join().unwrap_or_default();
    let Some(status) = status else {
        return (Outcome::Hang, seconds);
    };
    let tail = stderr.lines().last().unwrap_or("").to_string();
    if stderr.contains("panicked") {
        return (Outcome::Panic(tail), seconds);
    }
    let outcome = match status.code() {
        None => Outcome::Signal(format!("{status:?}: {tail}")),
        Some(0) => check_results(dir).map_or(Outcome::Success, Outcome::BadResult),
        Some(_) => {
            let errors: Vec<&str> = stderr
                .lines()
                .filter(|l| !l.starts_with("skipping checkpoint") && !l.trim().is_empty())
                .collect();
            let written = files_written(dir);
            if errors.len() != 1 || !errors[0].starts_with("vpush: error: ") {
                Outcome::UncleanError(format!("{} lines: {tail}", errors.len()))
            } else if !written.is_empty() && !case.args.iter().any(|a| a == "train") {
                Outcome::UncleanError(format!("wrote {written:?} before failing: {tail}"))
            } else {
                Outcome::CleanError(errors[0].to_string())
            }
        }
    };
    (outcome, seconds)
}

/// The setting and the top of its range that a range error names: `NAME = V is out of range: it must be a
/// finite number in [LO, HI]` (or `(0, HI]`).
/// Runs `cases` on `jobs` threads; results are numbered from `offset`.
fn run_all(
    bin: &Path,
    cases: &[Case],
    scratch: &Path,
    jobs: usize,
    budget: Duration,
    offset: usize,
) -> Vec<(usize, Outcome, f64)> {
    let next = AtomicUsize::new(0);
    let results: Mutex<Vec<(usize, Outcome, f64)>> = Mutex::new(Vec::new());
    std::thread::scope(|scope| {
        for job in 0..jobs {
            let (next, results) = (&next, &results);
            scope.spawn(move || loop {
                let i = next.fetch_add(1, Ordering::Relaxed);
                let Some(case) = cases.get(i) else { break };
                let dir = scratch.join(format!("job{job}"));
                let (outcome, seconds) = run_case(bin, case, &dir, budget);
                if let Ok(mut r) = results.lock() {
                    r.push((offset + i, outcome, seconds));
                }
            });
        }
    });
    results.into_inner().unwrap_or_default()
}

#[test]
fn no_input_makes_vpush_panic_hang_abort_or_report_nan() {
    let bin = binary();
    let cases = env_or("VPUSH_FUZZ_CASES", 24usize);
    let seed = env_or("VPUSH_FUZZ_SEED", 0u64);
    let jobs = env_or("VPUSH_FUZZ_JOBS", 2usize).max(1);
    let budget = Duration::from_secs(env_or("VPUSH_FUZZ_BUDGET_S", 120u64));
    let inputs = inputs(&bin);
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut all: Vec<Case> = (0..cases).map(|_| generate(&mut rng, &inputs)).collect();
    if env_or("VPUSH_FUZZ_SWEEP", 0u8) == 1 {
        all.extend(sweep_cases(&inputs));
    }
    let scratch = std::env::temp_dir().join(format!("vpush-fuzz-{}-{seed}", std::process::id()));
    let mut results = run_all(&bin, &all, &scratch, jobs, budget, 0);
    // Second phase: every setting a range error named, at the top of its range, through the same command.
    let mut tops: BTreeMap<String, Case> = BTreeMap::new();
    for (i, outcome, _) in &results {
        if let (Outcome::CleanError(line), "config") = (outcome, all[*i].family) {
            if let Some((name, hi)) = range_top(line) {
                if let Some(case) = at_range_top(&inputs, &name, hi, &all[*i].args) {
                    tops.entry(format!("{name} {}", all[*i].args[0]))
                        .or_insert(case);
                }
            }
        }
    }
    let first = all.len();
    all.extend(tops.into_values());
    results.extend(run_all(&bin, &all[first..], &scratch, jobs, budget, first));
    let _ = std::fs::remove_dir_all(&scratch);
    results.sort_by_key(|r| r.0);
    if let Ok(path) = std::env::var("VPUSH_FUZZ_REPORT") {
        let mut file = std::fs::File::create(path).expect("report file");
        for (i, outcome, seconds) in &results {
            let case = &all[*i];
            let line = serde_json::json!({
                "case": i, "family": case.family, "what": case.what, "args": case.args,
                "outcome": outcome.label(), "detail": format!("{outcome:?}"), "seconds": seconds,
            });
            let _ = writeln!(file, "{line}");
        }
    }
    let mut counts: BTreeMap<(&str, &str), usize> = BTreeMap::new();
    for (i, outcome, _) in &results {
        *counts.entry((all[*i].family, outcome.label())).or_default() += 1;
    }
    let slowest = results.iter().map(|r| r.2).fold(0.0, f64::max);
    println!(
        "fuzz: {} cases, seed {seed}, slowest {slowest:.1} s (budget {} s)",
        results.len(),
        budget.as_secs()
    );
    for ((family, label), n) in &counts {
        println!("  {family:>12}: {n:5} {label}");
    }
    let failures: Vec<String> = results
        .iter()
        .filter(|r| r.1.is_failure())
        .map(|(i, outcome, _)| {
            format!(
                "case {i} [{}] {}: {outcome:?}\n    vpush {}",
                all[*i].family,
                all[*i].what,
                all[*i].args.join(" ")
            )
        })
        .collect();
    assert!(
        failures.is_empty(),
        "{} failures:\n{}",
        failures.len(),
        failures.join("\n")
    );
}
