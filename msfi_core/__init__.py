"""msfi_core: multi-satellite flyby inspection planning, as a plain Python library.

No ROS import anywhere in this package: the ROS node (package ``msfi_ros``) is a thin adapter on
top. Units inside the library: km, km/s, s (seconds since the mission epoch unless said otherwise),
rad; the inertial frame is GCRF.
"""

__version__ = "0.5.0"

from pathlib import Path as _Path

from msfi_core.jit import drop_stale_caches as _drop_stale_caches

_drop_stale_caches(_Path(__file__).resolve().parent)
