"""A simulated run into its results folder: what ``shaketable run`` does between parsing its
options and printing the summary.

The signals go to the folder's temporary sibling as the run goes (output/stream.py); the rest
is written after the loop, then the folder is moved into place whole, or removed if that fails.
"""

from __future__ import annotations

import re
import shlex
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, Protocol

from shaketable.errors import RunInterruptedError

if TYPE_CHECKING:  # heavy modules, imported when a run starts
    from shaketable.output.folders import ResultFolder
    from shaketable.sim.config import TwinConfig
    from shaketable.sim.reference import PreparedReference


class RunProgress(Protocol):
    """What the run reports as it goes (the CLI's progress bar is one)."""

    terminal: bool  # the progress is drawn on a terminal (else a note says where it writes)

    def loop(self, k: int, n: int) -> None:
        """``k`` of the run's ``n`` steps done."""

    def writing(self, what: str, done: int, total: int) -> None:
        """Writing ``what``, file ``done`` of ``total``."""

    def __enter__(self) -> RunProgress: ...

    def __exit__(self, *exc: object) -> None: ...


@dataclass(frozen=True)
class SimulatedRunSpec:
    """One simulated run as the command line gives it.

    Attributes
    ----------
    motion : str
        The record's name or path as given (a drive file's path when ``played`` is set).
    controller, estimator, camera : str
        The choices of :mod:`shaketable.choices`.
    structure : bool
        The test structure is mounted.
    seed : int
        The seed of every random draw.
    start, duration, time_scale : float, float or None, float
        The record's crop (s) and playback speed, as given.
    twin_options : dict
        The keyword arguments of :func:`~shaketable.sim.runner.simulate` beyond the run's
        choices: ``twin``, ``plant_seed``, ``faults``, ``load_feedback`` and, when given,
        ``estimator_init``.
    faults : tuple of str
        The faults as given (``--fault``), for the repeat command.
    plot : bool
        Write tracking.png.
    played : object, optional
        The drive file's played triple (``lab.drive_file.prepared_from_drive``): the metrics
        then compare with the drive's target.
    """

    motion: str
    controller: str
    estimator: str
    structure: bool
    seed: int
    camera: str
    start: float
    duration: float | None
    time_scale: float
    twin_options: dict[str, Any] = field(default_factory=dict)
    faults: tuple[str, ...] = ()
    plot: bool = True
    played: Any = None


@dataclass
class RunOutcome:
    """What a run left: its summary (metrics.json, ``--json``) and how it ended."""

    summary: dict[str, Any]
    interrupted: bool  # the loop was interrupted: the folder holds the partial run
    interrupted_late: bool  # interrupted once the results were complete: all kept


def repeat_command(motion: str, controller: str, estimator: str, structure: bool, seed: int,
                   camera: str, start: float, duration: float | None, time_scale: float,
                   scale_factor: float, config_toml: Path, twin: str = "realistic",
                   plant_seed: int | None = None, faults: tuple[str, ...] = (),
                   q0_factor: float | None = None, load_feedback: str | None = None) -> str:
    """The shell command that repeats a run, paths absolute and quoted for the shell."""
    if Path(motion).exists():
        motion = str(Path(motion).resolve())
    args = ["shaketable", "run", "--motion", motion, "--controller", controller,
            "--estimator", estimator, *(["--structure"] if structure else []),
            "--seed", str(seed), "--camera", camera, "--twin", twin]
    if load_feedback is not None:
        args += ["--load-feedback", load_feedback]
    if plant_seed is not None:
        args += ["--plant-seed", str(plant_seed)]
    for f in faults:
        args += ["--fault", f]
    if q0_factor is not None:
        args += ["--q0-factor", f"{q0_factor!r}"]
    if start:
        args += ["--start", f"{start:g}"]
    if duration is not None:
        args += ["--duration", f"{duration:g}"]
    if time_scale != 1.0:
        args += ["--time-scale", f"{time_scale:g}"]
    args += ["--scale", repr(scale_factor), "--config", str(config_toml)]
    return shlex.join(args)


def _q0_used(estimator: str, twin_options: dict) -> float | None:
    """The filter's Q scale this run starts from (None without a filter)."""
    if estimator == "none":
        return None
    from shaketable.sim.runner import RUN_Q0_FACTOR

    given = twin_options.get("estimator_init", {}).get("q0_factor")
    return RUN_Q0_FACTOR if given is None else float(given)


def run_summary(result: Any, prepared: PreparedReference, controller: str, estimator: str,
                structure: bool, seed: int, camera: str, time_scale: float, cfg: TwinConfig,
                twin_options: dict, wall: float, out_dir: Path) -> dict[str, Any]:
    """What metrics.json and ``--json`` hold for a run."""
    from shaketable.output.summary import (
        command_metrics,
        estimation_metrics,
        fault_metrics,
        tracking_metrics,
    )

    return {
        "motion": prepared.motion, "controller": controller, "estimator": estimator,
        "structure": structure, "seed": seed, "camera": camera, "twin": twin_options["twin"],
        "plant_seed": twin_options["plant_seed"],
        "load_feedback": result.meta["load_feedback"], "filter_input": cfg.model.input,
        "time_scale": time_scale,
        "q0_factor": _q0_used(estimator, twin_options),
        "scale_factor": prepared.scale_factor, "binding_limit": prepared.binding_limit,
        **tracking_metrics(result, cfg.evaluation.band_hz), **estimation_metrics(result),
        **command_metrics(result, record_end_s=prepared.record_end_s),
        **fault_metrics(result, cfg.fault_detection.recover_s),
        "safety_stop": result.meta["safety_stop"], "partial": result.meta["partial"],
        "steps": result.steps, "steps_planned": result.meta["steps_planned"],
        "wall_time_s": wall, "out_dir": str(out_dir),
    }


def _stderr(line: str) -> None:
    sys.stderr.write(line + "\n")


def run_simulated(folder: ResultFolder, out_dir: Path, prepared: PreparedReference,
                  cfg: TwinConfig, spec: SimulatedRunSpec,
                  progress: Callable[[str, int, bool], RunProgress],
                  note: Callable[[str], None] = _stderr) -> RunOutcome:
    """Run ``spec`` on the twin into ``folder`` (locked for the run) and return its summary.

    Parameters
    ----------
    folder : ResultFolder
        From :func:`~shaketable.service.folder.open_folder`, checked, not yet entered.
    out_dir : Path
        The folder as the user named it (the summary's ``out_dir``).
    prepared : PreparedReference
        The reference to play, its scale and binding limit.
    cfg : TwinConfig
        The configuration (config.toml is written from it).
    spec : SimulatedRunSpec
        The run's choices.
    progress : callable
        ``progress(motion, n_steps, compiling)`` makes the run's progress display.
    note : callable
        Receives the one-line notes (the loop is being compiled, a large file, where the
        results go); stderr by default.

    Returns
    -------
    RunOutcome
        The summary and whether the run was interrupted (the folder then holds the part run,
        marked partial).

    Raises
    ------
    RunInterruptedError
        Interrupted outside the loop, before the results were written (the folder unchanged).
    """
    with folder:
        try:
            return _run_into(folder, out_dir, prepared, cfg, spec, progress, note)
        except KeyboardInterrupt:
            # Outside the loop (the loop's own interrupt gives a partial result).
            raise RunInterruptedError(f"interrupted before the results were written; "
                                      f"{folder.path} is unchanged") from None


def _run_into(folder: ResultFolder, out_dir: Path, prepared: PreparedReference,
              cfg: TwinConfig, spec: SimulatedRunSpec,
              progress: Callable[[str, int, bool], RunProgress],
              note: Callable[[str], None]) -> RunOutcome:
    """The run proper, its folder locked: simulate, streaming the signals into the temporary
    folder, then write the rest and move the folder in place whole."""
    from shaketable._numba_cache import loop_is_compiled
    from shaketable.output.files import write_beside_signals
    from shaketable.output.folders import checkpoint, test_pause
    from shaketable.output.stream import SignalWriter, announcement
    from shaketable.params import to_mapping
    from shaketable.sim.loop import SIGNALS
    from shaketable.sim.runner import loop_variant, simulate

    twin_options = spec.twin_options
    meta = {"motion": prepared.motion, "scale_factor": prepared.scale_factor,
            "binding_limit": prepared.binding_limit}
    variant = loop_variant(spec.estimator, bool(spec.faults))
    compiling = not loop_is_compiled(variant)
    if compiling:
        note(f"compiling the 1 kHz loop for {variant}: once after an install or an update "
             "(shaketable warmup compiles them all)")
    n = prepared.reference.x_m.size
    said = announcement(len(SIGNALS), n, folder.path)
    if said is not None:
        note(said)
    q0 = _q0_used(spec.estimator, twin_options)
    # the Q is written out even when it was the default, so the command still repeats this run
    # after [q_tuning] is retuned
    command = repeat_command(spec.motion, spec.controller, spec.estimator, spec.structure,
                             spec.seed, spec.camera, spec.start, spec.duration,
                             spec.time_scale, prepared.scale_factor,
                             folder.path / "config.toml", twin_options["twin"],
                             twin_options["plant_seed"], spec.faults, q0,
                             twin_options["load_feedback"])
    if spec.played is not None:  # the drive file carries the record and its scale
        command = re.sub(r" --scale \S+", "", command.replace(" --motion ", " --drive ", 1))
    header = (
        "The full configuration of this run; repeat it with\n"
        f"  {command}\n"
        f"(scale factor {prepared.scale_factor:.6g}, binding limit {prepared.binding_limit})"
    )
    summary: dict[str, Any] = {}
    tmp = folder.begin()
    with progress(prepared.motion, n, compiling) as bar, \
            SignalWriter(tmp / "signals.h5", SIGNALS) as writer:
        started = time.perf_counter()
        result = simulate(prepared.reference, cfg, controller=spec.controller,
                          estimator=spec.estimator, structure=spec.structure, seed=spec.seed,
                          camera=spec.camera, meta=meta, progress=bar.loop, sink=writer,
                          compile_alongside=compiling, **twin_options)
        wall = time.perf_counter() - started
        if spec.played is not None:
            from shaketable.lab.drive_file import retarget

            retarget(result, spec.played)
        if said is not None and not bar.terminal:
            note(f"writing the results into {folder.path}")
        total = 4 if spec.plot and result.steps > 1 else 3

        def write(tmp: Path) -> None:
            bar.writing("signals.h5", 0, total)
            test_pause("signals")
            checkpoint()
            writer.finish(result.meta)
            bar.writing("metrics", 1, total)
            summary.update(run_summary(result, prepared, spec.controller, spec.estimator,
                                       spec.structure, spec.seed, spec.camera,
                                       spec.time_scale, cfg, twin_options, wall, out_dir))
            steps = iter(range(1, total))
            write_beside_signals(result, tmp, summary, to_mapping(cfg), plot=spec.plot,
                                 header=header,
                                 status=lambda what: bar.writing(what, next(steps), total))
            writer.close()
            bar.writing(f"moving into place: {folder.path}", total - 1, total)

        folder.write(write, fresh=False)
    return RunOutcome(summary, bool(result.meta["interrupted"]), bool(folder.interrupted_late))
