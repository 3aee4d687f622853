# The servicing satellite at mission start. SI units, GCRF.
builtin_interfaces/Time epoch      # mission start
geometry_msgs/Point position       # m, GCRF
geometry_msgs/Vector3 velocity     # m/s, GCRF
float64 mass                       # kg (0: node default)
float64 specific_impulse           # s (0: node default)
# Added (issue 22; appended, nothing renamed): a servicer of a campaign (PlanInspection extra_servicers).
string id                          # its name in the plan ("": servicer-1 for `servicer`, servicer-N+1 for extra N)
float64 delta_v_budget             # m/s: its plan's total dv at most this (0: no budget)
