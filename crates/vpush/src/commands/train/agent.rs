//! `vpush train agent`: TQC against the viewpoint environment, with a progress bar, a CSV log, learning-curve
//! pictures, checkpoints (agent, replay buffer, generators, unfinished episodes) and an exact `--resume`.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::Instant;
use vpush_env::ViewEnv;

use anyhow::{bail, Context, Result};
use clap::Args;
use serde::{Deserialize, Serialize};
use serde_json::json;
use vpush_core::generation::GenerationWriter;
use vpush_learn::{
    AgentTrainer, EpisodeSummary, LearnedManifest, UpdateStats, Vae, VaeEncoder, ACTOR_FILE,
    MANIFEST_FILE, VAE_FILE,
};

use vpush_plot::{curves_chart, Curve};

use crate::config::VpushConfig;
use crate::models::load_vae;
use crate::output::{claim_output, write_atomically};
use crate::ui::{progress_bar, say};
use crate::GIT_REV;

/// Arguments of `vpush train agent`.
#[derive(Debug, Args)]
pub struct AgentArgs {
    /// Environment steps in total (overrides `train.steps`).
    #[arg(long)]
    pub steps: Option<u64>,
    /// Environment workers (overrides `train.workers`).
    #[arg(long)]
    pub workers: Option<usize>,
    /// Seed of the weights, the exploration and the minibatches (overrides `train.seed`).
    #[arg(long, value_parser = crate::input::parse_seed, allow_hyphen_values = true)]
    pub seed: Option<u64>,
    /// Directory of the trained VAE (`vae.json` and `vae.safetensors`, as `vpush train vae` writes them).
    #[arg(long, default_value = "out/vae")]
    pub vae: PathBuf,
    /// TOML configuration over the embedded defaults (the shipped `models/paper` used `configs/train-agent-alpha0.toml`, `models/paper-alpha1` `configs/train-agent.toml`).
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Continue the run in `OUT/checkpoint` exactly where it stopped.
    #[arg(long)]
    pub resume: bool,
    /// Environment steps between checkpoints.
    #[arg(long, default_value_t = 10_000)]
    pub checkpoint_every: u64,
    /// Environment steps per log row.
    #[arg(long, default_value_t = 1_000)]
    pub log_every: u64,
    /// Output directory: `checkpoint/`, `log.csv`, `curves.png`, and the model (`learned.json`,
    /// `actor.safetensors`, `vae.safetensors`).
    #[arg(long, default_value = "out/agent")]
    pub out: PathBuf,
}

const LOG_HEADER: &str = "env_steps,updates,wall_s,env_steps_per_s,updates_per_s,episodes,mean_return,mean_entropy_reduction_pct,mean_final_entropy,mean_episode_steps,collisions_per_episode,critic_loss,actor_loss,entropy_coef\n";

/// What a log row averages over. Saved with every checkpoint generation, so that the first row after a
/// resume averages the same steps as in an uninterrupted run.
#[derive(Default, Serialize, Deserialize)]
struct Window {
    episodes: Vec<EpisodeSummary>,
    updates: Vec<UpdateStats>,
    /// Whether the window has begun (its start counts are set).
    open: bool,
    /// Wall time of the window before this process took it over, seconds.
    elapsed_before_s: f64,
    #[serde(skip)]
    started: Option<Instant>,
    updates_at_start: u64,
    env_steps_at_start: u64,
}

impl Window {
    fn elapsed_s(&self) -> f64 {
        self.elapsed_before_s + self.started.map_or(0.0, |t| t.elapsed().as_secs_f64())
    }
}

/// The files of a checkpoint generation besides the trainer's own.
impl Window {
    /// Opens the window at the trainer's present step, unless it is open.
    fn open_at(&mut self, trainer: &AgentTrainer) {
        if !self.open {
            self.open = true;
            self.started = Some(Instant::now());
            self.updates_at_start = trainer.agent().updates();
            self.env_steps_at_start = trainer.env_steps();
        }
    }
}

const GENERATION_WINDOW: &str = "window.json";
const GENERATION_RUN: &str = "run.json";

fn mean(values: impl Iterator<Item = f64>) -> f64 {
    let (mut sum, mut n) = (0.0, 0usize);
    for v in values {
        sum += v;
        n += 1;
    }
    if n == 0 {
        f64::NAN
    } else {
        sum / n as f64
    }
}

fn make_envs(config: &VpushConfig, vae: &Arc<Vae>, workers: usize) -> Result<Vec<ViewEnv>> {
    let setup = config.setup()?;
    (0..workers)
        .map(|_| -> Result<ViewEnv> {
            let mut env = ViewEnv::new(&setup);
            env.set_encoder(Box::new(VaeEncoder::new(vae.clone())?));
            Ok(env)
        })
        .collect()
}

/// The configuration with the command line's overrides, checked.
fn load_config(args: &AgentArgs) -> Result<VpushConfig> {
    let mut config = VpushConfig::load(args.config.as_deref())?;
    if let Some(steps) = args.steps {
        config.train.steps = steps;
    }
    if let Some(workers) = args.workers {
        config.train.workers = workers;
    }
    if let Some(seed) = args.seed {
        config.train.seed = seed;
    }
    config.validate()?;
    if args.checkpoint_every == 0 || args.log_every == 0 {
        bail!("--checkpoint-every and --log-every must be positive");
    }
    Ok(config)
}

/// Runs `vpush train agent`.
pub fn run(args: &AgentArgs) -> Result<()> {
    let mut config = load_config(args)?;
    let _claim = claim_output(&args.out)?;
    let vae = Arc::new(load_vae(&args.vae)?);
    let checkpoint = args.out.join("checkpoint");
    let log_path = args.out.join("log.csv");
    let t0 = Instant::now();
    let Resumed {
        mut trainer,
        mut log,
        mut window,
        wall_s: wall_before,
    } = if args.resume {
        resume(&checkpoint, &mut config, &vae)?
    } else {
        fresh(&config, &vae)?
    };
    let command = std::env::args().collect::<Vec<_>>().join(" ");
    let run_json = |wall_s: f64, steps: u64| {
        json!({
            "config": config,
            "vae": args.vae.display().to_string(),
            "git_rev": GIT_REV,
            "command": command,
            "wall_s_at_checkpoint": wall_s,
            "env_steps_at_checkpoint": steps,
        })
    };
    let bar = progress_bar(
        config.train.steps,
        "{elapsed_precise} [{bar:30}] {pos}/{len} steps, {per_sec}, eta {eta} {msg}",
    );
    bar.set_position(trainer.env_steps());
    if window.open {
        window.started = Some(Instant::now());
    }
    let mut next_log = (trainer.env_steps() / args.log_every + 1) * args.log_every;
    let mut next_checkpoint =
        (trainer.env_steps() / args.checkpoint_every + 1) * args.checkpoint_every;
    while !trainer.finished() {
        window.open_at(&trainer);
        let report = trainer.iterate()?;
        window.episodes.extend(report.episodes);
        window.updates.extend(report.updates);
        bar.set_position(trainer.env_steps());
        if trainer.env_steps() >= next_log {
            let row = log_row(&trainer, &window, wall_before + t0.elapsed().as_secs_f64());
            bar.set_message(row.1.clone());
            log.push_str(&row.0);
            window = Window::default();
            next_log += args.log_every;
        }
        if trainer.env_steps() >= next_checkpoint || trainer.finished() {
            let wall = wall_before + t0.elapsed().as_secs_f64();
            let run = serde_json::to_string_pretty(&run_json(wall, trainer.env_steps()))?;
            write_checkpoint(&trainer, &window, &log, &run, &checkpoint)?;
            // What the user sees also has the unfinished window's row when the run ends off the log grid;
            // the generation keeps the window open, so a continued run logs exactly what one run would.
            let mut shown = log.clone();
            if trainer.finished() && window.open && trainer.env_steps() > window.env_steps_at_start
            {
                shown.push_str(&log_row(&trainer, &window, wall).0);
            }
            write_atomically(&log_path, &shown)?;
            write_atomically(&args.out.join("run.json"), &run)?;
            write_curves(&shown, &args.out.join("curves.png"))?;
            say(
                &bar,
                format!(
                    "checkpoint at {} steps ({:.0} s)",
                    trainer.env_steps(),
                    wall
                ),
            );
            next_checkpoint += args.checkpoint_every;
        }
    }
    bar.finish_and_clear();
    let wall_s = wall_before + t0.elapsed().as_secs_f64();
    finish(args, &config, &trainer, &vae, (&command, wall_s))
}

/// Writes the deployable model and says what was trained.
fn finish(
    args: &AgentArgs,
    config: &VpushConfig,
    trainer: &AgentTrainer,
    vae: &Vae,
    (command, wall_s): (&str, f64),
) -> Result<()> {
    write_model(
        &args.out,
        trainer,
        vae,
        &args.vae,
        json!({
            "command": command,
            "seed": config.train.seed,
            "env_steps": trainer.env_steps(),
            "updates": trainer.agent().updates(),
            "wall_s": wall_s,
            "git_rev": GIT_REV,
            "config": config,
        }),
    )?;
    println!(
        "trained {} steps ({} updates) in {:.0} s; wrote {}: {MANIFEST_FILE}, {ACTOR_FILE}, {VAE_FILE}, log.csv, curves.png",
        trainer.env_steps(),
        trainer.agent().updates(),
        wall_s,
        args.out.display()
    );
    Ok(())
}

/// One checkpoint generation: the trainer (agent, replay, workers), the log, the open log window and the run.
fn write_checkpoint(
    trainer: &AgentTrainer,
    window: &Window,
    log: &str,
    run: &str,
    checkpoint: &Path,
) -> Result<()> {
    let generation = GenerationWriter::begin(checkpoint, trainer.env_steps())?;
    trainer.save_checkpoint(generation.dir())?;
    write_atomically(&generation.dir().join(crate::checkpoint::LOG), log)?;
    let mut saved_window = serde_json::to_value(window)?;
    saved_window["elapsed_before_s"] = window.elapsed_s().into();
    write_atomically(
        &generation.dir().join(GENERATION_WINDOW),
        &saved_window.to_string(),
    )?;
    write_atomically(&generation.dir().join(GENERATION_RUN), run)?;
    generation.commit()?;
    Ok(())
}

fn log_row(trainer: &AgentTrainer, window: &Window, wall_s: f64) -> (String, String) {
    let elapsed = window.elapsed_s();
    let updates = trainer.agent().updates() - window.updates_at_start;
    let env_steps = trainer.env_steps() - window.env_steps_at_start;
    let e = &window.episodes;
    let u = &window.updates;
    let ret = mean(e.iter().map(|x| f64::from(x.episode_return)));
    let red = mean(e.iter().map(|x| f64::from(x.entropy_reduction_pct())));
    let mut row = String::new();
    let _ = writeln!(
        row,
        "{},{},{:.1},{:.2},{:.2},{},{:.4},{:.3},{:.4},{:.2},{:.3},{:.5},{:.4},{:.5}",
        trainer.env_steps(),
        trainer.agent().updates(),
        wall_s,
        env_steps as f64 / elapsed,
        updates as f64 / elapsed,
        e.len(),
        ret,
        red,
        mean(e.iter().map(|x| f64::from(x.entropy_final))),
        mean(e.iter().map(|x| x.steps as f64)),
        mean(e.iter().map(|x| x.collisions as f64)),
        mean(u.iter().map(|x| f64::from(x.critic_loss))),
        mean(u.iter().map(|x| f64::from(x.actor_loss))),
        trainer.agent().entropy_coef(),
    );
    let message = format!(
        "return {ret:.2}, h(M) reduction {red:.1} %, {:.1} updates/s",
        updates as f64 / elapsed
    );
    (row, message)
}

/// A run continued from its newest complete checkpoint generation.
/// Where a run starts: the trainer, the log and the open log window, and the wall time already spent.
struct Resumed {
    trainer: AgentTrainer,
    log: String,
    window: Window,
    wall_s: f64,
}

/// A run from the start: new agent and workers, an empty log.
fn fresh(config: &VpushConfig, vae: &Arc<Vae>) -> Result<Resumed> {
    let envs = make_envs(config, vae, config.train.workers)?;
    Ok(Resumed {
        trainer: AgentTrainer::new(config.train.clone(), envs)?,
        log: LOG_HEADER.to_string(),
        window: Window::default(),
        wall_s: 0.0,
    })
}

/// Finds the newest complete generation in `checkpoint` (saying which newer ones were skipped and why) and
/// restores the trainer, the log and the open log window from it; `config` becomes the saved run's, with the
/// requested total steps.
fn resume(checkpoint: &Path, config: &mut VpushConfig, vae: &Arc<Vae>) -> Result<Resumed> {
    let generation = crate::checkpoint::resume_from(checkpoint)?;
    let dir = &generation.dir;
    let saved: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join(GENERATION_RUN))?)
            .with_context(|| format!("{}: malformed {GENERATION_RUN}", dir.display()))?;
    let config_saved: VpushConfig = serde_json::from_value(saved["config"].clone())
        .with_context(|| format!("{}: {GENERATION_RUN} holds no valid config", dir.display()))?;
    config_saved.validate()?;
    if config_saved.train.steps != config.train.steps {
        eprintln!(
            "continuing to {} steps (the interrupted run aimed at {})",
            config.train.steps, config_saved.train.steps
        );
    }
    let steps = config.train.steps;
    *config = config_saved;
    config.train.steps = steps;
    let mut trainer = AgentTrainer::resume(dir, make_envs(config, vae, config.train.workers)?)?;
    trainer.set_total_steps(config.train.steps);
    let log = std::fs::read_to_string(dir.join(crate::checkpoint::LOG))?;
    let window: Window =
        serde_json::from_str(&std::fs::read_to_string(dir.join(GENERATION_WINDOW))?)
            .with_context(|| format!("{}: malformed {GENERATION_WINDOW}", dir.display()))?;
    eprintln!(
        "resumed at {} environment steps from {}",
        trainer.env_steps(),
        dir.display()
    );
    Ok(Resumed {
        trainer,
        log,
        window,
        wall_s: saved["wall_s_at_checkpoint"].as_f64().unwrap_or(0.0),
    })
}

/// Learning curves from the log: mean episode return and entropy reduction against environment steps.
fn write_curves(log: &str, path: &Path) -> Result<()> {
    let rows: Vec<Vec<f64>> = log
        .lines()
        .skip(1)
        .map(|l| {
            l.split(',')
                .map(|v| v.parse().unwrap_or(f64::NAN))
                .collect()
        })
        .filter(|r: &Vec<f64>| r.len() >= 8)
        .collect();
    let column = |k: usize| rows.iter().map(|r| (r[0], r[k])).collect::<Vec<_>>();
    let curves = [
        Curve {
            title: "mean episode return",
            points: column(6),
        },
        Curve {
            title: "entropy reduction relative to 3P [%]",
            points: column(7),
        },
    ];
    curves_chart(path, "environment steps", &curves)?;
    Ok(())
}

/// Writes the deployable model: the actor's weights, the VAE's weights and the manifest.
fn write_model(
    out: &Path,
    trainer: &AgentTrainer,
    vae: &Vae,
    vae_dir: &Path,
    provenance: serde_json::Value,
) -> Result<()> {
    trainer.agent().actor().save(&out.join(ACTOR_FILE))?;
    vae.save(&out.join(VAE_FILE))?;
    let vae_meta: serde_json::Value = std::fs::read_to_string(vae_dir.join("vae.json"))
        .ok()
        .and_then(|t| serde_json::from_str(&t).ok())
        .unwrap_or(serde_json::Value::Null);
    let manifest = LearnedManifest {
        vae: vae.config().clone(),
        actor_hidden: trainer.agent().config().hidden.clone(),
        provenance: json!({"agent": provenance, "vae": vae_meta}),
    };
    write_atomically(
        &out.join(MANIFEST_FILE),
        &serde_json::to_string_pretty(&manifest)?,
    )
}
