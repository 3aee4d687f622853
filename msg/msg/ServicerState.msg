# The servicing satellite at mission start. SI units, GCRF.
builtin_interfaces/Time epoch      # mission start
geometry_msgs/Point position       # m, GCRF
geometry_msgs/Vector3 velocity     # m/s, GCRF
float64 mass                       # kg (0: node default)
float64 specific_impulse           # s (0: node default)
