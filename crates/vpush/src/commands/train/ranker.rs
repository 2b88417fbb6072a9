//! `vpush train ranker`: the view ranker of the learned viewpoint planner, on labels from `vpush dataset views`
//! that carry the ray walk's scores, with a trained view-gain network's predictions as one of its inputs. Writes
//! a model directory: the network's files copied beside `ranker.json`, so the directory is what `--model` (and
//! `models/learned`) takes. Progress bar, CSV log, checkpoints, resume, and the best epoch (by the validation
//! steps' share of the best one-step gain) as the shipped weights.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use clap::Args;
use serde_json::json;
use vpush_learn::{
    load_view_gain_examples, ranker_steps, RankerConfig, RankerManifest, RankerStep, RankerTrainer,
    ViewGainPlanner, RANKER_FILE, VIEW_GAIN_MANIFEST_FILE, VIEW_GAIN_NET_FILE,
};

use crate::checkpoint::{run_epochs, write_epoch_curves, EpochFiles, EpochOutcome, EpochTraining};
use crate::config::VpushConfig;
use crate::input::dataset_files;
use crate::output::write_atomically;
use crate::shipped::{model_dir, Shipped};
use crate::GIT_REV;

/// Arguments of `vpush train ranker`.
#[derive(Debug, Args)]
pub struct RankerArgs {
    /// View-gain files (`*.vpgains`, with ray-walk scores) or directories holding them.
    #[arg(long, value_delimiter = ',', default_value = "out/view-gains")]
    pub data: Vec<PathBuf>,
    /// The view-gain network whose predictions the ranker takes (a directory of `vpush train views`; default
    /// the shipped one).
    #[arg(long)]
    pub model: Option<PathBuf>,
    /// Epochs in total (a resumed run continues up to this many); default `views.ranker.epochs`.
    #[arg(long)]
    pub epochs: Option<usize>,
    /// Seed of the initial weights and the order of the steps; default `views.ranker.seed`.
    #[arg(long, value_parser = crate::input::parse_seed, allow_hyphen_values = true)]
    pub seed: Option<u64>,
    /// TOML configuration over the embedded defaults (`[views.ranker]`; the camera and map the labels were
    /// made with).
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Continue from the newest complete generation in `OUT/ranker-checkpoint/`.
    #[arg(long)]
    pub resume: bool,
    /// Output model directory: `ranker.json`, the network's files, `ranker-checkpoint/`, `ranker-log.csv`,
    /// `ranker-curves.png`.
    #[arg(long, default_value = "out/learned-ranker")]
    pub out: PathBuf,
}

const LOG_HEADER: &str =
    "epoch,train_loss,val_loss,val_spearman,val_chosen_share,val_mean_step_share,wall_s\n";
/// The column of the score that picks the shipped epoch.
const SCORE_COLUMN: usize = 4;
/// The best epoch's weights, rewritten whenever an epoch beats the ones before (`ranker.json` holds them too).
const BEST_WEIGHTS_FILE: &str = "ranker-best.weights";

/// Refuses label files whose walk scores were probed with other rays than the ranker will plan with.
fn check_walk_rays(files: &[PathBuf], walk_rays: [u32; 2]) -> Result<()> {
    for path in files {
        let file =
            std::fs::File::open(path).with_context(|| format!("cannot open {}", path.display()))?;
        let reader = vpush_formats::ViewGainReader::new(std::io::BufReader::new(file))
            .with_context(|| format!("cannot read {}", path.display()))?;
        let [x, y] = reader.header().walk_rays;
        if [x, y] == vpush_formats::NO_WALK_RAYS {
            anyhow::bail!(
                "{} was labelled with --no-walk: it has no ray-walk scores for the ranker",
                path.display()
            );
        }
        if [x, y] != walk_rays {
            anyhow::bail!(
                "{} has walk scores of {x} x {y} probe rays, but views.ranker.walk_rays is {} x {}: label again or set walk_rays = [{x}, {y}]",
                path.display(),
                walk_rays[0],
                walk_rays[1]
            );
        }
    }
    Ok(())
}

/// Runs `vpush train ranker`.
pub fn run(args: &RankerArgs) -> Result<()> {
    let config = VpushConfig::load(args.config.as_deref())?;
    let mut ranker_config: RankerConfig = config.views.ranker.clone();
    if let Some(epochs) = args.epochs {
        ranker_config.epochs = epochs;
    }
    if let Some(seed) = args.seed {
        ranker_config.seed = seed;
    }
    ranker_config.validate()?;
    let net_dir = model_dir(args.model.as_deref(), Shipped::ViewGain)?;
    // The network alone: a ranker already in the directory is not an input of the new one.
    let network = ViewGainPlanner::load_network(&net_dir).with_context(|| {
        format!(
            "cannot load the view-gain network from {}",
            net_dir.display()
        )
    })?;
    let files = dataset_files(&args.data, "vpgains")?;
    check_walk_rays(&files, ranker_config.walk_rays)?;
    let t0 = std::time::Instant::now();
    let data = load_view_gain_examples(&files, &config.camera, &config.map)?;
    let steps = ranker_steps(&data, &network)?;
    eprintln!(
        "loaded {} steps ({} labelled candidates) from {} file(s), with the network's predictions, in {:.1} s",
        data.len(),
        data.candidates(),
        files.len(),
        t0.elapsed().as_secs_f64()
    );
    let _claim = crate::output::claim_output(&args.out)?;
    let checkpoint = args.out.join("ranker-checkpoint");
    let log_path = args.out.join("ranker-log.csv");
    let best_path = args.out.join(BEST_WEIGHTS_FILE);
    let mut run = RankerRun {
        trainer: RankerTrainer::new(ranker_config.clone())?,
        steps: &steps,
        started: t0,
    };
    let epoch_files =
        EpochFiles::maximising(&checkpoint, &best_path, &log_path, LOG_HEADER, SCORE_COLUMN);
    let log = run_epochs(&mut run, &epoch_files, ranker_config.epochs, args.resume)?;
    write_epoch_curves(
        &log,
        &args.out.join("ranker-curves.png"),
        &[
            (1, "training loss"),
            (2, "validation loss"),
            (3, "validation Spearman of scores and true gains"),
            (
                SCORE_COLUMN,
                "validation share of the best gain the top candidate keeps",
            ),
        ],
    )?;
    // The best epoch by the validation steps, kept in the trainer's state (so also across resumed runs).
    let Some((best, best_epoch, _)) = run.trainer.best.clone() else {
        anyhow::bail!("no epoch finished; nothing to ship");
    };
    let validation = vpush_learn::validate_ranker(&best, &steps, ranker_config.temperature);
    let blind_network = network.clone().blind();
    let blind_steps = vpush_learn::validation_ranker_steps(&data, &blind_network)?;
    copy_network(&net_dir, &args.out)?;
    let manifest = RankerManifest {
        config: ranker_config.clone(),
        ranker: best.clone(),
        epoch: best_epoch,
        validation: validation.clone(),
        provenance: json!({
            "command": std::env::args().collect::<Vec<_>>().join(" "),
            "data": files.iter().map(|f| f.display().to_string()).collect::<Vec<_>>(),
            "network": net_dir.display().to_string(),
            "steps": data.len(),
            "candidates": data.candidates(),
            "epochs": run.trainer.epoch(),
            "validation_with_the_network_input_zeroed":
                vpush_learn::validate_ranker(&best, &blind_steps, ranker_config.temperature),
            "wall_s": t0.elapsed().as_secs_f64(),
            "git_rev": GIT_REV,
        }),
    };
    write_atomically(
        &args.out.join(RANKER_FILE),
        &serde_json::to_string(&manifest)?,
    )?;
    std::fs::remove_file(&best_path)
        .with_context(|| format!("cannot remove {}", best_path.display()))?;
    println!(
        "validation ({} steps): the top candidate keeps {:.3} of the best gain (mean per step {:.3}), Spearman {:.3}; epoch {best_epoch}",
        validation.steps, validation.chosen_share, validation.mean_step_share, validation.spearman
    );
    println!(
        "wrote {}: {RANKER_FILE}, {VIEW_GAIN_NET_FILE}, {VIEW_GAIN_MANIFEST_FILE}, ranker-checkpoint/, ranker-log.csv, ranker-curves.png",
        args.out.display()
    );
    Ok(())
}

/// Copies the network's files (and its dataset record, where there is one) into the ranker's directory, unless
/// it is the same directory.
fn copy_network(net_dir: &Path, out: &Path) -> Result<()> {
    let same = match (net_dir.canonicalize(), out.canonicalize()) {
        (Ok(a), Ok(b)) => a == b,
        _ => false,
    };
    if same {
        return Ok(());
    }
    for name in [VIEW_GAIN_MANIFEST_FILE, VIEW_GAIN_NET_FILE, "dataset.json"] {
        let from = net_dir.join(name);
        if from.is_file() {
            let bytes =
                std::fs::read(&from).with_context(|| format!("cannot read {}", from.display()))?;
            let to = out.join(name);
            vpush_core::write_atomically(&to, &bytes)
                .with_context(|| format!("cannot write {}", to.display()))?;
        }
    }
    Ok(())
}

/// The ranker through the shared epoch loop.
struct RankerRun<'a> {
    trainer: RankerTrainer,
    steps: &'a [RankerStep],
    started: std::time::Instant,
}

impl EpochTraining for RankerRun<'_> {
    fn epoch(&self) -> usize {
        self.trainer.epoch()
    }

    fn train_epoch(&mut self, bar: &indicatif::ProgressBar) -> Result<EpochOutcome> {
        let epoch = self.trainer.epoch() + 1;
        bar.set_message(format!("epoch {epoch}"));
        let (train_loss, val) = self.trainer.train_epoch(self.steps)?;
        Ok(EpochOutcome {
            row: format!(
                "{epoch},{train_loss:.5},{:.5},{:.5},{:.5},{:.5},{:.1}",
                val.loss,
                val.spearman,
                val.chosen_share,
                val.mean_step_share,
                self.started.elapsed().as_secs_f64()
            ),
            score: val.chosen_share,
            line: format!(
                "train loss {train_loss:.4}, validation loss {:.4}, Spearman {:.3}, the top candidate keeps {:.3}",
                val.loss, val.spearman, val.chosen_share
            ),
        })
    }

    fn save_weights(&self, path: &Path) -> Result<()> {
        let text = serde_json::to_string(self.trainer.ranker())?;
        write_atomically(path, &text)
    }

    fn save_state(&self, path: &Path) -> Result<()> {
        Ok(self.trainer.save_checkpoint(path)?)
    }

    fn load_state(&mut self, path: &Path) -> Result<()> {
        self.trainer = RankerTrainer::load_checkpoint(path)?;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use vpush_formats::{ViewGainHeader, ViewGainWriter, NO_WALK_RAYS};

    /// A label file with no steps whose header says its walk had `walk_rays` probe rays.
    fn label_file(name: &str, walk_rays: [u32; 2]) -> PathBuf {
        let path =
            std::env::temp_dir().join(format!("vpush-{}-{name}.vpgains", std::process::id()));
        let header = ViewGainHeader::new([3, 4, 5], [0, 1], serde_json::json!({}), "test")
            .with_walk_rays(walk_rays);
        let mut file = std::fs::File::create(&path).expect("create");
        ViewGainWriter::new(&mut file, header)
            .expect("header")
            .finish()
            .expect("finish");
        path
    }

    #[test]
    fn labels_of_other_walks_or_none_are_refused_by_name() {
        let (same, other, none) = (
            label_file("same", [96, 72]),
            label_file("other", [48, 36]),
            label_file("none", NO_WALK_RAYS),
        );
        assert!(check_walk_rays(std::slice::from_ref(&same), [96, 72]).is_ok());
        let other_error = format!(
            "{:#}",
            check_walk_rays(std::slice::from_ref(&other), [96, 72]).expect_err("refused")
        );
        assert!(other_error.contains("48 x 36"), "{other_error}");
        let none_error = format!(
            "{:#}",
            check_walk_rays(std::slice::from_ref(&none), [96, 72]).expect_err("refused")
        );
        assert!(none_error.contains("--no-walk"), "{none_error}");
        for path in [same, other, none] {
            let _ = std::fs::remove_file(path);
        }
    }
}
