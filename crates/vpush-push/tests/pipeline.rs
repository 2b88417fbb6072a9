//! Push proposals and push maps on hand-made maps whose answer is known.

use vpush_map::{MapConfig, OccupancyHeightMap};
use vpush_push::{
    propose_pushes, push_map, run_pipeline, PipelineConfig, PushMapConfig, PushProposal,
    PushProposalConfig, RandomPushScorer,
};
use vpush_sim::{FIRST_OBJECT_LABEL, LABEL_LEFT_WALL};
use vpush_views::{GainConfig, RandomPlanner};

/// A fully observed, free board.
fn free_board() -> OccupancyHeightMap {
    let mut map = OccupancyHeightMap::new(MapConfig::default()).expect("map");
    for i in 0..map.grid().cell_count() {
        map.observe_cell(i, 0.0, 0);
        map.observe_cell(i, 0.0, 0);
    }
    map
}

/// Marks the cells with centres in an axis-aligned box occupied (twice, well past tau_unknown).
fn put_box(map: &mut OccupancyHeightMap, x: [f32; 2], y: [f32; 2], height_m: f32, label: u16) {
    let rect = map.grid().cells_with_centres_in(x, y);
    for row in rect.row_begin..rect.row_end {
        for col in rect.col_begin..rect.col_end {
            let i = map.grid().index(row, col);
            for _ in 0..3 {
                map.observe_cell(i, height_m, label);
            }
        }
    }
}

#[test]
fn an_empty_board_has_no_proposals() {
    let proposals = propose_pushes(
        &free_board(),
        &PushProposalConfig::default(),
        vpush_push::PushConfig::default().approach_m,
    )
    .expect("proposals");
    assert!(proposals.is_empty());
}

#[test]
fn proposals_start_on_the_front_of_objects_and_never_on_a_wall() {
    let mut map = free_board();
    // A wall mapped a little into the board interior, along the left edge, and one box in the middle.
    put_box(&mut map, [-0.39, -0.37], [0.70, 1.09], 0.3, LABEL_LEFT_WALL);
    put_box(
        &mut map,
        [-0.05, 0.05],
        [0.85, 0.91],
        0.2,
        FIRST_OBJECT_LABEL,
    );
    let proposals = propose_pushes(
        &map,
        &PushProposalConfig::default(),
        vpush_push::PushConfig::default().approach_m,
    )
    .expect("proposals");
    assert!(!proposals.is_empty());
    for p in &proposals {
        assert_eq!(p.object_label, FIRST_OBJECT_LABEL, "{p:?}");
        let [x, y] = p.start_m;
        assert!(
            (-0.06..=0.06).contains(&x) && (0.845..=0.915).contains(&y),
            "{p:?}"
        );
        // Every kept direction engages the box: 2 cm along it lies inside the box.
        let [dx, dy] = p.direction();
        let (ax, ay) = (x + 0.02 * dx, y + 0.02 * dy);
        assert!(
            (-0.052..=0.052).contains(&ax) && (0.848..=0.912).contains(&ay),
            "{p:?}"
        );
    }
    // Rays come from the front: the front face (y near 0.85) is where most pushes start.
    let front = proposals.iter().filter(|p| p.start_m[1] < 0.86).count();
    assert!(
        front * 2 > proposals.len(),
        "{front} of {}",
        proposals.len()
    );
}

#[test]
fn the_push_map_turns_every_push_to_point_right() {
    let config = PushMapConfig::default();
    for k in 0..8 {
        let angle = std::f32::consts::TAU * k as f32 / 8.0;
        let start = [0.0f32, 0.9f32];
        // A 2 cm block 5 cm ahead of the start, along the push.
        let ahead = [start[0] + 0.05 * angle.cos(), start[1] + 0.05 * angle.sin()];
        let mut map = free_board();
        put_box(
            &mut map,
            [ahead[0] - 0.01, ahead[0] + 0.01],
            [ahead[1] - 0.01, ahead[1] + 0.01],
            0.19,
            FIRST_OBJECT_LABEL,
        );
        let proposal = PushProposal {
            start_m: start,
            start_cell: [0, 0],
            direction_rad: angle,
            length_m: 0.05,
            object_label: FIRST_OBJECT_LABEL,
        };
        let crop = push_map(&map, &proposal, &config).expect("push map");
        let centre = (config.size as f32 - 1.0) / 2.0;
        // 5 cm to the right of the centre, on the centre rows.
        let px = 0.05 / config.pixel_m;
        let (row, col) = (centre.round() as usize, (centre + px).round() as usize);
        assert!(
            crop.at(0, row, col) > 0.45,
            "direction {k}: block not ahead"
        );
        assert!(crop.at(1, row, col) > 0.7);
        // Nothing behind the start or to either side.
        let behind = (centre - px).round() as usize;
        assert_eq!(crop.at(0, row, behind), 0.0, "direction {k}");
        assert_eq!(crop.at(0, row + px.round() as usize, col), 0.0);
    }
}

#[test]
fn bad_proposal_settings_are_errors() {
    let config = PushProposalConfig {
        length_m: f32::NAN,
        ..PushProposalConfig::default()
    };
    assert!(propose_pushes(
        &free_board(),
        &config,
        vpush_push::PushConfig::default().approach_m
    )
    .is_err());
}

fn pipeline_setup() -> vpush_env::Setup {
    vpush_env::Setup::new(vpush_env::SetupConfig {
        camera: vpush_sim::CameraConfig {
            width: 160,
            height: 120,
            ..vpush_sim::CameraConfig::default()
        },
        ..vpush_env::SetupConfig::default()
    })
    .expect("setup")
}

#[test]
fn the_pipeline_pushes_after_viewing_and_is_deterministic() {
    let config = PipelineConfig {
        views: 2,
        candidates: 16,
        max_pushes: 2,
        tau_push: -1.0,
        ..PipelineConfig::default()
    };
    let setup = pipeline_setup();
    let scene = setup.sample_scene(1_000_003).expect("scene");
    let run = || {
        let mut env = vpush_env::ViewEnv::new(&setup);
        run_pipeline(
            &mut env,
            &scene,
            1_000_003,
            &mut RandomPlanner::new(0),
            &mut RandomPushScorer::new(0),
            &config,
            &GainConfig::default(),
        )
        .expect("pipeline runs")
    };
    let ((a, a_timings), (b, _)) = (run(), run());
    // Timings are kept beside the outcome: the outcomes of two runs compare with `==`.
    assert_eq!(a, b, "the same seed gives the same pipeline");
    assert_eq!(a_timings.decision_ms.len(), a.pushes.len());
    assert!(!a.pushes.is_empty(), "a cluttered shelf has push proposals");
    assert!(a.pushes.len() <= 2);
    // Two views before the first push, two after each push that did not drop anything.
    let phases = 1 + a
        .pushes
        .iter()
        .filter(|p| p.outcome.dropped.is_empty())
        .count();
    assert_eq!(a.views.views, 2 * phases, "{a:?}");
    let scene_objects = a.pushes[0].outcome.displacement_m.len();
    assert_eq!(a.displacement_m.len(), scene_objects);
    for p in &a.pushes {
        assert!(
            p.proposals >= 1 && p.outcome.deepest_overlap_m < 0.003,
            "{p:?}"
        );
        // Only pushes the arm can execute are chosen, and the arm planned its approach.
        assert!(p.executable >= 1 && p.executable <= p.proposals, "{p:?}");
        assert!(p.approach_rad.is_some_and(|r| r.is_finite()), "{p:?}");
    }
}

/// Pushes the first executable proposal, as an agent of [`vpush_push::PushEnv`] choosing slot 0 does.
struct FirstPush;

impl vpush_push::PushScorer for FirstPush {
    fn name(&self) -> &str {
        "first"
    }

    fn choose(
        &mut self,
        _context: &vpush_push::PushContext<'_>,
    ) -> Result<Option<usize>, vpush_push::PushError> {
        Ok(Some(0))
    }
}

#[test]
fn the_push_environment_stepped_with_a_scorers_choices_is_the_pipeline() {
    let config = PipelineConfig {
        views: 2,
        candidates: 16,
        max_pushes: 3,
        ..PipelineConfig::default()
    };
    let (setup, seed) = (pipeline_setup(), 1_000_003);
    let scene = setup.sample_scene(seed).expect("scene");
    let (pipeline, _) = run_pipeline(
        &mut vpush_env::ViewEnv::new(&setup),
        &scene,
        seed,
        &mut RandomPlanner::new(0),
        &mut FirstPush,
        &config,
        &GainConfig::default(),
    )
    .expect("pipeline runs");
    assert!(!pipeline.pushes.is_empty());
    let mut env = vpush_push::PushEnv::new(
        vpush_env::ViewEnv::new(&setup),
        Box::new(RandomPlanner::new(0)),
        config.clone(),
        GainConfig::default(),
        vpush_push::PushUtility::default(),
    )
    .expect("push env");
    let offered = env.reset(seed).expect("reset").to_vec();
    assert_eq!(offered.first(), Some(&pipeline.pushes[0].proposal));
    assert_eq!(offered.len(), pipeline.pushes[0].executable);
    for record in &pipeline.pushes {
        assert!(!env.done());
        let step = env.step(0).expect("step");
        let outcome = step
            .outcome
            .as_ref()
            .expect("the arm reached it, as in the pipeline");
        assert_eq!(outcome, &record.outcome);
        assert_eq!(
            (step.entropy_before, step.entropy_after),
            (record.entropy_before, record.entropy_after)
        );
        let utility = vpush_push::PushUtility::default();
        let dropped = if outcome.dropped.is_empty() {
            0.0
        } else {
            utility.drop_weight
        };
        let want = record.entropy_before
            - record.entropy_after
            - utility.displacement_weight_per_m * outcome.total_displacement_m
            - dropped;
        assert_eq!(step.reward, want);
    }
    assert!(env.done(), "the episode ends where the pipeline stopped");
    assert_eq!(env.views().expect("views"), &pipeline.views);
    assert!(env.step(0).is_err(), "a step after the end is an error");
}
