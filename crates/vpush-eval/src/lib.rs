//! # vpush-eval: fair comparisons
//!
//! One harness ([`Harness`]) runs every method on the same scenes in parallel, each scene from the same
//! [`vpush_env::Setup`]. On it, the comparison of viewpoint planners (the paper's Table I, [`evaluate_views`])
//! and of push scorers after a viewpoint planner (Table II, [`evaluate_pushes`]), summarised with standard
//! errors and paired t-tests ([`stats`]). Results and their timings are separate values
//! ([`ViewsReport`] beside [`ViewsTimings`], [`PushesReport`] beside [`PushesTimings`]), so two runs of the same
//! inputs give reports equal with `==`.

#![warn(missing_docs)]

mod accuracy;
mod error;
mod harness;
mod pushes;
pub mod stats;
mod views;

pub use accuracy::{map_accuracy, MapAccuracy, ReliabilityBin, CALIBRATION_BINS};
pub use error::EvalError;
pub use harness::{Harness, PairComparison};
pub use pushes::{
    evaluate_pushes, PushMethodSummary, PushMethodTimings, PushesReport, PushesSetup,
    PushesTimings, ScorerFactory, ViewPlannerFactory,
};
pub use views::{
    evaluate_views, EvalConfig, MethodSummary, MethodTimings, PlannerFactory, ViewsReport,
    ViewsTimings,
};
