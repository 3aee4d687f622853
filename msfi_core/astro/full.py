"""The high-fidelity force model, through brahe (a maintained astrodynamics library, Rust core):
EGM2008 gravity to a set degree and order (default 40 x 40), Harris-Priester drag, solar radiation
pressure with a conical Earth shadow, and the Sun and Moon as third bodies.

Everything it needs is in brahe's wheel, so nothing is fetched at run time: the EGM2008
coefficients, the Earth orientation parameters (brahe's packaged IERS file, read once per process)
and the Sun and Moon from brahe's analytic ephemerides (``EphemerisSource.LowPrecision``: its JPL
kernels would be downloaded). Harris-Priester needs no space-weather data. It leaves out: Earth and
ocean tides, relativity, the planets, a time-varying atmosphere (solar flux, geomagnetic activity),
attitude-dependent areas.

States cross this interface in msfi_core's units (km, km/s, GCRF, seconds after the mission epoch
in SI seconds); brahe works in m. Its ECI frame is GCRF (IAU 2006/2000A with the packaged EOP); its
J2-only field flies within metres a day of astro/j2.py's (test/core/test_full.py).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

_READY = False


def _brahe():
    """brahe, its EOP loaded once (from the file the package ships)."""
    global _READY
    import brahe as bh
    if not _READY:
        bh.initialize_eop()
        _READY = True
    return bh


@dataclass(frozen=True)
class Spacecraft:
    """The servicer's physical parameters: mass (kg), drag area (m^2), drag coefficient, SRP area
    (m^2), reflectivity coefficient. ``check()`` names the bad one."""
    mass_kg: float
    drag_area_m2: float = 2.0
    cd: float = 2.2
    srp_area_m2: float = 2.0
    cr: float = 1.3

    def check(self) -> "Spacecraft":
        for key, value, low in (("mass_kg", self.mass_kg, 0.0), ("drag_area_m2", self.drag_area_m2, 0.0),
                                ("cd", self.cd, 0.0), ("srp_area_m2", self.srp_area_m2, 0.0), ("cr", self.cr, 0.0)):
            if not isinstance(value, (int, float)) or not math.isfinite(value):
                raise ValueError(f"servicer.{key} must be a finite number, got {value!r}")
            positive = key in ("mass_kg", "cd")
            if value < low or (positive and value <= low):
                raise ValueError(f"servicer.{key} must be {'> 0' if positive else '>= 0'}, got {value!r}")
        return self

    def params(self) -> np.ndarray:
        return np.array([self.mass_kg, self.drag_area_m2, self.cd, self.srp_area_m2, self.cr], float)


@dataclass(frozen=True)
class ForceModel:
    """Which forces act: gravity to (degree, order), and drag, SRP and the Sun and Moon on or off;
    ``zonal_j2`` replaces the gravity field by brahe's J2-only one (the cross-check of astro/j2.py).
    40 x 40 by default: on day-long legs at 250-400 km the 20 x 20 field lands up to 0.18 km from the
    120 x 120 one, 40 x 40 within 0.04 km (60 x 60: 0.005 km) at the same cost (docs/RESULTS.md)."""
    degree: int = 40
    order: int = 40
    drag: bool = True
    srp: bool = True
    third_body: bool = True
    zonal_j2: bool = False

    def config(self):
        bh = _brahe()
        p = bh.ParameterSource
        gravity = (bh.GravityConfiguration.earth_zonal(bh.ZonalHarmonicsDegree.J2) if self.zonal_j2 else
                   bh.GravityConfiguration.spherical_harmonic(int(self.degree), int(self.order)))
        drag = (bh.DragConfiguration(bh.AtmosphericModel.HARRIS_PRIESTER, p.parameter_index(1), p.parameter_index(2))
                if self.drag else None)
        srp = (bh.SolarRadiationPressureConfiguration(area=p.parameter_index(3), cr=p.parameter_index(4),
                                                      eclipse_model=bh.EclipseModel.CONICAL) if self.srp else None)
        third = ([bh.ThirdBodyConfiguration(b, bh.EphemerisSource.LowPrecision) for b in (bh.ThirdBody.SUN,
                                                                                          bh.ThirdBody.MOON)]
                 if self.third_body else None)
        return bh.ForceModelConfig(gravity=gravity, drag=drag, srp=srp, third_body=third, mass=p.parameter_index(0))


#: the integrators (method, absolute tolerance in m, relative): the correction's (plans/hifi.py); the
#: verifier's, the same method at tolerances 10 times tighter (plans/verify.py); and the truth of
#: bench/hifi.py, another method. Measured over a day at 400 km, 28.5 deg, with drag, against RKF78
#: at 1e-10 m / 1e-14: CORRECTION 1.5 m (0.52 s), VERIFY 0.2 m (0.68 s), TRUTH 0.008 m (3.6 s); RKF78
#: at 1e-6 / 1e-10 was 11 m (0.35 s), and 63 m on a day-long leg whose perigee dips to 290 km
CORRECTION = ("RKF78", 1e-7, 1e-11)
VERIFY = ("RKF78", 1e-8, 1e-12)
TRUTH = ("DP54", 1e-9, 1e-12)


def integrator_label(integrator) -> str:
    method, abs_tol, rel_tol = integrator
    return f"brahe {method}, abs {abs_tol:g} m, rel {rel_tol:g}"


def spacecraft_of(servicer: dict) -> Spacecraft:
    """The Spacecraft of a plan's or scenario's servicer section (km-free keys: mass_kg,
    drag_area_m2, cd, srp_area_m2, cr; a key left out takes Spacecraft's default)."""
    keys = ("mass_kg", "drag_area_m2", "cd", "srp_area_m2", "cr")
    return Spacecraft(**{k: servicer[k] for k in keys if servicer.get(k) is not None}).check()


def force_model_of(section: dict | None) -> ForceModel:
    """The ForceModel of a plan's ``dynamics.force_model`` section (force_model_section's keys)."""
    section = section or {}
    degree = int(section.get("gravity_degree", ForceModel.degree))
    order = int(section.get("gravity_order", ForceModel.order))
    if not 2 <= degree <= 360 or not 0 <= order <= degree:
        raise ValueError(f"dynamics.gravity_degree {degree} / gravity_order {order}: need 2 <= degree <= 360 and "
                         f"0 <= order <= degree")
    return ForceModel(degree=degree, order=order)


def force_model_section(model: ForceModel) -> dict:
    """What a plan states of its force model, enough to fly it again (force_model_of reads it)."""
    return {"gravity": "EGM2008", "gravity_degree": int(model.degree), "gravity_order": int(model.order),
            "atmosphere": "Harris-Priester" if model.drag else None,
            "srp": "cannonball, conical Earth shadow" if model.srp else None,
            "third_bodies": ["sun", "moon"] if model.third_body else [],
            "ephemerides": "brahe analytic (LowPrecision)", "eop": "brahe's packaged IERS file",
            "mass": "the servicer's initial mass throughout", "library": f"brahe {_brahe().__version__}",
            "correction": integrator_label(CORRECTION), "verification": integrator_label(VERIFY)}


class Flight:
    """Arcs flown in one force model from one mission epoch: ``fly(t0, y0, t_end, impulses)``,
    ``samples(t0, y0, times)``, ``dense(t0, y0, t1)``; integrator: (method, abs m, rel), CORRECTION
    unless said (truth: TRUTH)."""

    def __init__(self, epoch_iso: str, craft: Spacecraft, model: ForceModel = ForceModel(), truth: bool = False,
                 integrator=None):
        bh = _brahe()
        self.epoch = bh.Epoch.from_string(epoch_iso)           # ISO 8601 UTC
        self.craft, self.model = craft.check(), model
        self._force = model.config()
        method, abs_tol, rel_tol = integrator or (TRUTH if truth else CORRECTION)
        self.integrator = (method, abs_tol, rel_tol)
        base = (bh.NumericalPropagationConfig.with_method(getattr(bh.IntegrationMethod, method))
                .with_abs_tol(abs_tol).with_rel_tol(rel_tol))
        self._prop_config = base
        # the dense output: quintic Hermite on the stored accelerations (5 mm off a direct flight)
        self._dense_config = (base.with_store_accelerations(True)
                              .with_interpolation_method(bh.InterpolationMethod.HERMITE_QUINTIC))
        self._params = craft.params()

    def _propagator(self, t0: float, y_km, dense: bool = False):
        bh = _brahe()
        return bh.NumericalOrbitPropagator(self.epoch + float(t0), np.asarray(y_km, float) * 1000.0,
                                           self._dense_config if dense else self._prop_config, self._force,
                                           self._params)

    def _arc(self, t0: float, y0_km, t1: float) -> np.ndarray:
        if t1 == t0:
            return np.asarray(y0_km, float).copy()
        prop = self._propagator(t0, y0_km)
        prop.propagate_to(self.epoch + float(t1))
        return np.asarray(prop.current_state(), float) / 1000.0

    def fly(self, t0: float, y0_km, t_end: float, impulses=(), after: list | None = None) -> np.ndarray:
        """The state (km, km/s) at t_end of the servicer that is at y0 at t0 and gets each impulse
        (t, dv km/s) of `impulses` (in time order, t0 <= t <= t_end) at its time; after (a list):
        the state just after each impulse appended."""
        y, t = np.asarray(y0_km, float).copy(), float(t0)
        for ti, dv in impulses:
            y = self._arc(t, y, float(ti))
            y[3:] += np.asarray(dv, float)
            if after is not None:
                after.append(y.copy())
            t = float(ti)
        return self._arc(t, y, float(t_end))

    def dense(self, t0: float, y0_km, t1: float):
        """(the state at t1, states(ts) -> (r (n, 3), v (n, 3)) for ts between t0 and t1) of one
        flight from y0 at t0 to t1 (either way in time)."""
        y0 = np.asarray(y0_km, float)
        if t1 == t0:
            return y0.copy(), lambda ts: (np.tile(y0[:3], (np.size(ts), 1)), np.tile(y0[3:], (np.size(ts), 1)))
        prop = self._propagator(t0, y0, dense=True)
        prop.propagate_to(self.epoch + float(t1))
        end = np.asarray(prop.current_state(), float) / 1000.0
        return end, self._states_of(prop, min(t0, t1), max(t0, t1))

    def _states_of(self, prop, lo: float, hi: float):
        def states(ts):
            ts = np.clip(np.atleast_1d(np.asarray(ts, float)), lo, hi)
            out = np.array(prop.states_gcrf([self.epoch + float(t) for t in ts]), float).reshape(-1, 6) / 1000.0
            return out[:, :3], out[:, 3:]
        return states

    def dense_many(self, jobs) -> list:
        """``dense`` of each (t0, y0, t1) of jobs, flown together: every flight live between two
        consecutive times of the jobs' ends is carried to the later one by one brahe call on every
        core (``par_propagate_to``), so that independent flights (the missed-burn drifts, the
        verifier's legs) share the cores. Per job (the state at t1, states(ts)), or the exception
        that stopped it (then every job is flown again on its own, each with its own exception).
        A job backwards in time (t1 < t0) is flown on its own."""
        jobs = [(float(t0), np.asarray(y0, float), float(t1)) for t0, y0, t1 in jobs]
        out: list = [None] * len(jobs)
        forward = [k for k, (t0, _, t1) in enumerate(jobs) if t1 > t0]
        for k, (t0, y0, t1) in enumerate(jobs):
            if k not in forward:
                out[k] = self._dense_or_error(t0, y0, t1)
        props = {}
        stamps = sorted({t for k in forward for t in (jobs[k][0], jobs[k][2])})
        try:
            for a, b in zip(stamps[:-1], stamps[1:]):
                live = []
                for k in forward:
                    t0, y0, t1 = jobs[k]
                    if t0 <= a and b <= t1:
                        if k not in props:
                            props[k] = self._propagator(t0, y0, dense=True)
                        live.append(props[k])
                if live:
                    _brahe().par_propagate_to(live, self.epoch + b)
        except Exception:                      # one flight's failure (e.g. into the Earth) stops the call
            for k in forward:
                out[k] = self._dense_or_error(*jobs[k])
            return out
        for k in forward:
            end = np.asarray(props[k].current_state(), float) / 1000.0
            out[k] = (end, self._states_of(props[k], jobs[k][0], jobs[k][2]))
        return out

    def _dense_or_error(self, t0, y0, t1):
        try:
            return self.dense(t0, y0, t1)
        except Exception as exc:
            return exc

    def samples(self, t0: float, y0_km, times) -> np.ndarray:
        """The states (n, 6) at times (s, on either side of t0) of the coast from y0 at t0."""
        times = np.atleast_1d(np.asarray(times, float))
        out = np.empty((times.size, 6))
        for side in (times < t0, times >= t0):
            if side.any():
                ts = times[side]
                far = ts.min() if ts[0] < t0 else ts.max()
                _, states = self.dense(t0, y0_km, float(far))
                r, v = states(ts)
                out[side] = np.concatenate([r, v], axis=1)
        return out
