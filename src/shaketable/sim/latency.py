"""Delays between the controller's command and the drive (the realistic twin's rig).

The supervisory command computed from the sample at t_k is applied from t_k+1 (the
computation takes part of the period and the DAQ writes at the next tick: a one-sample delay),
plus any DAQ or communication latency in whole periods (a 1 ms transport delay is typical of
PC-based motion control, docs/model.md).
"""

from __future__ import annotations

from dataclasses import dataclass

from shaketable.errors import ConfigError

MAX_DELAY_STEPS = 8


@dataclass(frozen=True)
class LatencyParams:
    computation_steps: int = 1
    daq_latency_steps: int = 0

    def __post_init__(self) -> None:
        for name in ("computation_steps", "daq_latency_steps"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or v < 0:
                raise ConfigError(f"latency.{name} = {v!r}: expected a whole number of "
                                  "control periods >= 0; fix the value")
        if self.total_steps > MAX_DELAY_STEPS:
            raise ConfigError(f"latency: {self.total_steps} periods in all, expected at most "
                              f"{MAX_DELAY_STEPS}; shorten the delays")

    @property
    def total_steps(self) -> int:
        return self.computation_steps + self.daq_latency_steps
