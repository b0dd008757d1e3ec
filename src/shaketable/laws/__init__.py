"""The physical laws and the integrator written once, for the twin (plants/), the filters' model
(estimators/model.py) and the controllers alike: one module a concept, SI units."""

from shaketable import _numba_cache  # noqa: F401  (sets the cache folder before any kernel)
