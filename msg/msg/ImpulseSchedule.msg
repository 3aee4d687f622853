# A complete inspection plan.
std_msgs/Header header                    # stamp = mission start, frame_id = "gcrf"
string[] sequence
Impulse[] impulses
FlybyReport[] flybys
float64 total_delta_v                     # m/s
float64 propellant_mass                   # kg
float64 mission_duration                  # s
bool feasible
string[] violations
bool verified
