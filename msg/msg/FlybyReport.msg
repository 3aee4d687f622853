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
