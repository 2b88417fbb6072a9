//! What a new user meets in the first hour: the mistakes people make on the command line each get one line
//! that names the argument and what it accepts, and nothing is written; the shipped models are found from any
//! working directory; the configuration prints itself with its documentation.

use std::path::PathBuf;
use std::process::{Command, Output};

fn vpush_in(dir: &std::path::Path, args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_vpush"))
        .args(args)
        .current_dir(dir)
        .output()
        .expect("the vpush binary runs")
}

fn temp_dir(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("vpush-first-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("temp dir");
    dir
}

/// Runs a command that must fail with one line on stderr containing every one of `needles`, and write nothing
/// into its working directory.
fn fails_in_one_line(name: &str, args: &[&str], needles: &[&str]) {
    let dir = temp_dir(name);
    let before: Vec<_> = std::fs::read_dir(&dir).expect("dir").collect();
    let output = vpush_in(&dir, args);
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(
        !output.status.success(),
        "vpush {args:?} succeeded: {stderr}"
    );
    assert_eq!(
        stderr.trim_end().lines().count(),
        1,
        "vpush {args:?}: {stderr}"
    );
    for needle in needles {
        assert!(
            stderr.contains(needle),
            "vpush {args:?}: no '{needle}' in {stderr}"
        );
    }
    let after: Vec<_> = std::fs::read_dir(&dir).expect("dir").collect();
    assert_eq!(
        before.len(),
        after.len(),
        "vpush {args:?} wrote into {}",
        dir.display()
    );
}

#[test]
fn a_malformed_resolution_names_the_flag_and_the_format() {
    fails_in_one_line(
        "resolution",
        &["survey", "--scenes", "1", "--resolutions", "640x48O"],
        &["--resolutions", "640x48O", "WIDTHxHEIGHT"],
    );
}

#[test]
fn zero_samples_or_scenes_for_the_reach_survey_are_errors() {
    fails_in_one_line(
        "samples",
        &["arm", "reach", "--samples", "0"],
        &["--samples"],
    );
    fails_in_one_line("scenes", &["arm", "reach", "--scenes", "0"], &["--scenes"]);
}

#[test]
fn a_negative_seed_says_what_a_seed_is() {
    fails_in_one_line(
        "seed",
        &["map", "--seed", "-1"],
        &["--seed", "not a seed", "whole numbers"],
    );
    fails_in_one_line(
        "seed-start",
        &["eval", "views", "--seed-start", "-5", "--scenes", "1"],
        &["--seed-start", "not a seed"],
    );
}

#[test]
fn an_unknown_planner_lists_every_planner_including_the_learned_ones() {
    fails_in_one_line(
        "planner",
        &["eval", "views", "--planners", "gcm", "--scenes", "1"],
        &["'gcm'", "gmc", "learned", "learned-blind", "paper"],
    );
}

#[test]
fn a_missing_model_directory_names_the_flag_the_path_tried_and_the_way_out() {
    let dir = temp_dir("model");
    let missing = dir.join("nonexistent");
    let missing = missing.to_str().expect("utf-8");
    fails_in_one_line(
        "model",
        &[
            "eval",
            "views",
            "--planners",
            "learned",
            "--scenes",
            "1",
            "--model",
            missing,
        ],
        &["--model", "view-gain.json", "vpush train views"],
    );
    fails_in_one_line(
        "push-model",
        &[
            "eval",
            "push",
            "--pushers",
            "learned",
            "--scenes",
            "1",
            "--push-model",
            missing,
        ],
        &["--push-model", "push.json", "vpush train push"],
    );
}

#[test]
fn an_output_path_that_is_a_file_says_so() {
    let dir = temp_dir("out-file");
    let file = dir.join("taken");
    std::fs::write(&file, "mine").expect("write");
    let output = vpush_in(&dir, &["map", "--out", file.to_str().expect("utf-8")]);
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(!output.status.success());
    assert!(stderr.contains("is a file, not a directory"), "{stderr}");
    assert_eq!(std::fs::read_to_string(&file).expect("kept"), "mine");
}

#[test]
fn a_misspelt_catalogue_item_gets_the_right_name_suggested() {
    let dir = temp_dir("catalogue");
    let config = dir.join("items.toml");
    std::fs::write(&config, "[scene]\nitems = [\"tomato_sup_can\"]\n").expect("write");
    let output = vpush_in(
        &dir,
        &["scene", "--config", config.to_str().expect("utf-8")],
    );
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(!output.status.success());
    assert!(
        stderr.contains("did you mean 'tomato_soup_can'?"),
        "{stderr}"
    );
    assert_eq!(stderr.trim_end().lines().count(), 1, "{stderr}");
}

#[test]
fn the_shipped_models_are_found_from_a_directory_outside_the_repository() {
    let dir = temp_dir("elsewhere");
    let cache = dir.join("cache");
    let run = |args: &[&str]| {
        let output = Command::new(env!("CARGO_BIN_EXE_vpush"))
            .args(args)
            .current_dir(&dir)
            .env("VPUSH_CACHE_DIR", &cache)
            .output()
            .expect("runs");
        assert!(
            output.status.success(),
            "vpush {args:?}: {}",
            String::from_utf8_lossy(&output.stderr)
        );
    };
    let tiny = dir.join("tiny.toml");
    std::fs::write(
        &tiny,
        "[camera]\nwidth = 160\nheight = 120\n\n[eval]\nviews = 1\ncandidates = 4\n\n[push.pipeline]\nviews = 1\ncandidates = 4\nmax_pushes = 1\n",
    )
    .expect("write");
    let tiny = tiny.to_str().expect("utf-8");
    run(&[
        "eval",
        "views",
        "--planners",
        "learned,gmc",
        "--scenes",
        "1",
        "--config",
        tiny,
    ]);
    run(&[
        "eval",
        "push",
        "--pushers",
        "learned",
        "--planner",
        "random",
        "--scenes",
        "1",
        "--config",
        tiny,
    ]);
    assert!(
        dir.join("out/eval").is_dir(),
        "the results went under the working directory"
    );
    assert!(
        cache.join("models").is_dir(),
        "the models went into the cache"
    );
}

#[test]
fn vpush_config_prints_every_setting_with_its_comment_and_values_as_written() {
    let dir = temp_dir("config");
    let output = vpush_in(&dir, &["config"]);
    assert!(output.status.success());
    let text = String::from_utf8_lossy(&output.stdout);
    assert!(
        text.contains("[push.lookahead]") && text.contains("[vae]"),
        "{text}"
    );
    assert!(text.contains("\nheight_scale_m = 0.38\n"), "{text}");
    assert!(!text.contains("0.3799999"), "{text}");
}

#[test]
fn map_depth_maps_the_depth_images_and_poses_vpush_map_wrote_into_the_same_map() {
    let dir = temp_dir("map-depth");
    let (a, b) = (dir.join("a"), dir.join("b"));
    let ok = |args: &[&str]| {
        let output = vpush_in(&dir, args);
        assert!(
            output.status.success(),
            "vpush {args:?}: {}",
            String::from_utf8_lossy(&output.stderr)
        );
    };
    ok(&["map", "--seed", "3", "--out", a.to_str().expect("utf-8")]);
    ok(&[
        "map-depth",
        a.to_str().expect("utf-8"),
        "--out",
        b.to_str().expect("utf-8"),
    ]);
    let read = |d: &std::path::Path| -> serde_json::Value {
        serde_json::from_str(&std::fs::read_to_string(d.join("report.json")).expect("report"))
            .expect("JSON")
    };
    let (direct, replayed) = (read(&a), read(&b));
    let count = |r: &serde_json::Value, s: &str| r["state_counts"][s].as_f64().expect("count");
    // The PNGs hold whole millimetres: the rounding moves board points by up to 0.5 mm, which tips some
    // grazing board cells over the 1 cm occupied threshold (seed 3: coverage 66.1 against 65.4 %, occupied
    // 9,406 against 10,190 cells; with 0.1 mm steps the counts agree within 0.3 %).
    let coverage = |r: &serde_json::Value| r["coverage"].as_f64().expect("coverage");
    assert!(
        (coverage(&direct) - coverage(&replayed)).abs() < 0.015,
        "{direct} {replayed}"
    );
    let occupied = (count(&direct, "occupied"), count(&replayed, "occupied"));
    assert!((occupied.1 / occupied.0 - 1.0).abs() < 0.12, "{occupied:?}");
    assert!(b.join("occupancy.png").exists() && b.join("height.png").exists());
    // A pose file that is not one is one line naming the file and line.
    std::fs::write(dir.join("bad-poses.txt"), "depth_0_mm.png 1 2 3\n").expect("write");
    let bad = vpush_in(
        &dir,
        &[
            "map-depth",
            a.to_str().expect("utf-8"),
            "--poses",
            "bad-poses.txt",
            "--out",
            "c",
        ],
    );
    let stderr = String::from_utf8_lossy(&bad.stderr);
    assert!(
        !bad.status.success() && stderr.contains("bad-poses.txt line 1"),
        "{stderr}"
    );
    assert!(!dir.join("c").exists(), "nothing written for bad input");
}
