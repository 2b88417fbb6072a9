"""Shared fixtures: the vpush binary of the same checkout (for the cross-checks against Rust), and settings
that make the environments fast enough for tests."""

import os
import pathlib
import shutil

import pytest

#: A smaller camera: every test that does not compare with the defaults uses it, to keep the suite quick.
SMALL_CAMERA = {"camera": {"width": 160, "height": 120}}


@pytest.fixture(scope="session")
def vpush_bin() -> pathlib.Path:
    """The `vpush` binary built from this checkout (scripts/test-python.sh sets VPUSH_BIN)."""
    given = os.environ.get("VPUSH_BIN")
    path = pathlib.Path(given) if given else pathlib.Path(__file__).parents[2] / "target" / "release" / "vpush"
    if not path.is_file():
        found = shutil.which("vpush")
        if found is None:
            pytest.fail(f"no vpush binary at {path}: run `cargo build --release -p vpush` first, or set VPUSH_BIN")
        path = pathlib.Path(found)
    return path
