//! The paper's action selection: viewpoint planning until the planner stops; then, while the last push reduced
//! h(M) by more than tau_push, push (the scorer's choice among the proposals) and plan views again; stop at
//! once when an object drops.

use std::time::{Duration, Instant};

use serde::{Deserialize, Serialize};
use vpush_core::setting::check;
use vpush_env::{EnvError, MapAccuracy, MoveOutcome, ViewEnv};
use vpush_sim::Scene;
use vpush_views::{
    run_views, sample_candidates, EpisodeOutcome, EpisodeTimings, GainConfig, ViewpointPlanner,
};

use crate::{
    executable_pushes, plan_push_approach, propose_pushes, push_in_env, with_shorter_pushes,
    PushArmConfig, PushConfig, PushContext, PushError, PushOutcome, PushProposal,
    PushProposalConfig, PushScorer,
};

/// How the pipeline runs.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PipelineConfig {
    /// Keep pushing while the last push (with the views after it) reduced h(M) by more than this.
    pub tau_push: f32,
    /// Pushes at most.
    pub max_pushes: usize,
    /// Views per viewpoint phase for planners that do not stop by themselves.
    pub views: usize,
    /// Candidate views sampled per phase.
    pub candidates: usize,
    /// Push proposals.
    pub proposals: PushProposalConfig,
    /// The pusher.
    pub push: PushConfig,
    /// How the arm holds the gripper for a push, and whether proposals are checked against the arm.
    pub arm: PushArmConfig,
    /// After a push, forget the map's cells of the object pushed (they become unknown), so that the views
    /// after it map where the object is now rather than keep where it was. Off by default: the published
    /// push evaluations ran without it.
    pub forget_pushed: bool,
}

impl Default for PipelineConfig {
    fn default() -> Self {
        Self {
            tau_push: 0.01,
            max_pushes: 10,
            views: 5,
            candidates: 128,
            proposals: PushProposalConfig::default(),
            push: PushConfig::default(),
            arm: PushArmConfig::default(),
            forget_pushed: false,
        }
    }
}

impl PipelineConfig {
    /// Checks every value.
    pub fn validate(&self) -> Result<(), PushError> {
        check("push.pipeline.tau_push", self.tau_push, 0.0, 1.0)?;
        check("push.pipeline.max_pushes", self.max_pushes, 0, 1000)?;
        check("push.pipeline.views", self.views, 1, 1000)?;
        check("push.pipeline.candidates", self.candidates, 1, 4096)?;
        self.proposals.validate()?;
        self.push.validate()?;
        check(
            "push.pipeline.arm.tip_height_m",
            self.arm.tip_height_m,
            0.0,
            0.5,
        )?;
        check(
            "push.pipeline.arm.pitch_deg",
            self.arm.pitch_deg,
            -90.0,
            90.0,
        )?;
        Ok(())
    }
}

/// One executed push.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PushRecord {
    /// The chosen proposal.
    pub proposal: PushProposal,
    /// Proposals it was chosen from.
    pub proposals: usize,
    /// What physics did.
    pub outcome: PushOutcome,
    /// h(M) before the push.
    pub entropy_before: f32,
    /// h(M) after the push and the views that followed it.
    pub entropy_after: f32,
    /// Proposals the arm could execute (what the scorer chose from).
    pub executable: usize,
    /// Joint-space length of the arm's approach to the push, radians (None with the arm check off).
    pub approach_rad: Option<f64>,
}

/// One scene through the pipeline.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PipelineOutcome {
    /// The viewpoint phases (the first, then one after each push).
    pub views: EpisodeOutcome,
    /// h(M) after the first viewpoint phase (what push reductions are measured from).
    pub entropy_after_views: f32,
    /// The map's accuracy then, against the scene before any push (the end's is `views.final_accuracy()`,
    /// against the scene after the pushes).
    pub accuracy_after_views: MapAccuracy,
    /// How much the pushes changed the scene: the share of the cells occupied before or after whose true
    /// occupancy changed ([`vpush_env::TrueMap::occupancy_change`]).
    pub truth_change: f64,
    /// Every push, in order.
    pub pushes: Vec<PushRecord>,
    /// The pipeline stopped because an object dropped.
    pub dropped: bool,
    /// Distance each object's centre moved in the board plane (x, y) between the start and the end of the
    /// pipeline, metres: how far the arrangement was disturbed. Height is left out so that an object pushed off
    /// the board (a drop, reported apart) counts for how far it was pushed, not for its fall through the
    /// floorless world.
    pub displacement_m: Vec<f32>,
}

impl PipelineOutcome {
    /// Entropy reduction by pushing, relative to the map after viewpoint planning, percent.
    pub fn push_entropy_reduction_pct(&self) -> f64 {
        if self.entropy_after_views <= 0.0 {
            return 0.0;
        }
        100.0 * f64::from(self.entropy_after_views - self.views.entropy_final)
            / f64::from(self.entropy_after_views)
    }
}

/// How long one scene's pipeline took, beside its [`PipelineOutcome`].
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct PipelineTimings {
    /// Every viewpoint planning step of every phase.
    pub views: EpisodeTimings,
    /// Wall time of each push decision (proposals, the arm check, the scorer's choice; not the arm's motion
    /// planning), milliseconds, one per decision that ended in a push.
    pub decision_ms: Vec<f64>,
}

/// One viewpoint phase of the pipeline from where the environment is: candidates sampled anew (seeded by the
/// episode's seed and `phase`), then the planner until it stops (or `config.views` views for a planner that does
/// not stop by itself). The views are appended to `views`.
pub fn run_view_phase(
    env: &mut ViewEnv,
    planner: &mut dyn ViewpointPlanner,
    views: &mut EpisodeOutcome,
    timings: &mut EpisodeTimings,
    phase: u64,
    config: &PipelineConfig,
    gain: &GainConfig,
) -> Result<(), PushError> {
    let arm = env.arm().ok_or(EnvError::State("no arm after reset"))?;
    let candidates = sample_candidates(
        config.candidates,
        views.seed.wrapping_add(phase << 32),
        env.action_space(),
        env.setup().camera(),
        gain,
        arm,
    )?;
    let count = if planner.stops_itself() {
        env.termination().max_steps
    } else {
        config.views
    };
    Ok(run_views(env, planner, &candidates, count, views, timings)?)
}

/// The start of the pipeline on `scene` (episode seed `seed`): reset, the 3P views, and the first viewpoint
/// phase. What push labels are measured after, and where a push scorer is first asked.
pub fn run_first_views(
    env: &mut ViewEnv,
    scene: &Scene,
    seed: u64,
    planner: &mut dyn ViewpointPlanner,
    config: &PipelineConfig,
    gain: &GainConfig,
) -> Result<(EpisodeOutcome, EpisodeTimings), PushError> {
    env.reset(scene, seed)?;
    planner.reset(seed);
    let mut views = EpisodeOutcome::after_3p(env, seed)?;
    let mut timings = EpisodeTimings::default();
    run_view_phase(env, planner, &mut views, &mut timings, 0, config, gain)?;
    Ok((views, timings))
}

/// Every view of an episode: the setup's 3P views, then the planners' (`views.poses`).
pub fn episode_poses(
    setup: &vpush_env::Setup,
    views: &EpisodeOutcome,
) -> Vec<vpush_sim::ToolTipPose> {
    setup
        .views_3p()
        .iter()
        .chain(&views.poses)
        .copied()
        .collect()
}

/// What was decided before a push.
struct PushDecision {
    /// The proposal and the length of the arm's approach to it (None with the arm check off); None when no
    /// proposal could be executed.
    chosen: Option<(PushProposal, Option<f64>)>,
    proposals: usize,
    executable: usize,
    decision_ms: f64,
}

/// Proposals from the map, those the arm can execute, and the scorer's choice among them; when the arm finds
/// no path to the choice, the scorer's next choice among the rest.
fn decide_push(
    env: &ViewEnv,
    views: &[vpush_sim::ToolTipPose],
    scorer: &mut dyn PushScorer,
    config: &PipelineConfig,
    motion_seed: u64,
) -> Result<PushDecision, PushError> {
    let t0 = Instant::now();
    let (map, arm, joints) = match (env.map(), env.arm(), env.joints()) {
        (Some(map), Some(arm), Some(joints)) => (map, arm, joints),
        _ => return Err(EnvError::State("no map or arm after reset").into()),
    };
    let board_z = map.config().board_top_z_m;
    let proposals = propose_pushes(map, &config.proposals, config.push.approach_m)?;
    let count = proposals.len();
    let proposals = with_shorter_pushes(proposals, scorer.shorter_pushes());
    let mut executable =
        executable_pushes(arm, &joints, proposals, &config.push, &config.arm, board_z)?;
    // The proposals as made, not their shorter versions: the same count whichever scorer chooses.
    let executable_count = executable
        .iter()
        .filter(|p| p.length_m == config.proposals.length_m)
        .count();
    let mut chosen = None;
    let mut planning = Duration::ZERO;
    while !executable.is_empty() {
        let context = PushContext {
            map,
            proposals: &executable,
            views,
        };
        let Some(pick) = scorer.choose(&context)? else {
            break;
        };
        if !config.arm.enabled {
            chosen = Some((executable[pick], None));
            break;
        }
        let planning_start = Instant::now();
        let approach = plan_push_approach(
            arm,
            &joints,
            &executable[pick],
            &config.push,
            &config.arm,
            board_z,
            motion_seed,
        )?;
        planning += planning_start.elapsed();
        if let MoveOutcome::Reached {
            path_length_rad, ..
        } = approach
        {
            chosen = Some((executable[pick], Some(path_length_rad)));
            break;
        }
        executable.remove(pick);
    }
    Ok(PushDecision {
        chosen,
        proposals: count,
        executable: executable_count,
        // The decision proper: proposals, the arm check and the scorer; the arm's motion planning is apart.
        decision_ms: (t0.elapsed() - planning).as_secs_f64() * 1e3,
    })
}

/// Readies the environment for the views after a push of the object labelled `pushed`: its cells forgotten
/// when the pipeline forgets pushed objects, then viewing resumed.
pub fn prepare_views_after_push(
    env: &mut ViewEnv,
    config: &PipelineConfig,
    pushed: u16,
) -> Result<(), PushError> {
    // Only an object's cells: a push that starts on an unlabelled cell or the shelf forgets nothing.
    if config.forget_pushed && pushed >= vpush_sim::FIRST_OBJECT_LABEL {
        env.forget_object(pushed)?;
    }
    Ok(env.resume_viewing()?)
}

/// Runs the pipeline on `scene`; `seed` seeds the episode (sensor noise, candidates, arm motion).
pub fn run_pipeline(
    env: &mut ViewEnv,
    scene: &Scene,
    seed: u64,
    planner: &mut dyn ViewpointPlanner,
    scorer: &mut dyn PushScorer,
    config: &PipelineConfig,
    gain: &GainConfig,
) -> Result<(PipelineOutcome, PipelineTimings), PushError> {
    scorer.reset(seed);
    let initial = scene;
    let (mut views, view_timings) = run_first_views(env, scene, seed, planner, config, gain)?;
    let truth_before = env
        .truth()
        .ok_or(EnvError::State("no truth after reset"))?
        .clone();
    let mut timings = PipelineTimings {
        views: view_timings,
        ..PipelineTimings::default()
    };
    let entropy_after_views = views.entropy_final;
    let accuracy_after_views = views.final_accuracy();
    let mut pushes = Vec::new();
    let mut dropped = false;
    while pushes.len() < config.max_pushes {
        let decision = decide_push(
            env,
            &views.poses,
            scorer,
            config,
            seed.wrapping_add(pushes.len() as u64),
        )?;
        let Some((chosen, approach_rad)) = decision.chosen else {
            break;
        };
        timings.decision_ms.push(decision.decision_ms);
        let entropy_before = env.map().map_or(1.0, |m| m.entropy());
        let outcome = push_in_env(env, &chosen.command(), &config.push, &config.arm)?;
        dropped = !outcome.dropped.is_empty();
        let mut record = PushRecord {
            proposal: chosen,
            proposals: decision.proposals,
            outcome,
            entropy_before,
            entropy_after: entropy_before,
            executable: decision.executable,
            approach_rad,
        };
        if dropped {
            pushes.push(record);
            break;
        }
        prepare_views_after_push(env, config, chosen.object_label)?;
        let phase = pushes.len() as u64 + 1;
        run_view_phase(
            env,
            planner,
            &mut views,
            &mut timings.views,
            phase,
            config,
            gain,
        )?;
        record.entropy_after = views.entropy_final;
        let gain = record.entropy_before - record.entropy_after;
        pushes.push(record);
        if gain <= config.tau_push {
            break;
        }
    }
    let last = env.scene().ok_or(EnvError::State("no scene"))?;
    let truth_after = env.truth().ok_or(EnvError::State("no truth"))?;
    let displacement_m = initial
        .objects
        .iter()
        .zip(&last.objects)
        .map(|(a, b)| a.position().truncate().distance(b.position().truncate()))
        .collect();
    let outcome = PipelineOutcome {
        truth_change: truth_before.occupancy_change(truth_after),
        views,
        entropy_after_views,
        accuracy_after_views,
        pushes,
        dropped,
        displacement_m,
    };
    Ok((outcome, timings))
}
