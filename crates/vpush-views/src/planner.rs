//! The viewpoint-planner interface and the candidate views every baseline chooses from.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use vpush_map::OccupancyHeightMap;
use vpush_sim::{CameraConfig, ToolTipPose};

use vpush_env::{ActionSpace, ArmInScene, World, OBSERVATION_LEN};

use crate::{GainConfig, PlanError, ViewRays};

/// A pose a baseline may choose: sampled uniformly from the action space, kept when it is a viewpoint (the arm
/// reaches it from home without a collision at the goal).
#[derive(Clone, Debug, PartialEq)]
pub struct Candidate {
    /// The tool-tip pose.
    pub pose: ToolTipPose,
    /// Its probe rays.
    pub rays: ViewRays,
}

/// Samples `count` reachable candidates from the action space (seeded; the same seed gives the same set).
pub fn sample_candidates(
    count: usize,
    seed: u64,
    space: &ActionSpace,
    camera: &CameraConfig,
    gain: &GainConfig,
    arm: &ArmInScene,
) -> Result<Vec<Candidate>, PlanError> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0x00CA_4D1D_A7E5_u64);
    let mut out = Vec::with_capacity(count);
    let mut tries = 0;
    while out.len() < count && tries < count * 20 {
        tries += 1;
        let action: [f32; 5] = std::array::from_fn(|_| rng.random_range(-1.0f32..=1.0));
        let pose = space.to_pose(&action)?;
        if arm.is_viewpoint(&pose, &vpush_arm::HOME_JOINTS)? {
            out.push(Candidate {
                rays: ViewRays::new(camera, &pose, gain)?,
                pose,
            });
        }
    }
    if out.is_empty() {
        return Err(PlanError::NoCandidates);
    }
    Ok(out)
}

/// What a planner sees when it picks the next view.
pub struct PlanContext<'a> {
    /// The current map.
    pub map: &'a OccupancyHeightMap,
    /// The tool-tip pose the camera is at now.
    pub current: &'a ToolTipPose,
    /// The camera.
    pub camera: &'a CameraConfig,
    /// The shared candidate set.
    pub candidates: &'a [Candidate],
    /// Which candidates were already visited (discarded, as in RSE and GMC).
    pub visited: &'a [bool],
    /// Views planned so far in this episode.
    pub step: usize,
    /// The environment's observation (what a learned policy acts on), when an environment runs the episode.
    pub observation: Option<[f32; OBSERVATION_LEN]>,
    /// The simulator, when an environment runs the episode: only a clairvoyant planner looks at it.
    pub world: Option<World<'a>>,
}

/// A planner's choice.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PlannedView {
    /// Where to put the tool tip.
    pub pose: ToolTipPose,
    /// The candidate it is, for planners that choose from the set.
    pub candidate: Option<usize>,
}

/// Decides where to look next.
pub trait ViewpointPlanner: Send {
    /// Short name used in reports ("random", "rse", "gmc").
    fn name(&self) -> &str;
    /// Called before each episode with the episode's seed; planners with randomness reseed here, so an episode
    /// is reproducible on its own.
    fn reset(&mut self, _seed: u64) {}
    /// Whether the planner's episodes end by the environment's termination rule rather than after a fixed
    /// number of views. The evaluation runs such a planner first on each scene and gives every other planner
    /// its number of views there (the paper's protocol for its agent).
    fn stops_itself(&self) -> bool {
        false
    }
    /// The next view.
    fn plan(&mut self, context: &PlanContext<'_>) -> Result<PlannedView, PlanError>;
}

/// Indices of the candidates not yet visited.
pub fn open_candidates(context: &PlanContext<'_>) -> Vec<usize> {
    (0..context.candidates.len())
        .filter(|&i| !context.visited.get(i).copied().unwrap_or(false))
        .collect()
}

/// The best open candidate by a score (higher is better; ties to the lower motion cost, then the lower index).
pub fn best_by(
    context: &PlanContext<'_>,
    open: &[usize],
    scores: &[f32],
) -> Result<PlannedView, PlanError> {
    // Ties go to the smaller motion cost: the distance from the current camera to the candidate's.
    let here = context
        .camera
        .world_from_camera(context.current)
        .map(|p| glam::Vec3::from(p.translation));
    let motion_cost = |c: &Candidate| {
        here.as_ref()
            .map_or(f32::INFINITY, |h| h.distance(c.rays.origin))
    };
    let mut best: Option<(usize, f32, f32)> = None;
    for (k, &i) in open.iter().enumerate() {
        let (s, c) = (scores[k], motion_cost(&context.candidates[i]));
        let better = match best {
            None => true,
            Some((_, bs, bc)) => s > bs || (s == bs && c < bc),
        };
        if better {
            best = Some((i, s, c));
        }
    }
    let (i, _, _) = best.ok_or(PlanError::Exhausted(
        "every candidate view has been visited",
    ))?;
    Ok(PlannedView {
        pose: context.candidates[i].pose,
        candidate: Some(i),
    })
}
