# Default parameters of the msfi_planner node (installed to share/msfi_ros/config/planner.yaml).
# Use: planner --ros-args --params-file $(prefix)/share/msfi_ros/config/planner.yaml
msfi_planner:
  ros__parameters:
    record_directory: "~/.ros/msfi_runs"   # one MCAP file per plan request
    trajectory_step: 60.0                   # s between trajectory samples
    workers: 0                              # optimiser processes; 0 = one per core
