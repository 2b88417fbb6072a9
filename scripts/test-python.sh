#!/usr/bin/env bash
# The Python package's tests (pytest), in a private virtual environment under target/ that this script makes.
# Run after `cargo test --release --workspace` (the README's test command runs both): the tests compare Python
# with the release `vpush` binary it built. Needs Python 3.9 or newer; the test tools (maturin, gymnasium,
# numpy, pytest, rosbags, mcap) come from PyPI at the versions of python/requirements-test.txt.
set -euo pipefail
cd "$(dirname "$0")/.."
venv=target/python-venv
if [ ! -x "$venv/bin/python" ]; then
    python3 -m venv "$venv"
fi
export PATH="$PWD/$venv/bin:$PATH"
python -m pip install --quiet --disable-pip-version-check -r python/requirements-test.txt
# The package from this checkout, built by maturin into the same target/ as the Rust build (so it reuses it).
python -m pip install --quiet --disable-pip-version-check --no-build-isolation --no-deps --force-reinstall ./python
VPUSH_BIN="$PWD/target/release/vpush" python -m pytest -q python/tests
