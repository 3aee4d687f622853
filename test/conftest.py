"""Shared test fixtures. Tests run inside the environment of env.sh (scripts/test.sh sees to it)."""
from __future__ import annotations

import itertools
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
PROCS = Path(__file__).resolve().parent / "ros" / "procs"
DOMAINS = range(1, 101)          # ROS domain ids the tests use (ROS_DOMAIN_ID 0 is left alone)


def _domain_block() -> range:
    """This process's share of DOMAINS: all of it, or under pytest-xdist one block per worker
    (gw0, gw1, ...), so that two workers never start nodes on the same domain."""
    worker = os.environ.get("PYTEST_XDIST_WORKER", "")
    count = int(os.environ.get("PYTEST_XDIST_WORKER_COUNT", "1") or 1)
    if not worker.startswith("gw") or count <= 1:
        return DOMAINS
    size = len(DOMAINS) // count
    k = int(worker[2:]) % count
    return DOMAINS[k * size:(k + 1) * size]


_block = _domain_block()
_domain_ids = itertools.count((os.getpid() * 7) % len(_block))


def ros_environment() -> dict[str, str]:
    """A copy of the environment on a ROS domain of its own, discovery limited to this host."""
    env = dict(os.environ)
    env["ROS_DOMAIN_ID"] = str(_block[next(_domain_ids) % len(_block)])
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    env.pop("ROS_LOCALHOST_ONLY", None)
    env.pop("ROS_STATIC_PEERS", None)
    env["PYTHONUNBUFFERED"] = "1"
    env["RCUTILS_LOGGING_BUFFERED_STREAM"] = "0"
    return env


@pytest.fixture
def ros_env() -> dict[str, str]:
    if "AMENT_PREFIX_PATH" not in os.environ or "install/msfi_msgs" not in os.environ.get("AMENT_PREFIX_PATH", ""):
        pytest.fail("ROS environment not set: run the tests through scripts/test.sh (or source env.sh)")
    return ros_environment()


def start_process(args: list[str], env: dict[str, str]) -> subprocess.Popen:
    return subprocess.Popen(
        args, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, bufsize=1,
    )


def wait_for_line(proc: subprocess.Popen, needle: str, timeout: float = 30.0) -> list[str]:
    """Read proc's output until a line contains needle; return the lines read. Fails on timeout/exit."""
    import selectors
    import time

    lines: list[str] = []
    sel = selectors.DefaultSelector()
    sel.register(proc.stdout, selectors.EVENT_READ)
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if not sel.select(timeout=max(0.0, deadline - time.monotonic())):
            break
        line = proc.stdout.readline()
        if not line:
            break
        lines.append(line.rstrip("\n"))
        if needle in line:
            return lines
    raise AssertionError(f"{needle!r} not seen from {proc.args}; output so far:\n" + "\n".join(lines))


PYTHON = sys.executable


@pytest.fixture(scope="session")
def tle_demo_beam_plan():
    """(scenario, plan): the TLE demo's targets 1-3 planned by the decomposition search, seed 1, in
    j2 with the TLE safety defaults, not verified; shared by test_ccsds and test_scene."""
    import warnings

    from msfi_core.model.scenario import builtin_scenario
    from msfi_core.pipeline import optimize
    warnings.filterwarnings("ignore", message=".*dubious year.*")
    sc = builtin_scenario("tle_demo").with_overrides(target_ids=["1", "2", "3"], optimizer=dict(algorithm="beam"),
                                                     dynamics={"model": "j2"})
    return sc, optimize(sc, seed=1, verify=False)[0]


def pytest_collection_modifyitems(config, items):
    """The tests of the "timed" xdist group first: under --dist loadgroup one worker takes the whole
    group at the start and runs it one test after another while the other works through the rest,
    rather than running it alone at the end."""
    def timed(item):
        mark = item.get_closest_marker("xdist_group")
        return bool(mark and (mark.args[:1] == ("timed",) or mark.kwargs.get("name") == "timed"))
    items[:] = [i for i in items if timed(i)] + [i for i in items if not timed(i)]
