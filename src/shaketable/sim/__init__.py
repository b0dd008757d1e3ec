"""The simulation core: configuration, the twin as a rig (datagram, twin, latency, faults,
interlocks), the controller step, the compiled loop, the runner and its result."""

from shaketable import _numba_cache  # noqa: F401  (sets the cache folder before any kernel)
