#!/usr/bin/env bash
# Fuzz of the planner's targets/tle topic (figures in the README; 10,000 also run by the tests): N hostile messages (default 10000), then the catalogue and a plan checked.
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$ROOT"
bash scripts/setup.sh
# shellcheck disable=SC1091
. ./env.sh
exec python test/ros/fuzz_tle.py "${1:-10000}" "${2:-0}"
