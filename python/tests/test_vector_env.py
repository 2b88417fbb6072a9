"""The native vector environment: the same as single environments stepped alike, with next-step autoreset."""

import gymnasium as gym
import numpy as np
import pytest

import vpush
from conftest import SMALL_CAMERA

#: Episodes of at most two views, so that autoresets happen within a few steps.
SHORT = {**SMALL_CAMERA, "env.termination.max_steps": 2, "env.termination.min_steps": 1}


def test_make_vec_builds_the_native_vector_environment():
    env = gym.make_vec("vpush/ShelfView-v0", num_envs=2, vectorization_mode="vector_entry_point", **SHORT)
    assert isinstance(env, vpush.VectorShelfViewEnv)
    obs, info = env.reset(seed=3)
    assert obs.shape == (2, vpush.OBSERVATION_LEN) and obs.dtype == np.float32
    assert list(info["seed"]) == [3, 4] and info["_seed"].all()
    assert obs in env.observation_space


def test_the_vector_environment_equals_single_environments_with_next_step_autoreset():
    n, steps = 3, 7
    vector = vpush.VectorShelfViewEnv(num_envs=n, **SHORT)
    singles = [vpush.ShelfViewEnv(truth_metrics=False, **SHORT) for _ in range(n)]
    obs, _ = vector.reset(seed=100)
    seeds = [100 + i for i in range(n)]
    single_obs = [env.reset(seed=s)[0] for env, s in zip(singles, seeds)]
    assert np.array_equal(obs, np.stack(single_obs))
    ended = [False] * n
    rng = np.random.default_rng(0)
    autoresets = 0
    for _ in range(steps):
        actions = rng.uniform(-1, 1, (n, 5)).astype(np.float32)
        obs, rewards, terminated, truncated, info = vector.step(actions)
        for i, env in enumerate(singles):
            if ended[i]:
                seeds[i] += n
                want_obs, _ = env.reset(seed=seeds[i])
                want = (want_obs, 0.0, False, False)
                autoresets += 1
                assert info["seed"][i] == seeds[i]
            else:
                want_obs, r, te, tr, _ = env.step(actions[i])
                want = (want_obs, r, te, tr)
            assert np.array_equal(obs[i], want[0])
            assert (rewards[i], terminated[i], truncated[i]) == (np.float32(want[1]), want[2], want[3])
            ended[i] = bool(terminated[i] or truncated[i])
    assert autoresets >= n, "every environment ended and reset at least once"


def test_a_bad_action_row_is_a_value_error_and_steps_no_environment():
    vector = vpush.VectorShelfViewEnv(num_envs=2, **SHORT)
    obs, _ = vector.reset(seed=9)
    bad = np.zeros((2, 5), np.float32)
    bad[1, 3] = np.nan
    with pytest.raises(ValueError, match="row 1"):
        vector.step(bad)
    with pytest.raises(ValueError, match="shape"):
        vector.step(np.zeros((3, 5), np.float32))
    fresh = vpush.VectorShelfViewEnv(num_envs=2, **SHORT)
    fresh.reset(seed=9)
    zeros = np.zeros((2, 5), np.float32)
    assert np.array_equal(vector.step(zeros)[0], fresh.step(zeros)[0])
    with pytest.raises(ValueError, match="num_envs"):
        vpush.VectorShelfViewEnv(num_envs=0)
    with pytest.raises(ValueError, match="seed"):
        vector.reset(seed=[1])
