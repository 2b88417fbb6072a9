"""vpush/ShelfPush-v0: Gymnasium's checker, masks, determinism, the episode's end."""

import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import vpush
from conftest import SMALL_CAMERA

#: Few candidate views and short viewpoint phases keep a push episode quick.
QUICK = {**SMALL_CAMERA, "push.pipeline.views": 2, "push.pipeline.candidates": 32, "push.pipeline.max_pushes": 3}


def test_the_gymnasium_checker_passes():
    env = gym.make("vpush/ShelfPush-v0", **QUICK).unwrapped
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env)
    assert [str(w.message) for w in caught] == []


def push_rollout(env, seed):
    obs, info = env.reset(seed=seed)
    trace = [info["entropy"]]
    done = False
    while not done:
        mask = env.action_masks()
        assert np.array_equal(mask, obs["mask"].astype(bool))
        action = int(np.flatnonzero(mask)[0]) if mask.any() else 0
        obs, reward, terminated, truncated, info = env.step(action)
        trace.append((reward, terminated, truncated, info["entropy"], info["pushed"]))
        done = terminated or truncated
    return trace


def test_an_episode_pushes_ends_and_repeats_bit_for_bit():
    env = vpush.ShelfPushEnv(**QUICK)
    first = push_rollout(env, 21)
    assert 2 <= len(first) <= 4, "at most max_pushes steps"
    assert any(step[4] for step in first[1:]), "something was pushed"
    assert push_rollout(env, 21) == first


def test_an_empty_slot_pushes_nothing_and_counts_as_a_step():
    env = vpush.ShelfPushEnv(max_proposals=4096, **QUICK)
    obs, info = env.reset(seed=21)
    assert obs["mask"][-1] == 0
    _, reward, terminated, truncated, after = env.step(4095)
    assert reward == 0.0 and not after["pushed"] and not terminated
    assert after["entropy"] == info["entropy"]
    with pytest.raises(ValueError, match="slot"):
        env.step(4096)
    with pytest.raises(ValueError, match="slot"):
        env.step(-1)


def test_the_wrong_planner_or_slot_count_is_a_value_error():
    with pytest.raises(ValueError, match="planner"):
        vpush.ShelfPushEnv(planner="nosuch", **QUICK)
    with pytest.raises(ValueError, match="max_proposals"):
        vpush.ShelfPushEnv(max_proposals=0, **QUICK)
