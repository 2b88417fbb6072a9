"""The map and the world from Python: numpy depth in, layers out without a copy, the same map as Rust's,
errors as exceptions."""

import json
import subprocess

import numpy as np
import pytest

import vpush
from conftest import SMALL_CAMERA

DOWN = np.array(
    [[1, 0, 0, 0.0], [0, -1, 0, 0.9], [0, 0, -1, 1.315], [0, 0, 0, 1]], dtype=np.float32
)  # a camera 40 cm above the board, looking straight down


def intrinsics(width=160, height=120, f=110.0):
    return {"width": width, "height": height, "fx": f, "fy": f, "cx": width / 2, "cy": height / 2}


def test_a_flat_depth_image_maps_the_board_under_the_camera():
    grid_map = vpush.new_map()
    assert grid_map.entropy() == 1.0
    stats = grid_map.integrate(np.full((120, 160), 0.4, np.float32), intrinsics(), DOWN)
    assert stats["observed_cells"] > 0 and stats["valid_pixels"] == 120 * 160
    assert grid_map.coverage() > 0.3
    state = grid_map.state
    assert state.dtype == np.int8 and set(np.unique(state)) <= {0, 1, 2, 3}
    counts = grid_map.state_counts()
    geometry = grid_map.geometry()
    assert state.shape == (geometry["rows"], geometry["cols"])
    assert sum(counts.values()) > 0


def test_stored_layers_are_read_only_views_of_the_map_that_follow_it():
    grid_map = vpush.new_map()
    log_odds = grid_map.log_odds
    assert log_odds.base is grid_map, "a view, not a copy"
    assert not log_odds.flags.writeable
    with pytest.raises(ValueError):
        log_odds[0, 0] = 1.0
    assert np.all(log_odds == 0)
    grid_map.integrate(np.full((120, 160), 0.4, np.float32), intrinsics(), DOWN)
    assert np.any(log_odds != 0), "the view shows the map as it is now"
    kept = grid_map.height_m.copy()
    grid_map.clear()
    assert np.all(np.isnan(grid_map.height_m)) and not np.all(np.isnan(kept))
    for name, dtype in [("height_m", np.float32), ("labels", np.uint16), ("observations", np.uint16)]:
        assert getattr(grid_map, name).dtype == dtype
    assert grid_map.probability.dtype == np.float32


def test_the_3p_map_from_python_is_the_map_vpush_map_writes(vpush_bin, tmp_path):
    seed = 1000005
    subprocess.run([str(vpush_bin), "map", "--seed", str(seed), "--out", str(tmp_path)], check=True, capture_output=True)
    report = json.load(open(tmp_path / "report.json"))
    world = vpush.World()
    scene = world.sample_scene(seed)
    assert scene.seed == seed and len(scene.objects()) == report["objects"]
    grid_map = world.three_p(scene, seed=seed)
    assert np.float32(grid_map.entropy()) == np.float32(report["entropy"])
    assert grid_map.state_counts() == report["state_counts"]


def test_rendered_images_integrated_from_python_map_the_scene_whatever_the_input_dtype():
    world = vpush.World(**SMALL_CAMERA)
    scene = world.sample_scene(1000005)
    again = vpush.Scene.from_json(scene.to_json())
    assert again.to_json() == scene.to_json()
    k = world.intrinsics()
    poses = [[0.0, 0.55, 1.1, 0.0, 20.0], [-0.2, 0.55, 1.05, -10.0, 15.0]]
    maps = []
    for dtype in (np.float32, np.float64):
        grid_map = world.new_map()
        for pose in poses:
            depth, labels = world.render(scene, np.asarray(pose, dtype))
            assert depth.shape == (k["height"], k["width"]) and labels.dtype == np.uint16
            grid_map.integrate(depth.astype(dtype), k, world.world_from_camera(pose).astype(dtype), labels)
        maps.append(grid_map)
    assert maps[0].entropy() < 0.9
    assert np.array_equal(maps[0].log_odds, maps[1].log_odds)
    assert np.array_equal(maps[0].labels, maps[1].labels)
    assert set(np.unique(maps[0].labels)) & {o["label"] for o in scene.objects()}, "objects are labelled"


def test_the_planners_choose_a_view_of_a_map():
    world = vpush.World(**SMALL_CAMERA)
    scene = world.sample_scene(1000006)
    grid_map = world.three_p(scene, seed=1000006)
    assert grid_map.entropy() < 1.0
    for planner in ["random", "rse", "gmc", "oracle", "learned"]:
        pose, candidate = world.plan(planner, grid_map, scene, seed=1)
        assert pose.shape == (5,) and candidate is not None
    first, _ = world.plan("gmc", grid_map, scene, seed=1)
    again, _ = world.plan("gmc", grid_map, scene, seed=1)
    assert np.array_equal(first, again)
    _, chosen = world.plan("gmc", grid_map, scene, seed=1)
    _, other = world.plan("gmc", grid_map, scene, seed=1, visited=[chosen])
    assert other != chosen
    assert set(vpush.planner_names()) >= {"random", "rse", "gmc", "oracle", "learned", "paper"}
    with pytest.raises(ValueError, match="unknown planner"):
        world.plan("nosuch", grid_map, scene)


@pytest.mark.parametrize(
    "depth, k, pose, match",
    [
        (np.zeros((120, 161), np.float32), intrinsics(), DOWN, "depth: shape"),
        (np.zeros((120, 160), np.float32), {"width": 160}, DOWN, "intrinsics: no 'height'"),
        (np.zeros((120, 160), np.float32), intrinsics(f=-1.0), DOWN, "focal|fx"),
        (np.zeros((120, 160), np.float32), intrinsics(), DOWN[:3], "world_from_camera: shape"),
        (np.zeros((120, 160), np.float32), intrinsics(), DOWN * 2, "last row|rotation"),
        (np.zeros((120, 160), np.float32), intrinsics(), np.where(np.eye(4) > 0, np.nan, DOWN), "finite"),
    ],
)
def test_bad_frames_are_value_errors_and_change_nothing(depth, k, pose, match):
    grid_map = vpush.new_map()
    with pytest.raises(ValueError, match=match):
        grid_map.integrate(depth, k, np.asarray(pose, np.float32))
    assert grid_map.entropy() == 1.0


def test_nan_depth_is_no_measurement():
    grid_map = vpush.new_map()
    depth = np.full((120, 160), np.nan, np.float32)
    stats = grid_map.integrate(depth, intrinsics(), DOWN)
    assert stats["valid_pixels"] == 0 and grid_map.entropy() == 1.0
