"""The installed `msfi` command under hostile input: every bad file gives exit 2 and one clear
line, never a traceback, never a hang; the README's own --runs/--workers example works from the
installed entry point (spawned pool workers re-import the main module)."""
import json
import subprocess

import pytest
from conftest import ROOT

MSFI = str(ROOT / ".venv" / "bin" / "msfi")
EXAMPLE = json.loads((ROOT / "msfi_core" / "data" / "paper_example2.json").read_text())


def msfi(*args, timeout=120):
    return subprocess.run([MSFI, *map(str, args)], capture_output=True, text=True, timeout=timeout)


@pytest.fixture(scope="module")
def small_plan(tmp_path_factory):
    out = tmp_path_factory.mktemp("plan") / "plan.json"
    proc = msfi("plan", "paper_example2", "--targets", "1,2", "--population", "8", "--generations", "2",
                "--seed", "1", "-o", out)
    assert proc.returncode == 0, proc.stderr
    return json.loads(out.read_text())


def test_runs_on_a_process_pool_from_the_installed_entry_point(tmp_path):
    out = tmp_path / "plan.json"
    proc = msfi("plan", "paper_example2", "--targets", "1,2", "--population", "8", "--generations", "2",
                "--runs", "2", "--workers", "2", "--seed", "5", "-o", out, timeout=300)
    assert proc.returncode == 0, proc.stderr
    assert "Traceback" not in proc.stderr and "BrokenProcessPool" not in proc.stderr
    plan = json.loads(out.read_text())
    assert sorted(r["seed"] for r in plan["runs"]) == [5, 6]


def _deep(n):
    return "[" * n + "]" * n


def _edited(plan, edit):
    p = json.loads(json.dumps(plan))
    edit(p)
    return p


def _set(path, value):
    def edit(p):
        node = p
        for key in path[:-1]:
            node = node[key]
        node[path[-1]] = value
    return edit


BAD_PLANS = [
    ("nan impulse", lambda p: json.dumps(_edited(p, _set(["legs", 0, "impulses", 0, "dv_m_s", 1], float("nan")))),
     "impulses[0]"),
    ("string impulse", lambda p: json.dumps(_edited(p, _set(["legs", 0, "impulses", 0, "dv_m_s", 1], "fast"))),
     "impulses[0]"),
    ("huge impulse time", lambda p: json.dumps(_edited(p, _set(["legs", 0, "impulses", 1, "t_s"], 1e300))),
     "impulses[1]"),
    ("infinite flyby time", lambda p: json.dumps(_edited(p, _set(["legs", 1, "flyby_s"], float("inf")))),
     "flyby_s"),
    ("garbage epoch", lambda p: json.dumps(_edited(p, _set(["epoch"], "garbage"))), "epoch"),
    ("unknown dynamics model", lambda p: json.dumps(_edited(p, _set(["dynamics", "model"], "n_body"))),
     "dynamics.model"),
    ("huge epoch text", lambda p: json.dumps(_edited(p, _set(["epoch"], "x" * 1_000_000))), "epoch"),
    ("nested 100000 deep", lambda p: _deep(100_000), "nested too deeply"),
    ("nested object", lambda p: json.dumps(_edited(p, _set(["legs", 0, "flyby"], {"a": {"b": {"c": 1}}}))),
     "legs[0].flyby"),
]


@pytest.mark.parametrize("make, needle", [b[1:] for b in BAD_PLANS], ids=[b[0] for b in BAD_PLANS])
def test_verify_refuses_bad_plan_files_in_one_line(tmp_path, small_plan, make, needle):
    path = tmp_path / "bad.json"
    path.write_text(make(small_plan))
    proc = msfi("verify", "paper_example2", path, timeout=60)       # a hang fails here
    assert proc.returncode == 2, (proc.returncode, proc.stdout[-500:], proc.stderr[-500:])
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in proc.stderr and needle in lines[0], proc.stderr[-500:]
    assert len(lines[0]) < 400                                      # big inputs are not echoed back


def test_verify_checks_the_plans_own_epoch(tmp_path, small_plan):
    """A plan made for another epoch does not hold against this scenario (exit 1, reason given)."""
    shifted = _edited(small_plan, _set(["epoch"], "2021-08-01T20:00:00Z"))
    path = tmp_path / "other-epoch.json"
    path.write_text(json.dumps(shifted))
    proc = msfi("verify", "paper_example2", path, timeout=60)
    assert proc.returncode == 1, proc.stdout + proc.stderr
    assert "epoch" in proc.stdout


def test_verify_does_not_hang_on_out_of_window_times(tmp_path, small_plan):
    """Times inside the file's range but far outside any leg window fail without a year-long
    integration."""
    far = _edited(small_plan, _set(["legs", 0, "flyby_s"], 2.0e8))
    path = tmp_path / "far.json"
    path.write_text(json.dumps(far))
    proc = msfi("verify", "paper_example2", path, timeout=60)
    assert proc.returncode == 1, proc.stdout + proc.stderr
    assert "leg window" in proc.stdout or "duration" in proc.stdout


@pytest.mark.parametrize("edit, needle", [
    (lambda d: d["optimizer"].__setitem__("method", "m" * 1_000_000), "optimizer.method"),
    (lambda d: d["servicer"].__setitem__("mass_kg", 1e300), "servicer.mass_kg"),
    (lambda d: d["optimizer"].__setitem__("time_limit_s", -5), "optimizer.time_limit_s"),
    (lambda d: d["optimizer"].__setitem__("population", 1_000_000), "optimizer.population"),
    (lambda d: d["constraints"].__setitem__("leg_time_max_h", 1e300), "constraints.leg_time_max_h"),
    (lambda d: d.__setitem__("targets", [dict(t) for t in d["targets"] * 12]), "targets"),
], ids=["1MB method", "mass 1e300", "negative time limit", "population 1e6", "leg 1e300 h", "108 targets"])
def test_plan_refuses_out_of_bounds_scenarios(tmp_path, edit, needle):
    data = json.loads(json.dumps(EXAMPLE))
    edit(data)
    if needle == "targets":
        for k, t in enumerate(data["targets"]):
            t["id"] = f"t{k}"
    path = tmp_path / "sc.json"
    path.write_text(json.dumps(data))
    out = tmp_path / "plan.json"
    proc = msfi("plan", path, "-o", out, "--generations", "1", "--population", "4", timeout=60)
    assert proc.returncode == 2, proc.stderr[-500:]
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and needle in lines[0] and len(lines[0]) < 400, proc.stderr[-500:]
    assert not out.exists()


def test_deeply_nested_scenario_is_refused(tmp_path):
    path = tmp_path / "deep.json"
    path.write_text("{" + '"a":{' * 100_000 + "}" * 100_001)
    proc = msfi("plan", path, "-o", tmp_path / "p.json", timeout=60)
    assert proc.returncode == 2 and "nested too deeply" in proc.stderr, proc.stderr[-500:]
    assert "Traceback" not in proc.stderr
