"""One builder of the twin of a run: plant arrays, noise streams, camera schedule, faults.

``runner.simulate`` (the batch run) and ``sim/twin_session.py`` (the virtual rig, and through it
the dashboard's live run) both build their twin here, so the same seed gives the same plant,
the same noise and the same camera frames in both: a lock-step session is the batch run.

All randomness comes from the run's seed, one independent stream per sensor, spawned in a fixed
order (docs/architecture.md, "Randomness"). A twin that may run past its planned length (a rig
session: ramp-out, ramp-down, idle samples before ARM) draws those steps from streams of its
own, so the planned steps stay the batch run's.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from shaketable import choices
from shaketable.plants.compliant import pack_compliant
from shaketable.plants.uncertainty import draw_plant
from shaketable.sensors.camera import CameraChannel, ModelCamera
from shaketable.sensors.camera_schedule import CameraSchedule
from shaketable.sim.config import TwinConfig
from shaketable.sim.faults import FaultArrays, FaultSpec, fault_arrays
from shaketable.sim.twin import (
    TWIN_IDEAL,
    TWIN_REALISTIC,
    TwinArrays,
    initial_state,
    seed_twin_noise,
    sensor_constants,
)

CONTROL_DT_S = 1e-3  # the control period: one step of the loop, one sample of the rig


def build_camera(kind: str, cfg: TwinConfig) -> CameraChannel:
    """The camera channel ``kind`` ("model" or "rendered") of the configuration's camera."""
    choices.require("camera", kind, tuple(choices.CAMERAS))
    if kind == "model":
        return ModelCamera(cfg.camera)
    from shaketable.vision.channel import RenderedCamera

    return RenderedCamera.from_camera_params(cfg.camera)


@dataclass
class BuiltTwin:
    """The twin of one run, ready for the compiled rig step."""

    kind: int  # TWIN_IDEAL or TWIN_REALISTIC
    arrays: TwinArrays
    schedule: CameraSchedule
    faults: FaultArrays
    plant_cfg: TwinConfig  # the configuration the plant was built from (a draw, or cfg)
    # only with extension steps: the streams of the samples before ARM
    idle_rng: np.random.Generator | None = None
    idle_cam_rng: np.random.Generator | None = None


def build_twin(cfg: TwinConfig, camera: CameraChannel, n: int, dt_s: float, *,
               twin: str = "realistic", structure: bool = False, seed: int = 0,
               plant_seed: int | None = None, faults: tuple[FaultSpec, ...] = (),
               extension_steps: int = 0) -> BuiltTwin:
    """Build the twin of an ``n``-step run from ``seed``.

    Parameters
    ----------
    cfg : TwinConfig
        The configuration; with ``plant_seed`` the realistic plant's uncertain parameters are
        drawn from it (plants/uncertainty.py).
    camera : CameraChannel
        The camera channel whose frames the schedule times.
    n : int
        Planned steps.
    dt_s : float
        Control period.
    twin : {"realistic", "ideal"}
    structure : bool
        The test structure on the table.
    seed : int
        The run's seed.
    plant_seed : int, optional
        None: the nominal plant.
    faults : tuple of FaultSpec
        Injected into the samples.
    extension_steps : int
        Steps the twin may run past ``n`` (a rig session), with streams of their own.

    Returns
    -------
    BuiltTwin
    """
    plant_cfg = cfg if plant_seed is None else draw_plant(cfg, plant_seed)
    table = plant_cfg.table
    kind = TWIN_REALISTIC if twin == "realistic" else TWIN_IDEAL
    realistic = kind == TWIN_REALISTIC
    if realistic:
        plant_p = pack_compliant(plant_cfg, structure, dt_s)
    else:
        plant_p = table.pack(structure, dt_s)
    nsub = table.substeps(dt_s)

    acc_rng, cam_rng, walk_rng, twin_rng, frame_rng, fault_rng = (
        np.random.default_rng(seed).spawn(6))
    z_acc = acc_rng.standard_normal((n, nsub))
    z_emi = acc_rng.standard_normal(n + 1)  # one per sample, the last one after the run
    z_walk = walk_rng.standard_normal(n)
    schedule_extra: dict = {}
    idle_rng = idle_cam_rng = None
    if extension_steps > 0:
        ext_rng, idle_rng, idle_cam_rng, cam_ext_rng = np.random.default_rng(
            [seed, 0x51D]).spawn(4)
        z_acc = np.vstack([z_acc, ext_rng.standard_normal((extension_steps, nsub))])
        z_emi = np.concatenate([z_emi, ext_rng.standard_normal(extension_steps)])
        z_walk = np.concatenate([z_walk, ext_rng.standard_normal(extension_steps)])
        schedule_extra = dict(
            deliver_beyond=True, extra_rng=cam_ext_rng,
            extra_jitter_mean_s=cfg.camera.latency_jitter_s if realistic else 0.0,
            extra_drop_probability=cfg.camera.drop_probability if realistic else 0.0)

    xp, rs = initial_state(plant_p, kind)
    if realistic:
        seed_twin_noise(int(twin_rng.integers(2**31 - 1)))
    sp = sensor_constants(dt_s, cfg.linear_encoder.resolution_m,
                          cfg.shaft_encoder.resolution_rad, cfg.limits.stroke_m, kind)
    arrays = TwinArrays(plant_p, xp, rs, plant_cfg.accelerometer.pack(), sp, z_acc, z_emi,
                        z_walk, np.zeros((5, xp.shape[0])), np.zeros(xp.shape[0]))
    fa = fault_arrays(list(faults), cfg, fault_rng, dt_s)
    # The realistic camera loses frames and delivers late by a one-sided jitter.
    schedule = CameraSchedule.for_run(
        camera, n, dt_s, frame_rng, cam_rng, realistic, cfg.camera.latency_jitter_s,
        cfg.camera.drop_probability, **schedule_extra)
    return BuiltTwin(kind, arrays, schedule, fa, plant_cfg, idle_rng, idle_cam_rng)
