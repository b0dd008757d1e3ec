"""``shaketable run``: play a ground motion on the simulated table and report the tracking."""

from __future__ import annotations

import json
import re
import shlex
import sys
import time
from dataclasses import replace
from pathlib import Path
from typing import TYPE_CHECKING, Any

import typer

from shaketable import choices
from shaketable.errors import ConfigError, RunInterruptedError
from shaketable.observers.load_feedback import DEFAULT_LOAD_FEEDBACK

if TYPE_CHECKING:  # heavy modules, imported by the command itself once its input is checked
    from shaketable.experiment.config import TwinConfig
    from shaketable.experiment.folders import ResultFolder
    from shaketable.experiment.reference import PreparedReference


def _slug(text: str) -> str:
    return re.sub(r"[^a-z0-9]+", "-", Path(text).stem.lower()).strip("-") or "motion"


def default_out_dir(motion: str, controller: str, estimator: str, structure: bool, seed: int,
                    *, start: float = 0.0, duration: float | None = None,
                    scale: float | None = None, time_scale: float = 1.0,
                    camera: str = "model", config: Path | None = None, twin: str = "realistic",
                    plant_seed: int | None = None, faults: tuple[str, ...] = (),
                    q0_factor: float | None = None,
                    band_hz: tuple[float, float] | None = None,
                    load_feedback: str = DEFAULT_LOAD_FEEDBACK,
                    filter_input: str | None = None) -> Path:
    """runs/NAME, NAME telling every choice that changes the run, so different runs differ."""
    parts = [_slug(motion), controller, estimator]
    if load_feedback != DEFAULT_LOAD_FEEDBACK:
        parts.append(f"lf-{load_feedback}")
    if filter_input is not None:
        parts.append(f"in-{filter_input}")
    if structure:
        parts.append("structure")
    parts.append(f"s{seed}")
    if start:
        parts.append(f"from{start:g}s")
    if duration is not None:
        parts.append(f"{duration:g}s")
    if scale is not None:
        parts.append(f"x{scale:g}")
    if time_scale != 1.0:
        parts.append(f"ts{time_scale:g}")
    if camera != "model":
        parts.append(camera)
    if config is not None:
        parts.append(_slug(str(config)))
    if twin != "realistic":
        parts.append(twin)
    if plant_seed is not None:
        parts.append(f"p{plant_seed}")
    if q0_factor is not None:
        parts.append(f"q{q0_factor:g}")
    if band_hz is not None:
        parts.append(f"band{band_hz[0]:g}-{band_hz[1]:g}hz")
    if faults:
        parts.append("fault-" + "-".join(_slug(f.replace(":", "-").replace("@", "-"))
                                         for f in faults))
    return Path("runs") / "-".join(parts)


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


def _band(text: str) -> tuple[float, float]:
    """``--band LOW,HIGH`` as two frequencies, checked as the config's band is."""
    from shaketable.metrics.band import check_band

    parts = text.split(",")
    try:
        if len(parts) != 2:
            raise ValueError
        lo, hi = float(parts[0]), float(parts[1])
    except ValueError:
        raise ConfigError(f"--band {text!r}: expected two frequencies in Hz, LOW,HIGH; give "
                          "e.g. --band 0.1,33") from None
    return check_band((lo, hi), 1e-3, "--band")


def run(
    motion: str = typer.Option("kobe", "--motion", help="Built-in record name or a file path."),
    controller: str = typer.Option("pid", "--controller",
                                   help=choices.described(choices.CONTROLLERS)),
    estimator: str = typer.Option("none", "--estimator",
                                  help=choices.described(choices.ESTIMATORS)),
    structure: bool = typer.Option(False, "--structure",
                                   help="Mount the 11.9 kg flexible test structure."),
    seed: int = typer.Option(0, "--seed", help="Seed of every random draw (same seed, same run)."),
    duration: float | None = typer.Option(None, "--duration", help="Crop the record to SECONDS."),
    start: float = typer.Option(0.0, "--start", help="Start the crop at SECONDS of the record."),
    scale: float | None = typer.Option(None, "--scale",
                                       help="Amplitude factor (default: the largest that fits)."),
    time_scale: float = typer.Option(
        1.0, "--time-scale", help="Play the record this many times faster (similitude)."),
    camera: str = typer.Option("model", "--camera", help=choices.described(choices.CAMERAS)),
    twin: str = typer.Option("realistic", "--twin", help=choices.described(choices.TWINS)),
    plant_seed: int | None = typer.Option(
        None, "--plant-seed", help="Draw the plant's uncertain parameters (default: nominal)."),
    fault: list[str] = typer.Option(
        [], "--fault", help="Inject a sensor fault KIND:CHANNEL@START[+DURATION][=VALUE] "
        "(repeatable), e.g. freeze:linear_encoder@8."),
    q0_factor: str | None = typer.Option(
        None, "--q0-factor", help="The filter's start Q = FACTOR x default_q(), or 'tuned' "
        "for compare's scale (data/scenario.toml [q_tuning]); default 1."),
    load_feedback: str | None = typer.Option(
        None, "--load-feedback", help=choices.described(choices.LOAD_FEEDBACK)
        + " Default: the configuration's [load_feedback] source, filter."),
    filter_input: str | None = typer.Option(
        None, "--filter-input", help=choices.described(choices.FILTER_INPUTS)
        + " Default: the configuration's [model] input, voltage."),
    config: Path | None = typer.Option(None, "--config", help="TOML overriding the defaults."),
    band: str | None = typer.Option(
        None, "--band", help="The lab's band LOW,HIGH in Hz in which the acceleration is also "
        "judged (default: the config's [evaluation] band_hz, 0.1,33)."),
    out: Path | None = typer.Option(None, "--out", help="Results folder (default runs/NAME)."),
    as_json: bool = typer.Option(False, "--json", help="Print one JSON object on stdout."),
    plot: bool = typer.Option(True, "--plot/--no-plot", help="Write tracking.png."),
    drive: Path | None = typer.Option(
        None, "--drive", help="Play this drive file (shaketable iterate); metrics against its "
        "target. Replaces --motion, --scale and the crop."),
    allow_drive_mismatch: bool = typer.Option(
        False, "--allow-drive-mismatch", help="Play a --drive iterated on another twin or "
        "rig, or with another controller, estimator or structure (refused otherwise)."),
) -> None:
    """Reproduce an earthquake on the simulated shaking table and show how well it tracked."""
    # Heavy imports (Numba, the kernels) here, so --help and mistakes answer at once.
    from shaketable.experiment.config import load_config
    from shaketable.experiment.folders import ResultFolder
    from shaketable.experiment.output import RUN_FILES
    from shaketable.experiment.reference import prepare_reference
    from shaketable.metrics.band import EvaluationParams
    from shaketable.params import require_seed
    from shaketable.sensors.faults import parse_fault

    choices.require("--controller", controller, choices.CONTROLLERS)
    choices.require("--estimator", estimator, choices.ESTIMATORS)
    choices.require("--camera", camera, choices.CAMERAS)
    choices.require("--twin", twin, choices.TWINS)
    if load_feedback is not None:
        choices.require("--load-feedback", load_feedback, choices.LOAD_FEEDBACK)
    if filter_input is not None:
        choices.require("--filter-input", filter_input, choices.FILTER_INPUTS)
    if plant_seed is not None:
        require_seed("--plant-seed", plant_seed)
        if twin == "ideal":
            raise ConfigError("--plant-seed draws the realistic twin's plant; the ideal twin "
                              "has none: drop --plant-seed or use --twin realistic")
    faults = tuple(fault)
    if q0_factor is not None:
        from shaketable.experiment.q_tuning import resolve_q0_factor

        q0_factor = resolve_q0_factor(q0_factor, "--q0-factor")
    twin_options = {"twin": twin, "plant_seed": plant_seed,
                    "faults": [parse_fault(f) for f in faults]}
    if q0_factor is not None:  # else simulate()'s default, RUN_Q0_FACTOR
        twin_options["estimator_init"] = {"q0_factor": q0_factor}
    if start < 0:
        raise ConfigError(f"--start {start:g}: expected seconds >= 0; give a later start")
    if not 0.01 <= time_scale <= 100:
        raise ConfigError(f"--time-scale {time_scale:g}: expected a factor in [0.01, 100]; "
                          "give a factor like 2 to play the record twice as fast")
    require_seed("--seed", seed)
    cfg = load_config(config)
    if filter_input is not None:
        cfg = replace(cfg, model=replace(cfg.model, input=filter_input))
    choices.require_filter_input(estimator, cfg.model.input)
    if load_feedback is None:
        load_feedback = cfg.load_feedback.source
    twin_options["load_feedback"] = load_feedback
    band_hz = None
    if band is not None:
        band_hz = _band(band)
        cfg = replace(cfg, evaluation=EvaluationParams(band_hz))
    played = None
    if drive is not None:  # the drive is the reference; the metrics compare with its target
        from shaketable.lab.drive_file import check_drive_fits, check_no_crop, prepared_from_drive

        check_no_crop(scale, duration, start, time_scale)
        prepared, played = prepared_from_drive(drive)
        if not allow_drive_mismatch:
            check_drive_fits(played, drive, controller=controller, estimator=estimator,
                             structure=structure, where={"played_on": "twin", "twin": twin,
                                                         "plant_seed": plant_seed})
        motion = str(drive)
    # The results folder is checked (and then locked) before the work, not found wanting
    # after it.
    if out is None:
        out = default_out_dir(motion, controller, estimator, structure, seed, start=start,
                              duration=duration, scale=scale, time_scale=time_scale,
                              camera=camera, config=config, twin=twin,
                              plant_seed=plant_seed, faults=faults, q0_factor=q0_factor,
                              band_hz=band_hz, load_feedback=load_feedback,
                              filter_input=filter_input)
    folder = ResultFolder(out, "--out", known=RUN_FILES)
    if played is None:
        prepared = prepare_reference(motion, cfg, structure=structure, duration_s=duration,
                                     scale=scale, time_scale=time_scale, start_s=start)
    with folder:
        try:
            _run_into(folder, out, prepared, motion, controller, estimator, structure, seed,
                      duration, start, time_scale, camera, cfg, as_json, plot, twin_options,
                      faults, played)
        except KeyboardInterrupt:
            # Outside the loop (the loop's own interrupt gives a partial result).
            raise RunInterruptedError(f"interrupted before the results were written; {folder.path} "
                              "is unchanged") from None


class _Bar:
    """The run's progress on stderr (cli/_progress.py): compiling the loop's kernels when they
    are not in the cache yet, the simulation, then each file written."""

    def __init__(self, motion: str, n: int, compiling: bool) -> None:
        from shaketable.cli._progress import Progress

        phase = "compiling the loop's kernels (once, 20-60 s)" if compiling else "simulating"
        self.progress = Progress(f"run {motion}", total=n, unit="steps", phase=phase)

    def __enter__(self) -> _Bar:
        self.progress.__enter__()
        return self

    def __exit__(self, *exc: object) -> None:
        self.progress.__exit__(*exc)

    def loop(self, k: int, n: int) -> None:
        from shaketable.experiment.folders import test_pause

        self.progress.update(done=k, total=n, phase="simulating")
        test_pause("loop")

    def writing(self, what: str, done: int, total: int) -> None:
        """The write after the loop, step ``done`` of ``total``: not a bar standing at 100 %."""
        self.progress.update(done=done, total=total, phase=f"writing {what}", unit="files")


def _q0_used(estimator: str, twin_options: dict) -> float | None:
    """The filter's Q scale this run starts from (None without a filter)."""
    if estimator == "none":
        return None
    from shaketable.experiment.runner import RUN_Q0_FACTOR

    given = twin_options.get("estimator_init", {}).get("q0_factor")
    return RUN_Q0_FACTOR if given is None else float(given)


def run_summary(result: Any, prepared: PreparedReference, controller: str, estimator: str,
                structure: bool, seed: int, camera: str, time_scale: float, cfg: TwinConfig,
                twin_options: dict, wall: float, out_dir: Path) -> dict[str, Any]:
    """What metrics.json and ``--json`` hold for a run."""
    from shaketable.experiment.summary import (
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
        **command_metrics(result),
        **fault_metrics(result, cfg.fault_detection.recover_s),
        "safety_stop": result.meta["safety_stop"], "partial": result.meta["partial"],
        "steps": result.steps, "steps_planned": result.meta["steps_planned"],
        "wall_time_s": wall, "out_dir": str(out_dir),
    }


def _run_into(folder: ResultFolder, out_dir: Path, prepared: PreparedReference, motion: str,
              controller: str, estimator: str, structure: bool, seed: int,
              duration: float | None, start: float, time_scale: float, camera: str,
              cfg: TwinConfig, as_json: bool, plot: bool, twin_options: dict,
              faults: tuple[str, ...], played: Any = None) -> None:
    """The run proper, its folder locked: simulate, streaming the signals into the temporary
    folder, then write the rest and move the folder in place whole; report."""
    from shaketable.experiment.folders import checkpoint, test_pause
    from shaketable.experiment.loop import SIGNALS
    from shaketable.experiment.output import json_safe, write_beside_signals
    from shaketable.experiment.runner import simulate
    from shaketable.experiment.stream import SignalWriter, announcement
    from shaketable.params import to_mapping

    meta = {"motion": prepared.motion, "scale_factor": prepared.scale_factor,
            "binding_limit": prepared.binding_limit}

    from shaketable._numba_cache import loop_is_compiled, mark_compiled
    from shaketable.experiment.runner import loop_variant

    variant = loop_variant(estimator, bool(faults))
    compiling = not loop_is_compiled(variant)
    if compiling:
        sys.stderr.write(f"compiling the 1 kHz loop for {variant}: once after an install or "
                         "an update (shaketable warmup compiles them all)\n")
    n = prepared.reference.x_m.size
    said = announcement(len(SIGNALS), n, folder.path)
    if said is not None:
        sys.stderr.write(said + "\n")
    q0 = _q0_used(estimator, twin_options)
    # the Q is written out even when it was the default, so the command still repeats this run
    # after [q_tuning] is retuned
    command = repeat_command(motion, controller, estimator, structure, seed, camera, start,
                             duration, time_scale, prepared.scale_factor,
                             folder.path / "config.toml", twin_options["twin"],
                             twin_options["plant_seed"], faults, q0,
                             twin_options["load_feedback"])
    if played is not None:  # the drive file carries the record and its scale
        command = re.sub(r" --scale \S+", "", command.replace(" --motion ", " --drive ", 1))
    header = (
        "The full configuration of this run; repeat it with\n"
        f"  {command}\n"
        f"(scale factor {prepared.scale_factor:.6g}, binding limit {prepared.binding_limit})"
    )
    summary: dict[str, Any] = {}
    # The signals go to the temporary folder as the run goes (experiment/stream.py); it is
    # moved into place whole once the rest is written, or removed if that fails.
    tmp = folder.begin()
    with _Bar(prepared.motion, n, compiling) as bar, \
            SignalWriter(tmp / "signals.h5", SIGNALS) as writer:
        started = time.perf_counter()
        result = simulate(prepared.reference, cfg, controller=controller, estimator=estimator,
                          structure=structure, seed=seed, camera=camera, meta=meta,
                          progress=bar.loop, sink=writer, **twin_options)
        wall = time.perf_counter() - started
        if played is not None:
            from shaketable.lab.drive_file import retarget

            retarget(result, played)
        if result.steps > 0:
            mark_compiled(variant)
        if said is not None and not bar.progress.terminal:
            sys.stderr.write(f"writing the results into {folder.path}\n")
        total = 4 if plot and result.steps > 1 else 3

        def write(tmp: Path) -> None:
            bar.writing("signals.h5", 0, total)
            test_pause("signals")
            checkpoint()
            writer.finish(result.meta)
            bar.writing("metrics", 1, total)
            summary.update(run_summary(result, prepared, controller, estimator, structure,
                                       seed, camera, time_scale, cfg, twin_options, wall,
                                       out_dir))
            steps = iter(range(1, total))
            write_beside_signals(result, tmp, summary, to_mapping(cfg), plot=plot,
                                 header=header,
                                 status=lambda what: bar.writing(what, next(steps), total))
            writer.close()
            bar.writing(f"moving into place: {folder.path}", total - 1, total)

        folder.write(write, fresh=False)

    if as_json:
        sys.stdout.write(json.dumps(json_safe(summary)) + "\n")
    else:
        _print_human(summary)
    if result.meta["interrupted"]:
        sys.stderr.write(f"interrupted: partial results kept in {out_dir}\n")
        raise typer.Exit(130)
    if folder.interrupted_late:
        sys.stderr.write(f"interrupted after the results were complete: kept in {out_dir}\n")
        raise typer.Exit(130)


def _print_human(s: dict) -> None:
    from rich.console import Console
    from rich.table import Table

    has_est = "est_rmse_displacement_mm" in s
    t = Table(title=f"{s['motion']}  ({s['controller']} + {s['estimator']}, load feedback "
                    f"{s['load_feedback']}"
                    f"{', structure' if s['structure'] else ''}, seed {s['seed']})")
    for name in ("", "RMSE", "NRMSE %", *(("estimate RMSE",) if has_est else ())):
        t.add_column(name, justify="right" if name else "left")
    for label, quantity in (("displacement (mm)", "displacement_mm"),
                            ("velocity (mm/s)", "velocity_mm_s"),
                            ("acceleration (m/s²)", "acceleration_m_s2")):
        name = quantity.split("_")[0]
        row = [label, f"{s['rmse_' + quantity]:.4g}", f"{s[f'nrmse_{name}_pct']:.3g}"]
        if has_est:
            row.append(f"{s['est_rmse_' + quantity]:.4g}")
        t.add_row(*row)
    lo, hi = s["band_hz"]
    t.add_row(f"  in {lo:g}-{hi:g} Hz (m/s²)", f"{s['rmse_acceleration_band_m_s2']:.4g}",
              f"{s['nrmse_acceleration_band_pct']:.3g}", *(("",) if has_est else ()))
    c = Console()
    c.print(t)
    c.print(f"in {lo:g}-{hi:g} Hz: PGA ratio {s['pga_ratio_band']:.3f}, "
            f"{s['spectrum_within_tolerance_pct']:.0f} % of the PSa ordinates within -10/+30 %")
    c.print(f"scale factor {s['scale_factor']:.4g} (binding: {s['binding_limit']}), "
            f"peak |x| {s['max_abs_displacement_mm']:.1f} mm, {s['steps']} steps in "
            f"{s['wall_time_s']:.2f} s")
    if s.get("nees_samples"):
        from shaketable.cli._consistency import consistency_line

        c.print(consistency_line(s), highlight=False)
    if s["safety_stop"]:
        c.print(f"[bold red]safety stop:[/] {s['safety_stop']}")
    written = sorted(f.name for f in Path(s["out_dir"]).iterdir() if f.is_file())
    c.print(f"results: {s['out_dir']}/ ({', '.join(written)})"
            f"{'  [PARTIAL]' if s['partial'] else ''}")
