//! Counts interior cells of the map that recorded a wall or the board above (by label anywhere, or a height
//! above the tallest object in the 1 cm ring along the walls) after 3P and three random views of the action space, over many scenes: the walls must not
//! leak into the board's border. Twenty episodes by default; the soak is
//! `VPUSH_SOAK_EPISODES=1000 cargo test --release -p vpush-env --test walls -- --nocapture`.
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use vpush_env::scan_views;
use vpush_map::{MapConfig, OccupancyHeightMap};
use vpush_sim::{
    sample_scene, CameraConfig, PhysicsConfig, Renderer, SceneSamplerConfig, ShelfGeometry,
    ToolTipPose, LABEL_BACK_WALL, LABEL_LEFT_WALL, LABEL_RIGHT_WALL, LABEL_UPPER_BOARD,
    THREE_P_VIEWS,
};

#[test]
fn no_wall_reaches_the_interior_of_the_map() -> Result<(), Box<dyn std::error::Error>> {
    let episodes: u64 = std::env::var("VPUSH_SOAK_EPISODES")
        .ok()
        .and_then(|a| a.parse().ok())
        .unwrap_or(20);
    let camera = CameraConfig {
        width: 320,
        height: 240,
        ..CameraConfig::default()
    };
    let (shelf, sampler, physics) = (
        ShelfGeometry::default(),
        SceneSamplerConfig::default(),
        PhysicsConfig::default(),
    );
    let (mut leaking_episodes, mut leaking_cells, mut highest) = (0, 0, 0.0f32);
    for seed in 0..episodes {
        let scene = sample_scene(seed, &shelf, &sampler, &physics)?;
        let tallest = scene
            .objects
            .iter()
            .map(|o| o.shape.world_aabb(o.position(), o.orientation()).1.z)
            .fold(0.0f32, f32::max)
            - shelf.board_top_z_m;
        let renderer = Renderer::new(&scene, &camera)?;
        let mut map = OccupancyHeightMap::new(MapConfig::default())?;
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut views = THREE_P_VIEWS.to_vec();
        for _ in 0..3 {
            views.push(ToolTipPose::from_array([
                rng.random_range(-0.34..0.34),
                rng.random_range(0.45..0.70),
                rng.random_range(0.97..1.17),
                rng.random_range(-15.0..15.0),
                rng.random_range(0.0..20.0),
            ]));
        }
        scan_views(&renderer, &mut map, &views, seed)?;
        let r = map.evaluation_region();
        let mut cells = 0;
        for row in r.row_begin..r.row_end {
            for col in r.col_begin..r.col_end {
                let i = map.grid().index(row, col);
                let label = map.labels()[i];
                let wall = [
                    LABEL_BACK_WALL,
                    LABEL_LEFT_WALL,
                    LABEL_RIGHT_WALL,
                    LABEL_UPPER_BOARD,
                ]
                .contains(&label);
                let h = map.height_m()[i];
                // The ring of five cells (1 cm) along the side and back walls.
                let ring = col < r.col_begin + 5 || col + 5 >= r.col_end || row + 5 >= r.row_end;
                if wall || (ring && h.is_finite() && h > tallest + 0.005) {
                    println!("seed {seed}: cell ({row}, {col}) label {label} height {:.1} mm, tallest object {:.1} mm", 1000.0 * h, 1000.0 * tallest);
                    cells += 1;
                    highest = highest.max(h);
                }
            }
        }
        if cells > 0 {
            leaking_episodes += 1;
            leaking_cells += cells;
        }
    }
    println!("{episodes} episodes: {leaking_episodes} with wall cells inside the interior ({leaking_cells} cells, highest {:.0} mm)", 1000.0 * highest);
    assert_eq!(
        leaking_cells, 0,
        "walls leaked into the interior in {leaking_episodes} of {episodes} episodes"
    );
    Ok(())
}
