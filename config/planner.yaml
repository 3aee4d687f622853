# Default parameters of the msfi_planner node, generated from msfi_ros/params.py
# (scripts/write-params-yaml). Installed to share/msfi_ros/config/planner.yaml.
msfi_planner:
  ros__parameters:
    asl_min: 0.8726646259971648  # Minimum sun exclusion angle at each flyby [rad]
    relative_speed_max: 10500.0  # Maximum relative speed at each flyby; null (.inf): unbounded [m/s]
    delta_v_max: 1000.0  # Maximum magnitude of one impulse [m/s]
    perigee_altitude_min: 200000.0  # Minimum perigee altitude of every coast arc [m]
    leg_time_min: 7200.0  # Minimum duration of one inspection leg [s]
    leg_time_max: 86400.0  # Maximum duration of one inspection leg [s]
    mission_time_max: 0.0  # Latest last flyby, this long after the epoch: the mission ends by it (null; node: 0: none; a campaign with the duration objective bounds each servicer by the assignment's mission time, campaign.py) [s]
    initial_slide: 300.0  # Coast before the first impulse of a leg [s]
    end_slide: 300.0  # Coast after the second impulse of a leg [s]
    min_impulse_spacing: 300.0  # Minimum time between the two impulses of a leg [s]
    standoff: 2000.0  # Each flyby aims at a point this far from the target, on its sunlit side (0: at the target's centre, the paper's model; null: by the targets, 2 km for TLE targets and 0 for element targets) [m]
    keep_out: 1000.0  # Keep-out sphere about each target: the servicer never comes closer over the mission (0: none; needs a standoff above it; null: by the targets, 1 km for TLE targets and 0 for element targets) [m]
    drift_horizon: 86400.0  # Missed-burn safety: if an impulse and every later one are not executed, the free drift stays outside every target's keep-out sphere for this long (0: not checked) [s]
    screen_distance: 5000.0  # Conjunction screen of every plan against the catalogue given (the node: every TLE it holds; msfi plan --screen): approaches closer than this are listed, those inside the keep-out are violations (0: no screen) [m]
    gamma_min: 1.3089969389957472  # IC repair: lowest flyby flight-direction angle [rad]
    gamma_max: 1.8325957145940461  # IC repair: highest flyby flight-direction angle [rad]
    flyby_speed_min: 0.0  # IC repair: lowest flyby speed [m/s]
    flyby_speed_max: 11200.0  # IC repair: highest flyby speed [m/s]
    eccentricity_max: 0.7  # IC repair: highest eccentricity of the flyby orbit
    t1_samples: 12  # TPC repair: number of first-impulse times swept (89 with t1_refine 0: the paper's plain sweep)
    t1_refine: 6  # TPC repair: first-impulse times tried by parabolic steps around each of the two best local minima of the t1 sweep (0: the sweep alone, the paper's)
    final_arc: 300.0  # TPC repair: coast from the second impulse to the flyby [s]
    angle_search: True  # IC repair moves to the nearest flight-direction angle whose speed set is not empty (false: the paper's repair, the gene's angle only; the paper's scenario files pin false)
    algorithm: "memetic"  # Optimiser: hega: the paper's hybrid-encoding GA (method repair or nonrepair); memetic: HEGA seeded from the decomposition search, its best polished; beam: decomposition: beam search over orders, leg by leg, then the polish
    method: "repair"  # Method of hega: repair (with constraint repair) or nonrepair (penalties only)
    population: 600  # GA population size
    generations: 700  # GA generations
    seed: -1  # Random seed; null (node: < 0): a fresh seed per request, recorded in the plan
    time_limit: 0.0  # Wall-time limit of one run; null (node: 0): none [s]
    skip_impossible_targets: False  # Plan without the targets that no plan can visit (the pre-check names them and why; false: answer at once that no feasible plan exists)
    beam_width: 30  # Decomposition search (beam, memetic): partial missions kept per leg
    p_crossover: 0.8  # Crossover probability
    p_mutation: 0.7  # Mutation probability
    tournament: 3  # Tournament size
    penalty_dv: 1000000.0  # Penalty factor of the impulse cap [per m/s]
    penalty_perigee: 100000.0  # Penalty factor of the perigee bound [per m]
    penalty_asl: 10000000.0  # Penalty factor of the sun exclusion angle [per rad]
    penalty_rel_vel: 10000.0  # Penalty factor of the relative speed bound [per m/s]
    penalty_flyby_distance: 100000.0  # Penalty factor of the keep-out bound on a flyby's closest approach [per m]
    dynamics: ""  # Dynamics of the servicer and of element targets: two_body (the paper's), j2 (two-body + J2: the search's reference plane precesses, every leg of the plan is corrected to hit its target under J2, and verified so) or full (after the J2 correction every leg re-solved in EGM2008 gravity, drag, SRP and the Sun and Moon, checked and verified there; TLE targets only); null (node: ""): full if every target is a TLE, j2 if some are, else two_body. TLE targets always move by SGP4
    j2_margin_asl: 0.003490658503988659  # j2 model: the search holds the sun exclusion angle this far above its bound, since the J2 correction moves each flyby's ASL (0.15-0.17 deg measured lost on an SSO catalogue; docs/MODEL-DECISIONS.md); the corrected plan is checked against the bound itself [rad]
    j2_margin_relative_speed: 0.0  # j2 model: the search holds the relative speed this far below its bound; checked against the bound itself after correction (0: 0.05 km/s left example 2's targets 1, 2 without a feasible plan, their crossings sit at 10.38-10.50 km/s) [m/s]
    j2_margin_perigee: -1.0  # j2 model: the search holds the two-body perigee this far above its bound; checked against the bound itself after correction. null (node: -1): by the servicer plane's inclination i, 25 + 100 x max(0, 8 cos^2 i - 2) / 6 km (25 km from 60 deg up, 124 km near the equator: the J2 drift the search's legs leave to the correction; docs/MODEL-DECISIONS.md) [m]
    gravity_degree: 40  # full model: the degree of the EGM2008 gravity field (astro/full.py)
    gravity_order: 40  # full model: the order of the EGM2008 gravity field (at most the degree)
    mass: 2000.0  # Servicer initial mass (node: when the request gives 0) [kg]
    specific_impulse: 290.82  # Engine specific impulse (node: when the request gives 0) [s]
    standard_gravity: 9.80665  # g0 of the propellant formula [m/s^2]
    drag_area: 2.0  # full model: the servicer's drag area (Harris-Priester drag; 0: no drag) [m^2]
    drag_coefficient: 2.2  # full model: the servicer's drag coefficient
    srp_area: 2.0  # full model: the servicer's area to the Sun (SRP with a conical Earth shadow; 0: none) [m^2]
    reflectivity: 1.3  # full model: the servicer's reflectivity coefficient (SRP)
    campaign_objective: "total_dv"  # What a campaign of several servicers minimises: total_dv (the sum over servicers), duration (the last flyby of any servicer) or max_dv (the largest per-servicer dv)
    campaign_assign_width: 12  # The campaign beam (search/assign.py): partial campaigns kept per leg while the targets are shared among the servicers
    campaign_assign_ga: False  # The campaign GA (search/campaign_ga.py: a servicer gene per target) after the campaign beam, in a time share of its own (half the beam's); false: the beam's assignment alone (measured better: docs/RESULTS.md)
    campaign_assign_exact: False  # The exact assignment step (search/partition.py, scipy's milp): the best combination of one chain per servicer among those the campaign beam flew; false: the beam's best campaign (it bettered the beam in none of the measured runs: docs/RESULTS.md)
    runs: 1  # Independent runs per request, the best is kept
    workers: 0  # Processes for independent runs; 0: one per core
    record_directory: "~/.ros/msfi_runs"  # Directory of the MCAP file written for every plan request (not empty)
    trajectory_step: 60.0  # Time step of the published trajectory samples [s]
    export_step: 60.0  # Time step of the CCSDS OEM written beside each run log (the OPM and the plan file are written with it); 0: no CCSDS products [s]
    max_catalogue: 100000  # Most TLEs the catalogue holds: TLEs of new ids past it are refused (the public catalogue has about 50,000 tracked objects)
    tle_queue_depth: 1000  # Depth of the targets/tle subscription's queue (KEEP_LAST): past it DDS drops the oldest not yet taken; the reader holds at most tle_reader_samples of them at a time; read when the subscription is made (start, configure)
    tle_reader_samples: 16  # Most targets/tle (and sun_vector) messages the middleware holds before the node takes them (Fast DDS max_samples of the reader, in the node's profile): a reliable sender keeps the rest and sends them again once these are taken, so DDS holds at most this many times the largest message; read at process start from the command line and params files (a user's own FASTRTPS_DEFAULT_PROFILES_FILE replaces the node's profile)
    tle_max_message_bytes: 67108864  # Largest serialized targets/tle message the node reads (bytes; a message of 100,000 TLEs takes about 20 MB); larger ones, and ones larger than their entries could validly be, are dropped unread and counted on /diagnostics
    tle_queue_bytes: 134217728  # Most bytes of targets/tle messages waiting to be merged (the node takes each from DDS at once and merges them in order); a message past it is dropped and counted; read when the subscription is made
    max_request_bytes: 33554432  # Largest plan request or goal the node takes (bytes of text: target ids, extra_targets, servicers, settings); a larger one is refused INVALID_REQUEST before it is logged or read further (an inline catalogue of 100,000 TLEs takes about 20 MB)
    tle_age_warn: 259200.0  # Diagnostics: the catalogue status is WARN when its oldest TLE is older than this (wall clock; 3 days) [s]
    tle_age_error: 1209600.0  # Diagnostics: the catalogue status is ERROR when its oldest TLE is older than this (14 days) [s]
    service_deadline: 600.0  # Wall-time deadline of a plan_inspection service call: the best plan so far is returned then (the action has cancel instead) [s]
    max_plan_time: 3600.0  # Requests whose estimated run time exceeds this are refused with INVALID_REQUEST and the estimate [s]
    max_targets: 50  # Most targets in one request (an empty target_ids means the whole catalogue, which must not be larger)
    portable_kernels: True  # Compile the optimiser's kernels for a generic x86-64/aarch64 CPU (NUMBA_CPU_NAME=generic, about 5 % slower) so that a seed gives the same plan on every machine; recorded in the run log
