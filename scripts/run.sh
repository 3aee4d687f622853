#!/usr/bin/env bash
# The main job: set up if needed, start the planner node, wait until it reports ready, stop it with
# SIGINT and check that it shut down cleanly (exit 0). Later stages plan the paper's example here.
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$ROOT"
bash scripts/setup.sh
# shellcheck disable=SC1091
. ./env.sh
export ROS_AUTOMATIC_DISCOVERY_RANGE="${ROS_AUTOMATIC_DISCOVERY_RANGE:-LOCALHOST}"
PREFIX="$(python -c 'from ament_index_python.packages import get_package_prefix as g; print(g("msfi_ros"))')"
PLANNER="$PREFIX/lib/msfi_ros/planner"
LOG="$(mktemp)"
"$PLANNER" --ros-args --params-file "$PREFIX/share/msfi_ros/config/planner.yaml" > "$LOG" 2>&1 &
PID=$!
for _ in $(seq 1 300); do
  grep -q "msfi_planner ready" "$LOG" && break
  kill -0 "$PID" 2>/dev/null || break
  sleep 0.1
done
cat "$LOG"
grep -q "msfi_planner ready" "$LOG" || { echo "[run] the planner did not report ready" >&2; kill "$PID" 2>/dev/null; exit 1; }
kill -INT "$PID"
set +e; wait "$PID"; rc=$?; set -e
echo "[run] planner stopped with exit code $rc"
rm -f "$LOG"
exit "$rc"
