"""msfi plan / verify: bad input gives a non-zero exit and a one-line message naming the problem
(no traceback); a plan file is complete or absent; verify's exit code follows the plan."""
import copy
import json
import subprocess
import sys

import pytest
from conftest import ROOT

from msfi_core.cli import main
from msfi_core.plans.plan import plan_to_json, write_plan

EXAMPLE = json.loads((ROOT / "msfi_core" / "data" / "paper_example2.json").read_text())


def run_cli(args, capsys):
    code = main(args)
    out = capsys.readouterr()
    return code, out.out, out.err


def write(tmp_path, data, name="sc.json"):
    p = tmp_path / name
    p.write_text(data if isinstance(data, str) else json.dumps(data))
    return str(p)


def mutated(path, value):
    d = copy.deepcopy(EXAMPLE)
    node = d
    for key in path[:-1]:
        node = node[key]
    if value is KeyError:
        del node[path[-1]]
    else:
        node[path[-1]] = value
    return d


BAD_SCENARIOS = [
    ("{not json", "line 1"),
    (mutated(["epoch"], "31/07/2021"), "epoch"),
    (mutated(["targets"], []), "targets"),
    (mutated(["targets", 1, "elements", "a_km"], "big"), "targets[1].elements.a_km"),
    (mutated(["targets", 2, "elements", "e"], 1.5), "targets[2].elements.e"),
    (mutated(["targets", 1, "id"], "1"), "targets[1].id"),
    (mutated(["targets", 0, "elements"], KeyError), "targets[0]"),
    (mutated(["servicer", "elements", "a_km"], 6000.0), "servicer.elements.a_km"),
    (mutated(["constraints", "asl_min_deg"], "fifty"), "constraints.asl_min_deg"),
    (mutated(["optimizer", "method"], "magic"), "optimizer.method"),
    (mutated(["optimizer", "population"], 2.5), "optimizer.population"),
    (mutated(["repair", "gamma_max_deg"], 10.0), "repair.gamma_max_deg"),
    (mutated(["repair", "angle_search"], "yes"), "repair.angle_search"),
    (mutated(["servicer"], {"state": {"r_km": [7000, 0, 0], "v_km_s": [0, 12, 0]}}), "not bound"),
    (mutated(["servicer"], {"state": {"r_km": [6000, 0, 0], "v_km_s": [0, 7.5, 0]}}), "surface"),
    (mutated(["targets", 0], {"id": "x", "name": "x", "tle": [
        "1 25544U 98067A   21212.50000000  .00001264  00000-0  31595-4 0  9993",
        "2 25544  51.6437 184.2465 0001431 303.8130 176.8567 15.48786391295759"]}), "checksum"),
]


@pytest.mark.parametrize("data, needle", BAD_SCENARIOS, ids=[n for _, n in BAD_SCENARIOS])
def test_bad_scenarios_are_refused_by_name(tmp_path, capsys, data, needle):
    out = tmp_path / "plan.json"
    code, stdout, err = run_cli(["plan", write(tmp_path, data), "-o", str(out), "--generations", "1",
                                 "--population", "4"], capsys)
    assert code == 2
    assert needle in err, err
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err
    assert not out.exists(), "nothing is written for bad input"


@pytest.mark.parametrize("args, needle", [
    (["--targets", "1,42"], "42"),
    (["--targets", "1,,2"], "empty id"),
    (["--targets", "1,1"], "repeat"),
    (["--population", "0"], "--population"),
    (["--population", "3"], ">= 4"),
    (["--generations", "x"], "--generations"),
    (["--asl-min", "200"], "--asl-min"),
    (["--rel-vel-max", "-1"], "--rel-vel-max"),
    (["--method", "both"], "--method"),
    (["--time-limit", "0"], "--time-limit"),
])
def test_bad_arguments_are_refused(tmp_path, args, needle):
    out = tmp_path / "p.json"
    proc = subprocess.run([sys.executable, "-m", "msfi_core.cli", "plan", "paper_example2", "-o", str(out)] + args,
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2, proc.stderr
    assert needle in proc.stderr and "Traceback" not in proc.stderr
    assert not out.exists()


def test_missing_files(tmp_path, capsys):
    code, _, err = run_cli(["plan", str(tmp_path / "nope.json"), "-o", str(tmp_path / "p.json")], capsys)
    assert code == 2 and "not found" in err
    code, _, err = run_cli(["verify", "paper_example2", str(tmp_path / "nope.json")], capsys)
    assert code == 2 and "not found" in err


def test_plan_then_verify_and_a_tampered_plan_fails(tmp_path, capsys):
    out = tmp_path / "plan.json"
    code, stdout, err = run_cli(["plan", "paper_example2", "--targets", "1,2,3", "--population", "60",
                                 "--generations", "15", "--seed", "3", "-o", str(out)], capsys)
    assert code == 0, err
    assert "gen 15/15" in err and "eval/s" in err and "best dv" in err      # progress on stderr
    plan = json.loads(out.read_text())
    assert plan["verification"]["ok"] == plan["feasible"]
    assert plan["seed"] == 3 and plan["stats"]["generations"] == 15
    code, stdout, _ = run_cli(["verify", "paper_example2", str(out)], capsys)
    assert code == (0 if plan["feasible"] else 1)
    # move the first impulse by 1 m/s: the servicer now misses the target
    plan["legs"][0]["impulses"][0]["dv_m_s"][1] += 1.0
    tampered = write(tmp_path, plan, "tampered.json")
    code, stdout, _ = run_cli(["verify", "paper_example2", tampered], capsys)
    assert code == 1 and "misses the target" in stdout


def test_infeasible_result_exits_zero_and_says_so(tmp_path, capsys):
    out = tmp_path / "plan.json"
    code, stdout, err = run_cli(["plan", "paper_example2", "--method", "nonrepair", "--population", "8",
                                 "--generations", "1", "--seed", "1", "--algorithm", "hega", "-o", str(out)], capsys)
    assert code == 0
    plan = json.loads(out.read_text())
    assert plan["feasible"] is False and plan["violations"]
    assert "NOT feasible" in stdout
    assert plan["verification"]["ok"] is False


def test_plan_writer_never_leaves_half_a_file(tmp_path):
    path = tmp_path / "plan.json"
    path.write_text("previous content\n")
    bad = {"x": object()}
    with pytest.raises(TypeError):
        write_plan(bad, path)
    assert path.read_text() == "previous content\n"
    assert [p.name for p in tmp_path.iterdir()] == ["plan.json"]
    assert json.loads(plan_to_json({"a": float("inf")}))["a"] is None       # never invalid JSON


def test_verification_is_well_posed_for_an_ill_conditioned_exact_plan(capsys):
    """A 9-target plan whose open-loop chain amplifies rounding to >1000 km (see
    docs/MODEL-DECISIONS.md): every leg re-propagated from its verified start lands on its target."""
    from msfi_core.model.scenario import builtin_scenario
    from msfi_core.plans.plan import load_plan
    from msfi_core.plans.verify import verify_plan
    plan = load_plan(ROOT / "test" / "data" / "nonrepair-9-targets-ill-conditioned.json")
    rep = verify_plan(builtin_scenario("paper_example2"), plan)
    assert rep["ok"], rep["failures"]
    assert max(r["miss_km"] for r in rep["legs"]) < 1e-3
    assert rep["legs"][-1]["open_loop_miss_km"] > 100.0          # the sensitivity, reported
    # still a real check: one impulse of leg 6 off by 1 cm/s misses leg 6's target
    plan["legs"][5]["impulses"][1]["dv_m_s"][0] += 0.01
    rep = verify_plan(builtin_scenario("paper_example2"), plan)
    assert not rep["ok"] and any(f.startswith("leg 6:") for f in rep["failures"])


def test_angle_search_plans_are_verified_and_repair_more_legs(tmp_path, capsys):
    """--angle-search: the plan holds under the independent check; on a random population it
    makes at least as many legs feasible as the paper's repair (bench/repair_share.py measures how many)."""
    import numpy as np

    from msfi_core.model.problem import Problem
    from msfi_core.model.scenario import builtin_scenario
    out = tmp_path / "plan.json"
    code, _, err = run_cli(["plan", "paper_example2", "--targets", "1,2,3", "--population", "60",
                            "--generations", "10", "--seed", "2", "--angle-search", "-o", str(out)], capsys)
    assert code == 0, err
    plan = json.loads(out.read_text())
    assert plan["verification"]["ok"] == plan["feasible"], plan["verification"]["failures"]
    sc = builtin_scenario("paper_example2")
    rng = np.random.default_rng(5)
    perm, genes = np.argsort(rng.random((300, 9)), axis=1), rng.random((300, 9, 5))
    paper = Problem(sc, method="repair").evaluate(perm, genes, detail=True).details
    search = Problem(sc.with_overrides(repair={"angle_search": True}), method="repair").evaluate(
        perm, genes, detail=True).details
    assert (search.pen[:, 0] == 0).sum() > (paper.pen[:, 0] == 0).sum()


def test_algorithm_flag_selects_the_optimiser(tmp_path, capsys):
    """--algorithm beam on the CLI: the plan says which optimiser made it and holds; the built-in
    TLE scenarios are names the CLI knows."""
    out = tmp_path / "plan.json"
    code, _, err = run_cli(["plan", "paper_example2", "--targets", "1,2", "--algorithm", "beam", "--angle-search",
                            "-o", str(out)], capsys)
    assert code == 0, err
    assert "algorithm beam" in err
    plan = json.loads(out.read_text())
    assert plan["stats"]["algorithm"] == "beam" and plan["feasible"] and plan["verification"]["ok"]
    code, _, err = run_cli(["plan", "tle_demo", "--targets", "1,2", "--algorithm", "beam", "--angle-search",
                            "-o", str(out)], capsys)
    assert code == 0, err
    assert json.loads(out.read_text())["feasible"]
    proc = subprocess.run([sys.executable, "-m", "msfi_core.cli", "plan", "paper_example2", "--algorithm", "annealing",
                           "-o", str(tmp_path / "x.json")], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2 and "--algorithm" in proc.stderr


@pytest.mark.parametrize("command", ["plan", "verify", "screen", "export", "report"])
def test_each_command_help_ends_with_examples_that_parse(command, capsys):
    with pytest.raises(SystemExit) as done:
        main([command, "--help"])
    assert done.value.code == 0
    text = capsys.readouterr().out.rstrip()
    tail = text[text.rindex("examples:"):].splitlines()[1:]
    assert tail and all(line.startswith(f"  msfi {command} ") for line in tail), text[-400:]
    from msfi_core.cli import build_parser
    for line in tail:
        build_parser().parse_args(line.split()[1:])         # every example is a valid command line
