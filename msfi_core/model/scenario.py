"""Scenario files (docs/spec/FORMATS.md): the one loader, and the in-memory scenario.

``load_scenario(path_or_mapping)`` returns a :class:`Scenario` or raises :class:`ScenarioError`,
whose message names the key (``targets[2].elements.a_km``) or the TLE line and the problem. A
missing section takes the paper's values; unknown keys are ignored (files may carry notes).
Nothing is half-loaded: the scenario is built only after every key has been checked.
"""
from __future__ import annotations

import json
import math
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from msfi_core.astro import dynamics, j2, kepler
from msfi_core.astro.constants import MU_EARTH, R_EARTH
from msfi_core.astro.targets import TleTarget
from msfi_core.astro.timescales import MissionClock
from msfi_core.astro.tle import TleError, parse_tle
from msfi_core.model.settings import BY_TARGETS, MAX_SERVICERS, MAX_TARGETS, default
from msfi_core.model.settings import section as settings_section
from msfi_core.model.settings import setting, show


class ScenarioError(ValueError):
    """A scenario refused; the message names the key and the problem."""


def _d(path: str):
    """The default of a setting (model/settings.py)."""
    return default(path)


@dataclass(frozen=True)
class Constraints:
    asl_min_deg: float = _d("constraints.asl_min_deg")
    rel_vel_max_km_s: float = _d("constraints.rel_vel_max_km_s")      # math.inf: unbounded (null in the file)
    dv_max_m_s: float = _d("constraints.dv_max_m_s")
    perigee_alt_min_km: float = _d("constraints.perigee_alt_min_km")
    leg_time_min_h: float = _d("constraints.leg_time_min_h")
    leg_time_max_h: float = _d("constraints.leg_time_max_h")
    mission_time_max_h: float | None = _d("constraints.mission_time_max_h")   # None: none (model/problem.py)
    initial_slide_s: float = _d("constraints.initial_slide_s")
    end_slide_s: float = _d("constraints.end_slide_s")
    min_impulse_spacing_s: float = _d("constraints.min_impulse_spacing_s")
    # the safety section's bound (scenario key safety.keep_out_km): a bound like the others
    keep_out_km: float = _d("safety.keep_out_km")
    drift_horizon_h: float = _d("safety.drift_horizon_h")  # missed-burn drift checked this long (plans/safety.py)
    screen_km: float = _d("safety.screen_km")              # the conjunction screen's threshold (plans/safety.py)


@dataclass(frozen=True)
class RepairSettings:
    gamma_min_deg: float = _d("repair.gamma_min_deg")
    gamma_max_deg: float = _d("repair.gamma_max_deg")
    v_min_km_s: float = _d("repair.v_min_km_s")
    v_max_km_s: float = _d("repair.v_max_km_s")
    e_max: float = _d("repair.e_max")
    t1_samples: int = _d("repair.t1_samples")
    t1_refine: int = _d("repair.t1_refine")
    final_arc_s: float = _d("repair.final_arc_s")
    angle_search: bool = _d("repair.angle_search")       # IC repair searches the angle (off: the paper's repair)


@dataclass(frozen=True)
class Penalties:
    dv: float = _d("optimizer.penalties.dv")
    perigee: float = _d("optimizer.penalties.perigee")
    asl: float = _d("optimizer.penalties.asl")
    rel_vel: float = _d("optimizer.penalties.rel_vel")
    flyby_distance: float = _d("optimizer.penalties.flyby_distance")


@dataclass(frozen=True)
class OptimizerSettings:
    population: int = _d("optimizer.population")
    generations: int = _d("optimizer.generations")
    p_crossover: float = _d("optimizer.p_crossover")
    p_mutation: float = _d("optimizer.p_mutation")
    tournament: int = _d("optimizer.tournament")
    penalties: Penalties = field(default_factory=Penalties)
    seed: int | None = _d("optimizer.seed")
    time_limit_s: float | None = _d("optimizer.time_limit_s")
    method: str = _d("optimizer.method")
    # project additions (documented in docs/MODEL-DECISIONS.md)
    elite: int = _d("optimizer.elite")                   # 0: 2 % of the population, at least 1
    lamarckian: bool = _d("optimizer.lamarckian")        # write repaired schemes back into the chromosome
    rev_window: int = _d("optimizer.rev_window")         # Lambert revolution margin (docs/MODEL-DECISIONS.md)
    algorithm: str = _d("optimizer.algorithm")           # the optimiser (search/base.py ALGORITHMS)
    beam_width: int = _d("optimizer.beam_width")         # decomposition search (search/beam.py)
    skip_impossible: bool = _d("optimizer.skip_impossible")   # plan without the targets the pre-check rules out


@dataclass(frozen=True)
class FlybySettings:
    standoff_km: float = _d("flyby.standoff_km")          # the aim point's distance from the target (model/standoff.py)



@dataclass(frozen=True)
class DynamicsSettings:
    model: str | None = _d("dynamics.model")               # two_body | j2; None: by the targets (dynamics_model)
    j2_margin_asl_deg: float = _d("dynamics.j2_margin_asl_deg")             # search-side margins (j2 model)
    j2_margin_rel_vel_km_s: float = _d("dynamics.j2_margin_rel_vel_km_s")
    j2_margin_perigee_km: float | None = _d("dynamics.j2_margin_perigee_km")   # None: by inclination
    j2_search_rate: bool = _d("dynamics.j2_search_rate")   # the search at J2's along-track rate (j2 along_track_rate)
    gravity_degree: int = _d("dynamics.gravity_degree")     # the full model's gravity field (astro/full.py)
    gravity_order: int = _d("dynamics.gravity_order")


@dataclass(frozen=True)
class ServicerSpec:
    r0: np.ndarray                      # km, GCRF at the epoch
    v0: np.ndarray                      # km/s
    mass_kg: float = _d("servicer.mass_kg")
    isp_s: float = _d("servicer.isp_s")
    g0_m_s2: float = _d("servicer.g0_m_s2")
    dv_budget_m_s: float | None = _d("servicer.dv_budget_m_s")   # None: no budget
    drag_area_m2: float = _d("servicer.drag_area_m2")   # the full model's physical parameters (astro/full.py)
    cd: float = _d("servicer.cd")
    srp_area_m2: float = _d("servicer.srp_area_m2")
    cr: float = _d("servicer.cr")
    id: str = "servicer-1"              # its name in a campaign's plan (scenario key servicers[].id)


@dataclass(frozen=True)
class CampaignSettings:
    objective: str = _d("campaign.objective")          # total_dv | duration | max_dv (campaign.py)
    assign_width: int = _d("campaign.assign_width")    # the campaign beam's width (search/assign.py)
    assign_ga: bool = _d("campaign.assign_ga")         # the campaign GA after the beam (search/campaign_ga.py)
    assign_exact: bool = _d("campaign.assign_exact")   # the exact step after the beam (search/partition.py)


@dataclass(frozen=True)
class TargetSpec:
    id: str
    name: str
    tle: tuple[str, str] | None = None
    elements: dict | None = None


@dataclass(frozen=True)
class Scenario:
    name: str
    epoch: str
    servicer: ServicerSpec
    targets: tuple[TargetSpec, ...]
    constraints: Constraints = field(default_factory=Constraints)
    repair: RepairSettings = field(default_factory=RepairSettings)
    optimizer: OptimizerSettings = field(default_factory=OptimizerSettings)
    dynamics: DynamicsSettings = field(default_factory=DynamicsSettings)
    flyby: FlybySettings = field(default_factory=FlybySettings)
    #: every servicer of a campaign (scenario key servicers), the first being ``servicer``; empty
    #: when the scenario names one servicer (scenario key servicer)
    fleet: tuple[ServicerSpec, ...] = ()
    campaign: CampaignSettings = field(default_factory=CampaignSettings)

    @property
    def servicers(self) -> tuple[ServicerSpec, ...]:
        """Every servicer: the fleet of a campaign, or the one servicer."""
        return self.fleet or (self.servicer,)

    def for_servicer(self, k: int, target_ids: list[str] | None = None) -> "Scenario":
        """The one-servicer scenario of servicer k of the fleet (and a subset of the targets): what the
        single-servicer pipeline plans and verifies for it (campaign.py)."""
        sc = replace(self, servicer=self.servicers[k], fleet=())
        return sc if target_ids is None else sc.with_overrides(target_ids=target_ids)

    @property
    def safety(self):
        """The safety section's settings (keep_out_km), held with the other bounds in constraints."""
        return self.constraints

    @property
    def clock(self) -> MissionClock:
        return MissionClock.from_iso(self.epoch)

    @property
    def dynamics_model(self) -> str:
        """The dynamics model the plan is made, corrected and verified in: dynamics.model, or (null)
        by the targets (astro/dynamics.py default_name): full when every target is a TLE, j2 when
        some are, two_body for element targets alone (the paper's examples)."""
        if self.dynamics.model is not None:
            return self.dynamics.model
        return dynamics.default_name(any(t.tle is not None for t in self.targets),
                                     any(t.tle is None for t in self.targets))

    def pole(self) -> np.ndarray:
        """The Earth's pole at the epoch (GCRF), the J2 axis."""
        return j2.pole_at(self.clock)

    def target_ids(self) -> list[str]:
        return [t.id for t in self.targets]

    def build_targets(self, ids: list[str] | None = None):
        """Ephemeris objects (targets.TleTarget; element targets KeplerTarget, or J2Target in the j2
        model) for ids (all, in file order, if None)."""
        by_id = {t.id: t for t in self.targets}
        chosen = self.targets if ids is None else [by_id[i] for i in ids]
        clock = self.clock
        model = dynamics.model(self.dynamics_model)
        pole = self.pole() if model.needs_pole else None
        out = []
        for spec in chosen:
            if spec.tle is not None:
                out.append(TleTarget(spec.id, spec.name, parse_tle(*spec.tle), clock))
                continue
            e = spec.elements
            el = (e["a_km"], e["e"], e["i_deg"], e["raan_deg"], e["argp_deg"], e["nu_deg"])
            out.append(model.element_target(spec.id, spec.name, el, pole))
        return out

    def with_overrides(self, constraints: dict | None = None, optimizer: dict | None = None,
                       target_ids: list[str] | None = None, repair: dict | None = None,
                       dynamics: dict | None = None, flyby: dict | None = None,
                       safety: dict | None = None) -> "Scenario":
        """A copy with some constraint/optimizer/repair/dynamics/flyby/safety values replaced and/or
        a subset of targets."""
        sc = self
        if flyby:
            sc = replace(sc, flyby=replace(sc.flyby, **_checked("flyby", flyby)))
        if safety:
            sc = replace(sc, constraints=replace(sc.constraints, **_checked("safety", safety)))
        if flyby or safety:
            fb, cons = _by_targets(sc.targets, sc.flyby, sc.constraints)
            sc = replace(sc, flyby=fb, constraints=cons)
            _check_keep_out(sc.flyby, sc.constraints)
        if dynamics:
            sc = replace(sc, dynamics=replace(sc.dynamics, **_checked("dynamics", dynamics)))
        if repair:
            sc = replace(sc, repair=replace(sc.repair, **_checked("repair", repair)))
        if constraints:
            sc = replace(sc, constraints=replace(sc.constraints, **_checked("constraints", constraints)))
        if optimizer:
            sc = replace(sc, optimizer=replace(sc.optimizer, **_checked("optimizer", optimizer)))
        if target_ids is not None:
            by_id = {t.id: t for t in sc.targets}
            missing = [i for i in target_ids if i not in by_id]
            if missing:
                raise ScenarioError(f"unknown target id(s) {', '.join(missing)}; the scenario has "
                                    f"{', '.join(by_id)}")
            if len(set(target_ids)) != len(target_ids):
                raise ScenarioError("target ids repeat in the selection")
            if not target_ids:
                raise ScenarioError("the target selection is empty")
            sc = replace(sc, targets=tuple(by_id[i] for i in target_ids))
        return sc


# ---------------------------------------------------------------------------------------------
# loading

def _checked(section: str, values: dict) -> dict:
    """Overrides of a section checked against their rows, as the loader checks a file (a null
    becomes what it means, e.g. an unbounded relative speed); ScenarioError names the key."""
    out = {}
    for key, value in values.items():
        path = f"{section}.{key}"
        try:
            row = setting(path)
        except KeyError:
            raise ScenarioError(f"scenario key '{path}': unknown") from None
        if row.null and value is not None and value == row.null_means:
            value = None                  # e.g. inf for an unbounded relative speed: what null means
        try:
            value = row.check(value)
        except ValueError as exc:
            raise ScenarioError(f"scenario key {exc}") from None
        out[key] = row.null_means if value is None else value
    return out


def _read(d: dict, path: str, where: str | None = None):
    """The value of setting `path` (model/settings.py) in section dict d, checked; its default if absent."""
    s = setting(path)
    if s.key not in d:
        return s.default
    try:
        value = s.check(d[s.key], where)
    except ValueError as exc:
        raise ScenarioError(f"scenario key {exc}") from None
    return s.null_means if value is None else value


def _read_section(raw: dict, name: str, where: str | None = None) -> dict:
    """Every setting of section `name` in raw (checked), as dataclass keyword arguments."""
    d = _section(raw, name) if where is None else raw
    return {s.key: _read(d, s.path, f"{where or name}.{s.key}") for s in settings_section(name)}


def _num(d: dict, key: str, path: str, default, lo=None, hi=None, lo_open=False, integer=False,
         allow_null=False):
    if key not in d:
        return default
    value = d[key]
    where = f"{path}.{key}" if path else key
    if value is None and allow_null:
        return None
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ScenarioError(f"scenario key '{where}': expected a number, got {show(value)}")
    if integer and (not float(value).is_integer()):
        raise ScenarioError(f"scenario key '{where}': expected a whole number, got {value}")
    if not math.isfinite(value):
        raise ScenarioError(f"scenario key '{where}': must be finite, got {value}")
    if lo is not None and (value <= lo if lo_open else value < lo):
        raise ScenarioError(f"scenario key '{where}': must be {'>' if lo_open else '>='} {lo}, got {value}")
    if hi is not None and value > hi:
        raise ScenarioError(f"scenario key '{where}': must be <= {hi}, got {value}")
    return int(value) if integer else float(value)


def _section(raw: dict, key: str) -> dict:
    value = raw.get(key, {})
    if value is None:
        return {}
    if not isinstance(value, dict):
        raise ScenarioError(f"scenario key '{key}': expected an object, got {show(value)}")
    return value


def _elements(e: Any, path: str) -> dict:
    if not isinstance(e, dict):
        raise ScenarioError(f"scenario key '{path}': expected an object of orbital elements")
    out = {}
    for k in ("a_km", "e", "i_deg", "raan_deg", "argp_deg", "nu_deg"):
        if k not in e:
            raise ScenarioError(f"scenario key '{path}.{k}': missing")
    out["a_km"] = _num(e, "a_km", path, None, lo=R_EARTH, lo_open=True)
    out["e"] = _num(e, "e", path, None, lo=0.0, hi=0.99)
    out["i_deg"] = _num(e, "i_deg", path, None, lo=0.0, hi=180.0)
    for k in ("raan_deg", "argp_deg", "nu_deg"):
        out[k] = _num(e, k, path, None, lo=-360.0, hi=720.0)
    if out["a_km"] * (1 - out["e"]) <= R_EARTH:
        raise ScenarioError(f"scenario key '{path}': perigee radius {out['a_km'] * (1 - out['e']):.1f} km is "
                            f"inside the Earth")
    return out


def _vector(d: dict, key: str, path: str) -> np.ndarray:
    value = d.get(key)
    where = f"{path}.{key}"
    if (not isinstance(value, list) or len(value) != 3
            or any(isinstance(x, bool) or not isinstance(x, (int, float)) or not math.isfinite(x) for x in value)):
        raise ScenarioError(f"scenario key '{where}': expected three finite numbers")
    return np.array(value, dtype=float)


def _servicer(raw: dict) -> ServicerSpec:
    return _servicer_at(_section(raw, "servicer"), "servicer")


def _fleet(raw: dict) -> tuple[ServicerSpec, ...]:
    """The servicers of scenario key servicers (a campaign): a non-empty list of servicer objects,
    each with its own state, mass, Isp, optional dv budget and an id (default servicer-1, -2, ...)."""
    items = raw["servicers"]
    if "servicer" in raw:
        raise ScenarioError("scenario keys 'servicer' and 'servicers': give one (servicers: a campaign)")
    if not isinstance(items, list) or not items:
        raise ScenarioError(f"scenario key 'servicers': expected a non-empty list of servicers, got {show(items)}")
    if len(items) > MAX_SERVICERS:
        raise ScenarioError(f"scenario key 'servicers': {len(items)} servicers, at most {MAX_SERVICERS}")
    out = []
    for k, item in enumerate(items):
        where = f"servicers[{k}]"
        if not isinstance(item, dict):
            raise ScenarioError(f"scenario key '{where}': expected an object, got {show(item)}")
        sid = item.get("id", f"servicer-{k + 1}")
        if not isinstance(sid, str) or not sid.strip() or len(sid) > 64:
            raise ScenarioError(f"scenario key '{where}.id': expected a name of 1 to 64 characters, got {show(sid)}")
        out.append(replace(_servicer_at(item, where), id=sid))
    ids = [sv.id for sv in out]
    if len(set(ids)) != len(ids):
        raise ScenarioError(f"scenario key 'servicers': ids repeat ({', '.join(ids)})")
    return tuple(out)


def _servicer_at(s: dict, where: str) -> ServicerSpec:
    """One servicer object (scenario key servicer, or an entry of servicers, named `where`)."""
    if "elements" in s and "state" in s:
        raise ScenarioError(f"scenario key '{where}': give either 'elements' or 'state', not both")
    if "elements" in s:
        e = _elements(s["elements"], f"{where}.elements")
        r0, v0 = kepler.elements_to_state(e["a_km"], e["e"], *np.radians(
            [e["i_deg"], e["raan_deg"], e["argp_deg"], e["nu_deg"]]))
    elif "state" in s:
        st = s["state"]
        if not isinstance(st, dict):
            raise ScenarioError(f"scenario key '{where}.state': expected an object {{r_km, v_km_s}}")
        r0, v0 = _vector(st, "r_km", f"{where}.state"), _vector(st, "v_km_s", f"{where}.state")
        if np.linalg.norm(r0) <= R_EARTH:
            raise ScenarioError(f"scenario key '{where}.state.r_km': |r| = {np.linalg.norm(r0):.1f} km is not "
                                f"above the Earth's surface ({R_EARTH} km)")
        energy = np.dot(v0, v0) / 2 - MU_EARTH / np.linalg.norm(r0)
        if energy >= 0:
            raise ScenarioError(f"scenario key '{where}.state.v_km_s': the orbit is not bound (escape speed)")
        if np.linalg.norm(np.cross(r0, v0)) < 1e-6:
            raise ScenarioError(f"scenario key '{where}.state': r and v are parallel (no orbit plane)")
    else:
        raise ScenarioError(f"scenario key '{where}': missing 'elements' or 'state'")
    return ServicerSpec(np.asarray(r0, dtype=float), np.asarray(v0, dtype=float),
                        **_read_section(s, "servicer", where))


def _targets(raw: dict) -> tuple[TargetSpec, ...]:
    items = raw.get("targets")
    if not isinstance(items, list) or not items:
        raise ScenarioError("scenario key 'targets': expected a non-empty list")
    if len(items) > MAX_TARGETS:
        raise ScenarioError(f"scenario key 'targets': {len(items)} targets, at most {MAX_TARGETS} in one plan")
    out, seen = [], set()
    for k, t in enumerate(items):
        path = f"targets[{k}]"
        if not isinstance(t, dict):
            raise ScenarioError(f"scenario key '{path}': expected an object")
        tid = t.get("id")
        if isinstance(tid, bool) or not isinstance(tid, (str, int)) or str(tid).strip() == "":
            raise ScenarioError(f"scenario key '{path}.id': expected a non-empty text id")
        tid = str(tid)
        if tid in seen:
            raise ScenarioError(f"scenario key '{path}.id': {tid!r} is used twice")
        seen.add(tid)
        name = t.get("name", tid)
        if not isinstance(name, str):
            raise ScenarioError(f"scenario key '{path}.name': expected text")
        if ("tle" in t) == ("elements" in t):
            raise ScenarioError(f"scenario key '{path}': give exactly one of 'tle' or 'elements'")
        if "tle" in t:
            tle = t["tle"]
            if not isinstance(tle, list) or len(tle) != 2 or not all(isinstance(x, str) for x in tle):
                raise ScenarioError(f"scenario key '{path}.tle': expected [line1, line2]")
            try:
                parse_tle(*tle)
            except TleError as exc:
                raise ScenarioError(f"scenario key '{path}.tle' (target {tid}): {exc}") from None
            out.append(TargetSpec(tid, name, tle=(tle[0], tle[1])))
        else:
            out.append(TargetSpec(tid, name, elements=_elements(t["elements"], f"{path}.elements")))
    return tuple(out)


def _check_keep_out(flyby: FlybySettings, c: Constraints) -> None:
    """A keep-out sphere the flybys can stay out of: below the standoff (both may be 0)."""
    if c.keep_out_km > 0.0 and c.keep_out_km >= flyby.standoff_km:
        raise ScenarioError(f"scenario key 'safety.keep_out_km': {c.keep_out_km:g} km leaves no flyby outside it: "
                            f"it must stay below flyby.standoff_km = {flyby.standoff_km:g} km")


def _constraints(raw: dict) -> Constraints:
    out = Constraints(**_read_section(raw, "constraints"), **_read_section(raw, "safety"))
    if out.leg_time_max_h <= out.leg_time_min_h:
        raise ScenarioError("scenario key 'constraints.leg_time_max_h': must exceed leg_time_min_h")
    slack = out.initial_slide_s + out.end_slide_s + out.min_impulse_spacing_s
    if slack >= out.leg_time_min_h * 3600.0:
        raise ScenarioError("scenario keys 'constraints.initial_slide_s/end_slide_s/min_impulse_spacing_s': "
                            "together they leave no time in the shortest leg")
    return out


def _repair(raw: dict) -> RepairSettings:
    out = RepairSettings(**_read_section(raw, "repair"))
    if out.gamma_max_deg <= out.gamma_min_deg:
        raise ScenarioError("scenario key 'repair.gamma_max_deg': must exceed gamma_min_deg")
    if out.v_max_km_s <= out.v_min_km_s:
        raise ScenarioError("scenario key 'repair.v_max_km_s': must exceed v_min_km_s")
    return out


def _optimizer(raw: dict) -> OptimizerSettings:
    o = _section(raw, "optimizer")
    p = o.get("penalties", {}) or {}
    if not isinstance(p, dict):
        raise ScenarioError("scenario key 'optimizer.penalties': expected an object")
    return OptimizerSettings(penalties=Penalties(**_read_section(p, "optimizer.penalties", "optimizer.penalties")),
                             **_read_section(o, "optimizer", "optimizer"))


def scenario_from_dict(raw: Any) -> Scenario:
    if not isinstance(raw, dict):
        raise ScenarioError("scenario: expected a JSON object at the top level")
    name = raw.get("name", "unnamed")
    if not isinstance(name, str):
        raise ScenarioError("scenario key 'name': expected text")
    epoch = raw.get("epoch")
    if not isinstance(epoch, str):
        raise ScenarioError("scenario key 'epoch': expected an ISO 8601 UTC time such as 2021-07-31T20:00:00Z")
    try:
        MissionClock.from_iso(epoch)
    except ValueError as exc:
        raise ScenarioError(f"scenario key 'epoch': {exc}") from None
    fleet = _fleet(raw) if "servicers" in raw else ()
    servicer = fleet[0] if fleet else _servicer(raw)
    constraints = _constraints(raw)
    for k, sv in enumerate(fleet or (servicer,)):
        rp = kepler.perigee_radius(sv.r0, sv.v0)
        if rp < R_EARTH + constraints.perigee_alt_min_km:
            key = f"servicers[{k}]" if fleet else "servicer"
            raise ScenarioError(f"scenario key '{key}': initial perigee altitude {rp - R_EARTH:.1f} km is below "
                                f"constraints.perigee_alt_min_km = {constraints.perigee_alt_min_km}")
    targets = _targets(raw)
    flyby, constraints = _by_targets(targets, FlybySettings(**_read_section(raw, "flyby")), constraints)
    _check_keep_out(flyby, constraints)
    return Scenario(name, epoch, servicer, targets, constraints, _repair(raw), _optimizer(raw),
                    DynamicsSettings(**_read_section(raw, "dynamics")), flyby, fleet,
                    CampaignSettings(**_read_section(raw, "campaign")))


def _by_targets(targets, flyby: FlybySettings, c: Constraints):
    """The settings whose null means "by the targets" (settings.BY_TARGETS) given their values:
    the TLE values if any target is a TLE, else the element ones."""
    k = 0 if any(t.tle is not None for t in targets) else 1
    if flyby.standoff_km is None:
        flyby = replace(flyby, standoff_km=BY_TARGETS["flyby.standoff_km"][k])
    if c.keep_out_km is None:
        c = replace(c, keep_out_km=BY_TARGETS["safety.keep_out_km"][k])
    return flyby, c


def load_scenario(source) -> Scenario:
    """Load a scenario from a path, a JSON text, or an already-parsed mapping."""
    if isinstance(source, dict):
        return scenario_from_dict(source)
    path = Path(source)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise ScenarioError(f"scenario file {path}: not found") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise ScenarioError(f"scenario file {path}: cannot be read ({exc})") from None
    try:
        raw = json.loads(text)
    except json.JSONDecodeError as exc:
        raise ScenarioError(f"scenario file {path}: not valid JSON at line {exc.lineno}, column {exc.colno}: "
                            f"{exc.msg}") from None
    except RecursionError:
        raise ScenarioError(f"scenario file {path}: nested too deeply to be a scenario") from None
    return scenario_from_dict(raw)


DATA = Path(__file__).resolve().parent.parent / "data"
#: the embedded scenarios (msfi_core/data/; the TLE ones written by bench/make_scenarios.py)
BUILTIN = ("paper_example1", "paper_example2", "tle_demo", "leo_mixed_30")


def builtin_scenario(name: str) -> Scenario:
    """An embedded scenario: one of BUILTIN."""
    if name not in BUILTIN:
        raise ScenarioError(f"no built-in scenario {show(name)} ({', '.join(BUILTIN)})")
    return load_scenario(DATA / f"{name}.json")
