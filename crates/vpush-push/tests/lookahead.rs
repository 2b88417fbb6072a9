//! The lookahead scorer on synthetic maps: an object standing in front of unknown space, seen from the 3P
//! views. What a push is forecast to uncover follows from where it moves the object.

use vpush_env::{Setup, SetupConfig};
use vpush_map::{OccupancyHeightMap, LABEL_NONE};
use vpush_push::{
    with_shorter_pushes, LookaheadConfig, LookaheadPushScorer, PushContext, PushForecast,
    PushProposal, PushScorer, PushUtility,
};
use vpush_views::GainConfig;

const BOX_LABEL: u16 = 7;
const NEIGHBOUR_LABEL: u16 = 8;

/// Cells with centres in a world rectangle (x0, y0, x1, y1).
fn cells_in(map: &OccupancyHeightMap, rect: [f32; 4]) -> Vec<usize> {
    let g = map.grid();
    let mut cells = Vec::new();
    for row in 0..g.rows {
        for col in 0..g.cols {
            let [x, y] = g.cell_centre(row, col);
            if x >= rect[0] && x < rect[2] && y >= rect[1] && y < rect[3] {
                cells.push(g.index(row, col));
            }
        }
    }
    cells
}

fn observe(map: &mut OccupancyHeightMap, cells: &[usize], height_m: f32, label: u16) {
    for &i in cells {
        for _ in 0..4 {
            map.observe_cell(i, height_m, label);
        }
    }
}

/// The board observed free except a 6 x 6 cm box 15 cm tall at x = 0, y 0.78..0.84 and the unknown space behind
/// it (y 0.84..1.0, x -0.05..0.05), with optionally a neighbour box touching it on its +x side.
fn shelf_with_a_box(setup: &Setup, neighbour: bool) -> OccupancyHeightMap {
    let mut map = setup.new_map().expect("map");
    let region = map.evaluation_region();
    let g = *map.grid();
    let [x0, y0] = g.cell_centre(region.row_begin, region.col_begin);
    let [x1, y1] = g.cell_centre(region.row_end - 1, region.col_end - 1);
    let board = cells_in(&map, [x0, y0, x1 + 0.001, y1 + 0.001]);
    let hidden = cells_in(&map, [-0.05, 0.84, 0.05, 1.0]);
    let free: Vec<usize> = board.into_iter().filter(|i| !hidden.contains(i)).collect();
    observe(&mut map, &free, 0.0, LABEL_NONE);
    let object = cells_in(&map, [-0.03, 0.78, 0.03, 0.84]);
    observe(&mut map, &object, 0.15, BOX_LABEL);
    if neighbour {
        let next = cells_in(&map, [0.035, 0.78, 0.095, 0.84]);
        observe(&mut map, &next, 0.15, NEIGHBOUR_LABEL);
    }
    map
}

fn push(direction_deg: f32, label: u16) -> PushProposal {
    PushProposal {
        start_m: [0.0, 0.78],
        start_cell: [0, 0],
        direction_rad: direction_deg.to_radians(),
        length_m: 0.05,
        object_label: label,
    }
}

fn scorer(setup: &Setup) -> LookaheadPushScorer {
    scorer_with(setup, LookaheadConfig::default())
}

fn scorer_with(setup: &Setup, config: LookaheadConfig) -> LookaheadPushScorer {
    LookaheadPushScorer::new(
        config,
        PushUtility::default(),
        &GainConfig::default(),
        setup.camera(),
        setup.views_3p(),
    )
    .expect("scorer")
}

fn forecast(
    setup: &Setup,
    map: &OccupancyHeightMap,
    proposals: &[PushProposal],
) -> Vec<PushForecast> {
    scorer(setup)
        .forecast(map, proposals, &[])
        .expect("forecast")
}

#[test]
fn a_sideways_push_uncovers_the_space_behind_a_box_and_a_push_of_nothing_uncovers_nothing() {
    let setup = Setup::new(SetupConfig::default()).expect("setup");
    let map = shelf_with_a_box(&setup, false);
    let f = forecast(&setup, &map, &[push(0.0, BOX_LABEL), push(0.0, 99)]);
    assert!(f[0].revealed_cells > 100.0, "{:?}", f[0]);
    assert!(
        f[0].entropy_gain > 0.0 && f[0].entropy_gain < 0.05,
        "{:?}",
        f[0]
    );
    assert_eq!(f[1], PushForecast::default(), "no object with that label");
}

#[test]
fn the_forecast_does_not_depend_on_the_other_proposals_or_their_order() {
    let setup = Setup::new(SetupConfig::default()).expect("setup");
    let map = shelf_with_a_box(&setup, false);
    let a = [
        push(0.0, BOX_LABEL),
        push(180.0, BOX_LABEL),
        push(90.0, BOX_LABEL),
    ];
    let b = [push(90.0, BOX_LABEL), push(0.0, BOX_LABEL)];
    let (fa, fb) = (forecast(&setup, &map, &a), forecast(&setup, &map, &b));
    assert_eq!(fa[0], fb[1]);
    assert_eq!(fa[2], fb[0]);
    assert_eq!(
        forecast(&setup, &map, &a),
        fa,
        "the same forecast every time"
    );
}

#[test]
fn a_box_pushed_into_its_neighbour_carries_it_along() {
    let setup = Setup::new(SetupConfig::default()).expect("setup");
    let alone = shelf_with_a_box(&setup, false);
    let touching = shelf_with_a_box(&setup, true);
    let free = forecast(&setup, &alone, &[push(0.0, BOX_LABEL)])[0];
    let chained = forecast(&setup, &touching, &[push(0.0, BOX_LABEL)])[0];
    assert!((free.displacement_m - 0.05).abs() < 1e-6, "{free:?}");
    // The neighbour starts 5 mm away, so it travels the push less that gap.
    assert!(
        chained.displacement_m > 0.09 && chained.displacement_m < 0.1,
        "{chained:?}"
    );
    let no_chains = scorer_with(
        &setup,
        LookaheadConfig {
            chains: false,
            ..LookaheadConfig::default()
        },
    );
    let alone_in_chain_map = no_chains
        .forecast(&touching, &[push(0.0, BOX_LABEL)], &[])
        .expect("forecast")[0];
    assert!((alone_in_chain_map.displacement_m - 0.05).abs() < 1e-6);
}

#[test]
fn the_scorer_declines_when_no_push_is_forecast_to_uncover_enough() {
    let setup = Setup::new(SetupConfig::default()).expect("setup");
    let map = shelf_with_a_box(&setup, false);
    let proposals = [push(0.0, BOX_LABEL)];
    let views = [];
    let context = PushContext {
        map: &map,
        proposals: &proposals,
        views: &views,
    };
    let gain = forecast(&setup, &map, &proposals)[0].entropy_gain;
    assert!(gain > 0.0 && gain < 0.01, "{gain}");
    let with_least = |min_forecast_gain: f32| {
        scorer_with(
            &setup,
            LookaheadConfig {
                min_forecast_gain,
                ..LookaheadConfig::default()
            },
        )
        .choose(&context)
        .expect("choice")
    };
    assert_eq!(with_least(0.0), Some(0));
    assert_eq!(with_least(0.5 * gain), Some(0));
    assert_eq!(with_least(2.0 * gain), None);
    assert_eq!(
        scorer(&setup).choose(&context).expect("choice"),
        None,
        "by default a push must be forecast to uncover 1 % of the region"
    );
}

#[test]
fn with_shorter_pushes_the_scorer_trades_what_a_push_uncovers_against_how_far_it_moves() {
    let setup = Setup::new(SetupConfig::default()).expect("setup");
    let map = shelf_with_a_box(&setup, false);
    let proposals = with_shorter_pushes(vec![push(0.0, BOX_LABEL)], &[0.6, 0.8]);
    let lengths: Vec<f32> = proposals.iter().map(|p| p.length_m).collect();
    assert_eq!(lengths, [0.05, 0.05 * 0.6, 0.05 * 0.8]);
    let f = forecast(&setup, &map, &proposals);
    // The box slides out of its shadow: the farther, the more it uncovers.
    assert!(
        f[0].entropy_gain > f[2].entropy_gain && f[2].entropy_gain > f[1].entropy_gain,
        "{f:?}"
    );
    let views = [];
    let context = PushContext {
        map: &map,
        proposals: &proposals,
        views: &views,
    };
    let chooser = |displacement_weight_per_m: f32| {
        let config = LookaheadConfig {
            shorten_to: vec![0.6, 0.8],
            min_forecast_gain: 0.0,
            ..LookaheadConfig::default()
        };
        let utility = PushUtility {
            displacement_weight_per_m,
            ..PushUtility::default()
        };
        let mut scorer = LookaheadPushScorer::new(
            config,
            utility,
            &GainConfig::default(),
            setup.camera(),
            setup.views_3p(),
        )
        .expect("scorer");
        assert_eq!(scorer.shorter_pushes(), [0.6, 0.8]);
        scorer.choose(&context).expect("choice")
    };
    assert_eq!(chooser(0.0), Some(0), "uncovering alone: the whole push");
    assert_eq!(chooser(100.0), Some(1), "moving dear: the shortest push");
}

#[test]
fn shorter_pushes_are_fractions_of_the_proposal_strictly_between_zero_and_one() {
    for bad in [vec![0.0], vec![1.0], vec![0.5, f32::NAN], vec![0.2; 5]] {
        let config = LookaheadConfig {
            shorten_to: bad.clone(),
            ..LookaheadConfig::default()
        };
        let error = config.validate().expect_err("refused").to_string();
        assert!(
            error.contains("push.lookahead.shorten_to"),
            "{bad:?}: {error}"
        );
    }
}
