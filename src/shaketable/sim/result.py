"""The result of one run: named signals (SI units) plus what the run was and how it ended."""

from __future__ import annotations

from collections.abc import MutableMapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np


@dataclass
class RunResult:
    """One run's signals and what the run was.

    Attributes
    ----------
    signals : mapping of str to ndarray
        1-D arrays of equal length, one sample per 1 ms control step, SI units, named as
        ``sim.loop.SIGNALS``. A dict, or for a run streamed to disk a mapping that reads each
        signal from its signals.h5 when asked for (output/stream.py): ask for a signal once
        and keep it.
    meta : dict
        The run's identity (motion, controller, estimator, structure, seed, scale) and its
        ending: ``safety_stop`` (None or the reason), ``partial`` (True when interrupted or
        stopped early), ``steps`` done and ``steps_planned``.
    """

    signals: MutableMapping[str, np.ndarray]
    meta: dict[str, Any] = field(default_factory=dict)

    def __getitem__(self, name: str) -> np.ndarray:
        try:
            return self.signals[name]
        except KeyError:
            raise KeyError(f"no signal {name!r}; signals: {', '.join(self.signals)}") from None

    @property
    def names(self) -> tuple[str, ...]:
        """The signals' names."""
        return tuple(self.signals)

    @property
    def steps(self) -> int:
        """The control steps the run made."""
        return int(self.meta.get("steps", len(self.signals.get("t_s", ()))))

    def to_pandas(self):  # pragma: no cover - thin convenience
        import pandas as pd

        return pd.DataFrame(self.signals).set_index("t_s")
