#!/usr/bin/env bash
# Shutdown stress of the planner node (not in the default suite; figures in the README):
# N cycles of start / plan / SIGINT and N of start / plan / SIGTERM mid-plan (default N=50).
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$ROOT"
bash scripts/setup.sh
# shellcheck disable=SC1091
. ./env.sh
exec python test/ros/stress_shutdown.py "${1:-50}"
