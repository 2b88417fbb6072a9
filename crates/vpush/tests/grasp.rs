//! `vpush grasp` and `vpush map --bag` as a user runs them: results with their provenance, and bad input as one
//! line that changes nothing.

mod common;

use std::process::Command;

fn vpush(args: &[&str]) -> std::process::Output {
    Command::new(common::binary())
        .args(args)
        .output()
        .expect("vpush runs")
}

/// Runs `vpush grasp` with `args` (its `--out` is `out`), which must succeed: its `grasp.json` and `grasp.md`.
fn grasp_run(args: &[&str], out: &std::path::Path) -> (serde_json::Value, String) {
    let run = vpush(&[&["grasp"], args].concat());
    assert!(
        run.status.success(),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    let read = |name: &str| std::fs::read_to_string(out.join(name)).expect("written");
    (
        serde_json::from_str(&read("grasp.json")).expect("JSON"),
        read("grasp.md"),
    )
}

#[test]
fn grasp_writes_every_target_with_both_rules_and_its_provenance() {
    let out = std::env::temp_dir().join(format!("vpush-grasp-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&out);
    let o = out.to_str().expect("utf-8");
    let (json, md) = grasp_run(&["--scenes", "2", "--after", "3p", "--out", o], &out);
    assert!(json["git_rev"].is_string() && json["config"]["grasp"]["max_opening_m"].is_number());
    assert_eq!(json["seeds"], serde_json::json!([1_000_000, 1_000_001]));
    let targets = json["targets"].as_array().expect("targets");
    assert!(targets.len() >= 16, "every object of both scenes");
    for t in targets {
        for rule in ["paper", "box_rule"] {
            if t["object"].is_null() {
                assert!(t[rule].is_null());
                continue;
            }
            let check = &t[rule]["check"];
            assert_eq!(
                check["feasible"].as_bool(),
                Some(check["blocked_by"].is_null()),
                "{t}"
            );
        }
    }
    assert!(md.contains("| all |"), "{md}");
    let _ = std::fs::remove_dir_all(&out);
    // One rule: the other is not run, and the summary says so.
    let (json, md) = grasp_run(
        &[
            "--scenes", "1", "--after", "3p", "--rule", "paper", "--out", o,
        ],
        &out,
    );
    let targets = json["targets"].as_array().expect("targets");
    assert!(targets.iter().all(|t| t["box_rule"].is_null()));
    assert!(targets.iter().any(|t| !t["paper"].is_null()));
    assert!(md.contains("not run"), "{md}");
    let _ = std::fs::remove_dir_all(&out);
}

#[test]
fn a_misspelt_target_or_a_missing_bag_is_one_line_and_writes_nothing() {
    let out = std::env::temp_dir().join(format!("vpush-grasp-bad-{}", std::process::id()));
    let o = out.to_str().expect("utf-8");
    let run = vpush(&[
        "grasp",
        "--scenes",
        "1",
        "--target",
        "tomato_sop_can",
        "--out",
        o,
    ]);
    let err = String::from_utf8_lossy(&run.stderr);
    assert!(
        !run.status.success() && err.contains("tomato_sop_can") && err.contains("tomato_soup_can"),
        "{err}"
    );
    assert_eq!(err.trim().lines().count(), 1, "{err}");
    let run = vpush(&["map", "--bag", "/nonexistent/bag", "--out", o]);
    let err = String::from_utf8_lossy(&run.stderr);
    assert!(
        !run.status.success() && err.contains("/nonexistent/bag"),
        "{err}"
    );
    assert_eq!(err.trim().lines().count(), 1, "{err}");
    assert!(!out.exists(), "nothing written");
}
