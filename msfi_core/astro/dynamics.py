"""The dynamics models, behind one small interface (after pykep's models): the registry that the
settings (dynamics.model), the CLI, the problem, the pipeline, the trajectory sampler and the
verifier ask instead of comparing model names. A new model is one class here and its row in
:data:`MODELS` (docs/ARCHITECTURE.md).

A model says:
- ``search_frame(r0, v0, pole)``: the frame the search works in (None: GCRF, the plane fixed), in
  which its two-body legs are exact;
- ``corrected``: whether the search's plans are corrected in this model (plans/correct.py) before
  they are answered, and the search holds the j2 margins (model/layout.py);
- ``element_target(...)``: the ephemeris of a target given by orbital elements (TLE targets always
  move by SGP4);
- ``propagate(r, v, dt, pole)``: coast states (the trajectory samples, plans/trajectory.py);
- ``rhs(pole)``: the verifier's right-hand side f(t, y) for scipy (plans/verify.py), its own numpy
  expression, independent of the compiled propagation; y is one state (6) or several stacked
  (6 n), each moved on its own;
- ``autonomous``: f does not depend on t, so states that start at different times may be
  integrated together in a time shifted for each (the verifier's missed-burn drifts);
- ``verify_miss_km``: the verifier's tolerance on each flyby position; ``reserve_s_per_leg``: the
  time per leg the pipeline keeps for what follows the search.
"""
from __future__ import annotations

import numpy as np

from msfi_core.astro.constants import MU_EARTH

# the kernels (numba) are imported where a model first uses them: this table is read by the settings
# and the CLI's parser before the CLI chooses how the kernels compile (NUMBA_CPU_NAME)


class TwoBody:
    name = "two_body"
    label = "two-body"
    doc = "the paper's: Kepler orbits, the reference plane fixed in GCRF"
    corrected = False
    needs_pole = False
    autonomous = True
    verify_miss_km = 1.0
    reserve_s_per_leg = 0.1

    def search_frame(self, r0, v0, pole):
        return None

    def element_target(self, tid, name, elements, pole):
        from msfi_core.astro.targets import KeplerTarget
        return KeplerTarget.from_elements(tid, name, *elements)

    def propagate(self, r, v, dt, pole):
        from msfi_core.astro import kepler
        return kepler.propagate(r, v, dt)

    def rhs(self, pole):
        def f(_, y):
            if y.size == 6:
                r = y[:3]
                return np.concatenate([y[3:], -MU_EARTH * r / np.linalg.norm(r) ** 3])
            s = y.reshape(-1, 6)
            r = s[:, :3]
            return np.concatenate([s[:, 3:], -MU_EARTH * r / np.linalg.norm(r, axis=1, keepdims=True) ** 3],
                                  axis=1).ravel()
        return f


class J2Model:
    name = "j2"
    label = "two-body + J2"
    doc = ("two-body + J2 about the Earth's pole of the epoch: the search's reference plane precesses at "
           "the initial orbit's secular node rate, every leg is corrected to hit its target under J2")
    corrected = True
    needs_pole = True
    autonomous = True
    verify_miss_km = 0.1
    #: two candidates' correction at 0.1-0.25 s per leg each (30 legs about 7 s each, #11's note)
    #: and the DOP853 verification about 0.1 s per leg
    reserve_s_per_leg = 0.6

    def search_frame(self, r0, v0, pole):
        from msfi_core.astro import j2
        return j2.PrecessingFrame.of_orbit(r0, v0, pole)

    def element_target(self, tid, name, elements, pole):
        from msfi_core.astro.targets import J2Target
        return J2Target.from_elements(tid, name, *elements, pole=pole)

    def propagate(self, r, v, dt, pole):
        from msfi_core.astro import j2
        return j2.propagate(r, v, dt, pole)

    def rhs(self, pole):
        from msfi_core.astro import j2
        accel = j2.accel_array

        def f(_, y):
            if y.size == 6:
                return np.concatenate([y[3:], accel(y[:3], pole)])
            s = y.reshape(-1, 6)
            return np.concatenate([s[:, 3:], accel(s[:, :3], pole)], axis=1).ravel()
        return f


TWO_BODY, J2 = TwoBody(), J2Model()
#: every model by name: the choices of dynamics.model, the CLI's --dynamics and the node's parameter
MODELS = {m.name: m for m in (TWO_BODY, J2)}
NAMES = tuple(MODELS)


def model(name: str):
    """The model called name (ValueError naming the choices otherwise)."""
    try:
        return MODELS[name]
    except KeyError:
        raise ValueError(f"unknown dynamics model {name!r}; choose one of {', '.join(NAMES)}") from None


def default_name(has_tle_target: bool) -> str:
    """The model of a scenario whose dynamics.model is null: j2 when a target is a TLE (SGP4 moves it
    under J2 and more), two_body for element targets alone (the paper's examples)."""
    return J2.name if has_tle_target else TWO_BODY.name
