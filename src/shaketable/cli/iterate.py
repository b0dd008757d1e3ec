"""``shaketable iterate``: offline transfer-function iteration of a record's drive."""

from __future__ import annotations

import json
import re
import sys
from pathlib import Path

import typer

from shaketable import choices


def _slug(text: str) -> str:
    return re.sub(r"[^a-z0-9]+", "-", Path(text).stem.lower()).strip("-") or "motion"


def iterate(
    motion: str = typer.Option("kobe", "--motion", help="Built-in record name or a file path."),
    controller: str = typer.Option("pid", "--controller",
                                   help=choices.described(choices.CONTROLLERS)),
    estimator: str = typer.Option("none", "--estimator",
                                  help=choices.described(choices.ESTIMATORS)),
    structure: bool = typer.Option(False, "--structure", help="Mount the 11.9 kg structure."),
    seed: int = typer.Option(0, "--seed", help="Seed of the first pass (pass k: seed + k)."),
    duration: float | None = typer.Option(None, "--duration", help="Crop the record to SECONDS."),
    start: float = typer.Option(0.0, "--start", help="Start the crop at SECONDS of the record."),
    scale: float | None = typer.Option(None, "--scale",
                                       help="Amplitude factor (default: the largest that fits)."),
    frf: Path | None = typer.Option(None, "--frf",
                                    help="frf.h5 from `shaketable identify` (default: identify "
                                         "first, with its defaults)."),
    levels: str = typer.Option("1.0", "--levels", help="Level schedule, e.g. 0.25,0.5,1.0."),
    iterations: int = typer.Option(3, "--iterations", help="Corrections after each level's "
                                                          "first pass."),
    gain: float = typer.Option(0.8, "--gain", help="Update gain of drive += gain H^-1 error."),
    eps: float = typer.Option(0.01, "--eps", help="Regularisation of H^-1 (relative)."),
    coherence: float = typer.Option(0.8, "--coherence",
                                    help="Use H only where its coherence is at least this."),
    band: str | None = typer.Option(None, "--band", help="Limit the correction to LOW,HIGH Hz."),
    spectrum_target: float = typer.Option(95.0, "--spectrum-target",
                                          help="Stop when this share (%) of PSa is within "
                                               "+-10 %."),
    carry: str = typer.Option("add", "--carry",
                              help="Next level's first drive: add the correction (add) or "
                                   "scale the drive (scale)."),
    stop: bool = typer.Option(True, "--stop/--no-stop",
                              help="Stop a level when the spectrum target is met or the error "
                                   "stops improving (--no-stop: every iteration)."),
    config: Path | None = typer.Option(None, "--config", help="TOML overriding the defaults."),
    twin: str | None = typer.Option(None, "--twin",
                                    help="The twin the table's closed loop runs on (default "
                                         "realistic; a rig run has none): "
                                         + choices.described(choices.TWINS)),
    plant_seed: int | None = typer.Option(None, "--plant-seed",
                                          help="Draw the realistic plant's uncertain parameters."),
    rig: str | None = typer.Option(None, "--rig",
                                   help="udp://HOST:PORT: iterate on this rig instead of the "
                                        "twin, each pass one armed run as `rig run` plays it."),
    yes: bool = typer.Option(False, "--yes", help="With --rig: play every level without "
                                                  "asking the operator first."),
    camera: str = typer.Option("model", "--camera",
                               help=choices.described(choices.CAMERAS)),
    realtime: bool = typer.Option(True, "--realtime/--no-realtime",
                                  help="With --rig: ask for SCHED_FIFO, mlockall, a pinned CPU."),
    desktop: bool = typer.Option(False, "--desktop",
                                 help="With --rig: the desktop profile of `rig run --desktop` "
                                      "(docs/real-time.md); each relaxed setting is printed."),
    out: Path | None = typer.Option(None, "--out", help="Results folder (default "
                                                        "runs/iterate-NAME...)."),
    as_json: bool = typer.Option(False, "--json", help="Print one JSON object on stdout."),
    plot: bool = typer.Option(True, "--plot/--no-plot", help="Write convergence.png."),
) -> None:
    """Iterate the drive so the achieved acceleration matches the record; save every pass.

    With --rig each pass is one armed run on the rig (pretest, arming, interlocks, ramps as
    `rig run`), the operator confirming each level (--yes: no questions); a run that stops
    ends the iteration with the passes done kept, marked partial, exit 3."""
    from shaketable.cli._lab_common import (
        load_lab_config,
        make_player,
        parse_floats,
        relocated,
        require_operator,
    )
    from shaketable.lab.drive_file import Triple
    from shaketable.lab.identify import identify, load_frf, save_identification
    from shaketable.lab.iterate import IterationSettings, iterate_drive
    from shaketable.lab.player import PlaybackStoppedError
    from shaketable.output.files import json_safe
    from shaketable.sim.reference import check_crop, prepare_reference

    choices.require("--controller", controller, choices.CONTROLLERS)
    choices.require("--estimator", estimator, choices.ESTIMATORS)
    if twin is not None:
        choices.require("--twin", twin, choices.TWINS)
    choices.require("--camera", camera, choices.CAMERAS)
    settings = IterationSettings(
        levels=parse_floats("--levels", levels), iterations=iterations, gain=gain, eps=eps,
        coherence_threshold=coherence,
        band_hz=parse_floats("--band", band, 2) if band else None,
        spectrum_target_pct=spectrum_target, stop_early=stop, carry=carry)
    require_operator(rig, yes)
    cfg, profile = load_lab_config(config, rig=rig, desktop=desktop)
    player, options = make_player(cfg, rig=rig, twin=twin, plant_seed=plant_seed,
                                  controller=controller, estimator=estimator,
                                  structure=structure, seed=seed, camera=camera,
                                  realtime=realtime)
    prep = prepare_reference(motion, cfg, structure=structure, duration_s=duration,
                             scale=scale, start_s=start)
    check_crop(prep, start, duration)
    response = load_frf(frf) if frf is not None else None  # a bad --frf before the folder
    folder = _results_folder(out or Path("runs") / (
        f"iterate-{_slug(motion)}-{controller}-{estimator}"
        f"{'-structure' if structure else ''}-s{seed}"))
    final = folder.path
    with folder:
        # Written under a temporary name and moved into place whole, also when a run stops
        # (the passes done, marked partial); the paths recorded name the final folder.
        out_dir = folder.begin()

        def finish(summary: dict) -> dict:
            summary = relocated(json_safe(summary), out_dir, final)
            (out_dir / "iterate.json").write_text(json.dumps(summary, indent=2) + "\n")
            folder.write(lambda d: None, fresh=False)
            return summary

        def stopped(reason: str, code: int, summary: dict) -> None:
            summary = finish(summary)
            if as_json:
                sys.stdout.write(json.dumps(summary) + "\n")
            done = ", ".join(f"{v:g}" for v in summary.get("levels_completed", [])) or "none"
            sys.stderr.write(f"iteration stopped: {reason}; levels completed: {done}; partial "
                             f"results in {final}/\n")
            raise typer.Exit(code)

        if frf is not None:
            frf_path = str(frf)
        else:
            try:
                ident = identify(cfg, controller=controller, estimator=estimator,
                                 structure=structure, seed=seed, options=options, player=player)
            except PlaybackStoppedError as exc:
                stopped(f"identification: {exc}", exc.exit_code,
                        {"partial": True, "stopped": f"identification: {exc}",
                         "levels_completed": [], "iterations": [], **player.where,
                         "rig_runs": getattr(player, "runs", None), "stop_report": exc.report})
            frf_path = save_identification(ident, out_dir / "identify", plot=plot,
                                           named_as=final / "identify")["frf_h5"]
            response = ident.frf_a
        ref = prep.reference
        target = Triple(ref.x_m, ref.v_m_s, ref.a_m_s2, ref.dt_s)
        attrs = {"target_name": prep.motion, "target_scale": prep.scale_factor,
                 "binding_limit": prep.binding_limit, "controller": controller,
                 "estimator": estimator, "structure": structure, "seed": seed,
                 "duration_s": duration, "start_s": start, "frf": frf_path}

        def show(entry: dict) -> None:
            if not as_json:
                sys.stderr.write(f"level {entry['level']:g} pass {entry['pass']}: acceleration "
                                 f"NRMSE {entry['nrmse_acceleration_pct']:.3g} %, PSa within "
                                 f"10 % {entry['psa_within_10pct']:.1f} %, PGA ratio "
                                 f"{entry['pga_ratio']:.4g}\n")

        def confirm(level: float) -> bool:
            if rig is None or yes:
                return True
            return typer.confirm(f"play level {level:g} of {motion} on {rig} "
                                 f"({player.identity or 'rig'}) now?", err=True)

        outcome = iterate_drive(target, response, cfg, settings, seed=seed, out_dir=out_dir,
                                drive_attrs=attrs, on_pass=show, player=player,
                                before_level=confirm)
        paths = {"out_dir": str(out_dir), "frf": frf_path}
        if plot and outcome.history:
            from shaketable.lab.plots import convergence_figure

            paths["convergence_png"] = str(convergence_figure(
                outcome.history, outcome.spectra, out_dir / "convergence.png"))
        best = outcome.history[outcome.best_pass] if outcome.history else {}
        summary = {"motion": prep.motion, "scale_factor": prep.scale_factor,
                   "controller": controller, "estimator": estimator, "structure": structure,
                   **player.where,
                   "band_hz": list(outcome.band_hz) if outcome.band_hz else None,
                   "levels": list(settings.levels), "levels_completed": outcome.levels_completed,
                   "partial": outcome.stopped is not None, "stopped": outcome.stopped,
                   "iterations": outcome.history, "baseline": outcome.baseline,
                   "best_drive": best.get("drive"), "best_pass": outcome.best_pass, **paths}
        if rig is not None:
            summary.update(rig_runs=player.runs, profile=profile)
        if outcome.stopped is not None:
            stopped(outcome.stopped, outcome.stop.exit_code if outcome.stop else 3,
                    {**summary, "stop_report": outcome.stop.report if outcome.stop else {}})
        summary = finish(summary)
    best_drive = summary["best_drive"]
    if as_json:
        sys.stdout.write(json.dumps(summary) + "\n")
        return
    if outcome.baseline:
        b = outcome.baseline
        sys.stdout.write(f"target played as it is: NRMSE {b['nrmse_acceleration_pct']:.3g} %, "
                         f"PSa within 10 % {b['psa_within_10pct']:.1f} %\n")
    command = play_command(best_drive, controller=controller, estimator=estimator,
                           structure=structure, config=config, rig=rig, camera=camera,
                           where=player.where, seed=best["seed"],
                           rig_flags=[*(["--desktop"] if desktop else []),
                                      *([] if realtime else ["--no-realtime"])])
    sys.stdout.write(f"best drive: {best_drive} (NRMSE "
                     f"{best['nrmse_acceleration_pct']:.3g} %); play it with\n"
                     f"  {command}\n"
                     f"results: {final}/\n")


def _results_folder(out: Path):
    """The results folder, checked before the work (output/folders.py)."""
    from shaketable.cli._lab_common import ITERATE_FILES
    from shaketable.output.folders import ResultFolder

    return ResultFolder(out, "--out", known=ITERATE_FILES)


def play_command(drive: str, *, controller: str, estimator: str, structure: bool,
                 config: Path | None, rig: str | None, camera: str, where: dict,
                 seed: int, rig_flags: list[str] | None = None) -> str:
    """The command that plays ``drive`` where it was iterated, every option it needs given
    (a twin's run with the pass's seed repeats the pass; a rig draws its own noise, and
    ``rig_flags`` are the rig run's own, e.g. --desktop)."""
    import shlex

    args = (["shaketable", "rig", "run", "--rig", rig] if rig is not None
            else ["shaketable", "run"])
    args += ["--drive", str(Path(drive).resolve()), "--controller", controller,
             "--estimator", estimator, *(["--structure"] if structure else [])]
    if rig is None:
        args += ["--twin", where["twin"], "--seed", str(seed)]
        if where.get("plant_seed") is not None:
            args += ["--plant-seed", str(where["plant_seed"])]
    else:
        args += list(rig_flags or [])
    if camera != "model":
        args += ["--camera", camera]
    if config is not None:
        args += ["--config", str(config.resolve())]
    return shlex.join(args)
