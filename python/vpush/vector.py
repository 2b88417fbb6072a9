"""The native vector environment: N ``vpush/ShelfView-v0`` environments stepped on Rust threads, without
holding the GIL, with Gymnasium's next-step autoreset.

``gymnasium.make_vec("vpush/ShelfView-v0", num_envs=8, vectorization_mode="vector_entry_point")`` builds it.
Seeds: ``reset(seed=s)`` gives environment ``i`` the scene ``s + i`` (or the seeds of a list); each later
episode of environment ``i`` takes the seed ``num_envs`` above its last.
"""

from __future__ import annotations

from typing import Any, Optional, Sequence, Union

import numpy as np
from gymnasium import spaces
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from . import _native
from ._settings import split_settings


class VectorShelfViewEnv(VectorEnv):
    """``num_envs`` viewpoint environments of one configuration (the vector observation only).

    Args:
        num_envs: how many.
        config, encoder, truth_metrics, **settings: as for :class:`vpush.ShelfViewEnv`; ``truth_metrics`` is
            off by default here, since vector environments are for training.
    """

    metadata = {"autoreset_mode": AutoresetMode.NEXT_STEP, "render_modes": []}

    def __init__(
        self,
        num_envs: int = 2,
        config=None,
        encoder: str = "paper",
        truth_metrics: bool = False,
        **settings: Any,
    ) -> None:
        path, text = split_settings(config, settings)
        self.core = _native.VectorViewEnvCore(num_envs, path, text, encoder, truth_metrics)
        self.num_envs = num_envs
        self.single_observation_space = spaces.Box(-1.0, 1.0, shape=(_native.OBSERVATION_LEN,), dtype=np.float32)
        self.single_action_space = spaces.Box(-1.0, 1.0, shape=(5,), dtype=np.float32)
        self.observation_space = batch_space(self.single_observation_space, num_envs)
        self.action_space = batch_space(self.single_action_space, num_envs)
        self._next = 0

    def reset(self, *, seed: Optional[Union[int, Sequence[int]]] = None, options: Optional[dict] = None):
        if seed is None:
            seeds = [self._next + i for i in range(self.num_envs)]
        elif isinstance(seed, (int, np.integer)):
            seeds = [int(seed) + i for i in range(self.num_envs)]
        else:
            seeds = [int(s) for s in seed]
        if len(seeds) != self.num_envs or any(s < 0 for s in seeds):
            raise ValueError(f"seed: {self.num_envs} whole numbers from 0, got {seed!r}")
        self._next = max(seeds) + 1
        self._np_random_seed = seeds[0]
        return self.core.reset(seeds)

    def step(self, actions):
        return self.core.step(actions)

    def close_extras(self, **kwargs: Any) -> None:
        self.core = None
