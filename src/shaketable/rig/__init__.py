"""The rig boundary: datagrams, the twin as a rig, the protocol, the real-time loop."""

from shaketable import _numba_cache  # noqa: F401  (sets the cache folder before any kernel)
