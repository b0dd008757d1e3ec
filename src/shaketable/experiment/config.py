"""The full configuration of a run: the twin (data/table.toml) plus the run's own choices.

``load_config(path)`` merges a user's TOML over the packaged defaults; an unknown section or key
is an error naming it and the valid ones.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from importlib import resources
from pathlib import Path
from typing import Any

from shaketable.controllers.fsmc import FSMCParams
from shaketable.controllers.pid import PIDParams
from shaketable.controllers.reversal import ReversalParams
from shaketable.controllers.sliding_mode import SMCParams
from shaketable.controllers.tvc import TVCParams
from shaketable.estimators.fault_detection import FaultDetectionParams
from shaketable.estimators.model import EstimatorModelParams
from shaketable.metrics.band import EvaluationParams
from shaketable.observers.disturbance import DisturbanceObserverParams
from shaketable.observers.load_feedback import LoadFeedbackParams
from shaketable.params import from_mapping, merge, read_toml, require_positive
from shaketable.plants.drive import DriveEffectsParams, DriveParams
from shaketable.plants.drivetrain import DrivetrainParams
from shaketable.plants.friction import FrictionParams, GuideFrictionParams, ScrewFrictionParams
from shaketable.plants.pmsm import MotorEffectsParams, MotorParams
from shaketable.plants.structure import StructureParams
from shaketable.plants.table import LimitsParams, ScrewParams, StageParams, TableParams
from shaketable.rig.latency import LatencyParams
from shaketable.rig.safety import SafetyParams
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
    smc: SMCParams = field(default_factory=SMCParams)
    fsmc: FSMCParams = field(default_factory=FSMCParams)
    tvc: TVCParams = field(default_factory=TVCParams)
    # The load torque SMC, SMC-sign and FSMC feed forward, and the observer that can give it.
    load_feedback: LoadFeedbackParams = field(default_factory=LoadFeedbackParams)
    disturbance_observer: DisturbanceObserverParams = field(
        default_factory=DisturbanceObserverParams)
    # Friction feed-forward and the lost-motion pulse at reversals, for every controller.
    reversal: ReversalParams = field(default_factory=ReversalParams)
    # The realistic twin's truth beyond the rigid one (ignored by --twin ideal).
    drivetrain: DrivetrainParams = field(default_factory=DrivetrainParams)
    guide_friction: GuideFrictionParams = field(default_factory=GuideFrictionParams)
    screw_friction: ScrewFrictionParams = field(default_factory=ScrewFrictionParams)
    motor_effects: MotorEffectsParams = field(default_factory=MotorEffectsParams)
    drive_effects: DriveEffectsParams = field(default_factory=DriveEffectsParams)
    latency: LatencyParams = field(default_factory=LatencyParams)
    # What the algorithms believe: the nominal model a lab takes from the datasheet and the
    # paper's Table 3. Estimators and controllers are built from this, never from the truth.
    model: EstimatorModelParams = field(default_factory=EstimatorModelParams)
    # The filters' per-channel fault detection and isolation.
    fault_detection: FaultDetectionParams = field(default_factory=FaultDetectionParams)
    # The real-time loop's interlocks (`shaketable rig run`); the batch loop bounds its torque
    # command by max_command_n_m as the rig client does, and ignores the rest.
    safety: SafetyParams = field(default_factory=SafetyParams)
    # How runs are judged besides the paper's raw figures: the lab's band.
    evaluation: EvaluationParams = field(default_factory=EvaluationParams)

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
    # The controllers' screw lead (and the PID's and TVC's integrator clamp) come from the
    # nominal model unless the user set them in the controller's own section.
    from shaketable.controllers.factory import nominal_fields

    updates = {}
    for section in ("pid", "smc", "fsmc", "tvc"):
        user = data.get(section, {})
        params = getattr(cfg, section)
        nominal = nominal_fields(type(params), cfg.model, cfg.drive.current_limit_a)
        changes = {k: v for k, v in nominal.items() if k not in user}
        if changes:
            updates[section] = replace(params, **changes)
    return replace(cfg, **updates) if updates else cfg
