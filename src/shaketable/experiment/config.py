"""The full configuration of a run: the twin (data/table.toml) plus the run's own choices.

``load_config(path)`` merges a user's TOML over the packaged defaults; an unknown section or key
is an error naming it and the valid ones.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

from shaketable.controllers.pid import PIDParams
from shaketable.params import from_mapping, merge, read_toml, require_positive
from shaketable.plants.drive import DriveParams
from shaketable.plants.friction import FrictionParams
from shaketable.plants.pmsm import MotorParams
from shaketable.plants.structure import StructureParams
from shaketable.plants.table import LimitsParams, ScrewParams, StageParams, TableParams
from shaketable.sensors.accelerometer import AccelerometerParams
from shaketable.sensors.camera import CameraParams
from shaketable.sensors.encoder import LinearEncoderParams, ShaftEncoderParams


@dataclass(frozen=True)
class FeedbackParams:
    """Raw-sensor feedback used when no estimator runs (``--estimator none``)."""

    velocity_filter_hz: float = 80.0  # low-pass on the shaft encoder's backward difference

    def __post_init__(self) -> None:
        require_positive("feedback.velocity_filter_hz", self.velocity_filter_hz)


@dataclass(frozen=True)
class TwinConfig:
    motor: MotorParams = field(default_factory=MotorParams)
    screw: ScrewParams = field(default_factory=ScrewParams)
    stage: StageParams = field(default_factory=StageParams)
    friction: FrictionParams = field(default_factory=FrictionParams)
    drive: DriveParams = field(default_factory=DriveParams)
    structure: StructureParams = field(default_factory=StructureParams)
    limits: LimitsParams = field(default_factory=LimitsParams)
    linear_encoder: LinearEncoderParams = field(default_factory=LinearEncoderParams)
    shaft_encoder: ShaftEncoderParams = field(default_factory=ShaftEncoderParams)
    accelerometer: AccelerometerParams = field(default_factory=AccelerometerParams)
    camera: CameraParams = field(default_factory=CameraParams)
    feedback: FeedbackParams = field(default_factory=FeedbackParams)
    pid: PIDParams = field(default_factory=PIDParams)

    @property
    def table(self) -> TableParams:
        return TableParams(self.motor, self.screw, self.stage, self.friction, self.drive,
                           self.structure, self.limits)


def default_mapping() -> dict[str, Any]:
    """The packaged defaults (data/table.toml) as a mapping."""
    with resources.as_file(resources.files("shaketable") / "data" / "table.toml") as p:
        return read_toml(p)


def load_config(path: str | Path | None = None) -> TwinConfig:
    """Defaults, overridden by the TOML file at ``path`` when given."""
    data = default_mapping()
    if path is not None:
        data = merge(data, read_toml(path))
    cfg = from_mapping(TwinConfig, data)
    # The PID's nominal model and clamp come from the table unless the user set them.
    user_pid = data.get("pid", {})
    if "torque_limit_n_m" not in user_pid or "lead_m" not in user_pid:
        from dataclasses import replace

        pid = cfg.pid
        if "torque_limit_n_m" not in user_pid:
            pid = replace(pid, torque_limit_n_m=cfg.table.torque_limit_n_m)
        if "lead_m" not in user_pid:
            pid = replace(pid, lead_m=cfg.screw.lead_m)
        cfg = replace(cfg, pid=pid)
    return cfg
