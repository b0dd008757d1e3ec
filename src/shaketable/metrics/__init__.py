from shaketable import _numba_cache  # noqa: F401  (sets the cache folder before any kernel)
