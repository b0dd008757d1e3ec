"""The comparison scenario (data/scenario.toml): records, configurations, seeds, filters' start,
how the drive of the iterated configurations is iterated ([iteration]), the fault study
of ``compare --faults`` ([fault_study]) and the controllers' tuning split ([tuning]).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

from shaketable.errors import ConfigError
from shaketable.metrics import TABLE6_WINDOW_S
from shaketable.metrics.band import DEFAULT_BAND_HZ, check_band
from shaketable.params import read_toml, require_positive
from shaketable.sim.runner import CONTROLLERS, ESTIMATORS
from shaketable.studies.fault_study import FaultStudySpec
from shaketable.studies.q_tuning import TUNED, resolve_q0_factor
from shaketable.studies.tuning_split import TUNING_KEYS, TuningSplit

# The metrics a comparison reports for every run (metrics.json keys).
METRIC_KEYS = ("rmse_displacement_mm", "rmse_velocity_mm_s", "rmse_acceleration_m_s2",
               "nrmse_displacement_pct", "nrmse_velocity_pct", "nrmse_acceleration_pct",
               "peak_error_displacement_mm", "peak_error_acceleration_m_s2",
               "spectrum_within_10pct_pct", "pga_ratio",
               # the acceleration in the lab's band (metrics/band.py)
               "rmse_acceleration_band_m_s2", "nrmse_acceleration_band_pct", "pga_ratio_band",
               "spectrum_within_tolerance_pct",
               "chattering_rms_10_15s",
               "chattering_hf_rms_10_15s",
               "command_rms", "command_hf_power_pct")


def chattering_config_name(controller: str, estimator: str) -> str:
    """The configuration name of a Table 6 run, e.g. "SMC+AUKF"."""
    return f"{controller.upper()}+{estimator.upper()}"


@dataclass(frozen=True)
class RecordSpec:
    key: str
    peer_file: str
    fallback: str | None = None


DRIVES = ("record", "iterated")


@dataclass(frozen=True)
class ConfigSpec:
    name: str
    controller: str
    estimator: str
    # "record": the scaled record is the reference; "iterated": the drive iterated offline for
    # the record on the same table setup (lab.drives, docs/workflow.md), judged against the record
    drive: str = "record"
    # the load torque fed forward (observers/load_feedback.py); None: the twin configuration's
    load_feedback: str | None = None


@dataclass(frozen=True)
class IterationSpec:
    """How a lab iterates the drive before the test: the `iterate` command's defaults (one
    level, three corrections after the first pass), on noise seeds of its own."""

    # identification and pass k use seed + k: far from the evaluation seeds 0, 1, ..., so the
    # drive is never fitted to the noise realisation it is judged on
    seed: int = 1000
    levels: tuple[float, ...] = (1.0,)
    iterations: int = 3
    identify_s: float | None = None  # the identification's length; None: identify's default


@dataclass(frozen=True)
class Scenario:
    duration_s: float
    seeds: int
    records: tuple[RecordSpec, ...]
    configs: tuple[ConfigSpec, ...]
    chattering_record: str
    chattering_estimator: str
    chattering_window_s: tuple[float, float]
    r0_factor: float
    q0_factor: float
    rate_hz: float = 1000.0
    chattering_controllers: tuple[str, ...] = ("smc",)
    iteration: IterationSpec = IterationSpec()
    fault_study: FaultStudySpec = field(default_factory=FaultStudySpec)  # compare --faults
    band_hz: tuple[float, float] = DEFAULT_BAND_HZ  # the lab's band the runs are judged in
    tuning: TuningSplit | None = None  # the controllers' tuning split ([tuning], `tune`)

    def __post_init__(self) -> None:
        require_positive("scenario run.duration_s", self.duration_s)
        require_positive("scenario run.seeds", self.seeds)
        require_positive("scenario filters.r0_factor", self.r0_factor)
        require_positive("scenario filters.q0_factor", self.q0_factor)
        for c in self.configs:
            if c.controller not in CONTROLLERS or c.estimator not in ESTIMATORS:
                raise ConfigError(
                    f"scenario config {c.name!r}: controller {c.controller!r} / estimator "
                    f"{c.estimator!r}: expected one of {CONTROLLERS} / {ESTIMATORS}; fix the file"
                )
            if c.drive not in DRIVES:
                raise ConfigError(f"scenario config {c.name!r}: drive {c.drive!r}: expected one "
                                  f"of {', '.join(DRIVES)}; fix the file")
        bad = [c for c in self.chattering_controllers if c not in CONTROLLERS]
        if bad or not self.chattering_controllers:
            raise ConfigError(
                f"scenario chattering.controllers = {list(self.chattering_controllers)}: "
                f"expected a non-empty list from {CONTROLLERS}; fix the file"
            )
        if self.chattering_record not in {r.key for r in self.records}:
            raise ConfigError(
                f"scenario chattering.record = {self.chattering_record!r}: expected one of the "
                f"records {[r.key for r in self.records]}; fix the file"
            )
        lo, hi = self.chattering_window_s
        if not 0 <= lo < hi:
            raise ConfigError(
                f"scenario chattering.window_s = {list(self.chattering_window_s)}: expected "
                "[start, end] with 0 <= start < end; fix the file"
            )


def _expect_keys(where: str, table: Any, allowed: set[str]) -> dict[str, Any]:
    if not isinstance(table, dict):
        raise ConfigError(f"scenario [{where}] = {table!r}: expected a table; fix the file")
    unknown = sorted(set(table) - allowed)
    if unknown:
        raise ConfigError(
            f"unknown key {unknown[0]!r} in scenario [{where}]; valid keys: "
            f"{', '.join(sorted(allowed))}"
        )
    return table


def load_scenario(path: str | Path | None = None) -> Scenario:
    """The packaged scenario, or the one at ``path``."""
    if path is None:
        with resources.as_file(resources.files("shaketable") / "data" / "scenario.toml") as p:
            data = read_toml(p)
    else:
        data = read_toml(path)
    # [q_tuning] documents tools/tune_q.py's result (the command, its records, the value)
    _expect_keys("scenario", data, {"run", "records", "configs", "chattering", "filters",
                                    "iteration", "q_tuning", "fault_study", "tuning"})
    run = _expect_keys("run", data.get("run", {}), {"duration_s", "seeds", "rate_hz",
                                                    "band_hz"})
    recs = []
    for key, spec in data.get("records", {}).items():
        spec = _expect_keys(f"records.{key}", spec, {"peer_file", "fallback"})
        if "peer_file" not in spec:
            raise ConfigError(f"scenario [records.{key}] has no peer_file; add it")
        recs.append(RecordSpec(key, str(spec["peer_file"]), spec.get("fallback")))
    configs = []
    for name, spec in data.get("configs", {}).items():
        spec = _expect_keys(f"configs.{name}", spec,
                            {"controller", "estimator", "drive", "load_feedback"})
        lf = spec.get("load_feedback")
        if lf is not None:
            from shaketable.observers.load_feedback import load_feedback_kind

            load_feedback_kind(lf, f"scenario [configs.{name}] load_feedback")
        configs.append(ConfigSpec(name, spec.get("controller", "pid"),
                                  spec.get("estimator", "none"), str(spec.get("drive", "record")),
                                  lf))
    chat = _expect_keys("chattering", data.get("chattering", {}),
                        {"record", "estimator", "window_s", "controllers"})
    filt = _expect_keys("filters", data.get("filters", {}), {"r0_factor", "q0_factor"})
    iteration = _iteration(_expect_keys("iteration", data.get("iteration", {}),
                                        {"seed", "levels", "iterations", "identify_s"}))
    fault_study = FaultStudySpec.from_table(_expect_keys(
        "fault_study", data.get("fault_study", {}),
        {"motion", "duration_s", "seed", "faults", "configs", "max_ratio"}))
    tuning = (TuningSplit.from_table(_expect_keys("tuning", data["tuning"], TUNING_KEYS))
              if "tuning" in data else None)
    if not recs or not configs:
        raise ConfigError("scenario needs at least one [records.X] and one [configs.X]; add them")
    window = tuple(float(v) for v in chat.get("window_s", TABLE6_WINDOW_S))
    if len(window) != 2:
        raise ConfigError(f"scenario chattering.window_s = {list(window)}: expected two numbers")
    return Scenario(
        duration_s=float(run.get("duration_s", 30.0)),
        seeds=int(run.get("seeds", 5)),
        rate_hz=float(run.get("rate_hz", 1000.0)),
        records=tuple(recs),
        configs=tuple(configs),
        chattering_record=str(chat.get("record", recs[0].key)),
        chattering_estimator=str(chat.get("estimator", "aukf")),
        chattering_window_s=(window[0], window[1]),
        r0_factor=float(filt.get("r0_factor", 10.0)),
        # "tuned" (and the default) is [q_tuning]'s value: this file's, else the packaged one
        q0_factor=resolve_q0_factor(filt.get("q0_factor", TUNED), "scenario filters.q0_factor",
                                    data),
        chattering_controllers=tuple(str(c) for c in chat.get("controllers", ("smc",))),
        iteration=iteration,
        fault_study=fault_study,
        tuning=tuning,
        band_hz=check_band(run.get("band_hz", DEFAULT_BAND_HZ), 1.0 / float(
            run.get("rate_hz", 1000.0)), "scenario run.band_hz"),
    )


def _iteration(table: dict[str, Any]) -> IterationSpec:
    """[iteration], checked as `iterate` checks its options (one message naming the value)."""
    from shaketable.lab.iterate import IterationSettings

    default = IterationSpec()
    try:
        levels = tuple(float(v) for v in table.get("levels", default.levels))
        spec = IterationSpec(seed=int(table.get("seed", default.seed)), levels=levels,
                             iterations=int(table.get("iterations", default.iterations)),
                             identify_s=(float(table["identify_s"]) if "identify_s" in table
                                         else None))
    except (TypeError, ValueError):
        raise ConfigError(f"scenario [iteration] = {table!r}: expected seed (integer), levels "
                          "(list of factors), iterations (integer), identify_s (seconds); fix "
                          "the file") from None
    if spec.identify_s is not None and not 10.0 <= spec.identify_s <= 600.0:
        # under 10 s the 4096-sample Welch segments give too few averages for a coherence
        raise ConfigError(f"scenario iteration.identify_s = {spec.identify_s:g}: expected "
                          "10-600 seconds; give e.g. 60")
    if spec.seed < 0:
        raise ConfigError(f"scenario iteration.seed = {spec.seed}: expected 0 or more")
    if spec.levels and spec.levels[-1] != 1.0:
        # the test is played at the record's level; a drive iterated for less is not its drive
        raise ConfigError(f"scenario iteration.levels = {list(spec.levels)}: expected the last "
                          "level to be 1.0, e.g. [0.25, 0.5, 1.0]; fix the file")
    try:  # the checks of `iterate`, whose messages name its options
        IterationSettings(levels=spec.levels, iterations=spec.iterations)
    except ConfigError as exc:
        raise ConfigError(f"scenario [iteration]: {exc}; fix the file") from None
    return spec


def paper_tables() -> dict[str, Any]:
    """The paper's Tables 4-7 as printed (data/paper_tables.toml)."""
    with resources.as_file(resources.files("shaketable") / "data" / "paper_tables.toml") as p:
        return read_toml(p)
