//! The clairvoyant oracle: the ceiling of greedy viewpoint planning. It may see the simulator: each step it
//! renders every unvisited candidate (with the arm where it would stand, its pixels masked as in a real view),
//! counts the unknown cells it would reveal (what integrating it into a copy of the map would, without the
//! copy: [`vpush_map::RevealCounter`]), and takes the view that reveals the most. No planner
//! that only sees the map can choose better one step ahead; the evaluation reports every planner's share of the
//! oracle's gain over random.

use rayon::prelude::*;
use vpush_map::{DepthImage, FrameScratch};

use crate::planner::{best_by, open_candidates};
use crate::{PlanContext, PlanError, PlannedView, ViewpointPlanner};

/// The clairvoyant greedy planner (candidates in parallel).
#[derive(Clone, Copy, Debug, Default)]
pub struct Oracle;

impl Oracle {
    /// The true gain of every open candidate (unvisited, in index order): the unknown cells of the board
    /// interior that taking it would reveal, the arm standing where it would (a view it cannot reach reveals
    /// nothing: `-inf`). What the oracle maximises, and the label a view-gain predictor learns.
    pub fn candidate_gains(
        &self,
        context: &PlanContext<'_>,
    ) -> Result<(Vec<usize>, Vec<f32>), PlanError> {
        let world = context.world.ok_or(PlanError::Planner(
            "the oracle needs the simulator: run it in an environment".into(),
        ))?;
        let open = open_candidates(context);
        let (renderer, map) = (world.renderer, context.map);
        // The map's revealable cells, tabled once for all candidates.
        let counter = map.reveal_counter();
        let gains = open
            .par_iter()
            .map_init(
                || (FrameScratch::for_map(map), None::<DepthImage>),
                |(scratch, buffer), &i| -> Result<f32, PlanError> {
                    let pose = &context.candidates[i].pose;
                    // Where the arm would stand for this view; a view it cannot take reveals nothing.
                    let Some(joints) = world.arm.solve(pose, &world.joints)? else {
                        return Ok(f32::NEG_INFINITY);
                    };
                    let robot = world.arm.robot_capsules(&joints);
                    let world_from_camera = renderer.camera().world_from_camera(pose)?;
                    // One image per thread, drawn into again for every candidate it takes.
                    let image = match buffer {
                        Some(image) => {
                            renderer.capture_into(&world_from_camera, &robot, 0, image)?;
                            image
                        }
                        None => buffer.insert(renderer.capture_with_robot(
                            &world_from_camera,
                            &robot,
                            0,
                        )?),
                    };
                    let revealed = counter.unknown_revealed_by(
                        scratch,
                        image,
                        renderer.intrinsics(),
                        &world_from_camera,
                    )?;
                    Ok(revealed as f32)
                },
            )
            .collect::<Result<Vec<f32>, PlanError>>()?;
        Ok((open, gains))
    }
}

impl ViewpointPlanner for Oracle {
    fn name(&self) -> &str {
        "oracle"
    }

    fn plan(&mut self, context: &PlanContext<'_>) -> Result<PlannedView, PlanError> {
        let (open, gains) = self.candidate_gains(context)?;
        best_by(context, &open, &gains)
    }
}
