#!/usr/bin/env bash
# Set up, install Chromium for the browser test when missing, fetch the
# foreign meshes (once; tests/world/test_foreign_meshes.py), run pytest.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
bash .ci/install_chromium.sh
bash scripts/fetch_foreign_objects.sh
exec .venv/bin/python -m pytest -q "$@"
