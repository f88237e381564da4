#!/usr/bin/env bash
# Checks a plain (non-editable) install, the way a user gets it:
#   1. a fresh virtual environment in a temporary directory,
#   2. `pip install <this repo>` with no extras,
#   3. from an empty directory holding only copies of policies/, attention/
#      and diagrams/: `objattn evaluate --policy policies/pour.pt --mugs pink
#      --positions 1 --json`, which must print a JSON row with "success".
# The installed package must find the region proposer, the PR2 facts and the
# default scenario as package data (drake_objattn/resources.py), not through
# the checkout. Takes a few minutes (the dependencies install into the new
# venv); it is not part of the test suite. KEEP=1 keeps the temp directory.
# Usage: bash scripts/check_plain_install.sh
set -euo pipefail
REPO=$(cd "$(dirname "$0")/.." && pwd)
PYTHON=${PYTHON:-python3.11}
command -v "$PYTHON" >/dev/null 2>&1 || PYTHON=python3
WORK=$(mktemp -d "${TMPDIR:-/tmp}/objattn_plain_install.XXXXXX")
if [ "${KEEP:-0}" = 1 ]; then echo "[check] keeping $WORK"; else trap 'rm -rf "$WORK"' EXIT; fi
unset PYTHONPATH

echo "[check] fresh venv: $WORK/venv ($($PYTHON --version))"
"$PYTHON" -m venv "$WORK/venv"
echo "[check] pip install $REPO  (plain, no extras)"
"$WORK/venv/bin/python" -m pip install -q "$REPO"

mkdir "$WORK/run"
cp -r "$REPO/policies" "$REPO/attention" "$REPO/diagrams" "$WORK/run/"
cd "$WORK/run"
echo "[check] in $PWD: $(ls | tr '\n' ' ')"
"$WORK/venv/bin/python" - "$REPO" <<'EOF'
import sys
from pathlib import Path

import drake_objattn
from drake_objattn import resources

repo = Path(sys.argv[1]).resolve()
for path in (Path(drake_objattn.__file__), resources.pr2_facts_path(),
             resources.region_proposer_path(), resources.scenario_path("pour")):
    assert not path.resolve().is_relative_to(repo), f"{path} comes from the checkout {repo}"
    print(f"[check] uses {path}")
EOF

echo "[check] objattn evaluate --policy policies/pour.pt --mugs pink --positions 1 --json"
"$WORK/venv/bin/objattn" evaluate --policy policies/pour.pt --mugs pink --positions 1 --json \
  | tee "$WORK/evaluate.json"
"$WORK/venv/bin/python" - "$WORK/evaluate.json" <<'EOF'
import json
import sys

row = json.loads(open(sys.argv[1]).read().strip().splitlines()[-1])
assert "pink" in row["success"], row
print(f"[check] plain install OK: success {row['success']}, attention {row['attention']}")
EOF
