"""The compiled leg kernel's arrays, declared once by name: its parameter vector (``prm``), its
output row (one per individual) and its scratch buffer. The compiled code (model/legs.py,
model/repair.py) indexes them through the constants made here, so a new entry is one row.

- :data:`PARAMS`: (name, meaning, value for a problem). ``pack(problem)`` builds the vector; the
  constant ``P_<NAME>`` is its index. Values in the kernel's units (km, km/s, s, rad).
- :data:`OUTPUTS`: (name, width, meaning) of a leg's result row; ``O_<NAME>`` is its first column.
- :data:`SCRATCH`: (name, width) of the per-individual scratch buffer; ``S_<NAME>`` its offset.

The two tuning knobs of the leg evaluation are named here too (:data:`REV_CAP`, :data:`WARM_START`).
"""
from __future__ import annotations

import math

import numpy as np

from msfi_core.astro import dynamics
from msfi_core.astro.constants import MU_EARTH, R_EARTH
from msfi_core.model import constraints

#: most revolutions of a Lambert branch considered by the TPC sweep
REV_CAP = 60
#: the TPC sweep starts each Lambert branch (and the propagation to t1) from the previous t1's
#: roots (1) or cold (0: the reference, the same results to the iterations' tolerance, slower)
WARM_START = 1.0


def _c(name):
    return lambda pb: getattr(pb.scenario.constraints, name)


def _r(name):
    return lambda pb: getattr(pb.scenario.repair, name)


def _in_j2(pb) -> bool:
    """Whether the problem's plans are corrected after the search (the j2 model): the search then
    holds the dynamics section's margins."""
    return dynamics.model(getattr(pb, "dynamics", dynamics.TWO_BODY.name)).corrected


def _j2(pb, name):
    """A search margin of the dynamics section, in the j2 model only (0 in two-body: the paper's bounds)."""
    return getattr(pb.scenario.dynamics, name) if _in_j2(pb) else 0.0


def _pen(name):
    return lambda pb: getattr(pb.scenario.optimizer.penalties, name)


PARAMS = (
    ("MU", "gravitational parameter [km^3/s^2]", lambda pb: MU_EARTH),
    ("IST", "initial slide: coast before the first impulse [s]", _c("initial_slide_s")),
    ("EST", "end slide: coast after the second impulse [s]", _c("end_slide_s")),
    ("MSTI", "minimum spacing of the two impulses [s]", _c("min_impulse_spacing_s")),
    ("DVMAX", "impulse cap [km/s]", lambda pb: pb.scenario.constraints.dv_max_m_s / 1000.0),
    ("RELMAX", "relative speed bound [km/s] (inf: none; j2: lowered by dynamics.j2_margin_rel_vel_km_s)",
     lambda pb: pb.scenario.constraints.rel_vel_max_km_s - _j2(pb, "j2_margin_rel_vel_km_s")),
    ("ASLMIN", "sun exclusion angle bound [rad] (j2: raised by dynamics.j2_margin_asl_deg)",
     lambda pb: math.radians(pb.scenario.constraints.asl_min_deg + _j2(pb, "j2_margin_asl_deg"))),
    ("RPMIN", "perigee radius bound [km] (j2: raised by j2_perigee_margin_km)",
     lambda pb: R_EARTH + pb.scenario.constraints.perigee_alt_min_km + j2_perigee_margin_km(pb)),
    ("GMIN", "IC repair: lowest flight-direction angle [rad]", lambda pb: math.radians(pb.scenario.repair.gamma_min_deg)),
    ("GMAX", "IC repair: highest flight-direction angle [rad]", lambda pb: math.radians(pb.scenario.repair.gamma_max_deg)),
    ("VMIN", "IC repair: lowest flyby speed [km/s]", _r("v_min_km_s")),
    ("VMAX", "IC repair: highest flyby speed [km/s]", _r("v_max_km_s")),
    ("EMAX", "IC repair: highest flyby-orbit eccentricity", _r("e_max")),
    ("NT1", "TPC repair: first-impulse times swept", _r("t1_samples")),
    ("FINAL", "TPC repair: coast from the second impulse to the flyby [s]", _r("final_arc_s")),
    ("REVWIN", "Lambert revolution margin", lambda pb: pb.scenario.optimizer.rev_window),
    ("PEN_DV", "penalty factor of the impulse cap [per m/s]", _pen("dv")),
    ("PEN_REL", "penalty factor of the relative speed bound [per m/s]", _pen("rel_vel")),
    ("PEN_ASL", "penalty factor of the sun exclusion angle [per rad]", _pen("asl")),
    ("PEN_RP", "penalty factor of the perigee bound [per m]", _pen("perigee")),
    ("M0", "servicer initial mass [kg]", lambda pb: pb.scenario.servicer.mass_kg),
    ("VEXH", "exhaust speed Isp g0 [m/s]", lambda pb: pb.scenario.servicer.isp_s * pb.scenario.servicer.g0_m_s2),
    ("REPAIR", "1: repair method, 0: nonrepair", lambda pb: 1.0 if pb.repairs else 0.0),
    ("REVCAP", "most Lambert revolutions (REV_CAP)", lambda pb: REV_CAP),
    ("WARM", "warm-started TPC sweep (WARM_START)", lambda pb: WARM_START),
    ("ANGLE", "1: IC repair searches the angle", lambda pb: 1.0 if pb.scenario.repair.angle_search else 0.0),
    ("T1REFINE", "TPC repair: parabolic-step evaluations per local minimum of the t1 sweep", _r("t1_refine")),
    ("STANDOFF", "the flyby's aim point from its target [km] (model/standoff.py)",
     lambda pb: pb.scenario.flyby.standoff_km),
    # the keep-out alone: holding it at 0.9 x the standoff instead (each flyby at the standoff to 10 %)
    # cost 60-92 % more dv on a near-coplanar catalogue (bench/safety.py part (b), docs/MODEL-DECISIONS.md)
    ("FDMIN", "the flyby's closest approach bound [km]: the keep-out", _c("keep_out_km")),
    ("PEN_FD", "penalty factor of the flyby distance bound [per m]", _pen("flyby_distance")),
)
N_PARAMS = len(PARAMS)
(P_MU, P_IST, P_EST, P_MSTI, P_DVMAX, P_RELMAX, P_ASLMIN, P_RPMIN, P_GMIN, P_GMAX, P_VMIN, P_VMAX,
 P_EMAX, P_NT1, P_FINAL, P_REVWIN, P_PEN_DV, P_PEN_REL, P_PEN_ASL, P_PEN_RP, P_M0, P_VEXH, P_REPAIR,
 P_REVCAP, P_WARM, P_ANGLE, P_T1REFINE, P_STANDOFF, P_FDMIN, P_PEN_FD) = range(N_PARAMS)


#: in the j2 model the search keeps the two-body perigee at least this far above the bound: the
#: osculating perigee of a J2 orbit, which the correction and the verifier check, swings by 13-32 km
#: over one LEO orbit (docs/MODEL-DECISIONS.md), so a transfer at the bound could break it once corrected
J2_PERIGEE_MARGIN_KM = 25.0
#: and this much more for an equatorial servicer plane (the default, dynamics.j2_margin_perigee_km
#: null): the search's frame turns at the J2 node rate but its two-body legs miss J2's drift in
#: argument of latitude, whose rate goes as 8 cos^2 i - 2 (largest, 6, at i = 0; negative from 60 deg);
#: the correction of those legs lowered perigees by up to 132 km at 3 deg and 159 km at 28.5 deg,
#: 5-22 km at 50-70 deg, 23-42 km for polar and SSO planes (bench/catalogues.py's catalogues)
J2_PERIGEE_MARGIN_EQUATOR_KM = 100.0


def j2_perigee_margin_km(pb) -> float:
    """How far above the perigee bound the search keeps its two-body transfers (0 in two-body):
    dynamics.j2_margin_perigee_km, or, when that is null, J2_PERIGEE_MARGIN_KM plus
    J2_PERIGEE_MARGIN_EQUATOR_KM x max(0, 8 cos^2 i - 2) / 6 for the servicer plane's inclination i
    (25 km from 60 deg up, 40 km at 53 deg, 96 km at 28.5 deg, 124 km at 3 deg)."""
    if not _in_j2(pb):
        return 0.0
    fixed = pb.scenario.dynamics.j2_margin_perigee_km
    if fixed is not None:
        return float(fixed)
    cos_i = float(np.dot(pb.normal, pb.pole) / np.linalg.norm(pb.pole))
    return J2_PERIGEE_MARGIN_KM + J2_PERIGEE_MARGIN_EQUATOR_KM * max(0.0, 8.0 * cos_i * cos_i - 2.0) / 6.0


def search_bounds(prm: np.ndarray) -> np.ndarray:
    """prm with every bound tightened by its constraint's search margin (model/constraints.py
    ``search_margin``; a parameter shared by two rows, as the impulse cap, once; a floor of 0 stays)."""
    out = prm.copy()
    done = set()
    for j, c in enumerate(constraints.BOUNDED):
        k = int(CON_BOUND[j])
        if c.sense == "min" and out[k] == 0.0:
            continue                      # a floor of 0 on a distance or an angle: nothing is below it
        if k not in done:
            out[k] -= CON_SENSE[j] * c.search_margin
            done.add(k)
    return out


#: the parameters that are speeds: s times the real ones in a search at J2's along-track rate (the
#: problem's speed s, dynamics.j2_search_rate), and MU s^2
SPEED_PARAMS = ("DVMAX", "RELMAX", "VMIN", "VMAX", "VEXH")


def pack(problem) -> np.ndarray:
    """The kernel's parameter vector for a problem (model.problem.Problem), its speeds in the search's
    units (SPEED_PARAMS)."""
    prm = np.array([float(value(problem)) for _, _, value in PARAMS])
    s = float(getattr(problem, "speed", 1.0))
    if s != 1.0:
        names = [name for name, _, _ in PARAMS]
        for name in SPEED_PARAMS:
            prm[names.index(name)] *= s
        prm[P_MU] *= s * s
    return prm


def ic_vector(*, mu=MU_EARTH, rel_max=10.5, asl_min=math.radians(50.0), e_max=0.7, rp_min=R_EARTH + 200.0,
              v_min=0.0, v_max=11.2, standoff=0.0, fd_min=0.0) -> np.ndarray:
    """A parameter vector holding only the IC repair bounds (for calling the repair sets directly)."""
    prm = np.zeros(N_PARAMS)
    prm[P_MU], prm[P_RELMAX], prm[P_ASLMIN], prm[P_EMAX] = mu, rel_max, asl_min, e_max
    prm[P_RPMIN], prm[P_VMIN], prm[P_VMAX] = rp_min, v_min, v_max
    prm[P_STANDOFF], prm[P_FDMIN] = standoff, fd_min
    return prm


def _offsets(rows):
    out, k = {}, 0
    for name, width, *_ in rows:
        out[name] = k
        k += width
    return out, k


OUTPUTS = (
    ("DV1", 3, "first impulse [km/s]"),
    ("DV2", 3, "second impulse [km/s]"),
    ("T1", 1, "first impulse time [s]"),
    ("T2", 1, "second impulse time [s]"),
    ("VFLY", 3, "servicer velocity at the flyby [km/s]"),
    ("CON", constraints.N_CON, "the value of each bounded constraint, model/constraints.py BOUNDED order, "
                               "kernel units (impulses km/s, relative speed km/s, ASL rad, perigee radius km: "
                               "the lowest of the leg's arcs after each impulse)"),
    ("RP_FIRST", 1, "perigee radius of the arc before the first impulse [km]"),
    ("PEN", 1, "penalty (SI)"),
    ("BITS", 1, "violation bits (model/constraints.py)"),
    ("STATUS", 1, "LEG_OK, LEG_FAILED or LEG_SKIPPED"),
    ("REPAIRED", 1, "1: the leg was repaired"),
    ("GENES", 4, "the repaired scheme as genes dv1, theta1, tau1, tau2 (NaN: not repaired)"),
)
_O, N_OUT = _offsets(OUTPUTS)
(O_DV1, O_DV2, O_T1, O_T2, O_VFLY, O_CON, O_RP_FIRST, O_PEN, O_BITS, O_STATUS, O_REPAIRED,
 O_GENES) = (_O[name] for name, _, _ in OUTPUTS)
#: the value columns of the bounded constraints, as offsets from O_CON
C_DV1, C_DV2, C_REL, C_ASL, C_RP, C_FD = (constraints.column(n) for n in ("impulse_1", "impulse_2",
                                                                           "relative_velocity", "asl", "perigee",
                                                                           "flyby_distance"))

#: the constraint table as the kernel's constant arrays (model/legs.py ``_penalty`` loops over them):
#: per value column, the parameter of its bound and of its penalty factor, its sense (+1: value <=
#: bound, -1: value >= bound), SI per kernel unit and violation bit
_P = {name: k for k, (name, _, _) in enumerate(PARAMS)}
CON_BOUND = np.array([_P[c.kernel_bound] for c in constraints.BOUNDED], dtype=np.int64)
CON_PENALTY = np.array([_P[c.kernel_penalty] for c in constraints.BOUNDED], dtype=np.int64)
CON_SENSE = np.array([1.0 if c.sense == "max" else -1.0 for c in constraints.BOUNDED])
CON_SI = np.array([c.kernel_si for c in constraints.BOUNDED])
CON_BIT = np.array([c.bit for c in constraints.BOUNDED], dtype=np.int64)

#: the TPC sweep's kept transfer (model/legs.py tpc_sweep), a record of the scratch buffer; K_<NAME>
#: is its offset
SWEEP = (("COST", 1), ("T1", 1), ("PEN", 1), ("BITS", 1), ("CON", constraints.N_CON), ("DV1", 3), ("DV2", 3))
_K, N_SWEEP = _offsets(SWEEP)
K_COST, K_T1, K_PEN, K_BITS, K_CON, K_DV1, K_DV2 = (_K[n] for n, _ in SWEEP)
assert K_DV2 == K_DV1 + 3          # dv1, dv2 read as one slice of 6

SCRATCH = (("W", 18), ("R1", 3), ("V1", 3), ("R2", 3), ("V2", 3), ("VDEP", 3), ("VARR", 3), ("X", 3),
           ("Y", 3), ("VNEW", 3), ("SWEEP", N_SWEEP))
_S, N_SCRATCH = _offsets(SCRATCH)
(S_W, S_R1, S_V1, S_R2, S_V2, S_VDEP, S_VARR, S_X, S_Y, S_VNEW, S_SWEEP) = (_S[n] for n, _ in SCRATCH)


_COLUMNS = {name: (_O[name] if w == 1 else slice(_O[name], _O[name] + w)) for name, w, _ in OUTPUTS}


def output(out: np.ndarray, name: str) -> np.ndarray:
    """The column(s) `name` of a (P, N_OUT) output array: (P,) for width 1, else (P, width)."""
    return out[:, _COLUMNS[name]]
