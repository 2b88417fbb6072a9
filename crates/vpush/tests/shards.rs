//! Sharded evaluations: n shards merged are the unsharded run, timings aside; shards of different runs are
//! refused before anything is written.

mod common;

use std::path::{Path, PathBuf};
use std::process::Output;

fn vpush(args: &[&str]) -> Output {
    std::process::Command::new(common::binary())
        .args(args)
        .output()
        .expect("run vpush")
}

fn temp_dir(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("vpush-shards-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("temp dir");
    dir
}

fn path(p: &Path) -> &str {
    p.to_str().expect("utf-8 path")
}

fn succeed(args: &[&str]) {
    let output = vpush(args);
    assert!(
        output.status.success(),
        "vpush {}: {}",
        args.join(" "),
        String::from_utf8_lossy(&output.stderr)
    );
}

/// Fails with one line on stderr that contains `needle`.
fn fail_with(args: &[&str], needle: &str) {
    let output = vpush(args);
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(
        !output.status.success(),
        "vpush {} succeeded",
        args.join(" ")
    );
    assert_eq!(stderr.trim().lines().count(), 1, "not one line: {stderr}");
    assert!(stderr.contains(needle), "'{needle}' not in: {stderr}");
}

const TINY: &str = "[camera]\nwidth = 160\nheight = 120\n\n[eval]\nviews = 2\ncandidates = 16\n\n\
                    [push.pipeline]\nviews = 1\ncandidates = 8\nmax_pushes = 2\n";

/// A JSON file without its timings and wall time.
fn json_without_timings(path: &Path) -> serde_json::Value {
    let mut value: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(path).expect("read")).expect("JSON");
    let object = value.as_object_mut().expect("object");
    object.remove("timings");
    object.remove("wall_s");
    value
}

/// A Markdown report without its timing lines.
fn markdown_without_timings(path: &Path) -> Vec<String> {
    std::fs::read_to_string(path)
        .expect("read")
        .lines()
        .filter(|l| !l.contains("[ms]") && !l.starts_with("Wall time"))
        .map(str::to_string)
        .collect()
}

/// Runs `args` unsharded into `dir/full` and as 4 shards into `dir/shards`, merges them into `dir/merged`.
fn run_whole_and_sharded(dir: &Path, args: &[&str]) {
    let (full, shards, merged) = (dir.join("full"), dir.join("shards"), dir.join("merged"));
    succeed(&[args, &["--out", path(&full)]].concat());
    for i in 0..4 {
        let shard = format!("{i}/4");
        succeed(&[args, &["--out", path(&shards), "--shard", &shard]].concat());
    }
    succeed(&["eval", "merge", path(&shards), "--out", path(&merged)]);
}

#[test]
fn four_merged_shards_equal_one_run_timings_aside() {
    let dir = temp_dir("equal");
    let config = dir.join("tiny.toml");
    std::fs::write(&config, TINY).expect("config");
    let views = dir.join("views");
    run_whole_and_sharded(
        &views,
        &[
            "eval",
            "views",
            "--planners",
            "random,gmc,oracle",
            "--scenes",
            "6",
            "--config",
            path(&config),
        ],
    );
    assert_eq!(
        json_without_timings(&views.join("full/eval.json")),
        json_without_timings(&views.join("merged/eval.json"))
    );
    let md = |p: &str| markdown_without_timings(&views.join(p).join("eval.md"));
    assert_eq!(md("full"), md("merged"));
    assert!(views.join("merged/eval.png").exists());
    let pushes = dir.join("push");
    run_whole_and_sharded(
        &pushes,
        &[
            "eval",
            "push",
            "--pushers",
            "random",
            "--planner",
            "random",
            "--scenes",
            "4",
            "--config",
            path(&config),
        ],
    );
    assert_eq!(
        json_without_timings(&pushes.join("full/push-eval.json")),
        json_without_timings(&pushes.join("merged/push-eval.json"))
    );
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn shards_of_different_runs_or_bad_shard_numbers_are_refused_and_nothing_is_written() {
    let dir = temp_dir("refused");
    let config = dir.join("tiny.toml");
    std::fs::write(&config, TINY).expect("config");
    let out = dir.join("never");
    let base = ["eval", "views", "--planners", "random", "--scenes", "4"];
    for bad in ["3/2", "0/0", "x/2"] {
        let args = [
            "--config",
            path(&config),
            "--out",
            path(&out),
            "--shard",
            bad,
        ];
        fail_with(&[&base[..], &args].concat(), bad);
    }
    assert!(!out.exists(), "a refused shard wrote {}", out.display());
    let shards = dir.join("shards");
    let shard = |i: u64, config: &Path, extra: &[&str]| {
        let index = format!("{i}/2");
        let args = [
            "--config",
            path(config),
            "--out",
            path(&shards),
            "--shard",
            &index,
        ];
        succeed(&[&base[..], extra, &args].concat());
        shards.join(format!("shard-{i:05}-of-00002.json"))
    };
    let first = shard(0, &config, &[]);
    let merged = dir.join("merged");
    let merge = |files: &[&Path], needle: &str| {
        let mut args = vec!["eval", "merge", "--out", path(&merged)];
        args.extend(files.iter().map(|f| path(f)));
        fail_with(&args, needle);
        assert!(
            !merged.exists(),
            "a refused merge wrote {}",
            merged.display()
        );
    };
    merge(&[&first], "shard 1 of 2 is missing");
    merge(&[&first, &first], "shard 0 of 2 is given 2 times");
    // Another configuration.
    let other_config = dir.join("other.toml");
    std::fs::write(&other_config, TINY.replace("views = 2", "views = 1")).expect("config");
    let moved = |from: &Path, to: &str| {
        let target = dir.join(to);
        std::fs::rename(from, &target).expect("move shard");
        target
    };
    let other = moved(&shard(1, &other_config, &[]), "config-1.json");
    merge(
        &[&first, &other],
        "configurations, methods or models differ",
    );
    // Other seeds.
    let other = moved(
        &shard(1, &config, &["--seed-start", "2000000"]),
        "seeds-1.json",
    );
    merge(&[&first, &other], "seed ranges");
    // Another model or another git revision: the shard as another binary or model would have written it.
    let second = shard(1, &config, &[]);
    let edit = |name: &str, change: &dyn Fn(&mut serde_json::Value)| {
        let mut value: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(&second).expect("read")).expect("JSON");
        change(&mut value);
        let target = dir.join(name);
        std::fs::write(&target, value.to_string()).expect("write");
        target
    };
    let other_model = edit("model-1.json", &|v| {
        v["identity"]["model"] = serde_json::json!({"crc32": {"actor.safetensors": "0badf00d"}});
    });
    merge(
        &[&first, &other_model],
        "configurations, methods or models differ",
    );
    let other_rev = edit("rev-1.json", &|v| v["git_rev"] = "0123456789ab".into());
    merge(&[&first, &other_rev], "git revisions differ");
    // The two right shards merge.
    succeed(&[
        "eval",
        "merge",
        path(&first),
        path(&second),
        "--out",
        path(&merged),
    ]);
    assert!(merged.join("eval.json").exists());
    std::fs::remove_dir_all(&dir).ok();
}
