"""Keyword arguments to the configuration the Rust side reads.

Every setting of ``vpush config`` can be given: a section as a dict (``camera={"width": 320}``), or one setting
by its dotted path (``**{"camera.width": 320}``), over a TOML file (``config="my.toml"``) over the embedded
defaults. Unknown names are errors that name them.
"""

from __future__ import annotations

import json
import os
from typing import Any, Mapping, Optional, Tuple


def split_settings(config: Optional[os.PathLike | str], settings: Mapping[str, Any]) -> Tuple[Optional[str], Optional[str]]:
    """The TOML path and the settings as the JSON object the native module takes."""
    path = None if config is None else os.fspath(config)
    if not settings:
        return path, None
    try:
        text = json.dumps(dict(settings), allow_nan=False)
    except (TypeError, ValueError) as error:
        raise ValueError(f"settings: {error}") from None
    return path, text
