"""The runner: owns the closed loop of one run from reference to result.

It builds every component from the configuration, draws all randomness from the run's seed,
and advances the compiled loop (loop.py) in chunks between camera events: the camera channel
(a statistical model or rendered frames measured by image processing) is called from here with
the true positions over each exposure, and its sample is injected at its delivery step, after
the exposure and the transport latency. Between chunks a progress callback runs and an interrupt
(Ctrl-C) ends the run cleanly with what was recorded so far, marked partial.

Given a ``sink`` (output/stream.py), the loop logs into a buffer of the latest steps that is
appended to the run's signals.h5 whenever it is full, so a long run's memory does not grow with
its length; the result then reads its signals back from that file.
"""

from __future__ import annotations

import dataclasses
import gc
import math
import time
from collections.abc import Callable, MutableMapping
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np

from shaketable import choices
from shaketable._numba_cache import loop_is_compiled, mark_compiled
from shaketable.controllers.dispatch import ControllerArrays
from shaketable.errors import ConfigError
from shaketable.estimators.dispatch import EstimatorArrays
from shaketable.sensors.accelerometer import AP
from shaketable.sensors.camera import CameraChannel
from shaketable.sensors.noise import measurement_variances
from shaketable.sim.config import TwinConfig
from shaketable.sim.controller_step import N_CS, ControllerSide, controller_constants
from shaketable.sim.datagram import N_SAMPLE
from shaketable.sim.faults import FaultSpec
from shaketable.sim.loop import (
    LG,
    N_SIGNALS,
    SIGNALS,
    STATUS,
    CameraDelivery,
    Chunk,
    LogBuffer,
    advance,
    compile_split,
)
from shaketable.sim.result import RunResult
from shaketable.sim.twin import twin_sense
from shaketable.sim.twin_build import CONTROL_DT_S, build_camera, build_twin

# The names, from the one registry that also writes the help texts.
CONTROLLERS = tuple(choices.CONTROLLERS)
PAPER_ESTIMATORS = tuple(choices.PAPER_ESTIMATORS)
ANCHOR_ESTIMATORS = tuple(choices.ANCHOR_ESTIMATORS)
ESTIMATORS = tuple(choices.ESTIMATORS)
CAMERAS = tuple(choices.CAMERAS)
TWINS = tuple(choices.TWINS)


class ReferenceLike(Protocol):
    x_m: np.ndarray
    v_m_s: np.ndarray
    a_m_s2: np.ndarray


# The latest steps kept in the buffer after an append: the camera measures each frame from the
# true positions over its exposure (8 ms), which may straddle an append.
KEEP_STEPS = 256


class Sink(Protocol):
    """Where a streamed run's log goes, block by block (output/stream.py's SignalWriter).

    The runner fills a buffer of ``buffer_steps`` steps and appends the steps not yet written
    (``length`` counts those written) whenever it is full, keeping the latest
    :data:`KEEP_STEPS` for the camera.
    """

    buffer_steps: int
    length: int

    def append(self, block: np.ndarray) -> None:
        """Append ``block`` (one row per signal of ``loop.SIGNALS``, one column per step)."""


@dataclass(frozen=True)
class LoopComponents:
    """The compiled-kernel view of a controller or an estimator: kind and flat arrays."""

    kind: int
    arrays: tuple[np.ndarray, ...]


def build_controller(name: str, cfg: TwinConfig) -> LoopComponents:
    """Controller kind, parameter array and initial state for the loop."""
    choices.require("controller", name, CONTROLLERS)
    from shaketable.controllers.factory import make_controller

    params = getattr(cfg, "smc" if name == "smc-sign" else name)  # the [section] of the name
    kind, p, s0, _ = make_controller(name, None, **dataclasses.asdict(params))
    return LoopComponents(kind, (np.asarray(p, float), np.asarray(s0, float)))


def true_measurement_variances(cfg: TwinConfig, camera: CameraChannel | None = None
                               ) -> np.ndarray:
    """The three sensors' noise variances [encoder m^2, camera m^2, accelerometer (m/s^2)^2].

    The camera's is its channel's own (a rendered camera measured by image processing is far
    more precise than the statistical model's default) when the channel states one.
    """
    cam_var = None
    if camera is not None and hasattr(camera, "variance_m2"):
        cam_var = float(camera.variance_m2())
    return measurement_variances(cfg.linear_encoder, cfg.camera, cfg.accelerometer, cam_var)


# A single run's filters start from Q = 1 x default_q(), not the comparison's tuned scale
# ([q_tuning], 3.162). It was chosen when, from the tuned Q, a linear encoder isolated for a few
# seconds was never taken back; the shaft encoder's standby (estimators/standby.py) cured that,
# but from the tuned Q FSMC+AUKF's RMSE still grows 3.9-fold under a frozen encoder (x1.0
# from here; docs/estimation.md, "Sensor faults"), and the docs' single-run figures are
# this start's. `run --q0-factor tuned` asks for the comparison's start.
RUN_Q0_FACTOR = 1.0


def build_estimator(name: str, cfg: TwinConfig, r0_factor: float = 1.0,
                    q0_factor: float = RUN_Q0_FACTOR, camera: CameraChannel | None = None
                    ) -> tuple[LoopComponents, Any]:
    """Estimator kind and its arrays (p, x, P, Q, R, aux); the Python object when one exists.

    The filter starts from R = r0_factor x the sensors' true variances and Q = q0_factor x the
    default process noise (the adaptive filters then learn them). R stays the truth here: a lab
    knows its sensors' data sheets, and the comparison's R x10 is the paper's test of
    adaptation, not a setting.
    """
    choices.require("estimator", name, ESTIMATORS)
    if name == "none":
        from shaketable.estimators.dispatch import EST

        arrays = (np.zeros(1), np.zeros(5), np.zeros((5, 5)), np.zeros(5), np.zeros(3),
                  np.zeros(1))
        return LoopComponents(EST.NONE, arrays), None
    from shaketable.estimators.factory import default_q, make_estimator_from_config

    r0 = r0_factor * true_measurement_variances(cfg, camera)
    est = make_estimator_from_config(name, cfg, r0=r0, q0=q0_factor * default_q())
    return LoopComponents(est.kind, (est.p, est.x, est.P, est.Q, est.R, est.aux)), est


def controller_options(load_feedback: str, cfg: TwinConfig, dt_s: float) -> dict[str, Any]:
    """The keywords of :func:`~shaketable.sim.controller_step.controller_constants`
    beyond the channels: the load feedback ``load_feedback``'s code, the observer's parameters
    (from the nominal model and the drive's settings only), the reversal compensation's, and
    the bound on the torque command (``[safety] max_command_n_m``)."""
    from shaketable.observers.load_feedback import LF_DOB, load_feedback_kind

    kind = load_feedback_kind(load_feedback)
    out: dict[str, Any] = {"load_feedback": kind,
                           "max_command_n_m": cfg.safety.max_command_n_m}
    if kind == LF_DOB:
        out["observer_p"] = cfg.disturbance_observer.to_array(
            cfg.model, dt_s, cfg.drive.current_limit_a, cfg.drive.current_bandwidth_hz)
    if cfg.reversal.enabled:
        out["reversal_p"] = cfg.reversal.to_array(dt_s)
    return out


def controller_side(cfg: TwinConfig, ctrl: LoopComponents, est: LoopComponents,
                    scales: tuple[float, float, float] | None = None,
                    load_feedback: str | None = None) -> ControllerSide:
    """The controller step's side of a run: its constants (the handshake's channel scales,
    by default the configured sensors'; the load feedback ``load_feedback``, by default
    ``cfg.load_feedback.source``, and the reversal compensation as configured), fresh memory,
    the controller and the estimator. The controller side knows the rig only through the
    handshake's scales."""
    if scales is None:
        scales = (cfg.linear_encoder.resolution_m, cfg.shaft_encoder.resolution_rad,
                  float(cfg.accelerometer.pack()[AP.LSB]))
    if load_feedback is None:
        load_feedback = cfg.load_feedback.source
    cp = controller_constants(CONTROL_DT_S, scales[0], scales[1], cfg.model.m_per_rad,
                              scales[2], cfg.feedback.velocity_filter_hz,
                              **controller_options(load_feedback, cfg, CONTROL_DT_S))
    return ControllerSide(cp, np.zeros(N_CS), ControllerArrays(ctrl.kind, *ctrl.arrays),
                          EstimatorArrays.of(est.kind, est.arrays))


def loop_variant(estimator: str, faulted: bool) -> str:
    """The name of the compiled loop a run needs: its estimator family and whether it injects
    faults select the loop's code at compile time (each variant compiles once, then loads from
    the cache); the controller is a run-time choice inside every variant."""
    from shaketable.estimators.dispatch import FAMILY_OF

    return FAMILY_OF[estimator] + ("-faults" if faulted else "")


def _append(sink: Sink, log: np.ndarray, log_k0: int, k: int, keep: int) -> int:
    """Append the log's steps not yet on disk (up to step k) to the sink and keep its latest
    ``keep`` steps at the buffer's start; returns the step of column 0 from now on."""
    sink.append(log[:, sink.length - log_k0:k - log_k0])
    keep = min(keep, k - log_k0 - 1)
    log[:, :keep] = log[:, k - keep - log_k0:k - log_k0]
    return k - keep


def simulate(
    reference: ReferenceLike,
    cfg: TwinConfig,
    *,
    controller: str = "pid",
    estimator: str = "none",
    structure: bool = False,
    seed: int = 0,
    camera: str | CameraChannel = "model",
    estimator_init: dict[str, float] | None = None,
    progress: Callable[[int, int], None] | None = None,
    meta: dict[str, Any] | None = None,
    twin: str = "realistic",
    plant_seed: int | None = None,
    faults: list[FaultSpec] | tuple[FaultSpec, ...] = (),
    sink: Sink | None = None,
    load_feedback: str | None = None,
    compile_alongside: bool = False,
) -> RunResult:
    """Run the closed loop over ``reference`` (sampled at 1 kHz) and return its result.

    The estimator and the controller are built from ``cfg``'s nominal model and their own
    sections only; every random draw comes from ``seed``: same seed, same run.

    Parameters
    ----------
    reference : ReferenceLike
        ``x_m``, ``v_m_s`` and ``a_m_s2`` at 1 kHz, at least 2 samples (a
        :class:`~shaketable.motions.Reference`, or :func:`prepare_reference`'s ``.reference``).
    cfg : TwinConfig
        The twin's configuration (:func:`~shaketable.sim.config.load_config`).
    controller : str
        One of :data:`CONTROLLERS`: pid, smc, smc-sign, fsmc, tvc.
    estimator : str
        One of :data:`ESTIMATORS`; "none": the controller reads the raw sensors.
    structure : bool
        Mount the flexible test structure.
    seed : int
        Seed of the run's random draws (sensor noise, camera, faults).
    camera : str or CameraChannel
        "model" (the statistical camera), "rendered" (each frame rendered and measured by
        image processing) or a channel of one's own.
    estimator_init : dict, optional
        Keyword arguments of the estimator's factory, e.g. ``{"q0_factor": 1.0}``.
    progress : callable, optional
        ``progress(k, n)``, called between chunks of the loop with the steps done.
    meta : dict, optional
        Merged into the result's ``meta``.
    twin : str
        "realistic" (compliant drivetrain, friction with stiction, the real drive and motor,
        delays, imperfect sensors) or "ideal" (the rigid twin the algorithms' model describes
        exactly).
    plant_seed : int, optional
        Draws the realistic plant's uncertain parameters (plants/uncertainty.py); None: the
        nominal plant.
    faults : sequence of FaultSpec
        Faults injected into the sensors' readings (sim/faults.py).
    sink : Sink, optional
        Streams the signals to it as the run goes (output/stream.py's ``SignalWriter``); the
        result's signals are then read back from it. Without one they are kept in memory.
    load_feedback : str, optional
        The source of the load torque SMC, SMC-sign and FSMC feed forward: "filter", "none"
        or "dob" (observers/load_feedback.py); None: ``cfg.load_feedback.source``.
    compile_alongside : bool
        When the loop is not in Numba's cache yet (``_numba_cache.loop_is_compiled``), compile
        the twin's kernels in a second process while this one compiles the controller side
        (:func:`~shaketable.sim.loop.compile_split`: a first run's compile on two cores), and
        mark the loop compiled after the run. The run is the same.

    Returns
    -------
    RunResult
        The log's signals (SI units, one sample per 1 ms step, ``loop.SIGNALS``) and ``meta``:
        the run's identity and how it ended (``safety_stop``, ``partial``, ``interrupted``,
        ``steps``, ``steps_planned``).

    Raises
    ------
    ConfigError
        A choice that is not one of the known ones, or a reference of fewer than 2 samples.
    """
    choices.require("twin", twin, TWINS)
    x_ref = np.ascontiguousarray(reference.x_m, dtype=np.float64)
    n = x_ref.size
    if n < 2:
        raise ConfigError(f"reference has {n} samples: expected at least 2; use a longer record")
    ref = np.ascontiguousarray(
        np.vstack([x_ref, reference.v_m_s, reference.a_m_s2]), dtype=np.float64
    )
    ctrl = build_controller(controller, cfg)
    cam = camera if not isinstance(camera, str) else build_camera(camera, cfg)
    est, est_obj = build_estimator(estimator, cfg, camera=cam, **(estimator_init or {}))
    faults = tuple(faults)
    tw = build_twin(cfg, cam, n, CONTROL_DT_S, twin=twin, structure=structure, seed=seed,
                    plant_seed=plant_seed, faults=faults)
    # The log: the whole run, or, streamed, a buffer of the latest steps (column 0 is step
    # log_k0) appended to the sink when full, keeping the last few for the camera's exposures.
    cap = n if sink is None else min(n, sink.buffer_steps)
    log = np.full((N_SIGNALS, cap), np.nan)
    log_k0 = 0
    if sink is not None:
        # A frame is measured from the positions over its whole exposure (a configured one
        # may be long), once the exposure has ended.
        keep = KEEP_STEPS + math.ceil(cam.exposure_s / CONTROL_DT_S)
    stroke = cfg.limits.stroke_m
    if load_feedback is None:
        load_feedback = cfg.load_feedback.source
    side = controller_side(cfg, ctrl, est, load_feedback=load_feedback)
    smp = np.zeros(N_SAMPLE)
    twin_sense(0, tw.arrays, smp)
    schedule = tw.schedule
    variant = loop_variant(estimator, bool(faults))
    if compile_alongside and not loop_is_compiled(variant):
        compile_split(tw.arrays, side, smp)
    else:
        compile_alongside = False

    status = 0
    k = 0
    interrupted = False
    start = time.perf_counter()
    # The cyclic collector stays off while the loop runs: between chunks the runner makes only
    # short-lived, acyclic objects (freed by reference counting), and a full collection over
    # the compiled kernels' objects cost 7 % of a run's time.
    gc_was_enabled = gc.isenabled()
    gc.disable()
    try:
        while k < n:
            if k - log_k0 == cap:  # the buffer is full (streamed runs only)
                log_k0 = _append(sink, log, log_k0, k, keep)
            # Frames whose exposure is fully recorded are measured now and queued.
            schedule.measure_ready(k, log[LG.X_M], log_k0)
            cam_step, cam_value, cam_age = -1, math.nan, 0.0
            delivered = schedule.delivery(k)
            if delivered is not None:
                cam_step = k
                cam_value, cam_age = delivered
            stop = max(min(n, schedule.next_event(), log_k0 + cap), k + 1)
            chunk = Chunk(k, stop, CameraDelivery(cam_step, cam_value, cam_age))
            k, status = advance(chunk, ref, tw.arrays, side, tw.faults, smp,
                                LogBuffer(log, log_k0))
            if progress is not None:
                progress(k, n)
            if status != 0:
                break
    except KeyboardInterrupt:
        interrupted = True
    finally:
        if gc_was_enabled:
            gc.enable()
    wall = time.perf_counter() - start
    if compile_alongside and k > 0:
        mark_compiled(variant)  # the loop ran: it is in the cache

    signals: MutableMapping[str, np.ndarray]
    if sink is None:
        signals = {name: log[i, :k].copy() for i, name in enumerate(SIGNALS)}
    else:
        sink.append(log[:, sink.length - log_k0:k - log_k0])
        signals = sink.signals()
    safety_stop = None
    if status == STATUS.LIMIT_SWITCH:
        x_stop = float(log[LG.X_M, k - 1 - log_k0])
        safety_stop = (
            f"limit switch: table beyond +-{stroke * 1e3:.0f} mm at x = {x_stop * 1e3:.1f} mm, "
            f"t = {k * CONTROL_DT_S:.3f} s; the table was shut down"
        )
    elif status == STATUS.NONFINITE:
        safety_stop = f"non-finite command or state at t = {(k - 1) * CONTROL_DT_S:.3f} s"
    info = dict(meta or {})
    info.update(
        controller=controller, estimator=estimator, structure=structure, seed=seed,
        camera=camera if isinstance(camera, str) else type(camera).__name__,
        twin=twin, plant_seed=plant_seed, load_feedback=load_feedback,
        faults=[dataclasses.asdict(f) for f in faults],
        steps=int(k), steps_planned=int(n), safety_stop=safety_stop,
        interrupted=interrupted, partial=bool(interrupted or k < n),
        wall_time_s=wall, true_R=true_measurement_variances(cfg, cam).tolist(),
    )
    if est_obj is not None:
        info["estimator_object"] = est_obj
    return RunResult(signals=signals, meta=info)
