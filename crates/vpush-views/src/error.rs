//! The errors of viewpoint planning.

use thiserror::Error;

/// What can go wrong sampling candidates, scoring views or planning the next one.
#[derive(Debug, Error)]
pub enum PlanError {
    /// A setting is out of its range; the error names it by its TOML path.
    #[error(transparent)]
    Setting(#[from] vpush_core::SettingError),
    /// A planner name nobody knows.
    #[error("unknown planner '{name}'; known: {known}")]
    UnknownPlanner {
        /// The name asked for.
        name: String,
        /// The names there are.
        known: String,
    },
    /// The action space holds no pose the arm can take as a viewpoint.
    #[error("no reachable candidate view in the action space")]
    NoCandidates,
    /// Every candidate was visited, or there were none to choose from.
    #[error("planner: {0}")]
    Exhausted(&'static str),
    /// A planner failed (a learned one's model, for example).
    #[error("planner: {0}")]
    Planner(String),
    /// From the environment.
    #[error(transparent)]
    Env(#[from] vpush_env::EnvError),
    /// From the map.
    #[error(transparent)]
    Map(#[from] vpush_map::MapError),
    /// From the simulator (an invalid camera pose).
    #[error(transparent)]
    Sim(#[from] vpush_sim::SimError),
}
