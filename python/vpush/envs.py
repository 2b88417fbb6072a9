"""The Gymnasium environments: ``vpush/ShelfView-v0`` and ``vpush/ShelfPush-v0``.

Seeds: ``reset(seed=s)`` maps the scene of seed ``s``; each later ``reset()`` without a seed takes the next
scene (``s + 1``, ``s + 2``, ...), and an environment never seeded starts at scene 0, so every run is
reproducible. ``options={"scene_seed": n}`` picks a scene without changing that sequence.
"""

from __future__ import annotations

from typing import Any, Optional

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from . import _native
from ._settings import split_settings

#: Largest height the observations hold, metres (their spaces' bound).
MAX_HEIGHT_M = _native.MAX_HEIGHT_M


class _Seeds:
    """The scene-seed sequence of an environment (see the module's doc)."""

    def __init__(self) -> None:
        self.next = 0

    def take(self, seed: Optional[int], options: Optional[dict]) -> int:
        if seed is not None:
            if not isinstance(seed, (int, np.integer)) or seed < 0:
                raise ValueError(f"seed {seed!r} is not a whole number from 0")
            self.next = int(seed)
        if options and "scene_seed" in options:
            scene = options["scene_seed"]
            if not isinstance(scene, (int, np.integer)) or scene < 0:
                raise ValueError(f"options['scene_seed'] = {scene!r} is not a whole number from 0")
            return int(scene)
        scene = self.next
        self.next += 1
        return scene


class ShelfViewEnv(gym.Env):
    """Where to look next: the wrist camera moves to a 5D action (x, y, z, yaw, pitch in [-1, 1]), renders,
    and the view is integrated into the map; the reward is the information gain less motion and collision
    costs. The episode ends when h(M) stops changing or on a collision (``terminated``) or after
    ``env.termination.max_steps`` views (``truncated``).

    Args:
        config: a TOML file of settings over the defaults.
        observation: ``"vector"`` (the 43 values a policy acts on: map latent, last action, IG, motion cost,
            collision, unknown target) or ``"dict"`` (those as ``"vector"`` plus the map's ``"state"`` and
            ``"height_m"`` layers).
        encoder: where the observation's 32 map-latent values come from: ``"paper"`` (the shipped VAE),
            ``"zero"``, or a model directory written by ``vpush train agent``.
        truth_metrics: add the map's accuracy against the true map (mIoU and more) to each info (about 1 ms).
        render_mode: ``"rgb_array"`` for the occupancy picture.
        **settings: any setting, as a section dict or a dotted path.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 2}

    def __init__(
        self,
        config=None,
        observation: str = "vector",
        encoder: str = "paper",
        truth_metrics: bool = True,
        render_mode: Optional[str] = None,
        **settings: Any,
    ) -> None:
        if observation not in ("vector", "dict"):
            raise ValueError(f"observation = {observation!r}: 'vector' or 'dict'")
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"render_mode = {render_mode!r}: None or 'rgb_array'")
        path, text = split_settings(config, settings)
        self.core = _native.ViewEnvCore(path, text, encoder, truth_metrics)
        self.render_mode = render_mode
        self.observation_kind = observation
        vector = spaces.Box(-1.0, 1.0, shape=(_native.OBSERVATION_LEN,), dtype=np.float32)
        if observation == "dict":
            rows, cols = self.core.map_shape()
            self.observation_space = spaces.Dict(
                {
                    "vector": vector,
                    "state": spaces.Box(0, 3, shape=(rows, cols), dtype=np.int8),
                    "height_m": spaces.Box(0.0, MAX_HEIGHT_M, shape=(rows, cols), dtype=np.float32),
                }
            )
        else:
            self.observation_space = vector
        self.action_space = spaces.Box(-1.0, 1.0, shape=(5,), dtype=np.float32)
        self._seeds = _Seeds()

    def _observe(self, vector: np.ndarray):
        if self.observation_kind == "vector":
            return vector
        state, height = self.core.layers()
        return {"vector": vector, "state": state, "height_m": height}

    def reset(self, *, seed: Optional[int] = None, options: Optional[dict] = None):
        scene = self._seeds.take(seed, options)
        super().reset(seed=seed)
        obs, info = self.core.reset(scene)
        return self._observe(obs), info

    def step(self, action):
        obs, reward, terminated, truncated, info = self.core.step(action)
        return self._observe(obs), float(reward), bool(terminated), bool(truncated), info

    def render(self):
        if self.render_mode == "rgb_array":
            return self.core.render()
        return None

    def plan(self, planner: str = "gmc") -> np.ndarray:
        """The action ``planner`` (``vpush.planner_names()``) would take next in this episode."""
        return self.core.plan(planner)

    @property
    def map(self) -> _native.Map:
        """A copy of the map now."""
        return self.core.map()

    def scene_json(self) -> str:
        """The scene as it is now, as JSON."""
        return self.core.scene_json()

    def config_toml(self) -> str:
        """The effective configuration (record it beside results, with ``vpush.GIT_REV``)."""
        return self.core.config_toml()


class ShelfPushEnv(gym.Env):
    """Which push uncovers the most: the viewpoint-push pipeline one push at a time. ``reset`` maps a scene from
    3P and the viewpoint planner's first phase; the observation offers up to ``max_proposals`` pushes the arm
    can execute (``"proposals"``: start x, y in metres, unit direction x, y, length in metres, object label;
    ``"mask"``: which slots hold one) and the map (``"map"``: unknown, occupied, height layers). The action
    picks a slot; the whole gripper pushes in physics and the planner views again. The reward is the h(M) the
    push uncovered less ``push.utility``'s displacement and drop costs. A slot without a push pushes nothing
    (reward 0). The episode ends as the pipeline's does: a drop, a push that uncovered no more than
    ``push.pipeline.tau_push``, no push left (``terminated``), or ``push.pipeline.max_pushes`` steps
    (``truncated``). ``action_masks()`` serves maskable agents.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 1}

    def __init__(
        self,
        config=None,
        planner: str = "gmc",
        max_proposals: int = 128,
        truth_metrics: bool = True,
        render_mode: Optional[str] = None,
        **settings: Any,
    ) -> None:
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"render_mode = {render_mode!r}: None or 'rgb_array'")
        path, text = split_settings(config, settings)
        self.core = _native.PushEnvCore(path, text, planner, "zero", max_proposals, truth_metrics)
        self.render_mode = render_mode
        rows, cols = self.core.map_shape()
        k = self.core.max_proposals
        low = np.tile(np.array([-5.0, -5.0, -1.0, -1.0, 0.0, 0.0], dtype=np.float32), (k, 1))
        high = np.tile(np.array([5.0, 5.0, 1.0, 1.0, 1.0, 65535.0], dtype=np.float32), (k, 1))
        self.observation_space = spaces.Dict(
            {
                "proposals": spaces.Box(low, high, dtype=np.float32),
                "mask": spaces.MultiBinary(k),
                "map": spaces.Box(0.0, MAX_HEIGHT_M, shape=(3, rows, cols), dtype=np.float32),
            }
        )
        self.action_space = spaces.Discrete(k)
        self._seeds = _Seeds()

    @staticmethod
    def _observe(parts) -> dict:
        proposals, mask, grid_map = parts
        return {"proposals": proposals, "mask": mask, "map": grid_map}

    def reset(self, *, seed: Optional[int] = None, options: Optional[dict] = None):
        scene = self._seeds.take(seed, options)
        super().reset(seed=seed)
        parts, info = self.core.reset(scene)
        return self._observe(parts), info

    def step(self, action):
        slot = int(np.asarray(action).reshape(()))
        parts, reward, terminated, truncated, info = self.core.step(slot)
        return self._observe(parts), float(reward), bool(terminated), bool(truncated), info

    def action_masks(self) -> np.ndarray:
        """Which actions push something (sb3-contrib's MaskablePPO asks for this)."""
        return self.core.action_mask()

    def render(self):
        if self.render_mode == "rgb_array":
            return self.core.render()
        return None
