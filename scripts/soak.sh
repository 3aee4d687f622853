#!/usr/bin/env bash
# Soak of the planner node (not in the default suite; figures in the README): N plan calls in a row (default 200), RSS and open descriptors after each.
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$ROOT"
bash scripts/setup.sh
# shellcheck disable=SC1091
. ./env.sh
exec python test/ros/soak.py "${1:-200}"
