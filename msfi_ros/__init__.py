"""msfi_ros: the ROS 2 face of msfi_core (node, message conversions, MCAP recording)."""
