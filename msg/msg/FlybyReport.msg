# The servicer's state at one flyby and the inspection figures there.
string target_id
builtin_interfaces/Time stamp
geometry_msgs/Point position              # m, GCRF
geometry_msgs/Vector3 servicer_velocity   # m/s, GCRF
geometry_msgs/Vector3 target_velocity     # m/s, GCRF
float64 sun_exclusion_angle               # rad
float64 relative_speed                    # m/s
float64 min_perigee_altitude              # m
bool repaired
# Added (issue 20; appended, nothing renamed): the closest approach to the target about the flyby in
# the plan's dynamics (plan JSON leg `approach`); NaN and a zero stamp when the plan has none.
float64 closest_approach                  # m
builtin_interfaces/Time closest_approach_stamp
float64 closest_approach_speed            # m/s, relative speed there
float64 phase_angle                       # rad, target->sun against target->servicer there
geometry_msgs/Point aim_point             # m, GCRF: the point the leg flew to (target + standoff)
