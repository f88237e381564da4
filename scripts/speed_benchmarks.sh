#!/usr/bin/env bash
# The speed figures of docs/speed.md: perception per frame (CPU ms, 320x240,
# 30 boxes) and evaluation throughput (`objattn evaluate` of the shipped pour
# policy over 4 mugs x 8 held-out positions with 2 workers, start-up
# included), each JSON with the machine's load average. Save them under
# docs/results/speed/. The throughput run takes about a minute on 2 idle
# cores (several when they are shared).
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh
P=.venv/bin/python
$P benchmarks/perception.py --json
$P benchmarks/evaluate_throughput.py --json
$P benchmarks/evaluate_throughput.py --json --compare docs/results/speed/evaluate_throughput_before.json
$P benchmarks/rollout_reuse.py --json
