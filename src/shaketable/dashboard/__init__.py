"""The operator's dashboard: a local web page showing a run as it happens, and the runs folder.

``shaketable dashboard`` (cli/dashboard.py) serves it. The live view reads a shared-memory ring
(:mod:`shaketable.rig.tap`) that the real-time loop fills from its own process; the web
server never talks to the loop, so a slow or closed browser cannot delay a cycle.
"""

from shaketable import _numba_cache  # noqa: F401  (sets the cache folder before any kernel)
