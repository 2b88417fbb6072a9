//! The one harness of every paired evaluation: each scene is made once from its seed and every method runs on
//! it, scenes in parallel; results come back in seed order whatever the thread count.

use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use vpush_env::{EpisodeEvent, Setup};
use vpush_push::PushRecord;
use vpush_sim::Scene;

use crate::stats::{paired_t_test, PairedT};
use crate::EvalError;

/// Where the scenes come from and who hears of progress.
pub struct Harness<'a> {
    /// The world every method runs in.
    pub setup: &'a Setup,
    /// The scene of a seed (sampled by the setup, or read from somewhere else).
    pub scene_for: &'a (dyn Fn(u64) -> Result<Scene, EvalError> + Sync),
    /// Called after each scene (for a progress bar).
    pub on_scene_done: &'a (dyn Fn() + Sync),
    /// Given every episode as it happened, when episodes are recorded (`None`: they are not, and the
    /// environments keep no images).
    pub record: Option<&'a EpisodeSink<'a>>,
}

/// An episode as it happened: what a recording of it needs.
pub struct RecordedEpisode<'a> {
    /// The method: a planner's name, or a push scorer's with its push length (`random@0.05`).
    pub method: String,
    /// The scene's seed.
    pub seed: u64,
    /// The views and scene changes, in order.
    pub events: Vec<EpisodeEvent>,
    /// The pushes, in the order of the scene changes.
    pub pushes: &'a [PushRecord],
    /// h(M) of the episode's final map: what the events integrated in order must give again.
    pub entropy_final: f32,
}

/// Where recorded episodes go.
pub type EpisodeSink<'a> = dyn Fn(RecordedEpisode<'_>) -> Result<(), EvalError> + Sync + 'a;

/// Hands the episode `env` just ran to the harness's recorder, if there is one.
pub(crate) fn record_episode(
    harness: &Harness<'_>,
    env: &mut vpush_env::ViewEnv,
    method: &str,
    seed: u64,
    pushes: &[PushRecord],
    entropy_final: f32,
) -> Result<(), EvalError> {
    let Some(sink) = harness.record else {
        return Ok(());
    };
    sink(RecordedEpisode {
        method: method.to_string(),
        seed,
        events: env.take_events(),
        pushes,
        entropy_final,
    })
}

impl<'a> Harness<'a> {
    /// Runs `per_scene` on the scene of every seed, scenes in parallel; the results in seed order.
    pub fn run_scenes<T, F>(&self, seeds: &[u64], per_scene: F) -> Result<Vec<T>, EvalError>
    where
        T: Send,
        F: Fn(u64, &Scene) -> Result<T, EvalError> + Sync,
    {
        seeds
            .par_iter()
            .map(|&seed| {
                let scene = (self.scene_for)(seed)?;
                let out = per_scene(seed, &scene)?;
                (self.on_scene_done)();
                Ok(out)
            })
            .collect()
    }
}

/// A paired comparison of two methods.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PairComparison {
    /// First method.
    pub a: String,
    /// Second method.
    pub b: String,
    /// The test of a - b.
    pub test: Option<PairedT>,
}

/// Every pair `(i, j)` with `i < j` of `methods`, named by `name`, tested on the per-scene values of `pick`.
pub(crate) fn all_pairs<M>(
    methods: &[M],
    name: impl Fn(&M) -> String,
    pick: impl Fn(&M) -> &[f64],
) -> Vec<PairComparison> {
    let mut out = Vec::new();
    for i in 0..methods.len() {
        for j in i + 1..methods.len() {
            out.push(PairComparison {
                a: name(&methods[i]),
                b: name(&methods[j]),
                test: paired_t_test(pick(&methods[i]), pick(&methods[j])),
            });
        }
    }
    out
}
