"""msfi_ros: the ROS 2 face of msfi_core (node, message conversions, MCAP recording)."""
import os as _os

# The node process's own kernels (its request checks, trajectory samples, markers and CCSDS products)
# compile for a generic CPU, as scripts/setup.sh caches them, unless the caller chose otherwise. numba
# reads this when it is first imported, which the node's modules do before its parameters are known;
# the kernels of its planning workers follow the portable_kernels parameter (msfi_core.jit.use_kernels).
# Measured before: the node imported numba for the host CPU, then set NUMBA_CPU_NAME for its workers,
# and missed numba's disk cache in every process: the J2 propagator of the trajectory samples compiled
# again on every plan (1.8-2.8 s of each answer, 4.5-9 s of work after the plan in the main job).
_os.environ.setdefault("NUMBA_CPU_NAME", "generic")
