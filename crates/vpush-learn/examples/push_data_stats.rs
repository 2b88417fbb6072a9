//! What a set of measured pushes says, before any network: how often pushes drop an object (per push and per
//! scene), and what the clairvoyant choice by each utility trade-off would uncover and move per scene against
//! a random choice. Scenes whose seed ends in 9 (the validation split) are left out, so the trade-off is chosen
//! on training scenes only.
//!
//! `cargo run --release -p vpush-learn --example push_data_stats -- PUSHES.vppush [MORE.vppush ...]`

use std::collections::BTreeMap;
use std::path::PathBuf;

use vpush_learn::{is_validation_seed, load_push_examples};
use vpush_push::{LabelRule, PushUtility};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let paths: Vec<PathBuf> = std::env::args().skip(1).map(PathBuf::from).collect();
    if paths.is_empty() {
        return Err("usage: push_data_stats PUSHES.vppush [MORE.vppush ...]".into());
    }
    let data = load_push_examples(&paths, &LabelRule::default(), &PushUtility::default())?;
    let m = &data.measurements;
    let executed: Vec<usize> = (0..m.len()).filter(|&i| !m[i].blocked).collect();
    let drops = executed.iter().filter(|&&i| m[i].dropped > 0).count();
    let mut scenes: BTreeMap<u64, Vec<usize>> = BTreeMap::new();
    for &i in &executed {
        scenes.entry(m[i].seed).or_default().push(i);
    }
    let scenes_with_drop = scenes
        .values()
        .filter(|p| p.iter().any(|&i| m[i].dropped > 0))
        .count();
    let stalled = executed.iter().filter(|&&i| m[i].stalled).count();
    println!(
        "{} proposals, {} executed ({} blocked), {} stalled; drops: {drops} pushes ({:.2} %), {scenes_with_drop} of {} scenes have a push that drops ({:.1} %)",
        m.len(),
        executed.len(),
        m.len() - executed.len(),
        stalled,
        100.0 * drops as f64 / executed.len().max(1) as f64,
        scenes.len(),
        100.0 * scenes_with_drop as f64 / scenes.len().max(1) as f64
    );
    let gain = |i: usize| m[i].entropy_gain();
    let disp = |i: usize| m[i].total_displacement_m;
    let drop_weight = PushUtility::default().drop_weight;
    println!("trade-off (per m, drop)  best/random gain  best/random displacement  best drops");
    for w in [0.0f32, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 1.0] {
        let utility = PushUtility {
            displacement_weight_per_m: w,
            ..PushUtility::default()
        };
        let (mut g_best, mut g_rand, mut d_best, mut d_rand, mut dropped) = (0.0, 0.0, 0.0, 0.0, 0);
        for (seed, pushes) in &scenes {
            if is_validation_seed(*seed) {
                continue;
            }
            let best = pushes
                .iter()
                .copied()
                .max_by(|&a, &b| utility.of(&m[a]).total_cmp(&utility.of(&m[b])))
                .unwrap_or(pushes[0]);
            let n = pushes.len() as f32;
            g_best += gain(best);
            d_best += disp(best);
            dropped += usize::from(m[best].dropped > 0);
            g_rand += pushes.iter().map(|&i| gain(i)).sum::<f32>() / n;
            d_rand += pushes.iter().map(|&i| disp(i)).sum::<f32>() / n;
        }
        println!(
            "{w:>6.2} m^-1, {drop_weight}        {:.2}              {:.2}                      {dropped}",
            g_best / g_rand,
            d_best / d_rand
        );
    }
    Ok(())
}
