#!/usr/bin/env bash
# The main job: set up if needed, start the planner node, publish the paper's example-2 targets as
# TLEs and a sun vector, call plan_inspection with a modest budget, print the schedule and the
# run's MCAP log, and shut everything down cleanly. Extra arguments go to msfi-demo
# (e.g. --population 600 --generations 300).
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$ROOT"
bash scripts/setup.sh
# shellcheck disable=SC1091
. ./env.sh
export ROS_AUTOMATIC_DISCOVERY_RANGE="${ROS_AUTOMATIC_DISCOVERY_RANGE:-LOCALHOST}"
PREFIX="$(python -c 'from ament_index_python.packages import get_package_prefix as g; print(g("msfi_ros"))')"
exec "$PREFIX/lib/msfi_ros/msfi-demo" --record-dir "${MSFI_RECORD_DIR:-$ROOT/records}" "$@"
