"""vpush: viewpoint and push planning for mapping a cluttered shelf with a wrist depth camera.

The Rust system of ``vpush`` from Python:

* Gymnasium environments ``vpush/ShelfView-v0`` (where to look next) and ``vpush/ShelfPush-v0`` (which push
  uncovers the most), and a native vector environment that steps many on Rust threads;
* the 2.5D occupancy height map (:class:`Map`): integrate numpy depth images, read every layer as an array;
* the simulated world (:class:`World`): scenes from seeds, depth images from any pose, the planners.

Every setting of ``vpush config`` can be passed as keyword arguments or a TOML path (see ``_settings``).
"""

from __future__ import annotations

import gymnasium

from ._native import GIT_REV, LATENT_LEN, OBSERVATION_LEN, Map, Scene, planner_names
from ._native import effective_config as _effective_config
from ._native import World as _World
from ._settings import split_settings
from .envs import ShelfPushEnv, ShelfViewEnv
from .vector import VectorShelfViewEnv

__all__ = [
    "GIT_REV",
    "LATENT_LEN",
    "OBSERVATION_LEN",
    "Map",
    "Scene",
    "ShelfPushEnv",
    "ShelfViewEnv",
    "VectorShelfViewEnv",
    "World",
    "effective_config",
    "new_map",
    "planner_names",
]


def effective_config(config=None, **settings) -> str:
    """The effective configuration as TOML: the defaults, ``config`` over them, ``settings`` over that."""
    return _effective_config(*split_settings(config, settings))


def World(config=None, **settings) -> _World:
    """The simulated world of a configuration: scenes, depth images, 3P maps, planners."""
    return _World(*split_settings(config, settings))


def new_map(config=None, **settings) -> Map:
    """An empty map of a configuration."""
    return Map(*split_settings(config, settings))


gymnasium.register(
    id="vpush/ShelfView-v0",
    entry_point="vpush.envs:ShelfViewEnv",
    vector_entry_point="vpush.vector:VectorShelfViewEnv",
)
gymnasium.register(id="vpush/ShelfPush-v0", entry_point="vpush.envs:ShelfPushEnv")
