"""A run on a rig into its results folder: what ``shaketable rig run`` does between parsing its
options and printing the summary.

The folder is checked by content and locked before the run, written into a temporary sibling
and moved into place whole (output/folders.py), as for a simulated run: a file, a foreign
folder or a busy one is refused before the table moves, and no rerun leaves old files behind.
"""

from __future__ import annotations

import dataclasses
import os
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from shaketable.errors import ConfigError

if TYPE_CHECKING:  # heavy modules, imported when a run starts
    from shaketable.output.folders import ResultFolder
    from shaketable.sim.config import TwinConfig
    from shaketable.sim.reference import PreparedReference
    from shaketable.sim.result import RunResult

#: The files a rig run writes besides a simulated run's.
RIG_FILES = frozenset({"timing.png", "pretest.json"})


@dataclass(frozen=True)
class RigRunSpec:
    """One run on a rig as the command line gives it.

    Attributes
    ----------
    rig : str
        ``udp://HOST:PORT`` as given (the summary's ``rig``).
    host, port : str, int
        Where the rig listens.
    motion, controller, estimator, camera, load_feedback : str
        The record and the choices of :mod:`shaketable.choices`.
    structure : bool
        The test structure is mounted.
    seed : int
        Recorded with the run (the rig draws its own noise).
    duration : float or None
        The crop as given, s (for the repeat command).
    time_scale : float
        Playback speed.
    plot : bool
        Write tracking.png and timing.png.
    realtime : bool
        Ask for SCHED_FIFO, mlockall and a pinned CPU.
    live_camera : str or None
        A camera on this host (device index, video file or URL) instead of the rig's.
    mark_size_mm : tuple of float
        The tracked mark's width and height.
    tap : Path or None
        Copy each cycle into a new shared-memory ring there (``shaketable dashboard``).
    played : h5py-like attributes or None
        The drive file being played (``--drive``): the results are judged against its target.
    on_welcome : callable or None
        Called with the rig's WELCOME before the pretest (a drive's rig check).
    profile : Any
        The desktop profile's relaxed settings, recorded in the summary (None: shipped).
    """

    rig: str
    host: str
    port: int
    motion: str
    controller: str
    estimator: str
    camera: str
    load_feedback: str
    structure: bool
    seed: int
    duration: float | None
    time_scale: float
    plot: bool = True
    realtime: bool = True
    live_camera: str | None = None
    mark_size_mm: tuple[float, float] = (40.0, 30.0)
    tap: Path | None = None
    played: Any = None
    on_welcome: Callable[[Any], None] | None = None
    profile: Any = None


@dataclass
class RigOutcome:
    """What a rig run left: its summary and the command's exit code (3 on a safety stop)."""

    summary: dict[str, Any]
    exit_code: int
    safety_stop: str | None


class NotArmedError(Exception):
    """The pretest failed (or was interrupted): the table was never armed.

    ``where`` says what became of the folder (a report in a new one, or the previous run
    unchanged); ``interrupted`` that the operator stopped it.
    """

    def __init__(self, message: str, where: str, interrupted: bool) -> None:
        super().__init__(message)
        self.where = where
        self.interrupted = interrupted


def _tap_writer(tap: Path) -> Any:
    from shaketable.rig.tap import TapWriter

    try:
        # Created here, never over an existing file (a ring is 15 MB of rows).
        os.close(os.open(tap, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600))
        return TapWriter(tap)
    except FileExistsError:
        raise ConfigError(f"--tap {tap}: exists; give a new path for the ring (it is "
                          "never written over an existing file)") from None
    except OSError as exc:
        raise ConfigError(f"--tap {tap}: cannot create the ring there ({exc}); give a "
                          "writable path, e.g. under /dev/shm") from None


def rig_metrics(result: RunResult, band_hz: tuple[float, float],
                record_end_s: float | None = None) -> dict[str, Any]:
    """The tracking metrics of a rig run: against the truth when the rig sends it (a virtual
    rig's debug extension), else against the table's motion as measured. ``record_end_s``:
    where the record ends in run time (Table 6's window must lie before it)."""
    from shaketable.output.summary import command_metrics, estimation_metrics, tracking_metrics

    if result.steps == 0:
        return {}
    if result.meta.get("truth"):
        return {"tracking_source": "truth (virtual rig's debug extension)",
                **tracking_metrics(result, band_hz), **estimation_metrics(result),
                **command_metrics(result, record_end_s=record_end_s)}
    # A real rig has no truth: the table's motion as measured (linear encoder, estimate).
    from shaketable.rig.measured import SOURCE, measured_view

    measured = measured_view(result)
    return {"tracking_source": SOURCE,
            **tracking_metrics(measured, band_hz),
            **command_metrics(measured, record_end_s=record_end_s)}


def run_on_rig(folder: ResultFolder, prepared: PreparedReference, cfg: TwinConfig,
               spec: RigRunSpec) -> RigOutcome:
    """Play ``prepared`` on the rig of ``spec`` in real time into ``folder`` (locked for it).

    Parameters
    ----------
    folder : ResultFolder
        From :func:`~shaketable.service.folder.open_folder` with :data:`RIG_FILES`, checked,
        not yet entered.
    prepared : PreparedReference
        The reference to play, its scale and binding limit.
    cfg : TwinConfig
        The configuration (config.toml is written from it).
    spec : RigRunSpec
        The run's choices.

    Returns
    -------
    RigOutcome
        The summary (metrics.json, ``--json``) and the exit code: 0, or 3 after a safety stop
        (the folder written, marked partial).

    Raises
    ------
    NotArmedError
        The pretest failed or was interrupted; the table was not armed.
    ConfigError
        The tap's ring cannot be created.
    """
    from shaketable.output.files import json_safe, write_run
    from shaketable.params import to_mapping
    from shaketable.rig import rtloop

    with folder:
        out_dir = folder.path
        tap_writer = _tap_writer(spec.tap) if spec.tap is not None else None
        lc = None
        if spec.live_camera is not None:
            from shaketable.rig.live_camera import LiveCamera

            # The tracker's thread must not hold the interpreter for long: switch often.
            sys.setswitchinterval(2e-4)
            src: int | str = (int(spec.live_camera) if spec.live_camera.isdigit()
                              else spec.live_camera)
            lc = LiveCamera(src, spec.mark_size_mm, exposure_s=cfg.camera.exposure_s,
                            loop_file=True).start()
        started = time.perf_counter()
        try:
            rr = rtloop.run_on_rig(spec.host, spec.port, prepared.reference, cfg,
                                   controller=spec.controller, estimator=spec.estimator,
                                   camera=spec.camera, realtime=spec.realtime,
                                   live_camera=lc, tap=tap_writer, on_welcome=spec.on_welcome)
        except rtloop.PretestError as exc:
            # The report goes into a new folder only: a previous run's results are not
            # replaced by a run that never armed (nor mixed with it).
            kept = folder.path.is_dir() and any(folder.path.iterdir())
            if kept:
                where = f"{out_dir} unchanged (it holds a previous run)"
            else:
                import json

                report = json.dumps(json_safe(exc.report), indent=2) + "\n"
                folder.write(lambda d: (d / "pretest.json").write_text(report))
                where = f"report in {out_dir / 'pretest.json'}"
            raise NotArmedError(str(exc), where, bool(exc.report.get("interrupted"))) from None
        finally:
            if lc is not None:
                lc.stop()
        wall = time.perf_counter() - started
        result = rr.result
        if spec.played is not None:
            from shaketable.lab.drive_file import retarget

            retarget(result, spec.played)
        result.meta.update(motion=prepared.motion, scale_factor=prepared.scale_factor,
                           binding_limit=prepared.binding_limit, structure=spec.structure,
                           seed=spec.seed)
        summary = {
            "motion": prepared.motion, "controller": spec.controller,
            "estimator": spec.estimator, "load_feedback": spec.load_feedback,
            "filter_input": rr.filter_input,
            "structure": spec.structure, "seed": spec.seed, "camera": spec.camera,
            "rig": spec.rig, "rig_description": rr.rig, "time_scale": spec.time_scale,
            "scale_factor": prepared.scale_factor, "binding_limit": prepared.binding_limit,
            **rig_metrics(result, cfg.evaluation.band_hz, prepared.record_end_s),
            "safety_stop": rr.safety_stop, "detector": rr.detector,
            "partial": result.meta["partial"], "steps": result.steps,
            "steps_planned": result.meta["steps_planned"], "timing": rr.timing,
            "link": rr.link, "pretest": rr.pretest, "realtime": rr.realtime,
            "profile": spec.profile, "wall_time_s": wall, "out_dir": str(out_dir),
        }
        header = (
            "The configuration of this rig run; repeat it with\n"
            f"  shaketable rig run --rig {spec.rig} "
            f"--{'drive' if spec.played is not None else 'motion'} {spec.motion} "
            f"--controller {spec.controller} --estimator {spec.estimator} "
            f"--load-feedback {spec.load_feedback}"
            f"{' --structure' if spec.structure else ''} --seed {spec.seed}"
            f"{f' --duration {spec.duration:g}' if spec.duration is not None else ''}"
            f"{'' if spec.played is not None else f' --scale {prepared.scale_factor!r}'}"
            " --config config.toml"
        )
        from shaketable.sim.result import RunResult

        # Every armed step (ramps and any ramp-down included) with its phase and the rig's status.
        full = RunResult(rr.full_signals, dict(result.meta))

        # the configuration as run: the filters' model input may have come from the handshake
        ran = dataclasses.replace(cfg, model=dataclasses.replace(cfg.model,
                                                                 input=rr.filter_input))

        def write(d: Path) -> None:
            write_run(full if full.signals else result, d, summary, to_mapping(ran),
                      plot=spec.plot, header=header)
            if spec.plot and rr.timing["cycles"] > 0:
                from shaketable.figures.plots import timing_figure

                timing_figure(rr.timing, rr.lateness_ns, rr.compute_ns, d / "timing.png")

        folder.write(write)
    return RigOutcome(summary, int(rr.exit_code), rr.safety_stop)
