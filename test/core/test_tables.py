"""The one-place tables (model/settings.py, model/constraints.py, model/layout.py) and what is
derived from them: the scenario loader's checks, the dataclass defaults, the CLI's flags, the
kernel's parameter vector, the plan's violation names and limits."""
import json
import math

import numpy as np
import pytest
from conftest import ROOT

from msfi_core.cli import build_parser
from msfi_core.model import layout, legs
from msfi_core.model.constraints import CONSTRAINTS, VIOLATION_NAMES, holds, limit
from msfi_core.model.problem import Problem
from msfi_core.model.scenario import (
    CampaignSettings,
    Constraints,
    FlybySettings,
    OptimizerSettings,
    Penalties,
    RepairSettings,
    ScenarioError,
    builtin_scenario,
    scenario_from_dict,
)
from msfi_core.model.settings import BY_PATH, SETTINGS, from_param, param_default, param_range
from msfi_core.search.base import ALGORITHMS

EXAMPLE = json.loads((ROOT / "msfi_core" / "data" / "paper_example2.json").read_text())
SECTIONS = {"constraints": Constraints, "repair": RepairSettings, "optimizer": OptimizerSettings,
            "optimizer.penalties": Penalties, "flyby": FlybySettings, "campaign": CampaignSettings}


def _with(path, value):
    raw = json.loads(json.dumps(EXAMPLE))
    section = raw
    *parts, key = path.split(".")
    for part in parts:
        section = section.setdefault(part, {})
    section[key] = value
    return raw


#: sections whose rows a dataclass of another section holds (the keep-out is a bound like the others)
HELD_BY = {"safety": "constraints"}


def test_every_dataclass_field_is_a_row_and_takes_its_default():
    for name, cls in SECTIONS.items():
        rows = {s.key: s for s in SETTINGS if s.section == name or HELD_BY.get(s.section) == name}
        fields = {f for f in cls.__dataclass_fields__ if f != "penalties"}
        assert fields == set(rows), name
        obj = cls()
        for key, row in rows.items():
            want = row.null_means if (row.default is None and row.null_means is not None) else row.default
            assert getattr(obj, key) == want, row.path


@pytest.mark.parametrize("row", [s for s in SETTINGS if s.kind in ("int", "float") and s.section != "servicer"],
                         ids=lambda s: s.path)
def test_the_loader_refuses_each_bound_and_names_the_key(row):
    bad = []
    if row.lo is not None:
        bad.append(row.lo if row.lo_open else row.lo - (1 if row.kind == "int" else 1e-3 * max(1.0, abs(row.lo))))
    if row.hi is not None and math.isfinite(row.hi):
        bad.append(row.hi + (1 if row.kind == "int" else 1e-3 * max(1.0, abs(row.hi))))
    bad.append("12")
    for value in bad:
        with pytest.raises(ScenarioError, match=row.path.replace(".", r"\.")):
            scenario_from_dict(_with(row.path, value))


def test_the_loader_takes_a_value_inside_the_bounds_and_nulls_where_allowed():
    sc = scenario_from_dict(_with("constraints.rel_vel_max_km_s", None))
    assert math.isinf(sc.constraints.rel_vel_max_km_s)
    sc = scenario_from_dict(_with("optimizer.penalties.asl", 5.0))
    assert sc.optimizer.penalties.asl == 5.0
    with pytest.raises(ScenarioError, match="constraints.asl_min_deg"):
        scenario_from_dict(_with("constraints.asl_min_deg", None))
    with pytest.raises(ScenarioError, match="optimizer.algorithm"):
        scenario_from_dict(_with("optimizer.algorithm", "simulated-annealing"))
    assert scenario_from_dict(_with("optimizer.algorithm", "hega")).optimizer.algorithm == "hega"


def test_cli_flags_are_the_rows_that_name_one():
    plan = build_parser()._subparsers._group_actions[0].choices["plan"]
    flags = {opt for a in plan._actions for opt in a.option_strings}
    for row in SETTINGS:
        if row.cli:
            assert row.cli in flags, row.path
    assert {"--algorithm", "--method", "--seed", "--time-limit", "--angle-search"} <= flags
    algorithm = next(a for a in plan._actions if "--algorithm" in a.option_strings)
    assert tuple(algorithm.choices) == tuple(ALGORITHMS)


def test_parameter_defaults_and_ranges_are_the_rows_in_si():
    asl = BY_PATH["constraints.asl_min_deg"]
    assert param_default(asl) == math.radians(50.0) and param_range(asl) == (0.0, math.pi)
    rel = BY_PATH["constraints.rel_vel_max_km_s"]
    assert param_default(rel) == 10500.0 and param_range(rel) == (1.0, math.inf)
    assert from_param(rel, math.inf) is None and from_param(rel, 10500.0) == 10.5
    seed = BY_PATH["optimizer.seed"]
    assert param_default(seed) == -1 and param_range(seed)[0] == -1
    assert from_param(seed, -1) is None and from_param(seed, 0) == 0
    limit_s = BY_PATH["optimizer.time_limit_s"]
    assert from_param(limit_s, 0.0) is None and from_param(limit_s, 30.0) == 30.0
    for row in SETTINGS:                      # a value goes to SI and back unchanged
        if row.kind == "float" and row.default is not None:
            assert row.from_si(row.to_si(row.default)) == pytest.approx(row.default, rel=1e-15), row.path


def test_the_kernel_vector_follows_the_declared_parameters():
    for k, (name, _, _) in enumerate(layout.PARAMS):
        assert getattr(layout, f"P_{name}") == k
    assert layout.N_PARAMS == len(layout.PARAMS)
    starts = [getattr(layout, f"O_{name}") for name, _, _ in layout.OUTPUTS]
    widths = [w for _, w, _ in layout.OUTPUTS]
    assert starts == list(np.cumsum([0] + widths[:-1])) and layout.N_OUT == sum(widths)
    starts = [getattr(layout, f"S_{name}") for name, _ in layout.SCRATCH]
    assert starts == list(np.cumsum([0] + [w for _, w in layout.SCRATCH][:-1]))
    sc = builtin_scenario("paper_example2").with_overrides(constraints={"asl_min_deg": 40.0})
    pb = Problem(sc)
    assert pb.prm[layout.P_ASLMIN] == math.radians(40.0)
    assert pb.prm[layout.P_RELMAX] == 10.5 and pb.prm[layout.P_REPAIR] == 1.0
    assert pb.prm[layout.P_REVCAP] == layout.REV_CAP


def test_constraint_rows_name_settings_and_kernel_bits():
    assert set(VIOLATION_NAMES.values()) == {c.name for c in CONSTRAINTS}
    assert legs.V_REL == next(c.bit for c in CONSTRAINTS if c.name == "relative_velocity")
    for c in CONSTRAINTS:
        if c.bound:
            assert c.bound in BY_PATH and c.penalty in BY_PATH
    cons = Constraints(rel_vel_max_km_s=math.inf)
    assert limit("relative_velocity", cons) is None and holds("relative_velocity", 99.0, cons)
    cons = Constraints()
    assert holds("asl", 50.0, cons) and not holds("asl", 49.9, cons) and holds("asl", 49.9, cons, tol=0.2)
    assert holds("impulse_1", 1000.0, cons) and not holds("impulse_1", 1000.1, cons)


def test_a_plan_names_its_violations_from_the_table():
    from msfi_core.plans.plan import build_plan
    sc = builtin_scenario("paper_example2").with_overrides(target_ids=["1", "2", "3"],
                                                          constraints={"rel_vel_max_km_s": 0.5})
    pb = Problem(sc, method="nonrepair")
    rng = np.random.default_rng(4)
    plan = build_plan(pb, np.arange(3), rng.random((3, 5)), method="nonrepair", seed=4, stats={})
    names = {v["constraint"] for v in plan["violations"]}
    assert names and names <= set(VIOLATION_NAMES.values())
    rel = [v for v in plan["violations"] if v["constraint"] == "relative_velocity"]
    assert rel and all(v["limit"] == 0.5 and v["value"] > 0.5 for v in rel)


def test_embedded_tle_scenarios_are_what_their_generator_writes():
    import subprocess
    import sys
    out = subprocess.run([sys.executable, str(ROOT / "bench" / "make_scenarios.py"), "--check"], capture_output=True,
                         text=True, timeout=120)
    assert out.returncode == 0, out.stdout + out.stderr
    from msfi_core.model.scenario import BUILTIN
    for name in BUILTIN:
        sc = builtin_scenario(name)
        assert sc.targets and sc.build_targets()
    assert len(builtin_scenario("leo_mixed_30").targets) == 30
    assert all(t.tle for t in builtin_scenario("tle_demo").targets)


def test_overrides_are_checked_like_a_file():
    """with_overrides (the CLI's and the API's way in) checks each value against its row; a null
    becomes what it means (an unbounded relative speed), and inf is taken for it too."""
    sc = builtin_scenario("paper_example2")
    assert math.isinf(sc.with_overrides(constraints={"rel_vel_max_km_s": None}).constraints.rel_vel_max_km_s)
    assert math.isinf(sc.with_overrides(constraints={"rel_vel_max_km_s": math.inf}).constraints.rel_vel_max_km_s)
    assert sc.with_overrides(optimizer={"seed": None}).optimizer.seed is None
    for section, key, value in (("optimizer", "population", 10 ** 9), ("constraints", "asl_min_deg", -1.0),
                                ("optimizer", "algorithm", "annealing"), ("repair", "angle_search", "yes"),
                                ("constraints", "no_such_key", 1.0)):
        with pytest.raises(ScenarioError, match=f"{section}.{key}"):
            sc.with_overrides(**{section: {key: value}})
