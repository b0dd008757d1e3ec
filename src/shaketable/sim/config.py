"""The full configuration of a run: the twin (data/table.toml) plus the run's own choices.

``load_config(path)`` merges a user's TOML over the packaged defaults; an unknown section or key
is an error naming it and the valid ones.
"""

from __future__ import annotations

from collections.abc import Mapping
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
from shaketable.sensors.accelerometer import AccelerometerParams
from shaketable.sensors.camera import CameraParams
from shaketable.sensors.encoder import LinearEncoderParams, ShaftEncoderParams
from shaketable.sim.latency import LatencyParams
from shaketable.sim.safety import SafetyParams


@dataclass(frozen=True)
class FeedbackParams:
    """Raw-sensor feedback used when no estimator runs (``--estimator none``)."""

    velocity_filter_hz: float = 80.0  # low-pass on the shaft encoder's backward difference

    def __post_init__(self) -> None:
        require_positive("feedback.velocity_filter_hz", self.velocity_filter_hz)


@dataclass(frozen=True)
class TwinConfig:
    """The twin's whole configuration: one frozen, validated parameter set per section of
    data/table.toml (the plant, the drive, the sensors, the controllers, the estimators'
    model, the load feedback, the fault detection, the safety interlocks, the evaluation).

    Build it with :func:`load_config`; change a section with :func:`dataclasses.replace`.

    Attributes
    ----------
    motor, screw, stage, friction, drive, structure, limits : dataclass
        The rigid twin: the PMSM, the ball screw, the stage, its friction, the drive, the
        test structure and the limits (:attr:`table` groups them).
    linear_encoder, shaft_encoder, accelerometer, camera : dataclass
        The sensors.
    feedback : FeedbackParams
        The controllers' velocity feedback without a filter.
    pid, smc, fsmc, tvc : dataclass
        The controllers' gains.
    load_feedback, disturbance_observer : dataclass
        The load torque SMC, SMC-sign and FSMC feed forward, and the observer that can give
        it.
    reversal : ReversalParams
        Friction feed-forward and the lost-motion pulse at reversals, for every controller.
    drivetrain, guide_friction, screw_friction, motor_effects, drive_effects, latency : dataclass
        The realistic twin's truth beyond the rigid one (ignored by the ideal twin).
    model : EstimatorModelParams
        What the algorithms believe: the nominal model a lab takes from the datasheet and
        the paper's Table 3; estimators and controllers are built from it, never from the
        truth.
    fault_detection : FaultDetectionParams
        The filters' per-channel fault detection and isolation.
    safety : SafetyParams
        The real-time loop's interlocks (``shaketable rig run``; the batch loop ignores them).
    evaluation : EvaluationParams
        How runs are judged besides the paper's raw figures: the lab's band.
    """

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
        """The rigid twin's sections, grouped as the plant takes them."""
        return TableParams(self.motor, self.screw, self.stage, self.friction, self.drive,
                           self.structure, self.limits)


def default_mapping() -> dict[str, Any]:
    """The packaged defaults (data/table.toml) as a mapping."""
    with resources.as_file(resources.files("shaketable") / "data" / "table.toml") as p:
        return read_toml(p)


def load_config(path: str | Path | None = None,
                overlay: Mapping[str, Any] | None = None) -> TwinConfig:
    """The twin's configuration: the defaults (data/table.toml), overridden by ``overlay`` (a
    profile's sections), then by a TOML file.

    Parameters
    ----------
    path : str or Path, optional
        A TOML file whose sections and keys override the defaults'; an unknown section or key
        is an error, not ignored.
    overlay : mapping, optional
        Sections applied over the defaults before ``path`` (the desktop profile's), so that the
        user's file wins.

    Returns
    -------
    TwinConfig
        Every component's parameters, validated. The controllers' screw lead (and the PID's
        and TVC's integrator clamp) come from the nominal model unless ``path`` sets them in
        the controller's own section.

    Raises
    ------
    ConfigError
        The file cannot be read, or a value is unknown or out of its range.
    """
    data = default_mapping()
    if overlay is not None:
        data = merge(data, overlay)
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
