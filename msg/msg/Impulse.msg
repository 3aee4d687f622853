# One impulsive manoeuvre of the servicer.
builtin_interfaces/Time stamp
string target_id
uint8 index                        # 1 or 2 in its leg
geometry_msgs/Vector3 delta_v      # m/s, GCRF
