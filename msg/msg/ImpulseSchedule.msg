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
# Added (issue 21; appended, nothing renamed): the model the impulses assume.
string dynamics                           # "two_body" or "j2" (docs/spec/MODEL.md)
bool corrected                            # the search's two-body impulses corrected in `dynamics`
float64 two_body_delta_v                  # m/s, the search's total (= total_delta_v when not corrected)
string plan_json                          # the plan file (docs/spec/FORMATS.md) as text
# Added (issue 22; appended): the servicer that flies this schedule (ServicerState id or its default).
string servicer_id
