"""vpush/ShelfView-v0: Gymnasium's checker, determinism, the same trajectory as the Rust evaluation, settings
and errors."""

import json
import subprocess
import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import vpush
from conftest import SMALL_CAMERA


def checked_without_warnings(env):
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env)
    assert [str(w.message) for w in caught] == []


def test_the_gymnasium_checker_passes_for_the_vector_and_the_dict_observation():
    checked_without_warnings(gym.make("vpush/ShelfView-v0", **SMALL_CAMERA).unwrapped)
    checked_without_warnings(gym.make("vpush/ShelfView-v0", observation="dict", **SMALL_CAMERA).unwrapped)


def rollout(env, seed, steps=4):
    obs, info = env.reset(seed=seed)
    trace = [(obs.copy(), 0.0, False, False, info["entropy"])]
    rng = np.random.default_rng(seed)
    for _ in range(steps):
        obs, reward, terminated, truncated, info = env.step(rng.uniform(-1, 1, 5).astype(np.float32))
        trace.append((obs.copy(), reward, terminated, truncated, info["entropy"]))
        if terminated or truncated:
            break
    return trace


def test_the_same_seed_gives_the_same_trajectory_bit_for_bit_and_another_seed_another():
    env = vpush.ShelfViewEnv(**SMALL_CAMERA)
    first, again, other = rollout(env, 11), rollout(env, 11), rollout(env, 12)
    assert len(first) == len(again)
    for a, b in zip(first, again):
        assert np.array_equal(a[0], b[0]) and a[1:] == b[1:]
    assert not np.array_equal(first[0][0], other[0][0]) or first[0][4] != other[0][4]


def test_resets_without_a_seed_take_the_next_scene():
    env = vpush.ShelfViewEnv(**SMALL_CAMERA)
    _, info = env.reset(seed=40)
    assert info["seed"] == 40
    assert env.reset()[1]["seed"] == 41
    assert env.reset(options={"scene_seed": 7})[1]["seed"] == 7
    assert env.reset()[1]["seed"] == 42
    assert vpush.ShelfViewEnv(**SMALL_CAMERA).reset()[1]["seed"] == 0


def test_python_takes_the_same_views_and_reaches_the_same_map_as_the_rust_evaluation(vpush_bin, tmp_path):
    seed, views = 1000003, 4
    subprocess.run(
        [str(vpush_bin), "eval", "views", "--planners", "gmc", "--scenes", "1", "--seed-start", str(seed),
         "--views", str(views), "--fixed-views", "--out", str(tmp_path)],
        check=True, capture_output=True,
    )
    episode = json.load(open(tmp_path / "eval.json"))["episodes"][0][0]
    env = vpush.ShelfViewEnv(encoder="zero")
    _, info = env.reset(seed=seed)
    assert np.float32(info["entropy"]) == np.float32(episode["entropy_3p"])
    for pose, metrics in zip(episode["poses"], episode["per_view"][1:]):
        _, _, terminated, truncated, info = env.step(env.plan("gmc"))
        want = np.float32([pose[k] for k in ("x_m", "y_m", "z_m", "yaw_deg", "pitch_deg")])
        assert np.array_equal(np.float32(info["pose"]), want)
        assert np.float32(info["entropy"]) == np.float32(metrics["entropy"])
        assert info["miou"] == metrics["miou"]
        if terminated or truncated:
            break


def test_settings_go_by_section_or_dotted_path_and_reach_the_effective_config():
    env = vpush.ShelfViewEnv(camera={"width": 96}, **{"camera.height": 72, "env.termination.max_steps": 3})
    text = env.config_toml()
    assert "width = 96" in text and "height = 72" in text and "max_steps = 3" in text
    assert env.core.max_steps == 3
    env.reset(seed=1)
    steps = 0
    truncated = terminated = False
    while not (terminated or truncated):
        _, _, terminated, truncated, _ = env.step(np.zeros(5, np.float32))
        steps += 1
    assert steps <= 3


def test_a_toml_file_is_read_under_the_settings(tmp_path):
    path = tmp_path / "small.toml"
    path.write_text("[camera]\nwidth = 80\nheight = 60\n")
    text = vpush.effective_config(path, **{"camera.width": 64})
    assert "width = 64" in text and "height = 60" in text


@pytest.mark.parametrize(
    "settings, names",
    [
        ({"camera": {"widht": 3}}, "widht"),
        ({"camera.width": 0}, "camera.width"),
        ({"nosuchsection.x": 1}, "nosuchsection"),
        ({"camera.width": None}, "None"),
        ({"camera.width": float("nan")}, "settings"),
    ],
)
def test_a_wrong_setting_is_a_value_error_naming_it(settings, names):
    with pytest.raises(ValueError, match=names):
        vpush.ShelfViewEnv(**settings)


def test_wrong_actions_and_calls_out_of_order_are_exceptions_that_change_nothing():
    env = vpush.ShelfViewEnv(**SMALL_CAMERA)
    with pytest.raises(RuntimeError, match="reset"):
        env.step(np.zeros(5, np.float32))
    env.reset(seed=2)
    before = env.core.observation()
    for bad, match in [
        (np.full(5, np.nan, np.float32), "outside"),
        (np.full(5, 1.5, np.float32), "outside"),
        (np.zeros(4, np.float32), "shape"),
        (np.zeros((1, 5), np.float32), "shape"),
        (["a"] * 5, "could not convert"),
    ]:
        with pytest.raises(ValueError, match=match):
            env.step(bad)
    assert np.array_equal(env.core.observation(), before)
    with pytest.raises(ValueError, match="seed"):
        env.reset(seed=-1)
    with pytest.raises(ValueError, match="planner"):
        env.plan("nosuch")


def test_render_gives_the_occupancy_picture_and_info_the_truth_metrics():
    env = vpush.ShelfViewEnv(render_mode="rgb_array", **SMALL_CAMERA)
    _, info = env.reset(seed=5)
    picture = env.render()
    assert picture.dtype == np.uint8 and picture.ndim == 3 and picture.shape[2] == 3
    assert picture.shape[0] > 100 and picture.shape[1] > 100
    for key in ("entropy", "coverage", "entropy_3p", "miou", "occupied_iou", "ece", "false_free_rate"):
        assert key in info
    _, _, _, _, info = env.step(env.plan("oracle"))
    for key in ("ig", "motion_cost_m", "collision", "collision_with", "pose", "joints", "miou"):
        assert key in info
    quiet = vpush.ShelfViewEnv(truth_metrics=False, **SMALL_CAMERA)
    assert "miou" not in quiet.reset(seed=5)[1]
