//! Objects found in hand-made maps whose answer is known, the rules' geometry, and grasps checked with the
//! arm in a sampled scene.

use vpush_grasp::{check_grasp, find_objects, plan_grasp, GraspConfig, GraspRule, ObjectSource};
use vpush_map::{MapConfig, OccupancyHeightMap};
use vpush_sim::FIRST_OBJECT_LABEL;

/// A map with a box of `size_m` (x, y) turned by `yaw` around `centre_m`, `height_m` tall, observed from above.
fn map_with_box(
    centre_m: [f32; 2],
    size_m: [f32; 2],
    yaw: f32,
    height_m: f32,
    label: u16,
) -> OccupancyHeightMap {
    let mut map = OccupancyHeightMap::new(MapConfig::default()).expect("map");
    let g = *map.grid();
    let (c, s) = (yaw.cos(), yaw.sin());
    for row in 0..g.rows {
        for col in 0..g.cols {
            let [x, y] = g.cell_centre(row, col);
            let (dx, dy) = (x - centre_m[0], y - centre_m[1]);
            let (u, v) = (c * dx + s * dy, -s * dx + c * dy);
            let i = g.index(row, col);
            if u.abs() <= 0.5 * size_m[0] && v.abs() <= 0.5 * size_m[1] {
                for _ in 0..3 {
                    map.observe_cell(i, height_m, label);
                }
            } else if (dx * dx + dy * dy).sqrt() < 0.15 {
                map.observe_cell(i, 0.0, vpush_sim::LABEL_BOARD);
            }
        }
    }
    map
}

#[test]
fn a_labelled_box_is_found_with_its_centre_sides_and_turn() {
    let yaw = 0.5f32;
    let map = map_with_box([0.1, 0.9], [0.16, 0.06], yaw, 0.2, FIRST_OBJECT_LABEL + 2);
    let objects = find_objects(&map, 0.01, 20);
    assert_eq!(objects.len(), 1);
    let o = &objects[0];
    assert_eq!(
        (o.label, o.source),
        (Some(FIRST_OBJECT_LABEL + 2), ObjectSource::Label)
    );
    let cell = map.grid().cell_size_m;
    assert!(
        (o.centre_m[0] - 0.1).abs() < cell && (o.centre_m[1] - 0.9).abs() < cell,
        "{o:?}"
    );
    assert!((o.obb.major_axis_rad - yaw).abs() < 0.02, "{o:?}");
    assert!(
        (2.0 * o.obb.half_extents_m[0] - 0.16).abs() < 2.0 * cell,
        "{o:?}"
    );
    assert!(
        (2.0 * o.obb.half_extents_m[1] - 0.06).abs() < 2.0 * cell,
        "{o:?}"
    );
    assert!((o.height_m - 0.2).abs() < 1e-6);
    assert!(o.observed_share > 0.95, "{o:?}");
}

#[test]
fn a_map_without_object_labels_is_clustered_by_connectivity() {
    let mut map = map_with_box([-0.2, 0.9], [0.05, 0.05], 0.0, 0.1, vpush_map::LABEL_NONE);
    let other = map_with_box([0.2, 0.9], [0.07, 0.04], 0.0, 0.05, vpush_map::LABEL_NONE);
    for i in 0..map.grid().cell_count() {
        if other.state_at(i) == vpush_map::CellState::Occupied {
            map.set_cell_record(i, other.cell_record(i));
        }
    }
    let mut objects = find_objects(&map, 0.01, 20);
    objects.sort_by(|a, b| a.centre_m[0].total_cmp(&b.centre_m[0]));
    assert_eq!(objects.len(), 2);
    assert!(objects
        .iter()
        .all(|o| o.source == ObjectSource::Connectivity && o.label.is_none()));
    assert!(
        (objects[0].centre_m[0] + 0.2).abs() < 0.002
            && (objects[1].centre_m[0] - 0.2).abs() < 0.002
    );
    assert!((objects[1].height_m - 0.05).abs() < 1e-6);
}

#[test]
fn the_box_rule_closes_across_the_narrow_side_and_the_paper_rule_from_the_front() {
    let config = GraspConfig::default();
    let map = map_with_box([0.0, 0.9], [0.04, 0.12], 0.0, 0.2, FIRST_OBJECT_LABEL);
    let object = &find_objects(&map, 0.01, 20)[0];
    let board = map.config().board_top_z_m;
    // Long along y: the box rule approaches straight in and closes across the 4 cm side.
    let b = plan_grasp(object, GraspRule::Box, &config, board);
    assert!(b.yaw_deg.abs() < 1.0, "{b:?}");
    assert!((b.width_m - 0.04).abs() < 0.005, "{b:?}");
    assert!((b.point_m[2] - (board + 0.2 - config.top_margin_m)).abs() < 1e-6);
    let p = plan_grasp(object, GraspRule::Paper, &config, board);
    assert!((p.point_m[2] - (board + 0.10)).abs() < 1e-6 && p.yaw_deg == 0.0);
    // The finger tips pass the grasp point by the pad depth along the approach (+y at yaw 0).
    assert!((p.grasp.y_m - p.point_m[1] - config.pad_depth_m).abs() < 1e-6);
    assert!((p.grasp.y_m - p.pre_grasp.y_m - config.pre_grasp_m).abs() < 1e-6);
    // Turned by 30 degrees, long side at 120 degrees from +x: the approach turns with it.
    let turned = map_with_box(
        [0.0, 0.9],
        [0.12, 0.04],
        120f32.to_radians(),
        0.2,
        FIRST_OBJECT_LABEL,
    );
    let t = plan_grasp(
        &find_objects(&turned, 0.01, 20)[0],
        GraspRule::Box,
        &config,
        board,
    );
    assert!((t.yaw_deg - 30.0).abs() < 2.0, "{t:?}");
    assert!((t.width_m - 0.04).abs() < 0.006, "{t:?}");
}

#[test]
fn grasps_in_a_scene_are_refused_above_the_top_too_wide_or_blocked_and_some_are_feasible() {
    let setup = vpush_env::Setup::new(vpush_env::SetupConfig::default()).expect("setup");
    let config = GraspConfig::default();
    let mut feasible = 0;
    let mut refused_above_top = 0;
    for seed in 0..4u64 {
        let scene = setup.sample_scene(seed).expect("scene");
        let mut env = vpush_env::ViewEnv::new(&setup);
        env.reset(&scene, seed).expect("3P");
        let map = env.map().expect("map");
        let board = map.config().board_top_z_m;
        for object in find_objects(map, 0.01, 100) {
            let label = object.label.expect("labelled");
            let i = usize::from(label - FIRST_OBJECT_LABEL);
            let mut without = scene.clone();
            without.objects.remove(i);
            let arm =
                vpush_env::ArmInScene::new(&without, setup.camera(), setup.env().motion.clone());
            for rule in [GraspRule::Paper, GraspRule::Box] {
                let plan = plan_grasp(&object, rule, &config, board);
                let check =
                    check_grasp(&arm, &plan, &config, &vpush_arm::HOME_JOINTS).expect("check");
                assert_eq!(check.feasible, check.blocked_by.is_none(), "{check:?}");
                assert_eq!(
                    check.below_top,
                    object.height_m - (plan.point_m[2] - board) >= vpush_grasp::GRASP_BELOW_TOP_M
                );
                feasible += usize::from(check.feasible);
                refused_above_top += usize::from(!check.below_top);
            }
        }
    }
    assert!(feasible > 0, "some grasps can be executed");
    assert!(
        refused_above_top > 0,
        "the paper's 10 cm is above the shorter items"
    );
}

#[test]
fn a_can_is_as_wide_every_way_across_the_fingers() {
    let mut map = OccupancyHeightMap::new(MapConfig::default()).expect("map");
    let g = *map.grid();
    for row in 0..g.rows {
        for col in 0..g.cols {
            let [x, y] = g.cell_centre(row, col);
            if ((x - 0.05).powi(2) + (y - 0.85).powi(2)).sqrt() <= 0.0335 {
                map.observe_cell(g.index(row, col), 0.1, FIRST_OBJECT_LABEL);
            }
        }
    }
    let can = &find_objects(&map, 0.01, 20)[0];
    for k in 0..vpush_grasp::WIDTH_DIRECTIONS {
        assert!(
            (can.widths_m[k] - 0.067).abs() < 0.004,
            "direction {k}: {}",
            can.widths_m[k]
        );
    }
    let plan = plan_grasp(
        can,
        GraspRule::Paper,
        &GraspConfig::default(),
        map.config().board_top_z_m,
    );
    assert!(
        plan.width_m < GraspConfig::default().max_opening_m,
        "{plan:?}"
    );
}

#[test]
fn a_simulated_grasp_lifts_a_can_never_passes_through_it_and_thin_air_lifts_nothing() {
    let setup = vpush_env::Setup::new(vpush_env::SetupConfig::default()).expect("setup");
    let config = GraspConfig::default();
    let scene = vpush_sim::Scene::from_json(
        r#"{"objects": [{"name": "tomato_soup_can", "position_m": [0.0, 0.85]},
                        {"name": "sugar_box", "position_m": [0.2, 0.9]}]}"#,
    )
    .expect("scene");
    let scene = setup.adopt_scene(scene).expect("settled");
    let mut env = vpush_env::ViewEnv::new(&setup);
    env.reset(&scene, 1).expect("3P");
    let map = env.map().expect("map");
    let board = map.config().board_top_z_m;
    let can = find_objects(map, 0.01, 100)
        .into_iter()
        .find(|o| o.label == Some(FIRST_OBJECT_LABEL))
        .expect("the can is in the map");
    let plan = plan_grasp(&can, GraspRule::Box, &config, board);
    let held =
        vpush_grasp::simulate_grasp(&scene, 0, &plan, &config, setup.physics()).expect("simulates");
    assert!(held.success, "{held:?}");
    assert!(
        held.touched == [true, true] && held.deepest_pad_m < 0.005,
        "{held:?}"
    );
    assert!(held.others_displacement_m[0] < 0.005, "{held:?}");
    // The fingers squeeze with at most their motors' force, and friction on the pads is what holds: at 1 N
    // (friction 0.5 on two pads holds 1 N, the can weighs 3.4 N) the can slips out.
    let weak = GraspConfig {
        sim: vpush_grasp::GraspSimConfig {
            grip_force_n: 1.0,
            ..config.sim.clone()
        },
        ..config.clone()
    };
    let slipped =
        vpush_grasp::simulate_grasp(&scene, 0, &plan, &weak, setup.physics()).expect("simulates");
    assert!(
        !slipped.success && slipped.touched == [true, true] && slipped.rise_m < 0.02,
        "{slipped:?}"
    );
    let mut air = plan.clone();
    air.point_m[0] -= 0.15;
    let missed =
        vpush_grasp::simulate_grasp(&scene, 0, &air, &config, setup.physics()).expect("simulates");
    assert!(
        !missed.success && missed.rise_m.abs() < 0.005 && missed.closed_gap_m < 1e-6,
        "{missed:?}"
    );
}
