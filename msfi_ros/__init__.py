"""msfi_ros: the ROS 2 face of msfi_core (node, message conversions, MCAP recording)."""
import os as _os

# The node process's own kernels (its request checks, trajectory samples, markers and CCSDS products)
# compile for a generic CPU, as scripts/setup.sh caches them, unless the caller chose otherwise. numba
# reads this when it is first imported, which the node's modules do before its parameters are known;
# the kernels of its planning workers follow the portable_kernels parameter (msfi_core.jit.use_kernels).
# Set before numba is imported: numba fixes its CPU at its first kernel, and a process that changed
# NUMBA_CPU_NAME later missed the disk cache and compiled again on every plan.
_os.environ.setdefault("NUMBA_CPU_NAME", "generic")
