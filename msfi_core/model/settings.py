"""The one table of settings: every scenario key with its default, bounds and units, and the name
it has as a node parameter, a request field and a CLI flag.

The scenario loader (model/scenario.py) checks each key against its row; the dataclasses there take
their defaults from here; the CLI (cli.py) builds its override flags from the rows that name one;
the node (msfi_ros/params.py) declares a parameter for each row that names one, with the row's
default and bounds converted to SI, and converts a request back through the same rows
(msfi_ros/convert.py). A new setting is one row here (and, for a new section key, one field of
the dataclass that holds it).

Units: the file's units are the row's ``unit``; the node's are SI (:data:`UNITS` converts).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

from msfi_core.astro import dynamics
from msfi_core.astro.constants import G0, R_EARTH
from msfi_core.search.base import ALGORITHMS, DEFAULT_ALGORITHM

#: bounds on the size of one problem (the node's parameters use the same numbers)
MAX_POPULATION = 100_000
MAX_GENERATIONS = 1_000_000
MAX_TARGETS = 100
MAX_SERVICERS = 20          # servicers of one campaign (scenario key servicers)
MAX_LEG_HOURS = 240.0
MAX_SEED = 2 ** 63 - 1

#: file unit -> (to SI, from SI, SI unit). Functions rather than factors, so that a value goes
#: there and back unchanged (degrees: math.radians / math.degrees).
UNITS = {
    "deg": (math.radians, math.degrees, "rad"),
    "km": (lambda x: x * 1000.0, lambda x: x / 1000.0, "m"),
    "km/s": (lambda x: x * 1000.0, lambda x: x / 1000.0, "m/s"),
    "h": (lambda x: x * 3600.0, lambda x: x / 3600.0, "s"),
}


@dataclass(frozen=True)
class Setting:
    section: str                    # scenario section: constraints, repair, optimizer, optimizer.penalties,
                                    # servicer, dynamics, flyby, safety, campaign
    key: str                        # key in that section (file units)
    default: object                 # file units; None: not set
    doc: str
    unit: str = ""                  # file unit ("" for none); SI in the node, see UNITS
    kind: str = "float"             # float | int | bool | choice | text
    lo: float | None = None
    hi: float | None = None
    lo_open: bool = False           # lo excluded
    null: bool = False              # null allowed in the file (null_means says what it means)
    null_means: object = None       # the value a null stands for (math.inf: unbounded)
    choices: tuple = ()
    param: str | None = None        # node parameter (SI); None: not a parameter
    param_default: object = None    # the node's default when it differs from the file's (SI)
    param_null: object = None       # the parameter value that stands for the file's null (e.g. -1, 0)
    request: bool = False           # msfi_msgs/PlannerSettings has a field named as the parameter
    cli: str | None = None          # CLI flag of `msfi plan`

    @property
    def path(self) -> str:
        return f"{self.section}.{self.key}"

    def to_si(self, value):
        if value is None or self.unit not in UNITS:
            return value
        return UNITS[self.unit][0](value)

    def from_si(self, value):
        """value (SI) in the file's units, as the shortest decimal that converts back to exactly
        value: a node parameter of 105 deg (1.832595714594046 rad) is 105.0 again, not
        105.00000000000001, so the node's and the file's scenarios are the same numbers."""
        if value is None or self.unit not in UNITS:
            return value
        to, back, _ = UNITS[self.unit]
        x = back(value)
        for digits in range(1, 18):
            short = float(f"{x:.{digits}g}")
            if to(short) == value:
                return short
        return x

    @property
    def si_unit(self) -> str:
        return UNITS[self.unit][2] if self.unit in UNITS else self.unit

    def check(self, value, where: str | None = None):
        """value (file units) as the row's type, or ValueError saying why (`where` names the key)."""
        where = where or self.path
        if value is None:
            if self.null:
                return None
            raise ValueError(f"'{where}': must not be null")
        if self.kind == "bool":
            if not isinstance(value, bool):
                raise ValueError(f"'{where}': expected true or false, got {show(value)}")
            return value
        if self.kind == "text":
            if not isinstance(value, str):
                raise ValueError(f"'{where}': expected text, got {show(value)}")
            return value
        if self.kind == "choice":
            if value not in self.choices:
                raise ValueError(f"'{where}': expected {' or '.join(show(c) for c in self.choices)}, got {show(value)}")
            return value
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ValueError(f"'{where}': expected a number, got {show(value)}")
        if self.kind == "int" and not float(value).is_integer():
            raise ValueError(f"'{where}': expected a whole number, got {value}")
        if not math.isfinite(value):
            raise ValueError(f"'{where}': must be finite, got {value}")
        if self.lo is not None and (value <= self.lo if self.lo_open else value < self.lo):
            raise ValueError(f"'{where}': must be {'>' if self.lo_open else '>='} {self.lo:g}, got {value}")
        if self.hi is not None and value > self.hi:
            raise ValueError(f"'{where}': must be <= {self.hi:g}, got {value}")
        return int(value) if self.kind == "int" else float(value)


def show(value, limit: int = 60) -> str:
    """value as JSON for an error message, cut to limit characters (never echo a huge input whole)."""
    import json
    try:
        text = json.dumps(value)
    except (TypeError, ValueError, RecursionError):
        text = repr(type(value).__name__)
    return text if len(text) <= limit else text[:limit] + f"... ({len(text)} characters)"


_C, _R, _O, _P, _S, _D = "constraints", "repair", "optimizer", "optimizer.penalties", "servicer", "dynamics"
_F, _K = "flyby", "safety"

#: the defaults of the rows whose null means "by the targets" (km): (TLE targets, element targets).
#: A TLE catalogue is today's sky, flown for real: a 2 km standoff and a 1 km keep-out sphere (STK's
#: passive-safety default; why, docs/MODEL-DECISIONS.md). Element targets are the paper's scenarios:
#: its model, at the targets' centres. The node (TLE catalogues only) takes the TLE values.
BY_TARGETS = {"flyby.standoff_km": (2.0, 0.0), "safety.keep_out_km": (1.0, 0.0)}

#: the dynamics models (astro/j2.py; docs/spec/MODEL.md)
DYNAMICS = dynamics.NAMES

SETTINGS: tuple[Setting, ...] = (
    # ---- constraints (the constraint table, model/constraints.py, says how each is applied) ----
    Setting(_C, "asl_min_deg", 50.0, "Minimum sun exclusion angle at each flyby", "deg", lo=0.0, hi=180.0,
            param="asl_min", request=True, cli="--asl-min"),
    Setting(_C, "rel_vel_max_km_s", 10.5, "Maximum relative speed at each flyby; null (.inf): unbounded",
            "km/s", lo=1e-3, hi=math.inf, null=True, null_means=math.inf, param="relative_speed_max",
            request=True, cli="--rel-vel-max"),
    Setting(_C, "dv_max_m_s", 1000.0, "Maximum magnitude of one impulse", "m/s", lo=1e-3, hi=1e6,
            param="delta_v_max", request=True),
    Setting(_C, "perigee_alt_min_km", 200.0, "Minimum perigee altitude of every coast arc", "km",
            lo=-R_EARTH, hi=1e5, param="perigee_altitude_min", request=True),
    Setting(_C, "leg_time_min_h", 2.0, "Minimum duration of one inspection leg", "h", lo=0.0, lo_open=True,
            hi=MAX_LEG_HOURS, param="leg_time_min"),
    Setting(_C, "leg_time_max_h", 24.0, "Maximum duration of one inspection leg", "h", lo=0.0, lo_open=True,
            hi=MAX_LEG_HOURS, param="leg_time_max"),
    Setting(_C, "mission_time_max_h", None, "Latest last flyby, this long after the epoch: the mission ends by it "
            "(null; node: 0: none; a campaign with the duration objective bounds each servicer by the assignment's "
            "mission time, campaign.py)", "h", lo=0.0, lo_open=True, hi=MAX_TARGETS * MAX_LEG_HOURS, null=True,
            param="mission_time_max", param_null=0.0, cli="--mission-time-max"),
    Setting(_C, "initial_slide_s", 300.0, "Coast before the first impulse of a leg", "s", lo=0.0, hi=1e6,
            param="initial_slide"),
    Setting(_C, "end_slide_s", 300.0, "Coast after the second impulse of a leg", "s", lo=0.0, hi=1e6,
            param="end_slide"),
    Setting(_C, "min_impulse_spacing_s", 300.0, "Minimum time between the two impulses of a leg", "s", lo=0.0,
            hi=1e6, param="min_impulse_spacing"),
    # ---- the flyby's geometry and its safety (docs/MODEL-DECISIONS.md) ----
    Setting(_F, "standoff_km", None, "Each flyby aims at a point this far from the target, on its sunlit side "
            "(0: at the target's centre, the paper's model; null: by the targets, 2 km for TLE targets and 0 for "
            "element targets)", "km", lo=0.0, hi=100.0, null=True, param="standoff",
            param_default=1000.0 * BY_TARGETS["flyby.standoff_km"][0], request=True, cli="--standoff"),
    Setting(_K, "keep_out_km", None, "Keep-out sphere about each target: the servicer never comes closer over the "
            "mission (0: none; needs a standoff above it; null: by the targets, 1 km for TLE targets and 0 for "
            "element targets)", "km", lo=0.0, hi=100.0, null=True, param="keep_out",
            param_default=1000.0 * BY_TARGETS["safety.keep_out_km"][0], request=True, cli="--keep-out"),
    Setting(_K, "drift_horizon_h", 24.0, "Missed-burn safety: if an impulse and every later one are not executed, "
            "the free drift stays outside every target's keep-out sphere for this long (0: not checked)", "h",
            lo=0.0, hi=240.0, param="drift_horizon", cli="--drift-horizon"),
    Setting(_K, "screen_km", 5.0, "Conjunction screen of every plan against the catalogue given (the node: every "
            "TLE it holds; msfi plan --screen): approaches closer than this are listed, those inside the keep-out "
            "are violations (0: no screen)", "km", lo=0.0, hi=100.0, param="screen_distance", cli="--screen-km"),
    # ---- repair ----
    Setting(_R, "gamma_min_deg", 75.0, "IC repair: lowest flyby flight-direction angle", "deg", lo=0.0, hi=180.0,
            param="gamma_min"),
    Setting(_R, "gamma_max_deg", 105.0, "IC repair: highest flyby flight-direction angle", "deg", lo=0.0,
            hi=180.0, param="gamma_max"),
    Setting(_R, "v_min_km_s", 0.0, "IC repair: lowest flyby speed", "km/s", lo=0.0, hi=100.0,
            param="flyby_speed_min"),
    Setting(_R, "v_max_km_s", 11.2, "IC repair: highest flyby speed", "km/s", lo=0.0, lo_open=True, hi=100.0,
            param="flyby_speed_max"),
    Setting(_R, "e_max", 0.7, "IC repair: highest eccentricity of the flyby orbit", lo=0.0, hi=0.999,
            param="eccentricity_max"),
    Setting(_R, "t1_samples", 12, "TPC repair: number of first-impulse times swept (89 with t1_refine 0: the "
            "paper's plain sweep)", kind="int", lo=2, hi=10000, param="t1_samples"),
    Setting(_R, "t1_refine", 6, "TPC repair: first-impulse times tried by parabolic steps around each of the two "
            "best local minima of the t1 sweep (0: the sweep alone, the paper's)", kind="int", lo=0, hi=100,
            param="t1_refine"),
    Setting(_R, "final_arc_s", 300.0, "TPC repair: coast from the second impulse to the flyby", "s", lo=0.0,
            lo_open=True, hi=1e6, param="final_arc"),
    Setting(_R, "angle_search", True, "IC repair moves to the nearest flight-direction angle whose speed set is "
            "not empty (false: the paper's repair, the gene's angle only; the paper's scenario files pin false)",
            kind="bool", param="angle_search", cli="--angle-search"),
    # ---- optimiser ----
    Setting(_O, "algorithm", DEFAULT_ALGORITHM, "Optimiser: " + "; ".join(f"{k}: {v[1]}" for k, v in
            ALGORITHMS.items()), kind="choice", choices=tuple(ALGORITHMS), param="algorithm",
            request=True, cli="--algorithm"),
    Setting(_O, "method", "repair", "Method of hega: repair (with constraint repair) or nonrepair (penalties "
            "only)", kind="choice", choices=("repair", "nonrepair"), param="method", request=True, cli="--method"),
    Setting(_O, "population", 600, "GA population size", kind="int", lo=4, hi=MAX_POPULATION, param="population",
            request=True, cli="--population"),
    Setting(_O, "generations", 700, "GA generations", kind="int", lo=1, hi=MAX_GENERATIONS, param="generations",
            request=True, cli="--generations"),
    Setting(_O, "seed", None, "Random seed; null (node: < 0): a fresh seed per request, recorded in the plan",
            kind="int", lo=0, hi=MAX_SEED, null=True, cli="--seed", param="seed", param_null=-1, request=True),
    Setting(_O, "time_limit_s", None, "Wall-time limit of one run; null (node: 0): none", "s", lo=0.0,
            lo_open=True, hi=1e7, null=True, cli="--time-limit", param="time_limit", param_null=0.0, request=True),
    Setting(_O, "skip_impossible", False, "Plan without the targets that no plan can visit (the pre-check names "
            "them and why; false: answer at once that no feasible plan exists)", kind="bool",
            param="skip_impossible_targets", cli="--skip-impossible"),
    Setting(_O, "beam_width", 30, "Decomposition search (beam, memetic): partial missions kept per leg", kind="int",
            lo=1, hi=10000, param="beam_width"),
    Setting(_O, "p_crossover", 0.8, "Crossover probability", lo=0.0, hi=1.0, param="p_crossover"),
    Setting(_O, "p_mutation", 0.7, "Mutation probability", lo=0.0, hi=1.0, param="p_mutation"),
    Setting(_O, "tournament", 3, "Tournament size", kind="int", lo=1, hi=100, param="tournament"),
    Setting(_O, "elite", 0, "Elite size; 0: 2 % of the population, at least 1", kind="int", lo=0,
            hi=MAX_POPULATION),
    Setting(_O, "lamarckian", False, "Write repaired schemes back into the chromosome", kind="bool"),
    Setting(_O, "rev_window", 1, "Lambert revolution margin (docs/MODEL-DECISIONS.md)", kind="int", lo=0, hi=50),
    Setting(_P, "dv", 1e6, "Penalty factor of the impulse cap [per m/s]", lo=0.0, hi=1e15, param="penalty_dv"),
    Setting(_P, "perigee", 1e5, "Penalty factor of the perigee bound [per m]", lo=0.0, hi=1e15,
            param="penalty_perigee"),
    Setting(_P, "asl", 1e7, "Penalty factor of the sun exclusion angle [per rad]", lo=0.0, hi=1e15,
            param="penalty_asl"),
    Setting(_P, "rel_vel", 1e4, "Penalty factor of the relative speed bound [per m/s]", lo=0.0, hi=1e15,
            param="penalty_rel_vel"),
    Setting(_P, "flyby_distance", 1e5, "Penalty factor of the keep-out bound on a flyby's closest approach [per m]",
            lo=0.0, hi=1e15, param="penalty_flyby_distance"),
    # ---- dynamics ----
    Setting(_D, "model", None, "Dynamics of the servicer and of element targets: two_body (the paper's), j2 "
            "(two-body + J2: the search's reference plane precesses, every leg of the plan is corrected to hit its "
            "target under J2, and verified so) or full (after the J2 correction every leg re-solved in EGM2008 "
            "gravity, drag, SRP and the Sun and Moon, checked and verified there; TLE targets only); null (node: "
            "\"\"): full if every target is a TLE, j2 if some are, else two_body. TLE targets always move by SGP4", kind="choice", choices=DYNAMICS, null=True, param="dynamics",
            param_null="", request=True, cli="--dynamics"),
    Setting(_D, "j2_margin_asl_deg", 0.2, "j2 model: the search holds the sun exclusion angle this far above its "
            "bound, since the J2 correction moves each flyby's ASL (0.15-0.17 deg measured lost on an SSO "
            "catalogue; docs/MODEL-DECISIONS.md); the corrected plan is checked against the bound itself", "deg",
            lo=0.0, hi=30.0, param="j2_margin_asl"),
    Setting(_D, "j2_margin_rel_vel_km_s", 0.0, "j2 model: the search holds the relative speed this far below its "
            "bound; checked against the bound itself after correction (0: 0.05 km/s left example 2's targets 1, 2 "
            "without a feasible plan, their crossings sit at 10.38-10.50 km/s)", "km/s", lo=0.0, hi=5.0,
            param="j2_margin_relative_speed"),
    Setting(_D, "j2_margin_perigee_km", None, "j2 model: the search holds the two-body perigee this far above "
            "its bound; checked against the bound itself after correction. null (node: -1): by the servicer "
            "plane's inclination i, 25 + 100 x max(0, 8 cos^2 i - 2) / 6 km (25 km from 60 deg up, 124 km near "
            "the equator: the J2 drift the search's legs leave to the correction; docs/MODEL-DECISIONS.md)", "km",
            lo=0.0, hi=2000.0, null=True, param="j2_margin_perigee", param_null=-1.0),
    Setting(_D, "j2_search_rate", False, "j2 model: the search's two-body legs run at J2's along-track rate "
            "(two-body with mu s^2 from (r, s v), s calibrated on the initial orbit over a day: 1.007 at 28.5 deg, "
            "1.0007 polar, astro/j2.py along_track_rate), so that the correction starts from legs J2 keeps in "
            "phase; off (the default until it is measured on the catalogues): plain two-body in the precessing "
            "frame (32 deg behind J2 over 20 h at 28.5 deg, 400 km)", kind="bool"),
    Setting(_D, "gravity_degree", 40, "full model: the degree of the EGM2008 gravity field (astro/full.py)",
            kind="int", lo=2, hi=360, param="gravity_degree", request=True, cli="--gravity-degree"),
    Setting(_D, "gravity_order", 40, "full model: the order of the EGM2008 gravity field (at most the degree)",
            kind="int", lo=0, hi=360, param="gravity_order", request=True, cli="--gravity-order"),
    # ---- servicer (the node's defaults when a request gives 0) ----
    Setting(_S, "mass_kg", 2000.0, "Servicer initial mass (node: when the request gives 0)", "kg", lo=0.0,
            lo_open=True, hi=1e9, param="mass"),
    Setting(_S, "isp_s", 290.82, "Engine specific impulse (node: when the request gives 0)", "s", lo=0.0,
            lo_open=True, hi=1e5, param="specific_impulse"),
    Setting(_S, "g0_m_s2", G0, "g0 of the propellant formula", "m/s^2", lo=0.0, lo_open=True, hi=100.0,
            param="standard_gravity"),
    Setting(_S, "drag_area_m2", 2.0, "full model: the servicer's drag area (Harris-Priester drag; 0: no drag)",
            "m^2", lo=0.0, hi=1e4, param="drag_area", request=True, cli="--drag-area"),
    Setting(_S, "cd", 2.2, "full model: the servicer's drag coefficient", lo=0.0, lo_open=True, hi=10.0,
            param="drag_coefficient", request=True, cli="--cd"),
    Setting(_S, "srp_area_m2", 2.0, "full model: the servicer's area to the Sun (SRP with a conical Earth shadow; "
            "0: none)", "m^2", lo=0.0, hi=1e4, param="srp_area", request=True, cli="--srp-area"),
    Setting(_S, "cr", 1.3, "full model: the servicer's reflectivity coefficient (SRP)", lo=0.0, hi=2.0,
            param="reflectivity", request=True, cli="--cr"),
    Setting(_S, "dv_budget_m_s", None, "The servicer's dv budget: its plan's total dv may not exceed it (a "
            "campaign's per-servicer constraint, model/constraints.py MISSION servicer_dv_budget); null: none",
            "m/s", lo=0.0, lo_open=True, hi=1e6, null=True, null_means=None),
    # ---- campaign: several servicers (scenario key servicers; campaign.py) ----
    Setting("campaign", "objective", "total_dv", "What a campaign of several servicers minimises: total_dv (the sum "
            "over servicers), duration (the last flyby of any servicer) or max_dv (the largest per-servicer dv)",
            kind="choice", choices=("total_dv", "duration", "max_dv"), param="campaign_objective", request=True),
    Setting("campaign", "assign_width", 12, "The campaign beam (search/assign.py): partial campaigns kept per leg "
            "while the targets are shared among the servicers", kind="int", lo=1, hi=1000, param="campaign_assign_width"),
    Setting("campaign", "assign_ga", False, "The campaign GA (search/campaign_ga.py: a servicer gene per target) "
            "after the campaign beam, in a time share of its own (half the beam's); false: the beam's assignment "
            "alone (measured better: docs/RESULTS.md)", kind="bool", param="campaign_assign_ga"),
    Setting("campaign", "assign_exact", False, "The exact assignment step (search/partition.py, scipy's milp): the "
            "best combination of one chain per servicer among those the campaign beam flew; false: the beam's best "
            "campaign (it bettered the beam in none of the measured runs: docs/RESULTS.md)", kind="bool",
            param="campaign_assign_exact"),
)

BY_PATH = {s.path: s for s in SETTINGS}
BY_PARAM = {s.param: s for s in SETTINGS if s.param}


def param_default(s: Setting):
    """A setting's default as a node parameter (SI; param_null for a null default)."""
    if s.param_default is not None:
        return s.param_default
    if s.default is None:
        return s.param_null
    return s.to_si(s.default)


def param_range(s: Setting):
    """A numeric setting's (from, to) as a node parameter (SI, closed), or None."""
    if s.kind not in ("int", "float"):
        return None
    lo, hi = s.to_si(s.lo), s.to_si(s.hi)
    if s.param_null is not None and (lo is None or s.param_null < lo):
        lo = s.param_null
    return (lo, hi)


def from_param(s: Setting, value):
    """A node parameter's (or request field's) value in the scenario's units (None for param_null)."""
    if s.param_null is not None and (value == s.param_null or (s.kind == "int" and value < 0 <= s.lo)):
        return None
    if s.null and isinstance(value, float) and math.isinf(value):
        return None
    return s.from_si(value)


def setting(path: str) -> Setting:
    return BY_PATH[path]


def default(path: str):
    return BY_PATH[path].default


def section(name: str) -> tuple[Setting, ...]:
    return tuple(s for s in SETTINGS if s.section == name)
