#!/usr/bin/env bash
# Set up (idempotent, see scripts/setup.sh) and run the whole test suite.
# Extra arguments go to pytest, e.g. scripts/test.sh -k lambert
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$ROOT"
bash scripts/setup.sh
# shellcheck disable=SC1091
. ./env.sh
# the tests' own process computes with the node's (and the CLI's) default portable kernels, which
# setup.sh compiled: otherwise pytest compiles the host's kernels again in-process (measured: a 55 s
# first test against 8 s). The tests that are about host kernels set or drop the variable themselves.
export NUMBA_CPU_NAME="${NUMBA_CPU_NAME:-generic}"
# Two pytest workers (pytest-xdist; MSFI_TEST_WORKERS to change, 0 for one process). The tests that
# bound a wall time, a rate or the node's memory carry @pytest.mark.xdist_group("timed") and run one
# after another on one worker; each worker starts its nodes on its own block of ROS domains
# (test/conftest.py). OpenMP threads (numba's parallel kernels) sleep when idle instead of spinning:
# two workers' spinning threads on 2 cores made the suite several times slower.
export OMP_WAIT_POLICY="${OMP_WAIT_POLICY:-PASSIVE}"
WORKERS="${MSFI_TEST_WORKERS:-2}"
PARALLEL=()
if [ "$WORKERS" != "0" ]; then PARALLEL=(-n "$WORKERS" --dist loadgroup); fi
set +e
python -m pytest -p no:cacheprovider -q "${PARALLEL[@]}" test "$@"
rc=$?
set -e
if [ "$rc" -eq 5 ]; then
  echo "[test] pytest collected no tests: that is a failure here, not a pass" >&2
  exit 1
fi
exit "$rc"
