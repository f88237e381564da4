#!/usr/bin/env bash
# Set up, install Chromium for the browser test when missing, fetch the
# foreign meshes (once; tests/world/test_foreign_meshes.py), run pytest on
# every core (pytest-xdist; the Ray tests share one worker, their xdist
# group). Extra arguments go to pytest (`-n 0` runs in one process).
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
bash .ci/install_chromium.sh
bash scripts/fetch_foreign_objects.sh
exec .venv/bin/python -m pytest -q -n "${PYTEST_WORKERS:-auto}" --dist loadgroup "$@"
