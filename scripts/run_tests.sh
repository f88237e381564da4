#!/usr/bin/env bash
# Set up, install Chromium for the browser test when missing, run pytest.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
bash .ci/install_chromium.sh
exec .venv/bin/python -m pytest -q "$@"
