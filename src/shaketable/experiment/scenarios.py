"""The comparison scenario (data/scenario.toml): records, configurations, seeds, filters' start."""

from __future__ import annotations

from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any

from shaketable.errors import ConfigError
from shaketable.experiment.runner import CONTROLLERS, ESTIMATORS
from shaketable.params import read_toml, require_positive


@dataclass(frozen=True)
class RecordSpec:
    key: str
    peer_file: str
    fallback: str | None = None


@dataclass(frozen=True)
class ConfigSpec:
    name: str
    controller: str
    estimator: str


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
                                    "q_tuning"})
    run = _expect_keys("run", data.get("run", {}), {"duration_s", "seeds", "rate_hz"})
    recs = []
    for key, spec in data.get("records", {}).items():
        spec = _expect_keys(f"records.{key}", spec, {"peer_file", "fallback"})
        if "peer_file" not in spec:
            raise ConfigError(f"scenario [records.{key}] has no peer_file; add it")
        recs.append(RecordSpec(key, str(spec["peer_file"]), spec.get("fallback")))
    configs = []
    for name, spec in data.get("configs", {}).items():
        spec = _expect_keys(f"configs.{name}", spec, {"controller", "estimator"})
        configs.append(ConfigSpec(name, spec.get("controller", "pid"),
                                  spec.get("estimator", "none")))
    chat = _expect_keys("chattering", data.get("chattering", {}),
                        {"record", "estimator", "window_s", "controllers"})
    filt = _expect_keys("filters", data.get("filters", {}), {"r0_factor", "q0_factor"})
    if not recs or not configs:
        raise ConfigError("scenario needs at least one [records.X] and one [configs.X]; add them")
    window = tuple(float(v) for v in chat.get("window_s", (10.0, 15.0)))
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
        q0_factor=float(filt.get("q0_factor", 0.1)),
        chattering_controllers=tuple(str(c) for c in chat.get("controllers", ("smc",))),
    )


def paper_tables() -> dict[str, Any]:
    """The paper's Tables 4-7 as printed (data/paper_tables.toml)."""
    with resources.as_file(resources.files("shaketable") / "data" / "paper_tables.toml") as p:
        return read_toml(p)
