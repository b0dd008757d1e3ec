"""The runs of a campaign, each a plain picklable record with a deterministic key.

The key is a hash of everything that decides a run's outcome: the record's identity (a built-in
name, or the hash of a file's bytes, so a moved file keeps its runs and an edited one does not),
controller, estimator, structure, seed, plant draw, duration, scale, the filters' start, the
twin options and the hash of the whole twin configuration, and for a run on an iterated drive
the iteration's settings. Display names (the record's key, the configuration's name) are not part
of it, so renaming reruns nothing.

A run on an iterated drive (``iteration`` not empty) plays the drive a lab would have iterated
for its record before the test (campaign/iteration.py). Its table setup is identified once
(``identify_key``: configuration, structure, twin, filters' start, not the record) and the drive
is iterated once per record (``drive_key``) and kept in the store, for all the seeds.
"""

from __future__ import annotations

import hashlib
import json
import re
from dataclasses import asdict, dataclass, field
from functools import lru_cache
from pathlib import Path
from typing import Any

from shaketable.campaign.definition import CampaignDefinition
from shaketable.metrics import TABLE6_WINDOW_S

KEY_VERSION = 2  # bump when the meaning of a field or a figure changes: old results are not reused


@dataclass(frozen=True)
class RunSpec:
    record: str  # display key of the record
    motion: str  # built-in name or file path, as loaded
    motion_id: str  # "builtin:<name>" or "sha1:<hash of the file>"
    structure: bool
    config: str  # display name, e.g. "FSMC+AUKF"
    controller: str
    estimator: str
    seed: int
    duration_s: float | None
    scale: float | None
    r0_factor: float
    q0_factor: float
    config_digest: str
    plant_seed: int | None = None
    config_path: str | None = None
    twin_options: dict[str, Any] = field(default_factory=dict)
    keep_signals: bool = False  # an output choice, not part of the key
    # empty: the record is the reference; else the iterated drive's settings (seed, levels,
    # iterations), which are part of the key
    iteration: dict[str, Any] = field(default_factory=dict)
    # the lab's band the run is judged in; None: the configuration's [evaluation] band_hz
    band_hz: tuple[float, float] | None = None
    # the chattering metrics' window of run time; None: Table 6's
    chattering_window_s: tuple[float, float] | None = None

    @property
    def key(self) -> str:
        ident = {"v": KEY_VERSION, "motion": self.motion_id, "structure": self.structure,
                 "controller": self.controller, "estimator": self.estimator,
                 "seed": self.seed, "plant_seed": self.plant_seed,
                 "duration_s": self.duration_s, "scale": self.scale,
                 "r0_factor": self.r0_factor, "q0_factor": self.q0_factor,
                 "config": self.config_digest, "twin": self.twin_options}
        if self.iteration:  # only then: the keys of the record's runs stay as they were
            ident["iteration"] = self.iteration
        if self.band_hz is not None:  # only then, likewise
            ident["band_hz"] = list(self.band_hz)
        if self.chattering_window_s not in (None, TABLE6_WINDOW_S):  # likewise
            ident["chattering_window_s"] = list(self.chattering_window_s)
        return _digest(ident, 24)

    @property
    def identify_key(self) -> str | None:
        """Runs sharing this share one identification (the table setup, not the record)."""
        if not self.iteration:
            return None
        ident = {"v": KEY_VERSION, "structure": self.structure,
                 "controller": self.controller, "estimator": self.estimator,
                 "plant_seed": self.plant_seed, "r0_factor": self.r0_factor,
                 "q0_factor": self.q0_factor, "config": self.config_digest,
                 "twin": self.twin_options, "seed": self.iteration.get("seed")}
        if "identify_s" in self.iteration:  # only then: identify's default keeps its keys
            ident["identify_s"] = self.iteration["identify_s"]
        return _digest(ident, 20)

    @property
    def drive_key(self) -> str | None:
        """Runs sharing this (every seed of a record and configuration) share one drive."""
        if not self.iteration:
            return None
        return _digest({"identify": self.identify_key, "motion": self.motion_id,
                        "duration_s": self.duration_s, "scale": self.scale,
                        "iteration": self.iteration}, 20)

    @property
    def reference_key(self) -> tuple:
        """Runs sharing this share one prepared reference (the scale fits with the structure,
        so the bare and structure runs of a record play the same motion)."""
        return (self.motion_id, self.duration_s, self.scale, self.config_digest)

    def as_dict(self) -> dict[str, Any]:
        return asdict(self)


def _digest(ident: dict[str, Any], length: int) -> str:
    blob = json.dumps(ident, sort_keys=True, separators=(",", ":"), default=str)
    return hashlib.sha256(blob.encode()).hexdigest()[:length]


@lru_cache(maxsize=256)
def motion_identity(motion: str) -> str:
    p = Path(motion).expanduser()
    if p.is_file():
        return "sha1:" + hashlib.sha1(p.read_bytes()).hexdigest()
    return f"builtin:{motion.lower()}"


def record_key(motion: str) -> str:
    p = Path(motion)
    text = p.stem if p.suffix else motion
    return re.sub(r"[^a-z0-9]+", "-", text.lower()).strip("-") or "record"


def config_digest(config_path: str | None) -> str:
    """Hash of the complete twin configuration (defaults merged with the file)."""
    from shaketable.params import to_mapping
    from shaketable.sim.config import load_config

    blob = json.dumps(to_mapping(load_config(config_path)), sort_keys=True, default=str)
    return hashlib.sha256(blob.encode()).hexdigest()[:16]


def conf_twin_options(twin_options: dict[str, Any], conf: Any) -> dict[str, Any]:
    """The simulate() keywords of a configuration's runs: the campaign's, and the
    configuration's load feedback when it names one (only then, so other keys stay)."""
    out = dict(twin_options)
    if getattr(conf, "load_feedback", None) is not None:
        out["load_feedback"] = conf.load_feedback
    return out


def expand(defn: CampaignDefinition) -> list[RunSpec]:
    """Every run of the definition: record x structure x configuration x plant draw x seed."""
    digest = config_digest(defn.config_path)
    draws = [None] if defn.plant_draws is None else list(range(defn.plant_draws))
    runs = []
    for motion in defn.records:
        ident, key = motion_identity(motion), record_key(motion)
        for structure in defn.structures:
            for conf in defn.configurations:
                for plant_seed in draws:
                    for seed in range(defn.seeds):
                        runs.append(RunSpec(
                            record=key, motion=motion, motion_id=ident, structure=structure,
                            config=conf.name, controller=conf.controller,
                            estimator=conf.estimator, seed=seed, duration_s=defn.duration_s,
                            scale=defn.scale, r0_factor=defn.r0_factor,
                            q0_factor=defn.q0_factor, config_digest=digest,
                            plant_seed=plant_seed, config_path=defn.config_path,
                            twin_options=conf_twin_options(defn.twin_options, conf),
                            keep_signals=defn.signals))
    return runs
