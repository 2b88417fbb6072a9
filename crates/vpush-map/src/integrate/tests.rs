//! Frames whose observed cells are known.

use super::reveal::CellSums;
use super::*;
use crate::{CellState, MapConfig};
use glam::Mat3;

/// A camera 0.4 m above the board looking straight down, image x along world +x.
fn looking_down(height_m: f32) -> Affine3A {
    // Optical z = world -z, optical x = world +x, optical y = world -y.
    let rotation = Mat3::from_cols(Vec3::X, -Vec3::Y, -Vec3::Z);
    Affine3A::from_mat3_translation(rotation, Vec3::new(0.0, 0.9, 0.915 + height_m))
}

fn flat_board(k: &PinholeIntrinsics, height_m: f32) -> DepthImage {
    DepthImage::new(k.width, k.height, vec![height_m; k.pixel_count()], None).expect("sizes match")
}

#[test]
fn a_board_seen_from_above_is_observed_and_not_occupied() {
    let k = PinholeIntrinsics::from_vertical_fov(160, 120, 58f32.to_radians()).expect("valid");
    let mut map = OccupancyHeightMap::new(MapConfig::default()).expect("valid");
    let stats = map
        .integrate(&flat_board(&k, 0.4), &k, &looking_down(0.4))
        .expect("integrates");
    assert_eq!(stats.invalid_pixels, 0);
    assert!(stats.observed_cells > 10_000);
    assert_eq!(stats.hit_cells, 0);
    let counts = map.state_counts();
    assert_eq!(counts.occupied, 0);
    assert!(counts.uncertain > 10_000);
}

#[test]
fn nan_and_infinite_pixels_are_skipped_not_integrated() {
    let k = PinholeIntrinsics::from_vertical_fov(160, 120, 58f32.to_radians()).expect("valid");
    let mut image = flat_board(&k, 0.4);
    let bad = [f32::NAN, f32::INFINITY, f32::NEG_INFINITY, -1.0, 0.0];
    for (i, d) in image.depth_m_mut().iter_mut().enumerate() {
        if i % 3 == 0 {
            *d = bad[i % bad.len()];
        }
    }
    let mut map = OccupancyHeightMap::new(MapConfig::default()).expect("valid");
    let stats = map
        .integrate(&image, &k, &looking_down(0.4))
        .expect("integrates");
    assert_eq!(stats.invalid_pixels, k.pixel_count().div_ceil(3));
    assert!(map.log_odds().iter().all(|l| l.is_finite()));
    assert!(map.height_m().iter().all(|h| h.is_nan() || h.abs() < 1e-3));
}

#[test]
fn a_frame_of_invalid_pixels_changes_nothing() {
    let k = PinholeIntrinsics::from_vertical_fov(64, 48, 1.0).expect("valid");
    let image = DepthImage::new(64, 48, vec![0.0; 64 * 48], None).expect("sizes");
    let mut map = OccupancyHeightMap::new(MapConfig::default()).expect("valid");
    let stats = map
        .integrate(&image, &k, &looking_down(0.4))
        .expect("integrates");
    assert_eq!(stats.observed_cells, 0);
    assert_eq!(map.entropy(), 1.0);
}

#[test]
fn mismatched_sizes_and_bad_poses_are_errors() {
    let k = PinholeIntrinsics::from_vertical_fov(64, 48, 1.0).expect("valid");
    let image = DepthImage::new(32, 24, vec![0.5; 32 * 24], None).expect("sizes");
    let mut map = OccupancyHeightMap::new(MapConfig::default()).expect("valid");
    assert!(matches!(
        map.integrate(&image, &k, &looking_down(0.4)),
        Err(MapError::InvalidDepthImage(_))
    ));
    let image = DepthImage::new(64, 48, vec![0.5; 64 * 48], None).expect("sizes");
    let mut pose = looking_down(0.4);
    pose.translation.x = f32::NAN;
    assert!(matches!(
        map.integrate(&image, &k, &pose),
        Err(MapError::InvalidPose(_))
    ));
    assert!(DepthImage::new(64, 48, vec![0.5; 10], None).is_err());
}

#[test]
fn a_step_in_depth_fills_no_cells_between_its_two_sides() {
    // Left half of the image sees a 10 cm tall plateau, right half the board: the jump between them is an
    // occlusion edge, and no triangle may span it.
    let k = PinholeIntrinsics::from_vertical_fov(160, 120, 58f32.to_radians()).expect("valid");
    let mut image = flat_board(&k, 0.4);
    for v in 0..120 {
        for u in 0..80 {
            image.depth_m_mut()[v * 160 + u] = 0.3;
        }
    }
    let mut map = OccupancyHeightMap::new(MapConfig::default()).expect("valid");
    map.integrate(&image, &k, &looking_down(0.4))
        .expect("integrates");
    let grid = *map.grid();
    let mut occupied_cols = Vec::new();
    let row = grid.cell_of(0.0, 0.9).expect("inside").0;
    for col in 0..grid.cols {
        if map.state(row, col) == CellState::Occupied {
            occupied_cols.push(col);
        }
    }
    // The plateau ends at x = 0 (the optical axis); nothing occupied beyond the cell that holds x = 0.
    let edge_col = grid.cell_of(0.0, 0.9).expect("inside").1;
    assert!(
        occupied_cols.iter().all(|&c| c <= edge_col),
        "{:?}",
        occupied_cols.last()
    );
    assert!(!occupied_cols.is_empty());
}

#[test]
fn a_copy_of_a_map_integrates_the_next_frame_as_the_original_does() {
    let k = PinholeIntrinsics::from_vertical_fov(64, 48, 58f32.to_radians()).expect("intrinsics");
    let mut map = OccupancyHeightMap::new(MapConfig::default()).expect("map");
    map.integrate(&flat_board(&k, 0.4), &k, &looking_down(0.4))
        .expect("first frame");
    // The copy starts without working memory; the next frame must not see the difference.
    let mut copy = map.clone();
    let next = looking_down(0.3);
    map.integrate(&flat_board(&k, 0.3), &k, &next)
        .expect("original");
    copy.integrate(&flat_board(&k, 0.3), &k, &next)
        .expect("copy");
    // Bit for bit (unobserved heights are NaN, which `==` never matches).
    let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<u32>>();
    assert!(
        bits(map.log_odds()) == bits(copy.log_odds()),
        "log-odds differ"
    );
    assert!(
        bits(map.height_m()) == bits(copy.height_m()),
        "heights differ"
    );
    assert!(map.labels() == copy.labels(), "labels differ");
    assert!(
        map.observation_counts() == copy.observation_counts(),
        "counts differ"
    );
}

#[test]
fn a_map_prepared_for_a_camera_allocates_nothing_on_its_first_frame_and_maps_it_alike() {
    let (k, image, pose) = tilted_steps_frame(96, 72);
    let mut prepared = OccupancyHeightMap::new(MapConfig::default()).expect("map");
    prepared.prepare_frames(&k);
    let buffers = |map: &OccupancyHeightMap| {
        let (p, c) = (&map.scratch.pixels, &map.scratch.cells);
        let floats = [&p.xs, &p.ys, &p.zs, &p.ray_x, &p.ray_y, &c.top_z];
        let flags = [&p.inside, &p.linked_right, &p.linked_down];
        (
            floats.map(|b| (b.as_ptr(), b.len())),
            flags.map(|b| (b.as_ptr(), b.len())),
            c.top_label.as_ptr(),
        )
    };
    let before = buffers(&prepared);
    prepared.integrate(&image, &k, &pose).expect("prepared");
    assert!(buffers(&prepared) == before, "the first frame reallocated");
    let mut plain = OccupancyHeightMap::new(MapConfig::default()).expect("map");
    plain.integrate(&image, &k, &pose).expect("plain");
    let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<u32>>();
    assert!(bits(prepared.log_odds()) == bits(plain.log_odds()));
    assert!(bits(prepared.height_m()) == bits(plain.height_m()));
    assert!(prepared.labels() == plain.labels());
    // Another camera's frame is still integrated: the memory is made again for it.
    let (k2, image2, pose2) = tilted_steps_frame(64, 48);
    prepared
        .integrate(&image2, &k2, &pose2)
        .expect("another camera");
    plain
        .integrate(&image2, &k2, &pose2)
        .expect("another camera");
    assert!(bits(prepared.height_m()) == bits(plain.height_m()));
}

#[test]
fn what_a_frame_would_reveal_is_what_integrating_it_into_a_copy_reveals() {
    let k = PinholeIntrinsics::from_vertical_fov(96, 72, 58f32.to_radians()).expect("valid");
    // A board with a raised block in the middle of the image: hits, misses and occlusion edges.
    let mut image = flat_board(&k, 0.4);
    for v in 25..45 {
        for u in 35..60 {
            image.depth_m_mut()[v * 96 + u] = 0.3;
        }
    }
    let shifted = |dx: f32, dy: f32| {
        let mut pose = looking_down(0.4);
        pose.translation += glam::Vec3A::new(dx, dy, 0.0);
        pose
    };
    for uncertain_counts in [false, true] {
        let config = MapConfig {
            unknown_counts_uncertain: uncertain_counts,
            ..MapConfig::default()
        };
        let mut map = OccupancyHeightMap::new(config).expect("map");
        let mut scratch = FrameScratch::for_map(&map);
        // Each frame overlaps the ones before, so cells go from unknown to known and through the uncertain band.
        for (step, pose) in [
            shifted(0.0, 0.0),
            shifted(0.05, 0.0),
            shifted(0.0, 0.0),
            shifted(-0.08, 0.03),
        ]
        .iter()
        .enumerate()
        {
            let predicted = map
                .unknown_revealed_by(&mut scratch, &image, &k, pose)
                .expect("counts");
            let before = map.unknown_cell_count() as i64;
            map.integrate(&image, &k, pose).expect("integrates");
            let actual = before - map.unknown_cell_count() as i64;
            assert_eq!(
                predicted, actual,
                "frame {step}, uncertain counts {uncertain_counts}"
            );
            if step == 0 {
                assert!(actual > 1000, "the first frame reveals {actual} cells");
            }
        }
    }
}

#[test]
fn a_frame_integrated_inside_a_parallel_loop_gives_the_map_of_the_main_thread() {
    let k = PinholeIntrinsics::from_vertical_fov(96, 72, 58f32.to_radians()).expect("valid");
    let mut image = flat_board(&k, 0.4);
    for (i, d) in image.depth_m_mut().iter_mut().enumerate() {
        // Steps of height and a few holes: ties, occlusion edges and invalid pixels.
        *d = match i % 97 {
            0 => 0.0,
            n if n < 30 => 0.33,
            _ => 0.4,
        };
    }
    let poses = [looking_down(0.4), looking_down(0.35)];
    let mut on_main = OccupancyHeightMap::new(MapConfig::default()).expect("map");
    let main_stats: Vec<FrameIntegration> = poses
        .iter()
        .map(|pose| on_main.integrate(&image, &k, pose).expect("integrates"))
        .collect();
    // Inside a pool's worker the touches go straight into the cells, band after band.
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(2)
        .build()
        .expect("pool");
    let (in_loop, loop_stats) = pool.install(|| {
        assert!(rayon::current_thread_index().is_some());
        let mut map = OccupancyHeightMap::new(MapConfig::default()).expect("map");
        let stats: Vec<FrameIntegration> = poses
            .iter()
            .map(|pose| map.integrate(&image, &k, pose).expect("integrates"))
            .collect();
        (map, stats)
    });
    assert_eq!(main_stats, loop_stats);
    assert!(main_stats[0].observed_cells > 1000);
    assert_eq!(on_main.log_odds(), in_loop.log_odds());
    assert_eq!(on_main.observation_counts(), in_loop.observation_counts());
    assert_eq!(on_main.labels(), in_loop.labels());
    let heights =
        |m: &OccupancyHeightMap| m.height_m().iter().map(|h| h.to_bits()).collect::<Vec<_>>();
    assert_eq!(heights(&on_main), heights(&in_loop));
}

#[test]
fn a_counter_that_drops_pixels_counts_what_integrating_every_pixel_reveals() {
    // Grazing, tilted views of steps and holes at two sizes (large footprints at the smaller): most pixels of
    // the later frames look at known cells and are dropped, those near unknown cells are covered.
    for (w, h) in [(160, 120), (48, 36)] {
        let k = PinholeIntrinsics::from_vertical_fov(w, h, 58f32.to_radians()).expect("valid");
        let mut image = flat_board(&k, 0.4);
        let wu = w as usize;
        for (i, d) in image.depth_m_mut().iter_mut().enumerate() {
            let (u, v) = (i % wu, i / wu);
            let step = (u * 7 / wu + v * 5 / h as usize) % 3;
            *d = match (i * 7919) % 53 {
                0 => f32::NAN,
                _ => 0.3 + 0.003 * (v * 160 / wu) as f32 - 0.04 * step as f32,
            };
        }
        let pose = |pitch_deg: f32, dx: f32, dy: f32| {
            let rotation = Mat3::from_rotation_x(pitch_deg.to_radians())
                * Mat3::from_cols(Vec3::X, -Vec3::Y, -Vec3::Z);
            Affine3A::from_mat3_translation(rotation, Vec3::new(dx, 0.8 + dy, 1.25))
        };
        let mut map = OccupancyHeightMap::new(MapConfig::default()).expect("map");
        let mut scratch = FrameScratch::for_map(&map);
        let poses = [
            pose(30.0, 0.0, 0.0),
            pose(35.0, 0.04, 0.02),
            pose(25.0, -0.06, 0.05),
            pose(40.0, 0.1, -0.03),
            pose(30.0, 0.0, 0.01),
        ];
        for (step, pose) in poses.iter().enumerate() {
            let predicted = map
                .reveal_counter()
                .unknown_revealed_by(&mut scratch, &image, &k, pose)
                .expect("counts");
            let before = map.unknown_cell_count() as i64;
            map.integrate(&image, &k, pose).expect("integrates");
            let actual = before - map.unknown_cell_count() as i64;
            assert_eq!(predicted, actual, "{w} x {h}, frame {step}");
            assert!(actual > 0, "{w} x {h}, frame {step} reveals nothing");
        }
    }
}

/// A tilted view of steps of three heights at `w x h`, with NaN and 1e30 depths among them: frames whose
/// footprints the lanes must drop and keep as the scalar pass does.
fn tilted_steps_frame(w: u32, h: u32) -> (PinholeIntrinsics, DepthImage, Affine3A) {
    let k = PinholeIntrinsics::from_vertical_fov(w, h, 58f32.to_radians()).expect("valid");
    let mut image = flat_board(&k, 0.4);
    let wu = w as usize;
    for (i, d) in image.depth_m_mut().iter_mut().enumerate() {
        let (u, v) = (i % wu, i / wu);
        // And a run of columns without a point, wider than a group of the lanes (some rows seeing nothing,
        // others beyond the map's z band).
        let no_point = u >= wu / 3 && u < wu / 3 + 19;
        *d = match (i * 7919) % 41 {
            _ if no_point && v % 2 == 0 => f32::NAN,
            _ if no_point => 9.0,
            0 => f32::NAN,
            1 => 1e30,
            _ => 0.3 + 0.003 * v as f32 - 0.04 * ((u * 5 / wu + v * 3 / h as usize) % 3) as f32,
        };
    }
    let rotation = Mat3::from_rotation_x(0.55) * Mat3::from_cols(Vec3::X, -Vec3::Y, -Vec3::Z);
    let pose = Affine3A::from_mat3_translation(rotation, Vec3::new(0.01, 0.8, 1.25));
    (k, image, pose)
}

/// Every touch of a frame's footprints, band by band, in order: the cell, the height's bits and the label.
fn every_touch<L: PixelLinks>(footprints: &Footprints<'_, L>, h: u32) -> Vec<(u32, u32, u16)> {
    let mut all = Vec::new();
    for band in 0..(h as usize).div_ceil(FOOTPRINT_BAND_ROWS) {
        footprints.cover_band(band, &|_| true, |t| {
            all.push((t.index, t.z.to_bits(), t.label))
        });
    }
    all
}

/// The first place two lists of touches differ, if any (the lists are too long to print whole).
fn first_difference<T: PartialEq + Copy>(
    a: &[T],
    b: &[T],
) -> Option<(usize, Option<T>, Option<T>)> {
    (0..a.len().max(b.len()))
        .map(|i| (i, a.get(i).copied(), b.get(i).copied()))
        .find(|(_, x, y)| x != y)
}

#[test]
fn footprints_covered_after_the_lanes_drop_pixels_touch_what_every_pixel_touches() {
    if !lanes::has_avx2() {
        return;
    }
    // From footprints of many cells (61 x 37) to footprints of at most one (640 x 480), which the lanes cover.
    for (w, h) in [(160, 120), (61, 37), (640, 480)] {
        let (k, mut image, pose) = tilted_steps_frame(w, h);
        let labels = (0..image.depth_m().len()).map(|i| (i % 5) as u16).collect();
        image = DepthImage::new(w, h, image.depth_m().to_vec(), Some(labels)).expect("sizes");
        let map = OccupancyHeightMap::new(MapConfig::default()).expect("map");
        let mut pixels = PixelBuffers::default();
        map.world_points(&mut pixels, &image, &k, &pose);
        map.link_pixels(&mut pixels, &image, map.surface_test(&pose));
        let links = LinkTables {
            right: &pixels.linked_right,
            down: &pixels.linked_down,
        };
        let mut footprints = map.footprints(&pixels, &image, &k, &pose, links);
        let touches = |footprints: &Footprints<'_, _>| every_touch(footprints, h);
        let every_pixel = touches(&footprints);
        let tables = [&pixels.linked_right[..], &pixels.linked_down[..]];
        footprints.lanes = map
            .footprint_lanes(&pixels, &footprints, Some(tables))
            .where_supported();
        assert!(footprints.lanes.is_some());
        let in_lanes = touches(&footprints);
        assert_eq!(
            first_difference(&in_lanes, &every_pixel),
            None,
            "{w} x {h}: (touch, with the lanes, every pixel)"
        );
        assert!(
            every_pixel.len() > 1000,
            "{w} x {h}: {} touches",
            every_pixel.len()
        );
    }
}

#[test]
fn a_count_touches_the_wanted_cells_that_integrating_every_pixel_touches() {
    // Wanted cells in sparse patches, so that the boxes of most pixels miss them and some reach them; and a
    // pattern of single cells, whose boxes are smallest.
    let patches = |row: usize, col: usize| {
        (row / 9 + col / 13).is_multiple_of(7) && (row * 31 + col * 17) % 5 < 2
    };
    let singles = |row: usize, col: usize| (row * 131 + col * 71).is_multiple_of(97);
    // And a wall seen head-on, whose footprints have no area seen from above: only its points touch cells.
    // The z band cuts its first and last rows, so that the interior rows' points are the ones that count.
    let wall = |w: u32, h: u32| {
        let k = PinholeIntrinsics::from_vertical_fov(w, h, 58f32.to_radians()).expect("valid");
        let rotation = Mat3::from_cols(Vec3::X, -Vec3::Z, Vec3::Y);
        let pose = Affine3A::from_mat3_translation(rotation, Vec3::new(0.02, 0.5, 1.025));
        (k, flat_board(&k, 0.4), pose)
    };
    let frames =
        [(160, 120), (61, 37)].map(|(w, h)| (format!("{w} x {h}"), tilted_steps_frame(w, h)));
    let frames = frames
        .into_iter()
        .chain([("the wall".to_string(), wall(160, 120))]);
    for (frame, (k, image, pose)) in frames {
        let map = OccupancyHeightMap::new(MapConfig::default()).expect("map");
        let cols = map.grid.cols;
        type Pattern<'p> = &'p dyn Fn(usize, usize) -> bool;
        let patterns: [(&str, Pattern<'_>); 2] = [("patches", &patches), ("singles", &singles)];
        for (name, pattern) in patterns {
            let wanted = CellSums::of(map.grid.rows, cols, |i| {
                pattern(i / cols, i % cols) && map.evaluation.contains(i / cols, i % cols)
            });
            let mut scratch = FrameScratch::for_map(&map);
            map.touch_frame(&mut scratch, &image, &k, &pose, |i| wanted.contains(i));
            let every_pixel = scratch.cells.touched_count();
            assert!(every_pixel > 0, "{frame}, {name}: no cell");
            for lanes in [false, lanes::has_avx2()] {
                let mut scratch = FrameScratch::for_map(&map);
                for repeat in 0..2 {
                    let counted =
                        map.count_touched(&mut scratch, (&image, &k, &pose), &wanted, lanes);
                    assert_eq!(
                        counted, every_pixel,
                        "{frame}, {name}, lanes {lanes}, count {repeat}"
                    );
                }
            }
        }
    }
}

/// Each touched cell of a frame's scratch, in cell order, with its highest z's bits and label; then the scratch
/// is left untouched.
fn frame_tops(scratch: &mut FrameScratch) -> Vec<(usize, u32, u16)> {
    let mut tops = Vec::new();
    scratch
        .cells
        .drain(|index, z, label| tops.push((index, z.to_bits(), label)));
    tops.sort_unstable();
    tops
}

#[test]
fn a_frame_covered_band_by_band_ends_with_the_heights_and_labels_of_the_frames_order() {
    // A flat board from close above (pixels smaller than cells, points and footprints at one height: a band's
    // last footprints tie the next band's first points in their cells) and tilted steps, each pixel labelled
    // by its row, so a tie won by the wrong touch shows in the label.
    let k = PinholeIntrinsics::from_vertical_fov(320, 240, 58f32.to_radians()).expect("valid");
    let flat = (k, flat_board(&k, 0.2), looking_down(0.2));
    for (k, image, pose) in [flat, tilted_steps_frame(96, 72), tilted_steps_frame(64, 48)] {
        let w = k.width as usize;
        let labels = (0..k.pixel_count()).map(|i| (i / w) as u16).collect();
        let image = DepthImage::new(k.width, k.height, image.depth_m().to_vec(), Some(labels))
            .expect("sizes match");
        let map = OccupancyHeightMap::new(MapConfig::default()).expect("map");
        let all = |_: u32| true;
        let mut scratch = FrameScratch::for_map(&map);
        let in_order = map.touch_frame_in_parallel(&mut scratch, (&image, &k, &pose), all);
        let tops_in_order = frame_tops(&mut scratch);
        // Fresh memory, so that no step can read what the other schedule left in the pixel buffers.
        let mut scratch = FrameScratch::for_map(&map);
        let in_bands = map.touch_frame_in_bands(&mut scratch, (&image, &k, &pose), &all);
        let tops_in_bands = frame_tops(&mut scratch);
        assert_eq!(in_order, in_bands);
        assert!(tops_in_order.len() > 1000, "{}", tops_in_order.len());
        assert_eq!(
            first_difference(&tops_in_order, &tops_in_bands),
            None,
            "{} x {}",
            k.width,
            k.height
        );
        // The flags are cleared with the cells: a second frame into the same scratch is the first again.
        map.touch_frame_in_bands(&mut scratch, (&image, &k, &pose), &all);
        assert_eq!(frame_tops(&mut scratch), tops_in_bands);
    }
}

#[test]
fn a_point_that_ties_a_footprint_of_an_earlier_band_wins_as_in_the_frames_order() {
    // Touches of a few cells at a few heights (ties, and 0.0 against -0.0), each with its own label, in bands:
    // applied in the frame's order (every point, then every footprint) and band by band must end alike.
    let heights = [1.0f32, 2.0, 0.0, -0.0, 1.0];
    let touch = |n: usize| CellTouch {
        index: ((n * 7) % 11) as u32,
        z: heights[(n * 13) % heights.len()],
        label: n as u16,
    };
    let bands: Vec<(Vec<CellTouch>, Vec<CellTouch>)> = (0..6)
        .map(|b| {
            let points = (0..5).map(|k| touch(100 * b + k)).collect();
            let footprints = (0..5).map(|k| touch(100 * b + 50 + 3 * k)).collect();
            (points, footprints)
        })
        .collect();
    let tops = |cells: &mut CellTops| {
        let mut tops = Vec::new();
        cells.drain(|index, z, label| tops.push((index, z.to_bits(), label)));
        tops.sort_unstable();
        tops
    };
    let mut cells = FrameScratch::new(11).cells;
    // The frame's order: the highest z wins, the first on a tie.
    let mut first = std::collections::BTreeMap::<usize, (f32, u16)>::new();
    let points = bands.iter().flat_map(|b| &b.0);
    for t in points.chain(bands.iter().flat_map(|b| &b.1)) {
        let top = first
            .entry(t.index as usize)
            .or_insert((f32::NEG_INFINITY, 0));
        if t.z > top.0 {
            *top = (t.z, t.label);
        }
    }
    let in_order: Vec<_> = first
        .into_iter()
        .map(|(i, (z, label))| (i, z.to_bits(), label))
        .collect();
    for (points, footprints) in &bands {
        points.iter().for_each(|&t| cells.apply_point(t));
        footprints.iter().for_each(|&t| cells.apply_footprint(t));
    }
    let in_bands = tops(&mut cells);
    assert_eq!(in_bands, in_order);
    // Some cell's highest z came from a point that a footprint before it tied.
    let tied = bands.iter().enumerate().any(|(b, (_, footprints))| {
        footprints.iter().any(|f| {
            let later = bands[b + 1..].iter().flat_map(|l| &l.0);
            later.into_iter().any(|p| {
                p.index == f.index
                    && p.z == f.z
                    && in_bands.contains(&(p.index as usize, p.z.to_bits(), p.label))
            })
        })
    });
    assert!(tied, "no point won a tie over an earlier band's footprint");
}

/// A map and a frame's touched cells with values at every edge of the update: log-odds at and beyond their
/// bounds, counts at their ceiling, no height yet and heights on both sides of the old, heights at the hit
/// threshold; cells at the grid's end, in a group of eight that the end cuts short.
fn map_with_touched_cells(
    height_update: crate::HeightUpdate,
) -> (OccupancyHeightMap, FrameScratch) {
    let config = MapConfig {
        // 501 columns: the grid's last group of eight cells is cut short.
        x_range_m: [-0.5, 0.502],
        height_update,
        ..MapConfig::default()
    };
    let mut map = OccupancyHeightMap::new(config).expect("map");
    let n = map.grid.cell_count();
    assert!(!n.is_multiple_of(8), "{n} cells");
    let hash =
        |i: usize, salt: usize| (i.wrapping_mul(2_654_435_761) ^ salt).wrapping_mul(40_503) % 1000;
    let (board, occupied) = (map.config.board_top_z_m, map.config.occupied_height_m);
    // Old heights as a frame measures them, so that some tie the frame's.
    let measured = |above: f32| (board + above) - board;
    for i in 0..n {
        map.log_odds[i] = [-2.0, 3.5, 3.4, -1.9, 0.0, 1.3][hash(i, 1) % 6];
        map.observations[i] = [0, 1, u16::MAX, u16::MAX - 1][hash(i, 2) % 4];
        map.height_m[i] = [f32::NAN, measured(0.02), measured(0.05)][hash(i, 3) % 3];
        map.labels[i] = (hash(i, 4) % 7) as u16;
    }
    let mut scratch = FrameScratch::for_map(&map);
    for i in (0..n).filter(|&i| hash(i, 5) % 3 != 0 || i + 8 > n) {
        let cells = &mut scratch.cells;
        cells.touched[i / 64] |= 1 << (i % 64);
        cells.top_z[i] = board + [occupied, 0.0, 0.05, 0.02, 0.1, -0.01][hash(i, 6) % 6];
        cells.top_label[i] = (hash(i, 7) % 9) as u16;
        cells.by_footprint[i] = hash(i, 8) % 2 == 0;
    }
    (map, scratch)
}

#[test]
fn observing_cells_in_lanes_updates_the_map_as_cell_by_cell() {
    for rule in [crate::HeightUpdate::Max, crate::HeightUpdate::Latest] {
        let (mut in_lanes, mut lanes_scratch) = map_with_touched_cells(rule);
        let (mut one_by_one, mut scratch) = map_with_touched_cells(rule);
        let mut stats = FrameIntegration::default();
        in_lanes.observe_touched(&mut lanes_scratch, &mut stats);
        let (board, occupied) = (
            one_by_one.config.board_top_z_m,
            one_by_one.config.occupied_height_m,
        );
        let mut hits = 0;
        let observed = scratch.cells.touched_count();
        scratch.cells.drain(|i, top_z, label| {
            hits += usize::from(top_z - board > occupied);
            one_by_one.observe_cell(i, top_z - board, label);
        });
        let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<u32>>();
        assert!(
            bits(&in_lanes.log_odds) == bits(&one_by_one.log_odds),
            "{rule:?}: log-odds"
        );
        assert!(
            bits(&in_lanes.height_m) == bits(&one_by_one.height_m),
            "{rule:?}: heights"
        );
        assert!(
            in_lanes.observations == one_by_one.observations,
            "{rule:?}: counts"
        );
        assert!(in_lanes.labels == one_by_one.labels, "{rule:?}: labels");
        assert_eq!(
            (stats.observed_cells, stats.hit_cells),
            (observed, hits),
            "{rule:?}"
        );
        assert!(
            hits > 1000 && observed > hits,
            "{rule:?}: {hits} hits of {observed}"
        );
        // Every cell is left untouched for the next frame.
        let cells = &lanes_scratch.cells;
        assert!(cells.touched.iter().all(|&w| w == 0));
        assert!(cells.top_z.iter().all(|&z| z == f32::NEG_INFINITY));
        assert!(cells.by_footprint.iter().all(|&f| !f));
    }
}
