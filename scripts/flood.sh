#!/usr/bin/env bash
# Floods of oversized input against a fresh planner, its RSS sampled every 0.2 s (test/ros/flood.py;
# smaller versions run in test/ros/test_input_budget.py). Arguments go to flood.py, e.g. --tle 200.
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$ROOT"
bash scripts/setup.sh
# shellcheck disable=SC1091
. ./env.sh
exec python test/ros/flood.py "$@"
