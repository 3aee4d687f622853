"""The dynamics models behind one interface (astro/dynamics.py): the settings, the CLI
and the node take their names from the registry, each model's verifier right-hand side agrees with
its own propagation, and no module outside the registry compares model names."""
import math
import re
from pathlib import Path

import numpy as np
import pytest
from conftest import ROOT
from scipy.integrate import solve_ivp

from msfi_core.astro import dynamics
from msfi_core.astro.constants import MU_EARTH, R_EARTH
from msfi_core.astro.j2 import J2
from msfi_core.cli import build_parser
from msfi_core.model.settings import setting

POLE = np.array([0.0, 0.0, 1.0])
R0 = np.array([R_EARTH + 700.0, 0.0, 0.0])
V0 = math.sqrt(MU_EARTH / (R_EARTH + 700.0)) * np.array([0.0, math.cos(math.radians(40.0)), math.sin(math.radians(40.0))])


def test_names_come_from_the_registry():
    assert setting("dynamics.model").choices == dynamics.NAMES == ("two_body", "j2", "full")
    verify = build_parser()._subparsers._group_actions[0].choices["verify"]
    dyn = next(a for a in verify._actions if a.dest == "dynamics")
    assert tuple(dyn.choices) == dynamics.NAMES
    with pytest.raises(ValueError, match="choose one of two_body, j2, full"):
        dynamics.model("n_body")
    assert dynamics.default_name(True) == "full" and dynamics.default_name(True, True) == "j2"
    assert dynamics.default_name(False) == dynamics.default_name(False, True) == "two_body"


EPOCH = "2026-11-01T00:00:00Z"
SERVICER = {"mass_kg": 800.0, "drag_area_m2": 3.0, "cd": 2.2, "srp_area_m2": 3.0, "cr": 1.3}


def _bound(name):
    """The model called name, bound to an epoch and a servicer (the full model needs both)."""
    return dynamics.model(name).bind(EPOCH, SERVICER, {"gravity_degree": 20, "gravity_order": 20})


def _integrate(f, y0, times):
    """The verifier's integration of rhs f (scipy's DOP853, or the full model's own solver) at times."""
    if hasattr(f, "solve"):
        _, states = f.solve(0.0, times[-1], y0, True)
        return states(times).T
    return solve_ivp(f, (0.0, times[-1]), y0, method="DOP853", rtol=1e-12, atol=1e-12, t_eval=times).y


@pytest.mark.parametrize("name", dynamics.NAMES)
def test_verifier_rhs_agrees_with_the_models_propagation(name):
    """Two implementations per model: the numpy right-hand side under scipy's DOP853 (the verifier's)
    and the model's propagation (Kepler's equation, or the compiled J2 RK4); the full model's
    verifier flies brahe at tighter tolerances than its propagation (metres after two hours)."""
    m = _bound(name)
    times = np.array([600.0, 3000.0, 7200.0])
    y = _integrate(m.rhs(POLE), np.concatenate([R0, V0]), times)
    r, v = m.propagate(R0, V0, times, POLE)
    np.testing.assert_allclose(np.asarray(r).reshape(-1, 3), y[:3].T, atol=1e-3)      # km
    np.testing.assert_allclose(np.asarray(v).reshape(-1, 3), y[3:].T, atol=1e-6)      # km/s
    # and samples, from any start time, are the propagation's
    rs, vs = m.samples(R0, V0, 100.0, 100.0 + times, POLE)
    r2, v2 = m.propagate(R0, V0, times, POLE, t0=100.0)
    np.testing.assert_allclose(rs, np.asarray(r2).reshape(-1, 3), atol=1e-5)
    np.testing.assert_allclose(vs, np.asarray(v2).reshape(-1, 3), atol=1e-8)


def test_the_full_model_is_not_autonomous_and_needs_a_plan():
    """The full model's forces depend on the time (the Earth turns under the field, the Sun and Moon
    move): the same state a day later moves otherwise. Unbound, it says what it needs."""
    m = _bound("full")
    a, _ = m.propagate(R0, V0, 5400.0, POLE)
    b, _ = m.propagate(R0, V0, 5400.0, POLE, t0=86400.0 * 0.37)
    assert not m.autonomous and np.linalg.norm(a - b) > 1e-3
    with pytest.raises(RuntimeError, match="needs a plan's epoch and servicer"):
        dynamics.FULL.propagate(R0, V0, 60.0, POLE)


@pytest.mark.parametrize("name", dynamics.NAMES)
def test_the_verifiers_rhs_moves_stacked_states_each_on_its_own(name):
    """The verifier integrates several states at once (the open-loop chain beside the leg, a batch of
    missed-burn drifts: plans/verify.py): the rhs of 6 n components is the rhs of each state; a model
    said to be autonomous gives the same at any time (the drifts' shifted times rely on it)."""
    m = _bound(name)
    f = m.rhs(POLE)
    states = [np.concatenate([R0 * s, V0 / math.sqrt(s)]) for s in (1.0, 1.05, 1.1)]
    if hasattr(f, "solve"):                     # the full model's solver: each state flown on its own
        end, _ = f.solve(0.0, 1800.0, np.concatenate(states), False)
        assert end.shape == (18,)
        for k, y in enumerate(states):
            np.testing.assert_allclose(end[6 * k:6 * k + 6], f.solve(0.0, 1800.0, y, False)[0], rtol=0, atol=1e-12)
        assert m.autonomous is False
        return
    stacked = f(0.0, np.concatenate(states))
    assert stacked.shape == (18,)
    for k, y in enumerate(states):
        np.testing.assert_allclose(stacked[6 * k:6 * k + 6], f(0.0, y), rtol=1e-14, atol=0.0)
    assert isinstance(m.autonomous, bool)
    if m.autonomous:
        np.testing.assert_array_equal(f(12345.0, states[1]), f(0.0, states[1]))


def test_search_frames():
    assert dynamics.TWO_BODY.search_frame(R0, V0, None) is None
    frame = dynamics.J2.search_frame(R0, V0, POLE)
    a = R_EARTH + 700.0
    n = math.sqrt(MU_EARTH / a ** 3)
    node_rate = -1.5 * n * J2 * (R_EARTH / a) ** 2 * math.cos(math.radians(40.0))   # circular orbit
    assert frame.rate == pytest.approx(node_rate, rel=1e-6)


def test_no_model_name_is_compared_outside_the_registry():
    """A model is chosen by asking the registry, not by `== "j2"` in the modules that use it."""
    pattern = re.compile(r"""(==|!=)\s*["'](j2|two_body)["']|["'](j2|two_body)["']\s*(==|!=)""")
    found = []
    for pkg in ("msfi_core", "msfi_ros"):
        for path in sorted(Path(ROOT, pkg).rglob("*.py")):
            if path.name == "dynamics.py":
                continue
            for k, line in enumerate(path.read_text().splitlines(), start=1):
                if pattern.search(line):
                    found.append(f"{path.relative_to(ROOT)}:{k}: {line.strip()}")
    assert not found, found
