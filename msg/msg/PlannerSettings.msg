# Request overrides; 0, "" or NaN means the node's parameter default.
string method                  # "repair" | "nonrepair"
uint32 population
uint32 generations
int64 seed                     # < 0: random
float64 time_limit             # s
uint32 runs                    # independent runs, best kept
float64 asl_min                # rad
float64 relative_speed_max     # m/s; +inf: unbounded
float64 delta_v_max            # m/s, per impulse
float64 perigee_altitude_min   # m
string algorithm               # added: optimiser, "hega" (msfi_core/search/base.py ALGORITHMS)
string dynamics                # added: "two_body" or "j2" (docs/spec/MODEL.md); "": the node parameter
float64 standoff               # added: m, the flyby's aim point from its target (docs/spec/MODEL.md)
float64 keep_out               # added: m, keep-out sphere about each target
string campaign_objective      # added (issue 22): "total_dv" | "duration" | "max_dv", with extra servicers
