"""The fault study: each fault of a fixed list x a set of configurations, against the same run
without the fault, on a record outside the paper's comparison (docs/estimation.md, "Sensor
faults").

Run by ``shaketable compare --faults`` (its section of the comparison report) and by
``tools/fault_study.py``; the list is the scenario's ``[fault_study]`` (data/scenario.toml).
The filters start from the sensors' true R (a fault study asks what a fault costs, not how
well a wrong R is learnt) and the Q they are given.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from shaketable.errors import ConfigError

# The documented list: a camera dropout, a frozen linear encoder, an accelerometer
# bias step and saturation, encoder spikes; the paper's five configurations and PID on the AUKF
# (a controller that does not feed back the load estimate).
FAULTS = ("dropout:camera@5+10", "freeze:linear_encoder@5", "bias:accelerometer@5+10=0.1g",
          "saturate:accelerometer@5=0.05g", "spikes:linear_encoder@5+10=5")
CONFIGS = ("pid+none", "fsmc+ekf", "fsmc+ukf", "fsmc+aekf", "fsmc+aukf", "pid+aukf")


@dataclass(frozen=True)
class FaultStudySpec:
    motion: str = "northridge-mul009"
    duration_s: float = 30.0
    seed: int = 0
    faults: tuple[str, ...] = FAULTS
    configs: tuple[str, ...] = CONFIGS
    max_ratio: float = 3.0  # "keeps its tracking": RMSE within this factor of the fault-free

    def __post_init__(self) -> None:
        from shaketable.sim.faults import parse_fault
        from shaketable.sim.runner import CONTROLLERS, ESTIMATORS

        if not self.duration_s > 0:
            raise ConfigError(f"scenario fault_study.duration_s = {self.duration_s!r}: expected "
                              "a positive number of seconds; fix the file")
        if not self.faults or not self.configs:
            raise ConfigError("scenario [fault_study] needs at least one fault and one "
                              "configuration; fix the file")
        for spec in self.faults:
            try:
                parse_fault(spec)
            except ConfigError as exc:
                raise ConfigError(f"scenario fault_study.faults: {exc}") from None
        for name in self.configs:
            ctrl, _, est = name.partition("+")
            if ctrl not in CONTROLLERS or est not in ESTIMATORS:
                raise ConfigError(f"scenario fault_study.configs: {name!r}: expected "
                                  f"CONTROLLER+ESTIMATOR from {CONTROLLERS} and {ESTIMATORS}, "
                                  "e.g. fsmc+aukf; fix the file")

    @classmethod
    def from_table(cls, table: dict[str, Any]) -> FaultStudySpec:
        d = cls()
        try:
            return cls(motion=str(table.get("motion", d.motion)),
                       duration_s=float(table.get("duration_s", d.duration_s)),
                       seed=int(table.get("seed", d.seed)),
                       faults=tuple(str(f) for f in table.get("faults", d.faults)),
                       configs=tuple(str(c) for c in table.get("configs", d.configs)),
                       max_ratio=float(table.get("max_ratio", d.max_ratio)))
        except (TypeError, ValueError):
            raise ConfigError(f"scenario [fault_study] = {table!r}: expected motion (name), "
                              "duration_s, seed, faults (list of --fault specs), configs (list "
                              "of CONTROLLER+ESTIMATOR), max_ratio; fix the file") from None


def run_fault_study(spec: FaultStudySpec, cfg: Any, q0_factor: float, twin: str = "realistic",
                    progress: Callable[[int, int], None] | None = None) -> dict[str, Any]:
    """Every configuration without a fault and with each fault; one row per run."""
    from shaketable.output.summary import (
        estimation_metrics,
        fault_metrics,
        tracking_metrics,
    )
    from shaketable.sim.faults import parse_fault
    from shaketable.sim.reference import prepare_reference
    from shaketable.sim.runner import simulate

    prep = prepare_reference(spec.motion, cfg, duration_s=spec.duration_s)
    rows: list[dict[str, Any]] = []
    total = len(spec.configs) * (1 + len(spec.faults))
    for name in spec.configs:
        controller, _, estimator = name.partition("+")
        kw = dict(controller=controller, estimator=estimator, twin=twin, seed=spec.seed,
                  estimator_init={"q0_factor": q0_factor})
        base_rmse = None
        for fault in (None, *spec.faults):
            r = simulate(prep.reference, cfg, faults=[parse_fault(fault)] if fault else [], **kw)
            rmse = tracking_metrics(r, cfg.evaluation.band_hz)["rmse_displacement_mm"]
            if fault is None:
                base_rmse = rmse
            isolated = None
            if fault is not None and estimator != "none":
                (f,) = fault_metrics(r)["faults"]
                isolated = (None if f["detected_at_s"] is None
                            else f["detected_at_s"] - f["start_s"])
            stop = r.meta["safety_stop"]
            rows.append({
                "fault": fault or "none", "config": f"{controller.upper()}+{estimator.upper()}",
                "rmse_displacement_mm": rmse,
                "ratio": None if fault is None else rmse / base_rmse,
                "est_rmse_displacement_mm": estimation_metrics(r).get("est_rmse_displacement_mm"),
                "has_estimator": estimator != "none",
                "isolated_after_s": isolated,
                "safety_stop": stop.split(":")[0] if stop else None,
                "stopped_at_s": r.steps * 1e-3 if stop else None,
            })
            if progress is not None:
                progress(len(rows), total)
    return {"motion": prep.motion, "duration_s": spec.duration_s, "twin": twin,
            "seed": spec.seed, "q0_factor": q0_factor, "max_ratio": spec.max_ratio,
            "rows": rows}
