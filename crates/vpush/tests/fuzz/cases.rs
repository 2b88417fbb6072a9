//! The cases of the fuzz campaign: mutated configs through every command, mutated scene files, mutated command
//! lines, edited model manifests and weights, and the sweep of each setting to the top of its range.

use std::path::{Path, PathBuf};
use std::process::Command;

use rand::Rng;
use rand_chacha::ChaCha8Rng;

use crate::common::repo_root;
use crate::common::settings::{leaf_mut, numeric_leaves};
use crate::Case;

pub(crate) const FLOAT_VALUES: [f64; 14] = [
    0.0,
    -1.0,
    -1e30,
    1e30,
    f64::NAN,
    f64::INFINITY,
    f64::NEG_INFINITY,
    1e-30,
    1e-7,
    1e9,
    0.5,
    2.0,
    -0.001,
    100.0,
];
pub(crate) const INT_VALUES: [i64; 9] = [
    0,
    1,
    -1,
    2,
    100_000,
    1 << 31,
    10_000_000_000,
    i64::MAX,
    1000,
];

pub(crate) fn toml_float(v: f64) -> toml::Value {
    toml::Value::Float(v)
}

/// A value to put in place of `old`.
pub(crate) fn mutated_number(rng: &mut ChaCha8Rng, old: &toml::Value) -> toml::Value {
    let scale = [0.0, 0.5, 2.0, 10.0, 100.0, -1.0][rng.random_range(0..6)];
    match rng.random_range(0..20) {
        0 => toml::Value::String("x".into()),
        1 => toml::Value::Boolean(true),
        // Plausible edits: most of them legal, some at the top of their range.
        2..=10 => match old {
            toml::Value::Integer(v) => toml::Value::Integer((*v as f64 * scale).round() as i64),
            toml::Value::Float(v) => toml_float(v * scale),
            _ => old.clone(),
        },
        _ => match old {
            toml::Value::Integer(v) => match rng.random_range(0..3) {
                0 => toml::Value::Integer(v.saturating_mul(1000)),
                _ => toml::Value::Integer(INT_VALUES[rng.random_range(0..INT_VALUES.len())]),
            },
            toml::Value::Float(v) => match rng.random_range(0..4) {
                0 => toml_float(v * 1e6),
                1 => toml_float(-v),
                _ => toml_float(FLOAT_VALUES[rng.random_range(0..FLOAT_VALUES.len())]),
            },
            _ => old.clone(),
        },
    }
}

pub(crate) struct Inputs {
    config: toml::Value,
    leaves: Vec<String>,
    scene: serde_json::Value,
}

pub(crate) fn inputs(bin: &Path) -> Inputs {
    let printed = Command::new(bin)
        .args(["map", "--print-config"])
        .output()
        .expect("vpush runs");
    let config: toml::Value =
        toml::from_str(&String::from_utf8_lossy(&printed.stdout)).expect("printed config parses");
    let mut leaves = Vec::new();
    numeric_leaves(&config, "", &mut leaves);
    let scene = Command::new(bin)
        .args(["scene", "--seed", "3"])
        .output()
        .expect("vpush runs");
    let scene = serde_json::from_slice(&scene.stdout).expect("scene JSON");
    Inputs {
        config,
        leaves,
        scene,
    }
}

pub(crate) fn models() -> PathBuf {
    repo_root().join("models")
}

/// The command a mutated config goes through.
pub(crate) fn config_command(rng: &mut ChaCha8Rng) -> (&'static str, Vec<String>) {
    let models = models();
    let m = |p: &str| models.join(p).display().to_string();
    let words = |s: &str| s.split_whitespace().map(String::from).collect::<Vec<_>>();
    match rng.random_range(0..100) {
        0..=54 => ("map", words("map --config c.toml --out out")),
        55..=71 => (
            "eval",
            words("eval views --config c.toml --scenes 1 --views 1 --out out"),
        ),
        72..=81 => (
            "eval push",
            words("eval push --config c.toml --scenes 1 --out out"),
        ),
        82..=89 => (
            "dataset maps",
            words("dataset maps --config c.toml --episodes 1 --steps 2 --out out"),
        ),
        90..=91 => (
            "dataset pushes",
            words("dataset pushes --config c.toml --scenes 1 --out out"),
        ),
        _ => {
            let mut a = words("train agent --config c.toml --steps 8 --workers 2 --out out --vae");
            a.push(m("vae"));
            ("train agent", a)
        }
    }
}

pub(crate) fn config_case(rng: &mut ChaCha8Rng, inputs: &Inputs) -> Case {
    let mut config = inputs.config.clone();
    let mut what = Vec::new();
    let text = match rng.random_range(0..40) {
        0 => {
            what.push("garbage bytes".to_string());
            (0..rng.random_range(1..200))
                .map(|_| rng.random::<u8>())
                .collect::<Vec<u8>>()
        }
        1 => {
            what.push("unknown key".to_string());
            b"[map]\ncell_size = 0.002\n".to_vec()
        }
        _ => {
            for _ in 0..rng.random_range(1..=2) {
                let leaf = &inputs.leaves[rng.random_range(0..inputs.leaves.len())];
                if let Some(slot) = leaf_mut(&mut config, leaf) {
                    let new = mutated_number(rng, slot);
                    what.push(format!("{leaf} = {new}"));
                    *slot = new;
                }
            }
            toml::to_string(&config).unwrap_or_default().into_bytes()
        }
    };
    let (command, args) = config_command(rng);
    Case {
        family: "config",
        what: format!("{command}: {}", what.join(", ")),
        args,
        files: vec![("c.toml".into(), text)],
        copy_dirs: Vec::new(),
    }
}

/// Paths of every leaf of a JSON value.
pub(crate) fn json_leaves(
    value: &serde_json::Value,
    path: Vec<String>,
    out: &mut Vec<Vec<String>>,
) {
    match value {
        serde_json::Value::Object(o) => {
            for (k, v) in o {
                let mut p = path.clone();
                p.push(k.clone());
                json_leaves(v, p, out);
            }
        }
        serde_json::Value::Array(a) => {
            for (i, v) in a.iter().enumerate() {
                let mut p = path.clone();
                p.push(i.to_string());
                json_leaves(v, p, out);
            }
        }
        _ => out.push(path),
    }
}

pub(crate) fn json_at<'a>(
    root: &'a mut serde_json::Value,
    path: &[String],
) -> Option<&'a mut serde_json::Value> {
    let mut at = root;
    for p in path {
        at = match at {
            serde_json::Value::Object(o) => o.get_mut(p)?,
            serde_json::Value::Array(a) => a.get_mut(p.parse::<usize>().ok()?)?,
            _ => return None,
        };
    }
    Some(at)
}

pub(crate) fn scene_case(rng: &mut ChaCha8Rng, inputs: &Inputs) -> Case {
    let mut scene = inputs.scene.clone();
    let mut leaves = Vec::new();
    json_leaves(&scene, Vec::new(), &mut leaves);
    let mut what = Vec::new();
    let mut text = None;
    for _ in 0..rng.random_range(1..=2) {
        match rng.random_range(0..12) {
            0 => {
                let bytes = serde_json::to_vec(&scene).unwrap_or_default();
                let cut = rng.random_range(0..bytes.len().max(1));
                what.push(format!("truncated at {cut}"));
                text = Some(bytes[..cut].to_vec());
            }
            1 => {
                if let Some(objects) = scene["objects"].as_array_mut() {
                    let copy = objects.first().cloned();
                    if let Some(first) = copy {
                        let n = [1, 50, 300][rng.random_range(0..3)];
                        for _ in 0..n {
                            objects.push(first.clone());
                        }
                        what.push(format!("object 0 duplicated {n} times"));
                    }
                }
            }
            2 => {
                scene["settled"] = serde_json::Value::Bool(false);
                what.push("settled = false".into());
            }
            3 => {
                let leaf = &leaves[rng.random_range(0..leaves.len())];
                if let Some(parent) = json_at(&mut scene, &leaf[..leaf.len() - 1]) {
                    if let Some(o) = parent.as_object_mut() {
                        o.remove(&leaf[leaf.len() - 1]);
                        what.push(format!("removed {}", leaf.join(".")));
                    }
                }
            }
            _ => {
                let leaf = &leaves[rng.random_range(0..leaves.len())];
                if let Some(slot) = json_at(&mut scene, leaf) {
                    let old = slot.as_f64().unwrap_or(1.0);
                    let new = match rng.random_range(0..9) {
                        0 => serde_json::json!("x"),
                        1 => serde_json::Value::Null,
                        2 => serde_json::json!(1e308),
                        3 => serde_json::json!(-1e308),
                        4 => serde_json::json!(old * 1e6),
                        5 => serde_json::json!(-old),
                        6 => serde_json::json!(0.0),
                        7 => serde_json::json!(old + rng.random_range(-0.5..0.5)),
                        _ => serde_json::json!(1e-300),
                    };
                    what.push(format!("{} = {new}", leaf.join(".")));
                    *slot = new;
                }
            }
        }
    }
    let text = text.unwrap_or_else(|| serde_json::to_vec(&scene).unwrap_or_default());
    Case {
        family: "scene",
        what: what.join(", "),
        args: "map --scene s.json --out out"
            .split_whitespace()
            .map(String::from)
            .collect(),
        files: vec![("s.json".into(), text)],
        copy_dirs: Vec::new(),
    }
}

pub(crate) const COMMAND_LINES: [&str; 40] = [
    "map --seed 18446744073709551615 --out out",
    "map --seed -1",
    "map --out /proc/vpush-cannot-write",
    "map --scene does-not-exist.json --out out",
    "map --config does-not-exist.toml --out out",
    "map --scene . --out out",
    "map --config . --out out",
    "map --out c.toml",
    "eval views --scenes 0 --out out",
    "eval views --scenes 10000000000 --out out",
    "eval views --seed-start 18446744073709551615 --scenes 2 --out out",
    "eval views --seed-start 18446744073709551615 --scenes 1 --views 1 --out out",
    "eval views --planners foo --scenes 1 --out out",
    "eval views --planners , --scenes 1 --out out",
    "eval views --views 0 --scenes 1 --out out",
    "eval views --views 100000 --scenes 1 --out out",
    "eval views --planners learned --model nowhere --scenes 1 --out out",
    "eval foo --scenes 1 --out out",
    "eval push --push-length-cm nan --scenes 1 --out out",
    "eval push --push-length-cm -5 --scenes 1 --out out",
    "eval push --push-length-cm 1e30 --scenes 1 --out out",
    "eval push --pushers learned --push-model nowhere --scenes 1 --out out",
    "eval push --pushers foo --scenes 1 --out out",
    "eval push --planner foo --scenes 1 --out out",
    "dataset maps --episodes 10000000000 --out out",
    "dataset maps --episodes 0 --out out",
    "dataset maps --shard 3/2 --out out",
    "dataset maps --shard a/b --out out",
    "dataset maps --shard 0/0 --out out",
    "dataset maps --shard 5/10 --episodes 2 --out out",
    "dataset maps --seed-start 18446744073709551615 --episodes 2 --out out",
    "dataset maps --steps 100000 --episodes 1 --out out",
    "dataset maps --planners foo --episodes 1 --out out",
    "dataset pushes --scenes 10000000000 --out out",
    "dataset pushes --shard 1/1 --out out",
    "train vae --data nowhere --out out",
    "train agent --vae nowhere --steps 8 --out out",
    "train push --data nowhere --out out",
    "survey --scenes 0",
    "survey --resolutions 0x0 --scenes 1",
];

pub(crate) fn command_line_case(rng: &mut ChaCha8Rng) -> Case {
    let line = COMMAND_LINES[rng.random_range(0..COMMAND_LINES.len())];
    let mut args: Vec<String> = line.split_whitespace().map(String::from).collect();
    // Sometimes a stray or repeated flag on top.
    match rng.random_range(0..6) {
        0 => args.push("--frobnicate".into()),
        1 => args.push("--out".into()),
        _ => {}
    }
    Case {
        family: "command line",
        what: args.join(" "),
        args,
        files: vec![("c.toml".into(), b"".to_vec())],
        copy_dirs: Vec::new(),
    }
}

/// A safetensors file with bytes of its data region replaced: NaN, infinity or noise.
pub(crate) fn mutate_safetensors(rng: &mut ChaCha8Rng, bytes: &[u8]) -> (Vec<u8>, String) {
    let mut out = bytes.to_vec();
    if out.len() < 16 {
        return (out, "short".into());
    }
    let header = u64::from_le_bytes(out[..8].try_into().unwrap_or([0; 8])) as usize;
    let data = 8 + header;
    match rng.random_range(0..5) {
        0 => {
            let cut = rng.random_range(0..out.len());
            out.truncate(cut);
            (out, format!("truncated at {cut}"))
        }
        1 => {
            let i = rng.random_range(8..data.min(out.len()).max(9));
            out[i] = rng.random();
            (out, format!("header byte {i} changed"))
        }
        k => {
            let pattern: [u8; 4] = match k {
                2 => f32::NAN.to_le_bytes(),
                3 => f32::INFINITY.to_le_bytes(),
                _ => 1e30f32.to_le_bytes(),
            };
            let slots = (out.len().saturating_sub(data)) / 4;
            let n = rng.random_range(1..=3);
            for _ in 0..n {
                let at = data + 4 * rng.random_range(0..slots.max(1));
                if at + 4 <= out.len() {
                    out[at..at + 4].copy_from_slice(&pattern);
                }
            }
            (
                out,
                format!("{n} weights set to {}", f32::from_le_bytes(pattern)),
            )
        }
    }
}

pub(crate) fn model_case(rng: &mut ChaCha8Rng) -> Case {
    let models = models();
    // The push scorer, the view-gain planner, the paper's agent; each with the run that loads it.
    let (dir, manifest, weights, args) = match rng.random_range(0..3) {
        0 => (
            "push",
            "push.json",
            vec!["push.safetensors"],
            "eval push --pushers learned --push-model m --scenes 1 --out out",
        ),
        1 => (
            "learned",
            "view-gain.json",
            vec!["view-gain.safetensors"],
            "eval views --planners learned --model m --scenes 1 --views 1 --out out",
        ),
        _ => (
            "paper",
            "learned.json",
            vec!["actor.safetensors", "vae.safetensors"],
            "eval views --planners paper --paper-model m --scenes 1 --views 1 --out out",
        ),
    };
    let mut files = Vec::new();
    let what;
    if rng.random_bool(0.5) {
        let text = std::fs::read_to_string(models.join(dir).join(manifest)).unwrap_or_default();
        let mut value: serde_json::Value = serde_json::from_str(&text).unwrap_or_default();
        let mut leaves = Vec::new();
        json_leaves(&value, Vec::new(), &mut leaves);
        // Shapes and settings, not the provenance (free-form).
        leaves.retain(|l| {
            l.first()
                .is_some_and(|k| k != "provenance" && k != "validation")
        });
        let leaf = &leaves[rng.random_range(0..leaves.len())];
        let new = [
            serde_json::json!(1_000_000_000u64),
            serde_json::json!(0),
            serde_json::json!(-1),
            serde_json::json!(100_000),
            serde_json::json!(1e30),
            serde_json::json!("x"),
            serde_json::Value::Null,
        ][rng.random_range(0..7)]
        .clone();
        if let Some(slot) = json_at(&mut value, leaf) {
            *slot = new.clone();
        }
        what = format!("{dir}/{manifest}: {} = {new}", leaf.join("."));
        files.push((
            format!("m/{manifest}"),
            serde_json::to_vec(&value).unwrap_or_default(),
        ));
    } else {
        let name = weights[rng.random_range(0..weights.len())];
        let bytes = std::fs::read(models.join(dir).join(name)).unwrap_or_default();
        let (mutated, how) = mutate_safetensors(rng, &bytes);
        what = format!("{dir}/{name}: {how}");
        files.push((format!("m/{name}"), mutated));
    }
    Case {
        family: "model",
        what,
        args: args.split_whitespace().map(String::from).collect(),
        files,
        copy_dirs: vec![(models.join(dir), "m".into())],
    }
}

/// Keys whose value may be `null` in a successful run's results (optional by design).
pub(crate) fn range_top(error: &str) -> Option<(String, f64)> {
    let at = error.find(" is out of range: it must be a finite number in ")?;
    let name = error[..at]
        .rsplit(": ")
        .next()?
        .split(" = ")
        .next()?
        .trim()
        .to_string();
    let interval = &error[at..];
    let hi = interval.rsplit(", ").next()?.trim_end_matches(']').trim();
    Some((name, hi.parse().ok()?))
}

/// A config case with `name` at the top of its range, run through `args`: legal maxima must finish within
/// the budget too.
pub(crate) fn at_range_top(inputs: &Inputs, name: &str, hi: f64, args: &[String]) -> Option<Case> {
    let mut config = inputs.config.clone();
    let slot = leaf_mut(&mut config, name)?;
    *slot = match slot {
        toml::Value::Integer(_) => toml::Value::Integer(hi as i64),
        _ => toml::Value::Float(hi),
    };
    Some(Case {
        family: "config at max",
        what: format!("{name} = {hi}"),
        args: args.to_vec(),
        files: vec![("c.toml".into(), toml::to_string(&config).ok()?.into_bytes())],
        copy_dirs: Vec::new(),
    })
}

/// Every numeric setting at 1e30, through the command that spends it (the evaluation for `eval.*`, `env.*`
/// and the camera, the push evaluation for `push.*`, training for `train.*`, `map` for the rest): the range
/// error names the top of the range, which the second phase then runs.
pub(crate) fn sweep_cases(inputs: &Inputs) -> Vec<Case> {
    let words = |s: &str| s.split_whitespace().map(String::from).collect::<Vec<_>>();
    let vae = models().join("vae").display().to_string();
    inputs
        .leaves
        .iter()
        .filter_map(|leaf| {
            let mut config = inputs.config.clone();
            let slot = leaf_mut(&mut config, leaf)?;
            *slot = match slot {
                toml::Value::Integer(_) => toml::Value::Integer(4_000_000_000),
                _ => toml::Value::Float(1e30),
            };
            let args = match leaf.split('.').next() {
                Some("eval" | "env" | "camera") => {
                    words("eval views --config c.toml --scenes 1 --views 2 --out out")
                }
                Some("push") => words("eval push --config c.toml --scenes 1 --out out"),
                Some("train") => {
                    let mut a =
                        words("train agent --config c.toml --steps 64 --workers 2 --out out --vae");
                    a.push(vae.clone());
                    a
                }
                _ => words("map --config c.toml --out out"),
            };
            Some(Case {
                family: "config",
                what: format!("sweep: {leaf} = huge"),
                args,
                files: vec![("c.toml".into(), toml::to_string(&config).ok()?.into_bytes())],
                copy_dirs: Vec::new(),
            })
        })
        .collect()
}

pub(crate) fn generate(rng: &mut ChaCha8Rng, inputs: &Inputs) -> Case {
    match rng.random_range(0..100) {
        0..=44 => scene_case(rng, inputs),
        45..=79 => config_case(rng, inputs),
        80..=89 => command_line_case(rng),
        _ => model_case(rng),
    }
}
