//! 3P with the arm: the one loop that moves the arm from home through the initial views and scans each view
//! it reaches, with the arm's links masked. The environment's reset and the `map` command both run it.

use vpush_arm::Joints;
use vpush_map::{DepthImage, OccupancyHeightMap};
use vpush_sim::{Renderer, ToolTipPose};

use crate::{frame_seed, scan_view_into, ArmInScene, EnvError, MoveOutcome, ViewRecord};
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
}

/// A view 3P has just taken, as [`run_three_p_with`] hands it over: the image is the loop's one buffer, which
/// the next view overwrites.
pub struct TakenView<'a> {
    /// Its place among the views taken (views the arm cannot reach are skipped).
    pub index: usize,
    /// The view.
    pub view: &'a ThreePView,
    /// Its depth image.
    pub image: &'a DepthImage,
    /// The map after it.
    pub map: &'a OccupancyHeightMap,
}

/// Maps a scene from the setup's initial views, moving the arm there from home; views it cannot reach are
/// skipped and reported. View `i` has noise seed `frame_seed(seed, i)`.
pub fn run_three_p(
    setup: &Setup,
    renderer: &Renderer,
    arm: &ArmInScene,
    seed: u64,
) -> Result<ThreePRun, EnvError> {
    run_three_p_with(setup, renderer, arm, seed, |_| Ok::<(), EnvError>(()))
}

/// [`run_three_p`], handing each view to `on_view` as soon as it is taken, with its image and the map after it
/// (what a caller writes out or records). Every view is drawn into one image: a fresh one per view cost each
/// view the first touch of its pages (0.36 ms of a 1.6 ms render at 640 x 480, docs/performance.md).
pub fn run_three_p_with<E: From<EnvError>>(
    setup: &Setup,
    renderer: &Renderer,
    arm: &ArmInScene,
    seed: u64,
    mut on_view: impl FnMut(TakenView<'_>) -> Result<(), E>,
) -> Result<ThreePRun, E> {
    let k = renderer.intrinsics();
    let mut map = setup.new_map()?;
    // The map's working memory for this camera's frames is made here, not inside the first view.
    map.prepare_frames(k);
    let mut image = DepthImage::blank(k.width, k.height, true).map_err(EnvError::from)?;
    let poses = setup.views_3p();
    let mut views: Vec<ThreePView> = Vec::with_capacity(poses.len());
    let mut taken = 0;
    for (i, (outcome, joints)) in arm.move_through(poses, seed)?.into_iter().enumerate() {
        let pose = poses[i];
        let (record, timings) = if let MoveOutcome::Reached { .. } = outcome {
            let robot = arm.robot_capsules(&joints);
            let noise_seed = frame_seed(seed, i);
            let (record, timings) =
                scan_view_into(renderer, &mut map, &pose, &robot, noise_seed, &mut image)?;
            (Some(record), Some(timings))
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
        if let Some(view) = views.last().filter(|v| v.record.is_some()) {
            on_view(TakenView {
                index: taken,
                view,
                image: &image,
                map: &map,
            })?;
            taken += 1;
        }
    }
    Ok(ThreePRun { map, views })
}
