#!/usr/bin/env bash
# The paper's whole experiment table from one command: runs every row of
# `objattn paper-table` (trains the policies and attention files that are
# missing; rows cached in docs/results/rows/ are skipped, so a second run
# resumes), then writes docs/results/paper_table.md, paper_table.json and
# pouring.png. Rows whose code is not in this checkout are listed as "not
# available". Pass --force to rerun every row, --rows a,b for some.
# Measured on 2 shared cores: see the wall times in docs/results/paper_table.md.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
start=$(date +%s)
.venv/bin/objattn paper-table "$@"
echo "reproduce_paper.sh: $(( ($(date +%s) - start) / 60 )) min"
