"""Constraints as data (model/constraints.py): every bounded row is computed by the leg kernel in
its column, penalised and flagged through the table, named in the plan's violations, and checked
by the verifier on the re-propagated leg. The tests loop over the table, so a new row is covered
by them without a new test."""
import dataclasses
import math

import numpy as np
import pytest

from msfi_core.astro.constants import R_EARTH
from msfi_core.model import layout, legs
from msfi_core.model.constraints import BOUNDED, BY_NAME, CONSTRAINTS, N_CON, column, limit
from msfi_core.model.problem import G_DV, Problem
from msfi_core.model.scenario import builtin_scenario
from msfi_core.pipeline import optimize
from msfi_core.plans.plan import build_plan
from msfi_core.plans.verify import verify_plan


def _eq5(vals, prm):
    """The paper's Eq. 5 penalty, written out per constraint (an expression independent of the
    table's loop): impulses and relative speed in m/s, ASL in rad, perigee in m."""
    pen, bits = 0.0, 0
    for c, dv in (("impulse_1", vals[0]), ("impulse_2", vals[1])):
        if dv > prm[layout.P_DVMAX]:
            pen += prm[layout.P_PEN_DV] * (dv - prm[layout.P_DVMAX]) * 1000.0
            bits |= BY_NAME[c].bit
    if vals[2] > prm[layout.P_RELMAX]:
        pen += prm[layout.P_PEN_REL] * (vals[2] - prm[layout.P_RELMAX]) * 1000.0
        bits |= BY_NAME["relative_velocity"].bit
    if vals[3] < prm[layout.P_ASLMIN]:
        pen += prm[layout.P_PEN_ASL] * (prm[layout.P_ASLMIN] - vals[3])
        bits |= BY_NAME["asl"].bit
    if vals[4] < prm[layout.P_RPMIN]:
        pen += prm[layout.P_PEN_RP] * (prm[layout.P_RPMIN] - vals[4]) * 1000.0
        bits |= BY_NAME["perigee"].bit
    if vals[5] < prm[layout.P_FDMIN]:
        pen += prm[layout.P_PEN_FD] * (prm[layout.P_FDMIN] - vals[5]) * 1000.0
        bits |= BY_NAME["flyby_distance"].bit
    return pen, bits


def test_the_table_is_the_kernels_value_block():
    assert [c.name for c in BOUNDED] == ["impulse_1", "impulse_2", "relative_velocity", "asl", "perigee",
                                         "flyby_distance"]
    assert {n: w for n, w, _ in layout.OUTPUTS}["CON"] == N_CON
    for j, c in enumerate(BOUNDED):
        assert column(c.name) == j and layout.CON_BIT[j] == c.bit
        assert layout.PARAMS[layout.CON_BOUND[j]][0] == c.kernel_bound
        assert layout.PARAMS[layout.CON_PENALTY[j]][0] == c.kernel_penalty
    assert {c.name for c in CONSTRAINTS} - {c.name for c in BOUNDED} == {"transfer"}


def test_the_kernel_penalty_is_the_papers_eq5_on_random_values():
    pb = Problem(builtin_scenario("paper_example2"), method="nonrepair")
    prm = pb.prm.copy()
    prm[layout.P_RELMAX] = 4.0                          # a finite bound, so its row can be broken
    prm[layout.P_FDMIN] = 1.5                           # a keep-out, so its row can be broken
    rng = np.random.default_rng(11)
    lo = np.array([0.0, 0.0, 0.0, 0.0, R_EARTH, 0.0])
    hi = np.array([2.0, 2.0, 9.0, math.pi, R_EARTH + 800.0, 3.0])
    broken = np.zeros(N_CON, dtype=bool)
    for _ in range(400):
        vals = lo + (hi - lo) * rng.random(N_CON)
        pen, bits = legs._penalty(vals, prm)
        want_pen, want_bits = _eq5(vals, prm)
        assert bits == want_bits
        assert pen == pytest.approx(want_pen, rel=1e-12, abs=1e-9)
        broken |= [(bits & c.bit) != 0 for c in BOUNDED]
    assert broken.all()                                # every row was broken at least once


@pytest.fixture(scope="module")
def feasible():
    """A feasible, verified two-body plan of three targets with a 2 km standoff, and its scenario."""
    sc = builtin_scenario("paper_example2").with_overrides(target_ids=["1", "2", "3"], flyby={"standoff_km": 2.0})
    plan, best, _ = optimize(sc, algorithm="beam", seed=1)
    assert plan["feasible"] and plan["verification"]["ok"], plan["verification"]["failures"]
    return sc, plan, best


def _tightened(sc, plan, c):
    """The scenario with c's bound moved just past the plan's most critical value of it."""
    values = []
    for leg in plan["legs"]:
        if c.name.startswith("impulse_"):
            values.append(float(np.linalg.norm(leg["impulses"][int(c.name[-1]) - 1]["dv_m_s"])))
        elif c.name == "relative_velocity":
            values.append(leg["flyby"]["rel_vel_km_s"])
        elif c.name == "asl":
            values.append(leg["flyby"]["asl_deg"])
        elif c.name == "perigee":
            values.append(leg["perigee_alt_min_km"])
        elif c.name == "flyby_distance":
            values.append(leg["flyby"]["distance_km"])
        else:
            raise AssertionError(f"a new bounded row {c.name}: say here how a plan reports its value")
    worst = max(values) if c.sense == "max" else min(values)
    bound = worst * 0.98 if c.sense == "max" else worst + 1.0 if c.unit == "km" else worst * 1.02
    section, key = c.bound.split(".", 1)
    if section == "safety":           # a keep-out above the flybys: the loader refuses it, on purpose
        return dataclasses.replace(sc, constraints=dataclasses.replace(sc.constraints, **{key: bound})), bound
    return sc.with_overrides(**{section: {key: bound}}), bound


@pytest.mark.parametrize("name", [c.name for c in BOUNDED])
def test_each_row_broken_is_flagged_by_the_kernel_the_plan_and_the_verifier(feasible, name):
    sc, plan, best = feasible
    c = BY_NAME[name]
    tight, bound = _tightened(sc, plan, c)
    assert limit(name, tight.constraints) == bound
    # the verifier, on its own re-propagation, names the row
    report = verify_plan(tight, plan)
    assert not report["ok"] and any(f.split(": ", 1)[-1].startswith(f"{name} is") for f in report["failures"]), \
        report["failures"]
    # the kernel flags the row for the chromosome that flies the plan (no repair: the same legs)
    # (the dv gene is a fraction of the impulse cap: rescaled, it is the same impulse under the new cap)
    pb0, pb = Problem(sc, method="nonrepair"), Problem(tight, method="nonrepair")
    genes = best.genes.copy()
    genes[:, G_DV] *= pb0.prm[layout.P_DVMAX] / pb.prm[layout.P_DVMAX]
    ev0 = pb0.evaluate(best.perm[None], best.genes[None], detail=True)
    ev = pb.evaluate(best.perm[None], genes[None], detail=True)
    assert ev0.penalty[0] == 0.0 and ev0.details.bits[0].max() == 0        # the plan's own bounds hold
    np.testing.assert_allclose(ev.details.t_flyby, ev0.details.t_flyby)   # the same legs flown
    np.testing.assert_allclose(ev.details.con, ev0.details.con, rtol=1e-9)
    bits = int(np.bitwise_or.reduce(ev.details.bits[0]))
    sharing = [o for o in BOUNDED if o.bound == c.bound]                   # rows of the same setting
    assert bits & c.bit and not bits & ~sum(o.bit for o in sharing) and ev.penalty[0] > 0.0
    again = build_plan(pb, best.perm, genes, method="nonrepair", seed=1, stats={})
    named = {v["constraint"] for v in again["violations"]}
    assert name in named and named <= {o.name for o in sharing}
    assert all(v["limit"] == bound for v in again["violations"])


def test_a_rows_margins_and_tolerances_are_declared():
    for c in BOUNDED:
        assert c.search_margin > 0.0 and c.verify_tol > 0.0 and c.active is not None
        assert c.sense in ("max", "min") and c.unit
        assert dataclasses.is_dataclass(c)
