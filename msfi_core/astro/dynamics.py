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
- ``propagate(r, v, dt, pole, t0=0.0)``: coast states dt after t0 (the trajectory samples,
  plans/trajectory.py); ``samples(r, v, t0, times, pole)``: a coast's states at several times;
- ``leg_flight(pole)``: legs flown with their impulses (``fly(t0, y0, t_end, impulses, after)``,
  astro/full.py Flight's interface): what re-targeting solves in (plans/retarget.py);
- ``refined``: the corrected plan is re-solved once more in this model (plans/hifi.py refine);
- ``bind(epoch, servicer, force_model)``: the model for one plan (its epoch, its servicer section and
  its ``dynamics.force_model`` section): itself for the models that need neither; ``of_plan`` and
  ``of_scenario`` bind the model of a plan or of a scenario;
- ``rhs(pole)``: the verifier's right-hand side f(t, y) for scipy (plans/verify.py), its own numpy
  expression, independent of the compiled propagation; y is one state (6) or several stacked
  (6 n), each moved on its own (the full model's is a solver instead: brahe at the verifier's own
  tolerances);
- ``autonomous``: f does not depend on t, so states that start at different times may be
  integrated together in a time shifted for each (the verifier's missed-burn drifts);
- ``verify_miss_km``: the verifier's tolerance on each flyby position (``verify_v_km_s``, where a
  model has it, on each reported flyby velocity); ``reserve_s_per_leg``: the
  time per leg the pipeline keeps for what follows the search.
"""
from __future__ import annotations

import numpy as np

from msfi_core.astro.constants import MU_EARTH

# the kernels (numba) are imported where a model first uses them: this table is read by the settings
# and the CLI's parser before the CLI chooses how the kernels compile (NUMBA_CPU_NAME)


class _Unbound:
    """What every model shares: bound to a plan it is itself; samples through propagate."""
    refined = False
    #: the time per leg kept after the candidates' correction, for the refinement of the chosen plan
    #: (refined models) and the verification beyond its model-independent share (pipeline.py)
    refine_s_per_leg = 0.0
    #: the time per leg a caller keeps after the plan to sample its trajectory once (the node's path,
    #: OEM and markers; pipeline.products_s): the compiled models' is within the node's own share
    sample_s_per_leg = 0.0

    def bind(self, epoch=None, servicer=None, force_model=None):
        return self

    #: the J2 term's weight in the compiled leg flights of leg_flight (two-body 0, j2 1)
    zonal = 1.0

    def leg_flight(self, pole):
        """Legs flown with their impulses in this model (the interface of astro/full.py Flight):
        the compiled propagation the correction flies (astro/j2.py LegFlight); the full model's, brahe at
        the correction's tolerances."""
        from msfi_core.astro import j2
        return j2.LegFlight(pole, self.zonal)

    def samples(self, r, v, t0, times, pole):
        """(r (n, 3), v (n, 3)) at times (s) of the coast from (r, v) at t0, each sample from the one
        before it (a propagation from the start to every sample grows as the square of the span)."""
        times = np.atleast_1d(np.asarray(times, float))
        rr, vv = np.empty((times.size, 3)), np.empty((times.size, 3))
        r, v, t = np.asarray(r, float), np.asarray(v, float), float(t0)
        for a, ta in enumerate(times):
            if ta != t:
                pr, pv = self.propagate(r, v, ta - t, pole, t0=t)
                r, v, t = np.asarray(pr, float).reshape(3), np.asarray(pv, float).reshape(3), float(ta)
            rr[a], vv[a] = r, v
        return rr, vv


class TwoBody(_Unbound):
    name = "two_body"
    label = "two-body"
    doc = "the paper's: Kepler orbits, the reference plane fixed in GCRF"
    corrected = False
    needs_pole = False
    autonomous = True
    zonal = 0.0
    verify_miss_km = 1.0
    reserve_s_per_leg = 0.1

    def search_frame(self, r0, v0, pole):
        return None

    def element_target(self, tid, name, elements, pole):
        from msfi_core.astro.targets import KeplerTarget
        return KeplerTarget.from_elements(tid, name, *elements)

    def propagate(self, r, v, dt, pole, t0=0.0):
        from msfi_core.astro import kepler
        return kepler.propagate(r, v, dt)

    def samples(self, r, v, t0, times, pole):
        """Kepler's closed form: every sample from the start."""
        rr, vv = self.propagate(r, v, np.atleast_1d(np.asarray(times, float)) - t0, pole)
        return np.asarray(rr).reshape(-1, 3), np.asarray(vv).reshape(-1, 3)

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


class J2Model(_Unbound):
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

    def propagate(self, r, v, dt, pole, t0=0.0):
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


class FullModel(J2Model):
    """The high-fidelity force model (astro/full.py): the search and the J2 correction as the j2
    model's, then every leg re-solved in the full model (plans/hifi.py refine); the checks,
    the trajectory and the verification in it. Its motion needs the epoch and the servicer's
    physical parameters: bind it to a plan (or a scenario) before propagating."""
    name = "full"
    label = "high fidelity (EGM2008 gravity, Harris-Priester drag, SRP, Sun and Moon; brahe)"
    doc = ("the j2 model's search and correction, then every leg re-solved in EGM2008 gravity (40 x 40 by "
           "default), Harris-Priester drag, SRP with the Earth's shadow and the Sun and Moon (brahe); the "
           "checks, the trajectory and the verification in that model. TLE targets only")
    refined = True
    autonomous = False
    verify_miss_km = 0.1
    #: the verifier's tolerance on each reported flyby velocity: its integrator is not the
    #: correction's (11 m and 1e-5 km/s apart after a day, astro/full.py)
    verify_v_km_s = 1e-4
    #: the j2 model's 0.6 s, the re-solution of the chosen plan (1.2-1.8 s a leg: three or four flights
    #: of it), the verification's flights (0.7 s a day, and the missed-burn drifts 0.5 s a day each):
    #: 4.5 s a leg measured after the search of an 8-target 400 km catalogue (docs/RESULTS.md)
    reserve_s_per_leg = 3.8
    #: of which kept after the candidates' correction: the re-solution and the verification beyond
    #: the j2 model's share (pipeline.py)
    refine_s_per_leg = 3.0
    #: the trajectory flown once for a caller's products: 3.4 s for the TLE demo's 9 legs (6.6 days)
    sample_s_per_leg = 0.4

    def element_target(self, tid, name, elements, pole):
        raise ValueError(f"target {tid}: the full dynamics model moves TLE targets (by SGP4); a target given by "
                         f"orbital elements needs dynamics.model j2 or two_body")

    def bind(self, epoch=None, servicer=None, force_model=None):
        if epoch is None or servicer is None:
            return self
        return BoundFull(epoch, servicer, force_model)

    def _unbound(self, *_, **__):
        raise RuntimeError("the full dynamics model needs a plan's epoch and servicer: dynamics.of_plan(plan)")

    propagate = samples = rhs = leg_flight = _unbound


class BoundFull(FullModel):
    """The full model bound to one epoch, servicer section and force-model section."""

    def __init__(self, epoch, servicer, force_model=None):
        from msfi_core.astro import full
        self.force_model = full.force_model_of(force_model)
        self.craft = full.spacecraft_of(servicer)
        self.epoch = epoch
        self._flights = {}

    def flight(self, integrator=None):
        """The astro/full.py Flight of this binding (integrator: CORRECTION unless said), one each."""
        from msfi_core.astro import full
        key = integrator or full.CORRECTION
        if key not in self._flights:
            self._flights[key] = full.Flight(self.epoch, self.craft, self.force_model, integrator=key)
        return self._flights[key]

    def leg_flight(self, pole):
        return self.flight()

    def propagate(self, r, v, dt, pole, t0=0.0):
        dt = np.asarray(dt, float)
        y = self.flight().samples(t0, np.concatenate([np.asarray(r, float), np.asarray(v, float)]),
                                  t0 + np.atleast_1d(dt))
        if dt.ndim == 0:
            return y[0, :3], y[0, 3:]
        return y[:, :3], y[:, 3:]

    def samples(self, r, v, t0, times, pole):
        y = self.flight().samples(t0, np.concatenate([np.asarray(r, float), np.asarray(v, float)]), times)
        return y[:, :3], y[:, 3:]

    def samples_many(self, jobs, pole):
        """``samples`` of each (r, v, t0, times) of jobs, forward in time, flown together on every core
        (astro/full.py Flight.dense_many): [(r (n, 3), v (n, 3))]; a flight that fails raises."""
        flights = self.flight().dense_many([(t0, np.concatenate([np.asarray(r, float), np.asarray(v, float)]),
                                             float(np.max(times))) for r, v, t0, times in jobs])
        out = []
        for (_, _, _, times), got in zip(jobs, flights):
            if isinstance(got, Exception):
                raise got
            out.append(got[1](times))
        return out

    def rhs(self, pole):
        """Not a right-hand side for scipy: the verifier's integrator (plans/verify.py _solve flies
        it by brahe at astro/full.py VERIFY)."""
        from msfi_core.astro import full
        return _FullSolver(self.flight(full.VERIFY), drift=_FullSolver(self.flight(full.CORRECTION)))


class _FullSolver:
    """What the verifier integrates with in the full model: solve(span, y, dense) over one or several
    stacked states, each flown on its own by brahe; ``drift``: the solver of the missed-burn drifts
    (the correction's tolerances: 11 m a day against a keep-out of a kilometre, 0.45 s a day
    instead of 0.7 on a 200 km perigee)."""

    def __init__(self, flight, drift=None):
        self.flight = flight
        self.label = flight.integrator
        self.drift = drift or self

    def solve(self, t_from, t_to, y, dense: bool):
        y = np.asarray(y, float)
        jobs = [(t_from, y[6 * k:6 * k + 6], t_to) for k in range(y.size // 6)]
        runs = self.flight.dense_many(jobs) if len(jobs) > 1 else [self.flight.dense(*jobs[0])]
        for run in runs:
            if isinstance(run, Exception):
                raise run
        end = np.concatenate([e for e, _ in runs])
        if not dense:
            return end, None

        def states(ts):
            parts = [f(ts) for _, f in runs]
            return np.concatenate([np.concatenate([r, v], axis=1) for r, v in parts], axis=1)
        return end, states

    def dense_many(self, jobs) -> list:
        """Per (t_from, y, t_to) of jobs its states over the flight as a function of a time array ->
        (r, v), or the RuntimeError that stopped it: flown together on every core (the missed-burn
        drifts, plans/verify.py _drifts)."""
        return [RuntimeError(str(run)) if isinstance(run, Exception) else run[1]
                for run in self.flight.dense_many(jobs)]


TWO_BODY, J2, FULL = TwoBody(), J2Model(), FullModel()
#: every model by name: the choices of dynamics.model, the CLI's --dynamics and the node's parameter
MODELS = {m.name: m for m in (TWO_BODY, J2, FULL)}
NAMES = tuple(MODELS)


def model(name: str):
    """The model called name (ValueError naming the choices otherwise)."""
    try:
        return MODELS[name]
    except KeyError:
        raise ValueError(f"unknown dynamics model {name!r}; choose one of {', '.join(NAMES)}") from None


def default_name(tle_targets: bool, element_targets: bool = False) -> str:
    """The model of a scenario whose dynamics.model is null: full when every target is a TLE (SGP4
    moves them in the real world's forces: the plan flies in them too), j2 when TLE targets come with
    targets given by orbital elements (which the full model does not move), two_body for element
    targets alone (the paper's examples)."""
    if not tle_targets:
        return TWO_BODY.name
    return J2.name if element_targets else FULL.name


def of_plan(plan: dict):
    """The model a plan was made in, bound to its epoch, servicer and force model."""
    dyn = plan.get("dynamics") or {}
    return model(dyn.get("model") or TWO_BODY.name).bind(plan.get("epoch"), plan.get("servicer"),
                                                         dyn.get("force_model"))


def of_scenario(scenario):
    """A scenario's model (Scenario.dynamics_model) bound to its epoch and servicer (as a plan states
    them: plans/plan.py servicer_section, force_model_section)."""
    from msfi_core.plans.plan import force_model_settings, servicer_section
    return model(scenario.dynamics_model).bind(scenario.epoch, servicer_section(scenario.servicer),
                                               force_model_settings(scenario))
