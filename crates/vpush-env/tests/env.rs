//! The environment as a planner author meets it.

use vpush_env::{
    frame_seed, run_three_p_with, scan_view_with_robot, EnvError, Setup, SetupConfig, ViewEnv,
    OBSERVATION_LEN,
};
use vpush_sim::{CameraConfig, Scene, THREE_P_VIEWS};

fn small_camera() -> CameraConfig {
    CameraConfig {
        width: 160,
        height: 120,
        ..CameraConfig::default()
    }
}

fn setup() -> Setup {
    Setup::new(SetupConfig {
        camera: small_camera(),
        ..SetupConfig::default()
    })
    .expect("setup")
}

fn env() -> ViewEnv {
    ViewEnv::new(&setup())
}

fn scene(seed: u64) -> Scene {
    setup().sample_scene(seed).expect("scene")
}

#[test]
fn the_map_takes_its_board_and_region_from_the_shelf() {
    let mut config = SetupConfig::default();
    config.shelf.board_top_z_m = 0.8;
    config.shelf.interior_x_m = [-0.3, 0.3];
    config.map.z_range_m = [0.75, 1.1];
    // Whatever the map section said, the setup's map is the shelf's.
    config.map.board_top_z_m = 0.915;
    let setup = Setup::new(config).expect("setup");
    assert_eq!(setup.map().board_top_z_m, 0.8);
    assert_eq!(setup.map().evaluation_x_m, [-0.3, 0.3]);
    assert_eq!(setup.map().evaluation_y_m, setup.shelf().interior_y_m);
}

#[test]
fn nan_and_out_of_range_actions_are_rejected_and_change_nothing() {
    let mut env = env();
    assert!(
        matches!(env.step(&[0.0; 5]), Err(vpush_env::EnvError::State(_))),
        "step before reset"
    );
    let observation = env.reset(&scene(1), 1).expect("reset");
    let entropy = env.map().expect("map").entropy();
    for bad in [
        [f32::NAN, 0.0, 0.0, 0.0, 0.0],
        [0.0, 0.0, 2.0, 0.0, 0.0],
        [0.0, 0.0, 0.0, 0.0, f32::NEG_INFINITY],
    ] {
        assert!(
            matches!(
                env.step(&bad),
                Err(vpush_env::EnvError::InvalidAction { .. })
            ),
            "{bad:?}"
        );
    }
    assert_eq!(env.map().expect("map").entropy(), entropy);
    assert_eq!(env.observation().expect("observation"), observation);
    let result = env.step(&[0.0; 5]).expect("a valid action steps");
    assert_eq!(result.info.steps, 1);
}

#[test]
fn observations_are_43_values_within_the_declared_bounds() {
    let mut env = env();
    let observation = env.reset_seed(2).expect("reset");
    assert_eq!(
        env.reset(&scene(2), 2).expect("reset"),
        observation,
        "reset_seed samples the scene of the seed"
    );
    let (low, high) = ViewEnv::observation_bounds();
    assert_eq!(observation.len(), OBSERVATION_LEN);
    let mut all = vec![observation];
    for a in [
        [-1.0, -1.0, -1.0, -1.0, -1.0],
        [1.0, 1.0, 1.0, 1.0, 1.0],
        [0.3, -0.2, 0.5, 0.0, 0.9],
    ] {
        all.push(env.step(&a).expect("steps").observation);
    }
    for obs in all {
        for (k, v) in obs.iter().enumerate() {
            assert!(
                v.is_finite() && *v >= low[k] && *v <= high[k],
                "observation[{k}] = {v}"
            );
        }
    }
}

#[test]
fn a_pose_that_would_collide_is_flagged_penalised_and_not_executed() {
    // A cracker box at the very front edge of the board; the tool tip at the front plane, at its height.
    let scene =
        Scene::from_json(r#"{"objects": [{"name": "cracker_box", "position_m": [0.0, 0.729]}]}"#)
            .expect("scene");
    let mut env = env();
    env.reset(&scene, 3).expect("reset");
    let before = env.map().expect("map").log_odds().to_vec();
    let pose_before = env.pose();
    let result = env.step(&[0.0, 1.0, 0.0, 0.0, 0.0]).expect("steps");
    assert!(result.info.collision, "{:?}", result.info);
    assert!(result.terminated);
    assert!(result.reward <= -25.0);
    assert_eq!(result.observation[39], 1.0);
    assert_eq!(
        env.map().expect("map").log_odds(),
        before.as_slice(),
        "nothing was observed"
    );
    assert_eq!(env.pose(), pose_before, "the camera did not move");
    assert!(env.step(&[0.0; 5]).is_err(), "the episode has ended");
}

#[test]
fn the_paper_termination_needs_three_small_changes() {
    let mut env = env();
    env.reset(&scene(4), 4).expect("reset");
    // Looking at the same pose again and again adds nothing after the first time.
    let mut ended_at = None;
    for step in 1..=10 {
        let r = env.step(&[0.0, -1.0, -1.0, 0.0, -1.0]).expect("steps");
        if r.terminated || r.truncated {
            ended_at = Some((step, r.terminated));
            break;
        }
    }
    let (step, terminated) = ended_at.expect("the episode ends");
    assert!(terminated && (3..=4).contains(&step), "ended at {step}");
}

#[test]
fn the_three_initial_views_are_reachable_and_collision_free_in_sampled_shelves() {
    for seed in 0..10 {
        let scene = scene(seed);
        let arm = vpush_env::ArmInScene::new(&scene, &small_camera(), Default::default());
        let mut joints = vpush_arm::HOME_JOINTS;
        for view in THREE_P_VIEWS {
            match arm.move_to(&joints, &view, seed).expect("valid pose") {
                vpush_env::MoveOutcome::Reached { joints: q, .. } => joints = q,
                other => panic!("seed {seed}: {view:?} -> {other:?}"),
            }
        }
    }
}

#[test]
fn the_home_joints_hold_the_tool_tip_at_the_home_view() {
    let arm = vpush_arm::Ur5::default();
    let reached = arm.world_from_tip(&vpush_arm::HOME_JOINTS);
    let wanted = vpush_env::world_from_tip(&vpush_env::HOME_POSE).expect("finite");
    assert!((reached.translation - wanted.translation).length() < 1e-3);
    let r = reached.matrix3.transpose() * wanted.matrix3;
    let angle = ((r.x_axis.x + r.y_axis.y + r.z_axis.z - 1.0) * 0.5)
        .clamp(-1.0, 1.0)
        .acos();
    assert!(
        angle < 0.01,
        "{angle} rad between the URDF home and the reference's home view"
    );
}

#[test]
fn a_setting_out_of_range_is_an_error_that_names_it() {
    let mut config = SetupConfig::default();
    config.camera.width = 0;
    match Setup::new(config) {
        Err(vpush_env::EnvError::Sim(vpush_sim::SimError::Setting(e))) => {
            assert_eq!(e.setting(), "camera.width");
        }
        other => panic!("{other:?}"),
    }
    let mut config = SetupConfig::default();
    config.env.termination.max_steps = 0;
    match Setup::new(config) {
        Err(vpush_env::EnvError::Setting(e)) => {
            assert_eq!(e.setting(), "env.termination.max_steps");
        }
        other => panic!("{other:?}"),
    }
}

/// Each view 3P hands over, drawn into its one image, with the map after it.
struct Handed {
    depth_bits: Vec<u32>,
    labels: Vec<u16>,
    heights_bits: Vec<u32>,
}

#[test]
fn each_view_3p_draws_into_its_one_image_is_the_view_drawn_into_a_fresh_one() {
    let setup = setup();
    for seed in [3, 1_000_001] {
        let scene = setup.sample_scene(seed).expect("scene");
        let (renderer, arm) = (setup.renderer(&scene).expect("renderer"), setup.arm(&scene));
        let mut handed = Vec::new();
        let run = run_three_p_with(&setup, &renderer, &arm, seed, |taken| {
            assert_eq!(taken.index, handed.len(), "views are handed over in order");
            handed.push(Handed {
                depth_bits: taken.image.depth_m().iter().map(|d| d.to_bits()).collect(),
                labels: taken.image.labels().expect("labels").to_vec(),
                heights_bits: taken.map.height_m().iter().map(|h| h.to_bits()).collect(),
            });
            Ok::<(), EnvError>(())
        })
        .expect("3P");
        // The same views, each scanned into an image of its own, into a map of their own.
        let mut map = setup.new_map().expect("map");
        let taken = run
            .views
            .iter()
            .enumerate()
            .filter(|(_, v)| v.record.is_some());
        let mut fresh_views = 0;
        for ((i, view), handed) in taken.zip(&handed) {
            let robot = arm.robot_capsules(&view.joints);
            let scan =
                scan_view_with_robot(&renderer, &mut map, &view.pose, &robot, frame_seed(seed, i))
                    .expect("scan");
            let depth_bits: Vec<u32> = scan.image.depth_m().iter().map(|d| d.to_bits()).collect();
            assert!(
                depth_bits == handed.depth_bits,
                "seed {seed}, view {i}: depth"
            );
            assert!(
                scan.image.labels() == Some(&handed.labels[..]),
                "seed {seed}, view {i}: labels"
            );
            let heights_bits: Vec<u32> = map.height_m().iter().map(|h| h.to_bits()).collect();
            assert!(
                heights_bits == handed.heights_bits,
                "seed {seed}, view {i}: the map after it"
            );
            fresh_views += 1;
        }
        assert!(fresh_views >= 2, "seed {seed}: 3P took {fresh_views} views");
        assert_eq!(fresh_views, handed.len());
    }
}

/// The error of a caller of 3P: its own, or 3P's.
#[derive(Debug, PartialEq)]
enum CallerError {
    DiskFull,
    ThreeP(String),
}

impl From<EnvError> for CallerError {
    fn from(e: EnvError) -> Self {
        Self::ThreeP(e.to_string())
    }
}

#[test]
fn an_error_of_the_caller_stops_3p_at_that_view() {
    let setup = setup();
    let scene = setup.sample_scene(3).expect("scene");
    let (renderer, arm) = (setup.renderer(&scene).expect("renderer"), setup.arm(&scene));
    let mut calls = 0;
    let result = run_three_p_with(&setup, &renderer, &arm, 3, |_| {
        calls += 1;
        Err(CallerError::DiskFull)
    });
    assert_eq!(result.err(), Some(CallerError::DiskFull));
    assert_eq!(calls, 1);
}
