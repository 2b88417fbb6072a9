//! The command line as a user runs it: determinism of the main job, and clear errors on bad input.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn vpush(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_vpush"))
        .args(args)
        .output()
        .expect("the vpush binary runs")
}

/// Runs vpush and fails the test with its stderr unless it succeeded.
fn vpush_ok(args: &[&str]) -> Output {
    let output = vpush(args);
    assert!(
        output.status.success(),
        "vpush {args:?}: {}",
        String::from_utf8_lossy(&output.stderr)
    );
    output
}

fn temp_dir(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("vpush-cli-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("temp dir");
    dir
}

/// The report with every wall-time field removed.
fn report_without_timings(dir: &Path) -> serde_json::Value {
    fn strip(value: &mut serde_json::Value) {
        match value {
            serde_json::Value::Object(map) => {
                map.retain(|key, _| !key.ends_with("_ms"));
                map.values_mut().for_each(strip);
            }
            serde_json::Value::Array(items) => items.iter_mut().for_each(strip),
            _ => {}
        }
    }
    let text = std::fs::read_to_string(dir.join("report.json")).expect("report.json written");
    let mut value: serde_json::Value = serde_json::from_str(&text).expect("report.json is JSON");
    strip(&mut value);
    value
}

fn small_config(dir: &Path) -> PathBuf {
    let path = dir.join("small.toml");
    std::fs::write(&path, "[camera]\nwidth = 320\nheight = 240\n").expect("write config");
    path
}

#[test]
fn two_runs_of_the_same_seed_write_identical_maps_and_reports() {
    let dir = temp_dir("determinism");
    let config = small_config(&dir);
    let (a, b) = (dir.join("a"), dir.join("b"));
    for out in [&a, &b] {
        let output = vpush(&[
            "map",
            "--seed",
            "7",
            "--config",
            config.to_str().expect("utf-8"),
            "--out",
            out.to_str().expect("utf-8"),
        ]);
        assert!(
            output.status.success(),
            "{}",
            String::from_utf8_lossy(&output.stderr)
        );
    }
    for file in [
        "occupancy.png",
        "height.png",
        "labels.png",
        "depth_0_mm.png",
        "scene.json",
    ] {
        let (x, y) = (
            std::fs::read(a.join(file)).expect("a"),
            std::fs::read(b.join(file)).expect("b"),
        );
        assert!(x == y, "{file} differs between two runs");
    }
    let report = report_without_timings(&a);
    assert_eq!(report, report_without_timings(&b));
    assert_eq!(report["seed"], 7);
    assert_eq!(report["views"].as_array().map(Vec::len), Some(3));
    for key in ["git_rev", "config", "coverage", "entropy"] {
        assert!(report.get(key).is_some(), "report.json lacks {key}");
    }
    let coverage = report["coverage"].as_f64().expect("number");
    let entropy = report["entropy"].as_f64().expect("number");
    assert!((coverage + entropy - 1.0).abs() < 1e-5);
    // The map is scored against the scene's truth: a 3P map is partly right, and calls no object free.
    let accuracy = &report["accuracy"];
    let miou = accuracy["miou"].as_f64().expect("mIoU");
    assert!(miou > 0.2 && miou < 1.0, "mIoU {miou}");
    assert!(accuracy["miou_observed"].as_f64().expect("number") >= miou);
    assert!(accuracy["false_free_rate"].as_f64().expect("number") < 0.05);
    assert_eq!(accuracy["reliability"].as_array().map(Vec::len), Some(10));
}

#[test]
fn a_scene_file_with_overlapping_objects_is_refused_and_nothing_is_written() {
    let dir = temp_dir("overlap");
    let scene = dir.join("scene.json");
    std::fs::write(
        &scene,
        r#"{"objects": [{"name": "cracker_box", "position_m": [0.0, 0.9]}, {"name": "sugar_box", "position_m": [0.02, 0.9]}]}"#,
    )
    .expect("write scene");
    let out = dir.join("out");
    let output = vpush(&[
        "map",
        "--scene",
        scene.to_str().expect("utf-8"),
        "--out",
        out.to_str().expect("utf-8"),
    ]);
    assert!(!output.status.success());
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(
        stderr.contains("overlap") && stderr.lines().count() == 1,
        "{stderr}"
    );
    assert!(
        !out.exists(),
        "a refused scene must not leave output behind"
    );
}

#[test]
fn a_config_with_a_non_positive_cell_size_is_a_one_line_error() {
    let dir = temp_dir("config");
    let config = dir.join("bad.toml");
    std::fs::write(&config, "[map]\ncell_size_m = 0.0\n").expect("write config");
    let output = vpush(&[
        "map",
        "--config",
        config.to_str().expect("utf-8"),
        "--out",
        dir.join("out").to_str().expect("utf-8"),
    ]);
    assert!(!output.status.success());
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(
        stderr.contains("cell_size_m") && stderr.lines().count() == 1,
        "{stderr}"
    );
}

#[test]
fn a_hand_written_scene_is_settled_and_mapped() {
    let dir = temp_dir("hand-written");
    let scene = dir.join("scene.json");
    std::fs::write(&scene, r#"{"objects": [{"name": "chips_can", "position_m": [0.1, 0.85]}, {"name": "cracker_box", "position_m": [-0.15, 0.95], "yaw_deg": 20}]}"#)
        .expect("write scene");
    let config = small_config(&dir);
    let out = dir.join("out");
    let output = vpush(&[
        "map",
        "--scene",
        scene.to_str().expect("utf-8"),
        "--config",
        config.to_str().expect("utf-8"),
        "--out",
        out.to_str().expect("utf-8"),
    ]);
    assert!(
        output.status.success(),
        "{}",
        String::from_utf8_lossy(&output.stderr)
    );
    let report = report_without_timings(&out);
    assert_eq!(report["objects"], 2);
}

#[test]
fn print_config_prints_toml_that_loads_back() {
    let output = vpush(&["map", "--print-config"]);
    assert!(output.status.success());
    let dir = temp_dir("print-config");
    let path = dir.join("printed.toml");
    std::fs::write(&path, &output.stdout).expect("write");
    let again = vpush(&[
        "map",
        "--print-config",
        "--config",
        path.to_str().expect("utf-8"),
    ]);
    assert_eq!(output.stdout, again.stdout);
    assert!(String::from_utf8_lossy(&output.stdout).contains("cell_size_m = 0.002"));
}

#[test]
fn every_shipped_config_loads_and_changes_what_it_says() {
    let configs = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../configs");
    let defaults = vpush(&["map", "--print-config"]).stdout;
    let mut seen = 0;
    for entry in std::fs::read_dir(&configs).expect("configs/") {
        let path = entry.expect("entry").path();
        if path.extension().and_then(|e| e.to_str()) != Some("toml") {
            continue;
        }
        let output = vpush_ok(&[
            "map",
            "--print-config",
            "--config",
            path.to_str().expect("utf-8"),
        ]);
        assert_ne!(
            output.stdout,
            defaults,
            "{} changes nothing",
            path.display()
        );
        seen += 1;
    }
    assert!(seen >= 3, "found {seen} configs in {}", configs.display());
}

#[test]
fn scene_prints_a_scene_that_loads_back() {
    let output = vpush(&["scene", "--seed", "3"]);
    assert!(output.status.success());
    let value: serde_json::Value = serde_json::from_slice(&output.stdout).expect("JSON");
    assert_eq!(value["seed"], 3);
    assert_eq!(value["settled"], true);
    let n = value["objects"].as_array().map_or(0, Vec::len);
    assert!((8..=10).contains(&n), "{n}");
}

#[test]
fn dataset_maps_writes_a_readable_deterministic_shard() {
    let dir = temp_dir("dataset");
    let config = small_config(&dir);
    let mut bytes = Vec::new();
    for run in ["a", "b"] {
        let out = dir.join(run);
        let output = vpush(&[
            "dataset",
            "maps",
            "--episodes",
            "4",
            "--steps",
            "2",
            "--shard",
            "1/2",
            "--planners",
            "random,rse",
            "--config",
            config.to_str().expect("utf-8"),
            "--out",
            out.to_str().expect("utf-8"),
        ]);
        assert!(
            output.status.success(),
            "{}",
            String::from_utf8_lossy(&output.stderr)
        );
        bytes.push(std::fs::read(out.join("maps-001-of-002.vpmaps")).expect("shard written"));
    }
    assert!(bytes[0] == bytes[1], "the same seeds give the same file");
    let mut reader = vpush_formats::DatasetReader::new(bytes[0].as_slice()).expect("opens");
    assert_eq!(reader.header().seeds, [2, 4]);
    let mut records = Vec::new();
    while let Some(r) = reader.next_record().expect("reads") {
        records.push((r.seed, r.step));
    }
    assert_eq!(
        records,
        vec![(2, 0), (2, 1), (2, 2), (3, 0), (3, 1), (3, 2)]
    );
}

#[test]
fn the_paper_agent_trains_and_evaluates_end_to_end() {
    let dir = temp_dir("learned");
    let config = dir.join("tiny.toml");
    std::fs::write(
        &config,
        "[camera]\nwidth = 160\nheight = 120\n\n[train]\nworkers = 2\nlearning_starts = 8\nsteps_per_update = 1\n\n[train.tqc]\nhidden = [32, 32]\nbatch = 16\nbuffer = 500\n",
    )
    .expect("write config");
    let path = |p: &Path| p.to_str().expect("utf-8").to_string();
    let (data, vae, agent, eval) = (
        dir.join("data"),
        dir.join("vae"),
        dir.join("agent"),
        dir.join("eval"),
    );
    let (config, data, vae, agent, eval_out) = (
        path(&config),
        path(&data),
        path(&vae),
        path(&agent),
        path(&eval),
    );
    // Temporary paths hold no spaces: each run splits into its words.
    let runs = [
        format!("dataset maps --episodes 10 --steps 1 --config {config} --out {data}"),
        format!("train vae --data {data} --epochs 1 --out {vae}"),
        format!("train agent --steps 24 --vae {vae} --config {config} --out {agent}"),
        format!(
            "eval views --planners paper,random --scenes 2 --paper-model {agent} --config {config} --out {eval_out}"
        ),
    ];
    for run in &runs {
        let args: Vec<&str> = run.split_whitespace().collect();
        let output = vpush(&args);
        assert!(
            output.status.success(),
            "vpush {run}: {}",
            String::from_utf8_lossy(&output.stderr)
        );
    }
    let (vae, agent) = (dir.join("vae"), dir.join("agent"));
    for file in [
        "vae.safetensors",
        "vae.json",
        "reconstructions.png",
        "vae-log.csv",
    ] {
        assert!(vae.join(file).exists(), "{file}");
    }
    for file in ["learned.json", "actor.safetensors", "log.csv", "curves.png"] {
        assert!(agent.join(file).exists(), "{file}");
    }
    // The checkpoint is one generation with its manifest, written last.
    let generations: Vec<std::path::PathBuf> = std::fs::read_dir(agent.join("checkpoint"))
        .expect("checkpoint directory")
        .flatten()
        .map(|e| e.path())
        .collect();
    assert!(!generations.is_empty(), "no checkpoint generation");
    for generation in &generations {
        for file in [
            "manifest.json",
            "replay.safetensors",
            "agent.safetensors",
            "trainer.json",
            "log.csv",
        ] {
            assert!(
                generation.join(file).exists(),
                "{}: {file}",
                generation.display()
            );
        }
    }
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(eval.join("eval.json")).expect("eval.json"))
            .expect("JSON");
    // Per scene, random takes exactly as many views as the learned planner took.
    for scene in report["episodes"].as_array().expect("episodes") {
        let (learned, random) = (&scene[0], &scene[1]);
        assert!(learned["views"].as_u64().expect("views") >= 1);
        assert_eq!(learned["views"], random["views"]);
    }
}

#[test]
fn the_push_evaluation_writes_table_two_for_the_random_scorer() {
    let dir = temp_dir("push-eval");
    let config = dir.join("tiny.toml");
    std::fs::write(
        &config,
        "[camera]\nwidth = 160\nheight = 120\n\n[push.pipeline]\nviews = 1\ncandidates = 8\n",
    )
    .expect("write config");
    let out = dir.join("eval");
    let output = vpush(&[
        "eval",
        "push",
        "--pushers",
        "random",
        "--push-length-cm",
        "2,5",
        "--planner",
        "random",
        "--scenes",
        "2",
        "--config",
        config.to_str().expect("utf-8"),
        "--out",
        out.to_str().expect("utf-8"),
    ]);
    assert!(
        output.status.success(),
        "{}",
        String::from_utf8_lossy(&output.stderr)
    );
    let report: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(out.join("push-eval.json")).expect("push-eval.json"),
    )
    .expect("JSON");
    let methods = report["methods"].as_array().expect("methods");
    assert_eq!(methods.len(), 2, "one row per push length");
    assert!(report["git_rev"].is_string() && report["config"].is_object());
    let markdown = std::fs::read_to_string(out.join("push-eval.md")).expect("push-eval.md");
    assert!(markdown.contains("| random | 5 |"), "{markdown}");
    let unknown = vpush(&["eval", "push", "--pushers", "oracle", "--scenes", "1"]);
    assert!(!unknown.status.success());
    assert!(String::from_utf8_lossy(&unknown.stderr).contains("oracle"));
}

#[test]
fn push_labels_train_the_push_network_which_then_scores_pushes() {
    let dir = temp_dir("push-learned");
    let config = dir.join("tiny.toml");
    std::fs::write(
        &config,
        "[camera]\nwidth = 160\nheight = 120\n\n[push.pipeline]\nviews = 1\ncandidates = 8\n",
    )
    .expect("write config");
    let config = config.to_str().expect("utf-8");
    // Seeds 8 and 9: the scene of seed 9 is in the validation split.
    let record = |out: &Path| {
        vpush_ok(&[
            "dataset",
            "pushes",
            "--scenes",
            "2",
            "--seed-start",
            "8",
            "--planner",
            "random",
            "--config",
            config,
            "--out",
            out.to_str().expect("utf-8"),
        ]);
        std::fs::read(out.join("pushes-000-of-001.vppush")).expect("shard written")
    };
    let (a, b) = (record(&dir.join("a")), record(&dir.join("b")));
    assert!(a.len() > 10_000, "two scenes of measured pushes");
    assert_eq!(
        a, b,
        "the same seeds give the same measured pushes, byte for byte"
    );
    let model = dir.join("model");
    vpush_ok(&[
        "train",
        "push",
        "--data",
        dir.join("a").to_str().expect("utf-8"),
        "--epochs",
        "2",
        "--config",
        config,
        "--out",
        model.to_str().expect("utf-8"),
    ]);
    let manifest: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(model.join("push.json")).expect("push.json"))
            .expect("JSON");
    let auc = manifest["validation"]["roc_auc"].as_f64().expect("AUC");
    assert!((0.0..=1.0).contains(&auc), "{manifest}");
    assert_eq!(
        manifest["validation"]["choice"]["scenes"].as_u64(),
        Some(1),
        "the validation scene's greedy choice is scored: {manifest}"
    );
    assert_eq!(manifest["net"]["objective"], "utility", "{manifest}");
    assert!(manifest["provenance"]["git_rev"].is_string());
    let log = std::fs::read_to_string(model.join("push-log.csv")).expect("log");
    assert_eq!(log.lines().count(), 3, "a header and two epochs: {log}");
    let out = dir.join("eval");
    vpush_ok(&[
        "eval",
        "push",
        "--pushers",
        "random,learned,lookahead,learned+lookahead",
        "--push-model",
        model.to_str().expect("utf-8"),
        "--planner",
        "random",
        "--scenes",
        "1",
        "--config",
        config,
        "--out",
        out.to_str().expect("utf-8"),
    ]);
    let markdown = std::fs::read_to_string(out.join("push-eval.md")).expect("push-eval.md");
    for scorer in ["learned", "lookahead", "learned+lookahead"] {
        assert!(
            markdown.contains(&format!("| {scorer} | 5 |")),
            "{markdown}"
        );
    }
    assert!(out.join("push-eval.png").exists());
}

#[test]
fn the_view_gain_planner_labels_trains_resumes_and_evaluates_end_to_end() {
    let dir = temp_dir("view-gain");
    let config = dir.join("tiny.toml");
    std::fs::write(
        &config,
        "[camera]\nwidth = 160\nheight = 120\n\n[eval]\ncandidates = 16\n\n[views.net]\nchannels = [4, 4]\nhidden = 8\nbatch = 2\n",
    )
    .expect("write config");
    let path = |p: &Path| p.to_str().expect("utf-8").to_string();
    let (config, labels, model, ranked, eval) = (
        path(&config),
        path(&dir.join("labels")),
        path(&dir.join("model")),
        path(&dir.join("ranked")),
        path(&dir.join("eval")),
    );
    // Scenes 7 to 9: seed 9 is in the validation split.
    let runs = [
        format!("dataset views --scenes 3 --seed-start 7 --steps 2 --config {config} --out {labels}"),
        format!("train views --data {labels} --epochs 1 --config {config} --out {model}"),
        format!("train views --data {labels} --epochs 2 --resume --config {config} --out {model}"),
        format!("train ranker --data {labels} --model {model} --epochs 2 --config {config} --out {ranked}"),
        format!(
            "train ranker --data {labels} --model {model} --epochs 3 --resume --config {config} --out {ranked}"
        ),
        format!(
            "eval views --planners learned,learned-blind,random --scenes 1 --views 1 --model {ranked} --config {config} --out {eval}"
        ),
    ];
    for run in &runs {
        let args: Vec<&str> = run.split_whitespace().collect();
        vpush_ok(&args);
    }
    let expected: [(&str, &[&str], &str, usize); 2] = [
        (
            "model",
            &["view-gain.json", "view-gain.safetensors", "curves.png"],
            "view-gain-log.csv",
            2,
        ),
        (
            "ranked",
            &["ranker.json", "view-gain.json", "view-gain.safetensors"],
            "ranker-log.csv",
            3,
        ),
    ];
    for (name, files, log_file, epochs) in expected {
        let out = dir.join(name);
        for file in files.iter().chain([&log_file]) {
            assert!(out.join(file).exists(), "{name}/{file}");
        }
        let log = std::fs::read_to_string(out.join(log_file)).expect("log");
        assert_eq!(
            log.lines().count(),
            1 + epochs,
            "{name}: a header and {epochs} epochs: {log}"
        );
    }
    let report: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(dir.join("eval").join("eval.json")).expect("eval.json"),
    )
    .expect("json");
    assert!(report["model"]["crc32"]["view-gain.safetensors"].is_string());
    assert!(report["model"]["crc32"]["ranker.json"].is_string());
    // A ranker must plan with the walk its labels were scored with.
    let coarse = dir.join("coarse.toml");
    let tiny = std::fs::read_to_string(&config).expect("config");
    std::fs::write(
        &coarse,
        format!("{tiny}\n[views.ranker]\nwalk_rays = [24, 18]\n"),
    )
    .expect("write config");
    let coarse = path(&coarse);
    let refused = vpush(&[
        "train",
        "ranker",
        "--data",
        &labels,
        "--model",
        &model,
        "--config",
        &coarse,
        "--out",
        &path(&dir.join("refused")),
    ]);
    let stderr = String::from_utf8_lossy(&refused.stderr);
    assert!(
        !refused.status.success() && stderr.contains("walk_rays") && stderr.lines().count() == 1,
        "{stderr}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}
