//! Training the TQC agent against the viewpoint environment with several environment workers.
//!
//! Each iteration steps every worker once while the learner does its gradient updates on the transitions
//! gathered so far (`rayon::join`), both sides on one pool: a thread whose side has no work left steals the
//! other's (the updates' products, the workers' steps and their renders), so no core idles while the other
//! works. On two cores the updates are the longer side (two updates of 18 to 20 ms against four steps of some
//! 6 ms), and a run with the two sides on pools of their own (the updates on one thread, the workers on the
//! others) trained at 107 to 112 steps/s where one pool trains at 130 to 134 (docs/performance.md). The
//! schedule is fixed (the actions of an iteration come from the actor as it was before that iteration's
//! updates), and neither side's arithmetic depends on which thread runs it, which makes a run a pure function
//! of its seed. A checkpoint stores the agent, the replay buffer, the generators and, per worker, the scene seed
//! and the actions of its unfinished episode; resuming replays those actions on the same scene, which restores
//! the environment exactly, so a resumed run continues bit for bit.

use std::path::Path;
use vpush_core::setting::check;
use vpush_env::{ViewEnv, OBSERVATION_LEN};

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::noise::{rng_from_state, rng_state};
use crate::{LearnError, ReplayBuffer, Tqc, TqcConfig, UpdateStats};

/// Actions are the environment's 5D normalised viewpoint.
pub const ACTION_LEN: usize = 5;

/// How the agent is trained.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct AgentTrainConfig {
    /// The agent.
    pub tqc: TqcConfig,
    /// Environment steps in total.
    pub steps: u64,
    /// Environment workers, stepped in parallel.
    pub workers: usize,
    /// Uniform random actions before the actor acts (and before the first update).
    pub learning_starts: u64,
    /// Environment steps per gradient update (1 is sb3's default; 2 halves the update cost on two cores).
    pub steps_per_update: u64,
    /// Scene seed of the first training episode; episode k of worker w uses `scene_seed_start + k * workers
    /// + w`. Keep it below the evaluation's seeds (1000000 and up).
    pub scene_seed_start: u64,
    /// Seed of the weights, the exploration noise and the minibatches.
    pub seed: u64,
}

impl Default for AgentTrainConfig {
    fn default() -> Self {
        Self {
            tqc: TqcConfig::default(),
            steps: 150_000,
            workers: 4,
            learning_starts: 1_000,
            steps_per_update: 2,
            scene_seed_start: 0,
            seed: 0,
        }
    }
}

/// The first scene seed of the evaluation, which training must stay below.
pub const EVALUATION_SEED_START: u64 = 1_000_000;

impl AgentTrainConfig {
    /// Checks the ranges.
    pub fn validate(&self) -> Result<(), LearnError> {
        self.tqc.validate()?;
        check("train.steps", self.steps, 1, 1_000_000_000)?;
        check("train.workers", self.workers, 1, 256)?;
        check(
            "train.learning_starts",
            self.learning_starts,
            0,
            1_000_000_000,
        )?;
        check(
            "train.steps_per_update",
            self.steps_per_update,
            1,
            1_000_000,
        )?;
        // Every episode's seed is scene_seed_start + k * workers + w: at most `steps` episodes in all.
        if self
            .scene_seed_start
            .checked_add(self.steps.saturating_mul(self.workers as u64))
            .is_none()
        {
            return Err(LearnError::InvalidConfig(format!(
                "train.scene_seed_start = {} leaves no room for the {} steps' scene seeds below 2^64",
                self.scene_seed_start, self.steps
            )));
        }
        Ok(())
    }
}

/// One finished episode.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct EpisodeSummary {
    /// Its scene seed.
    pub scene_seed: u64,
    /// Environment steps done when it ended.
    pub env_steps: u64,
    /// Sum of rewards.
    pub episode_return: f32,
    /// Steps.
    pub steps: usize,
    /// h(M) after 3P.
    pub entropy_3p: f32,
    /// h(M) at the end.
    pub entropy_final: f32,
    /// Steps refused as collisions or unreachable.
    pub collisions: usize,
}

impl EpisodeSummary {
    /// Entropy reduction relative to 3P, percent.
    pub fn entropy_reduction_pct(&self) -> f32 {
        if self.entropy_3p > 0.0 {
            100.0 * (self.entropy_3p - self.entropy_final) / self.entropy_3p
        } else {
            0.0
        }
    }
}

/// What one iteration did.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct IterationReport {
    /// Episodes that ended.
    pub episodes: Vec<EpisodeSummary>,
    /// Stats of each gradient update.
    pub updates: Vec<UpdateStats>,
    /// The actions taken, worker by worker (for reproducibility checks).
    pub actions: Vec<[f32; ACTION_LEN]>,
}

struct Worker {
    env: ViewEnv,
    obs: [f32; OBSERVATION_LEN],
    episodes: u64,
    scene_seed: u64,
    actions: Vec<[f32; ACTION_LEN]>,
    episode_return: f32,
    collisions: usize,
}

/// The saved state of a worker.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
struct WorkerState {
    episodes: u64,
    actions: Vec<[f32; ACTION_LEN]>,
    episode_return: f32,
    collisions: usize,
}

/// A generator's state in JSON.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
struct RngState {
    seed: [u8; 32],
    stream: u64,
    word_pos: String,
}

impl RngState {
    fn of(rng: &ChaCha8Rng) -> Self {
        let (seed, stream, pos) = rng_state(rng);
        Self {
            seed,
            stream,
            word_pos: pos.to_string(),
        }
    }

    fn restore(&self, path: &Path) -> Result<ChaCha8Rng, LearnError> {
        let pos: u128 = self
            .word_pos
            .parse()
            .map_err(|_| LearnError::checkpoint(path, "malformed generator position"))?;
        Ok(rng_from_state(self.seed, self.stream, pos))
    }
}

/// The trainer's own state in a checkpoint (`trainer.json`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
struct TrainerState {
    config: AgentTrainConfig,
    env_steps: u64,
    explore_rng: RngState,
    sample_rng: RngState,
    workers: Vec<WorkerState>,
}

/// The agent, its replay buffer and the environment workers.
pub struct AgentTrainer {
    config: AgentTrainConfig,
    agent: Tqc,
    buffer: ReplayBuffer,
    workers: Vec<Worker>,
    explore_rng: ChaCha8Rng,
    sample_rng: ChaCha8Rng,
    env_steps: u64,
}

fn scene_seed(config: &AgentTrainConfig, worker: usize, episode: u64) -> u64 {
    config.scene_seed_start + episode * config.workers as u64 + worker as u64
}

impl AgentTrainer {
    /// A fresh run over `envs` (one per worker; each samples its scenes by seed through its setup, see
    /// [`ViewEnv::reset_seed`], and carries the map encoder the agent will be deployed with).
    pub fn new(config: AgentTrainConfig, envs: Vec<ViewEnv>) -> Result<Self, LearnError> {
        config.validate()?;
        if envs.len() != config.workers {
            return Err(LearnError::InvalidConfig(format!(
                "{} environments for {} workers",
                envs.len(),
                config.workers
            )));
        }
        let last_seed = scene_seed(&config, config.workers, config.steps);
        if config.scene_seed_start < EVALUATION_SEED_START && last_seed >= EVALUATION_SEED_START {
            return Err(LearnError::InvalidConfig(format!(
                "training scene seeds would reach {last_seed}, into the evaluation's seeds"
            )));
        }
        let agent = Tqc::new(config.tqc.clone(), OBSERVATION_LEN, ACTION_LEN, config.seed)?;
        let buffer = ReplayBuffer::new(config.tqc.buffer, OBSERVATION_LEN, ACTION_LEN)?;
        let mut workers = envs
            .into_iter()
            .map(|env| Worker {
                env,
                obs: [0.0; OBSERVATION_LEN],
                episodes: 0,
                scene_seed: 0,
                actions: Vec::new(),
                episode_return: 0.0,
                collisions: 0,
            })
            .collect::<Vec<_>>();
        workers
            .par_iter_mut()
            .enumerate()
            .try_for_each(|(w, worker)| worker.start_episode(&config, w))?;
        Ok(Self {
            explore_rng: ChaCha8Rng::seed_from_u64(config.seed ^ 0xE4_91_0E),
            sample_rng: ChaCha8Rng::seed_from_u64(config.seed ^ 0x5A_4D_1E),
            config,
            agent,
            buffer,
            workers,
            env_steps: 0,
        })
    }

    /// The configuration.
    pub fn config(&self) -> &AgentTrainConfig {
        &self.config
    }

    /// The agent.
    pub fn agent(&self) -> &Tqc {
        &self.agent
    }

    /// Environment steps done.
    pub fn env_steps(&self) -> u64 {
        self.env_steps
    }

    /// Changes the number of steps to train for (a resumed run may go further than the interrupted one aimed).
    pub fn set_total_steps(&mut self, steps: u64) {
        self.config.steps = steps;
    }

    /// Whether every step has been taken.
    pub fn finished(&self) -> bool {
        self.env_steps >= self.config.steps
    }

    fn updates_due(&self) -> u64 {
        if self.env_steps < self.config.learning_starts || self.buffer.is_empty() {
            return 0;
        }
        let due = (self.env_steps - self.config.learning_starts) / self.config.steps_per_update + 1;
        due.saturating_sub(self.agent.updates())
    }

    /// One step of every worker, with the due gradient updates alongside.
    pub fn iterate(&mut self) -> Result<IterationReport, LearnError> {
        let w = self.workers.len();
        let obs: Vec<f32> = self.workers.iter().flat_map(|k| k.obs).collect();
        let flat = if self.env_steps < self.config.learning_starts {
            (0..w * ACTION_LEN)
                .map(|_| self.explore_rng.random_range(-1.0f32..=1.0))
                .collect()
        } else {
            self.agent
                .actor()
                .act_stochastic(&obs, &mut self.explore_rng)?
        };
        let actions: Vec<[f32; ACTION_LEN]> = flat
            .chunks_exact(ACTION_LEN)
            .map(|c| std::array::from_fn(|i| c[i].clamp(-1.0, 1.0)))
            .collect();
        let due = self.updates_due();
        let Self {
            config,
            agent,
            buffer,
            workers,
            sample_rng,
            ..
        } = self;
        let (stepped, updates) = rayon::join(
            || {
                workers
                    .par_iter_mut()
                    .zip(&actions)
                    .enumerate()
                    .map(|(k, (worker, action))| worker.step(config, k, action))
                    .collect::<Result<Vec<_>, LearnError>>()
            },
            || {
                (0..due)
                    .map(|_| {
                        let batch = buffer.sample(config.tqc.batch, sample_rng)?;
                        agent.update(&batch)
                    })
                    .collect::<Result<Vec<_>, LearnError>>()
            },
        );
        let (stepped, updates) = (stepped?, updates?);
        let mut report = IterationReport {
            updates,
            actions: actions.clone(),
            ..IterationReport::default()
        };
        for (k, (transition, ended)) in stepped.into_iter().enumerate() {
            let action = &actions[k];
            self.buffer.push(
                &transition.obs,
                action,
                transition.reward,
                &transition.next_obs,
                transition.terminated,
            )?;
            if let Some(mut summary) = ended {
                summary.env_steps = self.env_steps + k as u64 + 1;
                report.episodes.push(summary);
            }
        }
        self.env_steps += w as u64;
        Ok(report)
    }

    /// Writes `agent.safetensors`, `replay.safetensors` and `trainer.json` into `dir`.
    pub fn save_checkpoint(&self, dir: &Path) -> Result<(), LearnError> {
        std::fs::create_dir_all(dir).map_err(|e| LearnError::io(dir, e))?;
        self.agent.save(&dir.join("agent.safetensors"))?;
        self.buffer.save(&dir.join("replay.safetensors"))?;
        let state = TrainerState {
            config: self.config.clone(),
            env_steps: self.env_steps,
            explore_rng: RngState::of(&self.explore_rng),
            sample_rng: RngState::of(&self.sample_rng),
            workers: self
                .workers
                .iter()
                .map(|k| WorkerState {
                    episodes: k.episodes,
                    actions: k.actions.clone(),
                    episode_return: k.episode_return,
                    collisions: k.collisions,
                })
                .collect(),
        };
        let path = dir.join("trainer.json");
        let text =
            serde_json::to_string_pretty(&state).map_err(|e| LearnError::checkpoint(&path, e))?;
        let partial = path.with_extension("partial");
        std::fs::write(&partial, text).map_err(|e| LearnError::io(&partial, e))?;
        std::fs::rename(&partial, &path).map_err(|e| LearnError::io(&path, e))
    }

    /// Continues the run saved in `dir` with fresh environments (configured as the saved run's were).
    pub fn resume(dir: &Path, envs: Vec<ViewEnv>) -> Result<Self, LearnError> {
        let path = dir.join("trainer.json");
        let text = std::fs::read_to_string(&path).map_err(|e| LearnError::io(&path, e))?;
        let state: TrainerState =
            serde_json::from_str(&text).map_err(|e| LearnError::checkpoint(&path, e))?;
        if envs.len() != state.workers.len() {
            return Err(LearnError::checkpoint(
                &path,
                format!(
                    "{} workers saved, {} environments given",
                    state.workers.len(),
                    envs.len()
                ),
            ));
        }
        let config = state.config.clone();
        let mut agent = Tqc::new(config.tqc.clone(), OBSERVATION_LEN, ACTION_LEN, config.seed)?;
        agent.load(&dir.join("agent.safetensors"))?;
        let buffer = ReplayBuffer::load(&dir.join("replay.safetensors"))?;
        let mut workers = envs
            .into_iter()
            .zip(&state.workers)
            .map(|(env, saved)| Worker {
                env,
                obs: [0.0; OBSERVATION_LEN],
                episodes: saved.episodes,
                scene_seed: 0,
                actions: Vec::new(),
                episode_return: saved.episode_return,
                collisions: saved.collisions,
            })
            .collect::<Vec<_>>();
        workers
            .par_iter_mut()
            .zip(&state.workers)
            .enumerate()
            .try_for_each(|(w, (worker, saved))| -> Result<(), LearnError> {
                worker.start_episode(&config, w)?;
                for action in &saved.actions {
                    let result = worker.env.step(action)?;
                    worker.obs = result.observation;
                    worker.actions.push(*action);
                }
                // The replayed steps' rewards are already in the saved return.
                worker.episode_return = saved.episode_return;
                worker.collisions = saved.collisions;
                Ok(())
            })?;
        Ok(Self {
            explore_rng: state.explore_rng.restore(&path)?,
            sample_rng: state.sample_rng.restore(&path)?,
            config,
            agent,
            buffer,
            workers,
            env_steps: state.env_steps,
        })
    }
}

/// A stepped transition.
struct Transition {
    obs: [f32; OBSERVATION_LEN],
    next_obs: [f32; OBSERVATION_LEN],
    reward: f32,
    terminated: bool,
}

impl Worker {
    fn start_episode(&mut self, config: &AgentTrainConfig, w: usize) -> Result<(), LearnError> {
        self.scene_seed = scene_seed(config, w, self.episodes);
        self.obs = self.env.reset_seed(self.scene_seed)?;
        self.actions.clear();
        self.episode_return = 0.0;
        self.collisions = 0;
        Ok(())
    }

    fn step(
        &mut self,
        config: &AgentTrainConfig,
        w: usize,
        action: &[f32; ACTION_LEN],
    ) -> Result<(Transition, Option<EpisodeSummary>), LearnError> {
        let result = self.env.step(action)?;
        self.actions.push(*action);
        self.episode_return += result.reward;
        if result.info.collision {
            self.collisions += 1;
        }
        let transition = Transition {
            obs: self.obs,
            next_obs: result.observation,
            reward: result.reward,
            terminated: result.terminated,
        };
        self.obs = result.observation;
        if !(result.terminated || result.truncated) {
            return Ok((transition, None));
        }
        let summary = EpisodeSummary {
            scene_seed: self.scene_seed,
            env_steps: 0,
            episode_return: self.episode_return,
            steps: result.info.steps,
            entropy_3p: self.env.entropy_3p().unwrap_or(0.0),
            entropy_final: result.info.entropy,
            collisions: self.collisions,
        };
        self.episodes += 1;
        self.start_episode(config, w)?;
        Ok((transition, Some(summary)))
    }
}
