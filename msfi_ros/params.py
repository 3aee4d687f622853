"""The planner node's parameters: one table of name, default, description and range, from which
the node declares them and config/planner.yaml is written (scripts/write-params-yaml). SI units.
"""
from __future__ import annotations

import math

from msfi_core.astro.constants import G0
from msfi_core.model.scenario import MAX_GENERATIONS, MAX_POPULATION, MAX_TARGETS

# name: (default, description, (from, to) or None)
PARAMETERS = {
    # optimiser
    "method": ("repair", "Optimisation method: repair (HEGA with constraint repair) or nonrepair (penalties only)", None),
    "population": (600, "GA population size", (4, MAX_POPULATION)),
    "generations": (700, "GA generations", (1, MAX_GENERATIONS)),
    "seed": (-1, "Random seed; < 0: a fresh seed per request (recorded in the run's log)", (-1, 2 ** 62)),
    "time_limit": (0.0, "Wall-time limit of one run [s]; 0: none", (0.0, 1e7)),
    "runs": (1, "Independent runs per request, the best is kept", (1, 1000)),
    "workers": (0, "Processes for independent runs; 0: one per core", (0, 256)),
    "p_crossover": (0.8, "Crossover probability", (0.0, 1.0)),
    "p_mutation": (0.7, "Mutation probability", (0.0, 1.0)),
    "tournament": (3, "Tournament size", (1, 100)),
    "penalty_dv": (1e6, "Penalty factor of the impulse cap [per m/s]", (0.0, 1e15)),
    "penalty_perigee": (1e5, "Penalty factor of the perigee bound [per m]", (0.0, 1e15)),
    "penalty_asl": (1e7, "Penalty factor of the sun exclusion angle [per rad]", (0.0, 1e15)),
    "penalty_rel_vel": (1e4, "Penalty factor of the relative speed bound [per m/s]", (0.0, 1e15)),
    # constraints
    "asl_min": (math.radians(50.0), "Minimum sun exclusion angle at each flyby [rad]", (0.0, math.pi)),
    "relative_speed_max": (10500.0, "Maximum relative speed at each flyby [m/s]; .inf: unbounded", (1.0, math.inf)),
    "delta_v_max": (1000.0, "Maximum magnitude of one impulse [m/s]", (1e-3, 1e6)),
    "perigee_altitude_min": (200000.0, "Minimum perigee altitude of every coast arc [m]", (-6.0e6, 1e8)),
    "leg_time_min": (7200.0, "Minimum duration of one inspection leg [s]", (1.0, 1e7)),
    "leg_time_max": (86400.0, "Maximum duration of one inspection leg [s]", (1.0, 1e7)),
    "initial_slide": (300.0, "Coast before the first impulse of a leg [s]", (0.0, 1e6)),
    "end_slide": (300.0, "Coast after the second impulse of a leg [s]", (0.0, 1e6)),
    "min_impulse_spacing": (300.0, "Minimum time between the two impulses of a leg [s]", (0.0, 1e6)),
    # repair
    "gamma_min": (math.radians(75.0), "IC repair: lowest flyby flight-direction angle [rad]", (0.0, math.pi)),
    "gamma_max": (math.radians(105.0), "IC repair: highest flyby flight-direction angle [rad]", (0.0, math.pi)),
    "flyby_speed_min": (0.0, "IC repair: lowest flyby speed [m/s]", (0.0, 1e5)),
    "flyby_speed_max": (11200.0, "IC repair: highest flyby speed [m/s]", (1.0, 1e5)),
    "eccentricity_max": (0.7, "IC repair: highest eccentricity of the flyby orbit", (0.0, 0.999)),
    "t1_samples": (89, "TPC repair: number of first-impulse times swept", (2, 10000)),
    "final_arc": (300.0, "TPC repair: coast from the second impulse to the flyby [s]", (1.0, 1e6)),
    "angle_search": (True, "IC repair moves to the nearest flight-direction angle whose speed set is not empty (false: the paper's repair, the gene's angle only)", None),
    # servicer defaults
    "mass": (2000.0, "Servicer initial mass when the request gives 0 [kg]", (1e-3, 1e9)),
    "specific_impulse": (290.82, "Engine specific impulse when the request gives 0 [s]", (1e-3, 1e5)),
    "standard_gravity": (G0, "g0 of the propellant formula [m/s^2]", (1e-3, 100.0)),
    # node
    "record_directory": ("~/.ros/msfi_runs", "Directory of the MCAP file written for every plan request (not empty)", None),
    "trajectory_step": (60.0, "Time step of the published trajectory samples [s]", (1.0, 3600.0)),
    "service_deadline": (600.0, "Wall-time deadline of a plan_inspection service call [s]: the best plan so far is returned then (the action has cancel instead)", (1.0, 1e6)),
    "max_plan_time": (3600.0, "Requests whose estimated run time exceeds this are refused with INVALID_REQUEST and the estimate [s]", (1.0, 1e7)),
    "max_targets": (50, "Most targets in one request (an empty target_ids means the whole catalogue, which must not be larger)", (1, MAX_TARGETS)),
    "portable_kernels": (True, "Compile the optimiser's kernels for a generic x86-64/aarch64 CPU (NUMBA_CPU_NAME=generic, about 5 % slower) so that a seed gives the same plan on every machine; recorded in the run log", None),
}

#: conservative leg evaluations per second on 2 cores (bench/optimizer.py: about 4,900 repair and
#: 74,000 nonrepair 9-leg individuals per second on random populations; the angle search repairs
#: more legs and about halves the repair rate), for the up-front cost estimate of a request
LEG_RATE = {"repair": 15_000.0, "nonrepair": 400_000.0}


def estimate_seconds(method: str, population: int, generations: int, runs: int, targets: int,
                     time_limit: float | None) -> float:
    """Rough wall time of a request (s): every run evaluates (generations + 1) populations of
    `targets` legs, or stops at the first generation end past its time limit."""
    generation = population * targets / LEG_RATE.get(method, LEG_RATE["repair"])
    run = (generations + 1) * generation
    if time_limit:
        run = min(run, time_limit + generation)
    return runs * run


def yaml_text() -> str:
    """config/planner.yaml as generated from PARAMETERS."""
    lines = ["# Default parameters of the msfi_planner node, generated from msfi_ros/params.py",
             "# (scripts/write-params-yaml). Installed to share/msfi_ros/config/planner.yaml.",
             "msfi_planner:", "  ros__parameters:"]
    for name, (default, desc, _) in PARAMETERS.items():
        if isinstance(default, str):
            value = f'"{default}"'
        elif isinstance(default, float) and math.isinf(default):
            value = ".inf"
        else:
            value = repr(default)
        lines.append(f"    {name}: {value}  # {desc}")
    return "\n".join(lines) + "\n"


if __name__ == "__main__":
    print(yaml_text(), end="")
