//! 3P with the arm: the one loop that moves the arm from home through the initial views and scans each view
//! it reaches, with the arm's links masked. The environment's reset and the `map` command both run it.

use vpush_arm::Joints;
use vpush_map::{DepthImage, OccupancyHeightMap};
use vpush_sim::{Renderer, ToolTipPose};

use crate::{frame_seed, scan_view_with_robot, ArmInScene, EnvError, MoveOutcome, ViewRecord};
use crate::{Setup, ViewTimings};

/// One initial view: how the arm got there, and what it saw.
pub struct ThreePView {
    /// The requested pose.
    pub pose: ToolTipPose,
    /// How the move ended.
    pub outcome: MoveOutcome,
    /// The joints the arm was at for this view.
    pub joints: Joints,
    /// What the view saw, when the arm got there.
    pub record: Option<ViewRecord>,
    /// How long it took, when it was scanned.
    pub timings: Option<ViewTimings>,
}

/// A scene mapped from the initial views.
pub struct ThreePRun {
    /// The map after the last view.
    pub map: OccupancyHeightMap,
    /// One entry per requested view.
    pub views: Vec<ThreePView>,
    /// The depth image of each view taken.
    pub images: Vec<DepthImage>,
}

/// Maps a scene from the setup's initial views, moving the arm there from home; views it cannot reach are
/// skipped and reported. View `i` has noise seed `frame_seed(seed, i)`.
pub fn run_three_p(
    setup: &Setup,
    renderer: &Renderer,
    arm: &ArmInScene,
    seed: u64,
) -> Result<ThreePRun, EnvError> {
    let mut map = setup.new_map()?;
    // The map's working memory for this camera's frames is made here, not inside the first view.
    map.prepare_frames(renderer.intrinsics());
    let poses = setup.views_3p();
    let (mut views, mut images) = (Vec::with_capacity(poses.len()), Vec::new());
    for (i, (outcome, joints)) in arm.move_through(poses, seed)?.into_iter().enumerate() {
        let pose = poses[i];
        let (record, timings) = if let MoveOutcome::Reached { .. } = outcome {
            let robot = arm.robot_capsules(&joints);
            let scan =
                scan_view_with_robot(renderer, &mut map, &pose, &robot, frame_seed(seed, i))?;
            images.push(scan.image);
            (Some(scan.record), Some(scan.timings))
        } else {
            (None, None)
        };
        views.push(ThreePView {
            pose,
            outcome,
            joints,
            record,
            timings,
        });
    }
    Ok(ThreePRun { map, views, images })
}
