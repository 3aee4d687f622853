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
uint32 gravity_degree          # the full model's EGM2008 degree (0: the node parameter)
uint32 gravity_order           # its order, at most the degree (0: the node parameter)
float64 drag_area              # m^2, the servicer's drag area in the full model (0: the node parameter)
float64 drag_coefficient       # its drag coefficient (0: the node parameter)
float64 srp_area               # m^2, its area to the Sun (0: the node parameter)
float64 reflectivity           # its SRP reflectivity coefficient (0: the node parameter)
