# A batch of target TLEs, merged into the planner's catalogue by id.
std_msgs/Header header
TargetTle[] targets
