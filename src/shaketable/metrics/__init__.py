"""Run metrics: tracking, spectra, chattering, statistics, the lab's band, consistency."""

from shaketable import _numba_cache  # noqa: F401  (sets the cache folder before any kernel)

# Table 6's window of run time (the paper's): the chattering metrics' window unless a scenario
# names another
TABLE6_WINDOW_S = (10.0, 15.0)
